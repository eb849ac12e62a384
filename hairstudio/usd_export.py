"""A reconstruction as ``hair.usdc``: the strands with widths, root UVs, colours, the guides
and the head, laid out by :mod:`hairstudio.io.usd_file`.

Used by :func:`hairstudio.reconstruction.write_outputs` (so by ``reconstruct``, ``batch``
and the window's Export alike).
"""

from __future__ import annotations

import numpy as np

from hairstudio.core.strands import Strands
from hairstudio.head.scalp_uv import scalp_uv, scalp_with_uv
from hairstudio.io.usd_file import HairCurves, drop_short_strands, point_bounds, write_usd

#: Strand diameter at the root and at the tip, metres (human hair is 50-100 micrometres).
ROOT_WIDTH = 8e-5
TIP_WIDTH = 4e-5

#: Voxel of the grid on which strand vertices find their nearest surface vertex, metres
#: (the surface's vertices are 3.5 mm apart at ``full``, 7 mm at ``preview``).
COLOUR_VOXEL = 0.003


def tapered_widths(strands: Strands, root: float = ROOT_WIDTH, tip: float = TIP_WIDTH) -> np.ndarray:
    """(M,) float32 diameters, metres: ``root`` at each root, linear to ``tip`` at the tip."""
    column = np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], strands.counts)
    last = np.repeat(np.maximum(strands.counts - 1, 1), strands.counts)
    return (root + (tip - root) * column / last).astype(np.float32)


def srgb_to_linear(srgb) -> np.ndarray:
    """Linear RGB in [0, 1] from 8-bit sRGB (any shape)."""
    c = np.asarray(srgb, dtype=np.float32) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def texture_colours(strands: Strands, mesh, texture: np.ndarray,
                    spacing: float = COLOUR_VOXEL) -> tuple[np.ndarray, np.ndarray]:
    """The strand vertices' colours: the hair texture at the nearest vertex of the surface G.

    The colours are an indexed list (a USD indexed primvar): G's vertex colours, read from
    the texture at each vertex's UV, and for each strand vertex the G vertex nearest to it.
    "Nearest" is found on a voxel grid (a Euclidean distance transform of the voxels that
    hold a G vertex), so it is exact to about a voxel and costs two array look-ups per
    strand vertex instead of a k-d tree query (at ``full``, 2.7 million vertices: 0.2 s
    against 1 s).

    Parameters
    ----------
    strands : Strands
        points (M, 3) float32, metres.
    mesh : TriangleMesh
        The textured hair surface G (``remesh`` result's mesh, with ``uv`` and ``uv_faces``).
    texture : (S, S, 3) uint8
        The hair texture over the mesh's atlas, sRGB (``synthesize`` result's ``color``).
    spacing : float
        The grid's voxel, metres.

    Returns
    -------
    colours : (V, 3) float32
        Linear RGB in [0, 1] of G's vertices.
    index : (M,) int32
        Each strand vertex's row of ``colours``.
    """
    from scipy import ndimage

    size = texture.shape[0]
    vertex_uv = np.zeros((mesh.n_vertices, 2), np.float32)
    vertex_uv[mesh.faces.reshape(-1)] = mesh.uv[mesh.uv_faces.reshape(-1)]
    columns = np.clip(np.rint(vertex_uv[:, 0] * size - 0.5), 0, size - 1).astype(np.int64)
    rows = np.clip(np.rint((1.0 - vertex_uv[:, 1]) * size - 0.5), 0, size - 1).astype(np.int64)
    colours = srgb_to_linear(texture[rows, columns, :3])

    vertices = mesh.vertices.astype(np.float32)
    (vertex_lower, vertex_upper), (point_lower, point_upper) = point_bounds(vertices), point_bounds(strands.points)
    lower, upper = np.minimum(vertex_lower, point_lower), np.maximum(vertex_upper, point_upper)
    shape = tuple(int(n) for n in np.floor((upper - lower) / spacing).astype(np.int64) + 1)

    def voxel(points):
        cells = np.floor((points - lower) / spacing).astype(np.int64)
        return np.ravel_multi_index(tuple(np.clip(cells, 0, np.array(shape) - 1).T), shape)

    owner = np.full(int(np.prod(shape)), -1, np.int32)
    owner[voxel(vertices)] = np.arange(len(vertices), dtype=np.int32)
    empty = (owner < 0).reshape(shape)
    nearest = ndimage.distance_transform_edt(empty, return_distances=False, return_indices=True)
    nearest_owner = owner[np.ravel_multi_index(tuple(nearest.reshape(3, -1)), shape)]
    return colours, nearest_owner[voxel(strands.points)]


def guide_count(results: dict, final: Strands) -> int:
    """How many of the final strands are guides (they come first), 0 when unknown."""
    hair = results.get("refine") or results.get("grow")
    guides = getattr(hair, "guides", None)
    strands = getattr(hair, "strands", None)
    if guides is None or strands is None or len(strands) != len(final):
        return 0
    return len(guides)


def hair_curves(results: dict, final: Strands, centre, colours: bool = True):
    """The strands and guides as :class:`HairCurves` for :func:`write_usd`.

    Returns
    -------
    strands : HairCurves
    guides : HairCurves or None
    """
    kept, ids = drop_short_strands(final)
    colour = index = None
    texture, surface = results.get("synthesize"), results.get("remesh")
    if colours and texture is not None and surface is not None and kept.n_points:
        colour, index = texture_colours(kept, surface.mesh, texture.color)
    root_uv = scalp_uv(kept.roots, centre)
    strands = HairCurves(kept, tapered_widths(kept), root_uv, ids, colour, index)
    count = int(np.searchsorted(ids, guide_count(results, final)))
    if count == 0:
        return strands, None
    guides = Strands(kept.points[:kept.offsets[count]], kept.offsets[:count + 1])
    return strands, HairCurves(guides, strands.widths[:guides.n_points], root_uv[:count],
                               ids[:count], colour, None if index is None else index[:guides.n_points],
                               guide=True)


def write_hair_usd(path, results: dict, final: Strands, head, colours: bool = True) -> None:
    """Write ``path`` (``.usdc`` or ``.usda``): strands, guides, the head and its scalp.

    Parameters
    ----------
    path : str or os.PathLike
    results : dict of str to object
        The pipeline's results (for the guides, the texture and its surface).
    final : Strands
        The strands to write (the ``constrain`` result's).
    head : HeadModel
    colours : bool
        Per-vertex colours from the hair texture.
    """
    strands, guides = hair_curves(results, final, head.centre, colours)
    meshes = {"head": head.mesh, "scalp": scalp_with_uv(head.scalp, head.centre)}
    write_usd(path, strands, guides, meshes)
