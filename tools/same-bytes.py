#!/usr/bin/env python3
"""Same seed, same bytes? ``tools/same-bytes.py [CAMERAS_JSON] [--runs N] [--seed S]``.

Runs ``hairstudio reconstruct`` at ``preview`` N times in fresh processes, alternating
``OMP_NUM_THREADS`` / ``NUMBA_NUM_THREADS`` 1 and 2 (and, with ``--parallel``, two runs at
once, for a loaded machine), and prints how many runs gave each ``hair.data`` digest with
the orient stage's ``samples`` and ``spacing_mm`` (which tell a different remesh/atlas).
Exit status 1 when the runs differ.
"""

import argparse
import collections
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one_run(cameras: str, seed: int, threads: str, out: Path) -> tuple:
    env = dict(os.environ, OMP_NUM_THREADS=threads, NUMBA_NUM_THREADS=threads)
    subprocess.run([sys.executable, "-m", "hairstudio.cli", "reconstruct", cameras, "-o", str(out),
                    "--preset", "preview", "--seed", str(seed), "--quiet"], env=env, check=True)
    report = json.loads((out / "report.json").read_text())
    digest = hashlib.md5((out / "hair.data").read_bytes()).hexdigest()
    return digest, report["orient"]["samples"], report["orient"]["spacing_mm"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cameras", nargs="?", default=str(ROOT / "resources" / "sample" / "cameras.json"))
    parser.add_argument("--runs", type=int, default=6)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--parallel", action="store_true", help="two runs at a time")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="same-bytes-") as folder:
        jobs = [(args.cameras, args.seed, "1" if k % 2 == 0 else "2", Path(folder) / f"run{k}")
                for k in range(args.runs)]
        with ThreadPoolExecutor(2 if args.parallel else 1) as pool:
            results = list(pool.map(lambda job: one_run(*job), jobs))
    tally = collections.Counter(results)
    for (digest, samples, spacing), count in tally.most_common():
        print(f"{count} run(s): hair.data md5 {digest}, orient samples {samples}, spacing {spacing} mm")
    return 0 if len(tally) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
