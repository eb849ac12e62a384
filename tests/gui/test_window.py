"""The window's tools and linked views, on the small sample (no full run needed)."""

import dataclasses
import time

import numpy as np
import pytest
from PyQt6.QtCore import QPoint, QPointF, Qt

from hairstudio.gui import files
from hairstudio.gui.paramdocs import field_infos
from guitools import Answers, Recorder, needs_display, report, stage_runs, wait_until

pytestmark = needs_display


def widget_point(view, u, v) -> QPoint:
    return view.mapFromScene(QPointF(u, v))


def drag(qtbot, view, points, button=Qt.MouseButton.LeftButton, modifier=Qt.KeyboardModifier.NoModifier):
    """Press at the first (u, v) pixel, move through the others, release at the last."""
    target = view.viewport()
    qtbot.mousePress(target, button, modifier, widget_point(view, *points[0]))
    for point in points[1:]:
        qtbot.mouseMove(target, widget_point(view, *point))
    qtbot.mouseRelease(target, button, modifier, widget_point(view, *points[-1]))


def hair_row(mask):
    """A horizontal line across the middle of the mask's hair, as (u, v) points."""
    rows, cols = np.nonzero(mask)
    v = int(np.median(rows))
    inside = np.nonzero(mask[v])[0]
    return [(float(u), float(v)) for u in np.linspace(inside.min() + 2, inside.max() - 2, 12)]


def test_the_window_shows_every_photo_and_stage(window):
    session = window.session
    assert set(window.photos.panels) == set(session.view_names)
    assert set(window.pipeline.rows) == set(session.nodes)
    assert session.state("segment").status == "done"
    assert all(window.photos.views()[n].overlay_visible("mask") for n in session.view_names) or \
        wait_until(lambda: not window.photos.pending, 5)


def test_a_stroke_changes_the_mask_and_undo_restores_it(window, qtbot):
    session = window.session
    before = {name: mask.copy() for name, mask in session.masks().items()}
    window.set_tool("not_hair")
    view = window.photos.views()["front"]
    drag(qtbot, view, hair_row(before["front"]))
    assert len(session.params("segment").strokes) == 1
    assert window.undo_stack.count() == 1
    assert wait_until(lambda: session.result("segment") is not None, 30)
    after = session.masks()["front"]
    assert after.sum() < before["front"].sum()
    assert np.array_equal(session.masks()["back"], before["back"])
    window.undo_stack.undo()
    # The earlier result is back at once: from the cache, nothing recomputed.
    assert session.result("segment") is not None
    assert np.array_equal(session.masks()["front"], before["front"])
    assert wait_until(lambda: not session.busy, 10)
    window.set_tool("navigate")


def test_a_camera_edit_reruns_only_downstream_stages(window, qtbot):
    session = window.session
    session.auto_run = False
    before = session.keys()
    states = {n: session.state(n).status for n in session.nodes}
    window.set_tool("camera")
    view = window.photos.views()["left"]
    centre = (view.image_size[0] / 2, view.image_size[1] / 2)
    drag(qtbot, view, [centre, (centre[0] + 3, centre[1]), (centre[0] + 6, centre[1] - 2)])
    adjustment = session.adjustment("left")
    assert (adjustment.shift_u, adjustment.shift_v) == pytest.approx((6, -2), abs=1.0)
    assert window.undo_stack.count() >= 1
    stale = {n for n in session.nodes if session.state(n).status != "done"}
    assert "segment" not in stale and "cameras" in stale
    assert {n for n in session.nodes if session.keys()[n] != before[n]} == \
        {"cameras"} | set(session.pipeline.downstream("cameras"))
    computed, cached = stage_runs(session, lambda: session.run("smooth"))
    assert computed == ["cameras", "retrieve", "smooth"]
    assert cached == ["segment"]
    window.undo_stack.undo()
    assert session.adjustment("left").shift_u == 0
    assert session.keys() == before  # the params are back, so are the keys
    after = {n: session.state(n).status for n in session.nodes}
    # The edited chain is back at once, from the cache. A stage further down may have left
    # the cache meanwhile (it keeps CACHE_CAPACITY results, the least recently used go
    # first), so it may be stale, but nothing else.
    for node in ("segment", "cameras", "retrieve", "smooth"):
        assert after[node] == states[node], node
    assert all(after[n] == states[n] or after[n] == "stale" for n in session.nodes), after
    session.auto_run = True
    window.set_tool("navigate")


def test_the_camera_tool_draws_the_reference_head(window):
    window.set_tool("camera")
    view = window.photos.views()["front"]
    assert view._silhouette.isVisible()
    first = view._silhouette.path().boundingRect()
    from hairstudio.stages.inputs.cameras import CameraAdjustment

    window.session.preview_adjustment(CameraAdjustment("front", shift_u=10.0))
    moved = view._silhouette.path().boundingRect()
    assert moved.left() == pytest.approx(first.left() + 10, abs=0.5)
    window.session.preview_adjustment(None, "front")
    window.set_tool("navigate")
    assert not view._silhouette.isVisible()


def test_a_slider_drag_is_one_undo_step(window):
    panel = window.camera_panel
    panel.set_view("back")
    slider = panel.sliders["rotation_degrees"]
    count = window.undo_stack.index()
    slider.setSliderDown(True)
    for value in range(1, 30, 4):
        slider.setValue(value)
    assert window.session.adjustment("back").rotation_degrees == pytest.approx(2.9)
    assert window.undo_stack.index() == count  # live, nothing pushed while dragging
    slider.setSliderDown(False)
    panel._released()
    assert window.undo_stack.index() == count + 1
    assert window.session.params("cameras").adjustments[-1].rotation_degrees == pytest.approx(2.9)
    window.undo_stack.undo()
    assert window.session.adjustment("back").rotation_degrees == 0


def test_direction_strokes_go_into_the_orient_params(window, qtbot):
    session = window.session
    if not session.supports_direction_strokes:
        pytest.skip("the orient stage has no strokes parameter yet")
    session.auto_run = False
    window.set_tool("direction")
    view = window.photos.views()["back"]
    points = hair_row(session.masks()["back"])[:4]
    drag(qtbot, view, points)
    strokes = session.direction_strokes()
    assert len(strokes) == 1 and strokes[0][0] == "back"
    assert strokes[0][1][0] == pytest.approx(points[0], abs=1.0)
    assert len(view._strokes) == 1
    window.undo_stack.undo()
    assert session.direction_strokes() == ()
    session.auto_run = True
    window.set_tool("navigate")


def test_choosing_a_photo_turns_the_3d_camera(window):
    window.choose_view("left")
    camera = window.session.cameras()["left"]
    plotter = window.viewport.plotter
    assert plotter.camera.parallel_projection
    direction = np.subtract(plotter.camera.focal_point, plotter.camera.position)
    assert direction / np.linalg.norm(direction) == pytest.approx(camera.direction, abs=1e-6)
    assert plotter.camera.up == pytest.approx(camera.up, abs=1e-6)


def test_a_picked_point_is_marked_in_every_photo(window):
    point = np.array([0.0, 0.1, 0.05])
    window.viewport.point_picked.emit(point)
    cameras = window.session.cameras()
    for name, view in window.photos.views().items():
        assert view.pick_position() == pytest.approx(tuple(cameras[name].project(point[None])[0]))
    window.session.pick(None)
    assert all(v.pick_position() is None for v in window.photos.views().values())


def test_selecting_a_stage_shows_its_result(window):
    session = window.session
    session.select("cameras")
    assert window.viewport.shown()[0] == "cameras"
    assert window.pipeline.form.node == "cameras"
    session.select("retrieve")
    assert wait_until(lambda: not window.photos.pending, 10)
    shown = window.viewport.shown()
    assert shown[0] in ("retrieve", "cameras", "segment")


def test_every_parameter_of_the_form_has_a_tooltip(window):
    for node in window.session.nodes:
        window.session.select(node)
        form = window.pipeline.form
        names = [info.name for info in field_infos(type(window.session.params(node)))]
        assert list(form.widgets) == names
        assert all(form.widgets[name].toolTip() for name in names)


def test_a_parameter_edit_is_undoable(window):
    session = window.session
    session.auto_run = False
    session.select("grow")
    form = window.pipeline.form
    count = session.params("grow").strand_count
    form.widgets["strand_count"].setValue(count + 100)
    form.widgets["strand_count"].setValue(count + 200)  # the same gesture: one step
    assert session.params("grow").strand_count == count + 200
    window.undo_stack.undo()
    assert session.params("grow").strand_count == count
    assert form.widgets["strand_count"].value() == count
    session.auto_run = True


def test_a_bad_file_shows_a_message_not_a_traceback(window, tmp_path):
    bad = tmp_path / "cameras.json"
    bad.write_text("{not json")
    answers = Answers()
    window.ask = answers
    assert not files.open_path(window, bad)
    assert answers.asked and answers.asked[0][0] == "warning" and "not valid JSON" in answers.asked[0][2]
    assert window.session.capture.path.endswith("cameras.json")


def test_cancel_stops_within_half_a_second(window):
    session = window.session
    session.auto_run = False
    assert wait_until(lambda: not session.busy, 60)
    params = session.params("deform")

    # A new value nothing has computed yet: the run really has to work.
    changed = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    field_name = next(n for n, v in changed.items() if isinstance(v, float) and not isinstance(v, bool))
    session.set_params("deform", dataclasses.replace(params, **{field_name: changed[field_name] * 1.01 + 1e-3}))
    finished = Recorder(session.run_finished)
    session.run("deform")
    assert wait_until(lambda: session.running_node == "deform", 60)
    wait_until(lambda: False, 0.3)  # well inside the stage
    session.cancel()
    assert wait_until(lambda: finished.calls, 5)
    shown = time.monotonic() - session.cancel_requested_at
    stopped = session.stopped_at - session.cancel_requested_at
    finished.close()
    report("cancel", stopped_ms=round(stopped * 1000), shown_ms=round(shown * 1000),
           engine_restarts=window.session.runner.restarts)
    assert finished.calls[0][0] == "cancelled"
    assert stopped <= 0.5  # the work stopped (cooperatively, or the engine was restarted)
    assert shown <= 1.0  # and the window said so
    session.set_params("deform", params)
    session.auto_run = True
