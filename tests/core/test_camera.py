import numpy as np
import pytest

from hairstudio.core.camera import Camera, STANDARD_VIEWS


def test_design_example_front_camera_projects_like_the_contract():
    camera = Camera("front", [[2400.0, 0, 0, 400.0], [0, -2400.0, 0, 380.0]], [0, 0, -1], 800, 800)
    u, v = camera.project([[0.01, 0.02, 0.3]])[0]
    assert u == pytest.approx(400 + 24)
    assert v == pytest.approx(380 - 48)


@pytest.mark.parametrize("name", list(STANDARD_VIEWS))
def test_standard_views_follow_the_frame(name):
    camera = Camera.standard(name, 2000.0, (0, 0, 0), 800, 800)
    assert np.allclose(camera.direction, STANDARD_VIEWS[name])
    # The image's up is +y and its right is direction x up.
    assert np.allclose(camera.up, [0, 1, 0])
    assert np.allclose(camera.right, np.cross(camera.direction, [0, 1, 0]))
    # Rows of P are orthogonal to the direction.
    assert np.allclose(camera.P[:, :3] @ camera.direction, 0)
    # The centre lands at the image centre; +y goes up the image (smaller v).
    assert np.allclose(camera.project([[0, 0, 0]]), [[399.5, 399.5]])
    assert camera.project([[0, 0.1, 0]])[0, 1] == pytest.approx(399.5 - 200)


def test_front_view_shows_the_subjects_left_on_the_image_right():
    front = Camera.standard("front", 1000.0, (0, 0, 0), 100, 100)
    left_ear = np.array([[0.04, 0, 0]])  # +x is the subject's left
    assert front.project(left_ear)[0, 0] > 49.5
    back = Camera.standard("back", 1000.0, (0, 0, 0), 100, 100)
    assert back.project(left_ear)[0, 0] < 49.5


def test_unproject_gives_rays_that_project_back():
    camera = Camera.standard("left", 1500.0, (0.01, -0.02, 0.03), 640, 480)
    pixels = np.array([[10.0, 20.0], [320.0, 240.0], [600.5, 3.25]])
    origins, direction = camera.unproject(pixels)
    for t in (-0.2, 0.0, 0.3):
        assert np.allclose(camera.project(origins + t * direction), pixels)
    assert np.allclose(origins @ direction, 0)


def test_depth_grows_away_from_the_camera():
    camera = Camera.standard("front", 1000.0, (0, 0, 0))
    near, far = camera.depth([[0, 0, 0.1], [0, 0, -0.1]])
    assert near < far


def test_image_offsets_to_world_moves_by_those_pixels():
    camera = Camera.standard("right", 1234.0, (0, 0, 0))
    point = np.array([[0.01, 0.02, 0.03]])
    offset = np.array([[5.0, -7.0]])
    moved = point + camera.image_offsets_to_world(offset)
    assert np.allclose(camera.project(moved) - camera.project(point), offset)


def test_pixels_per_metre_is_the_scale():
    assert Camera.standard("left", 1234.0, (0, 0, 0)).pixels_per_metre == pytest.approx(1234.0)
