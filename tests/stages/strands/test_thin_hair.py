"""Hair lying thin on the head (issue 13: the bun's bald patches).

The field's scalp constraint sat one voxel above the scalp and pointed along its normal. In
hair a few millimetres thick that voxel layer is most of the hair, so the whole layer pointed
out of the scalp: guides rose straight out and left it within three steps (the bun at
``preview``: median guide 12 mm, input IoU 0.73). The constraint now leans toward the hair's
flow (``scalp_tilt_degrees``), and a guide's first step may turn from the root's normal by
more than a bend. Here: an 8 mm shell of hair over the reference scalp, flowing along it from
the crown, on the ``preview`` grid, built and traced by the stages' own functions. Its texels
cover the whole shell with full confidence, so the normal constraint does less harm than on
the bun (guides 30 mm long instead of 12), but the same way.
"""

import types

import igl
import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from hairstudio.core.pipeline import drain
from hairstudio.core.volume import Volume
from hairstudio.head import HeadModel
from hairstudio.stages.orientation.orient import crown_of, growth_prior
from hairstudio.stages.strands.field import (DirectionField, FieldParams, direction_constraints,
                                             scalp_targets)
from hairstudio.stages.strands.guides import GuidesParams, grow_guides
from hairstudio.stages.strands.laplace import normalised, solve_smooth_field
from hairstudio.stages.strands.tracing import integrate_strands

from test_field_grow import angle_degrees, head_normals, unit

SPACING = 0.004
THICKNESS = 0.008


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def make_thin_hair(head):
    """(grid, hair, domain, surface, directions): an 8 mm shell over the scalp, its outer
    surface's texels flowing away from the crown along the head."""
    lower, upper = head.scalp.bounds()
    grid = Volume.around(lower - 0.02, upper + 0.02, SPACING, margin=3)
    points = grid.grid_points()
    head_distance = head.signed_distance_volume().sample(points, fill=1.0)
    scalp_distance = np.sqrt(igl.point_mesh_squared_distance(points, head.scalp.vertices,
                                                             head.scalp.faces)[0])
    hair = ((head_distance > 0) & (scalp_distance < THICKNESS)).reshape(grid.shape)
    domain = (ndimage.binary_dilation(hair, iterations=2)
              & (head_distance.reshape(grid.shape) > -SPACING))
    base, faces = head.scalp.sample_surface(40_000, np.random.default_rng(3))
    normals = head.scalp.face_normals()[faces]
    texels = base + THICKNESS * normals
    prior = growth_prior(texels, crown_of(head), 0.3)
    flow = unit(prior - (prior * normals).sum(axis=1, keepdims=True) * normals)
    surface = types.SimpleNamespace(positions=texels.astype(np.float32),
                                    valid=np.ones(len(texels), bool))
    directions = types.SimpleNamespace(direction=flow.astype(np.float32),
                                       confidence=np.ones(len(texels), np.float32))
    return grid, hair, domain, surface, directions


@pytest.fixture(scope="module")
def thin_hair(head):
    return make_thin_hair(head)


def thin_field(thin_hair, head, tilt: float) -> DirectionField:
    grid, hair, domain, surface, directions = thin_hair
    params = FieldParams(spacing=SPACING, scalp_weight=0.2, scalp_tilt_degrees=tilt)
    targets, weights = direction_constraints(grid, domain, surface, directions, head, params)
    field, _ = solve_smooth_field(domain, targets, weights, params.solver_iterations,
                                  params.solver_levels, params.solver_tolerance)
    return DirectionField(Volume(normalised(field).astype(np.float32), grid.origin, grid.spacing),
                          Volume(hair.astype(np.float32), grid.origin, grid.spacing))


GUIDES = GuidesParams(count=400, step=SPACING, coverage_fraction=0.0, seed=2)


def guide_numbers(field, head):
    """(median guide length in metres, share of the hair voxels within 6 mm of a guide)."""
    guides = drain(grow_guides(field, head, GUIDES))
    hair = np.argwhere(field.occupancy.values > 0.5)
    centres = field.occupancy.origin + SPACING * hair
    distance, _ = cKDTree(guides.strands.points.astype(np.float64)).query(centres)
    return float(np.median(guides.strands.lengths())), float(np.mean(distance < 0.006))


def test_scalp_targets_lean_from_the_normal_toward_the_flow():
    grid = Volume(np.zeros((4, 4, 4), np.float32), np.zeros(3), 0.01)
    texel_sum = np.zeros((4, 4, 4, 3))
    texel_weight = np.zeros((4, 4, 4))
    texel_sum[2, 2, 2] = [0.0, 2.0, 2.0]         # a flow along +z, half of it along the normal
    texel_weight[2, 2, 2] = 2.0
    texel_sum[0, 0, 0] = [0.0, 1.0, 0.0]         # a flow along the normal: no tangent to lean to
    texel_weight[0, 0, 0] = 1.0
    normals = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    points = np.array([[0.02, 0.018, 0.02], [0.0, 0.002, 0.0]])
    for tilt in (0.0, 30.0, 75.0, 90.0):
        targets = scalp_targets(normals, points, grid, texel_sum, texel_weight, tilt)
        np.testing.assert_allclose(np.linalg.norm(targets, axis=1), 1.0, atol=1e-12)
        assert angle_degrees(targets[0], normals[0]) == pytest.approx(tilt, abs=1e-9)
        assert targets[0, 0] == pytest.approx(0.0, abs=1e-12) and targets[0, 2] >= 0.0
        np.testing.assert_allclose(targets[1], normals[1], atol=1e-12)


def test_thin_hair_field_lies_along_the_head_with_a_leaning_scalp_constraint(thin_hair, head):
    grid, hair, *_ = thin_hair
    centres = grid.origin + SPACING * np.argwhere(hair)
    normals = head_normals(head, centres)
    off_head = {}
    for tilt in (0.0, 75.0):
        field = thin_field(thin_hair, head, tilt)
        direction = field.direction.values[hair]
        off_head[tilt] = np.median(90.0 - angle_degrees(direction, normals))
    # Along the normal the layer points out of the head (measured: 14.8 degrees off it, median);
    # leaning 75 degrees, it lies along the head (measured: 2.9 degrees).
    assert off_head[0.0] > 10.0
    assert off_head[75.0] < 6.0


def test_guides_cover_hair_that_lies_thin_on_the_head(thin_hair, head):
    before = guide_numbers(thin_field(thin_hair, head, 0.0), head)
    after = guide_numbers(thin_field(thin_hair, head, 75.0), head)
    # Measured: median guide 30 mm -> 66 mm, hair within 6 mm of a guide 92.7 % -> 96.3 %.
    assert before[0] < 0.04 and after[0] > 0.055
    assert after[1] > 0.95 and after[1] > before[1] + 0.02


def test_a_guides_first_step_may_turn_from_the_roots_heading_and_later_ones_may_not():
    n, spacing, step = 24, 0.004, 0.004
    direction = np.zeros((n, n, n, 3), np.float32)
    direction[..., 0] = 1.0                      # along +x ...
    direction[14:, ..., 0] = 0.0                 # ... then, from x = 56 mm on, along +y
    direction[14:, ..., 1] = 1.0
    out = np.zeros((1, 31, 3), np.float32)
    counts = np.zeros(1, np.int64)
    root = np.array([[0.02, 0.02, 0.048]])
    heading = np.array([[0.0, 0.0, 1.0]])        # the root's normal, square to the field
    integrate_strands(root, heading, direction, np.ones((n, n, n), np.float32), np.zeros(3),
                      spacing, np.ones((4, 4, 4), np.float32), np.full(3, 10.0), 0.01, step, 30,
                      4, np.cos(np.radians(37.0)), 0.0015, 0.5, 0, 1.0, 1.0, out, counts)
    points = out[0, :counts[0]].astype(np.float64)
    # The first step turns 90 degrees from the heading onto the field; the strand then runs
    # along +x and ends where the field turns by 90 degrees under it (two voxels of blend).
    assert counts[0] > 5
    np.testing.assert_allclose(points[:, 1:], np.broadcast_to([0.02, 0.048], (len(points), 2)),
                               atol=1e-3)
    assert 0.04 < points[-1, 0] < 0.06



def ways_back_ending_at(end):
    """A stand-in for ``trace_guides``: every way back ends at ``end``, every way on is one
    step."""
    def traced(field, head, seeds, headings, params, backward=False, **_):
        points = np.zeros((len(seeds), 3, 3), np.float32)
        points[:, 0] = seeds
        points[:, 1] = end if backward else seeds + params.step * headings
        return points, np.full(len(seeds), 2, np.int64)
    return traced


def test_coverage_guides_continue_a_guide_where_the_way_back_misses_the_scalp(thin_hair, head,
                                                                            monkeypatch):
    """Where a coverage guide's way back ends off the scalp but near a guide (a bun's coil:
    the guides stop at its base, and no way back from the coil reaches the scalp), the new
    guide continues that guide: its root, its path to the nearest vertex, then the seed's."""
    import dataclasses

    from hairstudio.stages.strands import guides as guides_module

    field = thin_field(thin_hair, head, 75.0)
    root, normal = head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])], np.array([0, 1, 0])
    guide = (root + 0.004 * np.arange(12)[:, None] * normal).astype(np.float32)
    joint = guide[6] + np.array([0.003, 0.0, 0.0], np.float32)   # 3 mm off its seventh vertex

    monkeypatch.setattr(guides_module, "trace_guides", ways_back_ending_at(joint))
    made = {}
    for radius in (0.0, 0.005):
        params = dataclasses.replace(GUIDES, coverage_join_radius=radius, coverage_root_reach=0.0)
        made[radius] = guides_module.coverage_guides(field, head, [guide], normal[None], 20,
                                                     params, np.random.default_rng(0))
    assert made[0.0][0] == []                   # off the scalp and not joined: dropped
    polylines, normals = made[0.005]
    assert len(polylines) == 20
    for line in polylines:
        np.testing.assert_array_equal(line[:7], guide[:7])
        np.testing.assert_array_equal(line[7], joint)
    np.testing.assert_array_equal(normals, np.repeat(normal[None], 20, axis=0))


def test_coverage_guides_root_a_way_back_that_leaves_the_hair_short_of_the_scalp(thin_hair, head,
                                                                                   monkeypatch):
    """Where a coverage guide's way back leaves the hair volume 2 cm off the scalp (a bob's
    bulge at the side) and near no guide, ``coverage_root_reach`` roots it at the nearest
    scalp point, joined to there by a straight bridge in steps no longer than a step."""
    import dataclasses

    from hairstudio.stages.strands import guides as guides_module

    field = thin_field(thin_hair, head, 75.0)
    root, normal = head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])], np.array([0, 1, 0])
    end = (root + 0.02 * normal).astype(np.float32)
    guide = (root + 0.004 * np.arange(12)[:, None] * normal).astype(np.float32)

    monkeypatch.setattr(guides_module, "trace_guides", ways_back_ending_at(end))
    made = {}
    for reach in (0.0, 0.01, 0.03):
        params = dataclasses.replace(GUIDES, coverage_join_radius=0.0, coverage_root_reach=reach)
        made[reach] = guides_module.coverage_guides(field, head, [guide], normal[None], 20,
                                                    params, np.random.default_rng(0))
    assert made[0.0][0] == [] and made[0.01][0] == []     # too far: dropped
    polylines, normals = made[0.03]
    assert len(polylines) == 20
    for line in polylines:
        gap = np.sqrt(igl.point_mesh_squared_distance(line[:1].astype(np.float64),
                                                      head.scalp.vertices, head.scalp.faces)[0])
        assert gap[0] < 1e-6                                   # rooted on the scalp
        bridge = line[:np.flatnonzero((line == end).all(axis=1))[0] + 1]
        steps = np.linalg.norm(np.diff(bridge, axis=0), axis=1)
        assert len(bridge) >= 3 and steps.max() <= GUIDES.step + 1e-6
        direction = (bridge[-1] - bridge[0]) / np.linalg.norm(bridge[-1] - bridge[0])
        np.testing.assert_allclose(np.cross(bridge[1:-1] - bridge[0], direction), 0, atol=1e-6)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
