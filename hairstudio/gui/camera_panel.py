"""The camera tool's panel: the active photo's view direction and in-plane fit (Fig. 2).

Sliders move, scale and rotate the reference head's silhouette over the photo and turn the
view direction; the cameras update live while a slider moves, and releasing it makes one
undoable edit.
"""

from __future__ import annotations

import dataclasses
import itertools

from PyQt6.QtCore import Qt, pyqtSignal
from PyQt6.QtWidgets import (QFormLayout, QHBoxLayout, QLabel, QPushButton, QSlider, QVBoxLayout,
                             QWidget)

from hairstudio.stages.inputs.cameras import CameraAdjustment

#: field -> (label, minimum, maximum, slider steps per unit, tooltip)
SLIDERS = {
    "yaw_degrees": ("View direction", -30.0, 30.0, 10, "Turn the view direction about the "
                    "vertical axis, degrees (the photo was taken a little to one side)"),
    "shift_u": ("Move right", -200.0, 200.0, 1, "Move the head's silhouette right, pixels"),
    "shift_v": ("Move down", -200.0, 200.0, 1, "Move the head's silhouette down, pixels"),
    "scale": ("Scale", 0.7, 1.4, 1000, "Scale the head's silhouette about the photo's centre"),
    "rotation_degrees": ("Rotate", -30.0, 30.0, 10, "Rotate the head's silhouette "
                         "counter-clockwise, degrees"),
}
_GESTURES = itertools.count(1)


class CameraPanel(QWidget):
    """Sliders for one view's :class:`CameraAdjustment`.

    Signals
    -------
    adjusted(adjustment, merge_key)
        An edit to push (a finished slider drag or a keyboard step).
    """

    adjusted = pyqtSignal(object, object)

    def __init__(self, session, parent=None):
        super().__init__(parent)
        self.session = session
        self.view: str | None = None
        self.sliders: dict[str, QSlider] = {}
        self.values: dict[str, QLabel] = {}
        self._gesture = None
        layout = QVBoxLayout(self)
        self.title = QLabel()
        self.title.setObjectName("title")
        help_text = QLabel("Fit the yellow outline of the reference head to the person's head "
                           "in the photo: drag on the photo to move it, Shift+drag (or "
                           "right-drag) to rotate, the wheel to scale; or use the sliders.")
        help_text.setWordWrap(True)
        help_text.setObjectName("muted")
        layout.addWidget(self.title)
        layout.addWidget(help_text)
        form = QFormLayout()
        for name, (label, low, high, steps, tip) in SLIDERS.items():
            slider = QSlider(Qt.Orientation.Horizontal)
            slider.setRange(int(round(low * steps)), int(round(high * steps)))
            slider.setToolTip(tip)
            slider.valueChanged.connect(lambda _v, n=name: self._changed(n))
            slider.sliderReleased.connect(self._released)
            value = QLabel()
            value.setMinimumWidth(52)
            row = QHBoxLayout()
            row.addWidget(slider, 1)
            row.addWidget(value)
            caption = QLabel(label)
            caption.setToolTip(tip)
            form.addRow(caption, row)
            self.sliders[name], self.values[name] = slider, value
        layout.addLayout(form)
        self.reset = QPushButton("Reset this view")
        self.reset.setToolTip("Back to the camera of cameras.json (undoable)")
        self.reset.clicked.connect(lambda: self.view and self.adjusted.emit(
            CameraAdjustment(self.view), None))
        layout.addWidget(self.reset)
        layout.addStretch(1)
        session.cameras_changed.connect(self.update_values)
        self.set_view(session.view_names[0])

    def set_view(self, name: str) -> None:
        self.view = name
        camera = self.session.capture.view(name).camera
        d = camera.direction
        self.title.setText(f"Camera of '{name}'  (looks along {d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f})")
        self.update_values()

    def update_values(self) -> None:
        if self.view is None:
            return
        adjustment = self.session.adjustment(self.view)
        for name, slider in self.sliders.items():
            value = getattr(adjustment, name)
            steps = SLIDERS[name][3]
            slider.blockSignals(True)
            slider.setValue(int(round(value * steps)))
            slider.blockSignals(False)
            self.values[name].setText(f"{value:.3g}" if name == "scale" else f"{value:.1f}")

    def current(self) -> CameraAdjustment:
        values = {name: slider.value() / SLIDERS[name][3] for name, slider in self.sliders.items()}
        return dataclasses.replace(self.session.adjustment(self.view), **values)

    def _changed(self, name: str) -> None:
        adjustment = self.current()
        if any(slider.isSliderDown() for slider in self.sliders.values()):
            self.session.preview_adjustment(adjustment)  # live, no edit yet
        else:  # keyboard or a click on the groove: one edit per gesture
            self.adjusted.emit(adjustment, ("camera-keys", self.view, name))

    def _released(self) -> None:
        adjustment = self.current()
        self.session.preview_adjustment(None, self.view)
        self.adjusted.emit(adjustment, None)
