"""Strand tracing through a direction field (numba kernels)."""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, inline="always")
def _trilinear(values, origin, spacing, x, y, z, channel):
    """Trilinear sample of values[..., channel] of a vector volume; 0 outside."""
    fx = (x - origin[0]) / spacing
    fy = (y - origin[1]) / spacing
    fz = (z - origin[2]) / spacing
    i0 = int(math.floor(fx))
    j0 = int(math.floor(fy))
    k0 = int(math.floor(fz))
    nx, ny, nz = values.shape[0], values.shape[1], values.shape[2]
    if i0 < 0 or j0 < 0 or k0 < 0 or i0 + 1 >= nx or j0 + 1 >= ny or k0 + 1 >= nz:
        return 0.0
    tx, ty, tz = fx - i0, fy - j0, fz - k0
    total = 0.0
    for di in range(2):
        wx = tx if di else 1.0 - tx
        for dj in range(2):
            wy = ty if dj else 1.0 - ty
            for dk in range(2):
                wz = tz if dk else 1.0 - tz
                total += wx * wy * wz * values[i0 + di, j0 + dj, k0 + dk, channel]
    return total


@njit(cache=True)
def _scalar(values, origin, spacing, x, y, z, fill):
    fx = (x - origin[0]) / spacing
    fy = (y - origin[1]) / spacing
    fz = (z - origin[2]) / spacing
    i0 = int(math.floor(fx))
    j0 = int(math.floor(fy))
    k0 = int(math.floor(fz))
    nx, ny, nz = values.shape[0], values.shape[1], values.shape[2]
    if i0 < 0 or j0 < 0 or k0 < 0 or i0 + 1 >= nx or j0 + 1 >= ny or k0 + 1 >= nz:
        return fill
    tx, ty, tz = fx - i0, fy - j0, fz - k0
    c00 = values[i0, j0, k0] * (1 - tx) + values[i0 + 1, j0, k0] * tx
    c10 = values[i0, j0 + 1, k0] * (1 - tx) + values[i0 + 1, j0 + 1, k0] * tx
    c01 = values[i0, j0, k0 + 1] * (1 - tx) + values[i0 + 1, j0, k0 + 1] * tx
    c11 = values[i0, j0 + 1, k0 + 1] * (1 - tx) + values[i0 + 1, j0 + 1, k0 + 1] * tx
    c0 = c00 * (1 - ty) + c10 * ty
    c1 = c01 * (1 - ty) + c11 * ty
    return c0 * (1 - tz) + c1 * tz


@njit(cache=True)
def _gradient(values, origin, spacing, x, y, z, fill):
    h = spacing
    gx = _scalar(values, origin, spacing, x + h, y, z, fill) - _scalar(values, origin, spacing, x - h, y, z, fill)
    gy = _scalar(values, origin, spacing, x, y + h, z, fill) - _scalar(values, origin, spacing, x, y - h, z, fill)
    gz = _scalar(values, origin, spacing, x, y, z + h, fill) - _scalar(values, origin, spacing, x, y, z - h, fill)
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if norm < 1e-12:
        return 0.0, 0.0, 0.0
    return gx / norm, gy / norm, gz / norm


@njit(cache=True, parallel=True)
def trace_strands(roots, root_normals, direction, occupancy, field_origin, field_spacing,
                  head_distance, head_origin, head_spacing, step, max_steps, cos_max_turn,
                  head_margin, stiffness, inside_level, out_points, out_counts):
    """Trace one strand per root; write its vertices and count.

    Parameters
    ----------
    roots, root_normals : (N, 3) float64
    direction : (NX, NY, NZ, 3) float32
    occupancy : (NX, NY, NZ) float32, 1 in the hair volume
    field_origin : (3,) float64; field_spacing : float
    head_distance : (HX, HY, HZ) float32 signed distance to the head, metres
    head_origin : (3,) float64; head_spacing : float
    step : float, metres
    max_steps : int
    cos_max_turn : float
        A turn sharper than this between steps ends the strand.
    head_margin : float, metres
        Points closer to the head than this are pushed out or end the strand.
    stiffness : float
        Weight of the previous step's direction in the next one (0: follow the field).
    inside_level : float
        Occupancy (trilinear) above which a point counts as inside the hair volume.
    out_points : (N, max_steps + 1, 3) float32
    out_counts : (N,) int64
    """
    for s in prange(roots.shape[0]):
        px, py, pz = roots[s, 0], roots[s, 1], roots[s, 2]
        prev_x, prev_y, prev_z = root_normals[s, 0], root_normals[s, 1], root_normals[s, 2]
        out_points[s, 0, 0] = px
        out_points[s, 0, 1] = py
        out_points[s, 0, 2] = pz
        count = 1
        for i in range(max_steps):
            dx = _trilinear(direction, field_origin, field_spacing, px, py, pz, 0)
            dy = _trilinear(direction, field_origin, field_spacing, px, py, pz, 1)
            dz = _trilinear(direction, field_origin, field_spacing, px, py, pz, 2)
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            if norm < 1e-6:
                break
            dx, dy, dz = dx / norm, dy / norm, dz / norm
            # Near the root the scalp's normal leads: the strand leaves the scalp first.
            # Further on, stiffness keeps a strand from following every wrinkle of the field.
            weight = 1.0 if i < 2 else stiffness
            if weight > 0:
                dx, dy, dz = dx + weight * prev_x, dy + weight * prev_y, dz + weight * prev_z
                norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                if norm < 1e-6:
                    break
                dx, dy, dz = dx / norm, dy / norm, dz / norm
            nx, ny, nz = px + step * dx, py + step * dy, pz + step * dz
            # Right above the scalp the volume's edge is blurred by the head's voxels.
            level = inside_level if i >= 2 else 0.5 * inside_level
            if i >= 2 and _scalar(occupancy, field_origin, field_spacing, nx, ny, nz, 0.0) < level:
                # At the volume's boundary, slide along it rather than leave it.
                gx, gy, gz = _gradient(occupancy, field_origin, field_spacing, px, py, pz, 0.0)
                outward = -(dx * gx + dy * gy + dz * gz)
                if outward > 0:
                    dx, dy, dz = dx + outward * gx, dy + outward * gy, dz + outward * gz
                    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                    if norm < 1e-6:
                        break
                    dx, dy, dz = dx / norm, dy / norm, dz / norm
                    nx, ny, nz = px + step * dx, py + step * dy, pz + step * dz
            if _scalar(head_distance, head_origin, head_spacing, nx, ny, nz, 1.0) < head_margin:
                # Near the head, slide over it rather than into it.
                gx, gy, gz = _gradient(head_distance, head_origin, head_spacing, px, py, pz, 1.0)
                inward = -(dx * gx + dy * gy + dz * gz)
                if inward > 0:
                    dx, dy, dz = dx + inward * gx, dy + inward * gy, dz + inward * gz
                    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                    if norm < 1e-6:
                        break
                    dx, dy, dz = dx / norm, dy / norm, dz / norm
                    nx, ny, nz = px + step * dx, py + step * dy, pz + step * dz
            # The step actually taken must pass every test: in the hair, off the head, and
            # no sharper turn than allowed.
            if _scalar(occupancy, field_origin, field_spacing, nx, ny, nz, 0.0) < level:
                break
            if _scalar(head_distance, head_origin, head_spacing, nx, ny, nz, 1.0) < head_margin:
                break
            if dx * prev_x + dy * prev_y + dz * prev_z < cos_max_turn:
                break
            px, py, pz = nx, ny, nz
            prev_x, prev_y, prev_z = dx, dy, dz
            out_points[s, count, 0] = px
            out_points[s, count, 1] = py
            out_points[s, count, 2] = pz
            count += 1
        out_counts[s] = count
