"""Piecewise helix fitting: the detail of the refinement (paper Sec. 4.6, after Cherin et al. 2014).

The direction texture lies in G's tangent planes, so the field, and the guides traced
through it, know nothing of the hair's motion along the normal. As the paper does, each
guide is split into segments along which the normal (from the normal volume) stays within
``max_normal_degrees`` of the segment's mean normal ``n``; each segment is projected onto the
plane perpendicular to ``n`` and that planar curve is fitted, piece by piece, by the
orthographic projection of a helix whose axis lies in the plane (Cherin et al. fit helices
to 2D strokes the same way). A helix of radius ``R`` and pitch ``2 pi / w`` about the axis
``a`` through ``c`` projects to

    lateral(s) = c0 + c1 s + c2 s^2 + R cos(w s + phi),     s = (q - c) . a,

a sinusoid across the axis (the parabola takes the strand's bend, which is no helix); for
each ``w`` of a grid of pitches with at least one turn in the piece the other parameters
are linear least squares, the best ``w`` wins and a golden-section search refines it. The helix's own depth along ``n``,
``R sin(w s + phi)`` (right-handed), is the detail the guide gains: its planar shape is kept
and the depth is added along ``n``. A piece is fitted only when the sinusoid explains at
least ``min_explained`` of the planar curve's wiggle around its trend, with a radius in
``[min_radius, max_radius]``; pieces overlap by half and are blended with hat weights, and
the depth fades to zero at each segment's ends and at the root, so the refined guide stays
continuous and its root stays on the scalp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

#: Fewest turns of a helix within a piece: fewer cannot be told from the strand's bend.
MIN_TURNS = 0.8
#: Golden-section steps refining the best pitch of the grid (each shrinks the bracket by 0.62).
GOLDEN_STEPS = 14
#: What one piece's fit returns: radius, angular frequency (rad/m), cos and sin amplitudes,
#: explained share, axis (2), centre (2).
FIT_SIZE = 9


@dataclass(frozen=True)
class HelixFit:
    """A helix fitted to a planar curve.

    Attributes
    ----------
    radius : float, metres
    pitch : float, metres
        Axis length of one turn.
    explained : float
        Share of the curve's wiggle around its trend that the helix's projection explains.
    axis : (3,) float64
        Unit axis, in the plane.
    """

    radius: float
    pitch: float
    explained: float
    axis: np.ndarray


@njit(cache=True)
def _solve(a, b):
    """Solve the small system a x = b (Gaussian elimination with partial pivoting)."""
    m = a.copy()
    x = b.copy()
    n = len(b)
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(m[row, col]) > abs(m[pivot, col]):
                pivot = row
        if abs(m[pivot, col]) < 1e-30:
            return np.zeros(n), False
        if pivot != col:
            for k in range(n):
                m[col, k], m[pivot, k] = m[pivot, k], m[col, k]
            x[col], x[pivot] = x[pivot], x[col]
        for row in range(col + 1, n):
            f = m[row, col] / m[col, col]
            for k in range(col, n):
                m[row, k] -= f * m[col, k]
            x[row] -= f * x[col]
    for col in range(n - 1, -1, -1):
        total = x[col]
        for k in range(col + 1, n):
            total -= m[col, k] * x[k]
        x[col] = total / m[col, col]
    return x, True


@njit(cache=True)
def _fit_at(w, s, lateral, terms):
    """Least squares of ``lateral ~ c0 + c1 s + c2 s^2 + alpha cos(w s) + beta sin(w s)``
    (``terms`` 3: the trend alone, ``w`` unused; 5: with the sinusoid): (residual, x)."""
    a = np.zeros((terms, terms))
    b = np.zeros(terms)
    basis = np.empty(5)
    for i in range(len(s)):
        basis[0], basis[1], basis[2] = 1.0, s[i], s[i] * s[i]
        basis[3], basis[4] = math.cos(w * s[i]), math.sin(w * s[i])
        for r in range(terms):
            b[r] += basis[r] * lateral[i]
            for c in range(terms):
                a[r, c] += basis[r] * basis[c]
    x, ok = _solve(a, b)
    if not ok:
        return np.inf, x
    residual = 0.0
    for i in range(len(s)):
        r = lateral[i] - x[0] - x[1] * s[i] - x[2] * s[i] * s[i]
        if terms == 5:
            r -= x[3] * math.cos(w * s[i]) + x[4] * math.sin(w * s[i])
        residual += r * r
    return residual, x


@njit(cache=True)
def fit_piece(q, omegas, out):
    """Fit a helix's projection to a planar curve ``q`` ((m, 2), metres); writes ``out``.

    ``out`` (FIT_SIZE,): radius, w, alpha, beta, explained, axis x, axis y, centre x, centre y,
    with ``lateral(s) ~ c0 + c1 s + c2 s^2 + alpha cos(w s) + beta sin(w s)``. Radius 0 when
    nothing fits.
    """
    m = q.shape[0]
    for k in range(FIT_SIZE):
        out[k] = 0.0
    cx, cy = 0.0, 0.0
    for i in range(m):
        cx += q[i, 0]
        cy += q[i, 1]
    cx /= m
    cy /= m
    # The axis: the chord from the first to the last point (a wave's principal direction
    # can tilt with its phase; the chord cannot).
    ax, ay = q[m - 1, 0] - q[0, 0], q[m - 1, 1] - q[0, 1]
    norm = math.sqrt(ax * ax + ay * ay)
    if norm < 1e-9:
        return
    ax, ay = ax / norm, ay / norm
    s = np.empty(m)
    lateral = np.empty(m)
    for i in range(m):
        dx, dy = q[i, 0] - cx, q[i, 1] - cy
        s[i] = dx * ax + dy * ay
        lateral[i] = -dx * ay + dy * ax
    # The trend alone (a parabola: the strand's bend): what the sinusoid has to explain.
    trend, _ = _fit_at(0.0, s, lateral, 3)
    if not trend > 1e-18:
        return
    span = abs(s[m - 1] - s[0])
    best, best_k = trend, -1
    for k in range(len(omegas)):
        if omegas[k] * span < MIN_TURNS * 2.0 * math.pi:    # too few turns to tell from a bend
            continue
        residual, x = _fit_at(omegas[k], s, lateral, 5)
        if residual < best:
            best, best_k = residual, k
    if best_k < 0:
        return
    # Golden-section search between the grid's neighbours of the best frequency.
    low = omegas[max(best_k - 1, 0)]
    high = omegas[min(best_k + 1, len(omegas) - 1)]
    if low > high:
        low, high = high, low
    low = max(low, MIN_TURNS * 2.0 * math.pi / max(span, 1e-12))
    golden = 0.5 * (math.sqrt(5.0) - 1.0)
    for _ in range(GOLDEN_STEPS):
        w1 = high - golden * (high - low)
        w2 = low + golden * (high - low)
        if _fit_at(w1, s, lateral, 5)[0] < _fit_at(w2, s, lateral, 5)[0]:
            high = w2
        else:
            low = w1
    w = 0.5 * (low + high)
    residual, x = _fit_at(w, s, lateral, 5)
    if residual > best:
        w = omegas[best_k]
        residual, x = _fit_at(w, s, lateral, 5)
    best = residual
    out[0] = math.sqrt(x[3] * x[3] + x[4] * x[4])
    out[1], out[2], out[3] = w, x[3], x[4]
    out[4] = 1.0 - best / trend
    out[5], out[6], out[7], out[8] = ax, ay, cx, cy


@njit(cache=True)
def _segment_ends(normals, n, cos_max):
    """Greedy split of vertices [0, n) into runs whose normals stay within the angle of
    their run's mean normal; (S + 1,) int64 run boundaries."""
    ends = np.zeros(n + 1, np.int64)
    count = 0
    start = 0
    while start < n:
        sx, sy, sz = normals[start, 0], normals[start, 1], normals[start, 2]
        stop = start + 1
        while stop < n:
            tx, ty, tz = sx + normals[stop, 0], sy + normals[stop, 1], sz + normals[stop, 2]
            norm = math.sqrt(tx * tx + ty * ty + tz * tz)
            fits = norm > 1e-12
            if fits:
                for k in range(start, stop + 1):
                    if (normals[k, 0] * tx + normals[k, 1] * ty + normals[k, 2] * tz) < cos_max * norm:
                        fits = False
                        break
            if not fits:
                break
            sx, sy, sz = tx, ty, tz
            stop += 1
        count += 1
        ends[count] = stop
        start = stop
    return ends[:count + 1]


@njit(cache=True, parallel=True)
def helix_detail_kernel(points, counts, normals, cos_max, piece, omegas, min_radius, max_radius,
                        min_explained, fade, out, stats):
    """Per guide vertex, the helix depth along its segment's mean normal (see the module).

    Parameters
    ----------
    points : (G, L, 3) float64; counts : (G,) int64
    normals : (G, L, 3) float64, unit (from the normal volume)
    cos_max : float
        Cosine of the largest angle between a vertex's normal and its segment's mean.
    piece : int
        Vertices per helix piece (pieces overlap by half).
    omegas : (W,) float64
        Angular frequencies tried, radians per metre.
    min_radius, max_radius : float, metres; min_explained : float
    fade : int
        Vertices over which the depth fades in at segment ends and at the root.
    out : (G, L, 3) float64
        Displacements (zero where no helix fits).
    stats : (G, 2) int64
        Segments, and pieces fitted, per guide.
    """
    for g in prange(points.shape[0]):
        n = counts[g]
        for i in range(points.shape[1]):
            out[g, i, 0] = 0.0
            out[g, i, 1] = 0.0
            out[g, i, 2] = 0.0
        stats[g, 0] = 0
        stats[g, 1] = 0
        if n < 4:
            continue
        ends = _segment_ends(normals[g], n, cos_max)
        stats[g, 0] = len(ends) - 1
        fit = np.empty(FIT_SIZE)
        for seg in range(len(ends) - 1):
            a, b = ends[seg], ends[seg + 1]
            m = b - a
            if m < 6:
                continue
            nx, ny, nz = 0.0, 0.0, 0.0
            for k in range(a, b):
                nx += normals[g, k, 0]
                ny += normals[g, k, 1]
                nz += normals[g, k, 2]
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if norm < 1e-12:
                continue
            nx, ny, nz = nx / norm, ny / norm, nz / norm
            # A basis (e1, e2) of the plane perpendicular to n.
            if abs(nx) < 0.9:
                e1x, e1y, e1z = 0.0, -nz, ny
            else:
                e1x, e1y, e1z = nz, 0.0, -nx
            norm = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
            e1x, e1y, e1z = e1x / norm, e1y / norm, e1z / norm
            e2x, e2y, e2z = ny * e1z - nz * e1y, nz * e1x - nx * e1z, nx * e1y - ny * e1x
            q = np.empty((m, 2))
            for k in range(m):
                px, py, pz = points[g, a + k, 0], points[g, a + k, 1], points[g, a + k, 2]
                q[k, 0] = px * e1x + py * e1y + pz * e1z
                q[k, 1] = px * e2x + py * e2y + pz * e2z
            depth = np.zeros(m)
            weight = np.zeros(m)
            length = min(piece, m)
            half = max(length // 2, 1)
            start = 0
            while True:
                stop = min(start + length, m)
                start = max(0, stop - length)
                fit_piece(q[start:stop], omegas, fit)
                size = stop - start
                for k in range(size):
                    hat = 1.0 - abs(2.0 * (k + 0.5) / size - 1.0)
                    weight[start + k] += hat
                    if (fit[0] >= min_radius and fit[0] <= max_radius and fit[4] >= min_explained):
                        dx, dy = q[start + k, 0] - fit[7], q[start + k, 1] - fit[8]
                        s = dx * fit[5] + dy * fit[6]
                        w = fit[1]
                        depth[start + k] += hat * (fit[2] * math.sin(w * s) - fit[3] * math.cos(w * s))
                if fit[0] >= min_radius and fit[0] <= max_radius and fit[4] >= min_explained:
                    stats[g, 1] += 1
                if stop >= m:
                    break
                start += half
            for k in range(m):
                i = a + k
                ramp = min(1.0, min(k, m - 1 - k, i) / max(fade, 1))
                d = ramp * depth[k] / max(weight[k], 1e-12)
                out[g, i, 0] = d * nx
                out[g, i, 1] = d * ny
                out[g, i, 2] = d * nz


def pitch_grid(min_pitch: float, max_pitch: float, count: int = 16) -> np.ndarray:
    """(count,) float64 angular frequencies (radians per metre) for pitches spaced
    geometrically from ``min_pitch`` to ``max_pitch`` (metres)."""
    return 2.0 * np.pi / np.geomspace(min_pitch, max_pitch, count)


def fit_helix(points, normal, min_pitch: float = 0.01, max_pitch: float = 0.1) -> HelixFit:
    """Fit one helix to a curve seen along ``normal`` (its projection onto the plane).

    Parameters
    ----------
    points : (m, 3) float, metres
    normal : (3,) float
        The viewing direction: the curve is projected onto the plane perpendicular to it.
    min_pitch, max_pitch : float, metres
        The pitches tried.

    Returns
    -------
    HelixFit
        Radius 0 when no sinusoid fits at all.
    """
    points = np.asarray(points, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    q = np.ascontiguousarray(np.stack([points @ e1, points @ e2], axis=1))
    out = np.zeros(FIT_SIZE)
    fit_piece(q, pitch_grid(min_pitch, max_pitch, 64), out)
    axis = out[5] * e1 + out[6] * e2
    pitch = 2.0 * np.pi / out[1] if out[1] > 0 else float("inf")
    return HelixFit(float(out[0]), float(pitch), float(out[4]), axis)
