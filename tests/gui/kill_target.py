"""A window in its own process, for the kill -9 tests (``test_kill.py`` starts it).

``python kill_target.py edit STATE_DIR CAMERAS_JSON``: opens the window, makes edits (a
stroke, a camera fit, a parameter), waits until the debounced autosave has them, prints
``AUTOSAVED <seconds from the last edit> <params as JSON>`` and keeps the event loop going
until it is killed.

``python kill_target.py restore STATE_DIR``: starts the window as a user would (no file
named), accepts the offered recovery, prints ``RESTORED <params as JSON>`` and closes.
"""

import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from guitools import Answers, wait_until  # noqa: E402


def params_document(session) -> dict:
    from hairstudio.io.project_file import encode_params

    return {node: encode_params(params) for node, params in session.all_params().items()}


def edit(state_dir: str, cameras: str) -> None:
    from hairstudio.gui.app import create_window
    from hairstudio.gui.state import AppState
    from hairstudio.stages.inputs.cameras import CameraAdjustment

    state = AppState(state_dir)
    window = create_window(cameras, preset="preview", state=state, ask=Answers())
    window.show()
    session = window.session
    assert wait_until(lambda: session.is_ready, 120), "the engine did not start"
    session.auto_run = False
    window.add_segment_stroke("front", "not_hair", [(20.0, 30.0), (60.0, 34.0), (90.0, 40.0)])
    window.edit_adjustment(CameraAdjustment("left", shift_u=4.5, shift_v=-2.0, scale=1.02,
                                            rotation_degrees=1.5))
    params = session.params("grow")
    import dataclasses

    window.edit_params("grow", dataclasses.replace(params, strand_count=params.strand_count + 123),
                       "grow: strand count")
    edited_at = time.monotonic()
    assert wait_until(lambda: window._autosaved_edits == session.edits, 30), "no autosave"
    print("AUTOSAVED", round(time.monotonic() - edited_at, 3), json.dumps(params_document(session)),
          flush=True)
    wait_until(lambda: False, 3600)


def restore(state_dir: str) -> None:
    from hairstudio.gui.app import create_window
    from hairstudio.gui.state import AppState

    answers = Answers("Restore")
    window = create_window(None, preset=None, state=AppState(state_dir), ask=answers)
    offered = any(title == "Restore unsaved work?" for _, title, _ in answers.asked)
    print("RESTORED", json.dumps({"offered": offered, "params": params_document(window.session)}),
          flush=True)
    window.undo_stack.setClean()
    window.close()
    wait_until(lambda: False, 0.2)


if __name__ == "__main__":
    from hairstudio.gui.app import application

    app = application()  # kept: a collected QApplication takes the widgets with it
    if sys.argv[1] == "edit":
        edit(sys.argv[2], sys.argv[3])
    else:
        restore(sys.argv[2])
    from hairstudio.gui.runner import Runner

    Runner.close_shared()
