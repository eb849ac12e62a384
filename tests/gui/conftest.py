"""GUI test fixtures: a display (pytest-xvfb), the themed app, one engine, one window.

pytest-xvfb starts a virtual X server and sets DISPLAY; Qt must then use its ``xcb``
platform, because pyvistaqt's QtInteractor cannot draw with ``offscreen``. The window's
files (recent list, autosave) go to a temporary state folder, never the user's.
"""

import os
import tempfile

import pytest

from guitools import close_window, open_window, wait_until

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


@pytest.fixture(scope="session")
def runner(app):
    """The engine process every GUI test shares (it starts in a few seconds)."""
    from hairstudio.gui.runner import Runner

    runner = Runner.shared()
    yield runner
    Runner.close_shared()


@pytest.fixture(scope="module")
def window(small_sample, runner):
    """A window on the small sample, its engine ready and the first stages run."""
    window = open_window(small_sample / "cameras.json", runner)
    assert wait_until(lambda: window.session.is_ready and not window.session.busy, 120), \
        "the engine did not start"
    yield window
    close_window(window)
