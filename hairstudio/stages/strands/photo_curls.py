"""Curls from the photos: each strand's helix phase fitted to the views' 2D orientation.

The 3D field (2.5-4 mm voxels) cannot hold a curl of a few millimetres, so the strands
come out of growth straight; the photos still show the curls. A candidate curl of a strand
with arc length ``s`` from its root, in the frame of its tangent ``t``, the head's outward
direction ``o`` laid across ``t`` and ``side = t x o``, moves each vertex by

    r * ramp(s) * (sin(a) * side + hand * cos(a) * o),   a = 2 pi s / pitch + phase,

a helix for ``hand`` +-1 and a planar wave for 0, ``ramp`` growing from 0 at the root to
1 at ``fade``. For every strand and every candidate (radius, pitch, hand, phase) the
curled strand's segments are projected into each view that sees them (no farther than a
tolerance behind the straight hair's front there) and compared with the photo's Gabor
orientation: ``sum confidence * cos(2 * angle difference)``. One (radius, pitch, hand) is
chosen for the whole hair, the one that explains the photos best; each strand's phase may
drift slowly along it (:func:`phase_paths`: our strands do not follow the truth's clumps,
so one phase per strand fits only its first few centimetres). Strands no view sees take
the phases of the seen strand rooted nearest (curls come in clumps that share a phase).
Whether hair curls at all is told from the photos alone (:func:`orientation_coherence`:
curls turn the orientation within a few millimetres), and ``min_gain`` asks the chosen
curl to explain the photos at least that much better than straight strands. Wherever a view
from all round the hair would see the curl, it is flattened (:func:`fade_where_seen`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from hairstudio.core.camera import Camera
from hairstudio.core.parallel import each_view_in_parallel, in_parallel
from hairstudio.core.strands import Strands
from hairstudio.render import rasterize_strands, render_mesh_depth, render_strands_depth
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.strands.skinning import padded


@dataclass(eq=False)
class CurlFit:
    """The curl chosen for a strand set.

    Parameters
    ----------
    radius, pitch : float, metres
        The whole hair's curl (0 radius: none).
    hand : int
        +1 or -1 (helix), 0 (planar wave).
    phase : (F, L) float64, radians
        Per strand and vertex (padded as :func:`~hairstudio.stages.strands.skinning.padded`).
    curled : (F,) bool
        Strands that take the curl (some evidence within the pooling radius).
    gain : float
        How much better the chosen curl explains the photos than straight strands, as a
        share of the confidence seen.
    """

    radius: float
    pitch: float
    hand: int
    phase: np.ndarray
    curled: np.ndarray
    gain: float


def orientation_coherence(views: dict, masks: dict, cameras: dict, scale: float) -> float:
    """How alike the photos' orientations are within ``scale`` (metres) of each other.

    ``|G * (c e^(2 i angle))| / (G * c)`` with ``G`` a Gaussian of ``scale``, averaged over
    the hair (the masks eroded by two ``scale``) of all views: 1 where the hair runs one way,
    lower where it turns within a few millimetres. Issue 13's cases at ``scale`` 4 mm: curly
    0.59, wavy 0.64, short 0.70, the other five 0.70-0.79.
    """
    def sums(name):
        cx, sy = views[name]
        sigma = max(scale * cameras[name].pixels_per_metre, 0.5)
        confidence = np.hypot(cx, sy)
        blurred = [cv2.GaussianBlur(np.ascontiguousarray(x), (0, 0), sigma) for x in (cx, sy, confidence)]
        size = int(4 * sigma) | 1
        inner = cv2.erode(masks[name].astype(np.uint8), np.ones((size, size), np.uint8)) > 0
        return float(np.hypot(blurred[0], blurred[1])[inner].sum()), float(blurred[2][inner].sum())

    # The views side by side, summed in their order (the same total to the bit).
    total, weight = 0.0, 0.0
    for view_total, view_weight in each_view_in_parallel(sums, list(views)):
        total += view_total
        weight += view_weight
    return total / weight if weight > 0 else 1.0


def front_depth(strands: Strands, camera: Camera, head) -> np.ndarray:
    """(H, W) float32 depth of the front-most strand or head surface in ``camera``'s view,
    metres, +inf where neither is."""
    return np.minimum(render_strands_depth(strands, camera, 3.0),
                      occluder_depth(head, camera)).astype(np.float32)


def front_depths(strands: Strands, cameras: dict, head) -> np.ndarray:
    """(V, H, W) :func:`front_depth` in each camera's view (in ``cameras``' order; all of
    one size)."""
    return np.stack(each_view_in_parallel(lambda camera: front_depth(strands, camera, head),
                                          list(cameras.values())))


def near_front(strands: Strands, cameras: dict, front: np.ndarray, reach: float) -> np.ndarray:
    """(V, M) bool: vertices within ``reach`` (metres) behind the front depth in each view."""
    points = strands.points.astype(np.float64)
    out = np.zeros((len(cameras), len(points)), dtype=bool)
    for v, camera in enumerate(cameras.values()):
        uv = camera.project(points)
        inside = (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < camera.width - 1) & (uv[:, 1] < camera.height - 1)
        u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, camera.width - 1)
        w = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, camera.height - 1)
        out[v] = inside & (camera.depth(points) <= front[v, w, u] + reach)
    return out


def curl_frames(points: np.ndarray, counts: np.ndarray, head):
    """Tangents' ``side`` and ``outward`` unit vectors on the padded ``(F, L, 3)`` grid
    (zero on the padding and on strands of one vertex)."""
    F, L, _ = points.shape
    live = np.arange(L)[None, :] < counts[:, None]
    # Outward: the head's distance gradient, away from its centre where that vanishes.
    gradient = np.zeros_like(points)
    gradient[live] = head.signed_distance_volume().gradient_direction(points[live], head.centre)
    side, outward = np.zeros_like(points), np.zeros_like(points)
    _curl_frames(np.ascontiguousarray(points, dtype=np.float64), np.asarray(counts, np.int64),
                 gradient, side, outward)
    return side, outward


@njit(cache=True)
def _unit(vector):
    """Divide a (3,) vector by its length (by 1e-12 where shorter), in place."""
    norm = max(math.sqrt(vector[0] ** 2 + vector[1] ** 2 + vector[2] ** 2), 1e-12)
    for d in range(3):
        vector[d] /= norm


@njit(cache=True)
def _frame(ahead, behind, gradient, tangent, side, outward):
    """One vertex's curl frame into the (3,) ``tangent``, ``side`` and ``outward``: the
    tangent ``ahead - behind`` (points, metres), ``side = tangent x gradient`` and
    ``outward = side x tangent``, all unit."""
    for d in range(3):
        tangent[d] = ahead[d] - behind[d]
    _unit(tangent)
    side[0] = tangent[1] * gradient[2] - tangent[2] * gradient[1]
    side[1] = tangent[2] * gradient[0] - tangent[0] * gradient[2]
    side[2] = tangent[0] * gradient[1] - tangent[1] * gradient[0]
    _unit(side)
    outward[0] = side[1] * tangent[2] - side[2] * tangent[1]
    outward[1] = side[2] * tangent[0] - side[0] * tangent[2]
    outward[2] = side[0] * tangent[1] - side[1] * tangent[0]


@njit(cache=True, parallel=True)
def _curl_frames(points, counts, gradient, side, outward):
    """:func:`curl_frames` into ``side`` and ``outward`` (:func:`_frame` at every live
    vertex, the tangent by central differences, one-sided at the ends)."""
    for f in prange(points.shape[0]):
        n = counts[f]
        if n < 2:
            continue
        tangent = np.empty(3)
        for i in range(n):
            _frame(points[f, min(i + 1, n - 1)], points[f, max(i - 1, 0)], gradient[f, i],
                   tangent, side[f, i], outward[f, i])


@njit(cache=True)
def _curled(points, side, outward, ramp, arc, f, i, radius, pitch, hand, phase, out):
    a = 2.0 * math.pi * arc[f, i] / pitch + phase
    s, c = radius * ramp[f, i] * math.sin(a), radius * ramp[f, i] * math.cos(a) * hand
    for d in range(3):
        out[d] = points[f, i, d] + s * side[f, i, d] + c * outward[f, i, d]


@njit(cache=True, parallel=True)
def segment_scores(points, counts, side, outward, arc, ramp, visible, P, directions, front,
                   tolerance, maps, radius, pitch, hand, phases, scores, seen):
    """Agreement of each segment of each strand, curled at each phase, with the photos.

    Parameters
    ----------
    points, side, outward : (F, L, 3) float64
    counts : (F,) int64
    arc, ramp : (F, L) float64
    visible : (V, F, L) bool
    P : (V, 2, 4) float64
    directions : (V, 3) float64
        The views' directions.
    front : (V, H, W) float32
        Depth of the straight hair's front (:func:`front_depths`), metres: a curled
        segment is seen where its middle lies at most ``tolerance`` behind it.
    tolerance : float, metres
    maps : (V, 2, H, W) float32
        Confidence times ``(cos, sin)`` of twice the image angle.
    radius, pitch, hand : float
        The curl (radius 0: straight).
    phases : (K,) float64
    scores : (F, L, K) float64, out
        ``sum confidence * cos(2 * angle difference)`` over the views that see segment
        ``i`` (vertices ``i`` and ``i + 1``), zero where none does.
    seen : (F, L) float64, out
        The confidence those views see there.
    """
    F = points.shape[0]
    V, H, W = maps.shape[0], maps.shape[2], maps.shape[3]
    for f in prange(F):
        a = np.empty(3)
        b = np.empty(3)
        for i in range(counts[f] - 1):
            any_view = False
            for v in range(V):
                any_view = any_view or (visible[v, f, i] and visible[v, f, i + 1])
            if not any_view:
                continue
            for k in range(phases.shape[0]):
                _curled(points, side, outward, ramp, arc, f, i, radius, pitch, hand, phases[k], a)
                _curled(points, side, outward, ramp, arc, f, i + 1, radius, pitch, hand,
                        phases[k], b)
                total = 0.0
                weight = 0.0
                for v in range(V):
                    if not (visible[v, f, i] and visible[v, f, i + 1]):
                        continue
                    du = 0.0
                    dv = 0.0
                    mu = P[v, 0, 3]
                    mv = P[v, 1, 3]
                    depth = 0.0
                    for d in range(3):
                        du += P[v, 0, d] * (b[d] - a[d])
                        dv += P[v, 1, d] * (b[d] - a[d])
                        mu += P[v, 0, d] * 0.5 * (a[d] + b[d])
                        mv += P[v, 1, d] * 0.5 * (a[d] + b[d])
                        depth += directions[v, d] * 0.5 * (a[d] + b[d])
                    n = du * du + dv * dv
                    x, y = int(mu + 0.5), int(mv + 0.5)
                    if n < 1e-12 or x < 0 or y < 0 or x >= W or y >= H:
                        continue
                    if depth > front[v, y, x] + tolerance:
                        continue
                    cx, sy = maps[v, 0, y, x], maps[v, 1, y, x]
                    # The image angle is atan2(-dv, du) (image up is -v).
                    total += (cx * (du * du - dv * dv) - sy * 2.0 * du * dv) / n
                    weight += math.sqrt(cx * cx + sy * sy)
                scores[f, i, k] = total
                if k == 0:
                    seen[f, i] = weight


@njit(cache=True, parallel=True)
def phase_paths(scores, counts, jump, path, total):
    """Each strand's phase per vertex: the best path through ``scores``.

    The phase may move by one step of the ``K`` between vertices at a cost of ``jump``,
    by more not at all (the phase drifts slowly along a strand; where no view sees a
    segment its scores are zero and the phase carries on).

    Parameters
    ----------
    scores : (F, L, K) float64
    counts : (F,) int64
    jump : float
    path : (F, L) int64, out
    total : (F,) float64, out
        The path's score.
    """
    F, L, K = scores.shape
    for f in prange(F):
        n = max(counts[f] - 1, 1)
        value = np.zeros(K)
        new = np.zeros(K)
        back = np.zeros((n, K), np.int64)
        for k in range(K):
            value[k] = scores[f, 0, k]
        for i in range(1, n):
            for k in range(K):
                best, arg = value[k], k
                for step in (-1, 1):
                    j = (k + step) % K
                    if value[j] - jump > best:
                        best, arg = value[j] - jump, j
                new[k] = best + scores[f, i, k]
                back[i, k] = arg
            for k in range(K):
                value[k] = new[k]
        k = int(np.argmax(value))
        total[f] = value[k]
        for i in range(n - 1, -1, -1):
            path[f, i] = k
            k = back[i, k]
        for i in range(n, L):
            path[f, i] = path[f, n - 1]


def curl_candidates(radii, pitches, hands):
    """(C,) radius, pitch and hand of every combination."""
    grid = np.array([(r, p, h) for r in radii for p in pitches for h in hands], dtype=np.float64)
    return grid[:, 0].copy(), grid[:, 1].copy(), grid[:, 2].copy()


def arc_and_ramp(points, counts, fade: float):
    """(F, L) arc length from the root, metres, and the curl's ramp in [0, 1]."""
    live = np.arange(points.shape[1])[None, :] < counts[:, None]
    segment = np.linalg.norm(np.diff(points, axis=1), axis=2) * live[:, 1:]
    arc = np.concatenate([np.zeros((len(points), 1)), np.cumsum(segment, axis=1)], axis=1)
    return arc, np.clip(arc / max(fade, 1e-9), 0.0, 1.0)


def fit_curls(strands: Strands, views: dict, cameras: dict, head, radii, pitches, hands,
              phase_count: int, jump: float, fade: float, min_gain: float,
              depth_tolerance: float, unseen: str = "nearest") -> CurlFit:
    """The curl that best explains the photos' orientation (see the module's docstring).

    Parameters
    ----------
    strands : Strands
    views : dict of str to (2, H, W) float32
        :func:`~hairstudio.stages.orientation.photo_orientation.view_orientations`.
    cameras : dict of str to Camera
    head : HeadModel
    radii, pitches : sequence of float, metres
    hands : sequence of int
    phase_count : int
    jump : float
        Cost of a phase step between neighbouring vertices (:func:`phase_paths`).
    fade, depth_tolerance : float, metres
    min_gain : float
    unseen : str, default: "nearest"
        Strands no view sees: ``nearest`` (the nearest seen strand's phases) or ``plain``.

    Returns
    -------
    CurlFit
    """
    names = [name for name in views if name in cameras]
    points, counts = padded(strands)
    points = points.astype(np.float64)
    counts = counts.astype(np.int64)
    side, outward = curl_frames(points, counts, head)
    arc, ramp = arc_and_ramp(points, counts, fade)
    chosen = {n: cameras[n] for n in names}
    front = front_depths(strands, chosen, head)
    flat = near_front(strands, chosen, front, depth_tolerance + max(radii))
    column = np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], strands.counts)
    visible = np.zeros((len(names),) + points.shape[:2], dtype=bool)
    visible[:, strands.strand_index(), column] = flat
    P = np.stack([cameras[n].P for n in names]).astype(np.float64)
    directions = np.stack([cameras[n].direction for n in names]).astype(np.float64)
    maps = np.stack([views[n] for n in names]).astype(np.float32)
    phases = np.arange(phase_count) * (2 * np.pi / phase_count)
    F, L = points.shape[:2]
    straight, seen = np.zeros((F, L, 1)), np.zeros((F, L))
    segment_scores(points, counts, side, outward, arc, ramp, visible, P, directions, front,
                   depth_tolerance, maps, 0.0, 1.0, 0.0,
                   phases[:1], straight, seen)
    total_seen = max(float(seen.sum()), 1e-12)
    plain = float(straight.sum())
    best = None
    scores = np.zeros((F, L, phase_count))
    path, total = np.zeros((F, L), np.int64), np.zeros(F)
    for r, p, h in zip(*curl_candidates(radii, pitches, hands)):
        scores[:] = 0.0
        segment_scores(points, counts, side, outward, arc, ramp, visible, P, directions, front,
                       depth_tolerance, maps, r, p, h,
                       phases, scores, np.zeros((F, L)))
        phase_paths(scores, counts, jump, path, total)
        gain = (float(total.sum()) - plain) / total_seen
        if best is None or gain > best[0]:
            best = (gain, r, p, h, path.copy())
    _, r, p, h, path = best
    # Whether the hair curls: the chosen curl with one phase per strand (a path free to
    # turn would fit a curl to noise) against straight strands.
    scores[:] = 0.0
    segment_scores(points, counts, side, outward, arc, ramp, visible, P, directions, front,
                   depth_tolerance, maps, r, p, h, phases, scores, np.zeros((F, L)))
    phase_paths(scores, counts, np.inf, np.zeros((F, L), np.int64), total)
    gain = (float(total.sum()) - plain) / total_seen
    looked = seen.sum(axis=1) > 0
    curled = np.ones(F, dtype=bool) if gain >= min_gain else np.zeros(F, dtype=bool)
    if unseen == "plain":
        curled &= looked
    elif looked.any() and not looked.all():
        # A strand no view sees takes the phases of the seen strand rooted nearest to it.
        _, nearest = cKDTree(points[looked, 0]).query(points[~looked, 0])
        path[~looked] = path[np.flatnonzero(looked)[nearest]]
    return CurlFit(float(r), float(p), int(h), phases[path], curled, float(gain))


def depth_below_front(strands: Strands, cameras: dict, front: np.ndarray) -> np.ndarray:
    """(M,) float64 how far (metres) each vertex lies behind the hair's front, the least
    over the views (``front`` from :func:`front_depths` in ``cameras``' order)."""
    points = strands.points.astype(np.float64)
    below = np.full(len(points), np.inf)
    for v, camera in enumerate(cameras.values()):
        uv = camera.project(points)
        u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, camera.width - 1)
        w = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, camera.height - 1)
        below = np.minimum(below, camera.depth(points) - front[v, w, u])
    return below


def shell_cameras(strands: Strands, pixels_per_metre: float, elevations=(0.0, 50.0),
                  azimuths: int = 8) -> dict:
    """Cameras all round the hair (``azimuths`` about the vertical at each elevation,
    degrees), framing its bounding box at ``pixels_per_metre``."""
    lower, upper = strands.points.min(axis=0), strands.points.max(axis=0)
    centre = (lower + upper) / 2.0
    size = int(np.ceil(float(np.linalg.norm(upper - lower)) * pixels_per_metre)) + 8
    cameras = {}
    for elevation in elevations:
        for k in range(azimuths):
            yaw, pitch = 2 * np.pi * k / azimuths, np.radians(elevation)
            direction = (np.cos(pitch) * np.sin(yaw), -np.sin(pitch), np.cos(pitch) * np.cos(yaw))
            name = f"shell_{elevation:g}_{k}"
            cameras[name] = Camera.standard(name, pixels_per_metre, centre, size, size, direction)
    return cameras


def curl_displacement(strands: Strands, fit: CurlFit, head, fade: float) -> np.ndarray:
    """(M, 3) float64 each vertex's displacement by ``fit``'s curl, metres (zero on the
    strands not curled); the frames of :func:`curl_frames`, strand by strand."""
    points = strands.points.astype(np.float64)
    gradient = head.signed_distance_volume().gradient_direction(points, head.centre)
    out = np.zeros_like(points)
    _curl_displacement(points, strands.offsets.astype(np.int64), np.ascontiguousarray(gradient),
                       np.ascontiguousarray(fit.phase, dtype=np.float64),
                       fit.curled.astype(np.bool_), float(fit.radius), float(fit.pitch),
                       float(fit.hand), float(fade), out)
    return out


@njit(cache=True, parallel=True)
def _curl_displacement(points, offsets, gradient, phase, curled, radius, pitch, hand, fade, out):
    """:func:`curl_displacement` into (M, 3) ``out``: ``points`` (M, 3) metres, ``gradient`` the
    head's outward unit direction at each, ``phase`` (F, L) radians per strand and vertex."""
    for f in prange(len(offsets) - 1):
        start, end = offsets[f], offsets[f + 1]
        if not curled[f] or end - start < 2:
            continue
        tangent, side, outward = np.empty(3), np.empty(3), np.empty(3)
        arc = 0.0
        for i in range(start, end):
            if i > start:
                arc += math.sqrt((points[i, 0] - points[i - 1, 0]) ** 2
                                 + (points[i, 1] - points[i - 1, 1]) ** 2
                                 + (points[i, 2] - points[i - 1, 2]) ** 2)
            _frame(points[min(i + 1, end - 1)], points[max(i - 1, start)], gradient[i],
                   tangent, side, outward)
            size = radius * min(arc / max(fade, 1e-9), 1.0)
            angle = 2.0 * math.pi * arc / pitch + phase[f, i - start]
            across = size * math.sin(angle)
            along = hand * size * math.cos(angle)
            for d in range(3):
                out[i, d] = across * side[d] + along * outward[d]


def apply_curls(strands: Strands, fit: CurlFit, head, fade: float, scale=None,
                displacement: np.ndarray | None = None) -> np.ndarray:
    """(M, 3) float64 the strands' vertices with ``fit``'s curl on the curled strands.

    ``scale`` : (M,) float in [0, 1], optional, multiplies each vertex's curl.
    ``displacement`` : (M, 3) float64, metres, optional: :func:`curl_displacement`, when
    the caller has it.
    """
    if displacement is None:
        displacement = curl_displacement(strands, fit, head, fade)
    if scale is not None:
        displacement = displacement * np.asarray(scale, dtype=np.float64)[:, None]
    return strands.points.astype(np.float64) + displacement


def seen_vertices(strands: Strands, cameras: dict, head_depths: list, width_px: float = 1.5) -> np.ndarray:
    """(M,) bool: the vertices of the segments drawn front-most, in front of the head, at
    some pixel of some camera (lines ``width_px`` wide; ``head_depths`` the head's
    :func:`~hairstudio.render.render_mesh_depth` in each of ``cameras``, in order). The
    views are drawn several at a time (:func:`~hairstudio.core.parallel.in_parallel`)."""
    segments = np.ascontiguousarray(strands.segments(), dtype=np.int64)

    def drawn(camera, head_depth):
        frame = rasterize_strands(strands, camera, width_px, segments)
        shown = (frame.segment_id >= 0) & (frame.depth <= head_depth)
        return np.unique(frame.segment_id[shown])

    seen = np.zeros(strands.n_points, dtype=bool)
    for ids in in_parallel([lambda c=c, h=h: drawn(c, h)
                            for c, h in zip(cameras.values(), head_depths)]):
        seen[segments[ids].ravel()] = True
    return seen


@njit(cache=True, parallel=True)
def steps_from_seen(offsets, seen, out):
    """Per vertex, the vertices along its strand to the nearest ``seen`` one.

    Parameters
    ----------
    offsets : (F + 1,) int64
    seen : (M,) bool
    out : (M,) float64, out
        0 on a seen vertex, inf on a strand with none.
    """
    for f in prange(len(offsets) - 1):
        run = np.inf
        for i in range(offsets[f], offsets[f + 1]):
            run = 0.0 if seen[i] else run + 1.0
            out[i] = run
        run = np.inf
        for i in range(offsets[f + 1] - 1, offsets[f] - 1, -1):
            run = 0.0 if seen[i] else run + 1.0
            out[i] = min(out[i], run)


def fade_where_seen(strands: Strands, displacement: np.ndarray, head, scale: np.ndarray,
                    passes: int, fade_vertices: int, pixels_per_metre: float) -> np.ndarray:
    """Lower the curl to 0 wherever a view from all round the hair would see it.

    The curl's phase is fitted where an input view sees a strand; elsewhere it is carried
    along the strand or taken from a neighbour, no nearer the truth's than chance, and a
    curl off the truth's by chance turns the strand's drawn orientation farther from it
    than no curl does. Where a photo did fix the phase it is still a few millimetres off
    (our strands' axes do not follow the truth's), so those are flattened too: the input
    views' orientation error falls with the rest. The hair's front layer has gaps, so
    views see curled vertices well behind the front through them (issue 13's curly case
    at ``full``: 10-16 % of every view's pixels). Each pass curls the strands, draws them
    from :func:`shell_cameras` and flattens the curl on every vertex drawn front-most, so
    the next pass sees what the last one left.

    Parameters
    ----------
    strands : Strands
        The straight strands.
    displacement : (M, 3) float64, metres
        :func:`curl_displacement`.
    head : HeadModel
        Hides what it hides.
    scale : (M,) float in [0, 1]
        The curl per vertex so far (as :func:`apply_curls` takes it).
    passes : int
        Drawings of the curled strands.
    fade_vertices : int
        Vertices along the strand over which the curl comes back beside a flattened one.
    pixels_per_metre : float
        Resolution of the 16 views (strands 1.5 pixels wide).

    Returns
    -------
    (M,) float64
        The new scale, never above ``scale``.
    """
    around = shell_cameras(strands, pixels_per_metre)
    head_depths = in_parallel([lambda c=c: render_mesh_depth(head.occluder, c)
                               for c in around.values()])
    scale = np.asarray(scale, dtype=np.float64).copy()
    steps = np.empty(strands.n_points)
    points = strands.points.astype(np.float64)
    for _ in range(passes):
        curled = Strands((points + displacement * scale[:, None]).astype(np.float32),
                         strands.offsets)
        steps_from_seen(strands.offsets.astype(np.int64), seen_vertices(curled, around, head_depths),
                        steps)
        np.minimum(scale, np.clip(steps / max(fade_vertices, 1), 0.0, 1.0), out=scale)
    return scale
