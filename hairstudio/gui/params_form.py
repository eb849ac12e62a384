"""The selected stage's parameters as a form, built from its params dataclass.

Widgets follow each field's default's type; tooltips are the fields' docstrings
(:mod:`hairstudio.gui.paramdocs`). A change is reported as ``edited(node, params, text,
merge_key)`` for the window to push as an undoable edit; steps of one spin-box gesture share
a merge key, so they undo as one.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

from PyQt6.QtCore import pyqtSignal
from PyQt6.QtWidgets import (QAbstractSpinBox, QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout,
                             QHBoxLayout, QLabel, QLineEdit, QPushButton, QSpinBox, QVBoxLayout,
                             QWidget)

from hairstudio.gui.paramdocs import field_infos, float_decimals
from hairstudio.gui.node_state import stage_title

_GESTURES = itertools.count(1)
GESTURE_GAP = 0.8


class ParamsForm(QWidget):
    """The params of ``session.selected``, editable."""

    edited = pyqtSignal(str, object, str, object)

    def __init__(self, session, parent=None):
        super().__init__(parent)
        self.session = session
        self.node = None
        self.widgets: dict[str, QWidget] = {}
        self._last_edit = (None, 0.0, 0)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(6, 6, 6, 6)
        self.title = QLabel()
        self.title.setObjectName("title")
        self.subtitle = QLabel()
        self.subtitle.setObjectName("muted")
        self.subtitle.setWordWrap(True)
        self.form = QFormLayout()
        self.form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        layout.addWidget(self.title)
        layout.addWidget(self.subtitle)
        layout.addLayout(self.form)
        layout.addStretch(1)
        session.selection_changed.connect(self.rebuild)
        session.params_changed.connect(self._on_params)
        self.rebuild(session.selected)

    def rebuild(self, node: str) -> None:
        self.node = node
        while self.form.rowCount():
            self.form.removeRow(0)
        self.widgets = {}
        title, section, what = stage_title(node)
        self.title.setText(f"{title}   (paper Sec. {section})" if section else title)
        self.subtitle.setText(what)
        params = self.session.params(node)
        for info in field_infos(type(params)):
            widget = self._widget(info, getattr(params, info.name))
            widget.setToolTip(info.doc)
            label = QLabel(info.label)
            label.setToolTip(info.doc)
            self.form.addRow(label, widget)
            self.widgets[info.name] = widget

    def _widget(self, info, value) -> QWidget:
        name = info.name
        if info.kind == "bool":
            widget = QCheckBox()
            widget.setChecked(bool(value))
            widget.toggled.connect(lambda checked: self._edit(name, bool(checked)))
        elif info.kind in ("int", "float"):
            if info.kind == "int":
                widget = QSpinBox()
                widget.setRange(-10**9, 10**9)
            else:
                widget = QDoubleSpinBox()
                widget.setDecimals(float_decimals(float(info.default or value)))
                widget.setRange(-1e6, 1e6)
            widget.setStepType(QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
            widget.setKeyboardTracking(False)  # typing reports once, on Enter or leaving
            widget.setValue(value)
            widget.valueChanged.connect(lambda v, kind=info.kind: self._edit(
                name, int(v) if kind == "int" else float(v), gesture=True))
        elif info.kind == "choice":
            widget = QComboBox()
            widget.addItems(list(info.choices))
            widget.setCurrentText(str(value))
            widget.currentTextChanged.connect(lambda text: self._edit(name, str(text)))
        elif info.kind == "text":
            widget = QLineEdit(str(value))
            widget.editingFinished.connect(lambda w=widget: self._edit(name, w.text()))
        elif info.kind == "numbers":
            widget = QLineEdit(_numbers_text(value))
            widget.editingFinished.connect(lambda w=widget, d=info.default: self._edit_numbers(
                name, w, d))
        else:
            widget = QWidget()
            row = QHBoxLayout(widget)
            row.setContentsMargins(0, 0, 0, 0)
            widget.count = QLabel(_count_text(value))
            clear = QPushButton("Clear")
            clear.setToolTip(f"Remove every entry of {info.label.lower()} (undoable)")
            clear.clicked.connect(lambda: self._edit(name, ()))
            row.addWidget(widget.count)
            row.addStretch(1)
            row.addWidget(clear)
        return widget

    def _edit_numbers(self, name: str, widget, default) -> None:
        kind = float if any(isinstance(v, float) for v in default) else int
        try:
            value = tuple(kind(part) for part in widget.text().replace(";", ",").split(",")
                          if part.strip())
        except ValueError:
            value = None
        if not value:  # not numbers: show what the params hold
            widget.setText(_numbers_text(getattr(self.session.params(self.node), name)))
            return
        self._edit(name, value)

    def _edit(self, name: str, value, gesture: bool = False) -> None:
        params = self.session.params(self.node)
        if getattr(params, name) == value:
            return
        merge_key = None
        if gesture:
            last_name, last_time, gesture_id = self._last_edit
            now = time.monotonic()
            if last_name != (self.node, name) or now - last_time > GESTURE_GAP:
                gesture_id = next(_GESTURES)
            self._last_edit = ((self.node, name), now, gesture_id)
            merge_key = ("form", self.node, name, gesture_id)
        new = dataclasses.replace(params, **{name: value})
        self.edited.emit(self.node, new, f"{self.node}: {name.replace('_', ' ')} = {_short(value)}",
                         merge_key)

    def _on_params(self, node: str) -> None:
        if node != self.node:
            return
        params = self.session.params(node)
        for name, widget in self.widgets.items():
            value = getattr(params, name)
            widget.blockSignals(True)
            if isinstance(widget, QCheckBox):
                widget.setChecked(bool(value))
            elif isinstance(widget, (QSpinBox, QDoubleSpinBox)):
                widget.setValue(value)
            elif isinstance(widget, QComboBox):
                widget.setCurrentText(str(value))
            elif isinstance(widget, QLineEdit):
                widget.setText(_numbers_text(value) if isinstance(value, tuple) else str(value))
            elif hasattr(widget, "count"):
                widget.count.setText(_count_text(value))
            widget.blockSignals(False)


def _numbers_text(value) -> str:
    return ", ".join(f"{v:g}" for v in value)


def _count_text(value) -> str:
    count = len(value) if isinstance(value, (tuple, list)) else 0
    return "none" if count == 0 else f"{count} entr{'y' if count == 1 else 'ies'}"


def _short(value) -> str:
    if isinstance(value, tuple):
        return _count_text(value)
    return f"{value:g}" if isinstance(value, float) else str(value)
