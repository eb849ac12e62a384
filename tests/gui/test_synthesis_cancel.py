"""Cancel latency during the synthesis: how soon the work stops after Esc, and the window says so.

``HAIRSTUDIO_CANCELS`` cancels (default 4) at spread-out moments of the stage; the numbers
(p95 and worst) are printed and kept in ``$HAIRSTUDIO_GUI_REPORT``.
"""

import dataclasses
import os
import time

import numpy as np

from guitools import Recorder, needs_display, report, wait_until

pytestmark = needs_display
CANCELS = int(os.environ.get("HAIRSTUDIO_CANCELS", "4"))


def test_cancel_during_synthesis_stops_soon(window):
    session = window.session
    session.auto_run = False
    assert wait_until(lambda: not session.busy, 120)
    params = session.params("synthesize")
    stopped, shown = [], []
    try:
        for k in range(CANCELS):
            # A value nothing has computed yet: the synthesis really has to run.
            session.set_params("synthesize", dataclasses.replace(
                params, max_rotation_degrees=params.max_rotation_degrees + 0.01 * (k + 1)))
            finished = Recorder(session.run_finished)
            session.run("synthesize")
            assert wait_until(lambda: session.running_node == "synthesize", 300), "no synthesis"
            wait_until(lambda: False, 0.1 + 1.2 * ((k * 5) % 7) / 7)  # early to late in it
            if session.running_node != "synthesize":
                finished.close()
                continue  # it finished first
            window.cancel_action.trigger()
            assert wait_until(lambda: finished.calls, 10), "the cancel was not honoured"
            finished.close()
            shown.append(time.monotonic() - session.cancel_requested_at)
            stopped.append(session.stopped_at - session.cancel_requested_at)
    finally:
        session.set_params("synthesize", params)
        session.auto_run = True
    stopped_ms, shown_ms = np.array(stopped) * 1000, np.array(shown) * 1000
    report("cancel-synthesis", cancels=len(stopped),
           stopped_p95_ms=round(float(np.percentile(stopped_ms, 95))),
           stopped_max_ms=round(float(stopped_ms.max())),
           shown_p95_ms=round(float(np.percentile(shown_ms, 95))),
           shown_max_ms=round(float(shown_ms.max())), engine_restarts=session.runner.restarts)
    assert len(stopped) >= CANCELS // 2
    assert stopped_ms.max() <= 500 and shown_ms.max() <= 1000
