"""``segment``: a hair mask per view (paper Sec. 4).

Views that come with a mask keep it (strokes still edit it); the others are segmented with
GrabCut, started from where the reference head and the camera say the hair should be.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import render_mesh_depth

HAIR, NOT_HAIR = "hair", "not_hair"


@dataclass(frozen=True)
class SegmentParams:
    """Parameters of ``segment``.

    Attributes
    ----------
    strokes : tuple of (view, kind, ((u, v), ...)), default: ()
        User strokes: ``kind`` is ``"hair"`` or ``"not_hair"``; pixel coordinates.
    stroke_width : int, default: 9
        Brush diameter of a stroke, pixels.
    grabcut_iterations : int, default: 5
    """

    strokes: tuple = ()
    stroke_width: int = 9
    grabcut_iterations: int = 5


def _stroke_image(shape, polylines, width: int) -> np.ndarray:
    canvas = np.zeros(shape, dtype=np.uint8)
    for line in polylines:
        points = np.round(np.asarray(line, dtype=np.float64)).astype(np.int32).reshape(-1, 1, 2)
        if len(points) == 1:
            cv2.circle(canvas, tuple(points[0, 0]), max(1, width // 2), 1, -1)
        else:
            cv2.polylines(canvas, [points], False, 1, thickness=width)
    return canvas.astype(bool)


def predicted_hair_region(head, camera) -> tuple[np.ndarray, np.ndarray]:
    """Where hair may be and where the face is, from the head seen by ``camera``.

    Returns
    -------
    probable_hair : (H, W) bool
        The scalp's silhouette grown by about 6 cm, above the chin.
    face : (H, W) bool
        Head pixels whose front-most surface is not scalp.
    """
    head_depth = render_mesh_depth(head.mesh, camera)
    scalp_depth = render_mesh_depth(head.scalp, camera)
    head_mask = np.isfinite(head_depth)
    face = head_mask & ~(scalp_depth <= head_depth + 1e-3)
    grow_px = max(3, int(round(0.06 * camera.pixels_per_metre)))
    scalp_mask = np.isfinite(scalp_depth).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow_px + 1, 2 * grow_px + 1))
    probable_hair = cv2.dilate(scalp_mask, kernel).astype(bool) & ~face
    return probable_hair, face


def grabcut_hair(image: np.ndarray, probable_hair: np.ndarray, face: np.ndarray,
                 hair_strokes: np.ndarray, not_hair_strokes: np.ndarray, iterations: int) -> np.ndarray:
    """GrabCut of an RGB image seeded by a predicted region and strokes.

    Returns
    -------
    (H, W) bool hair mask
    """
    # Only the image's border is surely background: long hair reaches far below the scalp,
    # so everything else is left for GrabCut's colour models to decide.
    labels = np.full(image.shape[:2], cv2.GC_PR_BGD, dtype=np.uint8)
    border = max(2, min(image.shape[:2]) // 100)
    labels[:border], labels[-border:], labels[:, :border], labels[:, -border:] = (cv2.GC_BGD,) * 4
    labels[probable_hair] = cv2.GC_PR_FGD
    labels[face] = cv2.GC_PR_BGD
    labels[hair_strokes] = cv2.GC_FGD
    labels[not_hair_strokes] = cv2.GC_BGD
    if not (labels == cv2.GC_PR_FGD).any() and not (labels == cv2.GC_FGD).any():
        return np.zeros(image.shape[:2], dtype=bool)
    background_model = np.zeros((1, 65), np.float64)
    foreground_model = np.zeros((1, 65), np.float64)
    cv2.grabCut(np.ascontiguousarray(image[..., ::-1]), labels, None, background_model,
                foreground_model, iterations, cv2.GC_INIT_WITH_MASK)
    return (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)


class Segment(Stage):
    """Hair masks per view: the given masks edited by strokes, else GrabCut."""

    name, version = "segment", 1
    inputs = ("capture", "head")
    Params = SegmentParams

    def run(self, inputs, params: SegmentParams):
        capture, head = inputs["capture"], inputs["head"]
        masks: dict[str, np.ndarray] = {}
        for index, view in enumerate(capture.views):
            yield Progress(index / len(capture.views), f"segmenting {view.name}")
            shape = view.image.shape[:2]
            strokes = {kind: _stroke_image(shape, [line for v, k, line in params.strokes
                                                   if v == view.name and k == kind],
                                           params.stroke_width)
                       for kind in (HAIR, NOT_HAIR)}
            if view.hair_mask is not None:
                hair_mask = (view.hair_mask | strokes[HAIR]) & ~strokes[NOT_HAIR]
            else:
                probable_hair, face = predicted_hair_region(head, view.camera)
                hair_mask = grabcut_hair(view.image, probable_hair, face, strokes[HAIR],
                                         strokes[NOT_HAIR], params.grabcut_iterations)
                hair_mask = _largest_components(hair_mask)
            if not hair_mask.any():
                raise InputError(view.image_path or view.name,
                                 "found no hair in this view: give a mask or draw hair strokes")
            masks[view.name] = hair_mask
        return masks


def _largest_components(mask: np.ndarray, keep_fraction: float = 0.05) -> np.ndarray:
    """Drop specks: keep connected parts of at least ``keep_fraction`` of the largest."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if count <= 1:
        return mask
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.zeros(count, dtype=bool)
    keep[1:] = areas >= keep_fraction * areas.max()
    return keep[labels]
