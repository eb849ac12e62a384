"""The window's hair shading inputs: tangents, self-shadow, the GLSL."""

import numpy as np

from hairstudio.render import hair_view


def test_tangents_follow_each_strand():
    points = np.array([[0, 0, 0], [0, -1, 0], [0, -2, 0], [1, 0, 0], [1, 0, 1], [2, 0, 1]],
                      np.float32)
    offsets = np.array([0, 3, 6])
    tangents = hair_view.vertex_tangents(points, offsets)
    assert np.allclose(tangents[:3], [0, -1, 0])
    assert np.allclose(tangents[3], [0, 0, 1]) and np.allclose(tangents[5], [1, 0, 0])
    assert np.allclose(tangents[4], np.array([1, 0, 1]) / np.sqrt(2), atol=1e-6)


def test_the_self_shadow_darkens_the_inside_of_the_hair():
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.05, 0.05, (40000, 3))  # a dense 10 cm cube of hair
    shade = hair_view.self_shadow(points)
    radius = np.abs(points).max(axis=1)
    outside, middle, inside = shade[radius > 0.047], shade[(radius > 0.035) & (radius < 0.04)], \
        shade[radius < 0.02]
    assert outside.mean() > 0.8 and outside.mean() > middle.mean() > inside.mean()
    assert np.allclose(inside, 1 - hair_view.SHADOW_STRENGTH)
    assert shade.min() >= 1 - hair_view.SHADOW_STRENGTH - 1e-6 and shade.max() <= 1


def test_roots_are_darker():
    shade = hair_view.root_shade(np.array([0, 11]))
    assert shade[0] == np.float32(0.75) and shade[3] == 1 and np.all(np.diff(shade) >= 0)


def test_the_view_rotation_is_column_major():
    matrix = np.eye(4)
    matrix[:3, :3] = [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    assert hair_view.view_rotation(matrix) == [0, 0, 1, 1, 0, 0, 0, 1, 0]


def test_the_fragment_code_has_the_lobes():
    code = hair_view.fragment_code((-0.1, 80, 0.2, 0.1, 16, 0.25))
    assert "40.000000" in code and "8.000000" in code and "{" not in code
