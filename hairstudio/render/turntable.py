"""Pictures of a result: the four standard views in one image, or a turntable around the head.

Both use the strand renderer (Kajiya-Kay hair in the strands' own colours over the Lambert
head) with orthographic cameras framed on the hair and the head together.
"""

from __future__ import annotations

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.render.strand_render import render_strands_shaded

#: Pixels of the (square) frames.
FRAME_SIZE = 480
#: Share of the frame the hair and head fill.
FILL = 0.9


def framing(strands, head_mesh=None, size: int = FRAME_SIZE) -> tuple[np.ndarray, float]:
    """The centre (3,) metres and the scale (pixels per metre) that fit the hair and head
    into a ``size`` pixel frame from any view around the vertical axis."""
    points = [np.asarray(strands.points, np.float64).reshape(-1, 3)]
    if head_mesh is not None:
        points.append(np.asarray(head_mesh.vertices, np.float64))
    points = np.concatenate(points)
    if not len(points):
        return np.zeros(3), 1000.0
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    # Any turn about +y keeps the horizontal extent within the bounding box's diagonal.
    horizontal = np.hypot(high[0] - low[0], high[2] - low[2])
    extent = max(horizontal, high[1] - low[1], 1e-3)
    return centre, FILL * size / extent


def turntable_cameras(strands, head_mesh=None, frames: int = 36,
                      size: int = FRAME_SIZE) -> list[Camera]:
    """``frames`` cameras around the vertical axis, starting at the front, turning toward the
    subject's left."""
    centre, scale = framing(strands, head_mesh, size)
    cameras = []
    for k in range(frames):
        angle = 2 * np.pi * k / frames
        # The front camera looks along -z; turning it by ``angle`` about +y.
        direction = np.array([-np.sin(angle), 0.0, -np.cos(angle)])
        cameras.append(Camera.standard(f"turn{k:02d}", scale, centre, size, size,
                                       direction=direction))
    return cameras


def render_frames(strands, cameras, head_mesh=None, vertex_colors=None, progress=None) -> list:
    """One shaded picture per camera, (size, size, 3) uint8 each; ``progress(k, n)`` after each."""
    images = []
    for k, camera in enumerate(cameras):
        images.append(render_strands_shaded(strands, camera, head_mesh=head_mesh,
                                            vertex_colors=vertex_colors,
                                            width_px=max(1.0, camera.width / 400)))
        if progress is not None:
            progress(k + 1, len(cameras))
    return images


def four_views(strands, head_mesh=None, vertex_colors=None, size: int = FRAME_SIZE) -> np.ndarray:
    """Front, left, back and right side by side: (size, 4 * size, 3) uint8."""
    cameras = turntable_cameras(strands, head_mesh, frames=4, size=size)
    return np.hstack(render_frames(strands, cameras, head_mesh, vertex_colors))
