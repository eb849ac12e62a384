"""Mesh files: OBJ and PLY round trips, polygons, and bad files."""

import struct

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.io.mesh_files import PlyList, read_mesh, read_ply_elements, write_mesh


def unit_cube() -> TriangleMesh:
    """A closed cube of side 1 m centred on the origin, outward-facing triangles."""
    vertices = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return TriangleMesh(vertices, faces)


def test_cube_is_a_valid_fixture():
    cube = unit_cube()
    assert cube.is_watertight() and cube.volume() == pytest.approx(1.0)


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_cube_round_trip(tmp_path, suffix):
    cube = unit_cube()
    write_mesh(tmp_path / f"cube{suffix}", cube)
    back = read_mesh(tmp_path / f"cube{suffix}")
    np.testing.assert_array_equal(back.vertices, cube.vertices)
    np.testing.assert_array_equal(back.faces, cube.faces)
    assert back.is_watertight() and back.volume() == pytest.approx(1.0)
    assert [p.name for p in tmp_path.iterdir()] == [f"cube{suffix}"]   # no .partial left


def test_ply_mesh_layout(tmp_path):
    write_mesh(tmp_path / "cube.ply", unit_cube())
    header, body = (tmp_path / "cube.ply").read_bytes().split(b"end_header\n")
    lines = header.decode("ascii").splitlines()
    assert lines[1] == "format binary_little_endian 1.0"
    assert "element vertex 8" in lines and "element face 12" in lines
    assert "property list uchar int vertex_indices" in lines
    assert len(body) == 8 * 12 + 12 * (1 + 12)
    assert body[8 * 12] == 3   # first face's uchar count


def test_obj_round_trip_keeps_float64_vertices_and_uv_atlas(tmp_path):
    rng = np.random.default_rng(3)
    mesh = TriangleMesh(rng.normal(size=(5, 3)), [[0, 1, 2], [2, 3, 4]],
                        uv=rng.random((6, 2)), uv_faces=[[0, 1, 2], [3, 4, 5]])
    write_mesh(tmp_path / "m.obj", mesh)
    back = read_mesh(tmp_path / "m.obj")
    np.testing.assert_array_equal(back.vertices, mesh.vertices)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    np.testing.assert_array_equal(back.uv, mesh.uv)
    np.testing.assert_array_equal(back.uv_faces, mesh.uv_faces)
    assert "f 1/1 2/2 3/3" in (tmp_path / "m.obj").read_text()


def test_obj_polygons_are_fan_triangulated_and_normals_ignored(tmp_path):
    (tmp_path / "q.obj").write_text(
        "# quad and pentagon\nmtllib x.mtl\no thing\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nvn 0 0 1\n"
        "s off\nf 1//1 2//1 3//1 4//1\nf -5/ -4 -3 -1 -2\n")
    mesh = read_mesh(tmp_path / "q.obj")
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 2, 4], [0, 4, 3]])
    assert mesh.uv is None


def test_obj_partial_uvs_are_dropped(tmp_path):
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n")
    assert read_mesh(tmp_path / "p.obj").uv is None


def test_ascii_ply_with_quads_normals_and_uvs(tmp_path):
    (tmp_path / "q.ply").write_text(
        "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\nproperty float nx\n"
        "property float ny\nproperty float nz\nproperty float s\nproperty float t\n"
        "element face 1\nproperty list uchar uint vertex_index\nend_header\n"
        "0 0 0 0 0 1 0 0\n1 0 0 0 0 1 1 0\n1 1 0 0 0 1 1 1\n0 1 0 0 0 1 0 1\n4 0 1 2 3\n")
    mesh = read_mesh(tmp_path / "q.ply")
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mesh.uv, [[0, 0], [1, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(mesh.uv_faces, mesh.faces)


def test_big_endian_ply_with_mixed_polygons(tmp_path):
    header = ("ply\nformat binary_big_endian 1.0\nelement vertex 5\nproperty double x\n"
              "property double y\nproperty double z\nelement face 2\n"
              "property list uchar int vertex_indices\nproperty uchar flags\nend_header\n").encode()
    vertices = np.arange(15, dtype=">f8").tobytes()
    faces = struct.pack(">B3iB", 3, 0, 1, 2, 7) + struct.pack(">B4iB", 4, 1, 2, 3, 4, 9)
    (tmp_path / "m.ply").write_bytes(header + vertices + faces)
    mesh = read_mesh(tmp_path / "m.ply")
    np.testing.assert_array_equal(mesh.vertices.ravel(), np.arange(15))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [1, 2, 3], [1, 3, 4]])
    flags = read_ply_elements(tmp_path / "m.ply")["face"]["flags"]
    np.testing.assert_array_equal(flags, [7, 9])


def test_read_ply_elements_gives_ragged_lists(tmp_path):
    write_mesh(tmp_path / "cube.ply", unit_cube())
    face = read_ply_elements(tmp_path / "cube.ply")["face"]["vertex_indices"]
    assert isinstance(face, PlyList)
    assert list(face.counts) == [3] * 12 and face.values.dtype == np.int32


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_missing_mesh_is_an_input_error(tmp_path, suffix):
    with pytest.raises(InputError, match=f"head\\{suffix}: no such file"):
        read_mesh(tmp_path / f"head{suffix}")


def test_truncated_ply_mesh_is_an_input_error(tmp_path):
    write_mesh(tmp_path / "cube.ply", unit_cube())
    content = (tmp_path / "cube.ply").read_bytes()
    for length in range(0, len(content), 7):
        (tmp_path / "cut.ply").write_bytes(content[:length])
        with pytest.raises(InputError, match=r"cut\.ply: "):
            read_mesh(tmp_path / "cut.ply")


def test_ply_with_trailing_bytes_is_an_input_error(tmp_path):
    write_mesh(tmp_path / "cube.ply", unit_cube())
    (tmp_path / "cube.ply").write_bytes((tmp_path / "cube.ply").read_bytes() + b"junk")
    with pytest.raises(InputError, match="4 bytes of unexpected data"):
        read_mesh(tmp_path / "cube.ply")


@pytest.mark.parametrize("name, content, problem", [
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n", "refers to vertex 2"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "needs at least 3"),
    ("a.obj", "v 0 0 zero\nf 1 2 3\n", "line 1: malformed 'v'"),
    ("a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "index 0"),
    ("a.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
              "property float z\nend_header\n0 0 0\n", "no faces"),
    ("a.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n", "x, y, z"),
    ("a.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n", "end_header"),
    ("a.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n", "bad property"),
    ("a.ply", "solid cube\nendsolid\n", "not a PLY file"),
    ("a.stl", "solid cube\n", "unknown mesh format"),
])
def test_bad_mesh_files_are_input_errors(tmp_path, name, content, problem):
    (tmp_path / name).write_text(content)
    with pytest.raises(InputError, match=problem) as caught:
        read_mesh(tmp_path / name)
    assert str(caught.value).startswith(str(tmp_path / name) + ": ")


def test_write_mesh_rejects_unknown_suffix_and_bad_faces(tmp_path):
    with pytest.raises(InputError, match="unknown mesh format"):
        write_mesh(tmp_path / "a.stl", unit_cube())
    with pytest.raises(ValueError):
        write_mesh(tmp_path / "a.obj", TriangleMesh(np.zeros((2, 3)), [[0, 1, 2]]))
    assert list(tmp_path.iterdir()) == []


def test_ply_comment_mentioning_end_header_does_not_end_it(tmp_path):
    (tmp_path / "c.ply").write_text(
        "ply\nformat ascii 1.0\ncomment the end_header line follows\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    np.testing.assert_array_equal(read_mesh(tmp_path / "c.ply").faces, [[0, 1, 2]])
