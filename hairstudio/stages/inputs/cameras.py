"""``cameras``: an orthographic camera per view (paper Sec. 4, Fig. 2).

The cameras come from ``cameras.json``; the user's adjustments (translate, scale, rotate
the view's contour in its image plane) are parameters, so they are cached and undone like
any edit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.stage import Progress, Stage


@dataclass(frozen=True)
class CameraAdjustment:
    """A similarity of one view's image plane about the image centre.

    Attributes
    ----------
    view : str
    shift_u, shift_v : float, default: 0
        Translation, pixels.
    scale : float, default: 1
        Zoom factor.
    rotation_degrees : float, default: 0
        Counter-clockwise on the screen.
    yaw_degrees : float, default: 0
        The view direction turned about the vertical axis through the world origin (the
        photo was taken a little to one side), counter-clockwise seen from above.
    """

    view: str
    shift_u: float = 0.0
    shift_v: float = 0.0
    scale: float = 1.0
    rotation_degrees: float = 0.0
    yaw_degrees: float = 0.0


@dataclass(frozen=True)
class CamerasParams:
    """Parameters of ``cameras``.

    Attributes
    ----------
    adjustments : tuple of CameraAdjustment, default: ()
    """

    adjustments: tuple = ()


def adjusted_camera(camera, adjustment: CameraAdjustment):
    """The camera whose image is ``camera``'s moved by ``adjustment``."""
    if adjustment.yaw_degrees:
        # The camera turned about +y: it sees the world turned the other way.
        yaw = math.radians(adjustment.yaw_degrees)
        turn = np.array([[math.cos(yaw), 0.0, math.sin(yaw)], [0.0, 1.0, 0.0],
                         [-math.sin(yaw), 0.0, math.cos(yaw)]])
        P = np.concatenate([camera.P[:, :3] @ turn.T, camera.P[:, 3:]], axis=1)
        camera = Camera(camera.name, P, turn @ camera.direction, camera.width, camera.height)
    centre = np.array([(camera.width - 1) / 2.0, (camera.height - 1) / 2.0])
    angle = math.radians(adjustment.rotation_degrees)
    # Screen counter-clockwise with v pointing down is a clockwise matrix in (u, v).
    rotation = np.array([[math.cos(angle), math.sin(angle)], [-math.sin(angle), math.cos(angle)]])
    linear = adjustment.scale * rotation
    shift = centre + np.array([adjustment.shift_u, adjustment.shift_v]) - linear @ centre
    P = np.empty((2, 4))
    P[:, :3] = linear @ camera.P[:, :3]
    P[:, 3] = linear @ camera.P[:, 3] + shift
    return camera.with_P(P)


class Cameras(Stage):
    """The cameras of the views, with the user's adjustments applied."""

    name, version = "cameras", 1
    inputs = ("capture",)
    Params = CamerasParams

    def run(self, inputs, params: CamerasParams):
        capture = inputs["capture"]
        yield Progress(0.0, "cameras")
        cameras = dict(capture.cameras)
        for adjustment in params.adjustments:
            if adjustment.view in cameras:
                cameras[adjustment.view] = adjusted_camera(cameras[adjustment.view], adjustment)
        return cameras
