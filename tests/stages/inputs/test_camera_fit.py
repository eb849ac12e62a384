"""The cameras stage's refinement: a turned camera is turned back until the reference bust
fits the person's outline in the photo; a right camera, or a photo without a plain
background, is left as it is."""

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.head import HeadModel
from hairstudio.render import render_mesh_depth
from hairstudio.stages.inputs.camera_fit import (fit_view_direction, person_silhouette,
                                                 turned_camera)
from hairstudio.stages.inputs.cameras import CamerasParams, refine_cameras

SIZE = 240
BACKGROUND = (205, 210, 214)


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def view_angle(a: Camera, b: Camera) -> float:
    return float(np.degrees(np.arccos(np.clip(a.direction @ b.direction, -1.0, 1.0))))


def photo_of(head, camera):
    """(image, hair_mask): the bust drawn through ``camera`` on a plain background, with a
    cap of 'hair' over the top of the head that hangs to one side (not left-right symmetric:
    a turn about the vertical then changes the outline)."""
    occluder = np.isfinite(render_mesh_depth(head.occluder, camera))
    rows, cols = np.nonzero(occluder)
    top, middle = rows.min(), int(np.median(cols))
    v, u = np.mgrid[0:SIZE, 0:SIZE]
    hair = (((u - middle) / 40.0) ** 2 + ((v - top - 28) / 34.0) ** 2 <= 1.0)
    hair |= (u > middle) & (u < middle + 38) & (v > top + 20) & (v < top + 95)
    image = np.empty((SIZE, SIZE, 3), np.uint8)
    image[:] = BACKGROUND
    image[occluder] = (225, 180, 150)
    image[hair] = (90, 60, 40)
    return image, hair


def front_camera(head):
    return Camera.standard("front", scale=SIZE / 0.55, centre=head.centre + np.array([0, -0.1, 0]),
                           width=SIZE, height=SIZE)


def test_the_person_on_a_plain_background_and_none_on_a_busy_one(head):
    image, hair = photo_of(head, front_camera(head))
    person = person_silhouette(image)
    assert person is not None
    drawn = hair | (image != BACKGROUND).any(axis=2)
    assert (person & drawn).sum() / (person | drawn).sum() > 0.99 and not person[0].any()
    busy = np.random.default_rng(0).integers(0, 256, image.shape, dtype=np.uint8)
    assert person_silhouette(busy) is None


def test_a_turned_camera_is_turned_back(head):
    truth = front_camera(head)
    image, hair = photo_of(head, truth)
    wrong = turned_camera(truth, np.radians(14.0), np.radians(-10.0), head.centre)
    assert view_angle(wrong, truth) > 15
    fit = fit_view_direction(wrong, hair, person_silhouette(image), head.occluder, head.centre)
    assert fit.accepted and fit.iou_after > fit.iou_before + 0.01
    fitted = turned_camera(wrong, np.radians(fit.yaw_degrees), np.radians(fit.pitch_degrees),
                           head.centre)
    assert view_angle(fitted, truth) < 4.0


def test_a_right_camera_is_kept(head):
    truth = front_camera(head)
    image, hair = photo_of(head, truth)
    fit = fit_view_direction(truth, hair, person_silhouette(image), head.occluder, head.centre)
    assert not fit.accepted and (fit.yaw_degrees, fit.pitch_degrees) == (0.0, 0.0)
    assert "kept" in fit.reason


def test_the_stage_turns_only_the_wrong_view(head):
    from hairstudio.core.capture import Capture, View

    truth = front_camera(head)
    image, hair = photo_of(head, truth)
    busy = np.random.default_rng(1).integers(0, 256, image.shape, dtype=np.uint8)
    wrong = turned_camera(truth, np.radians(-12.0), np.radians(8.0), head.centre)
    views = (View("front", wrong, image, hair), View("back", wrong, busy, hair))
    capture = Capture(views, None)
    generator = refine_cameras(capture, {"front": hair, "back": hair}, head,
                               {"front": wrong, "back": wrong}, CamerasParams(refine=True))
    messages = []
    while True:
        try:
            messages.append(next(generator).message)
        except StopIteration as finished:
            cameras = finished.value
            break
    assert view_angle(cameras["front"], truth) < 4.0
    assert cameras["back"] is wrong  # no plain background: kept
    assert any("no plain background" in m for m in messages)
    assert any(m.startswith("front: turned by") for m in messages)
