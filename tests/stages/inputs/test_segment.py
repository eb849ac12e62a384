import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.pipeline import drain
from hairstudio.eval.masks import mask_iou
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import read_cameras
from hairstudio.stages.inputs.segment import Segment, SegmentParams


def segment(capture, params=SegmentParams()):
    return drain(Segment().run({"capture": capture, "head": HeadModel.reference()}, params))


def test_given_masks_are_kept(small_sample):
    capture = read_cameras(small_sample / "cameras.json")
    masks = segment(capture)
    for view in capture.views:
        assert np.array_equal(masks[view.name], view.hair_mask)


def test_strokes_edit_a_given_mask(small_sample):
    capture = read_cameras(small_sample / "cameras.json")
    strokes = (("front", "not_hair", ((100.0, 100.0), (300.0, 100.0))),
               ("front", "hair", ((5.0, 390.0),)))
    masks = segment(capture, SegmentParams(strokes=strokes, stroke_width=9))
    front = masks["front"]
    assert not front[100, 100:300].any() and front[390, 5]
    assert np.array_equal(masks["back"], capture.view("back").hair_mask)


def test_grabcut_finds_the_hair_without_masks(small_sample):
    capture = read_cameras(small_sample / "cameras.json")
    truth = {view.name: view.hair_mask for view in capture.views}
    for view in capture.views:
        view.hair_mask = None
    masks = segment(capture)
    ious = {name: mask_iou(masks[name], truth[name]) for name in masks}
    # Measured 0.83 front (the face's edge is hard), 0.97 back, 0.93 sides.
    assert ious["back"] > 0.9 and ious["left"] > 0.85 and ious["right"] > 0.85
    assert ious["front"] > 0.75


def test_no_hair_found_is_a_clear_error(small_sample):
    capture = read_cameras(small_sample / "cameras.json")
    view = capture.view("front")
    view.hair_mask = None
    view.image = np.full_like(view.image, 128)  # nothing but a flat grey
    whole = ((0.0, 0.0), (399.0, 0.0), (399.0, 399.0), (0.0, 399.0), (0.0, 0.0))
    strokes = tuple(("front", "not_hair", ((0.0, float(v)), (399.0, float(v)))) for v in range(0, 400, 8))
    with pytest.raises(InputError, match="front.png.*no hair"):
        segment(capture, SegmentParams(strokes=strokes + (("front", "not_hair", whole),), stroke_width=12))
