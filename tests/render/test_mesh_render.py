"""Mesh rasterization, shading, voxelization and UV rasterization on analytic shapes."""

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.render import (composite_mesh_shaded, dilate_texture, rasterize_uv,
                               render_mesh_depth, render_mesh_face_ids, render_mesh_mask,
                               render_mesh_shaded, texel_normals, texel_positions, voxelize_mesh)
from hairstudio.render import raster
from shapes import icosphere


def pixel_camera(width, height, name="front"):
    """A camera with one pixel per metre and the world origin on pixel (0, 0): u = x, v = -y."""
    return Camera.standard(name, 1.0, (0.0, 0.0, 0.0), width, height, principal=(0.0, 0.0))


def box_mesh(lower, upper):
    """A closed axis-aligned box, faces counter-clockwise seen from outside."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1],
                         hi[2] if i & 4 else lo[2]] for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
    return TriangleMesh(corners, faces)


def grid_quad(x0, y0, x1, y1, n, rng, z=0.0, jitter=0.3):
    """A planar rectangle triangulated as an n x n grid with jittered inner vertices."""
    xs, ys = np.linspace(x0, x1, n + 1), np.linspace(y0, y1, n + 1)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1)
    inner = grid[1:-1, 1:-1]
    inner += rng.uniform(-jitter, jitter, inner.shape) * ((x1 - x0) / n)
    vertices = np.concatenate([grid.reshape(-1, 2), np.full(((n + 1) ** 2, 1), z)], axis=1)
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]
            # Alternate the diagonal so both edge directions are exercised.
            faces += [(a, b, c), (a, c, d)] if (i + j) % 2 else [(a, b, d), (b, c, d)]
    return TriangleMesh(vertices, faces)


def test_cube_mask_is_its_projected_square():
    camera = pixel_camera(64, 64)
    cube = box_mesh((10.3, -50.6, -5.0), (40.7, -20.2, 25.0))  # u in [10.3, 40.7], v in [20.2, 50.6]
    mask = render_mesh_mask(cube, camera)
    expected = np.zeros((64, 64), bool)
    expected[21:51, 11:41] = True
    assert np.array_equal(mask, expected)
    assert abs(mask.sum() - 30.4 * 30.4) < 2 * 30.4 + 2 * 30.4  # within a pixel border


def test_sphere_mask_matches_disc_and_depth_matches_surface():
    camera = Camera.standard("front", 400.0, (0.0, 0.0, 0.0), 128, 128)
    radius = 0.12
    sphere = icosphere(radius, 4)
    mask = render_mesh_mask(sphere, camera)
    rows, cols = np.mgrid[0:128, 0:128]
    disc = np.hypot(cols - 63.5, rows - 63.5) <= radius * 400.0
    iou = (mask & disc).sum() / (mask | disc).sum()
    assert iou > 0.98
    depth = render_mesh_depth(sphere, camera)
    assert depth.dtype == np.float32 and np.isinf(depth[~mask]).all()
    centre = depth[63:65, 63:65]
    assert np.allclose(centre, -radius, atol=2e-3)  # front camera: depth = -z of the front pole


def test_plane_depth_is_analytic():
    camera = Camera.standard("front", 300.0, (0.0, 0.0, 0.0), 96, 80)
    # z = 0.1 x - 0.2 y + 0.05 over a square larger than the view.
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    vertices = np.column_stack([corners, 0.1 * corners[:, 0] - 0.2 * corners[:, 1] + 0.05])
    plane = TriangleMesh(vertices, [(0, 1, 2), (0, 2, 3)])
    depth = render_mesh_depth(plane, camera)
    rows, cols = np.mgrid[0:80, 0:96]
    origins, _ = camera.unproject(np.column_stack([cols.ravel(), rows.ravel()]))
    expected = -(0.1 * origins[:, 0] - 0.2 * origins[:, 1] + 0.05)
    assert np.allclose(depth.ravel(), expected, atol=1e-6)


def test_two_triangle_quad_has_no_cracks():
    camera = pixel_camera(40, 40)
    # Vertices exactly on pixel centres put the shared diagonal through pixel centres too.
    quad = TriangleMesh([[5, -5, 0], [30, -5, 0], [30, -25, 0], [5, -25, 0]],
                        [(0, 1, 2), (0, 2, 3)])
    mask = render_mesh_mask(quad, camera)
    rows, cols = np.nonzero(mask)
    assert mask.sum() == (rows.max() - rows.min() + 1) * (cols.max() - cols.min() + 1)
    assert 25 * 20 <= mask.sum() <= 26 * 21


@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_triangulated_rectangle_covers_each_pixel_exactly_once(jitter):
    rng = np.random.default_rng(1)
    height, width = 48, 48
    # Boundary vertices on pixel centres; without jitter every vertex and edge is on one.
    mesh = grid_quad(4.0, 3.0, 44.0, 43.0, 10, rng, jitter=jitter)
    fixed, valid = raster.to_fixed(mesh.vertices[:, :2])
    start = np.zeros(height * width + 1, np.int64)
    raster.triangle_crossings(fixed, valid, np.zeros(mesh.n_vertices), mesh.faces, height,
                              width, start, np.zeros(0))
    counts = start[1:].reshape(height, width)
    assert counts.max() == 1  # no pixel covered twice
    rows, cols = np.nonzero(counts)
    assert counts.sum() == (rows.max() - rows.min() + 1) * (cols.max() - cols.min() + 1)


@pytest.mark.parametrize("ties", [False, True, "huge"])
def test_mesh_mask_is_the_z_buffers_coverage(ties):
    # render_mesh_mask fills rows as spans found by integer division; the z-buffer tests
    # every pixel: the same rule must give the same pixels, also for vertices on pixel
    # centres and half pixels (the tie rule), off the image and unprojectable.
    rng = np.random.default_rng(7)
    for _ in range(150):
        height, width = (int(n) for n in rng.integers(1 if ties == "huge" else 5, 50, 2))
        count = int(rng.integers(3, 30))
        if ties == "huge":  # far off the image, some beyond the rasterizer's clamp
            xy = rng.uniform(-3e6, 3e6, (count, 2)) * rng.choice([1e-6, 1e-3, 1.0], (count, 1))
        elif ties:
            xy = rng.integers(-6, 2 * max(height, width) + 6, (count, 2)) / 2.0
        else:
            xy = rng.uniform(-5.0, max(height, width) + 5.0, (count, 2))
        xy[rng.random(count) < 0.05] = np.nan
        faces = rng.integers(0, count, (int(rng.integers(1, 50)), 3))
        zbuffer = np.full((height, width), -1, np.int32)
        fixed, valid = raster.to_fixed(xy)
        raster.rasterize_triangles(fixed, valid, rng.uniform(0.0, 1.0, count), faces,
                                   np.full((height, width), np.inf), zbuffer,
                                   np.zeros((height, width, 3), np.float32))
        covered = np.zeros((height, width), bool)
        raster.cover_triangles(fixed, valid, faces, covered)
        assert np.array_equal(covered, zbuffer >= 0)
    camera = Camera.standard("front", 400.0, (0.0, 0.0, 0.0), 96, 96)
    sphere = icosphere(0.1, 3)
    assert np.array_equal(render_mesh_mask(sphere, camera), np.isfinite(render_mesh_depth(sphere, camera)))


def test_coverage_does_not_depend_on_winding():
    camera = Camera.standard("front", 400.0, (0.0, 0.0, 0.0), 96, 96)
    sphere = icosphere(0.1, 3)
    flipped = TriangleMesh(sphere.vertices, sphere.faces[:, ::-1])
    assert np.array_equal(render_mesh_mask(sphere, camera), render_mesh_mask(flipped, camera))
    assert np.array_equal(render_mesh_depth(sphere, camera), render_mesh_depth(flipped, camera))
    mixed = TriangleMesh(sphere.vertices, np.where((np.arange(sphere.n_faces) % 2)[:, None],
                                                   sphere.faces[:, ::-1], sphere.faces))
    assert np.array_equal(render_mesh_mask(sphere, camera), render_mesh_mask(mixed, camera))


def test_face_ids_are_the_nearest_face():
    camera = pixel_camera(32, 32)
    # Face 0 far (z = -5), face 1 near (z = +5); the front camera looks along -z.
    mesh = TriangleMesh([[2, -2, -5], [30, -2, -5], [2, -30, -5], [4, -4, 5], [20, -4, 5],
                         [4, -20, 5]], [(0, 1, 2), (3, 4, 5)])
    ids = render_mesh_face_ids(mesh, camera)
    assert ids.dtype == np.int32
    assert ids[6, 6] == 1 and ids[25, 3] == 0 and ids[31, 31] == -1


def test_shaded_mesh_is_lit_on_the_light_side():
    camera = Camera.standard("front", 400.0, (0.0, 0.0, 0.0), 96, 96)
    sphere = icosphere(0.1, 3)
    image = render_mesh_shaded(sphere, camera, color=(200, 100, 50), light_dir=(1.0, 0.0, 1.0))
    assert image.shape == (96, 96, 3) and image.dtype == np.uint8
    assert (image[0, 0] == 0).all()  # black background
    right, left = image[47, 70].astype(int), image[47, 25].astype(int)
    assert right[0] > left[0] + 40  # +x faces the light
    assert right[0] > right[1] > right[2]  # the colour is kept

    background = np.full((96, 96, 3), 255, np.uint8)
    far = np.full((96, 96), np.inf, np.float32)
    far[:, :48] = -1.0  # something nearer than the sphere on the left half
    out, depth = composite_mesh_shaded(background, far, sphere, camera)
    assert (out[47, 30] == 255).all() and (out[47, 70] < 255).any()
    assert depth[47, 30] == -1.0 and np.isclose(depth[47, 48], -0.1, atol=3e-3)


def test_voxelized_sphere_volume_and_cube_count():
    radius = 0.1
    sphere = icosphere(radius, 4)
    origin = np.full(3, -1.3 * radius)
    fine = voxelize_mesh(sphere, origin, radius / 40, (104, 104, 104))
    assert abs(fine.sum() * (radius / 40) ** 3 - 4 / 3 * np.pi * radius ** 3) < 0.02 * (
        4 / 3 * np.pi * radius ** 3)
    centres = np.stack(np.meshgrid(*[origin[a] + radius / 40 * np.arange(104) for a in range(3)],
                                   indexing="ij"), -1)
    distance = np.linalg.norm(centres, axis=-1)
    assert fine[distance < 0.97 * radius].all() and not fine[distance > radius].any()

    # Faces between voxel centres: exactly 7 x 5 x 9 voxels.
    cube = box_mesh((2.5, 3.5, 0.5), (9.5, 8.5, 9.5))
    inside = voxelize_mesh(cube, (0.0, 0.0, 0.0), 1.0, (12, 12, 12))
    expected = np.zeros((12, 12, 12), bool)
    expected[3:10, 4:9, 1:10] = True
    assert np.array_equal(inside, expected)
    # Side faces through the column centres: boundary columns are all in or all out.
    inside = voxelize_mesh(box_mesh((2.0, 3.0, 0.5), (9.0, 8.0, 9.5)), (0, 0, 0), 1.0, (12, 12, 12))
    runs = inside.sum(axis=2)
    assert set(np.unique(runs)) == {0, 9}
    i, j = np.nonzero(runs)
    assert len(i) == (np.ptp(i) + 1) * (np.ptp(j) + 1) and len(i) in (7 * 5, 8 * 5, 7 * 6, 8 * 6)


def test_rasterize_uv_covers_a_full_quad_and_reproduces_positions():
    size = 32
    vertices = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    quad = TriangleMesh(vertices, [(0, 1, 2), (0, 2, 3)], uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
                        uv_faces=[(0, 1, 2), (0, 2, 3)])
    face_id, bary = rasterize_uv(quad, size)
    assert face_id.shape == (size, size) and (face_id >= 0).all()
    assert np.allclose(bary.sum(axis=-1), 1.0, atol=1e-5)
    positions = texel_positions(quad, face_id, bary)
    rows, cols = np.mgrid[0:size, 0:size]
    u, v = (cols + 0.5) / size, 1.0 - (rows + 0.5) / size
    assert np.allclose(positions, np.stack([2.0 * u, v, v], -1), atol=1e-5)
    normals = texel_normals(quad, face_id, bary)
    assert np.allclose(normals, np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0), atol=1e-5)


def test_rasterize_uv_leaves_empty_texels_and_dilation_fills_a_border():
    quad = TriangleMesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [(0, 1, 2), (0, 2, 3)],
                        uv=[[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]],
                        uv_faces=[(0, 1, 2), (0, 2, 3)])
    face_id, bary = rasterize_uv(quad, 16)
    valid = face_id >= 0
    assert valid.sum() == 64 and valid[4:12, 4:12].all()
    texture = texel_positions(quad, face_id, bary)
    grown, grown_valid = dilate_texture(texture, valid, 2)
    assert grown_valid[2:14, 4:12].all() and grown_valid[4:12, 2:14].all()
    assert not grown_valid[2, 2] and not grown_valid[0, 0]  # 2.8 texels from the chart
    assert np.array_equal(grown[valid], texture[valid])
    assert np.allclose(grown[2, 6], texture[4, 6])  # copied from the nearest chart texel


def test_rasterize_uv_needs_uvs():
    with pytest.raises(ValueError):
        rasterize_uv(box_mesh((0, 0, 0), (1, 1, 1)), 8)


def test_textured_render_reads_the_texture_through_the_uvs():
    from hairstudio.render import render_mesh_textured

    # A unit square facing the front camera, its UVs its own (x, y) in [0, 1].
    vertices = np.array([[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.05, 0.0]])
    uv = (vertices[:, :2] + 0.05) / 0.1
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    mesh = TriangleMesh(vertices, faces, uv=uv, uv_faces=faces)
    texture = np.zeros((4, 4, 3), np.uint8)
    texture[:2, :2] = (255, 0, 0)        # top-left quarter: uv u < 0.5, v > 0.5
    camera = Camera.standard("front", 1000.0, (0.0, 0.0, 0.0), 120, 120)
    image, depth = render_mesh_textured(mesh, camera, texture, background=(9, 9, 9))
    top_left = camera.project(np.array([[-0.03, 0.03, 0.0]]))[0].round().astype(int)
    bottom_right = camera.project(np.array([[0.03, -0.03, 0.0]]))[0].round().astype(int)
    assert tuple(image[top_left[1], top_left[0]]) == (255, 0, 0)
    assert tuple(image[bottom_right[1], bottom_right[0]]) == (0, 0, 0)
    assert tuple(image[2, 2]) == (9, 9, 9) and np.isinf(depth[2, 2])


def test_nearest_valid_texels_are_valid_near_and_almost_always_the_exact_nearest():
    """The labelled chamfer transform against SciPy's exact one on an atlas-like mask:
    every grown texel's source is a valid texel within the reach, at most a fraction of a
    texel farther than the exact nearest, and the same texel nearly everywhere."""
    from scipy import ndimage

    from hairstudio.render.mesh_render import nearest_valid_texels

    rng = np.random.default_rng(6)
    valid = np.zeros((300, 300), bool)
    for _ in range(40):  # charts: random discs and boxes
        r, c, size = rng.integers(0, 300), rng.integers(0, 300), rng.integers(4, 30)
        if rng.random() < 0.5:
            valid[max(0, r - size):r + size, max(0, c - size // 2):c + size // 2] = True
        else:
            yy, xx = np.ogrid[:300, :300]
            valid |= (yy - r) ** 2 + (xx - c) ** 2 <= size ** 2
    distance, (exact_rows, exact_cols) = ndimage.distance_transform_edt(~valid, return_indices=True)
    grow, rows, cols = nearest_valid_texels(valid, 8)
    exact_grow = ~valid & (distance <= 8)
    assert not (grow & valid).any() and not (grow & ~exact_grow).any()
    assert grow.sum() >= 0.99 * exact_grow.sum()
    assert valid[rows, cols].all()
    r, c = np.nonzero(grow)
    reach = np.hypot(rows - r, cols - c)
    assert reach.max() <= 8.0 and (reach - distance[r, c]).max() < 0.5
    same = (rows == exact_rows[r, c]) & (cols == exact_cols[r, c])
    assert same.mean() > 0.9
