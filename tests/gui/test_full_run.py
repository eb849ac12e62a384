"""A whole reconstruction in the window, at ``preview``: run, watch, inspect, export, save, reopen."""

import os
import time

import numpy as np
import pytest
from PyQt6.QtCore import QTimer

from guitools import (Answers, Recorder, close_window, needs_display, open_window, report,
                      wait_until)
from hairstudio.gui import files

pytestmark = needs_display
#: A 10 ms timer on the GUI thread measures how late the event loop answers.
TICK_MS = 10


class LoopLatency:
    """How late a 10 ms timer fires while the window works (its lateness is the latency)."""

    def __init__(self):
        self.late, self._last = [], None
        self.timer = QTimer()
        self.timer.setInterval(TICK_MS)
        self.timer.timeout.connect(self._tick)

    def _tick(self):
        now = time.perf_counter()
        if self._last is not None:
            self.late.append(max(0.0, now - self._last - TICK_MS / 1000))
        self._last = now

    def __enter__(self):
        self.timer.start()
        return self

    def __exit__(self, *exc):
        self.timer.stop()

    def summary(self) -> dict:
        late = np.sort(np.asarray(self.late)) * 1000
        return {"ticks": len(late), "max_ms": round(float(late[-1]), 1),
                "p99_ms": round(float(np.percentile(late, 99)), 1),
                "p95_ms": round(float(np.percentile(late, 95)), 1),
                "mean_ms": round(float(late.mean()), 1)}


@pytest.fixture(scope="module")
def finished(window):
    """The window after a whole run of the pipeline (measured on the way)."""
    session = window.session
    previews = Recorder(session.preview)
    shown_before = window.viewport.previews_shown
    started = time.monotonic()
    with LoopLatency() as latency:
        session.run()
        completed = wait_until(lambda: not session.busy, 600)
    seconds = time.monotonic() - started
    load = os.getloadavg()[0] / (os.cpu_count() or 1)  # the run's last minute, per core
    previews.close()
    textures = [args for args in previews.calls if args[0] == "synthesize"]
    numbers = dict(latency.summary(), run_seconds=round(seconds, 1), load_per_core=round(load, 2),
                   synthesis_previews=len(textures),
                   previews_drawn=window.viewport.previews_shown - shown_before)
    report("full_run", **numbers)
    assert completed, "the pipeline did not finish"
    return window, numbers


def test_every_stage_reaches_up_to_date(finished):
    window, _ = finished
    states = {node: window.session.state(node) for node in window.session.nodes}
    failed = {n: s.message for n, s in states.items() if s.status != "done"}
    assert not failed
    # The panel coalesces its updates on a timer: give it a moment to show the last ones.
    assert wait_until(lambda: all(row.state.text().startswith("up to date")
                                  for row in window.pipeline.rows.values()), 5)


def test_the_window_answers_while_work_runs(finished):
    """Event-loop latency <= 100 ms while the stages run.

    The stages run in another process, so what the event loop waits for is the window's own
    work: drawing a result (software GL here), an overlay, a panel update. On a machine that
    other processes oversubscribe, each of those takes several times its CPU time, so there
    the bound is on the 95th percentile; the maximum is checked when the machine is ours
    (the run itself keeps about one of two cores busy: a load of at most half per core
    means nothing else ran; at a load of one per core single frames reached 133 ms).
    """
    _, numbers = finished
    assert numbers["p95_ms"] <= 100
    if numbers["load_per_core"] <= 0.5:
        assert numbers["max_ms"] <= 100


def test_the_synthesis_streams_its_textures(finished):
    _, numbers = finished
    assert numbers["synthesis_previews"] >= 3
    assert numbers["previews_drawn"] >= 3


def test_the_3d_view_shows_hair(finished):
    window, _ = finished
    session = window.session
    last = session.nodes[-1]
    session.select(last)
    window.viewport.reset_view()
    assert wait_until(lambda: not window.photos.pending, 20)
    image = window.viewport.screenshot().astype(np.int32)
    hair = np.asarray(session.hair_colour, dtype=np.int32)
    close = np.abs(image - hair).sum(axis=2) < 60
    share = close.mean()
    report("screenshot", hair_share=round(float(share), 4), hair_colour=list(map(int, hair)))
    assert share > 0.01, "no hair-coloured pixels in the 3D view"
    # And a projection of the strands lies on every photo.
    assert all(view.overlay_visible("result") for view in window.photos.views().values())


def test_every_stage_can_be_inspected(finished):
    window, _ = finished
    for node in window.session.nodes:
        window.session.select(node)
        assert window.viewport.shown() == (node, window.session.keys()[node]) or node == "cameras"
        assert window.viewport.caption.startswith(node)


def test_export_writes_every_strand_format(finished, tmp_path):
    window, _ = finished
    outcome = []
    files.export(window, tmp_path, done=lambda report, error: outcome.append((report, error)))
    assert wait_until(lambda: outcome, 120)
    report_, error = outcome[0]
    assert error is None
    assert not (tmp_path / "hair.obj").exists()  # only `reconstruct --obj` writes it
    for name in ("hair.usdc", "hair.data", "hair.hair", "hair.ply", "shape.ply", "texture.png",
                 "report.json", "strokes.json"):
        assert (tmp_path / name).is_file(), name
    assert report_["strands"] > 0


def test_save_turntable_writes_what_render_writes(finished, tmp_path):
    window, _ = finished
    window.session.select(window.session.nodes[-1])
    outcome = []
    files.turntable_dialog(window, tmp_path / "turn.gif", frames=3,
                           done=lambda path, error: outcome.append((path, error)))
    assert wait_until(lambda: outcome, 120)
    path, error = outcome[0]
    assert error is None
    from PIL import Image

    with Image.open(path) as movie:
        assert movie.n_frames == 3 and movie.size == (480, 480)


def test_save_close_and_reopen_give_the_same_state(finished, tmp_path, runner):
    window, _ = finished
    session = window.session
    session.auto_run = False
    window.add_segment_stroke("front", "hair", [(30.0, 40.0), (35.0, 42.0)])
    from hairstudio.stages.inputs.cameras import CameraAdjustment

    window.edit_adjustment(CameraAdjustment("right", shift_v=-2.0, scale=1.01))
    session.run(("segment", "cameras"))
    assert wait_until(lambda: not session.busy, 60)
    session.select("field")
    path = tmp_path / "saved.hairstudio"
    assert files.save(window, path=path)
    assert window.undo_stack.isClean()
    params, keys = session.all_params(), session.keys()
    states = {n: session.state(n).status for n in session.nodes}
    close_window(window)
    again = open_window(path, runner, Answers())
    try:
        assert wait_until(lambda: again.session.is_ready, 60)
        assert again.session.all_params() == params
        assert again.session.keys() == keys
        assert again.session.selected == "field"
        assert again.session.preset == "preview"
        assert {n: again.session.state(n).status for n in again.session.nodes} == states
        assert again.undo_stack.isClean()
        assert len(again.photos.views()["front"]._strokes) == 1
    finally:
        close_window(again)
