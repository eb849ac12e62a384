"""The reconstruction graph: which stage feeds which, and the presets' parameters."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from hairstudio.core.pipeline import Pipeline
from hairstudio.stages.inputs.cameras import Cameras, CamerasParams
from hairstudio.stages.shape.clip import Clip, ClipParams
from hairstudio.stages.shape.deform import Deform, DeformParams
from hairstudio.stages.strands.color import Color, ColorParams
from hairstudio.stages.strands.field import Field, FieldParams
from hairstudio.stages.strands.grow import Grow, GrowParams
from hairstudio.stages.strands.guides import Guides, GuidesParams
from hairstudio.stages.strands.mask_constraint import Constrain, ConstrainParams
from hairstudio.stages.orientation.gabor import KERNEL_RADIUS
from hairstudio.stages.orientation.orient import Orient, OrientParams
from hairstudio.stages.orientation.photo_orientation import PhotoOrientation, PhotoOrientationParams
from hairstudio.stages.strands.refine import Refine, RefineParams
from hairstudio.stages.surface.remesh import Remesh, RemeshParams
from hairstudio.stages.shape.retrieve import Retrieve, RetrieveParams
from hairstudio.stages.inputs.segment import Segment, SegmentParams
from hairstudio.stages.shape.smooth import Smooth, SmoothParams
from hairstudio.stages.surface.synthesize import Synthesize, SynthesizeParams

PRESETS = ("preview", "full")
#: ``--strands-method`` values: the paper's field, guides + skinned fill, helix detail and
#: mask constraint, or the foundation's simple field and growth.
STRANDS_METHODS = ("paper", "simple")
#: The nodes the strands method selects in.
STRANDS_NODES = ("field", "guides", "grow", "refine", "constrain")
#: The node whose result holds the final strands (the mask constraint's counts too).
FINAL_NODE = "constrain"
#: The node whose result holds the final strands' vertex colours.
COLOR_NODE = "color"
#: ``GuidesParams.coverage_root_reach`` (metres) for a capture of at most
#: :data:`FEW_VIEWS` photos, where the hair volume is loose about the field's flow.
FEW_VIEWS, FEW_VIEWS_ROOT_REACH = 2, 0.03

#: Node name -> (stage, bindings of its inputs to sources or nodes).
GRAPH = {
    "segment": (Segment(), {}),
    "cameras": (Cameras(), {"masks": "segment"}),
    "retrieve": (Retrieve(), {"masks": "segment"}),
    "smooth": (Smooth(), {"model": "retrieve"}),
    "deform": (Deform(), {"smoothed": "smooth", "masks": "segment"}),
    "clip": (Clip(), {"deformed": "deform", "masks": "segment"}),
    # On a worker thread from here on, beside remesh (pymeshlab's remeshing runs on one
    # core) and the stages after it; refine's curls need it. `preview`, in one process
    # alternating with the old place (beside field, guides and grow): 8.34 / 8.26 s ->
    # 8.21 / 8.03 s.
    "photo_orientation": (PhotoOrientation(), {"masks": "segment"}),
    "remesh": (Remesh(), {"clipped": "clip"}),
    "synthesize": (Synthesize(), {"surface": "remesh", "masks": "segment"}),
    "orient": (Orient(), {"surface": "remesh", "texture": "synthesize", "masks": "segment",
                          "model": "retrieve", "smoothed": "smooth", "deformed": "deform"}),
    "field": (Field(), {"deformed": "deform", "surface": "remesh", "directions": "orient",
                        "masks": "segment"}),
    "guides": (Guides(), {}),
    "grow": (Grow(), {}),
    "refine": (Refine(), {"strands": "grow", "masks": "segment"}),
    "constrain": (Constrain(), {"strands": "refine", "masks": "segment"}),
    "color": (Color(), {"strands": "constrain", "surface": "remesh", "texture": "synthesize",
                        "masks": "segment"}),
}
STAGE_ORDER = tuple(GRAPH)


def preset_params(preset: str) -> dict:
    """Parameters of every node at a preset (``full``: the paper's sizes)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} (expected one of {', '.join(PRESETS)})")
    full = preset == "full"
    return {
        "segment": SegmentParams(),
        "cameras": CamerasParams(),
        # 16 orientations at ``preview``: the same curls and alignment (issue 13's nine
        # cases within 0.03 degrees), 0.72 -> 0.42 s of the worker thread's time.
        "photo_orientation": PhotoOrientationParams(orientations=32 if full else 16),
        "retrieve": RetrieveParams(resolution=256 if full else 160, voxel_count=100 if full else 64),
        "smooth": SmoothParams(resolution=100 if full else 64, sigma_fraction=0.015),
        "deform": DeformParams(),
        "clip": ClipParams(),
        "remesh": RemeshParams(edge_length=0.0035 if full else 0.007,
                               texture_size=2048 if full else 512, scales=4 if full else 2,
                               finest_spacing=0.00175 if full else 0.007),
        # `preview`'s lighter settings below and remesh's two scales: issue 13's nine cases
        # at `preview` within their noise (session 17's note); the synthesis 1.1 -> 0.8 s
        # in the bench (one iteration per scale, two scales), the texture's Gabor bank of
        # 16 0.04 s, the field's tolerance 0.09 s.
        "synthesize": SynthesizeParams(iterations=(20, 10, 5, 2) if full else (1, 1)),
        # A disc of radius 7.5 taps at `preview` (8.5 at `full`): 177 texture reads a sample
        # instead of 227, orient 1.34 -> 1.12 s; issue 13's nine cases at `preview` the
        # same or better on every mean (session 18's note).
        "orient": OrientParams(orientations=32 if full else 16,
                               kernel_radius=KERNEL_RADIUS if full else 7.5),
        # A lighter scalp-normal pull on the finer grid: strands lie closer to the scalp, as
        # real hair does (issue 13: F1 at 2 mm 0.36 -> 0.42 on the sample at full).
        "field": FieldParams(spacing=0.0025 if full else 0.004, scalp_weight=0.1 if full else 0.2,
                             solver_tolerance=1e-4 if full else 1e-3),
        "guides": GuidesParams(count=2500 if full else 1000, step=0.0025 if full else 0.004),
        "grow": GrowParams(strand_count=30_000 if full else 3_000, step=0.0025 if full else 0.004),
        "refine": RefineParams(),
        "constrain": ConstrainParams(),
        "color": ColorParams(),
    }


def capture_params(preset: str, capture) -> dict:
    """:func:`preset_params` for this capture: one or two photos leave the hair volume
    loose about the field's flow, so the coverage guides that leave it short of the scalp
    are rooted there (``GuidesParams.coverage_root_reach``)."""
    params = preset_params(preset)
    if len(capture.views) <= FEW_VIEWS:
        params["guides"] = dataclasses.replace(params["guides"],
                                               coverage_root_reach=FEW_VIEWS_ROOT_REACH)
    return params


def strands_method_overrides(method: str) -> dict:
    """Overrides (as :func:`build_pipeline` takes them) that select a strands method."""
    if method not in STRANDS_METHODS:
        raise ValueError(f"unknown strands method {method!r} (expected one of "
                         f"{', '.join(STRANDS_METHODS)})")
    return {node: {"method": method} for node in STRANDS_NODES}


def _buffer(array) -> np.ndarray:
    """The array's bytes for a hash, without the copy ``tobytes`` makes (the database's
    52 MB of silhouette points took 0.03 s to copy in every reconstruction)."""
    return np.ascontiguousarray(array).reshape(-1).view(np.uint8)


def capture_key(capture) -> str:
    """Content key of a capture: its images, masks and cameras, hashed once at load."""
    digest = hashlib.sha256()
    for view in capture.views:
        digest.update(view.name.encode())
        digest.update(_buffer(view.camera.P))
        digest.update(_buffer(view.camera.direction))
        digest.update(_buffer(view.image))
        if view.hair_mask is not None:
            digest.update(_buffer(np.packbits(view.hair_mask)))
    return digest.hexdigest()


def head_key(head) -> str:
    """Content key of a head model: its mesh, scalp and body."""
    digest = hashlib.sha256()
    for mesh in (head.mesh, head.scalp) + (() if head.body is None else (head.body,)):
        digest.update(_buffer(mesh.vertices))
        digest.update(_buffer(mesh.faces))
    return digest.hexdigest()


def database_key(database) -> str:
    """Content key of a hairstyle database (its models' ids and volumes), or of none."""
    if database is None:
        return "no-database"
    digest = hashlib.sha256()
    points, offsets, spacing = database.surface_voxels()
    digest.update("\n".join(model.id for model in database.models).encode())
    digest.update(_buffer(points))
    digest.update(_buffer(offsets))
    digest.update(repr(float(spacing)).encode())
    return digest.hexdigest()


def build_pipeline(capture, head, preset: str = "full", overrides: dict | None = None,
                   pipeline: Pipeline | None = None, database=None) -> Pipeline:
    """The whole reconstruction as a pipeline.

    Parameters
    ----------
    capture : Capture
    head : HeadModel
    preset : str, default: "full"
    overrides : dict of str to dict, optional
        Per node, parameter fields to change from the preset, e.g.
        ``{"grow": {"strand_count": 5000}}``.
    pipeline : Pipeline, optional
        Reuse this pipeline's cache (its nodes are replaced).
    database : HairDatabase, optional
        Needed by the ``database`` shape method.

    Returns
    -------
    Pipeline
    """
    params = capture_params(preset, capture)
    for node, changes in (overrides or {}).items():
        params[node] = dataclasses.replace(params[node], **changes)
    result = Pipeline(cache=pipeline.cache if pipeline is not None else None)
    result.set_source("capture", capture, capture_key(capture))
    result.set_source("head", head, head_key(head))
    result.set_source("database", database, database_key(database))
    for name, (stage, bindings) in GRAPH.items():
        result.add(name, stage, params[name], **bindings)
    return result
