"""``refine``: strand detail (paper Sec. 4.6).

``method="paper"`` (the default): the normal at every guide vertex comes from the normal
volume; each guide is split where the normal turns by more than ``max_normal_degrees`` from
its segment's mean, each segment projected onto the plane perpendicular to that mean and
fitted by a piecewise helix (:mod:`hairstudio.stages.strands.helix`, after Cherin et al. 2014), whose
depth along the normal the guide gains. The filled strands carry the detail through the
skinning weights they were grown with: they are skinned again to the refined guides.

``method="simple"``: the foundation's (1/4, 1/2, 1/4) smoothing of each strand's interior
vertices (the root stays on the scalp), which removes the voxel-scale jitter of tracing;
vertices that smoothing would pull toward the head keep their place.

``enabled=False`` (``--no-refine``) passes the strands through unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.stages.strands.field import FIELD_METHODS
from hairstudio.stages.strands.helix import helix_detail_kernel, pitch_grid
from hairstudio.stages.strands.skinning import SkinnedHair, padded, push_off_head, skin_strands


@dataclass(frozen=True)
class RefineParams:
    """Parameters of ``refine``.

    Attributes
    ----------
    enabled : bool, default: True
        False passes the strands through unchanged (``--no-refine``).
    smoothing_passes : int, default: 3
        ``simple``: passes of (1/4, 1/2, 1/4) smoothing along each strand.
    head_margin : float, default: 0.0015
        Refined vertices must stay this far from the head, metres.
    method : str, default: "paper"
        ``paper``: piecewise helix detail on the guides, carried to the fill; ``simple``:
        smoothing.
    max_normal_degrees : float, default: 25
        ``paper``: largest angle between a vertex's normal and its segment's mean (paper: 25).
    piece_length : float, default: 0.05
        ``paper``: arc length of one helix piece, metres (pieces overlap by half).
    min_pitch, max_pitch : float, default: 0.01, 0.1
        ``paper``: the helix pitches tried, metres.
    min_radius, max_radius : float, default: 0.0025, 0.01
        ``paper``: helices of other radii add nothing, metres. Below a field voxel
        (2.5 mm at ``full``) a guide's wiggle is the field's jitter, not a curl: on the
        sample's random-phase waves a 0.5 mm floor added 0.4 degrees of held-out
        orientation error, 2.5 mm adds 0.1.
    min_explained : float, default: 0.6
        ``paper``: share of a piece's planar wiggle the helix must explain to add detail.
    fade_vertices : int, default: 3
        ``paper``: vertices over which the detail fades in at segment ends and at the root.
    pull_level : float, default: 0.0
        ``paper``: a re-skinned vertex where the hair volume's occupancy is below this is
        drawn back toward its nearest guide (0: never; as ``GrowParams.pull_level``).
    """

    enabled: bool = True
    smoothing_passes: int = 3
    head_margin: float = 0.0015
    method: str = "paper"
    max_normal_degrees: float = 25.0
    piece_length: float = 0.05
    min_pitch: float = 0.01
    max_pitch: float = 0.1
    min_radius: float = 0.0025
    max_radius: float = 0.01
    min_explained: float = 0.6
    fade_vertices: int = 3
    pull_level: float = 0.0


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


def helix_detail(guides: Strands, normal_volume, params: RefineParams):
    """Piecewise-helix displacements of the guides' vertices.

    Parameters
    ----------
    guides : Strands
    normal_volume : Volume
        (NX, NY, NZ, 3) unit normals.
    params : RefineParams

    Returns
    -------
    displacement : (M, 3) float64, metres
        One per guide vertex (zero where no helix fits).
    stats : dict
        ``segments`` and ``pieces_fitted`` over all guides.
    """
    points, counts = padded(guides)
    normals = normal_volume.sample(guides.points.astype(np.float64))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    column = np.arange(guides.n_points) - np.repeat(guides.offsets[:-1], guides.counts)
    normal_grid = np.zeros_like(points)
    normal_grid[guides.strand_index(), column] = normals
    segment = np.linalg.norm(np.diff(guides.points.astype(np.float64), axis=0), axis=1)
    step = float(np.median(segment)) if len(segment) else 0.0025
    piece = max(6, int(round(params.piece_length / max(step, 1e-6))))
    out = np.zeros_like(points)
    stats = np.zeros((len(guides), 2), dtype=np.int64)
    helix_detail_kernel(points, counts, normal_grid, math.cos(math.radians(params.max_normal_degrees)),
                        piece, pitch_grid(params.min_pitch, params.max_pitch), params.min_radius,
                        params.max_radius, params.min_explained, params.fade_vertices, out, stats)
    displacement = out[guides.strand_index(), column]
    return displacement, {"segments": int(stats[:, 0].sum()), "pieces_fitted": int(stats[:, 1].sum())}


def refine_hair(hair: SkinnedHair, field, head, params: RefineParams):
    """Helix detail on the guides, carried to the fill (a generator returning SkinnedHair)."""
    if field.normal is None:
        raise ValueError("the paper's refinement needs the normal volume (field method 'paper')")
    yield Progress(0.0, f"fitting piecewise helices to {len(hair.guides)} guides")
    displacement, stats = helix_detail(hair.guides, field.normal, params)
    moved = hair.guides.points.astype(np.float64) + displacement
    roots = hair.guides.offsets[:-1][hair.guides.counts > 0]
    moved = push_off_head(moved, head, params.head_margin)
    moved[roots] = hair.guides.points[roots]
    guides = Strands(moved.astype(np.float32), hair.guides.offsets.copy())
    stats["mean_detail_mm"] = round(float(np.linalg.norm(displacement, axis=1).mean() * 1000), 4)
    yield Progress(0.5, f"{stats['pieces_fitted']} helix pieces; skinning the fill again")
    filled = skin_strands(guides, hair.binding, head, params.head_margin, field.occupancy,
                          params.pull_level)
    return hair.with_guides(guides, filled, stats)


class Refine(Stage):
    """Strand detail: piecewise helices (``paper``) or smoothing (``simple``)."""

    name, version = "refine", 4
    inputs = ("strands", "field", "head")
    Params = RefineParams

    def run(self, inputs, params: RefineParams):
        if params.method not in FIELD_METHODS:
            raise ValueError(f"unknown strands method {params.method!r} (expected one of "
                             f"{', '.join(FIELD_METHODS)})")
        strands = inputs["strands"]
        if not params.enabled:
            return strands
        if isinstance(strands, SkinnedHair):
            if params.method != "paper":
                raise ValueError("the simple refinement smooths Strands, not skinned hair")
            hair = yield from refine_hair(strands, inputs["field"], inputs["head"], params)
            return hair
        if params.method == "paper":
            raise ValueError("the paper's refinement needs skinned hair (grow method 'paper')")
        if params.smoothing_passes <= 0:
            return strands
        yield Progress(0.0, "smoothing strands")
        return smooth_strands(strands, params.smoothing_passes, inputs["head"], params.head_margin)
