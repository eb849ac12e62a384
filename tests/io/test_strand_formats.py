"""Strand file formats: round trips, byte layouts against the specs, and bad files."""

import struct

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.strands import Strands
from hairstudio.io import strand_formats
from hairstudio.io.atomic import atomic_write
from hairstudio.io.strand_formats import (
    read_data, read_hair, read_obj_strands, read_ply_strands, read_strands,
    write_data, write_hair, write_obj, write_ply, write_strands,
)


def random_strands(counts, seed=0) -> Strands:
    """Strands with the given vertex counts and random float32 coordinates (metres)."""
    rng = np.random.default_rng(seed)
    return Strands.from_list([rng.normal(scale=0.1, size=(count, 3)) for count in counts])


def assert_same_strands(actual: Strands, expected: Strands):
    np.testing.assert_array_equal(actual.offsets, expected.offsets)
    assert actual.points.dtype == np.float32
    np.testing.assert_array_equal(actual.points, expected.points)   # exact, not approximate


def hair_header(n_strands, n_points, flags, default_segments=0, info=b"test"):
    return struct.pack("<4sIIIIff3f88s", b"HAIR", n_strands, n_points, flags, default_segments,
                       1.0, 0.0, 1.0, 1.0, 1.0, info.ljust(88, b"\0"))


def data_bytes(polylines):
    """A .data file built straight from the spec with struct."""
    out = struct.pack("<i", len(polylines))
    for polyline in polylines:
        out += struct.pack("<i", len(polyline))
        for x, y, z in polyline:
            out += struct.pack("<3f", x, y, z)
    return out


# --- round trips ------------------------------------------------------------------------

VARIED_COUNTS = [5, 1, 17, 2, 100, 3, 1]


@pytest.mark.parametrize("suffix", [".data", ".hair", ".ply", ".obj"])
def test_round_trip_is_exact(tmp_path, suffix):
    strands = random_strands(VARIED_COUNTS)
    path = tmp_path / f"hair{suffix}"
    write_strands(path, strands)
    assert_same_strands(read_strands(path), strands)


@pytest.mark.parametrize("suffix", [".data", ".hair", ".ply", ".obj"])
def test_round_trip_of_no_strands(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    write_strands(path, Strands.empty())
    assert len(read_strands(path)) == 0


def test_data_keeps_empty_strands(tmp_path):
    strands = random_strands([0, 3, 0, 1, 0])
    write_data(tmp_path / "a.data", strands)
    assert_same_strands(read_data(tmp_path / "a.data"), strands)


def test_hair_drops_empty_strands(tmp_path):
    strands = random_strands([0, 3, 0, 1])
    write_hair(tmp_path / "a.hair", strands)
    assert_same_strands(read_hair(tmp_path / "a.hair"), random_strands([3, 1]))


@pytest.mark.parametrize("suffix", [".DATA", ".Hair"])
def test_suffix_is_case_insensitive(tmp_path, suffix):
    strands = random_strands([4, 2])
    write_strands(tmp_path / f"a{suffix}", strands)
    assert_same_strands(read_strands(tmp_path / f"a{suffix}"), strands)


def test_unknown_suffix_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"a\.abc"):
        write_strands(tmp_path / "a.abc", random_strands([2]))
    (tmp_path / "b.abc").write_bytes(b"")
    with pytest.raises(InputError, match=r"b\.abc: unknown strand format"):
        read_strands(tmp_path / "b.abc")


# --- .data layout -----------------------------------------------------------------------

def test_read_data_from_spec_bytes(tmp_path):
    polylines = [[(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)], [], [(-1.5, 0.25, 8.0)]]
    (tmp_path / "a.data").write_bytes(data_bytes(polylines))
    strands = read_data(tmp_path / "a.data")
    assert list(strands.counts) == [2, 0, 1]
    np.testing.assert_array_equal(strands[0], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(strands[2], [[-1.5, 0.25, 8.0]])


def test_write_data_matches_spec_bytes(tmp_path):
    polylines = [[(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)], [], [(-1.5, 0.25, 8.0)]]
    write_data(tmp_path / "a.data", Strands.from_list([np.reshape(p, (-1, 3)) for p in polylines]))
    assert (tmp_path / "a.data").read_bytes() == data_bytes(polylines)


# --- .hair layout -----------------------------------------------------------------------

def test_written_hair_header_follows_spec(tmp_path):
    strands = random_strands([3, 1, 4])
    write_hair(tmp_path / "a.hair", strands)
    data = (tmp_path / "a.hair").read_bytes()
    magic, n_strands, n_points, flags, _, _, _, *_, info = struct.unpack_from("<4sIIIIff3f88s", data)
    assert (magic, n_strands, n_points, flags) == (b"HAIR", 3, 8, 3)
    assert info.rstrip(b"\0") == b"hairstudio"
    assert list(np.frombuffer(data, "<u2", 3, 128)) == [2, 0, 3]
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", offset=128 + 6).reshape(-1, 3), strands.points)
    assert len(data) == 128 + 3 * 2 + 8 * 12


def test_read_hair_from_spec_bytes_with_every_array(tmp_path):
    points = np.arange(15, dtype=np.float32).reshape(5, 3)
    content = (hair_header(2, 5, 1 | 2 | 4 | 8 | 16) + struct.pack("<2H", 2, 1) + points.tobytes()
               + np.ones(5, "<f4").tobytes() + np.zeros(5, "<f4").tobytes() + np.ones(15, "<f4").tobytes())
    (tmp_path / "a.hair").write_bytes(content)
    strands = read_hair(tmp_path / "a.hair")
    assert list(strands.counts) == [3, 2]
    np.testing.assert_array_equal(strands.points, points)


def test_read_hair_without_segments_array_uses_default(tmp_path):
    points = np.arange(18, dtype=np.float32).reshape(6, 3)
    (tmp_path / "a.hair").write_bytes(hair_header(3, 6, 2, default_segments=1) + points.tobytes())
    assert list(read_hair(tmp_path / "a.hair").counts) == [2, 2, 2]


def test_write_hair_per_point_thickness_and_colours(tmp_path):
    strands = random_strands([3, 2])
    thickness = np.linspace(1e-4, 5e-5, 5).astype(np.float32)
    colors = np.tile(np.float32([0.2, 0.1, 0.05]), (5, 1))
    write_hair(tmp_path / "a.hair", strands, thickness=thickness, colors=colors)
    data = (tmp_path / "a.hair").read_bytes()
    assert struct.unpack_from("<I", data, 12)[0] == 1 | 2 | 4 | 16
    after_points = 128 + 2 * 2 + 5 * 12
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", 5, after_points), thickness)
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", 15, after_points + 20).reshape(5, 3), colors)
    assert_same_strands(read_hair(tmp_path / "a.hair"), strands)


def test_write_hair_default_thickness_goes_in_header(tmp_path):
    write_hair(tmp_path / "a.hair", random_strands([2]), thickness=0.5, colors=(1.0, 0.5, 0.0))
    header = struct.unpack_from("<4sIIIIff3f", (tmp_path / "a.hair").read_bytes())
    assert header[3] == 3 and header[5] == 0.5 and header[7:10] == (1.0, 0.5, 0.0)


def test_write_hair_rejects_too_long_strand_and_bad_sizes(tmp_path):
    with pytest.raises(ValueError, match="65536"):
        write_hair(tmp_path / "a.hair", Strands.from_list([np.zeros((65537, 3))]))
    with pytest.raises(ValueError, match="thickness"):
        write_hair(tmp_path / "a.hair", random_strands([3]), thickness=np.ones(4))
    assert not (tmp_path / "a.hair").exists()


def test_hair_strand_of_65536_points_fits(tmp_path):
    strands = Strands.from_list([np.zeros((65536, 3))])
    write_hair(tmp_path / "a.hair", strands)
    assert list(read_hair(tmp_path / "a.hair").counts) == [65536]


# --- PLY and OBJ layout -----------------------------------------------------------------

def test_ply_header_and_edges(tmp_path):
    strands = random_strands([3, 1, 2])
    write_ply(tmp_path / "a.ply", strands)
    data = (tmp_path / "a.ply").read_bytes()
    header, body = data.split(b"end_header\n")
    lines = header.decode("ascii").splitlines()
    assert lines[:2] == ["ply", "format binary_little_endian 1.0"]
    assert any(line.startswith("comment ") for line in lines)
    assert "element vertex 6" in lines and "element edge 3" in lines
    assert "property int vertex1" in lines and "property int vertex2" in lines
    edges = np.frombuffer(body, "<i4", offset=6 * 12).reshape(-1, 2)
    np.testing.assert_array_equal(edges, [[0, 1], [1, 2], [4, 5]])


def test_obj_has_only_two_index_line_records(tmp_path):
    strands = random_strands(VARIED_COUNTS)
    write_obj(tmp_path / "a.obj", strands)
    records = [line.split() for line in (tmp_path / "a.obj").read_text().splitlines()]
    line_records = [r for r in records if r[0] == "l"]
    assert all(len(r) == 3 for r in line_records)
    assert len(line_records) == sum(c - 1 for c in VARIED_COUNTS)
    assert sum(r[0] == "v" for r in records) == sum(VARIED_COUNTS)
    assert line_records[0] == ["l", "1", "2"]


def test_read_obj_with_long_lines_relative_indices_and_other_records(tmp_path):
    (tmp_path / "a.obj").write_text(
        "# from another tool\no hair\n"
        "v 0 0 0\nv 0 0 1\nv 0 0 2\n"
        "l 1 2 3\n"
        "vn 0 0 1\n"
        "v 1 0 0\n\tv  1 0 1\n"
        "l -2 -1\n"
        "v 5 5 5\n")
    strands = read_obj_strands(tmp_path / "a.obj")
    assert list(strands.counts) == [3, 2, 1]
    np.testing.assert_array_equal(strands[1], [[1, 0, 0], [1, 0, 1]])


def test_segments_out_of_order_are_chained(tmp_path):
    (tmp_path / "a.obj").write_text("v 0 0 0\nv 9 9 9\nv 0 0 1\nv 0 0 2\nl 3 4\nl 1 3\n")
    strands = read_obj_strands(tmp_path / "a.obj")
    assert list(strands.counts) == [3, 1]
    np.testing.assert_array_equal(strands[0][:, 2], [0, 1, 2])


def test_read_ascii_ply_strands(tmp_path):
    (tmp_path / "a.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement edge 2\nproperty int vertex1\nproperty int vertex2\nend_header\n"
        "0 0 0\n0 0 1\n0 0 2\n0 1\n1 2\n")
    assert list(read_ply_strands(tmp_path / "a.ply").counts) == [3]


# --- bad files --------------------------------------------------------------------------

@pytest.mark.parametrize("reader, name", [(read_data, "a.data"), (read_hair, "a.hair"),
                                          (read_ply_strands, "a.ply"), (read_obj_strands, "a.obj")])
def test_missing_file_is_an_input_error(tmp_path, reader, name):
    with pytest.raises(InputError, match=f"{name}: no such file") as caught:
        reader(tmp_path / name)
    assert caught.value.path == str(tmp_path / name)


@pytest.mark.parametrize("suffix", [".data", ".hair", ".ply"])
def test_every_truncation_is_an_input_error(tmp_path, suffix):
    write_strands(tmp_path / f"full{suffix}", random_strands([3, 1, 2]))
    content = (tmp_path / f"full{suffix}").read_bytes()
    cut = tmp_path / f"cut{suffix}"
    # Every third length, and every one of the last 16 (where a count or a float is cut).
    lengths = sorted(set(range(0, len(content), 3)) | set(range(len(content) - 16, len(content))))
    for length in lengths:
        cut.write_bytes(content[:length])
        with pytest.raises(InputError, match=f"cut\\{suffix}: "):
            read_strands(cut)


def test_truncated_data_message_names_strand(tmp_path):
    content = data_bytes([[(0, 0, 0)], [(1, 1, 1)] * 40])
    (tmp_path / "a.data").write_bytes(content[:-5])
    with pytest.raises(InputError, match=r"a\.data: truncated \.data file: strand 1 promises 40 vertices"):
        read_data(tmp_path / "a.data")


@pytest.mark.parametrize("content, problem", [
    (struct.pack("<i", 10**9) + b"\0" * 16, "cannot fit"),
    (struct.pack("<i", -1), "negative strand count"),
    (struct.pack("<ii", 1, -3), "negative vertex count"),
    (struct.pack("<ii", 1, 2**30), "truncated"),
    (data_bytes([[(1, 2, 3)]]) + b"\0\0\0\0", "4 bytes of unexpected data"),
    (data_bytes([[(1, 2, 3)]]) + b"\0", "1 bytes of unexpected data"),
    (b"", "too short"),
])
def test_corrupt_data_is_an_input_error(tmp_path, content, problem):
    (tmp_path / "bad.data").write_bytes(content)
    with pytest.raises(InputError, match=problem) as caught:
        read_data(tmp_path / "bad.data")
    assert str(caught.value).startswith(str(tmp_path / "bad.data") + ": ")


@pytest.mark.parametrize("content, problem", [
    (b"HAIX" + hair_header(0, 0, 3)[4:], "not a .hair file"),
    (hair_header(2**32 - 1, 10, 3) + b"\0" * 200, "truncated"),
    (hair_header(2**32 - 1, 2**32 - 1, 2, default_segments=0), "truncated"),
    (hair_header(2**32 - 1, 0, 2, default_segments=3), "make"),
    (hair_header(1, 3, 1), "no points array"),
    (hair_header(1, 3, 3) + struct.pack("<H", 1) + b"\0" * 36, "segment counts make 2 points"),
    (hair_header(1, 2, 3) + struct.pack("<H", 1) + b"\0" * 25, "1 bytes of unexpected data"),
    (b"HAIR" + b"\0" * 20, "shorter than the 128-byte header"),
])
def test_corrupt_hair_is_an_input_error(tmp_path, content, problem):
    (tmp_path / "bad.hair").write_bytes(content)
    with pytest.raises(InputError, match=problem) as caught:
        read_hair(tmp_path / "bad.hair")
    assert str(caught.value).startswith(str(tmp_path / "bad.hair") + ": ")


@pytest.mark.parametrize("text, problem", [
    ("v 0 0 0\nv 0 0 1\nv 0 0 2\nl 1 2\nl 1 3\n", "more than one segment"),
    ("v 0 0 0\nv 0 0 1\nl 1 2\nl 2 1\n", "more than one segment|closed loop"),
    ("v 0 0 0\nv 0 0 1\nv 0 0 2\nl 1 2\nl 2 3\nl 3 1\n", "closed loop"),
    ("v 0 0 0\nl 1 2\n", "refers to vertex 1"),
    ("v 0 0 0\nv 1 1 1\nl 0 1\n", "index 0"),
    ("v 0 0 0 1\nv 1 1\n", "needs x, y and z"),
    ("v 0 0 x\n", "not a number"),
    ("v 0 0 0\nv 0 0 1\nl 1 b\n", "not an integer"),
    ("v 0 0 0\nl 1\n", "at least two"),
])
def test_malformed_obj_strands_are_input_errors(tmp_path, text, problem):
    (tmp_path / "bad.obj").write_text(text)
    with pytest.raises(InputError, match=problem):
        read_obj_strands(tmp_path / "bad.obj")


def test_ply_without_edges_is_an_input_error(tmp_path):
    (tmp_path / "mesh.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n")
    with pytest.raises(InputError, match="no edge element"):
        read_ply_strands(tmp_path / "mesh.ply")


def test_wrong_magic_ply_is_an_input_error(tmp_path):
    (tmp_path / "a.ply").write_bytes(b"HAIR" + b"\0" * 200)
    with pytest.raises(InputError, match=r"a\.ply: not a PLY file"):
        read_ply_strands(tmp_path / "a.ply")


# --- atomic writing ---------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".data", ".hair", ".ply", ".obj"])
def test_success_leaves_no_partial_file(tmp_path, suffix):
    write_strands(tmp_path / f"a{suffix}", random_strands([3, 2]))
    assert [p.name for p in tmp_path.iterdir()] == [f"a{suffix}"]


def test_failing_writer_leaves_old_file_and_no_partial(tmp_path, monkeypatch):
    target = tmp_path / "a.obj"
    target.write_text("old content\n")

    def write_half_then_fail(handle, row_format, values):
        handle.write("v 1 2 3\n")
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(strand_formats, "write_text_rows", write_half_then_fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_obj(target, random_strands([3]))
    assert target.read_text() == "old content\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.obj"]


def test_atomic_write_removes_partial_on_error(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(KeyError):
        with atomic_write(target, "wb") as handle:
            handle.write(b"half of it")
            assert (tmp_path / "out.bin.partial").exists()
            raise KeyError("boom")
    assert list(tmp_path.iterdir()) == []


def test_writing_into_missing_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot write"):
        write_data(tmp_path / "no" / "such" / "a.data", random_strands([2]))


# --- speed ------------------------------------------------------------------------------

def test_binary_formats_handle_many_strands(tmp_path):
    # 5,000 strands keep the test quick; the per-strand work is what a slow loop would expose.
    strands = random_strands(np.random.default_rng(1).integers(1, 60, 5000))
    for suffix in (".data", ".hair", ".ply"):
        write_strands(tmp_path / f"many{suffix}", strands)
        assert_same_strands(read_strands(tmp_path / f"many{suffix}"), strands)


def test_writing_onto_a_folder_is_an_input_error(tmp_path):
    (tmp_path / "taken.hair").mkdir()
    with pytest.raises(InputError, match="taken.hair: cannot write"):
        write_hair(tmp_path / "taken.hair", random_strands([2]))
    assert [p.name for p in tmp_path.iterdir()] == ["taken.hair"]
