"""The photos as sources of one scale: what each pixel sees, and the region S.

For photo ``I_i`` the source region S is the set of texels that (1) project into the hair
mask with nothing in front (neither G nor the head) and (2) face the camera within
``max_angle`` (Sec. 4.3, theta = pi/4). A source patch is read from the photo around a pixel
``g``: its pixels follow the tangent plane of the surface point ``q`` seen at ``g``, so each
pixel stores the image-space images of that point's tangent, bitangent and normal (the
"frame map"). Pixels whose surface point lies in S are the valid patch centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import drain
from hairstudio.render import rasterize_mesh
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.surface.synthesis.flow import turned_frame_map, turned_frames
from hairstudio.stages.surface.synthesis.frames import tangent_frames
from hairstudio.stages.surface.synthesis.patchmatch import sample_rgb_image


@dataclass(eq=False)
class SourceStack:
    """All photos of one scale, stacked for the numba kernels (padded to the largest size).

    Parameters
    ----------
    names : list of str
    images : (n, H, W, 3) float32
        Photos, low-passed to the scale's texel size.
    frame_maps : (n, H, W, 6) float32
        Per pixel, the image-space tangent, bitangent and normal (pixels per metre, two
        components each) of the surface point seen there.
    valid : (n, H, W) bool
        Pixels whose surface point is in S (valid patch centres).
    sizes : (n, 2) int64
        ``(height, width)`` of each photo.
    valid_pixels : list of (K, 2) int64
        ``(u, v)`` of the valid pixels, for random initialisation.
    texel_in_source : (n, T) bool
        Texels in each photo's S.
    texel_seen : (n, T) bool
        Texels visible in the mask of each photo (at any angle facing it).
    texel_facing : (n, T) float32
        ``normal . (-view direction)`` of each texel.
    texel_photo : (n, T, 3) float32
        Each photo's colour at each texel (meaningful where seen).
    projection : (n, T, 2) float32
        Each texel's pixel ``(u, v)`` in each photo.
    """

    names: list
    images: np.ndarray
    frame_maps: np.ndarray
    valid: np.ndarray
    sizes: np.ndarray
    valid_pixels: list
    texel_in_source: np.ndarray
    texel_seen: np.ndarray
    texel_facing: np.ndarray
    texel_photo: np.ndarray
    projection: np.ndarray

    @property
    def n_views(self) -> int:
        return len(self.names)


def blurred_photo(image: np.ndarray, pixels_per_texel: float) -> np.ndarray:
    """(H, W, 3) float32 photo low-passed to the texture's resolution (sigma = half a texel)."""
    image = np.asarray(image, dtype=np.float32)
    sigma = 0.5 * pixels_per_texel
    if sigma < 0.6:
        return np.ascontiguousarray(image)
    return cv2.GaussianBlur(image, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def frame_map(surface_mesh: TriangleMesh, camera, tensors: np.ndarray | None = None,
              raster=None, frames: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the surface shows in each pixel of a camera.

    Parameters
    ----------
    surface_mesh : TriangleMesh
    camera : Camera
    tensors : (V, 6) float, optional
        Per vertex, a hair-flow tensor (:func:`~.flow.flow_tensors`): the frames are the
        paper's turned to follow it (:func:`~.flow.turned_frames`); None: the paper's.
    raster : MeshRaster, optional
        ``rasterize_mesh(surface_mesh, camera)``, when already made.
    frames : bool, default: True
        False: leave the frame map zero (when :func:`turn_frames` replaces it anyway).

    Returns
    -------
    frames : (H, W, 6) float32
        Image-space tangent, bitangent, normal of the front-most surface point, pixels per
        metre; zero where the surface is absent (everywhere without ``frames``).
    facing : (H, W) float32
        ``normal . (-view direction)`` there (0 where absent).
    depth : (H, W) float64
        Its depth, metres (+inf where absent).
    """
    if raster is None:
        raster = rasterize_mesh(surface_mesh, camera)
    covered = raster.face_id >= 0
    corners = surface_mesh.faces[raster.face_id[covered]]
    bary = raster.bary[covered].astype(np.float64)
    normals = np.einsum("nk,nkc->nc", bary, surface_mesh.vertex_normals()[corners])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    out = np.zeros(covered.shape + (6,), np.float32)
    if frames:
        if tensors is None:
            world_frames = tangent_frames(normals)
        else:
            world_frames = turned_frames(normals, np.einsum("nk,nkc->nc", bary, tensors[corners]))
        linear = camera.P[:, :3]
        out[covered] = np.einsum("pc,nkc->nkp", linear, world_frames).reshape(-1, 6)
    facing = np.zeros(covered.shape, np.float32)
    facing[covered] = -(normals @ camera.direction)
    return out, facing, raster.depth


@dataclass(eq=False)
class ViewGeometry:
    """What one camera sees of G and of the head (shared by all scales).

    Parameters
    ----------
    frames : (H, W, 6) float32
        See :func:`frame_map`.
    facing : (H, W) float32
    depth : (H, W) float64, metres
        Depth of G (+inf where absent).
    head_depth : (H, W) float32, metres
    raster : MeshRaster, optional
        G's raster in the camera (to turn the frames later, :func:`turn_frames`).
    """

    frames: np.ndarray
    facing: np.ndarray
    depth: np.ndarray
    head_depth: np.ndarray
    raster: object = None


def view_geometry(surface_mesh: TriangleMesh, head, camera, frames: bool = True) -> ViewGeometry:
    """:class:`ViewGeometry` of G (finely meshed, outward normals) and the head in a camera.

    ``frames`` False leaves the frame map zero, for a caller that turns it to the hair flow
    (:func:`turn_frames` rewrites every pixel G covers): the paper's frames of a
    full-size photo cost about 0.15 s per view.
    """
    raster = rasterize_mesh(surface_mesh, camera)
    frames, facing, depth = frame_map(surface_mesh, camera, raster=raster, frames=frames)
    return ViewGeometry(frames, facing, depth, occluder_depth(head, camera), raster)


def turn_frames(geometry: ViewGeometry, surface_mesh: TriangleMesh, camera,
                tensors: np.ndarray) -> ViewGeometry:
    """The same view with its frame map turned to follow per-vertex flow tensors (V, 6).

    The same frames as ``frame_map(surface_mesh, camera, tensors)``, made in one numba pass
    (:func:`~.flow.turned_frame_map`).
    """
    raster = geometry.raster
    frames = geometry.frames.copy()
    turned_frame_map(raster.face_id, raster.bary, np.asarray(surface_mesh.faces, np.int64),
                     np.ascontiguousarray(surface_mesh.vertex_normals(), np.float64),
                     np.ascontiguousarray(tensors, np.float64),
                     np.ascontiguousarray(camera.P[:, :3]), frames)
    return ViewGeometry(frames, geometry.facing, geometry.depth, geometry.head_depth, raster)


@numba.njit(cache=True, parallel=True)
def _texels_in_view(texel_xyz, texel_normal, P, direction, front_depth, hair_mask, image,
                    min_facing, depth_tolerance, seen, in_source, facing, photo, projection):
    """Per texel: its pixel, whether the view sees it in the mask (and in S), its colour."""
    height, width = hair_mask.shape
    for t in numba.prange(texel_xyz.shape[0]):
        x, y, z = texel_xyz[t, 0], texel_xyz[t, 1], texel_xyz[t, 2]
        u = P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3]
        v = P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3]
        projection[t, 0] = u
        projection[t, 1] = v
        f = -(texel_normal[t, 0] * direction[0] + texel_normal[t, 1] * direction[1]
              + texel_normal[t, 2] * direction[2])
        facing[t] = f
        iu = int(np.floor(u + 0.5))
        iv = int(np.floor(v + 0.5))
        visible = False
        if 0 <= iu < width and 0 <= iv < height and f > 0.05 and hair_mask[iv, iu]:
            depth = direction[0] * x + direction[1] * y + direction[2] * z
            visible = depth <= front_depth[iv, iu] + depth_tolerance
        seen[t] = visible
        in_source[t] = visible and f >= min_facing
        r, g, b = sample_rgb_image(image, height, width, u, v)
        photo[t, 0] = r
        photo[t, 1] = g
        photo[t, 2] = b


@dataclass(eq=False)
class ViewStack:
    """What the photos' pixels show of G, the same at every scale (padded to the largest
    photo), for :func:`source_stack_steps`.

    Parameters
    ----------
    names : list of str
    frames : (n, H, W, 6) float32
        :attr:`ViewGeometry.frames` of each view.
    valid : (n, H, W) bool
        Pixels whose surface point is in S: G in front of the head, in the mask, facing the
        camera within ``max_angle``.
    sizes : (n, 2) int64
        ``(height, width)`` of each photo.
    valid_pixels : list of (K, 2) int64
        ``(u, v)`` of the valid pixels.
    front_depth : list of (h, w) float64
        The nearer of G and the head in each view, metres.
    """

    names: list
    frames: np.ndarray
    valid: np.ndarray
    sizes: np.ndarray
    valid_pixels: list
    front_depth: list


def view_stack(masks: dict, cameras: dict, geometry: dict, max_angle: float = np.pi / 4) -> ViewStack:
    """The :class:`ViewStack` of the views in ``masks`` (``geometry``: :func:`view_geometry`)."""
    names = list(masks)
    height = max(cameras[n].height for n in names)
    width = max(cameras[n].width for n in names)
    count = len(names)
    frames = np.zeros((count, height, width, 6), np.float32)
    valid = np.zeros((count, height, width), bool)
    sizes = np.zeros((count, 2), np.int64)
    valid_pixels, front_depth = [], []
    min_facing = np.cos(max_angle)
    for i, name in enumerate(names):
        camera, seen_here = cameras[name], geometry[name]
        h, w = camera.height, camera.width
        sizes[i] = h, w
        frames[i, :h, :w] = seen_here.frames
        front = seen_here.depth < seen_here.head_depth
        valid[i, :h, :w] = front & masks[name] & (seen_here.facing >= min_facing)
        rows, cols = np.nonzero(valid[i, :h, :w])
        valid_pixels.append(np.stack([cols, rows], axis=1).astype(np.int64))
        front_depth.append(np.minimum(seen_here.depth, seen_here.head_depth))
    return ViewStack(names, frames, valid, sizes, valid_pixels, front_depth)


def source_stack(*args, **kwargs) -> SourceStack:
    """:func:`source_stack_steps` run to its end."""
    return drain(source_stack_steps(*args, **kwargs))


def source_stack_steps(capture, masks: dict, cameras: dict, geometry: dict, texel_xyz: np.ndarray,
                       texel_normal: np.ndarray, texel_size: float,
                       max_angle: float = np.pi / 4, depth_tolerance: float = 0.003,
                       views: "ViewStack | None" = None):
    """The photos as sources at one scale; a generator that yields after each photo.

    Parameters
    ----------
    capture : Capture
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    geometry : dict of str to ViewGeometry
        From :func:`view_geometry`, per view.
    texel_xyz, texel_normal : (T, 3) float
        The scale's valid texels.
    texel_size : float, metres
        Distance between neighbouring texels; the photos are low-passed to it.
    max_angle : float, radians
        Largest angle between a source texel's normal and the direction to the camera.
    depth_tolerance : float, metres
    views : ViewStack, optional
        :func:`view_stack` of the same views and ``max_angle`` (what every scale shares);
        made here when not given.

    Returns
    -------
    SourceStack
    """
    if views is None:
        views = view_stack(masks, cameras, geometry, max_angle)
    names = views.names
    count, texels = len(names), len(texel_xyz)
    images = np.zeros(views.valid.shape + (3,), np.float32)
    in_source = np.zeros((count, texels), bool)
    seen = np.zeros((count, texels), bool)
    facing_texel = np.zeros((count, texels), np.float32)
    photo = np.zeros((count, texels, 3), np.float32)
    projection = np.zeros((count, texels, 2), np.float32)
    min_facing = np.cos(max_angle)
    texel_xyz = np.ascontiguousarray(texel_xyz, dtype=np.float64)
    texel_normal = np.ascontiguousarray(texel_normal, dtype=np.float64)
    for i, name in enumerate(names):
        camera, hair_mask = cameras[name], masks[name]
        h, w = views.sizes[i]
        blurred = blurred_photo(capture.view(name).image, texel_size * camera.pixels_per_metre)
        images[i, :h, :w] = blurred
        _texels_in_view(texel_xyz, texel_normal, camera.P, camera.direction,
                        views.front_depth[i], hair_mask, blurred, min_facing,
                        depth_tolerance, seen[i], in_source[i], facing_texel[i], photo[i],
                        projection[i])
        yield
    frames, valid, sizes, valid_pixels = views.frames, views.valid, views.sizes, views.valid_pixels
    return SourceStack(names, images, frames, valid, sizes, valid_pixels, in_source, seen,
                       facing_texel, photo, projection)
