"""A reconstruction as ``hair.usdc``: the strands with widths, root UVs, their colours (the
``color`` stage's), the guides and the head, laid out by :mod:`hairstudio.io.usd_file`.

Used by :func:`hairstudio.reconstruction.write_outputs` (so by ``reconstruct``, ``batch``
and the window's Export alike).
"""

from __future__ import annotations

import numpy as np

from hairstudio.core.strands import Strands
from hairstudio.head.scalp_uv import scalp_uv, scalp_with_uv
from hairstudio.io.usd_file import HairCurves, drop_short_strands, write_usd
from hairstudio.render import srgb_to_linear

#: Strand diameter at the root and at the tip, metres (human hair is 50-100 micrometres).
ROOT_WIDTH = 8e-5
TIP_WIDTH = 4e-5

def tapered_widths(strands: Strands, root: float = ROOT_WIDTH, tip: float = TIP_WIDTH) -> np.ndarray:
    """(M,) float32 diameters, metres: ``root`` at each root, linear to ``tip`` at the tip."""
    column = np.arange(strands.n_points) - np.repeat(strands.offsets[:-1], strands.counts)
    last = np.repeat(np.maximum(strands.counts - 1, 1), strands.counts)
    return (root + (tip - root) * column / last).astype(np.float32)


def indexed_colours(colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex 8-bit colours as an indexed list: the distinct colours and an index.

    Parameters
    ----------
    colors : (M, 3) uint8
        sRGB 0-255 at each vertex (the ``color`` stage's).

    Returns
    -------
    colours : (K, 3) float32
        The distinct colours, linear RGB in [0, 1] (USD's ``displayColor`` is linear).
    index : (M,) int32
        Each vertex's row of ``colours``.

    A USD indexed primvar stores the K colours once and four bytes per vertex: at ``full``
    (2.7 million vertices) that is 11 MB per primvar against 33 MB as plain float colours.
    """
    colors = np.ascontiguousarray(colors, dtype=np.uint8).reshape(-1, 3)
    packed = (colors[:, 0].astype(np.int32) << 16) | (colors[:, 1].astype(np.int32) << 8) | colors[:, 2]
    # A table over all 2**24 colours instead of np.unique's sort (0.05 s against 1 s at full);
    # the rows are scattered into a zeroed table (a cumulative sum over it took 0.3 s).
    present = np.zeros(1 << 24, bool)
    present[packed] = True
    distinct = np.flatnonzero(present)
    row = np.zeros(1 << 24, np.int32)
    row[distinct] = np.arange(len(distinct), dtype=np.int32)
    rgb = np.stack([distinct >> 16, (distinct >> 8) & 255, distinct & 255], axis=1).astype(np.uint8)
    return srgb_to_linear(rgb), row[packed]


def guide_count(results: dict, final: Strands) -> int:
    """How many of the final strands are guides (they come first), 0 when unknown."""
    hair = results.get("refine") or results.get("grow")
    guides = getattr(hair, "guides", None)
    strands = getattr(hair, "strands", None)
    if guides is None or strands is None or len(strands) != len(final):
        return 0
    return len(guides)


def hair_curves(results: dict, final: Strands, centre, colors: np.ndarray | None = None):
    """The strands and guides as :class:`HairCurves` for :func:`write_usd`.

    Parameters
    ----------
    results : dict of str to object
        The pipeline's results (for the guides).
    final : Strands
        The strands to write.
    centre : (3,) float, metres
        The cranium centre (for the root UVs).
    colors : (M, 3) uint8, optional
        sRGB colour of each vertex of ``final``.

    Returns
    -------
    strands : HairCurves
    guides : HairCurves or None
    """
    kept, ids = drop_short_strands(final)
    colour = index = None
    if colors is not None and kept.n_points:
        keep = np.repeat(final.counts >= 2, final.counts)
        colour, index = indexed_colours(np.asarray(colors)[keep])
    root_uv = scalp_uv(kept.roots, centre)
    strands = HairCurves(kept, tapered_widths(kept), root_uv, ids, colour, index)
    count = int(np.searchsorted(ids, guide_count(results, final)))
    if count == 0:
        return strands, None
    guides = Strands(kept.points[:kept.offsets[count]], kept.offsets[:count + 1])
    return strands, HairCurves(guides, strands.widths[:guides.n_points], root_uv[:count],
                               ids[:count], colour, None if index is None else index[:guides.n_points],
                               guide=True)


def write_hair_usd(path, results: dict, final: Strands, head, colors: np.ndarray | None = None) -> None:
    """Write ``path`` (``.usdc`` or ``.usda``): strands, guides, the head and its scalp.

    Parameters
    ----------
    path : str or os.PathLike
    results : dict of str to object
        The pipeline's results (for the guides).
    final : Strands
        The strands to write (the ``constrain`` result's).
    head : HeadModel
    colors : (M, 3) uint8, optional
        sRGB colour of each vertex (the ``color`` stage's): ``displayColor`` and
        ``groom_color``, linear, as indexed primvars.
    """
    strands, guides = hair_curves(results, final, head.centre, colors)
    meshes = {"head": head.mesh, "scalp": scalp_with_uv(head.scalp, head.centre)}
    if head.body is not None:
        meshes["body"] = head.body
    write_usd(path, strands, guides, meshes)
