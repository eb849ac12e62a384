"""Strand masks, depth, orientation maps, hair masks and shaded previews on known strands."""

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.render import (fill_small_holes, hair_mask_from_strands, rasterize_strands,
                               render_orientation_map, render_strands_depth,
                               render_strands_mask, render_strands_shaded)


def pixel_camera(width, height, name="front"):
    """A camera with one pixel per metre and the world origin on pixel (0, 0): u = x, v = -y."""
    return Camera.standard(name, 1.0, (0.0, 0.0, 0.0), width, height, principal=(0.0, 0.0))


def line(start_uv, end_uv, z=(0.0, 0.0), count=6):
    """Polyline points from pixel ``start_uv`` to ``end_uv`` for :func:`pixel_camera`."""
    s = np.linspace(0.0, 1.0, count)[:, None]
    uv = (1 - s) * np.asarray(start_uv, float) + s * np.asarray(end_uv, float)
    depth_z = (1 - s[:, 0]) * z[0] + s[:, 0] * z[1]
    return np.column_stack([uv[:, 0], -uv[:, 1], depth_z])


def angle_error(a, b):
    """Distance between undirected angles, radians."""
    d = np.mod(np.asarray(a, float) - b, np.pi)
    return np.minimum(d, np.pi - d)


def test_horizontal_strand_mask_is_a_line_of_the_right_length_and_width():
    camera = pixel_camera(64, 32)
    strand = Strands.from_list([line((10, 16), (50, 16))])
    wide = render_strands_mask(strand, camera, width_px=3.0)
    expected = np.zeros((32, 64), bool)
    expected[15:18, 9:52] = True  # centres within 1.5 px of the segment, round caps
    assert np.array_equal(wide, expected)
    thin = render_strands_mask(strand, camera, width_px=1.5)
    expected = np.zeros((32, 64), bool)
    expected[16, 10:51] = True
    assert np.array_equal(thin, expected)


def test_strand_depth_is_interpolated_along_segments():
    camera = pixel_camera(64, 32)
    # The front camera looks along -z, so depth = -z: 0 at u = 10 rising to 40 at u = 50.
    strand = Strands.from_list([line((10, 16), (50, 16), z=(0.0, -40.0), count=5)])
    depth = render_strands_depth(strand, camera, width_px=1.5)
    assert depth.dtype == np.float32
    assert np.allclose(depth[16, 10:51], np.arange(41.0), atol=1e-4)
    assert np.isinf(depth[15]).all() and np.isinf(depth[16, :10]).all()


def test_orientation_map_gives_the_angle_of_straight_strands():
    camera = pixel_camera(100, 100)
    strands = Strands.from_list([
        line((10, 15), (90, 15)),        # horizontal: 0
        line((20, 90), (60, 50)),        # rising to the right (v decreases): pi/4
        line((80, 30), (80, 95)),        # vertical: pi/2
        line((50, 30), (20, 60)),        # a parallel diagonal drawn the other way
    ])
    angle, covered = render_orientation_map(strands, camera, width_px=2.0)
    assert angle.dtype == np.float32 and covered.dtype == bool
    assert (angle >= 0).all() and (angle < np.pi).all()
    assert angle_error(angle[15, 20:80], 0.0).max() < np.radians(1)
    assert angle_error(angle[70, 40], np.pi / 4).max() < np.radians(1)
    assert angle_error(angle[45, 35], np.pi / 4).max() < np.radians(1)
    assert angle_error(angle[40:90, 80], np.pi / 2).max() < np.radians(1)
    assert not covered[70, 10] and angle[70, 10] == 0.0


def test_orientation_map_uses_the_front_most_strand():
    camera = pixel_camera(64, 64)
    horizontal_near = line((5, 32), (60, 32), z=(5.0, 5.0))   # z = +5 is nearer the camera
    vertical_far = line((32, 5), (32, 60), z=(-5.0, -5.0))
    for polylines in ([horizontal_near, vertical_far], [vertical_far, horizontal_near]):
        angle, covered = render_orientation_map(Strands.from_list(polylines), camera)
        assert covered[32, 32] and angle_error(angle[32, 32], 0.0) < 1e-3
        assert angle_error(angle[50, 32], np.pi / 2) < 1e-3
    swapped = [line((5, 32), (60, 32), z=(-5.0, -5.0)), line((32, 5), (32, 60), z=(5.0, 5.0))]
    angle, _ = render_orientation_map(Strands.from_list(swapped), camera)
    assert angle_error(angle[32, 32], np.pi / 2) < 1e-3


def test_orientation_follows_the_camera_axes():
    # The right camera looks along +x; its image +u is world +z.
    camera = Camera.standard("right", 1.0, (0.0, 0.0, 0.0), 64, 64, principal=(32.0, 32.0))
    strands = Strands.from_list([[[0, 10, -20], [0, 10, 20]], [[0, -20, 15], [0, 20, 15]]])
    angle, covered = render_orientation_map(strands, camera)
    assert angle_error(angle[22, 40], 0.0) < 1e-3  # world y = 10 is row 22
    assert angle_error(angle[40, 47], np.pi / 2) < 1e-3


def test_hair_mask_of_close_parallel_strands_is_solid_and_deterministic():
    camera = pixel_camera(80, 80)
    strands = Strands.from_list([line((u, 10), (u, 70)) for u in range(10, 71, 3)])
    raw = render_strands_mask(strands, camera)
    assert not raw[10:71, 10:71].all()  # gaps between the strands
    hair_mask = hair_mask_from_strands(strands, camera, close_px=3)
    assert hair_mask[12:69, 10:71].all()  # the closing rounds the ends a little
    assert not hair_mask[:8].any() and not hair_mask[:, :8].any() and not hair_mask[74:].any()
    assert np.array_equal(hair_mask, hair_mask_from_strands(strands, camera, close_px=3))


def test_fill_small_holes_keeps_large_holes_and_the_outside():
    mask = np.zeros((60, 60), bool)
    mask[5:55, 5:55] = True
    mask[10:13, 10:13] = False  # 9-pixel hole
    mask[20:50, 20:50] = False  # 900-pixel hole, like a face inside the hair
    filled = fill_small_holes(mask, 100)
    assert filled[10:13, 10:13].all()
    assert not filled[20:50, 20:50].any() and not filled[:5].any()


def test_shaded_preview_draws_varied_strands_over_background():
    camera = pixel_camera(96, 64)
    background = (20, 200, 30)
    # Twelve straight strands and one arc whose tangent turns through 180 degrees.
    polylines = [line((8 + 4 * i, 4), (8 + 4 * i, 30)) for i in range(12)]
    theta = np.linspace(0.0, np.pi, 40)
    polylines.append(np.column_stack([70 + 15 * np.cos(theta), -(50 - 12 * np.sin(theta)),
                                      np.zeros(40)]))
    strands = Strands.from_list(polylines)
    image = render_strands_shaded(strands, camera, background=background, hair_color=(120, 80, 50),
                                  light_dir=(1.0, 0.0, 0.3))
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8
    mask = render_strands_mask(strands, camera)
    assert (image[~mask] == background).all()
    assert (image[mask] != background).any(axis=-1).all()
    brightness = image.astype(float).mean(axis=-1)
    per_strand = [brightness[10:25, 8 + 4 * i].mean() for i in range(12)]
    assert np.std(per_strand) > 4.0  # per-strand jitter
    frame = rasterize_strands(strands, camera)
    arc_pixels = frame.covered & (frame.segment_id >= 12 * 5)
    assert np.ptp(brightness[arc_pixels]) > 30.0  # shading follows the tangent along a strand
    again = render_strands_shaded(strands, camera, background=background,
                                  hair_color=(120, 80, 50), light_dir=(1.0, 0.0, 0.3))
    assert np.array_equal(image, again)
    other_seed = render_strands_shaded(strands, camera, background=background,
                                       hair_color=(120, 80, 50), light_dir=(1.0, 0.0, 0.3), seed=1)
    assert not np.array_equal(image, other_seed)


def test_shaded_preview_composites_with_the_head_by_depth():
    camera = pixel_camera(64, 64)
    head = TriangleMesh([[5, -5, 0], [60, -5, 0], [60, -60, 0], [5, -60, 0]],
                        [(0, 1, 2), (0, 2, 3)])
    in_front = line((10, 20), (55, 20), z=(3.0, 3.0))
    behind = line((10, 40), (55, 40), z=(-3.0, -3.0))
    background, skin = (0, 0, 255), (230, 180, 150)
    image = render_strands_shaded(Strands.from_list([in_front, behind]), camera, head_mesh=head,
                                  background=background, skin_color=skin)
    head_only = render_strands_shaded(Strands.empty(), camera, head_mesh=head,
                                      background=background, skin_color=skin)
    assert (image[2, 2] == background).all()
    assert (head_only[30, 30] != background).any()
    assert not np.array_equal(image[20, 30], head_only[20, 30])  # hair in front is drawn
    assert np.array_equal(image[40, 30], head_only[40, 30])  # hair behind the head is hidden
