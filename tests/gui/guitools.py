"""Helpers of the GUI tests: waiting on the event loop, answering message boxes, windows."""

import os
import time

import pytest

#: Mark of the modules that open windows (the Qt-free model tests run anywhere).
#: (A string condition: judged at run time, after pytest-xvfb has started its display.)
needs_display = pytest.mark.skipif("not os.environ.get('DISPLAY')",
                                   reason="no display: GUI tests need Xvfb (tools/system-deps.sh)")


def wait_until(condition, timeout: float, step_ms: int = 20) -> bool:
    """Process Qt events until ``condition()`` holds or ``timeout`` seconds pass."""
    from PyQt6.QtCore import QEventLoop
    from PyQt6.QtWidgets import QApplication

    app = QApplication.instance()
    end = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() > end:
            return False
        app.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, step_ms)
        time.sleep(0.002)


class Answers:
    """Stands in for the window's message boxes: records the questions, gives set answers."""

    def __init__(self, answer="Discard"):
        self.asked, self.answer = [], answer

    def __call__(self, kind, title, text, buttons=("OK",)):
        self.asked.append((kind, title, text))
        return self.answer if self.answer in buttons else buttons[-1]



def open_window(path, runner, answers=None, size=(1280, 800), **options):
    from hairstudio.gui.app import create_window
    from hairstudio.gui.state import AppState

    window = create_window(path, preset="preview", state=AppState(), ask=answers or Answers(),
                           runner=runner, **options)
    window.resize(*size)
    window.show()
    return window


def wait_for_engine(window, timeout: float = 120) -> None:
    """Wait until the window's engine is ready and idle; else fail with its state and
    its last log lines."""
    session = window.session
    said = Recorder(session.log)
    try:
        ready = wait_until(lambda: session.is_ready and not session.busy, timeout)
        assert ready, (f"the engine did not start (ready {session.is_ready}, busy "
                       f"{session.busy}, restarts {session.runner.restarts}); it said: "
                       f"{[text for text, *_ in said.calls[-12:]]}")
    finally:
        said.close()


def close_window(window) -> None:
    if getattr(window, "closed_by_test", False):
        return
    window.closed_by_test = True
    window.undo_stack.setClean()
    window.close()
    wait_until(lambda: False, 0.05)


class Recorder:
    """Collects what a session signal emits, until closed."""

    def __init__(self, signal):
        self.signal, self.calls = signal, []
        signal.connect(self)

    def __call__(self, *args):
        self.calls.append(args)

    def close(self):
        self.signal.disconnect(self)


def stage_runs(session, action, timeout: float = 120):
    """(computed, cached) nodes of the run that ``action()`` starts, in order."""
    events = []
    original = session._on_event

    def spy(run_id, event):
        events.append(event)
        original(run_id, event)

    session._on_event = spy
    try:
        action()
        assert wait_until(lambda: not session.busy, timeout), "the run did not end"
    finally:
        session._on_event = original
    done = [e for e in events if e.seconds is not None]
    return [e.node for e in done if not e.cached], [e.node for e in done if e.cached]


def report(name: str, **numbers) -> None:
    """Print measured numbers and keep them in $HAIRSTUDIO_GUI_REPORT (a JSON file) if set."""
    import json

    print(f"{name}: {numbers}")
    path = os.environ.get("HAIRSTUDIO_GUI_REPORT")
    if path:
        try:
            with open(path, encoding="utf-8") as handle:
                document = json.load(handle)
        except (OSError, ValueError):
            document = {}
        document[name] = numbers
        with open(path, "w", encoding="utf-8") as handle:
            json.dump(document, handle, indent=1)
