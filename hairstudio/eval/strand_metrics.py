"""Strand-level agreement of a result with ground-truth strands.

Both strand sets are resampled at a fixed arc-length step; a result point is *correct* when
a truth point lies within a distance and its tangent is within an angle (precision), and a
truth point is *recovered* the other way round (recall). Tangents are compared undirected
(a strand has no visible direction) and, for the directed scores, with their root-to-tip sign.
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np
from scipy.spatial import cKDTree

from hairstudio.core.strands import Strands

#: (distance metres, angle degrees) pairs the scores are computed at.
THRESHOLDS: tuple[tuple[float, float], ...] = ((0.002, 20.0), (0.003, 30.0), (0.004, 40.0),
                                               (0.010, 45.0))
#: Arc-length spacing of the resampled points, metres.
RESAMPLE_STEP = 0.002
#: Most query points per side; more are subsampled at random (the other side stays whole).
MAX_POINTS = 200_000
#: Nearest neighbours looked at per query point, widened in turn where they do not decide.
NEIGHBOURS = (16, 64, 256)
#: Signed distance below which a point counts as inside the head, metres.
INSIDE_TOLERANCE = 1e-4
#: Signed distances are only resolved this close to the head (farther is NaN), metres.
INSIDE_BOUND = 0.01
#: Distance from the scalp beyond which a root counts as off it, metres.
ROOT_TOLERANCE = 0.001


@dataclass(frozen=True)
class SampledStrands:
    """Points along strands at a fixed spacing, with their unit tangents.

    Attributes
    ----------
    points : (P, 3) float64, metres
    tangents : (P, 3) float64
        Unit, root to tip.
    """

    points: np.ndarray
    tangents: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, indices) -> "SampledStrands":
        return SampledStrands(self.points[indices], self.tangents[indices])


def resample_strands(strands: Strands, step: float = RESAMPLE_STEP) -> SampledStrands:
    """Points every ``step`` of arc length along each strand, from its root.

    Parameters
    ----------
    strands : Strands
    step : float
        Spacing, metres.

    Returns
    -------
    SampledStrands
        Strands of fewer than two vertices or zero length give no points.
    """
    points = strands.points.astype(np.float64)
    counts, starts = strands.counts, strands.offsets[:-1]
    if len(points) == 0:
        return SampledStrands(np.zeros((0, 3)), np.zeros((0, 3)))
    # Arc length at every vertex, running on across strands: the link from one strand's last
    # vertex to the next strand's first counts as zero length.
    link = np.linalg.norm(np.diff(points, axis=0), axis=1)
    boundaries = strands.offsets[(strands.offsets > 0) & (strands.offsets < len(points))]
    link[boundaries - 1] = 0.0
    arc = np.concatenate([[0.0], np.cumsum(link)])
    first = np.minimum(starts, len(points) - 1)
    last = np.clip(starts + counts - 1, 0, len(points) - 1)
    lengths = np.where(counts > 1, arc[last] - arc[first], 0.0)
    # The tolerance keeps a point at the tip of a strand whose float32 length is a whole
    # number of steps.
    per_strand = np.where(lengths > 0, np.floor(lengths / step + 1e-4).astype(np.int64) + 1, 0)
    owner = np.repeat(np.arange(len(strands)), per_strand)
    if len(owner) == 0:
        return SampledStrands(np.zeros((0, 3)), np.zeros((0, 3)))
    rank = np.arange(len(owner)) - np.repeat(np.cumsum(per_strand) - per_strand, per_strand)
    target = arc[starts[owner]] + rank * step
    # The segment holding each target, kept inside its own strand.
    segment = np.searchsorted(arc, target, side="right") - 1
    segment = np.clip(segment, starts[owner], starts[owner] + counts[owner] - 2)
    delta = points[segment + 1] - points[segment]
    span = arc[segment + 1] - arc[segment]
    t = np.clip((target - arc[segment]) / np.maximum(span, 1e-12), 0.0, 1.0)
    samples = points[segment] + t[:, None] * delta
    tangents = delta / np.maximum(np.linalg.norm(delta, axis=1, keepdims=True), 1e-12)
    return SampledStrands(samples, tangents)


def sample_indices(count: int, limit: int = MAX_POINTS, seed: int = 0) -> np.ndarray:
    """(min(count, limit),) int64 sorted indices, uniformly at random with a fixed seed."""
    if count <= limit:
        return np.arange(count)
    return np.sort(np.random.default_rng(seed).choice(count, limit, replace=False))


def subsample(samples: SampledStrands, limit: int = MAX_POINTS, seed: int = 0) -> SampledStrands:
    """At most ``limit`` of the points, chosen uniformly at random with a fixed seed."""
    if len(samples) <= limit:
        return samples
    return samples.subset(sample_indices(len(samples), limit, seed))


def matched_fractions(queries: SampledStrands, reference: SampledStrands,
                      thresholds=THRESHOLDS, neighbours=NEIGHBOURS) -> dict:
    """Share of ``queries`` with a reference point close in position and tangent.

    Each query point first looks at its ``neighbours[0]`` nearest reference points within
    the largest distance. Where those are all inside a threshold's distance yet none
    matches (a dense cluster of other directions can hide a match just farther off), it
    looks again with the next, larger neighbour count.

    Parameters
    ----------
    queries, reference : SampledStrands
    thresholds : sequence of (float, float)
        (distance metres, angle degrees).
    neighbours : sequence of int
        Rising neighbour counts.

    Returns
    -------
    dict
        ``"undirected"`` and ``"directed"``: (T,) float64 fractions in [0, 1], one per
        threshold (NaN when there are no query points; 0 when the reference is empty);
        ``"unresolved"``: (T,) float64 share still undecided after the largest count, counted
        as unmatched (so the fractions are lower bounds).
    """
    n_thresholds = len(thresholds)
    if len(queries) == 0:
        nan = np.full(n_thresholds, np.nan)
        return {"undirected": nan, "directed": nan.copy(), "unresolved": np.zeros(n_thresholds)}
    matched = np.zeros((2, len(queries), n_thresholds), bool)   # undirected, directed
    saturated = np.zeros((len(queries), n_thresholds), bool)
    if len(reference):
        # An unbalanced tree builds much faster and queries about as fast.
        tree = cKDTree(reference.points, balanced_tree=False)
        # Missing neighbours point at the padding row, whose zero tangent matches nothing.
        padded = np.vstack([reference.tangents, np.zeros((1, 3))])
        todo = np.arange(len(queries))
        for k in neighbours:
            k = min(k, len(reference))
            found, saturated[todo] = _match_neighbours(tree, padded, queries.subset(todo),
                                                       thresholds, k)
            matched[:, todo] |= found
            undecided = (~matched[:, todo]).any(axis=0) & saturated[todo]
            todo = todo[undecided.any(axis=1)]
            if len(todo) == 0 or k == len(reference):
                break
    unresolved = saturated & (~matched).any(axis=0)
    return {"undirected": matched[0].mean(axis=0), "directed": matched[1].mean(axis=0),
            "unresolved": unresolved.mean(axis=0)}


def _match_neighbours(tree: cKDTree, padded: np.ndarray, queries: SampledStrands,
                      thresholds, k: int):
    """Matches among the ``k`` nearest neighbours of each query point.

    ``padded`` holds the reference tangents, (R + 1, 3), with a zero row last.

    Returns
    -------
    matched : (2, Q, T) bool
        Undirected, directed.
    saturated : (Q, T) bool
        All ``k`` neighbours lie within the threshold's distance (a farther one may match).
    """
    radius = max(distance for distance, _ in thresholds)
    dist, index = tree.query(queries.points, k=k, distance_upper_bound=radius, workers=-1)
    dist, index = dist.reshape(len(queries), k), index.reshape(len(queries), k)
    cosine = np.einsum("qkc,qc->qk", padded[index], queries.tangents)
    matched = np.zeros((2, len(queries), len(thresholds)), bool)
    saturated = np.zeros((len(queries), len(thresholds)), bool)
    for i, (distance, angle) in enumerate(thresholds):
        near = dist <= distance
        limit = np.cos(np.radians(angle))
        matched[0, :, i] = np.any(near & (np.abs(cosine) > limit), axis=1)
        matched[1, :, i] = np.any(near & (cosine > limit), axis=1)
        saturated[:, i] = near[:, -1]
    return matched, saturated


def f1_score(precision: np.ndarray, recall: np.ndarray) -> np.ndarray:
    """Harmonic mean of precision and recall, elementwise (0 where both are 0)."""
    total = precision + recall
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, 2 * precision * recall / np.where(total > 0, total, 1), 0.0)


def strand_scores(result: Strands, truth: Strands, thresholds=THRESHOLDS,
                  step: float = RESAMPLE_STEP, max_points: int = MAX_POINTS, seed: int = 0) -> dict:
    """Precision, recall and F1 (undirected and directed) of ``result`` against ``truth``.

    Parameters
    ----------
    result, truth : Strands
    thresholds : sequence of (float, float)
        (distance metres, angle degrees).
    step : float
        Resampling spacing, metres.
    max_points : int
        Query points per side; the matched-against side always keeps all its points.
    seed : int
        Seed of the subsampling.

    Returns
    -------
    dict
        ``result_points`` / ``truth_points`` (resampled counts), ``sampled_result_points`` /
        ``sampled_truth_points`` (query points used), ``step_m``, and ``thresholds``: a list
        of dicts with ``distance_mm``, ``angle_deg``, ``precision``, ``recall``, ``f1``,
        ``directed_precision``, ``directed_recall``, ``directed_f1``, and
        ``unresolved_result`` / ``unresolved_truth`` (shares of query points no neighbour
        count decided, counted as unmatched).
    """
    result_samples, truth_samples = resample_strands(result, step), resample_strands(truth, step)
    result_queries = subsample(result_samples, max_points, seed)
    truth_queries = subsample(truth_samples, max_points, seed + 1)
    precision = matched_fractions(result_queries, truth_samples, thresholds)
    recall = matched_fractions(truth_queries, result_samples, thresholds)
    f1 = {kind: f1_score(precision[kind], recall[kind]) for kind in ("undirected", "directed")}
    rows = []
    for i, (distance, angle) in enumerate(thresholds):
        rows.append({"distance_mm": round(distance * 1000, 6), "angle_deg": angle,
                     "precision": float(precision["undirected"][i]),
                     "recall": float(recall["undirected"][i]),
                     "f1": float(f1["undirected"][i]),
                     "directed_precision": float(precision["directed"][i]),
                     "directed_recall": float(recall["directed"][i]),
                     "directed_f1": float(f1["directed"][i]),
                     # Query points no neighbour count decided, counted as unmatched.
                     "unresolved_result": float(precision["unresolved"][i]),
                     "unresolved_truth": float(recall["unresolved"][i])})
    return {"result_points": len(result_samples), "truth_points": len(truth_samples),
            "sampled_result_points": len(result_queries),
            "sampled_truth_points": len(truth_queries), "step_m": step, "thresholds": rows}


def inside_head_fraction(points: np.ndarray, head) -> float:
    """Share of ``points`` more than 0.1 mm inside the head or its body.

    Parameters
    ----------
    points : (P, 3) float, metres
    head : HeadModel

    Returns
    -------
    float
        In [0, 1]; NaN for no points.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return float("nan")
    signed = head.signed_distance(points, bound=INSIDE_BOUND)
    inside = signed < -INSIDE_TOLERANCE
    # NaN means more than the bound from the surface, on either side: the winding number
    # (fast, and exact enough that far off the surface) tells which.
    far = np.isnan(signed)
    if far.any():
        # The occluder's two closed surfaces wind twice where they overlap: still > 0.5.
        winding = igl.fast_winding_number(np.asarray(head.occluder.vertices, np.float64),
                                          np.asarray(head.occluder.faces, np.int64), points[far])
        inside[far] = winding > 0.5
    return float(np.mean(inside))


def roots_off_scalp_fraction(strands: Strands, scalp) -> float:
    """Share of strand roots farther than 1 mm from the scalp surface.

    Parameters
    ----------
    strands : Strands
    scalp : TriangleMesh

    Returns
    -------
    float
        In [0, 1]; NaN for no strands.
    """
    roots = strands.roots.astype(np.float64)
    if len(roots) == 0:
        return float("nan")
    squared, _, _ = igl.point_mesh_squared_distance(roots, np.asarray(scalp.vertices, np.float64),
                                                    np.asarray(scalp.faces, np.int64))
    return float(np.mean(squared > ROOT_TOLERANCE ** 2))
