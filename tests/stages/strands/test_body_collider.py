"""The body is a collider (growth, skinning, refinement, deformation) and an occluder (masks)."""

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume
from hairstudio.head import HeadModel
from hairstudio.stages.shape.deform import push_out_of_head
from hairstudio.stages.shape.visual_hull import carve
from hairstudio.stages.strands.field import DirectionField
from hairstudio.stages.strands.grow import GrowParams, _Tracer
from hairstudio.stages.strands.mask_constraint import MaskTest
from hairstudio.stages.strands.refine import smooth_strands
from hairstudio.stages.strands.skinning import push_off_head
from hairstudio.render import render_mesh_depth

#: Points inside the left shoulder, the chest and the upper back, metres.
INSIDE_BODY = np.array([[0.15, -0.30, -0.03], [0.0, -0.38, 0.05], [-0.05, -0.36, -0.10]])


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def test_points_inside_the_body_are_pushed_out(head):
    assert (head.signed_distance(INSIDE_BODY) < 0).all()
    skinned = push_off_head(INSIDE_BODY, head, margin=0.002)
    assert (head.signed_distance(skinned) > 0.001).all()
    deformed = push_out_of_head(INSIDE_BODY, head, clearance=0.003)
    assert (head.signed_distance(deformed) > 0.0025).all()


def test_smoothing_never_moves_a_strand_into_the_body(head):
    # A strand bent over the shoulder: smoothing it would cut through the shoulder.
    x = np.linspace(0.05, 0.25, 30)
    top = np.interp(x, [0.05, 0.15, 0.25], [-0.20, -0.235, -0.30])
    points = np.stack([x, top, np.full_like(x, -0.035)], axis=1)
    points = push_off_head(points, head, margin=0.003)
    strands = Strands(points.astype(np.float32), np.array([0, len(points)]))
    smoothed = smooth_strands(strands, 20, head, head_margin=0.002)
    assert head.signed_distance(smoothed.points.astype(np.float64)).min() > 0.0015


def test_a_strand_grown_down_onto_the_shoulder_rests_on_it(head):
    # Hair everywhere over the left shoulder, flowing down and a little outward.
    grid = Volume.around([0.0, -0.40, -0.12], [0.30, -0.10, 0.06], 0.005)
    direction = np.zeros(grid.shape + (3,), np.float32)
    direction[...] = np.array([0.25, -1.0, 0.0], np.float32) / np.hypot(0.25, 1.0)
    field = DirectionField(Volume(direction, grid.origin, grid.spacing),
                           Volume(np.ones(grid.shape, np.float32), grid.origin, grid.spacing))
    tracer = _Tracer(field, head, GrowParams(max_length=0.3, max_turn_degrees=80.0))
    starts = np.array([[0.10, -0.15, -0.035], [0.13, -0.17, -0.05], [0.12, -0.16, -0.02]])
    points, counts = tracer.trace(starts, np.tile([[0.0, -1.0, 0.0]], (3, 1)))
    for strand, count in zip(points, counts):
        path = strand[:count].astype(np.float64)
        assert count > 20                                # it reached the shoulder ...
        assert head.signed_distance(path).min() > 0.001  # ... and never went in


def test_hair_hidden_behind_the_torso_is_allowed_by_the_masks(head):
    cameras = {name: Camera.standard(name, 1000.0, (0.0, -0.15, 0.0), 500, 500)
               for name in ("front", "left")}
    masks = {name: np.zeros((500, 500), bool) for name in cameras}  # no hair seen at all
    behind_back = np.array([[0.0, -0.36, -0.16]])  # behind the upper back, outside the body
    assert head.signed_distance(behind_back)[0] > 0
    test = MaskTest(masks, cameras, head)
    assert test.allowed("front", behind_back).all()      # the torso hides it from the front
    assert not test.allowed("left", behind_back).all()   # the left view sees it
    alone = MaskTest(masks, cameras, head.without_body())
    assert not alone.allowed("front", behind_back).any()  # the head alone hides nothing there
    # The visual hull keeps what the torso hides, as what the head hides.
    depths = {name: render_mesh_depth(head.occluder, camera) for name, camera in cameras.items()}
    assert carve(behind_back, {"front": masks["front"]}, {"front": cameras["front"]},
                 {"front": depths["front"]}).all()
