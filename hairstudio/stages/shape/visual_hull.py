"""The visual hull of hair masks, aware of the head that hides hair behind it."""

from __future__ import annotations

import numpy as np

from hairstudio.core.volume import Volume
from hairstudio.stages.inputs.projection import occluder_depth


def carve(points: np.ndarray, masks: dict, cameras: dict, head_depths: dict) -> np.ndarray:
    """Which points every view allows to be hair.

    A view allows a point when it projects into the hair mask, or onto the head at a depth
    behind the head's visible surface (hair hidden by the head, e.g. behind the face).

    Parameters
    ----------
    points : (N, 3) float64, metres
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head_depths : dict of str to (H, W) float32
        The head's depth per view (+inf where the head is not).

    Returns
    -------
    (N,) bool
    """
    allowed = np.ones(len(points), dtype=bool)
    for name, hair_mask in masks.items():
        camera = cameras[name]
        pixels = np.rint(camera.project(points)).astype(np.int64)
        u, v = pixels[:, 0], pixels[:, 1]
        inside = (u >= 0) & (v >= 0) & (u < camera.width) & (v < camera.height)
        view_allows = np.zeros(len(points), dtype=bool)
        ui, vi = u[inside], v[inside]
        head_depth = head_depths[name][vi, ui]
        behind_head = np.isfinite(head_depth) & (camera.depth(points[inside]) > head_depth)
        view_allows[inside] = hair_mask[vi, ui] | behind_head
        allowed &= view_allows
    return allowed


def visual_hull(masks: dict, cameras: dict, head, voxel_count: int = 100) -> Volume:
    """Carve the hair volume from the masks.

    Parameters
    ----------
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head : HeadModel
    voxel_count : int, default: 100
        Voxels along the longest side of the hull's bounding box.

    Returns
    -------
    Volume
        Occupancy (NX, NY, NZ) float32, 1 inside the hair (outside the head), else 0.
    """
    head_depths = {name: occluder_depth(head, cameras[name]) for name in masks}
    head_lower, head_upper = head.mesh.bounds()
    # A coarse pass finds the hull's extent, a fine pass carves it.
    coarse = Volume.around(head_lower - [0.3, 0.6, 0.3], head_upper + [0.3, 0.3, 0.3], 0.01)
    occupied = carve(coarse.grid_points(), masks, cameras, head_depths)
    if not occupied.any():
        return coarse
    grid = coarse.grid_points()[occupied]
    lower, upper = grid.min(axis=0) - 0.01, grid.max(axis=0) + 0.01
    spacing = float((upper - lower).max()) / voxel_count
    fine = Volume.around(lower, upper, spacing, margin=2)
    points = fine.grid_points()
    allowed = carve(points, masks, cameras, head_depths)
    outside_head = head.signed_distance_volume().sample(points, fill=1.0) > 0.0
    fine.values = (allowed & outside_head).reshape(fine.shape).astype(np.float32)
    return fine
