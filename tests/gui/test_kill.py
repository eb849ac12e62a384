"""kill -9: the window's process after edits, the worker process in the middle of the
synthesis, a process in the middle of saving. Nothing the user did is lost."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from guitools import Recorder, needs_display, report, wait_until

pytestmark = needs_display
TARGET = Path(__file__).with_name("kill_target.py")


def _start(*args):
    return subprocess.Popen([sys.executable, str(TARGET), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))


def _line(process, prefix: str, timeout: float) -> str:
    """The first stdout line starting with ``prefix`` (fails after ``timeout`` seconds)."""
    import selectors

    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if selector.select(timeout=1.0):
            line = process.stdout.readline()
            if line.startswith(prefix):
                return line[len(prefix):].strip()
            if not line and process.poll() is not None:
                break
    process.kill()
    raise AssertionError(f"no {prefix!r} line; stderr:\n{process.stderr.read()[-3000:]}")


def test_a_killed_window_offers_every_edit_back(small_sample, tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    # Only the debounced autosave after an edit can have saved them: the interval is an hour.
    (state / "settings.json").write_text(json.dumps({"autosave_seconds": 3600}))
    window = _start("edit", state, small_sample / "cameras.json")
    seconds, _, edited = _line(window, "AUTOSAVED ", 240).partition(" ")
    window.send_signal(signal.SIGKILL)
    window.wait(10)
    assert (state / "autosave.hairstudio").is_file()
    restored = _start("restore", state)
    document = json.loads(_line(restored, "RESTORED ", 240))
    restored.wait(30)
    report("kill-window", autosave_after_edit_s=float(seconds))
    assert float(seconds) <= 2.0  # autosaved within 2 s of the last edit
    assert document["offered"]
    edited = json.loads(edited)
    assert document["params"] == edited  # every edit is back: stroke, camera fit, parameter
    assert edited["segment"]["strokes"] and edited["cameras"]["adjustments"]
    assert not (state / "autosave.hairstudio").exists()  # the restored window closed cleanly


def test_the_window_resumes_after_its_worker_is_killed_mid_synthesis(window):
    session = window.session
    session.auto_run = False
    assert wait_until(lambda: not session.busy, 120)
    params = session.params("synthesize")
    # A value nothing has computed yet: the synthesis really has to run.
    session.set_params("synthesize", dataclasses.replace(
        params, max_rotation_degrees=params.max_rotation_degrees * 0.987 + 0.0013))
    finished = Recorder(session.run_finished)
    restarts = session.runner.restarts
    try:
        session.run("synthesize")
        assert wait_until(lambda: session.running_node == "synthesize", 300), "no synthesis"
        wait_until(lambda: False, 0.5)
        process = session.runner.client._process
        os.kill(process.pid, signal.SIGKILL)
        killed_at = time.monotonic()
        assert wait_until(lambda: finished.calls, 300), "the run did not end"
        assert finished.calls[0][0] == "finished"
        assert session.state("synthesize").status == "done"
        assert session.runner.client._process.pid != process.pid
        report("kill-worker", resumed_in_s=round(time.monotonic() - killed_at, 1),
               engine_restarts=session.runner.restarts - restarts)
    finally:
        finished.close()
        session.set_params("synthesize", params)
        session.auto_run = True


SAVER = r"""
import sys, itertools
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.project_file import write_project
capture = read_cameras(sys.argv[1])
print("SAVING", flush=True)
for k in itertools.count():
    write_project(sys.argv[2], capture, "preview", {}, extras={"version": k % 2, "pad": "x" * (k % 2) * 200000})
"""


def test_a_kill_during_save_leaves_the_old_or_the_new_project(small_sample, tmp_path):
    from hairstudio.io.project_file import read_project

    target = tmp_path / "work.hairstudio"
    kills, seen = 12, set()
    for k in range(kills):
        saver = subprocess.Popen([sys.executable, "-c", SAVER, str(small_sample / "cameras.json"),
                                  str(target)], stdout=subprocess.PIPE, text=True)
        assert saver.stdout.readline().startswith("SAVING")
        time.sleep(0.05 + 0.37 * ((k * 7) % 11) / 11)  # somewhere inside a save
        saver.send_signal(signal.SIGKILL)
        saver.wait(10)
        if not target.exists():
            continue  # killed before the first save ended
        project = read_project(target, tmp_path / f"open-{k}")  # a whole zip, never a broken one
        assert project.extras["version"] in (0, 1)
        assert len(project.extras["pad"]) == 200000 * project.extras["version"]
        seen.add(project.extras["version"])
    report("kill-save", kills=kills, versions_seen=sorted(seen))
    assert target.exists()
