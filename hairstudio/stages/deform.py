"""``deform``: fit G_MC's silhouettes to the masks (paper Sec. 4.1.3, Eq. 2) -> G_DEF.

This foundation version snaps each view's silhouette vertices to the nearest point of the
input mask's contour (the thin-plate-spline warp of the paper arrives with issue 3), then
minimises Eq. 2: the in-image-plane distance of each constrained vertex to its target,
plus lambda times the cotangent-Laplacian term that keeps the magnitude of each vertex's
Laplacian coordinate.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import igl
import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.linalg import splu

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import render_mesh_mask


@dataclass(frozen=True)
class DeformParams:
    """Parameters of ``deform``.

    Attributes
    ----------
    laplacian_weight : float, default: 1.0
        lambda of Eq. 2.
    iterations : int, default: 2
        Silhouette matching and solving rounds.
    max_snap_pixels : float, default: 25
        Silhouette vertices farther than this from the mask contour keep no target.
    grazing_cosine : float, default: 0.35
        A vertex is on a view's silhouette when |normal . direction| is below this.
    """

    laplacian_weight: float = 1.0
    iterations: int = 2
    max_snap_pixels: float = 25.0
    grazing_cosine: float = 0.35


def contour_targets(mesh: TriangleMesh, normals: np.ndarray, hair_mask: np.ndarray, camera,
                    max_snap_pixels: float, grazing_cosine: float):
    """Pixel targets of the silhouette vertices of one view.

    Returns
    -------
    vertex_index : (K,) int64
    target_pixels : (K, 2) float64
        Where each silhouette vertex should project.
    """
    rendered = render_mesh_mask(mesh, camera)
    rendered_edge = rendered & ~ndimage.binary_erosion(rendered)
    near_edge = ndimage.binary_dilation(rendered_edge, iterations=2)
    mask_u8 = hair_mask.astype(np.uint8)
    mask_contour = (mask_u8 - cv2.erode(mask_u8, np.ones((3, 3), np.uint8))).astype(bool)
    if not mask_contour.any():
        return np.zeros(0, np.int64), np.zeros((0, 2))
    # Each silhouette vertex moves by the offset from its nearest point of the rendered
    # silhouette to that point's nearest point of the mask's contour: a shape that already
    # fits does not move.
    distance, (rows, cols) = ndimage.distance_transform_edt(~mask_contour, return_indices=True)
    _, (edge_rows, edge_cols) = ndimage.distance_transform_edt(~rendered_edge, return_indices=True)
    pixels = camera.project(mesh.vertices)
    u = np.clip(np.rint(pixels[:, 0]).astype(np.int64), 0, camera.width - 1)
    v = np.clip(np.rint(pixels[:, 1]).astype(np.int64), 0, camera.height - 1)
    grazing = np.abs(normals @ camera.direction) < grazing_cosine
    candidate = grazing & near_edge[v, u]
    index = np.flatnonzero(candidate)
    edge_v, edge_u = edge_rows[v[index], u[index]], edge_cols[v[index], u[index]]
    keep = distance[edge_v, edge_u] <= max_snap_pixels
    index, edge_v, edge_u = index[keep], edge_v[keep], edge_u[keep]
    offset = np.stack([cols[edge_v, edge_u] - edge_u, rows[edge_v, edge_u] - edge_v], axis=1)
    targets = pixels[index] + offset
    return index, targets


def _laplacian(mesh: TriangleMesh) -> sparse.csr_matrix:
    laplacian = igl.cotmatrix(mesh.vertices, mesh.faces).tocsr()
    bad = ~np.isfinite(laplacian.data)
    if bad.any():  # degenerate triangles of marching cubes
        laplacian.data[bad] = 0.0
    # Clamp to keep a usable operator on sliver triangles.
    laplacian.data = np.clip(laplacian.data, -1e3, 1e3)
    return laplacian


def solve_by_components(lhs: sparse.csr_matrix, rhs: np.ndarray, start: np.ndarray,
                        sweeps: int = 3) -> np.ndarray:
    """Solve the interleaved (x, y, z per vertex) system by block Gauss-Seidel over x, y, z.

    The Laplacian term never couples coordinates; only constraints along oblique image axes
    do, weakly. Three V x V factorisations are far cheaper than one of 3V x 3V (5.7 s
    -> 3 x 1.1 s for 29k vertices), and exact in one sweep for axis-aligned views.

    Parameters
    ----------
    lhs : (3V, 3V) sparse, symmetric positive definite
    rhs : (3V,) float64
    start : (V, 3) float64
        Initial guess.

    Returns
    -------
    (V, 3) float64
    """
    blocks = [[lhs[a::3, b::3].tocsc() for b in range(3)] for a in range(3)]
    coupled = any(blocks[a][b].count_nonzero() for a in range(3) for b in range(3) if a != b)
    # Symmetric mode with a minimum-degree ordering of A + A^T: 1.1 s instead of COLAMD's 1.7 s.
    factors = [splu(blocks[k][k], permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True}) for k in range(3)]
    solution = start.copy()
    for _ in range(sweeps if coupled else 1):
        for k in range(3):
            residual = rhs[k::3].copy()
            for j in range(3):
                if j != k:
                    residual -= blocks[k][j] @ solution[:, j]
            solution[:, k] = factors[k].solve(residual)
    return solution


def deform_to_masks(mesh: TriangleMesh, masks: dict, cameras: dict, params: DeformParams):
    """Minimise Eq. 2 (see the module docstring); a generator that returns the new mesh."""
    laplacian = _laplacian(mesh)
    rest_delta = laplacian @ mesh.vertices
    rest_magnitude = np.linalg.norm(rest_delta, axis=1)
    n = mesh.n_vertices
    kron_laplacian = sparse.kron(laplacian, sparse.identity(3), format="csr")
    current = mesh
    for iteration in range(params.iterations):
        yield Progress(iteration / params.iterations, f"deforming to the masks ({iteration + 1})")
        normals = current.vertex_normals()
        rows, cols, values, rhs = [], [], [], []
        row = 0
        for name, hair_mask in masks.items():
            camera = cameras[name]
            index, target_pixels = contour_targets(current, normals, hair_mask, camera,
                                                   params.max_snap_pixels, params.grazing_cosine)
            if not len(index):
                continue
            # Eq. 2's P_d(p - W(p)): only the image-plane components are constrained.
            target_world = current.vertices[index] + camera.image_offsets_to_world(
                target_pixels - camera.project(current.vertices[index]))
            for axis in (camera.right, camera.up):
                for k in range(3):
                    rows.append(row + np.arange(len(index)))
                    cols.append(3 * index + k)
                    values.append(np.full(len(index), axis[k]))
                rhs.append(target_world @ axis)
                row += len(index)
        if row == 0:
            break
        data = sparse.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(row, 3 * n))
        # The magnitude of each Laplacian coordinate is kept, its direction follows the shape.
        delta = laplacian @ current.vertices
        length = np.linalg.norm(delta, axis=1, keepdims=True)
        target_delta = np.where(length > 1e-12, delta / np.maximum(length, 1e-12), 0.0) * rest_magnitude[:, None]
        anchor = 1e-3  # a weak pull to the current positions removes the translation null space
        lhs = (data.T @ data + params.laplacian_weight * (kron_laplacian.T @ kron_laplacian)
               + anchor * sparse.identity(3 * n))
        rhs_vector = (data.T @ np.concatenate(rhs)
                      + params.laplacian_weight * (kron_laplacian.T @ target_delta.reshape(-1))
                      + anchor * current.vertices.reshape(-1))
        solved = solve_by_components(lhs.tocsr(), rhs_vector, current.vertices)
        if not np.isfinite(solved).all():
            break
        current = TriangleMesh(solved, current.faces)
    return current


class Deform(Stage):
    """Mask-based deformation of G_MC -> G_DEF."""

    name, version = "deform", 2
    inputs = ("smoothed", "masks", "cameras")
    Params = DeformParams

    def run(self, inputs, params: DeformParams):
        result = yield from deform_to_masks(inputs["smoothed"], inputs["masks"], inputs["cameras"], params)
        return result
