"""Hair strands as a ragged array."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(eq=False)
class Strands:
    """A set of polyline strands, each running root to tip.

    Parameters
    ----------
    points : (M, 3) float32, metres
        All strand vertices, strand after strand.
    offsets : (N + 1,) int64
        Strand ``i`` is ``points[offsets[i]:offsets[i + 1]]``; ``offsets[0] == 0`` and
        ``offsets[-1] == M``.
    """

    points: np.ndarray
    offsets: np.ndarray

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=np.float32).reshape(-1, 3)
        self.offsets = np.ascontiguousarray(self.offsets, dtype=np.int64).reshape(-1)
        if (len(self.offsets) == 0 or self.offsets[0] != 0 or self.offsets[-1] != len(self.points)
                or np.any(np.diff(self.offsets) < 0)):
            raise ValueError("strand offsets must rise from 0 to the number of points")

    @classmethod
    def from_list(cls, polylines) -> "Strands":
        """Build from a sequence of ``(K_i, 3)`` arrays."""
        polylines = [np.asarray(p, dtype=np.float32).reshape(-1, 3) for p in polylines]
        counts = np.array([len(p) for p in polylines], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        points = np.concatenate(polylines) if polylines else np.zeros((0, 3), np.float32)
        return cls(points, offsets)

    @classmethod
    def empty(cls) -> "Strands":
        return cls(np.zeros((0, 3), np.float32), np.zeros(1, np.int64))

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __getitem__(self, index: int) -> np.ndarray:
        """(K, 3) float32 vertices of strand ``index``."""
        return self.points[self.offsets[index]:self.offsets[index + 1]]

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def counts(self) -> np.ndarray:
        """(N,) int64 vertices per strand."""
        return np.diff(self.offsets)

    @property
    def roots(self) -> np.ndarray:
        """(N, 3) float32 first vertex of each strand (empty strands are skipped)."""
        keep = self.counts > 0
        return self.points[self.offsets[:-1][keep]]

    @property
    def tips(self) -> np.ndarray:
        """(N, 3) float32 last vertex of each strand (empty strands are skipped)."""
        keep = self.counts > 0
        return self.points[self.offsets[1:][keep] - 1]

    def strand_index(self) -> np.ndarray:
        """(M,) int64 the strand each point belongs to."""
        return np.repeat(np.arange(len(self)), self.counts)

    def segments(self) -> np.ndarray:
        """(S, 2) int64 point index pairs of consecutive vertices within each strand."""
        starts = np.arange(self.n_points - 1, dtype=np.int64) if self.n_points > 1 else np.zeros(0, np.int64)
        last = np.zeros(self.n_points, dtype=bool)
        last[self.offsets[1:][self.counts > 0] - 1] = True
        starts = starts[~last[:-1]] if self.n_points > 1 else starts
        return np.stack([starts, starts + 1], axis=1)

    def tangents(self) -> np.ndarray:
        """(M, 3) float32 unit tangents (root to tip); a lone vertex gets zero."""
        tangents = np.zeros_like(self.points)
        seg = self.segments()
        if len(seg):
            delta = self.points[seg[:, 1]] - self.points[seg[:, 0]]
            np.add.at(tangents, seg[:, 0], delta)
            np.add.at(tangents, seg[:, 1], delta)
        length = np.linalg.norm(tangents, axis=1, keepdims=True)
        return tangents / np.maximum(length, 1e-12)

    def lengths(self) -> np.ndarray:
        """(N,) float64 arc length of each strand, metres."""
        seg = self.segments()
        seg_len = np.linalg.norm(self.points[seg[:, 1]] - self.points[seg[:, 0]], axis=1)
        owner = self.strand_index()[seg[:, 0]] if len(seg) else np.zeros(0, np.int64)
        return np.bincount(owner, weights=seg_len, minlength=len(self)).astype(np.float64)

    def subset(self, indices) -> "Strands":
        """The strands at ``indices`` in that order."""
        return Strands.from_list([self[int(i)] for i in np.asarray(indices).reshape(-1)])
