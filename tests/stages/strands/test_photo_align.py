"""Strands turned along the photos' orientation (``refine``'s photo alignment).

Straight strands hang from the back of the reference scalp; the "truth" is the same
strands swung sideways about their roots by 12 degrees, drawn into four views as
orientation maps. Aligning the straight strands to those maps must turn them toward the
truth (their drawn orientation agrees with it nearly as well as the truth's own), keep the
roots where they are and stay near the strands where the maps already agree; the tether
to the strands as grown holds a swing that large mostly back.
"""

import numpy as np
import pytest

from hairstudio.core.strands import Strands
from hairstudio.stages.strands.photo_align import align_to_photos, smoothed_orientation
from hairstudio.stages.strands.refine import off_head_from_roots
from strand_views import agreement, cameras_for, orientation_maps

ALIGN = dict(scale=0.006, stiffness=1e-4, outward_stiffness=0.003, bend=0.01, depth_tolerance=0.003,
             iterations=2)


def swung(strands: Strands, degrees: float) -> Strands:
    """Each strand turned about its root around the world z axis."""
    angle = np.radians(degrees)
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0.0],
                         [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    roots = np.repeat(strands.roots.astype(np.float64), strands.counts, axis=0)
    points = roots + (strands.points - roots) @ rotation.T
    return Strands(points.astype(np.float32), strands.offsets.copy())


def test_smoothed_orientation_keeps_a_uniform_angle():
    theta = np.radians(30.0)
    view = np.stack([np.full((40, 40), np.cos(2 * theta)), np.full((40, 40), np.sin(2 * theta))])
    angle, weight = smoothed_orientation(view.astype(np.float32), 3.0)
    assert np.allclose(angle[10:30, 10:30], theta, atol=1e-5)
    assert np.allclose(weight[10:30, 10:30], 1.0, atol=1e-4)


def test_strands_turn_toward_the_photos(head, straight):
    cameras = cameras_for(head)
    truth = swung(straight, 12.0)
    maps = orientation_maps(truth, cameras)
    # A loose tether (the default holds a 16 cm strand's tip within about a centimetre,
    # and keeps it from sliding off the hair's layer: it corrects a few degrees).
    points, stats = align_to_photos(straight, maps, cameras, head,
                                    **{**ALIGN, "stiffness": 1e-6, "outward_stiffness": 0.0})
    aligned = Strands(points.astype(np.float32), straight.offsets.copy())
    before, after, best = (agreement(s, maps, cameras) for s in (straight, aligned, truth))
    # cos(2 x 12 degrees) = 0.91 in the back view; the side views barely see the swing.
    assert after > before + 0.4 * (best - before), (before, after, best)
    assert stats["align_constraints"] > 1000
    assert np.abs(aligned.roots - straight.roots).max() < 1e-7
    # The tips moved sideways toward the truth's (16 cm strands: about 3 cm apart).
    gap_before = np.linalg.norm(straight.tips - truth.tips, axis=1).mean()
    gap_after = np.linalg.norm(aligned.tips - truth.tips, axis=1).mean()
    assert gap_after < 0.6 * gap_before, (gap_before, gap_after)


def test_the_tether_holds_a_long_swing_back(head, straight):
    cameras = cameras_for(head)
    maps = orientation_maps(swung(straight, 12.0), cameras)
    loose, _ = align_to_photos(straight, maps, cameras, head, **{**ALIGN, "stiffness": 1e-6})
    tight, _ = align_to_photos(straight, maps, cameras, head, **ALIGN)
    rest = straight.points.astype(np.float64)
    moved = [np.linalg.norm(points - rest, axis=1).mean() for points in (tight, loose)]
    assert moved[0] < 0.5 * moved[1], moved


def test_strands_that_agree_stay(head, straight):
    cameras = cameras_for(head)
    points, stats = align_to_photos(straight, orientation_maps(straight, cameras), cameras,
                                    head, **ALIGN)
    assert stats["align_mean_mm"] < 0.5
    assert np.abs(points - straight.points).max() < 0.004


def test_no_views_no_change(head, straight):
    points, stats = align_to_photos(straight, {}, {}, head, **ALIGN)
    assert stats == {"align_constraints": 0, "align_mean_mm": 0.0}
    assert np.array_equal(points, straight.points.astype(np.float64))


def test_refine_pushes_moved_vertices_off_the_head_but_keeps_the_roots(head, straight):
    # Every vertex pulled 1 mm toward the head's centre: the roots (on the scalp) would be
    # pushed 1.5 mm out with the rest (a kink at every root, fixed in session 13).
    inward = straight.points - 0.001 * (straight.points - head.centre) / np.linalg.norm(
        straight.points - head.centre, axis=1, keepdims=True)
    moved = off_head_from_roots(inward.astype(np.float64), straight, head, 0.0015)
    roots = straight.offsets[:-1]
    assert np.array_equal(moved[roots], straight.points[roots].astype(np.float64))
    distance = head.signed_distance_volume().sample(np.delete(moved, roots, axis=0), fill=1.0)
    assert distance.min() > 0.0014


def test_no_tether_is_refused(head, straight):
    cameras = cameras_for(head)
    with pytest.raises(ValueError, match="stiffness"):
        align_to_photos(straight, orientation_maps(straight, cameras), cameras, head,
                        **{**ALIGN, "stiffness": 0.0})
