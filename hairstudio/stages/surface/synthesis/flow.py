"""A smooth hair-flow line field on G that turns the patches' tangent frames.

The paper's frame at a point is ``t = normalize(n x y)``, ``b = n x t`` (Sec. 4.3.1), so a
patch's rotation is measured from the "down the slope" axis ``b``. PatchMatch turns a source
patch by at most ``pi/15`` from that frame, so a synthesised patch keeps the orientation of
its strands relative to ``b`` that the source had: where the hair does not run down the
slope (on the crown, where the frontal photos' strands run along ``b`` but the hair runs
sideways or forwards), the synthesis can only fill in strands that run down the slope,
whatever the photos see there. The paper notes that smoother tangent fields (Fisher et al.
2007) can replace ``n x y``; this module designs one from the photos: each photo's
strand orientation (structure tensor of the image) lifted onto the tangent planes of the
vertices it sees, weighted by its coherence and by how squarely the photo faces the
vertex, diffused over the mesh (a screened Laplacian of the 3D orientation tensors) and
pulled weakly towards the paper's ``b`` where no photo sees the surface. The frames are the
paper's, turned in their tangent plane so that ``b`` follows that flow (by at most 90
degrees: where the flow runs exactly across the slope the frame may flip by 180 degrees,
which leaves a strand's orientation unchanged).
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np
from scipy import sparse
from scipy.sparse.linalg import factorized

from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.pipeline import drain
from hairstudio.stages.surface.synthesis.frames import tangent_frames

#: Indices of the six distinct entries of a symmetric 3x3 tensor.
_ROWS = np.array([0, 0, 0, 1, 1, 2])
_COLS = np.array([0, 1, 2, 1, 2, 2])


def image_orientation(image: np.ndarray, sigma: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Strand orientation per pixel from the image's structure tensor.

    Parameters
    ----------
    image : (H, W, 3) uint8 or float
    sigma : float, pixels
        Gaussian window of the tensor.

    Returns
    -------
    direction : (H, W, 2) float32
        Unit ``(du, dv)`` along the strands (across the strongest gradient), sign arbitrary.
    coherence : (H, W) float32
        ``((l1 - l2) / (l1 + l2)) ** 2`` of the tensor's eigenvalues, in [0, 1].
    """
    grey = np.asarray(image, dtype=np.float32).mean(axis=2)
    grey = cv2.GaussianBlur(grey, (0, 0), 0.8)
    gu = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gv = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    juu = cv2.GaussianBlur(gu * gu, (0, 0), sigma)
    juv = cv2.GaussianBlur(gu * gv, (0, 0), sigma)
    jvv = cv2.GaussianBlur(gv * gv, (0, 0), sigma)
    # The gradient's angle is 0.5 atan2(2 juv, juu - jvv); the strands run across it.
    across = 0.5 * np.arctan2(2.0 * juv, juu - jvv) + 0.5 * np.pi
    spread = np.sqrt((juu - jvv) ** 2 + 4.0 * juv ** 2)
    coherence = (spread / np.maximum(juu + jvv, 1e-6)) ** 2
    direction = np.stack([np.cos(across), np.sin(across)], axis=-1).astype(np.float32)
    return direction, coherence.astype(np.float32)


def _orientation_in_mask(image: np.ndarray, hair_mask: np.ndarray, sigma: float):
    """:func:`image_orientation` over the mask's bounding box (coherence 0 elsewhere)."""
    height, width = hair_mask.shape
    direction = np.zeros((height, width, 2), np.float32)
    coherence = np.zeros((height, width), np.float32)
    rows, cols = np.nonzero(hair_mask)
    if len(rows) == 0:
        return direction, coherence
    margin = int(np.ceil(3 * sigma)) + 2
    top, bottom = max(0, rows.min() - margin), min(height, rows.max() + margin + 1)
    left, right = max(0, cols.min() - margin), min(width, cols.max() + margin + 1)
    box = (slice(top, bottom), slice(left, right))
    direction[box], coherence[box] = image_orientation(np.asarray(image)[box], sigma)
    return direction, coherence


@numba.njit(cache=True, parallel=True)
def _observed_tensors(vertices, frames, P, view_direction, front_depth, hair_mask, direction,
                      coherence, depth_tolerance, min_facing, tensor, weight):
    """Add one photo's lifted strand orientations to the vertices' tensors and weights."""
    height, width = hair_mask.shape
    for j in numba.prange(vertices.shape[0]):
        x, y, z = vertices[j, 0], vertices[j, 1], vertices[j, 2]
        facing = -(frames[j, 2, 0] * view_direction[0] + frames[j, 2, 1] * view_direction[1]
                   + frames[j, 2, 2] * view_direction[2])
        if facing < min_facing:
            continue
        u = P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3]
        v = P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3]
        iu = int(np.floor(u + 0.5))
        iv = int(np.floor(v + 0.5))
        if not (0 <= iu < width and 0 <= iv < height) or not hair_mask[iv, iu]:
            continue
        depth = view_direction[0] * x + view_direction[1] * y + view_direction[2] * z
        if depth > front_depth[iv, iu] + depth_tolerance:
            continue
        # The tangent vector c_t t + c_b b whose image is the strand direction (du, dv).
        m00 = P[0, 0] * frames[j, 0, 0] + P[0, 1] * frames[j, 0, 1] + P[0, 2] * frames[j, 0, 2]
        m10 = P[1, 0] * frames[j, 0, 0] + P[1, 1] * frames[j, 0, 1] + P[1, 2] * frames[j, 0, 2]
        m01 = P[0, 0] * frames[j, 1, 0] + P[0, 1] * frames[j, 1, 1] + P[0, 2] * frames[j, 1, 2]
        m11 = P[1, 0] * frames[j, 1, 0] + P[1, 1] * frames[j, 1, 1] + P[1, 2] * frames[j, 1, 2]
        det = m00 * m11 - m01 * m10
        if abs(det) < 1e-12:
            continue
        du = direction[iv, iu, 0]
        dv = direction[iv, iu, 1]
        ct = (m11 * du - m01 * dv) / det
        cb = (-m10 * du + m00 * dv) / det
        norm = np.sqrt(ct * ct + cb * cb)
        if norm < 1e-12:
            continue
        ct /= norm
        cb /= norm
        w = coherence[iv, iu] * facing
        d0 = ct * frames[j, 0, 0] + cb * frames[j, 1, 0]
        d1 = ct * frames[j, 0, 1] + cb * frames[j, 1, 1]
        d2 = ct * frames[j, 0, 2] + cb * frames[j, 1, 2]
        tensor[j, 0] += w * d0 * d0
        tensor[j, 1] += w * d0 * d1
        tensor[j, 2] += w * d0 * d2
        tensor[j, 3] += w * d1 * d1
        tensor[j, 4] += w * d1 * d2
        tensor[j, 5] += w * d2 * d2
        weight[j] += w


def flow_tensors(*args, **kwargs) -> np.ndarray:
    """:func:`flow_tensor_steps` run to its end."""
    return drain(flow_tensor_steps(*args, **kwargs))


def flow_tensor_steps(vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, capture,
                      masks: dict, cameras: dict, geometry: dict, smoothness: float = 4.0,
                      prior_weight: float = 0.05, depth_tolerance: float = 0.003,
                      min_facing: float = 0.1, sigma: float = 3.0):
    """The hair-flow line field over a mesh's vertices, as 3D orientation tensors.

    A generator: yields (nothing) after each photo and after the solve's factorisation,
    returns the tensors.

    Minimises ``sum_j (w_j + mu) |X_j - Y_j|^2 + lambda sum_(j,k) |X_j - X_k|^2`` over the
    edges, ``Y_j`` the mean of the photos' lifted orientations ``d d^T`` (weight ``w_j``:
    coherence x facing, summed over the photos that see the vertex) and of the paper's
    ``b b^T`` (weight ``mu``).

    Parameters
    ----------
    vertices : (V, 3) float, metres
    normals : (V, 3) float
        Unit outward normals.
    faces : (F, 3) int
    capture : Capture
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    geometry : dict of str to ViewGeometry
        Depth of G and of the head per view (:func:`~.sources.view_geometry`).
    smoothness : float, default: 4
        ``lambda``, per edge of the mesh.
    prior_weight : float, default: 0.05
        ``mu``: weight of the paper's down-the-slope axis.
    depth_tolerance : float, metres
    min_facing : float
        Least ``normal . (-view direction)`` of a photo that counts.
    sigma : float, pixels
        Window of the images' structure tensors.

    Returns
    -------
    (V, 6) float64
        ``xx, xy, xz, yy, yz, zz`` of each vertex's tensor.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    frames = np.ascontiguousarray(tangent_frames(normals))
    count = len(vertices)
    observed = np.zeros((count, 6))
    weight = np.zeros(count)
    # The photos' orientations side by side (OpenCV and numpy release Python's lock); the
    # tensors are then summed in the views' order, as before.
    oriented = each_view_in_parallel(
        lambda name: _orientation_in_mask(capture.view(name).image, masks[name], sigma),
        list(masks))
    for name, (direction, coherence) in zip(masks, oriented):
        camera, seen = cameras[name], geometry[name]
        front = np.minimum(seen.depth, seen.head_depth).astype(np.float64)
        _observed_tensors(vertices, frames, camera.P, camera.direction, front,
                          np.ascontiguousarray(masks[name]), direction, coherence,
                          depth_tolerance, min_facing, observed, weight)
        yield
    down = frames[:, 1]
    prior = down[:, _ROWS] * down[:, _COLS]
    rhs = observed + prior_weight * prior
    diagonal = weight + prior_weight
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    adjacency = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])),
                                  shape=(count, count)).tocsr()
    adjacency = ((adjacency + adjacency.T) > 0).astype(np.float64)
    laplacian = sparse.diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency
    solve = factorized((sparse.diags(diagonal) + smoothness * laplacian).tocsc())
    yield
    return np.stack([solve(rhs[:, c]) for c in range(rhs.shape[1])], axis=1)


def turned_frames(normals: np.ndarray, tensors: np.ndarray) -> np.ndarray:
    """The paper's tangent frames turned in their tangent planes so ``b`` follows a flow.

    Parameters
    ----------
    normals : (..., 3) float
        Unit normals.
    tensors : (..., 6) float
        Flow tensors (``xx, xy, xz, yy, yz, zz``), e.g. from :func:`flow_tensors`.

    Returns
    -------
    (..., 3, 3) float64
        ``(tangent, bitangent, normal)``, right-handed; ``bitangent`` is the tensor's main
        direction in the tangent plane, on the side of the paper's ``b`` (turned by at most
        90 degrees), and the paper's frame where the tensor has no direction there.
    """
    frames = tangent_frames(normals)
    tensors = np.asarray(tensors, dtype=np.float64)
    full = np.empty(tensors.shape[:-1] + (3, 3))
    full[..., _ROWS, _COLS] = tensors
    full[..., _COLS, _ROWS] = tensors
    t, b = frames[..., 0, :], frames[..., 1, :]
    tt = np.einsum("...i,...ij,...j->...", t, full, t)
    tb = np.einsum("...i,...ij,...j->...", t, full, b)
    bb = np.einsum("...i,...ij,...j->...", b, full, b)
    # Main axis of the 2x2 tensor at angle phi from t; the turn from b is phi - 90 degrees,
    # folded into [-90, 90).
    phi = 0.5 * np.arctan2(2.0 * tb, tt - bb)
    turn = np.mod(phi - 0.5 * np.pi + 0.5 * np.pi, np.pi) - 0.5 * np.pi
    turn = np.where(np.hypot(tt - bb, 2.0 * tb) > 1e-9, turn, 0.0)
    c, s = np.cos(turn)[..., None], np.sin(turn)[..., None]
    out = frames.copy()
    out[..., 0, :] = c * t + s * b
    out[..., 1, :] = -s * t + c * b
    return out


@numba.njit(cache=True, parallel=True)
def turned_frame_map(face_id, bary, faces, vertex_normals, tensors, linear, out):
    """:func:`turned_frames` per pixel of a raster, in image space.

    Parameters
    ----------
    face_id : (H, W) int
        Face seen in each pixel (-1: none).
    bary : (H, W, 3) float
        Its barycentric weights there.
    faces : (F, 3) int
    vertex_normals : (V, 3) float
    tensors : (V, 6) float
        Flow tensors per vertex, interpolated like the normals.
    linear : (2, 3) float
        The camera's ``P[:, :3]``, pixels per metre.
    out : (H, W, 6) float32
        Image-space tangent, bitangent, normal per pixel (``(u, v)`` pairs); pixels without
        a face are left as they are.
    """
    height, width = face_id.shape
    for r in numba.prange(height):
        for c in range(width):
            f = face_id[r, c]
            if f < 0:
                continue
            n = np.zeros(3)
            x = np.zeros(6)
            for k in range(3):
                w = bary[r, c, k]
                v = faces[f, k]
                for a in range(3):
                    n[a] += w * vertex_normals[v, a]
                for a in range(6):
                    x[a] += w * tensors[v, a]
            length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            length = max(length, 1e-12)
            n0, n1, n2 = n[0] / length, n[1] / length, n[2] / length
            # The paper's frame (tangent_frames): t = normalize(n x +y), else n x +x.
            t0, t1, t2 = -n2, 0.0, n0
            if math.sqrt(t0 * t0 + t2 * t2) < 1e-3:
                t0, t1, t2 = 0.0, n2, -n1
            tl = max(math.sqrt(t0 * t0 + t1 * t1 + t2 * t2), 1e-12)
            t0, t1, t2 = t0 / tl, t1 / tl, t2 / tl
            b0 = n1 * t2 - n2 * t1
            b1 = n2 * t0 - n0 * t2
            b2 = n0 * t1 - n1 * t0
            # The tensor's 2x2 block in (t, b) and the turn of b onto its main axis.
            xt0 = x[0] * t0 + x[1] * t1 + x[2] * t2
            xt1 = x[1] * t0 + x[3] * t1 + x[4] * t2
            xt2 = x[2] * t0 + x[4] * t1 + x[5] * t2
            xb0 = x[0] * b0 + x[1] * b1 + x[2] * b2
            xb1 = x[1] * b0 + x[3] * b1 + x[4] * b2
            xb2 = x[2] * b0 + x[4] * b1 + x[5] * b2
            tt = t0 * xt0 + t1 * xt1 + t2 * xt2
            tb = t0 * xb0 + t1 * xb1 + t2 * xb2
            bb = b0 * xb0 + b1 * xb1 + b2 * xb2
            turn = 0.0
            if math.hypot(tt - bb, 2.0 * tb) > 1e-9:
                phi = 0.5 * math.atan2(2.0 * tb, tt - bb)
                turn = phi - math.pi * math.floor(phi / math.pi) - 0.5 * math.pi
            cs, sn = math.cos(turn), math.sin(turn)
            u0, u1, u2 = cs * t0 + sn * b0, cs * t1 + sn * b1, cs * t2 + sn * b2
            w0, w1, w2 = -sn * t0 + cs * b0, -sn * t1 + cs * b1, -sn * t2 + cs * b2
            for row in range(2):
                out[r, c, row] = linear[row, 0] * u0 + linear[row, 1] * u1 + linear[row, 2] * u2
                out[r, c, 2 + row] = (linear[row, 0] * w0 + linear[row, 1] * w1
                                      + linear[row, 2] * w2)
                out[r, c, 4 + row] = (linear[row, 0] * n0 + linear[row, 1] * n1
                                      + linear[row, 2] * n2)
