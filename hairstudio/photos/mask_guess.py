"""First-guess hair masks: the segment stage's GrabCut with the cues a real photo gives.

The labels GrabCut starts from, strongest first: outside the person's silhouette (grown by
1.5 % of the image) is surely not hair, nor is the face inside its landmarks (eyes, nose,
mouth and cheeks: the face oval below the brows, shrunk by a tenth), nor anything farther
from the scalp than the hair may reach (:data:`HAIR_REACH`); the silhouette above the
fitted head's top is surely hair where it rises at least 4 mm above it; the scalp's
silhouette grown by 2 cm is probably hair, the reference head's face probably not. The
user's strokes, applied later by the segment stage, override every one of them.
"""

from __future__ import annotations

import cv2
import numpy as np

from hairstudio.render import render_mesh_depth
from hairstudio.stages.inputs.segment import _largest_components

#: How far hair may reach from the scalp's outline in the image, metres, per hair length.
HAIR_REACH = {"short": 0.10, "medium": 0.25, "long": 0.50}

#: MediaPipe face-mesh indices of the face oval, in order around it.
FACE_OVAL = (10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378,
             400, 377, 152, 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54,
             103, 67, 109)
#: Brow landmarks: the surely-not-hair face starts below the lower of them.
BROWS = (105, 334)

#: Radius of the closing that fills the gaps between strands in the mask, metres.
CLOSING_METRES = 0.004

#: Seed of OpenCV's random generator before each GrabCut (its k-means start).
GRABCUT_SEED = 0

#: Longest side GrabCut runs at, pixels (the mask is scaled back up to the photo).
GRABCUT_SIZE = 640


def face_not_hair(landmarks: np.ndarray, shape) -> np.ndarray:
    """The face below the brows, from MediaPipe's landmarks: surely not hair.

    Parameters
    ----------
    landmarks : (468, 2) float64, pixels
    shape : (int, int)
        ``(H, W)`` of the photo.

    Returns
    -------
    (H, W) bool
    """
    oval = landmarks[list(FACE_OVAL)]
    centre = oval.mean(axis=0)
    shrunk = centre + 0.9 * (oval - centre)
    region = np.zeros(shape, np.uint8)
    cv2.fillPoly(region, [np.round(shrunk).astype(np.int32)], 1)
    brow = landmarks[list(BROWS)]
    # Cut along the brow line (it turns with the head's roll).
    along = brow[1] - brow[0]
    normal = np.array([-along[1], along[0]]) / max(np.linalg.norm(along), 1e-9)
    if normal @ (landmarks[152] - brow[0]) < 0:
        normal = -normal
    rows, columns = np.mgrid[:shape[0], :shape[1]]
    below = (columns - brow[:, 0].mean()) * normal[0] + (rows - brow[:, 1].mean()) * normal[1] > 0
    return region.astype(bool) & below


def guess_hair_mask(rgb: np.ndarray, camera, head, person: np.ndarray,
                    face_landmarks: np.ndarray | None = None, hair_length: str = "medium",
                    iterations: int = 5) -> np.ndarray:
    """A first-guess hair mask of one photo.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    camera : Camera
        The first-guess camera of this photo.
    head : HeadModel
        The reference head (its mesh and scalp).
    person : (H, W) bool
        The person's silhouette.
    face_landmarks : (468, 2) float64, optional
        MediaPipe's face landmarks, pixels.
    hair_length : {"short", "medium", "long"}
    iterations : int, default: 5
        GrabCut iterations.

    Returns
    -------
    (H, W) bool
        Hair.
    """
    height, width = rgb.shape[:2]
    scale = camera.pixels_per_metre
    head_depth = render_mesh_depth(head.mesh, camera)
    scalp_depth = render_mesh_depth(head.scalp, camera)
    on_head = np.isfinite(head_depth)
    scalp = np.isfinite(scalp_depth)
    reference_face = on_head & ~(scalp_depth <= head_depth + 1e-3)

    def grown(mask, metres):
        """``mask`` grown by ``metres`` (a distance transform: quick for any radius)."""
        return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5) <= metres * scale

    scalp_far = cv2.distanceTransform((~scalp).astype(np.uint8), cv2.DIST_L2, 5) / scale
    person_grown = grown(person, 0.015 * height / scale)
    labels = np.full((height, width), cv2.GC_PR_BGD, np.uint8)
    labels[grown(scalp, 0.02) & ~reference_face] = cv2.GC_PR_FGD
    labels[_over_the_crown(person, on_head, scale)] = cv2.GC_FGD
    labels[~person_grown | (scalp_far > HAIR_REACH[hair_length])] = cv2.GC_BGD
    if face_landmarks is not None:
        labels[face_not_hair(face_landmarks, (height, width))] = cv2.GC_BGD
    if float(camera.direction @ np.array([0.0, 0.0, -1.0])) > np.cos(np.radians(45.0)):
        labels[_below_the_chin(head, camera)] = cv2.GC_BGD
    hair = _grabcut(rgb, labels, iterations)
    # Solid like a painted mask: the gaps between strands (at the tips, at the hairline)
    # closed, since the strands' mask constraint cuts every strand that leaves a mask.
    hair = _closed(hair, max(1, int(round(CLOSING_METRES * scale))))
    hair &= person_grown & ~(labels == cv2.GC_BGD) | (labels == cv2.GC_FGD)
    return _largest_components(hair) if hair.any() else hair


def _closed(mask: np.ndarray, radius: int) -> np.ndarray:
    """Morphological closing by a disc of ``radius`` pixels."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)


def _below_the_chin(head, camera, chin_y: float = -0.10, neck_half_width: float = 0.045):
    """In a front view, the neck's columns below the chin (and the chest below): not hair."""
    height, width = camera.height, camera.width
    corners = camera.project(np.array([[-neck_half_width, chin_y, 0.0], [neck_half_width, chin_y, 0.0],
                                       [neck_half_width, chin_y - 1.0, 0.0],
                                       [-neck_half_width, chin_y - 1.0, 0.0]]))
    region = np.zeros((height, width), np.uint8)
    cv2.fillPoly(region, [np.round(corners).astype(np.int32)], 1)
    return region.astype(bool)


def _over_the_crown(person: np.ndarray, on_head: np.ndarray, scale: float,
                    least_metres: float = 0.004) -> np.ndarray:
    """Silhouette pixels above the fitted head's outline, where it rises at least 4 mm."""
    columns = np.flatnonzero(on_head.any(axis=0))
    region = np.zeros_like(person)
    if columns.size == 0:
        return region
    head_top = np.where(on_head.any(axis=0), on_head.argmax(axis=0), person.shape[0])
    rows = np.arange(person.shape[0])[:, None]
    above = (rows < head_top[None, :] - least_metres * scale) & person
    # Only the columns over the upper head: the top third of its width each side.
    middle = (columns[0] + columns[-1]) / 2
    half = (columns[-1] - columns[0]) / 2
    keep = np.abs(np.arange(person.shape[1]) - middle) <= 0.6 * half
    region[:, keep] = above[:, keep]
    return region


def _grabcut(rgb: np.ndarray, labels: np.ndarray, iterations: int, margin: float = 0.08) -> np.ndarray:
    """GrabCut in the box of the undecided pixels (grown by ``margin`` of its size), at most
    :data:`GRABCUT_SIZE` pixels on its longest side; the mask at full size."""
    hair = np.zeros(labels.shape, bool)
    if not ((labels == cv2.GC_PR_FGD) | (labels == cv2.GC_FGD)).any():
        return hair
    rows, columns = np.nonzero(labels != cv2.GC_BGD)
    pad = int(margin * max(np.ptp(rows), np.ptp(columns)))
    top, bottom = max(0, rows.min() - pad), min(labels.shape[0], rows.max() + pad + 1)
    left, right = max(0, columns.min() - pad), min(labels.shape[1], columns.max() + pad + 1)
    box_labels = labels[top:bottom, left:right]
    box_rgb = rgb[top:bottom, left:right]
    height, width = box_labels.shape
    factor = min(1.0, GRABCUT_SIZE / max(height, width))
    size = (max(1, round(width * factor)), max(1, round(height * factor)))
    small = cv2.resize(box_rgb, size, interpolation=cv2.INTER_AREA) if factor < 1 else box_rgb
    small_labels = (cv2.resize(box_labels, size, interpolation=cv2.INTER_NEAREST) if factor < 1
                    else box_labels.copy())
    models = np.zeros((1, 65)), np.zeros((1, 65))
    # GrabCut starts its colour models by k-means on OpenCV's global random generator: seeded,
    # the same photos give the same mask whatever ran before in the process.
    cv2.setRNGSeed(GRABCUT_SEED)
    cv2.grabCut(np.ascontiguousarray(small[..., ::-1]), small_labels, None, *models, iterations,
                cv2.GC_INIT_WITH_MASK)
    probability = ((small_labels == cv2.GC_FGD) | (small_labels == cv2.GC_PR_FGD)).astype(np.float32)
    if factor < 1:
        probability = cv2.resize(probability, (width, height), interpolation=cv2.INTER_LINEAR)
    hair[top:bottom, left:right] = probability >= 0.5
    # Strong labels stay as they were given.
    hair[labels == cv2.GC_BGD] = False
    hair[labels == cv2.GC_FGD] = True
    return hair
