"""The hair database of Sec. 4.1.1: procedural models (built once, cached) plus imported ones.

The procedural part is grown from :func:`~hairstudio.database.styles.database_styles` on the
reference head the first time it is needed (a progress bar on stderr, a minute or two) and
cached in the user's cache folder:

- ``$HAIRSTUDIO_CACHE`` when set, else ``$XDG_CACHE_HOME/hairstudio``, else
  ``~/.cache/hairstudio``;
- ``database/procedural-<count>.npz`` (the models) and ``.json`` (a copy of its index); a
  file of another format or generator version is rebuilt;
- ``database/imported.npz`` / ``.json``: the models added with
  :func:`~hairstudio.database.imports.import_data_models`, kept apart so the procedural
  part can be rebuilt without losing them.

``$HAIRSTUDIO_DATABASE_COUNT`` sets the default number of procedural models (160): tests and
quick experiments point ``$HAIRSTUDIO_CACHE`` at a scratch folder and use a few dozen.
A smaller database is the first models of the full one, stored under its own name.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from hairstudio.core.cache_dir import ENV_CACHE, default_cache_dir
from hairstudio.core.errors import InputError
from hairstudio.core.parallel import in_parallel
from hairstudio.database import archive
from hairstudio.database.model import DatabaseModel, model_from_strands
from hairstudio.database.occupancy import OCCUPANCY_SPACING
from hairstudio.database.procedural import GENERATOR_VERSION, grow_style
from hairstudio.database.styles import DEFAULT_COUNT, StyleEntry, database_styles

ENV_COUNT = "HAIRSTUDIO_DATABASE_COUNT"
#: Strands grown per procedural model for its volume (about 1000 of them are stored).
VOLUME_STRANDS = 2000


class UnknownModelError(InputError, KeyError):
    """No model of that id or index in the database (an ``InputError`` and a ``KeyError``)."""

    def __str__(self) -> str:
        return InputError.__str__(self)


def default_count() -> int:
    """Procedural models in the database: ``$HAIRSTUDIO_DATABASE_COUNT``, else 160.

    Raises
    ------
    InputError
        The variable is set to something other than a positive whole number.
    """
    text = os.environ.get(ENV_COUNT, "").strip()
    if not text:
        return DEFAULT_COUNT
    try:
        count = int(text)
    except ValueError:
        count = 0
    if count < 1:
        raise InputError(None, f"{ENV_COUNT} must be a positive whole number, not {text!r}")
    return count


def procedural_path(folder=None, count: int | None = None) -> Path:
    """The ``.npz`` of the procedural database of ``count`` models."""
    folder = default_cache_dir() if folder is None else Path(folder)
    return folder / "database" / f"procedural-{default_count() if count is None else count}.npz"


def imported_path(folder=None) -> Path:
    """The ``.npz`` of the imported models."""
    folder = default_cache_dir() if folder is None else Path(folder)
    return folder / "database" / "imported.npz"


def grow_model(entry: StyleEntry, head) -> DatabaseModel:
    """Grow one procedural model: :data:`VOLUME_STRANDS` strands for the volume, 1000 kept."""
    # Short hair needs short steps to keep its shape (a buzz cut is a few steps long).
    step = min(0.005, max(0.0025, entry.style.length / 6))
    dense = grow_style(head, entry.style, VOLUME_STRANDS, step=step, seed=entry.seed)
    return model_from_strands(entry.id, entry.description, dense, head, "procedural",
                              entry.style, entry.seed)


def _grow_models(entries: list[StyleEntry]) -> list[DatabaseModel]:
    """Grow ``entries`` on the reference head and bust (in a worker process, or here)."""
    from hairstudio.head import HeadModel

    head = HeadModel.reference()
    return [grow_model(entry, head) for entry in entries]


def build_workers() -> int:
    """Processes that grow the database: one per core, at most four."""
    return max(1, min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1))


def build_procedural(count: int, progress: bool = True, workers: int | None = None) -> list[DatabaseModel]:
    """Grow the first ``count`` procedural models on the reference head and bust
    (deterministic: the same models whatever ``workers``).

    The long hair rests on the shoulders and falls down the back or over the chest as in
    photos of people; ``workers`` processes (default :func:`build_workers`) grow chunks of
    the list in parallel (growing is numpy work that holds the interpreter's lock).
    """
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing

    from tqdm import tqdm

    entries = database_styles(count)
    workers = build_workers() if workers is None else max(1, int(workers))
    if _is_daemon():
        workers = 1  # a daemonic process (a dask worker's) may not start processes of its own
    # Chunks of a few models: a worker's head loads once per chunk (0.3 s from the cache).
    chunks = [entries[i:i + 8] for i in range(0, len(entries), 8)]
    bar = tqdm(total=len(entries), desc="building the hair database", unit="model",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    try:
        if workers == 1 or len(chunks) == 1:
            grown = []
            for chunk in chunks:
                grown.append(_grow_models(chunk))
                bar.update(len(chunk))
            return [model for chunk in grown for model in chunk]
        # The first chunk grows here, before any worker starts: it compiles the generator's
        # kernels once (about 4 s), and the workers load them from numba's cache instead of
        # each compiling them (a first run after the install).
        grown = [_grow_models(chunks[0])]
        bar.update(len(chunks[0]))
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            for chunk, models in zip(chunks[1:], pool.map(_grow_models, chunks[1:])):
                grown.append(models)
                bar.update(len(chunk))
        return [model for chunk in grown for model in chunk]
    finally:
        bar.close()


def _is_daemon() -> bool:
    import multiprocessing

    return bool(multiprocessing.current_process().daemon)


def _build_in_child(folder: Path, count: int, progress: bool) -> bool:
    """Grow and cache the procedural database in a plain child process; True if it did.

    A daemonic process (the window's engine, a dask worker) may not start the worker
    processes of :func:`build_procedural`, so it would grow all the models on one core; a
    child started with :mod:`subprocess` may, and writes the same archive.
    """
    import subprocess

    code = ("import sys; from hairstudio.database.store import HairDatabase; "
            "HairDatabase.build(sys.argv[1], int(sys.argv[2]), sys.argv[3] == '1', "
            "include_imported=False)")
    try:
        done = subprocess.run([sys.executable, "-c", code, str(folder), str(count), "1" if progress else "0"],
                              stdin=subprocess.DEVNULL)
    except OSError:
        return False
    return done.returncode == 0


def _procedural_header(count: int) -> dict:
    return {"kind": "procedural", "generator_version": GENERATOR_VERSION, "count": count}


def _read_procedural(path: Path, count: int) -> list[DatabaseModel]:
    index, models = archive.read_archive(path)
    wanted = dict(_procedural_header(count), format_version=archive.FORMAT_VERSION)
    if any(index.get(key) != value for key, value in wanted.items()) or len(models) != count:
        raise archive.ArchiveError(f"{path}: built by generator version {index.get('generator_version')}"
                                   f" for {index.get('count')} models in format version"
                                   f" {index.get('format_version')}; wanted generator version"
                                   f" {GENERATOR_VERSION}, {count} models, format version"
                                   f" {archive.FORMAT_VERSION}")
    return models


def read_imported(folder=None) -> list[DatabaseModel]:
    """The imported models (none when nothing was imported).

    Raises
    ------
    InputError
        The imported store exists but cannot be read (of an older format: import again).
    """
    path = imported_path(folder)
    if not path.exists():
        return []
    try:
        return archive.read_archive(path)[1]
    except archive.ArchiveError as error:
        raise InputError(path, f"cannot read the imported hair models ({error}); delete the file "
                               "and import the .data files again") from error


class HairDatabase:
    """The hair models retrieval searches: procedural ones first, then imported ones.

    Parameters
    ----------
    models : list of DatabaseModel
    folder : pathlib.Path, optional
        The cache folder the models came from.
    """

    def __init__(self, models, folder=None):
        self.models: list[DatabaseModel] = list(models)
        self.folder = None if folder is None else Path(folder)
        self._by_id = {model.id: i for i, model in enumerate(self.models)}
        self._surface = None

    def __len__(self) -> int:
        return len(self.models)

    def __iter__(self):
        return iter(self.models)

    def __contains__(self, key) -> bool:
        return key in self._by_id

    def __getitem__(self, key) -> DatabaseModel:
        """The model of an id (``"proc-007"``) or of an index (``7``, ``-1``).

        Raises
        ------
        UnknownModelError
            No such id or index; the message names a few valid ids.
        """
        if isinstance(key, (int, np.integer)):
            if -len(self.models) <= key < len(self.models):
                return self.models[key]
            raise UnknownModelError(None, f"no hair model number {int(key)}: the database has "
                                          f"{len(self.models)}")
        if key in self._by_id:
            return self.models[self._by_id[key]]
        ids = self.ids()
        shown = ", ".join(ids[:3] + (["...", ids[-1]] if len(ids) > 3 else []))
        raise UnknownModelError(None, f"no hair model {key!r} in the database (ids: {shown};"
                                      " `hairstudio database list` shows them all)")

    def ids(self) -> list[str]:
        """The models' ids in order."""
        return [model.id for model in self.models]

    def surface_voxels(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Every model's boundary voxels, for drawing silhouettes quickly.

        Returns
        -------
        points : (K, 3) float32, metres
            Centres of the occupied voxels with an empty 6-neighbour, model after model.
        offsets : (M + 1,) int64
            Model ``m``'s voxels are ``points[offsets[m]:offsets[m + 1]]``.
        spacing : float
            Voxel edge, metres (splat each centre as a cube or disc of this size).

        Notes
        -----
        Computed on the first call (a few milliseconds per model) and kept in memory.
        """
        if self._surface is None:
            # Two halves side by side (the boundary kernel releases the GIL): every
            # reconstruction's first call waits for this (0.4-0.5 s for 300 models).
            half = (len(self.models) + 1) // 2
            halves = in_parallel([
                lambda models=models: [model.packed_occupancy.surface_points()
                                       for model in models]
                for models in (self.models[:half], self.models[half:])])
            parts = halves[0] + halves[1]
            offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
            points = np.concatenate(parts) if parts else np.zeros((0, 3), np.float32)
            self._surface = (points, offsets, OCCUPANCY_SPACING)
        return self._surface

    @classmethod
    def load(cls, cache_dir=None, build_if_missing: bool = True, count: int | None = None,
             progress: bool = True, include_imported: bool = True) -> "HairDatabase":
        """The database from the cache, built (and cached) first when it is missing or stale.

        Parameters
        ----------
        cache_dir : str or os.PathLike, optional
            Default :func:`default_cache_dir`.
        build_if_missing : bool, default: True
            Build a missing, unreadable or outdated procedural database; when False, raise.
        count : int, optional
            Procedural models (default :func:`default_count`); each count has its own file.
        progress : bool, default: True
            Show the build's progress bar on stderr.
        include_imported : bool, default: True
            Append the imported models.

        Raises
        ------
        InputError
            ``build_if_missing`` is False and there is no usable database, or the imported
            store is unreadable.
        """
        folder = default_cache_dir() if cache_dir is None else Path(cache_dir)
        count = default_count() if count is None else int(count)
        path = procedural_path(folder, count)
        try:
            models = _read_procedural(path, count)
        except archive.ArchiveError as error:
            if not build_if_missing:
                raise InputError(path, f"no usable hair database ({error}); "
                                       "run `hairstudio database build`") from error
            return cls.build(folder, count, progress, include_imported)
        if include_imported:
            models += read_imported(folder)
        return cls(models, folder)

    @classmethod
    def build(cls, cache_dir=None, count: int | None = None, progress: bool = True,
              include_imported: bool = True) -> "HairDatabase":
        """Grow the procedural database now, whatever is cached, and cache it.

        Parameters are those of :meth:`load`.
        """
        folder = default_cache_dir() if cache_dir is None else Path(cache_dir)
        count = default_count() if count is None else int(count)
        if count < 1:
            raise InputError(None, f"a hair database needs at least one model, not {count}")
        path = procedural_path(folder, count)
        if not (_is_daemon() and build_workers() > 1 and _build_in_child(folder, count, progress)):
            archive.write_archive(path, build_procedural(count, progress), _procedural_header(count))
        # Read back, so a fresh build and a cached one are the same numbers.
        models = _read_procedural(path, count)
        if include_imported:
            models = models + read_imported(folder)
        return cls(models, folder)
