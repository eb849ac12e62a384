"""Starting the window: ``hairstudio gui [CAMERAS_JSON | PROJECT]`` and ``hairstudio demo``."""

from __future__ import annotations

import sys

from PyQt6.QtWidgets import QApplication

from hairstudio.core.errors import InputError
from hairstudio.core.pipeline import ResultCache
from hairstudio.gui.engine import CACHE_CAPACITY
from hairstudio.gui import files
from hairstudio.gui.main_window import MainWindow, _message_box
from hairstudio.gui.runner import Runner
from hairstudio.gui.state import AppState
from hairstudio.gui.theme import apply_theme
from hairstudio.resources import sample_cameras


def application() -> QApplication:
    """The QApplication, themed (created on first use)."""
    app = QApplication.instance()
    if app is None:
        app = QApplication(sys.argv[:1])
        app.setApplicationName("hairstudio")
        app.setOrganizationName("hairstudio")
    apply_theme(app)
    return app


_CACHE: ResultCache | None = None


def shared_cache() -> ResultCache:
    """One result cache for every window of the process: reopening finds its results."""
    global _CACHE
    if _CACHE is None:
        _CACHE = ResultCache(CACHE_CAPACITY)
    return _CACHE


def choose_start(state: AppState, ask) -> str | None:
    """What to open when no file was named: a crashed session's autosave, else the sample."""
    crashed = state.crashed_autosave()
    if crashed is not None:
        answer = ask("question", "Restore unsaved work?",
                     "hairstudio did not close cleanly last time. Restore the autosaved work?",
                     ("Restore", "Discard"))
        if answer == "Restore":
            return str(crashed)
        state.release_autosave()
    recent = state.recent()
    return recent[0] if recent else str(sample_cameras())


def create_window(path=None, preset: str | None = None, state: AppState | None = None,
                  ask=None, runner=None, **window_options) -> MainWindow:
    """A window on ``path`` (a project or cameras.json; None: see :func:`choose_start`).

    Raises
    ------
    InputError
        When the file cannot be opened.
    """
    application()
    state = state if state is not None else AppState()
    ask = ask or _message_box
    if path is None:
        path = choose_start(state, ask)
    kwargs = {} if preset is None else {"preset": preset}
    session = files.load_session(path, runner or Runner.shared(), shared_cache(), **kwargs)
    if str(path) == str(state.autosave_path):
        session.project_path = None  # restored work is unsaved: Save asks where
    else:
        state.add_recent(path)
    return MainWindow(session, state=state, ask=ask, **window_options)


def run_gui(path=None, preset: str | None = None) -> int:
    """Open the window and run the event loop; returns the exit status."""
    app = application()
    try:
        window = create_window(path, preset)
    except InputError as error:
        _message_box("warning", "Cannot open", str(error))
        print(f"hairstudio: error: {error}", file=sys.stderr)
        return 2
    window.show()
    return app.exec()
