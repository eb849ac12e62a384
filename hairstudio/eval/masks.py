"""Mask agreement of strands with the input views."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from hairstudio.render import hair_mask_from_strands, rasterize_strands, render_mesh_depth

#: Strand width used for masks of strands, pixels (the same for the sample and the results).
STRAND_WIDTH_PX = 1.5
#: Closing radius that turns a strand drawing into a solid hair mask, pixels.
CLOSE_PX = 3


def mask_iou(first: np.ndarray, second: np.ndarray) -> float:
    """Intersection over union of two (H, W) bool masks (1.0 when both are empty)."""
    union = np.logical_or(first, second).sum()
    if union == 0:
        return 1.0
    return float(np.logical_and(first, second).sum() / union)


def visible_hair_mask(strands, camera, head_mesh=None, width_px: float = STRAND_WIDTH_PX,
                      frame=None, head_depth=None) -> np.ndarray:
    """The hair mask a photo of these strands would have: solid, minus what the head hides.

    Parameters
    ----------
    strands : Strands
    camera : Camera
    head_mesh : TriangleMesh, optional
        Pixels where the head is in front of every strand are not hair.
    width_px : float
        Strand width, pixels.
    frame : StrandRaster, optional
        The strands already rasterized in this camera at ``width_px``
        (:func:`hairstudio.render.rasterize_strands`); drawn here otherwise.
    head_depth : (H, W) float32, optional
        ``render_mesh_depth(head_mesh, camera)``, when the caller already has it.

    Returns
    -------
    (H, W) bool
    """
    if frame is None:
        frame = rasterize_strands(strands, camera, width_px)
    hair_mask = hair_mask_from_strands(strands, camera, width_px, close_px=CLOSE_PX, frame=frame)
    if head_mesh is not None:
        if head_depth is None:
            head_depth = render_mesh_depth(head_mesh, camera)
        strand_depth = frame.depth
        # The gaps the closing fills take the depth of the hair around them, so that the
        # scalp seen between strands stays hair and only a head in front of the hair is not.
        nearby_depth = ndimage.minimum_filter(strand_depth, size=2 * CLOSE_PX + 1)
        hair_mask &= ~(head_depth < nearby_depth)
    return hair_mask


def strand_mask_ious(strands, masks: dict, cameras: dict, head_mesh=None, frames=None) -> dict:
    """IoU of the projected strands' visible hair mask with each view's mask.

    Parameters
    ----------
    strands : Strands
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head_mesh : TriangleMesh, optional
        The head, which hides the strands behind it.
    frames : dict of str to StrandRaster, optional
        The strands already rasterized per view at :data:`STRAND_WIDTH_PX`.

    Returns
    -------
    dict of str to float
    """
    frames = frames or {}
    return {name: mask_iou(visible_hair_mask(strands, cameras[name], head_mesh,
                                             frame=frames.get(name)), mask)
            for name, mask in masks.items()}

