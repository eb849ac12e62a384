"""Can the masks come from one 3D shape? (Paper Fig. 9.)

The deformation (Sec. 4.1.3) fits G_DEF to every view's mask at once. When the masks
contradict each other (long hair in the front photo, short in the back one; a mask of
another photo), no shape fits them all, and the view whose silhouette G_DEF matches worst
says so: its IoU against its mask stays far below the others'. Instead of silently
returning poor hair, the report and the window name that view.
"""

from __future__ import annotations

import numpy as np

from hairstudio.eval.masks import mask_iou
from hairstudio.render import render_mesh_mask

#: A view whose deformed silhouette has a lower IoU with its mask (both with the head) is
#: inconsistent with the others (the sample's views are 0.93-0.97 at ``preview``).
CONSISTENT_IOU = 0.88


def mask_consistency(deformed, masks: dict, cameras: dict, head_mesh, head_masks: dict | None = None,
                     deformed_masks: dict | None = None) -> dict:
    """How well one shape, G_DEF, explains every view's mask.

    Parameters
    ----------
    deformed : TriangleMesh
        G_DEF (it encloses the head).
    masks : dict of str to (H, W) bool
        The hair masks by view.
    cameras : dict of str to Camera
    head_mesh : TriangleMesh
    head_masks, deformed_masks : dict of str to (H, W) bool, optional
        The head's and G_DEF's silhouettes by view, when the caller already has them
        (drawn here otherwise).

    Returns
    -------
    dict
        ``consistent`` (bool), ``iou_deformed`` per view (G_DEF's silhouette with the head's
        against the mask with the head's), ``worst_view``, ``threshold`` and, when not
        consistent, ``message``: one line for the user.
    """
    ious = {}
    for name, mask in masks.items():
        head = (head_masks[name] if head_masks is not None
                else render_mesh_mask(head_mesh, cameras[name]))
        shape = (deformed_masks[name] if deformed_masks is not None
                 else render_mesh_mask(deformed, cameras[name]))
        ious[name] = round(mask_iou(shape | head, mask | head), 4)
    worst = min(ious, key=ious.get)
    result = {"consistent": ious[worst] >= CONSISTENT_IOU, "iou_deformed": ious,
              "worst_view": worst, "threshold": CONSISTENT_IOU}
    if not result["consistent"]:
        others = [v for n, v in ious.items() if n != worst]
        result["message"] = (
            f"the hair masks cannot come from one 3D shape: the deformed shape matches the "
            f"{worst} mask with IoU {ious[worst]:.2f}"
            + (f" (the other views {min(others):.2f}-{max(others):.2f})" if others else "")
            + f"; check the {worst} mask (long hair in one view, short in another?)")
    return result
