"""The texture synthesis on the (small) sample: holes, melding, seeds, cancellation."""

import dataclasses
import time

import cv2
import numpy as np
import pytest

from hairstudio.core.capture import Capture
from hairstudio.core.errors import Cancelled
from hairstudio.database.procedural import HairStyle
from hairstudio.reconstruction import load_database, load_inputs
from hairstudio.resources import make_sample
from hairstudio.stages.graph import build_pipeline
from hairstudio.stages.surface.remesh import Surface
from hairstudio.stages.surface.synthesis.multisource import iterations_per_scale
from hairstudio.stages.surface.synthesis.poisson import texel_neighbours
from hairstudio.stages.surface.synthesize import Synthesize, SynthesizeParams

QUICK = SynthesizeParams(iterations=(2, 1, 1))


@pytest.fixture(scope="module")
def small_case(small_sample):
    """The small sample's capture, head, preview results up to the remeshed surface, and the
    pipeline (its cache holds them)."""
    capture, head = load_inputs(small_sample / "cameras.json")
    pipeline = build_pipeline(capture, head, "preview", database=load_database("database"))
    results = pipeline.compute("remesh")
    return capture, head, results, pipeline


def synthesize(capture, head, results, params=QUICK, views=None):
    views = views or capture.names
    inputs = {"surface": results["remesh"], "head": head,
              "capture": Capture(tuple(capture.view(n) for n in views)),
              "masks": {n: results["segment"][n] for n in views},
              "cameras": {n: results["cameras"][n] for n in views}}
    return drain_stage(Synthesize().run(inputs, params))


def drain_stage(run):
    previews = 0
    while True:
        try:
            progress = next(run)
        except StopIteration as finished:
            return finished.value, previews
        previews += progress.preview is not None


def local_contrast(texture, valid):
    """Per texel, the mean absolute difference to its surface neighbours (grey levels)."""
    grey = texture.astype(np.float32).mean(axis=2)[valid]
    positions = np.zeros(valid.shape + (3,), np.float32)
    rows, cols = np.nonzero(valid)
    positions[rows, cols] = np.stack([cols, rows, np.zeros_like(rows)], axis=1)
    neighbours, _ = texel_neighbours(valid, positions, max_distance=1.5)
    has = neighbours >= 0
    difference = np.where(has, np.abs(grey[:, None] - grey[np.maximum(neighbours, 0)]), 0)
    return difference.sum(axis=1) / np.maximum(has.sum(axis=1), 1)


def test_three_photos_leave_no_blank_or_smeared_region(small_case):
    capture, head, results, pipeline = small_case
    surface = results["remesh"]
    views = ["front", "back", "right"]                  # no left photo
    texture, previews = synthesize(capture, head, results, views=views)
    blend, _ = synthesize(capture, head, results, SynthesizeParams(method="blend"), views=views)
    valid = surface.valid
    unseen = valid & ~texture.seen
    assert unseen.sum() > 0.03 * valid.sum()           # the left side is really missing
    iterations = sum(iterations_per_scale(QUICK.iterations, len(surface.levels)))
    assert previews >= iterations                       # one texture per iteration at least
    assert texture.covered[valid].all() and not blend.covered[unseen].any()
    # The blend leaves the unseen texels blank (but for its 8-texel border dilation); the
    # synthesis fills them with hair.
    assert np.all(blend.color[unseen] == 0, axis=1).mean() > 0.5
    grey = texture.color.astype(np.float32).mean(axis=2)
    hair_grey = grey[valid & texture.seen]
    assert np.all(grey[unseen] > 0.5 * np.percentile(hair_grey, 1))
    assert abs(np.median(grey[unseen]) - np.median(hair_grey)) < 0.25 * np.median(hair_grey)
    # Not smeared: the filled region has hair-like contrast, not a smooth smudge.
    contrast = local_contrast(texture.color, valid)
    seen_flat = (valid & texture.seen)[valid]
    assert np.median(contrast[~seen_flat]) > 0.5 * np.median(contrast[seen_flat])


def coarse_scales(results, count=2):
    """The results with a surface cut down to its ``count`` coarsest scales (fast tests)."""
    surface = results["remesh"]
    last = surface.levels[count - 1]
    cut = Surface(surface.mesh, last.face_id, last.positions, last.texel_normals,
                  surface.levels[:count])
    return {**results, "remesh": cut}


def test_same_seed_same_texture_other_seed_differs(small_case):
    capture, head, results, pipeline = small_case
    results = coarse_scales(results)
    first, _ = synthesize(capture, head, results, SynthesizeParams(iterations=(2, 1), seed=4))
    again, _ = synthesize(capture, head, results, SynthesizeParams(iterations=(2, 1), seed=4))
    other, _ = synthesize(capture, head, results, SynthesizeParams(iterations=(2, 1), seed=5))
    assert np.array_equal(first.color, again.color)
    assert not np.array_equal(first.color, other.color)


def test_cancel_stops_the_synthesis_quickly(small_case):
    pipeline = small_case[3]
    requested = {}

    def should_stop():
        return "at" in requested

    events = pipeline.run("synthesize", should_stop)
    with pytest.raises(Cancelled):
        for event in events:
            if event.node == "synthesize" and event.progress.preview is not None and not requested:
                requested["at"] = time.perf_counter()
    assert time.perf_counter() - requested["at"] < 0.5
    assert not pipeline.is_cached("synthesize")       # a cancelled stage leaves no result


@pytest.fixture(scope="module")
def melded(small_case, tmp_path_factory):
    """Front photo of the sample, back photo of another hairstyle of another colour."""
    capture, head, results, pipeline = small_case
    other_dir = tmp_path_factory.mktemp("other-style")
    make_sample(other_dir, strand_count=2500, size=capture.views[0].camera.width,
                style=HairStyle(length=0.22, parting="centre", volume=0.014, wave_amplitude=0.0),
                seed=11, hair_color=(150, 110, 60))
    other, _ = load_inputs(other_dir / "cameras.json")
    views = (capture.view("front"), other.view("back"))
    two = Capture(views)
    masks = {"front": results["segment"]["front"], "back": other.view("back").hair_mask}
    cameras = {"front": results["cameras"]["front"], "back": other.view("back").camera}
    inputs = {"surface": results["remesh"], "head": head, "capture": two, "masks": masks,
              "cameras": cameras}
    texture, _ = drain_stage(Synthesize().run(inputs, QUICK))
    blend, _ = drain_stage(Synthesize().run(inputs, SynthesizeParams(method="blend")))
    return results["remesh"], texture, blend


def seam_and_interior_energy(surface, texture):
    """Mean squared colour step between neighbouring texels (low-passed texture) in a band
    where the front and back views meet (normal nearly sideways) and in the interiors."""
    valid = surface.valid
    colour = texture.color.astype(np.float32)
    # Low-pass inside the charts so hair detail does not hide a colour seam.
    weight = cv2.GaussianBlur(valid.astype(np.float32), (0, 0), 2.0)
    smooth = cv2.GaussianBlur(colour * valid[..., None], (0, 0), 2.0) / np.maximum(weight, 1e-3)[..., None]
    flat = smooth[valid]
    neighbours, _ = texel_neighbours(valid, surface.positions)
    has = neighbours >= 0
    step = np.where(has, ((flat[:, None, :] - flat[np.maximum(neighbours, 0)]) ** 2).sum(-1), 0)
    energy = step.sum(axis=1) / np.maximum(has.sum(axis=1), 1)
    nz = surface.normals[valid][:, 2]
    seam = np.abs(nz) < 0.15
    interior = np.abs(nz) > 0.6
    return energy[seam].mean(), energy[interior].mean()


def test_melding_two_hairstyles_leaves_no_seam(melded):
    surface, texture, blend = melded
    seam, interior = seam_and_interior_energy(surface, texture)
    assert seam < 1.5 * interior
    # Both hairs' colours are in the result: front texels brown, back texels lighter.
    valid = surface.valid
    nz = surface.normals[valid][:, 2]
    grey = texture.color[valid].astype(np.float32).mean(axis=1)
    assert np.median(grey[nz < -0.7]) > np.median(grey[nz > 0.7]) + 10


def test_synthesised_texture_gives_more_confident_orientations_than_the_blend(small_case):
    """Paper Sec. 4.2: the synthesis is what the direction field is read from; over the
    surface its strands are found with more confidence than in the projected blend."""
    from hairstudio.stages.orientation.orient import Orient
    from hairstudio.stages.graph import preset_params

    capture, head, results, pipeline = small_case
    surface = results["remesh"]
    confidence = {}
    for method in ("blend", "synthesis"):
        params = dataclasses.replace(preset_params("preview")["synthesize"], method=method)
        texture, _ = synthesize(capture, head, results, params)
        inputs = {"surface": surface, "texture": texture, "capture": capture, "head": head,
                  "masks": results["segment"], "cameras": results["cameras"]}
        directions, _ = drain_stage(Orient().run(inputs, preset_params("preview")["orient"]))
        confidence[method] = float(directions.confidence[surface.valid].mean())
    assert confidence["synthesis"] > confidence["blend"] + 0.02, confidence
