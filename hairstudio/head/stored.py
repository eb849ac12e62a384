"""The reference head's and bust's meshes and distance volumes, built once and kept on disk.

Building them takes seconds per process (marching cubes, decimation, the distance
transform); loading them takes milliseconds. They live in
``<cache>/head/<name>-<key>.npz`` (:func:`hairstudio.core.cache_dir.default_cache_dir`),
where the key hashes everything the arrays depend on (the sculpture's parts, the sizes,
the libraries' versions, the meshes a volume is made from), so a change of any of them
builds new files; stale files are left for the user to delete. A cache folder that cannot
be written is not an error: the arrays are then built in every process, as before.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from typing import Callable

import numpy as np

from hairstudio.core.cache_dir import default_cache_dir

#: Joins every key: bump it when the way the stored arrays are made changes.
FORMAT_VERSION = 1


def content_key(*parts) -> str:
    """A short hex digest of ``parts`` (arrays by their bytes, anything else by ``repr``)."""
    digest = hashlib.sha256(f"format {FORMAT_VERSION}".encode())
    for part in parts:
        if isinstance(part, np.ndarray):
            digest.update(repr((part.dtype.str, part.shape)).encode())
            digest.update(np.ascontiguousarray(part).tobytes())
        else:
            digest.update(repr(part).encode())
    return digest.hexdigest()[:20]


def stored_arrays(name: str, key: str, build: Callable[[], dict]) -> dict:
    """The arrays ``build()`` returns, from ``<cache>/head/<name>-<key>.npz`` when it is there.

    Parameters
    ----------
    name : str
        What the arrays are (a file name prefix).
    key : str
        :func:`content_key` of everything they depend on.
    build : callable
        Returns a dict of str to numpy array; called when the file is missing or unreadable,
        and its result written (atomically) for the next process.

    Returns
    -------
    dict of str to numpy.ndarray
    """
    path = default_cache_dir() / "head" / f"{name}-{key}.npz"
    try:
        with np.load(path) as stored:
            return {field: stored[field] for field in stored.files}
    except (OSError, ValueError, EOFError):
        pass
    arrays = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # A private temporary name: two processes building at once each rename a whole file.
        handle, temporary = tempfile.mkstemp(prefix=f".{name}-", suffix=".partial", dir=path.parent)
        try:
            with os.fdopen(handle, "wb") as file:
                np.savez(file, **arrays)
            os.replace(temporary, path)
        finally:
            if os.path.exists(temporary):
                os.remove(temporary)
    except OSError:
        pass
    return arrays


def library_versions() -> tuple:
    """Versions of the libraries the stored arrays are built with (part of every key)."""
    from importlib.metadata import PackageNotFoundError, version

    versions = []
    for package in ("numpy", "scipy", "scikit-image", "libigl"):
        try:
            versions.append((package, version(package)))
        except PackageNotFoundError:
            versions.append((package, None))
    return tuple(versions)

