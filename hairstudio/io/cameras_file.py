"""The camera file, ``cameras.json`` (DESIGN.md, "Views and cameras")."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.capture import Capture, View
from hairstudio.core.errors import InputError, check_keys
from hairstudio.io.images import read_image, read_mask
from hairstudio.io.masks import check_hair_mask, check_mask_areas

FORMAT = "hairstudio-cameras"
VERSION = 1
#: The keys of the file's top level and of a ``views`` entry; any other is refused (a
#: misspelt ``mask`` would otherwise be a view without its mask).
TOP_KEYS = ("format", "version", "views")
VIEW_KEYS = ("name", "image", "mask", "width", "height", "P", "direction")

# Tolerances on the contract: |direction| = 1 and direction orthogonal to P's rows.
_UNIT_TOLERANCE = 1e-3
_ORTHOGONAL_TOLERANCE = 1e-3


def parse_camera(entry: dict, path, index: int) -> Camera:
    """Validate one ``views`` entry and build its camera.

    Raises
    ------
    InputError
        Naming ``path`` and the field, e.g. ``views[1].P: expected a 2x4 matrix``.
    """
    where = f"views[{index}]"
    if not isinstance(entry, dict):
        raise InputError(path, f"{where}: expected an object")
    check_keys(entry, VIEW_KEYS, path, where)
    name = entry.get("name")
    if not isinstance(name, str) or not name:
        raise InputError(path, f"{where}.name: expected a non-empty string")
    where = f"views[{index}] ({name})"
    for size_field in ("width", "height"):
        size = entry.get(size_field)
        if not isinstance(size, int) or isinstance(size, bool) or size <= 0:
            raise InputError(path, f"{where}.{size_field}: expected a positive integer")
    try:
        P = np.array(entry.get("P"), dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(path, f"{where}.P: expected a 2x4 matrix of numbers") from None
    if P.shape != (2, 4) or not np.isfinite(P).all():
        raise InputError(path, f"{where}.P: expected a 2x4 matrix of finite numbers")
    rows = P[:, :3]
    row_norms = np.linalg.norm(rows, axis=1)
    if row_norms.min() <= 0 or abs(np.linalg.det(rows @ rows.T)) < 1e-12 * row_norms.prod() ** 2:
        raise InputError(path, f"{where}.P: the rows of P are zero or parallel (not a camera)")
    try:
        direction = np.array(entry.get("direction"), dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(path, f"{where}.direction: expected 3 numbers") from None
    if direction.shape != (3,) or not np.isfinite(direction).all():
        raise InputError(path, f"{where}.direction: expected 3 finite numbers")
    length = float(np.linalg.norm(direction))
    if abs(length - 1.0) > _UNIT_TOLERANCE:
        raise InputError(path, f"{where}.direction: not a unit vector (length {length:.4g})")
    cosines = np.abs(rows @ direction) / (row_norms * length)
    if cosines.max() > _ORTHOGONAL_TOLERANCE:
        angle = math.degrees(math.asin(min(1.0, float(cosines.max()))))
        raise InputError(path, f"{where}.direction: not orthogonal to the rows of P "
                               f"(off by {angle:.2f} degrees)")
    return Camera(name, P, direction, entry["width"], entry["height"])


def read_cameras(path, load_images: bool = True) -> Capture:
    """Read and validate ``cameras.json`` and (by default) its images and masks.

    Parameters
    ----------
    path : str or os.PathLike
    load_images : bool, default: True
        Read the images and masks too (and check their sizes).

    Returns
    -------
    Capture

    Raises
    ------
    InputError
        For a missing or malformed file, a bad field, a missing, unreadable or wrongly sized
        image or mask, or an empty mask; the message names the file and the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "camera file not found")
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise InputError(path, f"not valid JSON ({error})") from None
    except OSError as error:
        raise InputError(path, f"cannot read the camera file ({error.strerror or error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise InputError(path, f'not a camera file ("format" must be "{FORMAT}")')
    check_keys(document, TOP_KEYS, path)
    if document.get("version") != VERSION:
        raise InputError(path, f"unsupported version {document.get('version')!r} (expected {VERSION})")
    entries = document.get("views")
    if not isinstance(entries, list) or not entries:
        raise InputError(path, "views: expected a non-empty list")
    views, names = [], set()
    for index, entry in enumerate(entries):
        camera = parse_camera(entry, path, index)
        if camera.name in names:
            raise InputError(path, f"views[{index}].name: view {camera.name!r} appears twice")
        names.add(camera.name)
        image_name = entry.get("image")
        if not isinstance(image_name, str) or not image_name:
            raise InputError(path, f"views[{index}] ({camera.name}).image: expected a file name")
        image_path = path.parent / image_name
        mask_name = entry.get("mask")
        if mask_name is not None and not isinstance(mask_name, str):
            raise InputError(path, f"views[{index}] ({camera.name}).mask: expected a file name")
        mask_path = path.parent / mask_name if mask_name else None
        image = hair_mask = None
        if load_images:
            if not image_path.is_file():
                raise InputError(image_path, f"image of view {camera.name!r} not found "
                                             f"(named in {path.name})")
            image = read_image(image_path)
            _check_size(image_path, image, camera)
            if mask_path is not None:
                hair_mask = read_mask(mask_path)
                _check_size(mask_path, hair_mask, camera)
                check_hair_mask(mask_path, hair_mask)
        views.append(View(camera.name, camera, image, hair_mask,
                          str(image_path), None if mask_path is None else str(mask_path)))
    check_mask_areas({v.name: v.hair_mask for v in views if v.hair_mask is not None},
                     {v.name: v.mask_path for v in views})
    return Capture(tuple(views), str(path))


def _check_size(file_path, image: np.ndarray, camera: Camera) -> None:
    height, width = image.shape[:2]
    if (width, height) != (camera.width, camera.height):
        raise InputError(file_path, f"image is {width}x{height} but the camera file says "
                                    f"{camera.width}x{camera.height}")


def camera_entry(camera: Camera, image: str, mask: str | None = None) -> dict:
    """The JSON object of one view."""
    entry = {"name": camera.name, "image": image}
    if mask is not None:
        entry["mask"] = mask
    entry.update({"width": camera.width, "height": camera.height,
                  "P": [[float(x) for x in row] for row in camera.P],
                  "direction": [float(x) for x in camera.direction]})
    return entry


def write_cameras(path, entries: list[dict]) -> None:
    """Write ``cameras.json`` from :func:`camera_entry` objects, atomically."""
    path = Path(path)
    document = {"format": FORMAT, "version": VERSION, "views": entries}
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    os.replace(partial, path)
