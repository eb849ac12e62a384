"""The window's model without Qt: session states, edits and undo, params docs, state files."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from hairstudio.gui.paramdocs import field_docs, field_infos, float_decimals
from hairstudio.gui.session import Session
from hairstudio.gui.state import AppState
from hairstudio.stages.inputs.cameras import CameraAdjustment
from hairstudio.stages.graph import GRAPH

QT_MODULES = ("PyQt6", "PySide6", "qtpy", "pyvistaqt", "PyQt5")
QT_FREE = ("session", "scheduler", "project", "node_state", "engine", "signals", "layers",
           "overlays", "paramdocs", "state")


def test_the_window_model_runs_without_qt():
    code = ("import sys\n"
            + "".join(f"import hairstudio.gui.{name}\n" for name in QT_FREE)
            + f"bad = [m for m in sys.modules if m.split('.')[0] in {QT_MODULES!r}]\n"
              "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.fixture(scope="module")
def session(small_sample):
    """A headless session (stages run inline) with segment and cameras done."""
    session = Session.open(small_sample / "cameras.json", preset="preview")
    assert session.is_ready
    return session


def test_startup_runs_the_first_stages(session):
    states = {node: session.state(node).status for node in session.nodes}
    assert states["segment"] == states["cameras"] == "done"
    assert states["retrieve"] == "stale"


def test_an_edit_invalidates_only_downstream_and_undo_finds_the_cache(session):
    session.auto_run = False
    session.run("smooth")
    before = session.keys()
    old = session.params("cameras")
    session.set_params("cameras", session.with_adjustment(CameraAdjustment("front", shift_u=4.0)))
    after = session.keys()
    assert after["segment"] == before["segment"]
    changed = {n for n in session.nodes if after[n] != before[n]}
    assert changed == {"cameras"} | set(session.pipeline.downstream("cameras"))
    assert session.state("smooth").status == "stale"
    assert session.cameras()["front"].P[0, 3] == pytest.approx(
        session.capture.view("front").camera.P[0, 3] + 4.0)
    runs = []
    session.run_started.connect(lambda: runs.append(1))
    session.set_params("cameras", old)  # what an undo does
    assert session.state("smooth").status == "done" and not runs
    session.run_started.disconnect()
    session.auto_run = True


def test_a_failure_is_shown_on_its_stage(session):
    session.auto_run = False
    params = session.params("retrieve")
    session.set_params("retrieve", dataclasses.replace(params, method="no-such-method"))
    session.run("retrieve")
    state = session.state("retrieve")
    assert state.status == "failed" and state.message
    session.set_params("retrieve", params)
    assert session.state("retrieve").status == "done"
    session.auto_run = True


def test_every_parameter_has_a_tooltip():
    for node, (stage, _) in GRAPH.items():
        docs = field_docs(stage.Params)
        for info in field_infos(stage.Params):
            assert info.doc, f"{node}.{info.name} has no docstring entry"
            assert docs[info.name] == info.doc


def test_field_docs_read_numpydoc():
    from hairstudio.stages.inputs.segment import SegmentParams

    docs = field_docs(SegmentParams)
    assert docs["stroke_width"].startswith("int, default: 9")
    assert "Brush diameter" in docs["stroke_width"]
    assert float_decimals(0.0025) == 5 and float_decimals(4.0) == 2


def test_autosave_of_a_crashed_window_is_offered(tmp_path):
    state = AppState(tmp_path)
    assert state.crashed_autosave() is None
    state.autosave_path.write_bytes(b"x")
    (tmp_path / "autosave.lock").write_text(str(2**22 + 12345))  # a process that is gone
    assert state.crashed_autosave() == state.autosave_path
    state.claim_autosave()  # this (running) process owns it now
    assert state.crashed_autosave() is None
    state.release_autosave()
    assert not state.autosave_path.exists()


def test_the_autosave_interval_is_a_setting(tmp_path):
    state = AppState(tmp_path)
    assert state.autosave_seconds() == 60
    state.update(autosave_seconds=15)
    assert state.autosave_seconds() == 15
    for bad in ("often", 0, -3, None, True, float("nan")):
        state.update(autosave_seconds=bad)
        assert state.autosave_seconds() == 60, bad


def test_the_worker_memory_cap(monkeypatch):
    from hairstudio.gui.engine import worker_memory_limit

    monkeypatch.setenv("HAIRSTUDIO_WORKER_MEMORY_GB", "2.5")
    assert worker_memory_limit() == int(2.5 * 2**30)
    monkeypatch.delenv("HAIRSTUDIO_WORKER_MEMORY_GB")
    assert worker_memory_limit() > 2**30  # a share of the machine's memory


def test_the_worker_niceness(monkeypatch):
    from hairstudio.gui.engine import WORKER_NICENESS, worker_niceness

    monkeypatch.delenv("HAIRSTUDIO_WORKER_NICENESS", raising=False)
    assert worker_niceness() == WORKER_NICENESS == 5  # below the window, not starved
    for text, value in (("0", 0), ("12", 12), ("40", 19), ("-3", 0), ("low", WORKER_NICENESS)):
        monkeypatch.setenv("HAIRSTUDIO_WORKER_NICENESS", text)
        assert worker_niceness() == value, text


def test_a_run_whose_worker_died_goes_on_then_gives_up(small_sample):
    from hairstudio.gui.engine import InlineRunner
    from hairstudio.gui.scheduler import RESUMES_AFTER_LOSS

    class LosingRunner(InlineRunner):
        """Every run ends as if its worker process had been killed."""

        def __init__(self):
            super().__init__()
            self.submitted = []

        def submit(self, session, request):
            self._owner = session
            self.submitted.append(request.targets)
            session.on_message(("done", request.run_id, "lost", [], 0.0))

    runner = LosingRunner()
    session = Session.open(small_sample / "cameras.json", preset="preview", runner=runner,
                           auto_start=False)
    assert session.is_ready
    logs, finished = [], []
    session.log.connect(lambda text, level: logs.append((text, level)))
    session.run_finished.connect(lambda status, seconds: finished.append(status))
    session.run("cameras")
    assert runner.submitted == [("cameras",)] * (1 + RESUMES_AFTER_LOSS)
    assert finished == ["lost"] and not session.busy
    assert any("going on with a new one" in text for text, _ in logs)
    assert any("stopped trying" in text for text, level in logs if level == "error")


def test_recent_files(tmp_path):
    state = AppState(tmp_path / "state")
    files = [tmp_path / f"p{i}.hairstudio" for i in range(3)]
    for path in files:
        path.write_bytes(b"")
        state.add_recent(path)
    state.add_recent(files[0])
    assert state.recent() == [str(files[0].resolve()), str(files[2].resolve()), str(files[1].resolve())]


def test_layers_draw_every_result_kind(session):
    from hairstudio.core.strands import Strands
    from hairstudio.gui.layers import Context, layers_for

    context = Context(cameras=session.cameras(), photos={v.name: v.image for v in session.capture},
                      masks=session.masks())
    assert len(layers_for("segment", session.result("segment"), context)) == len(session.capture)
    assert layers_for("smooth", session.result("smooth"), context)[0].data.n_cells > 0
    strands = Strands.from_list([np.random.default_rng(0).random((5, 3)) for _ in range(4)])
    assert layers_for("grow", strands, context)[0].data.n_lines == 4
    assert layers_for("retrieve", session.result("retrieve"), context)


class HeldRunner:
    """A runner that keeps each request open until the test answers for the engine."""

    def __init__(self, inner):
        self.inner, self.requests, self.cancelled = inner, [], []

    def set_sources(self, session, capture, head, use_database=True):
        self.inner.set_sources(session, capture, head, use_database)

    def submit(self, session, request):
        self.requests.append(request)

    def cancel(self, run_id):
        self.cancelled.append(run_id)


def test_a_new_edit_cancels_the_stale_run_and_restarts_it(small_sample):
    from hairstudio.gui.engine import InlineRunner

    runner = HeldRunner(InlineRunner())
    session = Session.open(small_sample / "cameras.json", preset="preview", runner=runner,
                           auto_start=False)
    session.run("smooth")
    first = runner.requests[-1]
    assert session.busy and first.targets == ("smooth",)
    # An edit of a stage the run does not use leaves it alone...
    grow = session.params("grow")
    session.set_params("grow", dataclasses.replace(grow, strand_count=grow.strand_count + 1))
    assert runner.cancelled == []
    # ...an edit upstream of it stops it, and the restart carries the edit.
    session.set_params("cameras", session.with_adjustment(CameraAdjustment("back", shift_v=2.0)))
    assert runner.cancelled == [first.run_id]
    session.on_message(("done", first.run_id, "cancelled", [], 0.0))
    second = runner.requests[-1]
    assert second.run_id != first.run_id and "smooth" in second.targets
    assert second.params["cameras"].adjustments[0].shift_v == 2.0
