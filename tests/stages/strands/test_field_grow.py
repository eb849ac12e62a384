"""Direction field, strand growth and tracing, strand smoothing, and lifting 2D orientations.

The growth tests run on a hand-built field (a 3 cm shell around the reference head on a 4 mm
grid) so they do not depend on the stages before ``grow``.
"""

import inspect
import math

import igl
import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.pipeline import drain
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume
from hairstudio.head import HeadModel
from hairstudio.stages.strands.field import DirectionField, solve_direction_field
from hairstudio.stages.strands.grow import GrowParams, grow_strands
from hairstudio.stages.orientation.orient import crown_of, growth_prior, lift_to_tangent_plane
from hairstudio.stages.strands.refine import smooth_strands
from hairstudio.stages.strands.tracing import trace_strands


# --- helpers ---------------------------------------------------------------------------

def angle_degrees(a, b) -> np.ndarray:
    """Angles between rows of a and b (broadcast), degrees."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    cosine = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def segment_vectors(strands: Strands) -> tuple[np.ndarray, np.ndarray]:
    """(S, 3) float64 segment vectors and (S,) bool: segment s continues segment s - 1."""
    points = strands.points.astype(np.float64)
    seg = strands.segments()
    vectors = points[seg[:, 1]] - points[seg[:, 0]]
    continues = np.zeros(len(seg), dtype=bool)
    continues[1:] = seg[1:, 0] == seg[:-1, 1]
    return vectors, continues


def turning_angles(strands: Strands) -> np.ndarray:
    """Angles between consecutive segments of every strand, degrees."""
    vectors, continues = segment_vectors(strands)
    return angle_degrees(vectors[1:][continues[1:]], vectors[:-1][continues[1:]])


def index_in_strand(strands: Strands) -> np.ndarray:
    """(M,) int64 position of each point along its strand (0 at the root)."""
    return np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], strands.counts)


def head_normals(head, points, h: float = 0.002) -> np.ndarray:
    """Outward unit normals from central differences of the head's distance grid."""
    distance = head.signed_distance_volume()
    gradient = np.stack([distance.sample(points + h * e, fill=1.0) - distance.sample(points - h * e, fill=1.0)
                         for e in np.eye(3)], axis=1)
    return unit(gradient)


SHELL_SPACING = 0.004
SHELL_THICKNESS = 0.03
SHELL_FLOOR_Y = -0.05


def shell_field(head) -> DirectionField:
    """Hair in a 3 cm shell around the head above y = -0.05, flowing down along the head.

    Directions: the growth prior (away from the crown, a little down) projected onto the
    head's tangent plane, tilted outward near the scalp so strands can leave it.
    """
    lower, upper = head.mesh.bounds()
    pad = SHELL_THICKNESS + 0.005
    grid = Volume.around([lower[0] - pad, SHELL_FLOOR_Y - 0.01, lower[2] - pad], upper + pad,
                         SHELL_SPACING)
    points = grid.grid_points()
    distance = head.signed_distance_volume().sample(points, fill=1.0)
    hair = (distance > 0) & (distance < SHELL_THICKNESS) & (points[:, 1] > SHELL_FLOOR_Y)
    normal = head_normals(head, points)
    prior = growth_prior(points, crown_of(head), 0.3)
    tangent = unit(prior - (prior * normal).sum(axis=1, keepdims=True) * normal)
    lift = 0.7 * np.clip(1.0 - distance / 0.01, 0.0, 1.0)[:, None]
    direction = unit(tangent + lift * normal)
    direction[~hair] = 0.0
    return DirectionField(Volume(direction.reshape(grid.shape + (3,)).astype(np.float32), grid.origin,
                                 grid.spacing),
                          Volume(hair.reshape(grid.shape).astype(np.float32), grid.origin, grid.spacing))


def trace_one(root, root_normal, direction, occupancy, spacing, step, max_steps=40,
              max_turn_degrees=37.0):
    """Trace one strand through a small field far from any head; its (K, 3) points.

    Arguments are passed by the kernel's parameter names, so optional tuning parameters it
    may grow (e.g. ``stiffness``, ``inside_level``) take neutral values.
    """
    out = np.zeros((1, max_steps + 1, 3), np.float32)
    counts = np.zeros(1, np.int64)
    values = {
        "roots": np.array([root], dtype=np.float64),
        "root_normals": np.array([root_normal], dtype=np.float64),
        "direction": np.ascontiguousarray(direction, dtype=np.float32),
        "occupancy": np.ascontiguousarray(occupancy, dtype=np.float32),
        "field_origin": np.zeros(3), "field_spacing": float(spacing),
        "head_distance": np.ones((4, 4, 4), np.float32),   # +1 m everywhere: no head near
        "head_origin": np.full(3, 10.0), "head_spacing": 0.01,
        "step": float(step), "max_steps": int(max_steps),
        "cos_max_turn": math.cos(math.radians(max_turn_degrees)), "head_margin": 0.0015,
        "stiffness": 0.0, "inside_level": 0.5,
        "out_points": out, "out_counts": counts,
    }
    names = inspect.signature(trace_strands.py_func).parameters
    trace_strands(*[values[name] for name in names])
    return out[0, :counts[0]].astype(np.float64)


# --- fixtures --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def field(head):
    return shell_field(head)


# The tracer's own guarantees (step length, turns) are checked without the fill, whose
# strands join a root to a backward-traced path (tested on their own below).
GROW = GrowParams(strand_count=500, step=0.004, seed=1, fill_fraction=0.0)
# Occupancy above which the tracer counts a point as in the hair (0.5 unless GrowParams says).
INSIDE_LEVEL = getattr(GROW, "inside_level", 0.5)


@pytest.fixture(scope="module")
def grown(field, head):
    return drain(grow_strands(field, head, GROW))


# --- solve_direction_field -------------------------------------------------------------

def test_direction_field_blends_between_constraints_on_opposite_faces():
    # A 16 x 10 x 10 box inside a larger grid; x = first layer says +x, last layer says +y.
    domain = np.zeros((18, 12, 12), dtype=bool)
    domain[1:17, 1:11, 1:11] = True
    targets = np.zeros(domain.shape + (3,))
    weights = np.zeros(domain.shape)
    targets[1, 1:11, 1:11] = (1.0, 0.0, 0.0)
    targets[16, 1:11, 1:11] = (0.0, 1.0, 0.0)
    weights[1, 1:11, 1:11] = weights[16, 1:11, 1:11] = 1.0

    field = solve_direction_field(domain, targets, weights, iterations=300)

    assert field.shape == domain.shape + (3,) and field.dtype == np.float32
    length = np.linalg.norm(field, axis=-1)
    assert np.allclose(length[domain], 1.0, atol=1e-5)
    assert (field[~domain] == 0).all()
    ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    # With unit weights the smoothness term pulls the constrained layers a little: for a
    # 16-voxel chain the exact answer is atan(1/16) = 3.58 degrees off (measured 3.58).
    assert angle_degrees(field[1, 1:11, 1:11], ex).max() < 5.0
    assert angle_degrees(field[16, 1:11, 1:11], ey).max() < 5.0
    # Halfway the direction lies between the two (exact: 41.6 / 48.4 degrees at x = 8).
    middle = field[8:10, 1:11, 1:11].reshape(-1, 3)
    assert np.abs(angle_degrees(middle, ex) - 45.0).max() < 10.0
    assert np.abs(angle_degrees(middle, ey) - 45.0).max() < 10.0
    assert np.abs(middle[:, 2]).max() < 1e-4
    # It turns steadily from +x to +y, the same across each layer.
    along = np.array([angle_degrees(field[i, 1:11, 1:11], ex).mean() for i in range(1, 17)])
    assert np.all(np.diff(along) > 2.0)
    assert angle_degrees(field[1:17, 1:11, 1:11], field[1:17, 5:6, 5:6]).max() < 0.01


def test_direction_field_of_a_constant_constraint_is_constant():
    direction = unit([1.0, 2.0, -0.5])
    domain = np.ones((16, 10, 10), dtype=bool)
    targets = np.zeros(domain.shape + (3,))
    weights = np.zeros(domain.shape)
    targets[:, :, 0] = direction
    weights[:, :, 0] = 1.0
    field = solve_direction_field(domain, targets, weights, iterations=300)
    error = angle_degrees(field, direction)
    # Measured: 0.003 degrees mean, 0.014 largest.
    assert error.mean() < 2.0
    assert error.max() < 5.0


# --- grow ------------------------------------------------------------------------------

def test_grow_strands_start_on_the_scalp_and_stay_in_the_hair(grown, field, head):
    assert isinstance(grown, Strands)
    assert len(grown) == GROW.strand_count
    assert grown.counts.min() >= 2
    assert grown.lengths().min() >= GROW.min_length - 1e-6
    assert grown.lengths().max() <= GROW.max_length + GROW.step

    squared, _, _ = igl.point_mesh_squared_distance(grown.roots.astype(np.float64), head.scalp.vertices,
                                                    head.scalp.faces)
    assert np.sqrt(squared).max() < 1e-3

    points = grown.points.astype(np.float64)
    assert head.signed_distance(points).min() > -1e-4

    # Strands end where they would leave the hair volume (the first two steps, leaving the
    # scalp, at half the level: see the test below).
    occupancy = field.occupancy.sample(points)
    checked = index_in_strand(grown) >= 3
    assert occupancy[checked].min() >= INSIDE_LEVEL - 1e-4

    vectors, continues = segment_vectors(grown)
    step = np.linalg.norm(vectors, axis=1)
    assert step.max() <= GROW.step * 1.01 and step.min() >= GROW.step * 0.99

    # Away from the hair volume's boundary (where steps slide along it) no turn is sharper
    # than max_turn_degrees; the test below checks the boundary too.
    turns = turning_angles(grown)
    corner = grown.segments()[:, 0][1:][continues[1:]]       # the point each turn is made at
    h = field.occupancy.spacing
    near_boundary = np.min([field.occupancy.sample(points[corner] + h * e)
                            for e in np.r_[np.eye(3), -np.eye(3)]], axis=0) < 0.5
    assert near_boundary.mean() < 0.2
    assert turns[~near_boundary].max() <= GROW.max_turn_degrees + 0.5


def test_grow_every_point_after_the_root_is_in_the_hair(grown, field):
    # Before the fix: 6 strands of 3 points rooted at the nape left the shell's floor.
    occupancy = field.occupancy.sample(grown.points.astype(np.float64))
    index = index_in_strand(grown)
    assert occupancy[index >= 1].min() >= 0.5 * INSIDE_LEVEL - 1e-4
    assert occupancy[index >= 3].min() >= INSIDE_LEVEL - 1e-4


def test_grow_turns_no_sharper_than_max_turn(grown):
    # Before the fix: 484 of 15202 turns over 37 degrees, where steps slid along the floor.
    assert turning_angles(grown).max() <= GROW.max_turn_degrees + 0.5


def test_grow_is_reproducible_by_seed(grown, field, head):
    again = drain(grow_strands(field, head, GROW))
    assert np.array_equal(again.points, grown.points)
    assert np.array_equal(again.offsets, grown.offsets)
    other = drain(grow_strands(field, head, GrowParams(strand_count=500, step=0.004, seed=2,
                                                       fill_fraction=0.0)))
    assert len(other) == 500
    assert not np.allclose(other.roots, grown.roots)
    # Different roots, same scalp: the root clouds cover it alike.
    assert np.abs(other.roots.mean(axis=0) - grown.roots.mean(axis=0)).max() < 0.01


def test_grow_in_an_empty_hair_volume_grows_nothing_at_the_default_step(field, head):
    empty = DirectionField(field.direction, Volume(np.zeros_like(field.occupancy.values),
                                                   field.occupancy.origin, field.occupancy.spacing))
    strands = drain(grow_strands(empty, head, GrowParams(strand_count=50, seed=1)))
    assert len(strands) == 0


def test_grow_in_an_empty_hair_volume_grows_nothing_at_a_coarse_step(field, head):
    empty = DirectionField(field.direction, Volume(np.zeros_like(field.occupancy.values),
                                                   field.occupancy.origin, field.occupancy.spacing))
    strands = drain(grow_strands(empty, head, GrowParams(strand_count=50, step=0.005, seed=1)))
    assert len(strands) == 0      # before the fix: 50 strands of 3 points


# --- tracing ---------------------------------------------------------------------------

def test_trace_follows_a_gently_curving_field_and_stops_at_a_sharp_turn():
    # Directions rotate about +z around the grid's centre axis: circles in x-y.
    spacing = 0.0025
    n = 40
    axes = [spacing * np.arange(n)] * 3
    x, y, _ = np.meshgrid(*axes, indexing="ij")
    centre = spacing * (n - 1) / 2
    circle = np.stack([-(y - centre), x - centre, np.zeros_like(x)], axis=-1)
    circle = unit(circle)
    occupancy = np.ones((n, n, n), np.float32)
    points = trace_one([centre + 0.03, centre, centre], [0.0, 1.0, 0.0], circle, occupancy, spacing,
                       step=0.002, max_steps=60)
    assert len(points) == 61                    # never turned too sharply, never left
    radius = np.linalg.norm(points[:, :2] - centre, axis=1)
    assert np.abs(radius - 0.03).max() < 0.004
    strands = Strands.from_list([points])
    assert turning_angles(strands).max() < 10.0

    # The field flips from +x to -y (a 90 degree turn) between x = 0.03 and 0.0325: the
    # strand ends there (after at most a small bend where the interpolated field turns).
    turn = np.zeros((n, n, n, 3), np.float32)
    turn[..., 0] = 1.0
    turn[13:, :, :] = (0.0, -1.0, 0.0)
    points = trace_one([0.005, 0.05, 0.05], [1.0, 0.0, 0.0], turn, occupancy, spacing, step=0.002)
    assert 0.028 < points[-1, 0] < 0.034
    assert np.abs(points[:, 1] - 0.05).max() < 0.002 and np.allclose(points[:, 2], 0.05)
    assert turning_angles(Strands.from_list([points])).max() < 37.0


def test_trace_sliding_along_the_boundary_respects_max_turn():
    # Minimal case: hair above y = 0.02, a field heading down at 27 degrees from vertical.
    spacing = 0.0025
    shape = (24, 24, 24)
    occupancy = np.zeros(shape, np.float32)
    occupancy[:, 8:, :] = 1.0
    heading = unit([0.5, -1.0, 0.0])
    direction = np.broadcast_to(heading.astype(np.float32), shape + (3,))
    points = trace_one([0.01, 0.05, 0.03], heading, direction, occupancy, spacing, step=spacing)
    # Measured: 13 straight steps, then one step along the floor (+x), 63.4 degrees off.
    assert turning_angles(Strands.from_list([points])).max() <= 37.0


# --- smooth_strands --------------------------------------------------------------------

def test_smooth_strands_keeps_ends_and_straightens_zig_zags(head):
    # Far above the head (outside its distance grid): nothing stops the smoothing.
    i = np.arange(15)
    zig_zag = np.stack([0.004 * i, 0.3 + 0.003 * (-1.0) ** i, 0.002 * i], axis=1)
    second = zig_zag[::-1] + [0.0, 0.0, 0.05]
    pair = np.array([[0.1, 0.3, 0.0], [0.11, 0.31, 0.0]])
    strands = Strands.from_list([zig_zag, pair, second])
    smoothed = smooth_strands(strands, 3, head, 0.0015)

    assert np.array_equal(smoothed.offsets, strands.offsets)
    assert np.array_equal(smoothed.roots, strands.roots)
    assert np.array_equal(smoothed.tips, strands.tips)
    assert np.array_equal(smoothed[1], strands[1])      # no interior point: unchanged
    before, after = turning_angles(strands), turning_angles(smoothed)
    assert after.mean() < 0.5 * before.mean(), (before.mean(), after.mean())
    # Interior points move, but stay near the strand's axis.
    assert not np.allclose(smoothed[0][1:-1], strands[0][1:-1])
    assert np.abs(smoothed[0][:, 1] - 0.3).max() <= 0.003 + 1e-6
    # The input is not modified.
    assert np.array_equal(strands[0], zig_zag.astype(np.float32))


def test_smooth_strands_never_cuts_through_the_head(head):
    # Coarse strands draped over the crown, 5 mm off the head: smoothing them freely would
    # pull the middle points (their neighbours' chord) into the skull.
    crown = crown_of(head)
    centre = head.centre
    radius = np.linalg.norm(crown - centre) + 0.005
    strands = []
    for tilt in np.radians([-30.0, 0.0, 30.0]):
        theta = np.radians(np.linspace(-75, 75, 7))
        arc = np.stack([np.sin(theta), np.cos(theta) * np.cos(tilt), np.cos(theta) * np.sin(tilt)], axis=1)
        strands.append(centre + radius * arc)
    strands = Strands.from_list(strands)
    start = strands.points.astype(np.float64)
    assert head.signed_distance(start).min() > 0.0015

    free = start.copy()              # what the smoothing would do with no head in the way
    for _ in range(3):
        interior = np.flatnonzero(~np.isin(np.arange(len(free)),
                                           np.r_[strands.offsets[:-1], strands.offsets[1:] - 1]))
        free[interior] = 0.5 * free[interior] + 0.25 * (free[interior - 1] + free[interior + 1])
    assert head.signed_distance(free).min() < -0.005        # the set-up bites

    smoothed = smooth_strands(strands, 3, head, 0.0015)
    distance = head.signed_distance(smoothed.points.astype(np.float64))
    assert distance.min() > 0.0015 - 3e-4                  # 2 mm distance grid: some slack
    assert np.array_equal(smoothed.roots, strands.roots) and np.array_equal(smoothed.tips, strands.tips)


def test_smooth_strands_matches_the_numpy_passes_bit_for_bit(head):
    # The numba passes against the plain numpy ones they replaced (all vertices of a pass
    # smoothed from its start; a vertex stays where its new place is within the margin).
    rng = np.random.default_rng(3)
    roots = head.scalp.vertices[rng.choice(len(head.scalp.vertices), 40)]
    drop = np.linspace(0.0, 0.12, 30)[None, :, None] * np.array([0.0, -1.0, 0.4])
    points = roots[:, None, :] + drop + rng.normal(0.0, 0.002, (40, 30, 3))
    strands = Strands(points.reshape(-1, 3).astype(np.float32), np.arange(0, 40 * 30 + 1, 30))
    expected = strands.points.astype(np.float64)
    interior = np.flatnonzero(~np.isin(np.arange(len(expected)),
                                       np.r_[strands.offsets[:-1], strands.offsets[1:] - 1]))
    distance = head.signed_distance_volume()
    for _ in range(5):
        moved = 0.5 * expected[interior] + 0.25 * (expected[interior - 1] + expected[interior + 1])
        safe = distance.sample(moved, fill=1.0) > 0.0015
        expected[interior[safe]] = moved[safe]
    assert not safe.all()                                   # the head stops some vertices
    smoothed = smooth_strands(strands, 5, head, 0.0015)
    assert np.array_equal(smoothed.points, expected.astype(np.float32))


# --- lift_to_tangent_plane -------------------------------------------------------------

@pytest.mark.parametrize("view", ["front", "back", "left", "right", "front_left"])
def test_lift_to_tangent_plane_projects_back_to_the_image_angle(view):
    camera = Camera.standard(view, 500.0, (0.0, 0.0, 0.0), 200, 200)
    rng = np.random.default_rng(7)
    count = 400
    angle = rng.uniform(0.0, np.pi, count)
    # Random normals facing the camera (at least 20 degrees off grazing).
    normals = unit(rng.normal(size=(count, 3)))
    toward = -(normals @ camera.direction)
    normals[toward < 0] *= -1.0
    keep = np.abs(normals @ camera.direction) > np.sin(np.radians(20.0))
    angle, normals = angle[keep], normals[keep]
    assert len(angle) > 200

    lifted = lift_to_tangent_plane(angle, camera, normals)

    assert lifted.shape == (len(angle), 3)
    assert np.allclose(np.linalg.norm(lifted, axis=1), 1.0)
    assert np.abs((lifted * normals).sum(axis=1)).max() < 1e-9
    du, dv = camera.project_directions(lifted).T
    back = np.arctan2(-dv, du) % np.pi
    error = np.abs((back - angle + np.pi / 2) % np.pi - np.pi / 2)
    assert np.degrees(error).max() < 1e-6


def test_lift_to_tangent_plane_on_a_face_seen_head_on_is_the_image_direction():
    camera = Camera.standard("front", 500.0, (0.0, 0.0, 0.0), 200, 200)
    angle = np.radians([0.0, 30.0, 90.0, 150.0])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))       # facing the front camera
    lifted = lift_to_tangent_plane(angle, camera, normals)
    expected = np.stack([np.cos(angle), np.sin(angle), np.zeros(4)], axis=1)  # +u = +x, up = +y
    assert np.allclose(np.abs((lifted * expected).sum(axis=1)), 1.0)


def test_growth_prior_points_away_from_the_crown_and_down(head):
    crown = crown_of(head)
    points = np.array([crown + [0.05, -0.02, 0.0], crown + [0.0, -0.05, -0.06], crown + [0.0, 0.02, 0.0]])
    prior = growth_prior(points, crown, 0.3)
    assert np.allclose(np.linalg.norm(prior, axis=1), 1.0)
    assert prior[0, 0] > 0.8 and prior[1, 2] < -0.5
    assert (prior[:2, 1] < 0).all()
    # The bias leans every direction downward compared with "away from the crown".
    assert (prior[:2, 1] < unit(points - crown)[:2, 1]).all()
    assert np.allclose(prior[2], [0.0, 1.0, 0.0])      # straight up from the crown stays up


def test_fill_strands_reach_missed_hair_from_the_scalp(field, head):
    import igl

    from hairstudio.stages.strands.grow import uncovered_hair

    sparse = GrowParams(strand_count=150, step=0.004, seed=1, fill_fraction=0.0)
    filled_params = GrowParams(strand_count=150, step=0.004, seed=1, fill_fraction=0.5)
    plain = drain(grow_strands(field, head, sparse))
    filled = drain(grow_strands(field, head, filled_params))
    assert len(filled) == len(plain) == 150
    # The fill covers hair the plain strands missed.
    assert len(uncovered_hair(filled.points, field.occupancy)) < len(uncovered_hair(plain.points, field.occupancy))
    # Every strand still starts on the scalp, and no point enters the head.
    squared, _, _ = igl.point_mesh_squared_distance(filled.roots.astype(np.float64), head.scalp.vertices,
                                                    head.scalp.faces)
    assert np.sqrt(squared).max() < 1e-3
    assert head.signed_distance(filled.points.astype(np.float64)).min() > -1e-4


def test_normalised_kernel_is_the_numpy_arithmetic_bit_for_bit():
    """The fields' unit vectors from one numba pass, the same float32 bits as numpy's norm,
    division and cast, also at zero and just around the 1e-9 cut."""
    from hairstudio.stages.strands.laplace import normalised

    rng = np.random.default_rng(8)
    field = rng.standard_normal((9, 10, 11, 3))
    field[rng.random(field.shape[:3]) < 0.3] = 0.0
    field[0, 0, :3] = [[1e-10, 0, 0], [3e-10, 4e-10, 0], [6e-10, 8e-10, 0]]
    length = np.linalg.norm(field, axis=-1, keepdims=True)
    expected = np.where(length > 1e-9, field / np.maximum(length, 1e-9), 0.0).astype(np.float32)
    result = normalised(field)
    assert result.dtype == np.float32
    np.testing.assert_array_equal(result, expected)
    # Other inputs (float32, not contiguous) take numpy's path.
    np.testing.assert_array_equal(normalised(field[::2]), expected[::2])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_splat_is_numpys_weighted_bincount_bit_for_bit(dtype):
    """The texels' weighted directions summed per voxel in one pass, the same float64
    sums (in the texels' order) as ``np.bincount`` per channel, also for float32 texels
    (the direction texture's), whose products numpy rounds to float32 first."""
    from hairstudio.stages.strands.field import _splat

    rng = np.random.default_rng(9)
    shape = (7, 8, 9)
    index = np.stack([rng.integers(0, n, 5000) for n in shape], axis=1)
    vectors = rng.standard_normal((5000, 3)).astype(dtype)
    weights = rng.random(5000).astype(dtype)
    flat = np.ravel_multi_index(index.T, shape)
    size = int(np.prod(shape))
    vector_sum, weight_sum = _splat(shape, index, vectors, weights)
    for k in range(3):
        np.testing.assert_array_equal(
            vector_sum[..., k].ravel(), np.bincount(flat, weights=weights * vectors[:, k], minlength=size))
    np.testing.assert_array_equal(weight_sum.ravel(), np.bincount(flat, weights=weights, minlength=size))


@pytest.mark.parametrize("shape", [(9, 10, 7), (8, 8, 8)])
def test_coarsening_sums_the_children_as_numpy_does(shape):
    """The multigrid's coarser targets from one numba pass: NumPy's block sums bit for
    bit, odd edges included."""
    from hairstudio.stages.strands.laplace import _coarsen

    rng = np.random.default_rng(10)
    domain = rng.random(shape) < 0.6
    targets, weights = rng.standard_normal(shape + (3,)), rng.random(shape)
    coarse_domain, coarse_targets, coarse_weights = _coarsen(domain, targets, weights)
    pad = [(0, s % 2) for s in shape]
    half = tuple((s + s % 2) // 2 for s in shape)
    split = np.pad(targets, pad + [(0, 0)]).reshape(half[0], 2, half[1], 2, half[2], 2, 3)
    np.testing.assert_array_equal(coarse_targets, 0.5 * split.sum(axis=(1, 3, 5)))
    assert coarse_domain.shape == coarse_weights.shape == half
