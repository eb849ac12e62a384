"""``grow``: the full set of strands (paper Sec. 4.5).

``method="paper"`` (the default) keeps the guide strands (``guides``) and fills the hair up
to ``strand_count`` from them: each new root is sampled uniformly on the scalp, copies its
nearest guide and is bound to its nearest guides by linear blend skinning
(:mod:`hairstudio.stages.strands.skinning`, after Hu et al. 2015). Roots whose nearest guide grows no
hair (shorter than the guides' ``min_length``) are drawn again.

``method="simple"`` is the foundation's: every strand is traced from a root sampled uniformly
on the scalp, one voxel per step along the interpolated direction, sliding along the hair
volume's boundary, ending when the strand turns by more than ``max_turn_degrees`` in one
step, leaves the hair volume, or reaches ``max_length``; then some are replaced by strands
through hair the others missed. Points never enter the head.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import igl
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.stages.strands.field import FIELD_METHODS
from hairstudio.stages.strands.skinning import SkinnedHair, bind_to_guides, skin_strands
from hairstudio.stages.strands.tracing import trace_strands


@dataclass(frozen=True)
class GrowParams:
    """Parameters of ``grow``.

    Attributes
    ----------
    strand_count : int, default: 30000
    step : float, default: 0.0025
        Step length, metres (about one voxel).
    max_length : float, default: 0.6
        Longest strand, metres.
    min_length : float, default: 0.008
        Shorter strands are dropped (their roots lie where no hair grows).
    max_turn_degrees : float, default: 37
        Sharper turns between steps end a strand.
    head_margin : float, default: 0.0015
        Closest a point may come to the head, metres.
    stiffness : float, default: 0.5
        Weight of a strand's previous direction against the field's at each step.
    inside_level : float, default: 0.35
        Occupancy above which a point is in the hair volume (0.5 is the surface itself;
        a little lower lets the outermost strands reach the silhouette).
    fill_fraction : float, default: 0.25
        Up to this share of the strands is replaced by strands through hair the others
        missed (traced from there back to the scalp); 0 turns the fill off.
    seed : int, default: 0
        Seed of the root sampling.
    method : str, default: "paper"
        ``paper``: guides plus skinned fill; ``simple``: every strand traced.
    neighbours : int, default: 4
        ``paper``: guides each filled strand is skinned to.
    rotate_offsets : bool, default: True
        ``paper``: carry each root offset along a guide with its transported frame (linear
        blend skinning); False translates it.
    pull_level : float, default: 0.0
        ``paper``: a filled vertex where the hair volume's occupancy is below this is drawn
        back toward its nearest guide (0: never). Off by default: the pull bends the fill
        where the guides' blend crosses the volume's edge (at ``full``, 0.35 gave 0.18
        degrees more held-out orientation error on the long test case, 0.01 on the
        straight one, and F1 no better); the mask constraint and the head's margin still
        hold.
    """

    strand_count: int = 30_000
    step: float = 0.0025
    max_length: float = 0.6
    min_length: float = 0.008
    max_turn_degrees: float = 37.0
    head_margin: float = 0.0015
    stiffness: float = 0.5
    inside_level: float = 0.35
    fill_fraction: float = 0.25
    seed: int = 0
    method: str = "paper"
    neighbours: int = 4
    rotate_offsets: bool = True
    pull_level: float = 0.0


def sample_roots(scalp, count: int, rng: np.random.Generator):
    """Roots uniformly distributed over the scalp: ((count, 3) points, (count, 3) normals)."""
    points, faces = scalp.sample_surface(count, rng)
    return points, scalp.face_normals()[faces]


class _Tracer:
    """The field, the hair volume and the head packed once for the numba tracer."""

    def __init__(self, field, head, params: GrowParams):
        self.field, self.params = field, params
        self.head_distance = head.signed_distance_volume()
        self.max_steps = int(math.ceil(params.max_length / params.step))
        self.direction = np.ascontiguousarray(field.direction.values, dtype=np.float32)
        self.occupancy = np.ascontiguousarray(field.occupancy.values, dtype=np.float32)
        self.distance = np.ascontiguousarray(self.head_distance.values, dtype=np.float32)

    def trace(self, starts: np.ndarray, headings: np.ndarray, backward: bool = False,
              max_steps: int | None = None):
        """Trace from each start; returns ((N, S + 1, 3) float32 points, (N,) int64 counts)."""
        steps = self.max_steps if max_steps is None else max_steps
        out_points = np.zeros((len(starts), steps + 1, 3), dtype=np.float32)
        out_counts = np.zeros(len(starts), dtype=np.int64)
        direction = -self.direction if backward else self.direction
        params = self.params
        trace_strands(np.ascontiguousarray(starts, np.float64), np.ascontiguousarray(headings, np.float64),
                      direction, self.occupancy, self.field.direction.origin,
                      self.field.direction.spacing, self.distance, self.head_distance.origin,
                      self.head_distance.spacing, params.step, steps,
                      math.cos(math.radians(params.max_turn_degrees)), params.head_margin,
                      params.stiffness, params.inside_level, out_points, out_counts)
        return out_points, out_counts


def uncovered_hair(strands_points: np.ndarray, occupancy, radius_voxels: int = 1) -> np.ndarray:
    """(K, 3) int64 hair-volume voxels with no strand point within ``radius_voxels``."""
    shape = np.array(occupancy.shape)
    index = np.clip(np.rint(occupancy.to_index(strands_points)).astype(np.int64), 0, shape - 1)
    covered = np.zeros(occupancy.shape, dtype=bool)
    covered[tuple(index.T)] = True
    covered = ndimage.binary_dilation(covered, iterations=radius_voxels)
    return np.argwhere((occupancy.values > 0.5) & ~covered)


def fill_strands(tracer: _Tracer, head, polylines: list, budget: int, rng: np.random.Generator) -> list:
    """Strands through hair the root-grown strands missed.

    Each seed is an uncovered voxel; it is traced backward along the field to the scalp
    (kept only when it gets there) and forward to its tip: root, backward path reversed,
    forward path.
    """
    if budget <= 0 or not polylines:
        return []
    occupancy = tracer.field.occupancy
    missed = uncovered_hair(np.concatenate(polylines), occupancy)
    if not len(missed):
        return []
    chosen = missed[rng.choice(len(missed), size=min(budget * 2, len(missed)), replace=False)]
    seeds = occupancy.origin + occupancy.spacing * chosen.astype(np.float64)
    headings = tracer.field.direction.sample(seeds)
    length = np.linalg.norm(headings, axis=1)
    seeds, headings = seeds[length > 0.5], headings[length > 0.5] / length[length > 0.5, None]
    backward, back_counts = tracer.trace(seeds, -headings, backward=True)
    ends = backward[np.arange(len(seeds)), back_counts - 1].astype(np.float64)
    squared, _, closest = igl.point_mesh_squared_distance(ends, head.scalp.vertices, head.scalp.faces)
    reached = np.sqrt(squared) < 3 * tracer.params.step + tracer.params.head_margin
    index = np.flatnonzero(reached)[:budget]
    forward, forward_counts = tracer.trace(seeds[index], headings[index])
    filled = []
    for k, s in enumerate(index):
        path = np.concatenate([closest[s][None].astype(np.float32), backward[s, :back_counts[s]][::-1],
                               forward[k, 1:forward_counts[k]]])
        if len(path) * tracer.params.step >= tracer.params.min_length:
            filled.append(path[:tracer.max_steps + 1])
    return filled


def grow_strands(field, head, params: GrowParams):
    """Trace strands until ``strand_count`` are long enough (a generator returning Strands).

    Root-grown strands come first; then up to ``fill_fraction`` of them are replaced by
    strands through the hair they missed (:func:`fill_strands`).
    """
    rng = np.random.default_rng(params.seed)
    tracer = _Tracer(field, head, params)
    polylines = []
    for attempt in range(4):
        wanted = params.strand_count - len(polylines)
        if wanted <= 0:
            break
        yield Progress(0.8 * len(polylines) / params.strand_count,
                       f"tracing strands ({len(polylines)} of {params.strand_count})")
        batch = int(wanted * (1.5 if attempt == 0 else 3.0)) + 16
        roots, normals = sample_roots(head.scalp, batch, rng)
        out_points, out_counts = tracer.trace(roots, normals)
        long_enough = np.flatnonzero((out_counts - 1) * params.step >= params.min_length)[:wanted]
        polylines.extend(out_points[s, :out_counts[s]] for s in long_enough)
    yield Progress(0.8, "filling the hair the strands missed")
    filled = fill_strands(tracer, head, polylines, int(params.fill_fraction * len(polylines)), rng)
    if filled:
        # Keep the count: the fill replaces as many root-grown strands, chosen at random.
        keep = np.sort(rng.choice(len(polylines), size=len(polylines) - len(filled), replace=False))
        polylines = [polylines[i] for i in keep] + filled
    yield Progress(0.99, f"{len(polylines)} strands ({len(filled)} filled in)")
    return Strands.from_list(polylines)


def fill_from_guides(guides, head, params: GrowParams, occupancy=None):
    """Guides plus skinned strands, ``strand_count`` in all (a generator returning SkinnedHair).

    With more valid guides than ``strand_count``, the first ``strand_count`` are the strands.
    Filled vertices outside ``occupancy`` (the hair volume, optional; below
    ``params.pull_level``) are drawn back toward their nearest guide.
    """
    rng = np.random.default_rng(params.seed)
    valid = np.flatnonzero(guides.valid)
    kept = guides.strands.subset(valid[:params.strand_count])
    wanted = params.strand_count - len(kept)
    roots = np.zeros((0, 3))
    all_roots = guides.roots
    if wanted > 0 and len(kept):
        tree_roots = all_roots
        for attempt in range(8):
            yield Progress(0.3 * attempt / 8, f"sampling {wanted - len(roots)} roots")
            batch, _ = head.scalp.sample_surface(int((wanted - len(roots)) * 1.3) + 16, rng)
            _, nearest = cKDTree(tree_roots).query(batch)
            batch = batch[guides.valid[nearest]]
            roots = np.concatenate([roots, batch[:wanted - len(roots)]])
            if len(roots) >= wanted:
                break
    yield Progress(0.35, f"skinning {len(roots)} strands to {len(kept)} guides")
    binding = bind_to_guides(roots, kept.roots.astype(np.float64), params.neighbours,
                             params.rotate_offsets)
    filled = skin_strands(kept, binding, head, params.head_margin, occupancy, params.pull_level)
    yield Progress(0.99, f"{len(kept) + len(filled)} strands ({len(kept)} guides, {len(filled)} skinned)")
    return SkinnedHair(kept, kept, binding).with_guides(kept, filled)


class Grow(Stage):
    """All the strands: guides plus skinned fill (``paper``) or each one traced (``simple``).

    The result is a :class:`~hairstudio.stages.strands.skinning.SkinnedHair` for ``paper``, a
    :class:`~hairstudio.core.strands.Strands` for ``simple``.
    """

    name, version = "grow", 6
    inputs = ("field", "guides", "head")
    Params = GrowParams

    def run(self, inputs, params: GrowParams):
        if params.method not in FIELD_METHODS:
            raise ValueError(f"unknown strands method {params.method!r} (expected one of "
                             f"{', '.join(FIELD_METHODS)})")
        if params.method == "simple":
            strands = yield from grow_strands(inputs["field"], inputs["head"], params)
            return strands
        if inputs["guides"] is None:
            raise ValueError("the paper's grow needs guide strands (the guides node)")
        hair = yield from fill_from_guides(inputs["guides"], inputs["head"], params,
                                           inputs["field"].occupancy)
        return hair
