"""The screened Poisson solve on the texture atlas (Bhat et al. 2008), seams stitched in 3D.

Unknowns are the valid texels. Two texels are neighbours when they are next to each other
in the texture *and* next to each other on the surface (3D distance under a few texel
sizes): that joins texels inside a chart and cuts the false neighbours across a chart's
border. Colours across a seam are tied through the screening term to the blended colours,
which are computed in 3D and so continuous across it; no seam shows.

The energy per channel is ``screening * |x - anchor|^2 + sum_edges |x_b - x_a - g_ab|^2``;
its normal equations ``(screening I + L) x = screening anchor + div g`` (L the graph
Laplacian of the texel grid) are solved by Jacobi-preconditioned conjugate gradients over
all channels at once, with numba stencil kernels, yielding between steps.
"""

from __future__ import annotations

import numba
import numpy as np

#: Neighbour slots: +column, -column, +row, -row. Slots 0 and 2 are the edges a texel
#: starts ("first" end), 1 and 3 those it ends.
RIGHT, LEFT, DOWN, UP = range(4)


def texel_index(valid: np.ndarray) -> np.ndarray:
    """(S, S) int64 index of each valid texel in row-major order, -1 elsewhere."""
    index = np.full(valid.shape, -1, np.int64)
    index[valid] = np.arange(int(valid.sum()))
    return index


@numba.njit(cache=True)
def _grid_neighbours(index, positions, max_distance_sq, out, distances):
    size_r, size_c = index.shape
    count = 0
    for r in range(size_r):
        for c in range(size_c):
            t = index[r, c]
            if t < 0:
                continue
            for slot, dr, dc in ((RIGHT, 0, 1), (LEFT, 0, -1), (DOWN, 1, 0), (UP, -1, 0)):
                rr, cc = r + dr, c + dc
                if rr < 0 or cc < 0 or rr >= size_r or cc >= size_c or index[rr, cc] < 0:
                    continue
                d = 0.0
                for k in range(3):
                    e = positions[r, c, k] - positions[rr, cc, k]
                    d += e * e
                if slot == RIGHT and count < distances.shape[0]:
                    distances[count] = d
                    count += 1
                if d <= max_distance_sq:
                    out[t, slot] = index[rr, cc]
    return count


def texel_neighbours(valid: np.ndarray, positions: np.ndarray, max_distance: float | None = None):
    """Neighbouring texels, on the texture grid and on the surface.

    Parameters
    ----------
    valid : (S, S) bool
    positions : (S, S, 3) float, metres
    max_distance : float, optional
        Largest 3D distance between neighbours, metres; default three times the median
        distance of grid neighbours.

    Returns
    -------
    neighbours : (T, 4) int32
        Per valid texel (:func:`texel_index` order) the texels at +column, -column, +row,
        -row, or -1.
    spacing : float, metres
        Median distance of grid neighbours (the texel size).
    """
    index = texel_index(valid)
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    sample = np.zeros(min(200_000, max(1, int(valid.sum()))))
    probe = np.full((int(valid.sum()), 4), -1, np.int32)
    found = _grid_neighbours(index, positions, np.inf, probe, sample)
    spacing = float(np.sqrt(np.median(sample[:found]))) if found else 0.0
    if max_distance is None:
        max_distance = 3.0 * spacing
    neighbours = np.full((int(valid.sum()), 4), -1, np.int32)
    _grid_neighbours(index, positions, max_distance ** 2, neighbours, sample[:0])
    return neighbours, spacing


BLOCKS = 64  # parallel blocks of the fused kernels' reductions

# Each parallel kernel below runs a serial helper per block: numba compiles a small prange
# body several times faster than a large one (the first run's compile), at the same speed.
# The helpers allocate nothing (an array made in a kernel costs seconds of compiling) and
# sum into their block's row of ``partial``, padded to a cache line so that two threads
# never write the same line.
_ROW = 8  # float64 per cache line


@numba.njit(cache=True)
def _apply_rows(neighbours, screening, x, out, start, stop, block_dots):
    for t in range(start, stop):
        for ch in range(x.shape[1]):
            value = screening * x[t, ch]
            for slot in range(4):
                n = neighbours[t, slot]
                if n >= 0:
                    value += x[t, ch] - x[n, ch]
            out[t, ch] = value
            block_dots[ch] += x[t, ch] * value


@numba.njit(cache=True, parallel=True)
def _apply(neighbours, screening, x, out, dots):
    """out = (screening I + L) x; dots[c] = sum_t x[t, c] out[t, c]."""
    rows, columns = x.shape
    partial = np.zeros((BLOCKS, (columns + _ROW - 1) // _ROW * _ROW))
    for block in numba.prange(BLOCKS):
        _apply_rows(neighbours, screening, x, out, block * rows // BLOCKS,
                    (block + 1) * rows // BLOCKS, partial[block])
    for ch in range(columns):
        dots[ch] = partial[:, ch].sum()


@numba.njit(cache=True)
def _step_rows(x, direction, residual, product, alpha, inverse_diagonal, z, start, stop,
               block_dots):
    columns = x.shape[1]
    for t in range(start, stop):
        for ch in range(columns):
            x[t, ch] += alpha[ch] * direction[t, ch]
            r = residual[t, ch] - alpha[ch] * product[t, ch]
            residual[t, ch] = r
            z[t, ch] = inverse_diagonal[t] * r
            block_dots[ch] += r * z[t, ch]
            block_dots[columns + ch] += r * r


@numba.njit(cache=True, parallel=True)
def _step(x, direction, residual, product, alpha, inverse_diagonal, z, rz, rr):
    """x += alpha d; r -= alpha A d; z = M^-1 r; rz = r.z and rr = r.r per column."""
    rows, columns = x.shape
    partial = np.zeros((BLOCKS, (2 * columns + _ROW - 1) // _ROW * _ROW))
    for block in numba.prange(BLOCKS):
        _step_rows(x, direction, residual, product, alpha, inverse_diagonal, z,
                   block * rows // BLOCKS, (block + 1) * rows // BLOCKS, partial[block])
    for ch in range(columns):
        rz[ch] = partial[:, ch].sum()
        rr[ch] = partial[:, columns + ch].sum()


@numba.njit(cache=True, parallel=True)
def _update_direction(direction, z, beta):
    for t in numba.prange(direction.shape[0]):
        for ch in range(direction.shape[1]):
            direction[t, ch] = z[t, ch] + beta[ch] * direction[t, ch]


@numba.njit(cache=True, parallel=True)
def divergence_rhs(neighbours, screening, anchor, source, choice, out):
    """Right-hand side ``screening anchor + div g`` with g from the chosen sources.

    The wanted difference along the edge from texel a to its +column / +row neighbour b is
    ``source[choice[a], b] - source[choice[a], a]``.

    Parameters
    ----------
    neighbours : (T, 4) int32
    screening : float
    anchor : (T, C) float
    source : (n, T, C) float32
        The candidate textures.
    choice : (T,) int64
        Source whose gradients each texel's outgoing edges take.
    out : (T, C) float32
    """
    for t in numba.prange(anchor.shape[0]):
        for ch in range(anchor.shape[1]):
            value = screening * anchor[t, ch]
            for slot in (RIGHT, DOWN):
                n = neighbours[t, slot]
                if n >= 0:
                    c = choice[t]
                    value -= source[c, n, ch] - source[c, t, ch]
            for slot in (LEFT, UP):
                n = neighbours[t, slot]
                if n >= 0:
                    c = choice[n]
                    value += source[c, t, ch] - source[c, n, ch]
            out[t, ch] = value


class ScreenedPoisson:
    """The screened Poisson system over a texel grid.

    Parameters
    ----------
    neighbours : (T, 4) int32
        From :func:`texel_neighbours`.
    screening : float
        Weight of the colour term against the gradient term, per texel.
    """

    def __init__(self, neighbours: np.ndarray, screening: float):
        self.neighbours = np.ascontiguousarray(neighbours, dtype=np.int32)
        self.screening = float(screening)
        degree = (self.neighbours >= 0).sum(axis=1)
        self.inverse_diagonal = 1.0 / (self.screening + degree)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``(screening I + L) x`` of a (T, C) array."""
        x = np.ascontiguousarray(x, np.float32)
        out = np.empty_like(x)
        _apply(self.neighbours, self.screening, x, out, np.empty(x.shape[1]))
        return out

    def rhs(self, anchor: np.ndarray, source: np.ndarray, choice: np.ndarray) -> np.ndarray:
        """(T, C) float32 right-hand side, see :func:`divergence_rhs`."""
        out = np.empty(anchor.shape, np.float32)
        divergence_rhs(self.neighbours, self.screening, np.ascontiguousarray(anchor),
                       np.ascontiguousarray(source), np.ascontiguousarray(choice, np.int64), out)
        return out

    def solve(self, rhs: np.ndarray, start: np.ndarray, iterations: int = 30,
              tolerance: float = 5e-3, report_every: int = 4):
        """Conjugate gradients from ``start`` in float32; a generator that yields the step count.

        Parameters
        ----------
        rhs : (T, C) float
        start : (T, C) float
            Initial guess.
        iterations : int
            Most steps.
        tolerance : float
            Stop when every channel's residual norm is below this share of its
            right-hand side's.
        report_every : int
            Steps between yields.

        Returns
        -------
        (T, C) float32
        """
        rhs = np.ascontiguousarray(rhs, np.float32)
        x = np.array(start, dtype=np.float32)
        channels = x.shape[1]
        residual = rhs - self.apply(x)
        inverse_diagonal = self.inverse_diagonal.astype(np.float32)
        z = inverse_diagonal[:, None] * residual
        direction = z.copy()
        product = np.empty_like(x)
        rz = np.einsum("tc,tc->c", residual, z, dtype=np.float64)
        rr = np.einsum("tc,tc->c", residual, residual, dtype=np.float64)
        goal = tolerance ** 2 * np.maximum(np.einsum("tc,tc->c", rhs, rhs, dtype=np.float64), 1e-24)
        pd = np.empty(channels)
        rz_next = np.empty(channels)
        for step in range(iterations):
            if np.all(rr <= goal):
                break
            _apply(self.neighbours, self.screening, direction, product, pd)
            alpha = (rz / np.maximum(pd, 1e-30)).astype(np.float32)
            _step(x, direction, residual, product, alpha, inverse_diagonal, z, rz_next, rr)
            _update_direction(direction, z, (rz_next / np.maximum(rz, 1e-30)).astype(np.float32))
            rz = rz_next.copy()
            if step % report_every == report_every - 1:
                yield step + 1
        return x
