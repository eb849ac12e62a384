"""The naive baseline (the yardstick of issue 13): strands from the scalp that stay in the
visual hull, out of the head, and follow the photos' orientations."""

import numpy as np
import pytest

from hairstudio.experiments.cases import load_case, measure
from hairstudio.experiments.naive import NaiveParams, candidate_directions, naive_strands
from hairstudio.stages.shape.visual_hull import visual_hull


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return load_case("sample", tmp_path_factory.mktemp("naive"), size=240, strand_count=800)


def test_candidates_cover_the_sphere():
    directions = candidate_directions(400)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    # Every direction has a candidate within 8 degrees.
    probes = np.random.default_rng(0).normal(size=(2000, 3))
    probes /= np.linalg.norm(probes, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip((probes @ directions.T).max(axis=1), -1, 1))).max() < 8


def test_naive_strands_stay_in_the_hull_and_out_of_the_head(case):
    names = case.capture.names
    images = {n: case.capture.view(n).image for n in names}
    masks = {n: case.capture.view(n).hair_mask for n in names}
    cameras = {n: case.capture.view(n).camera for n in names}
    params = NaiveParams(voxel=0.004, strand_count=600)
    strands = naive_strands(images, masks, cameras, case.head, params)
    assert 300 < len(strands) <= 600 and (strands.counts >= 2).all()
    points = strands.points.astype(np.float64)
    # Roots on the scalp; no point inside the head.
    distance = case.head.signed_distance(strands.roots.astype(np.float64), bound=0.01)
    assert np.nanmax(np.abs(distance)) < 0.002
    depth = case.head.signed_distance_volume().sample(points, fill=1.0)
    assert (depth > -5e-4).mean() > 0.999
    # In the hull, give or take a voxel.
    hull = visual_hull(masks, cameras, case.head, voxel_count=60)
    near = hull.sample(points, order=1) > 0.0
    assert near.mean() > 0.97
    numbers = measure(strands, case.truth, case.capture, case.head)
    # It follows the photos: the input views' orientation error is far from random (45 deg).
    assert numbers["iou_input"] > 0.7 and numbers["error_input"] < 30
    assert numbers["inside_head"] < 0.01
