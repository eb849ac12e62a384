"""GUI test fixtures: a display (pytest-xvfb), the themed app, one engine, one window.

pytest-xvfb starts a virtual X server and sets DISPLAY; Qt must then use its ``xcb``
platform, because pyvistaqt's QtInteractor cannot draw with ``offscreen``. The window's
files (recent list, autosave) go to a temporary state folder, never the user's.
"""

import os
import tempfile

import pytest

from guitools import close_window, open_window, wait_for_engine

os.environ["HAIRSTUDIO_STATE"] = tempfile.mkdtemp(prefix="hairstudio-test-state-")
# The fuzzing sets parameters to the limits of their fields: a 10^9-strand count must fail
# its stage (MemoryError), not take the shared machine's memory.
os.environ.setdefault("HAIRSTUDIO_WORKER_MEMORY_GB", "6")


@pytest.hookimpl(trylast=True)
def pytest_configure(config):
    # After pytest-xvfb has set DISPLAY: draw through it, not offscreen.
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen" and os.environ.get("DISPLAY"):
        os.environ["QT_QPA_PLATFORM"] = "xcb"


@pytest.fixture(scope="session")
def app(qapp):
    from hairstudio.gui.theme import apply_theme

    apply_theme(qapp)
    return qapp


@pytest.fixture(scope="session", autouse=True)
def _shared_runner_closed():
    """Whatever opened the process's shared engine (the demo does), it is closed at the end."""
    yield
    from hairstudio.gui.runner import Runner

    Runner.close_shared()


@pytest.fixture(scope="module")
def runner(app):
    """The engine process of one test module's windows (it starts in a few seconds).

    One per module, not one for the whole run: in two whole-suite runs (session 9's CI and
    one in session 10, both on a loaded machine) every window after the fuzzing and the
    kill tests waited in vain for a shared engine ("the engine did not start"), and one
    stuck engine failed every module after it. Not yet explained; see the window
    fixture's message, which carries the engine's last words.
    """
    from hairstudio.gui.runner import Runner

    runner = Runner()
    yield runner
    runner.close()


@pytest.fixture(scope="module")
def window(small_sample, runner):
    """A window on the small sample, its engine ready and the first stages run."""
    window = open_window(small_sample / "cameras.json", runner)
    wait_for_engine(window)
    yield window
    close_window(window)
