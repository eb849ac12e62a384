"""The subjects of a batch and the hash of each one's inputs.

SUBJECTS is either

- a folder whose sub-folders are subjects (the folder's name is the subject's): a project
  with a ``cameras.json`` (the layout ``hairstudio new`` writes), or a folder of one to four
  photos and no ``cameras.json``, which the subject's task first makes a project of as
  ``hairstudio new`` does (its views from the file names, else from the photos), or
- a manifest: a ``.csv`` with a header row, or a ``.json`` list of objects, with the columns
  ``subject`` and ``cameras`` (a ``cameras.json``, relative to the manifest) or ``photos``
  (a folder of photos, relative to the manifest) and, optionally, per-subject ``seed``,
  ``strands``, ``shape``, ``texture``, ``strands_method``.

A subject's input hash covers its ``cameras.json``, every image and mask it names, its
``strokes.json`` (or its photos), the options and the preset, and hairstudio's version: a
rerun skips a subject whose output folder records the same hash.
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from hairstudio import __version__
from hairstudio.core.errors import InputError

#: Per-subject options a manifest may set, with their types.
OPTION_TYPES = {"seed": int, "strands": int, "shape": str, "texture": str, "strands_method": str}
#: File name endings of photos (what ``hairstudio new`` reads).
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".webp", ".tif", ".tiff")

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True)
class Subject:
    """One subject of a batch.

    Parameters
    ----------
    name : str
        Its output folder's name (letters, digits, ``.``, ``_``, ``-``).
    cameras : str
        Absolute path of its ``cameras.json`` (of the project to make, for photos).
    options : dict
        Options of :func:`hairstudio.reconstruction.reconstruct` that override the batch's.
    photos : tuple of str
        Absolute paths of its photos when it has no project yet (its task runs ``new`` on
        them first); empty for a project.
    """

    name: str
    cameras: str
    options: dict = field(default_factory=dict)
    photos: tuple = ()


def find_subjects(path) -> list[Subject]:
    """The subjects in a folder of projects or in a manifest, in name order (folder) or the
    manifest's order.

    Raises
    ------
    InputError
        A missing path, a manifest that cannot be read, a bad or repeated subject name, an
        option that is not a number where one is needed, or no subject at all.
    """
    path = Path(path)
    if path.is_dir():
        subjects = [_folder_subject(folder.name, folder) for folder in sorted(path.iterdir())
                    if folder.is_dir() and not folder.name.startswith(".")]
    elif path.is_file() and path.suffix.lower() in (".csv", ".json"):
        subjects = [_manifest_subject(path, row, number)
                    for number, row in enumerate(_manifest_rows(path), start=1)]
    elif path.exists():
        raise InputError(path, "not a folder of projects nor a .csv / .json manifest")
    else:
        raise InputError(path, "no such folder or file")
    if not subjects:
        raise InputError(path, "no subjects (expected project folders or manifest rows)")
    names = [s.name for s in subjects]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(path, f"subject names repeat: {', '.join(repeated)}")
    return subjects


def photos_in(folder: Path) -> list[Path]:
    """The photos in a folder (by file name ending, in name order; hidden files skipped)."""
    return sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")
                  and p.suffix.lower() in PHOTO_SUFFIXES)


def _folder_subject(name: str, folder: Path, options: dict | None = None) -> Subject:
    """A project folder, or a folder of photos without ``cameras.json``."""
    cameras = folder / "cameras.json"
    photos = [] if cameras.is_file() or not folder.is_dir() else photos_in(folder)
    return Subject(name, str(cameras.resolve()), dict(options or {}),
                   tuple(str(p.resolve()) for p in photos))


def _manifest_rows(path: Path) -> list[dict]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(path, f"cannot read the manifest: {error}") from error
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
    else:
        try:
            rows = json.loads(text)
        except json.JSONDecodeError as error:
            raise InputError(path, f"not valid JSON (line {error.lineno}: {error.msg})") from error
        if isinstance(rows, dict):
            rows = rows.get("subjects")
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise InputError(path, "a JSON manifest is a list of objects (or {\"subjects\": [...]})")
    return rows


def _manifest_subject(path: Path, row: dict, number: int) -> Subject:
    name, cameras = str(row.get("subject") or "").strip(), str(row.get("cameras") or "").strip()
    photos = str(row.get("photos") or "").strip()
    if not _NAME.match(name):
        raise InputError(path, f"row {number}: subject name {name!r} is empty or not a plain folder name")
    if not cameras and not photos:
        raise InputError(path, f"row {number} ({name}): no cameras (nor a folder of photos)")
    options = {}
    for key, kind in OPTION_TYPES.items():
        value = row.get(key)
        if value is None or str(value).strip() == "":
            continue
        try:
            options[key] = kind(value)
        except ValueError as error:
            raise InputError(path, f"row {number} ({name}): {key} {value!r} is not a {kind.__name__}") from error
    if not cameras:
        folder = (path.parent / photos).resolve()
        subject = _folder_subject(name, folder, options)
        if not subject.photos:
            raise InputError(path, f"row {number} ({name}): {folder} holds no photos")
        return subject
    return Subject(name, str((path.parent / cameras).resolve()), options)


def _referenced_files(cameras: Path) -> list[Path]:
    """The images and masks a ``cameras.json`` names, and its ``strokes.json``."""
    try:
        document = json.loads(cameras.read_text(encoding="utf-8"))
        views = document.get("views", []) if isinstance(document, dict) else []
    except (OSError, ValueError):
        return []
    names = [view.get(key) for view in views if isinstance(view, dict) for key in ("image", "mask")]
    files = [cameras.parent / n for n in names if isinstance(n, str)]
    return files + [cameras.parent / "strokes.json"]


def input_hash(subject: Subject, preset: str, options: dict) -> str:
    """SHA-256 (hex) of the subject's input files, its options, the preset and the version.

    A missing file hashes as missing, so a subject that cannot run still has a hash (its
    task fails with the file named).
    """
    digest = hashlib.sha256()
    digest.update(json.dumps({"preset": preset, "options": options, "hairstudio": __version__},
                             sort_keys=True).encode())
    cameras = Path(subject.cameras)
    files = [Path(p) for p in subject.photos] or [cameras] + _referenced_files(cameras)
    if subject.photos:
        digest.update(b"new\0")
    for file in files:
        digest.update(str(file.name).encode() + b"\0")
        try:
            digest.update(hashlib.sha256(file.read_bytes()).digest())
        except OSError:
            digest.update(b"missing")
    return digest.hexdigest()
