"""Patches on the surface: which texels each vertex's tangent-plane patch covers.

Each vertex ``p_j`` of a scale carries an m x m patch on its tangent plane, pixel ``(a, b)``
at ``p_j + h (a t_j + b b_j)`` for ``a, b`` in ``-(m-1)/2 .. (m-1)/2`` (Sec. 4.2.1). A texel
belongs to the patch when its projection along the normal onto that plane falls in the
patch's square and it faces the same way (the voting weight gamma = n_texel . n_patch is at
least 0.5, Eq. 5). Both directions of that relation are kept: by texel for the voting and by
vertex for reading a patch out of the current texture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from hairstudio.core.pipeline import drain
from hairstudio.stages.surface.synthesis.frames import tangent_frames

MIN_GAMMA = 0.5


@dataclass(eq=False)
class PatchLayout:
    """The patches of one scale.

    Parameters
    ----------
    vertices : (V, 3) float64, metres
    frames : (V, 3, 3) float64
        Tangent, bitangent, normal per vertex.
    patch_size : int
        ``m``, pixels per side.
    pixel_size : float, metres
        ``h``, side of a patch pixel on the tangent plane.
    offsets : (m*m, 2) float64
        ``(a, b)`` of each patch pixel, row-major over ``b`` then ``a``.
    texel_start : (T+1,) int64
        Entries of texel ``t`` are ``texel_start[t]:texel_start[t+1]``.
    entry_texel : (E,) int32
    entry_vertex : (E,) int32
    entry_ab : (E, 2) float32
        The texel's position in the vertex's patch, patch pixels.
    entry_gamma : (E,) float32
        ``n_texel . n_vertex`` (at least 0.5).
    vertex_start : (V+1,) int64
        Entries of vertex ``j`` are ``vertex_entries[vertex_start[j]:vertex_start[j+1]]``.
    vertex_entries : (E,) int32
    entry_pixel : (E,) int32
        Patch pixel nearest to the entry, or -1 when off the pixel grid.
    pixel_texels : (V, m*m) float32
        Texels averaged into each patch pixel (0: a pixel off the surface).
    order : (V,) int64
        Scan order: rings from the top vertex of each piece, counter-clockwise seen from
        above within a ring.
    rank : (V,) int64
        Position of each vertex in ``order``.
    neighbour_start, neighbours : int64 arrays
        One-ring adjacency (CSR).
    """

    vertices: np.ndarray
    frames: np.ndarray
    patch_size: int
    pixel_size: float
    offsets: np.ndarray
    texel_start: np.ndarray
    entry_texel: np.ndarray
    entry_vertex: np.ndarray
    entry_ab: np.ndarray
    entry_gamma: np.ndarray
    vertex_start: np.ndarray
    vertex_entries: np.ndarray
    entry_pixel: np.ndarray
    pixel_texels: np.ndarray
    order: np.ndarray
    rank: np.ndarray
    neighbour_start: np.ndarray
    neighbours: np.ndarray

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)


def patch_offsets(patch_size: int) -> np.ndarray:
    """(m*m, 2) float64 ``(a, b)`` of the patch pixels, centred on 0."""
    half = (patch_size - 1) / 2.0
    b, a = np.mgrid[0:patch_size, 0:patch_size].astype(np.float64) - half
    return np.stack([a.ravel(), b.ravel()], axis=1)


@numba.njit(cache=True)
def _bucket_points(points, origin, cell, dims):
    """Counting sort of points into a dense grid of cubic cells; returns (start, members)."""
    n = points.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    key = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        cx = min(max(int((points[i, 0] - origin[0]) / cell), 0), dims[0] - 1)
        cy = min(max(int((points[i, 1] - origin[1]) / cell), 0), dims[1] - 1)
        cz = min(max(int((points[i, 2] - origin[2]) / cell), 0), dims[2] - 1)
        key[i] = (cx * dims[1] + cy) * dims[2] + cz
        count[key[i] + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    members = np.empty(n, np.int64)
    for i in range(n):
        members[fill[key[i]]] = i
        fill[key[i]] += 1
    return count, members


@numba.njit(cache=True, parallel=True)
def _texel_entries(texel_xyz, texel_normal, vertices, frames, cell_start, members, origin, cell,
                   dims, pixel_size, half_extent, max_offset, counts, out_vertex, out_ab,
                   out_gamma, first, last):
    """The patches of texels ``first:last`` in one pass: texel ``t``'s first ``cap`` go to
    row ``t - first`` of the (n, cap) outputs, and ``counts[t]`` is how many there are
    (more than ``cap``: the caller runs the chunk again with room for them)."""
    cap = out_vertex.shape[1]
    # A patch's texels lie within sqrt(3) half-extents of its centre (the frames are
    # orthonormal): farther vertices are passed over without reading their frames.
    reach_squared = 3.0 * 1.0001 * (half_extent * pixel_size) ** 2
    for t in numba.prange(first, last):
        x, y, z = texel_xyz[t, 0], texel_xyz[t, 1], texel_xyz[t, 2]
        cx = int((x - origin[0]) / cell)
        cy = int((y - origin[1]) / cell)
        cz = int((z - origin[2]) / cell)
        row = t - first
        k = 0
        for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    c = (ix * dims[1] + iy) * dims[2] + iz
                    for slot in range(cell_start[c], cell_start[c + 1]):
                        j = members[slot]
                        dx = x - vertices[j, 0]
                        dy = y - vertices[j, 1]
                        dz = z - vertices[j, 2]
                        if dx * dx + dy * dy + dz * dz > reach_squared:
                            continue
                        normal_offset = dx * frames[j, 2, 0] + dy * frames[j, 2, 1] + dz * frames[j, 2, 2]
                        if abs(normal_offset) > max_offset:
                            continue
                        a = (dx * frames[j, 0, 0] + dy * frames[j, 0, 1] + dz * frames[j, 0, 2]) / pixel_size
                        b = (dx * frames[j, 1, 0] + dy * frames[j, 1, 1] + dz * frames[j, 1, 2]) / pixel_size
                        if abs(a) > half_extent or abs(b) > half_extent:
                            continue
                        gamma = (texel_normal[t, 0] * frames[j, 2, 0] + texel_normal[t, 1] * frames[j, 2, 1]
                                 + texel_normal[t, 2] * frames[j, 2, 2])
                        if gamma < MIN_GAMMA:
                            continue
                        if k < cap:
                            out_vertex[row, k] = j
                            out_ab[row, k, 0] = a
                            out_ab[row, k, 1] = b
                            out_gamma[row, k] = gamma
                        k += 1
        counts[t] = k


@numba.njit(cache=True, parallel=True)
def _compact_rows(counts, vertex_rows, ab_rows, gamma_rows):
    """The first ``counts[r]`` entries of each row, row after row (texel by texel, each
    texel's patches in the order they were found)."""
    start = np.zeros(counts.shape[0] + 1, np.int64)
    for r in range(counts.shape[0]):
        start[r + 1] = start[r] + counts[r]
    vertex = np.empty(start[-1], np.int32)
    ab = np.empty((start[-1], 2), np.float32)
    gamma = np.empty(start[-1], np.float32)
    for r in numba.prange(counts.shape[0]):
        for k in range(counts[r]):
            e = start[r] + k
            vertex[e] = vertex_rows[r, k]
            ab[e, 0] = ab_rows[r, k, 0]
            ab[e, 1] = ab_rows[r, k, 1]
            gamma[e] = gamma_rows[r, k]
    return vertex, ab, gamma


@numba.njit(cache=True)
def _group_by_vertex(entry_vertex, n_vertices):
    """Counting sort of the entries by vertex: (vertex_start, vertex_entries)."""
    start = np.zeros(n_vertices + 1, np.int64)
    for e in range(entry_vertex.shape[0]):
        start[entry_vertex[e] + 1] += 1
    for j in range(n_vertices):
        start[j + 1] += start[j]
    fill = start[:-1].copy()
    entries = np.empty(entry_vertex.shape[0], np.int32)
    for e in range(entry_vertex.shape[0]):
        entries[fill[entry_vertex[e]]] = e
        fill[entry_vertex[e]] += 1
    return start, entries


def texel_patch_entries(texel_xyz, texel_normal, vertices, frames, pixel_size: float,
                        patch_size: int, chunk: int = 50_000, capacity: int = 32):
    """The (texel, vertex) pairs of texels inside vertex patches.

    A generator: yields between chunks of ``chunk`` texels, returns the arrays.

    Parameters
    ----------
    texel_xyz, texel_normal : (T, 3) float
        Texel centres (metres) and unit normals.
    vertices : (V, 3) float64, metres
    frames : (V, 3, 3) float64
    pixel_size : float, metres
    patch_size : int
    chunk : int
        Texels per step.
    capacity : int
        Patches per texel the first try at a chunk has room for (a chunk with more is
        run again with room for its most).

    Returns
    -------
    texel_start : (T+1,) int64
    entry_vertex : (E,) int32
    entry_ab : (E, 2) float32, patch pixels
    entry_gamma : (E,) float32
    """
    texel_xyz = np.ascontiguousarray(texel_xyz, dtype=np.float64)
    texel_normal = np.ascontiguousarray(texel_normal, dtype=np.float64)
    half_extent = patch_size / 2.0
    reach = half_extent * pixel_size * np.sqrt(2.0)
    low = np.minimum(vertices.min(axis=0), texel_xyz.min(axis=0)) - reach
    high = np.maximum(vertices.max(axis=0), texel_xyz.max(axis=0)) + reach
    dims = np.maximum(1, np.ceil((high - low) / reach).astype(np.int64))
    cell_start, members = _bucket_points(vertices, low, reach, dims)
    yield
    count = np.zeros(len(texel_xyz), np.int64)
    max_offset = half_extent * pixel_size
    grid = (vertices, frames, cell_start, members, low, reach, dims, pixel_size, half_extent,
            max_offset)
    pieces = []
    for first in range(0, len(texel_xyz), chunk):
        last = min(first + chunk, len(texel_xyz))
        cap = capacity
        while True:
            rows = (np.empty((last - first, cap), np.int32),
                    np.empty((last - first, cap, 2), np.float32),
                    np.empty((last - first, cap), np.float32))
            _texel_entries(texel_xyz, texel_normal, *grid, count, *rows, first, last)
            most = int(count[first:last].max(initial=0))
            if most <= cap:
                break
            cap = most
        pieces.append(_compact_rows(count[first:last], *rows))
        yield
    texel_start = np.zeros(len(texel_xyz) + 1, np.int64)
    np.cumsum(count, out=texel_start[1:])
    entries = tuple(np.concatenate([piece[k] for piece in pieces]) if pieces else empty
                    for k, empty in enumerate((np.zeros(0, np.int32), np.zeros((0, 2), np.float32),
                                               np.zeros(0, np.float32))))
    return (texel_start, *entries)


def one_ring(faces: np.ndarray, n_vertices: int):
    """One-ring adjacency of a triangle mesh.

    Returns
    -------
    start : (V+1,) int64
    neighbours : (N,) int64
        Neighbours of ``j`` are ``neighbours[start[j]:start[j+1]]``.
    adjacency : (V, V) scipy CSR matrix
    """
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    adjacency = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])),
                                  shape=(n_vertices, n_vertices)).tocsr()
    adjacency = ((adjacency + adjacency.T) > 0).tocsr()
    adjacency.sort_indices()
    return adjacency.indptr.astype(np.int64), adjacency.indices.astype(np.int64), adjacency


def ring_scan_order(vertices: np.ndarray, adjacency) -> np.ndarray:
    """Scan order over a mesh's vertices (Sec. 4.3.1).

    Starting from the top vertex (largest y) of each connected piece, the n-th rings
    (n = 0, 1, 2, ...: vertices n edges away) one after the other; within a ring
    counter-clockwise seen from above (+y) around the top vertex.

    Parameters
    ----------
    vertices : (V, 3) float64
    adjacency : (V, V) scipy sparse matrix

    Returns
    -------
    (V,) int64
    """
    count, piece = csgraph.connected_components(adjacency, directed=False)
    ring = np.zeros(len(vertices))
    azimuth = np.zeros(len(vertices))
    piece_order = np.zeros(count)
    for label in range(count):
        members = np.flatnonzero(piece == label)
        top = members[np.argmax(vertices[members, 1])]
        piece_order[label] = -vertices[top, 1]
        hops = csgraph.shortest_path(adjacency, directed=False, unweighted=True, indices=top)
        ring[members] = hops[members]
        offset = vertices[members] - vertices[top]
        # Seen from +y with x to the right, -z points up the screen: counter-clockwise is
        # increasing atan2(-z, x).
        azimuth[members] = np.arctan2(-offset[:, 2], offset[:, 0])
    return np.lexsort((azimuth, ring, piece_order[piece])).astype(np.int64)


@numba.njit(cache=True)
def _pixel_of_entries(entry_ab, patch_size):
    half = (patch_size - 1) / 2.0
    pixel = np.empty(entry_ab.shape[0], np.int32)
    for e in range(entry_ab.shape[0]):
        ia = int(np.floor(entry_ab[e, 0] + half + 0.5))
        ib = int(np.floor(entry_ab[e, 1] + half + 0.5))
        pixel[e] = ib * patch_size + ia if (0 <= ia < patch_size and 0 <= ib < patch_size) else -1
    return pixel


def patch_layout_steps(vertices, normals, faces, texel_xyz, texel_normal, pixel_size: float,
                       patch_size: int, frames=None):
    """Everything the synthesis needs to know about one scale's patches.

    A generator: yields (nothing) between bounded pieces of work, returns the layout.

    Parameters
    ----------
    vertices : (V, 3) float64, metres
    normals : (V, 3) float64
    faces : (F, 3) int64
    texel_xyz, texel_normal : (T, 3) float
        The scale's valid texels.
    pixel_size : float, metres
    patch_size : int
    frames : (V, 3, 3) float, optional
        The vertices' tangent frames (default: :func:`~.frames.tangent_frames` of
        ``normals``, the paper's).

    Returns
    -------
    PatchLayout
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    frames = (tangent_frames(normals) if frames is None
              else np.ascontiguousarray(frames, dtype=np.float64))
    texel_start, entry_vertex, entry_ab, entry_gamma = yield from texel_patch_entries(
        texel_xyz, texel_normal, vertices, frames, pixel_size, patch_size)
    entry_texel = np.repeat(np.arange(len(texel_xyz), dtype=np.int32), np.diff(texel_start))
    yield
    vertex_start, vertex_entries = _group_by_vertex(entry_vertex, len(vertices))
    yield
    entry_pixel = _pixel_of_entries(entry_ab, patch_size)
    on_grid = entry_pixel >= 0
    yield
    pixel_texels = np.bincount(entry_vertex[on_grid].astype(np.int64) * patch_size ** 2
                               + entry_pixel[on_grid],
                               minlength=len(vertices) * patch_size ** 2)
    yield
    neighbour_start, neighbours, adjacency = one_ring(np.asarray(faces), len(vertices))
    yield
    order = ring_scan_order(vertices, adjacency)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return PatchLayout(vertices, frames, int(patch_size), float(pixel_size),
                       patch_offsets(patch_size), texel_start, entry_texel, entry_vertex, entry_ab,
                       entry_gamma, vertex_start, vertex_entries, entry_pixel,
                       pixel_texels.reshape(len(vertices), -1).astype(np.float32), order, rank,
                       neighbour_start, neighbours)


def patch_layout(*args, **kwargs) -> PatchLayout:
    """:func:`patch_layout_steps` run to its end."""
    return drain(patch_layout_steps(*args, **kwargs))
