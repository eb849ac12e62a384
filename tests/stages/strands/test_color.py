"""The ``color`` stage: every strand vertex takes the texture's colour of the nearest part of G."""

from types import SimpleNamespace

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.strands import Strands
from hairstudio.io.strand_formats import read_ply_colors, read_ply_strands, write_ply
from hairstudio.render import render_strands_shaded
from hairstudio.stages.strands.color import strand_colors

RED, BLUE = (200, 30, 20), (20, 40, 210)


def two_colour_surface(size: int = 64):
    """A 10 cm square at z = 0 textured red for x < 0 and blue for x > 0, with a hole."""
    axis = (np.arange(size) + 0.5) / size * 0.1 - 0.05
    x, y = np.meshgrid(axis, axis)
    positions = np.stack([x, y, np.zeros_like(x)], axis=-1).astype(np.float32)
    color = np.where((x < 0)[..., None], RED, BLUE).astype(np.uint8)
    covered = np.ones((size, size), bool)
    color[:8, :8] = 0       # a blend texture's hole: black, not covered
    covered[:8, :8] = False
    surface = SimpleNamespace(valid=np.ones((size, size), bool), positions=positions)
    texture = SimpleNamespace(color=color, covered=covered)
    return surface, texture


def test_vertices_take_the_colour_of_the_nearest_surface():
    surface, texture = two_colour_surface()
    left = [(-0.03, 0.0, -0.004 * k) for k in range(8)]      # below the red half, 0 to 2.8 cm
    right = [(0.03, 0.01, -0.004 * k) for k in range(8)]
    in_the_hole = [(-0.045, -0.045, -0.002), (-0.044, -0.044, -0.004)]
    strands = Strands.from_list([np.array(left), np.array(right), np.array(in_the_hole)])
    colors = strand_colors(strands, surface, texture, voxel_size=0.004)
    assert colors.shape == (strands.n_points, 3) and colors.dtype == np.uint8
    assert np.abs(colors[:8].astype(int) - RED).max() <= 2
    assert np.abs(colors[8:16].astype(int) - BLUE).max() <= 2
    # The hole's black is no colour: the nearest covered texels (red) fill it.
    assert np.abs(colors[16:].astype(int) - RED).max() <= 2


def test_a_strand_across_the_border_blends_smoothly():
    surface, texture = two_colour_surface()
    line = np.stack([np.linspace(-0.03, 0.03, 31), np.zeros(31), np.full(31, -0.002)], axis=1)
    colors = strand_colors(Strands.from_list([line]), surface, texture).astype(int)
    red = colors[:, 0]
    assert red[0] > 190 and red[-1] < 30
    assert np.all(np.diff(red) <= 0), "red falls monotonically from left to right"
    assert np.abs(np.diff(red)).max() < 120, "no jump bigger than a voxel's blend"


def test_ply_carries_the_vertex_colours(tmp_path):
    strands = Strands.from_list([np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32),
                                 np.zeros((3, 3), np.float32)])
    colors = np.random.default_rng(1).integers(0, 256, (strands.n_points, 3)).astype(np.uint8)
    write_ply(tmp_path / "c.ply", strands, colors)
    back = read_ply_strands(tmp_path / "c.ply")
    assert np.array_equal(back.points, strands.points)
    assert np.array_equal(read_ply_colors(tmp_path / "c.ply"), colors)
    write_ply(tmp_path / "plain.ply", strands)
    assert read_ply_colors(tmp_path / "plain.ply") is None
    with pytest.raises(ValueError, match="colors must be"):
        write_ply(tmp_path / "bad.ply", strands, colors[:2])


def test_previews_draw_the_vertex_colours():
    camera = Camera.standard("front", 400.0, (0.0, 0.0, 0.0), width=64, height=64)
    ys = np.linspace(0.06, -0.06, 40)
    strands = Strands.from_list([np.stack([np.full(40, x), ys, np.zeros(40)], axis=1)
                                 for x in np.linspace(-0.05, 0.05, 60)])
    top_red = np.where((strands.points[:, 1] > 0)[:, None], RED, BLUE).astype(np.uint8)
    image = render_strands_shaded(strands, camera, background=(0, 0, 0), vertex_colors=top_red,
                                  width_px=2.0).astype(int)
    top, bottom = image[8:24, 16:48].reshape(-1, 3), image[40:56, 16:48].reshape(-1, 3)
    assert (top[:, 0] > top[:, 2]).mean() > 0.9
    assert (bottom[:, 2] > bottom[:, 0]).mean() > 0.9


def test_the_photo_gain_takes_the_photos_light_out():
    # A "photo" of strands of a known colour; the strands start from a colour twice as
    # bright (in linear light), as a texture of lit hair is: the gain brings them back.
    from hairstudio.render import srgb_to_linear
    from hairstudio.render.mesh_render import linear_to_srgb
    from hairstudio.stages.strands.color import photo_gain

    camera = Camera.standard("front", 2000.0, (0.0, 0.0, 0.0), width=160, height=160)
    rng = np.random.default_rng(3)
    strands = Strands.from_list([np.stack([np.full(30, x) + 0.002 * np.sin(np.linspace(0, 3, 30) + x * 99),
                                           np.linspace(0.03, -0.03, 30), np.full(30, z)], axis=1)
                                 for x, z in zip(rng.uniform(-0.03, 0.03, 900), rng.uniform(-0.01, 0.01, 900))])
    albedo = np.tile(np.array([[92, 58, 34]], np.uint8), (strands.n_points, 1))
    photo = render_strands_shaded(strands, camera, background=(205, 210, 214), vertex_colors=albedo)
    mask = np.zeros((160, 160), bool)
    mask[25:135, 25:135] = True
    lit = linear_to_srgb(srgb_to_linear(albedo) * 2.0)
    gain = photo_gain(strands, lit, {"front": photo}, {"front": mask}, {"front": camera},
                      max_strands=900)
    back = linear_to_srgb(srgb_to_linear(lit) * gain.astype(np.float32))
    assert np.all(gain < 0.75), gain
    assert np.abs(np.median(back, axis=0).astype(int) - (92, 58, 34)).max() <= 12


def test_volume_samples_are_map_coordinates_with_the_nearest_border():
    """The parallel trilinear pass gives SciPy's ``map_coordinates(order=1,
    mode="nearest")`` bit for bit, inside the grid and beyond each of its faces."""
    from scipy import ndimage

    from hairstudio.stages.strands.color import sample_volume

    rng = np.random.default_rng(2)
    grid = rng.random((9, 11, 7, 3)).astype(np.float32)
    origin, voxel = np.array([0.1, -0.2, 0.3]), 0.004
    points = origin + rng.uniform(-2 * voxel, 10 * voxel, (20_000, 3))
    coordinates = ((points - origin) / voxel).T
    expected = np.stack([ndimage.map_coordinates(grid[..., c], coordinates, order=1,
                                                 mode="nearest", prefilter=False)
                         for c in range(3)], axis=1).astype(np.float32)
    outside = ((points - origin) / voxel < 0).any(1) | ((points - origin) / voxel
                                                        > np.array(grid.shape[:3]) - 1).any(1)
    assert 0.2 < outside.mean() < 0.9
    np.testing.assert_array_equal(sample_volume(grid, origin, voxel, points), expected)
