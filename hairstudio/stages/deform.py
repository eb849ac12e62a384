"""``deform``: fit G_MC's silhouettes to the masks (paper Sec. 4.1.3, Eq. 2) -> G_DEF.

Each view ``i`` gets a thin-plate-spline warp ``W_i`` of its image plane that carries the
outer silhouette contour of the current mesh onto the outer contour of the input mask
(:func:`contour_correspondences`, :class:`ContourWarp`). Every vertex ``p_j`` then gets,
per view, the target ``W_i(p_j)`` (its projection warped, the 2D displacement lifted back
to the image plane through the vertex), and Eq. 2 is minimised::

    sum_j sum_i |P_di(p'_j - W_i(p_j))|^2 + lambda |L p'_j - delta_j L p'_j / |L p'_j||^2

``P_di`` keeps the two image-plane components of view ``i``, ``L`` is the cotangent
Laplacian and ``delta_j`` the magnitude of ``p_j``'s Laplacian coordinate in G_MC. The
unit direction of ``L p'_j`` is taken from the current iterate; a few rounds re-render the
silhouettes, refit the warps and solve again. The system matrix is the same in every
round and splits exactly into three V x V systems (see :func:`deform_to_masks`), whose
factorisations are reused.

Which silhouettes
    The masks show only the hair that is not hidden by the head: the front mask has a
    hole where the face is, strands behind the head are missing. The whole rendered mesh
    is not comparable with that: on the bundled sample the front mask's face hole runs
    out of the image at the neck, so the mask's *outer* contour follows the face and the
    hairline, which the mesh's (passing behind the head) does not. Two comparisons are,
    both on outer contours only:

    ``visible``
        the mesh's visible mask (:func:`visible_mesh_mask`: where it is in front of the
        head) with the mask, for a hair shell around the head (a visual hull). It also
        fits the hairline and the hair's edge along the face.
    ``with-head``
        both united with the head's mask (:func:`mesh_mask_with_head`), for a G_MC that
        encloses the head (``smooth`` with ``fill_head``): its visible mask covers the
        face, the mask does not, and no warp can make them agree. The hair-face boundary
        is then inside the outline and left to the interpolated warp (and to ``clip``).

    ``auto`` (the default) picks ``with-head`` when the mesh encloses the head's
    centre. Without a head the mesh's whole mask is compared with the mask.
Correspondences
    Arc-length resampling with the best cyclic shift (:func:`align_closed_contours`) is
    thrown off by real masks: wisps of hair, traversed out and back, make the sample's
    mask contours 18 to 35 % longer than G_MC's, and arc-length pairs end up 60 to 100 px
    apart on average (up to 190 px) where the silhouettes are a few pixels apart. The
    default pairs the arc-length samples in order around the contour by dynamic
    programming instead (:func:`match_closed_contours`), which skips thin wisps: 2 px
    apart on average there.
Several components
    A mask (or rendered mesh) with several pieces contributes only its largest outer
    contour (by enclosed area); smaller islands, such as a stray lock, get no
    correspondences and just follow the interpolated warp. Holes are never used.
Head
    After the solve, vertices inside the head or closer to it than ``head_clearance`` are
    pushed out along the gradient of its signed distance (:func:`push_out_of_head`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import igl
import numpy as np
from numba import njit
from scipy import ndimage, sparse
from scipy.interpolate import RBFInterpolator
from scipy.sparse.linalg import splu

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.stage import Progress, Stage
from hairstudio.head.distance import signed_distance as head_signed_distance
from hairstudio.render import render_mesh_depth, voxelize_mesh


@dataclass(frozen=True)
class DeformParams:
    """Parameters of ``deform``.

    Attributes
    ----------
    laplacian_weight : float, default: 1.0
        lambda of Eq. 2.
    iterations : int, default: 3
        Rounds of silhouette rendering, warp fitting and solving.
    contour_points : int, default: 200
        Correspondences per view.
    contour_sigma : float, default: 2.0
        Smoothing of the traced contours along their length before they are paired,
        pixels (see :func:`contour_correspondences`).
    correspondence : {"matched", "arc-length"}, default: "matched"
        How contour points are paired: :func:`match_closed_contours` or the plain
        :func:`align_closed_contours`.
    warp_smoothing : float, default: 0.01
        Smoothing of the thin-plate spline (:class:`ContourWarp`), in contour coordinates
        scaled to unit RMS radius; 0 interpolates the correspondences exactly, noisy
        contours want a little.
    head_clearance : float, default: 0.001
        Least distance from the head every vertex ends at, metres.
    silhouettes : {"auto", "visible", "with-head"}, default: "auto"
        What is compared with the masks when there is a head (see the module docstring):
        the mesh's visible mask with the mask, or the mesh's and the mask's union with
        the head's mask; ``auto`` takes ``with-head`` when the mesh encloses the head's
        centre (G_MC of ``smooth`` with ``fill_head``), else ``visible``.
    """

    laplacian_weight: float = 1.0
    iterations: int = 3
    contour_points: int = 200
    contour_sigma: float = 2.0
    correspondence: str = "matched"
    warp_smoothing: float = 0.01
    head_clearance: float = 0.001
    silhouettes: str = "auto"


# --- contours and their correspondences -------------------------------------------------

def outer_contour(mask: np.ndarray) -> np.ndarray:
    """The largest outer contour of a mask.

    Parameters
    ----------
    mask : (H, W) bool

    Returns
    -------
    (N, 2) float64
        ``(u, v)`` pixel centres of the boundary pixels in order around the largest
        component (by enclosed area); ``(0, 2)`` for an empty mask.
    """
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2))
    largest = max(contours, key=lambda contour: (cv2.contourArea(contour), len(contour)))
    return largest[:, 0, :].astype(np.float64)


def signed_area(contour: np.ndarray) -> float:
    """Shoelace area of a closed polygon, (N, 2) points; its sign gives the orientation."""
    u, v = contour[:, 0], contour[:, 1]
    return 0.5 * float(np.dot(u, np.roll(v, -1)) - np.dot(np.roll(u, -1), v))


def resample_closed_contour(contour: np.ndarray, count: int) -> np.ndarray:
    """Points evenly spaced by arc length around a closed contour.

    Parameters
    ----------
    contour : (N, 2) float
        Polygon vertices in order; the last joins the first.
    count : int

    Returns
    -------
    (count, 2) float64
        The first point is ``contour[0]``.
    """
    contour = np.asarray(contour, dtype=np.float64)
    closed = np.vstack([contour, contour[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    if arc[-1] <= 0.0:
        return np.repeat(contour[:1], count, axis=0)
    samples = np.arange(count) * (arc[-1] / count)
    return np.stack([np.interp(samples, arc, closed[:, 0]), np.interp(samples, arc, closed[:, 1])],
                    axis=1)


def align_closed_contours(source: np.ndarray, target: np.ndarray, count: int,
                          refinement: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Corresponding points of two closed contours.

    Both are resampled by arc length and given the same orientation; the target's start
    is the cyclic shift that minimises the summed squared distance between corresponding
    points, searched on a ``refinement`` times finer resampling of the target so that the
    shift is not quantised to whole samples.

    Parameters
    ----------
    source, target : (N, 2) and (M, 2) float
        Closed polygons (any start, any orientation).
    count : int
        Correspondences wanted.
    refinement : int, default: 8
        Shifts tried per source sample spacing.

    Returns
    -------
    source_points, target_points : (count, 2) float64
        ``source_points[k]`` corresponds to ``target_points[k]``.
    """
    if signed_area(source) < 0:
        source = source[::-1]
    if signed_area(target) < 0:
        target = target[::-1]
    source_points = resample_closed_contour(source, count)
    fine = resample_closed_contour(target, count * refinement)
    # sum_k |a_k - b_(s + r k)|^2 = sum |a|^2 + sum_k |b_(s + r k)|^2 - 2 corr(s); the source
    # zero-stuffed to the fine length turns corr into one circular cross-correlation.
    stuffed = np.zeros_like(fine)
    stuffed[::refinement] = source_points
    correlation = np.fft.irfft(np.conj(np.fft.rfft(stuffed, axis=0)) * np.fft.rfft(fine, axis=0),
                               n=len(fine), axis=0).sum(axis=1)
    # sum_k |b_(s + r k)|^2 depends on s mod r only.
    target_energy = (fine ** 2).sum(axis=1).reshape(count, refinement).sum(axis=0)
    cost = np.tile(target_energy, count) - 2.0 * correlation
    shift = int(np.argmin(cost))
    target_points = fine[(shift + refinement * np.arange(count)) % len(fine)]
    return source_points, target_points


@njit(cache=True)
def _monotone_assignment(source, target, max_step, step_weight):
    """Viterbi over target indices ``0 = j_0 <= j_1 <= ... < M`` (steps of at most
    ``max_step``, the closing step back to ``M`` included) minimising
    ``sum_k |source_k - target_(j_k)|^2 + step_weight * sum (j_(k+1) - j_k - M/K)^2``."""
    count, length = source.shape[0], target.shape[0]
    expected = length / count
    cost = np.full((count, length), np.inf)
    previous = np.zeros((count, length), np.int64)
    cost[0, 0] = (source[0, 0] - target[0, 0]) ** 2 + (source[0, 1] - target[0, 1]) ** 2
    for k in range(1, count):
        for j in range(length):
            best, best_from = np.inf, 0
            for step in range(min(max_step, j) + 1):
                value = cost[k - 1, j - step]
                if value < np.inf:
                    value += step_weight * (step - expected) ** 2
                    if value < best:
                        best, best_from = value, j - step
            if best < np.inf:
                cost[k, j] = best + (source[k, 0] - target[j, 0]) ** 2 + (source[k, 1] - target[j, 1]) ** 2
                previous[k, j] = best_from
    best, best_end = np.inf, length - 1
    for j in range(max(length - max_step, 0), length):
        value = cost[count - 1, j] + step_weight * (length - j - expected) ** 2
        if value < best:
            best, best_end = value, j
    assignment = np.empty(count, np.int64)
    assignment[count - 1] = best_end
    for k in range(count - 1, 0, -1):
        assignment[k - 1] = previous[k, assignment[k]]
    return assignment


def match_closed_contours(source: np.ndarray, target: np.ndarray, count: int,
                          refinement: int = 4, stretch_weight: float = 0.1,
                          max_stretch: float = 16.0) -> tuple[np.ndarray, np.ndarray]:
    """Order-preserving correspondences of two closed contours, robust to wisps.

    The source is resampled by arc length to ``count`` points, the target to
    ``refinement * count``; both get the same orientation. Each source point then takes a
    target point, in order around the contour, minimising the summed squared distances
    plus ``stretch_weight`` times the squared excess of each step's target arc length over
    its even share (pixels squared). Unlike pure arc-length correspondences (see
    :func:`align_closed_contours`), a thin protrusion of one contour (a wisp of hair,
    traversed out and back) does not shift all the correspondences around it: it is
    skipped, while bulges about as wide as they are high are followed (on a 60 px
    circle: 15 px high and 6 or 15 px wide skipped, 15 x 30 and 30 x 30 followed). The
    loop is anchored at the nearest pair of points of the two contours.

    Parameters
    ----------
    source, target : (N, 2) and (M, 2) float
        Closed polygons, pixels (any start, any orientation).
    count : int
    refinement : int, default: 4
        Target samples per source sample.
    stretch_weight : float, default: 0.1
        Weight of the squared arc-length excess of a step (dimensionless).
    max_stretch : float, default: 16
        Longest step, in even shares: a skipped wisp may take up to this many.

    Returns
    -------
    source_points, target_points : (count, 2) float64
    """
    if signed_area(source) < 0:
        source = source[::-1]
    if signed_area(target) < 0:
        target = target[::-1]
    source_points = resample_closed_contour(source, count)
    fine = resample_closed_contour(target, count * refinement)
    squared = ((source_points[:, None, :] - fine[None, :, :]) ** 2).sum(axis=2)
    anchor_source, anchor_target = np.unravel_index(int(np.argmin(squared)), squared.shape)
    source_points = np.roll(source_points, -anchor_source, axis=0)
    fine = np.roll(fine, -anchor_target, axis=0)
    spacing = float(np.linalg.norm(np.diff(np.vstack([fine, fine[:1]]), axis=0), axis=1).mean())
    assignment = _monotone_assignment(source_points, fine, int(np.ceil(max_stretch * refinement)),
                                      stretch_weight * spacing ** 2)
    return source_points, fine[assignment]


def smooth_closed_contour(contour: np.ndarray, sigma: float) -> np.ndarray:
    """(N, 2) float64 contour with its coordinates Gaussian-smoothed along it (``sigma`` in
    samples, about pixels for a traced contour); a copy when ``sigma`` is 0."""
    contour = np.asarray(contour, dtype=np.float64)
    if sigma <= 0 or len(contour) < 3:
        return contour.copy()
    return ndimage.gaussian_filter1d(contour, sigma, axis=0, mode="wrap")


def contour_correspondences(source_mask: np.ndarray, target_mask: np.ndarray, count: int,
                            method: str = "matched",
                            sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Corresponding points of the largest outer contours of two masks.

    Parameters
    ----------
    source_mask, target_mask : (H, W) bool
    count : int
    method : {"matched", "arc-length"}, default: "matched"
        :func:`match_closed_contours` or :func:`align_closed_contours`.
    sigma : float, default: 2.0
        Smoothing of both traced contours along their length, pixels
        (:func:`smooth_closed_contour`). Their pixel staircase would otherwise reach the
        warp: 0.05 px of noise on 200 points 1 px apart moves the inside of a thin-plate
        spline by pixels.

    Returns
    -------
    source_points, target_points : (count, 2) float64, pixels
        ``(0, 2)`` each when either mask is empty.
    """
    source, target = outer_contour(source_mask), outer_contour(target_mask)
    if len(source) == 0 or len(target) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    source, target = smooth_closed_contour(source, sigma), smooth_closed_contour(target, sigma)
    if method == "arc-length":
        return align_closed_contours(source, target, count)
    return match_closed_contours(source, target, count)


class ContourWarp:
    """A 2D thin-plate-spline warp of an image plane fitted to point correspondences.

    Parameters
    ----------
    source_points, target_points : (K, 2) float, pixels
        ``W(source_points[k]) ~ target_points[k]``.
    smoothing : float
        :class:`scipy.interpolate.RBFInterpolator` smoothing, applied in coordinates
        centred on the source points and scaled to unit RMS radius (so it does not
        depend on the image resolution).
    """

    def __init__(self, source_points, target_points, smoothing: float):
        source_points = np.asarray(source_points, dtype=np.float64)
        target_points = np.asarray(target_points, dtype=np.float64)
        self.centre = source_points.mean(axis=0)
        self.scale = max(float(np.sqrt(((source_points - self.centre) ** 2).sum(axis=1).mean())), 1e-9)
        self._displacement = RBFInterpolator((source_points - self.centre) / self.scale,
                                             target_points - source_points,
                                             kernel="thin_plate_spline", smoothing=smoothing)

    def displacement(self, pixels) -> np.ndarray:
        """(N, 2) float64 pixel offsets ``W(x) - x`` at (N, 2) pixels."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        return self._displacement((pixels - self.centre) / self.scale)

    def __call__(self, pixels) -> np.ndarray:
        """(N, 2) float64 warped pixels ``W(x)`` of (N, 2) pixels."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        return pixels + self.displacement(pixels)


# --- masks -------------------------------------------------------------------------------

def _nearer_than(mesh: TriangleMesh, camera, head_depth: np.ndarray | None) -> np.ndarray:
    depth = render_mesh_depth(mesh, camera)
    return np.isfinite(depth) if head_depth is None else depth < head_depth


def visible_mesh_mask(mesh: TriangleMesh, camera, head_mesh: TriangleMesh | None) -> np.ndarray:
    """Pixels where a mesh is seen in front of the head: what a hair mask shows of it.

    Parameters
    ----------
    mesh : TriangleMesh
    camera : Camera
    head_mesh : TriangleMesh or None
        The head; ``None`` gives the mesh's whole mask.

    Returns
    -------
    (H, W) bool
        Where the mesh is nearer than the head, or where there is no head.
    """
    head_depth = None if head_mesh is None else render_mesh_depth(head_mesh, camera)
    return _nearer_than(mesh, camera, head_depth)


def mesh_mask_with_head(mesh: TriangleMesh, camera, head_mesh: TriangleMesh) -> np.ndarray:
    """(H, W) bool pixels covered by the mesh or the head: what ``hair_mask | head_mask``
    is compared with when the mesh encloses the head (G_MC with ``fill_head``), whose
    visible mask covers the face."""
    return np.isfinite(render_mesh_depth(mesh, camera)) | np.isfinite(render_mesh_depth(head_mesh, camera))


def encloses(mesh: TriangleMesh, point) -> bool:
    """Whether a closed mesh encloses a point, (3,) metres (ray parity along +z)."""
    return bool(voxelize_mesh(mesh, np.asarray(point, dtype=np.float64), 1e-3, (1, 1, 1))[0, 0, 0])


# --- Eq. 2 ---------------------------------------------------------------------------------

def _laplacian(mesh: TriangleMesh) -> sparse.csr_matrix:
    laplacian = igl.cotmatrix(mesh.vertices, mesh.faces).tocsr()
    bad = ~np.isfinite(laplacian.data)
    if bad.any():  # degenerate triangles of marching cubes
        laplacian.data[bad] = 0.0
    # Clamp to keep a usable operator on sliver triangles.
    laplacian.data = np.clip(laplacian.data, -1e3, 1e3)
    return laplacian


class ShiftedSolver:
    """Solves ``(mu I + B) y = r`` for one sparse SPD ``B`` and a few values of ``mu``.

    One SuperLU factorisation per distinct ``mu`` (symmetric mode with a minimum-degree
    ordering of A + A^T: 1.1 s instead of COLAMD's 1.7 s for 29k vertices), kept: the
    matrix of Eq. 2 is the same in every round of the deformation.

    Parameters
    ----------
    base : (V, V) sparse, symmetric positive semi-definite
    """

    def __init__(self, base: sparse.spmatrix):
        self.base = base.tocsc()
        self.identity = sparse.identity(base.shape[0], format="csc")
        self.factors: dict[float, object] = {}

    def solve(self, mu: float, rhs: np.ndarray) -> np.ndarray:
        """(V,) float64 solution of ``(mu I + B) y = rhs``, ``mu > 0``."""
        key = round(float(mu), 9)
        if key not in self.factors:
            self.factors[key] = splu((self.base + key * self.identity).tocsc(),
                                     permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                     options={"SymmetricMode": True})
        return self.factors[key].solve(rhs)


def view_targets(mesh: TriangleMesh, hair_mask: np.ndarray, camera, params: DeformParams,
                 head_depth: np.ndarray | None = None, silhouettes: str = "visible"):
    """The warp ``W_i`` of one view and the world target ``W_i(p_j)`` of every vertex.

    Parameters
    ----------
    mesh : TriangleMesh
        The current mesh.
    hair_mask : (H, W) bool
    camera : Camera
    params : DeformParams
    head_depth : (H, W) float, optional
        The head's depth in this view (+inf off the head, metres). Without it the
        mesh's whole mask is compared with ``hair_mask``.
    silhouettes : {"visible", "with-head"}, default: "visible"
        With a head: compare the mesh's visible mask with ``hair_mask``, or both
        united with the head's mask (see the module docstring).

    Returns
    -------
    targets : (V, 3) float64 or None, metres
        Each vertex moved in the image plane by the warp's displacement at its
        projection; ``None`` when the mesh or the mask has no contour in this view.
    warp : ContourWarp or None
    """
    if head_depth is None:
        silhouette = np.isfinite(render_mesh_depth(mesh, camera))
    elif silhouettes == "visible":
        silhouette = _nearer_than(mesh, camera, head_depth)
    elif silhouettes == "with-head":
        head_mask = np.isfinite(head_depth)
        silhouette = np.isfinite(render_mesh_depth(mesh, camera)) | head_mask
        hair_mask = hair_mask | head_mask
    else:
        raise ValueError(f"unknown silhouettes {silhouettes!r} (expected 'visible' or 'with-head')")
    source_points, target_points = contour_correspondences(silhouette, hair_mask,
                                                           params.contour_points,
                                                           params.correspondence,
                                                           params.contour_sigma)
    if len(source_points) < 3:
        return None, None
    warp = ContourWarp(source_points, target_points, params.warp_smoothing)
    offsets = warp.displacement(camera.project(mesh.vertices))
    return mesh.vertices + camera.image_offsets_to_world(offsets), warp


def _gradient_direction(volume, points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(N, 3) unit gradient of a distance volume at points (central differences, one
    voxel); away from ``centre`` where the gradient vanishes (the head's medial axis)."""
    step = volume.spacing
    gradient = np.stack([volume.sample(points + step * axis, fill=1.0)
                         - volume.sample(points - step * axis, fill=1.0)
                         for axis in np.eye(3)], axis=1) / (2.0 * step)
    length = np.linalg.norm(gradient, axis=1, keepdims=True)
    away = points - centre
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
    return np.where(length > 0.1, gradient / np.maximum(length, 1e-12), away)


def push_out_of_head(vertices: np.ndarray, head, clearance: float, rounds: int = 4,
                     exact_rounds: int = 3) -> np.ndarray:
    """Move points inside the head, or nearer to it than ``clearance``, out to ``clearance``.

    First along the gradient of the head's signed-distance volume by the distance the
    volume says is missing (cheap, and reliable deep inside); then, since trilinear
    interpolation of a 2 mm grid is off by a few tenths of a millimetre near the nose or
    the ears, the points the volume puts within two voxels of the head are measured
    exactly (libigl) and put ``clearance`` off their closest surface point.

    Parameters
    ----------
    vertices : (V, 3) float, metres
    head : HeadModel
    clearance : float, metres
    rounds, exact_rounds : int, default: 4, 3
        Rounds of each kind, at most (each stops early once every point is clear).

    Returns
    -------
    (V, 3) float64
        A new array; points that were clear are unchanged.
    """
    volume = head.signed_distance_volume()
    moved = np.array(vertices, dtype=np.float64, copy=True)
    tolerance = 1e-3 * clearance  # rounds converge geometrically: stop a hair short
    for _ in range(rounds):
        distance = volume.sample(moved, fill=1.0)
        close = np.flatnonzero(distance < clearance - tolerance)
        if not len(close):
            break
        moved[close] += ((clearance - distance[close])[:, None]
                         * _gradient_direction(volume, moved[close], head.centre))
    bound = clearance + 2.0 * volume.spacing
    for _ in range(exact_rounds):
        near = np.flatnonzero(volume.sample(moved, fill=1.0) < bound)
        distance, closest = head_signed_distance(head.mesh, moved[near], bound)
        close = distance < clearance - tolerance  # NaN (beyond the bound) is clear
        if not close.any():
            break
        near, distance, closest = near[close], distance[close], closest[close]
        offset = moved[near] - closest
        length = np.linalg.norm(offset, axis=1, keepdims=True)
        outward = np.where(length > 1e-9, np.sign(distance)[:, None] * offset / np.maximum(length, 1e-12),
                           _gradient_direction(volume, moved[near], head.centre))
        moved[near] = closest + clearance * outward
    return moved


def deform_to_masks(mesh: TriangleMesh, masks: dict, cameras: dict, params: DeformParams,
                    head=None):
    """Minimise Eq. 2 (see the module docstring); a generator that returns G_DEF.

    Parameters
    ----------
    mesh : TriangleMesh
        G_MC, closed.
    masks : dict of str to (H, W) bool
        Hair mask per view (what the photo shows of the hair).
    cameras : dict of str to Camera
    params : DeformParams
    head : HeadModel, optional
        When given, silhouettes account for it (``params.silhouettes``) and no vertex is
        left within ``params.head_clearance`` of it; without it, the mesh's whole masks
        are compared with the masks and nothing is pushed.

    Yields
    ------
    Progress

    Returns
    -------
    TriangleMesh
        New vertices, the same faces.
    """
    laplacian = _laplacian(mesh)
    rest_magnitude = np.linalg.norm(laplacian @ mesh.vertices, axis=1)
    weight = params.laplacian_weight
    solver = ShiftedSolver(weight * (laplacian.T @ laplacian))
    anchor = 1e-3  # a weak pull to the current positions: no null space if views are missing
    head_depths = ({name: render_mesh_depth(head.mesh, cameras[name]) for name in masks}
                   if head is not None else {})
    silhouettes = params.silhouettes
    if silhouettes == "auto":
        silhouettes = "with-head" if head is not None and encloses(mesh, head.centre) else "visible"
    steps = params.iterations + (head is not None)
    current = mesh.vertices.copy()
    for iteration in range(params.iterations):
        yield Progress(iteration / steps, f"deforming to the masks ({iteration + 1}/{params.iterations})")
        shape = TriangleMesh(current, mesh.faces)
        # Every vertex has a target in every view, so the data term's normal matrix is one
        # 3 x 3 matrix M = sum_i (r r^T + u u^T) for all vertices.
        data_matrix = np.zeros((3, 3))
        data_rhs = np.zeros_like(current)
        for name, hair_mask in masks.items():
            camera = cameras[name]
            targets, _ = view_targets(shape, hair_mask, camera, params, head_depths.get(name),
                                      silhouettes)
            if targets is None:
                continue
            for axis in (camera.right, camera.up):
                data_matrix += np.outer(axis, axis)
                data_rhs += np.outer(targets @ axis, axis)
        if not data_matrix.any():
            break
        # The magnitude of each Laplacian coordinate is kept, its direction follows the shape.
        delta = laplacian @ current
        length = np.linalg.norm(delta, axis=1, keepdims=True)
        direction = np.where(length > 1e-12, delta / np.maximum(length, 1e-12), 0.0)
        rhs = data_rhs + weight * (laplacian.T @ (direction * rest_magnitude[:, None])) + anchor * current
        # Normal equations P M + lambda L^T L P + anchor P = rhs (P: V x 3). With
        # M = Q diag(mu) Q^T they split exactly into three V x V systems in the basis Q, for
        # any view directions (x, y, z themselves for the four standard views).
        mu, basis = np.linalg.eigh(data_matrix)
        rotated = rhs @ basis
        solved = np.stack([solver.solve(mu[k] + anchor, rotated[:, k]) for k in range(3)],
                          axis=1) @ basis.T
        if not np.isfinite(solved).all():
            break
        current = solved
    if head is not None:
        yield Progress(params.iterations / steps, "pushing the hair out of the head")
        current = push_out_of_head(current, head, params.head_clearance)
    return TriangleMesh(current, mesh.faces)


class Deform(Stage):
    """Mask-based deformation of G_MC -> G_DEF, kept off the head."""

    name, version = "deform", 3
    inputs = ("smoothed", "masks", "cameras", "head")
    Params = DeformParams

    def run(self, inputs, params: DeformParams):
        result = yield from deform_to_masks(inputs["smoothed"], inputs["masks"], inputs["cameras"],
                                            params, head=inputs["head"])
        return result
