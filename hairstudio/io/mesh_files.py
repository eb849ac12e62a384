"""Triangle mesh files: Wavefront OBJ and PLY, plus a general PLY element reader.

Only numpy is used. Writers are atomic (see :mod:`hairstudio.io.atomic`); readers raise
:class:`~hairstudio.core.errors.InputError` naming the file for anything they cannot use.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.io.atomic import atomic_write, read_input_bytes

# Rows formatted per ``%`` operation when writing text: big enough to be fast, small
# enough that the formatted chunk stays a few megabytes.
_TEXT_CHUNK_ROWS = 65536

# ---------------------------------------------------------------------------------------
# PLY
# ---------------------------------------------------------------------------------------

_PLY_SCALAR_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
# A line of its own, so a comment mentioning end_header does not end the header.
_PLY_END_HEADER = re.compile(rb"\nend_header[ \t]*\r?\n")


class PlyList(NamedTuple):
    """A PLY list property as a ragged array.

    Attributes
    ----------
    counts : (R,) int64
        Items in each row's list.
    values : (sum(counts),) array
        All items, row after row, in the property's item type.
    """

    counts: np.ndarray
    values: np.ndarray


class _PlyProperty(NamedTuple):
    name: str
    dtype: str                    # item type, e.g. "f4"
    count_dtype: str | None       # list length type; None for a scalar property


class _PlyElement(NamedTuple):
    name: str
    count: int
    properties: list


def _parse_ply_header(data: bytes, path) -> tuple[str, list, int]:
    """Format name, elements and the byte offset where the body starts."""
    if not (data.startswith(b"ply\n") or data.startswith(b"ply\r\n")):
        raise InputError(path, "not a PLY file (it does not start with a 'ply' line)")
    end_line = _PLY_END_HEADER.search(data)
    if end_line is None:
        raise InputError(path, "PLY header has no 'end_header' line")
    try:
        header_lines = data[:end_line.start()].decode("ascii").splitlines()
    except UnicodeDecodeError as error:
        raise InputError(path, "PLY header is not ASCII text") from error
    ply_format, elements = None, []
    for line_no, line in enumerate(header_lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        keyword = words[0]
        if keyword == "format":
            if len(words) < 2 or words[1] not in _PLY_FORMATS:
                raise InputError(path, f"PLY header line {line_no}: unknown format {line.strip()!r}")
            ply_format = words[1]
        elif keyword == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise InputError(path, f"PLY header line {line_no}: bad element line {line.strip()!r}")
            elements.append(_PlyElement(words[1], int(words[2]), []))
        elif keyword == "property":
            if not elements:
                raise InputError(path, f"PLY header line {line_no}: property before any element")
            elements[-1].properties.append(_parse_ply_property(words, line_no, path))
        else:
            raise InputError(path, f"PLY header line {line_no}: unknown keyword {keyword!r}")
    if ply_format is None:
        raise InputError(path, "PLY header has no 'format' line")
    return ply_format, elements, end_line.end()


def _parse_ply_property(words, line_no, path) -> _PlyProperty:
    if len(words) == 3 and words[1] in _PLY_SCALAR_TYPES:
        return _PlyProperty(words[2], _PLY_SCALAR_TYPES[words[1]], None)
    if (len(words) == 5 and words[1] == "list" and words[2] in _PLY_SCALAR_TYPES
            and words[3] in _PLY_SCALAR_TYPES and _PLY_SCALAR_TYPES[words[2]][0] in "iu"):
        return _PlyProperty(words[4], _PLY_SCALAR_TYPES[words[3]], _PLY_SCALAR_TYPES[words[2]])
    raise InputError(path, f"PLY header line {line_no}: bad property line {' '.join(words)!r}")


def read_ply_elements(path) -> dict[str, dict[str, np.ndarray | PlyList]]:
    """Every element of a PLY file (ASCII or binary, either byte order), by name.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    dict
        ``{element name: {property name: values}}``; a scalar property is an ``(R,)``
        array of its declared type (native byte order), a list property a
        :class:`PlyList`.

    Raises
    ------
    InputError
        Missing file, malformed header, a body shorter or longer than the header
        promises, a negative list length.
    """
    data = read_input_bytes(path)
    ply_format, elements, offset = _parse_ply_header(data, path)
    if ply_format == "ascii":
        return _read_ply_ascii_body(data[offset:], elements, path)
    endian = _PLY_FORMATS[ply_format]
    result = {}
    for element in elements:
        result[element.name], offset = _read_ply_binary_element(data, offset, element, endian, path)
    if offset != len(data):
        raise InputError(path, f"{len(data) - offset} bytes of unexpected data after the last PLY element")
    return result


def _ply_truncated(path, element) -> InputError:
    return InputError(path, f"truncated PLY file: the file ends inside element "
                            f"'{element.name}' ({element.count} rows promised)")


def _read_ply_binary_element(data, offset, element, endian, path):
    """Columns of one binary element and the offset just after it."""
    if all(prop.count_dtype is None for prop in element.properties):
        row_dtype = np.dtype([(prop.name, endian + prop.dtype) for prop in element.properties])
        return _read_fixed_rows(data, offset, element, row_dtype, path)
    list_lengths = _first_row_list_lengths(data, offset, element, endian, path)
    if list_lengths is not None:
        fields = []
        for prop in element.properties:
            if prop.count_dtype is None:
                fields.append((prop.name, endian + prop.dtype))
            else:
                fields.append((prop.name + "\0count", endian + prop.count_dtype))
                fields.append((prop.name, endian + prop.dtype, (list_lengths[prop.name],)))
        row_dtype = np.dtype(fields)
        if offset + element.count * row_dtype.itemsize <= len(data):
            rows = np.frombuffer(data, row_dtype, element.count, offset)
            if all(np.all(rows[prop.name + "\0count"] == list_lengths[prop.name])
                   for prop in element.properties if prop.count_dtype is not None):
                columns = {}
                for prop in element.properties:
                    column = rows[prop.name]
                    if prop.count_dtype is None:
                        columns[prop.name] = column.astype(prop.dtype)
                    else:
                        counts = np.full(element.count, list_lengths[prop.name], np.int64)
                        columns[prop.name] = PlyList(counts, column.reshape(-1).astype(prop.dtype))
                return columns, offset + element.count * row_dtype.itemsize
    # Lists of varying length: every row's size depends on the one before, so walk them.
    return _read_ragged_rows(data, offset, element, endian, path)


def _read_fixed_rows(data, offset, element, row_dtype, path):
    end = offset + element.count * row_dtype.itemsize
    if end > len(data):
        raise _ply_truncated(path, element)
    rows = np.frombuffer(data, row_dtype, element.count, offset)
    columns = {name: rows[name].astype(rows.dtype[name].newbyteorder("=")) for name in rows.dtype.names}
    return columns, end


def _first_row_list_lengths(data, offset, element, endian, path):
    """List length of each list property in the first row, or None if there are no rows."""
    if element.count == 0:
        return None
    lengths = {}
    for prop in element.properties:
        size = np.dtype(prop.dtype).itemsize
        if prop.count_dtype is None:
            offset += size
            continue
        code = endian + _STRUCT_CODES[prop.count_dtype]
        if offset + struct.calcsize(code) > len(data):
            raise _ply_truncated(path, element)
        (length,) = struct.unpack_from(code, data, offset)
        if length < 0:
            raise InputError(path, f"PLY element '{element.name}' row 0 has a negative list length")
        lengths[prop.name] = length
        offset += struct.calcsize(code) + length * size
    return lengths


def _read_ragged_rows(data, offset, element, endian, path):
    scalars = {prop.name: [] for prop in element.properties if prop.count_dtype is None}
    lists = {prop.name: ([], []) for prop in element.properties if prop.count_dtype is not None}
    for row in range(element.count):
        for prop in element.properties:
            item_code = _STRUCT_CODES[prop.dtype]
            try:
                if prop.count_dtype is None:
                    scalars[prop.name].append(struct.unpack_from(endian + item_code, data, offset)[0])
                    offset += struct.calcsize(item_code)
                    continue
                count_code = endian + _STRUCT_CODES[prop.count_dtype]
                (length,) = struct.unpack_from(count_code, data, offset)
                if length < 0:
                    raise InputError(path, f"PLY element '{element.name}' row {row} has a "
                                           "negative list length")
                offset += struct.calcsize(count_code)
                items = struct.unpack_from(f"{endian}{length}{item_code}", data, offset)
                offset += length * struct.calcsize(item_code)
            except struct.error as error:
                raise _ply_truncated(path, element) from error
            counts, values = lists[prop.name]
            counts.append(length)
            values.extend(items)
    columns = {}
    for prop in element.properties:
        if prop.count_dtype is None:
            columns[prop.name] = np.array(scalars[prop.name], dtype=prop.dtype)
        else:
            counts, values = lists[prop.name]
            columns[prop.name] = PlyList(np.array(counts, np.int64), np.array(values, dtype=prop.dtype))
    return columns, offset


def _read_ply_ascii_body(body: bytes, elements, path):
    try:
        tokens = body.decode("ascii").split()
    except UnicodeDecodeError as error:
        raise InputError(path, "ASCII PLY body contains non-ASCII bytes") from error
    position, result = 0, {}
    for element in elements:
        if all(prop.count_dtype is None for prop in element.properties):
            result[element.name], position = _read_ply_ascii_table(tokens, position, element, path)
            continue
        columns = {prop.name: [] for prop in element.properties}
        for row in range(element.count):
            for prop in element.properties:
                if prop.count_dtype is None:
                    if position >= len(tokens):
                        raise _ply_truncated(path, element)
                    columns[prop.name].append(tokens[position])
                    position += 1
                    continue
                length = _ascii_int(tokens, position, element, path)
                if length < 0:
                    raise InputError(path, f"PLY element '{element.name}' row {row} has a "
                                           "negative list length")
                if position + 1 + length > len(tokens):
                    raise _ply_truncated(path, element)
                columns[prop.name].append(tokens[position + 1:position + 1 + length])
                position += 1 + length
        result[element.name] = {prop.name: _ascii_column(columns[prop.name], prop, element, path)
                                for prop in element.properties}
    if position != len(tokens):
        raise InputError(path, f"{len(tokens) - position} unexpected values after the last PLY element")
    return result


def _read_ply_ascii_table(tokens, position, element, path):
    """Columns of an ASCII element without list properties, and the position after it."""
    n_values = element.count * len(element.properties)
    if position + n_values > len(tokens):
        raise _ply_truncated(path, element)
    try:
        table = np.array(tokens[position:position + n_values], dtype=np.float64)
    except ValueError as error:
        raise InputError(path, f"PLY element '{element.name}' has a value that is not a number") from error
    table = table.reshape(element.count, len(element.properties))
    columns = {prop.name: table[:, k].astype(prop.dtype) for k, prop in enumerate(element.properties)}
    return columns, position + n_values


def _ascii_int(tokens, position, element, path) -> int:
    if position >= len(tokens):
        raise _ply_truncated(path, element)
    try:
        return int(tokens[position])
    except ValueError as error:
        raise InputError(path, f"PLY element '{element.name}': list length {tokens[position]!r} "
                               "is not an integer") from error


def _ascii_column(column, prop, element, path):
    try:
        if prop.count_dtype is None:
            return np.array(column, dtype=np.float64).astype(prop.dtype)
        counts = np.array([len(items) for items in column], np.int64)
        flat = [token for items in column for token in items]
        return PlyList(counts, np.array(flat, dtype=np.float64).astype(prop.dtype))
    except ValueError as error:
        raise InputError(path, f"PLY element '{element.name}' property '{prop.name}' "
                               "has a value that is not a number") from error


def _fan_triangulate(counts: np.ndarray, values: np.ndarray, path) -> np.ndarray:
    """(T, 3) int64 triangles from polygons given as a ragged index list.

    Polygon ``(a, b, c, d, ...)`` becomes ``(a, b, c), (a, c, d), ...``.
    """
    counts = np.asarray(counts, np.int64)
    values = np.asarray(values, np.int64)
    if np.any(counts < 3):
        bad = int(np.flatnonzero(counts < 3)[0])
        raise InputError(path, f"face {bad} has {int(counts[bad])} vertices; a face needs at least 3")
    if np.all(counts == 3):
        return values.reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    triangles_per_face = counts - 2
    first = np.repeat(starts, triangles_per_face)
    # k-th triangle of its face, counted from 1 so it uses corners k and k + 1.
    k = np.arange(len(first)) - np.repeat(np.cumsum(triangles_per_face) - triangles_per_face,
                                          triangles_per_face) + 1
    return np.stack([values[first], values[first + k], values[first + k + 1]], axis=1)


def _check_face_indices(faces: np.ndarray, n_vertices: int, path, what: str = "vertex") -> None:
    if len(faces) and (faces.min() < 0 or faces.max() >= n_vertices):
        bad = faces[(faces < 0) | (faces >= n_vertices)][0]
        raise InputError(path, f"a face refers to {what} {int(bad)} but there are only {n_vertices}")


def _read_ply_mesh(path) -> TriangleMesh:
    elements = read_ply_elements(path)
    vertex = elements.get("vertex")
    if vertex is None or not all(name in vertex for name in "xyz"):
        raise InputError(path, "PLY file has no vertex element with x, y, z")
    vertices = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float64)
    face = elements.get("face", {})
    indices = face.get("vertex_indices", face.get("vertex_index"))
    if not isinstance(indices, PlyList) or len(indices.counts) == 0:
        raise InputError(path, "PLY file has no faces")
    faces = _fan_triangulate(indices.counts, indices.values, path)
    _check_face_indices(faces, len(vertices), path)
    uv = None
    for u_name, v_name in (("s", "t"), ("u", "v"), ("texture_u", "texture_v")):
        if u_name in vertex and v_name in vertex:
            uv = np.stack([vertex[u_name], vertex[v_name]], axis=1)
            break
    return TriangleMesh(vertices, faces, uv=uv, uv_faces=None if uv is None else faces.copy())


def _write_ply_mesh(path, mesh: TriangleMesh) -> None:
    header = (
        "ply\n"
        "format binary_little_endian 1.0\n"
        f"comment hairstudio mesh: {mesh.n_vertices} vertices, {mesh.n_faces} triangles\n"
        f"element vertex {mesh.n_vertices}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {mesh.n_faces}\n"
        "property list uchar int vertex_indices\n"
        "end_header\n"
    ).encode("ascii")
    face_rows = np.empty(mesh.n_faces, np.dtype([("count", "u1"), ("indices", "<i4", (3,))]))
    face_rows["count"] = 3
    face_rows["indices"] = mesh.faces
    with atomic_write(path, "wb") as handle:
        handle.write(header)
        handle.write(mesh.vertices.astype("<f4").tobytes())
        handle.write(face_rows.tobytes())


# ---------------------------------------------------------------------------------------
# OBJ
# ---------------------------------------------------------------------------------------

def write_text_rows(handle, row_format: str, values: np.ndarray) -> None:
    """Write ``row_format % row`` for each row of ``values``, a chunk at a time.

    Parameters
    ----------
    handle : text file
    row_format : str
        ``%``-format of one row including its ``"\\n"``, e.g. ``"v %.9g %.9g %.9g\\n"``.
    values : (R, C) array
        ``C`` must match the number of fields in ``row_format``.
    """
    for start in range(0, len(values), _TEXT_CHUNK_ROWS):
        chunk = values[start:start + _TEXT_CHUNK_ROWS]
        handle.write((row_format * len(chunk)) % tuple(chunk.ravel().tolist()))


def _write_obj_mesh(path, mesh: TriangleMesh) -> None:
    with atomic_write(path, "w") as handle:
        handle.write(f"# hairstudio mesh: {mesh.n_vertices} vertices, {mesh.n_faces} triangles\n")
        # 17 significant digits reproduce a float64 exactly.
        write_text_rows(handle, "v %.17g %.17g %.17g\n", mesh.vertices)
        if mesh.uv is not None:
            # 9 significant digits reproduce a float32 exactly.
            write_text_rows(handle, "vt %.9g %.9g\n", mesh.uv.astype(np.float64))
            corners = np.stack([mesh.faces + 1, mesh.uv_faces + 1], axis=2).reshape(-1, 6)
            write_text_rows(handle, "f %d/%d %d/%d %d/%d\n", corners)
        else:
            write_text_rows(handle, "f %d %d %d\n", mesh.faces + 1)


def _obj_index(token: str, n_defined: int, line_no: int, path) -> int:
    """0-based index from an OBJ 1-based (or negative, relative) index."""
    try:
        index = int(token)
    except ValueError as error:
        raise InputError(path, f"line {line_no}: {token!r} is not an index") from error
    if index == 0:
        raise InputError(path, f"line {line_no}: index 0 (OBJ indices start at 1)")
    if abs(index) > 2**62:
        raise InputError(path, f"line {line_no}: index {token[:24]} is out of range")
    return index - 1 if index > 0 else n_defined + index


def _read_obj_mesh(path) -> TriangleMesh:
    text = read_input_bytes(path).decode("utf-8", errors="replace")
    vertices, uvs = [], []
    face_counts, corner_vertices, corner_uvs = [], [], []
    for line_no, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        keyword = words[0]
        try:
            if keyword == "v":
                vertices.append((float(words[1]), float(words[2]), float(words[3])))
            elif keyword == "vt":
                uvs.append((float(words[1]), float(words[2]) if len(words) > 2 else 0.0))
            elif keyword == "f":
                face_counts.append(len(words) - 1)
                for corner in words[1:]:
                    parts = corner.split("/")
                    corner_vertices.append(_obj_index(parts[0], len(vertices), line_no, path))
                    if len(parts) > 1 and parts[1] != "":
                        corner_uvs.append(_obj_index(parts[1], len(uvs), line_no, path))
                    else:
                        corner_uvs.append(None)
        except (IndexError, ValueError) as error:
            raise InputError(path, f"line {line_no}: malformed {keyword!r} record") from error
    if not face_counts:
        raise InputError(path, "OBJ file has no faces")
    faces = _fan_triangulate(np.array(face_counts), np.array(corner_vertices), path)
    _check_face_indices(faces, len(vertices), path)
    uv = uv_faces = None
    # UVs only when every corner has one; a partial atlas is dropped.
    if uvs and None not in corner_uvs:
        uv_faces = _fan_triangulate(np.array(face_counts), np.array(corner_uvs, np.int64), path)
        _check_face_indices(uv_faces, len(uvs), path, what="texture coordinate")
        uv = np.array(uvs, np.float64).astype(np.float32)
    return TriangleMesh(np.array(vertices, np.float64).reshape(-1, 3), faces, uv=uv, uv_faces=uv_faces)


# ---------------------------------------------------------------------------------------
# Dispatch
# ---------------------------------------------------------------------------------------

def write_mesh(path, mesh: TriangleMesh) -> None:
    """Write a triangle mesh, atomically, in the format the suffix names.

    ``.obj``: ``v`` lines (17 significant digits, float64-exact), ``vt`` lines when the
    mesh has UVs and ``f v/vt`` records (1-based). ``.ply``: binary little-endian,
    vertices as float32 x, y, z and faces as ``list uchar int vertex_indices``; PLY keeps
    no UVs (a UV atlas has its own corner indices, which PLY cannot hold).

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.obj`` or ``.ply``.
    mesh : TriangleMesh
        Vertices in metres.

    Raises
    ------
    InputError
        Unknown suffix, or the file cannot be created.
    ValueError
        A face refers to a vertex the mesh does not have.
    """
    path = Path(path)
    if len(mesh.faces) and (mesh.faces.min() < 0 or mesh.faces.max() >= mesh.n_vertices):
        raise ValueError("mesh faces refer to vertices the mesh does not have")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        _write_obj_mesh(path, mesh)
    elif suffix == ".ply":
        _write_ply_mesh(path, mesh)
    else:
        raise InputError(path, f"unknown mesh format {path.suffix!r} (use .obj or .ply)")


def read_mesh(path) -> TriangleMesh:
    """Read a mesh from ``.obj`` or ``.ply``, fan-triangulating polygons.

    OBJ: ``v``, ``vt`` and ``f`` records (``v``, ``v/vt``, ``v/vt/vn``, ``v//vn`` corners,
    negative indices allowed); normals, groups and materials are ignored; UVs are kept only
    when every face corner has one. PLY: ASCII or binary, ``vertex`` x, y, z (and ``s``,
    ``t`` or ``u``, ``v`` as per-vertex UVs), ``face`` ``vertex_indices``.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    TriangleMesh
        vertices (V, 3) float64 in the file's units, faces (F, 3) int64.

    Raises
    ------
    InputError
        Unknown suffix, a missing or malformed file, out-of-range indices, no faces.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply"):
        raise InputError(path, f"unknown mesh format {path.suffix!r} (use .obj or .ply)")
    mesh = _read_obj_mesh(path) if suffix == ".obj" else _read_ply_mesh(path)
    if not np.isfinite(mesh.vertices).all():
        raise InputError(path, "some vertices are not finite numbers (NaN or infinity)")
    return mesh
