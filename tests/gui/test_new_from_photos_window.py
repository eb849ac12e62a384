"""File > New from photos...: the dialog of thumbnails and views, then the new project open."""

import json
import shutil

import pytest

from guitools import Answers, close_window, needs_display, open_window, wait_for_engine, wait_until
from hairstudio.gui import new_project_dialog
from hairstudio.resources import sample_dir

pytestmark = needs_display


def test_new_from_photos_opens_the_guessed_project(small_sample, runner, tmp_path):
    photos = []
    for index, view in enumerate(("front", "back")):
        photos.append(tmp_path / f"photo{index}.png")
        shutil.copy(sample_dir() / f"{view}.png", photos[-1])
    answers = Answers()
    window = open_window(small_sample / "cameras.json", runner, answers)
    try:
        wait_for_engine(window)
        assert window.new_action.shortcut().toString() == "Ctrl+N"
        dialog = new_project_dialog.start(window, [str(p) for p in photos])
        assert dialog is not None and dialog.isVisible()
        assert dialog.views() == ["front", "back"]  # guessed from the photos
        ok = dialog.buttons.button(dialog.buttons.StandardButton.Ok)
        dialog.view_boxes[1].setCurrentText("front")  # the same view twice: OK is refused
        assert not ok.isEnabled() and "front" in dialog.problem.text()
        dialog.view_boxes[1].setCurrentText("back")
        assert ok.isEnabled()
        dialog.hair_length_box.setCurrentText("long")
        dialog.folder_edit.setText(str(tmp_path / "project"))
        ok.click()
        cameras_json = tmp_path / "project" / "cameras.json"
        assert wait_until(lambda: window.session.capture.path == str(cameras_json), 60), answers.asked
        assert window.session.view_names == ["front", "back"]
        assert window.tool == "camera"  # the reference head's outline shown
        assert str(cameras_json) in window.state.recent()
        assert json.loads(cameras_json.read_text())["views"][0]["mask"] == "front_mask.png"
        wait_for_engine(window)
    finally:
        close_window(window)


def test_unreadable_photo_is_a_message_not_a_dialog(small_sample, runner, tmp_path):
    (tmp_path / "notes.jpg").write_text("no photo")
    answers = Answers()
    window = open_window(small_sample / "cameras.json", runner, answers)
    try:
        assert new_project_dialog.start(window, [str(tmp_path / "notes.jpg")]) is None
        assert answers.asked and "notes.jpg" in answers.asked[-1][2]
    finally:
        close_window(window)
