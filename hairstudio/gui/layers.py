"""What the 3D view draws for each stage's result: small duck-typed adapters to pyvista.

Each adapter looks at what a result has, not at its class (strands have ``points`` and
``offsets``, meshes ``vertices`` and ``faces``, a direction field a ``direction`` volume...),
so a stage whose result type changes is mended here in one place. :func:`layers_for` is the
entry point; it returns :class:`Layer` objects that the viewport adds with ``add_mesh``.
Qt-free (pyvista and numpy only).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pyvista as pv

from hairstudio.render import hair_view
from hairstudio.render.mesh_render import linear_to_srgb
from hairstudio.render.strand_render import strand_shading

#: Most strands and strand points drawn (software GL draws on the GUI thread).
MAX_STRANDS = 3000
MAX_POINTS = 90_000
#: Most strands and points of hair-shaded strands while the view is still: more strands
#: than that are drawn as the first subset while the camera moves and all of them (up to
#: this budget) when it stops.
MAX_STILL_STRANDS = 30_000
MAX_STILL_POINTS = 400_000
#: Most arrows of a direction field or texture.
MAX_ARROWS = 1500
SKIN = (0.86, 0.70, 0.60)
SURFACE_GREY = (0.62, 0.64, 0.68)
#: How far behind the head (metres, along each view) the photos hang in the cameras' view.
PHOTO_DISTANCE = 0.3


@dataclass
class Layer:
    """One thing to draw.

    Attributes
    ----------
    name : str
    data : pyvista.DataSet
    style : dict
        Keyword arguments of ``Plotter.add_mesh``.
    texture : (S, S, 3) uint8 or None
        An image over the data's texture coordinates (row 0 at the top, v = 1).
    hair : bool
        Strands to light with the hair shading (the data has the point arrays of
        :func:`add_hair_shading`); the viewport gives them its shader.
    detail : str
        ``"always"``, or ``"moving"`` / ``"still"``: drawn only while the camera moves /
        is still (a light subset of many strands, and all of them).
    """

    name: str
    data: pv.DataSet
    style: dict = field(default_factory=dict)
    texture: np.ndarray | None = None
    hair: bool = False
    detail: str = "always"


@dataclass
class Context:
    """What adapters may need besides the result.

    Attributes
    ----------
    surface : object or None
        The ``remesh`` result (textures are drawn on it).
    hair_colour : (3,) int, sRGB 0-255
    cameras : dict of str to Camera
    photos : dict of str to (H, W, 3) uint8
    masks : dict of str to (H, W) bool
    hair_shading : bool
        Strands lit as hair (Kajiya-Kay, :mod:`hairstudio.render.hair_view`) instead of
        flat per-strand shades.
    """

    surface: object = None
    hair_colour: tuple = (92, 58, 36)
    cameras: dict = field(default_factory=dict)
    photos: dict = field(default_factory=dict)
    masks: dict = field(default_factory=dict)
    hair_shading: bool = True


# --- conversions -----------------------------------------------------------------------
def mesh_polydata(mesh) -> pv.PolyData:
    """A TriangleMesh-like (``vertices``, ``faces``) as PolyData; UVs as texture coordinates."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    uv = getattr(mesh, "uv", None)
    uv_faces = getattr(mesh, "uv_faces", None)
    if uv is not None and uv_faces is not None and not (
            len(uv) == len(vertices) and np.array_equal(uv_faces, faces)):
        # UVs indexed apart from the vertices: one vertex per face corner.
        vertices = vertices[faces.reshape(-1)]
        uv = np.asarray(uv)[np.asarray(uv_faces).reshape(-1)]
        faces = np.arange(len(vertices)).reshape(-1, 3)
    cells = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).reshape(-1)
    data = pv.PolyData(vertices, cells)
    if uv is not None:
        data.active_texture_coordinates = np.asarray(uv, dtype=np.float32)
    return data


def strands_polydata(strands, colour=(92, 58, 36), max_strands: int = MAX_STRANDS,
                     max_points: int = MAX_POINTS, seed: int = 0,
                     vertex_colors=None, hair: bool = False) -> pv.PolyData:
    """Strands-like (``points``, ``offsets``) as poly-lines with per-strand shades of ``colour``
    (or of ``vertex_colors``, (M, 3) sRGB 0-255, the hair's own colour at every vertex).

    At most ``max_strands`` strands (a fixed random subset) and about ``max_points`` points
    (every k-th point of each strand, its tip kept) are drawn: software GL draws each frame
    on the GUI thread, and the window must stay responsive. With ``hair`` the point data
    also holds what the hair shading needs (:func:`add_hair_shading`) and the shades are the
    previews' per-strand jitter instead of the flat view's lighter tips.
    """
    points = np.asarray(strands.points, dtype=np.float32)
    offsets = np.asarray(strands.offsets, dtype=np.int64)
    count = len(offsets) - 1
    rng = np.random.default_rng(seed)
    chosen = np.arange(count) if count <= max_strands else np.sort(
        rng.choice(count, max_strands, replace=False))
    starts, lengths = offsets[chosen], offsets[chosen + 1] - offsets[chosen]
    keep = lengths >= 2
    starts, lengths = starts[keep], lengths[keep]
    if not len(starts):
        return pv.PolyData()
    stride = max(1, int(np.ceil(lengths.sum() / max_points)))
    # Vectorised ragged ranges: point k of strand i is starts[i] + k.
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    within = np.arange(int(lengths.sum())) - np.repeat(first, lengths)
    last = np.repeat(lengths - 1, lengths)
    kept = (within % stride == 0) | (within == last)
    index = (np.repeat(starts, lengths) + within)[kept]
    along = (within / np.maximum(last, 1))[kept]
    per_strand = np.bincount(np.repeat(np.arange(len(starts)), lengths)[kept], minlength=len(starts))
    first = np.concatenate([[0], np.cumsum(per_strand)[:-1]])
    cells = np.empty(len(index) + len(starts), dtype=np.int64)
    heads = first + np.arange(len(starts))
    cells[heads] = per_strand
    body = np.ones(len(cells), dtype=bool)
    body[heads] = False
    cells[body] = np.arange(len(index))
    data = pv.PolyData(points[index], lines=cells)
    if hair:
        drawn = np.concatenate([[0], np.cumsum(per_strand)]).astype(np.int64)
        add_hair_shading(data, as_strands(strands), chosen[keep], drawn, index, colour,
                         vertex_colors, seed)
        return data
    # Per-strand brightness and lighter tips: separate strands read as hair, not as a blob.
    shade = np.repeat(rng.uniform(0.6, 1.12, len(starts)), per_strand)
    base = (np.asarray(colour, dtype=np.float32)[None] if vertex_colors is None
            else np.asarray(vertex_colors, dtype=np.float32)[index])
    rgb = base * (shade * (0.75 + 0.35 * along))[:, None]
    data.point_data["rgb"] = np.clip(rgb, 0, 255).astype(np.uint8)
    return data


def add_hair_shading(data: pv.PolyData, strands, chosen, drawn_offsets, index,
                     colour=(92, 58, 36), vertex_colors=None, seed: int = 0) -> None:
    """Give drawn strands the point arrays of the hair shading.

    Parameters
    ----------
    data : pyvista.PolyData
        The drawn poly-lines (points ``strands.points[index]``); gets ``rgb`` (M', 3) uint8
        (the colour with the previews' per-strand brightness and tint), ``hair_tangent``
        (M', 3) float32 and ``hair_shade`` (M', 3) float32 (self-shadow, root darkening,
        highlight shift; see :mod:`hairstudio.render.hair_view`), the colours and shifts of
        the previews (:func:`~hairstudio.render.strand_render.strand_shading`).
    strands : Strands
        All the strands (the self-shadow comes from all of them).
    chosen : (N',) int64
        The drawn strands' indices in ``strands``.
    drawn_offsets : (N' + 1,) int64
        Offsets of the drawn strands in ``data``'s points.
    index : (M',) int64
        Each drawn point's index in ``strands.points``.
    colour : (3,) sRGB 0-255
        The colour of every vertex when ``vertex_colors`` is None.
    vertex_colors : (M, 3) uint8 sRGB, optional
    seed : int
        Seed of the per-strand jitter (the previews use 0).
    """
    counts = np.diff(drawn_offsets)
    vertex_color, shift = strand_shading(strands, colour, vertex_colors, seed)
    data.point_data["rgb"] = linear_to_srgb(vertex_color[index])
    points = np.ascontiguousarray(data.points, dtype=np.float32)
    data.point_data["hair_tangent"] = hair_view.vertex_tangents(points, drawn_offsets)
    shadow = hair_view.self_shadow(np.asarray(strands.points), query=points)
    data.point_data["hair_shade"] = np.stack(
        [shadow, hair_view.root_shade(drawn_offsets),
         np.repeat(shift[chosen], counts).astype(np.float32)], axis=1).astype(np.float32)


def arrows(points: np.ndarray, directions: np.ndarray, length: float,
           max_arrows: int = MAX_ARROWS) -> pv.PolyData:
    """Arrow glyphs along unit ``directions`` at ``points``, coloured by direction."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if len(points) > max_arrows:
        chosen = np.random.default_rng(0).choice(len(points), max_arrows, replace=False)
        points, directions = points[chosen], directions[chosen]
    if not len(points):
        return pv.PolyData()
    cloud = pv.PolyData(points)
    cloud.point_data["direction"] = directions
    cloud.point_data["rgb"] = direction_colours(directions)
    glyph = pv.Arrow(tip_length=0.35, tip_radius=0.14, shaft_radius=0.05,
                     tip_resolution=5, shaft_resolution=3)
    return cloud.glyph(orient="direction", scale=False, factor=length, geom=glyph)


def direction_colours(directions: np.ndarray) -> np.ndarray:
    """(N, 3) uint8: a direction's x, y, z as red, green, blue (0.5 grey for zero)."""
    return np.clip((np.asarray(directions) * 0.5 + 0.5) * 255, 0, 255).astype(np.uint8)


def photo_quads(context: Context, with_masks: bool) -> list[Layer]:
    """Each photo on its image plane behind the head, where its camera sees it."""
    layers = []
    for name, camera in context.cameras.items():
        photo = context.photos.get(name)
        if photo is None:
            continue
        w, h = camera.width, camera.height
        corners, direction = camera.unproject([(-0.5, h - 0.5), (w - 0.5, h - 0.5),
                                               (w - 0.5, -0.5), (-0.5, -0.5)])
        corners = corners + PHOTO_DISTANCE * direction
        order = np.array([0, 1, 2, 3])
        # Front faces toward the camera (and the head): with back faces culled, the photos
        # nearest the viewer vanish and the head shows in front of the far ones.
        if np.cross(corners[1] - corners[0], corners[2] - corners[0]) @ direction > 0:
            order = order[::-1]
        quad = pv.PolyData(corners[order], np.array([4, 0, 1, 2, 3]))
        quad.active_texture_coordinates = np.array([[0, 0], [1, 0], [1, 1], [0, 1]],
                                                   np.float32)[order]
        image = np.array(photo)
        mask = context.masks.get(name)
        if with_masks and mask is not None:
            tint = np.array([90, 200, 255], dtype=np.float32)
            image[mask] = (0.55 * image[mask] + 0.45 * tint).astype(np.uint8)
        layers.append(Layer(f"photo {name}", quad, {"lighting": False, "culling": "back"}, image))
    return layers


# --- adapters by what a result has -----------------------------------------------------
def is_strands(value) -> bool:
    return hasattr(value, "points") and hasattr(value, "offsets")


def as_strands(value):
    """The Strands a result is or holds (``.strands``, ``.guides``), or None."""
    from hairstudio.core.strands import Strands

    if isinstance(value, Strands):
        return value
    for attribute in ("strands", "guides"):
        inner = getattr(value, attribute, None)
        if isinstance(inner, Strands):
            return inner
    if is_strands(value):  # something strand-like: its arrays make a Strands
        return Strands(np.asarray(value.points), np.asarray(value.offsets))
    return None


def strands_and_colors(value) -> tuple:
    """(Strands, (M, 3) uint8 sRGB vertex colours or None) of a result; (None, None) when it
    holds no strands."""
    strands = as_strands(value)
    if strands is None:
        return None, None
    colors = getattr(value, "colors", None)
    if colors is not None and len(colors) != strands.n_points:
        colors = None
    return strands, colors


def is_mesh(value) -> bool:
    return hasattr(value, "vertices") and hasattr(value, "faces")


def _strands_layers(strands, context: Context, name: str = "strands",
                    vertex_colors=None) -> list[Layer]:
    style = {"scalars": "rgb", "rgb": True, "line_width": 1.0, "lighting": False}
    if not context.hair_shading:
        data = strands_polydata(strands, context.hair_colour, vertex_colors=vertex_colors)
        return [Layer(name, data, style)]
    data = strands_polydata(strands, context.hair_colour, vertex_colors=vertex_colors,
                            hair=True)
    if len(strands) <= MAX_STRANDS and strands.n_points <= 2 * MAX_POINTS:
        return [Layer(name, data, style, hair=True)]
    still = strands_polydata(strands, context.hair_colour, MAX_STILL_STRANDS, MAX_STILL_POINTS,
                             vertex_colors=vertex_colors, hair=True)
    return [Layer(name, data, style, hair=True, detail="moving"),
            Layer(f"{name} (all)", still, style, hair=True, detail="still")]


def _surface_of(value, context: Context):
    surface = context.surface
    return surface if surface is not None and hasattr(surface, "mesh") else None


def textured_surface(surface, image: np.ndarray, name: str = "texture") -> list[Layer]:
    """The remeshed surface with an image over its atlas (e.g. a synthesis preview)."""
    data = mesh_polydata(surface.mesh)
    return [Layer(name, data, {"smooth_shading": True, "ambient": 0.35, "diffuse": 0.75,
                               "specular": 0.1}, np.ascontiguousarray(image[..., :3]))]


def _direction_texture_layers(value, context: Context) -> list[Layer]:
    surface = _surface_of(value, context)
    if surface is None:
        return []
    direction = np.asarray(value.direction)
    confidence = np.asarray(getattr(value, "confidence", np.linalg.norm(direction, axis=-1)))
    image = direction_colours(direction)
    layers = textured_surface(surface, image, "directions")
    known = np.linalg.norm(direction, axis=-1) > 0.5
    if confidence.shape == known.shape:
        known &= confidence > 0.05
    positions = np.asarray(surface.positions)[known]
    normals = np.asarray(surface.normals)[known]
    # Lift the arrows a little off the surface so that they are not hidden in it.
    layers.append(Layer("direction arrows", arrows(positions + 0.0015 * normals, direction[known],
                                                   0.008), {"scalars": "rgb", "rgb": True}))
    return layers


def _field_layers(value, context: Context) -> list[Layer]:
    volume = value.direction
    directions = np.asarray(volume.values).reshape(-1, 3)
    inside = np.linalg.norm(directions, axis=1) > 0.5
    occupancy = getattr(value, "occupancy", None)
    if occupancy is not None and np.asarray(occupancy.values).size == len(inside):
        inside &= np.asarray(occupancy.values).reshape(-1) > 0.5
    shape = np.asarray(volume.values).shape[:3]
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    points = np.asarray(volume.origin) + volume.spacing * grid[inside]
    length = max(2.5 * volume.spacing, 0.006)
    return [Layer("direction field", arrows(points, directions[inside], length),
                  {"scalars": "rgb", "rgb": True})]


def _occupancy_layers(volume, name: str) -> list[Layer]:
    values = np.asarray(volume.values, dtype=np.float32)
    grid = pv.ImageData(dimensions=values.shape, spacing=(volume.spacing,) * 3,
                        origin=tuple(np.asarray(volume.origin)))
    grid.point_data["occupancy"] = values.reshape(-1, order="F")
    surface = grid.contour([0.5], scalars="occupancy")
    return [Layer(name, surface, {"color": SURFACE_GREY, "smooth_shading": True})]


def layers_for(node: str, result, context: Context) -> list[Layer]:
    """What to draw for ``result`` (the output of stage ``node``); [] when nothing 3D."""
    if result is None:
        return []
    if isinstance(result, dict):
        if node == "segment" or any(isinstance(v, np.ndarray) for v in result.values()):
            return photo_quads(context, with_masks=True)
        return photo_quads(context, with_masks=False)
    strands, colors = strands_and_colors(result)
    if strands is not None:
        return _strands_layers(strands, context, f"{node} strands", colors)
    if hasattr(result, "mesh") and hasattr(result, "face_id"):
        data = mesh_polydata(result.mesh)
        return [Layer("surface", data, {"color": SURFACE_GREY, "show_edges": True,
                                        "edge_color": (0.25, 0.27, 0.3), "line_width": 0.5})]
    if hasattr(result, "color") and hasattr(result, "covered"):
        surface = _surface_of(result, context)
        return textured_surface(surface, np.asarray(result.color)) if surface is not None else []
    direction = getattr(result, "direction", None)
    if isinstance(direction, np.ndarray) and direction.ndim == 3 and direction.shape[-1] == 3:
        return _direction_texture_layers(result, context)
    if direction is not None and hasattr(direction, "values") and hasattr(direction, "spacing"):
        return _field_layers(result, context)
    if is_mesh(result):
        return [Layer(node, mesh_polydata(result), {"color": SURFACE_GREY, "smooth_shading": True,
                                                    "specular": 0.2})]
    occupancy = getattr(result, "occupancy", None)
    if occupancy is not None and hasattr(occupancy, "values"):
        return _occupancy_layers(occupancy, node)
    return []


def preview_layers(node: str, preview, context: Context) -> list[Layer]:
    """What to draw for a running stage's preview: an (S, S, 3) image goes on the surface."""
    image = np.asarray(preview) if isinstance(preview, np.ndarray) else None
    surface = context.surface if context.surface is not None and hasattr(context.surface, "mesh") else None
    if image is None or surface is None or image.ndim != 3 or image.shape[0] != image.shape[1]:
        return []
    if image.dtype != np.uint8:
        image = np.clip(image * (255 if image.max() <= 1.0 else 1), 0, 255).astype(np.uint8)
    return textured_surface(surface, image, f"{node} preview")


def head_layer(head, max_faces: int | None = None) -> Layer:
    """The head and its body, decimated to about ``max_faces`` for drawing."""
    data = mesh_polydata(head.occluder)
    if max_faces is not None and data.n_cells > max_faces:
        data = data.decimate(1.0 - max_faces / data.n_cells)
    return Layer("head", data, {"color": SKIN, "smooth_shading": True, "specular": 0.15})


def describe(node: str, result) -> str:
    """A one-line caption of a result for the 3D view."""
    if result is None:
        return ""
    strands = as_strands(result)
    if strands is not None:
        return f"{len(strands):,} strands, {strands.n_points:,} points"
    if hasattr(result, "name") and hasattr(result, "occupancy"):
        return f"retrieved {result.name}"
    mesh = getattr(result, "mesh", result)
    if is_mesh(mesh):
        return f"{len(mesh.vertices):,} vertices, {len(mesh.faces):,} faces"
    if hasattr(result, "color"):
        return f"{np.asarray(result.color).shape[0]} px texture"
    direction = getattr(result, "direction", None)
    if isinstance(direction, np.ndarray) and direction.ndim == 3:
        return f"hair directions on the {direction.shape[0]} px texture"
    if direction is not None and hasattr(direction, "spacing"):
        inside = int((np.linalg.norm(np.asarray(direction.values), axis=-1) > 0.5).sum())
        return f"direction field: {inside:,} voxels of {1000 * direction.spacing:.1f} mm"
    if isinstance(result, dict):
        return f"{len(result)} views"
    return type(result).__name__
