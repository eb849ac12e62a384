"""``refine``: strand detail (paper Sec. 4.6).

``method="paper"`` (the default): the normal at every guide vertex comes from the normal
volume; each guide is split where the normal turns by more than ``max_normal_degrees`` from
its segment's mean, each segment projected onto the plane perpendicular to that mean and
fitted by a piecewise helix (:mod:`hairstudio.stages.strands.helix`, after Cherin et al. 2014), whose
depth along the normal the guide gains. The filled strands carry the detail through the
skinning weights they were grown with: they are skinned again to the refined guides.

``method="simple"``: the foundation's (1/4, 1/2, 1/4) smoothing of each strand's interior
vertices (the root stays on the scalp), which removes the voxel-scale jitter of tracing;
vertices that smoothing would pull toward the head keep their place.

``photo_curls`` (``paper``): the field cannot hold curls of a few millimetres, so the
refined strands are curled from the photos (:mod:`hairstudio.stages.strands.photo_curls`):
one helix radius, pitch and handedness for the hair and each strand's phase along it, fitted
to the input views' Gabor orientation where a view sees the strand, the nearest seen
strand's elsewhere; nothing when a helix explains the photos no better than straight
strands. The curl fades out toward the hair's front, where a curl a few millimetres off the
photo's costs more orientation error than it gains in strand accuracy, and wherever a view
from all round the hair sees it through the front layer's gaps.

``photo_align`` (``paper``): last, the strands each input view sees are turned along that
photo's orientation, as little as they can (:mod:`hairstudio.stages.strands.photo_align`):
the field and the fill leave them a few degrees off it.

``enabled=False`` (``--no-refine``) passes the strands through unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.strands import Strands
from hairstudio.core.volume import trilinear_into
from hairstudio.stages.orientation.photo_orientation import view_orientations
from hairstudio.stages.strands.field import FIELD_METHODS
from hairstudio.stages.strands.helix import helix_detail_kernel, pitch_grid
from hairstudio.stages.strands.photo_align import align_to_photos
from hairstudio.stages.strands.photo_curls import (apply_curls, curl_displacement,
                                                    depth_below_front, fade_where_seen,
                                                    fit_curls, front_depths,
                                                    orientation_coherence, shell_cameras)

#: Resolution of the views all round the hair that tell how deep a vertex lies, pixels per
#: metre (1 mm, below the curl's few millimetres).
SHELL_PIXELS_PER_METRE = 1000.0
from hairstudio.stages.strands.skinning import SkinnedHair, padded, push_off_head, skin_strands


@dataclass(frozen=True)
class RefineParams:
    """Parameters of ``refine``.

    Attributes
    ----------
    enabled : bool, default: True
        False passes the strands through unchanged (``--no-refine``).
    smoothing_passes : int, default: 3
        ``simple``: passes of (1/4, 1/2, 1/4) smoothing along each strand.
    head_margin : float, default: 0.0015
        Refined vertices must stay this far from the head, metres.
    method : str, default: "paper"
        ``paper``: piecewise helix detail on the guides, carried to the fill; ``simple``:
        smoothing.
    max_normal_degrees : float, default: 25
        ``paper``: largest angle between a vertex's normal and its segment's mean (paper: 25).
    piece_length : float, default: 0.05
        ``paper``: arc length of one helix piece, metres (pieces overlap by half).
    min_pitch, max_pitch : float, default: 0.01, 0.1
        ``paper``: the helix pitches tried, metres.
    min_radius, max_radius : float, default: 0.0025, 0.01
        ``paper``: helices of other radii add nothing, metres. Below a field voxel
        (2.5 mm at ``full``) a guide's wiggle is the field's jitter, not a curl: on the
        sample's random-phase waves a 0.5 mm floor added 0.4 degrees of held-out
        orientation error, 2.5 mm adds 0.1.
    min_explained : float, default: 0.6
        ``paper``: share of a piece's planar wiggle the helix must explain to add detail.
    fade_vertices : int, default: 3
        ``paper``: vertices over which the detail fades in at segment ends and at the root.
    pull_level : float, default: 0.0
        ``paper``: a re-skinned vertex where the hair volume's occupancy is below this is
        drawn back toward its nearest guide (0: never; as ``GrowParams.pull_level``).
    photo_curls : bool, default: True
        ``paper``: curl the strands as the photos' orientation shows (see the module).
    curl_radii, curl_pitches : tuple of float, default: (0.004, 0.006), (0.03, 0.04, 0.05)
        The helix radii and pitches tried, metres (one pair for the whole hair).
    curl_hands : tuple of int, default: (-1, 1)
        Handedness tried: +-1 helices, 0 a planar wave across the strand.
    curl_phases : int, default: 12
        Phases tried per vertex.
    curl_phase_jump : float, default: 0.1
        Cost of one phase step between neighbouring vertices, in units of one segment's
        full agreement with the photo (higher: phases change less along a strand).
    curl_fade : float, default: 0.04
        Arc length from the root over which the curl grows to its radius, metres.
    curl_max_coherence : float, default: 0.62
        The hair curls where the photos' orientation coherence over ``curl_coherence_scale``
        is below this (:func:`~hairstudio.stages.strands.photo_curls.orientation_coherence`;
        issue 13's cases: curly 0.59, wavy 0.64, the rest 0.70 and above); otherwise no
        curl is fitted.
    curl_coherence_scale : float, default: 0.004
        Standard deviation of the Gaussian the coherence averages the orientation over,
        metres (about a curl's radius).
    curl_min_gain : float, default: 0.0
        The fitted curl is added only where it explains the photos' orientation better than
        straight strands by this share of the confidence seen (curly: 0.06; short hair,
        which the coherence leaves alone, 0.14: a helix of a strand or two periods acts as
        a bend).
    curl_depth_tolerance : float, default: 0.002
        A curled segment counts as seen in a view where it lies at most this far behind
        the straight hair's front, metres.
    curl_front_margin, curl_front_fade : float, default: 0.006, 0.006
        The curl is 0 on vertices less than ``curl_front_margin`` behind the hair's front,
        seen from all round (the least deep of 16 views), and grows to full over
        ``curl_front_fade``, metres. On the curly case at ``preview`` (held-out orientation
        error / F1 at 2 mm / at 4 mm; straight 26.6 / 0.130 / 0.502): margin 0 29.4 /
        0.205 / 0.740 with the input views' fronts only, 0.003 28.5 / 0.202 / 0.728,
        0.006 27.8 / 0.201 / 0.716; the curls' phases are not where the photos' are to a
        millimetre, and a front-most curl off the photo's costs orientation.
    curl_hide_passes : int, default: 3
        Passes of :func:`~hairstudio.stages.strands.photo_curls.fade_where_seen`: the curl
        is flattened on the vertices views from all round would see through the front
        layer's gaps, where its phase is chance (0: never). Issue 13's curly case at
        ``full`` (input / held-out orientation error, F1 at 2 / 4 mm): 0 passes 24.74 /
        26.03 / 0.360 / 0.861, 1 pass (no fade along the strand) 24.52 / 25.72 / 0.357 /
        0.858, 2 passes 24.25 / 25.46 / 0.352 / 0.851, 3 passes 24.13 / 25.33 / 0.349 /
        0.847, and with the fade over 4 vertices (the default) 23.99 / 25.20 / 0.339 /
        0.836; no refinement 24.87 / 25.41 / 0.184 / 0.575. With the fade and no front
        margin 24.20 / 25.38 / 0.336 / 0.821. Measured only: curly at ``preview`` 27.01 /
        27.29 / 0.222 / 0.746 with 0 passes, 26.16 / 26.15 / 0.179 / 0.643 with 3, no
        refinement 27.50 / 26.71 / 0.126 / 0.526; the held-aside ``curly-tight`` at
        ``full`` 27.45 / 28.44 / 0.335 / 0.830, 26.96 / 27.74 / 0.319 / 0.799, 27.73 /
        28.06 / 0.130 / 0.540.
    curl_hide_fade : int, default: 4
        Vertices along the strand over which the curl comes back beside a flattened one
        (no kink where it stops).
    curl_hide_pixels_per_metre : float, default: 2000
        Resolution of those views (0.5 mm pixels, strands 0.75 mm wide: issue 13's photos).
    photo_align : bool, default: True
        ``paper``: turn what the input views see along the photos' orientation
        (:mod:`hairstudio.stages.strands.photo_align`). Issue 13's nine cases at
        ``preview``, means without / with: orientation error 16.96 / 15.76 degrees in the
        input views, 17.48 / 16.66 held out; F1 at 2 mm 0.479 / 0.489, at 4 mm 0.823 /
        0.833; IoUs within 0.001.
    align_scale : float, default: 0.006
        Standard deviation of the Gaussian the photo's orientation is averaged over,
        metres. The Gabor angle of a single pixel is noisy (the curly case's back view:
        27.5 degrees from the truth's drawn orientation, averaged over 2 mm 19.6). At
        ``full`` 3 mm added 0.2 degrees of held-out error on short hair, 6 mm none; at
        ``preview`` 6 mm against 3: mean errors 15.76 / 16.66 against 15.81 / 16.76.
    align_stiffness : float, default: 1e-4
        Cost of moving a vertex, per square millimetre (a tether to the strands as grown:
        it holds a 16 cm strand's tip within about a centimetre; 1e-5 lost 0.016 held-out
        IoU on the curly case).
    align_outward_stiffness : float, default: 0.003
        Extra cost of moving along the direction away from the head, per square
        millimetre: between two input views a strand pushed out of the hair's layer
        leaves no view's silhouette, and the held-out views see it (short hair: held-out
        IoU 0.907 without the alignment, 0.886 with it and no such cost, 0.904 with it).
    align_bend : float, default: 0.01
        Cost of the displacement's second difference along the strand, per square
        millimetre (0.001 and 0.1 both did worse on the bun).
    align_depth_tolerance : float, default: 0.01
        A vertex counts as seen in a view where it lies at most this far behind the
        strands' front there, metres. Our strands' front layer is not the truth's (its
        gaps show other strands), so the second layer is turned too. Issue 13's nine
        cases at ``preview``, means for 3 / 6 / 10 / 20 mm: orientation error 15.73 /
        15.49 / 15.24 / 14.97 degrees in the input views, 16.66 / 16.52 / 16.32 / 16.05
        held out, F1 at 2 mm 0.490 / 0.494 / 0.499 / 0.508, input IoU 0.944 / 0.944 /
        0.942 / 0.940; three cases kept aside (curly-long, sample-wavy, straight) agreed,
        the input IoU falling by up to 0.003 at 10 mm and 0.009 at 20 mm.
    align_iterations : int, default: 2
        Linearised solves; visibility and the photo's samples are taken again each time
        (the strands' front is drawn once; the nine cases' mean errors, averaging the
        photo over 3 mm: 1 solve 16.01 / 16.86 degrees, 2 15.86 / 16.80, 4 15.80 /
        16.76; each costs about 0.25 s at ``preview``).
    align_min_cos : float, default: 0.5
        A segment more than 60 degrees off the photo's orientation is left alone there (the
        photo likely shows another strand).
    """

    enabled: bool = True
    smoothing_passes: int = 3
    head_margin: float = 0.0015
    method: str = "paper"
    max_normal_degrees: float = 25.0
    piece_length: float = 0.05
    min_pitch: float = 0.01
    max_pitch: float = 0.1
    min_radius: float = 0.0025
    max_radius: float = 0.01
    min_explained: float = 0.6
    fade_vertices: int = 3
    pull_level: float = 0.0
    photo_curls: bool = True
    curl_radii: tuple = (0.004, 0.006)
    curl_pitches: tuple = (0.03, 0.04, 0.05)
    curl_hands: tuple = (-1, 1)
    curl_phases: int = 12
    curl_phase_jump: float = 0.1
    curl_fade: float = 0.04
    curl_max_coherence: float = 0.62
    curl_coherence_scale: float = 0.004
    curl_min_gain: float = 0.0
    curl_depth_tolerance: float = 0.002
    curl_front_margin: float = 0.006
    curl_front_fade: float = 0.006
    curl_hide_passes: int = 3
    curl_hide_fade: int = 4
    curl_hide_pixels_per_metre: float = 2000.0
    photo_align: bool = True
    align_scale: float = 0.006
    align_stiffness: float = 1e-4
    align_outward_stiffness: float = 0.003
    align_bend: float = 0.01
    align_depth_tolerance: float = 0.01
    align_iterations: int = 2
    align_min_cos: float = 0.5


def smooth_strands(strands: Strands, passes: int, head, head_margin: float) -> Strands:
    """Smooth the interior vertices of every strand, roots and tips fixed.

    Each pass moves every interior vertex to ``(1/4, 1/2, 1/4)`` of itself and its
    neighbours (all from the pass's start), unless that would bring it within
    ``head_margin`` (metres) of the head.
    """
    points = strands.points.astype(np.float64)
    counts = strands.counts
    first = np.zeros(len(points), dtype=bool)
    last = np.zeros(len(points), dtype=bool)
    first[strands.offsets[:-1][counts > 0]] = True
    last[strands.offsets[1:][counts > 0] - 1] = True
    index = np.flatnonzero(~(first | last))
    distance = head.signed_distance_volume()
    values = distance.values if distance.values.dtype.kind == "f" else distance.values.astype(np.float32)
    _smooth_interior(points, index, np.ascontiguousarray(values)[..., None],
                     np.asarray(distance.origin, np.float64), float(distance.spacing),
                     int(passes), float(head_margin))
    return Strands(points.astype(np.float32), strands.offsets.copy())


@njit(cache=True, parallel=True)
def _smooth_interior(points, index, distance, origin, spacing, passes, margin):
    """:func:`smooth_strands`' passes in place on (M, 3) ``points`` (metres): ``index``
    the interior vertices, ``distance`` the head's (NX, NY, NZ, 1) signed distance."""
    smoothed = np.empty((len(index), 3))
    clearance = np.empty((len(index), 1))
    for _ in range(passes):
        for k in prange(len(index)):
            i = index[k]
            for a in range(3):
                smoothed[k, a] = 0.5 * points[i, a] + 0.25 * (points[i - 1, a] + points[i + 1, a])
            trilinear_into(distance, origin, spacing, 1.0, smoothed[k, 0], smoothed[k, 1],
                           smoothed[k, 2], clearance, k)
        for k in prange(len(index)):
            if clearance[k, 0] > margin:
                for a in range(3):
                    points[index[k], a] = smoothed[k, a]


def helix_detail(guides: Strands, normal_volume, params: RefineParams):
    """Piecewise-helix displacements of the guides' vertices.

    Parameters
    ----------
    guides : Strands
    normal_volume : Volume
        (NX, NY, NZ, 3) unit normals.
    params : RefineParams

    Returns
    -------
    displacement : (M, 3) float64, metres
        One per guide vertex (zero where no helix fits).
    stats : dict
        ``segments`` and ``pieces_fitted`` over all guides.
    """
    points, counts = padded(guides)
    normals = normal_volume.sample(guides.points.astype(np.float64))
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    column = np.arange(guides.n_points) - np.repeat(guides.offsets[:-1], guides.counts)
    normal_grid = np.zeros_like(points)
    normal_grid[guides.strand_index(), column] = normals
    segment = np.linalg.norm(np.diff(guides.points.astype(np.float64), axis=0), axis=1)
    step = float(np.median(segment)) if len(segment) else 0.0025
    piece = max(6, int(round(params.piece_length / max(step, 1e-6))))
    out = np.zeros_like(points)
    stats = np.zeros((len(guides), 2), dtype=np.int64)
    helix_detail_kernel(points, counts, normal_grid, math.cos(math.radians(params.max_normal_degrees)),
                        piece, pitch_grid(params.min_pitch, params.max_pitch), params.min_radius,
                        params.max_radius, params.min_explained, params.fade_vertices, out, stats)
    displacement = out[guides.strand_index(), column]
    return displacement, {"segments": int(stats[:, 0].sum()), "pieces_fitted": int(stats[:, 1].sum())}


def curl_from_photos(hair: SkinnedHair, capture, masks, cameras, head, params: RefineParams,
                     views: dict | None = None):
    """The guides and the fill curled as the photos show, and what the fit chose.

    ``views`` are the photos' orientations (``photo_orientation``;
    :func:`~hairstudio.stages.orientation.photo_orientation.view_orientations`), made here
    when not given.

    Returns
    -------
    guides, filled : Strands or None
        None where the hair does not curl.
    stats : dict
        ``curl_coherence``, and where the hair curls ``curl_gain``, ``curl_radius_mm``,
        ``curl_pitch_mm``, ``curl_hand``, ``curled_strands``, ``curl_flattened_share`` (of the
        vertices the curl reached, those :func:`fade_where_seen` left flat).
    """
    if views is None:
        views = view_orientations(capture, masks)
    coherence = orientation_coherence(views, masks, cameras, params.curl_coherence_scale)
    if coherence >= params.curl_max_coherence:
        return None, None, {"curl_coherence": round(coherence, 4)}
    strands = hair.strands
    fit = fit_curls(strands, views, cameras, head, params.curl_radii, params.curl_pitches,
                    params.curl_hands, params.curl_phases, params.curl_phase_jump,
                    params.curl_fade, params.curl_min_gain, params.curl_depth_tolerance)
    stats = {"curl_coherence": round(coherence, 4), "curl_gain": round(fit.gain, 4),
             "curl_radius_mm": round(fit.radius * 1000, 2),
             "curl_pitch_mm": round(fit.pitch * 1000, 2), "curl_hand": fit.hand,
             "curled_strands": int(fit.curled.sum())}
    # How deep each vertex lies in the hair, seen from all round it (the held-out views too).
    around = shell_cameras(strands, SHELL_PIXELS_PER_METRE)
    below = depth_below_front(strands, around, front_depths(strands, around, head))
    scale = np.clip((below - params.curl_front_margin) / max(params.curl_front_fade, 1e-9),
                    0.0, 1.0)
    displacement = curl_displacement(strands, fit, head, params.curl_fade)
    if params.curl_hide_passes > 0 and fit.curled.any():
        before = scale
        scale = fade_where_seen(strands, displacement, head, scale, params.curl_hide_passes,
                                params.curl_hide_fade, params.curl_hide_pixels_per_metre)
        # Of the vertices the curl reached, the share it left flat.
        reached = (before > 0) & fit.curled[strands.strand_index()]
        stats["curl_flattened_share"] = round(float(np.mean(scale[reached] == 0)), 4) if reached.any() else 0.0
    moved = off_head_from_roots(apply_curls(strands, fit, head, params.curl_fade, scale,
                                            displacement), strands, head, params.head_margin)
    guides, filled = split_hair(hair, Strands(moved.astype(np.float32), strands.offsets.copy()))
    return guides, filled, stats


def refine_hair(hair: SkinnedHair, field, head, params: RefineParams, capture=None, masks=None,
                cameras=None, views: dict | None = None):
    """Helix detail on the guides, carried to the fill, then curls from the photos and
    the alignment to them (a generator returning SkinnedHair; ``views`` as
    :func:`curl_from_photos` takes them)."""
    if field.normal is None:
        raise ValueError("the paper's refinement needs the normal volume (field method 'paper')")
    yield Progress(0.0, f"fitting piecewise helices to {len(hair.guides)} guides")
    displacement, stats = helix_detail(hair.guides, field.normal, params)
    moved = hair.guides.points.astype(np.float64) + displacement
    roots = hair.guides.offsets[:-1][hair.guides.counts > 0]
    moved = push_off_head(moved, head, params.head_margin)
    moved[roots] = hair.guides.points[roots]
    guides = Strands(moved.astype(np.float32), hair.guides.offsets.copy())
    stats["mean_detail_mm"] = round(float(np.linalg.norm(displacement, axis=1).mean() * 1000), 4)
    yield Progress(0.5, f"{stats['pieces_fitted']} helix pieces; skinning the fill again")
    filled = skin_strands(guides, hair.binding, head, params.head_margin, field.occupancy,
                          params.pull_level)
    refined = hair.with_guides(guides, filled, stats)
    photos = capture is not None and masks and cameras
    if photos and (params.photo_curls or params.photo_align) and views is None:
        views = view_orientations(capture, masks)
    if params.photo_curls and photos:
        yield Progress(0.7, "fitting curls to the photos' orientation")
        guides, filled, curl_stats = curl_from_photos(refined, capture, masks, cameras, head,
                                                      params, views)
        stats.update(curl_stats)
        if guides is not None:
            refined = hair.with_guides(guides, filled, stats)
    if params.photo_align and photos:
        yield Progress(0.85, "turning the strands the photos see along their orientation")
        points, align_stats = align_to_photos(
            refined.strands, views, cameras, head, params.align_scale, params.align_stiffness,
            params.align_outward_stiffness, params.align_bend, params.align_depth_tolerance,
            params.align_iterations, params.align_min_cos)
        points = off_head_from_roots(points, refined.strands, head, params.head_margin)
        stats.update(align_stats)
        guides, filled = split_hair(refined, Strands(points.astype(np.float32),
                                                     refined.strands.offsets.copy()))
        refined = hair.with_guides(guides, filled, stats)
    return refined


def off_head_from_roots(points: np.ndarray, strands: Strands, head, margin: float) -> np.ndarray:
    """(M, 3) float64 ``points`` (the vertices of ``strands`` moved) pushed ``margin``
    (metres) off the head, except the roots, which stay where ``strands`` has them."""
    moved = np.array(push_off_head(points, head, margin), dtype=np.float64)  # a copy
    roots = strands.offsets[:-1][strands.counts > 0]
    moved[roots] = strands.points[roots]
    return moved


def split_hair(hair: SkinnedHair, strands: Strands) -> tuple[Strands, Strands]:
    """``strands`` (as ``hair.strands``: the guides, then the fill) split into guides
    and fill."""
    split = len(hair.guides)
    offsets = strands.offsets
    guides = Strands(strands.points[:offsets[split]].copy(), offsets[:split + 1].copy())
    filled = Strands(strands.points[offsets[split]:].copy(), offsets[split:] - offsets[split])
    return guides, filled


class Refine(Stage):
    """Strand detail: piecewise helices (``paper``) or smoothing (``simple``)."""

    name, version = "refine", 10
    inputs = ("strands", "field", "head", "capture", "masks", "cameras", "photo_orientation")
    Params = RefineParams

    def run(self, inputs, params: RefineParams):
        if params.method not in FIELD_METHODS:
            raise ValueError(f"unknown strands method {params.method!r} (expected one of "
                             f"{', '.join(FIELD_METHODS)})")
        strands = inputs["strands"]
        if not params.enabled:
            return strands
        if isinstance(strands, SkinnedHair):
            if params.method != "paper":
                raise ValueError("the simple refinement smooths Strands, not skinned hair")
            hair = yield from refine_hair(strands, inputs["field"], inputs["head"], params,
                                          inputs.get("capture"), inputs.get("masks"),
                                          inputs.get("cameras"), inputs.get("photo_orientation"))
            return hair
        if params.method == "paper":
            raise ValueError("the paper's refinement needs skinned hair (grow method 'paper')")
        if params.smoothing_passes <= 0:
            return strands
        yield Progress(0.0, "smoothing strands")
        return smooth_strands(strands, params.smoothing_passes, inputs["head"], params.head_margin)
