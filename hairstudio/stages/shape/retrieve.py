"""``retrieve``: the model the rough hair shape starts from (paper Sec. 4.1.1).

``database`` (the default) searches the hairstyle database for the model whose masks best
match the input masks (Eq. 1, :mod:`hairstudio.stages.shape.retrieval`). ``visual-hull`` carves
the hair volume from the masks instead (no database needed; the foundation's baseline).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.shape.retrieval import RetrievalViews, model_silhouette, score_models
from hairstudio.stages.shape.visual_hull import visual_hull

METHODS = ("database", "visual-hull")


@dataclass(frozen=True)
class RetrieveParams:
    """Parameters of ``retrieve``.

    Attributes
    ----------
    method : str, default: "database"
        ``database``: the best database model by Eq. 1; ``visual-hull``: the masks' hull.
    resolution : int, default: 256
        Pixels along the longer side of the views that models are scored in.
    top_k : int, default: 5
        How many ranked models the result keeps (for the report and the GUI).
    voxel_count : int, default: 100
        Hull voxels along its longest side (``visual-hull``).
    """

    method: str = "database"
    resolution: int = 256
    top_k: int = 5
    voxel_count: int = 100


@dataclass(eq=False)
class HairModel:
    """The model the shape starts from.

    Parameters
    ----------
    name : str
        ``visual-hull`` or the database model's id.
    occupancy : Volume
        (NX, NY, NZ) float32, 1 in the hair.
    strands : Strands or None
        The model's strands when it has some (database models).
    ranking : list of (str, float)
        The best ``top_k`` database models and their Eq. 1 distances, best first.
    silhouette_iou : dict of str to float
        Per view, the IoU of the model's visible silhouette with the input mask.
    """

    name: str
    occupancy: Volume
    strands: object = None
    ranking: list = field(default_factory=list)
    silhouette_iou: dict = field(default_factory=dict)


def boundary_voxel_centres(occupancy: Volume) -> np.ndarray:
    """(K, 3) float32 centres of occupied voxels with an empty 6-neighbour, metres."""
    inside = occupancy.values > 0.5
    boundary = inside & ~ndimage.binary_erosion(inside)
    return (occupancy.origin + occupancy.spacing * np.argwhere(boundary)).astype(np.float32)


def silhouette_ious(occupancy: Volume, masks: dict, cameras: dict, head) -> dict:
    """Visible-silhouette IoU of a hair volume with each input mask."""
    points = boundary_voxel_centres(occupancy)
    ious = {}
    for name, mask in masks.items():
        camera = cameras[name]
        silhouette = model_silhouette(points, occupancy.spacing, camera, occluder_depth(head, camera))
        union = (silhouette | mask).sum()
        ious[name] = float((silhouette & mask).sum() / union) if union else 1.0
    return ious


def search_database(database, masks: dict, cameras: dict, head, resolution: int, top_k: int):
    """Rank the database by Eq. 1; returns ``[(index, distance), ...]`` best first."""
    views = RetrievalViews(masks, cameras, head, resolution)
    points, offsets, spacing = database.surface_voxels()
    distances = score_models(views, points, offsets, spacing)
    order = np.argsort(distances, kind="stable")[:top_k]
    return [(int(i), float(distances[i])) for i in order]


class Retrieve(Stage):
    """The starting hair model: the best database model, or the visual hull."""

    name, version = "retrieve", 2
    inputs = ("masks", "cameras", "head", "database")
    Params = RetrieveParams

    def run(self, inputs, params: RetrieveParams):
        masks, cameras, head = inputs["masks"], inputs["cameras"], inputs["head"]
        if params.method == "visual-hull":
            yield Progress(0.0, "carving the visual hull")
            occupancy = visual_hull(masks, cameras, head, params.voxel_count)
            if occupancy.values.sum() < 10:
                raise InputError(None, "the hair masks do not agree on any 3D region: check the cameras")
            model = HairModel("visual-hull", occupancy)
        elif params.method == "database":
            database = inputs["database"]
            if database is None or len(database) == 0:
                raise InputError(None, "the hairstyle database is empty (hairstudio database build)")
            yield Progress(0.0, f"searching {len(database)} database models")
            ranking = search_database(database, masks, cameras, head, params.resolution,
                                      max(1, params.top_k))
            best = database[ranking[0][0]]
            model = HairModel(best.id, best.occupancy, best.strands,
                              [(database[i].id, distance) for i, distance in ranking])
        else:
            raise InputError(None, f"unknown shape method {params.method!r} "
                                   f"(expected one of {', '.join(METHODS)})")
        yield Progress(0.9, "measuring the model's silhouettes")
        model.silhouette_iou = silhouette_ious(model.occupancy, masks, cameras, head)
        return model
