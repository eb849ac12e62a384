"""The main window: photos, 3D view, pipeline panel, camera panel, log and history.

It builds the widgets around one :class:`~hairstudio.gui.session.Session`, turns the
widgets' gestures into undoable edits on a QUndoStack, and links the views (choosing a photo
turns the 3D camera, a pick in 3D marks every photo). Files (open, save, export, autosave)
are in :mod:`hairstudio.gui.files`; menus and shortcuts in :mod:`hairstudio.gui.actions`.
"""

from __future__ import annotations

from PyQt6.QtCore import QTimer, Qt
from PyQt6.QtGui import QUndoStack
from PyQt6.QtWidgets import (QDockWidget, QLabel, QMainWindow, QMessageBox, QPlainTextEdit,
                             QProgressBar, QSplitter, QUndoView)

from hairstudio.gui import actions, files
from hairstudio.gui.camera_panel import CameraPanel
from hairstudio.gui.commands import push_params
from hairstudio.gui.photo_grid import PhotoGrid
from hairstudio.gui.pipeline_panel import PipelinePanel
from hairstudio.gui.state import AppState
from hairstudio.gui.viewport import Viewport

#: Seconds after an edit lands until it is autosaved (edits in between go with it).
AUTOSAVE_AFTER_EDIT = 1.0

class MainWindow(QMainWindow):
    """The hairstudio window around a session.

    Parameters
    ----------
    session : Session
    state : AppState, optional
        Recent files, settings and autosave (default: the user's state folder).
    ask : callable, optional
        ``ask(kind, title, text, buttons) -> button``; default a QMessageBox (tests answer).
    autosave_seconds : float, optional
        Seconds between autosaves; default the ``autosave_seconds`` setting of ``state``
        (:meth:`AppState.autosave_seconds`, 60). Besides, an edit is autosaved
        :data:`AUTOSAVE_AFTER_EDIT` seconds after it lands (later edits in that time go
        with it).
    """

    def __init__(self, session, state: AppState | None = None, ask=None,
                 autosave_seconds: float | None = None):
        super().__init__()
        self.state = state if state is not None else AppState()
        self.ask = ask or _message_box
        self.undo_stack = QUndoStack(self)
        self.session = None
        self.tool = "navigate"
        self.setWindowTitle("hairstudio")
        # Closed means deleted, in the event loop: left to Python's garbage collector, the
        # GL widget's teardown would call back into half-collected Python objects.
        self.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        self.resize(1600, 980)
        self.setDockOptions(QMainWindow.DockOption.AnimatedDocks | QMainWindow.DockOption.AllowTabbedDocks)
        self._docks()
        self._status_bar()
        actions.install(self)
        if autosave_seconds is None:
            autosave_seconds = self.state.autosave_seconds()
        self.autosave = QTimer(self)
        self.autosave.setInterval(int(autosave_seconds * 1000))
        self.autosave.timeout.connect(lambda: files.autosave(self))
        self.autosave.start()
        self.autosave_soon = QTimer(self)  # the debounced autosave after an edit
        self.autosave_soon.setSingleShot(True)
        self.autosave_soon.setInterval(int(AUTOSAVE_AFTER_EDIT * 1000))
        self.autosave_soon.timeout.connect(lambda: files.autosave(self))
        self._autosaved_edits = 0
        self.undo_stack.cleanChanged.connect(lambda clean: self._update_title())
        self.set_session(session)
        self.state.claim_autosave()

    # --- layout ------------------------------------------------------------------------
    def _docks(self) -> None:
        self.pipeline_dock = QDockWidget("Pipeline", self)
        self.pipeline_dock.setObjectName("pipeline")
        self.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, self.pipeline_dock)
        self.camera_dock = QDockWidget("Camera", self)
        self.camera_dock.setObjectName("camera")
        self.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, self.camera_dock)
        self.tabifyDockWidget(self.pipeline_dock, self.camera_dock)
        self.pipeline_dock.raise_()
        self.log = QPlainTextEdit()
        self.log.setReadOnly(True)
        self.log.setMaximumBlockCount(5000)
        self.log_dock = QDockWidget("Log", self)
        self.log_dock.setObjectName("log")
        self.log_dock.setWidget(self.log)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.log_dock)
        self.history = QUndoView(self.undo_stack)
        self.history.setEmptyLabel("(opened)")
        self.history_dock = QDockWidget("History", self)
        self.history_dock.setObjectName("history")
        self.history_dock.setWidget(self.history)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.history_dock)
        self.tabifyDockWidget(self.log_dock, self.history_dock)
        self.log_dock.raise_()
        self.resizeDocks([self.pipeline_dock], [380], Qt.Orientation.Horizontal)
        self.resizeDocks([self.log_dock], [150], Qt.Orientation.Vertical)

    def _status_bar(self) -> None:
        self.message = QLabel("Ready")
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setFixedWidth(240)
        self.progress.setTextVisible(False)
        self.statusBar().addWidget(self.message, 1)
        self.statusBar().addPermanentWidget(self.progress)
        self._progress_timer = QTimer(self)
        self._progress_timer.setSingleShot(True)
        self._progress_timer.setInterval(80)
        self._progress_timer.timeout.connect(self._update_progress)

    # --- the session -------------------------------------------------------------------
    def set_session(self, session) -> None:
        """Show ``session`` (replacing the current one and its history)."""
        old = self.session
        if old is not None:
            files.close_session(self, old)
            for widget in (self.pipeline, self.camera_panel):
                widget.deleteLater()
        self.session = session
        self.undo_stack.clear()
        self.viewport = Viewport(session, hair_shading=self.state.hair_shading())
        self.viewport.turntable_finished.connect(self._turntable_stopped)
        self.photos = PhotoGrid(session)
        splitter = QSplitter(Qt.Orientation.Horizontal)
        splitter.addWidget(self.viewport)
        splitter.addWidget(self.photos)
        splitter.setSizes([700, 620])
        self.setCentralWidget(splitter)
        self.pipeline = PipelinePanel(session)
        self.pipeline_dock.setWidget(self.pipeline)
        self.camera_panel = CameraPanel(session)
        self.camera_dock.setWidget(self.camera_panel)
        self.pipeline.form.edited.connect(self.edit_params)
        self.camera_panel.adjusted.connect(self.edit_adjustment)
        self.photos.view_chosen.connect(self.choose_view)
        for view in self.photos.views().values():
            view.stroke_finished.connect(self.add_segment_stroke)
            view.direction_finished.connect(self.add_direction_stroke)
            view.adjustment_dragged.connect(session.preview_adjustment)
            view.adjustment_finished.connect(self.edit_adjustment)
        self.viewport.point_picked.connect(session.pick)
        session.log.connect(self.append_log)
        session.states_changed.connect(self._schedule_progress)
        session.run_finished.connect(self._run_finished)
        session.params_changed.connect(lambda node: actions.sync_preset(self))
        session.params_changed.connect(self._edit_landed)
        session.result_ready.connect(self._check_masks)
        session.ready.connect(lambda: self.show_message(
            "Ready. Check the masks, fit the cameras (C), then Run all (F5). "
            "New here? Help > Getting started (F1)."))
        self.set_tool(self.tool)
        self.choose_view(session.view_names[0], turn_3d=False)
        self._autosaved_edits = session.edits
        self._update_title()
        actions.update_recent(self)
        for text in getattr(session, "input_warnings", ()):
            self.append_log(text, "warning")

    # --- edits (each one undoable) -------------------------------------------------------
    def remember_recent(self, path) -> None:
        """Put ``path`` first in File > Open recent."""
        self.state.add_recent(path)
        actions.update_recent(self)

    def edit_params(self, node: str, params, text: str, merge_key=None) -> None:
        push_params(self.undo_stack, self.session, node, params, text, merge_key)

    def add_segment_stroke(self, view: str, kind: str, points) -> None:
        params = self.session.with_segment_stroke(view, kind, points)
        label = "hair" if kind == "hair" else "not-hair"
        self.edit_params("segment", params, f"{label} stroke on {view}")

    def add_direction_stroke(self, view: str, points) -> None:
        if not self.session.supports_direction_strokes:
            self.show_message("This version's orient stage does not take direction strokes yet")
            return
        self.edit_params("orient", self.session.with_direction_stroke(view, points),
                         f"direction stroke on {view}")

    def edit_adjustment(self, adjustment, merge_key=None) -> None:
        self.session.preview_adjustment(None, adjustment.view)
        params = self.session.with_adjustment(adjustment)
        if not push_params(self.undo_stack, self.session, "cameras", params,
                           f"camera of {adjustment.view}", merge_key):
            self.session.cameras_changed.emit()

    def _check_masks(self, node: str) -> None:
        """Say so when the masks cannot come from one shape (paper Fig. 9), once per G_DEF."""
        if node != "deform" or self.session.result("deform") is None:
            return
        key = self.session.keys()["deform"]
        if key == getattr(self, "_masks_checked", None):
            return
        self._masks_checked = key
        consistency = self.session.mask_consistency()
        if consistency is not None and not consistency["consistent"]:
            self.append_log(consistency["message"], "warning")

    def _edit_landed(self, node: str) -> None:
        if self.autosave.isActive() and not self.autosave_soon.isActive():
            self.autosave_soon.start()

    # --- linked views --------------------------------------------------------------------
    def choose_view(self, name: str, turn_3d: bool = True) -> None:
        """Make a photo the active one: the camera panel edits it, the 3D view looks from it."""
        self.photos.set_active(name)
        self.camera_panel.set_view(name)
        if turn_3d:
            self.viewport.look_from(self.session.cameras()[name])

    def set_tool(self, tool: str) -> None:
        if self.tool == "camera" and tool != "camera":
            self.pipeline_dock.raise_()
        self.tool = tool
        self.photos.set_tool(tool)
        for name, action in getattr(self, "tool_actions", {}).items():
            action.setChecked(name == tool)
        if tool == "camera":
            self.camera_dock.raise_()
        elif tool in ("hair", "not_hair"):
            self.session.select("segment")
        elif tool == "direction":
            self.session.select("orient")
        self.show_message(actions.TOOL_TIPS[tool])

    # --- status --------------------------------------------------------------------------
    def set_hair_shading(self, on: bool) -> None:
        """View > Hair shading: strands lit as hair, or flat per-strand shades; remembered."""
        self.state.update(hair_shading=bool(on))
        self.viewport.set_hair_shading(bool(on))

    def set_turntable(self, on: bool) -> None:
        """View > Turntable: turn the 3D view once around the head, or stop."""
        if on and not self.viewport.turntable_running:
            self.viewport.start_turntable()
        elif not on:
            self.viewport.stop_turntable()

    def _turntable_stopped(self) -> None:
        action = getattr(self, "turntable_action", None)
        if action is not None and action.isChecked():
            action.blockSignals(True)
            action.setChecked(False)
            action.blockSignals(False)

    def show_message(self, text: str) -> None:
        self.message.setText(text)

    def append_log(self, text: str, level: str = "info") -> None:
        prefix = {"error": "ERROR  ", "warning": "warning  ", "detail": ""}.get(level, "")
        self.log.appendPlainText(prefix + text)
        if level in ("info", "error", "warning"):
            self.show_message(text.splitlines()[0])
        if level == "error":
            self.log_dock.raise_()

    def _schedule_progress(self) -> None:
        if not self._progress_timer.isActive():
            self._progress_timer.start()

    def _update_progress(self) -> None:
        session = self.session
        self.progress.setValue(int(1000 * session.run_fraction()))
        node = session.running_node
        if node is not None:
            state = session.state(node)
            self.show_message(f"{node}: {state.message}" if state.message else f"{node} running")

    def _run_finished(self, status: str, seconds: float) -> None:
        self.progress.setValue(1000)
        if status == "finished":
            self.show_message(f"Done in {seconds:.1f} s. Select a stage to inspect it; "
                              "File > Export writes the strands.")

    def _update_title(self) -> None:
        session = self.session
        name = session.project_path or session.capture.path or "untitled"
        star = "" if self.undo_stack.isClean() else " *"
        self.setWindowTitle(f"{name}{star} - hairstudio ({session.preset})")

    def closeEvent(self, event) -> None:  # noqa: N802
        if not files.confirm_discard(self):
            event.ignore()
            return
        files.close_session(self, self.session)
        self.autosave.stop()
        self.autosave_soon.stop()
        self.state.release_autosave()
        super().closeEvent(event)


def _message_box(kind: str, title: str, text: str, buttons=("OK",)):
    """Ask with a QMessageBox; returns the chosen button's text."""
    box = QMessageBox()
    box.setIcon({"warning": QMessageBox.Icon.Warning, "question": QMessageBox.Icon.Question}
                .get(kind, QMessageBox.Icon.Information))
    box.setWindowTitle(title)
    box.setText(text)
    made = {box.addButton(label, QMessageBox.ButtonRole.AcceptRole if i == 0 else
                          QMessageBox.ButtonRole.RejectRole): label for i, label in enumerate(buttons)}
    box.exec()
    return made.get(box.clickedButton(), buttons[-1])
