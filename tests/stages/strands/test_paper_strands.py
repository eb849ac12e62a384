"""The paper's strands (Sec. 4.4-4.6): smooth-field solves, the RK4 integrator, blue-noise
roots, guides, skinned fill, the mask constraint, helix detail, and the stage switches.

Each test has a known answer: an analytic curve the integrator must follow, a helix whose
radius and pitch the fit must recover, guides that are translated copies of one another so
that a skinned strand has an exact position, masks a strand is known to leave.
"""

import math

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.pipeline import drain
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume
from hairstudio.head import HeadModel
from hairstudio.stages.strands.field import DirectionField
from hairstudio.stages.graph import (FINAL_NODE, GRAPH, STRANDS_NODES, preset_params,
                                     strands_method_overrides)
from hairstudio.stages.strands.grow import GrowParams, fill_from_guides
from hairstudio.stages.strands.guides import (Guides, GuidesParams, blue_noise_samples, cut_tip_hooks,
                                      grow_guides)
from hairstudio.stages.strands.helix import fit_helix
from hairstudio.stages.strands.laplace import conjugate_gradients, grid_laplacian, solve_smooth_field
from hairstudio.stages.strands.mask_constraint import Constrain, ConstrainParams, MaskTest, spread_moves
from hairstudio.stages.strands.refine import Refine, RefineParams, helix_detail
from hairstudio.stages.strands.skinning import SkinnedHair, bind_to_guides, skin_strands
from hairstudio.stages.strands.tracing import integrate_strands

from test_field_grow import angle_degrees, shell_field, unit


# --- helpers ---------------------------------------------------------------------------

def integrate_one(root, heading, direction, spacing, step, steps, order, occupancy=None):
    """Integrate one strand through a field far from any head: its (K, 3) float64 points."""
    out = np.zeros((1, steps + 1, 3), np.float32)
    counts = np.zeros(1, np.int64)
    occupancy = np.ones(direction.shape[:3], np.float32) if occupancy is None else occupancy
    integrate_strands(np.array([root], float), np.array([heading], float),
                      np.ascontiguousarray(direction, np.float32), occupancy, np.zeros(3),
                      float(spacing), np.ones((4, 4, 4), np.float32), np.full(3, 10.0), 0.01,
                      float(step), int(steps), int(order), -1.0, 0.0015, 0.5, 0, 1.0, 1.0, out, counts)
    return out[0, :counts[0]].astype(np.float64)


def rotation_field(n: int, spacing: float, climb: float = 0.0):
    """Unit directions (-(y - c), x - c, climb) about the grid's central z axis, and c."""
    axes = [spacing * np.arange(n)] * 3
    x, y, _ = np.meshgrid(*axes, indexing="ij")
    centre = spacing * (n - 1) / 2
    field = np.stack([-(y - centre), x - centre, np.full_like(x, climb)], axis=-1)
    return unit(field), centre


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def field(head):
    """The shell field of test_field_grow, with a radial normal volume."""
    shell = shell_field(head)
    points = shell.direction.grid_points()
    normal = unit(points - head.centre).reshape(shell.direction.values.shape).astype(np.float32)
    return DirectionField(shell.direction, shell.occupancy,
                          Volume(normal, shell.direction.origin, shell.direction.spacing))


GUIDES = GuidesParams(count=300, step=0.004, seed=1)


@pytest.fixture(scope="module")
def guides(field, head):
    return drain(grow_guides(field, head, GUIDES))


# --- laplace ---------------------------------------------------------------------------

def test_coarse_to_fine_solve_matches_the_exact_minimiser():
    # A box with +x on one face and +y on the opposite one (see test_field_grow).
    domain = np.zeros((34, 22, 22), dtype=bool)
    domain[1:33, 1:21, 1:21] = True
    targets = np.zeros(domain.shape + (3,))
    weights = np.zeros(domain.shape)
    targets[1, 1:21, 1:21] = (1.0, 0.0, 0.0)
    targets[32, 1:21, 1:21] = (0.0, 1.0, 0.0)
    weights[1, 1:21, 1:21] = weights[32, 1:21, 1:21] = 1.0
    laplacian, cells = grid_laplacian(domain)
    index = tuple(cells.T)
    from scipy import sparse
    from scipy.sparse.linalg import spsolve
    system = (laplacian + sparse.diags(weights[index] + 1e-6)).tocsc()
    exact = np.stack([spsolve(system, weights[index] * targets[index + (k,)]) for k in range(3)], axis=1)

    field, used = solve_smooth_field(domain, targets, weights, iterations=200, levels=2, tolerance=1e-8)
    assert len(used) == 3 and (field[~domain] == 0).all()
    # Measured: 2e-9 largest difference (the direct solve to rounding).
    assert np.abs(field[index] - exact).max() < 1e-5
    # Fewer fine iterations than conjugate gradients from zero need for the same residual.
    _, plain = conjugate_gradients(system.tocsr(), weights[index][:, None] * targets[index],
                                   np.zeros((len(cells), 3)), 2000, 1e-8)
    assert used[-1] < plain


def test_normal_volume_of_a_spherical_shell_is_radial():
    # Normals constrained on the outer sphere of a shell only: inside they stay radial.
    n, spacing = 40, 1.0
    grid = np.stack(np.meshgrid(*[np.arange(n) - (n - 1) / 2] * 3, indexing="ij"), axis=-1)
    radius = np.linalg.norm(grid, axis=-1)
    domain = (radius > 8) & (radius < 18)
    outer = domain & (radius > 16.5)
    targets = np.zeros(domain.shape + (3,))
    targets[outer] = unit(grid[outer])
    field, _ = solve_smooth_field(domain, targets, outer.astype(float), iterations=300)
    error = angle_degrees(field[domain], grid[domain])
    # Measured: 0.7 degrees mean, 5.5 largest (the voxel staircase of the sphere).
    assert error.mean() < 2.0 and error.max() < 10.0


# --- integrator ------------------------------------------------------------------------

@pytest.mark.parametrize("climb", [0.0, 0.01])
def test_rk4_follows_the_analytic_curve_and_beats_euler(climb):
    # dp/ds = unit(-(y - c), x - c, climb): at distance r from the axis a circle (climb 0)
    # or a helix, turning by s / sqrt(r^2 + climb^2) and rising by climb times that.
    spacing, radius, step, steps = 0.0025, 0.03, 0.0025, 60
    field, centre = rotation_field(48, spacing, climb)
    rate = 1.0 / math.hypot(radius, climb)

    def analytic(s):
        return np.stack([centre + radius * np.cos(rate * s), centre + radius * np.sin(rate * s),
                         centre - 0.03 + climb * rate * s], axis=-1)

    errors = {}
    for order in (4, 1):
        points = integrate_one(analytic(np.zeros(1))[0], unit([0.0, radius, climb]), field, spacing,
                               step, steps, order)
        assert len(points) == steps + 1
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        errors[order] = np.linalg.norm(points - analytic(arc), axis=1).max()
    # Measured over 15 cm (circle / helix): RK4 0.03 / 0.03 mm (the trilinear field's own
    # error), Euler 3.9 / 3.5 mm.
    assert errors[4] < 0.0003
    assert errors[1] > 10 * errors[4]


def test_integration_stops_where_the_hair_volume_ends():
    spacing = 0.0025
    direction = np.zeros((24, 24, 24, 3), np.float32)
    direction[..., 0] = 1.0
    occupancy = np.zeros((24, 24, 24), np.float32)
    occupancy[:14] = 1.0                                  # hair up to x = 0.0325
    points = integrate_one([0.005, 0.03, 0.03], [1.0, 0.0, 0.0], direction, spacing, 0.002, 40, 4,
                           occupancy)
    assert 0.030 < points[-1, 0] < 0.0335
    assert np.allclose(points[:, 1:], 0.03)


# --- blue noise ------------------------------------------------------------------------

def test_blue_noise_roots_keep_a_minimum_spacing(head):
    count = 1000
    points, faces = blue_noise_samples(head.scalp, count, np.random.default_rng(3))
    assert points.shape == (count, 3) and faces.shape == (count,)
    hexagonal = math.sqrt(2 * head.scalp.face_areas().sum() / (math.sqrt(3) * count))
    from scipy.spatial import cKDTree
    nearest = cKDTree(points).query(points, k=2)[0][:, 1]
    random, _ = head.scalp.sample_surface(count, np.random.default_rng(3))
    random_nearest = cKDTree(random).query(random, k=2)[0][:, 1]
    # Measured: closest pair 0.62 of the hexagonal spacing (uniform random: 0.02), mean
    # nearest neighbour 0.85 (random: 0.41).
    assert nearest.min() > 0.45 * hexagonal
    assert random_nearest.min() < 0.1 * hexagonal
    assert nearest.mean() > 0.75 * hexagonal
    import igl
    squared, _, _ = igl.point_mesh_squared_distance(points, head.scalp.vertices, head.scalp.faces)
    assert np.sqrt(squared).max() < 1e-9


# --- guides ----------------------------------------------------------------------------

def test_a_hook_at_the_tip_is_cut_and_nothing_else():
    step = 0.0025
    down = np.array([0.0, -1.0, 0.0])
    straight = step * np.arange(20)[:, None] * down
    # Three last steps turned 80 degrees (a tip following the volume's floor).
    sideways = np.array([math.sin(math.radians(80)), -math.cos(math.radians(80)), 0.0])
    hooked = np.concatenate([straight, straight[-1] + step * np.arange(1, 4)[:, None] * sideways])
    # The same turn 15 steps before the tip: a bend, not a hook at the tip.
    bent = np.concatenate([straight[:8], straight[7] + step * np.arange(1, 16)[:, None] * sideways])
    # A gentle 2-degree-per-step curve turns 20 degrees in 10 steps: kept.
    angles = np.radians(2.0 * np.arange(20))
    curve = step * np.cumsum(np.stack([np.sin(angles), -np.cos(angles), 0 * angles], axis=1), axis=0)
    strands = Strands.from_list([straight, hooked, bent, curve, straight[:4]])
    cut = cut_tip_hooks(strands, reach_steps=10, max_degrees=25.0)
    assert cut.counts.tolist() == [20, 20, 23, 20, 4]
    assert np.array_equal(cut.points[:20], strands.points[:20])
    assert np.array_equal(cut.points[cut.offsets[1]:cut.offsets[2]], straight.astype(np.float32))
    assert cut_tip_hooks(strands, reach_steps=0, max_degrees=25.0) is strands


def test_guides_start_on_the_scalp_stay_in_the_hair_and_off_the_head(guides, field, head):
    import igl

    strands = guides.strands
    assert len(strands) <= GUIDES.count and len(strands) >= 0.8 * (1 - GUIDES.coverage_fraction) * GUIDES.count
    assert guides.valid.mean() > 0.9
    squared, _, _ = igl.point_mesh_squared_distance(strands.roots.astype(np.float64), head.scalp.vertices,
                                                    head.scalp.faces)
    assert np.sqrt(squared).max() < 1e-3
    points = strands.points.astype(np.float64)
    # Every point after the root keeps the margin (the distance grid's 2 mm, some slack).
    roots = np.zeros(len(points), bool)
    roots[strands.offsets[:-1]] = True
    assert head.signed_distance(points[~roots]).min() > GUIDES.head_margin - 5e-4
    assert field.occupancy.sample(points[~roots]).min() >= 0.5 * GUIDES.inside_level - 1e-4
    # Steps are one step long (the coverage guides' first link joins a backward trace to the
    # scalp and may be longer; smoothing shortens the bent ones a little).
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)[~roots[1:]]
    assert np.median(step) == pytest.approx(GUIDES.step, rel=0.03)


def test_coverage_guides_reach_hair_the_scalp_guides_miss(field, head):
    from hairstudio.stages.strands.guides import uncovered_voxels

    plain = drain(grow_guides(field, head, GuidesParams(count=150, step=0.004, seed=1,
                                                         coverage_fraction=0.0)))
    covered = drain(grow_guides(field, head, GuidesParams(count=150, step=0.004, seed=1,
                                                           coverage_fraction=0.3)))
    radius = GuidesParams().coverage_radius
    assert (len(uncovered_voxels(field.occupancy, covered.strands.points, radius))
            < len(uncovered_voxels(field.occupancy, plain.strands.points, radius)))


# --- skinning --------------------------------------------------------------------------

def test_a_strand_skinned_to_translated_guides_is_their_translated_copy(head):
    # Four copies of one curved guide, shifted along x and z far above the head. Skinned
    # with translated offsets, any root among them gets that curve through the root,
    # whatever the weights; with rotated offsets (linear blend skinning with the guides'
    # transported frames) each guide carries the root as a rigid ribbon: the strand keeps
    # its root's distance to the guide, vertex by vertex.
    t = np.linspace(0.0, 1.0, 40)[:, None]
    curve = np.hstack([0.03 * np.sin(3 * t), -0.2 * t, 0.02 * t ** 2]) + [0.0, 0.6, 0.0]
    shifts = np.array([[0.0, 0, 0], [0.004, 0, 0], [0.0, 0, 0.004], [0.004, 0, 0.004]])
    guides = Strands.from_list([curve + s for s in shifts])
    guide_roots = guides.roots.astype(np.float64)
    roots = np.array([[0.001, 0.6, 0.001], [0.003, 0.6, 0.002], [0.002, 0.6, 0.0035]])
    binding = bind_to_guides(roots, guide_roots, neighbours=3, rotate=False)
    assert np.allclose(binding.weight.sum(axis=1), 1.0) and (binding.weight >= 0).all()
    assert (binding.weight[:, 0] >= binding.weight[:, -1]).all()
    filled = skin_strands(guides, binding, head)
    for k in range(len(roots)):
        expected = curve + (roots[k] - curve[0])
        assert np.abs(filled[k] - expected).max() < 1e-6

    ribbon = skin_strands(guides, bind_to_guides(roots, guide_roots, neighbours=1), head)
    nearest = bind_to_guides(roots, guide_roots, neighbours=1).guide_index[:, 0]
    for k in range(len(roots)):
        offset = np.linalg.norm(ribbon[k] - guides[nearest[k]], axis=1)
        assert np.abs(offset - np.linalg.norm(roots[k] - guide_roots[nearest[k]])).max() < 1e-6
        # and it runs parallel to the guide
        assert angle_degrees(np.diff(ribbon[k], axis=0), np.diff(guides[nearest[k]], axis=0)).max() < 0.5


def test_skinned_fill_strands_follow_their_guides(guides, field, head):
    params = GrowParams(strand_count=1500, step=0.004, seed=2)
    hair = drain(fill_from_guides(guides, head, params, field.occupancy))
    assert isinstance(hair, SkinnedHair)
    assert len(hair.strands) == params.strand_count
    assert len(hair.binding) == params.strand_count - len(hair.guides)
    fill = hair.strands.subset(np.arange(len(hair.guides), len(hair.strands)))
    nearest = hair.binding.guide_index[:, 0]
    from scipy.spatial import cKDTree
    guide_roots = hair.guides.roots.astype(np.float64)
    spacing = np.median(cKDTree(guide_roots).query(guide_roots, k=2)[0][:, 1])
    distances, angles = [], []
    for k in range(0, len(fill), 3):
        strand, guide = fill[k].astype(np.float64), hair.guides[nearest[k]].astype(np.float64)
        n = min(len(strand), len(guide))
        distances.append(np.linalg.norm(strand[:n] - guide[:n], axis=1).max())
        angles.append(np.median(angle_degrees(np.diff(strand[:n], axis=0), np.diff(guide[:n], axis=0))))
    distances, angles = np.array(distances) / spacing, np.array(angles)
    # Measured (guide roots 12 mm apart): a filled strand's farthest vertex from its nearest
    # guide's is 0.63 guide spacings away (median; 1.18 at the 90th percentile; its root is
    # 0.53), and its segments run 2.7 degrees (median; 6.4 at the 90th) off the guide's.
    assert np.median(distances) < 0.9 and np.percentile(distances, 90) < 1.6
    assert np.median(angles) < 4.0 and np.percentile(angles, 90) < 10.0
    # Roots exactly where they were drawn, on the scalp; nothing inside the head.
    fill_roots = fill.points[fill.offsets[:-1]]
    assert np.allclose(fill_roots, hair.binding.roots, atol=1e-6)
    points = hair.strands.points.astype(np.float64)
    assert head.signed_distance(points, bound=0.01)[~np.isnan(head.signed_distance(points, bound=0.01))].min() > -1e-4


def test_neighbouring_roots_give_neighbouring_strands(guides, field, head):
    # The weights fall to zero as a guide leaves the K nearest: a tiny root move is a tiny
    # strand move (no jump when the neighbour set changes).
    roots, _ = head.scalp.sample_surface(400, np.random.default_rng(5))
    kept = guides.strands.subset(np.flatnonzero(guides.valid))
    moved = roots + 1e-5 * unit(np.random.default_rng(6).normal(size=roots.shape))
    a = skin_strands(kept, bind_to_guides(roots, kept.roots.astype(np.float64)), head)
    b = skin_strands(kept, bind_to_guides(moved, kept.roots.astype(np.float64)), head)
    same = a.counts == b.counts
    assert same.mean() > 0.97
    shift = [np.abs(a[k] - b[k]).max() for k in np.flatnonzero(same)]
    assert np.percentile(shift, 99) < 2e-4


# --- mask constraint -------------------------------------------------------------------

def test_mask_constraint_bends_and_cuts_what_leaves_the_masks(head):
    cameras = {name: Camera.standard(name, 1000.0, (0.0, 0.25, 0.0), 200, 200)
               for name in ("front", "left")}
    # Hair allowed in a band |x| < 0.03 seen from the front, |z| < 0.03 from the side.
    masks = {}
    for name, camera in cameras.items():
        u = np.arange(200)
        axis = camera.unproject(np.stack([u, np.full(200, 100.0)], axis=1))[0]
        lateral = np.abs(axis[:, 0] if name == "front" else axis[:, 2])
        masks[name] = np.broadcast_to(lateral < 0.03, (200, 200)).copy()
    # Far above the head (y = 0.25 to 0.33): strands running along x, out of the front band.
    strands = Strands.from_list([np.stack([np.linspace(0.0, 0.05, 11), np.full(11, 0.25 + 0.01 * k),
                                           np.full(11, 0.01)], axis=1) for k in range(8)])
    test = MaskTest(masks, cameras, head)
    before = ~test.allowed_by_all(strands.points.astype(np.float64))
    assert before.sum() > 20

    result = drain(Constrain().run({"strands": strands, "masks": masks, "cameras": cameras,
                                    "head": head}, ConstrainParams()))
    final = result.strands
    assert len(final) == len(strands) and (final.counts >= 2).all()
    assert test.allowed_by_all(final.points.astype(np.float64)).all()
    assert np.array_equal(final.roots, strands.roots)
    counts = result.counts
    assert counts["points_outside"] == before.sum()
    assert counts["points_bent"] + counts["points_cut"] >= counts["points_outside"]
    assert counts["points_outside_after"] == 0
    # Bent points moved only across the view's image (their depth kept).
    moved = final.points[:, 0] < 0.03 + 1e-3            # within a pixel of the band
    assert np.allclose(final.points[:, 2], 0.01, atol=1e-6) and moved.all()

    simple = drain(Constrain().run({"strands": strands, "masks": masks, "cameras": cameras,
                                    "head": head}, ConstrainParams(method="simple")))
    assert simple.strands is strands and simple.counts["points_outside"] == before.sum()


def test_mask_constraint_cuts_a_strand_before_a_jump(head):
    # Masks that allow everything: only the jumps are cut. Strand 0 steps 4 mm, then jumps
    # 3 cm (a skinned strand whose guides part) and goes on; strand 1 has no jump.
    cameras = {"front": Camera.standard("front", 1000.0, (0.0, 0.25, 0.0), 200, 200)}
    masks = {"front": np.ones((200, 200), bool)}
    line = np.stack([np.full(12, 0.0), 0.3 - 0.004 * np.arange(12), np.full(12, 0.01)], axis=1)
    jumped = line.copy()
    jumped[7:, 0] += 0.03
    strands = Strands.from_list([jumped, line + [0.05, 0.0, 0.0]])
    result = drain(Constrain().run({"strands": strands, "masks": masks, "cameras": cameras,
                                    "head": head}, ConstrainParams()))
    final = result.strands
    assert list(final.counts) == [7, 12]
    np.testing.assert_array_equal(final[0], jumped[:7].astype(np.float32))
    np.testing.assert_array_equal(final[1], strands[1])
    assert result.counts["jumps_cut"] == 1 and result.counts["points_outside"] == 0
    longer = drain(Constrain().run({"strands": strands, "masks": masks, "cameras": cameras,
                                    "head": head}, ConstrainParams(max_segment=0.05)))
    assert list(longer.strands.counts) == [12, 12] and longer.counts["jumps_cut"] == 0


def test_a_bent_vertex_carries_its_neighbours_along_smoothly():
    offsets = np.array([0, 6, 16, 20])
    moves = np.zeros((20, 3))
    moved = np.zeros(20, dtype=bool)
    moved[11], moves[11] = True, (0.002, 0.0, 0.0)
    touched = spread_moves(moves, moved, offsets, 6)
    assert np.array_equal(touched, np.arange(6, 16))          # the moved vertex's strand
    share = moves[6:16, 0] / 0.002
    assert share[5] == 1.0 and share[0] == 0.0                 # kept move; the root stays
    assert np.all(np.diff(share[:6]) > 0) and np.all(np.diff(share[5:]) < 0)
    assert share[4] > 0.4 and share[6] > 0.4                   # neighbours follow a good part
    assert not moves[:6].any() and not moves[16:].any() and not moves[:, 1:].any()
    assert np.array_equal(spread_moves(np.zeros((20, 3)), moved, offsets, 0), [11])


# --- helix detail ----------------------------------------------------------------------

@pytest.mark.parametrize("radius, pitch", [(0.004, 0.03), (0.002, 0.05), (0.006, 0.02)])
def test_helix_fit_recovers_radius_and_pitch(radius, pitch):
    s = np.arange(0.0, 0.12, 0.0025)
    axis, normal = unit([0.3, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    side = np.cross(axis, normal)
    phase = 2 * np.pi * s / pitch + 0.7
    points = (s[:, None] * axis + radius * np.cos(phase)[:, None] * side
              + radius * np.sin(phase)[:, None] * normal + [0.1, 0.2, 0.3])
    fit = fit_helix(points, normal)
    # Measured: radius and pitch within 0.1 %.
    assert fit.radius == pytest.approx(radius, rel=0.01)
    assert fit.pitch == pytest.approx(pitch, rel=0.01)
    assert fit.explained > 0.99
    assert abs(abs(fit.axis @ axis) - 1.0) < 0.01


def test_helix_detail_turns_a_planar_wave_into_a_helix_and_leaves_a_straight_guide():
    s = np.arange(0.0, 0.2, 0.0025)
    radius, pitch = 0.003, 0.04
    wave = np.stack([radius * np.cos(2 * np.pi * s / pitch), -s, np.zeros_like(s)], axis=1)
    straight = np.stack([np.zeros_like(s), -s, np.zeros_like(s)], axis=1) + [0.05, 0.0, 0.0]
    guides = Strands.from_list([wave, straight])
    normal = Volume(np.broadcast_to(np.array([0, 0, 1.0], np.float32), (4, 4, 4, 3)).copy(),
                    [-1.0, -1.0, -1.0], 1.0)
    displacement, stats = helix_detail(guides, normal, RefineParams())
    wave_depth, straight_depth = displacement[:len(s)], displacement[len(s):]
    assert np.abs(straight_depth).max() == 0.0
    assert np.abs(wave_depth[:, :2]).max() == 0.0            # only along the normal
    # Away from the ends the refined wave is a helix of the wave's radius about the y axis.
    refined = wave + wave_depth
    middle = slice(8, -8)
    distance_to_axis = np.hypot(refined[middle, 0], refined[middle, 2])
    # Measured: 3.00 +- 0.02 mm.
    assert np.abs(distance_to_axis - radius).max() < 0.0004
    assert stats["pieces_fitted"] >= 5
    assert np.array_equal(displacement[0], np.zeros(3))       # the root stays


def test_refine_carries_the_detail_to_the_fill_and_no_refine_passes_through(guides, field, head):
    hair = drain(fill_from_guides(guides, head, GrowParams(strand_count=800, step=0.004, seed=2),
                                  field.occupancy))
    off = drain(Refine().run({"strands": hair, "field": field, "head": head},
                             RefineParams(enabled=False)))
    assert off is hair
    refined = drain(Refine().run({"strands": hair, "field": field, "head": head}, RefineParams()))
    assert isinstance(refined, SkinnedHair) and len(refined.strands) == len(hair.strands)
    assert np.array_equal(refined.strands.counts, hair.strands.counts)
    assert refined.detail is not None and refined.detail["segments"] >= len(hair.guides)
    # Re-skinning the unchanged guides gives the fill back: the detail is all that moves it.
    again = skin_strands(hair.guides, hair.binding, head, occupancy=field.occupancy,
                         inside_level=GrowParams().pull_level)
    fill = hair.strands.subset(np.arange(len(hair.guides), len(hair.strands)))
    assert np.abs(again.points - fill.points).max() < 1e-6
    assert np.array_equal(refined.strands.roots, hair.strands.roots)


# --- the stage graph -------------------------------------------------------------------

def test_strands_method_selects_every_strand_node():
    overrides = strands_method_overrides("simple")
    assert set(overrides) == set(STRANDS_NODES) and FINAL_NODE in GRAPH
    params = preset_params("full")
    for node in STRANDS_NODES:
        assert params[node].method == "paper"
    assert params["guides"].count == 2500 and params["grow"].strand_count == 30_000
    with pytest.raises(ValueError):
        strands_method_overrides("magic")


def test_simple_method_grows_no_guides_and_keeps_the_strands(field, head):
    assert drain(Guides().run({"field": field, "head": head}, GuidesParams(method="simple"))) is None
