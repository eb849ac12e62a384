"""``cameras``: an orthographic camera per view (paper Sec. 4, Fig. 2).

The cameras come from ``cameras.json``; the user's adjustments (translate, scale, rotate
the view's contour in its image plane) are parameters, so they are cached and undone like
any edit. With ``refine`` each view's direction is then turned until the reference bust
fits the person's outline in the photo (:mod:`.camera_fit`; photos on a plain background).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.stages.inputs.camera_fit import turned_camera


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
    refine : bool, default: False
        Turn each view's direction (yaw and pitch about the head) until the head and bust,
        drawn with the hair mask, cover the person's outline in the photo best. Only photos
        on a plain background have that outline; a view is kept unless the turn gains at
        least ``refine_min_gain`` of overlap (IoU) and reaches ``refine_min_iou``. Off by
        default: it assumes the person is built like the reference bust.
    refine_range_degrees : float, default: 40
        Largest turn tried each way, in yaw and in pitch.
    refine_min_gain : float, default: 0.003
        A view is turned only when that raises the outline's overlap (IoU) by this much
        (at the true cameras of the sample the best turn gains at most 0.001).
    refine_min_iou : float, default: 0.9
        ... and only when the overlap it reaches is at least this: a poorer fit says the
        bust or the outline is not to be trusted.
    """

    adjustments: tuple = ()
    refine: bool = False
    refine_range_degrees: float = 40.0
    refine_min_gain: float = 0.003
    refine_min_iou: float = 0.9


def adjusted_camera(camera, adjustment: CameraAdjustment):
    """The camera whose image is ``camera``'s moved by ``adjustment``."""
    if adjustment.yaw_degrees:
        # The camera turned about the vertical axis through the world origin.
        camera = turned_camera(camera, math.radians(adjustment.yaw_degrees), 0.0, np.zeros(3))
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

    name, version = "cameras", 2
    inputs = ("capture", "masks", "head")
    Params = CamerasParams

    def run(self, inputs, params: CamerasParams):
        capture = inputs["capture"]
        yield Progress(0.0, "cameras")
        cameras = dict(capture.cameras)
        for adjustment in params.adjustments:
            if adjustment.view in cameras:
                cameras[adjustment.view] = adjusted_camera(cameras[adjustment.view], adjustment)
        if params.refine:
            cameras = yield from refine_cameras(capture, inputs["masks"], inputs["head"], cameras,
                                                params)
        return cameras


def refine_cameras(capture, masks: dict, head, cameras: dict, params: CamerasParams):
    """Each view's camera turned to fit the bust to the photo's outline (a generator).

    Returns the cameras by view name; a view without a plain background keeps its camera.
    """
    from hairstudio.stages.inputs.camera_fit import fit_view_direction, person_silhouette

    result = dict(cameras)
    views = [view for view in capture.views if view.name in masks]
    for index, view in enumerate(views):
        person = person_silhouette(view.image)
        if person is None:
            yield Progress(index / len(views), f"{view.name}: kept (no plain background)")
            continue
        fit = fit_view_direction(result[view.name], masks[view.name], person, head.occluder,
                                 head.centre, params.refine_range_degrees,
                                 min_gain=params.refine_min_gain, min_iou=params.refine_min_iou)
        if fit.accepted:
            result[view.name] = turned_camera(result[view.name], np.radians(fit.yaw_degrees),
                                              np.radians(fit.pitch_degrees), head.centre)
        yield Progress((index + 1) / len(views), f"{view.name}: {fit.reason}")
    return result
