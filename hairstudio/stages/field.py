"""``field``: a 3D direction field in the hair volume (paper Sec. 4.4, after Chai et al. 2013).

The hair volume is the inside of G_DEF outside the head. Its direction field minimises
the squared differences between neighbouring voxels plus weighted squared differences to
the constraints: the direction texture on the surface (weighted by confidence), and the
scalp's outward normal right above the scalp, so that strands leave the scalp and bend into
the surface's flow. The sparse system is solved by conjugate gradients from a
normalised-convolution start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.linalg import cg

from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume
from hairstudio.render import render_mesh_depth, voxelize_mesh
from hairstudio.stages.visual_hull import carve


@dataclass(frozen=True)
class FieldParams:
    """Parameters of ``field``.

    Attributes
    ----------
    spacing : float, default: 0.0025
        Voxel edge, metres.
    surface_weight : float, default: 1.0
        Weight of the direction-texture constraints (times their confidence).
    scalp_weight : float, default: 0.5
        Weight of the scalp-normal constraints.
    min_confidence : float, default: 0.05
        Texels below this confidence constrain nothing.
    solver_iterations : int, default: 300
        Conjugate-gradient iterations.
    grow_voxels : int, default: 2
        Voxels by which G_DEF's inside is grown before the masks carve the hair volume.
    """

    spacing: float = 0.0025
    surface_weight: float = 1.0
    scalp_weight: float = 0.5
    min_confidence: float = 0.05
    solver_iterations: int = 300
    grow_voxels: int = 2


@dataclass(eq=False)
class DirectionField:
    """The hair volume and its direction field on one grid.

    Parameters
    ----------
    direction : Volume
        (NX, NY, NZ, 3) float32 unit directions, root to tip (zero outside the domain).
    occupancy : Volume
        (NX, NY, NZ) float32, 1 in the hair volume.
    """

    direction: Volume
    occupancy: Volume


def _splat(volume_shape, index: np.ndarray, vectors: np.ndarray, weights: np.ndarray):
    """Weighted sums of vectors per voxel: ((NX, NY, NZ, 3), (NX, NY, NZ))."""
    flat = np.ravel_multi_index(index.T, volume_shape)
    size = int(np.prod(volume_shape))
    vector_sum = np.stack([np.bincount(flat, weights=weights * vectors[:, k], minlength=size)
                           for k in range(3)], axis=1).reshape(volume_shape + (3,))
    weight_sum = np.bincount(flat, weights=weights, minlength=size).reshape(volume_shape)
    return vector_sum, weight_sum


def _grid_laplacian(domain: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Graph Laplacian of the 6-neighbourhood restricted to ``domain`` voxels."""
    number = -np.ones(domain.shape, dtype=np.int64)
    cells = np.argwhere(domain)
    number[tuple(cells.T)] = np.arange(len(cells))
    rows, cols = [], []
    for axis in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[axis], b[axis] = slice(0, -1), slice(1, None)
        first, second = number[tuple(a)], number[tuple(b)]
        pair = (first >= 0) & (second >= 0)
        rows.append(first[pair])
        cols.append(second[pair])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    n = len(cells)
    adjacency = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adjacency = adjacency + adjacency.T
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return sparse.diags(degree) - adjacency, cells


def solve_direction_field(domain: np.ndarray, targets: np.ndarray, weights: np.ndarray,
                          iterations: int) -> np.ndarray:
    """Minimise smoothness + weighted fit to targets over the domain voxels.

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
    laplacian, cells = _grid_laplacian(domain)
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
    length = np.linalg.norm(result, axis=-1, keepdims=True)
    return np.where(length > 1e-9, result / np.maximum(length, 1e-9), 0.0).astype(np.float32)


def build_field(deformed, surface, directions, head, masks, cameras, params: FieldParams):
    """The direction field (a generator returning a DirectionField).

    The hair volume is the inside of G_DEF, outside the head, where every view allows hair
    (its mask, or hidden behind the head): the paper's mask constraint on strands (Sec. 4.5)
    holds for any strand that stays in this volume.
    """
    lower, upper = deformed.bounds()
    grid = Volume.around(lower, upper, params.spacing, margin=3)
    yield Progress(0.05, "voxelizing the hair volume")
    inside = voxelize_mesh(deformed, grid.origin, grid.spacing, grid.shape)
    # A voxel or two beyond G_DEF: thin hair lying on the head (a few millimetres at the
    # hairline) would otherwise fall between voxel centres; the masks bound it below.
    inside = ndimage.binary_dilation(inside, iterations=params.grow_voxels)
    grid_points = grid.grid_points()
    head_distance = head.signed_distance_volume().sample(grid_points, fill=1.0).reshape(grid.shape)
    hair = inside & (head_distance > 0)
    candidates = np.flatnonzero(hair)
    head_depths = {name: render_mesh_depth(head.mesh, cameras[name]) for name in masks}
    allowed = carve(grid_points[candidates], masks, cameras, head_depths)
    hair.reshape(-1)[candidates[~allowed]] = False
    domain = ndimage.binary_dilation(hair, iterations=2) & (head_distance > -params.spacing)

    yield Progress(0.2, "gathering constraints")
    texel_ok = surface.valid & (directions.confidence > params.min_confidence)
    texel_positions = surface.positions[texel_ok].astype(np.float64)
    texel_index = np.clip(np.rint(grid.to_index(texel_positions)).astype(np.int64), 0,
                          np.array(grid.shape) - 1)
    vector_sum, weight_sum = _splat(grid.shape, texel_index, directions.direction[texel_ok],
                                    params.surface_weight * directions.confidence[texel_ok])

    # Right above the scalp, the hair leaves along the scalp's normal.
    scalp_points, faces = head.scalp.sample_surface(max(2000, int(head.scalp.face_areas().sum()
                                                                  / params.spacing ** 2) * 2),
                                                    np.random.default_rng(0))
    scalp_normals = head.scalp.face_normals()[faces]
    lifted = scalp_points + 1.0 * params.spacing * scalp_normals
    scalp_index = np.clip(np.rint(grid.to_index(lifted)).astype(np.int64), 0, np.array(grid.shape) - 1)
    keep = domain[tuple(scalp_index.T)]
    scalp_sum, scalp_weight = _splat(grid.shape, scalp_index[keep], scalp_normals[keep],
                                     np.full(keep.sum(), params.scalp_weight))
    vector_sum += scalp_sum
    weight_sum += scalp_weight
    targets = vector_sum / np.maximum(weight_sum, 1e-12)[..., None]
    constrained = np.minimum(weight_sum, 4.0 * max(params.surface_weight, params.scalp_weight))
    constrained[~domain] = 0.0

    yield Progress(0.35, f"solving the direction field ({int(domain.sum())} voxels)")
    field = solve_direction_field(domain, targets, constrained, params.solver_iterations)
    occupancy = Volume(hair.astype(np.float32), grid.origin, grid.spacing)
    return DirectionField(Volume(field, grid.origin, grid.spacing), occupancy)


class Field(Stage):
    """3D direction field from the direction texture."""

    name, version = "field", 3
    inputs = ("deformed", "surface", "directions", "head", "masks", "cameras")
    Params = FieldParams

    def run(self, inputs, params: FieldParams):
        field = yield from build_field(inputs["deformed"], inputs["surface"], inputs["directions"],
                                       inputs["head"], inputs["masks"], inputs["cameras"], params)
        return field
