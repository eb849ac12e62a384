"""Filling the hair from its guides by linear blend skinning (paper Sec. 4.5, after Hu et al. 2015).

Every guide is a chain of bones: at vertex ``i`` of guide ``j`` a frame with origin
``g[j, i]`` and rotation ``R[j, i]``, the parallel transport of the root's frame along the
guide (the rotation that takes the first segment's direction to the ``i``-th, with no twist).
A new strand rooted at ``r`` copies its nearest guide and is then bound to its ``K`` nearest
guides: each carries the root offset ``r - g[j, 0]`` along rigidly, and vertex ``i`` of the new
strand is the weighted blend of those carried points,

    v_i = sum_k w_k (g[j_k, i] + R[j_k, i] (r - g[j_k, 0])),

so ``v_0 = r`` and the strand follows its neighbours smoothly. Past the end of a shorter
neighbour, that neighbour keeps its last offset to the nearest guide. The weights
``(1 - d_k / d_(K+1))^2``, normalised, fall to zero as a guide stops being among the ``K``
nearest, so neighbouring strands blend alike. Vertices the blend takes into the head's
margin are pushed out along the head's normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from hairstudio.core.strands import Strands
from hairstudio.stages.strands.tracing import _gradient, _scalar


#: Vertices over which a pull back into the hair volume fades along a filled strand.
PULL_REACH = 5
#: Most pushes out of the head's margin per filled vertex.
PUSH_ROUNDS = 4


@dataclass(eq=False)
class SkinBinding:
    """How each filled strand hangs on the guides.

    Parameters
    ----------
    roots : (F, 3) float64, metres
        The filled strands' roots (on the scalp).
    guide_index : (F, K) int64
        Its ``K`` nearest guides (indices into the guide set), nearest first.
    weight : (F, K) float64
        Their blend weights, summing to 1 per strand.
    rotate : bool, default: True
        Each guide carries the root offset with its transported frames (linear blend
        skinning); False: translated only.
    """

    roots: np.ndarray
    guide_index: np.ndarray
    weight: np.ndarray
    rotate: bool = True

    def __len__(self) -> int:
        return len(self.roots)


@dataclass(eq=False)
class SkinnedHair:
    """The guides and the strands filled in from them.

    Parameters
    ----------
    strands : Strands
        The guides first, then the filled strands (``len(guides) + len(binding)``).
    guides : Strands
        The guides the fill hangs on.
    binding : SkinBinding
    detail : dict or None
        What the detail refinement did (``refine``), None before it.
    """

    strands: Strands
    guides: Strands
    binding: SkinBinding
    detail: dict | None = None

    @property
    def points(self):
        """(M, 3) float32 vertices of :attr:`strands` (so the result reads as strands)."""
        return self.strands.points

    @property
    def offsets(self):
        """(N + 1,) int64 offsets of :attr:`strands`."""
        return self.strands.offsets

    def with_guides(self, guides: Strands, filled: Strands, detail: dict | None = None) -> "SkinnedHair":
        """The same binding with other guides and the strands filled from them."""
        strands = Strands(np.concatenate([guides.points, filled.points]),
                          np.concatenate([guides.offsets, guides.offsets[-1] + filled.offsets[1:]]))
        return SkinnedHair(strands, guides, self.binding, detail)


def bind_to_guides(roots: np.ndarray, guide_roots: np.ndarray, neighbours: int = 4,
                   rotate: bool = True) -> SkinBinding:
    """The ``neighbours`` nearest guides of each root and their weights.

    Parameters
    ----------
    roots : (F, 3) float
    guide_roots : (G, 3) float
    neighbours : int, default: 4
    rotate : bool, default: True
        See :class:`SkinBinding`.

    Returns
    -------
    SkinBinding
    """
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    k = max(1, min(neighbours, len(guide_roots)))
    query = min(k + 1, len(guide_roots))
    distance, index = cKDTree(guide_roots).query(roots, k=query)
    distance, index = distance.reshape(len(roots), query), index.reshape(len(roots), query)
    if query > k:
        reach = np.maximum(distance[:, k:k + 1], 1e-12)
        weight = np.clip(1.0 - distance[:, :k] / reach, 0.0, 1.0) ** 2
    else:
        weight = np.ones((len(roots), k))
    # A root on a guide's root (or ties at the reach) still hangs on its nearest guide.
    weight[:, 0] = np.maximum(weight[:, 0], 1e-9)
    weight /= weight.sum(axis=1, keepdims=True)
    return SkinBinding(roots, index[:, :k].astype(np.int64), weight, bool(rotate))


def push_off_head(points: np.ndarray, head, margin: float) -> np.ndarray:
    """(N, 3) float64: points closer to the head than ``margin`` (metres) moved out along
    its normal; the others unchanged (a copy when any moves)."""
    points = np.asarray(points, dtype=np.float64)
    distance = head.signed_distance_volume()
    d = distance.sample(points, fill=1.0)
    close = d < margin
    if not close.any():
        return points
    h = distance.spacing
    near = points[close]
    gradient = np.stack([distance.sample(near + h * e, fill=1.0) - distance.sample(near - h * e, fill=1.0)
                         for e in np.eye(3)], axis=1)
    gradient /= np.maximum(np.linalg.norm(gradient, axis=1, keepdims=True), 1e-12)
    out = points.copy()
    out[close] = near + (margin - d[close])[:, None] * gradient
    return out


def padded(strands: Strands) -> tuple[np.ndarray, np.ndarray]:
    """((G, L, 3) float64 vertices, zero-padded, (G,) int64 counts) of a strand set."""
    counts = strands.counts
    out = np.zeros((len(strands), max(int(counts.max(initial=1)), 1), 3))
    column = np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], counts)
    out[strands.strand_index(), column] = strands.points
    return out, counts.astype(np.int64)


@njit(cache=True, parallel=True)
def transport_frames(points, counts, out):
    """Parallel-transport rotations along each strand: out[j, i] maps the first segment's
    direction to the ``i``-th's (3x3, no twist); vertex 0 and a strand's last vertex take
    their segment's rotation.

    Parameters
    ----------
    points : (G, L, 3) float64
    counts : (G,) int64
    out : (G, L, 3, 3) float64
    """
    for j in prange(points.shape[0]):
        n = counts[j]
        r = np.eye(3)
        px, py, pz = 0.0, 0.0, 0.0
        if n >= 2:
            px = points[j, 1, 0] - points[j, 0, 0]
            py = points[j, 1, 1] - points[j, 0, 1]
            pz = points[j, 1, 2] - points[j, 0, 2]
            norm = math.sqrt(px * px + py * py + pz * pz)
            if norm > 1e-12:
                px, py, pz = px / norm, py / norm, pz / norm
        for i in range(points.shape[1]):
            if 1 <= i < n - 1:
                tx = points[j, i + 1, 0] - points[j, i, 0]
                ty = points[j, i + 1, 1] - points[j, i, 1]
                tz = points[j, i + 1, 2] - points[j, i, 2]
                norm = math.sqrt(tx * tx + ty * ty + tz * tz)
                c = px * tx + py * ty + pz * tz
                if norm > 1e-12 and c > -0.999999 * norm and px * px + py * py + pz * pz > 0.5:
                    tx, ty, tz = tx / norm, ty / norm, tz / norm
                    c = c / norm
                    # The smallest rotation taking p to t (Rodrigues, axis p x t), then r.
                    ax, ay, az = py * tz - pz * ty, pz * tx - px * tz, px * ty - py * tx
                    f = 1.0 / (1.0 + c)
                    s00, s01, s02 = c + f * ax * ax, f * ax * ay - az, f * ax * az + ay
                    s10, s11, s12 = f * ay * ax + az, c + f * ay * ay, f * ay * az - ax
                    s20, s21, s22 = f * az * ax - ay, f * az * ay + ax, c + f * az * az
                    for col in range(3):
                        a, b, d = r[0, col], r[1, col], r[2, col]
                        r[0, col] = s00 * a + s01 * b + s02 * d
                        r[1, col] = s10 * a + s11 * b + s12 * d
                        r[2, col] = s20 * a + s21 * b + s22 * d
                    px, py, pz = tx, ty, tz
            for a in range(3):
                for b in range(3):
                    out[j, i, a, b] = r[a, b]


@njit(cache=True, inline="always")
def _carried(points, frames, j, i, ox, oy, oz, axis):
    """Component ``axis`` of guide j's vertex i plus its frame applied to the offset o."""
    return (points[j, i, axis] + frames[j, i, axis, 0] * ox + frames[j, i, axis, 1] * oy
            + frames[j, i, axis, 2] * oz)


@njit(cache=True, parallel=True)
def skin_kernel(points, counts, frames, roots, guide_index, weight, head_distance, head_origin,
                head_spacing, head_margin, occupancy, occupancy_origin, occupancy_spacing,
                inside_level, pull_reach, out, out_counts):
    """Blend each filled strand from its guides (see the module's docstring).

    A blended vertex outside the hair volume (trilinear occupancy below ``inside_level``)
    is drawn back toward the nearest guide's vertex until it is inside, and its neighbours
    within ``pull_reach`` vertices with it, less and less, so the strand bends smoothly.

    Parameters
    ----------
    points : (G, L, 3) float64; counts : (G,) int64; frames : (G, L, 3, 3) float64
    roots : (F, 3) float64
    guide_index : (F, K) int64, nearest first; weight : (F, K) float64
    head_distance : (HX, HY, HZ) float32, metres; head_origin : (3,) float64
    head_spacing : float; head_margin : float, metres
    occupancy : (NX, NY, NZ) float32; occupancy_origin : (3,) float64
    occupancy_spacing : float; inside_level : float (<= 0: no volume test)
    pull_reach : int, at least 1
    out : (F, L, 3) float32
    out_counts : (F,) int64
    """
    for f in prange(roots.shape[0]):
        nearest = guide_index[f, 0]
        n = counts[nearest]
        out_counts[f] = n
        nox = roots[f, 0] - points[nearest, 0, 0]
        noy = roots[f, 1] - points[nearest, 0, 1]
        noz = roots[f, 2] - points[nearest, 0, 2]
        pull = np.zeros(n)                     # share of the way back to the nearest guide
        for i in range(n):
            v0, v1, v2 = 0.0, 0.0, 0.0
            for k in range(guide_index.shape[1]):
                j = guide_index[f, k]
                w = weight[f, k]
                if w == 0.0:
                    continue
                ox = roots[f, 0] - points[j, 0, 0]
                oy = roots[f, 1] - points[j, 0, 1]
                oz = roots[f, 2] - points[j, 0, 2]
                last = counts[j] - 1
                at = min(i, last)
                c0 = _carried(points, frames, j, at, ox, oy, oz, 0)
                c1 = _carried(points, frames, j, at, ox, oy, oz, 1)
                c2 = _carried(points, frames, j, at, ox, oy, oz, 2)
                if i > last:
                    # Past its end the guide keeps its last offset to the nearest guide.
                    c0 += (_carried(points, frames, nearest, i, nox, noy, noz, 0)
                           - _carried(points, frames, nearest, last, nox, noy, noz, 0))
                    c1 += (_carried(points, frames, nearest, i, nox, noy, noz, 1)
                           - _carried(points, frames, nearest, last, nox, noy, noz, 1))
                    c2 += (_carried(points, frames, nearest, i, nox, noy, noz, 2)
                           - _carried(points, frames, nearest, last, nox, noy, noz, 2))
                v0 += w * c0
                v1 += w * c1
                v2 += w * c2
            if i == 0:
                v0, v1, v2 = roots[f, 0], roots[f, 1], roots[f, 2]
            elif inside_level > 0 and _scalar(occupancy, occupancy_origin, occupancy_spacing,
                                              v0, v1, v2, 0.0) < inside_level:
                g0, g1, g2 = points[nearest, i, 0], points[nearest, i, 1], points[nearest, i, 2]
                if _scalar(occupancy, occupancy_origin, occupancy_spacing, g0, g1, g2, 0.0) >= inside_level:
                    low, high = 0.0, 1.0
                    for _ in range(6):
                        mid = 0.5 * (low + high)
                        if _scalar(occupancy, occupancy_origin, occupancy_spacing,
                                   v0 + mid * (g0 - v0), v1 + mid * (g1 - v1), v2 + mid * (g2 - v2),
                                   0.0) >= inside_level:
                            high = mid
                        else:
                            low = mid
                    pull[i] = high
            out[f, i, 0] = v0
            out[f, i, 1] = v1
            out[f, i, 2] = v2
        # The pull spreads to the neighbouring vertices with a tent of ``pull_reach``
        # vertices (never less than a vertex needs), so the strand bends back smoothly.
        spread = pull.copy()
        for i in range(n):
            if pull[i] > 0.0:
                for j in range(max(1, i - pull_reach + 1), min(n, i + pull_reach)):
                    share = pull[i] * (1.0 - abs(j - i) / pull_reach)
                    if share > spread[j]:
                        spread[j] = share
        for i in range(1, n):
            t = spread[i]
            v0, v1, v2 = out[f, i, 0], out[f, i, 1], out[f, i, 2]
            if t > 0.0:
                v0 += t * (points[nearest, i, 0] - v0)
                v1 += t * (points[nearest, i, 1] - v1)
                v2 += t * (points[nearest, i, 2] - v2)
            # A few pushes: one along the grid's gradient can fall short where the head curves
            # (by the ear, the neck).
            for _ in range(PUSH_ROUNDS):
                d = _scalar(head_distance, head_origin, head_spacing, v0, v1, v2, 1.0)
                if d >= head_margin:
                    break
                gx, gy, gz = _gradient(head_distance, head_origin, head_spacing, v0, v1, v2, 1.0)
                push = head_margin - d
                v0 += push * gx
                v1 += push * gy
                v2 += push * gz
            out[f, i, 0] = v0
            out[f, i, 1] = v1
            out[f, i, 2] = v2


def skin_strands(guides: Strands, binding: SkinBinding, head, head_margin: float = 0.0015,
                 occupancy=None, inside_level: float = 0.35) -> Strands:
    """The filled strands of ``binding`` hung on ``guides`` (one per bound root).

    Parameters
    ----------
    guides : Strands
        The guides ``binding.guide_index`` refers to.
    binding : SkinBinding
    head : HeadModel
    head_margin : float, default: 0.0015
        Closest a vertex after the root may come to the head, metres.
    occupancy : Volume, optional
        The hair volume (1 inside); blended vertices outside it are drawn back toward the
        nearest guide. None: no such test.
    inside_level : float, default: 0.35
        Occupancy above which a point is inside.

    Returns
    -------
    Strands
        ``len(binding)`` strands, each as long (in vertices) as its nearest guide.
    """
    if len(binding) == 0:
        return Strands.empty()
    points, counts = padded(guides)
    frames = np.zeros(points.shape + (3,))
    if binding.rotate:
        transport_frames(points, counts, frames)
    else:
        frames[...] = np.eye(3)
    distance = head.signed_distance_volume()
    out = np.zeros((len(binding), points.shape[1], 3), dtype=np.float32)
    out_counts = np.zeros(len(binding), dtype=np.int64)
    if occupancy is None:
        volume, origin, spacing, level = np.zeros((2, 2, 2), np.float32), np.zeros(3), 1.0, 0.0
    else:
        volume = np.ascontiguousarray(occupancy.values, dtype=np.float32)
        origin, spacing, level = occupancy.origin, occupancy.spacing, float(inside_level)
    skin_kernel(points, counts, frames, binding.roots, binding.guide_index, binding.weight,
                np.ascontiguousarray(distance.values, dtype=np.float32), distance.origin,
                distance.spacing, float(head_margin), volume, origin, spacing, level, PULL_REACH, out,
                out_counts)
    offsets = np.concatenate([[0], np.cumsum(out_counts)])
    keep = np.arange(out.shape[1])[None, :] < out_counts[:, None]
    return Strands(out[keep], offsets)
