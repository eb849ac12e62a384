"""Adding USC-HairSalon ``.data`` strand models to the user's hair database.

Frame assumption: a file is taken to be in hairstudio's world frame already (metres, +y up,
+z out of the face, the head of :meth:`HeadModel.reference` at the origin). The USC-HairSalon
models themselves sit on their own bust, offset from ours; move them into this frame before
importing. A file whose strands span more than :data:`MAX_EXTENT` (not metres, or not a hair
model) or lie nowhere near the reference head is refused with an ``InputError`` naming it.

Imported models get ids ``usc-<file stem>`` (importing a file of the same stem again
replaces its model), their volume is computed like a procedural model's (from all their
strands), and they are stored in ``database/imported.npz`` of the cache folder, apart from
the procedural models, which can therefore be rebuilt at any time without losing them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.strands import Strands
from hairstudio.database import archive
from hairstudio.database.model import DatabaseModel, model_from_strands
from hairstudio.database.store import imported_path, read_imported
from hairstudio.io.strand_formats import read_data

#: Largest bounding-box edge of an importable hair model, metres.
MAX_EXTENT = 2.0
#: Largest distance between an imported model's bounding box and the head's, metres.
MAX_HEAD_GAP = 0.1
#: Strands used for an imported model's volume (a random subset of larger files).
IMPORT_VOLUME_STRANDS = 20000


def check_hair_model(strands: Strands, path, head) -> None:
    """Raise ``InputError`` naming ``path`` unless the strands can be hair on the head.

    Parameters
    ----------
    strands : Strands
    path : str or os.PathLike
        The file, for the message.
    head : HeadModel
    """
    if len(strands) == 0 or strands.n_points == 0:
        raise InputError(path, "the .data file holds no strand vertices")
    if not np.isfinite(strands.points).all():
        raise InputError(path, "the .data file has vertices that are not finite numbers")
    lower, upper = strands.points.min(axis=0), strands.points.max(axis=0)
    extent = float((upper - lower).max())
    if extent > MAX_EXTENT:
        raise InputError(path, f"the strands span {extent:.3g} units, more than the {MAX_EXTENT:g} m "
                               "a hair model can; expected metres in hairstudio's world frame")
    head_lower, head_upper = head.mesh.bounds()
    gap = np.maximum(np.maximum(head_lower - upper, lower - head_upper), 0.0)
    if float(np.linalg.norm(gap)) > MAX_HEAD_GAP:
        box = ", ".join(f"{a:.3g}..{b:.3g}" for a, b in zip(lower, upper))
        raise InputError(path, f"the strands (x, y, z in {box}) are {float(np.linalg.norm(gap)):.2f} m "
                               "away from the head; expected hairstudio's world frame (metres, head at "
                               "the origin, +y up, +z forward): move the model there first")


def describe_import(path: Path, strands: Strands) -> str:
    """``imported from NAME.data: N strands, median length L cm``."""
    lengths = strands.lengths()
    median = float(np.median(lengths[strands.counts > 1])) if (strands.counts > 1).any() else 0.0
    return f"imported from {path.name}: {len(strands)} strands, median length {100 * median:.0f} cm"


def _volume_strands(strands: Strands) -> Strands:
    if len(strands) <= IMPORT_VOLUME_STRANDS:
        return strands
    keep = np.sort(np.random.default_rng(0).choice(len(strands), IMPORT_VOLUME_STRANDS, replace=False))
    return strands.subset(keep)


def import_data_models(directory, cache_dir=None, progress: bool = True) -> list[str]:
    """Add every ``.data`` file of a folder to the user's database (see the module's notes).

    All files are read and checked before anything is stored: one bad file imports nothing.

    Parameters
    ----------
    directory : str or os.PathLike
        A folder of USC-HairSalon ``.data`` files (world frame, metres).
    cache_dir : str or os.PathLike, optional
        The cache folder (default :func:`~hairstudio.database.store.default_cache_dir`).
    progress : bool, default: True
        A progress bar on stderr while the volumes are computed.

    Returns
    -------
    list of str
        The ids of the imported models, ``usc-<stem>``, in file-name order.

    Raises
    ------
    InputError
        The folder is missing or has no ``.data`` file; a file is unreadable, truncated,
        empty, not in metres or not around the head (the message names the file).
    """
    from tqdm import tqdm

    from hairstudio.head import HeadModel

    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(directory, "no such folder" if not directory.exists() else "not a folder")
    paths = sorted(p for p in directory.iterdir() if p.suffix.lower() == ".data" and p.is_file())
    if not paths:
        raise InputError(directory, "the folder has no .data files to import")
    stems = [p.stem for p in paths]
    repeated = sorted({stem for stem in stems if stems.count(stem) > 1})
    if repeated:
        raise InputError(directory, f"several .data files share the name {repeated[0]!r} (ids must be "
                                    "unique): rename one")
    head = HeadModel.reference(body=False)  # as the procedural models (store.py)
    loaded = []
    for path in paths:
        strands = read_data(path)
        check_hair_model(strands, path, head)
        loaded.append((path, strands))
    existing = read_imported(cache_dir)
    new_models = []
    for path, strands in tqdm(loaded, desc="importing hair models", unit="model", file=sys.stderr,
                              disable=not progress):
        new_models.append(model_from_strands(f"usc-{path.stem}", describe_import(path, strands),
                                             _volume_strands(strands), head, source="imported"))
    replaced = {model.id for model in new_models}
    models: list[DatabaseModel] = [m for m in existing if m.id not in replaced] + new_models
    archive.write_archive(imported_path(cache_dir), models, {"kind": "imported", "count": len(models)})
    return [model.id for model in new_models]
