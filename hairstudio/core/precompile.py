"""Compile the pipeline's numba kernels in a background process on a first run.

A first run with empty caches compiles every kernel where the pipeline first calls it, one
after another, on one core (about 80 s of compiling on this project's 2-core machine), while
the pipeline's own work leaves the other core idle much of the time. So a reconstruction
starts :func:`start_background_compile` first: a second process compiles the kernels that
``kernel_signatures.json`` lists (every kernel the pipeline calls from Python, with the
argument types it calls it with, in the order of first use) into numba's on-disk cache.
When the pipeline reaches a kernel the background process has done, numba loads it from the
cache; one it has not done yet, the pipeline compiles itself, as before. Nothing depends on
the background process finishing, or on the list being complete: it only saves time.

The list is made by ``tools/kernel-signatures.py`` from runs of the bundled sample.
``HAIRSTUDIO_PRECOMPILE=0`` turns the background process off (the test suite does).
"""

from __future__ import annotations

import atexit
import importlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

#: The kernels and their signatures, in order of first use.
SIGNATURES = Path(__file__).with_name("kernel_signatures.json")

#: Environment variable: ``0`` turns the background compile off.
ENV_PRECOMPILE = "HAIRSTUDIO_PRECOMPILE"

#: Niceness of the background process, added to its parent's. Measured on a first run
#: (2 cores, database build included): 0 took 129.6 s, 2 took 124.5 s, 5 took 133.8 s.
NICENESS = int(os.environ.get("HAIRSTUDIO_PRECOMPILE_NICENESS", "2"))

#: Written in numba's cache folder when every listed kernel is compiled there.
DONE_MARKER = "precompiled"

_LAYOUT_DIMS = {"C": lambda n: ", ".join([":"] * (n - 1) + ["::1"]),
                "F": lambda n: ", ".join(["::1"] + [":"] * (n - 1)),
                "A": lambda n: ", ".join([":"] * n)}


#: Prefix of a read-only array's spec (numba's syntax has none; e.g. a head depth shared
#: by the stages, :func:`hairstudio.stages.inputs.projection.occluder_depth`).
READONLY = "readonly "


def type_spec(numba_type) -> str | None:
    """A numba argument type as numba's signature-string syntax (``float64[:, ::1]``),
    a read-only array's with :data:`READONLY` before it.

    Returns None for a type that syntax cannot express (an unaligned array, a literal, a
    tuple): such a signature is left to the pipeline to compile.
    """
    from numba.core import types

    if isinstance(numba_type, types.Array):
        if not numba_type.aligned or numba_type.layout not in _LAYOUT_DIMS:
            return None
        dtype = type_spec(numba_type.dtype)
        if dtype is None:
            return None
        prefix = "" if numba_type.mutable else READONLY
        return f"{prefix}{dtype}[{_LAYOUT_DIMS[numba_type.layout](numba_type.ndim)}]"
    if isinstance(numba_type, types.Boolean):
        return "boolean"
    if isinstance(numba_type, (types.Integer, types.Float)) and not isinstance(numba_type, types.Literal):
        return str(numba_type)
    return None


def signature_spec(argument_types) -> str | None:
    """``(spec, spec, ...)`` of a tuple of argument types, or None if one cannot be written."""
    specs = [type_spec(t) for t in argument_types]
    if any(s is None for s in specs):
        return None
    return "(" + ", ".join(specs) + ("," if len(specs) == 1 else "") + ")"


def parse_signature(spec: str) -> tuple:
    """The argument types of a ``(spec, ...)`` string (numba's own parser, and
    :data:`READONLY` for read-only arrays)."""
    from numba.core import sigutils

    readonly = [part.strip().startswith(READONLY) for part in _top_level_parts(spec.strip()[1:-1])]
    arguments, _ = sigutils.normalize_signature(spec.replace(READONLY, ""))
    return tuple(argument.copy(readonly=True) if flag else argument
                 for argument, flag in zip(arguments, readonly))


def _top_level_parts(text: str) -> list[str]:
    """``text`` split at the commas outside brackets (empty parts dropped)."""
    parts, depth, start = [], 0, 0
    for index, char in enumerate(text):
        depth += char == "["
        depth -= char == "]"
        if char == "," and depth == 0:
            parts.append(text[start:index])
            start = index + 1
    parts.append(text[start:])
    return [part for part in parts if part.strip()]


def read_signatures(path: Path | None = None) -> list[tuple[str, list[str]]]:
    """``[(module:qualname, [signature spec, ...]), ...]`` from the list (default
    :data:`SIGNATURES`), in its order."""
    entries = json.loads(Path(path or SIGNATURES).read_text())["kernels"]
    return [(entry["kernel"], list(entry["signatures"])) for entry in entries]


def resolve(kernel: str):
    """The dispatcher named ``module:qualname``."""
    module, _, name = kernel.partition(":")
    target = importlib.import_module(module)
    for part in name.split("."):
        target = getattr(target, part)
    return target


def compile_listed(entries, log=None) -> tuple[int, int]:
    """Compile (or load from numba's cache) every listed signature.

    A kernel that no longer exists, or a signature it no longer accepts, is skipped: the
    list may lag behind the code.

    Returns
    -------
    (done, skipped) : int, int
        Signatures compiled or found in the cache, and those skipped.
    """
    done = skipped = 0
    started = time.perf_counter()
    for kernel, specs in entries:
        try:
            dispatcher = resolve(kernel)
        except (ImportError, AttributeError) as error:
            skipped += len(specs)
            if log:
                log(f"{kernel}: {error}")
            continue
        for spec in specs:
            try:
                before = time.perf_counter()
                dispatcher.compile(parse_signature(spec))
                done += 1
                if log:
                    log(f"{before - started:6.1f} s  {kernel}: {time.perf_counter() - before:.2f} s")
            except Exception as error:  # noqa: BLE001 - a stale entry must never stop the rest
                skipped += 1
                if log:
                    log(f"{kernel}{spec}: {type(error).__name__}: {str(error).splitlines()[0]}")
    return done, skipped


def _cache_folder() -> Path | None:
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return Path(folder) if folder else None


def is_enabled() -> bool:
    """Whether :func:`start_background_compile` may start a process (``HAIRSTUDIO_PRECOMPILE``)."""
    return os.environ.get(ENV_PRECOMPILE, "1").strip().lower() not in ("0", "false", "no", "off")


_started: list[subprocess.Popen] = []


def start_background_compile() -> subprocess.Popen | None:
    """Start the background compile unless it is off, done, or already running here.

    Returns the process, or None when none was started: disabled, no cache folder of
    hairstudio's own, every kernel already compiled there, no list, or one already started
    by this process. The process is ended when this one exits (what it has compiled by then
    stays cached); another process's background compile is left alone (a lock in the cache
    folder lets only one run at a time).
    """
    folder = _cache_folder()
    if not is_enabled() or folder is None or not SIGNATURES.is_file():
        return None
    if (folder / DONE_MARKER).exists() or any(p.poll() is None for p in _started):
        return None
    process = subprocess.Popen([sys.executable, "-m", "hairstudio.core.precompile"],
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, env=os.environ.copy())
    _started.append(process)
    if len(_started) == 1:
        atexit.register(stop_background_compile)
    return process


def stop_background_compile(timeout: float = 2.0) -> None:
    """End the background compiles this process started (they stop between kernels or now)."""
    for process in _started:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()


def main() -> int:
    """Compile the listed kernels into numba's cache folder, once at a time per folder."""
    import fcntl

    folder = _cache_folder()
    if folder is None:
        return 0
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "precompile.lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return 0  # another process compiles into this folder
        if (folder / DONE_MARKER).exists():
            return 0
        # Beside a reconstruction (and a database build) it is the lesser job.
        try:
            os.nice(NICENESS)
        except OSError:
            pass
        with open(folder / "precompile.log", "w") as log:
            def write(line):
                log.write(line + "\n")
                log.flush()

            done, skipped = compile_listed(read_signatures(), log=write)
        (folder / DONE_MARKER).write_text(f"{done} compiled, {skipped} skipped\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
