"""The head's cached distance query gives libigl's signed distances to the bit."""

import numpy as np
import pytest

from hairstudio.head import HeadModel
from hairstudio.head.distance import MeshDistance, signed_distance


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


def query_points(mesh, rng):
    """Points around the surface, and points exactly on its vertices and edge midpoints
    (where the sign comes from a vertex's or an edge's pseudonormal)."""
    near = mesh.vertices[rng.integers(0, mesh.n_vertices, 3000)] + rng.normal(0, 0.004, (3000, 3))
    edges = 0.5 * (mesh.vertices[mesh.faces[:200, 0]] + mesh.vertices[mesh.faces[:200, 1]])
    inward = mesh.vertices[:200] - 0.002 * (mesh.vertices[:200] - mesh.vertices.mean(axis=0))
    return np.vstack([near, mesh.vertices[:200], edges, inward])


@pytest.mark.parametrize("part", ["mesh", "body"])
@pytest.mark.parametrize("bound", [np.inf, 0.003])
def test_cached_query_is_libigls(head, part, bound):
    mesh = getattr(head, part)
    points = query_points(mesh, np.random.default_rng(3))
    expected, expected_closest = signed_distance(mesh, points, bound)
    distance, closest = MeshDistance(mesh)(points, bound)
    np.testing.assert_array_equal(distance, expected)
    np.testing.assert_array_equal(closest, expected_closest)
    assert (distance < 0).any() and (distance > 0).any()
    if np.isfinite(bound):
        assert np.isnan(distance).any()


def test_head_and_body_union_either_way(head, monkeypatch):
    """nearest_surface gives the same whether it keeps its trees or builds libigl's anew."""
    import hairstudio.head.model as model

    points = query_points(head.body, np.random.default_rng(4))
    kept = head.nearest_surface(points, 0.005)
    monkeypatch.setattr(model, "BOUNDED_SEARCH_POINTS", 0)
    fresh = head.nearest_surface(points, 0.005)
    for a, b in zip(kept, fresh):
        np.testing.assert_array_equal(a, b)


def test_a_head_with_its_trees_and_depths_still_pickles(head):
    """The window sends the head to its engine process: the caches stay behind."""
    import pickle

    from hairstudio.core.camera import Camera

    from hairstudio.stages.inputs.projection import occluder_depth

    head.nearest_surface(np.zeros((2, 3)) + 0.1)
    camera = Camera.standard("front", 800.0, head.centre, 64, 64)
    depth = occluder_depth(head, camera)
    assert occluder_depth(head, camera) is depth and not depth.flags.writeable  # kept
    copy = pickle.loads(pickle.dumps(head))
    assert copy._distances == {} and len(copy._depths) == 0
    np.testing.assert_array_equal(occluder_depth(copy, camera), depth)
    np.testing.assert_array_equal(copy.nearest_surface(np.zeros((2, 3)) + 0.1)[0],
                                  head.nearest_surface(np.zeros((2, 3)) + 0.1)[0])


def test_a_zero_area_face_gets_libigls_sign():
    """A closed tetrahedron with one edge split by a collinear (zero-area) triangle."""
    from hairstudio.core.mesh import TriangleMesh

    a, b, c, d = np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], np.zeros(3)
    m = 0.5 * (a + b)  # on the edge a-b
    vertices = np.array([a, b, c, d, m])
    # Faces of the tetrahedron (outward), the a-b edge split at m, and the sliver a-m-b.
    faces = np.array([[0, 4, 2], [4, 1, 2], [0, 3, 4], [4, 3, 1], [0, 2, 3], [1, 3, 2], [0, 4, 1]])
    mesh = TriangleMesh(vertices, faces)
    rng = np.random.default_rng(7)
    points = rng.uniform(-0.3, 1.2, (2000, 3))
    expected, _ = signed_distance(mesh, points)
    got, _ = MeshDistance(mesh)(points)
    np.testing.assert_array_equal(np.sign(got), np.sign(expected))
    np.testing.assert_allclose(np.abs(got), np.abs(expected), atol=1e-12)


def test_kept_views_from_several_threads(monkeypatch):
    """Views drawn side by side share the head's kept images: filling and evicting them
    from four threads at once keeps each key's image and never breaks the cache."""
    from concurrent.futures import ThreadPoolExecutor

    from hairstudio.head import model as head_model

    head = HeadModel.reference()
    monkeypatch.setattr(head_model, "DEPTH_CACHE_BYTES", 40 * 8 * 1000)  # 40 images kept

    def work(thread):
        for i in range(300):
            key = ("test view", (thread * 7 + i) % 60)
            image = head.kept_view(key, lambda: np.full(1000, float(key[1])))
            assert image[0] == key[1] and not image.flags.writeable
        return True

    with ThreadPoolExecutor(max_workers=4) as pool:
        assert all(pool.map(work, range(4)))
    assert len(head._depths) <= 41
