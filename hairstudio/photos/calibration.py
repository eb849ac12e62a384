"""Where MediaPipe's face landmarks lie on the reference head.

The face-landmark model's 468 points have no published 3D positions on *our* head, and
hand-placed ones (eye corners, nose tip, ...) disagree with where the model puts them by
several millimetres (on the bundled sample the hand-placed set made the fitted head 12 %
too small). So the head itself is shown to the model: the bare reference head, drawn by
the project's renderer (skin tone, studio grey), bare and wearing four database hairstyles and their mirror images
(:data:`CALIBRATION_STYLES`: hair around a face moves the model's points), is rendered from
the front at three sizes; the model's points are
taken back through the known camera onto the head's surface and averaged. The points of
the face's outline (they slide over the cheek as the head turns) are left out.
``tools/calibrate-landmarks.py`` writes the result into ``resources/models/``.
"""

from __future__ import annotations

import functools
import itertools
import json
from pathlib import Path

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.photos.detect import Detector
from hairstudio.photos.mask_guess import FACE_OVAL
from hairstudio.core.strands import Strands
from hairstudio.render import render_mesh_depth, render_strands_shaded
from hairstudio.resources import RESOURCES

#: The calibrated landmarks: ``{"indices": [...], "points": [[x, y, z], ...]}``, metres.
LANDMARKS_FILE = RESOURCES / "models" / "head_landmarks.json"



#: Database hairstyles the head wears while calibrating (besides none): a buzz cut, a
#: chin-length bob over the ears, a short cut with a fringe, short sides.
CALIBRATION_STYLES = ("proc-000", "proc-001", "proc-004", "proc-006")


def calibration_hair(head, strand_count: int = 3000) -> list:
    """The hair the head wears while calibrating: none, then :data:`CALIBRATION_STYLES` and
    their mirror images (left and right swapped, so that side partings do not turn the fit)."""
    from hairstudio.database.procedural import grow_style
    from hairstudio.database.styles import database_styles

    entries = {entry.id: entry for entry in database_styles(8)}
    hair = [Strands(np.zeros((0, 3), np.float32), np.zeros(1, np.int64))]
    for name in CALIBRATION_STYLES:
        strands = grow_style(head, entries[name].style, strand_count, seed=entries[name].seed)
        mirrored = strands.points * np.array([-1.0, 1.0, 1.0], np.float32)
        hair += [strands, Strands(mirrored, strands.offsets)]
    return hair


def calibrate_landmarks(head, scales=(1800.0, 2300.0, 2800.0), size: int = 800) -> dict:
    """Landmark positions on ``head`` (see the module's docstring).

    Returns
    -------
    dict
        ``indices``: the landmark numbers kept; ``points``: (N, 3) metres, as lists;
        ``spread``: RMS distance of the renders' points from their mean, metres.
    """
    detector = Detector()
    keep = np.setdiff1d(np.arange(468), np.array(FACE_OVAL))
    gathered = []
    for scale, strands in itertools.product(scales, calibration_hair(head)):
        camera = Camera.standard("front", scale, (0.0, 0.0, 0.0), size, size,
                                 principal=((size - 1) / 2, (size - 1) / 2 - 0.04 * scale))
        depth = render_mesh_depth(head.mesh, camera)
        image = render_strands_shaded(strands, camera, head_mesh=head.mesh)
        face = detector.face(image)
        if face is None:
            continue
        pixels = face.landmarks[keep]
        rows = np.clip(np.round(pixels[:, 1]).astype(int), 0, size - 1)
        columns = np.clip(np.round(pixels[:, 0]).astype(int), 0, size - 1)
        origins, direction = camera.unproject(pixels)
        points = origins + depth[rows, columns, None].astype(np.float64) * direction
        gathered.append(points)
    gathered = np.array(gathered)
    valid = np.isfinite(gathered).all(axis=(0, 2))
    mean = gathered[:, valid].mean(axis=0)
    spread = float(np.sqrt(((gathered[:, valid] - mean) ** 2).sum(axis=2).mean()))
    return {"indices": keep[valid].tolist(), "points": mean.round(6).tolist(), "spread": spread}


@functools.lru_cache(maxsize=2)
def load_landmarks(path: Path = LANDMARKS_FILE) -> tuple[np.ndarray, np.ndarray]:
    """The calibrated landmarks: ``(indices (N,) int, points (N, 3) float64 metres)``."""
    document = json.loads(Path(path).read_text(encoding="utf-8"))
    return np.array(document["indices"], dtype=np.int64), np.array(document["points"], dtype=np.float64)
