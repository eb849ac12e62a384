"""Strand tracing through a direction field (numba kernels).

:func:`trace_strands` is the foundation's tracer (the ``simple`` method: one Euler step per
voxel, leaning on the previous direction); :func:`integrate_strands` integrates the field with
Runge-Kutta (or Euler) steps for the paper's guide strands.
"""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True)
def _cell(values, origin, spacing, x, y, z):
    """The grid cell of a point: its lower corner's indices and the point's fractions in it
    (i, j, k, tx, ty, tz); i is -1 when the cell is not wholly on the grid."""
    fx = (x - origin[0]) / spacing
    fy = (y - origin[1]) / spacing
    fz = (z - origin[2]) / spacing
    i0 = int(math.floor(fx))
    j0 = int(math.floor(fy))
    k0 = int(math.floor(fz))
    if (i0 < 0 or j0 < 0 or k0 < 0 or i0 + 1 >= values.shape[0] or j0 + 1 >= values.shape[1]
            or k0 + 1 >= values.shape[2]):
        return -1, 0, 0, 0.0, 0.0, 0.0
    return i0, j0, k0, fx - i0, fy - j0, fz - k0


@njit(cache=True)
def _scalar(values, origin, spacing, x, y, z, fill):
    i0, j0, k0, tx, ty, tz = _cell(values, origin, spacing, x, y, z)
    if i0 < 0:
        return fill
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
            dx, dy, dz = _unit_direction(direction, field_origin, field_spacing, px, py, pz)
            if dx == 0.0 and dy == 0.0 and dz == 0.0:
                break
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


@njit(cache=True)
def _unit_direction(direction, origin, spacing, x, y, z):
    """The trilinearly interpolated field at a point, normalised; (0, 0, 0) where it
    vanishes or outside the volume."""
    i0, j0, k0, tx, ty, tz = _cell(direction, origin, spacing, x, y, z)
    if i0 < 0:
        return 0.0, 0.0, 0.0
    dx = 0.0
    dy = 0.0
    dz = 0.0
    for di in range(2):
        wx = tx if di else 1.0 - tx
        for dj in range(2):
            wy = ty if dj else 1.0 - ty
            for dk in range(2):
                weight = wx * wy * (tz if dk else 1.0 - tz)
                dx += weight * direction[i0 + di, j0 + dj, k0 + dk, 0]
                dy += weight * direction[i0 + di, j0 + dj, k0 + dk, 1]
                dz += weight * direction[i0 + di, j0 + dj, k0 + dk, 2]
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if norm < 1e-6:
        return 0.0, 0.0, 0.0
    return dx / norm, dy / norm, dz / norm


@njit(cache=True)
def _integrator_step(direction, origin, spacing, px, py, pz, step, order):
    """One step of dp/ds = D(p) (D the normalised field): its displacement over ``step``.

    ``order`` 4 is classic Runge-Kutta, 1 is Euler. A stage that falls where the field
    vanishes falls back to the Euler step.
    """
    k1x, k1y, k1z = _unit_direction(direction, origin, spacing, px, py, pz)
    if order == 1 or (k1x == 0.0 and k1y == 0.0 and k1z == 0.0):
        return step * k1x, step * k1y, step * k1z
    h = 0.5 * step
    k2x, k2y, k2z = _unit_direction(direction, origin, spacing, px + h * k1x, py + h * k1y, pz + h * k1z)
    k3x, k3y, k3z = _unit_direction(direction, origin, spacing, px + h * k2x, py + h * k2y, pz + h * k2z)
    k4x, k4y, k4z = _unit_direction(direction, origin, spacing, px + step * k3x, py + step * k3y,
                                    pz + step * k3z)
    if (k2x * k2x + k2y * k2y + k2z * k2z == 0.0 or k3x * k3x + k3y * k3y + k3z * k3z == 0.0
            or k4x * k4x + k4y * k4y + k4z * k4z == 0.0):
        return step * k1x, step * k1y, step * k1z
    sixth = step / 6.0
    return (sixth * (k1x + 2.0 * k2x + 2.0 * k3x + k4x), sixth * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
            sixth * (k1z + 2.0 * k2z + 2.0 * k3z + k4z))


@njit(cache=True)
def _slide_off(dx, dy, dz, gx, gy, gz):
    """(dx, dy, dz) less its component against the unit gradient g (if any), and its length."""
    against = -(dx * gx + dy * gy + dz * gz)
    if against > 0:
        dx, dy, dz = dx + against * gx, dy + against * gy, dz + against * gz
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, parallel=True)
def integrate_strands(roots, root_normals, direction, occupancy, field_origin, field_spacing,
                      head_distance, head_origin, head_spacing, step, max_steps, order,
                      cos_max_turn, head_margin, inside_level, root_steps, cos_max_slide,
                      cos_max_slide_floor, out_points, out_counts):
    """Trace one strand per root by integrating the field (the paper's guide strands).

    Each step integrates dp/ds = D(p) over ``step`` of arc length (``order`` 4: Runge-Kutta,
    1: Euler). The first ``root_steps`` steps lean on the previous direction (the first on
    the root's normal) so that a strand leaves the scalp. A step that would enter the head's
    margin slides over the head (its inward part removed); one that would leave the hair
    volume slides along its boundary when that turns it by less than the angle whose cosine
    is ``cos_max_slide`` (the field grazes the boundary), else the strand ends there (the
    field heads out of the hair: it ends). Where the boundary faces up or down (its normal
    within 45 degrees of vertical: the hair's lower end, or its top) the limit is
    ``cos_max_slide_floor``, so strands end at the hair's tips instead of crawling along them. A strand also ends on a turn sharper than
    ``cos_max_turn`` (from its second step on: the first turns from the root's heading) or
    where the field vanishes.

    Parameters
    ----------
    roots, root_normals : (N, 3) float64
        Start points (metres) and start headings (unit).
    direction : (NX, NY, NZ, 3) float32
    occupancy : (NX, NY, NZ) float32, 1 in the hair volume
    field_origin : (3,) float64; field_spacing : float, metres
    head_distance : (HX, HY, HZ) float32 signed distance to the head, metres
    head_origin : (3,) float64; head_spacing : float, metres
    step : float, metres
    max_steps : int
    order : int
        4 (Runge-Kutta) or 1 (Euler).
    cos_max_turn : float
        Cosine of the sharpest turn allowed between steps (-1: any).
    head_margin : float, metres
    inside_level : float
        Trilinear occupancy above which a point is in the hair volume (half of it during
        the root steps, where the scalp blurs the volume's edge).
    root_steps : int
    cos_max_slide, cos_max_slide_floor : float
        1 (or more): never slide.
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
            dx, dy, dz = _integrator_step(direction, field_origin, field_spacing, px, py, pz, step, order)
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            if length < 1e-9 * step:
                break
            if i < root_steps:
                dx, dy, dz = dx / length + prev_x, dy / length + prev_y, dz / length + prev_z
                norm = math.sqrt(dx * dx + dy * dy + dz * dz)
                if norm < 1e-6:
                    break
                dx, dy, dz, length = step * dx / norm, step * dy / norm, step * dz / norm, step
            level = inside_level if i >= root_steps else 0.5 * inside_level
            if cos_max_slide < 1.0 and i >= root_steps and _scalar(
                    occupancy, field_origin, field_spacing, px + dx, py + dy, pz + dz, 0.0) < level:
                gx, gy, gz = _gradient(occupancy, field_origin, field_spacing, px, py, pz, 0.0)
                sx, sy, sz, norm = _slide_off(dx, dy, dz, gx, gy, gz)
                # Slide where the field grazes the boundary; where it heads out steeply (the
                # hair ends there) the strand ends.
                limit = cos_max_slide_floor if abs(gy) > 0.7071 else cos_max_slide
                if norm < 1e-6 * step or limit >= 1.0 or (sx * dx + sy * dy + sz * dz) < limit * norm * length:
                    break
                dx, dy, dz = length * sx / norm, length * sy / norm, length * sz / norm
            if _scalar(head_distance, head_origin, head_spacing, px + dx, py + dy, pz + dz, 1.0) < head_margin:
                gx, gy, gz = _gradient(head_distance, head_origin, head_spacing, px, py, pz, 1.0)
                dx, dy, dz, norm = _slide_off(dx, dy, dz, gx, gy, gz)
                if norm < 1e-6 * step:
                    break
                dx, dy, dz = length * dx / norm, length * dy / norm, length * dz / norm
            nx, ny, nz = px + dx, py + dy, pz + dz
            if _scalar(occupancy, field_origin, field_spacing, nx, ny, nz, 0.0) < level:
                break
            if _scalar(head_distance, head_origin, head_spacing, nx, ny, nz, 1.0) < head_margin:
                break
            ux, uy, uz = dx / length, dy / length, dz / length
            # The first step has no step before it (its heading is the scalp's normal): a
            # field that leaves the scalp at a slant may turn it by more than a bend could.
            if i > 0 and ux * prev_x + uy * prev_y + uz * prev_z < cos_max_turn:
                break
            px, py, pz = nx, ny, nz
            prev_x, prev_y, prev_z = ux, uy, uz
            out_points[s, count, 0] = px
            out_points[s, count, 1] = py
            out_points[s, count, 2] = pz
            count += 1
        out_counts[s] = count
