"""``refine``: strand detail (paper Sec. 4.6).

This foundation version smooths each strand's interior vertices (the root stays on the
scalp), which removes the voxel-scale jitter of tracing; the piecewise-helix fitting of the
paper arrives with issue 6. Vertices that smoothing would pull toward the head keep their
place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands


@dataclass(frozen=True)
class RefineParams:
    """Parameters of ``refine``.

    Attributes
    ----------
    enabled : bool, default: True
        False passes the strands through unchanged (``--no-refine``).
    smoothing_passes : int, default: 3
        Passes of (1/4, 1/2, 1/4) smoothing along each strand.
    head_margin : float, default: 0.0015
        Smoothed vertices must stay this far from the head, metres.
    """

    enabled: bool = True
    smoothing_passes: int = 3
    head_margin: float = 0.0015


def smooth_strands(strands: Strands, passes: int, head, head_margin: float) -> Strands:
    """Smooth the interior vertices of every strand, roots and tips fixed."""
    points = strands.points.astype(np.float64)
    counts = strands.counts
    first = np.zeros(len(points), dtype=bool)
    last = np.zeros(len(points), dtype=bool)
    first[strands.offsets[:-1][counts > 0]] = True
    last[strands.offsets[1:][counts > 0] - 1] = True
    interior = ~(first | last)
    index = np.flatnonzero(interior)
    distance_volume = head.signed_distance_volume()
    for _ in range(passes):
        smoothed = 0.5 * points[index] + 0.25 * (points[index - 1] + points[index + 1])
        safe = distance_volume.sample(smoothed, fill=1.0) > head_margin
        points[index[safe]] = smoothed[safe]
    return Strands(points.astype(np.float32), strands.offsets.copy())


class Refine(Stage):
    """Strand smoothing (helix detail arrives with issue 6)."""

    name, version = "refine", 1
    inputs = ("strands", "head")
    Params = RefineParams

    def run(self, inputs, params: RefineParams):
        strands = inputs["strands"]
        if not params.enabled or params.smoothing_passes <= 0:
            return strands
        yield Progress(0.0, "smoothing strands")
        return smooth_strands(strands, params.smoothing_passes, inputs["head"], params.head_margin)
