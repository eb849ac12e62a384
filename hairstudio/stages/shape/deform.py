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

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import igl
import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import render_mesh_depth, render_mesh_mask, voxelize_mesh
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.shape.contours import ContourWarp, contour_correspondences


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
    return render_mesh_mask(mesh, camera) | render_mesh_mask(head_mesh, camera)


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
        self._pending: dict[float, Future] = {}
        self._executor: ThreadPoolExecutor | None = None

    @staticmethod
    def _key(mu: float) -> float:
        return round(float(mu), 9)

    def _factor(self, key: float):
        return splu((self.base + key * self.identity).tocsc(), permc_spec="MMD_AT_PLUS_A",
                    diag_pivot_thresh=0.0, options={"SymmetricMode": True})

    def prefetch(self, mus) -> None:
        """Start factorising for these ``mu`` on a worker thread (SuperLU runs outside
        Python's lock), while the caller computes the right-hand sides."""
        for key in dict.fromkeys(self._key(mu) for mu in mus):
            if key not in self.factors and key not in self._pending:
                if self._executor is None:
                    self._executor = ThreadPoolExecutor(max_workers=1,
                                                        thread_name_prefix="hairstudio-factor")
                self._pending[key] = self._executor.submit(self._factor, key)

    def solve(self, mu: float, rhs: np.ndarray) -> np.ndarray:
        """(V,) float64 solution of ``(mu I + B) y = rhs``, ``mu > 0``."""
        key = self._key(mu)
        if key not in self.factors:
            pending = self._pending.pop(key, None)
            self.factors[key] = pending.result() if pending is not None else self._factor(key)
        return self.factors[key].solve(rhs)

    def close(self) -> None:
        """Drop the factorisations not yet asked for and end the worker."""
        for pending in self._pending.values():
            pending.cancel()
        self._pending.clear()
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None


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
        silhouette = render_mesh_mask(mesh, camera)
    elif silhouettes == "visible":
        silhouette = _nearer_than(mesh, camera, head_depth)
    elif silhouettes == "with-head":
        head_mask = np.isfinite(head_depth)
        silhouette = render_mesh_mask(mesh, camera) | head_mask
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
                         * volume.gradient_direction(moved[close], head.centre))
    bound = clearance + 2.0 * volume.spacing
    for _ in range(exact_rounds):
        near = np.flatnonzero(volume.sample(moved, fill=1.0) < bound)
        distance, closest = head.nearest_surface(moved[near], bound)
        close = distance < clearance - tolerance  # NaN (beyond the bound) is clear
        if not close.any():
            break
        near, distance, closest = near[close], distance[close], closest[close]
        offset = moved[near] - closest
        length = np.linalg.norm(offset, axis=1, keepdims=True)
        outward = np.where(length > 1e-9, np.sign(distance)[:, None] * offset / np.maximum(length, 1e-12),
                           volume.gradient_direction(moved[near], head.centre))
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
    head_depths = ({name: occluder_depth(head, cameras[name]) for name in masks}
                   if head is not None else {})
    silhouettes = params.silhouettes
    if silhouettes == "auto":
        silhouettes = "with-head" if head is not None and encloses(mesh, head.centre) else "visible"
    steps = params.iterations + (head is not None)
    current = mesh.vertices.copy()
    try:
        # The views' shifts, if every view finds its targets (as a view almost always
        # does): factorised while the first round's warps are fitted.
        expected = np.zeros((3, 3))
        for name in masks:
            expected += sum(np.outer(axis, axis) for axis in (cameras[name].right, cameras[name].up))
        solver.prefetch(np.linalg.eigvalsh(expected) + anchor)
        current = yield from _rounds(mesh, current, laplacian, rest_magnitude, solver, anchor,
                                     masks, cameras, params, head_depths, silhouettes, steps)
    finally:
        solver.close()
    if head is not None:
        yield Progress(params.iterations / steps, "pushing the hair out of the head")
        current = push_out_of_head(current, head, params.head_clearance)
    return TriangleMesh(current, mesh.faces)


def _rounds(mesh, current, laplacian, rest_magnitude, solver, anchor, masks, cameras, params,
            head_depths, silhouettes, steps):
    """The rounds of Eq. 2 (a generator returning the new vertices)."""
    weight = params.laplacian_weight
    for iteration in range(params.iterations):
        yield Progress(iteration / steps, f"deforming to the masks ({iteration + 1}/{params.iterations})")
        shape = TriangleMesh(current, mesh.faces)
        # Every vertex has a target in every view, so the data term's normal matrix is one
        # 3 x 3 matrix M = sum_i (r r^T + u u^T) for all vertices.
        data_matrix = np.zeros((3, 3))
        data_rhs = np.zeros_like(current)
        view_results = each_view_in_parallel(
            lambda name: view_targets(shape, masks[name], cameras[name], params,
                                      head_depths.get(name), silhouettes), list(masks))
        for name, (targets, _) in zip(masks, view_results):
            camera = cameras[name]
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
    return current


class Deform(Stage):
    """Mask-based deformation of G_MC -> G_DEF, kept off the head."""

    name, version = "deform", 3
    inputs = ("smoothed", "masks", "cameras", "head")
    Params = DeformParams

    def run(self, inputs, params: DeformParams):
        result = yield from deform_to_masks(inputs["smoothed"], inputs["masks"], inputs["cameras"],
                                            params, head=inputs["head"])
        return result
