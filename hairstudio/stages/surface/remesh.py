"""``remesh``: uniform remeshing and a UV atlas of G (paper Sec. 4.2.1).

pymeshlab's isotropic explicit remeshing gives evenly spaced vertices (the paper samples
them uniformly after Valette and Chassery); xatlas charts and packs the UV atlas (the paper
uses Microsoft's UVAtlas). The texels of the atlas are then rasterized once: their 3D
position and normal are what every texture stage works on.

The texture synthesis works coarse to fine over several scales (paper Fig. 4): each scale
has its own evenly spaced vertices (the patch centres, spacing halving from scale to scale)
and its own texture resolution over the same atlas (halving too). The scale just below the
finest is the atlas mesh itself, the finest its midpoint subdivision, coarser ones are
remeshed from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pymeshlab
import xatlas
from numba import njit, prange

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import rasterize_uv
from hairstudio.render.mesh_render import nearest_valid_texels


@dataclass(frozen=True)
class RemeshParams:
    """Parameters of ``remesh``.

    Attributes
    ----------
    edge_length : float, default: 0.004
        Target edge length, metres.
    iterations : int, default: 4
        Remeshing iterations.
    texture_size : int, default: 2048
        Texels along each side of the finest texture (paper: 2048).
    scales : int, default: 4
        Scales of the texture synthesis (paper: 4); vertex spacing and texture size halve
        from one to the next.
    finest_spacing : float, default: 0.00175
        Distance between the patch centres of the finest scale, metres.
    """

    edge_length: float = 0.0035
    iterations: int = 4
    texture_size: int = 2048
    scales: int = 4
    finest_spacing: float = 0.00175


class TexelGrid:
    """What a square texture over the atlas knows from its ``face_id`` (S, S) int32."""

    face_id: np.ndarray

    @property
    def texture_size(self) -> int:
        return self.face_id.shape[0]

    @property
    def valid(self) -> np.ndarray:
        """(S, S) bool texels inside a chart."""
        return self.face_id >= 0


@dataclass(eq=False)
class SurfaceLevel(TexelGrid):
    """One scale of the texture synthesis: patch centres and a texture resolution.

    Parameters
    ----------
    vertices : (V, 3) float64, metres
        Evenly spaced patch centres on G.
    normals : (V, 3) float64
        Unit outward vertex normals.
    faces : (F, 3) int64
        Triangles over ``vertices`` (their one-rings drive the patch search).
    spacing : float, metres
        Target distance between neighbouring vertices.
    face_id : (S, S) int32
        Face of the atlas mesh under each texel at this scale's resolution, -1 outside.
    positions : (S, S, 3) float32, metres
        Texel centres at this resolution.
    texel_normals : (S, S, 3) float32
        Unit normals at the texels.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    spacing: float
    face_id: np.ndarray
    positions: np.ndarray
    texel_normals: np.ndarray


@dataclass(eq=False)
class Surface(TexelGrid):
    """The remeshed hair surface G with its atlas and texel geometry.

    Parameters
    ----------
    mesh : TriangleMesh
        With ``uv`` and ``uv_faces``.
    face_id : (S, S) int32
        Face under each texel, -1 outside the charts.
    positions : (S, S, 3) float32, metres
        Texel centres on the surface.
    normals : (S, S, 3) float32
        Unit outward normals at the texels.
    levels : list of SurfaceLevel
        The synthesis scales, coarse to fine; the last one's texels are this surface's.
    gutter : tuple of (K,) int64 arrays, optional
        Flat indices of the empty texels within :data:`GUTTER_TEXELS` of a chart and of the
        chart texel nearest each (see :meth:`fill_gutters`).
    """

    mesh: TriangleMesh
    face_id: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    levels: list = field(default_factory=list)
    gutter: tuple | None = None

    def fill_gutters(self, texture: np.ndarray) -> np.ndarray:
        """A copy of an (S, S, C) texture with the gutters around the charts filled from the
        nearest chart texel, so that filtered lookups near a chart's edge read the chart.

        Same as :func:`~hairstudio.render.dilate_texture` by :data:`GUTTER_TEXELS`, from
        indices computed once per surface.
        """
        if self.gutter is None:
            self.gutter = gutter_indices(self.valid, GUTTER_TEXELS)
        empty, nearest = self.gutter
        out = np.array(texture, copy=True)
        flat = out.reshape(-1, *out.shape[2:])
        flat[empty] = flat[nearest]
        return out


#: Texels the gutters around the atlas's charts are filled by.
GUTTER_TEXELS = 8


def gutter_indices(valid: np.ndarray, pixels: int) -> tuple[np.ndarray, np.ndarray]:
    """Empty texels within ``pixels`` of a chart and a nearest chart texel of each
    (:func:`~hairstudio.render.mesh_render.nearest_valid_texels`).

    Returns
    -------
    empty, nearest : (K,) int64
        Flat indices into the (S, S) texture.
    """
    valid = np.asarray(valid, dtype=bool)
    if valid.all() or not valid.any():
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    grow, rows, cols = nearest_valid_texels(valid, pixels)
    # Both in row-major order of the grown texels.
    return np.flatnonzero(grow), (rows * valid.shape[1] + cols).astype(np.int64)


def uniform_remesh(mesh: TriangleMesh, edge_length: float, iterations: int,
                   check_distance: bool = True) -> TriangleMesh:
    """Isotropic remeshing with pymeshlab to about ``edge_length`` (metres).

    ``check_distance`` False skips pymeshlab's check that each edit stays near the input
    surface (the vertices are still reprojected onto it): half the time, for meshes whose
    vertices only need to be evenly spread over G (the coarse scales' patch centres).
    """
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(mesh.vertices, mesh.faces))
    mesh_set.meshing_remove_duplicate_vertices()
    # Every parameter is given: pymeshlab keeps a filter's last values for the next call in
    # the process, so a left-out one would depend on what ran before (pymeshlab's defaults).
    mesh_set.meshing_isotropic_explicit_remeshing(
        iterations=iterations, adaptive=False, selectedonly=False,
        targetlen=pymeshlab.PureValue(edge_length), featuredeg=30.0,
        checksurfdist=bool(check_distance), maxsurfdist=pymeshlab.PercentageValue(1.0),
        splitflag=True, collapseflag=True, swapflag=True, smoothflag=True, reprojectflag=True)
    # Remeshing can leave specks; a hair surface is a few large pieces.
    mesh_set.meshing_remove_connected_component_by_diameter(
        mincomponentdiag=pymeshlab.PureValue(6 * edge_length), removeunref=True)
    result = mesh_set.current_mesh()
    return TriangleMesh(result.vertex_matrix(), result.face_matrix())


def midpoint_subdivision(mesh: TriangleMesh) -> TriangleMesh:
    """Split every triangle into four at its edge midpoints (halves the edge length)."""
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(mesh.vertices, mesh.faces))
    mesh_set.meshing_surface_subdivision_midpoint(iterations=1,
                                                  threshold=pymeshlab.PercentageValue(0),
                                                  selected=False)
    result = mesh_set.current_mesh()
    return TriangleMesh(result.vertex_matrix(), result.face_matrix())


def patch_centres(welded: TriangleMesh, edge_length: float, spacing: float,
                  iterations: int, finer: TriangleMesh | None = None) -> TriangleMesh:
    """Evenly spaced vertices at ``spacing`` (metres) from the remeshed G (edge ``edge_length``).

    Reuses the mesh itself or its midpoint subdivision when the spacing matches, which is
    much faster than remeshing finely. A coarser spacing is remeshed from ``finer`` (the
    next finer scale's patch mesh, at least as fine as ``welded``; default ``welded``):
    a mesh a quarter the size remeshes about four times faster.
    """
    if np.isclose(spacing, edge_length, rtol=0.05):
        return welded
    if np.isclose(spacing, edge_length / 2, rtol=0.05):
        return midpoint_subdivision(welded)
    source = welded if finer is None or spacing < edge_length else finer
    return uniform_remesh(source, spacing, iterations, check_distance=False)


@njit(cache=True, parallel=True)
def _interpolate_texels(face_id, bary, faces, vertices, vertex_normals, positions, normals):
    """Per texel, the barycentric mix of its face's corner positions and unit normals.

    The same sums, in the same order and precision, as
    :func:`~hairstudio.render.texel_positions` and :func:`~hairstudio.render.texel_normals`
    (numpy's take 1.4 s over the 2048 texture's 4 M texels; this a few hundredths).
    """
    size = face_id.shape[0]
    for r in prange(size):
        for c in range(face_id.shape[1]):
            f = face_id[r, c]
            if f < 0:
                continue
            p0 = p1 = p2 = 0.0
            n0 = n1 = n2 = 0.0
            for k in range(3):
                w = np.float64(bary[r, c, k])
                v = faces[f, k]
                p0 += w * vertices[v, 0]
                p1 += w * vertices[v, 1]
                p2 += w * vertices[v, 2]
                n0 += w * vertex_normals[v, 0]
                n1 += w * vertex_normals[v, 1]
                n2 += w * vertex_normals[v, 2]
            positions[r, c, 0] = p0
            positions[r, c, 1] = p1
            positions[r, c, 2] = p2
            length = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            if length > 1e-12:
                normals[r, c, 0] = n0 / length
                normals[r, c, 1] = n1 / length
                normals[r, c, 2] = n2 / length


def texel_geometry(atlas_mesh: TriangleMesh, texture_size: int):
    """Face ids, positions and normals of the atlas's texels at one resolution.

    Returns
    -------
    face_id : (S, S) int32
        Face under each texel, -1 outside the charts.
    positions : (S, S, 3) float32, metres
        Texel centres on the surface (0 outside the charts).
    normals : (S, S, 3) float32
        Unit interpolated vertex normals (0 outside the charts).
    """
    face_id, barycentric = rasterize_uv(atlas_mesh, texture_size)
    positions = np.zeros(face_id.shape + (3,), np.float32)
    normals = np.zeros(face_id.shape + (3,), np.float32)
    _interpolate_texels(face_id, barycentric, np.ascontiguousarray(atlas_mesh.faces, np.int64),
                        np.ascontiguousarray(atlas_mesh.vertices, np.float64),
                        np.ascontiguousarray(atlas_mesh.vertex_normals(), np.float64),
                        positions, normals)
    return face_id, positions, normals


def uv_atlas(mesh: TriangleMesh, texture_size: int, max_chart_area: float = 0.004) -> TriangleMesh:
    """Chart and pack ``mesh`` with xatlas; vertices are split at seams.

    Parameters
    ----------
    mesh : TriangleMesh
    texture_size : int
        Texels along the texture's side.
    max_chart_area : float, default: 0.004
        Largest chart, square metres.
    """
    atlas = xatlas.Atlas()
    atlas.add_mesh(mesh.vertices.astype(np.float32), mesh.faces.astype(np.uint32))
    charts = xatlas.ChartOptions()
    # Capping the chart area keeps charting fast (8 s -> 1.5 s on the sample at full)
    # at a small cost in atlas utilisation (0.79 -> 0.61).
    charts.max_chart_area = max_chart_area
    pack = xatlas.PackOptions()
    pack.resolution = texture_size
    pack.padding = 2
    pack.bilinear = True
    atlas.generate(chart_options=charts, pack_options=pack)
    vertex_map, faces, uv = atlas[0]
    return TriangleMesh(mesh.vertices[vertex_map.astype(np.int64)], faces, uv=uv, uv_faces=faces)


class Remesh(Stage):
    """Uniform remeshing and UV atlas of G."""

    name, version = "remesh", 5
    inputs = ("clipped",)
    Params = RemeshParams

    def run(self, inputs, params: RemeshParams):
        if params.scales < 1:
            raise ValueError("remesh needs at least one scale")
        yield Progress(0.0, "remeshing")
        welded = uniform_remesh(inputs["clipped"], params.edge_length, params.iterations)
        yield Progress(0.3, f"UV atlas of {welded.n_faces} faces")
        atlas_mesh = uv_atlas(welded, params.texture_size)
        # Finest to coarsest: each coarser scale is remeshed from the one before it.
        patch_meshes, finer = {}, None
        for k in reversed(range(params.scales)):
            spacing = params.finest_spacing * 2.0 ** (params.scales - 1 - k)
            yield Progress(0.5 + 0.25 * (params.scales - 1 - k) / params.scales,
                           f"patch centres of scale {k + 1}: {1000 * spacing:.1f} mm")
            patch_meshes[k] = patch_centres(welded, params.edge_length, spacing,
                                            params.iterations, finer)
            if spacing >= 0.95 * params.edge_length:
                finer = patch_meshes[k]
        levels = []
        for k in range(params.scales):
            spacing = params.finest_spacing * 2.0 ** (params.scales - 1 - k)
            yield Progress(0.75 + 0.25 * k / params.scales, f"scale {k + 1}: {1000 * spacing:.1f} mm")
            patch_mesh = patch_meshes[k]
            size = max(8, params.texture_size >> (params.scales - 1 - k))
            levels.append(SurfaceLevel(patch_mesh.vertices, patch_mesh.vertex_normals(),
                                       patch_mesh.faces, spacing,
                                       *texel_geometry(atlas_mesh, size)))
        finest = levels[-1]
        yield Progress(0.98, "gutters of the atlas")
        return Surface(atlas_mesh, finest.face_id, finest.positions, finest.texel_normals, levels,
                       gutter_indices(finest.valid, GUTTER_TEXELS))
