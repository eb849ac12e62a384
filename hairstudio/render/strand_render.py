"""Strands: masks, depth, orientation maps, hair masks and shaded previews.

Every segment is drawn as a capsule: a pixel is covered when its centre lies within
``width_px / 2`` of the projected segment (so polyline joints are round).  Depth buffers keep
the nearest segment; ties go to the lower segment index, so every output is deterministic.

Colours are sRGB triples of 0-255 values; shading is done in linear light.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.render import raster
from hairstudio.render import shading as shading_kernels
from hairstudio.render.mesh_render import (SRGB_TO_LINEAR_TABLE, MeshRaster, default_light,
                                           linear_to_srgb, shade_mesh_linear, srgb_to_linear)

#: Defaults of :func:`render_strands_shaded`, sRGB 0-255.
HAIR_BROWN = (92, 58, 36)
SKIN_TONE = (226, 180, 150)
STUDIO_GREY = (235, 235, 235)
#: Metres behind the local front of the hair at which the self-shadow saturates.
SHADOW_DEPTH = 0.02
#: Kajiya-Kay lobes: (shift, exponent, strength) of the primary and secondary highlights.
HAIR_LOBES = (-0.12, 80.0, 0.2, 0.10, 16.0, 0.25)


@dataclass
class StrandRaster:
    """The front-most strand segment under each pixel.

    Attributes
    ----------
    depth : (H, W) float32
        Camera depth, metres, linearly interpolated along the segment; +inf where empty.
    segment_id : (H, W) int32
        Row of ``segments``, -1 where empty.
    segment_t : (H, W) float32
        Position along that segment in [0, 1], 0 at its first point.
    segments : (S, 2) int64
        Point index pairs of the strands' segments (``Strands.segments()``).
    uv : (M, 2) float64
        Pixel coordinates of the strand points.
    """

    depth: np.ndarray
    segment_id: np.ndarray
    segment_t: np.ndarray
    segments: np.ndarray
    uv: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        """(H, W) bool pixels with a strand."""
        return self.segment_id >= 0


def rasterize_strands(strands: Strands, camera: Camera, width_px: float = 1.5,
                      segments: np.ndarray | None = None) -> StrandRaster:
    """Z-buffer strand segments drawn as lines ``width_px`` wide.

    Parameters
    ----------
    strands : Strands
    camera : Camera
    width_px : float
        Line width, pixels.
    segments : (S, 2) int64, optional
        ``strands.segments()``, when the caller already has it (drawing the same strands in
        several views).

    Returns
    -------
    StrandRaster
    """
    height, width = camera.height, camera.width
    segments = np.ascontiguousarray(strands.segments() if segments is None else segments,
                                    dtype=np.int64)
    depth = np.full((height, width), np.inf, np.float32)
    segment_id = np.full((height, width), -1, np.int32)
    segment_t = np.zeros((height, width), np.float32)
    uv, z = raster.project_points(strands.points, camera.P, camera.direction)
    if len(segments):
        radius = 0.5 * float(width_px)
        # Enough bands to balance the threads when the hair fills only part of the image.
        band_height = max(4, -(-height // (8 * numba.get_num_threads())))
        band_start, band_segments = raster.bin_segments(uv, segments, radius, height, width,
                                                        band_height)
        raster.rasterize_segments(uv, z, segments, radius, band_height, band_start,
                                  band_segments, depth, segment_id, segment_t)
    return StrandRaster(depth, segment_id, segment_t, segments, uv)


def render_strands_mask(strands: Strands, camera: Camera, width_px: float = 1.5) -> np.ndarray:
    """(H, W) bool pixels within ``width_px / 2`` of a projected strand segment."""
    return rasterize_strands(strands, camera, width_px).covered


def render_strands_depth(strands: Strands, camera: Camera, width_px: float = 1.5) -> np.ndarray:
    """(H, W) float32 depth of the nearest strand, metres; +inf where empty."""
    return rasterize_strands(strands, camera, width_px).depth


def render_orientation_map(strands: Strands, camera: Camera,
                           width_px: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """The 2D direction of the front-most strand under each pixel.

    The angle is measured counter-clockwise from the image's +u axis (columns, to the right)
    with image up being -v: ``atan2(-dv, du)`` of the projected segment, folded into
    [0, pi) because a strand has no visible direction.  A horizontal line is 0, a line rising
    to the right (toward the top-right corner) pi/4, a vertical line pi/2.

    Parameters
    ----------
    strands : Strands
    camera : Camera
    width_px : float
        Line width, pixels.

    Returns
    -------
    angle : (H, W) float32
        Radians in [0, pi); 0 where not covered.
    covered : (H, W) bool
    """
    frame = rasterize_strands(strands, camera, width_px)
    angle = np.zeros((camera.height, camera.width), np.float32)
    raster.segment_angles(frame.uv, frame.segments, frame.segment_id, angle)
    return angle, frame.covered


def hair_mask_from_strands(strands: Strands, camera: Camera, width_px: float = 1.5,
                           close_px: int = 3, max_hole_px: int | None = None,
                           frame: "StrandRaster | None" = None) -> np.ndarray:
    """A solid hair mask, like a segmented photo, from strands.

    The strand mask is closed with a disc of radius ``close_px`` and then enclosed holes of at
    most ``max_hole_px`` pixels are filled (larger ones, such as a face surrounded by hair,
    stay open).  Deterministic: both the bundled sample's ground-truth masks and the
    reconstruction's IoU use this function.

    Parameters
    ----------
    strands : Strands
    camera : Camera
    width_px : float
        Line width, pixels.
    close_px : int
        Radius of the closing disc, pixels; 0 skips the closing.
    max_hole_px : int, optional
        Largest hole filled, pixels; default ``(8 * max(close_px, 1)) ** 2``.
    frame : StrandRaster, optional
        These strands already rasterized in this camera at ``width_px`` (saves drawing them
        again).

    Returns
    -------
    (H, W) bool
    """
    covered = (frame if frame is not None else rasterize_strands(strands, camera, width_px)).covered
    mask = covered.astype(np.uint8)
    close_px = int(close_px)
    if close_px > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * close_px + 1, 2 * close_px + 1))
        # Pad so the closing treats the image border like any other place.
        pad = close_px + 1
        padded = cv2.copyMakeBorder(mask, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        mask = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, disc)[pad:-pad, pad:-pad]
    if max_hole_px is None:
        max_hole_px = (8 * max(close_px, 1)) ** 2
    return fill_small_holes(mask.astype(bool), int(max_hole_px))


def fill_small_holes(mask, max_hole_px: int) -> np.ndarray:
    """Fill the background components of a mask that do not touch the border and are small.

    Parameters
    ----------
    mask : (H, W) bool
    max_hole_px : int
        Largest hole filled, pixels.

    Returns
    -------
    (H, W) bool
    """
    mask = np.asarray(mask, dtype=bool)
    # Background is 4-connected, the dual of the 8-connected foreground.
    _, labels, stats, _ = cv2.connectedComponentsWithStats((~mask).astype(np.uint8),
                                                               connectivity=4)
    x, y, w, h, area = (stats[:, k] for k in range(5))
    height, width = mask.shape
    touches = (x == 0) | (y == 0) | (x + w == width) | (y + h == height)
    fill = (~touches) & (area <= max_hole_px)
    fill[0] = False  # label 0 is the mask itself
    return mask | fill[labels]


def render_strands_shaded(strands: Strands, camera: Camera, head_mesh: TriangleMesh | None = None,
                          background=STUDIO_GREY, hair_color=HAIR_BROWN, light_dir=None,
                          width_px: float = 1.5, seed: int = 0, skin_color=SKIN_TONE,
                          vertex_colors=None, frame: StrandRaster | None = None,
                          head_frame: MeshRaster | None = None,
                          shading: tuple | None = None) -> np.ndarray:
    """A shaded preview of strands over a head, like a photo of hair.

    Hair uses Kajiya-Kay tangent shading: diffuse ``sin(T, L)`` plus a white primary specular
    lobe and a hair-coloured secondary lobe, each ``sin(T', H) ** p`` with the tangent ``T``
    shifted along the strand's view-facing normal.  Each strand gets a deterministic
    brightness and hue jitter (from ``seed``); roots are slightly darker, and strands seen
    through gaps behind nearer hair are darkened (a cheap self-shadow).  The head is Lambert
    shaded in ``skin_color`` and depth-composited with the hair.

    Parameters
    ----------
    strands : Strands
    camera : Camera
    head_mesh : TriangleMesh, optional
    background, hair_color, skin_color : (3,) sRGB 0-255
    vertex_colors : (M, 3) sRGB 0-255, optional
        The hair's colour at every strand vertex (the ``color`` stage's); default
        ``hair_color`` everywhere.
    light_dir : (3,) float, optional
        World vector toward the light; default :func:`~.mesh_render.default_light`.
    width_px : float
        Line width, pixels.
    seed : int
        Seed of the per-strand jitter.
    frame : StrandRaster, optional
        These strands already rasterized in this camera at ``width_px``.
    head_frame : MeshRaster, optional
        ``head_mesh`` already rasterized in this camera
        (:func:`~.mesh_render.rasterize_mesh`).
    shading : tuple, optional
        :func:`strand_shading` of these strands with ``hair_color``, ``vertex_colors`` and
        ``seed`` (computed here otherwise).

    Returns
    -------
    (H, W, 3) uint8 sRGB
    """
    height, width = camera.height, camera.width
    light = default_light(camera) if light_dir is None else np.asarray(light_dir, np.float64)
    light = light / np.linalg.norm(light)
    linear = np.empty((height, width, 3), np.float32)
    linear[:] = srgb_to_linear(background)
    head_depth = np.full((height, width), np.inf)
    if head_mesh is not None:
        head_linear, head_depth = shade_mesh_linear(head_mesh, camera, skin_color, light,
                                                    frame=head_frame)
        np.copyto(linear, head_linear, where=np.isfinite(head_depth)[..., None])
    if frame is None:
        frame = rasterize_strands(strands, camera, width_px)
    hair_pixels = frame.covered & (frame.depth < head_depth)
    if hair_pixels.any():
        if shading is None:
            shading = strand_shading(strands, hair_color, vertex_colors, seed)
        _shade_hair(strands, camera, frame, hair_pixels, light, shading, linear)
    return linear_to_srgb(linear)


def strand_shading(strands: Strands, hair_color=HAIR_BROWN, vertex_colors=None,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The colours and highlight shifts :func:`render_strands_shaded` draws strands with.

    Each strand gets a deterministic brightness and hue jitter and a shift of its specular
    lobes (from ``seed``); they do not depend on the view, so several views of the same
    strands can share them (``shading=`` of :func:`render_strands_shaded`).

    Parameters
    ----------
    strands : Strands
    hair_color : (3,) sRGB 0-255
        The colour of every vertex when ``vertex_colors`` is None.
    vertex_colors : (M, 3) sRGB 0-255, optional
    seed : int

    Returns
    -------
    vertex_color : (M, 3) float32
        Linear colour of each vertex, the strand's jitter included.
    shift : (N,) float64
        Extra tangent shift of each strand's specular lobes.
    """
    rng = np.random.default_rng(seed)
    n = len(strands)
    brightness = rng.uniform(0.55, 1.3, n)
    tint = 1.0 + rng.normal(0.0, 0.06, (n, 3))
    shift = rng.normal(0.0, 0.08, n)
    if vertex_colors is None:
        strand_color = srgb_to_linear(hair_color)[None, :] * tint * brightness[:, None]
        vertex_color = np.repeat(strand_color, strands.counts, axis=0)
    else:
        vertex_colors = np.asarray(vertex_colors).reshape(strands.n_points, 3)
        jitter = tint * brightness[:, None]
        if vertex_colors.dtype == np.uint8:
            vertex_color = np.empty((strands.n_points, 3), np.float32)
            shading_kernels.jittered_vertex_colours(SRGB_TO_LINEAR_TABLE, vertex_colors,
                                                    np.ascontiguousarray(strands.offsets, np.int64),
                                                    jitter, vertex_color)
            return vertex_color, shift
        vertex_color = srgb_to_linear(vertex_colors) * np.repeat(jitter, strands.counts, axis=0)
    return vertex_color.astype(np.float32), shift


def _shade_hair(strands, camera, frame, pixels, light, shading, linear) -> None:
    # Kajiya-Kay shading of the hair pixels into ``linear`` (H, W, 3) float32, in place.
    vertex_color, shift = shading
    # The local front of the hair: strands well behind it are seen through gaps.
    front = cv2.erode(frame.depth, np.ones((9, 9), np.uint8))
    shading_kernels.shade_kajiya_kay(strands.points, strands.offsets, frame.segments,
                                     frame.segment_id, frame.segment_t, frame.depth, front,
                                     pixels, light, -camera.direction, vertex_color, shift,
                                     np.array(HAIR_LOBES), SHADOW_DEPTH, linear)
