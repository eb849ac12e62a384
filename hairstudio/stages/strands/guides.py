"""``guides``: guide strands from a blue-noise sampling of the scalp (paper Sec. 4.5, step 1).

The roots are a blue-noise set on the scalp: uniform random candidates thinned by weighted
sample elimination (Yuksel 2015), which keeps the requested number of points with no two
close together. Each guide integrates the direction field from its root with fourth-order
Runge-Kutta steps (:func:`hairstudio.stages.strands.tracing.integrate_strands`) until it reaches the
maximum length or leaves the hair volume (inside G_DEF, carved by the masks), sliding over
the head and never entering it. A guide's tip does not hook along the volume's floor
(:func:`cut_tip_hooks`), and each guide is smoothed along its length.

Guides from the scalp follow the field's main flow and can leave parts of the hair volume
empty (on the sample: the inner layer of the hair that hangs along the neck). A share of the
guides (``coverage_fraction``) therefore goes to *coverage guides*: seeded in hair no guide
came near, integrated backward to the scalp (kept only when they get there) and forward to
their tip, like the foundation's fill strands.

The ``simple`` method has no guides (its ``grow`` traces every strand).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import igl
import numpy as np
from numba import njit
from scipy import ndimage
from scipy.spatial import cKDTree

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.stages.strands.field import FIELD_METHODS
from hairstudio.stages.strands.refine import smooth_strands
from hairstudio.stages.strands.tracing import integrate_strands

#: Integrators of :class:`GuidesParams` and their orders.
INTEGRATORS = {"rk4": 4, "euler": 1}


@dataclass(frozen=True)
class GuidesParams:
    """Parameters of ``guides``.

    Attributes
    ----------
    method : str, default: "paper"
        ``simple`` grows no guides.
    count : int, default: 2500
        Guide roots on the scalp (paper: 2,000 to 2,500).
    candidates : int, default: 5
        Random candidates per root that sample elimination thins.
    step : float, default: 0.0025
        Arc length of one integration step, metres (about a voxel).
    max_length : float, default: 0.6
        Longest guide, metres.
    min_length : float, default: 0.008
        Shorter guides mark scalp where no hair grows: they and the strands nearest to
        them are left out.
    integrator : str, default: "rk4"
        ``rk4`` (fourth-order Runge-Kutta) or ``euler``.
    max_turn_degrees : float, default: 37
        A sharper turn between steps ends a guide.
    head_margin : float, default: 0.0015
        Closest a point may come to the head, metres.
    inside_level : float, default: 0.35
        Occupancy above which a point is in the hair volume (0.5 is its surface).
    root_steps : int, default: 2
        Steps that lean on the previous direction (the first on the scalp's normal).
    coverage_fraction : float, default: 0.4
        Share of ``count`` kept for coverage guides (0: blue-noise roots only). Issue 13 at
        ``preview``, with the field's ``scalp_tilt_degrees`` 75: 0.2 -> 0.4 took the mean
        input IoU of shoulders, bun, curly and short from 0.894 to 0.904 (F1 at 4 mm 0.715
        -> 0.713); the budget is seldom all used.
    coverage_radius : float, default: 0.006
        Hair farther than this from every guide is uncovered, metres.
    coverage_turn_degrees : float, default: 89
        ``max_turn_degrees`` of the coverage guides' trace back to the scalp. Hair that
        drapes over the shoulders turns at their top, where the field bends sharply: on
        issue 13's ``shoulders`` case at ``preview`` only 8 of 300 traces from the chest
        reached the scalp with 37 degrees, 49 with 89 (and ``coverage_slide_degrees`` 80);
        its input IoU went 0.841 -> 0.873 (front view 0.745 -> 0.812), held-out 0.806 ->
        0.844, F1 at 4 mm 0.845 -> 0.850. The sample, bun, curly and short moved by at most
        0.005 input IoU (three up, one down) and 0.005 held out. The guides are smoothed after.
    coverage_slide_degrees : float, default: 80
        ``max_slide_degrees`` of the coverage guides, which go where the others did not
        (along the hair volume's walls, e.g. its front edge by the face, the shoulders).
    coverage_join_radius : float, default: 0.01
        A coverage guide whose way back ends this close to a guide, not on the scalp,
        continues that guide, metres (0: it is dropped). On issue 13's bun at ``full``
        the guides run up to the bun's base and stop where it coils, and no way back from
        the coil reaches the scalp: 0 -> 5 -> 10 mm took its F1 at 4 mm 0.527 -> 0.693 ->
        0.735, input IoU 0.940 -> 0.962 -> 0.964, held-out 0.903 -> 0.929 -> 0.933.
    coverage_root_reach : float, default: 0.0
        A coverage guide whose way back ends neither on the scalp nor by a guide, but this
        close to the scalp, is rooted at the nearest scalp point and joined to it straight,
        metres (0: it is dropped). ``build_pipeline`` sets 0.03 for one or two photos
        (:data:`~hairstudio.stages.graph.FEW_VIEWS_ROOT_REACH`): there the hair volume is
        wider than the field's flow back to the scalp (the astronaut's bob, one photo, at
        ``full``: input IoU 0.846 -> 0.942, the guides had left 14 % of the mask empty; the
        sample, input / held-out IoU, one view 0.895 / 0.822 -> 0.939 / 0.863, two 0.958 /
        0.801 -> 0.957 / 0.830). With three and four views it cost held-out IoU (0.888 ->
        0.878, 0.886 -> 0.873; issue 13's nine cases at ``preview`` 0.864 -> 0.860).
    smoothing_passes : int, default: 30
        Passes of (1/4, 1/2, 1/4) smoothing of each guide's interior vertices after tracing
        (the field's voxel-scale jitter; roots and tips stay, nothing moves toward the head).
        Thirty passes are a Gaussian of about four steps (1 cm): on the sample at ``full`` the
        held-out orientation error is 18.45 degrees with 3 passes, 18.27 with 10, 18.07
        with 30, and lower with 30 than with 10 on all five test cases (curly included);
        a wave of 5 cm keeps half its amplitude, F1 at 2 mm drops by up to 0.03.
    tip_hook_length : float, default: 0.04
        Stretch at a guide's tip, metres, in which it may not hook: it is cut before its
        first step there that turns more than ``tip_hook_degrees`` from the guide's
        direction just before the stretch. Where the hair volume ends, the direction
        field bends along its boundary (on G's underside the texture lies in a tangent
        plane that faces down), and a tip that follows it shows as a horizontal fringe
        below the hair that no photo has. 0: no cut.
    tip_hook_degrees : float, default: 25
    max_slide_degrees : float, default: 15
        At the hair volume's boundary a guide slides along it when that turns it by less
        than this (the field grazes the boundary), else it ends there; 0: it always ends.
    max_floor_slide_degrees : float, default: 15
        The same where the boundary faces up or down (the hair's lower end, its top).
    seed : int, default: 0
        Seed of the root sampling.
    """

    method: str = "paper"
    count: int = 2500
    candidates: int = 5
    step: float = 0.0025
    max_length: float = 0.6
    min_length: float = 0.008
    integrator: str = "rk4"
    max_turn_degrees: float = 37.0
    head_margin: float = 0.0015
    inside_level: float = 0.35
    root_steps: int = 2
    coverage_fraction: float = 0.4
    coverage_radius: float = 0.006
    coverage_turn_degrees: float = 89.0
    coverage_slide_degrees: float = 80.0
    coverage_join_radius: float = 0.01
    coverage_root_reach: float = 0.0
    max_slide_degrees: float = 15.0
    max_floor_slide_degrees: float = 15.0
    smoothing_passes: int = 30
    tip_hook_length: float = 0.04
    tip_hook_degrees: float = 25.0
    seed: int = 0


@dataclass(eq=False)
class GuideStrands:
    """The guide strands and their roots.

    Parameters
    ----------
    strands : Strands
        Every guide, root to tip (some may be shorter than ``min_length``).
    root_normals : (G, 3) float64
        The scalp's unit normal at each root.
    valid : (G,) bool
        Guides at least ``min_length`` long (the others mark scalp without hair).
    """

    strands: Strands
    root_normals: np.ndarray
    valid: np.ndarray

    @property
    def points(self):
        """(M, 3) float32 vertices of :attr:`strands` (so the result reads as strands)."""
        return self.strands.points

    @property
    def offsets(self):
        """(N + 1,) int64 offsets of :attr:`strands`."""
        return self.strands.offsets

    @property
    def roots(self) -> np.ndarray:
        """(G, 3) float64 roots, metres."""
        return self.strands.points[self.strands.offsets[:-1]].astype(np.float64)


@njit(cache=True)
def _eliminate(count, pairs_first, pairs_second, pair_weight, candidates):
    """Weighted sample elimination: which of ``candidates`` points survive (bool array).

    Each point's weight is the sum of its pairs' weights; the heaviest point goes first and
    its pairs' weights leave its neighbours, until ``count`` points are left.
    """
    weight = np.zeros(candidates)
    start = np.zeros(candidates + 1, np.int64)
    for k in range(len(pairs_first)):
        weight[pairs_first[k]] += pair_weight[k]
        start[pairs_first[k] + 1] += 1
    for i in range(candidates):
        start[i + 1] += start[i]
    alive = np.ones(candidates, np.bool_)
    for _ in range(candidates - count):
        best, heaviest = -1, -1.0
        for i in range(candidates):
            if alive[i] and weight[i] > heaviest:
                best, heaviest = i, weight[i]
        alive[best] = False
        for k in range(start[best], start[best + 1]):
            weight[pairs_second[k]] -= pair_weight[k]
    return alive


def blue_noise_samples(mesh, count: int, rng: np.random.Generator, candidates: int = 5):
    """Points on a surface with blue-noise spacing (weighted sample elimination).

    ``candidates * count`` random points are drawn uniformly by area; the elimination then
    removes, one at a time, the point most crowded by its neighbours within ``2 r_max``
    (weight ``(1 - d / (2 r_max))^8``), where ``2 r_max = sqrt(2 A / (sqrt(3) count))`` is the
    spacing of a hexagonal packing of ``count`` points over the area ``A`` (Yuksel 2015).

    Parameters
    ----------
    mesh : TriangleMesh
    count : int
    rng : numpy.random.Generator
    candidates : int, default: 5

    Returns
    -------
    points : (count, 3) float64, metres
    face_index : (count,) int64
    """
    pool, faces = mesh.sample_surface(max(count, 1) * max(candidates, 1), rng)
    if count >= len(pool):
        return pool, faces
    spacing = math.sqrt(2.0 * mesh.face_areas().sum() / (math.sqrt(3.0) * count))
    pairs = cKDTree(pool).query_pairs(spacing, output_type="ndarray")
    pairs = np.concatenate([pairs, pairs[:, ::-1]])
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    distance = np.linalg.norm(pool[pairs[:, 0]] - pool[pairs[:, 1]], axis=1)
    pair_weight = (1.0 - distance / spacing) ** 8
    alive = _eliminate(count, pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64),
                       pair_weight, len(pool))
    return pool[alive], faces[alive]


@njit(cache=True)
def _unhooked_counts(points, offsets, reach, cos_max):
    """Vertices each strand keeps when cut before its first hook at the tip."""
    strands = len(offsets) - 1
    counts = np.empty(strands, np.int64)
    for s in range(strands):
        start, n = offsets[s], offsets[s + 1] - offsets[s]
        counts[s] = n
        window = n - reach - 1                 # the stretch's first vertex
        if window < 2:
            continue
        rx = points[start + window, 0] - points[start + window - 2, 0]
        ry = points[start + window, 1] - points[start + window - 2, 1]
        rz = points[start + window, 2] - points[start + window - 2, 2]
        norm = math.sqrt(rx * rx + ry * ry + rz * rz)
        if norm < 1e-12:
            continue
        for j in range(window, n - 1):
            sx = points[start + j + 1, 0] - points[start + j, 0]
            sy = points[start + j + 1, 1] - points[start + j, 1]
            sz = points[start + j + 1, 2] - points[start + j, 2]
            length = math.sqrt(sx * sx + sy * sy + sz * sz)
            if length > 1e-12 and (rx * sx + ry * sy + rz * sz) < cos_max * norm * length:
                counts[s] = j + 1
                break
    return counts


def cut_tip_hooks(strands: Strands, reach_steps: int, max_degrees: float) -> Strands:
    """Each strand cut before its first step in the last ``reach_steps`` that turns by more
    than ``max_degrees`` from the strand's direction (over two steps) just before them.

    Parameters
    ----------
    strands : Strands
    reach_steps : int
        Steps at the tip that are tested (0: nothing is cut).
    max_degrees : float

    Returns
    -------
    Strands
        The same strands, some shorter (each keeps at least the stretch before the tip).
    """
    if reach_steps <= 0 or not len(strands):
        return strands
    counts = _unhooked_counts(strands.points.astype(np.float64), strands.offsets.astype(np.int64),
                              int(reach_steps), math.cos(math.radians(max_degrees)))
    column = np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], strands.counts)
    keep = column < np.repeat(counts, strands.counts)
    return Strands(strands.points[keep], np.concatenate([[0], np.cumsum(counts)]))


def trace_guides(field, head, roots: np.ndarray, headings: np.ndarray, params: GuidesParams,
                 backward: bool = False, root_steps: int | None = None,
                 max_slide_degrees: float | None = None):
    """Integrate the field from each start: ((N, S + 1, 3) float32 points, (N,) int64 counts).

    ``backward`` integrates the reversed field (toward the roots); ``root_steps`` and
    ``max_slide_degrees`` replace the params' values when given.
    """
    if params.integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {params.integrator!r} (expected one of "
                         f"{', '.join(INTEGRATORS)})")
    distance = head.signed_distance_volume()
    steps = int(math.ceil(params.max_length / params.step))
    out_points = np.zeros((len(roots), steps + 1, 3), dtype=np.float32)
    out_counts = np.zeros(len(roots), dtype=np.int64)
    direction = np.ascontiguousarray(field.direction.values, dtype=np.float32)
    wall = params.max_slide_degrees if max_slide_degrees is None else max_slide_degrees
    slide, floor = (math.cos(math.radians(a)) if a > 0 else 1.0
                    for a in (wall, params.max_floor_slide_degrees))
    integrate_strands(np.ascontiguousarray(roots, np.float64), np.ascontiguousarray(headings, np.float64),
                      -direction if backward else direction,
                      np.ascontiguousarray(field.occupancy.values, dtype=np.float32),
                      field.direction.origin, field.direction.spacing,
                      np.ascontiguousarray(distance.values, dtype=np.float32), distance.origin,
                      distance.spacing, params.step, steps, INTEGRATORS[params.integrator],
                      math.cos(math.radians(params.max_turn_degrees)), params.head_margin,
                      params.inside_level, params.root_steps if root_steps is None else root_steps,
                      slide, floor, out_points, out_counts)
    return out_points, out_counts


def uncovered_voxels(occupancy, points: np.ndarray, radius: float) -> np.ndarray:
    """(K, 3) int64 hair voxels farther than ``radius`` (metres) from the voxel of every point."""
    shape = np.array(occupancy.shape)
    hair = occupancy.values > 0.5
    if not len(points):
        return np.argwhere(hair)
    index = np.clip(np.rint(occupancy.to_index(points)).astype(np.int64), 0, shape - 1)
    covered = np.zeros(occupancy.shape, dtype=bool)
    covered[tuple(index.T)] = True
    reach = radius / occupancy.spacing
    r = int(np.floor(reach))
    if r >= 1:
        offsets = np.mgrid[-r:r + 1, -r:r + 1, -r:r + 1]
        ball = (offsets ** 2).sum(axis=0) <= reach ** 2
        covered = ndimage.binary_dilation(covered, structure=ball)
    return np.argwhere(hair & ~covered)


def spread_choice(cells: np.ndarray, spacing: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``cells`` in random order, at most one per block of ``spacing`` voxels."""
    order = rng.permutation(len(cells))
    _, first = np.unique(cells[order] // max(spacing, 1), axis=0, return_index=True)
    return order[np.sort(first)]


def coverage_guides(field, head, guides: list, guide_normals: np.ndarray, budget: int,
                    params: GuidesParams, rng: np.random.Generator):
    """Guides through hair the others missed: (list of (K, 3) float32 polylines, (N, 3) normals).

    Rounds of seeds in the uncovered hair (one per block of twice the coverage radius)
    are integrated backward; those that reach the scalp (within three steps and the
    margin) become guides rooted at the nearest scalp point, those that end within
    ``coverage_join_radius`` of a guide continue it (its root, its path to there, then the
    seed's), and both cover their hair before the next round.

    Parameters
    ----------
    guides : list of (K, 3) float32
        The guides so far, root first.
    guide_normals : (len(guides), 3) float
        Their roots' scalp normals.
    """
    polylines, normals = [], []
    backward_params = dataclasses.replace(params, max_turn_degrees=params.coverage_turn_degrees)
    occupancy = field.occupancy
    block = max(1, int(round(2 * params.coverage_radius / occupancy.spacing)))
    scalp_normals = head.scalp.face_normals()
    steps = int(math.ceil(params.max_length / params.step))
    covered = list(guides)
    for _ in range(4):
        wanted = budget - len(polylines)
        if wanted <= 0:
            break
        missed = uncovered_voxels(occupancy, np.concatenate(covered), params.coverage_radius)
        if not len(missed):
            break
        chosen = missed[spread_choice(missed, block, rng)]
        chosen = chosen[rng.permutation(len(chosen))[:2 * wanted]]
        seeds = occupancy.origin + occupancy.spacing * chosen.astype(np.float64)
        headings = field.direction.sample(seeds)
        length = np.linalg.norm(headings, axis=1)
        # Seeds within the head's margin would start a guide where none may be.
        ok = (length > 0.5) & (head.signed_distance_volume().sample(seeds, fill=1.0)
                               > 2 * params.head_margin)
        seeds, headings = seeds[ok], headings[ok] / length[ok, None]
        if not len(seeds):
            break
        back, back_counts = trace_guides(field, head, seeds, -headings, backward_params, backward=True,
                                         root_steps=0, max_slide_degrees=params.coverage_slide_degrees)
        ends = back[np.arange(len(seeds)), back_counts - 1].astype(np.float64)
        squared, faces, closest = igl.point_mesh_squared_distance(ends, head.scalp.vertices,
                                                                  head.scalp.faces)
        on_scalp = np.sqrt(squared) < 3 * params.step + params.head_margin
        starts = {int(s): closest[s][None].astype(np.float32) for s in np.flatnonzero(on_scalp)}
        root_normals = {s: scalp_normals[faces[s]] for s in starts}
        if params.coverage_join_radius > 0 and not on_scalp.all():
            # Hair that the field does not lead back to the scalp (a bun's coil, where the
            # guides end at its base) continues the guide that came nearest.
            pool = covered[:len(guides)] + polylines
            owner = np.repeat(np.arange(len(pool)), [len(line) for line in pool])
            vertex = np.concatenate([np.arange(len(line)) for line in pool])
            distance, nearest = cKDTree(np.concatenate(pool)).query(ends[~on_scalp])
            for s, d, n in zip(np.flatnonzero(~on_scalp), distance, nearest):
                if d < params.coverage_join_radius:
                    line = pool[owner[n]]
                    starts[int(s)] = line[:vertex[n] + 1]
                    root_normals[int(s)] = (guide_normals[owner[n]] if owner[n] < len(guides)
                                            else normals[owner[n] - len(guides)])
        if params.coverage_root_reach > 0:
            # The way back left the hair volume short of the scalp (a bob's bulge at the
            # side, wider than the field's flow back): root it straight at the scalp.
            for s in np.flatnonzero(~on_scalp):
                gap = float(np.sqrt(squared[s]))
                if int(s) in starts or gap >= params.coverage_root_reach:
                    continue
                count = max(1, int(math.ceil(gap / params.step)))
                along = (np.arange(count) / count)[:, None]
                starts[int(s)] = (closest[s] + along * (ends[s] - closest[s])).astype(np.float32)
                root_normals[int(s)] = scalp_normals[faces[s]]
        reached = np.array(sorted(starts), dtype=np.int64)[:wanted]
        if not len(reached):
            break
        forward, forward_counts = trace_guides(field, head, seeds[reached], headings[reached], params,
                                               root_steps=0,
                                               max_slide_degrees=params.coverage_slide_degrees)
        for k, s in enumerate(reached):
            path = np.concatenate([starts[s], back[s, :back_counts[s]][::-1],
                                   forward[k, 1:forward_counts[k]]])[:steps + 1]
            polylines.append(path)
            normals.append(root_normals[s])
            covered.append(path)
    return polylines, np.array(normals, dtype=np.float64).reshape(-1, 3)


def grow_guides(field, head, params: GuidesParams):
    """The guide strands (a generator returning GuideStrands)."""
    rng = np.random.default_rng(params.seed)
    coverage = int(round(params.count * min(max(params.coverage_fraction, 0.0), 1.0)))
    count = params.count - coverage
    yield Progress(0.0, f"sampling {count} guide roots (blue noise)")
    roots, faces = blue_noise_samples(head.scalp, count, rng, params.candidates)
    normals = head.scalp.face_normals()[faces]
    yield Progress(0.3, f"tracing {len(roots)} guides ({params.integrator})")
    points, counts = trace_guides(field, head, roots, normals, params)
    polylines = [points[s, :counts[s]] for s in range(len(roots))]
    if coverage > 0:
        yield Progress(0.6, f"up to {coverage} guides through the hair the others missed")
        extra, extra_normals = coverage_guides(field, head, polylines, normals, coverage, params,
                                               rng)
        polylines += extra
        normals = np.concatenate([normals, extra_normals])
    strands = cut_tip_hooks(Strands.from_list(polylines),
                            int(round(params.tip_hook_length / params.step)), params.tip_hook_degrees)
    if params.smoothing_passes > 0:
        strands = smooth_strands(strands, params.smoothing_passes, head, params.head_margin)
    valid = strands.lengths() >= params.min_length
    yield Progress(0.99, f"{int(valid.sum())} guides of {len(strands)} grow hair "
                         f"({len(strands) - len(roots)} through missed hair)")
    return GuideStrands(strands, normals, valid)


class Guides(Stage):
    """Guide strands from blue-noise roots, integrated through the field."""

    name, version = "guides", 8
    inputs = ("field", "head")
    Params = GuidesParams

    def run(self, inputs, params: GuidesParams):
        if params.method not in FIELD_METHODS:
            raise ValueError(f"unknown strands method {params.method!r} (expected one of "
                             f"{', '.join(FIELD_METHODS)})")
        if params.method == "simple":
            return None
        guides = yield from grow_guides(inputs["field"], inputs["head"], params)
        return guides
