"""Hair shading for an interactive (OpenGL) view: per-vertex inputs and the GLSL that lights them.

The window draws strands as GL lines; this module holds what is not GL plumbing, so that
the window's hair and the software previews (:func:`~.strand_render.render_strands_shaded`)
share one model: Kajiya-Kay with the previews' lobes (:data:`~.strand_render.HAIR_LOBES`),
light and per-strand jitter, in linear light.

- :func:`vertex_tangents`: the unit tangent at every vertex.
- :func:`self_shadow`: a view-independent self-shadow per vertex: how deep the vertex lies
  under the hair's outer surface (a distance transform of the voxelized hair); with
  :func:`root_shade`, the previews' darker roots. Computed once per result; the camera can
  turn freely.
- :func:`fragment_code` / :data:`VERTEX_DECLARATIONS` ...: the GLSL put into VTK's polydata
  shader by the window (its tags ``//VTK::Normal::Dec`` etc.), and :func:`view_rotation` for
  the uniform that turns model tangents into view coordinates; a depth cue darkens the far
  half of the hair (strands seen through gaps, the silhouette's back), so that the volume
  reads as the view turns.

Coordinates: model = world metres; view = the camera's frame, +x right, +y up, +z toward
the viewer (VTK's view coordinates).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from hairstudio.render.strand_render import HAIR_LOBES

#: Unit vector toward the key light in view coordinates: above and left of the camera, as
#: :func:`~.mesh_render.default_light` places it for the previews.
LIGHT_VIEW = np.array([-0.35, 0.6, 1.0]) / np.linalg.norm([-0.35, 0.6, 1.0])
#: Voxel of the hair volume whose depth gives the self-shadow, metres.
SHADOW_VOXEL = 0.004
#: Depth under the hair's surface at which the self-shadow saturates, metres (on the sample,
#: half the strand vertices lie 5.5 mm deep or more, a tenth 1 cm).
SHADOW_DEPTH = 0.012
#: Most points that make the hair's volume (more are thinned evenly: the blur closes the
#: gaps; 2.7 million points at ``full`` would cost a second to voxelize).
VOLUME_POINTS = 300_000
#: Share of a blurred voxel's neighbourhood that strands must fill for it to be inside.
SOLID_FRACTION = 0.15
#: Darkest self-shadow (a vertex ``SHADOW_DEPTH`` or deeper under the hair's surface), as
#: the previews' shading kernel darkens strands behind the hair's local front.
SHADOW_STRENGTH = 0.45
#: Name of the view-rotation uniform (a mat3) the GLSL reads.
ROTATION_UNIFORM = "hairViewRotation"
#: Names of the uniforms of the depth cue: the hair's centre (vec3, metres) and radius
#: (float, metres); fragments on the far half of the hair, as the camera looks, are darker.
CENTRE_UNIFORM = "hairCentre"
RADIUS_UNIFORM = "hairRadius"
#: Darkening of the farthest strands (a fragment a radius behind the centre).
DEPTH_CUE = 0.35
#: Names of the vertex attributes: the tangent (vec3, model coordinates) and the shade
#: (vec3: the self-shadow, the root darkening, the strand's highlight shift).
TANGENT_ATTRIBUTE = "hairTangentMC"
SHADE_ATTRIBUTE = "hairShadeMC"


def vertex_tangents(points, offsets) -> np.ndarray:
    """Unit tangent at every strand vertex, root to tip.

    Vectorised numpy, not a JIT kernel: the window calls it on the GUI thread, where a
    first-call compilation would freeze it for seconds.

    Parameters
    ----------
    points : (M, 3) float32 or float64, metres
    offsets : (N + 1,) int64
        Strand ``i`` is ``points[offsets[i]:offsets[i + 1]]``.

    Returns
    -------
    (M, 3) float32
        The mean of the unit directions of the segments on either side of the vertex (the
        end segment's at roots and tips); zero for a strand of one vertex.
    """
    points = np.asarray(points, np.float32).reshape(-1, 3)
    offsets = np.asarray(offsets, np.int64)
    tangents = np.zeros_like(points)
    if len(points) < 2:
        return tangents
    delta = points[1:] - points[:-1]
    length = np.linalg.norm(delta, axis=1, keepdims=True)
    unit = np.where(length > 1e-12, delta / np.maximum(length, 1e-12), 0.0)
    # Segment k joins points k and k + 1; none joins a strand's tip to the next root.
    within = np.ones(len(delta), bool)
    ends = offsets[1:-1] - 1
    within[ends[(ends >= 0) & (ends < len(delta))]] = False
    unit[~within] = 0.0
    tangents[:-1] += unit
    tangents[1:] += unit
    norm = np.linalg.norm(tangents, axis=1, keepdims=True)
    return np.where(norm > 1e-12, tangents / np.maximum(norm, 1e-12), 0.0).astype(np.float32)


def surface_depth(points, voxel: float = SHADOW_VOXEL, query=None) -> np.ndarray:
    """How deep points lie inside the hair: metres to the outside of the hair volume.

    The volume is the voxels holding one of ``points`` (at most :data:`VOLUME_POINTS` of
    them, evenly taken), blurred (Gaussian, one voxel) and kept where the blur reaches
    :data:`SOLID_FRACTION`, its enclosed holes filled: strands a few millimetres apart make
    one volume, not a sponge. The depth is the chamfer distance transform's (chessboard
    metric, an eighth of the Euclidean one's time), read at each query point's voxel, less
    one voxel (the outermost layer is at 0).

    Parameters
    ----------
    points : (M, 3) float, metres
        The hair.
    voxel : float
        Metres.
    query : (Q, 3) float, metres, optional
        Where to read the depth; default ``points``.

    Returns
    -------
    (Q,) float32, metres (0 on the outermost layer)
    """
    points = np.asarray(points, np.float32).reshape(-1, 3)
    query = points if query is None else np.asarray(query, np.float32).reshape(-1, 3)
    if not len(points) or not len(query):
        return np.zeros(len(query), np.float32)
    volume = points[::max(1, -(-len(points) // VOLUME_POINTS))]
    low = volume.min(axis=0) - 3 * voxel
    cells = ((volume - low) / voxel).astype(np.int32)
    shape = tuple(cells.max(axis=0) + 4)
    occupied = np.zeros(shape, np.float32)
    occupied[cells[:, 0], cells[:, 1], cells[:, 2]] = 1.0
    solid = ndimage.gaussian_filter(occupied, 1.0) >= SOLID_FRACTION
    # Holes: the empty components that do not touch the border.
    labels, count = ndimage.label(~solid)
    outside = np.zeros(count + 1, bool)
    for face in (labels[[0, -1]], labels[:, [0, -1]], labels[:, :, [0, -1]]):
        outside[face.ravel()] = True
    outside[0] = False  # label 0: the solid voxels themselves
    solid = ~outside[labels]
    depth = ndimage.distance_transform_cdt(solid, metric="chessboard").astype(np.float32)
    at = np.clip(((query - low) / voxel).astype(np.int32), 0, np.array(shape) - 1)
    # The outermost voxels are at distance one voxel: call that the surface.
    return (np.maximum(depth[at[:, 0], at[:, 1], at[:, 2]] - 1.0, 0.0) * voxel).astype(np.float32)


def self_shadow(points, voxel: float = SHADOW_VOXEL, shadow_depth: float = SHADOW_DEPTH,
                query=None) -> np.ndarray:
    """Per-point brightness from the hair's volume: 1 on the outside, darker inside.

    ``1 - SHADOW_STRENGTH * min(depth / shadow_depth, 1)`` with ``depth`` from
    :func:`surface_depth`: strands seen through gaps in the outer layer are darker, as the
    previews darken strands behind the local front of the hair (there from the view's depth
    buffer, here from the volume, so that it holds from every side).

    Parameters
    ----------
    points : (M, 3) float, metres
        The hair.
    voxel, shadow_depth : float
        Metres.
    query : (Q, 3) float, metres, optional
        The points to shade; default ``points``.

    Returns
    -------
    (Q,) float32 in [1 - SHADOW_STRENGTH, 1]
    """
    depth = surface_depth(points, voxel, query)
    return (1.0 - SHADOW_STRENGTH * np.minimum(depth / shadow_depth, 1.0)).astype(np.float32)


def root_shade(offsets) -> np.ndarray:
    """(M,) float32: the previews' darker roots, 0.75 at the root to 1 at 30 % of the
    strand's vertices and beyond."""
    offsets = np.asarray(offsets, np.int64)
    counts = np.diff(offsets)
    within = np.arange(offsets[-1]) - np.repeat(offsets[:-1], counts)
    along = within / np.maximum(np.repeat(counts, counts) - 1, 1)
    return (0.75 + 0.25 * np.minimum(along / 0.3, 1.0)).astype(np.float32)


def view_rotation(model_view) -> list[float]:
    """The rotation part of a 4x4 model-view matrix as the 9 floats of a GLSL ``mat3``
    (column-major).

    Parameters
    ----------
    model_view : (4, 4) array-like
        Row-major, as ``vtkCamera.GetModelViewTransformMatrix()``'s elements.
    """
    matrix = np.asarray(model_view, np.float64).reshape(4, 4)[:3, :3]
    return [float(v) for v in matrix.T.reshape(-1)]


#: GLSL added to the vertex shader's declarations and body: the attributes in, the
#: view-space tangent and the shade out.
VERTEX_DECLARATIONS = f"""//VTK::Normal::Dec
in vec3 {TANGENT_ATTRIBUTE};
in vec3 {SHADE_ATTRIBUTE};
out vec3 hairTangentVC;
out vec3 hairShade;
out float hairDepthCue;
"""
VERTEX_BODY = f"""//VTK::Normal::Impl
hairTangentVC = {ROTATION_UNIFORM} * {TANGENT_ATTRIBUTE};
hairShade = {SHADE_ATTRIBUTE};
float hairBehind = -({ROTATION_UNIFORM} * (vertexMC.xyz - {CENTRE_UNIFORM})).z / {RADIUS_UNIFORM};
hairDepthCue = 1.0 - {DEPTH_CUE:.6f} * clamp(hairBehind, 0.0, 1.0);
"""
FRAGMENT_DECLARATIONS = """//VTK::Normal::Dec
in vec3 hairTangentVC;
in vec3 hairShade;
in float hairDepthCue;
"""


def fragment_code(lobes=HAIR_LOBES, light=LIGHT_VIEW) -> str:
    """GLSL that replaces VTK's lighting (``//VTK::Light::Impl``) with Kajiya-Kay hair.

    Per fragment, in linear light (the vertex colour is sRGB, decoded with gamma 2.2 like
    :func:`~.mesh_render.srgb_to_linear`): diffuse ``0.25 + 0.75 sin(T, L)``; a white
    primary and a hair-coloured secondary lobe ``strength * sin(T', H) ** exponent`` with
    ``T'`` the tangent shifted along the view-facing normal by the lobe's shift plus the
    strand's (``hairShade.z``); everything times the self-shadow (``hairShade.x``), the
    diffuse part also times the root darkening (``hairShade.y``). The same arithmetic as
    :func:`~.shading.shade_kajiya_kay` (orthographic view along -z), then the depth cue:
    up to :data:`DEPTH_CUE` darker on the far half of the hair.

    Parameters
    ----------
    lobes : (6,) float
        ``(primary shift, exponent, strength, secondary shift, exponent, strength)``.
    light : (3,) float
        Unit vector toward the light, view coordinates.
    """
    s1, p1, k1, s2, p2, k2 = (float(v) for v in lobes)
    lx, ly, lz = (float(v) for v in light)
    return f"""
  vec3 hairT = normalize(hairTangentVC);
  vec3 hairV = vec3(0.0, 0.0, 1.0);
  vec3 hairL = vec3({lx:.6f}, {ly:.6f}, {lz:.6f});
  vec3 hairH = normalize(hairL + hairV);
  vec3 hairN = hairV - dot(hairT, hairV) * hairT;
  hairN = hairN / max(length(hairN), 1e-6);
  float hairTL = dot(hairT, hairL);
  float hairDiffuse = sqrt(max(1.0 - hairTL * hairTL, 0.0));
  vec3 hairT1 = normalize(hairT + ({s1:.6f} + hairShade.z) * hairN);
  vec3 hairT2 = normalize(hairT + ({s2:.6f} + hairShade.z) * hairN);
  float hairC1 = dot(hairT1, hairH);
  float hairC2 = dot(hairT2, hairH);
  float hairPrimary = {k1:.6f} * pow(max(1.0 - hairC1 * hairC1, 0.0), {0.5 * p1:.6f});
  float hairSecondary = {k2:.6f} * pow(max(1.0 - hairC2 * hairC2, 0.0), {0.5 * p2:.6f});
  vec3 hairBase = pow(clamp(diffuseColor + ambientColor, 0.0, 1.0), vec3(2.2));
  float hairPeak = max(max(hairBase.r, hairBase.g), max(hairBase.b, 1e-6));
  vec3 hairLinear = hairBase * (0.25 + 0.75 * hairDiffuse) * hairShade.y * hairShade.x
                    + hairShade.x * (vec3(hairPrimary) + hairSecondary * hairBase / hairPeak);
  hairLinear = hairLinear * hairDepthCue;
  gl_FragData[0] = vec4(pow(clamp(hairLinear, 0.0, 1.0), vec3(1.0 / 2.2)), opacity);
"""
