"""Hair as USD: ``BasisCurves`` strands, optional guides, and meshes, in one stage.

The layout (DESIGN.md, "Outputs of reconstruct"), chosen so that the file lands as native
hair in Blender 4.2+ (a Curves object), Houdini and Unreal (a Groom):

- stage metadata ``upAxis = "Y"``, ``metersPerUnit = 1``; ``/Hair`` is an ``Xform``, the
  stage's ``defaultPrim``, with the ``GroomAPI`` schema applied (Unreal makes a Groom only
  from prims that have it);
- ``/Hair/strands``: one ``BasisCurves`` prim, ``type = linear``, ``wrap = nonperiodic``
  (a bspline imports as NURBS that miss the points, a bezier changes the point count),
  ``widths`` per vertex in metres (diameters; Blender reads per-strand widths per point and
  fills the radius with garbage), an authored ``extent``, and the primvars
  ``groom_root_uv`` (per strand, float2), ``groom_id`` (per strand, int), ``groom_guide``
  (per strand, int), ``surface_uv_coordinate`` (per strand, float2: Blender keeps it as the
  hair's surface UV) and, when colours are given, ``displayColor`` and ``groom_color`` (per
  vertex, linear RGB; an indexed primvar when the colours come as a list and an index);
- ``/Hair/guides`` (optional): the guide strands as a second ``BasisCurves`` prim with
  ``purpose = guide`` and ``groom_guide = 1`` (Blender skips guide prims unless asked);
- ``/Head/<name>``: each mesh (the head, the scalp) as a ``Mesh`` prim, triangles wound
  counter-clockwise seen from outside (right-handed), UVs as the ``st`` primvar.

Strands of fewer than two vertices cannot be linear curves: they are left out (their
``groom_id`` numbers stay those of the strands given).
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.io.atomic import PARTIAL_SUFFIX

#: Path of the groom's root prim (the stage's default prim).
HAIR_PRIM = "/Hair"
#: Path of the strands' BasisCurves prim.
STRANDS_PRIM = "/Hair/strands"
#: Path of the guides' BasisCurves prim.
GUIDES_PRIM = "/Hair/guides"
#: Parent of the mesh prims.
MESHES_PRIM = "/Head"
#: The applied API schema Unreal's groom translator looks for.
GROOM_API = "GroomAPI"

SUFFIXES = (".usdc", ".usda", ".usd")


@dataclass(eq=False)
class HairCurves:
    """One set of curves with its per-vertex and per-strand data.

    Parameters
    ----------
    strands : Strands
        points (M, 3) float32, metres, world frame (+y up); every strand has two or more
        vertices.
    widths : (M,) float32, metres
        Diameter at each vertex.
    root_uv : (N, 2) float32
        Each strand's root on the scalp's UV map, in [0, 1].
    strand_ids : (N,) int32
        ``groom_id`` of each strand.
    colours : (K, 3) float32, optional
        Linear RGB in [0, 1]: one per vertex (K = M), or a list that ``colour_index`` points
        into.
    colour_index : (M,) int32, optional
        Each vertex's row of ``colours`` (written as the primvars' ``indices``).
    guide : bool
        These curves are guides (``groom_guide = 1``, ``purpose = guide``).
    """

    strands: Strands
    widths: np.ndarray
    root_uv: np.ndarray
    strand_ids: np.ndarray
    colours: np.ndarray | None = None
    colour_index: np.ndarray | None = None
    guide: bool = False

    def __post_init__(self):
        n, m = len(self.strands), self.strands.n_points
        self.widths = np.ascontiguousarray(self.widths, dtype=np.float32).reshape(-1)
        self.root_uv = np.ascontiguousarray(self.root_uv, dtype=np.float32).reshape(-1, 2)
        self.strand_ids = np.ascontiguousarray(self.strand_ids, dtype=np.int32).reshape(-1)
        if self.colours is not None:
            self.colours = np.ascontiguousarray(self.colours, dtype=np.float32).reshape(-1, 3)
        if self.colour_index is not None:
            self.colour_index = np.ascontiguousarray(self.colour_index, dtype=np.int32).reshape(-1)
        colour_rows = len(self.colour_index) if self.colour_index is not None else (
            len(self.colours) if self.colours is not None else m)
        if len(self.widths) != m or len(self.root_uv) != n or len(self.strand_ids) != n or colour_rows != m:
            raise ValueError(f"curve data sizes do not match {n} strands of {m} points")
        if self.colour_index is not None and len(self.colour_index) and (
                self.colours is None or self.colour_index.min() < 0
                or self.colour_index.max() >= len(self.colours)):
            raise ValueError("colour_index points outside the colours")
        if n and self.strands.counts.min() < 2:
            raise ValueError("linear curves need two or more vertices per strand")

    def vertex_colours(self) -> np.ndarray | None:
        """(M, 3) float32 colour of each vertex, or None."""
        if self.colours is None or self.colour_index is None:
            return self.colours
        return self.colours[self.colour_index]


@dataclass(eq=False)
class UsdHair:
    """What :func:`read_usd` found in a hair file.

    Parameters
    ----------
    strands : HairCurves
        ``/Hair/strands``.
    guides : HairCurves or None
        ``/Hair/guides`` when the file has it.
    meshes : dict of str to TriangleMesh
        The ``Mesh`` prims under ``/Head`` by name (UVs from their ``st`` primvar).
    up_axis : str
    meters_per_unit : float
    extent : (2, 3) float32, metres
        The strands' authored extent (lower, upper corner).
    api_schemas : list of str
        The schemas applied on the default prim.
    curve_type, wrap, widths_interpolation : str
        The strands prim's basis curve type, wrap and widths interpolation.
    """

    strands: HairCurves
    guides: HairCurves | None
    meshes: dict = field(default_factory=dict)
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    extent: np.ndarray | None = None
    api_schemas: list = field(default_factory=list)
    curve_type: str = "linear"
    wrap: str = "nonperiodic"
    widths_interpolation: str = "vertex"


def point_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper corners, (3,) each, of (N, 3) points (N > 0).

    Column by column: numpy's ``min(axis=0)`` over millions of rows of three is about 15
    times slower.
    """
    lower = np.array([points[:, k].min() for k in range(points.shape[1])])
    upper = np.array([points[:, k].max() for k in range(points.shape[1])])
    return lower, upper


def drop_short_strands(strands: Strands) -> tuple[Strands, np.ndarray]:
    """The strands with two or more vertices and their indices in ``strands``.

    Returns
    -------
    kept : Strands
    index : (K,) int64
    """
    index = np.flatnonzero(strands.counts >= 2)
    if len(index) == len(strands):
        return strands, index
    point_mask = np.repeat(strands.counts >= 2, strands.counts)
    counts = strands.counts[index]
    return Strands(strands.points[point_mask], np.concatenate([[0], np.cumsum(counts)])), index


def _check_suffix(path: Path) -> None:
    if path.suffix.lower() not in SUFFIXES:
        raise InputError(path, f"not a USD file name (expected {', '.join(SUFFIXES)})")


def write_usd(path, strands: HairCurves, guides: HairCurves | None = None,
              meshes: dict | None = None) -> None:
    """Write hair curves (and meshes) into a USD file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.usdc`` (binary crate), ``.usda`` (text) or ``.usd`` (crate).
    strands : HairCurves
        The strands (``/Hair/strands``).
    guides : HairCurves, optional
        Guide curves (``/Hair/guides``, ``purpose = guide``).
    meshes : dict of str to TriangleMesh, optional
        Meshes to add under ``/Head`` (e.g. ``{"head": ..., "scalp": ...}``), world frame,
        metres; a mesh's ``uv`` becomes its ``st`` primvar.

    Raises
    ------
    InputError
        A file name that is not USD, or a folder that cannot be written.
    """
    path = Path(path)
    _check_suffix(path)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, HAIR_PRIM).GetPrim()
    stage.SetDefaultPrim(root)
    root.AddAppliedSchema(GROOM_API)
    _define_curves(stage, STRANDS_PRIM, strands)
    if guides is not None and len(guides.strands):
        _define_curves(stage, GUIDES_PRIM, guides)
    if meshes:
        UsdGeom.Xform.Define(stage, MESHES_PRIM)
        for name, mesh in meshes.items():
            _define_mesh(stage, f"{MESHES_PRIM}/{Tf.MakeValidIdentifier(name)}", mesh)
    # Sdf infers the format from the extension, so the temporary name keeps it.
    temp = path.with_name(path.stem + PARTIAL_SUFFIX + path.suffix)
    args = {"format": "usdc"} if path.suffix.lower() == ".usd" else {}
    try:
        if not path.parent.is_dir():
            raise InputError(path, "cannot write the file: no such folder")
        if not stage.GetRootLayer().Export(str(temp), "written by hairstudio", args):
            raise InputError(path, "cannot write the file")
        os.replace(temp, path)
    except OSError as error:
        raise InputError(path, f"cannot write the file: {error.strerror or error}") from error
    finally:
        with contextlib.suppress(OSError):
            os.remove(temp)


def _define_curves(stage, prim_path: str, curves: HairCurves):
    prim = UsdGeom.BasisCurves.Define(stage, prim_path)
    prim.CreateTypeAttr(UsdGeom.Tokens.linear)
    prim.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(curves.strands.points))
    prim.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(curves.strands.counts.astype(np.int32)))
    prim.CreateWidthsAttr(Vt.FloatArray.FromNumpy(curves.widths))
    prim.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    if curves.strands.n_points:
        radius = float(curves.widths.max()) / 2
        lower, upper = point_bounds(curves.strands.points)
        lower, upper = lower - radius, upper + radius
    else:
        lower = upper = np.zeros(3, np.float32)
    prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lower)), Gf.Vec3f(*map(float, upper))]))
    if curves.guide:
        prim.CreatePurposeAttr(UsdGeom.Tokens.guide)
    primvars = UsdGeom.PrimvarsAPI(prim)
    uniform, vertex = UsdGeom.Tokens.uniform, UsdGeom.Tokens.vertex
    n = len(curves.strands)
    primvars.CreatePrimvar("groom_root_uv", Sdf.ValueTypeNames.Float2Array, uniform).Set(
        Vt.Vec2fArray.FromNumpy(curves.root_uv))
    primvars.CreatePrimvar("surface_uv_coordinate", Sdf.ValueTypeNames.Float2Array, uniform).Set(
        Vt.Vec2fArray.FromNumpy(curves.root_uv))
    primvars.CreatePrimvar("groom_id", Sdf.ValueTypeNames.IntArray, uniform).Set(
        Vt.IntArray.FromNumpy(curves.strand_ids))
    primvars.CreatePrimvar("groom_guide", Sdf.ValueTypeNames.IntArray, uniform).Set(
        Vt.IntArray.FromNumpy(np.full(n, int(curves.guide), np.int32)))
    if curves.colours is not None:
        colours = Vt.Vec3fArray.FromNumpy(curves.colours)
        index = None if curves.colour_index is None else Vt.IntArray.FromNumpy(curves.colour_index)
        for name in ("displayColor", "groom_color"):
            primvar = primvars.CreatePrimvar(name, Sdf.ValueTypeNames.Color3fArray, vertex)
            primvar.Set(colours)
            if index is not None:
                primvar.SetIndices(index)
    return prim


def _define_mesh(stage, prim_path: str, mesh: TriangleMesh):
    prim = UsdGeom.Mesh.Define(stage, prim_path)
    vertices = mesh.vertices.astype(np.float32)
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(vertices))
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(mesh.n_faces, 3, np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.faces.astype(np.int32).reshape(-1)))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    prim.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    if len(vertices):
        lower, upper = point_bounds(vertices)
        prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lower)), Gf.Vec3f(*map(float, upper))]))
    if mesh.uv is not None:
        st = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.uv))
        st.SetIndices(Vt.IntArray.FromNumpy(mesh.uv_faces.astype(np.int32).reshape(-1)))
    return prim


def read_usd(path) -> UsdHair:
    """Read a hair file written by :func:`write_usd` (or laid out the same way).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    UsdHair

    Raises
    ------
    InputError
        A missing file, a file USD cannot open, or one without a ``BasisCurves`` prim at
        ``/Hair/strands``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as error:
        raise InputError(path, "not a USD file USD can open") from error
    if stage is None:
        raise InputError(path, "not a USD file USD can open")
    prim = stage.GetPrimAtPath(STRANDS_PRIM)
    if not prim or not prim.IsA(UsdGeom.BasisCurves):
        raise InputError(path, f"no BasisCurves prim at {STRANDS_PRIM}")
    guides = stage.GetPrimAtPath(GUIDES_PRIM)
    meshes = {}
    parent = stage.GetPrimAtPath(MESHES_PRIM)
    if parent:
        for child in parent.GetChildren():
            if child.IsA(UsdGeom.Mesh):
                meshes[child.GetName()] = _read_mesh(UsdGeom.Mesh(child))
    curves = UsdGeom.BasisCurves(prim)
    default = stage.GetDefaultPrim()
    extent = curves.GetExtentAttr().Get()
    return UsdHair(
        strands=_read_curves(curves, path),
        guides=_read_curves(UsdGeom.BasisCurves(guides), path) if guides else None,
        meshes=meshes,
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        extent=None if extent is None else np.array(extent, dtype=np.float32),
        api_schemas=_api_schemas(default),
        curve_type=str(curves.GetTypeAttr().Get()),
        wrap=str(curves.GetWrapAttr().Get()),
        widths_interpolation=str(curves.GetWidthsInterpolation()),
    )


def _api_schemas(prim) -> list:
    """The ``apiSchemas`` a prim authors, registered or not (``GroomAPI`` is Unreal's)."""
    operations = prim.GetMetadata("apiSchemas") if prim else None
    return list(operations.ApplyOperations([])) if operations is not None else []


def _array(attribute, dtype, width=None):
    value = attribute.Get() if attribute else None
    if value is None:
        return None
    array = np.array(value, dtype=dtype)
    return array.reshape(-1, width) if width else array.reshape(-1)


def _read_curves(curves, path) -> HairCurves:
    points = _array(curves.GetPointsAttr(), np.float32, 3)
    counts = _array(curves.GetCurveVertexCountsAttr(), np.int64)
    if points is None or counts is None or counts.sum() != len(points):
        raise InputError(path, f"{curves.GetPath()}: points and curveVertexCounts do not match")
    strands = Strands(points, np.concatenate([[0], np.cumsum(counts)]))
    primvars = UsdGeom.PrimvarsAPI(curves)

    def primvar(name, dtype, width=None):
        value = primvars.GetPrimvar(name)
        if not value or not value.HasValue():
            return None
        array = np.array(value.ComputeFlattened(), dtype=dtype)
        return array.reshape(-1, width) if width else array.reshape(-1)

    widths = _array(curves.GetWidthsAttr(), np.float32)
    if widths is not None and len(widths) == 1:
        widths = np.full(len(points), widths[0], np.float32)
    n = len(counts)
    uv = primvar("groom_root_uv", np.float32, 2)
    ids = primvar("groom_id", np.int32)
    guide = primvar("groom_guide", np.int32)
    return HairCurves(strands,
                      widths if widths is not None else np.zeros(len(points), np.float32),
                      uv if uv is not None else np.zeros((n, 2), np.float32),
                      ids if ids is not None else np.arange(n, dtype=np.int32),
                      primvar("displayColor", np.float32, 3),
                      guide=guide is not None and bool(len(guide)) and bool(guide.all()))


def _read_mesh(mesh) -> TriangleMesh:
    vertices = _array(mesh.GetPointsAttr(), np.float64, 3)
    faces = _array(mesh.GetFaceVertexIndicesAttr(), np.int64, 3)
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    uv = uv_faces = None
    if st and st.HasValue():
        uv = np.array(st.Get(), dtype=np.float32).reshape(-1, 2)
        indices = st.GetIndices()
        uv_faces = (np.array(indices, np.int64).reshape(-1, 3) if indices
                    else np.arange(3 * len(faces), dtype=np.int64).reshape(-1, 3))
    return TriangleMesh(vertices, faces, uv, uv_faces)
