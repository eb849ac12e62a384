"""Lighter strand sets for storage and previews: fewer strands, evenly spaced vertices."""

from __future__ import annotations

import numpy as np

from hairstudio.core.strands import Strands

#: Vertex spacing of the strands the database stores, metres.
STORED_SEGMENT = 0.006
#: Strands the database stores per model.
STORED_STRANDS = 1000


def resample_strands(strands: Strands, segment: float = STORED_SEGMENT) -> Strands:
    """Each strand resampled at even arc-length steps, root and tip kept.

    Parameters
    ----------
    strands : Strands
    segment : float
        Largest distance between consecutive vertices, metres; each strand gets
        ``ceil(length / segment) + 1`` vertices (a strand of 0 or 1 vertices is kept as is).

    Returns
    -------
    Strands
        points (M', 3) float32.
    """
    counts = strands.counts
    points = strands.points.astype(np.float64)
    owner = strands.strand_index()
    step = np.zeros(len(points))
    if len(points) > 1:
        step[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1)
    step[strands.offsets[:-1][counts > 0]] = 0.0  # a strand's root starts its own arc
    arc = np.cumsum(step)
    arc -= np.repeat(arc[strands.offsets[:-1][counts > 0]], counts[counts > 0])
    lengths = np.zeros(len(strands))
    lengths[counts > 0] = arc[strands.offsets[1:][counts > 0] - 1]
    new_counts = np.where(counts > 1, np.ceil(lengths / segment - 1e-9).astype(np.int64) + 1, counts)
    new_counts = np.where((counts > 1) & (new_counts < 2), 2, new_counts)
    new_owner = np.repeat(np.arange(len(strands)), new_counts)
    new_offsets = np.concatenate([[0], np.cumsum(new_counts)])
    rank = np.arange(new_offsets[-1]) - np.repeat(new_offsets[:-1], new_counts)
    fraction = rank / np.maximum(np.repeat(new_counts, new_counts) - 1, 1)
    wanted = fraction * np.repeat(lengths, new_counts)
    # One monotone coordinate for all strands: the strand's number, then its arc length.
    width = float(lengths.max(initial=0.0)) + 1.0
    key = owner * width + arc
    new_key = new_owner * width + wanted
    resampled = np.stack([np.interp(new_key, key, points[:, a]) for a in range(3)], axis=1)
    return Strands(resampled, new_offsets)


def decimate_strands(strands: Strands, count: int = STORED_STRANDS,
                     segment: float = STORED_SEGMENT) -> Strands:
    """At most ``count`` strands, evenly picked through the set, resampled at ``segment``.

    Parameters
    ----------
    strands : Strands
    count : int
        Strands kept (all when there are fewer).
    segment : float
        Vertex spacing, metres (see :func:`resample_strands`).
    """
    if len(strands) > count:
        keep = np.unique(np.linspace(0, len(strands) - 1, count).round().astype(np.int64))
        strands = strands.subset(keep)
    return resample_strands(strands, segment)
