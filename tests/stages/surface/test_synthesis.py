"""The texture synthesis's pieces on scenes with known answers: a textured plane seen by
an orthographic camera, where the exact correspondence of every surface point is known."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.capture import Capture, View
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import drain
from hairstudio.stages.surface.synthesis import patchmatch, voting
from hairstudio.stages.surface.synthesis.frames import hash_uniform, tangent_frames
from hairstudio.stages.surface.synthesis.patches import patch_layout, ring_scan_order, one_ring
from hairstudio.stages.surface.synthesis.poisson import ScreenedPoisson, texel_neighbours
from hairstudio.stages.surface.synthesis.sources import source_stack, view_geometry
from shapes import box_mesh

SIZE = 120            # pixels
SCALE = 600.0         # pixels per metre: the image spans 0.2 m
PATCH = 5


def plane_mesh(tilt_degrees: float = 0.0, half: float = 0.07, step: float = 0.005) -> TriangleMesh:
    """A square grid in the plane z = 0 facing +z (towards a front camera), turned about y."""
    ticks = np.arange(-half, half + 1e-9, step)
    x, y = np.meshgrid(ticks, ticks)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    n = len(ticks)
    faces = []
    for r in range(n - 1):
        for c in range(n - 1):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            faces += [[a, b, e], [a, e, d]]
    angle = np.radians(tilt_degrees)
    turn = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    return TriangleMesh(vertices @ turn.T, np.array(faces))


def front_camera() -> Camera:
    return Camera.standard("front", SCALE, (0.0, 0.0, 0.0), SIZE, SIZE)


def far_head():
    """A head that hides nothing: a small box far behind the plane."""
    box = box_mesh((-0.01, -0.01, -0.5), (0.01, 0.01, -0.48))
    return SimpleNamespace(mesh=box, occluder=box)


def noise_photo(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise = rng.uniform(0, 255, (SIZE, SIZE, 3)).astype(np.float32)
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 1.5) * 3 - 255, 0, 255).astype(np.uint8)


def scene(tilt_degrees=0.0, mask=None, seed=0, texel_step=0.0015):
    """Plane, camera, photo, texels on the plane and the sources."""
    mesh = plane_mesh(tilt_degrees)
    camera = front_camera()
    photo = noise_photo(seed)
    hair_mask = np.ones((SIZE, SIZE), bool) if mask is None else mask
    capture = Capture((View("front", camera, photo, hair_mask),))
    ticks = np.arange(-0.06, 0.06 + 1e-9, texel_step)
    x, y = np.meshgrid(ticks, ticks)
    flat = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    angle = np.radians(tilt_degrees)
    turn = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    texel_xyz = flat @ turn.T
    texel_normal = np.tile(turn @ np.array([0.0, 0.0, 1.0]), (len(texel_xyz), 1))
    geometry = {"front": view_geometry(mesh, far_head(), camera)}
    sources = source_stack(capture, {"front": hair_mask}, {"front": camera}, geometry, texel_xyz,
                           texel_normal, texel_size=1.0 / SCALE)
    return SimpleNamespace(mesh=mesh, camera=camera, photo=photo, capture=capture, texel_xyz=texel_xyz,
                           texel_normal=texel_normal, sources=sources, grid=x.shape)


def test_tangent_frames_follow_the_paper_and_are_orthonormal():
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])
    frames = tangent_frames(normals)
    for frame, normal in zip(frames, normals):
        assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(frame), 1.0)
        assert np.allclose(frame[2], normal)
    # tangent = normalize(normal x +y) where defined
    assert np.allclose(frames[0, 0], np.cross([0, 0, 1], [0, 1, 0]))
    assert np.allclose(frames[1, 0], np.cross([1, 0, 0], [0, 1, 0]))


def test_hash_uniform_is_uniform_and_repeatable():
    values = np.array([hash_uniform(3, k, 1, 2) for k in range(20000)])
    assert values.min() >= 0 and values.max() < 1
    assert abs(values.mean() - 0.5) < 0.01
    assert hash_uniform(3, 5, 1, 2) == hash_uniform(3, 5, 1, 2) != hash_uniform(4, 5, 1, 2)


@pytest.mark.parametrize("tilt, in_source", [(0.0, True), (30.0, True), (60.0, False)])
def test_source_region_needs_a_frontal_view(tilt, in_source):
    case = scene(tilt)
    seen = case.sources.texel_seen[0]
    assert seen.mean() > 0.95                       # all visible and in the mask
    assert case.sources.texel_in_source[0][seen].mean() == (1.0 if in_source else 0.0)


def test_source_region_stops_at_the_mask_and_behind_an_occluder():
    mask = np.zeros((SIZE, SIZE), bool)
    mask[:, : SIZE // 2] = True                      # left half of the image only
    case = scene(0.0, mask=mask)
    u = case.sources.projection[0][:, 0]
    in_source = case.sources.texel_in_source[0]
    assert in_source[u < SIZE / 2 - 1].all() and not in_source[u > SIZE / 2 + 1].any()
    # A head in front of the plane's right half hides it.
    box = box_mesh((0.0, -0.1, 0.02), (0.1, 0.1, 0.05))
    head = SimpleNamespace(mesh=box, occluder=box)
    camera = front_camera()
    geometry = {"front": view_geometry(case.mesh, head, camera)}
    capture = Capture((View("front", camera, case.photo, np.ones((SIZE, SIZE), bool)),))
    hidden = source_stack(capture, {"front": np.ones((SIZE, SIZE), bool)}, {"front": camera},
                          geometry, case.texel_xyz, case.texel_normal, 1.0 / SCALE)
    x = case.texel_xyz[:, 0]
    assert hidden.texel_in_source[0][x < -0.002].all() and not hidden.texel_seen[0][x > 0.002].any()


@pytest.mark.parametrize("tilt", [0.0, 35.0])
def test_propagation_through_the_frame_transform_is_exact_on_a_plane(tilt):
    case = scene(tilt)
    frames = case.sources.frame_maps
    rng = np.random.default_rng(1)
    mesh_frames = tangent_frames(np.tile(case.mesh.vertex_normals()[0], (2, 1)))
    for _ in range(20):
        # two points on the plane a few millimetres apart
        k_point = case.texel_xyz[rng.integers(len(case.texel_xyz) // 3, 2 * len(case.texel_xyz) // 3)]
        offset = mesh_frames[0, 0] * rng.uniform(-0.006, 0.006) + mesh_frames[0, 1] * rng.uniform(-0.006, 0.006)
        j_point = k_point + offset
        both = np.stack([j_point, k_point])
        shift = rng.uniform(-4, 4, 2)               # the field is a translation of the image
        g_k = case.camera.project(k_point[None])[0] + shift
        dx, dy, dn = patchmatch.frame_offset(both[0], both[1:], mesh_frames[1:], 0)
        g_j = patchmatch.propagated_pixel(frames, case.sources.sizes, 0, g_k[0], g_k[1], 0.0, 1.0,
                                          dx, dy, dn)
        expected = case.camera.project(j_point[None])[0] + shift
        assert np.allclose(g_j, expected, atol=1e-3)
    # A rotated, scaled patch transform turns and scales the tangent offset.
    g = patchmatch.propagated_pixel(frames, case.sources.sizes, 0, 60.0, 60.0, np.pi / 2, 1.1,
                                    0.01, 0.0, 0.0)
    turned = case.camera.P[:, :3] @ (1.1 * 0.01 * mesh_frames[0, 1])
    assert np.allclose(np.array(g) - 60.0, turned, atol=1e-3)


def plane_layout(case, spacing=0.006):
    grid = plane_mesh(0.0, half=0.055, step=spacing)
    return patch_layout(grid.vertices, grid.vertex_normals(), grid.faces, case.texel_xyz,
                        case.texel_normal, 2 * spacing / PATCH, PATCH)


def targets_of(layout, colour):
    targets = np.zeros((layout.n_vertices, PATCH * PATCH, 3), np.float32)
    patchmatch.read_target_patches(layout.vertex_start, layout.vertex_entries, layout.entry_texel,
                                   layout.entry_pixel, layout.pixel_texels, colour, targets)
    weights = (layout.pixel_texels > 0).astype(np.float32)
    return targets, weights, weights.sum(axis=1)


def test_patches_cover_every_texel_and_read_the_texture():
    case = scene(0.0)
    layout = plane_layout(case)
    covered = np.diff(layout.texel_start)
    inner = np.abs(case.texel_xyz[:, :2]).max(axis=1) < 0.05
    assert covered[inner].min() >= 2              # patches overlap
    assert np.all(layout.entry_gamma >= 0.5)
    assert np.all(np.abs(layout.entry_ab) <= PATCH / 2 + 1e-5)
    # A linear texture read into a patch gives the patch pixels' own positions.
    colour = np.stack([case.texel_xyz[:, 0], case.texel_xyz[:, 1], np.zeros(len(case.texel_xyz))],
                      axis=1).astype(np.float32) * 1000
    targets, weights, _ = targets_of(layout, colour)
    j = int(np.argmin(np.linalg.norm(layout.vertices, axis=1)))
    expected = (layout.vertices[j][None] + layout.pixel_size
                * (layout.offsets[:, :1] * layout.frames[j, 0] + layout.offsets[:, 1:] * layout.frames[j, 1]))
    present = weights[j] > 0
    assert present.all()
    assert np.abs(targets[j][:, :2] - 1000 * expected[:, :2]).max() < 0.6


def test_ring_scan_order_starts_at_the_top_and_grows_by_rings():
    grid = plane_mesh(0.0, half=0.02, step=0.01)
    start, neighbours, adjacency = one_ring(grid.faces, grid.n_vertices)
    order = ring_scan_order(grid.vertices, adjacency)
    assert sorted(order.tolist()) == list(range(grid.n_vertices))
    assert grid.vertices[order[0], 1] == grid.vertices[:, 1].max()
    from scipy.sparse import csgraph
    hops = csgraph.shortest_path(adjacency, unweighted=True, indices=order[0])
    assert np.all(np.diff(hops[order]) >= 0)


def run_search(case, layout, targets, weights, totals, nnf, angle, scale, iterations, seed=0):
    sources = case.sources
    fixed = np.zeros((1, layout.n_vertices), bool)
    cost = np.zeros((1, layout.n_vertices))
    patchmatch.patch_costs(sources.images, sources.frame_maps, sources.valid, sources.sizes,
                           layout.pixel_size, layout.offsets, targets, weights, totals, nnf, angle,
                           scale, fixed, cost)
    history = [cost.copy()]
    for iteration in range(iterations):
        patchmatch.search(layout.order, layout.rank, layout.neighbour_start, layout.neighbours,
                          layout.vertices, layout.frames, sources.images, sources.frame_maps,
                          sources.valid, sources.sizes, layout.pixel_size, layout.offsets, targets,
                          weights, totals, nnf, angle, scale, cost, fixed, 0, layout.n_vertices,
                          iteration % 2 == 1, seed, iteration + 1, np.pi / 15, 0.9, 1.1)
        history.append(cost.copy())
    return history


def test_random_search_and_propagation_find_the_true_correspondence():
    case = scene(0.0)
    layout = plane_layout(case)
    targets, weights, totals = targets_of(layout, case.sources.texel_photo[0])
    rng = np.random.default_rng(0)
    valid = case.sources.valid_pixels[0]
    nnf = valid[rng.integers(0, len(valid), layout.n_vertices)].astype(np.float64)[None]
    angle = np.zeros((1, layout.n_vertices))
    scale = np.ones((1, layout.n_vertices))
    history = run_search(case, layout, targets, weights, totals, nnf, angle, scale, 6)
    for before, after in zip(history, history[1:]):
        assert np.all(after <= before + 1e-9)        # never worse, vertex by vertex
    assert np.mean(np.isfinite(history[-1])) > 0.9
    truth = case.camera.project(layout.vertices)
    inner = np.abs(layout.vertices[:, :2]).max(axis=1) < 0.04
    found = np.linalg.norm(nnf[0] - truth, axis=1) < 1.5
    assert found[inner].mean() > 0.8


def test_search_is_deterministic_for_a_seed():
    case = scene(0.0)
    layout = plane_layout(case)
    targets, weights, totals = targets_of(layout, case.sources.texel_photo[0])
    results = []
    for seed in (5, 5, 6):
        valid = case.sources.valid_pixels[0]
        nnf = valid[np.random.default_rng(1).integers(0, len(valid), layout.n_vertices)].astype(float)[None]
        angle, scale = np.zeros((1, layout.n_vertices)), np.ones((1, layout.n_vertices))
        run_search(case, layout, targets, weights, totals, nnf, angle, scale, 2, seed=seed)
        results.append(nnf.copy())
    assert np.array_equal(results[0], results[1]) and not np.array_equal(results[0], results[2])


def test_voting_with_the_true_field_reproduces_the_photo():
    case = scene(0.0)
    layout = plane_layout(case)
    sources = case.sources
    nnf = case.camera.project(layout.vertices)[None].astype(np.float64)
    angle, scale = np.zeros((1, layout.n_vertices)), np.ones((1, layout.n_vertices))
    axes = np.zeros((1, layout.n_vertices, 4))
    voting.source_patch_axes(sources.frame_maps, sources.sizes, layout.pixel_size, nnf, angle,
                             scale, axes)
    current = np.zeros((len(case.texel_xyz), 3), np.float32)
    out = np.zeros((1, len(case.texel_xyz), 3), np.float32)
    target_region = np.zeros_like(sources.texel_in_source)   # vote everywhere
    voting.vote(layout.texel_start, layout.entry_vertex, layout.entry_ab, layout.entry_gamma, axes,
                nnf, sources.images, sources.sizes, target_region, sources.texel_photo, current, out)
    inner = np.abs(case.texel_xyz[:, :2]).max(axis=1) < 0.05
    error = np.abs(out[0][inner] - sources.texel_photo[0][inner])
    assert error.mean() < 1.0 and error.max() < 6.0
    # Texels in S keep the photo exactly.
    voting.vote(layout.texel_start, layout.entry_vertex, layout.entry_ab, layout.entry_gamma, axes,
                nnf, sources.images, sources.sizes, sources.texel_in_source, sources.texel_photo,
                current, out)
    keep = sources.texel_in_source[0]
    assert np.array_equal(out[0][keep], sources.texel_photo[0][keep])


def grid_texture(size=64):
    """A texel grid on a plane with a textured image and two charts far apart in 3D."""
    valid = np.ones((size, size), bool)
    valid[:, size // 2] = False                       # gutter between the charts
    rows, cols = np.mgrid[0:size, 0:size].astype(np.float32)
    positions = np.stack([cols * 0.001, rows * 0.001, np.zeros_like(rows)], axis=-1)
    positions[:, size // 2:, 2] = 0.5                 # the right chart lies elsewhere in 3D
    rng = np.random.default_rng(2)
    image = cv2.GaussianBlur(rng.uniform(0, 255, (size, size, 3)).astype(np.float32), (0, 0), 1.2)
    return valid, positions, image


def test_neighbours_are_cut_across_chart_borders():
    valid, positions, _ = grid_texture()
    neighbours, spacing = texel_neighbours(valid, positions)
    assert np.isclose(spacing, 0.001, rtol=1e-3)
    index = np.full(valid.shape, -1)
    index[valid] = np.arange(valid.sum())
    left_of_gutter, right_of_gutter = index[:, 31], index[:, 33]
    assert np.all(neighbours[left_of_gutter, 0] == -1) and np.all(neighbours[right_of_gutter, 1] == -1)
    assert np.all(neighbours[index[:, 10], 0] == index[:, 11])


def test_screened_poisson_rebuilds_a_texture_from_its_gradients():
    valid, positions, image = grid_texture()
    neighbours, _ = texel_neighbours(valid, positions)
    texture = image[valid]
    anchor = cv2.GaussianBlur(image, (0, 0), 4.0)[valid]   # blurred colours
    poisson = ScreenedPoisson(neighbours, screening=0.05)
    rhs = poisson.rhs(anchor, texture[None], np.zeros(len(texture), np.int64))
    solution = drain(poisson.solve(rhs, anchor, iterations=200, tolerance=1e-5))
    before = np.abs(anchor - texture).mean()
    after = np.abs(solution - texture).mean()
    assert after < 0.25 * before
    # Exact gradients and exact colours: the texture itself.
    rhs = poisson.rhs(texture, texture[None], np.zeros(len(texture), np.int64))
    assert np.abs(drain(poisson.solve(rhs, anchor, iterations=300, tolerance=1e-6))
                  - texture).max() < 0.05


def test_surface_gutters_fill_like_the_dilation():
    from hairstudio.render import dilate_texture
    from hairstudio.stages.surface.remesh import GUTTER_TEXELS, Surface

    valid = np.zeros((64, 64), bool)
    valid[10:30, 10:20] = True
    valid[40:50, 30:60] = True
    texture = np.random.default_rng(0).integers(0, 255, (64, 64, 3)).astype(np.uint8)
    texture[~valid] = 0
    surface = Surface(None, np.where(valid, 0, -1).astype(np.int32), None, None)
    expected, _ = dilate_texture(texture, valid, GUTTER_TEXELS)
    assert np.array_equal(surface.fill_gutters(texture), expected)


def test_stage_params_and_algorithm_settings_share_defaults():
    import dataclasses

    from hairstudio.stages.surface.synthesis.multisource import SynthesisSettings
    from hairstudio.stages.surface.synthesize import SynthesizeParams

    made, default = SynthesizeParams().settings(), SynthesisSettings()
    for field in dataclasses.fields(SynthesisSettings):
        assert np.allclose(getattr(made, field.name), getattr(default, field.name)), field.name


def test_the_views_shared_by_the_scales_give_the_same_sources():
    """A ViewStack made once for all scales gives what each scale's own would."""
    from hairstudio.stages.surface.synthesis.sources import view_stack

    case = scene(tilt_degrees=20.0)
    masks, cameras = {"front": np.ones((SIZE, SIZE), bool)}, {"front": case.camera}
    geometry = {"front": view_geometry(case.mesh, far_head(), case.camera)}
    shared = view_stack(masks, cameras, geometry)
    for texel_size in (1.0 / SCALE, 3.0 / SCALE):
        alone = source_stack(case.capture, masks, cameras, geometry, case.texel_xyz,
                             case.texel_normal, texel_size=texel_size)
        given = source_stack(case.capture, masks, cameras, geometry, case.texel_xyz,
                             case.texel_normal, texel_size=texel_size, views=shared)
        for name in ("images", "frame_maps", "valid", "sizes", "texel_in_source", "texel_seen",
                     "texel_facing", "texel_photo", "projection"):
            np.testing.assert_array_equal(getattr(alone, name), getattr(given, name), name)
        assert alone.valid.any() and not alone.valid.all()
