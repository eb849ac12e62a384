"""Project files (``*.hairstudio``): the photos, cameras, strokes and every stage's params.

A project is a zip archive, so one file carries everything and can be moved or mailed:

- ``project.json``: ``{"format": "hairstudio-project", "version": 1, "preset", "selected",
  "params": {node: {field: value}}}``; nested parameter dataclasses (camera adjustments) are
  ``{"__type__": "module:Class", "fields": {...}}`` and tuples are lists.
- ``cameras.json`` with the photos and masks it names (``<view>.png``, ``<view>_mask.png``),
  the cameras as they were loaded (the user's adjustments are parameters).
- ``strokes.json`` (DESIGN.md), the user's strokes for the command line.

It is written through :func:`~hairstudio.io.atomic.atomic_write`, so a crash while saving
leaves the previous file. The archive is read back into a folder so that the capture is read
by :func:`~hairstudio.io.cameras_file.read_cameras` like any other.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from hairstudio.core.capture import Capture
from hairstudio.core.errors import InputError, check_keys
from hairstudio.io.atomic import atomic_write
from hairstudio.io.cameras_file import camera_entry, read_cameras
from hairstudio.io.images import encode_png
from hairstudio.io.strokes_file import Strokes, strokes_document

FORMAT = "hairstudio-project"
VERSION = 1
SUFFIX = ".hairstudio"
_MEMBERS = ("project.json", "cameras.json", "strokes.json")
#: The keys of ``project.json``'s top level; any other is refused.
TOP_KEYS = ("format", "version", "preset", "selected", "params", "extras")


@dataclass
class Project:
    """What a project file holds, read back.

    Attributes
    ----------
    capture : Capture
        The photos, masks and cameras (read from the archive's copy).
    preset : str
        ``preview`` or ``full``.
    params : dict of str to dict
        Per node, the encoded fields (decode with :func:`decode_params`).
    selected : str or None
        The stage the window showed.
    path : str or None
        The project file.
    """

    capture: Capture
    preset: str
    params: dict
    selected: str | None = None
    path: str | None = None
    extras: dict = field(default_factory=dict)


# --- parameter values <-> JSON ---------------------------------------------------------
def encode_value(value) -> Any:
    """A JSON-able form of a parameter value (dataclasses tagged with their type)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        kind = type(value)
        return {"__type__": f"{kind.__module__}:{kind.__qualname__}",
                "fields": {f.name: encode_value(getattr(value, f.name))
                           for f in dataclasses.fields(value)}}
    if isinstance(value, (list, tuple)):
        return [encode_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return encode_value(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, Mapping):
        return {str(k): encode_value(v) for k, v in value.items()}
    return value


def decode_value(data, types: Mapping[str, type], where: str = "") -> Any:
    """The inverse of :func:`encode_value`: lists become tuples, tagged dicts dataclasses.

    Parameters
    ----------
    data : JSON value
    types : mapping of str to type
        ``"module:Class"`` to the dataclass allowed under that name; a project never makes
        the reader import anything.
    where : str
        Where the value is, for error messages.
    """
    if isinstance(data, list):
        return tuple(decode_value(v, types, where) for v in data)
    if isinstance(data, dict) and "__type__" in data:
        name = data["__type__"]
        kind = (types.get(name) or _moved_type(name, types)) if isinstance(name, str) else None
        if kind is None:
            raise InputError(None, f"{where}: unknown parameter type {name!r}")
        fields = data.get("fields", {})
        if not isinstance(fields, Mapping):
            raise InputError(None, f"{where}.fields: expected an object")
        values, _ = _decode_fields(kind, fields, types, where)
        try:
            return kind(**values)
        except (TypeError, ValueError) as error:
            raise InputError(None, f"{where}: {error}") from None
    if isinstance(data, dict):
        return {k: decode_value(v, types, where) for k, v in data.items()}
    return data


def _moved_type(name, types: Mapping[str, type]) -> type | None:
    """The one allowed type of the same class name, for a project written before its module
    moved (``hairstudio.stages.cameras`` became ``hairstudio.stages.inputs.cameras``)."""
    if not isinstance(name, str):
        return None
    qualname = name.rpartition(":")[2]
    matches = {kind for key, kind in types.items() if key.rpartition(":")[2] == qualname}
    return matches.pop() if len(matches) == 1 else None


def _decode_fields(kind: type, data: Mapping, types, where: str):
    fields = {f.name: f for f in dataclasses.fields(kind)}
    values = {k: _typed(decode_value(v, types, f"{where}.{k}"), fields[k], f"{where}.{k}")
              for k, v in data.items() if k in fields}
    return values, sorted(str(k) for k in set(data) - set(fields))


def _typed(value, spec: dataclasses.Field, where: str):
    """``value`` checked against the type of the field's default (an int where a float is
    expected becomes a float); raises InputError naming the field when it does not fit."""
    default = spec.default
    if default is dataclasses.MISSING and spec.default_factory is not dataclasses.MISSING:
        default = spec.default_factory()
    if default is dataclasses.MISSING or default is None:
        return value
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = number and isinstance(value, int)
    elif isinstance(default, float):
        ok = number and _finite(value)
        value = float(value) if ok else value
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, tuple):
        ok = isinstance(value, tuple)
    elif dataclasses.is_dataclass(default):
        ok = isinstance(value, type(default))
    else:
        ok = True
    if not ok:
        expected = "a finite number" if isinstance(default, float) else type(default).__name__
        raise InputError(None, f"{where}: expected {expected}, not {value!r:.60}")
    return value


def _finite(number) -> bool:
    try:
        return math.isfinite(float(number))
    except OverflowError:
        return False


def encode_params(params) -> dict:
    """The fields of a params dataclass as a JSON object."""
    return encode_value(params)["fields"]


def decode_params(kind: type, data: Mapping, types: Mapping[str, type], where: str = "params"):
    """A params dataclass from :func:`encode_params` output.

    Fields the class no longer has are dropped and named in the returned list; fields the
    file lacks keep the class's defaults (a project from an older version still opens).

    Returns
    -------
    params : instance of ``kind``
    dropped : list of str
    """
    if not isinstance(data, Mapping):
        raise InputError(None, f"{where}: expected an object")
    values, dropped = _decode_fields(kind, data, types, where)
    try:
        return kind(**values), dropped
    except (TypeError, ValueError) as error:
        raise InputError(None, f"{where}: {error}") from None


def dataclass_types(classes) -> dict[str, type]:
    """``"module:Class"`` of every dataclass in the modules of ``classes`` (for decoding)."""
    found: dict[str, type] = {}
    for kind in classes:
        module = sys.modules[kind.__module__]
        for value in vars(module).values():
            if isinstance(value, type) and dataclasses.is_dataclass(value):
                found[f"{value.__module__}:{value.__qualname__}"] = value
    return found


# --- strokes.json ---------------------------------------------------------------------
def strokes_of(segment_strokes=(), direction_strokes=()) -> Strokes:
    """The user's strokes as :class:`~hairstudio.io.strokes_file.Strokes`.

    Parameters
    ----------
    segment_strokes : sequence of (view, kind, ((u, v), ...))
        ``SegmentParams.strokes``; ``kind`` is ``hair`` or ``not_hair``.
    direction_strokes : sequence of (view, ((u, v), ...))
        ``OrientParams.strokes``, root to tip.
    """
    views: dict[str, dict[str, tuple]] = {}

    def add(view, kind, line):
        kinds = views.setdefault(view, {})
        kinds[kind] = kinds.get(kind, ()) + (tuple((float(u), float(v)) for u, v in line),)

    for view, kind, line in segment_strokes:
        add(view, kind, line)
    for view, line in direction_strokes:
        add(view, "direction", line)
    return Strokes(views)


# --- the archive -----------------------------------------------------------------------
def _view_files(capture: Capture):
    """(archive name, bytes) of every photo and mask, and the cameras.json entries."""
    files, entries = [], []
    for view in capture.views:
        image_name = f"{view.name}.png"
        files.append((image_name, _file_or_png(view.image_path, view.image)))
        mask_name = None
        if view.hair_mask is not None:
            mask_name = f"{view.name}_mask.png"
            mask = view.hair_mask.astype(np.uint8) * 255
            files.append((mask_name, _file_or_png(view.mask_path, mask)))
        entries.append(camera_entry(view.camera, image_name, mask_name))
    return files, entries


def _file_or_png(path, array) -> bytes:
    # The original bytes keep the photo exactly as loaded (and its key); a PNG of the array
    # is the fallback when the file has gone.
    if path and str(path).lower().endswith(".png") and Path(path).is_file():
        return Path(path).read_bytes()
    return encode_png(array)


def write_project(path, capture: Capture, preset: str, params: Mapping[str, Any],
                  selected: str | None = None, segment_strokes=(), direction_strokes=(),
                  extras: Mapping | None = None) -> None:
    """Save a project atomically.

    Parameters
    ----------
    path : str or os.PathLike
    capture : Capture
        With its images (and masks) loaded.
    preset : str
    params : mapping of str to dataclass
        Every node's parameters.
    selected : str, optional
    segment_strokes, direction_strokes : sequences
        Also written as ``strokes.json`` (see :func:`strokes_of`).
    extras : mapping, optional
        More JSON-able settings of the window.

    Raises
    ------
    InputError
        When the file cannot be written.
    """
    files, entries = _view_files(capture)
    document = {"format": FORMAT, "version": VERSION, "preset": preset, "selected": selected,
                "params": {node: encode_params(value) for node, value in params.items()},
                "extras": dict(extras or {})}
    cameras = {"format": "hairstudio-cameras", "version": 1, "views": entries}
    with atomic_write(path, "wb") as handle:
        with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_STORED) as archive:
            archive.writestr("project.json", json.dumps(document, indent=1) + "\n")
            archive.writestr("cameras.json", json.dumps(cameras, indent=1) + "\n")
            archive.writestr("strokes.json", json.dumps(
                strokes_document(strokes_of(segment_strokes, direction_strokes)), indent=1) + "\n")
            for name, data in files:
                archive.writestr(name, data)


def read_project(path, folder=None) -> Project:
    """Open a project file.

    Parameters
    ----------
    path : str or os.PathLike
    folder : str or os.PathLike, optional
        Where to unpack the photos (default: a new temporary folder).

    Raises
    ------
    InputError
        For a missing file, a file that is not a project, an unknown key or a wrong type in
        its ``project.json`` (named), or a bad photo or camera in it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "project file not found")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "project.json" not in names or "cameras.json" not in names:
                raise InputError(path, "not a hairstudio project (no project.json in it)")
            text = archive.read("project.json")
            folder = Path(folder) if folder is not None else Path(
                tempfile.mkdtemp(prefix="hairstudio-project-"))
            folder.mkdir(parents=True, exist_ok=True)
            for name in names:
                # Only flat member names: an archive must not write outside the folder.
                if "/" in name or "\\" in name or name.startswith(".") or "\0" in name:
                    continue
                if name in _MEMBERS or name.lower().endswith(".png"):
                    (folder / name).write_bytes(archive.read(name))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, RuntimeError,
            NotImplementedError, ValueError, zlib.error) as error:
        # (RuntimeError: an encrypted member; NotImplementedError: an unknown compression)
        raise InputError(path, f"not a hairstudio project ({error})") from None
    try:
        document = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise InputError(path, f"project.json is not valid JSON ({error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise InputError(path, f'not a hairstudio project ("format" must be "{FORMAT}")')
    if document.get("version") != VERSION:
        raise InputError(path, f"unsupported project version {document.get('version')!r}")
    check_keys(document, TOP_KEYS, path, "project.json")
    params = document.get("params", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) for v in params.values()):
        raise InputError(path, "project.json.params: expected an object of stage name to an "
                               "object of its parameters")
    preset = document.get("preset", "preview")
    if not isinstance(preset, str):
        raise InputError(path, f"project.json.preset: expected a preset name, not {preset!r}")
    selected = document.get("selected")
    if selected is not None and not isinstance(selected, str):
        raise InputError(path, "project.json.selected: expected a stage name or null")
    extras = document.get("extras") or {}
    if not isinstance(extras, dict):
        raise InputError(path, "project.json.extras: expected an object")
    capture = read_cameras(folder / "cameras.json")
    return Project(capture, preset, params, selected, str(path), dict(extras))
