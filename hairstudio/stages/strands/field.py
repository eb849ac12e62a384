"""``field``: a 3D direction field in the hair volume (paper Sec. 4.4, after Chai et al. 2013).

The hair volume is the inside of G_DEF outside the head, carved by the masks. Its direction
field minimises the squared differences between neighbouring voxels plus weighted squared
differences to the constraints: the direction texture on the surface (weighted by
confidence), and the scalp's outward normal right above the scalp, so that strands leave the
scalp and bend into the surface's flow; the result is normalised.

Two methods. ``paper`` (the default) solves the least squares coarse to fine
(:mod:`hairstudio.stages.strands.laplace`) and also builds the *normal volume* the same way from G's
normals (and the head's next to it), which the detail refinement needs (Sec. 4.6).
``simple`` is the foundation's: conjugate gradients from a normalised-convolution start, no
normal volume.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage, sparse
from scipy.sparse.linalg import cg
from scipy.spatial import cKDTree

from hairstudio.core.parallel import in_parallel
from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume
from hairstudio.render import voxelize_mesh
from hairstudio.stages.inputs.projection import occluder_depth
from hairstudio.stages.strands.laplace import grid_laplacian, normalised, solve_smooth_field
from hairstudio.stages.shape.visual_hull import carve

#: The ``method`` values of :class:`FieldParams` (and of the strand stages after it).
FIELD_METHODS = ("paper", "simple")


@dataclass(frozen=True)
class FieldParams:
    """Parameters of ``field``.

    Attributes
    ----------
    method : str, default: "paper"
        ``paper``: coarse-to-fine solve plus the normal volume; ``simple``: the foundation's.
    spacing : float, default: 0.0025
        Voxel edge, metres.
    surface_weight : float, default: 1.0
        Weight of the direction-texture constraints (times their confidence).
    scalp_weight : float, default: 0.2
        Weight of the scalp-normal constraints. Heavier pushes the strands straight out of
        the scalp, away from where hair lies (0.5 -> 0.2 at 4 mm voxels: held-out F1 at
        4 mm 0.73 -> 0.78 on the short case); 0 leaves them flat on it.
    scalp_tilt_degrees : float, default: 75
        ``paper``: how far the scalp constraint's target leans from the scalp's normal
        toward the hair's flow there (the direction texture of the nearest hair surface,
        laid into the scalp's tangent plane): hair leaves the scalp at a slant and lies
        along the head.
        0: straight along the normal, which in hair lying a few millimetres thick on the
        head (a bun's) makes the whole layer point out of the scalp, and guides leave it
        within a few steps (issue 13, at ``preview``, with the guides' first step free to
        turn: on the bun 0 -> 75 degrees took input IoU from 0.73 to 0.91 and F1 at 4 mm
        from 0.55 to 0.65; 70, 75 and 80 gave mean input IoUs of 0.900, 0.904 and 0.903 on
        the four tuning cases shoulders, bun, curly and short). ``simple`` ignores it.
    min_confidence : float, default: 0.05
        Texels below this confidence constrain nothing.
    solver_iterations : int, default: 300
        Conjugate-gradient iterations (``paper``: per level finer than the coarsest).
    grow_voxels : int, default: 2
        Voxels by which G_DEF's inside is grown before the masks carve the hair volume.
    solver_levels : int, default: 3
        ``paper``: coarser grids the solve starts from.
    normal_weight : float, default: 1.0
        ``paper``: weight of each texel's normal in the normal volume.
    head_normal_weight : float, default: 0.5
        ``paper``: weight of the head's normal in the voxels next to it.
    solver_tolerance : float, default: 1e-4
        ``paper``: relative residual at which each level's iterations stop (on the sample
        at ``full`` the field is then within 0.03 degrees, mean, of the exact minimiser).
    """

    method: str = "paper"
    spacing: float = 0.0025
    surface_weight: float = 1.0
    scalp_weight: float = 0.2
    scalp_tilt_degrees: float = 75.0
    min_confidence: float = 0.05
    solver_iterations: int = 300
    grow_voxels: int = 2
    solver_levels: int = 3
    normal_weight: float = 1.0
    head_normal_weight: float = 0.5
    solver_tolerance: float = 1e-4


@dataclass(eq=False)
class DirectionField:
    """The hair volume and its direction field on one grid.

    Parameters
    ----------
    direction : Volume
        (NX, NY, NZ, 3) float32 unit directions, root to tip (zero outside the domain).
    occupancy : Volume
        (NX, NY, NZ) float32, 1 in the hair volume.
    normal : Volume or None
        (NX, NY, NZ, 3) float32 unit normals (the normal volume of Sec. 4.6: the directions
        in which detail is refined); None for the ``simple`` method.
    """

    direction: Volume
    occupancy: Volume
    normal: Volume | None = None


def _splat(volume_shape, index: np.ndarray, vectors: np.ndarray, weights: np.ndarray):
    """Weighted sums of vectors per voxel: ((NX, NY, NZ, 3), (NX, NY, NZ)).

    One serial pass in the points' order: the sums of ``np.bincount`` with
    ``weights * vectors[:, k]`` bit for bit (the products made in the inputs' dtype, as
    those weights were), without its four passes (millions of texels).
    """
    flat = np.ravel_multi_index(index.T, volume_shape)
    size = int(np.prod(volume_shape))
    weighted = np.asarray(weights)[:, None] * np.asarray(vectors)
    vector_sum = np.zeros((size, 3))
    weight_sum = np.zeros(size)
    _splat_sums(flat, np.ascontiguousarray(weighted, np.float64),
                np.ascontiguousarray(weights, np.float64), vector_sum, weight_sum)
    return vector_sum.reshape(volume_shape + (3,)), weight_sum.reshape(volume_shape)


@njit(cache=True)
def _splat_sums(flat, weighted, weights, vector_sum, weight_sum):
    for i in range(len(flat)):
        cell = flat[i]
        for k in range(3):
            vector_sum[cell, k] += weighted[i, k]
        weight_sum[cell] += weights[i]


def solve_direction_field(domain: np.ndarray, targets: np.ndarray, weights: np.ndarray,
                          iterations: int) -> np.ndarray:
    """Minimise smoothness + weighted fit to targets over the domain voxels (``simple``).

    Parameters
    ----------
    domain : (NX, NY, NZ) bool
    targets : (NX, NY, NZ, 3) float
        Weighted mean target direction per voxel.
    weights : (NX, NY, NZ) float
        Constraint weight per voxel (0: unconstrained).
    iterations : int

    Returns
    -------
    (NX, NY, NZ, 3) float32, unit where defined, zero outside ``domain``.
    """
    laplacian, cells = grid_laplacian(domain)
    cell_index = tuple(cells.T)
    w = weights[cell_index]
    system = (laplacian + sparse.diags(w + 1e-6)).tocsr()
    # Start from a normalised convolution of the constraints: CG then only polishes.
    smooth_w = ndimage.gaussian_filter(weights, 4.0)
    result = np.zeros(domain.shape + (3,), dtype=np.float32)
    for k in range(3):
        rhs = w * targets[cell_index + (k,)]
        start = ndimage.gaussian_filter(weights * targets[..., k], 4.0) / np.maximum(smooth_w, 1e-9)
        solution, _ = cg(system, rhs, x0=start[cell_index], maxiter=iterations, rtol=1e-6)
        result[cell_index + (k,)] = solution
    return normalised(result)


def hair_volume(deformed, head, masks, cameras, params: FieldParams):
    """The grid, the hair volume and the solver's domain.

    The hair volume is the inside of G_DEF (grown by ``grow_voxels``), outside the head,
    where every view allows hair (its mask, or hidden behind the head): the paper's mask
    constraint on strands (Sec. 4.5) holds for any strand that stays in it.

    Returns
    -------
    grid : Volume
        The empty grid (``params.spacing``, around G_DEF).
    hair : (NX, NY, NZ) bool
    domain : (NX, NY, NZ) bool
        The hair volume grown by two voxels (the field is defined a little beyond it, so
        that interpolation at its edge is sound), not deep inside the head.
    head_distance : (NX, NY, NZ) float64
        Signed distance to the head at the voxels, metres.
    """
    lower, upper = deformed.bounds()
    grid = Volume.around(lower, upper, params.spacing, margin=3)
    inside = voxelize_mesh(deformed, grid.origin, grid.spacing, grid.shape)
    # A voxel or two beyond G_DEF: thin hair lying on the head (a few millimetres at the
    # hairline) would otherwise fall between voxel centres; the masks bound it below.
    inside = ndimage.binary_dilation(inside, iterations=params.grow_voxels)
    grid_points = grid.grid_points()
    head_distance = head.signed_distance_volume().sample(grid_points, fill=1.0).reshape(grid.shape)
    hair = inside & (head_distance > 0)
    candidates = np.flatnonzero(hair)
    head_depths = {name: occluder_depth(head, cameras[name]) for name in masks}
    allowed = carve(grid_points[candidates], masks, cameras, head_depths)
    hair.reshape(-1)[candidates[~allowed]] = False
    domain = ndimage.binary_dilation(hair, iterations=2) & (head_distance > -params.spacing)
    return grid, hair, domain, head_distance


def scalp_targets(normals: np.ndarray, points: np.ndarray, grid, texel_sum: np.ndarray,
                  texel_weight: np.ndarray, tilt_degrees: float) -> np.ndarray:
    """The scalp constraint's unit targets: the normals leaned toward the hair's flow.

    Parameters
    ----------
    normals : (N, 3) float64
        The scalp's unit normals.
    points : (N, 3) float64
        The scalp points, metres.
    grid : Volume
        The field's grid.
    texel_sum, texel_weight : (NX, NY, NZ, 3), (NX, NY, NZ) float64
        The direction texture splatted onto the grid (weighted sums, and weights).
    tilt_degrees : float
        Each target leans this far from its normal toward the mean direction of the voxel
        holding texels nearest to its point, less that direction's normal part; a target
        whose flow runs along the normal stays the normal. 0: the normals.

    Returns
    -------
    (N, 3) float64
    """
    if tilt_degrees <= 0 or not len(points) or not (texel_weight > 0).any():
        return normals
    cells = np.argwhere(texel_weight > 0)
    flow = texel_sum[tuple(cells.T)] / texel_weight[tuple(cells.T)][:, None]
    _, nearest = cKDTree(grid.origin + grid.spacing * cells).query(points)
    flow = flow[nearest]
    tangent = flow - (flow * normals).sum(axis=1, keepdims=True) * normals
    length = np.linalg.norm(tangent, axis=1)
    ok = length > 0.1
    tilt = np.radians(min(float(tilt_degrees), 90.0))
    result = normals.copy()
    result[ok] = np.cos(tilt) * normals[ok] + np.sin(tilt) * tangent[ok] / length[ok, None]
    return result


def direction_constraints(grid, domain, surface, directions, head, params: FieldParams):
    """Targets and weights of the direction field.

    The direction texture on the surface (weighted by confidence), and right above the
    scalp the scalp's normal (the hair leaves the scalp along it), leaned toward the
    texture's flow by ``scalp_tilt_degrees`` (:func:`scalp_targets`).

    Returns
    -------
    targets : (NX, NY, NZ, 3) float64
    weights : (NX, NY, NZ) float64, zero outside ``domain``
    """
    texel_ok = surface.valid & (directions.confidence > params.min_confidence)
    texel_positions = surface.positions[texel_ok].astype(np.float64)
    texel_index = np.clip(np.rint(grid.to_index(texel_positions)).astype(np.int64), 0,
                          np.array(grid.shape) - 1)
    vector_sum, weight_sum = _splat(grid.shape, texel_index, directions.direction[texel_ok],
                                    params.surface_weight * directions.confidence[texel_ok])

    scalp_points, faces = head.scalp.sample_surface(max(2000, int(head.scalp.face_areas().sum()
                                                                  / params.spacing ** 2) * 2),
                                                    np.random.default_rng(0))
    scalp_normals = head.scalp.face_normals()[faces]
    lifted = scalp_points + 1.0 * params.spacing * scalp_normals
    scalp_index = np.clip(np.rint(grid.to_index(lifted)).astype(np.int64), 0, np.array(grid.shape) - 1)
    keep = domain[tuple(scalp_index.T)]
    tilt = params.scalp_tilt_degrees if params.method == "paper" else 0.0
    scalp_directions = scalp_targets(scalp_normals[keep], scalp_points[keep], grid, vector_sum,
                                     weight_sum, tilt)
    scalp_sum, scalp_weight = _splat(grid.shape, scalp_index[keep], scalp_directions,
                                     np.full(keep.sum(), params.scalp_weight))
    vector_sum += scalp_sum
    weight_sum += scalp_weight
    targets = vector_sum / np.maximum(weight_sum, 1e-12)[..., None]
    constrained = np.minimum(weight_sum, 4.0 * max(params.surface_weight, params.scalp_weight))
    constrained[~domain] = 0.0
    return targets, constrained


def normal_constraints(grid, domain, surface, head_distance, head, params: FieldParams):
    """Targets and weights of the normal volume: G's normals, and the head's next to it.

    Returns
    -------
    targets : (NX, NY, NZ, 3) float64
    weights : (NX, NY, NZ) float64, zero outside ``domain``
    """
    valid = surface.valid
    texel_index = np.clip(np.rint(grid.to_index(surface.positions[valid].astype(np.float64)))
                          .astype(np.int64), 0, np.array(grid.shape) - 1)
    vector_sum, weight_sum = _splat(grid.shape, texel_index, surface.normals[valid].astype(np.float64),
                                    np.full(len(texel_index), params.normal_weight))
    # Hair lying on the head is layered along it: next to the head the normal is the head's.
    near = domain & (head_distance < 1.5 * grid.spacing) & (weight_sum == 0)
    points = grid.origin + grid.spacing * np.argwhere(near)
    distance = head.signed_distance_volume()
    h = distance.spacing
    gradient = np.stack([distance.sample(points + h * e, fill=1.0) - distance.sample(points - h * e, fill=1.0)
                         for e in np.eye(3)], axis=1)
    vector_sum[near] += params.head_normal_weight * normalised(gradient)
    weight_sum[near] += params.head_normal_weight
    targets = vector_sum / np.maximum(weight_sum, 1e-12)[..., None]
    constrained = np.minimum(weight_sum, 4.0 * params.normal_weight)
    constrained[~domain] = 0.0
    return normalised(targets).astype(np.float64), constrained


def build_field(deformed, surface, directions, head, masks, cameras, params: FieldParams):
    """The direction field (a generator returning a DirectionField).

    ``method="simple"``: the foundation's field (conjugate gradients from a
    normalised-convolution start), no normal volume. ``method="paper"``: the same least
    squares solved coarse to fine (:func:`hairstudio.stages.strands.laplace.solve_smooth_field`),
    and the normal volume from G's normals the same way.
    """
    if params.method not in FIELD_METHODS:
        raise ValueError(f"unknown field method {params.method!r} (expected one of "
                         f"{', '.join(FIELD_METHODS)})")
    yield Progress(0.05, "voxelizing the hair volume")
    grid, hair, domain, head_distance = hair_volume(deformed, head, masks, cameras, params)
    occupancy = Volume(hair.astype(np.float32), grid.origin, grid.spacing)
    if params.method == "simple":
        yield Progress(0.2, "gathering constraints")
        targets, constrained = direction_constraints(grid, domain, surface, directions, head, params)
        yield Progress(0.35, f"solving the direction field ({int(domain.sum())} voxels)")
        field = solve_direction_field(domain, targets, constrained, params.solver_iterations)
        return DirectionField(Volume(field, grid.origin, grid.spacing), occupancy)

    def direction_field():
        targets, constrained = direction_constraints(grid, domain, surface, directions, head, params)
        return solve_smooth_field(domain, targets, constrained, params.solver_iterations,
                                  params.solver_levels, params.solver_tolerance)[0]

    def normal_volume():
        targets, weights = normal_constraints(grid, domain, surface, head_distance, head, params)
        return solve_smooth_field(domain, targets, weights, params.solver_iterations,
                                  params.solver_levels, params.solver_tolerance)[0]

    # The two solves are independent and mostly serial (sparse products, numpy): side by side.
    yield Progress(0.2, f"solving the direction field and the normal volume "
                        f"({int(domain.sum())} voxels)")
    field, normal = in_parallel([direction_field, normal_volume])
    return DirectionField(Volume(normalised(field), grid.origin, grid.spacing), occupancy,
                          Volume(normalised(normal), grid.origin, grid.spacing))


class Field(Stage):
    """3D direction field (and, for the paper's method, the normal volume)."""

    name, version = "field", 6
    inputs = ("deformed", "surface", "directions", "head", "masks", "cameras")
    Params = FieldParams

    def run(self, inputs, params: FieldParams):
        field = yield from build_field(inputs["deformed"], inputs["surface"], inputs["directions"],
                                       inputs["head"], inputs["masks"], inputs["cameras"], params)
        return field
