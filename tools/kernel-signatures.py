#!/usr/bin/env python3
"""Write hairstudio/core/kernel_signatures.json: the kernels a reconstruction calls from
Python, with their argument types, in the order of first use.

Usage: .venv/bin/python tools/kernel-signatures.py [--presets full preview] [--out FILE]

Runs the bundled sample (``hairstudio.reconstruction.reconstruct``) at each preset in one
process, the database build included when it is not cached, and records each numba
dispatcher's first compile from a Python call (numba's ``_compile_for_args``: a kernel that
only other kernels call is compiled inside them and is not listed). Rerun it after changing
a kernel's arguments; ``hairstudio.core.precompile`` skips stale entries, so a list that
lags only costs time on a first run.
"""

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["full", "preview"])
    parser.add_argument("--out", default=str(REPO / "hairstudio" / "core" / "kernel_signatures.json"))
    args = parser.parse_args()
    os.environ["HAIRSTUDIO_PRECOMPILE"] = "0"
    sys.path.insert(0, str(REPO))
    import hairstudio  # noqa: F401 - sets numba's cache folder before numba is imported

    from numba.core.dispatcher import Dispatcher

    from hairstudio.core.precompile import signature_spec
    from hairstudio.reconstruction import reconstruct
    from hairstudio.resources import sample_cameras

    order: dict[str, list[str]] = {}
    original = Dispatcher._compile_for_args

    def recording(self, *call_args, **kws):
        before = set(self.overloads)
        result = original(self, *call_args, **kws)
        key = f"{self.py_func.__module__}:{self.py_func.__qualname__}"
        for argument_types in self.overloads:
            if argument_types not in before:
                spec = signature_spec(argument_types)
                if spec is not None and spec not in order.setdefault(key, []):
                    order[key].append(spec)
        return result

    Dispatcher._compile_for_args = recording
    with tempfile.TemporaryDirectory() as out:
        for preset in args.presets:
            reconstruct(sample_cameras(), Path(out) / preset, preset=preset)
    Dispatcher._compile_for_args = original
    kernels = [{"kernel": key, "signatures": specs} for key, specs in order.items() if specs]
    Path(args.out).write_text(json.dumps({
        "about": "numba kernels a reconstruction calls from Python, in order of first use "
                 "(tools/kernel-signatures.py; read by hairstudio/core/precompile.py)",
        "presets": args.presets, "kernels": kernels}, indent=1) + "\n")
    print(f"{len(kernels)} kernels, {sum(len(k['signatures']) for k in kernels)} signatures -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
