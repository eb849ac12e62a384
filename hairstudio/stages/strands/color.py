"""``color``: the hair's own colour on every strand vertex, from the synthesized texture.

The texture on G (paper Secs. 4.2-4.3) holds the photos' hair colour everywhere on the outer
surface, also where no photo sees it. Strands run inside the hair volume, below G, so each
vertex takes the colour of the nearest part of G: the texels are averaged into a voxel grid
(a box filter of ``voxel_size``, which also keeps the texture's strand-scale stripes out of
the colour), the empty voxels take their nearest filled voxel's colour (a distance
transform), and every vertex reads the grid trilinearly. Blend textures colour only the
texels some photo sees; their holes take no part.

The texture holds the photos' *lit* colour, and a renderer lights the strands again: drawn
as they are, they come out lighter than the photos. So the colours are scaled per channel,
in linear light, until the strands rendered from each input view (the project's Kajiya-Kay
renderer, a subset of strands at half the photo's size) have the photo's median hair colour:
the photos' lighting taken out, as far as one gain per channel can. Half of the colours'
spread around their median is kept (``variation``): the rest is the photos' highlights and
shadows, baked into the texture, which a renderer adds again. On the bundled sample (hair
rendered in sRGB (92, 58, 34)) the median vertex colour comes out (89, 52, 30) at
``preview``; without the gain it was (133, 91, 63).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.core.volume import sample_clamped
from hairstudio.render import srgb_to_linear
from hairstudio.render.mesh_render import linear_to_srgb, rasterize_mesh
from hairstudio.render.strand_render import rasterize_strands, render_strands_shaded


@dataclass(frozen=True)
class ColorParams:
    """Parameters of the ``color`` stage.

    Attributes
    ----------
    voxel_size : float, default: 0.004
        Metres. Edge of the colour grid's voxels: the texture is averaged over this size.
    match_photos : bool, default: True
        Scale the colours so that the rendered strands have the photos' median hair colour.
    match_strands : int, default: 3000
        Strands rendered for that (a fixed subset).
    variation : float, default: 0.5
        Share of the texture's colour variation kept around its median, in linear light:
        much of it is the photos' highlights and shadows, which a renderer adds again.
    """

    voxel_size: float = 0.004
    match_photos: bool = True
    match_strands: int = 3000
    variation: float = 0.5


@dataclass(eq=False)
class ColoredStrands:
    """The final strands with a colour per vertex.

    Parameters
    ----------
    strands : Strands
        The strands of the ``constrain`` node, unchanged.
    colors : (M, 3) uint8
        sRGB colour of each vertex, in the order of ``strands.points``.
    """

    strands: Strands
    colors: np.ndarray


def texel_samples(surface, texture) -> tuple[np.ndarray, np.ndarray]:
    """The texture's coloured texels: their 3D positions and colours.

    Parameters
    ----------
    surface : Surface
        The ``remesh`` result (texel positions on G).
    texture : HairTexture
        The ``synthesize`` result.

    Returns
    -------
    positions : (K, 3) float64, metres
    colors : (K, 3) float32, sRGB 0-255
    """
    covered = surface.valid & texture.covered
    return (surface.positions[covered].astype(np.float64),
            texture.color[covered].astype(np.float32))


def color_volume(positions: np.ndarray, colors: np.ndarray, voxel_size: float, margin: int = 2):
    """A colour grid filled everywhere from the nearest voxel that holds a texel.

    Parameters
    ----------
    positions : (K, 3) float64, metres
    colors : (K, 3) float32
    voxel_size : float, metres
    margin : int
        Voxels added around the texels' bounding box.

    Returns
    -------
    grid : (X, Y, Z, 3) float32
        Mean colour of the texels in each voxel, or of the nearest voxel with texels.
    origin : (3,) float64, metres
        Centre of voxel (0, 0, 0).
    """
    origin = positions.min(axis=0) - margin * voxel_size
    shape = tuple(np.ceil((positions.max(axis=0) - origin) / voxel_size).astype(int) + margin + 1)
    cell = np.rint((positions - origin) / voxel_size).astype(np.int64)
    flat = np.ravel_multi_index(cell.T, shape)
    count = np.bincount(flat, minlength=int(np.prod(shape)))
    grid = np.empty(shape + (3,), np.float32)
    for channel in range(3):
        total = np.bincount(flat, weights=colors[:, channel], minlength=count.size)
        grid[..., channel] = (total / np.maximum(count, 1)).reshape(shape)
    filled = count.reshape(shape) > 0
    _, nearest = ndimage.distance_transform_edt(~filled, return_indices=True)
    return grid[tuple(nearest)], origin


def sample_volume(grid: np.ndarray, origin: np.ndarray, voxel_size: float,
                  points: np.ndarray) -> np.ndarray:
    """Trilinear colours of ``points`` (M, 3) metres in ``grid``; (M, 3) float32.

    A point outside the grid takes the nearest voxel centres' (``map_coordinates``'
    ``mode="nearest"``): its voxel coordinates are clamped to the grid, then one parallel
    pass samples the three channels (:func:`~hairstudio.core.volume.sample_clamped`).
    """
    coordinates = (np.asarray(points, np.float64) - origin) / voxel_size
    return sample_clamped(np.asarray(grid, np.float32), coordinates).astype(np.float32)


def strand_colors(strands: Strands, surface, texture, voxel_size: float = 0.004) -> np.ndarray:
    """The colour of every strand vertex from the texture of the nearest part of G.

    Returns
    -------
    (M, 3) uint8 sRGB, in the order of ``strands.points``.
    """
    positions, colors = texel_samples(surface, texture)
    if not len(positions) or not strands.n_points:
        fallback = np.median(colors, axis=0) if len(colors) else np.array([92, 58, 36])
        return np.tile(np.asarray(fallback, np.uint8), (strands.n_points, 1))
    grid, origin = color_volume(positions, colors, voxel_size)
    sampled = sample_volume(grid, origin, voxel_size, strands.points)
    return np.clip(np.rint(sampled), 0, 255).astype(np.uint8)


def half_size(camera):
    """The camera's view at half the pixels (same framing)."""
    P = camera.P.copy()
    P[:, :3] *= 0.5
    P[:, 3] = (P[:, 3] + 0.5) * 0.5 - 0.5  # pixel centres at whole numbers
    return type(camera)(camera.name, P, camera.direction, max(1, camera.width // 2),
                        max(1, camera.height // 2))


def photo_gain(strands: Strands, colors: np.ndarray, photos: dict, masks: dict, cameras: dict,
               head_mesh=None, max_strands: int = 3000) -> np.ndarray:
    """(3,) linear gains that give the rendered strands the photos' median hair colour.

    Parameters
    ----------
    strands : Strands
    colors : (M, 3) uint8
        The texture's colour at each vertex.
    photos, masks, cameras : dict by view name
        (H, W, 3) uint8 photos, (H, W) bool hair masks, Camera.
    head_mesh : TriangleMesh, optional
        Hides the strands behind it.
    max_strands : int
        A fixed subset of this many strands is rendered, at half the photo's size.

    Returns
    -------
    (3,) float64
        Per channel, in linear light, within [0.1, 10]; 1 when no view has hair pixels.
    """
    if not len(strands) or not photos:
        return np.ones(3)
    chosen = np.linspace(0, len(strands) - 1, min(max_strands, len(strands))).astype(np.int64)
    subset = strands.subset(chosen)
    starts, counts = strands.offsets[chosen], strands.counts[chosen]
    index = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) + np.arange(counts.sum())
    subset_colors = colors[index].astype(np.float32)

    def medians(name):
        """The photo's median hair colour and the two renders', or None."""
        camera = half_size(cameras[name])
        size = (camera.width, camera.height)
        mask = cv2.resize(masks[name].astype(np.uint8), size, interpolation=cv2.INTER_NEAREST)
        # The mask's border mixes hair with the background: leave it out.
        inner = cv2.erode(mask, np.ones((5, 5), np.uint8)) > 0
        small = cv2.resize(photos[name][..., :3], size, interpolation=cv2.INTER_AREA)
        frame = rasterize_strands(subset, camera, 1.0)
        hair = frame.covered & inner
        if inner.sum() < 50 or hair.sum() < 50:
            return None
        # The two renders draw the same strands and head: rasterized once.
        head_frame = None if head_mesh is None else rasterize_mesh(head_mesh, camera)
        # The render is about ``specular + k * albedo`` per channel (the white primary lobe
        # does not scale with the colour): two renders give both terms.
        return (np.median(srgb_to_linear(small[inner]), axis=0),
                [np.median(srgb_to_linear(render_strands_shaded(
                    subset, camera, head_mesh=head_mesh, vertex_colors=subset_colors * scale ** (1 / 2.2),
                    width_px=1.0, frame=frame, head_frame=head_frame)[hair]), axis=0)
                 for scale in (1.0, 0.5)])  # linear scales of the albedo (sRGB is gamma 2.2)

    found = [m for m in each_view_in_parallel(medians, list(photos)) if m is not None]
    photo_medians = [photo for photo, _ in found]
    render_medians = [renders for _, renders in found]
    if not photo_medians:
        return np.ones(3)
    photo = np.mean(photo_medians, axis=0)
    full, half = np.mean(np.asarray(render_medians), axis=0)
    specular = np.clip(2 * half - full, 0.0, None)
    gain = (photo - specular) / np.maximum(full - specular, 1e-6)
    return np.clip(gain, 0.1, 10.0)


class Color(Stage):
    """The hair texture's colour on every vertex of the final strands."""

    name, version = "color", 1
    inputs = ("strands", "surface", "texture", "capture", "masks", "cameras", "head")
    Params = ColorParams

    def run(self, inputs, params: ColorParams):
        strands = inputs["strands"]
        strands = getattr(strands, "strands", strands)
        yield Progress(0.0, "colouring the strands")
        colors = strand_colors(strands, inputs["surface"], inputs["texture"], params.voxel_size)
        if params.match_photos and len(colors):
            yield Progress(0.5, "matching the photos' colour")
            capture, masks = inputs["capture"], inputs["masks"]
            photos = {view.name: view.image for view in capture.views if view.name in masks}
            gain = photo_gain(strands, colors, photos, masks, inputs["cameras"],
                              inputs["head"].mesh, params.match_strands)
            colors = linear_to_srgb(srgb_to_linear(colors) * gain.astype(np.float32))
        if params.variation != 1.0 and len(colors):
            linear = srgb_to_linear(colors)
            median = np.median(linear, axis=0)
            colors = linear_to_srgb(median + np.float32(params.variation) * (linear - median))
        yield Progress(1.0, f"{len(colors):,} vertices coloured")
        return ColoredStrands(strands, colors)
