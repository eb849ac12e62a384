"""File > New from photos...: pick one to four photos, confirm their views, write a project.

The photos are read and their views guessed at once (:func:`hairstudio.photos.project.
guess_views`); the dialog shows each as a thumbnail with its view in a list the user can
change, the hair length, and the project folder. On OK the cameras and masks are guessed,
the folder written (:func:`~hairstudio.photos.project.write_project`) and opened; the window
then shows the masks in pink and, with the Camera tool, the reference head in yellow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PyQt6.QtCore import Qt
from PyQt6.QtGui import QImage, QPixmap
from PyQt6.QtWidgets import (QApplication, QComboBox, QDialog, QDialogButtonBox, QFileDialog,
                             QFormLayout, QGridLayout, QHBoxLayout, QLabel, QLineEdit,
                             QPushButton, QVBoxLayout, QWidget)

from hairstudio.core.errors import InputError

THUMBNAIL = 180
PHOTO_FILTER = "Photos (*.jpg *.jpeg *.png *.webp *.tif *.tiff);;All files (*)"


def thumbnail(rgb: np.ndarray, size: int = THUMBNAIL) -> QPixmap:
    """A QPixmap of an RGB photo, its longest side ``size`` pixels."""
    rgb = np.ascontiguousarray(rgb)
    height, width = rgb.shape[:2]
    image = QImage(rgb.data, width, height, 3 * width, QImage.Format.Format_RGB888).copy()
    return QPixmap.fromImage(image).scaled(size, size, Qt.AspectRatioMode.KeepAspectRatio,
                                           Qt.TransformationMode.SmoothTransformation)


def default_folder(first_photo) -> Path:
    """``<photo's folder>/<photo's name>-hairstudio``, numbered while it exists."""
    first_photo = Path(first_photo)
    folder = first_photo.with_name(f"{first_photo.stem}-hairstudio")
    number = 2
    while folder.exists():
        folder = first_photo.with_name(f"{first_photo.stem}-hairstudio-{number}")
        number += 1
    return folder


class NewProjectDialog(QDialog):
    """Thumbnails of the photos with their views, the hair length and the project folder.

    Parameters
    ----------
    photos : list of PhotoGuess
        With their views guessed (:func:`~hairstudio.photos.project.guess_views`).
    parent : QWidget, optional
    """

    def __init__(self, photos, parent=None):
        super().__init__(parent)
        from hairstudio.photos.mask_guess import HAIR_REACH
        from hairstudio.photos.views import VIEW_NAMES

        self.photos = photos
        self.setWindowTitle("New project from photos")
        layout = QVBoxLayout(self)
        grid = QGridLayout()
        self.view_boxes = []
        for column, photo in enumerate(photos):
            picture = QLabel()
            picture.setPixmap(thumbnail(photo.rgb))
            picture.setAlignment(Qt.AlignmentFlag.AlignCenter)
            picture.setToolTip(str(photo.path))
            grid.addWidget(picture, 0, column)
            grid.addWidget(QLabel(photo.path.name), 1, column, Qt.AlignmentFlag.AlignCenter)
            box = QComboBox()
            box.addItems(list(VIEW_NAMES))
            box.setCurrentText(photo.view)
            box.setToolTip(f"Which side of the head this photo shows (guessed from the "
                           f"{photo.view_source})")
            box.currentTextChanged.connect(lambda _text: self._check())
            grid.addWidget(box, 2, column)
            self.view_boxes.append(box)
        layout.addLayout(grid)
        form = QFormLayout()
        self.hair_length_box = QComboBox()
        self.hair_length_box.addItems(list(HAIR_REACH))
        self.hair_length_box.setCurrentText("medium")
        self.hair_length_box.setToolTip("How far the hair may reach from the scalp: short 10 cm, "
                                        "medium 25 cm, long 50 cm")
        form.addRow("Hair length:", self.hair_length_box)
        folder_row = QWidget()
        row = QHBoxLayout(folder_row)
        row.setContentsMargins(0, 0, 0, 0)
        self.folder_edit = QLineEdit(str(default_folder(photos[0].path)))
        browse = QPushButton("Browse...")
        browse.clicked.connect(self._browse)
        row.addWidget(self.folder_edit)
        row.addWidget(browse)
        form.addRow("Project folder:", folder_row)
        layout.addLayout(form)
        self.problem = QLabel()
        self.problem.setStyleSheet("color: #e06c75")
        layout.addWidget(self.problem)
        self.buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok
                                        | QDialogButtonBox.StandardButton.Cancel)
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        layout.addWidget(self.buttons)
        self._check()

    def views(self) -> list[str]:
        """The chosen view of each photo."""
        return [box.currentText() for box in self.view_boxes]

    def hair_length(self) -> str:
        return self.hair_length_box.currentText()

    def folder(self) -> Path:
        return Path(self.folder_edit.text()).expanduser()

    def _check(self) -> None:
        views = self.views()
        twice = sorted({v for v in views if views.count(v) > 1})
        self.problem.setText(f"Two photos show the {twice[0]} view: change one." if twice else "")
        self.buttons.button(QDialogButtonBox.StandardButton.Ok).setEnabled(not twice)

    def _browse(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Project folder", str(self.folder().parent))
        if folder:
            self.folder_edit.setText(str(Path(folder) / self.folder().name))


def start(window, paths=None) -> NewProjectDialog | None:
    """Ask for photos (unless given), guess their views and open the dialog (not modal).

    Returns
    -------
    NewProjectDialog or None
        None when no photo was chosen or they could not be read (the user was told why).
    """
    from hairstudio.photos.project import guess_views

    if paths is None:
        paths, _ = QFileDialog.getOpenFileNames(window, "Photos of the hair (one to four)", "",
                                                PHOTO_FILTER)
        if not paths:
            return None
    QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
    try:
        photos = guess_views(paths)
    except InputError as error:
        QApplication.restoreOverrideCursor()
        window.ask("warning", "Cannot use these photos", str(error))
        return None
    QApplication.restoreOverrideCursor()
    dialog = NewProjectDialog(photos, window)
    dialog.accepted.connect(lambda: finish(window, dialog))
    dialog.open()
    return dialog


def finish(window, dialog: NewProjectDialog) -> bool:
    """Guess the cameras and masks with the dialog's choices, write the project, open it."""
    from hairstudio.gui import files
    from hairstudio.photos.project import complete_guesses, write_project

    for photo, view in zip(dialog.photos, dialog.views()):
        if view != photo.view:
            photo.view, photo.view_source = view, "given"
    QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
    try:
        complete_guesses(dialog.photos, dialog.hair_length())
        cameras_json = write_project(dialog.photos, dialog.folder())
    except InputError as error:
        QApplication.restoreOverrideCursor()
        window.ask("warning", "Cannot create the project", str(error))
        return False
    QApplication.restoreOverrideCursor()
    for warning in dict.fromkeys(w for photo in dialog.photos for w in photo.warnings):
        window.append_log(warning, "warning")
    if not files.open_path(window, cameras_json):
        return False
    window.tool_actions["camera"].setChecked(True)  # the reference head's outline in yellow
    window.show_message(f"New project in {cameras_json.parent}: check the masks (pink) and "
                        "the head (yellow), fix them with the brushes and the Camera tool")
    return True
