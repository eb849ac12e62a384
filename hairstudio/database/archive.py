"""The database's files: many models in one ``.npz``, with a JSON index inside and beside it.

Layout of the ``.npz`` (uncompressed, so it loads at disk speed; every array plain, no
pickles):

``index``
    uint8, the UTF-8 JSON index (format, versions, the models' ids, descriptions, styles).
``strand_vertices`` (S,) int32, ``model_strands`` (M + 1,) int64
    Vertices of each strand, all models in turn; model ``m`` owns strands
    ``model_strands[m]:model_strands[m + 1]``.
``points`` (P, 3) uint16, ``box_lower`` (M, 3) float64, ``box_step`` (M, 3) float64
    Strand vertices quantized over each model's own bounding box:
    ``point = box_lower[m] + box_step[m] * points`` (metres; a step is the box / 65535,
    a few hundredths of a millimetre).
``occupancy_bits`` (B,) uint8, ``model_bits`` (M + 1,) int64
    Each model's volume as ``np.packbits`` of its C-order voxels, model after model.
``occupancy_shape`` (M, 3) int64, ``occupancy_origin`` (M, 3) float64
    Each volume's voxel counts and the centre of its voxel (0, 0, 0), metres.
``boundary_voxels`` (K, 3) uint16, ``model_boundary`` (M + 1,) int64
    Each volume's occupied voxels with an empty 6-neighbour (their indices, C order),
    model after model: the retrieval draws the models' silhouettes from them.

The JSON file beside the archive is a copy of the index for people and quick checks; the
archive's own index is the one trusted, so the two files can never disagree.
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from numba import njit, prange

from hairstudio.core.strands import Strands
from hairstudio.database.model import DatabaseModel
from hairstudio.database.occupancy import OCCUPANCY_SPACING, PackedOccupancy
from hairstudio.database.procedural import HairStyle

FORMAT = "hairstudio-database"
#: Bump when the layout above changes (stored procedural databases are rebuilt).
FORMAT_VERSION = 2
#: Versions still read: version 1 lacks the boundary voxels (found on first use instead),
#: so a user's imported models stay readable.
READABLE_VERSIONS = (1, 2)
_QUANTA = 65535


class ArchiveError(Exception):
    """A database file is missing, unreadable, or of another format or version."""


def _atomic_replace(path: Path, write) -> None:
    # A unique temporary name in the same folder, so concurrent writers never collide.
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp = tempfile.mkstemp(prefix=path.name + ".", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temp, 0o644)  # mkstemp's 0600 would make a shared cache unreadable to others
        os.replace(temp, path)
    except BaseException:
        if os.path.exists(temp):
            os.unlink(temp)
        raise


def _model_entry(model: DatabaseModel) -> dict:
    import dataclasses

    return {"id": model.id, "description": model.description, "source": model.source,
            "seed": model.seed,
            "style": None if model.style is None else dataclasses.asdict(model.style),
            "strands": len(model.strands), "points": model.strands.n_points}


def _starts(sizes) -> np.ndarray:
    """(len(sizes) + 1,) int64 running totals from 0."""
    return np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).astype(np.int64)


def write_archive(path, models: list[DatabaseModel], header: dict) -> None:
    """Write models and their index to ``path`` (``.npz``) and ``path`` with ``.json``, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file; the index copy goes to the same name with ``.json``.
    models : list of DatabaseModel
    header : dict
        JSON-ready facts stored in the index (``kind``, ``count``, versions...).
    """
    path = Path(path)
    index = dict(format=FORMAT, format_version=FORMAT_VERSION, spacing=OCCUPANCY_SPACING, **header,
                 models=[_model_entry(m) for m in models])
    index_bytes = json.dumps(index, indent=1).encode("utf-8")
    lower = np.zeros((len(models), 3))
    step = np.ones((len(models), 3))
    quantized = []
    for m, model in enumerate(models):
        points = model.strands.points.astype(np.float64)
        if len(points):
            lower[m] = points.min(axis=0)
            step[m] = np.maximum(points.max(axis=0) - lower[m], 1e-9) / _QUANTA
            quantized.append(np.round((points - lower[m]) / step[m]).astype(np.uint16))
    bits = [m.packed_occupancy.bits for m in models]
    boundaries = [m.packed_occupancy.boundary() for m in models]
    arrays = {
        "index": np.frombuffer(index_bytes, np.uint8),
        "strand_vertices": np.concatenate([m.strands.counts for m in models] or [[]]).astype(np.int32),
        "model_strands": _starts([len(m.strands) for m in models]),
        "points": np.concatenate(quantized) if quantized else np.zeros((0, 3), np.uint16),
        "box_lower": lower,
        "box_step": step,
        "occupancy_bits": np.concatenate(bits or [[]]).astype(np.uint8),
        "model_bits": _starts([len(b) for b in bits]),
        "occupancy_shape": np.array([m.packed_occupancy.shape for m in models], np.int64).reshape(-1, 3),
        "occupancy_origin": np.array([m.packed_occupancy.origin for m in models]).reshape(-1, 3),
        "boundary_voxels": (np.concatenate(boundaries) if boundaries
                            else np.zeros((0, 3), np.uint16)).astype(np.uint16),
        "model_boundary": _starts([len(b) for b in boundaries]),
    }
    _atomic_replace(path, lambda file: np.savez(file, **arrays))
    _atomic_replace(path.with_suffix(".json"), lambda file: file.write(index_bytes + b"\n"))


def read_index(path) -> dict:
    """The index stored in an archive.

    Raises
    ------
    ArchiveError
        Missing or unreadable file, or not a database of this format version.
    """
    return _open(path)[0]


def _open(path):
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"{path}: no such file")
    try:
        arrays = np.load(path, allow_pickle=False)
        index = json.loads(bytes(arrays["index"]).decode("utf-8"))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as error:
        raise ArchiveError(f"{path}: unreadable database file ({error})") from error
    if index.get("format") != FORMAT or index.get("format_version") not in READABLE_VERSIONS:
        raise ArchiveError(f"{path}: database format {index.get('format')!r} version "
                           f"{index.get('format_version')!r}, expected {FORMAT!r} version "
                           f"{' or '.join(str(v) for v in READABLE_VERSIONS)}")
    return index, arrays


class _ArchivedStrands:
    """One model's quantized strands, decoded when the model's strands are first used
    (decoding all 300 models' 13.7 million points took 0.09 s and 160 MB of every
    reconstruction that reads the database)."""

    def __init__(self, quantized, lower, step, offsets):
        self.quantized, self.lower, self.step, self.offsets = quantized, lower, step, offsets

    def __call__(self) -> Strands:
        points = np.empty(self.quantized.shape, np.float32)
        _decode_points(self.quantized, np.array([0, len(points)], np.int64), self.lower,
                       self.step, points)
        return Strands(points, self.offsets)


@njit(cache=True, parallel=True)
def _decode_points(quantized, model_points, lower, step, out):
    """``out[i] = lower[m] + step[m] * quantized[i]`` (float32, as numpy rounds it: the
    product, then the sum) for the points ``model_points[m]:model_points[m + 1]`` of each
    model ``m``, models in parallel."""
    for m in prange(model_points.shape[0] - 1):
        for i in range(model_points[m], model_points[m + 1]):
            for d in range(3):
                scaled = np.float32(quantized[i, d]) * step[m, d]
                out[i, d] = scaled + lower[m, d]


def _mapped_member(arrays, name: str) -> np.ndarray | None:
    """A stored (uncompressed) ``.npy`` member of an open ``.npz`` mapped from its file,
    read only as its pages are touched; None where it is not mapped (then it is read):
    a compressed member, an object dtype, Fortran order, another ``.npy`` version, a
    header that does not parse, Windows (a mapped file cannot be replaced there), or a
    file system that refuses the mapping.

    The archive's strand points are most of its bytes (80 of 127 MB for 300 models) and
    a reconstruction decodes one model's: reading them all took 0.08 s of every load.
    hairstudio only ever replaces the file (:func:`_atomic_replace`), which leaves a
    mapping valid; a file rewritten in place by someone else under a running process is
    not. Unlike a read, a mapping does not check the member's CRC.

    Raises
    ------
    ValueError
        The member's header claims more data than the member holds.
    """
    file = getattr(arrays, "fid", None)
    if os.name == "nt" or file is None:
        return None
    info = arrays.zip.getinfo(name)
    if info.compress_type != zipfile.ZIP_STORED:
        return None
    try:
        file.seek(info.header_offset)
        local = file.read(30)
        if len(local) < 30 or local[:4] != b"PK\x03\x04":
            return None
        name_length, extra_length = struct.unpack("<HH", local[26:30])
        start = info.header_offset + 30 + name_length + extra_length
        file.seek(start)
        version = np.lib.format.read_magic(file)
        if version not in ((1, 0), (2, 0)):
            return None
        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                       else np.lib.format.read_array_header_2_0)
        shape, fortran_order, dtype = read_header(file)
        offset = file.tell()
    except (OSError, ValueError):
        return None
    if dtype.hasobject or fortran_order:
        return None
    size = dtype.itemsize * int(np.prod(shape))
    if offset + size > start + info.file_size:
        raise ValueError(f"{name} claims {size} bytes, more than the file holds for it")
    if size == 0:
        return np.zeros(shape, dtype)
    try:
        return np.asarray(np.memmap(file, dtype=dtype, mode="r", offset=offset, shape=shape))
    except (OSError, ValueError):
        return None


def read_archive(path) -> tuple[dict, list[DatabaseModel]]:
    """Read an archive written by :func:`write_archive`.

    Returns
    -------
    index : dict
    models : list of DatabaseModel

    Raises
    ------
    ArchiveError
        Missing, unreadable or inconsistent file, or another format version.
    """
    index, arrays = _open(path)
    try:
        data = {name: arrays[name] for name in arrays.files if name != "points"}
        points = _mapped_member(arrays, "points.npy")
        data["points"] = arrays["points"] if points is None else points
        entries = index["models"]
        model_strands = data["model_strands"]
        vertices = data["strand_vertices"].astype(np.int64)
        model_points = np.concatenate([[0], np.cumsum(vertices)])[model_strands]
        quantized = np.ascontiguousarray(data["points"])
        lower = np.ascontiguousarray(data["box_lower"], np.float32)
        step = np.ascontiguousarray(data["box_step"], np.float32)
        spacing = float(index["spacing"])
        if len(model_points) != len(entries) + 1 or model_points[-1] != len(quantized):
            raise ValueError(f"{len(quantized)} points for {model_points[-1]} strand vertices")
        if len(lower) != len(entries) or len(step) != len(entries):
            raise ValueError(f"{len(lower)} point boxes for {len(entries)} models")
        models = []
        for m, entry in enumerate(entries):
            a, b = model_strands[m], model_strands[m + 1]
            offsets = np.concatenate([[0], np.cumsum(vertices[a:b])])
            strands = _ArchivedStrands(quantized[model_points[m]:model_points[m + 1]],
                                       lower[m:m + 1], step[m:m + 1], offsets)
            bits = data["occupancy_bits"][data["model_bits"][m]:data["model_bits"][m + 1]]
            boundary = (data["boundary_voxels"][
                data["model_boundary"][m]:data["model_boundary"][m + 1]]
                if "boundary_voxels" in data else None)
            packed = PackedOccupancy(bits, tuple(int(n) for n in data["occupancy_shape"][m]),
                                     data["occupancy_origin"][m].copy(), spacing, boundary)
            style = None if entry.get("style") is None else HairStyle(**entry["style"])
            models.append(DatabaseModel(entry["id"], entry["description"], strands, packed,
                                        entry.get("source", "procedural"), style, entry.get("seed")))
    except (KeyError, ValueError, TypeError, IndexError) as error:
        raise ArchiveError(f"{path}: inconsistent database file ({error})") from error
    return index, models
