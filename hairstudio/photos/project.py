"""``hairstudio new``: a project folder from one to four photos, with first guesses.

:func:`analyse_photos` reads the photos, finds the person and the face, settles each
photo's view and guesses its camera and hair mask; :func:`write_project` writes the folder
(``<view>.png``, ``<view>_mask.png``, ``cameras.json``, an empty ``strokes.json``) into a
hidden sibling and renames it into place, so a failure leaves no half-written project.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import camera_entry, write_cameras
from hairstudio.io.images import write_png
from hairstudio.io.strokes_file import FILE_NAME as STROKES_NAME
from hairstudio.io.strokes_file import Strokes, write_strokes
from hairstudio.photos import camera_guess
from hairstudio.photos.detect import PERSON_PROBABILITY, Detector, Face
from hairstudio.photos.loading import WORKING_SIZE, read_photo
from hairstudio.photos.mask_guess import HAIR_REACH, guess_hair_mask
from hairstudio.photos.views import VIEW_NAMES, view_from_file_name, view_without_face

#: The most photos a project takes: one per standard view.
MAX_PHOTOS = 4

#: The person must cover at least this share of the photo.
MIN_PERSON_SHARE = 0.02

#: Yaws, degrees, a face may be fitted at in a view whose name is known.
YAW_RANGES = {"front": (-45.0, 45.0), "left": (20.0, 90.0), "right": (-90.0, -20.0)}


@dataclass
class PhotoGuess:
    """One photo and what was guessed about it.

    Attributes
    ----------
    path : Path
        The photo the user gave.
    rgb : (H, W, 3) uint8
        The photo, upright, at the working size.
    person : (H, W) bool
        The person's silhouette.
    face : Face or None
    view : str or None
        ``front``, ``back``, ``left`` or ``right``.
    view_source : str
        ``"given"``, ``"file name"`` or ``"photo"``.
    guess : CameraGuess or None
    hair_mask : (H, W) bool or None
    warnings : list of str
    """

    path: Path
    rgb: np.ndarray
    person: np.ndarray
    face: Face | None
    view: str | None = None
    view_source: str = "photo"
    guess: camera_guess.CameraGuess | None = None
    hair_mask: np.ndarray | None = None
    warnings: list = field(default_factory=list)


def parse_views(text: str | None, count: int) -> list[str] | None:
    """``--views front,back`` as a list, checked against the photo count."""
    if text is None:
        return None
    views = [word.strip().lower() for word in text.split(",") if word.strip()]
    for view in views:
        if view not in VIEW_NAMES:
            raise InputError(None, f"--views: unknown view {view!r} (expected "
                                   f"{', '.join(VIEW_NAMES)})")
    if len(views) != count:
        raise InputError(None, f"--views names {len(views)} view{'s' * (len(views) != 1)} for "
                               f"{count} photo{'s' * (count != 1)}")
    return views


def look_at_photos(paths, detector: Detector | None = None,
                   working_size: int = WORKING_SIZE) -> list[PhotoGuess]:
    """Read each photo and find the person and the face in it.

    Raises
    ------
    InputError
        More than four photos, an unreadable or tiny photo, or a photo with no person.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError(None, "no photo given")
    if len(paths) > MAX_PHOTOS:
        raise InputError(paths[MAX_PHOTOS], f"more than {MAX_PHOTOS} photos given (one each for "
                                            "front, back, left and right)")
    detector = detector or Detector()
    photos = []
    for path in paths:
        rgb = read_photo(path, working_size)
        person = _largest_part(detector.person_probability(rgb) >= PERSON_PROBABILITY)
        if person.mean() < MIN_PERSON_SHARE:
            raise InputError(path, "found no person in the photo")
        photos.append(PhotoGuess(path, rgb, person, detector.face(rgb)))
    return photos


def settle_views(photos: list[PhotoGuess], views: list[str] | None, head) -> None:
    """Give every photo its view: ``views``, else its file name, else what it shows.

    Raises
    ------
    InputError
        Two photos of the same view (naming the second one).
    """
    for index, photo in enumerate(photos):
        if views is not None:
            photo.view, photo.view_source = views[index], "given"
        elif view_from_file_name(photo.path) is not None:
            photo.view, photo.view_source = view_from_file_name(photo.path), "file name"
    for photo in photos:
        if photo.view is None and photo.face is not None:
            height, width = photo.rgb.shape[:2]
            photo.guess = camera_guess.fit_face(photo.face, head.mesh, "front", width, height)
            photo.view = camera_guess.view_of_yaw(photo.guess.yaw_degrees)
    scale_per_row = _face_scale_per_row(photos, head)
    for photo in photos:
        if photo.view is None:
            scale = _scale_for(photo, scale_per_row)
            photo.view = view_without_face(photo.rgb, photo.person, scale)
    check_distinct_views(photos)


def check_distinct_views(photos: list[PhotoGuess]) -> None:
    """Raise InputError naming the second of two photos of the same view."""
    seen: dict[str, Path] = {}
    for photo in photos:
        if photo.view in seen:
            raise InputError(photo.path, f"shows the {photo.view} view, as {seen[photo.view].name} "
                                         "does (say which is which with --views)")
        seen[photo.view] = photo.path


def guess_cameras(photos: list[PhotoGuess], head) -> None:
    """A first-guess camera for every photo, faces first (their scale serves the others)."""
    for photo in photos:
        height, width = photo.rgb.shape[:2]
        usable = photo.face is not None and photo.view in YAW_RANGES
        if usable:
            photo.guess = camera_guess.fit_face(photo.face, head.mesh, photo.view, width, height,
                                                yaw_range=YAW_RANGES[photo.view])
        else:
            photo.guess = None
    faced = [p for p in photos if p.guess is not None]
    thickness = [camera_guess.hair_thickness_over_crown(p.guess, p.person, head.mesh)
                 for p in faced]
    thickness = [t for t in thickness if t is not None]
    hair_thickness = float(np.median(thickness)) if thickness else camera_guess.DEFAULT_HAIR_THICKNESS
    scale_per_row = _face_scale_per_row(photos, head)
    for photo in photos:
        if photo.guess is not None:
            continue
        if photo.view == "front":
            photo.warnings.append(f"{photo.path.name}: no face found in this front view; the "
                                  "head is centred on the silhouette (fit it with the Camera tool)")
        scale = _scale_for(photo, scale_per_row)
        photo.guess = camera_guess.fit_silhouette(photo.person, head.mesh, photo.view, scale,
                                                  hair_thickness)


def guess_masks(photos: list[PhotoGuess], head, hair_length: str) -> None:
    """A first-guess hair mask for every photo (its camera guessed first)."""
    for photo in photos:
        landmarks = photo.face.landmarks if photo.face is not None and photo.view != "back" else None
        photo.hair_mask = guess_hair_mask(photo.rgb, photo.guess.camera, head, photo.person,
                                          landmarks, hair_length)
        if not photo.hair_mask.any():
            photo.warnings.append(f"{photo.path.name}: found no hair; paint it with the Hair brush")


def guess_views(paths, views=None, detector: Detector | None = None, head=None,
                working_size: int = WORKING_SIZE) -> list[PhotoGuess]:
    """Read the photos and settle their views (quick: no camera or mask yet).

    Parameters are those of :func:`analyse_photos`.
    """
    detector = detector or Detector()
    head = head or HeadModel.reference()
    photos = look_at_photos(paths, detector, working_size)
    if views is not None and len(views) != len(photos):
        raise InputError(None, f"{len(views)} views named for {len(photos)} photos")
    settle_views(photos, list(views) if views is not None else None, head)
    for photo in photos:
        photo.warnings[:0] = detector.warnings
    return photos


def complete_guesses(photos: list[PhotoGuess], hair_length: str = "medium", head=None) -> None:
    """Cameras and masks for photos whose views are settled (:func:`guess_views`).

    A caller that changed a photo's ``view`` (the window's dialog) calls this after.

    Raises
    ------
    InputError
        Two photos of the same view, or an unknown hair length.
    """
    if hair_length not in HAIR_REACH:
        raise InputError(None, f"--hair-length: expected one of {', '.join(HAIR_REACH)}")
    check_distinct_views(photos)
    head = head or HeadModel.reference()
    guess_cameras(photos, head)
    guess_masks(photos, head, hair_length)


def analyse_photos(paths, views=None, hair_length: str = "medium",
                   detector: Detector | None = None, head=None,
                   working_size: int = WORKING_SIZE) -> list[PhotoGuess]:
    """Every guess :func:`write_project` needs, nothing written.

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        One to four photos.
    views : sequence of str, optional
        The view of each photo (else from file names and the photos).
    hair_length : {"short", "medium", "long"}, default: "medium"
        How far hair may reach from the scalp (:data:`HAIR_REACH`).
    detector : Detector, optional
    head : HeadModel, optional
        Default: the reference head.
    working_size : int, default: WORKING_SIZE
        Longest side of the project's photos, pixels.

    Returns
    -------
    list of PhotoGuess
        In the order of ``paths``.
    """
    head = head or HeadModel.reference()
    photos = guess_views(paths, views, detector, head, working_size)
    complete_guesses(photos, hair_length, head)
    return photos


def write_project(photos: list[PhotoGuess], out_dir) -> Path:
    """Write the project folder; returns its ``cameras.json``.

    The folder must not exist or be empty. Everything is written into a hidden sibling
    folder first and renamed into place at the end.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise InputError(out_dir, "already exists and is not an empty folder (choose a new "
                                  "project folder)")
    parent = out_dir.absolute().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.partial-", dir=parent))
    except OSError as error:
        raise InputError(out_dir, f"cannot create the folder: {error.strerror or error}") from None
    try:
        entries = []
        order = sorted(photos, key=lambda p: VIEW_NAMES.index(p.view))
        for photo in order:
            image_name, mask_name = f"{photo.view}.png", f"{photo.view}_mask.png"
            write_png(staging / image_name, photo.rgb)
            write_png(staging / mask_name, photo.hair_mask)
            entries.append(camera_entry(photo.guess.camera, image_name, mask_name))
        write_strokes(staging / STROKES_NAME, Strokes({}))
        write_cameras(staging / "cameras.json", entries)
        if out_dir.is_dir():
            out_dir.rmdir()
        os.replace(staging, out_dir)
    except OSError as error:
        raise InputError(out_dir, f"cannot write the project: {error.strerror or error}") from None
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(staging)
    return out_dir / "cameras.json"


def new_project(paths, out_dir, views=None, hair_length: str = "medium",
                detector: Detector | None = None) -> tuple[Path, list[PhotoGuess]]:
    """:func:`analyse_photos`, then :func:`write_project`; returns the cameras file and guesses."""
    photos = analyse_photos(paths, views, hair_length, detector)
    return write_project(photos, out_dir), photos


def _face_scale_per_row(photos, head) -> float | None:
    """Median over the photos with a fitted face of pixels per metre per image row."""
    ratios = []
    for photo in photos:
        if photo.face is None or photo.guess is None:
            continue
        ratios.append(photo.guess.camera.pixels_per_metre / photo.rgb.shape[0])
    return float(np.median(ratios)) if ratios else None


def _scale_for(photo: PhotoGuess, scale_per_row: float | None) -> float:
    if scale_per_row is not None:
        return scale_per_row * photo.rgb.shape[0]
    return camera_guess.silhouette_scale(photo.person)


def _largest_part(mask: np.ndarray) -> np.ndarray:
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if count <= 1:
        return mask
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
