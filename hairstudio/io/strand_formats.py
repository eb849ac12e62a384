"""Strand files: USC-HairSalon ``.data``, Cem Yuksel ``.hair``, PLY edges and OBJ lines.

Readers return :class:`~hairstudio.core.strands.Strands` (points in the file's units,
normally metres) and raise :class:`~hairstudio.core.errors.InputError` naming the file
for a missing, truncated or malformed file, never a partial result. Writers are atomic
(see :mod:`hairstudio.io.atomic`).

Which strands each format can hold:

- ``.data`` holds every strand, including strands of 0 or 1 vertices.
- ``.hair`` cannot hold a strand without vertices (a strand has segments + 1 points);
  those are dropped.
- ``.ply`` and ``.obj`` store vertices and segments; a strand without vertices leaves no
  trace, and a 1-vertex strand is a vertex without segments.
"""

from __future__ import annotations

import re
import struct
import warnings
from pathlib import Path

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.strands import Strands
from hairstudio.io.atomic import atomic_write, read_input_bytes
from hairstudio.io.mesh_files import PlyList, read_ply_elements, write_text_rows

_INT32_MAX = 2**31 - 1

# ---------------------------------------------------------------------------------------
# USC-HairSalon .data
# ---------------------------------------------------------------------------------------


def read_data(path) -> Strands:
    """Read a USC-HairSalon ``.data`` file.

    Layout, little-endian: int32 strand count, then per strand an int32 vertex count and
    that many float32 x, y, z triplets. Strands of 0 or 1 vertices are kept.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Strands
        points (M, 3) float32, in the file's units (metres for USC-HairSalon).

    Raises
    ------
    InputError
        Missing file, a count that is negative or larger than the rest of the file can
        hold, a file that ends early, or bytes after the last strand.
    """
    data = read_input_bytes(path)
    if len(data) < 4:
        raise InputError(path, f"truncated .data file: {len(data)} bytes, too short for the strand count")
    (n_strands,) = struct.unpack_from("<i", data, 0)
    if n_strands < 0:
        raise InputError(path, f"corrupt .data file: negative strand count {n_strands}")
    # Each strand needs at least its 4-byte vertex count.
    if 4 * n_strands > len(data) - 4:
        raise InputError(path, f"corrupt .data file: strand count {n_strands} cannot fit in the "
                               f"remaining {len(data) - 4} bytes")
    counts = _data_vertex_counts(data, n_strands, path)
    # Every item in the file is 4 bytes: drop the count words and keep the floats.
    words = np.frombuffer(data, "<f4")
    is_count_word = np.zeros(len(words), bool)
    is_count_word[0] = True
    is_count_word[1 + np.arange(n_strands) + 3 * (np.cumsum(counts) - counts)] = True
    points = words[~is_count_word].astype(np.float32).reshape(-1, 3)
    return Strands(points, np.concatenate([[0], np.cumsum(counts)]))


def _data_vertex_counts(data: bytes, n_strands: int, path) -> np.ndarray:
    """(N,) int64 vertex counts, checking each strand fits and nothing follows the last."""
    counts = np.empty(n_strands, np.int64)
    offset, size = 4, len(data)
    unpack_count = struct.Struct("<i").unpack_from
    for strand in range(n_strands):
        if offset + 4 > size:
            raise InputError(path, f"truncated .data file: the file ends before strand {strand} "
                                   f"of {n_strands}")
        (count,) = unpack_count(data, offset)
        if count < 0:
            raise InputError(path, f"corrupt .data file: strand {strand} has a negative vertex "
                                   f"count ({count})")
        offset += 4 + 12 * count
        if offset > size:
            raise InputError(path, f"truncated .data file: strand {strand} promises {count} vertices "
                                   "but the file ends")
        counts[strand] = count
    if offset != size:
        raise InputError(path, f"corrupt .data file: {size - offset} bytes of unexpected data after "
                               f"the last of {n_strands} strands")
    return counts


def write_data(path, strands: Strands) -> None:
    """Write a USC-HairSalon ``.data`` file, atomically; every strand is kept.

    Parameters
    ----------
    path : str or os.PathLike
    strands : Strands
        points (M, 3) float32, metres.

    Raises
    ------
    ValueError
        More strands, or more vertices in a strand, than an int32 holds.
    """
    counts = strands.counts
    if len(strands) > _INT32_MAX or (len(counts) and counts.max() > _INT32_MAX):
        raise ValueError(".data counts are int32; too many strands or vertices")
    n_strands = len(strands)
    # One 4-byte word per count and per coordinate, laid out in file order.
    words = np.empty(1 + n_strands + 3 * strands.n_points, "<i4")
    count_positions = 1 + np.arange(n_strands) + 3 * strands.offsets[:-1]
    is_count_word = np.zeros(len(words), bool)
    is_count_word[0] = True
    is_count_word[count_positions] = True
    words[0] = n_strands
    words[count_positions] = counts
    words.view("<f4")[~is_count_word] = strands.points.reshape(-1)
    with atomic_write(path, "wb") as handle:
        handle.write(words)


# ---------------------------------------------------------------------------------------
# Cem Yuksel .hair
# ---------------------------------------------------------------------------------------

_HAIR_HEADER = struct.Struct("<4sIIIIff3f88s")   # 128 bytes
_HAIR_MAGIC = b"HAIR"
HAIR_HAS_SEGMENTS = 1
HAIR_HAS_POINTS = 2
HAIR_HAS_THICKNESS = 4
HAIR_HAS_TRANSPARENCY = 8
HAIR_HAS_COLORS = 16
_HAIR_MAX_POINTS_PER_STRAND = 65536          # uint16 segment count + 1
_HAIR_INFO = b"hairstudio"


def read_hair(path) -> Strands:
    """Read a Cem Yuksel ``.hair`` file.

    The 128-byte header (magic ``HAIR``, strand and point counts, flags, defaults, info
    text) is followed by the arrays its flags name: uint16 segments per strand, float32
    points, thickness, transparency and RGB colours per point. Thickness, transparency
    and colours are checked for size and otherwise ignored.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Strands
        points (M, 3) float32, in the file's units.

    Raises
    ------
    InputError
        Missing file, wrong magic, no points array, segment counts that disagree with
        the point count, a file shorter or longer than its header promises.
    """
    data = read_input_bytes(path)
    if len(data) < _HAIR_HEADER.size:
        raise InputError(path, f"truncated .hair file: {len(data)} bytes, shorter than the "
                               f"{_HAIR_HEADER.size}-byte header")
    magic, n_strands, n_points, flags, default_segments, *_ = _HAIR_HEADER.unpack_from(data, 0)
    if magic != _HAIR_MAGIC:
        raise InputError(path, f"not a .hair file: it starts with {magic!r}, not b'HAIR'")
    if not flags & HAIR_HAS_POINTS:
        raise InputError(path, ".hair file has no points array (flag 2 is not set)")
    expected_size = _hair_file_size(n_strands, n_points, flags)
    if len(data) < expected_size:
        raise InputError(path, f"truncated .hair file: the header promises {n_strands} strands and "
                               f"{n_points} points ({expected_size} bytes) but the file has "
                               f"{len(data)} bytes")
    if len(data) > expected_size:
        raise InputError(path, f"corrupt .hair file: {len(data) - expected_size} bytes of unexpected "
                               f"data after the {n_strands} strands and {n_points} points")
    if not flags & HAIR_HAS_SEGMENTS and n_strands * (default_segments + 1) != n_points:
        # Checked before allocating: without a segments array n_strands is not bounded by the size.
        raise InputError(path, f"corrupt .hair file: {n_strands} strands of {default_segments + 1} "
                               f"points make {n_strands * (default_segments + 1)} points but the "
                               f"header says {n_points}")
    offset = _HAIR_HEADER.size
    if flags & HAIR_HAS_SEGMENTS:
        counts = np.frombuffer(data, "<u2", n_strands, offset).astype(np.int64) + 1
        offset += 2 * n_strands
    else:
        counts = np.full(n_strands, default_segments + 1, np.int64)
    if int(counts.sum()) != n_points:
        raise InputError(path, f"corrupt .hair file: the segment counts make {int(counts.sum())} "
                               f"points but the header says {n_points}")
    points = np.frombuffer(data, "<f4", 3 * n_points, offset).astype(np.float32).reshape(-1, 3)
    return Strands(points, np.concatenate([[0], np.cumsum(counts)]))


def _hair_file_size(n_strands: int, n_points: int, flags: int) -> int:
    """Bytes a .hair file with these counts and flags must have."""
    size = _HAIR_HEADER.size + 12 * n_points
    if flags & HAIR_HAS_SEGMENTS:
        size += 2 * n_strands
    if flags & HAIR_HAS_THICKNESS:
        size += 4 * n_points
    if flags & HAIR_HAS_TRANSPARENCY:
        size += 4 * n_points
    if flags & HAIR_HAS_COLORS:
        size += 12 * n_points
    return size


def write_hair(path, strands: Strands, thickness=None, colors=None) -> None:
    """Write a Cem Yuksel ``.hair`` file, atomically.

    The segments and points arrays are always written (flags 1 | 2), plus thickness
    (flag 4) and colours (flag 16) when given per point. The info field says
    ``hairstudio``. Strands without vertices cannot be represented (a ``.hair`` strand
    has segments + 1 >= 1 points) and are silently dropped, so reading the file back
    gives ``len(strands) - (strands.counts == 0).sum()`` strands.

    Parameters
    ----------
    path : str or os.PathLike
    strands : Strands
        points (M, 3) float32, metres.
    thickness : float or (M,) float32, optional
        Strand thickness, in the same units as the points; a number goes into the
        header as the default (1.0 when omitted), an array is written per point.
    colors : (3,) or (M, 3) float32, optional
        Linear RGB in [0, 1]; a triplet is the header default (white when omitted), an
        array is written per point.

    Raises
    ------
    ValueError
        A strand with more than 65536 points, or thickness / colours of the wrong size.
    """
    counts = strands.counts
    if len(counts) and counts.max() > _HAIR_MAX_POINTS_PER_STRAND:
        worst = int(np.argmax(counts))
        raise ValueError(f"strand {worst} has {int(counts[worst])} points; .hair allows at most "
                         f"{_HAIR_MAX_POINTS_PER_STRAND}")
    kept_counts = counts[counts > 0]
    default_thickness, thickness_array = _default_or_per_point(
        thickness, strands.n_points, (), 1.0, "thickness")
    default_color, color_array = _default_or_per_point(
        colors, strands.n_points, (3,), (1.0, 1.0, 1.0), "colors")
    flags = HAIR_HAS_SEGMENTS | HAIR_HAS_POINTS
    flags |= HAIR_HAS_THICKNESS if thickness_array is not None else 0
    flags |= HAIR_HAS_COLORS if color_array is not None else 0
    header = _HAIR_HEADER.pack(_HAIR_MAGIC, len(kept_counts), strands.n_points, flags, 0,
                               float(default_thickness), 0.0, *map(float, default_color),
                               _HAIR_INFO.ljust(88, b"\0"))
    with atomic_write(path, "wb") as handle:
        handle.write(header)
        # Contiguous arrays are written as they are (no copy when already float32).
        handle.write(np.ascontiguousarray(kept_counts - 1, "<u2"))
        handle.write(np.ascontiguousarray(strands.points, "<f4"))
        if thickness_array is not None:
            handle.write(np.ascontiguousarray(thickness_array, "<f4"))
        if color_array is not None:
            handle.write(np.ascontiguousarray(color_array, "<f4"))


def _default_or_per_point(value, n_points: int, item_shape: tuple, fallback, name: str):
    """``(header default, per-point array or None)`` for a thickness or colour argument."""
    if value is None:
        return np.asarray(fallback, np.float32), None
    value = np.asarray(value, np.float32)
    if value.shape == item_shape:
        return value, None
    if value.shape == (n_points, *item_shape):
        return np.asarray(fallback, np.float32), value
    raise ValueError(f"{name} must have shape {item_shape} or {(n_points, *item_shape)}, not {value.shape}")


# ---------------------------------------------------------------------------------------
# Polylines as vertices + segments: PLY and OBJ
# ---------------------------------------------------------------------------------------


def _strands_from_segments(vertices: np.ndarray, segments: np.ndarray, path) -> Strands:
    """Chain segments into strands.

    Parameters
    ----------
    vertices : (V, 3) float32
    segments : (S, 2) int64
        0-based vertex pairs, each from a vertex to the next one along its strand.

    Returns
    -------
    Strands
        One strand per chain, ordered by the chain's first vertex; a vertex without
        segments is a 1-vertex strand.
    """
    n_vertices = len(vertices)
    segments = np.asarray(segments, np.int64).reshape(-1, 2)
    if len(segments) and (segments.min() < 0 or segments.max() >= n_vertices):
        bad = segments[(segments < 0) | (segments >= n_vertices)][0]
        raise InputError(path, f"a segment refers to vertex {int(bad)} but there are only {n_vertices}")
    starts, ends = segments[:, 0], segments[:, 1]
    if np.any(starts == ends):
        raise InputError(path, f"a segment joins vertex {int(starts[starts == ends][0])} to itself")
    for column, role in ((starts, "starts"), (ends, "ends")):
        uses = np.bincount(column, minlength=n_vertices)
        if len(uses) and uses.max() > 1:
            raise InputError(path, f"vertex {int(np.argmax(uses))} {role} more than one segment, "
                                   "so the segments do not form separate strands")
    has_previous = np.zeros(n_vertices, bool)
    has_previous[ends] = True
    if np.all(ends == starts + 1):
        # Files written strand after strand: a strand starts at each vertex nothing leads to.
        first_vertices = np.flatnonzero(~has_previous)
        return Strands(vertices, np.append(first_vertices, n_vertices))
    return _follow_chains(vertices, starts, ends, has_previous, path)


def _follow_chains(vertices, starts, ends, has_previous, path) -> Strands:
    following = np.full(len(vertices), -1, np.int64)
    following[starts] = ends
    following = following.tolist()
    order, offsets = [], [0]
    for vertex in np.flatnonzero(~has_previous).tolist():
        while vertex >= 0:
            order.append(vertex)
            vertex = following[vertex]
        offsets.append(len(order))
    if len(order) != len(vertices):
        raise InputError(path, "some segments form a closed loop, which is not a strand")
    return Strands(vertices[np.array(order, np.int64)], np.array(offsets, np.int64))


def write_ply(path, strands: Strands, colors=None) -> None:
    """Write strands as a binary little-endian PLY of vertices and edges, atomically.

    ``element vertex`` has float32 x, y, z (strand after strand, root to tip), and uchar
    red, green, blue when ``colors`` are given (as MeshLab, Blender and Houdini read
    vertex colours); ``element edge`` has int32 vertex1, vertex2 for each segment between
    consecutive vertices of a strand. Strands without vertices leave no trace.

    Parameters
    ----------
    path : str or os.PathLike
    strands : Strands
        points (M, 3) float32, metres.
    colors : (M, 3) uint8, optional
        sRGB colour of each vertex.

    Raises
    ------
    ValueError
        More vertices than an int32 index reaches, or colours of the wrong shape.
    """
    if strands.n_points > _INT32_MAX:
        raise ValueError("PLY edge indices are int32; too many vertices")
    segments = strands.segments()
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape != (strands.n_points, 3):
            raise ValueError(f"colors must be ({strands.n_points}, 3), got {colors.shape}")
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertices = np.empty(strands.n_points, np.dtype(fields))
    # The records as rows of bytes: the 12 bytes of x, y, z, then the 3 colour bytes.
    rows = vertices.view(np.uint8).reshape(strands.n_points, vertices.dtype.itemsize)
    rows[:, :12] = np.ascontiguousarray(strands.points, "<f4").view(np.uint8).reshape(-1, 12)
    color_properties = ""
    if colors is not None:
        rows[:, 12:] = colors if colors.dtype == np.uint8 else np.clip(colors, 0, 255)
        color_properties = "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    header = (
        "ply\n"
        "format binary_little_endian 1.0\n"
        f"comment hairstudio strands: {len(strands)} strands, {strands.n_points} vertices\n"
        f"element vertex {strands.n_points}\n"
        "property float x\nproperty float y\nproperty float z\n"
        + color_properties +
        f"element edge {len(segments)}\n"
        "property int vertex1\nproperty int vertex2\n"
        "end_header\n"
    ).encode("ascii")
    with atomic_write(path, "wb") as handle:
        handle.write(header)
        handle.write(rows)
        handle.write(np.ascontiguousarray(segments, "<i4"))


def read_ply_colors(path) -> np.ndarray | None:
    """The per-vertex sRGB colours (red, green, blue) of a strands PLY, (M, 3) uint8, or None."""
    vertex = read_ply_elements(path).get("vertex", {})
    if not all(name in vertex and not isinstance(vertex[name], PlyList)
               for name in ("red", "green", "blue")):
        return None
    return np.stack([vertex[name] for name in ("red", "green", "blue")], axis=1).astype(np.uint8)


def read_ply_strands(path) -> Strands:
    """Read strands from a PLY of vertices and edges, such as :func:`write_ply` writes.

    Edges are chained into strands; strands come out in the order of their first
    vertex, so a file from :func:`write_ply` gives back its strands in order (except
    strands without vertices, which it could not store).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Strands
        points (M, 3) float32, in the file's units.

    Raises
    ------
    InputError
        Missing or malformed file, no vertex x, y, z or no edge element, edges that are
        out of range, branch or form loops.
    """
    elements = read_ply_elements(path)
    vertex = elements.get("vertex")
    if vertex is None or not all(name in vertex for name in "xyz"):
        raise InputError(path, "PLY file has no vertex element with x, y, z")
    edge = elements.get("edge")
    if edge is None or "vertex1" not in edge or "vertex2" not in edge:
        raise InputError(path, "PLY file has no edge element with vertex1, vertex2, so it holds no strands")
    ends = (edge["vertex1"], edge["vertex2"])
    if any(isinstance(column, PlyList) or column.dtype.kind not in "iu" for column in ends):
        raise InputError(path, "PLY edge vertex1, vertex2 must be integer properties")
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float32)
    segments = np.stack([column.astype(np.int64) for column in ends], axis=1)
    return _strands_from_segments(vertices, segments, path)


def write_obj(path, strands: Strands) -> None:
    """Write strands as an OBJ of ``v`` lines and 2-vertex ``l`` records, atomically.

    Every segment is its own ``l a b`` record (1-based): Blender's importer keeps only
    the end vertices of longer ``l`` records. Coordinates have 9 significant digits,
    which reproduce float32 exactly. Strands without vertices leave no trace.

    Parameters
    ----------
    path : str or os.PathLike
    strands : Strands
        points (M, 3) float32, metres.
    """
    with atomic_write(path, "w") as handle:
        handle.write(f"# hairstudio strands: {len(strands)} strands, {strands.n_points} vertices\n")
        write_text_rows(handle, "v %.9g %.9g %.9g\n", strands.points.astype(np.float64))
        write_text_rows(handle, "l %d %d\n", strands.segments() + 1)


def read_obj_strands(path) -> Strands:
    """Read strands from the ``v`` and ``l`` records of an OBJ, such as :func:`write_obj` writes.

    ``l`` records of any length are split into segments and chained into strands, in
    the order of each strand's first vertex; negative (relative) indices and
    ``v/vt`` corners are accepted; other records are ignored.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Strands
        points (M, 3) float32, in the file's units.

    Raises
    ------
    InputError
        Missing file, malformed ``v`` or ``l`` records, indices out of range, lines
        that branch or form loops.
    """
    text = read_input_bytes(path).decode("utf-8", errors="replace")
    segments_and_vertices = _parse_plain_obj_strands(text)
    if segments_and_vertices is None:
        segments_and_vertices = _parse_obj_strands_by_line(text, path)
    vertices, segments = segments_and_vertices
    return _strands_from_segments(vertices, segments, path)


_OBJ_NUMBER = r"[-+.0-9eEinfaINFA]+"
_OBJ_COMMENT_LINES = re.compile(r"(?:#[^\n]*\n)*")
_OBJ_PLAIN_VERTEX_LINES = re.compile(rf"(?:v {_OBJ_NUMBER} {_OBJ_NUMBER} {_OBJ_NUMBER}\n)*")
_OBJ_PLAIN_PAIR_LINES = re.compile(r"(?:l [0-9]+ [0-9]+\n)*")


def _parse_plain_obj_strands(text: str):
    """``(vertices (V, 3) float32, segments (S, 2) int64)`` for a file laid out as
    :func:`write_obj` writes it (comments, then ``v x y z`` lines, then ``l a b`` lines,
    single spaces), or None for any other file.

    Parsing whole blocks with numpy is several times faster than a loop over lines; the
    regular expressions guarantee every line has exactly its three numbers or two
    indices, so the block parse cannot silently shift values between lines.
    """
    body = text[_OBJ_COMMENT_LINES.match(text).end():]
    if body.startswith("l "):
        first_pair = 0
    else:
        found = body.find("\nl ")
        first_pair = len(body) if found < 0 else found + 1
    vertex_block, pair_block = body[:first_pair], body[first_pair:]
    if not (_OBJ_PLAIN_VERTEX_LINES.fullmatch(vertex_block) and _OBJ_PLAIN_PAIR_LINES.fullmatch(pair_block)):
        return None
    n_vertices, n_pairs = vertex_block.count("\n"), pair_block.count("\n")
    with warnings.catch_warnings():
        # fromstring warns (or, in newer numpy, raises) and stops at the first token that
        # is not a number ("1I5" passes the pattern); the line parser then says where.
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            coordinates = np.fromstring(vertex_block.replace("v ", ""), dtype=np.float64, sep=" ")
            indices = np.fromstring(pair_block.replace("l ", ""), dtype=np.int64, sep=" ")
        except (ValueError, OverflowError):
            return None
    if coordinates.size != 3 * n_vertices or indices.size != 2 * n_pairs or np.any(indices == 0):
        return None
    return coordinates.astype(np.float32).reshape(-1, 3), indices.reshape(-1, 2) - 1


def _parse_obj_strands_by_line(text: str, path):
    """``(vertices (V, 3) float32, segments (S, 2) int64)`` from any OBJ, line by line."""
    coordinates, line_indices, line_lengths, vertices_before_line = [], [], [], []
    for line_no, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if words[0] == "v":
            if len(words) < 4:
                raise InputError(path, f"line {line_no}: a 'v' record needs x, y and z")
            coordinates.append(words[1:4])
        elif words[0] == "l":
            if len(words) < 3:
                raise InputError(path, f"line {line_no}: an 'l' record needs at least two vertices")
            line_indices.extend(words[1:])
            line_lengths.append(len(words) - 1)
            vertices_before_line.append(len(coordinates))
    try:
        vertices = np.array(coordinates, dtype=np.float64).astype(np.float32).reshape(-1, 3)
    except ValueError as error:
        raise InputError(path, "a 'v' record has a coordinate that is not a number") from error
    return vertices, _obj_line_segments(line_indices, line_lengths, vertices_before_line, path)


def _obj_line_segments(tokens, lengths, vertices_before, path) -> np.ndarray:
    """(S, 2) int64 0-based segments from the indices of ``l`` records."""
    if any("/" in token for token in tokens):
        tokens = [token.split("/", 1)[0] for token in tokens]
    try:
        indices = np.array(tokens, dtype=np.int64) if tokens else np.zeros(0, np.int64)
    except OverflowError as error:
        raise InputError(path, "an 'l' record has an index out of range") from error
    except ValueError as error:
        raise InputError(path, "an 'l' record has an index that is not an integer") from error
    if np.any(indices == 0):
        raise InputError(path, "an 'l' record has index 0 (OBJ indices start at 1)")
    lengths = np.asarray(lengths, np.int64)
    # A negative index counts back from the last vertex defined before its record.
    defined = np.repeat(np.asarray(vertices_before, np.int64), lengths)
    indices = np.where(indices > 0, indices - 1, defined + indices)
    is_last_of_record = np.zeros(len(indices), bool)
    is_last_of_record[np.cumsum(lengths) - 1] = True
    firsts = np.flatnonzero(~is_last_of_record)
    return np.stack([indices[firsts], indices[firsts + 1]], axis=1)


# ---------------------------------------------------------------------------------------
# Dispatch
# ---------------------------------------------------------------------------------------

_READERS = {".data": read_data, ".hair": read_hair, ".ply": read_ply_strands, ".obj": read_obj_strands}
_WRITERS = {".data": write_data, ".hair": write_hair, ".ply": write_ply, ".obj": write_obj}


def read_strands(path) -> Strands:
    """Read strands from ``.data``, ``.hair``, ``.ply`` or ``.obj``, by suffix.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Strands

    Raises
    ------
    InputError
        Unknown suffix, a vertex that is not a finite number, or anything the format's
        reader rejects.
    """
    path = Path(path)
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(path, f"unknown strand format {path.suffix!r} (use {', '.join(_READERS)})")
    strands = reader(path)
    if not np.isfinite(strands.points).all():
        raise InputError(path, "some strand vertices are not finite numbers (NaN or infinity)")
    return strands


def write_strands(path, strands: Strands) -> None:
    """Write strands, atomically, as ``.data``, ``.hair``, ``.ply`` or ``.obj``, by suffix.

    See each writer for the strands its format cannot hold.

    Parameters
    ----------
    path : str or os.PathLike
    strands : Strands
        points (M, 3) float32, metres.

    Raises
    ------
    InputError
        Unknown suffix, or the file cannot be created.
    """
    path = Path(path)
    writer = _WRITERS.get(path.suffix.lower())
    if writer is None:
        raise InputError(path, f"unknown strand format {path.suffix!r} (use {', '.join(_WRITERS)})")
    writer(path, strands)
