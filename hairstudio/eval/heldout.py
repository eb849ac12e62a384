"""Silhouette agreement at views that were not input: the four 45-degree diagonals."""

from __future__ import annotations

import numpy as np

from hairstudio.core.camera import DIAGONAL_VIEWS, Camera
from hairstudio.eval.masks import mask_iou, visible_hair_mask


def diagonal_cameras(reference: Camera) -> dict:
    """Cameras at the four diagonals with ``reference``'s scale, size and image centre.

    Parameters
    ----------
    reference : Camera
        An input camera (its pixels per metre, size and the world point at its image centre).

    Returns
    -------
    dict of str to Camera
    """
    centre_pixel = np.array([[(reference.width - 1) / 2.0, (reference.height - 1) / 2.0]])
    centre = reference.unproject(centre_pixel)[0][0]
    return {name: Camera.standard(name, reference.pixels_per_metre, centre, reference.width,
                                  reference.height, direction=direction)
            for name, direction in DIAGONAL_VIEWS.items()}


def silhouette_ious(strands, truth, cameras: dict, head_mesh) -> dict:
    """IoU of the visible hair masks of ``strands`` and ``truth`` in each camera.

    Parameters
    ----------
    strands, truth : Strands
    cameras : dict of str to Camera
    head_mesh : TriangleMesh

    Returns
    -------
    dict of str to float
    """
    return {name: mask_iou(visible_hair_mask(strands, camera, head_mesh),
                           visible_hair_mask(truth, camera, head_mesh))
            for name, camera in cameras.items()}
