"""Results projected into the photos, as RGBA overlays; the head's silhouette for the camera tool.

Uses the project's software renderers (:mod:`hairstudio.render`). Qt-free.
"""

from __future__ import annotations

import cv2
import numpy as np

from hairstudio.gui.layers import as_strands, is_mesh
from hairstudio.render import render_mesh_mask, render_strands_mask
from hairstudio.stages.inputs.cameras import adjusted_camera

#: Strands drawn into a photo overlay at most (a fixed subset: a photo is small on screen).
OVERLAY_STRANDS = 1500
MASK_COLOUR = (255, 70, 170)
RESULT_COLOUR = (80, 220, 255)
HEAD_COLOUR = (255, 210, 60)


def _subset(strands, count: int):
    total = len(strands.offsets) - 1
    if total <= count or not hasattr(strands, "subset"):
        return strands
    return strands.subset(np.linspace(0, total - 1, count).astype(np.int64))


def _splat(points: np.ndarray, camera, radius: int) -> np.ndarray:
    mask = np.zeros((camera.height, camera.width), dtype=np.uint8)
    pixels = np.rint(camera.project(points)).astype(np.int64)
    inside = ((pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width)
              & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.height))
    mask[pixels[inside, 1], pixels[inside, 0]] = 1
    if radius > 0:
        mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                          (2 * radius + 1, 2 * radius + 1)))
    return mask.astype(bool)


def _closed(mask: np.ndarray, camera, metres: float = 0.004) -> np.ndarray:
    """A sparse mask (a subset of strands) closed into the silhouette it stands for."""
    size = max(3, int(round(metres * camera.pixels_per_metre)) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)


def _volume_mask(volume, camera) -> np.ndarray:
    values = np.asarray(volume.values)
    if values.ndim == 4:
        inside = np.linalg.norm(values, axis=-1) > 0.5
    else:
        inside = values > 0.5
    points = np.asarray(volume.origin) + volume.spacing * np.argwhere(inside)
    radius = int(np.ceil(0.6 * volume.spacing * camera.pixels_per_metre))
    return _splat(points, camera, radius)


def result_mask(node: str, result, camera, surface=None, head=None) -> np.ndarray | None:
    """(H, W) bool pixels a stage's result covers in ``camera``'s photo, or None.

    Duck-typed like :func:`hairstudio.gui.layers.layers_for`; ``surface`` is the remesh
    result that texture results live on.
    """
    if result is None:
        return None
    if isinstance(result, dict):
        if node == "cameras" and head is not None:
            return render_mesh_mask(head.mesh, camera)
        return None
    strands = as_strands(result)
    if strands is not None:
        return _closed(render_strands_mask(_subset(strands, OVERLAY_STRANDS), camera, width_px=2.0),
                       camera)
    mesh = getattr(result, "mesh", None)
    if mesh is not None and is_mesh(mesh):
        return render_mesh_mask(mesh, camera)
    if hasattr(result, "color") or isinstance(getattr(result, "direction", None), np.ndarray):
        return render_mesh_mask(surface.mesh, camera) if surface is not None else None
    direction = getattr(result, "direction", None)
    if direction is not None and hasattr(direction, "values"):
        occupancy = getattr(result, "occupancy", None)
        return _volume_mask(occupancy if occupancy is not None else direction, camera)
    if is_mesh(result):
        return render_mesh_mask(result, camera)
    occupancy = getattr(result, "occupancy", None)
    if occupancy is not None and hasattr(occupancy, "values"):
        return _volume_mask(occupancy, camera)
    return None


def mask_overlay(mask: np.ndarray, colour=MASK_COLOUR, fill_alpha: int = 80,
                 outline_alpha: int = 255, thickness: int | None = None) -> np.ndarray:
    """(H, W, 4) uint8 RGBA: a translucent fill of ``mask`` and its outline.

    The outline is ``thickness`` pixels (default: a 200th of the width, so that it still
    shows on a photo drawn a third of its size).
    """
    if thickness is None:
        thickness = max(2, int(round(mask.shape[1] / 200)))
    overlay = np.zeros(mask.shape + (4,), dtype=np.uint8)
    overlay[mask] = (*colour, fill_alpha)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    outline = np.zeros(mask.shape, dtype=np.uint8)
    cv2.drawContours(outline, contours, -1, 1, thickness)
    overlay[outline.astype(bool)] = (*colour, outline_alpha)
    return overlay


def silhouette_contours(head, camera) -> list[np.ndarray]:
    """The head's silhouette outlines in ``camera``'s photo: (N, 2) float pixel polygons."""
    mask = render_mesh_mask(head.mesh, camera).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [c.reshape(-1, 2).astype(np.float64) for c in contours if len(c) >= 3]


def adjust_pixels(pixels: np.ndarray, camera, adjustment) -> np.ndarray:
    """Where pixels of ``camera`` land under ``adjustment`` (the cameras stage's similarity).

    Goes through the world (unproject, then project with the adjusted camera), so it is the
    stage's own :func:`~hairstudio.stages.inputs.cameras.adjusted_camera` and cannot disagree with it.
    """
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    origins, _ = camera.unproject(pixels)
    return adjusted_camera(camera, adjustment).project(origins)
