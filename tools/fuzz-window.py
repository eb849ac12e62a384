#!/usr/bin/env python3
"""Fuzz the window longer than the suite does: ``tools/fuzz-window.py [--actions N] [--seeds S ...]``.

Runs ``tests/gui/test_fuzz.py`` (pytest-qt under the virtual display pytest-xvfb starts) with
the given seeds, ``N`` actions each (default: 4 seeds x 250 = 1,000 actions at ``preview`` on
the small sample), and prints the actions run, the failures (each names its seed, action
and what broke), the event loop's worst answer and the engine restarts. Writes the numbers
to ``out/fuzz-window.json``. Exit status 0 when nothing broke.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actions", type=int, default=250, help="actions per seed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103, 104])
    parser.add_argument("-o", "--output", default=str(ROOT / "out" / "fuzz-window.json"))
    args = parser.parse_args()
    handle, report_path = tempfile.mkstemp(suffix=".json")
    os.close(handle)
    env = dict(os.environ, HAIRSTUDIO_FUZZ_ACTIONS=str(args.actions),
               HAIRSTUDIO_FUZZ_SEEDS=",".join(map(str, args.seeds)),
               HAIRSTUDIO_GUI_REPORT=report_path)
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             str(ROOT / "tests" / "gui" / "test_fuzz.py")], cwd=ROOT, env=env,
                            capture_output=True, text=True)
    seconds = time.monotonic() - started
    try:
        runs = json.loads(Path(report_path).read_text() or "{}")
    except ValueError:
        runs = {}
    failures = [line for line in result.stdout.splitlines() if "FuzzFailure" in line or
                line.startswith("FAILED")]
    summary = {"seeds": args.seeds, "actions_per_seed": args.actions,
               "actions_run": sum(r["actions"] for r in runs.values()),
               "seeds_passed": len(runs), "failures": failures,
               "latency_max_s": max((r["latency_max_s"] for r in runs.values()), default=None),
               "engine_restarts": sum(r["engine_restarts"] for r in runs.values()),
               "seconds": round(seconds, 1), "load_per_core": round(os.getloadavg()[0] / (os.cpu_count() or 1), 2),
               "runs": runs}
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=1))
    if result.returncode != 0:
        print(result.stdout[-6000:], file=sys.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
