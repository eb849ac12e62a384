"""``orient``: the hair direction texture on G (paper Sec. 4.4).

``texture`` (the paper's method): the synthesized hair texture's strand orientation per
texel, in the texel's tangent plane, with Chai et al. 2012's iterative refinement
(:mod:`hairstudio.stages.orientation.direction_texture`); its root-to-tip sign by a binary min-cut over
small clusters with a soft prior and the user's direction strokes as hard constraints
(:mod:`hairstudio.stages.orientation.disambiguate`). ``photos`` (the foundation, kept as a
baseline): each photo's 2D orientation lifted onto the tangent planes and blended, signed
by the prior texel by texel.

The prior (``prior``): ``model``, the retrieved database model's strands carried by the
deformation (:mod:`hairstudio.stages.orientation.model_prior`), which knows that a bun's
or a ponytail's hair runs up or back into the tie, with the growth prior where the model
has no strand near; or ``growth``, the growth prior alone (away from the crown near the
scalp, down lower down; before version 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import dilate_texture, rasterize_mesh
from hairstudio.stages.orientation.direction_texture import orientation_on_surface
from hairstudio.stages.orientation.disambiguate import (clusters_of, growth_prior_field,
                                                        solve_signs)
from hairstudio.stages.orientation.gabor import KERNEL_RADIUS, ORIENTATIONS, orientation_field
from hairstudio.stages.orientation.model_prior import (carry_points, model_prior_field,
                                                       strand_segments)
from hairstudio.stages.inputs.projection import sample_bilinear, view_weights
from hairstudio.stages.orientation.surface_lookup import texel_size

METHODS = ("texture", "photos")
#: Root-to-tip priors: the retrieved model's strands (growth where it has none), or growth.
PRIORS = ("model", "growth")
#: The five inspection views of the paper: name -> view direction.
DEBUG_VIEWS = {"front": (0.0, 0.0, -1.0), "back": (0.0, 0.0, 1.0), "left": (-1.0, 0.0, 0.0),
               "right": (1.0, 0.0, 0.0), "top": (0.0, -1.0, 0.0)}


@dataclass(frozen=True)
class OrientParams:
    """Parameters of ``orient``.

    Attributes
    ----------
    method : str, default: "texture"
        ``texture``: the hair texture in tangent planes, min-cut signs (paper);
        ``photos``: the photos' orientations lifted onto G, prior signs (foundation).
    passes : int, default: 3
        Gabor passes over the texture; the later ones refine with the confidence map.
    orientations : int, default: 32
        Kernels of the texture's Gabor bank over 180 degrees.
    kernel_radius : float, default: 8.5
        Radius of the bank's disc of taps, in tap spacings (the envelope is below 1 % of
        its peak beyond 8.5).
    pixel_spacing : float, default: 0
        Tap spacing of the first pass on the surface, metres; 0: the photos' pixel.
    sample_spacing : float, default: 0.0012
        Spacing of the texels the orientation is computed at, metres (the others take
        their block's value); the field is 2.5-4 mm.
    cluster_size : float, default: 0.003
        Cell of the clusters that share one sign, metres.
    smoothness : float, default: 1
        Weight of neighbouring clusters pointing the same way.
    prior_weight : float, default: 0.05
        Weight of the prior per cluster, relative to ``smoothness``.
    prior : str, default: "model"
        The soft root-to-tip prior. ``model``: the tangents of the retrieved database
        model's strands (root to tip, carried by ``deform``'s displacement of G_MC) within
        about ``model_radius``, blending into the growth prior farther away (and the
        growth prior alone when the model has no strands, e.g. the visual hull);
        ``growth``: the growth prior alone (``near_scalp``, ``downward_bias``).
    model_radius : float, default: 0.01
        ``model``: metres; a model strand this far from a sample still has 61 % of the
        say there, at three times this the growth prior has it all.
    near_scalp : float, default: 0.04
        Metres from the scalp over which the prior turns from "away from the crown" to
        "down".
    downward_bias : float, default: 0.3
        Share of "down" in the growth prior.
    strokes : tuple, default: ()
        Direction strokes, ``(view_name, ((u, v), ...))`` in that view's pixels, root to
        tip; hard constraints of the sign.
    stroke_width : int, default: 2
        Pixels on each side of a stroke that it covers.
    gabor_iterations : int, default: 2
        ``photos``: passes of the image Gabor bank.
    facing_power : float, default: 4
        ``photos``: exponent of the facing weight of the views.
    """

    method: str = "texture"
    passes: int = 3
    orientations: int = ORIENTATIONS
    kernel_radius: float = KERNEL_RADIUS
    pixel_spacing: float = 0.0
    sample_spacing: float = 0.0012
    cluster_size: float = 0.003
    smoothness: float = 1.0
    prior_weight: float = 0.05
    prior: str = "model"
    model_radius: float = 0.01
    near_scalp: float = 0.04
    downward_bias: float = 0.3
    strokes: tuple = ()
    stroke_width: int = 2
    gabor_iterations: int = 2
    facing_power: float = 4.0


@dataclass(eq=False)
class DirectionTexture:
    """Root-to-tip hair directions on the surface.

    Parameters
    ----------
    direction : (S, S, 3) float32
        Unit tangent directions, root to tip (zero where unknown).
    confidence : (S, S) float32
        In [0, 1].
    stroke_texels : (S, S) bool
        Texels a direction stroke constrained.
    stats : dict
        What the sign solve did (:class:`~hairstudio.stages.orientation.disambiguate.Labelling`).
    view_angles : dict of str to (H, W) float32
        ``photos``: each photo's 2D orientation, radians in [0, pi).
    view_confidence : dict of str to (H, W) float32
    """

    direction: np.ndarray
    confidence: np.ndarray
    stroke_texels: np.ndarray = None
    stats: dict = field(default_factory=dict)
    view_angles: dict = field(default_factory=dict)
    view_confidence: dict = field(default_factory=dict)


def growth_prior(positions: np.ndarray, crown: np.ndarray, downward_bias: float) -> np.ndarray:
    """(N, 3) unit vectors pointing the way hair flows: away from the crown and down."""
    away = positions - crown
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
    prior = away + downward_bias * np.array([0.0, -1.0, 0.0])
    return prior / np.maximum(np.linalg.norm(prior, axis=1, keepdims=True), 1e-9)


def sign_prior(positions: np.ndarray, head, shape: dict, params: OrientParams):
    """The soft root-to-tip prior of ``params.prior`` at sample positions.

    Parameters
    ----------
    positions : (N, 3) float, metres
    head : HeadModel
    shape : dict
        ``model`` (the retrieved HairModel), ``smoothed`` (G_MC) and ``deformed``
        (G_DEF); any may be missing or None (then the growth prior alone).
    params : OrientParams

    Returns
    -------
    prior : (N, 3) float64
        Length at most 1 (unit where the growth prior decides alone).
    share : (N,) float64
        The model's share of the prior (0: growth prior).
    """
    if params.prior not in PRIORS:
        raise InputError(None, f"unknown root-to-tip prior {params.prior!r} "
                               f"(expected {' or '.join(PRIORS)})")
    growth = growth_prior_field(positions, head, params.near_scalp, params.downward_bias)
    model = shape.get("model")
    strands = getattr(model, "strands", None)
    if params.prior == "growth" or strands is None or len(strands) == 0:
        return growth, np.zeros(len(positions))
    midpoints, tangents = strand_segments(strands)
    smoothed, deformed = shape.get("smoothed"), shape.get("deformed")
    if smoothed is not None and deformed is not None \
            and len(smoothed.vertices) == len(deformed.vertices):
        # The tangents are carried with the points: each segment's ends move, and its
        # tangent is the moved chord.
        half = 0.5 * tangents * 1e-3
        ends = carry_points(np.concatenate([midpoints - half, midpoints + half]), smoothed,
                            deformed)
        midpoints = 0.5 * (ends[:len(half)] + ends[len(half):])
        chord = ends[len(half):] - ends[:len(half)]
        tangents = chord / np.maximum(np.linalg.norm(chord, axis=1, keepdims=True), 1e-12)
    return model_prior_field(positions, midpoints, tangents, growth, params.model_radius)


def lift_to_tangent_plane(angle: np.ndarray, camera, normals: np.ndarray) -> np.ndarray:
    """3D directions in the tangent planes whose projections have the given image angles.

    Parameters
    ----------
    angle : (K,) float, radians (renderer convention)
    camera : Camera
    normals : (K, 3) float, unit

    Returns
    -------
    (K, 3) float64 unit vectors (sign arbitrary)
    """
    in_plane = np.cos(angle)[:, None] * camera.right + np.sin(angle)[:, None] * camera.up
    return slide_onto_tangent_plane(in_plane, camera, normals)


def slide_onto_tangent_plane(vectors: np.ndarray, camera, normals: np.ndarray) -> np.ndarray:
    """(K, 3) unit tangent vectors with the same image projection as ``vectors``.

    Each vector slides along the view direction (which keeps its projection) onto the
    plane orthogonal to its normal.
    """
    along = normals @ camera.direction
    safe = np.where(np.abs(along) > 1e-3, along, 1e-3)
    lifted = vectors - ((vectors * normals).sum(axis=1) / safe)[:, None] * camera.direction
    return lifted / np.maximum(np.linalg.norm(lifted, axis=1, keepdims=True), 1e-9)


def orientation_in_mask(image: np.ndarray, hair_mask: np.ndarray, iterations: int,
                        margin: int = 24, orientations: int = ORIENTATIONS
                        ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`orientation_field` over the hair mask's bounding box only (zero elsewhere)."""
    rows, cols = np.nonzero(hair_mask)
    top, bottom = max(0, rows.min() - margin), min(hair_mask.shape[0], rows.max() + margin + 1)
    left, right = max(0, cols.min() - margin), min(hair_mask.shape[1], cols.max() + margin + 1)
    angle = np.zeros(hair_mask.shape, dtype=np.float32)
    confidence = np.zeros(hair_mask.shape, dtype=np.float32)
    angle[top:bottom, left:right], confidence[top:bottom, left:right] = orientation_field(
        image[top:bottom, left:right], iterations, orientations)
    return angle, confidence


def crown_of(head) -> np.ndarray:
    """(3,) the scalp's highest point, metres."""
    return head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])]


def texels_of_pixels(surface, raster, pixels: np.ndarray):
    """Texels ``(row, column)`` under integer pixels of a rasterized surface, or -1.

    Parameters
    ----------
    surface : Surface
    raster : MeshRaster
        :func:`~hairstudio.render.rasterize_mesh` of ``surface.mesh``.
    pixels : (K, 2) int64, ``(u, v)``, inside the image
    """
    mesh, size = surface.mesh, surface.texture_size
    face = raster.face_id[pixels[:, 1], pixels[:, 0]]
    hit = face >= 0
    uv = np.einsum("kc,kcd->kd", raster.bary[pixels[hit, 1], pixels[hit, 0]].astype(np.float64),
                   mesh.uv[mesh.uv_faces[face[hit]]].astype(np.float64))
    rows = np.full(len(pixels), -1, np.int64)
    cols = np.full(len(pixels), -1, np.int64)
    r = np.clip(np.rint((1.0 - uv[:, 1]) * size - 0.5), 0, size - 1).astype(np.int64)
    c = np.clip(np.rint(uv[:, 0] * size - 0.5), 0, size - 1).astype(np.int64)
    # Rounding at a chart's edge can land in the gutter or on a neighbouring chart.
    point = np.einsum("kc,kcd->kd", raster.bary[pixels[hit, 1], pixels[hit, 0]].astype(np.float64),
                      mesh.vertices[mesh.faces[face[hit]]].astype(np.float64))
    near = np.linalg.norm(surface.positions[r, c] - point, axis=1) < 2.0 * texel_size(mesh, size)
    index = np.flatnonzero(hit)[near]
    rows[index], cols[index] = r[near], c[near]
    return rows, cols


def project_strokes(strokes, surface, head, cameras: dict, stroke_width: int = 2):
    """The direction strokes on the texture, through G.

    Each stroke is walked pixel by pixel (and ``stroke_width`` pixels to each side); where
    G is the front-most surface the texel under the pixel gets the stroke's direction,
    slid onto its tangent plane. Where strokes of several views cover a texel, the view
    that faces the texel's normal most squarely wins.

    Parameters
    ----------
    strokes : tuple of (str, sequence of (u, v))
        Polylines per view, pixels, root to tip.
    surface : Surface
    head : HeadModel
    cameras : dict of str to Camera
    stroke_width : int, default: 2

    Returns
    -------
    (S, S, 3) float32
        Root-to-tip unit directions, zero where no stroke passes.
    """
    size = surface.texture_size
    out = np.zeros((size, size, 3), np.float32)
    best = np.full((size, size), -np.inf)
    by_view = {}
    for view, points in strokes:
        if view not in cameras:
            raise InputError(None, f"a direction stroke is drawn in view {view!r}, which the "
                                   f"capture does not have ({', '.join(cameras)})")
        by_view.setdefault(view, []).append(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    for view, polylines in by_view.items():
        camera = cameras[view]
        raster = rasterize_mesh(surface.mesh, camera)
        head_depth = rasterize_mesh(head.occluder, camera).depth
        pixels, tangents = [], []
        for line in polylines:
            for start, end in zip(line[:-1], line[1:]):
                length = float(np.linalg.norm(end - start))
                if length < 1e-9:
                    continue
                tangent = (end - start) / length
                steps = np.linspace(0.0, 1.0, int(np.ceil(length)) + 1)[:, None]
                across = np.array([-tangent[1], tangent[0]])
                for offset in range(-stroke_width, stroke_width + 1):
                    pixels.append(start + steps * (end - start) + offset * across)
                    tangents.append(np.repeat(tangent[None], len(steps), axis=0))
        if not pixels:
            continue
        pixels = np.rint(np.concatenate(pixels)).astype(np.int64)
        tangents = np.concatenate(tangents)
        inside = ((pixels[:, 0] >= 0) & (pixels[:, 1] >= 0) & (pixels[:, 0] < camera.width)
                  & (pixels[:, 1] < camera.height))
        pixels, tangents = pixels[inside], tangents[inside]
        front = raster.depth[pixels[:, 1], pixels[:, 0]] <= head_depth[pixels[:, 1], pixels[:, 0]] + 0.003
        pixels, tangents = pixels[front], tangents[front]
        rows, cols = texels_of_pixels(surface, raster, pixels)
        hit = rows >= 0
        rows, cols, tangents = rows[hit], cols[hit], tangents[hit]
        normals = surface.normals[rows, cols].astype(np.float64)
        world = tangents[:, :1] * camera.right - tangents[:, 1:] * camera.up  # image v is down
        directions = slide_onto_tangent_plane(world, camera, normals)
        facing = -(normals @ camera.direction)
        better = facing > best[rows, cols]
        best[rows[better], cols[better]] = facing[better]
        out[rows[better], cols[better]] = directions[better]
    return out


def debug_camera(name: str, centre, extent: float, size: int = 512) -> Camera:
    """One of the five inspection views (:data:`DEBUG_VIEWS`) framing a box of ``extent``."""
    scale = 0.92 * size / max(extent, 1e-6)
    if name != "top":
        return Camera.standard(name, scale, centre, size, size, direction=DEBUG_VIEWS[name])
    # Looking down, the face toward the bottom of the image: right = +x, image up = -z.
    centre = np.asarray(centre, dtype=np.float64)
    P = np.zeros((2, 4))
    P[0, :3] = scale * np.array([1.0, 0.0, 0.0])
    P[1, :3] = -scale * np.array([0.0, 0.0, -1.0])
    P[0, 3] = (size - 1) / 2.0 - P[0, :3] @ centre
    P[1, 3] = (size - 1) / 2.0 - P[1, :3] @ centre
    return Camera("top", P, np.array(DEBUG_VIEWS["top"]), size, size)


def render_direction_views(surface, directions: DirectionTexture, size: int = 512) -> dict:
    """The direction texture drawn on G from the front, back, left, right and top.

    The hue is the direction's angle in the image (root to tip: right red, up yellow-green,
    left cyan, down blue-violet), the brightness its confidence times how squarely the
    surface faces the view; texels under a direction stroke are drawn white.

    Returns
    -------
    dict of str to (size, size, 3) uint8 RGB
    """
    import cv2

    lower, upper = surface.mesh.bounds()
    centre, extent = (lower + upper) / 2.0, float((upper - lower).max())
    normals_mesh = surface.mesh
    views = {}
    for name in DEBUG_VIEWS:
        camera = debug_camera(name, centre, extent, size)
        raster = rasterize_mesh(normals_mesh, camera)
        v, u = np.nonzero(raster.covered)
        rows, cols = texels_of_pixels(surface, raster, np.stack([u, v], axis=1))
        direction = directions.direction[rows, cols].astype(np.float64)
        angle = np.arctan2(direction @ camera.up, direction @ camera.right)
        facing = np.clip(-(surface.normals[rows, cols] @ camera.direction), 0.0, 1.0)
        value = (0.25 + 0.75 * directions.confidence[rows, cols]) * (0.35 + 0.65 * facing)
        known = np.linalg.norm(direction, axis=1) > 0.5
        hsv = np.zeros((size, size, 3), np.uint8)
        hsv[v, u, 0] = np.rint((angle % (2 * np.pi)) / (2 * np.pi) * 179).astype(np.uint8)
        hsv[v, u, 1] = np.where(known, 255, 0)
        hsv[v, u, 2] = np.rint(np.clip(value, 0, 1) * 255 * np.where(known, 1.0, 0.4)).astype(np.uint8)
        image = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
        if directions.stroke_texels is not None:
            stroked = directions.stroke_texels[rows, cols]
            image[v[stroked], u[stroked]] = 255
        views[name] = image
    return views


def photo_directions(surface, capture, masks, cameras, head, params: OrientParams,
                     shape: dict | None = None):
    """The foundation's method (a generator returning a DirectionTexture); ``shape`` as
    :func:`sign_prior` takes it."""
    view_angles, view_confidence = {}, {}
    for step, name in enumerate(masks):
        yield Progress(0.8 * step / len(masks), f"Gabor orientation of {name}")
        view_angles[name], view_confidence[name] = orientation_in_mask(
            capture.view(name).image, masks[name], params.gabor_iterations)
    yield Progress(0.8, "lifting orientations onto the surface")
    positions = surface.positions[surface.valid].astype(np.float64)
    normals = surface.normals[surface.valid].astype(np.float64)
    prior, share = sign_prior(positions, head, shape or {}, params)
    if not share.any():
        # No model strands to go by: the foundation's own prior (the crown, and down).
        prior = growth_prior(positions, crown_of(head), params.downward_bias)
    direction_sum = np.zeros_like(positions)
    weight_sum = np.zeros(len(positions))
    confidence_sum = np.zeros(len(positions))
    weights = view_weights(surface, head, masks, cameras, params.facing_power)
    for name, (index, pixels, weight) in weights.items():
        u = np.rint(pixels[:, 0]).astype(np.int64)
        v = np.rint(pixels[:, 1]).astype(np.int64)
        angle = view_angles[name][v, u]
        confidence = sample_bilinear(view_confidence[name], pixels)
        lifted = lift_to_tangent_plane(angle, cameras[name], normals[index])
        lifted *= np.sign((lifted * prior[index]).sum(axis=1) + 1e-12)[:, None]
        direction_sum[index] += (weight * confidence)[:, None] * lifted
        weight_sum[index] += weight
        confidence_sum[index] += weight * confidence
    length = np.linalg.norm(direction_sum, axis=1)
    known = (length > 1e-9) & (weight_sum > 0)
    direction = np.zeros_like(positions)
    direction[known] = direction_sum[known] / length[known, None]
    confidence = np.zeros(len(positions))
    confidence[known] = confidence_sum[known] / weight_sum[known]
    size = surface.texture_size
    direction_texture = np.zeros((size, size, 3), dtype=np.float32)
    confidence_texture = np.zeros((size, size), dtype=np.float32)
    direction_texture[surface.valid] = direction
    confidence_texture[surface.valid] = confidence
    return DirectionTexture(direction_texture, confidence_texture,
                            np.zeros((size, size), dtype=bool), {}, view_angles, view_confidence)


def texture_directions(surface, texture, cameras, head, params: OrientParams,
                       shape: dict | None = None):
    """The paper's method (a generator returning a DirectionTexture); ``shape`` as
    :func:`sign_prior` takes it."""
    pixel = params.pixel_spacing
    if pixel <= 0:
        pixel = 1.0 / float(np.median([camera.pixels_per_metre for camera in cameras.values()]))
    orientation = yield from orientation_on_surface(surface, texture, pixel,
                                                    params.sample_spacing, params.passes,
                                                    params.orientations, params.kernel_radius)
    yield Progress(0.8, "disambiguating root to tip")
    rows, cols = orientation.rows, orientation.cols
    positions = surface.positions[rows, cols].astype(np.float64)
    normals = surface.normals[rows, cols].astype(np.float64)
    strokes = project_strokes(params.strokes, surface, head, cameras, params.stroke_width)
    valid = orientation.texel_sample >= 0
    # A sample takes the strokes over its block's texels (the block's first stroke texel).
    stroke_sample = np.zeros((len(rows), 3))
    stroked = valid & (np.abs(strokes).sum(-1) > 0)
    stroke_sample[orientation.texel_sample[stroked]] = strokes[stroked]
    # The prior counts only summed over each sign cluster (3 mm), over which it barely
    # varies: evaluated at the clusters' centres, not at every sample (five to six of them
    # a cluster), it costs a fifth of the work.
    clusters = clusters_of(positions, np.asarray(orientation.chart, np.int64),
                           params.cluster_size)
    cluster = clusters[0]
    members = np.bincount(cluster).astype(np.float64)
    centres = np.stack([np.bincount(cluster, positions[:, axis], len(members))
                        for axis in range(3)], axis=1) / members[:, None]
    cluster_prior, cluster_share = sign_prior(centres, head, shape or {}, params)
    prior, share = cluster_prior[cluster], cluster_share[cluster]
    labelling = solve_signs(positions, normals, orientation.direction, orientation.confidence,
                            orientation.chart, prior, stroke_sample, params.cluster_size,
                            params.smoothness, params.prior_weight, clusters)
    signed = orientation.direction * labelling.sign[:, None].astype(np.float32)
    size = surface.texture_size
    direction = np.zeros((size, size, 3), np.float32)
    confidence = np.zeros((size, size), np.float32)
    index = orientation.texel_sample[valid]
    # Each texel takes its sample's direction, slid onto its own tangent plane.
    values = signed[index].astype(np.float64)
    normal = surface.normals[valid].astype(np.float64)
    values -= (values * normal).sum(1, keepdims=True) * normal
    length = np.linalg.norm(values, axis=1, keepdims=True)
    values = np.where(length > 1e-6, values / np.maximum(length, 1e-12), 0.0)
    direction[valid] = values
    confidence[valid] = np.where(length[:, 0] > 1e-6, orientation.confidence[index], 0.0)
    stats = dict(labelling.stats, prior=params.prior,
                 model_prior_share=round(float(share.mean()), 4), samples=int(len(rows)),
                 stride=int(orientation.stride),
                 spacing_mm=round(orientation.spacing * 1000, 3))
    return DirectionTexture(direction, confidence, stroked, stats)


def direction_preview(directions: DirectionTexture, size: int = 512) -> np.ndarray:
    """(s, s, 3) uint8 the direction texture as colours ``(d + 1) / 2``, at most ``size``
    texels a side (a strided copy: the preview is for showing, not for computing)."""
    step = max(1, directions.direction.shape[0] // size)
    direction = directions.direction[::step, ::step]
    colours = np.clip((direction + 1) * 127.5, 0, 255).astype(np.uint8)
    preview, _ = dilate_texture(colours, directions.confidence[::step, ::step] > 0, 2)
    return preview


class Orient(Stage):
    """Direction texture on G: orientation in tangent planes, then root-to-tip signs."""

    name, version = "orient", 5
    inputs = ("surface", "texture", "capture", "masks", "cameras", "head", "model",
              "smoothed", "deformed")
    Params = OrientParams

    def run(self, inputs, params: OrientParams):
        surface, cameras, head = inputs["surface"], inputs["cameras"], inputs["head"]
        # The retrieved model and the deformation that carries its strands (the prior).
        shape = {name: inputs.get(name) for name in ("model", "smoothed", "deformed")}
        if params.method == "texture":
            result = yield from texture_directions(surface, inputs["texture"], cameras, head,
                                                   params, shape)
        elif params.method == "photos":
            result = yield from photo_directions(surface, inputs["capture"], inputs["masks"],
                                                 cameras, head, params, shape)
        else:
            raise InputError(None, f"unknown orientation method {params.method!r} "
                                   f"(expected {' or '.join(METHODS)})")
        yield Progress(1.0, "direction texture done", preview=direction_preview(result))
        return result
