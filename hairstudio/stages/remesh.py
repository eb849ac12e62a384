"""``remesh``: uniform remeshing and a UV atlas of G (paper Sec. 4.2.1).

pymeshlab's isotropic explicit remeshing gives evenly spaced vertices (the paper samples
them uniformly after Valette and Chassery); xatlas charts and packs the UV atlas (the paper
uses Microsoft's UVAtlas). The texels of the atlas are then rasterized once: their 3D
position and normal are what every texture stage works on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymeshlab
import xatlas

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import rasterize_uv, texel_normals, texel_positions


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
        Texels along each side of the texture (paper: 2048).
    """

    edge_length: float = 0.004
    iterations: int = 4
    texture_size: int = 2048


@dataclass(eq=False)
class Surface:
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
    """

    mesh: TriangleMesh
    face_id: np.ndarray
    positions: np.ndarray
    normals: np.ndarray

    @property
    def texture_size(self) -> int:
        return self.face_id.shape[0]

    @property
    def valid(self) -> np.ndarray:
        """(S, S) bool texels inside a chart."""
        return self.face_id >= 0


def uniform_remesh(mesh: TriangleMesh, edge_length: float, iterations: int) -> TriangleMesh:
    """Isotropic remeshing with pymeshlab to about ``edge_length`` (metres)."""
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(mesh.vertices, mesh.faces))
    mesh_set.meshing_remove_duplicate_vertices()
    mesh_set.meshing_isotropic_explicit_remeshing(iterations=iterations,
                                                  targetlen=pymeshlab.PureValue(edge_length))
    # Remeshing can leave specks; a hair surface is a few large pieces.
    mesh_set.meshing_remove_connected_component_by_diameter(
        mincomponentdiag=pymeshlab.PureValue(6 * edge_length))
    result = mesh_set.current_mesh()
    return TriangleMesh(result.vertex_matrix(), result.face_matrix())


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

    name, version = "remesh", 1
    inputs = ("clipped",)
    Params = RemeshParams

    def run(self, inputs, params: RemeshParams):
        yield Progress(0.0, "remeshing")
        mesh = uniform_remesh(inputs["clipped"], params.edge_length, params.iterations)
        yield Progress(0.4, f"UV atlas of {mesh.n_faces} faces")
        mesh = uv_atlas(mesh, params.texture_size)
        yield Progress(0.8, "rasterizing the atlas")
        face_id, barycentric = rasterize_uv(mesh, params.texture_size)
        positions = texel_positions(mesh, face_id, barycentric)
        normals = texel_normals(mesh, face_id, barycentric)
        return Surface(mesh, face_id, positions, normals)
