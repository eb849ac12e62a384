"""The reference head, its scalp, signed distances, and loading user heads."""

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.head import HeadModel
from hairstudio.head.distance import signed_distance_volume
from hairstudio.head.reference import CRANIUM_CENTRE, build_reference_head
from hairstudio.head.scalp import face_components, scalp_face_mask


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def vertices(head):
    return head.mesh.vertices


@pytest.fixture(scope="module")
def scalp_vertex_mask(head):
    """(V,) bool: head vertices used by a scalp face."""
    used = np.zeros(head.mesh.n_vertices, dtype=bool)
    used[head.mesh.faces[scalp_face_mask(head.mesh)].ravel()] = True
    return used


def _landmarks(vertices):
    """Vertex indices of the crown, the back of the head, the nose tip, the chin and the ear tips."""
    x, y, z = vertices.T
    face_front = (z > 0.045) & (np.abs(x) < 0.03)
    at_ears = np.abs(y) < 0.035
    return {
        "crown": np.argmax(y),
        "back": np.argmin(np.where(np.abs(y - 0.03) < 0.01, z, np.inf)),
        "nose tip": np.argmax(z),
        "chin": np.argmin(np.where(face_front, y, np.inf)),
        "left ear tip": np.argmax(np.where(at_ears, x, -np.inf)),
        "right ear tip": np.argmin(np.where(at_ears, x, np.inf)),
    }


# ---- the mesh ----------------------------------------------------------------------------

def test_reference_head_is_closed_with_outward_faces(head):
    assert head.mesh.is_watertight()
    assert head.mesh.volume() > 0
    assert 20_000 <= head.mesh.n_faces <= 80_000
    assert head.name == "reference"


def test_reference_head_has_adult_dimensions(vertices):
    x, y, z = vertices.T
    above_ears = (y > 0.04) & (y < 0.10)
    assert 0.13 <= np.ptp(x[above_ears]) <= 0.17          # cranium width, ears excluded
    chin_y = y[_landmarks(vertices)["chin"]]
    assert -0.125 <= chin_y <= -0.095
    assert 0.11 <= y.max() <= 0.13                        # crown
    assert 0.21 <= y.max() - chin_y <= 0.25               # chin to crown
    forehead_level = (y > 0.035) & (y < 0.08) & (np.abs(x) < 0.03)
    assert 0.17 <= np.ptp(z[forehead_level]) <= 0.21      # forehead to back of the head
    assert y.min() == pytest.approx(-0.25, abs=0.005)     # neck bottom


def test_reference_head_build_is_deterministic(head):
    again = build_reference_head()  # a fresh build, not the cached one
    np.testing.assert_array_equal(again.faces, head.mesh.faces)
    np.testing.assert_array_equal(again.vertices, head.mesh.vertices)


def test_reference_head_is_cached():
    assert HeadModel.reference() is HeadModel.reference()
    np.testing.assert_allclose(HeadModel.reference().centre, CRANIUM_CENTRE)


def test_face_features_exist(vertices):
    marks = _landmarks(vertices)
    nose = vertices[marks["nose tip"]]
    assert abs(nose[0]) < 0.005 and -0.02 <= nose[1] <= 0.02
    assert nose[2] > 0.10
    x, y, z = vertices.T
    above_ears = (y > 0.04) & (y < 0.10)
    half_width = np.abs(x[above_ears]).max()
    for side in ("left ear tip", "right ear tip"):
        tip = vertices[marks[side]]
        assert abs(tip[0]) > half_width + 0.005            # sticks out sideways
        assert abs(tip[0]) == pytest.approx(0.08, abs=0.01)
        assert -0.04 < tip[2] < 0.02
    assert vertices[marks["left ear tip"]][0] > 0 > vertices[marks["right ear tip"]][0]
    # Lips stand in front of the chin and below the nose, brow above the eyes.
    midline = np.abs(x) < 0.004
    lips = midline & (y > -0.065) & (y < -0.04)
    assert 0.09 < z[lips].max() < nose[2] - 0.01
    assert z[lips].max() > z[midline & (y > -0.10) & (y < -0.08)].max()
    brow = np.abs(x - 0.032) < 0.004
    assert z[brow & (np.abs(y - 0.028) < 0.004)].max() > z[brow & (np.abs(y - 0.010) < 0.003)].max()


# ---- the scalp ---------------------------------------------------------------------------

def test_scalp_is_one_nonempty_region_of_the_head(head):
    scalp = head.scalp
    assert 0.2 * head.mesh.n_faces < scalp.n_faces < 0.6 * head.mesh.n_faces
    assert len(np.unique(face_components(scalp))) == 1
    # Every scalp vertex is a head vertex.
    head_rows = {tuple(v) for v in head.mesh.vertices}
    assert all(tuple(v) in head_rows for v in scalp.vertices)


def test_scalp_covers_top_and_back_but_not_face_or_ears(vertices, scalp_vertex_mask):
    marks = _landmarks(vertices)
    assert scalp_vertex_mask[marks["crown"]]
    assert scalp_vertex_mask[marks["back"]]
    for name in ("nose tip", "chin", "left ear tip", "right ear tip"):
        assert not scalp_vertex_mask[marks[name]], name
    x, y, z = vertices.T
    front_of_face = (z > 0.05) & (y < 0.05) & (y > -0.12)
    assert not scalp_vertex_mask[front_of_face].any()
    # The hairline: high at the forehead, down to the nape at the back.
    forehead = (np.abs(x) < 0.01) & (z > 0.0)
    assert 0.055 < y[forehead & scalp_vertex_mask].min() < 0.075
    nape = (np.abs(x) < 0.01) & (z < -0.03)
    assert -0.07 < y[nape & scalp_vertex_mask].min() < -0.05
    # Behind the ears hair grows lower than in front of them.
    assert scalp_vertex_mask[(np.abs(x) > 0.05) & (z < -0.05) & (np.abs(y) < 0.01)].all()


def test_scalp_of_a_user_head_gives_a_centre_near_the_cranium(head):
    user = HeadModel(head.mesh, head.scalp, name="user")
    np.testing.assert_allclose(user.centre, CRANIUM_CENTRE, atol=0.006)


# ---- signed distance ---------------------------------------------------------------------

def test_signed_distance_volume_signs_and_accuracy(head):
    volume = head.signed_distance_volume(0.002)
    assert volume is head.signed_distance_volume(0.002)
    assert volume.values.dtype == np.float32
    lower, upper = head.mesh.bounds()
    assert np.all(volume.origin <= lower - 0.039) and np.all(volume.upper >= upper + 0.039)
    inside, outside = volume.sample(np.array([CRANIUM_CENTRE, [0.0, 0.0, 0.15]]))
    assert inside < -0.05 and outside > 0.02
    assert volume.values[0, 0, 0] > 0 and volume.values[-1, -1, -1] > 0

    rng = np.random.default_rng(7)
    points, face = head.mesh.sample_surface(3000, rng)
    points = points + rng.uniform(-0.006, 0.006, (len(points), 1)) * head.mesh.face_normals()[face]
    exact = head.signed_distance(points)
    assert np.abs(volume.sample(points) - exact).max() < 0.0015


def test_exact_signed_distance_is_exact_on_a_box():
    box = _box_mesh(0.05)
    points = np.array([[0.0, 0.0, 0.0], [0.08, 0.0, 0.0], [0.0, 0.0, -0.06], [0.08, 0.09, 0.0]])
    expected = [-0.05, 0.03, 0.01, np.hypot(0.03, 0.04)]
    model = HeadModel(box, box, name="box")
    np.testing.assert_allclose(model.signed_distance(points), expected, atol=1e-12)


def test_signed_distance_volume_of_large_triangles_is_right():
    # Twelve big triangles: the band must still cover every face.
    box = _box_mesh(0.05)
    volume = signed_distance_volume(box, spacing=0.005, margin=0.02)
    grid = volume.grid_points()
    half = 0.05
    q = np.abs(grid) - half
    expected = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    assert np.abs(volume.values.ravel() - expected).max() < 0.5 * volume.spacing


# ---- user heads --------------------------------------------------------------------------

def _box_mesh(half: float) -> TriangleMesh:
    corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return TriangleMesh(corners, faces)


def _write_obj(path, vertices, faces):
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_box_mesh_helper_is_closed_and_outward():
    box = _box_mesh(0.05)
    assert box.is_watertight() and box.volume() == pytest.approx(0.001)


def test_load_rejects_an_open_head_mesh(tmp_path):
    box = _box_mesh(0.1)
    head_path = _write_obj(tmp_path / "open_head.obj", box.vertices, box.faces[:-1])
    with pytest.raises(InputError, match="not closed") as caught:
        HeadModel.load(head_path)
    assert "open_head.obj" in str(caught.value)
    assert "3 boundary edges" in str(caught.value)


def test_load_rejects_a_scalp_off_the_head(tmp_path):
    box = _box_mesh(0.1)
    head_path = _write_obj(tmp_path / "head.obj", box.vertices, box.faces)
    top = box.vertices[[2, 3, 6, 7]] + [0.0, 0.005, 0.0]   # 5 mm above the top face
    scalp_path = _write_obj(tmp_path / "scalp.obj", top, [[0, 1, 3], [0, 3, 2]])
    with pytest.raises(InputError, match="not on the head surface") as caught:
        HeadModel.load(head_path, scalp_path)
    assert "scalp.obj" in str(caught.value)


def test_load_accepts_a_head_with_its_scalp_and_flips_inward_faces(tmp_path):
    box = _box_mesh(0.1)
    head_path = _write_obj(tmp_path / "head.obj", box.vertices, box.faces[:, ::-1])
    scalp_path = _write_obj(tmp_path / "scalp.obj", box.vertices[[2, 3, 6, 7]], [[0, 1, 3], [0, 3, 2]])
    model = HeadModel.load(head_path, scalp_path)
    assert model.name == "head.obj"
    assert model.mesh.volume() > 0 and model.scalp.n_faces == 2
    np.testing.assert_allclose(model.centre, [0.0, 0.1, 0.0])


def test_load_finds_the_scalp_of_a_user_head(tmp_path, head):
    head_path = _write_obj(tmp_path / "my_head.obj", head.mesh.vertices, head.mesh.faces)
    model = HeadModel.load(head_path)
    assert model.mesh.is_watertight()
    assert model.scalp.n_faces == pytest.approx(head.scalp.n_faces, rel=0.01)
    np.testing.assert_allclose(model.centre, CRANIUM_CENTRE, atol=0.006)


def test_load_rejects_a_head_in_millimetres(tmp_path):
    box = _box_mesh(100.0)
    head_path = _write_obj(tmp_path / "head_mm.obj", box.vertices, box.faces)
    with pytest.raises(InputError, match="metres") as caught:
        HeadModel.load(head_path)
    assert "head_mm.obj" in str(caught.value)


def test_load_welds_vertices_split_at_seams(tmp_path):
    box = _box_mesh(0.1)
    corners = box.vertices[box.faces].reshape(-1, 3)          # every face with its own vertices
    head_path = _write_obj(tmp_path / "split.obj", corners, np.arange(len(corners)).reshape(-1, 3))
    scalp_path = _write_obj(tmp_path / "scalp.obj", box.vertices[[2, 3, 6, 7]], [[0, 1, 3], [0, 3, 2]])
    model = HeadModel.load(head_path, scalp_path)
    assert model.mesh.n_vertices == 8 and model.mesh.is_watertight()
