"""The naive baseline: strands grown straight from the photos, a yardstick for the paper's.

Nothing of the paper's pipeline (no database, no texture, no 3D field): the visual hull of
the masks (a voxel the head hides from a view is not carved by it), Gabor orientation maps
of the photos, and strands grown from the scalp in small steps. Each step goes the way that
best agrees with the orientation maps of the views that see the point, leaning on the
previous step and toward gravity; the point is pushed back into the hull and out of the
head, and the strand stops where it leaves the hull for good.

If this beats the paper's pipeline on strand accuracy, something in the pipeline loses what
the photos show (issue 13, item 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy import ndimage

from hairstudio.core.strands import Strands
from hairstudio.render import render_mesh_depth
from hairstudio.stages.orientation.gabor import orientation_field
from hairstudio.stages.shape.visual_hull import visual_hull
from hairstudio.stages.strands.grow import sample_roots
from hairstudio.stages.strands.tracing import _gradient, _scalar


@dataclass(frozen=True)
class NaiveParams:
    """Parameters of the naive baseline.

    Attributes
    ----------
    voxel : float, default: 0.003
        Edge of the visual hull's voxels, metres.
    strand_count : int, default: 10000
    step : float, default: 0.002
        Growth step, metres.
    max_length : float, default: 0.8
        Longest strand, metres.
    max_turn_degrees : float, default: 30.0
        Largest turn from one step to the next.
    inertia : float, default: 0.3
        Weight of keeping the previous step's direction (the orientation maps weigh 1).
    gravity : float, default: 0.15
        Weight of going down.
    head_margin : float, default: 0.001
        Distance kept from the head, metres.
    seed : int, default: 0
    """

    voxel: float = 0.003
    strand_count: int = 10000
    step: float = 0.002
    max_length: float = 0.8
    max_turn_degrees: float = 30.0
    inertia: float = 0.3
    gravity: float = 0.15
    head_margin: float = 0.001
    seed: int = 0


def candidate_directions(count: int = 400) -> np.ndarray:
    """(count, 3) float64 unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    index = np.arange(count) + 0.5
    polar = np.arccos(1.0 - 2.0 * index / count)
    azimuth = np.pi * (1.0 + 5.0 ** 0.5) * index
    return np.stack([np.cos(azimuth) * np.sin(polar), np.cos(polar),
                     np.sin(azimuth) * np.sin(polar)], axis=1)


@njit(cache=True, parallel=True)
def _grow(roots, normals, candidates, projections, image_axes, angles, confidences, masks,
          head_depths, depth_axes, hull_distance, hull_origin, hull_spacing, head_distance,
          head_origin, head_spacing, step, max_steps, min_cos, inertia, gravity, head_margin,
          out_points, out_counts):
    """Grow one strand per root (see the module's notes); fills out_points and out_counts."""
    views = projections.shape[0]
    for s in prange(roots.shape[0]):
        px = roots[s, 0] + head_margin * normals[s, 0]
        py = roots[s, 1] + head_margin * normals[s, 1]
        pz = roots[s, 2] + head_margin * normals[s, 2]
        dx, dy, dz = normals[s, 0], normals[s, 1], normals[s, 2]
        out_points[s, 0, 0], out_points[s, 0, 1], out_points[s, 0, 2] = roots[s, 0], roots[s, 1], roots[s, 2]
        count = 1
        outside = 0
        # What each view says here: its orientation as a world vector, times its confidence.
        seen = np.zeros((views, 3))
        weight = np.zeros(views)
        for _ in range(max_steps):
            for v in range(views):
                weight[v] = 0.0
                u = projections[v, 0, 0] * px + projections[v, 0, 1] * py + projections[v, 0, 2] * pz + projections[v, 0, 3]
                w = projections[v, 1, 0] * px + projections[v, 1, 1] * py + projections[v, 1, 2] * pz + projections[v, 1, 3]
                col, row = int(round(u)), int(round(w))
                if row < 0 or col < 0 or row >= masks.shape[1] or col >= masks.shape[2]:
                    continue
                if not masks[v, row, col]:
                    continue
                depth = depth_axes[v, 0] * px + depth_axes[v, 1] * py + depth_axes[v, 2] * pz
                if depth > head_depths[v, row, col]:
                    continue  # behind the head: this view does not see it
                angle = angles[v, row, col]
                ca, sa = math.cos(angle), math.sin(angle)
                for a in range(3):
                    seen[v, a] = ca * image_axes[v, 0, a] + sa * image_axes[v, 1, a]
                weight[v] = confidences[v, row, col]
            best, best_score = -1, -1e30
            for k in range(candidates.shape[0]):
                cx, cy, cz = candidates[k, 0], candidates[k, 1], candidates[k, 2]
                along = cx * dx + cy * dy + cz * dz
                if along < min_cos:
                    continue
                score = inertia * along - gravity * cy
                for v in range(views):
                    if weight[v] > 0.0:
                        agree = cx * seen[v, 0] + cy * seen[v, 1] + cz * seen[v, 2]
                        score += weight[v] * agree * agree
                if score > best_score:
                    best, best_score = k, score
            if best < 0:
                break
            dx, dy, dz = candidates[best, 0], candidates[best, 1], candidates[best, 2]
            px, py, pz = px + step * dx, py + step * dy, pz + step * dz
            # Out of the head.
            inside = _scalar(head_distance, head_origin, head_spacing, px, py, pz, 1.0)
            if inside < head_margin:
                gx, gy, gz = _gradient(head_distance, head_origin, head_spacing, px, py, pz, 1.0)
                push = head_margin - inside
                px, py, pz = px + push * gx, py + push * gy, pz + push * gz
            # Back into the hull; a strand that stays out for three steps has left it.
            off = _scalar(hull_distance, hull_origin, hull_spacing, px, py, pz, 1.0)
            if off > 0.0:
                outside += 1
                if outside > 3 or off > 2.0 * hull_spacing:
                    break
                gx, gy, gz = _gradient(hull_distance, hull_origin, hull_spacing, px, py, pz, 1.0)
                px, py, pz = px - off * gx, py - off * gy, pz - off * gz
            else:
                outside = 0
            out_points[s, count, 0], out_points[s, count, 1], out_points[s, count, 2] = px, py, pz
            count += 1
        out_counts[s] = count


def hull_signed_distance(occupancy) -> np.ndarray:
    """(NX, NY, NZ) float32 metres to the hull's surface, negative inside."""
    inside = occupancy.values > 0.5
    outside = ndimage.distance_transform_edt(~inside) - ndimage.distance_transform_edt(inside)
    return (outside * occupancy.spacing).astype(np.float32)


def naive_strands(images: dict, masks: dict, cameras: dict, head, params: NaiveParams = NaiveParams()):
    """Grow the naive baseline's strands.

    Parameters
    ----------
    images : dict of str to (H, W, 3) uint8
        The photos.
    masks : dict of str to (H, W) bool
        Their hair masks.
    cameras : dict of str to Camera
    head : HeadModel
    params : NaiveParams

    Returns
    -------
    Strands
        Roots on the scalp (where the hull reaches it), metres.
    """
    names = list(masks)
    extent_guess = visual_hull(masks, cameras, head, voxel_count=20)
    extent = float(np.max(extent_guess.upper - extent_guess.origin))
    hull = visual_hull(masks, cameras, head, voxel_count=max(20, int(round(extent / params.voxel))))
    hull_distance = hull_signed_distance(hull)
    height = max(masks[n].shape[0] for n in names)
    width = max(masks[n].shape[1] for n in names)
    stack_mask = np.zeros((len(names), height, width), bool)
    angles = np.zeros((len(names), height, width), np.float32)
    confidences = np.zeros((len(names), height, width), np.float32)
    head_depths = np.full((len(names), height, width), np.inf, np.float32)
    projections = np.zeros((len(names), 2, 4))
    image_axes = np.zeros((len(names), 2, 3))
    depth_axes = np.zeros((len(names), 3))
    for index, name in enumerate(names):
        camera, hair_mask = cameras[name], masks[name]
        h, w = hair_mask.shape
        stack_mask[index, :h, :w] = hair_mask
        angle, confidence = orientation_field(images[name])
        angles[index, :h, :w], confidences[index, :h, :w] = angle, confidence
        head_depths[index, :h, :w] = render_mesh_depth(head.occluder, camera)  # and the body
        projections[index] = camera.P
        image_axes[index] = camera.right, camera.up
        depth_axes[index] = camera.direction
    rng = np.random.default_rng(params.seed)
    roots, normals = sample_roots(head.scalp, params.strand_count, rng)
    # Only roots the hull reaches grow hair (the bald parts of the scalp stay bald).
    above = roots + normals * (params.head_margin + params.voxel)
    reached = hull.sample(above, order=1) > 0.25
    roots, normals = roots[reached], normals[reached]
    head_distance = head.signed_distance_volume()
    max_steps = int(math.ceil(params.max_length / params.step))
    points = np.zeros((len(roots), max_steps + 1, 3), np.float32)
    counts = np.zeros(len(roots), np.int64)
    _grow(np.ascontiguousarray(roots, np.float64), np.ascontiguousarray(normals, np.float64),
          candidate_directions(), projections, image_axes, angles, confidences, stack_mask,
          head_depths, depth_axes, hull_distance, hull.origin.astype(np.float64),
          float(hull.spacing), head_distance.values, head_distance.origin.astype(np.float64),
          float(head_distance.spacing), params.step, max_steps,
          math.cos(math.radians(params.max_turn_degrees)), params.inertia, params.gravity,
          params.head_margin, points, counts)
    keep = counts >= 2
    return Strands.from_list([points[i, :counts[i]] for i in np.flatnonzero(keep)])
