"""``constrain``: every strand inside every input view's hair mask (paper Sec. 4.5).

A strand vertex is allowed by a view when it projects into the view's hair mask, or onto
the head behind the head's visible surface (hair the head hides, as in the hair volume's
carving, :func:`hairstudio.stages.shape.visual_hull.carve`). Roots (on the scalp) are exempt. A
vertex a view does not allow is *bent back*: moved in that view's image plane, which leaves
its depth alone, onto the nearest mask pixel and ``inset_px`` beyond it; the views take
turns for a few rounds, and vertices the moves bring into the head's margin are pushed out
along the head's normal. Each move is spread, fading, over the ``spread_passes``-smoothed
neighbourhood of the vertex along its strand, so a strand bends back smoothly instead of
kinking at the mask's edge. A strand that still has a vertex outside is *cut* before it. The
counts of both go into ``report.json``.

The ``simple`` method only counts the vertices outside and changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy import ndimage

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.strands.field import FIELD_METHODS
from hairstudio.stages.strands.skinning import push_off_head


@dataclass(frozen=True)
class ConstrainParams:
    """Parameters of ``constrain``.

    Attributes
    ----------
    method : str, default: "paper"
        ``paper`` bends and cuts; ``simple`` only counts.
    rounds : int, default: 3
        Rounds of bending over all views.
    inset_px : float, default: 1.0
        How far inside the mask a bent vertex lands, pixels.
    head_margin : float, default: 0.0015
        Closest a bent vertex may come to the head, metres.
    spread_passes : int, default: 6
        Passes of (1/4, 1/2, 1/4) smoothing that carry each move to the vertices next to it
        along its strand (the moved vertex keeps its whole move; 0: only it moves).
    max_segment : float, default: 0.012
        ``paper``: a strand is also cut before a segment longer than this, metres (the
        strands' steps are 2.5-4 mm). A fill strand skinned to guides that part, or a
        vertex bent into one view's mask, can jump: on the sample with two views the
        held-out views showed straight lines of up to 6 cm across the face.
    """

    method: str = "paper"
    rounds: int = 3
    inset_px: float = 1.0
    head_margin: float = 0.0015
    spread_passes: int = 6
    max_segment: float = 0.012


@dataclass(eq=False)
class ConstrainedStrands:
    """The final strands and what the mask constraint did to them.

    Parameters
    ----------
    strands : Strands
    counts : dict of str to int
        ``points_outside`` (vertices some view did not allow, before), ``points_bent``,
        ``points_cut``, ``strands_cut``, ``points_outside_after``.
    """

    strands: Strands
    counts: dict

    @property
    def points(self):
        """(M, 3) float32 vertices of :attr:`strands` (so the result reads as strands)."""
        return self.strands.points

    @property
    def offsets(self):
        """(N + 1,) int64 offsets of :attr:`strands`."""
        return self.strands.offsets


@njit(cache=True, parallel=True)
def _allowed_kernel(points, P, direction, mask, head_depth, out):
    """out[i] &= the view (P, direction, mask, head depth) allows point i (see MaskTest)."""
    height, width = mask.shape
    for i in prange(points.shape[0]):
        if not out[i]:
            continue
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        u = int(np.rint(P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3]))
        v = int(np.rint(P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3]))
        if u < 0 or v < 0 or u >= width or v >= height:
            out[i] = False
        elif not mask[v, u]:
            depth = head_depth[v, u]
            out[i] = np.isfinite(depth) and direction[0] * x + direction[1] * y + direction[2] * z > depth


class MaskTest:
    """Which points every view allows, and where the nearest allowed pixel is.

    Parameters
    ----------
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head : HeadModel
    """

    def __init__(self, masks: dict, cameras: dict, head):
        self.masks, self.cameras = masks, cameras
        self.head_depth = {name: occluder_depth(head, cameras[name]) for name in masks}
        # For every pixel, the nearest hair pixel (row and column).
        self.nearest = {name: ndimage.distance_transform_edt(~mask, return_distances=False,
                                                             return_indices=True)
                        for name, mask in masks.items() if mask.any()}

    def allowed(self, name: str, points: np.ndarray) -> np.ndarray:
        """(N,) bool: view ``name`` sees the point in its mask or hidden behind the head."""
        camera = self.cameras[name]
        out = np.ones(len(points), dtype=bool)
        _allowed_kernel(np.ascontiguousarray(points, dtype=np.float64), camera.P, camera.direction,
                        self.masks[name], self.head_depth[name], out)
        return out

    def allowed_by_all(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: every view allows the point."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        result = np.ones(len(points), dtype=bool)
        for name in self.masks:
            camera = self.cameras[name]
            _allowed_kernel(points, camera.P, camera.direction, self.masks[name],
                            self.head_depth[name], result)
        return result

    def bend(self, name: str, points: np.ndarray, inset_px: float) -> np.ndarray:
        """(N, 3) world moves, in view ``name``'s image plane, onto its nearest mask pixels."""
        camera = self.cameras[name]
        if name not in self.nearest:
            return np.zeros_like(points)
        pixels = camera.project(points)
        u = np.clip(np.rint(pixels[:, 0]).astype(np.int64), 0, camera.width - 1)
        v = np.clip(np.rint(pixels[:, 1]).astype(np.int64), 0, camera.height - 1)
        rows, cols = self.nearest[name]
        target = np.stack([cols[v, u], rows[v, u]], axis=1).astype(np.float64)
        offset = target - pixels
        length = np.linalg.norm(offset, axis=1, keepdims=True)
        offset += inset_px * offset / np.maximum(length, 1e-9)
        return camera.image_offsets_to_world(offset)


@njit(cache=True, parallel=True)
def _spread_kernel(moves, moved, offsets, strands, passes):
    """In place: each listed strand's moves smoothed ``passes`` times, moved vertices held."""
    for k in prange(len(strands)):
        start, stop = offsets[strands[k]], offsets[strands[k] + 1]
        n = stop - start
        if n < 3:
            continue
        current = moves[start:stop].copy()
        for _ in range(passes):
            previous = current.copy()
            for i in range(1, n):
                if moved[start + i]:
                    continue
                following = previous[i + 1] if i + 1 < n else previous[i]
                for c in range(3):
                    current[i, c] = 0.5 * previous[i, c] + 0.25 * (previous[i - 1, c] + following[c])
        for i in range(1, n):
            for c in range(3):
                moves[start + i, c] = current[i, c]


def spread_moves(moves: np.ndarray, moved: np.ndarray, offsets: np.ndarray, passes: int) -> np.ndarray:
    """Moves carried, fading, to the neighbours of the moved vertices along their strands.

    Parameters
    ----------
    moves : (M, 3) float64
        Each vertex's move, metres (zero where ``moved`` is False).
    moved : (M,) bool
    offsets : (N + 1,) int64
        The strands' offsets; roots never move.
    passes : int

    Returns
    -------
    touched : (K,) int64
        The vertices of the strands with a moved vertex; ``moves`` is changed in place there:
        as given where ``moved``, the smoothed moves elsewhere.
    """
    moved_index = np.flatnonzero(moved)
    if passes <= 0:
        return moved_index
    owner = np.unique(np.searchsorted(offsets, moved_index, side="right") - 1)
    _spread_kernel(moves, moved, np.asarray(offsets, np.int64), owner, int(passes))
    counts = offsets[owner + 1] - offsets[owner]
    return np.repeat(offsets[owner] - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())


def constrain_to_masks(strands: Strands, masks: dict, cameras: dict, head, params: ConstrainParams):
    """Bend back and cut what leaves the masks (a generator returning ConstrainedStrands)."""
    if params.method not in FIELD_METHODS:
        raise ValueError(f"unknown strands method {params.method!r} (expected one of "
                         f"{', '.join(FIELD_METHODS)})")
    yield Progress(0.0, "testing strands against the masks")
    test = MaskTest(masks, cameras, head)
    points = strands.points.astype(np.float64)
    movable = np.ones(len(points), dtype=bool)
    movable[strands.offsets[:-1][strands.counts > 0]] = False       # roots stay on the scalp
    outside = ~test.allowed_by_all(points) & movable
    counts = {"points_outside": int(outside.sum()), "points_bent": 0, "points_cut": 0,
              "strands_cut": 0, "points_outside_after": int(outside.sum()), "jumps_cut": 0}
    if params.method == "simple":
        return ConstrainedStrands(strands, counts)
    bent = np.zeros(len(points), dtype=bool)
    index = np.flatnonzero(outside)
    moves = np.zeros_like(points)
    is_moved = np.zeros(len(points), dtype=bool)
    for round_ in range(params.rounds if len(index) else 0):
        yield Progress(0.1 + 0.8 * round_ / params.rounds, f"bending {len(index)} points into the masks")
        for name in masks:
            wrong = ~test.allowed(name, points[index])
            moved = index[wrong]
            is_moved[moved] = True
            moves[moved] = test.bend(name, points[moved], params.inset_px)
            touched = spread_moves(moves, is_moved, strands.offsets, params.spread_passes)
            touched = touched[np.any(moves[touched] != 0.0, axis=1)]
            points[touched] += moves[touched]
            bent[touched] = True
            moves[touched] = 0.0
            is_moved[moved] = False
        touched = np.flatnonzero(bent)
        points[touched] = push_off_head(points[touched], head, params.head_margin)
        # Spread moves may push a neighbour out of another view's mask: test all bent ones.
        index = touched[~test.allowed_by_all(points[touched])]
        if not len(index):
            break
    # Cut each strand before its first vertex still outside.
    keep_counts = strands.counts.copy()
    counts["strands_cut"] = _cut_before(keep_counts, strands, index)
    # And before a jump: the first vertex more than max_segment from the one before it.
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    jump = np.flatnonzero(step > params.max_segment) + 1
    counts["jumps_cut"] = _cut_before(keep_counts, strands,
                                      jump[~np.isin(jump, strands.offsets)])  # within a strand
    column = np.arange(len(points)) - np.repeat(strands.offsets[:-1], strands.counts)
    keep = column < np.repeat(keep_counts, strands.counts)
    result = Strands(points[keep].astype(np.float32), np.concatenate([[0], np.cumsum(keep_counts)]))
    counts["points_bent"] = int((bent & keep).sum())
    counts["points_cut"] = int((~keep).sum())
    # Only bent points moved: the others were allowed from the start.
    check = np.flatnonzero(bent & keep)
    counts["points_outside_after"] = int((~test.allowed_by_all(points[check])).sum())
    yield Progress(1.0, f"{counts['points_bent']} points bent, {counts['points_cut']} cut")
    return ConstrainedStrands(result, counts)


def _cut_before(keep_counts: np.ndarray, strands: Strands, index: np.ndarray) -> int:
    """Shorten ``keep_counts`` (F,) in place so that each strand ends before its first
    vertex in ``index`` (global vertex indices); returns how many strands got shorter."""
    if not len(index):
        return 0
    owner = strands.strand_index()[index]
    first = np.full(len(strands), np.iinfo(np.int64).max)
    np.minimum.at(first, owner, index - strands.offsets[owner])
    cut = first < keep_counts
    keep_counts[cut] = first[cut]
    return int(cut.sum())


class Constrain(Stage):
    """The mask constraint on the final strands (``simple``: counted only)."""

    name, version = "constrain", 3
    inputs = ("strands", "masks", "cameras", "head")
    Params = ConstrainParams

    def run(self, inputs, params: ConstrainParams):
        strands = inputs["strands"]
        strands = getattr(strands, "strands", strands)
        result = yield from constrain_to_masks(strands, inputs["masks"], inputs["cameras"],
                                               inputs["head"], params)
        return result
