"""Triangle meshes: depth, masks, face ids, shading, voxelization and UV rasterization.

Coverage follows :mod:`hairstudio.render.raster`: a pixel (or voxel column, or texel) is
covered when its centre is inside a projected triangle, with one tie rule for centres on
edges, so meshes leave no cracks and coverage does not depend on winding.

Colours are sRGB triples of 0-255 values; shading is done in linear light.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.render import raster, shading

#: Default colour of :func:`render_mesh_shaded`, sRGB 0-255.
MESH_GREY = (200, 200, 200)


@dataclass
class MeshRaster:
    """The nearest face under each pixel.

    Attributes
    ----------
    depth : (H, W) float64
        Camera depth of the nearest surface, metres; +inf where empty.
    face_id : (H, W) int32
        Nearest face, -1 where empty.
    bary : (H, W, 3) float32
        Barycentric weights of the face's corners (``faces`` order); 0 where empty.
    """

    depth: np.ndarray
    face_id: np.ndarray
    bary: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        """(H, W) bool pixels with a face."""
        return self.face_id >= 0


def _rasterize(xy, z, faces, height: int, width: int) -> MeshRaster:
    fixed, valid = raster.to_fixed(xy)
    z = np.ascontiguousarray(z, dtype=np.float64)
    valid &= np.isfinite(z)
    depth = np.full((height, width), np.inf)
    face_id = np.full((height, width), -1, np.int32)
    bary = np.zeros((height, width, 3), np.float32)
    raster.rasterize_triangles(fixed, valid, z, np.ascontiguousarray(faces, dtype=np.int64),
                               depth, face_id, bary)
    return MeshRaster(depth, face_id, bary)


def rasterize_mesh(mesh: TriangleMesh, camera: Camera) -> MeshRaster:
    """Z-buffer a mesh into a camera's image.

    Parameters
    ----------
    mesh : TriangleMesh
    camera : Camera

    Returns
    -------
    MeshRaster
        Depth, face id and barycentric weights, ``(camera.height, camera.width)``.
    """
    xy, z = raster.project_points(mesh.vertices, camera.P, camera.direction)
    return _rasterize(xy, z, mesh.faces, camera.height, camera.width)


def render_mesh_depth(mesh: TriangleMesh, camera: Camera) -> np.ndarray:
    """(H, W) float32 camera depth of the nearest surface, metres; +inf where empty."""
    return rasterize_mesh(mesh, camera).depth.astype(np.float32)


def render_mesh_mask(mesh: TriangleMesh, camera: Camera) -> np.ndarray:
    """(H, W) bool pixels whose centre lies inside a projected triangle: the pixels
    :func:`rasterize_mesh` covers, without the depths and corners (several times faster)."""
    xy, z = raster.project_points(mesh.vertices, camera.P, camera.direction)
    fixed, valid = raster.to_fixed(xy)
    valid &= np.isfinite(z)
    covered = np.zeros((camera.height, camera.width), bool)
    raster.cover_triangles(fixed, valid, np.ascontiguousarray(mesh.faces, dtype=np.int64), covered)
    return covered


def render_mesh_face_ids(mesh: TriangleMesh, camera: Camera) -> np.ndarray:
    """(H, W) int32 nearest face under each pixel, -1 where empty."""
    return rasterize_mesh(mesh, camera).face_id


def default_light(camera: Camera) -> np.ndarray:
    """(3,) float64 unit vector toward a key light above and left of the camera."""
    light = -camera.direction + 0.6 * camera.up - 0.35 * camera.right
    return light / np.linalg.norm(light)


#: :func:`srgb_to_linear` of every 8-bit value (the same float32 arithmetic).
SRGB_TO_LINEAR_TABLE = (np.arange(256, dtype=np.float32) / 255.0) ** 2.2


def srgb_to_linear(color) -> np.ndarray:
    """sRGB 0-255 values to linear light in [0, 1] (float32, same shape).

    8-bit input is looked up in a table (a power per value costs about 0.05 s per million
    colours; the previews convert the 2.7 million vertex colours at ``full`` once per view).
    """
    color = np.asarray(color)
    if color.dtype == np.uint8:
        return SRGB_TO_LINEAR_TABLE[color]
    return (color.astype(np.float32) / 255.0) ** 2.2


def linear_to_srgb(linear) -> np.ndarray:
    """Linear light in [0, 1] to sRGB uint8 (values outside are clipped)."""
    encoded = np.clip(np.asarray(linear, dtype=np.float32), 0.0, 1.0) ** (1.0 / 2.2)
    return np.round(encoded * 255.0).astype(np.uint8)


def shade_mesh_linear(mesh: TriangleMesh, camera: Camera, color=MESH_GREY, light_dir=None,
                      ambient: float = 0.25,
                      frame: MeshRaster | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lambert + ambient shading of a mesh in linear light.

    Parameters
    ----------
    mesh : TriangleMesh
    camera : Camera
    color : (3,) sRGB 0-255
    light_dir : (3,) float, optional
        World vector from the surface toward the light; default :func:`default_light`.
    ambient : float
        Fraction of the colour lit regardless of the light.
    frame : MeshRaster, optional
        ``mesh`` already rasterized in this camera (:func:`rasterize_mesh`).

    Returns
    -------
    linear : (H, W, 3) float32
        Shaded colour in linear light, 0 where empty.
    depth : (H, W) float64
        Camera depth, metres; +inf where empty.
    """
    if frame is None:
        frame = rasterize_mesh(mesh, camera)
    light = default_light(camera) if light_dir is None else np.asarray(light_dir, np.float64)
    light = light / np.linalg.norm(light)
    linear = np.zeros((camera.height, camera.width, 3), np.float32)
    if mesh.n_faces:
        shading.shade_lambert(frame.face_id, frame.bary, mesh.faces, mesh.vertex_normals(),
                              camera.direction, light, srgb_to_linear(color), float(ambient),
                              linear)
    return linear, frame.depth


def render_mesh_shaded(mesh: TriangleMesh, camera: Camera, color=MESH_GREY, light_dir=None,
                       ambient: float = 0.25) -> np.ndarray:
    """(H, W, 3) uint8 sRGB Lambert + ambient shaded mesh on black.

    Parameters are those of :func:`shade_mesh_linear`.
    """
    linear, _ = shade_mesh_linear(mesh, camera, color, light_dir, ambient)
    return linear_to_srgb(linear)


def composite_mesh_shaded(image, depth, mesh: TriangleMesh, camera: Camera, color=MESH_GREY,
                          light_dir=None, ambient: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Draw a shaded mesh over an image where it is nearer than the image's depth.

    Parameters
    ----------
    image : (H, W, 3) uint8 sRGB
    depth : (H, W) float, metres
        Depth of what ``image`` shows (+inf for background).
    mesh, camera, color, light_dir, ambient
        As for :func:`shade_mesh_linear`.

    Returns
    -------
    image : (H, W, 3) uint8
        A new image.
    depth : (H, W) float32
        The nearer of both depths.
    """
    linear, mesh_depth = shade_mesh_linear(mesh, camera, color, light_dir, ambient)
    nearer = mesh_depth < np.asarray(depth)
    out = np.array(image, dtype=np.uint8, copy=True)
    out[nearer] = linear_to_srgb(linear[nearer])
    return out, np.where(nearer, mesh_depth, depth).astype(np.float32)


def render_mesh_textured(mesh: TriangleMesh, camera: Camera, texture: np.ndarray,
                         background=(0, 0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """A mesh with a texture over its UV atlas, unlit, seen by a camera.

    Parameters
    ----------
    mesh : TriangleMesh
        With ``uv`` and ``uv_faces`` (row 0 of the texture at ``v = 1``, as
        :func:`rasterize_uv`).
    camera : Camera
    texture : (S, S, 3) uint8
        Nearest-texel lookups.
    background : sRGB triple

    Returns
    -------
    image : (H, W, 3) uint8
    depth : (H, W) float32, metres (+inf where empty)
    """
    if mesh.uv is None or mesh.uv_faces is None:
        raise ValueError("render_mesh_textured needs a mesh with uv and uv_faces")
    raster = rasterize_mesh(mesh, camera)
    image = np.empty((camera.height, camera.width, 3), np.uint8)
    image[:] = np.asarray(background, dtype=np.uint8)
    covered = raster.covered
    corners = mesh.uv_faces[raster.face_id[covered]]
    uv = np.einsum("nk,nkc->nc", raster.bary[covered].astype(np.float64),
                   mesh.uv[corners].astype(np.float64))
    size = texture.shape[0]
    cols = np.clip((uv[:, 0] * size).astype(np.int64), 0, size - 1)
    rows = np.clip(((1.0 - uv[:, 1]) * size).astype(np.int64), 0, size - 1)
    image[covered] = texture[rows, cols]
    return image, raster.depth.astype(np.float32)


def voxelize_mesh(mesh: TriangleMesh, origin, spacing: float, shape) -> np.ndarray:
    """Voxel centres inside a closed mesh, by ray parity along +z.

    Triangles are rasterized onto the (x, y) grid of voxel columns; each column's crossing
    depths are sorted and the voxels between successive pairs are filled.  Exact for
    watertight meshes (shared edges are crossed once); for an open mesh an unpaired last
    crossing of a column is ignored.

    Parameters
    ----------
    mesh : TriangleMesh
    origin : (3,) float, metres
        Centre of voxel ``(0, 0, 0)`` (the :class:`~hairstudio.core.volume.Volume` convention).
    spacing : float
        Voxel edge, metres.
    shape : (3,) int
        ``(NX, NY, NZ)``.

    Returns
    -------
    (NX, NY, NZ) bool
    """
    nx, ny, nz = (int(n) for n in shape)
    grid = (mesh.vertices - np.asarray(origin, dtype=np.float64).reshape(3)) / float(spacing)
    # Image columns run along voxel j and rows along voxel i, so pixel p = i * NY + j.
    fixed, valid = raster.to_fixed(grid[:, [1, 0]])
    depth = np.ascontiguousarray(grid[:, 2])
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    raster.triangle_crossings(fixed, valid, depth, faces, nx, ny, start, np.zeros(0))
    np.cumsum(start, out=start)
    crossings = np.empty(start[-1])
    if len(crossings):
        raster.triangle_crossings(fixed, valid, depth, faces, nx, ny, start, crossings)
    inside = np.zeros((nx, ny, nz), dtype=bool)
    raster.fill_between_crossings(start, crossings, inside)
    return inside


def rasterize_uv(mesh: TriangleMesh, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Rasterize a mesh's UV atlas into a square texture.

    Texel ``(row r, column c)`` has its centre at ``uv = ((c + 0.5) / S, 1 - (r + 0.5) / S)``
    (``v`` up, so row 0 is the top of the texture, like an image).  Where charts overlap the
    lower face index wins.

    Parameters
    ----------
    mesh : TriangleMesh
        With ``uv`` and ``uv_faces``.
    size : int
        ``S``, texels per side.

    Returns
    -------
    face_id : (S, S) int32
        Face of each texel, -1 outside every chart.
    bary : (S, S, 3) float32
        Barycentric weights of the face's corners; 0 outside the charts.
    """
    if mesh.uv is None or mesh.uv_faces is None:
        raise ValueError("rasterize_uv needs a mesh with uv and uv_faces")
    size = int(size)
    uv = mesh.uv.astype(np.float64)
    texel_xy = np.stack([uv[:, 0] * size - 0.5, (1.0 - uv[:, 1]) * size - 0.5], axis=1)
    frame = _rasterize(texel_xy, np.zeros(len(uv)), mesh.uv_faces, size, size)
    return frame.face_id, frame.bary


def _interpolate(values, faces, face_id, bary) -> np.ndarray:
    out = np.zeros(face_id.shape + (values.shape[1],), np.float64)
    covered = face_id >= 0
    corners = faces[face_id[covered]]
    out[covered] = np.einsum("nk,nkc->nc", bary[covered].astype(np.float64), values[corners])
    return out


def texel_positions(mesh: TriangleMesh, face_id, bary) -> np.ndarray:
    """(S, S, 3) float32 world position of each texel, metres; 0 outside the charts.

    ``face_id`` and ``bary`` come from :func:`rasterize_uv`.
    """
    return _interpolate(mesh.vertices, mesh.faces, face_id, bary).astype(np.float32)


def texel_normals(mesh: TriangleMesh, face_id, bary) -> np.ndarray:
    """(S, S, 3) float32 unit interpolated vertex normal of each texel; 0 outside the charts."""
    normals = _interpolate(mesh.vertex_normals(), mesh.faces, face_id, bary)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    return np.where(length > 1e-12, normals / np.maximum(length, 1e-12), 0.0).astype(np.float32)


def nearest_valid_texels(valid: np.ndarray, pixels: float):
    """Empty texels near a valid one, and a nearest valid texel of each.

    OpenCV's labelled distance transform (a 5 x 5 chamfer mask; its texel is the exact
    nearest for about 94 % of the texels, else one a fraction of a texel farther) and the
    exact distance to that texel: about 5 times as fast as SciPy's exact transform on a
    2048 texture (0.15 s against 0.7 s).

    Parameters
    ----------
    valid : (S, S) bool, with at least one true
    pixels : float
        Largest Euclidean distance to the texel found, texels.

    Returns
    -------
    grow : (S, S) bool
        The empty texels whose texel found is within ``pixels``: those within ``pixels``
        of a valid texel but for a few right at the limit (99.5 % of them on an atlas).
    rows, cols : (K,) int64
        The nearest valid texel of each ``grow`` texel (row-major order).
    """
    valid = np.asarray(valid, dtype=bool)
    if not valid.any():
        raise ValueError("nearest_valid_texels needs at least one valid texel")
    empty = np.ascontiguousarray(~valid, dtype=np.uint8)
    _, labels = cv2.distanceTransformWithLabels(empty, cv2.DIST_L2, cv2.DIST_MASK_5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    # Label k is the k-th valid (zero) texel in row-major order.
    valid_rows, valid_cols = np.nonzero(~empty.astype(bool))
    r, c = np.nonzero(empty)
    nearest = labels[r, c].astype(np.int64) - 1
    rows, cols = valid_rows[nearest], valid_cols[nearest]
    near = (rows - r) ** 2 + (cols - c) ** 2 <= pixels * pixels
    grow = np.zeros(valid.shape, bool)
    grow[r[near], c[near]] = True
    return grow, rows[near], cols[near]


def dilate_texture(texture, valid, pixels: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Grow chart borders outward, copying a nearest valid texel
    (:func:`nearest_valid_texels`).

    Bilinear or mipmapped lookups near a chart's edge then read chart colours instead of the
    empty gutter, which hides seams.

    Parameters
    ----------
    texture : (S, S) or (S, S, C) array
    valid : (S, S) bool
        Texels that hold data (e.g. ``face_id >= 0``).
    pixels : int
        Texels to grow by (Euclidean distance).

    Returns
    -------
    texture : same shape and dtype
        A new texture.
    valid : (S, S) bool
        The grown set of valid texels.
    """
    texture = np.array(texture, copy=True)
    valid = np.asarray(valid, dtype=bool)
    if valid.all() or not valid.any():
        return texture, valid.copy()
    grow, rows, cols = nearest_valid_texels(valid, pixels)
    texture[grow] = texture[rows, cols]
    return texture, valid | grow
