"""hairstudio: strand-level 3D hair from two to four photos (Zhang et al. 2017)."""

__version__ = "0.1.0"

import os as _os

# OpenMP first: it allows numba kernels from several threads (the GUI's worker and the
# main thread), and it avoids numba's warning about an old TBB on Debian.
_os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")
# Idle OpenMP workers sleep instead of spinning: a spinning pool next to a busy core (the
# GUI's event loop, a second kernel, another program) made each numba kernel launch ~100x
# slower (78 ms instead of 0.75 ms per launch on a loaded 2-core machine).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _no_huge_pages_for_arrays() -> None:
    """Stop numpy asking the kernel for 2 MB pages for its large arrays, unless the user
    chose (``NUMPY_MADVISE_HUGEPAGE``).

    numpy advises huge pages for every array of 4 MB or more; the kernel then zeroes a
    fresh 2 MB page at the first touch of each, and the pipeline's many short-lived
    arrays of tens of megabytes are fresh memory every time. On the 2-core virtual
    machines this project is measured on, that zeroing was a third of the CPU time:
    the sample at ``full`` 61.2 / 63.3 s -> 40.2 / 44.3 s (kernel time 22-25 -> 5-6.5 s),
    ``preview`` 7.3 / 6.8 -> 6.2 / 6.4 s (session 18, alternating in one hour).
    """
    if "NUMPY_MADVISE_HUGEPAGE" in _os.environ:
        return
    _os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"  # numpy imported later, and subprocesses
    import importlib
    import sys

    if "numpy" not in sys.modules:
        return
    # numpy was imported before hairstudio and has read the variable: its private switch
    # (numpy 2 and 1.x spell the module differently). Only a speed-up: never fail for it.
    for module in ("numpy._core.multiarray", "numpy.core.multiarray"):
        try:
            switch = getattr(importlib.import_module(module), "_set_madvise_hugepage")
        except (ImportError, AttributeError):
            continue
        switch(False)
        return


_no_huge_pages_for_arrays()


def _numba_cache_dir(package, cache_root) -> str:
    """A numba cache folder per version of the package's jitted sources.

    numba invalidates a cached kernel only when its own file changes, never when a jitted
    function it calls from another file does: after an upgrade or an edit, a kernel could
    run with an old copy of its callee and give different bytes for the same seed. Keying
    the folder by the contents of every file that uses numba rules that out; old folders
    are pruned (the newest eight stay).

    Parameters
    ----------
    package : pathlib.Path
        The package's folder, whose ``*.py`` files are hashed.
    cache_root : pathlib.Path
        Where the ``numba-<hash>`` folders go.

    Returns
    -------
    str
        The folder, created; empty when it cannot be created (numba then uses its default).
    """
    import hashlib
    import shutil

    digest = hashlib.blake2b(__version__.encode(), digest_size=8)
    for path in sorted(package.rglob("*.py")):
        source = path.read_bytes()
        if b"numba" in source:
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + source)
    folder = cache_root / f"numba-{digest.hexdigest()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        stale = sorted((p for p in cache_root.glob("numba-*") if p != folder),
                       key=lambda p: p.stat().st_mtime)[:-7]
        for old in stale:
            shutil.rmtree(old, ignore_errors=True)
        folder.touch()
    except OSError:  # a read-only home: numba's own default place
        return ""
    return str(folder)


if "NUMBA_CACHE_DIR" not in _os.environ:
    from pathlib import Path as _Path

    _folder = _numba_cache_dir(_Path(__file__).resolve().parent,
                               _Path(_os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache")
                               / "hairstudio")
    if _folder:
        _os.environ["NUMBA_CACHE_DIR"] = _folder
