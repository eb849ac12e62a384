#!/usr/bin/env python3
"""The README's window picture: ``tools/window-screenshot.py [-o docs/window.png] [--preset P]``.

Opens the window on the bundled sample (run it under a display, e.g. ``xvfb-run -a``), runs
the whole pipeline, selects the last stage (the strands in their own colour, lit as hair),
turns the 3D view to the standard three-quarter view and saves a picture of the window
(File > Save screenshot's), then a close-up of the 3D view beside it (``*-3d.png``).
Settings and autosave go to a temporary folder, never the user's.
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "window.png"))
    parser.add_argument("--preset", default="preview")
    args = parser.parse_args()
    os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
    from PyQt6.QtCore import QEventLoop

    from hairstudio.gui import app, files
    from hairstudio.gui.runner import Runner
    from hairstudio.gui.state import AppState
    from hairstudio.resources import sample_cameras

    qt = app.application()

    def wait(condition, seconds):
        end = time.monotonic() + seconds
        while not condition() and time.monotonic() < end:
            qt.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, 50)
            time.sleep(0.01)  # processEvents returns at once when nothing is pending
        return condition()

    state = AppState(tempfile.mkdtemp(prefix="hairstudio-shot-"))
    window = app.create_window(sample_cameras(), preset=args.preset, state=state,
                               ask=lambda *a, **k: "OK", runner=Runner.shared())
    window.show()
    try:
        if not wait(lambda: window.session.is_ready and not window.session.busy, 300):
            print("the engine did not start", file=sys.stderr)
            return 1
        started = time.monotonic()
        window.session.run()
        if not wait(lambda: not window.session.busy, 1200):
            print("the run did not finish", file=sys.stderr)
            return 1
        print(f"pipeline in {time.monotonic() - started:.1f} s")
        window.session.select(window.session.nodes[-1])
        window.viewport.reset_view()
        wait(lambda: not window.photos.pending, 30)
        wait(lambda: False, 1.0)
        output = Path(args.output)
        files.screenshot_dialog(window, path=output)
        files.screenshot_dialog(window, viewport_only=True,
                                path=output.with_name(output.stem + "-3d.png"))
        print(f"wrote {output}")
    finally:
        window.undo_stack.setClean()
        window.close()
        wait(lambda: False, 0.5)
        Runner.close_shared()
    return 0


if __name__ == "__main__":
    sys.exit(main())
