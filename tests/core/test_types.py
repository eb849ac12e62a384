import numpy as np
import pytest

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume


def cube_mesh(size=1.0):
    v = np.array([[x, y, z] for x in (0, size) for y in (0, size) for z in (0, size)], float)
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return TriangleMesh(v, faces)


def test_cube_is_watertight_with_outward_normals_and_unit_volume():
    cube = cube_mesh()
    assert cube.is_watertight()
    assert cube.volume() == pytest.approx(1.0)
    assert cube.face_areas().sum() == pytest.approx(6.0)
    centroids = cube.vertices[cube.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", cube.face_normals(), centroids - 0.5) > 0).all()
    assert not cube.submesh(np.arange(12) < 10).is_watertight()


def test_surface_samples_lie_on_the_surface():
    points, faces = cube_mesh().sample_surface(500, np.random.default_rng(1))
    on_face = np.isclose(points, 0) | np.isclose(points, 1)
    assert on_face.any(axis=1).all() and ((points >= -1e-12) & (points <= 1 + 1e-12)).all()


def test_strands_ragged_layout():
    strands = Strands.from_list([np.zeros((3, 3)), np.ones((1, 3)), np.arange(6).reshape(2, 3)])
    assert len(strands) == 3 and strands.n_points == 6
    assert strands.counts.tolist() == [3, 1, 2]
    assert strands.segments().tolist() == [[0, 1], [1, 2], [4, 5]]
    assert np.array_equal(strands[2], np.arange(6).reshape(2, 3).astype(np.float32))
    assert strands.lengths()[2] == pytest.approx(np.sqrt(27))
    with pytest.raises(ValueError):
        Strands(np.zeros((3, 3)), [0, 2])


def test_volume_trilinear_sampling_reproduces_a_linear_function():
    volume = Volume.around([0, 0, 0], [1, 1, 1], 0.1)
    points = volume.grid_points()
    volume.values = (points @ [1.0, 2.0, 3.0]).reshape(volume.shape).astype(np.float32)
    queries = np.random.default_rng(0).random((50, 3))
    assert np.allclose(volume.sample(queries), queries @ [1.0, 2.0, 3.0], atol=1e-5)
    assert volume.sample([[5.0, 5.0, 5.0]], fill=-1.0)[0] == -1.0


def test_volume_gradient_direction_of_a_sphere_s_distance_is_radial():
    volume = Volume.around([-0.1] * 3, [0.1] * 3, 0.005)
    volume.values[:] = (np.linalg.norm(volume.grid_points(), axis=1) - 0.05).reshape(volume.shape)
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3))
    points *= rng.uniform(0.02, 0.09, (50, 1)) / np.linalg.norm(points, axis=1, keepdims=True)
    directions = volume.gradient_direction(points, np.zeros(3))
    radial = points / np.linalg.norm(points, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert np.degrees(np.arccos(np.clip((directions * radial).sum(1), -1, 1))).max() < 3.0
    # Where the gradient vanishes (a constant volume), away from the centre.
    volume.values[:] = 0.0
    assert np.allclose(volume.gradient_direction(points, np.zeros(3)), radial)
