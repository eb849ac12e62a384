"""The reference bust: a closed mesh that joins the head's neck; distances to head and body."""

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.head import HeadModel
from hairstudio.head.body import BODY_BOTTOM
from hairstudio.head.distance import signed_distance
from hairstudio.head.model import load_body


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def test_the_body_is_a_closed_outward_mesh_of_adult_size(head):
    body = head.body
    assert body.is_watertight() and body.volume() > 0
    assert 5_000 <= body.n_faces <= 40_000
    x, y, z = body.vertices.T
    assert abs(y.min() - BODY_BOTTOM) < 0.005
    shoulders = np.abs(y + 0.31) < 0.01
    assert 0.40 <= np.ptp(x[shoulders]) <= 0.46
    chest = np.abs(y + 0.38) < 0.01
    assert 0.18 <= np.ptp(z[chest]) <= 0.28 and z[chest].min() < -0.12  # the upper back


def test_the_body_joins_the_neck(head):
    # The head's closed neck end is buried in the body; the body's neck top in the head.
    neck_end = head.mesh.vertices[head.mesh.vertices[:, 1] < -0.22]
    assert len(neck_end) and (signed_distance(head.body, neck_end)[0] < 0).all()
    x, y, z = head.body.vertices.T
    body_top = head.body.vertices[(y > -0.19) & (np.hypot(x, z + 0.025) < 0.05)]
    assert len(body_top) and (signed_distance(head.mesh, body_top)[0] < 0).all()
    # No gap between them: a ring just below the head's neck end is inside the body.
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([0.045 * np.cos(angle), np.full_like(angle, -0.26), -0.025 + 0.045 * np.sin(angle)], axis=1)
    assert (head.signed_distance(ring) < 0).all()


def test_distances_and_occluder_cover_head_and_body(head):
    points = np.array([[0.0, 0.03, -0.01],      # in the cranium
                       [0.15, -0.33, -0.03],    # in the left shoulder
                       [0.0, -0.35, -0.16],     # behind the upper back
                       [0.30, 0.10, 0.0]])      # far from both
    distance = head.signed_distance(points)
    assert distance[0] < 0 and distance[1] < 0 and distance[2] > 0 and distance[3] > 0.1
    sampled = head.signed_distance_volume().sample(points, fill=1.0)
    assert sampled[0] < 0 and sampled[1] < 0 and 0 < sampled[2] < 0.05
    assert np.allclose(sampled[2], distance[2], atol=0.001)
    assert head.occluder.n_faces == head.mesh.n_faces + head.body.n_faces
    alone = HeadModel.reference(body=False)
    assert alone.body is None and alone.occluder is alone.mesh and head.without_body() is alone
    assert alone.signed_distance(points[1:2])[0] > 0


def test_a_bad_body_file_is_refused(tmp_path, head):
    from hairstudio.io.mesh_files import write_mesh

    with pytest.raises(InputError, match="nobody.obj"):
        load_body(tmp_path / "nobody.obj")
    opened = TriangleMesh(head.body.vertices, head.body.faces[:-10])
    write_mesh(tmp_path / "open.obj", opened)
    with pytest.raises(InputError, match="body mesh is not closed"):
        load_body(tmp_path / "open.obj")
    write_mesh(tmp_path / "millimetres.obj", TriangleMesh(head.body.vertices * 1000, head.body.faces))
    with pytest.raises(InputError, match="expected a bust in metres"):
        load_body(tmp_path / "millimetres.obj")
