"""``grow``: strands from the scalp through the direction field (paper Sec. 4.5).

This foundation version traces every strand from a root sampled uniformly on the scalp
(the paper's guide strands plus skinned copies arrive with issue 6): one voxel per step
along the interpolated direction, sliding along the hair volume's boundary, ending when
the strand turns by more than ``max_turn_degrees`` in one step, leaves the hair volume, or
reaches ``max_length``. Points never enter the head.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.stages.tracing import trace_strands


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
    seed : int, default: 0
        Seed of the root sampling.
    """

    strand_count: int = 30_000
    step: float = 0.0025
    max_length: float = 0.6
    min_length: float = 0.008
    max_turn_degrees: float = 37.0
    head_margin: float = 0.0015
    stiffness: float = 0.5
    inside_level: float = 0.35
    seed: int = 0


def sample_roots(scalp, count: int, rng: np.random.Generator):
    """Roots uniformly distributed over the scalp: ((count, 3) points, (count, 3) normals)."""
    points, faces = scalp.sample_surface(count, rng)
    return points, scalp.face_normals()[faces]


def grow_strands(field, head, params: GrowParams):
    """Trace strands until ``strand_count`` are long enough (a generator returning Strands)."""
    rng = np.random.default_rng(params.seed)
    head_distance = head.signed_distance_volume()
    max_steps = int(math.ceil(params.max_length / params.step))
    direction = np.ascontiguousarray(field.direction.values, dtype=np.float32)
    occupancy = np.ascontiguousarray(field.occupancy.values, dtype=np.float32)
    distance = np.ascontiguousarray(head_distance.values, dtype=np.float32)
    kept_points, kept_counts = [], []
    total = 0
    for attempt in range(4):
        wanted = params.strand_count - total
        if wanted <= 0:
            break
        yield Progress(total / params.strand_count, f"tracing strands ({total} of {params.strand_count})")
        batch = int(wanted * (1.5 if attempt == 0 else 3.0)) + 16
        roots, normals = sample_roots(head.scalp, batch, rng)
        out_points = np.zeros((batch, max_steps + 1, 3), dtype=np.float32)
        out_counts = np.zeros(batch, dtype=np.int64)
        trace_strands(roots, normals, direction, occupancy, field.direction.origin,
                      field.direction.spacing, distance, head_distance.origin, head_distance.spacing,
                      params.step, max_steps, math.cos(math.radians(params.max_turn_degrees)),
                      params.head_margin, params.stiffness, params.inside_level, out_points,
                      out_counts)
        long_enough = np.flatnonzero((out_counts - 1) * params.step >= params.min_length)[:wanted]
        for s in long_enough:
            kept_points.append(out_points[s, :out_counts[s]])
        kept_counts.extend(out_counts[long_enough].tolist())
        total += len(long_enough)
    yield Progress(0.99, f"{total} strands")
    return Strands.from_list(kept_points)


class Grow(Stage):
    """Strands traced from the scalp through the field."""

    name, version = "grow", 3
    inputs = ("field", "head")
    Params = GrowParams

    def run(self, inputs, params: GrowParams):
        strands = yield from grow_strands(inputs["field"], inputs["head"], params)
        return strands
