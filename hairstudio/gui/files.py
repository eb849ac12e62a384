"""The window's files: open, save, export, screenshots, autosave, and closing a session.

A user's mistake (a file that is not a camera file or a project, a folder that cannot be
written) is shown in a message box, never as a traceback.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from PyQt6.QtCore import QThread, Qt, pyqtSignal
from PyQt6.QtGui import QPainter
from PyQt6.QtWidgets import QApplication, QFileDialog

from hairstudio.core.errors import InputError, InputWarning
from hairstudio.io.project_file import SUFFIX


def load_session(path, runner, cache=None, **kwargs):
    """A session for a project or cameras.json; raises InputError.

    The warnings about implausible input (:class:`~hairstudio.core.errors.InputWarning`)
    are kept in the session's ``input_warnings`` for the window's log.
    """
    from hairstudio.gui.session import Session

    QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", InputWarning)
            session = Session.open(path, runner=runner, cache=cache, **kwargs)
    finally:
        QApplication.restoreOverrideCursor()
    session.input_warnings = [str(w.message) for w in caught if issubclass(w.category, InputWarning)]
    return session


def open_path(window, path) -> bool:
    """Replace the window's session by the one in ``path``; False (after saying why) on error."""
    if not confirm_discard(window):
        return False
    try:
        session = load_session(path, window.session.runner, window.session.pipeline.cache)
    except InputError as error:
        window.ask("warning", "Cannot open", str(error))
        return False
    window.set_session(session)
    window.remember_recent(path)
    window.show_message(f"Opened {path}")
    return True


def open_dialog(window) -> None:
    path, _ = QFileDialog.getOpenFileName(window, "Open a project or cameras.json", "",
                                          f"hairstudio projects (*{SUFFIX});;Camera files (*.json);;All files (*)")
    if path:
        open_path(window, path)


def save(window, ask: bool = False, path=None) -> bool:
    """Save the project (asking where when it has no file yet or ``ask``)."""
    session = window.session
    if path is None:
        path = session.project_path
        if ask or path is None:
            path, _ = QFileDialog.getSaveFileName(window, "Save the project", "untitled" + SUFFIX,
                                                  f"hairstudio projects (*{SUFFIX})")
            if not path:
                return False
            if not path.endswith(SUFFIX):
                path += SUFFIX
    try:
        session.save(path)
    except InputError as error:
        window.ask("warning", "Cannot save", str(error))
        return False
    session.project_path = str(path)
    window.undo_stack.setClean()
    window.remember_recent(path)
    window._update_title()
    window.show_message(f"Saved {path}")
    return True


def save_strokes_beside(window) -> bool:
    """Write the strokes as ``strokes.json`` next to the capture's ``cameras.json`` (for the
    command line's ``reconstruct``)."""
    from hairstudio.io.project_file import strokes_of
    from hairstudio.io.strokes_file import FILE_NAME, write_strokes

    session = window.session
    if session.project_path is not None or not session.capture.path:
        window.ask("info", "No cameras.json", "This session was opened from a project; "
                   "Export writes strokes.json with the results instead.")
        return False
    path = Path(session.capture.path).parent / FILE_NAME
    try:
        write_strokes(path, strokes_of(session.params("segment").strokes,
                                       session.direction_strokes()))
    except InputError as error:
        window.ask("warning", "Cannot save the strokes", str(error))
        return False
    window.show_message(f"Saved {path}")
    return True


def autosave(window) -> None:
    """Save a copy for crash recovery when something changed since the last one."""
    session = window.session
    if session.edits == window._autosaved_edits:
        return
    try:
        window.state.folder.mkdir(parents=True, exist_ok=True)
        session.save(window.state.autosave_path)
        window.state.claim_autosave()
        window._autosaved_edits = session.edits
    except (InputError, OSError) as error:
        window.append_log(f"autosave failed: {error}", "warning")


def confirm_discard(window) -> bool:
    """True when the current work may be dropped (saved, or the user says so)."""
    if window.undo_stack.isClean():
        return True
    answer = window.ask("question", "Unsaved changes",
                        "The project has unsaved changes. Save them?", ("Save", "Discard", "Cancel"))
    if answer == "Save":
        return save(window)
    return answer == "Discard"


def close_session(window, session) -> None:
    """Stop a session's work and unhook it from the runner and the widgets."""
    if session.busy:
        session.cancel()
    forget = getattr(session.runner, "forget", None)
    if forget is not None:
        forget(session)
    for name in ("params_changed", "states_changed", "result_ready", "preview", "log",
                 "selection_changed", "picked", "cameras_changed", "run_started",
                 "run_finished", "ready"):
        getattr(session, name).disconnect()
    if getattr(window, "viewport", None) is not None:
        window.viewport.close()


class _Task(QThread):
    """A function run off the GUI thread; ``finished_with(result, error)``."""

    finished_with = pyqtSignal(object, object)

    def __init__(self, function, parent=None):
        super().__init__(parent)
        self.function = function

    def run(self) -> None:
        try:
            self.finished_with.emit(self.function(), None)
        except InputError as error:
            self.finished_with.emit(None, error)
        except OSError as error:
            self.finished_with.emit(None, InputError(None, str(error)))


def export(window, folder, done=None) -> None:
    """Write every output into ``folder`` in the background; ``done(report, error)`` after."""
    session = window.session
    missing = [n for n in session.nodes if session.result(n) is None]
    if missing:
        window.ask("warning", "Not ready to export",
                   "Export needs every stage up to date. Press Run all (F5) first; "
                   f"these are not: {', '.join(missing)}.")
        if done is not None:
            done(None, InputError(None, "not up to date"))
        return
    window.show_message(f"Exporting to {folder} ...")

    def exported(report):
        window.show_message(f"Exported {report['strands']} strands to {folder}")
        window.append_log(f"exported to {folder}")

    _in_background(window, "_export_task", lambda: session.export(folder), "Export failed",
                   exported, done)


def _in_background(window, name: str, function, failed: str, succeeded, done=None) -> None:
    """``function()`` off the GUI thread, its task kept as ``window.<name>`` meanwhile; then
    ``succeeded(result)`` or a warning titled ``failed``, and ``done(result, error)``."""
    task = _Task(function, window)

    def finished(result, error):
        if error is not None:
            window.ask("warning", failed, str(error))
        else:
            succeeded(result)
        setattr(window, name, None)
        if done is not None:
            done(result, error)

    task.finished_with.connect(finished)
    setattr(window, name, task)
    task.start()


def export_dialog(window) -> None:
    folder = QFileDialog.getExistingDirectory(window, "Export into a folder")
    if folder:
        export(window, folder)


def window_image(window):
    """A QImage of the whole window, the 3D view drawn in (a GL widget may grab blank)."""
    image = window.grab().toImage()
    viewport = window.viewport.plotter
    shot = window.viewport.screenshot()
    from hairstudio.gui.photo_view import qimage

    painter = QPainter(image)
    origin = viewport.mapTo(window, viewport.rect().topLeft())
    painter.drawImage(viewport.rect().translated(origin), qimage(shot))
    painter.end()
    return image


def screenshot_dialog(window, viewport_only: bool = False, path=None) -> bool:
    if path is None:
        path, _ = QFileDialog.getSaveFileName(window, "Save a picture", "hairstudio.png",
                                              "PNG images (*.png)")
        if not path:
            return False
    if viewport_only:
        from hairstudio.gui.photo_view import qimage

        image = qimage(window.viewport.screenshot())
    else:
        image = window_image(window)
    if not image.save(str(path)):
        window.ask("warning", "Cannot save the picture", f"{path}: could not write the file")
        return False
    window.show_message(f"Saved {path}")
    return True


def turntable_dialog(window, path=None, done=None, frames: int = 36) -> None:
    """View > Save turntable: the shown strands around the head as a GIF or MP4 of
    ``frames`` frames, written in the background as ``hairstudio render --turntable``
    writes it; ``done(path, error)`` after."""
    from hairstudio.pictures import write_turntable

    strands, colors = window.viewport.shown_strands()
    if strands is None or not len(strands):
        window.ask("warning", "No strands to turn",
                   "Select a stage with strands (guides, grow, refine, constrain, color) "
                   "that is up to date first.")
        return
    if path is None:
        path, _ = QFileDialog.getSaveFileName(window, "Save a turntable", "turntable.gif",
                                              "Animated GIF (*.gif);;MP4 movie (*.mp4)")
        if not path:
            return
    head = window.session.head
    window.show_message(f"Rendering the turntable into {path} ...")
    _in_background(window, "_turntable_task",
                   lambda: write_turntable(path, strands, colors, head.occluder, frames,
                                           frame_mesh=head.mesh),
                   "Cannot save the turntable", lambda written: window.show_message(f"Saved {written}"),
                   done)
