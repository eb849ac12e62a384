"""Curls from the photos (issue 13, item 4: curls that survive refinement).

The field cannot hold a curl of a few millimetres, so the strands reach ``refine``
straight. Here: straight strands hanging from the back of the reference scalp, and a
"truth" made of the same strands curled (6 mm radius, 4 cm pitch, phases shared by nearby
roots, as the procedural curly hair's clumps share theirs), drawn into four views as
orientation maps. Fitting the straight strands to those maps must find the curl's size and
handedness, and curl them so that their own orientation maps agree with the truth's better
than the straight strands'; a straight truth must leave them straight. Whether hair curls
at all is told by how alike the photos' orientations are within 4 mm: less alike where it
curls.
"""

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.strands import Strands
from hairstudio.head import HeadModel
from hairstudio.render import render_orientation_map
from hairstudio.stages.strands.photo_curls import (CurlFit, apply_curls, fit_curls,
                                                    orientation_coherence)

SIZE = 240
STEP = 0.004
FIT = dict(radii=(0.003, 0.006), pitches=(0.03, 0.04), hands=(-1, 1), phase_count=12,
           jump=0.1, fade=0.02, min_gain=0.05, depth_tolerance=0.002)


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def straight(head):
    """About 120 strands, 16 cm, falling from the back and sides of the scalp 1 cm apart."""
    vertices = head.scalp.vertices.astype(np.float64)
    centre = vertices.mean(axis=0)
    rng = np.random.default_rng(1)
    roots = []
    for index in rng.permutation(len(vertices)):
        p = vertices[index]
        if p[2] > centre[2] - 0.02 or p[1] > vertices[:, 1].max() - 0.03:
            continue  # the face side and the crown
        if all(np.linalg.norm(p - q) > 0.012 for q in roots):
            roots.append(p)
        if len(roots) == 120:
            break
    roots = np.array(roots)
    out = roots - centre
    out[:, 1] = 0.0
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    steps = np.arange(40)[None, :, None] * STEP
    down = np.array([0.0, -1.0, 0.0])
    points = roots[:, None] + 0.004 * out[:, None] + steps * (0.93 * down + 0.37 * out[:, None])
    offsets = np.arange(len(roots) + 1) * points.shape[1]
    return Strands(points.reshape(-1, 3).astype(np.float32), offsets)


def cameras_for(head):
    lower, upper = head.mesh.bounds()
    centre = (lower + upper) / 2.0 + np.array([0.0, -0.05, 0.0])
    return {name: Camera.standard(name, SIZE / 0.36, centre, SIZE, SIZE)
            for name in ("front", "back", "left", "right")}


def orientation_maps(strands, cameras):
    """Per view confidence times (cos, sin) of twice the drawn strands' angle."""
    maps = {}
    for name, camera in cameras.items():
        angle, covered = render_orientation_map(strands, camera, 1.5)
        weight = covered.astype(np.float32)
        maps[name] = np.stack([weight * np.cos(2 * angle), weight * np.sin(2 * angle)])
    return maps


def agreement(strands, truth_maps, cameras) -> float:
    """Mean cos(2 x angle difference) of the strands' drawn orientation with the truth's."""
    total, count = 0.0, 0
    for name, camera in cameras.items():
        angle, covered = render_orientation_map(strands, camera, 1.5)
        cx, sy = truth_maps[name]
        both = covered & (np.hypot(cx, sy) > 0)
        total += float((cx * np.cos(2 * angle) + sy * np.sin(2 * angle))[both].sum())
        count += int(both.sum())
    return total / max(count, 1)


def curled(strands, head, radius, pitch, hand):
    """The strands curled with phases that change slowly across the roots."""
    roots = strands.points[strands.offsets[:-1]].astype(np.float64)
    phase = np.mod(roots @ np.array([1 / 0.05, 1 / 0.07, 1 / 0.06]) * 2 * np.pi, 2 * np.pi)
    length = int(strands.counts.max())
    fit = CurlFit(radius, pitch, hand, np.repeat(phase[:, None], length, axis=1),
                  np.ones(len(strands), bool), 0.0)
    points = apply_curls(strands, fit, head, FIT["fade"])
    return Strands(points.astype(np.float32), strands.offsets.copy())


def test_curls_from_orientation_maps(head, straight):
    cameras = cameras_for(head)
    truth = curled(straight, head, 0.006, 0.04, 1)
    maps = orientation_maps(truth, cameras)
    fit = fit_curls(straight, maps, cameras, head, **FIT)
    assert (fit.radius, fit.pitch, fit.hand) == (0.006, 0.04, 1)
    assert fit.gain > 0.2
    assert fit.curled.all()
    result = Strands(apply_curls(straight, fit, head, FIT["fade"]).astype(np.float32),
                     straight.offsets.copy())
    before, after = agreement(straight, maps, cameras), agreement(result, maps, cameras)
    assert after > before + 0.15, (before, after)


def test_straight_hair_left_alone(head, straight):
    cameras = cameras_for(head)
    maps = orientation_maps(straight, cameras)
    fit = fit_curls(straight, maps, cameras, head, **FIT)
    assert fit.gain < FIT["min_gain"]
    assert not fit.curled.any()
    result = apply_curls(straight, fit, head, FIT["fade"])
    assert np.abs(result - straight.points).max() < 1e-6


def test_coherence_is_lower_where_the_hair_curls(head, straight):
    cameras = cameras_for(head)
    masks = {name: np.ones((SIZE, SIZE), bool) for name in cameras}
    plain = orientation_coherence(orientation_maps(straight, cameras), masks, cameras, 0.004)
    curly = orientation_coherence(orientation_maps(curled(straight, head, 0.006, 0.04, 1), cameras),
                                  masks, cameras, 0.004)
    assert curly < plain - 0.1, (plain, curly)
