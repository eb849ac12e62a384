"""Starting the window: the commands, the crash-recovery offer, shortcuts and presets."""

import os

import pytest
from PyQt6.QtCore import Qt
from PyQt6.QtWidgets import QApplication

from guitools import Answers, close_window, needs_display, wait_until
from hairstudio.cli import main
from hairstudio.gui import files
from hairstudio.gui.app import choose_start, create_window
from hairstudio.gui.main_window import MainWindow
from hairstudio.gui.state import AppState

pytestmark = needs_display


def test_demo_opens_the_window_on_the_sample(app, runner, monkeypatch):
    seen = []

    def exec_once():
        windows = [w for w in QApplication.topLevelWidgets() if isinstance(w, MainWindow) and w.isVisible()]
        seen.extend(windows)
        for window in windows:
            close_window(window)
        return 0

    monkeypatch.setattr(app, "exec", exec_once)
    assert main(["demo"]) == 0
    assert len(seen) == 1
    window = seen[0]
    assert window.session.capture.path.endswith(os.path.join("sample", "cameras.json"))
    assert window.session.preset == "preview"


def test_demo_without_a_display_runs_headless(monkeypatch, tmp_path):
    import hairstudio.cli as cli

    calls = []
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(cli, "_run_reconstruct", lambda cameras, out, args: calls.append((out, args.preset)) or 0)
    assert main(["demo"]) == 0
    assert calls == [("out/demo", "full")]
    assert main(["gui"]) == 2  # the window itself needs a display: one line, status 2


def test_a_crashed_session_is_offered_back(small_sample, runner, tmp_path):
    state = AppState(tmp_path / "state")
    window = create_window(small_sample / "cameras.json", state=state, ask=Answers(), runner=runner)
    window.show()
    # The first window of a test run may be the one whose engine builds the database.
    assert wait_until(lambda: window.session.is_ready, 120)
    window.session.auto_run = False
    window.add_segment_stroke("left", "hair", [(50.0, 60.0), (55.0, 64.0)])
    files.autosave(window)
    assert state.autosave_path.is_file()
    (state.folder / "autosave.lock").write_text(str(2**22 + 4321))  # its process died
    window.autosave.stop()  # the "crashed" window must not clean up after itself
    window.state = AppState(tmp_path / "elsewhere")
    close_window(window)
    answers = Answers("Restore")
    assert choose_start(state, answers) == str(state.autosave_path)
    assert answers.asked[0][1] == "Restore unsaved work?"
    restored = create_window(None, state=state, ask=answers, runner=runner)
    try:
        strokes = restored.session.params("segment").strokes
        assert strokes == (("left", "hair", ((50.0, 60.0), (55.0, 64.0))),)
        assert restored.session.project_path is None  # Save asks where
    finally:
        close_window(restored)
    assert not state.autosave_path.exists()  # a clean exit leaves nothing to restore


def test_shortcuts_undo_redo_and_the_preset(window, qtbot):
    session = window.session
    session.auto_run = False
    window.add_segment_stroke("right", "not_hair", [(5.0, 5.0)])
    assert len(session.params("segment").strokes) == 1
    window.windowHandle().requestActivate()  # shortcuts go to the active window
    qtbot.waitUntil(window.isActiveWindow, timeout=5000)
    qtbot.keyClick(window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert session.params("segment").strokes == ()
    qtbot.keyClick(window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    assert len(session.params("segment").strokes) == 1
    window.undo_stack.undo()
    window.preset_box.setCurrentText("full")
    assert session.preset == "full" and session.params("grow").strand_count == 30_000
    window.undo_stack.undo()
    assert session.preset == "preview" and window.preset_box.currentText() == "preview"
    assert window.history.stack() is window.undo_stack
    session.auto_run = True


def test_tools_have_shortcuts_and_tips(window):
    for name, action in window.tool_actions.items():
        assert action.shortcut().toString() and action.toolTip()
    window.tool_actions["camera"].trigger()
    assert window.tool == "camera"
    window.tool_actions["navigate"].trigger()
    assert window.tool == "navigate"


def test_strokes_saved_beside_cameras_json_reopen(small_sample, runner, tmp_path):
    import shutil

    folder = tmp_path / "capture"
    shutil.copytree(small_sample, folder)
    window = create_window(folder / "cameras.json", state=AppState(tmp_path / "s"), ask=Answers(),
                           runner=runner)
    try:
        window.session.auto_run = False
        window.add_segment_stroke("front", "not_hair", [(3.0, 4.0), (9.0, 4.0)])
        window.add_direction_stroke("back", [(100.0, 100.0), (102.0, 140.0)])
        assert files.save_strokes_beside(window)
        assert (folder / "strokes.json").is_file()
    finally:
        close_window(window)
    again = create_window(folder / "cameras.json", state=AppState(tmp_path / "s"), ask=Answers(),
                          runner=runner)
    try:
        assert again.session.params("segment").strokes == (("front", "not_hair", ((3.0, 4.0), (9.0, 4.0))),)
        assert again.session.direction_strokes() == (("back", ((100.0, 100.0), (102.0, 140.0))),)
    finally:
        close_window(again)
