"""Caching, invalidation and cancellation of the stage pipeline."""

from dataclasses import dataclass

import pytest

from hairstudio.core.errors import Cancelled
from hairstudio.core.pipeline import Pipeline
from hairstudio.core.stage import Progress, Stage, cache_key


@dataclass(frozen=True)
class AddParams:
    amount: int = 1
    steps: int = 3


class Add(Stage):
    name, version = "add", 1
    inputs = ("value",)
    Params = AddParams

    def __init__(self):
        self.calls = 0

    def run(self, inputs, params):
        self.calls += 1
        for step in range(params.steps):
            yield Progress(step / params.steps, f"step {step}")
        return inputs["value"] + params.amount


def chain():
    """source -> a -> b -> c, and d beside them on the source."""
    pipeline = Pipeline()
    pipeline.set_source("number", 10, key="number:10")
    stages = {name: Add() for name in "abcd"}
    pipeline.add("a", stages["a"], value="number")
    pipeline.add("b", stages["b"], value="a")
    pipeline.add("c", stages["c"], AddParams(amount=100), value="b")
    pipeline.add("d", stages["d"], AddParams(amount=2), value="number")
    return pipeline, stages


def test_results_flow_downstream():
    pipeline, _ = chain()
    results = pipeline.compute()
    assert results == {"a": 11, "b": 12, "c": 112, "d": 12}


def test_same_params_give_the_same_key():
    first, _ = chain()
    second, _ = chain()
    assert first.keys() == second.keys()
    assert cache_key("add", 1, AddParams(), {"value": "x"}) == cache_key("add", 1, AddParams(), {"value": "x"})
    assert cache_key("add", 2, AddParams(), {"value": "x"}) != cache_key("add", 1, AddParams(), {"value": "x"})


def test_an_edit_changes_its_key_and_downstream_only():
    pipeline, _ = chain()
    before = pipeline.keys()
    pipeline.update_params("b", amount=5)
    after = pipeline.keys()
    assert after["a"] == before["a"] and after["d"] == before["d"]
    assert after["b"] != before["b"] and after["c"] != before["c"]
    assert set(pipeline.downstream("b")) == {"c"}


def test_rerun_after_an_edit_recomputes_only_downstream_and_undo_is_a_cache_hit():
    pipeline, stages = chain()
    pipeline.compute()
    pipeline.update_params("b", amount=5)
    assert pipeline.compute()["c"] == 10 + 1 + 5 + 100
    assert {n: s.calls for n, s in stages.items()} == {"a": 1, "b": 2, "c": 2, "d": 1}
    pipeline.update_params("b", amount=1)  # undo
    events = list(pipeline.run())
    assert all(e.cached for e in events)
    assert {n: s.calls for n, s in stages.items()} == {"a": 1, "b": 2, "c": 2, "d": 1}


def test_a_source_change_invalidates_its_dependants():
    pipeline, _ = chain()
    before = pipeline.keys()
    pipeline.set_source("number", 20, key="number:20")
    after = pipeline.keys()
    assert all(after[n] != before[n] for n in "abcd")


def test_cancelled_run_leaves_the_cache_consistent():
    pipeline, stages = chain()
    seen = []

    def stop_in_b():
        return len(seen) > 0 and seen[-1] == "b"

    events = pipeline.run(should_stop=stop_in_b)
    with pytest.raises(Cancelled):
        for event in events:
            seen.append(event.node)
    # a finished and is cached, b was stopped and is not, nothing after it ran.
    assert pipeline.is_cached("a") and not pipeline.is_cached("b") and not pipeline.is_cached("c")
    assert stages["c"].calls == 0
    assert pipeline.compute()["c"] == 112
    assert stages["a"].calls == 1


def test_run_of_a_target_runs_only_its_upstream():
    pipeline, stages = chain()
    pipeline.compute("b")
    assert stages["c"].calls == 0 and stages["d"].calls == 0


def test_wrong_params_type_and_unknown_inputs_are_refused():
    pipeline, _ = chain()
    with pytest.raises(TypeError):
        pipeline.set_params("a", object())
    with pytest.raises(ValueError):
        pipeline.add("e", Add(), nonsense="a")


def test_identical_nodes_share_one_result():
    pipeline = Pipeline()
    pipeline.set_source("number", 1, key="n1")
    first, second = Add(), Add()
    pipeline.add("x", first, value="number")
    pipeline.add("y", second, value="number")
    assert pipeline.compute() == {"x": 2, "y": 2}
    assert first.calls + second.calls == 1
