"""Pictures of a database model: its strands over the reference head from the four views."""

from __future__ import annotations

import cv2
import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.strands import Strands
from hairstudio.render import render_strands_shaded

#: The views of a model sheet, row by row (2 x 2).
SHEET_VIEWS = (("front", "back"), ("left", "right"))
#: Pixels per metre and the world point at each view's centre: long hair fits (0.5 m tall).
SHEET_SCALE = 800.0
SHEET_CENTRE = (0.0, -0.08, 0.0)


def render_model_sheet(strands: Strands, head_mesh=None, size: int = 400, title: str | None = None,
                       seed: int = 0) -> np.ndarray:
    """The strands rendered from the front, back, left and right, as a 2 x 2 grid.

    Parameters
    ----------
    strands : Strands
        World frame, metres.
    head_mesh : TriangleMesh, optional
        Drawn under the hair (the reference head for database models).
    size : int
        Pixels of each view's square image.
    title : str, optional
        Written in the top-left corner of the first view.
    seed : int
        Seed of the strands' colour jitter.

    Returns
    -------
    (2 * size, 2 * size, 3) uint8 sRGB
        Each view labelled with its name.
    """
    scale = SHEET_SCALE * size / 400.0
    rows = []
    for row in SHEET_VIEWS:
        images = []
        for name in row:
            camera = Camera.standard(name, scale, SHEET_CENTRE, size, size)
            image = render_strands_shaded(strands, camera, head_mesh=head_mesh, seed=seed)
            label = name if title is None or name != "front" else f"{name}  {title}"
            cv2.putText(image, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (20, 20, 20), 1,
                        cv2.LINE_AA)
            images.append(image)
        rows.append(np.concatenate(images, axis=1))
    sheet = np.concatenate(rows, axis=0)
    # Thin separators between the views.
    sheet[size - 1:size + 1, :] = 90
    sheet[:, size - 1:size + 1] = 90
    return sheet
