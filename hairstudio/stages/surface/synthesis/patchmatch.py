"""The nearest-neighbour field of one scale (Sec. 4.3.1), as numba kernels.

For every vertex ``p_j`` and photo ``i`` the field holds a pixel ``g_j`` of the photo and a
patch transform ``f`` (an in-tangent-plane rotation ``angle`` and ``scale``). The source
patch is read from the photo around ``g_j`` along the tangent plane of the surface point
``q`` seen there (its frame map), rotated and scaled by ``f``; the target patch is the
current texture around ``p_j`` (:func:`read_target_patches`). Patch distances are the
mean squared colour difference over the patch pixels the target has.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hairstudio.stages.surface.synthesis.frames import hash_uniform

INVALID = np.inf


@numba.njit(cache=True, inline="always")
def patch_axes(frame_maps, i, iu, iv, angle, scale, pixel_size):
    """Image-space axes of a patch centred at pixel (iu, iv): d(pixel)/d(a, b)."""
    tu = frame_maps[i, iv, iu, 0]
    tv = frame_maps[i, iv, iu, 1]
    bu = frame_maps[i, iv, iu, 2]
    bv = frame_maps[i, iv, iu, 3]
    c = math.cos(angle) * scale * pixel_size
    s = math.sin(angle) * scale * pixel_size
    return tu * c + bu * s, -tu * s + bu * c, tv * c + bv * s, -tv * s + bv * c


@numba.njit(cache=True, inline="always")
def _inside_valid(valid, i, height, width, u, v):
    iu = int(math.floor(u + 0.5))
    iv = int(math.floor(v + 0.5))
    return 0 <= iu < width and 0 <= iv < height and valid[i, iv, iu]


@numba.njit(cache=True, inline="always")
def sample_rgb_image(image, height, width, u, v):
    """Bilinear RGB of an (H, W, 3) image at (u, v), clamped to its ``height`` x ``width``."""
    u = min(max(u, 0.0), width - 1.001)
    v = min(max(v, 0.0), height - 1.001)
    u0 = int(u)
    v0 = int(v)
    fu = u - u0
    fv = v - v0
    w00 = (1 - fu) * (1 - fv)
    w10 = fu * (1 - fv)
    w01 = (1 - fu) * fv
    w11 = fu * fv
    r = (w00 * image[v0, u0, 0] + w10 * image[v0, u0 + 1, 0]
         + w01 * image[v0 + 1, u0, 0] + w11 * image[v0 + 1, u0 + 1, 0])
    g = (w00 * image[v0, u0, 1] + w10 * image[v0, u0 + 1, 1]
         + w01 * image[v0 + 1, u0, 1] + w11 * image[v0 + 1, u0 + 1, 1])
    b = (w00 * image[v0, u0, 2] + w10 * image[v0, u0 + 1, 2]
         + w01 * image[v0 + 1, u0, 2] + w11 * image[v0 + 1, u0 + 1, 2])
    return r, g, b


@numba.njit(cache=True, inline="always")
def sample_rgb(images, i, height, width, u, v):
    """Bilinear RGB of photo ``i`` of an (n, H, W, 3) stack at (u, v)."""
    return sample_rgb_image(images[i], height, width, u, v)


@numba.njit(cache=True)
def patch_cost(images, frame_maps, valid, sizes, i, gu, gv, angle, scale, pixel_size, offsets,
               target, weight, total_weight, bound):
    """Mean squared RGB difference of the target patch and the source patch at ``g``.

    Returns ``inf`` when the patch centre or a corner is outside S, or as soon as the
    partial sum exceeds ``bound`` (then the candidate cannot win).
    """
    height, width = sizes[i, 0], sizes[i, 1]
    iu = int(math.floor(gu + 0.5))
    iv = int(math.floor(gv + 0.5))
    if not (0 <= iu < width and 0 <= iv < height) or not valid[i, iv, iu] or total_weight <= 0:
        return INVALID
    a00, a01, a10, a11 = patch_axes(frame_maps, i, iu, iv, angle, scale, pixel_size)
    half = offsets[-1, 0]
    for sa in (-1.0, 1.0):
        for sb in (-1.0, 1.0):
            if not _inside_valid(valid, i, height, width, gu + half * (sa * a00 + sb * a01),
                                 gv + half * (sa * a10 + sb * a11)):
                return INVALID
    limit = bound * total_weight
    total = 0.0
    for p in range(offsets.shape[0]):
        w = weight[p]
        if w == 0:
            continue
        a, b = offsets[p, 0], offsets[p, 1]
        r, g, bl = sample_rgb(images, i, height, width, gu + a00 * a + a01 * b, gv + a10 * a + a11 * b)
        dr = r - target[p, 0]
        dg = g - target[p, 1]
        db = bl - target[p, 2]
        total += w * (dr * dr + dg * dg + db * db)
        if total > limit:
            return INVALID
    return total / total_weight


@numba.njit(cache=True)
def propagated_pixel(frame_maps, sizes, i, gu, gv, angle, scale, dx, dy, dn):
    """Pixel of a point at frame offset (dx, dy, dn) metres from the patch centre at ``g``.

    The local frame at the neighbour is carried onto the surface point q seen at ``g``
    (paper Fig. 6), the tangential offset turned and scaled by the patch transform.
    Returns (nan, nan) when ``g`` is outside the photo.
    """
    height, width = sizes[i, 0], sizes[i, 1]
    iu = int(math.floor(gu + 0.5))
    iv = int(math.floor(gv + 0.5))
    if not (0 <= iu < width and 0 <= iv < height):
        return np.nan, np.nan
    c = math.cos(angle) * scale
    s = math.sin(angle) * scale
    x = c * dx - s * dy
    y = s * dx + c * dy
    f = frame_maps[i, iv, iu]
    return gu + f[0] * x + f[2] * y + f[4] * dn, gv + f[1] * x + f[3] * y + f[5] * dn


@numba.njit(cache=True)
def frame_offset(point, vertices, frames, k):
    """Offset of ``point`` (3,) from vertex k in k's frame: (dx, dy, dn), metres."""
    ex = point[0] - vertices[k, 0]
    ey = point[1] - vertices[k, 1]
    ez = point[2] - vertices[k, 2]
    return (ex * frames[k, 0, 0] + ey * frames[k, 0, 1] + ez * frames[k, 0, 2],
            ex * frames[k, 1, 0] + ey * frames[k, 1, 1] + ez * frames[k, 1, 2],
            ex * frames[k, 2, 0] + ey * frames[k, 2, 1] + ez * frames[k, 2, 2])


@numba.njit(cache=True, parallel=True)
def read_target_patches(vertex_start, vertex_entries, entry_texel, entry_pixel, pixel_texels,
                        texel_colour, out):
    """Target patches: per vertex and patch pixel, the mean colour of its texels.

    ``out`` is (V, m*m, 3) float32; pixels without texels get 0 (their weight is 0).
    """
    for j in numba.prange(out.shape[0]):
        for p in range(out.shape[1]):
            out[j, p, 0] = 0.0
            out[j, p, 1] = 0.0
            out[j, p, 2] = 0.0
        for slot in range(vertex_start[j], vertex_start[j + 1]):
            e = vertex_entries[slot]
            p = entry_pixel[e]
            if p >= 0:
                t = entry_texel[e]
                out[j, p, 0] += texel_colour[t, 0]
                out[j, p, 1] += texel_colour[t, 1]
                out[j, p, 2] += texel_colour[t, 2]
        for p in range(out.shape[1]):
            if pixel_texels[j, p] > 0:
                inverse = 1.0 / pixel_texels[j, p]
                out[j, p, 0] *= inverse
                out[j, p, 1] *= inverse
                out[j, p, 2] *= inverse


@numba.njit(cache=True, parallel=True)
def patch_costs(images, frame_maps, valid, sizes, pixel_size, offsets, targets, weights, totals,
                nnf, angle, scale, fixed, cost):
    """Recompute every vertex's current patch distance (the targets changed)."""
    for j in numba.prange(nnf.shape[1]):
        for i in range(nnf.shape[0]):
            if fixed[i, j]:
                cost[i, j] = 0.0
            else:
                cost[i, j] = patch_cost(images, frame_maps, valid, sizes, i, nnf[i, j, 0],
                                        nnf[i, j, 1], angle[i, j], scale[i, j], pixel_size,
                                        offsets, targets[j], weights[j], totals[j], INVALID)


@numba.njit(cache=True, parallel=True)
def search(order, rank, neighbour_start, neighbours, vertices, frames, images, frame_maps, valid,
           sizes, pixel_size, offsets, targets, weights, totals, nnf, angle, scale, cost, fixed,
           start, stop, backward, seed, iteration, max_angle, min_scale, max_scale):
    """Propagation and random search over ``order[start:stop]`` (reversed when ``backward``).

    ``cost`` receives each searched vertex's patch distance (0 for fixed vertices).

    One photo per thread; each photo's scan is sequential, as PatchMatch's. Propagation tries
    the already visited one-ring neighbours' fields carried through the local-frame transform;
    random search tries ``u_k = g_j + w beta^k r_k`` (w the image size, beta = 0.5) until the
    window is under a pixel, with the transform perturbed in proportion.
    """
    count = order.shape[0]
    for i in numba.prange(nnf.shape[0]):
        window0 = float(max(sizes[i, 0], sizes[i, 1]))
        for position in range(start, stop):
            j = order[count - 1 - position] if backward else order[position]
            if fixed[i, j]:
                cost[i, j] = 0.0
                continue
            best_u, best_v = nnf[i, j, 0], nnf[i, j, 1]
            best_angle, best_scale = angle[i, j], scale[i, j]
            # The targets change between iterations: the current match is scored afresh.
            best = patch_cost(images, frame_maps, valid, sizes, i, best_u, best_v, best_angle,
                              best_scale, pixel_size, offsets, targets[j], weights[j], totals[j],
                              INVALID)
            for slot in range(neighbour_start[j], neighbour_start[j + 1]):
                k = neighbours[slot]
                if (rank[k] > rank[j]) != backward:
                    continue
                dx, dy, dn = frame_offset(vertices[j], vertices, frames, k)
                cu, cv = propagated_pixel(frame_maps, sizes, i, nnf[i, k, 0], nnf[i, k, 1],
                                          angle[i, k], scale[i, k], dx, dy, dn)
                if cu != cu:
                    continue
                c = patch_cost(images, frame_maps, valid, sizes, i, cu, cv, angle[i, k], scale[i, k],
                               pixel_size, offsets, targets[j], weights[j], totals[j], best)
                if c < best:
                    best, best_u, best_v = c, cu, cv
                    best_angle, best_scale = angle[i, k], scale[i, k]
            window = window0
            draw = 0
            key = i * count + j
            while window >= 1.0:
                share = window / window0
                cu = best_u + window * (2.0 * hash_uniform(seed, key, iteration, 4 * draw) - 1.0)
                cv = best_v + window * (2.0 * hash_uniform(seed, key, iteration, 4 * draw + 1) - 1.0)
                ca = best_angle + share * max_angle * (2.0 * hash_uniform(seed, key, iteration, 4 * draw + 2) - 1.0)
                cs = best_scale + share * 0.5 * (max_scale - min_scale) * (
                    2.0 * hash_uniform(seed, key, iteration, 4 * draw + 3) - 1.0)
                ca = min(max(ca, -max_angle), max_angle)
                cs = min(max(cs, min_scale), max_scale)
                c = patch_cost(images, frame_maps, valid, sizes, i, cu, cv, ca, cs, pixel_size,
                               offsets, targets[j], weights[j], totals[j], best)
                if c < best:
                    best, best_u, best_v, best_angle, best_scale = c, cu, cv, ca, cs
                window *= 0.5
                draw += 1
            cost[i, j] = best
            nnf[i, j, 0] = best_u
            nnf[i, j, 1] = best_v
            angle[i, j] = best_angle
            scale[i, j] = best_scale


@numba.njit(cache=True, parallel=True)
def transfer_field(vertices, coarse_vertices, coarse_frames, nearest, frame_maps, sizes,
                   coarse_nnf, coarse_angle, coarse_scale, nnf, angle, scale):
    """Start a finer scale's field from the nearest coarse vertex's, carried to the new vertex."""
    for j in numba.prange(vertices.shape[0]):
        k = nearest[j]
        dx, dy, dn = frame_offset(vertices[j], coarse_vertices, coarse_frames, k)
        for i in range(nnf.shape[0]):
            cu, cv = propagated_pixel(frame_maps, sizes, i, coarse_nnf[i, k, 0], coarse_nnf[i, k, 1],
                                      coarse_angle[i, k], coarse_scale[i, k], dx, dy, dn)
            nnf[i, j, 0] = cu
            nnf[i, j, 1] = cv
            angle[i, j] = coarse_angle[i, k]
            scale[i, j] = coarse_scale[i, k]
