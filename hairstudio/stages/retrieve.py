"""``retrieve``: the model the rough hair shape starts from (paper Sec. 4.1.1).

``visual-hull`` carves the hair volume from the masks (no database needed). The database
search of Eq. 1 is the ``database`` method (issue 3).
"""

from __future__ import annotations

from dataclasses import dataclass

from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume
from hairstudio.stages.visual_hull import visual_hull


@dataclass(frozen=True)
class RetrieveParams:
    """Parameters of ``retrieve``.

    Attributes
    ----------
    method : str, default: "visual-hull"
        ``visual-hull``: the hull of the masks stands in for a database model.
    voxel_count : int, default: 100
        Hull voxels along its longest side.
    """

    method: str = "visual-hull"
    voxel_count: int = 100


@dataclass(eq=False)
class HairModel:
    """The model the shape starts from.

    Parameters
    ----------
    name : str
        ``visual-hull`` or a database entry's id.
    occupancy : Volume
        (NX, NY, NZ) float32, 1 in the hair.
    strands : Strands or None
        The model's strands when it has some (database models).
    """

    name: str
    occupancy: Volume
    strands: object = None


class Retrieve(Stage):
    """The starting hair model (the visual hull until the database arrives)."""

    name, version = "retrieve", 1
    inputs = ("masks", "cameras", "head")
    Params = RetrieveParams

    def run(self, inputs, params: RetrieveParams):
        if params.method != "visual-hull":
            raise InputError(None, f"unknown shape method {params.method!r} (expected visual-hull)")
        yield Progress(0.0, "carving the visual hull")
        occupancy = visual_hull(inputs["masks"], inputs["cameras"], inputs["head"], params.voxel_count)
        if occupancy.values.sum() < 10:
            raise InputError(None, "the hair masks do not agree on any 3D region: check the cameras")
        return HairModel("visual-hull", occupancy)
