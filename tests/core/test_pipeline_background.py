"""Background nodes: a stage that runs on a worker thread beside the nodes after it."""

import threading
import time
from dataclasses import dataclass

import pytest

from hairstudio.core.errors import Cancelled
from hairstudio.core.pipeline import Pipeline, drain
from hairstudio.core.stage import Progress, Stage
from generators import run_to_end


@dataclass(frozen=True)
class SlowParams:
    seconds: float = 0.3
    fail: bool = False


class Slow(Stage):
    """Adds 1 after sleeping in small steps; records its thread and its time span."""

    name, version = "slow", 1
    inputs = ("value",)
    Params = SlowParams
    background = True

    def __init__(self):
        self.thread = None
        self.span = None
        self.steps = 0

    def run(self, inputs, params):
        self.thread = threading.current_thread().name
        started = time.perf_counter()
        for _ in range(10):
            time.sleep(params.seconds / 10)
            self.steps += 1
            yield Progress(self.steps / 10)
        if params.fail:
            raise ValueError("the slow stage failed")
        self.span = (started, time.perf_counter())
        return inputs["value"] + 1


class Foreground(Slow):
    name = "foreground"
    background = False


def pipeline_with(background_params=SlowParams(), foreground_seconds=0.3):
    """number -> slow (background) and number -> fore -> sum(fore, slow)."""

    @dataclass(frozen=True)
    class NoParams:
        pass

    class Sum(Stage):
        name, version = "sum", 1
        inputs = ("left", "right")
        Params = NoParams

        def run(self, inputs, params):
            yield Progress(0.0)
            return inputs["left"] + inputs["right"]

    pipeline = Pipeline()
    pipeline.set_source("number", 1, key="number:1")
    slow, fore = Slow(), Foreground()
    pipeline.add("slow", slow, background_params, value="number")
    pipeline.add("fore", fore, SlowParams(seconds=foreground_seconds), value="number")
    pipeline.add("sum", Sum(), left="fore", right="slow")
    return pipeline, slow, fore


def test_a_background_node_runs_beside_the_next_node_and_gives_the_same_result():
    pipeline, slow, fore = pipeline_with()
    started = time.perf_counter()
    events, results = run_to_end(pipeline.run())
    wall = time.perf_counter() - started
    assert results == {"slow": 2, "fore": 2, "sum": 4}
    assert slow.thread != threading.current_thread().name
    assert fore.thread == threading.current_thread().name
    # The two overlapped: together in about the time of one.
    assert slow.span[0] < fore.span[1] and fore.span[0] < slow.span[1]
    assert wall < 0.55
    done = [e for e in events if e.seconds is not None]
    assert [e.node for e in done] == ["fore", "slow", "sum"]  # slow's when sum waits for it
    assert 0.25 < done[1].seconds < 0.5
    # A second run finds it cached.
    again = list(pipeline.run())
    assert any(e.node == "slow" and e.cached for e in again)


def test_the_run_waits_for_a_background_node_nobody_needs():
    pipeline, slow, _ = pipeline_with(foreground_seconds=0.0)
    assert drain(pipeline.run("slow")) == {"slow": 2}
    assert pipeline.is_cached("slow")


def test_a_cancel_stops_the_background_worker_and_caches_nothing_of_it():
    pipeline, slow, fore = pipeline_with(SlowParams(seconds=2.0), foreground_seconds=0.3)
    with pytest.raises(Cancelled):
        drain(pipeline.run(should_stop=lambda: fore.steps >= 5))
    # The worker stopped at its next yield: far fewer than its 10 steps.
    assert slow.steps < 10
    assert not pipeline.is_cached("slow")


def test_a_background_error_reaches_the_run():
    pipeline, _, _ = pipeline_with(SlowParams(seconds=0.05, fail=True), foreground_seconds=0.0)
    with pytest.raises(ValueError, match="the slow stage failed"):
        drain(pipeline.run())
    assert not pipeline.is_cached("slow") and not pipeline.is_cached("sum")


def test_closing_the_run_early_stops_the_worker():
    pipeline, slow, _ = pipeline_with(SlowParams(seconds=2.0), foreground_seconds=0.2)
    run = pipeline.run()
    next(run)  # fore's first progress: slow has started
    run.close()
    assert slow.steps < 10
