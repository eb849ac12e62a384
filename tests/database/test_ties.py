"""Ponytails and buns: hair tied at the back of the head (``HairStyle.tie``)."""

import numpy as np
import pytest

from hairstudio.database.procedural import HairStyle, grow_style, tie_point
from hairstudio.database.store import build_procedural
from hairstudio.head import HeadModel

GATHER = 0.012  # procedural._GATHER_RADIUS


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def _first_near_tie(strands, tie):
    """Per strand the index (within it) of its first vertex within the gather radius, or -1."""
    firsts = []
    for s in range(len(strands)):
        points = strands.points[strands.offsets[s]:strands.offsets[s + 1]]
        near = np.flatnonzero(np.linalg.norm(points - tie, axis=1) < GATHER + 0.004)
        firsts.append(near[0] if len(near) else -1)
    return np.array(firsts)


def test_a_ponytail_gathers_every_strand_and_hangs_from_the_tie(head):
    style = HairStyle(length=0.3, parting="none", volume=0.006, lift=0.002, tie="ponytail",
                      tie_height=0.03)
    strands = grow_style(head, style, 600, seed=1)
    tie, normal = tie_point(head, 0.03)
    assert abs(tie[1] - 0.03) < 0.012 and tie[2] < -0.08 and normal[2] < -0.7  # behind the head
    firsts = _first_near_tie(strands, tie)
    assert (firsts >= 0).mean() >= 0.97  # every strand goes through the tie
    # Below the tie: one tail, a few centimetres across, hanging about its length down.
    below = strands.points[strands.points[:, 1] < tie[1] - 0.11]  # below the nape
    assert np.abs(below[:, 0]).max() < 0.06
    tips = strands.points[strands.offsets[1:] - 1]
    assert np.median(tie[1] - tips[:, 1]) == pytest.approx(0.3, abs=0.06)  # less its first bend
    # Never inside the head or the bust (the tail rests on the back).
    depth = head.signed_distance(strands.points.astype(np.float64), bound=0.01)
    assert np.nanmin(depth) > -1e-4
    # The tail is as wide across (x) as it is deep (z): a round bundle, not a ribbon.
    mid = below[np.abs(below[:, 1] - (tie[1] - 0.15)) < 0.01]
    assert 0.4 < np.ptp(mid[:, 2]) / np.ptp(mid[:, 0]) < 2.5


def test_a_bun_winds_the_hair_around_the_tie(head):
    style = HairStyle(length=0.18, parting="none", volume=0.005, lift=0.002, tie="bun", tie_height=0.07)
    strands = grow_style(head, style, 600, seed=2)
    tie, normal = tie_point(head, 0.07)
    assert (_first_near_tie(strands, tie) >= 0).mean() >= 0.97
    tips = strands.points[strands.offsets[1:] - 1]
    # Every tip ends in the bun: within 4.5 cm of the tie, out from the head, not hanging.
    assert np.linalg.norm(tips - tie, axis=1).max() < 0.045
    assert ((tips - tie) @ normal).min() > -0.01
    assert tips[:, 1].min() > tie[1] - 0.05  # nothing hangs


def test_a_tie_where_the_head_has_no_surface_is_an_error(head):
    with pytest.raises(ValueError, match="tie height"):
        tie_point(head, 0.5)


def test_the_build_is_the_same_in_worker_processes():
    one = build_procedural(3, progress=False, workers=1)
    two = build_procedural(3, progress=False, workers=2)
    for a, b in zip(one, two):
        assert a.id == b.id and np.array_equal(a.strands.points, b.strands.points)
        assert np.array_equal(a.packed_occupancy.bits, b.packed_occupancy.bits)
