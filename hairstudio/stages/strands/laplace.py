"""Smooth vector fields on voxel domains: least squares with a graph Laplacian.

A field ``x`` over the voxels of a domain minimises ``sum over neighbour pairs |x_i - x_j|^2 +
sum_i w_i |x_i - t_i|^2`` (smoothness plus weighted constraints), i.e. solves the sparse
system ``(L + W) x = W t`` once per channel. :func:`solve_smooth_field` solves it coarse to
fine: the problem is aggregated onto voxel grids 2, 4, ... times coarser, the coarsest solved
outright, and each finer level starts from the trilinear prolongation of the coarser solution
and is polished by Jacobi-preconditioned conjugate gradients, all channels at once.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from scipy import sparse

from hairstudio.core.volume import sample_clamped

#: Added to every voxel's constraint weight so that a component with no constraint stays 0.
REGULARISATION = 1e-6


def grid_laplacian(domain: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Graph Laplacian of the 6-neighbourhood restricted to ``domain`` voxels.

    Parameters
    ----------
    domain : (NX, NY, NZ) bool

    Returns
    -------
    laplacian : (n, n) scipy.sparse.csr_matrix
        ``n`` = the number of domain voxels, in C order.
    cells : (n, 3) int64
        The voxel of each unknown.
    """
    number = -np.ones(domain.shape, dtype=np.int64)
    cells = np.argwhere(domain)
    number[tuple(cells.T)] = np.arange(len(cells))
    rows, cols = [], []
    for axis in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis], b[axis] = slice(0, -1), slice(1, None)
        first, second = number[tuple(a)], number[tuple(b)]
        pair = (first >= 0) & (second >= 0)
        rows.append(first[pair])
        cols.append(second[pair])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    n = len(cells)
    adjacency = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adjacency = adjacency + adjacency.T
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return sparse.diags(degree) - adjacency, cells


@njit(cache=True)
def _pcg(indptr, indices, data, rhs, x, iterations, tolerance):
    """Jacobi-preconditioned CG on each column of ``rhs`` in turn (CSR matrix); returns the
    iterations of the slowest column. Serial: the loops are memory-bound, and on a shared
    machine serial loops beat threads that wait for each other."""
    n, columns = rhs.shape
    inverse_diagonal = np.empty(n)
    for row in range(n):
        inverse_diagonal[row] = 0.0
        for k in range(indptr[row], indptr[row + 1]):
            if indices[k] == row:
                inverse_diagonal[row] = 1.0 / data[k]
    residual = np.empty(n)
    direction = np.empty(n)
    product = np.empty(n)
    most = 0
    for c in range(columns):
        goal = 0.0
        for row in range(n):
            goal += rhs[row, c] * rhs[row, c]
        goal = tolerance * tolerance * max(goal, 1e-60)
        rz = 0.0
        rr = 0.0
        for row in range(n):
            total = 0.0
            for k in range(indptr[row], indptr[row + 1]):
                total += data[k] * x[indices[k], c]
            r = rhs[row, c] - total
            residual[row] = r
            direction[row] = inverse_diagonal[row] * r
            rz += r * direction[row]
            rr += r * r
        used = 0
        while used < iterations and rr > goal:
            used += 1
            curvature = 0.0
            for row in range(n):
                total = 0.0
                for k in range(indptr[row], indptr[row + 1]):
                    total += data[k] * direction[indices[k]]
                product[row] = total
                curvature += direction[row] * total
            if curvature <= 0.0:
                break
            alpha = rz / curvature
            rz_next = 0.0
            rr = 0.0
            for row in range(n):
                x[row, c] += alpha * direction[row]
                r = residual[row] - alpha * product[row]
                residual[row] = r
                rz_next += r * r * inverse_diagonal[row]
                rr += r * r
            beta = rz_next / rz if rz > 0.0 else 0.0
            for row in range(n):
                direction[row] = inverse_diagonal[row] * residual[row] + beta * direction[row]
            rz = rz_next
        most = max(most, used)
    return most


def conjugate_gradients(system: sparse.csr_matrix, rhs: np.ndarray, start: np.ndarray,
                        iterations: int, tolerance: float = 1e-6) -> tuple[np.ndarray, int]:
    """Jacobi-preconditioned conjugate gradients on every column of ``rhs``.

    Parameters
    ----------
    system : (n, n) sparse, symmetric positive definite
    rhs, start : (n, C) float64
    iterations : int
        Most iterations per column.
    tolerance : float, default: 1e-6
        A column stops when its residual norm is below this share of its right-hand side's.

    Returns
    -------
    solution : (n, C) float64
    used : int
        Iterations of the slowest column.
    """
    system = sparse.csr_matrix(system)
    x = np.array(start, dtype=np.float64, order="C")
    used = _pcg(system.indptr.astype(np.int64), system.indices.astype(np.int64),
                system.data.astype(np.float64), np.ascontiguousarray(rhs, dtype=np.float64), x,
                int(iterations), float(tolerance))
    return x, int(used)


def _coarsen(domain: np.ndarray, weighted_targets: np.ndarray, weights: np.ndarray):
    """The problem on a grid twice as coarse: (domain, weighted targets, weights).

    A coarse voxel is in the domain when any of its eight children is; weights add up and
    are halved, which keeps the balance of smoothness and constraints (the Dirichlet energy
    of a smooth field halves when the spacing doubles).
    """
    pad = [(0, s % 2) for s in domain.shape]
    shape = tuple((s + s % 2) // 2 for s in domain.shape)

    def block_sum(values):
        if values.ndim == 4 and values.dtype == np.float64:
            # The targets (millions of voxels x 3 at ``full``): one parallel pass, the same
            # sums in the same order as NumPy's below (its children in C order).
            return _block_sum(np.ascontiguousarray(values), *shape)
        padded = np.pad(values, pad + [(0, 0)] * (values.ndim - 3))
        split = padded.reshape(shape[0], 2, shape[1], 2, shape[2], 2, *values.shape[3:])
        return split.sum(axis=(1, 3, 5))

    coarse_domain = block_sum(domain.astype(np.int8)) > 0
    return coarse_domain, 0.5 * block_sum(weighted_targets), 0.5 * block_sum(weights)


@njit(cache=True, parallel=True)
def _block_sum(values, mx, my, mz):
    """(mx, my, mz, C) sums of each coarse voxel's (up to) eight children in (NX, NY, NZ,
    C) ``values``, children in C order (a missing child past an odd edge counts 0)."""
    nx, ny, nz, channels = values.shape
    out = np.zeros((mx, my, mz, channels))
    for i in prange(mx):
        for j in range(my):
            for k in range(mz):
                for x in range(2 * i, min(2 * i + 2, nx)):
                    for y in range(2 * j, min(2 * j + 2, ny)):
                        for z in range(2 * k, min(2 * k + 2, nz)):
                            for c in range(channels):
                                out[i, j, k, c] += values[x, y, z, c]
    return out


def _prolong(coarse: np.ndarray, coarse_domain: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Trilinear prolongation of a coarse field (zero outside its domain) to fine voxels.

    Fine voxel ``i`` sits at coarse coordinate ``(i - 0.5) / 2``; samples are normalised by
    the interpolated domain indicator, so the domain's edge does not pull values toward 0.

    Parameters
    ----------
    coarse : (MX, MY, MZ, C) float64
    coarse_domain : (MX, MY, MZ) bool
    cells : (n, 3) int64
        The fine voxels wanted.

    Returns
    -------
    (n, C) float64
    """
    # The support as float32, as map_coordinates gives it for a float32 volume.
    coords = (cells - 0.5) / 2.0
    support = sample_clamped(coarse_domain.astype(np.float32), coords).astype(np.float32)
    values = sample_clamped(np.asarray(coarse, np.float64), coords)
    out = values / np.maximum(support, 1e-6)[:, None]
    out[support < 1e-6] = 0.0
    return out


def solve_smooth_field(domain: np.ndarray, targets: np.ndarray, weights: np.ndarray,
                       iterations: int = 60, levels: int = 3, tolerance: float = 1e-5,
                       coarsest_iterations: int = 500) -> tuple[np.ndarray, list]:
    """Minimise neighbour differences plus weighted fits to targets, coarse to fine.

    Parameters
    ----------
    domain : (NX, NY, NZ) bool
        The voxels that carry unknowns.
    targets : (NX, NY, NZ, C) float
        Target value per voxel (read where ``weights > 0``).
    weights : (NX, NY, NZ) float
        Constraint weight per voxel (0: unconstrained).
    iterations : int, default: 60
        Most conjugate-gradient iterations on each level finer than the coarsest.
    levels : int, default: 3
        Coarser grids below the given one (0: plain conjugate gradients on the fine grid).
    tolerance : float, default: 1e-5
        Relative residual at which a level stops early.
    coarsest_iterations : int, default: 500
        Most iterations on the coarsest grid.

    Returns
    -------
    field : (NX, NY, NZ, C) float64
        The minimiser over ``domain``, zero outside it (not normalised).
    iterations_used : list of int
        Iterations run per level, coarsest first.
    """
    weights = np.where(domain, weights, 0.0)
    problems = [(domain, targets * weights[..., None], weights)]
    for _ in range(levels):
        coarse = _coarsen(*problems[-1])
        if coarse[0].sum() < 64:
            break
        problems.append(coarse)
    solution = None
    used = []
    for depth in range(len(problems) - 1, -1, -1):
        level_domain, weighted_targets, level_weights = problems[depth]
        laplacian, cells = grid_laplacian(level_domain)
        index = tuple(cells.T)
        w = level_weights[index]
        system = (laplacian + sparse.diags(w + REGULARISATION)).tocsr()
        rhs = weighted_targets[index]
        if solution is None:
            start = rhs / (w + REGULARISATION)[:, None] * (w > 0)[:, None]
            limit = coarsest_iterations
        else:
            start = _prolong(solution, problems[depth + 1][0], cells)
            limit = iterations
        values, count = conjugate_gradients(system, rhs, start, limit, tolerance)
        used.append(count)
        solution = np.zeros(level_domain.shape + (targets.shape[-1],))
        solution[index] = values
    return solution, used


def normalised(field: np.ndarray) -> np.ndarray:
    """(..., 3) float32 unit vectors of ``field`` (zero where it is zero)."""
    if field.dtype == np.float64 and field.shape[-1] == 3 and field.flags.c_contiguous:
        # The fields' hot path (millions of voxels at ``full``): one parallel pass, the
        # same arithmetic as below.
        return _normalised(field.reshape(-1, 3)).reshape(field.shape)
    length = np.linalg.norm(field, axis=-1, keepdims=True)
    return np.where(length > 1e-9, field / np.maximum(length, 1e-9), 0.0).astype(np.float32)


@njit(cache=True, parallel=True)
def _normalised(vectors):
    """(N, 3) float32 ``v / |v|`` of (N, 3) float64 vectors, 0 where ``|v| <= 1e-9``."""
    out = np.empty(vectors.shape, np.float32)
    for i in prange(vectors.shape[0]):
        x, y, z = vectors[i, 0], vectors[i, 1], vectors[i, 2]
        length = np.sqrt(x * x + y * y + z * z)
        if length > 1e-9:
            out[i, 0], out[i, 1], out[i, 2] = x / length, y / length, z / length
        else:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 0.0
    return out
