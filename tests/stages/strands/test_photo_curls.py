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

from hairstudio.core.strands import Strands
from hairstudio.stages.strands.photo_curls import (CurlFit, apply_curls, arc_and_ramp,
                                                    curl_displacement, curl_frames,
                                                    fade_where_seen, fit_curls,
                                                    orientation_coherence, steps_from_seen)
from hairstudio.stages.strands.skinning import padded
from strand_views import SIZE, agreement, cameras_for, orientation_maps

FIT = dict(radii=(0.003, 0.006), pitches=(0.03, 0.04), hands=(-1, 1), phase_count=12,
           jump=0.1, fade=0.02, min_gain=0.05, depth_tolerance=0.002)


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


def test_steps_from_seen_count_along_each_strand_only():
    offsets = np.array([0, 6, 9, 11], dtype=np.int64)
    seen = np.array([0, 0, 1, 0, 0, 1, 0, 0, 0, 1, 0], dtype=bool)
    steps = np.empty(len(seen))
    steps_from_seen(offsets, seen, steps)
    # The middle strand sees nothing: the first strand's seen tip is not its neighbour.
    assert steps.tolist() == [2, 1, 0, 1, 1, 0, np.inf, np.inf, np.inf, 0, 1]


def layers(head, straight):
    """``straight`` and a copy of it 8 mm nearer the head's axis, as one strand set."""
    roots = straight.points[straight.offsets[:-1]].astype(np.float64)
    inward = head.centre - roots
    inward[:, 1] = 0.0
    inward /= np.linalg.norm(inward, axis=1, keepdims=True)
    inner = (straight.points + 0.008 * np.repeat(inward, straight.counts, axis=0)).astype(np.float32)
    both = Strands(np.concatenate([straight.points, inner]),
                   np.concatenate([straight.offsets, straight.offsets[-1] + straight.offsets[1:]]))
    return both, Strands(inner, straight.offsets.copy())


def flattened(strands, head, fade_vertices=4):
    """:func:`fade_where_seen` of a 3 mm curl on every strand, from a scale of 1."""
    fit = CurlFit(0.003, 0.04, 1, np.zeros((len(strands), int(strands.counts.max()))),
                  np.ones(len(strands), bool), 0.3)
    # 5 mm pixels, strands 7.5 mm wide: the outer layer's 12 mm spacing is almost closed.
    return fade_where_seen(strands, curl_displacement(strands, fit, head, FIT["fade"]), head,
                           np.ones(strands.n_points), passes=3, fade_vertices=fade_vertices,
                           pixels_per_metre=200.0)


def test_curls_views_from_all_round_would_see_are_flattened(head, straight):
    """An outer layer of strands hides an inner one 8 mm nearer the scalp: the outer
    layer's curl goes, the inner layer's stays (the same layer alone is flattened), and
    nowhere does the curl end in a kink."""
    both, inner_alone = layers(head, straight)
    scale = flattened(both, head)
    outer, inner = scale[:straight.n_points], scale[straight.n_points:]
    alone = flattened(inner_alone, head)
    assert np.mean(outer == 0.0) > 0.6, np.mean(outer == 0.0)
    assert np.mean(inner) > 2 * np.mean(outer) and np.mean(inner > 0.5) > 0.25, (np.mean(inner), np.mean(outer))
    # What keeps the inner layer curled is the outer one, not the head alone.
    assert np.mean(inner) > np.mean(alone) + 0.15, (np.mean(inner), np.mean(alone))
    # The curl comes back over fade_vertices, never in one step.
    first = np.zeros(both.n_points, dtype=bool)
    first[both.offsets[:-1]] = True
    rise = np.diff(scale)[~first[1:]]
    assert rise.max() <= 0.25 + 1e-9 and rise.min() >= -0.25 - 1e-9


def test_curl_kernels_are_the_numpy_arithmetic_bit_for_bit(head, straight):
    """The frames and the displacement, against the padded-grid numpy they replaced."""
    points, counts = padded(straight)
    live = np.arange(points.shape[1])[None, :] < counts[:, None]
    tangent = np.zeros_like(points)
    tangent[:, 1:-1] = points[:, 2:] - points[:, :-2]
    tangent[:, 0] = points[:, 1] - points[:, 0]
    rows, last = np.arange(len(points)), np.maximum(counts - 1, 1)
    tangent[rows, last] = points[rows, last] - points[rows, last - 1]
    tangent /= np.maximum(np.linalg.norm(tangent, axis=2, keepdims=True), 1e-12)
    outward = np.zeros_like(points)
    outward[live] = head.signed_distance_volume().gradient_direction(points[live], head.centre)
    side = np.cross(tangent, outward)
    side /= np.maximum(np.linalg.norm(side, axis=2, keepdims=True), 1e-12)
    outward = np.cross(side, tangent)
    got_side, got_outward = curl_frames(points, counts, head)
    assert np.array_equal(got_side[live], side[live]) and np.array_equal(got_outward[live], outward[live])
    rng = np.random.default_rng(3)
    fit = CurlFit(0.005, 0.035, -1, rng.uniform(0, 2 * np.pi, points.shape[:2]),
                  rng.random(len(points)) > 0.3, 0.2)
    arc, ramp = arc_and_ramp(points, counts, FIT["fade"])
    angle = 2 * np.pi * arc / fit.pitch + fit.phase
    size = fit.radius * ramp * fit.curled[:, None]
    grid = (size * np.sin(angle))[..., None] * side + (fit.hand * size * np.cos(angle))[..., None] * outward
    column = np.arange(straight.n_points) - np.repeat(straight.offsets[:-1], straight.counts)
    expected = grid[straight.strand_index(), column]
    got = curl_displacement(straight, fit, head, FIT["fade"])
    assert np.abs(got - expected).max() <= 1e-15, np.abs(got - expected).max()
