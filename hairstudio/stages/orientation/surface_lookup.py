"""Texture lookups of 3D points near the hair surface, across the atlas's seams.

A point ``q`` near texel ``p`` (a few millimetres away, in ``p``'s tangent plane) is found
in the texture through the face under ``p``: its affine map from 3D to texel coordinates is
exact on that face and, since xatlas' charts have little distortion, good over its
neighbours on the same chart. Where that lands outside ``p``'s chart (a seam, a chart's
edge), the point is located exactly by walking over the welded mesh, face to face across
the edge it lies beyond, and read from the chart it really is on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import sparse
from scipy.sparse import csgraph

#: Faces a walk may cross before a point counts as off the surface.
MAX_WALK = 12


@dataclass(eq=False)
class SurfaceLookup:
    """Per-face maps from 3D points to barycentrics and texel coordinates.

    Attributes
    ----------
    origin : (F, 3) float64, metres
        Each face's first corner.
    to_bary : (F, 2, 3) float64, 1/metres
        ``(b1, b2) = to_bary @ (q - origin)`` for ``q`` projected onto the face's plane.
    texel_origin : (F, 2) float64
        Texel coordinates ``(x = column, y = row)`` of the first corner.
    to_texel : (F, 2, 3) float64, texels per metre
        ``texel(q) = texel_origin + to_texel @ (q - origin)`` (exact on the face).
    adjacency : (F, 3) int32
        The face across the edge opposite corner k on the welded mesh, -1 at a boundary.
    chart : (F,) int32
        Atlas chart of each face.
    """

    origin: np.ndarray
    to_bary: np.ndarray
    texel_origin: np.ndarray
    to_texel: np.ndarray
    adjacency: np.ndarray
    chart: np.ndarray


def welded_adjacency(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) int32 face across the edge opposite each corner, after welding equal vertices.

    xatlas splits vertices along its seams; welding them by position gives back the
    surface's connectivity, so a walk crosses seams. Where more than two faces share an
    edge one of the others is taken.
    """
    _, welded = np.unique(np.asarray(vertices, dtype=np.float64), axis=0, return_inverse=True)
    tri = welded.reshape(-1)[np.asarray(faces, dtype=np.int64)]
    count = len(tri)
    # Edge opposite corner k joins corners k + 1 and k + 2.
    a = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    b = np.concatenate([tri[:, 2], tri[:, 0], tri[:, 1]])
    key = np.minimum(a, b) * (int(welded.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")  # index k * F + face
    sorted_key = key[order]
    adjacency = np.full(3 * count, -1, dtype=np.int64)
    same = sorted_key[1:] == sorted_key[:-1]
    first, second = order[:-1][same], order[1:][same]
    adjacency[first] = second % count
    adjacency[second] = first % count
    return adjacency.reshape(3, count).T.astype(np.int32).copy()


def chart_ids(uv_faces: np.ndarray, n_uv: int) -> np.ndarray:
    """(F,) int32 connected component of each face in the atlas (faces sharing a UV vertex)."""
    count = len(uv_faces)
    rows = np.repeat(np.arange(count), 3)
    incidence = sparse.coo_matrix((np.ones(3 * count), (rows, uv_faces.reshape(-1))),
                                  shape=(count, n_uv)).tocsr()
    graph = sparse.bmat([[None, incidence], [incidence.T, None]])
    _, labels = csgraph.connected_components(graph, directed=False)
    return labels[:count].astype(np.int32)


def build_lookup(mesh, texture_size: int) -> SurfaceLookup:
    """The lookup tables of a remeshed surface with a UV atlas.

    Parameters
    ----------
    mesh : TriangleMesh
        With ``uv`` and ``uv_faces`` (the ``remesh`` result's mesh).
    texture_size : int
        ``S``; texel ``(row r, column c)`` has its centre at ``uv = ((c + 0.5) / S,
        1 - (r + 0.5) / S)`` (:func:`hairstudio.render.rasterize_uv`).

    Returns
    -------
    SurfaceLookup
    """
    vertices = mesh.vertices.astype(np.float64)
    faces = mesh.faces.astype(np.int64)
    corners = vertices[faces]                                        # (F, 3, 3)
    edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)
    gram = np.einsum("fki,fkj->fij", edges, edges)                   # (F, 2, 2)
    det = gram[:, 0, 0] * gram[:, 1, 1] - gram[:, 0, 1] ** 2
    det = np.where(np.abs(det) > 1e-30, det, 1e-30)
    inverse = np.stack([np.stack([gram[:, 1, 1], -gram[:, 0, 1]], 1),
                        np.stack([-gram[:, 1, 0], gram[:, 0, 0]], 1)], 1) / det[:, None, None]
    to_bary = np.einsum("fij,fkj->fik", inverse, edges)              # (F, 2, 3)
    size = float(texture_size)
    uv = mesh.uv.astype(np.float64)[mesh.uv_faces.astype(np.int64)]  # (F, 3, 2)
    texel = np.stack([uv[..., 0] * size - 0.5, (1.0 - uv[..., 1]) * size - 0.5], axis=-1)
    texel_edges = np.stack([texel[:, 1] - texel[:, 0], texel[:, 2] - texel[:, 0]], axis=2)
    to_texel = np.einsum("fij,fjk->fik", texel_edges, to_bary)
    return SurfaceLookup(corners[:, 0].copy(), to_bary, texel[:, 0].copy(), to_texel,
                         welded_adjacency(mesh.vertices, mesh.faces),
                         chart_ids(mesh.uv_faces.astype(np.int64), len(mesh.uv)))


def texel_size(mesh, texture_size: int) -> float:
    """Mean edge of a texel on the surface, metres (3D area over atlas area, square root)."""
    uv = mesh.uv.astype(np.float64)[mesh.uv_faces.astype(np.int64)] * texture_size
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
    return float(np.sqrt(mesh.face_areas().sum() / max(uv_area, 1e-30)))


@njit(cache=True)
def locate(qx, qy, qz, face, origin, to_bary, texel_origin, to_texel, adjacency):
    """Texel coordinates of a 3D point by walking from ``face``; (-1, -1, -1) when off G."""
    for _ in range(MAX_WALK):
        dx, dy, dz = qx - origin[face, 0], qy - origin[face, 1], qz - origin[face, 2]
        b1 = to_bary[face, 0, 0] * dx + to_bary[face, 0, 1] * dy + to_bary[face, 0, 2] * dz
        b2 = to_bary[face, 1, 0] * dx + to_bary[face, 1, 1] * dy + to_bary[face, 1, 2] * dz
        b0 = 1.0 - b1 - b2
        worst, corner = b0, 0
        if b1 < worst:
            worst, corner = b1, 1
        if b2 < worst:
            worst, corner = b2, 2
        if worst >= -1e-6:
            x = texel_origin[face, 0] + to_texel[face, 0, 0] * dx + to_texel[face, 0, 1] * dy \
                + to_texel[face, 0, 2] * dz
            y = texel_origin[face, 1] + to_texel[face, 1, 0] * dx + to_texel[face, 1, 1] * dy \
                + to_texel[face, 1, 2] * dz
            return x, y, face
        face = adjacency[face, corner]
        if face < 0:
            return -1.0, -1.0, -1
    return -1.0, -1.0, -1


@njit(cache=True, inline="always")
def bilinear(image, x, y):
    """Bilinear sample of an (S, S) float32 image at texel coordinates; 0 outside."""
    size = image.shape[0]
    if x < 0.0 or y < 0.0 or x > size - 1.0 or y > size - 1.0:
        return 0.0
    c0, r0 = int(x), int(y)
    c1, r1 = min(c0 + 1, size - 1), min(r0 + 1, size - 1)
    fx, fy = x - c0, y - r0
    return ((1.0 - fx) * (1.0 - fy) * image[r0, c0] + fx * (1.0 - fy) * image[r0, c1]
            + (1.0 - fx) * fy * image[r1, c0] + fx * fy * image[r1, c1])


@njit(cache=True, inline="always")
def on_chart(x, y, chart, texel_chart):
    """Whether texel coordinates ``(x, y)`` (by a face's affine map) land on ``chart``:
    then they are the point's; else it must be located by a walk (:func:`locate`)."""
    size = texel_chart.shape[0]
    c, r = int(x + 0.5), int(y + 0.5)
    return 0 <= r < size and 0 <= c < size and texel_chart[r, c] == chart


@njit(cache=True, inline="always")
def sample_near(image, x, y, qx, qy, qz, face, chart, texel_chart, origin, to_bary,
                texel_origin, to_texel, adjacency):
    """Value of ``image`` at a 3D point ``q`` near ``face`` of chart ``chart``.

    ``(x, y)`` are ``q``'s texel coordinates by the face's affine map; they are used when
    they land on the same chart, else ``q`` is located by a walk over the mesh (0 off G).
    """
    if on_chart(x, y, chart, texel_chart):
        return bilinear(image, x, y)
    x, y, found = locate(qx, qy, qz, face, origin, to_bary, texel_origin, to_texel, adjacency)
    if found < 0:
        return 0.0
    return bilinear(image, x, y)


@njit(cache=True, inline="always")
def texel_near(x, y, qx, qy, qz, face, chart, texel_chart, origin, to_bary, texel_origin,
               to_texel, adjacency):
    """Nearest texel ``(row, column)`` of a 3D point ``q`` near ``face``; (-1, -1) off G.

    ``(x, y)`` as for :func:`sample_near`.
    """
    size = texel_chart.shape[0]
    if on_chart(x, y, chart, texel_chart):
        return int(y + 0.5), int(x + 0.5)
    x, y, found = locate(qx, qy, qz, face, origin, to_bary, texel_origin, to_texel, adjacency)
    c, r = int(x + 0.5), int(y + 0.5)
    if found < 0 or not (0 <= r < size and 0 <= c < size):
        return -1, -1
    return r, c
