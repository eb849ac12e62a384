"""Strands that run as the photos show: the visible vertices moved along the photos' flow.

The direction texture reaches the strands through the 3D field (2.5-4 mm voxels), the
guides' smoothing and the fill, so the strands a photo sees run a few degrees off the
photo's own orientation (issue 13's cases at ``preview``, the input views: 6-27 degrees
between our strands' drawn orientation and the photo's averaged Gabor orientation, 5-25
between the truth's and the photo's). So each strand is moved as little as it can while
every segment that an input view sees turns toward that photo's orientation there, all
views at once:

    E(d) = sum_(v, i seen) w * (n . J_v (x_(i+1) - x_i) / |J_v (x_(i+1) - x_i)|)^2
           + stiffness * sum_i |d_i|^2 + outward_stiffness * sum_i (o_i . d_i)^2
           + bend * sum_i |d_(i-1) - 2 d_i + d_(i+1)|^2,

with ``x = rest + d`` (millimetres), ``J_v`` the view's projection, ``o`` the direction
away from the head (a strand slides along the hair's layer rather than out of it: between
two input views no silhouette would see it leave), ``n`` the image normal of the photo's
orientation (its Gabor angle averaged over ``scale`` with its confidence,
:func:`smoothed_orientation`) and ``w`` that average's confidence. A segment counts as seen
where both its ends lie at most a tolerance behind the strands' front in that view. The
root stays put. The energy is linearised at the current strands and solved strand by
strand (a band matrix, :func:`_align_strands`); the visibility and the photo's samples
are taken again at the moved strands each iteration (the front is drawn once, from the
strands as they come). Where two views see a strand, their constraints lie in different
image planes and fix its 3D direction between them.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit, prange

from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.strands import Strands
from hairstudio.stages.strands.photo_curls import front_depth


def smoothed_orientation(view: np.ndarray, sigma_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A photo's orientation averaged over a Gaussian of ``sigma_px`` pixels.

    Parameters
    ----------
    view : (2, H, W) float32
        Confidence times ``(cos, sin)`` of twice the Gabor angle
        (:func:`~hairstudio.stages.orientation.photo_orientation.view_orientations`).
    sigma_px : float

    Returns
    -------
    angle : (H, W) float32
        Radians, the image angle ``atan2(-dv, du)`` of the averaged orientation.
    weight : (H, W) float32
        The average's length times its coherence (its length over the average of the
        confidences): high where strong, agreeing orientations surround the pixel.
    """
    cos2, sin2 = view[0], view[1]
    sigma_px = max(float(sigma_px), 0.5)
    blurred_cos = cv2.GaussianBlur(np.ascontiguousarray(cos2), (0, 0), sigma_px)
    blurred_sin = cv2.GaussianBlur(np.ascontiguousarray(sin2), (0, 0), sigma_px)
    blurred_confidence = cv2.GaussianBlur(np.hypot(cos2, sin2), (0, 0), sigma_px)
    length = np.hypot(blurred_cos, blurred_sin)
    weight = length * length / np.maximum(blurred_confidence, 1e-6)
    angle = 0.5 * np.arctan2(blurred_sin, blurred_cos)
    return angle.astype(np.float32), weight.astype(np.float32)


#: Half bandwidth of one strand's normal equations (coordinates interleaved per vertex):
#: the bend couples a coordinate with the same one two vertices along, a segment a vertex's
#: coordinates with its neighbour's.
BAND = 6


@njit(cache=True)
def _add(band, row, column, value):
    """Add ``value`` to entry ``(row, column)`` of a symmetric band matrix (lower half)."""
    if column > row:
        row, column = column, row
    band[row, row - column] += value


@njit(cache=True)
def _solve_band(band, rhs, n):
    """Solve ``H x = rhs`` in place for the symmetric positive definite band matrix whose
    lower half ``band[i, i - j]`` holds ``H[i, j]`` (Cholesky, first ``n`` rows)."""
    b = band.shape[1] - 1
    for i in range(n):
        for k in range(max(0, i - b), i + 1):
            total = band[i, i - k]
            for m in range(max(0, i - b, k - b), k):
                total -= band[i, i - m] * band[k, k - m]
            if k == i:
                band[i, 0] = math.sqrt(max(total, 1e-300))
            else:
                band[i, i - k] = total / band[k, 0]
    for i in range(n):
        total = rhs[i]
        for m in range(max(0, i - b), i):
            total -= band[i, i - m] * rhs[m]
        rhs[i] = total / band[i, 0]
    for i in range(n - 1, -1, -1):
        total = rhs[i]
        for m in range(i + 1, min(n, i + b + 1)):
            total -= band[m, m - i] * rhs[m]
        rhs[i] = total / band[i, 0]


@njit(cache=True, parallel=True)
def _near_front(points, P, directions, sizes, front, tolerance, visible):
    """Vertices at most ``tolerance`` (metres) behind ``front`` in each view.

    Parameters
    ----------
    points : (M, 3) float64, metres
    P : (V, 2, 4) float64
    directions : (V, 3) float64
        The views' directions (depth grows along them).
    sizes : (V, 2) int64
        Each view's width and height, pixels.
    front : (V, H, W) float32
        The front-most depth in each view (padded beyond a smaller view), metres.
    tolerance : float
    visible : (V, M) bool, out
    """
    V = P.shape[0]
    for m in prange(points.shape[0]):
        x, y, z = points[m, 0], points[m, 1], points[m, 2]
        for v in range(V):
            u = P[v, 0, 0] * x + P[v, 0, 1] * y + P[v, 0, 2] * z + P[v, 0, 3]
            w = P[v, 1, 0] * x + P[v, 1, 1] * y + P[v, 1, 2] * z + P[v, 1, 3]
            if not (u >= 0.0 and w >= 0.0 and u < sizes[v, 0] - 1 and w < sizes[v, 1] - 1):
                visible[v, m] = False
                continue
            depth = directions[v, 0] * x + directions[v, 1] * y + directions[v, 2] * z
            visible[v, m] = depth <= front[v, int(w + 0.5), int(u + 0.5)] + tolerance


@njit(cache=True)
def _seen_strands(visible, offsets, seen):
    """``seen[f]``: some segment of strand ``f`` has both ends visible in one view."""
    V = visible.shape[0]
    for f in range(offsets.shape[0] - 1):
        seen[f] = False
        for i in range(offsets[f], offsets[f + 1] - 1):
            for v in range(V):
                if visible[v, i] and visible[v, i + 1]:
                    seen[f] = True
                    break
            if seen[f]:
                break


@njit(cache=True, parallel=True)
def _align_strands(current, rest, offsets, visible, seen, P, angle, weight, outward,
                   stiffness, outward_stiffness, bend, min_cos, moved, used):
    """One linearised solve of the alignment energy (module docstring), strand by strand.

    Parameters
    ----------
    current, rest : (M, 3) float64, metres
        The strands now and before any alignment (the displacement is measured from
        ``rest``).
    offsets : (F + 1,) int64
    visible : (V, M) bool
        Vertices near the front in each view.
    seen : (F,) bool
        Strands with a segment seen in some view (:func:`_seen_strands`); only these move.
    P : (V, 2, 4) float64
        The views' affine projections (pixels).
    angle, weight : (V, H, W) float32
        :func:`smoothed_orientation` of each view (weight 0 where a view has no pixel).
    outward : (M, 3) float64
        Unit vectors away from the head at ``rest``.
    stiffness, outward_stiffness, bend : float
        Per square millimetre of displacement, of its part along ``outward``, and of its
        second difference along the strand.
    min_cos : float
        A segment further than ``acos(min_cos)`` from the photo's orientation is left to
        the other terms (it is more likely another strand's orientation the photo shows).
    moved : (M, 3) float64, out
        The solution, metres.
    used : (F,) int64, out
        Segment-view constraints each strand had.
    """
    V, H, W = angle.shape
    F = offsets.shape[0] - 1
    for f in prange(F):
        start, stop = offsets[f], offsets[f + 1]
        n = stop - start - 1  # unknowns: every vertex but the root, 3 coordinates each
        used[f] = 0
        if n <= 0 or not seen[f]:
            # Without a photo term the tether alone holds the strand where it grew.
            for k in range(start, stop):
                for d in range(3):
                    moved[k, d] = rest[k, d]
            continue
        moved[start] = rest[start]
        band = np.zeros((3 * n, BAND + 1))
        rhs = np.zeros(3 * n)
        for k in range(n):
            o = outward[start + 1 + k]
            for p in range(3):
                band[3 * k + p, 0] += stiffness
                for q in range(p + 1):
                    _add(band, 3 * k + p, 3 * k + q, outward_stiffness * o[p] * o[q])
        # Bend: (d_(j-1) - 2 d_j + d_(j+1)) over vertices j = 1 .. n - 1 (vertex 0, the
        # root, does not move); unknown k is vertex k + 1.
        coefficient = np.array([1.0, -2.0, 1.0])
        for j in range(1, n):
            for p in range(3):
                for q in range(3):
                    vp, vq = j - 1 + p, j - 1 + q
                    if vp == 0 or vq == 0 or vq < vp:
                        continue
                    value = bend * coefficient[p] * coefficient[q]
                    for d in range(3):
                        _add(band, 3 * (vp - 1) + d, 3 * (vq - 1) + d, value)
        g = np.empty(3)
        for i in range(n):  # segment from vertex i to i + 1 of the strand
            a, b = start + i, start + i + 1
            for v in range(V):
                if not (visible[v, a] and visible[v, b]):
                    continue
                du, dv, mu, mv = 0.0, 0.0, P[v, 0, 3], P[v, 1, 3]
                for d in range(3):
                    step = current[b, d] - current[a, d]
                    du += P[v, 0, d] * step
                    dv += P[v, 1, d] * step
                    middle = 0.5 * (current[a, d] + current[b, d])
                    mu += P[v, 0, d] * middle
                    mv += P[v, 1, d] * middle
                x, y = int(mu + 0.5), int(mv + 0.5)
                length = math.sqrt(du * du + dv * dv)
                if x < 0 or y < 0 or x >= W or y >= H or length < 0.5:
                    continue
                w = weight[v, y, x]
                if w <= 0.0:
                    continue
                theta = angle[v, y, x]
                # The photo's line runs along (cos, -sin) in pixels (image up is -v).
                along = abs(math.cos(theta) * du - math.sin(theta) * dv) / length
                if along < min_cos:
                    continue
                normal_u, normal_v = math.sin(theta), math.cos(theta)
                # Linear in the displacement (mm) from rest: g . (d_b - d_a) + c.
                c = (normal_u * du + normal_v * dv) / length
                for d in range(3):
                    g[d] = (normal_u * P[v, 0, d] + normal_v * P[v, 1, d]) / (1000.0 * length)
                    moved_b = current[b, d] - rest[b, d]
                    moved_a = current[a, d] - rest[a, d]
                    c -= g[d] * 1000.0 * (moved_b - moved_a)
                used[f] += 1
                for p in range(3):
                    rhs[3 * i + p] -= w * g[p] * c
                    if i > 0:
                        rhs[3 * (i - 1) + p] += w * g[p] * c
                    for q in range(3):
                        gg = w * g[p] * g[q]
                        if q <= p:
                            _add(band, 3 * i + p, 3 * i + q, gg)
                            if i > 0:
                                _add(band, 3 * (i - 1) + p, 3 * (i - 1) + q, gg)
                        if i > 0:
                            _add(band, 3 * i + p, 3 * (i - 1) + q, -gg)
        _solve_band(band, rhs, 3 * n)
        for k in range(n):
            for d in range(3):
                moved[start + 1 + k, d] = rest[start + 1 + k, d] + rhs[3 * k + d] / 1000.0


def align_to_photos(strands: Strands, views: dict, cameras: dict, head, scale: float,
                    stiffness: float, outward_stiffness: float, bend: float,
                    depth_tolerance: float, iterations: int, min_cos: float = 0.5):
    """The strands moved so that what the photos see runs along their orientation.

    Parameters
    ----------
    strands : Strands
    views : dict of str to (2, H, W) float32
        The photos' orientations
        (:func:`~hairstudio.stages.orientation.photo_orientation.view_orientations`).
    cameras : dict of str to Camera
    head : HeadModel
        Its head and body hide what lies behind them.
    scale : float, metres
        Standard deviation of the Gaussian the photo's orientation is averaged over.
    stiffness, outward_stiffness, bend : float
        Per square millimetre (module docstring).
    depth_tolerance : float, metres
        A vertex counts as seen where it lies at most this far behind the front.
    iterations : int
        Linearised solves.
    min_cos : float, default: 0.5

    Returns
    -------
    points : (M, 3) float64, metres
    stats : dict
        ``align_constraints`` (segment-view pairs in the last solve) and
        ``align_mean_mm`` (mean vertex displacement).
    """
    if stiffness <= 0:
        # The bend term does not hold a displacement growing along the strand, and a view
        # constrains one direction only: without a tether the system is singular.
        raise ValueError(f"the alignment's stiffness must be positive, not {stiffness}")
    names = [name for name in views if name in cameras]
    rest = strands.points.astype(np.float64)
    if not names or strands.n_points == 0 or iterations <= 0:
        return rest, {"align_constraints": 0, "align_mean_mm": 0.0}
    height = max(views[name].shape[1] for name in names)
    width = max(views[name].shape[2] for name in names)
    angle = np.zeros((len(names), height, width), np.float32)
    weight = np.zeros((len(names), height, width), np.float32)
    # The views side by side (OpenCV's blurs and numpy release Python's lock).
    smoothed = each_view_in_parallel(
        lambda name: smoothed_orientation(views[name], scale * cameras[name].pixels_per_metre),
        names)
    for v, (a, w) in enumerate(smoothed):
        angle[v, :a.shape[0], :a.shape[1]] = a
        weight[v, :w.shape[0], :w.shape[1]] = w
    P = np.stack([cameras[name].P for name in names]).astype(np.float64)
    directions = np.stack([cameras[name].direction for name in names]).astype(np.float64)
    sizes = np.array([(cameras[name].width, cameras[name].height) for name in names], np.int64)
    offsets = strands.offsets.astype(np.int64)
    front = np.full((len(names), max(sizes[:, 1]), max(sizes[:, 0])), np.inf, np.float32)
    visible = np.zeros((len(names), len(rest)), dtype=bool)
    seen = np.zeros(len(strands), dtype=bool)
    # The direction away from the head, only where a strand moves (the others keep zeros).
    outward = np.zeros_like(rest)
    has_outward = np.zeros(len(strands), dtype=bool)
    distance = head.signed_distance_volume()
    current = rest.copy()
    used = np.zeros(len(strands), np.int64)
    for iteration in range(iterations):
        if iteration == 0:
            # Drawn once: a solve moves the strands a fraction of a millimetre (0.45 mm on
            # the sample at `full`), against a depth tolerance of centimetres.
            depths = each_view_in_parallel(
                lambda name: front_depth(strands, cameras[name], head), names)
            for v, depth in enumerate(depths):
                front[v, :depth.shape[0], :depth.shape[1]] = depth
        _near_front(current, P, directions, sizes, front, depth_tolerance, visible)
        _seen_strands(visible, offsets, seen)
        new = np.repeat(seen & ~has_outward, strands.counts)
        if new.any():
            outward[new] = distance.gradient_direction(rest[new], head.centre)
            has_outward |= seen
        moved = np.empty_like(rest)
        _align_strands(current, rest, offsets, visible, seen, P, angle, weight, outward,
                       stiffness, outward_stiffness, bend, min_cos, moved, used)
        current = moved
    shift = np.linalg.norm(current - rest, axis=1)
    return current, {"align_constraints": int(used.sum()),
                     "align_mean_mm": round(float(shift.mean() * 1000), 4)}
