"""Silhouette contours and the thin-plate-spline warps between them (used by ``deform``).

Outer contours of masks, their arc-length resampling, two ways of pairing two closed
contours (best cyclic shift; order-preserving dynamic programming that skips wisps), and
:class:`ContourWarp`, a 2D thin-plate spline from paired contour points.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, prange
from scipy.linalg.lapack import dgesv
from scipy import ndimage


def outer_contour(mask: np.ndarray) -> np.ndarray:
    """The largest outer contour of a mask.

    Parameters
    ----------
    mask : (H, W) bool

    Returns
    -------
    (N, 2) float64
        ``(u, v)`` pixel centres of the boundary pixels in order around the largest
        component (by enclosed area); ``(0, 2)`` for an empty mask.
    """
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2))
    largest = max(contours, key=lambda contour: (cv2.contourArea(contour), len(contour)))
    return largest[:, 0, :].astype(np.float64)


def signed_area(contour: np.ndarray) -> float:
    """Shoelace area of a closed polygon, (N, 2) points; its sign gives the orientation."""
    u, v = contour[:, 0], contour[:, 1]
    return 0.5 * float(np.dot(u, np.roll(v, -1)) - np.dot(np.roll(u, -1), v))


def resample_closed_contour(contour: np.ndarray, count: int) -> np.ndarray:
    """Points evenly spaced by arc length around a closed contour.

    Parameters
    ----------
    contour : (N, 2) float
        Polygon vertices in order; the last joins the first.
    count : int

    Returns
    -------
    (count, 2) float64
        The first point is ``contour[0]``.
    """
    contour = np.asarray(contour, dtype=np.float64)
    closed = np.vstack([contour, contour[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    if arc[-1] <= 0.0:
        return np.repeat(contour[:1], count, axis=0)
    samples = np.arange(count) * (arc[-1] / count)
    return np.stack([np.interp(samples, arc, closed[:, 0]), np.interp(samples, arc, closed[:, 1])],
                    axis=1)


def _resampled_counter_clockwise(source: np.ndarray, target: np.ndarray, count: int,
                                 refinement: int) -> tuple[np.ndarray, np.ndarray]:
    """Both contours turned counter-clockwise; ``count`` source and ``count * refinement``
    target samples by arc length."""
    if signed_area(source) < 0:
        source = source[::-1]
    if signed_area(target) < 0:
        target = target[::-1]
    return resample_closed_contour(source, count), resample_closed_contour(target, count * refinement)


def align_closed_contours(source: np.ndarray, target: np.ndarray, count: int,
                          refinement: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Corresponding points of two closed contours.

    Both are resampled by arc length and given the same orientation; the target's start
    is the cyclic shift that minimises the summed squared distance between corresponding
    points, searched on a ``refinement`` times finer resampling of the target so that the
    shift is not quantised to whole samples.

    Parameters
    ----------
    source, target : (N, 2) and (M, 2) float
        Closed polygons (any start, any orientation).
    count : int
        Correspondences wanted.
    refinement : int, default: 8
        Shifts tried per source sample spacing.

    Returns
    -------
    source_points, target_points : (count, 2) float64
        ``source_points[k]`` corresponds to ``target_points[k]``.
    """
    source_points, fine = _resampled_counter_clockwise(source, target, count, refinement)
    # sum_k |a_k - b_(s + r k)|^2 = sum |a|^2 + sum_k |b_(s + r k)|^2 - 2 corr(s); the source
    # zero-stuffed to the fine length turns corr into one circular cross-correlation.
    stuffed = np.zeros_like(fine)
    stuffed[::refinement] = source_points
    correlation = np.fft.irfft(np.conj(np.fft.rfft(stuffed, axis=0)) * np.fft.rfft(fine, axis=0),
                               n=len(fine), axis=0).sum(axis=1)
    # sum_k |b_(s + r k)|^2 depends on s mod r only.
    target_energy = (fine ** 2).sum(axis=1).reshape(count, refinement).sum(axis=0)
    cost = np.tile(target_energy, count) - 2.0 * correlation
    shift = int(np.argmin(cost))
    target_points = fine[(shift + refinement * np.arange(count)) % len(fine)]
    return source_points, target_points


@njit(cache=True)
def _monotone_assignment(source, target, max_step, step_weight):
    """Viterbi over target indices ``0 = j_0 <= j_1 <= ... < M`` (steps of at most
    ``max_step``, the closing step back to ``M`` included) minimising
    ``sum_k |source_k - target_(j_k)|^2 + step_weight * sum (j_(k+1) - j_k - M/K)^2``."""
    count, length = source.shape[0], target.shape[0]
    expected = length / count
    cost = np.full((count, length), np.inf)
    previous = np.zeros((count, length), np.int64)
    cost[0, 0] = (source[0, 0] - target[0, 0]) ** 2 + (source[0, 1] - target[0, 1]) ** 2
    best = np.empty(length)
    best_step = np.empty(length, np.int64)
    for k in range(1, count):
        above = cost[k - 1]
        best[:] = np.inf
        best_step[:] = 0
        # One step at a time over every j (contiguous reads, 40 % faster than the steps of
        # one j at a time); the strict < keeps the smallest of equally good steps, as that
        # order did, so the assignment is the same. An unreachable (inf) cell stays inf.
        for step in range(max_step + 1):
            penalty = step_weight * (step - expected) ** 2
            for j in range(step, length):
                value = above[j - step] + penalty
                if value < best[j]:
                    best[j] = value
                    best_step[j] = step
        for j in range(length):
            if best[j] < np.inf:
                cost[k, j] = best[j] + (source[k, 0] - target[j, 0]) ** 2 + (source[k, 1] - target[j, 1]) ** 2
                previous[k, j] = j - best_step[j]
    best_total, best_end = np.inf, length - 1
    for j in range(max(length - max_step, 0), length):
        value = cost[count - 1, j] + step_weight * (length - j - expected) ** 2
        if value < best_total:
            best_total, best_end = value, j
    assignment = np.empty(count, np.int64)
    assignment[count - 1] = best_end
    for k in range(count - 1, 0, -1):
        assignment[k - 1] = previous[k, assignment[k]]
    return assignment


def match_closed_contours(source: np.ndarray, target: np.ndarray, count: int,
                          refinement: int = 4, stretch_weight: float = 0.1,
                          max_stretch: float = 16.0) -> tuple[np.ndarray, np.ndarray]:
    """Order-preserving correspondences of two closed contours, robust to wisps.

    The source is resampled by arc length to ``count`` points, the target to
    ``refinement * count``; both get the same orientation. Each source point then takes a
    target point, in order around the contour, minimising the summed squared distances
    plus ``stretch_weight`` times the squared excess of each step's target arc length over
    its even share (pixels squared). Unlike pure arc-length correspondences (see
    :func:`align_closed_contours`), a thin protrusion of one contour (a wisp of hair,
    traversed out and back) does not shift all the correspondences around it: it is
    skipped, while bulges about as wide as they are high are followed (on a 60 px
    circle: 15 px high and 6 or 15 px wide skipped, 15 x 30 and 30 x 30 followed). The
    loop is anchored at the nearest pair of points of the two contours.

    Parameters
    ----------
    source, target : (N, 2) and (M, 2) float
        Closed polygons, pixels (any start, any orientation).
    count : int
    refinement : int, default: 4
        Target samples per source sample.
    stretch_weight : float, default: 0.1
        Weight of the squared arc-length excess of a step (dimensionless).
    max_stretch : float, default: 16
        Longest step, in even shares: a skipped wisp may take up to this many.

    Returns
    -------
    source_points, target_points : (count, 2) float64
    """
    source_points, fine = _resampled_counter_clockwise(source, target, count, refinement)
    squared = ((source_points[:, None, :] - fine[None, :, :]) ** 2).sum(axis=2)
    anchor_source, anchor_target = np.unravel_index(int(np.argmin(squared)), squared.shape)
    source_points = np.roll(source_points, -anchor_source, axis=0)
    fine = np.roll(fine, -anchor_target, axis=0)
    spacing = float(np.linalg.norm(np.diff(np.vstack([fine, fine[:1]]), axis=0), axis=1).mean())
    assignment = _monotone_assignment(source_points, fine, int(np.ceil(max_stretch * refinement)),
                                      stretch_weight * spacing ** 2)
    return source_points, fine[assignment]


def smooth_closed_contour(contour: np.ndarray, sigma: float) -> np.ndarray:
    """(N, 2) float64 contour with its coordinates Gaussian-smoothed along it (``sigma`` in
    samples, about pixels for a traced contour); a copy when ``sigma`` is 0."""
    contour = np.asarray(contour, dtype=np.float64)
    if sigma <= 0 or len(contour) < 3:
        return contour.copy()
    return ndimage.gaussian_filter1d(contour, sigma, axis=0, mode="wrap")


def contour_correspondences(source_mask: np.ndarray, target_mask: np.ndarray, count: int,
                            method: str = "matched",
                            sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Corresponding points of the largest outer contours of two masks.

    Parameters
    ----------
    source_mask, target_mask : (H, W) bool
    count : int
    method : {"matched", "arc-length"}, default: "matched"
        :func:`match_closed_contours` or :func:`align_closed_contours`.
    sigma : float, default: 2.0
        Smoothing of both traced contours along their length, pixels
        (:func:`smooth_closed_contour`). Their pixel staircase would otherwise reach the
        warp: 0.05 px of noise on 200 points 1 px apart moves the inside of a thin-plate
        spline by pixels.

    Returns
    -------
    source_points, target_points : (count, 2) float64, pixels
        ``(0, 2)`` each when either mask is empty.
    """
    source, target = outer_contour(source_mask), outer_contour(target_mask)
    if len(source) == 0 or len(target) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    source, target = smooth_closed_contour(source, sigma), smooth_closed_contour(target, sigma)
    if method == "arc-length":
        return align_closed_contours(source, target, count)
    return match_closed_contours(source, target, count)


class ContourWarp:
    """A 2D thin-plate-spline warp of an image plane fitted to point correspondences.

    The spline of :class:`scipy.interpolate.RBFInterpolator` (``thin_plate_spline``, a
    degree-1 polynomial, its ``smoothing``), fitted the same way and evaluated by a numba
    kernel over all the points at once: the mesh's tens of thousands of vertices, each
    iteration of ``deform`` in every view.

    Parameters
    ----------
    source_points, target_points : (K, 2) float, pixels
        ``W(source_points[k]) ~ target_points[k]``.
    smoothing : float
        Added to the kernel matrix's diagonal, in coordinates centred on the source points
        and scaled to unit RMS radius (so it does not depend on the image resolution).
    """

    def __init__(self, source_points, target_points, smoothing: float):
        source_points = np.asarray(source_points, dtype=np.float64)
        target_points = np.asarray(target_points, dtype=np.float64)
        self.centre = source_points.mean(axis=0)
        self.scale = max(float(np.sqrt(((source_points - self.centre) ** 2).sum(axis=1).mean())), 1e-9)
        centres = (source_points - self.centre) / self.scale
        # The polynomial's coordinates, centred and scaled on the centres' box (as SciPy
        # does, for a well-conditioned system).
        lower, upper = centres.min(axis=0), centres.max(axis=0)
        self.poly_shift = (upper + lower) / 2.0
        self.poly_scale = np.where(upper > lower, (upper - lower) / 2.0, 1.0)
        count = len(centres)
        system = np.zeros((count + 3, count + 3))
        system[:count, :count] = _thin_plate(np.linalg.norm(centres[:, None] - centres[None], axis=2))
        system[:count, :count] += smoothing * np.eye(count)
        polynomial = np.hstack([np.ones((count, 1)), (centres - self.poly_shift) / self.poly_scale])
        system[:count, count:] = polynomial
        system[count:, :count] = polynomial.T
        rhs = np.zeros((count + 3, 2))
        rhs[:count] = target_points - source_points
        self.centres = np.ascontiguousarray(centres)
        # LAPACK's gesv through SciPy, as RBFInterpolator: numpy's own (threaded) BLAS gives
        # other last bits with another thread count, and the same seed must give the same
        # result on any machine.
        _, _, self.coefficients, info = dgesv(system, rhs, overwrite_a=True, overwrite_b=True)
        if info != 0:
            raise np.linalg.LinAlgError("the contour warp's system is singular")

    def displacement(self, pixels) -> np.ndarray:
        """(N, 2) float64 pixel offsets ``W(x) - x`` at (N, 2) pixels."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        return _evaluate_thin_plate(np.ascontiguousarray((pixels - self.centre) / self.scale),
                                    self.centres, self.coefficients, self.poly_shift,
                                    self.poly_scale)

    def __call__(self, pixels) -> np.ndarray:
        """(N, 2) float64 warped pixels ``W(x)`` of (N, 2) pixels."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        return pixels + self.displacement(pixels)


def _thin_plate(radius: np.ndarray) -> np.ndarray:
    """``r^2 log r``, 0 at 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(radius > 0, radius ** 2 * np.log(np.maximum(radius, 1e-300)), 0.0)


@njit(cache=True, parallel=True)
def _evaluate_thin_plate(points, centres, coefficients, poly_shift, poly_scale):
    """(N, 2) the spline at (N, 2) points: the kernel terms, then the polynomial's."""
    count = centres.shape[0]
    out = np.empty((points.shape[0], 2))
    for i in prange(points.shape[0]):
        x, y = points[i, 0], points[i, 1]
        u = coefficients[count, 0] \
            + coefficients[count + 1, 0] * (x - poly_shift[0]) / poly_scale[0] \
            + coefficients[count + 2, 0] * (y - poly_shift[1]) / poly_scale[1]
        v = coefficients[count, 1] \
            + coefficients[count + 1, 1] * (x - poly_shift[0]) / poly_scale[0] \
            + coefficients[count + 2, 1] * (y - poly_shift[1]) / poly_scale[1]
        for k in range(count):
            squared = (x - centres[k, 0]) ** 2 + (y - centres[k, 1]) ** 2
            if squared > 0.0:
                phi = 0.5 * squared * np.log(squared)  # r^2 log r
                u += coefficients[k, 0] * phi
                v += coefficients[k, 1] * phi
        out[i, 0] = u
        out[i, 1] = v
    return out


# --- masks -------------------------------------------------------------------------------
