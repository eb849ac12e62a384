"""Which side of the head a photo shows.

In order: what the user said (``--views``, the dialog), the file name (``front``,
``back``, ``left`` or ``right`` as a word in it, e.g. ``anna_left.jpg``), what the photo
shows: a face fitted at a yaw within 45 degrees is the front, beyond it a side; without a
face, a smooth (skin-like, not hair-textured) region on one side of the head makes a
profile facing that way, else the photo is the back.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from hairstudio.photos.camera_guess import head_rows

#: The views a photo can be, in the order ``cameras.json`` lists them.
VIEW_NAMES = ("front", "back", "left", "right")

#: Share of the head's pixels that must be smooth, and how far (a fraction of the head's
#: width) their centre must lie to one side, for a profile.
PROFILE_SMOOTH_SHARE = 0.12
PROFILE_OFFSET = 0.10


def view_from_file_name(path) -> str | None:
    """The view a file name states (a whole word, any case), or ``None``."""
    words = set(re.split(r"[^a-z]+", Path(path).stem.lower()))
    named = [name for name in VIEW_NAMES if name in words]
    return named[0] if len(named) == 1 else None


def texture_energy(rgb: np.ndarray, scale: float) -> np.ndarray:
    """Local strength of fine detail (hair strands), per pixel.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    scale : float
        Pixels per metre: the filters are sized in millimetres (blur 0.5 mm, window 2 mm).

    Returns
    -------
    (H, W) float32
        RMS of the Laplacian of the grey image over a 2 mm window (0-1 grey levels).
    """
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    blur = max(0.6, 0.0005 * scale)
    laplacian = cv2.Laplacian(cv2.GaussianBlur(grey, (0, 0), blur), cv2.CV_32F)
    return np.sqrt(cv2.GaussianBlur(laplacian * laplacian, (0, 0), max(1.0, 0.002 * scale)))


def view_without_face(rgb: np.ndarray, person: np.ndarray, scale: float,
                      smooth_level: float = 0.01) -> str:
    """``"left"``, ``"right"`` or ``"back"`` for a photo without a face.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    person : (H, W) bool
        The person's silhouette.
    scale : float
        Pixels per metre.
    smooth_level : float, default: 0.01
        Texture energy (:func:`texture_energy`) below which a pixel is smooth.
    """
    first, last = head_rows(person, scale, 0.0, 0.22)
    zone = np.zeros_like(person)
    zone[first:last] = person[first:last]
    if not zone.any():
        return "back"
    smooth = zone & (texture_energy(rgb, scale) < smooth_level)
    columns = np.flatnonzero(zone.any(axis=0))
    centre, span = (columns[0] + columns[-1]) / 2, max(1, columns[-1] - columns[0])
    if smooth.sum() < PROFILE_SMOOTH_SHARE * zone.sum():
        return "back"
    offset = (np.nonzero(smooth)[1].mean() - centre) / span
    if abs(offset) < PROFILE_OFFSET:
        return "back"
    # A left view (the subject's left side) sees the face on the image's left.
    return "left" if offset < 0 else "right"
