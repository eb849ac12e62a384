"""A window fuzzer: random but valid user actions on the window, with a fixed seed.

:class:`WindowFuzzer` performs actions through the window's widgets (mouse strokes on the
photos, camera drags, rotations and wheel steps, slider gestures, parameter edits up to
each field's limits, run / run to here / cancel, undo and redo bursts, preset switches,
save / open / reopen, export, view switches, selecting stages while they run) and after
each one checks that

- no exception escaped into Qt (``sys.excepthook``) and Qt printed no warning about a
  deleted object,
- the event loop answers within :data:`MAX_LATENCY` seconds,
- the model is consistent: every node's state is one of its states, and the undo stack
  reproduces the params: undoing every step and redoing it again gives the same params.

``tests/gui/test_fuzz.py`` runs it in the suite (3 seeds x 150 actions);
``tools/fuzz-window.py`` runs it longer and reports the numbers.
"""

from __future__ import annotations

import dataclasses
import random
import sys
import time
from pathlib import Path

from PyQt6.QtCore import QPoint, QPointF, Qt, QTimer, qInstallMessageHandler
from PyQt6.QtGui import QWheelEvent
from PyQt6.QtWidgets import (QApplication, QCheckBox, QComboBox, QDoubleSpinBox, QLineEdit,
                             QPushButton, QSpinBox)

from guitools import wait_until
from hairstudio.gui import files
from hairstudio.gui.node_state import NodeState

#: Longest the event loop may take to answer after an action, seconds.
MAX_LATENCY = 1.0
#: The states a node may be in.
STATES = {"starting", "running", "done", "failed", "queued", "stale"}
#: Qt messages that mean a use of a deleted object.
DELETED = ("deleted", "destroyed", "dangling", "QObject::", "already been deleted")


class FuzzFailure(AssertionError):
    """An action broke a promise; the message names the seed, the action and what broke."""


class WindowFuzzer:
    """Random valid actions on ``window`` (a MainWindow at ``preview``).

    Parameters
    ----------
    window : MainWindow
    seed : int
    folder : pathlib.Path
        Where projects and exports are written.
    qtbot : pytestqt.qtbot.QtBot
    """

    def __init__(self, window, seed: int, folder: Path, qtbot):
        self.window, self.seed, self.folder, self.qtbot = window, seed, Path(folder), qtbot
        self.random = random.Random(seed)
        self.log: list[str] = []
        self.counts: dict[str, int] = {}
        self.latencies: list[float] = []
        self.errors: list[str] = []
        self.qt_warnings: list[str] = []
        self.saved: list[Path] = []
        self.actions = [
            (6, self.stroke), (3, self.camera_drag), (2, self.camera_wheel), (2, self.camera_slider),
            (5, self.edit_param), (2, self.run_all), (2, self.run_to_here), (2, self.cancel),
            (3, self.undo_redo_burst), (1, self.switch_preset), (1, self.save),
            (1, self.open_saved), (1, self.export), (3, self.switch_view), (3, self.select_stage),
            (1, self.toggle_auto_run), (1, self.hair_view),
        ]

    # --- driving ---------------------------------------------------------------------
    def run(self, count: int) -> dict:
        """Perform ``count`` actions; raises FuzzFailure at the first broken promise."""
        previous_hook = sys.excepthook
        sys.excepthook = self._excepthook
        previous_handler = qInstallMessageHandler(self._qt_message)
        try:
            weights = [w for w, _ in self.actions]
            for index in range(count):
                action = self.random.choices([a for _, a in self.actions], weights)[0]
                name = action.__name__
                self.counts[name] = self.counts.get(name, 0) + 1
                self.log.append(f"{index}: {name}")
                action()
                self._settle(self.random.choice((0.0, 0.02, 0.05, 0.15, 0.4)))
                self.check(index, name)
            self._finish()
            self.check(count, "finish")
        finally:
            sys.excepthook = previous_hook
            qInstallMessageHandler(previous_handler)
        return {"seed": self.seed, "actions": count, "counts": self.counts,
                "latency_max_s": round(max(self.latencies, default=0.0), 3),
                "engine_restarts": getattr(self.window.session.runner, "restarts", 0)}

    def _excepthook(self, kind, value, trace):
        import traceback

        self.errors.append("".join(traceback.format_exception(kind, value, trace)))

    def _qt_message(self, mode, context, message):
        if any(word in message for word in DELETED):
            self.qt_warnings.append(message)

    def _settle(self, seconds: float) -> None:
        wait_until(lambda: False, seconds)

    def _fail(self, index, name, what: str):
        tail = "\n".join(self.log[-12:])
        raise FuzzFailure(f"seed {self.seed}, action {index} ({name}): {what}\nlast actions:\n{tail}")

    # --- the checks --------------------------------------------------------------------
    def check(self, index: int, name: str) -> None:
        if self.errors:
            self._fail(index, name, "uncaught exception:\n" + self.errors[0])
        if self.qt_warnings:
            self._fail(index, name, "Qt warning about a deleted object: " + self.qt_warnings[0])
        latency = self.latency()
        self.latencies.append(latency)
        if latency > MAX_LATENCY:
            self._fail(index, name, f"the event loop answered after {latency:.2f} s")
        session = self.window.session
        for node in session.nodes:
            state = session.state(node)
            if not isinstance(state, NodeState) or state.status not in STATES:
                self._fail(index, name, f"{node} is in no state of its own: {state!r}")
        if session.busy and session.running_node not in (None, *session.nodes):
            self._fail(index, name, f"running an unknown node {session.running_node!r}")
        if self.random.random() < 0.15:
            self.check_undo_stack(index, name)

    def latency(self) -> float:
        """Seconds until a zero-time timer posted now fires."""
        fired = []
        started = time.perf_counter()
        QTimer.singleShot(0, lambda: fired.append(time.perf_counter()))
        wait_until(lambda: bool(fired), 5 * MAX_LATENCY, step_ms=5)
        return (fired[0] if fired else time.perf_counter()) - started

    def check_undo_stack(self, index: int, name: str) -> None:
        """Undo every step and redo them all: the params must come back exactly."""
        window, session = self.window, self.window.session
        stack = window.undo_stack
        auto, session.auto_run = session.auto_run, False  # replay the params only
        try:
            current, position = session.all_params(), stack.index()
            for step in range(position, 0, -1):
                stack.setIndex(step - 1)
            if stack.index() != 0:
                self._fail(index, name, "the undo stack did not go back to its start")
            stack.setIndex(position)
            if session.all_params() != current:
                changed = [n for n, p in session.all_params().items() if p != current[n]]
                self._fail(index, name, f"undo then redo changed the params of {changed}")
        finally:
            session.auto_run = auto

    # --- actions ---------------------------------------------------------------------
    def _view(self):
        views = self.window.photos.views()
        name = self.random.choice(sorted(views))
        return name, views[name]

    def _points(self, view, count: int, spread: float = 1.1) -> list:
        width, height = view.image_size
        u0, v0 = self.random.uniform(0, width), self.random.uniform(0, height)
        step = min(width, height) / 10
        points = [(u0, v0)]
        for _ in range(count - 1):
            u, v = points[-1]
            points.append((min(max(u + self.random.uniform(-step, step), -0.1 * width), spread * width),
                           min(max(v + self.random.uniform(-step, step), -0.1 * height), spread * height)))
        return points

    def _drag(self, view, points, button=Qt.MouseButton.LeftButton,
              modifier=Qt.KeyboardModifier.NoModifier) -> None:
        target = view.viewport()

        def at(u, v) -> QPoint:
            return view.mapFromScene(QPointF(u, v))

        self.qtbot.mousePress(target, button, modifier, at(*points[0]))
        for point in points[1:]:
            self.qtbot.mouseMove(target, at(*point))
        self.qtbot.mouseRelease(target, button, modifier, at(*points[-1]))

    def stroke(self) -> None:
        tool = self.random.choice(("hair", "not_hair", "direction"))
        self.window.set_tool(tool)
        _, view = self._view()
        self._drag(view, self._points(view, self.random.randint(2, 8)))

    def camera_drag(self) -> None:
        self.window.set_tool("camera")
        _, view = self._view()
        kind = self.random.choice(("move", "rotate", "right"))
        button = Qt.MouseButton.RightButton if kind == "right" else Qt.MouseButton.LeftButton
        modifier = Qt.KeyboardModifier.ShiftModifier if kind == "rotate" else Qt.KeyboardModifier.NoModifier
        width, height = view.image_size
        start = (width / 2 + self.random.uniform(-20, 20), height / 2 + self.random.uniform(-20, 20))
        points = [start] + [(start[0] + self.random.uniform(-15, 15), start[1] + self.random.uniform(-15, 15))
                            for _ in range(self.random.randint(1, 4))]
        self._drag(view, points, button, modifier)

    def camera_wheel(self) -> None:
        self.window.set_tool(self.random.choice(("camera", "camera", "navigate")))
        _, view = self._view()
        target = view.viewport()
        centre = QPointF(target.width() / 2, target.height() / 2)
        for _ in range(self.random.randint(1, 5)):
            steps = self.random.choice((-240, -120, 120, 240))
            event = QWheelEvent(centre, target.mapToGlobal(centre), QPoint(0, 0), QPoint(0, steps),
                                Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier,
                                Qt.ScrollPhase.NoScrollPhase, False)
            QApplication.sendEvent(target, event)

    def camera_slider(self) -> None:
        panel = self.window.camera_panel
        name = self.random.choice(sorted(panel.sliders))
        slider = panel.sliders[name]
        slider.setSliderDown(True)
        for _ in range(self.random.randint(1, 6)):
            slider.setValue(self.random.choice((slider.minimum(), slider.maximum(),
                                                self.random.randint(slider.minimum(), slider.maximum()))))
        slider.setSliderDown(False)
        panel._released()

    def edit_param(self) -> None:
        session = self.window.session
        node = self.random.choice(session.nodes)
        session.select(node)
        form = self.window.pipeline.form
        widgets = [(n, w) for n, w in form.widgets.items() if w.isEnabled()]
        if not widgets:
            return
        name, widget = self.random.choice(widgets)
        if isinstance(widget, (QSpinBox, QDoubleSpinBox)):
            value = widget.value()
            choices = [widget.minimum(), widget.maximum(), 0, value * 2, value / 2 + 1, -value]
            new = self.random.choice(choices)
            widget.setValue(int(new) if isinstance(widget, QSpinBox) else float(new))
        elif isinstance(widget, QCheckBox):
            widget.setChecked(not widget.isChecked())
        elif isinstance(widget, QComboBox):
            widget.setCurrentIndex(self.random.randrange(widget.count()))
        elif isinstance(widget, QLineEdit):
            widget.setText(self.random.choice(("", "1", "3, 2", "x", "1e9", "-4", widget.text())))
            widget.editingFinished.emit()
        else:  # a list of strokes or adjustments: its Clear button
            for button in widget.findChildren(QPushButton):
                button.click()

    def run_all(self) -> None:
        self.window.run_action.trigger()

    def run_to_here(self) -> None:
        session = self.window.session
        session.select(self.random.choice(session.nodes))
        self.window.run_to_action.trigger()

    def cancel(self) -> None:
        self.window.cancel_action.trigger()

    def undo_redo_burst(self) -> None:
        stack = self.window.undo_stack
        for _ in range(self.random.randint(1, 8)):
            if self.random.random() < 0.6:
                stack.undo()
            else:
                stack.redo()

    def switch_preset(self) -> None:
        box = self.window.preset_box
        box.setCurrentText("full")
        self._settle(self.random.choice((0.0, 0.1)))
        if self.random.random() < 0.5:
            self.window.undo_stack.undo()
        else:
            box.setCurrentText("preview")
        if self.window.session.preset != "preview":  # the fuzzing stays at preview
            box.setCurrentText("preview")

    def save(self) -> None:
        path = self.folder / f"fuzz-{self.seed}-{len(self.saved) % 3}.hairstudio"
        if files.save(self.window, path=str(path)):
            self.saved.append(path)

    def open_saved(self) -> None:
        if not self.saved or self.random.random() < 0.3:
            files.open_path(self.window, self.window.session.capture.path
                            if self.window.session.capture.path and
                            not self.window.session.project_path else self.folder / "none.hairstudio")
            return
        files.open_path(self.window, self.random.choice(self.saved))

    def export(self) -> None:
        finished = []
        files.export(self.window, self.folder / f"export-{self.seed}",
                     lambda report, error: finished.append(error))
        wait_until(lambda: bool(finished), 60)

    def switch_view(self) -> None:
        window = self.window
        choice = self.random.randrange(5)
        name = self.random.choice(window.session.view_names)
        if choice == 0:
            window.choose_view(name)
        elif choice == 1:
            window.viewport.reset_view()
        elif choice == 2:
            window.photos.set_visibility(masks=self.random.random() < 0.5,
                                         results=self.random.random() < 0.5)
        elif choice == 3:
            window.viewport.set_head_visible(self.random.random() < 0.5)
        else:
            window.set_tool(self.random.choice(("navigate", "hair", "not_hair", "camera", "direction")))

    def select_stage(self) -> None:
        session = self.window.session
        for _ in range(self.random.randint(1, 3)):
            row = self.random.randrange(len(session.nodes))
            self.window.pipeline.list.setCurrentRow(row)
            self._settle(0.01)

    def toggle_auto_run(self) -> None:
        session = self.window.session
        session.auto_run = not session.auto_run

    def hair_view(self) -> None:
        """View > Hair shading or View > Turntable (on or off), as the keys L and T do."""
        action = self.random.choice((self.window.hair_shading_action, self.window.turntable_action))
        action.trigger()

    def _finish(self) -> None:
        """Stop the work, back to a calm window for the next user of it."""
        session = self.window.session
        session.auto_run = True
        self.window.set_turntable(False)
        if not self.window.hair_shading_action.isChecked():
            self.window.hair_shading_action.trigger()
        if session.preset != "preview":
            self.window.preset_box.setCurrentText("preview")
        session.cancel()
        wait_until(lambda: not session.busy, 30)
        self.window.set_tool("navigate")


def reset_params(window) -> None:
    """Put the window's session back on the preset's params (after fuzzing)."""
    from hairstudio.stages.graph import preset_params

    session = window.session
    session.auto_run = False
    session.set_many_params(preset_params(session.preset))
    window.undo_stack.clear()
    window.undo_stack.setClean()
    session.auto_run = True
    assert dataclasses.asdict(session.params("segment")) == dataclasses.asdict(
        preset_params(session.preset)["segment"])
