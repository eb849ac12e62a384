"""Signed distance to a closed triangle mesh: at points, and on a voxel grid.

Negative inside, positive outside, metres. Works on any closed, consistently
oriented mesh (the reference head or a user's head), not on an implicit formula.
"""

from __future__ import annotations

import igl
import numpy as np
from scipy import ndimage

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.volume import Volume

_PSEUDONORMAL = igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL
_CHUNK = 1_000_000  # points per libigl call (each call rebuilds its tree, ~0.1 s)
# Voxels closer than this to the surface get the neighbour refinement of their distance.
_REFINE_WITHIN_VOXELS = 6


def signed_distance(mesh: TriangleMesh, points, bound: float = np.inf):
    """Exact signed distances from points to a closed mesh.

    The sign comes from libigl's angle-weighted pseudonormals, which is exact
    for closed, consistently oriented meshes.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed, faces counter-clockwise seen from outside.
    points : (N, 3) float, metres
    bound : float, default: inf
        Only distances with ``|d| <= bound`` are wanted; the others come back as
        NaN, and the search for them stops early (much faster far from the surface).

    Returns
    -------
    distance : (N,) float64, metres
        Negative inside.
    closest : (N, 3) float64, metres
        The closest surface point of each point (NaN where the distance is NaN).
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.empty(0), np.empty((0, 3))
    distance = np.empty(len(points))
    closest = np.empty((len(points), 3))
    lower, upper = (-np.inf, np.inf) if not np.isfinite(bound) else (-float(bound), float(bound))
    for start in range(0, len(points), _CHUNK):
        chunk = slice(start, start + _CHUNK)
        d, _, c, _ = igl.signed_distance(points[chunk], mesh.vertices, mesh.faces, _PSEUDONORMAL,
                                         lower, upper)
        distance[chunk], closest[chunk] = d, c
    far = np.isnan(distance)
    closest[far] = np.nan
    return distance, closest


class MeshDistance:
    """Exact signed distance to one closed mesh, its search tree built once.

    :func:`signed_distance` rebuilds libigl's tree and pseudonormals on every call (about
    0.1 s for the reference head, however few the points); a head queried a few hundred
    points at a time, round after round, keeps one of these instead. The sign is the
    pseudonormal test (as ``igl::pseudonormal_test``): the closest point's barycentric
    coordinates say whether it lies inside a face, on an edge or at a vertex, and the
    face's normal, the edge's (the mean of its faces') or the vertex's angle-weighted one
    decides the side; the same signs as :func:`signed_distance` on the reference head and
    bust (``tests/head/test_mesh_distance.py``). Points nearest a zero-area face, which has
    no barycentric coordinates, are left to libigl itself.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed, faces counter-clockwise seen from outside.
    """

    #: libigl's threshold on a barycentric coordinate for "on the edge or vertex".
    _EPSILON = 1e-12

    def __init__(self, mesh: TriangleMesh):
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.vertices, self.faces)
        self.face_normals = igl.per_face_normals(self.vertices, self.faces,
                                                 np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0))
        self.vertex_normals = igl.per_vertex_normals(
            self.vertices, self.faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
        self.edge_normals, _, self.edge_map = igl.per_edge_normals(
            self.vertices, self.faces, igl.PER_EDGE_NORMALS_WEIGHTING_TYPE_UNIFORM)

    def __call__(self, points, bound: float = np.inf):
        """Signed distances and closest points, as :func:`signed_distance` gives them."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return np.empty(0), np.empty((0, 3))
        squared, face, closest = self.tree.squared_distance(self.vertices, self.faces, points)
        corners = self.vertices[self.faces[face]]
        bary = igl.barycentric_coordinates(closest, np.ascontiguousarray(corners[:, 0]),
                                           np.ascontiguousarray(corners[:, 1]),
                                           np.ascontiguousarray(corners[:, 2]))
        on_zero = bary <= self._EPSILON
        kind = on_zero.sum(axis=1)
        normals = self.face_normals[face]
        # On an edge: the edge opposite the first zero coordinate.
        edge = np.flatnonzero(kind == 1)
        if len(edge):
            corner = np.argmax(on_zero[edge], axis=1)
            normals[edge] = self.edge_normals[self.edge_map[len(self.faces) * corner + face[edge]]]
        # At a vertex: the first corner whose coordinate is not zero.
        vertex = np.flatnonzero(kind == 2)
        if len(vertex):
            corner = np.argmax(~on_zero[vertex], axis=1)
            normals[vertex] = self.vertex_normals[self.faces[face[vertex], corner]]
        side = np.where(((points - closest) * normals).sum(axis=1) >= 0, 1.0, -1.0)
        # A zero-area face has no barycentric coordinates: libigl's own test decides there.
        degenerate = np.flatnonzero(~np.isfinite(bary).all(axis=1))
        if len(degenerate):
            exact, _, _, _ = igl.signed_distance(points[degenerate], self.vertices, self.faces,
                                                 _PSEUDONORMAL)
            side[degenerate] = np.where(exact >= 0, 1.0, -1.0)
        distance = side * np.sqrt(squared)
        far = ~(np.abs(distance) <= bound)
        distance[far] = np.nan
        closest[far] = np.nan
        return distance, closest


def _cells_meeting_surface(mesh: TriangleMesh, volume: Volume,
                           pairs_per_chunk: int = 4_000_000) -> np.ndarray:
    """(NX, NY, NZ) bool: every voxel whose cell (cube) the surface may pass through.

    A voxel is kept when its cell overlaps a face's bounding box and the face's
    plane (two of the separating-axis tests for triangle and box), a superset of
    the cells the surface really meets; large faces are handled like small ones.
    """
    shape = np.array(volume.shape)
    half = 0.5 * volume.spacing
    corners = mesh.vertices[mesh.faces]                                   # (F, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    reach = half * np.abs(normals).sum(axis=1) * (1 + 1e-9) + 1e-15      # box-plane overlap radius
    eps = 1e-9
    first = np.clip(np.ceil(volume.to_index(corners.min(axis=1)) - 0.5 - eps), 0, shape - 1).astype(np.int64)
    last = np.clip(np.floor(volume.to_index(corners.max(axis=1)) + 0.5 + eps), 0, shape - 1).astype(np.int64)
    extent = last - first + 1                                             # (F, 3) cells per axis
    count = extent.prod(axis=1)
    cells = np.zeros(volume.shape, dtype=bool)
    # Faces in chunks of a few million (face, cell) pairs, however big the faces.
    total = np.cumsum(count)
    start = 0
    while start < len(count):
        done = total[start - 1] if start else 0
        end = max(start + 1, int(np.searchsorted(total, done + pairs_per_chunk, side="right")))
        faces = np.arange(start, end)
        face = np.repeat(faces, count[faces])
        offset = np.arange(len(face)) - np.repeat(total[faces] - count[faces] - done, count[faces])
        ez, eyz = extent[face, 2], extent[face, 1] * extent[face, 2]
        index = first[face] + np.stack([offset // eyz, (offset % eyz) // ez, offset % ez], axis=1)
        centre = volume.origin + volume.spacing * index
        side = np.einsum("ij,ij->i", normals[face], centre - corners[face, 0])
        hit = np.abs(side) <= reach[face]
        cells[index[hit, 0], index[hit, 1], index[hit, 2]] = True
        start = end
    return cells


def _nearest_feature_squared_distance(feature_id, closest, volume: Volume, refine_within: float):
    """Squared distance from each voxel centre to a nearby surface point.

    Every voxel takes the closest surface point of its nearest band voxel. Within
    ``refine_within`` of the surface it also tries those of its six neighbours'
    nearest band voxels and keeps the best (one jump-flooding pass), which repairs
    most of the error of choosing the band voxel by its centre alone.

    Parameters
    ----------
    feature_id : (NX, NY, NZ) int32
        Index into ``closest`` of each voxel's nearest band voxel.
    closest : (B, 3) float64, metres
        Closest surface point of each band voxel.
    volume : Volume
        The grid (its values are not used).
    refine_within : float, metres

    Returns
    -------
    (NX, NY, NZ) float32, square metres
    """
    shape = volume.shape
    surface = np.asarray(closest, dtype=np.float32)
    axes = [(volume.origin[a] + volume.spacing * np.arange(shape[a])).astype(np.float32) for a in range(3)]
    grid = [axes[0][:, None, None], axes[1][None, :, None], axes[2][None, None, :]]
    squared = sum((np.take(np.ascontiguousarray(surface[:, k]), feature_id) - grid[k]) ** 2 for k in range(3))

    near = np.flatnonzero(squared < np.float32(refine_within ** 2))
    index = np.unravel_index(near, shape)
    centres = np.stack([axes[k][index[k]] for k in range(3)], axis=1)
    best = squared.flat[near]
    strides = np.array(feature_id.strides) // feature_id.itemsize
    for axis in range(3):
        for step in (-1, 1):
            inside = (index[axis] + step >= 0) & (index[axis] + step < shape[axis])
            neighbour = np.where(inside, near + step * strides[axis], near)
            candidate = surface[feature_id.flat[neighbour]] - centres
            np.minimum(best, np.einsum("ij,ij->i", candidate, candidate), out=best)
    squared.flat[near] = best
    return squared


def signed_distance_volume(mesh: TriangleMesh, spacing: float, margin: float) -> Volume:
    """The signed distance to a closed mesh on a grid around it.

    Voxels whose cells the surface passes through (the band) get exact distances
    (libigl). The others take the distance to the closest surface point of their
    nearest band voxel (a Euclidean feature transform, refined from their
    neighbours' choices near the surface) and the sign of the connected region
    they lie in (one winding number per region). On the reference head at 2 mm:
    under 0.5 voxel within a centimetre of the surface, a few per cent of the
    distance further out.

    Parameters
    ----------
    mesh : TriangleMesh
        Closed, faces counter-clockwise seen from outside.
    spacing : float
        Voxel edge, metres.
    margin : float
        Space kept around the mesh's bounding box, metres.

    Returns
    -------
    Volume
        ``values`` (NX, NY, NZ) float32, metres, negative inside.
    """
    lower, upper = mesh.bounds()
    volume = Volume.around(lower - margin, upper + margin, spacing, dtype=np.float32, margin=0)
    return _fill_signed_distance(mesh, volume)


def union_signed_distance_volume(meshes, spacing: float, margin: float) -> Volume:
    """The signed distance to the union of closed meshes (a head and its body) on one grid.

    Each mesh's distance is found as :func:`signed_distance_volume` finds it, on the
    part of the grid within ``margin`` of its bounding box, and the grid keeps the least
    of them: negative inside any mesh (the meshes may overlap, as the neck of the head
    and of the body do), the distance to the nearest surface outside. A voxel farther
    than ``margin`` from a mesh's bounding box does not see that mesh: its value is then
    only known to be at least ``margin``, and voxels that see none are 1.0 (what
    :meth:`Volume.sample` gives outside the grid with ``fill=1.0``).

    Parameters
    ----------
    meshes : list of TriangleMesh
        Each closed, faces counter-clockwise seen from outside.
    spacing : float
        Voxel edge, metres.
    margin : float
        Space kept around the meshes' bounding boxes, metres.

    Returns
    -------
    Volume
        ``values`` (NX, NY, NZ) float32, metres, negative inside; covers the union of the
        meshes' bounding boxes, each grown by ``margin``.
    """
    if len(meshes) == 1:
        return signed_distance_volume(meshes[0], spacing, margin)
    bounds = [mesh.bounds() for mesh in meshes]
    # The first mesh's grid is the one signed_distance_volume gives it alone, so its
    # distances are exactly those; the union's lattice extends it to cover the others.
    first = Volume.around(bounds[0][0] - margin, bounds[0][1] + margin, spacing, dtype=np.float32, margin=0)
    lower = np.min([b[0] for b in bounds], axis=0) - margin
    upper = np.max([b[1] for b in bounds], axis=0) + margin
    before = np.ceil((first.origin - lower) / spacing - 1e-9).astype(int)
    after = np.ceil((upper - first.upper) / spacing - 1e-9).astype(int)
    origin = first.origin - spacing * before
    shape = np.array(first.shape) + before + after
    union = Volume(np.full(tuple(shape), np.float32(1.0)), origin, spacing)
    for index, (mesh, (mesh_lower, mesh_upper)) in enumerate(zip(meshes, bounds)):
        # The mesh's own box on the union's lattice, so its voxels are the union's voxels.
        if index == 0:
            start, stop = before, before + np.array(first.shape)
        else:
            start = np.clip(np.floor((mesh_lower - margin - origin) / spacing).astype(int), 0, shape)
            stop = np.clip(np.ceil((mesh_upper + margin - origin) / spacing).astype(int) + 1, 0, shape)
        part = _fill_signed_distance(mesh, Volume(np.zeros(tuple(stop - start), dtype=np.float32),
                                                  origin + spacing * start, spacing))
        block = tuple(slice(a, b) for a, b in zip(start, stop))
        np.minimum(union.values[block], part.values, out=union.values[block])
    return union


def _fill_signed_distance(mesh: TriangleMesh, volume: Volume) -> Volume:
    """Fill ``volume.values`` (any values) with the signed distance to ``mesh``; returns it."""
    spacing = volume.spacing
    shape = volume.shape

    # The band: voxels whose cells the surface may pass through, with exact distances.
    # Of two face-adjacent voxels on opposite sides of the surface, the cell of one
    # holds the crossing point, so the band separates inside from outside.
    flat = np.flatnonzero(_cells_meeting_surface(mesh, volume))
    centres = volume.origin + spacing * np.stack(np.unravel_index(flat, shape), axis=1)
    exact, near_closest = signed_distance(mesh, centres)
    band_id = np.full(shape, -1, dtype=np.int32)
    band_id.flat[flat] = np.arange(len(flat), dtype=np.int32)
    band = band_id >= 0
    regions, count = ndimage.label(~band)
    region_sign = np.ones(count + 1, dtype=np.float32)   # label 0 is the band itself
    representatives = []
    for label, box in enumerate(ndimage.find_objects(regions), start=1):
        offset = np.unravel_index(np.argmax(regions[box] == label), regions[box].shape)
        representatives.append([b.start + o for b, o in zip(box, offset)])
    centres = volume.origin + spacing * np.asarray(representatives, dtype=np.float64).reshape(-1, 3)
    winding = igl.fast_winding_number(mesh.vertices, mesh.faces, centres)
    region_sign[1:] = np.where(winding > 0.5, -1.0, 1.0)

    # Off the band: distance to the closest surface point of the nearest band voxel.
    nearest = ndimage.distance_transform_edt(~band, return_distances=False, return_indices=True)
    feature_id = np.take(band_id.ravel(), np.ravel_multi_index(tuple(nearest), shape))
    del nearest
    values = np.sqrt(_nearest_feature_squared_distance(feature_id, near_closest, volume,
                                                       refine_within=_REFINE_WITHIN_VOXELS * spacing))
    values *= region_sign[regions]
    values.flat[flat] = exact
    volume.values = values
    return volume
