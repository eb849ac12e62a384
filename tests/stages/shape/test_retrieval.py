"""Database retrieval (paper Eq. 1): the right model comes first, and fast."""

import time

import numpy as np
import pytest

from hairstudio.core.camera import Camera, STANDARD_VIEWS
from hairstudio.database import HairDatabase
from hairstudio.eval.masks import visible_hair_mask
from hairstudio.head import HeadModel
from hairstudio.stages.shape.retrieval import RetrievalViews, score_models, scaled_camera
from hairstudio.stages.shape.retrieve import search_database

SIZE = 200
SCALE = 500.0  # pixels per metre: 200 px span 0.4 m
CENTRE = (0.0, -0.03, 0.0)


@pytest.fixture(scope="module")
def database():
    return HairDatabase.load(progress=False)


def perturbed(direction, degrees, rng):
    """``direction`` turned by ``degrees`` about a random axis across it."""
    direction = np.asarray(direction, float)
    axis = np.cross(direction, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(degrees)
    return direction * np.cos(angle) + np.cross(axis, direction) * np.sin(angle)


def test_top1_accuracy_with_cameras_off_by_five_degrees(database):
    head = HeadModel.reference()
    rng = np.random.default_rng(12)
    picks = rng.choice(len(database), size=min(30, len(database)), replace=False)
    hits = 0
    for index in picks:
        model = database[int(index)]
        cameras = {name: Camera.standard(name, SCALE, CENTRE, SIZE, SIZE,
                                         direction=perturbed(direction, 5.0, rng))
                   for name, direction in STANDARD_VIEWS.items()}
        # The input masks are drawn from the model's strands, not its voxels.
        masks = {name: visible_hair_mask(model.strands, camera, head.mesh, width_px=1.0)
                 for name, camera in cameras.items()}
        ranking = search_database(database, masks, cameras, head, resolution=SIZE, top_k=3)
        hits += database[ranking[0][0]].id == model.id
    assert hits / len(picks) >= 0.9, f"top-1 {hits} of {len(picks)}"


def test_scoring_160_models_in_four_views_is_fast(database):
    """Time the kernel on 160 models (the test database's models repeated)."""
    points, offsets, spacing = database.surface_voxels()
    counts = np.diff(offsets)
    repeat = int(np.ceil(160 / len(counts)))
    many_points = np.concatenate([points] * repeat)
    many_offsets = np.concatenate([[0], np.cumsum(np.tile(counts, repeat))])[:161]
    head = HeadModel.reference()
    cameras = {name: Camera.standard(name, 2000.0, CENTRE, 800, 800) for name in STANDARD_VIEWS}
    masks = {name: np.zeros((800, 800), bool) for name in cameras}
    for mask in masks.values():
        mask[200:500, 250:550] = True
    views = RetrievalViews(masks, cameras, head, resolution=160)
    score_models(views, many_points[:offsets[2]], many_offsets[:3], spacing)  # compile
    started = time.perf_counter()
    scores = score_models(views, many_points, many_offsets, spacing)
    elapsed = time.perf_counter() - started
    assert len(scores) == 160 and np.isfinite(scores).all()
    assert elapsed < 2.0  # the benchmark target is 1 s at preview; tests run on a busy machine


def test_scaled_camera_keeps_pixel_centres():
    camera = Camera.standard("front", 2000.0, CENTRE, 800, 800)
    small = scaled_camera(camera, 0.25)
    point = np.array([[0.01, 0.02, 0.03]])
    assert small.width == 200
    assert np.allclose(small.project(point), (camera.project(point) + 0.5) * 0.25 - 0.5)
