"""Safe file access: atomic writes, and reads that report OS errors as ``InputError``.

A writer that crashes half-way must never leave a file that looks complete, so every
writer in :mod:`hairstudio.io` writes into ``<name>.partial`` beside the target and
renames it onto the final name only once everything has been written.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from hairstudio.core.errors import InputError

PARTIAL_SUFFIX = ".partial"


def partial_path(path) -> Path:
    """The temporary name ``atomic_write`` writes ``path`` under: ``<name>.partial``."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb"):
    """Open ``path`` for writing so that it appears complete or not at all.

    The data goes to ``<name>.partial`` in the same folder (so the final rename stays on
    one file system); on a clean exit the file is flushed to disk and renamed onto
    ``path`` with :func:`os.replace`. If the body raises, the partial file is removed
    and ``path`` is left as it was. Two writers of the same path at the same time share
    the partial name, so callers must not do that.

    Parameters
    ----------
    path : str or os.PathLike
        The final file name.
    mode : {"wb", "w"}
        Binary, or text (UTF-8 with ``"\\n"`` line ends on every platform).

    Yields
    ------
    file
        The open temporary file.

    Raises
    ------
    InputError
        When the temporary file cannot be created (missing folder, no permission).
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_write mode must be 'wb' or 'w', not {mode!r}")
    path = Path(path)
    temp = partial_path(path)
    try:
        if mode == "w":
            handle = open(temp, "w", encoding="utf-8", newline="\n")
        else:
            handle = open(temp, "wb")
    except OSError as error:
        raise InputError(path, f"cannot write the file: {error.strerror or error}") from error
    try:
        with handle:
            yield handle
            handle.flush()
            # Without fsync a power cut after the rename could leave an empty file.
            os.fsync(handle.fileno())
        try:
            os.replace(temp, path)
        except OSError as error:
            raise InputError(path, f"cannot write the file: {error.strerror or error}") from error
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(temp)
        raise


def read_input_bytes(path) -> bytes:
    """The whole content of a file the user named.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    bytes

    Raises
    ------
    InputError
        When the file is missing, is a folder, or cannot be read.
    """
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError as error:
        raise InputError(path, "no such file") from error
    except IsADirectoryError as error:
        raise InputError(path, "is a folder, not a file") from error
    except PermissionError as error:
        raise InputError(path, "permission denied") from error
    except OSError as error:
        raise InputError(path, f"cannot read the file: {error.strerror or error}") from error
