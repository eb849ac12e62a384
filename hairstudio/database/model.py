"""One entry of the hair database: strands to preview, and the solid hair volume."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume
from hairstudio.database.decimate import decimate_strands
from hairstudio.database.occupancy import PackedOccupancy, hair_occupancy
from hairstudio.database.procedural import HairStyle, distance_gradient


@dataclass(eq=False)
class DatabaseModel:
    """A hair model of the database.

    Parameters
    ----------
    id : str
        ``proc-NNN`` for a procedural model, ``usc-<file stem>`` for an imported one.
    description : str
        A few words, e.g. ``long, wavy, side parting, long fringe, ...``.
    stored_strands : Strands or callable
        The stored, decimated strands (about 1000, vertices about 6 mm apart), world frame,
        metres, root to tip: enough to preview the model; read them as :attr:`strands`. A
        function that returns them is called on the first access of :attr:`strands` (a
        database archive decodes a model's strands only when they are used: a
        reconstruction uses one model's of 300).
    packed_occupancy : PackedOccupancy
        The solid hair volume as bits; :attr:`occupancy` unpacks it.
    source : str
        ``procedural`` or ``imported``.
    style : HairStyle or None
        The procedural style (None for imports).
    seed : int or None
        The procedural seed (None for imports).
    """

    id: str
    description: str
    stored_strands: "Strands | Callable[[], Strands]"
    packed_occupancy: PackedOccupancy
    source: str = "procedural"
    style: HairStyle | None = None
    seed: int | None = None

    @property
    def strands(self) -> Strands:
        """The stored strands (``stored_strands``, decoded on first use)."""
        if not isinstance(self.stored_strands, Strands):
            self.stored_strands = self.stored_strands()
        return self.stored_strands

    @property
    def occupancy(self) -> Volume:
        """The hair volume (unpacked on each access: keep the result).

        ``values`` (NX, NY, NZ) float32 0/1 on a 4 mm grid over the model's bounding box
        plus 2 voxels; voxel centres are whole multiples of the spacing (a lattice shared
        by all models). Solid: the gaps between strands are closed and enclosed holes
        filled; the head's interior is empty.
        """
        return self.packed_occupancy.unpack()


#: Least distance of a stored procedural strand vertex (other than a root) from the head, metres.
HEAD_CLEARANCE = 0.0002


def keep_off_head(strands: Strands, head, clearance: float = HEAD_CLEARANCE) -> Strands:
    """The strands with every vertex but the roots at least ``clearance`` outside the head.

    The generator keeps strands out of the head on its 2 mm distance grid; near the skin
    that grid is off by a fraction of a millimetre, so the few vertices it lets dip in (or
    that resampling pulls onto a chord through a concave spot) are moved to the closest
    head point, ``clearance`` out along the head's normal (exact distances, libigl).

    Parameters
    ----------
    strands : Strands
    head : HeadModel
    clearance : float
        Metres.
    """
    points = strands.points.astype(np.float64)
    candidates = np.flatnonzero(head.signed_distance_volume().sample(points, fill=1.0) < 0.003)
    roots = np.zeros(len(points), bool)
    roots[strands.offsets[:-1][strands.counts > 0]] = True
    candidates = candidates[~roots[candidates]]
    if len(candidates) == 0:
        return strands
    distance, closest = head.nearest_on_head(points[candidates], bound=0.01)
    close = np.isfinite(distance) & (distance < clearance)
    if not close.any():
        return strands
    index, distance, closest = candidates[close], distance[close], closest[close]
    # The outward normal at the closest point: toward the vertex when outside, away when inside.
    away = points[index] - closest
    away *= np.where(distance < 0, -1.0, 1.0)[:, None]
    length = np.linalg.norm(away, axis=1, keepdims=True)
    # A vertex right on the skin has no direction of its own: take the distance gradient's.
    normal = np.where(length > 1e-9, away / np.maximum(length, 1e-12),
                      distance_gradient(head.signed_distance_volume(), points[index]))
    points[index] = closest + clearance * normal
    return Strands(points, strands.offsets.copy())


def model_from_strands(model_id: str, description: str, dense: Strands, head,
                       source: str = "procedural", style: HairStyle | None = None,
                       seed: int | None = None) -> DatabaseModel:
    """A database model from a dense strand set: its volume, then its stored strands.

    Parameters
    ----------
    model_id, description, source, style, seed
        As in :class:`DatabaseModel`.
    dense : Strands
        A couple of thousand strands or more, metres; the volume is computed from all of
        them, the stored strands are about 1000 of them resampled at 6 mm.
    head : HeadModel
        Its interior is removed from the volume.
    """
    if dense.n_points == 0:
        raise InputError(None, f"hair model {model_id} has no strand vertices")
    occupancy = hair_occupancy(dense, head)
    stored = decimate_strands(dense)
    if source == "procedural":
        stored = keep_off_head(stored, head)
    return DatabaseModel(model_id, description, stored,
                         PackedOccupancy.pack(occupancy), source, style, seed)
