"""Which views see which texels of the hair surface, and how squarely."""

from __future__ import annotations

import numpy as np

from hairstudio.render import render_mesh_depth


def occluder_depth(head, camera) -> np.ndarray:
    """(H, W) float32 depth of the head and the body in a camera's view, metres; +inf where
    neither is. Read-only.

    :func:`~hairstudio.render.render_mesh_depth` of ``head.occluder``, kept on the head
    (:meth:`~hairstudio.head.HeadModel.kept_view`) for the stages after this one: eight of
    them hide the hair behind the head in the same four views.
    """
    keep = getattr(head, "kept_view", None)
    if keep is None:  # a stand-in head (tests) keeps nothing
        return render_mesh_depth(head.occluder, camera)
    key = ("occluder depth", camera.P.tobytes(), np.asarray(camera.direction, np.float64).tobytes(),
           int(camera.width), int(camera.height))
    return keep(key, lambda: render_mesh_depth(head.occluder, camera))


def view_weights(surface, head, masks: dict, cameras: dict, facing_power: float = 4.0,
                 depth_tolerance: float = 0.003) -> dict:
    """Per-view visibility weights of the surface's texels.

    A texel counts in a view when it is the front-most surface there (neither the hair
    surface nor the head hides it), it faces the camera, and it projects into the hair mask.

    Parameters
    ----------
    surface : Surface
        Remeshed hair surface with texel positions and normals.
    head : HeadModel
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    facing_power : float, default: 4
        Weight = (-normal . direction) ** facing_power: squarely seen texels dominate.
    depth_tolerance : float, default: 0.003
        Metres a texel may lie behind the front-most surface and still count as visible.

    Returns
    -------
    dict of str to (texel_index (K,) int64, pixels (K, 2) float64, weight (K,) float64)
        ``texel_index`` indexes the flattened valid texels (``surface.valid``).
    """
    positions = surface.positions[surface.valid].astype(np.float64)
    normals = surface.normals[surface.valid].astype(np.float64)
    weights = {}
    for name, hair_mask in masks.items():
        camera = cameras[name]
        front_depth = np.minimum(render_mesh_depth(surface.mesh, camera),
                                 occluder_depth(head, camera))
        facing = -(normals @ camera.direction)
        pixels = camera.project(positions)
        u = np.rint(pixels[:, 0]).astype(np.int64)
        v = np.rint(pixels[:, 1]).astype(np.int64)
        inside = (facing > 0.05) & (u >= 0) & (v >= 0) & (u < camera.width) & (v < camera.height)
        index = np.flatnonzero(inside)
        ui, vi = u[index], v[index]
        visible = camera.depth(positions[index]) <= front_depth[vi, ui] + depth_tolerance
        keep = visible & hair_mask[vi, ui]
        index = index[keep]
        weights[name] = (index, pixels[index], facing[index] ** facing_power)
    return weights


def sample_bilinear(image: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Bilinear samples of an image at pixel positions.

    Parameters
    ----------
    image : (H, W) or (H, W, C) array
    pixels : (K, 2) float, ``(u, v)``

    Returns
    -------
    (K,) or (K, C) float64
    """
    height, width = image.shape[:2]
    u = np.clip(pixels[:, 0], 0, width - 1.001)
    v = np.clip(pixels[:, 1], 0, height - 1.001)
    u0, v0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    fu, fv = u - u0, v - v0
    if image.ndim == 3:
        fu, fv = fu[:, None], fv[:, None]
    image = image.astype(np.float64, copy=False)
    return ((1 - fu) * (1 - fv) * image[v0, u0] + fu * (1 - fv) * image[v0, u0 + 1]
            + (1 - fu) * fv * image[v0 + 1, u0] + fu * fv * image[v0 + 1, u0 + 1])
