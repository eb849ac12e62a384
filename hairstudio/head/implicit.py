"""Signed-distance-like primitives and smooth blends for building shapes on a grid.

Every function takes coordinates as arrays that broadcast against each other
(typically an open grid ``x[:, None, None], y[None, :, None], z[None, None, :]``),
in metres, and returns the field with the broadcast shape: negative inside,
positive outside, roughly the distance to the surface near it.
"""

from __future__ import annotations

import numpy as np


def rotation_xyz(degrees_x: float = 0.0, degrees_y: float = 0.0, degrees_z: float = 0.0) -> np.ndarray:
    """(3, 3) float64 rotation, applied about x, then y, then z (right-handed, degrees)."""
    ax, ay, az = np.radians([degrees_x, degrees_y, degrees_z])
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _local(x, y, z, centre, rotation):
    """Coordinates in a primitive's frame: ``rotation.T @ (p - centre)``."""
    # Python floats keep float32 grids in float32 (NumPy's weak scalar promotion).
    cx, cy, cz = (float(c) for c in centre)
    dx, dy, dz = x - cx, y - cy, z - cz
    if rotation is None:
        return dx, dy, dz
    r = np.asarray(rotation, dtype=np.float64).tolist()
    return (r[0][0] * dx + r[1][0] * dy + r[2][0] * dz,
            r[0][1] * dx + r[1][1] * dy + r[2][1] * dz,
            r[0][2] * dx + r[1][2] * dy + r[2][2] * dz)


def ellipsoid(x, y, z, centre, radii, rotation=None):
    """Ellipsoid field (Quilez's bound: exact on the surface, close to the distance near it).

    Parameters
    ----------
    x, y, z : broadcastable float arrays, metres
    centre : (3,) float, metres
    radii : (3,) float, metres
        Semi-axes along the primitive's local x, y, z.
    rotation : (3, 3) float, optional
        Local-to-world rotation.
    """
    lx, ly, lz = _local(x, y, z, centre, rotation)
    rx, ry, rz = (float(r) for r in radii)
    k0 = np.sqrt((lx / rx) ** 2 + (ly / ry) ** 2 + (lz / rz) ** 2)
    k1 = np.sqrt((lx / rx ** 2) ** 2 + (ly / ry ** 2) ** 2 + (lz / rz ** 2) ** 2)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def capsule(x, y, z, start, end, radius):
    """Capsule field: exact distance to the segment ``start``–``end`` minus ``radius``."""
    a = np.asarray(start, dtype=np.float64)
    ab = np.asarray(end, dtype=np.float64) - a
    inverse_length2 = 1.0 / float(ab @ ab)
    (ax, ay, az), (bx, by, bz) = a.tolist(), ab.tolist()
    px, py, pz = x - ax, y - ay, z - az
    t = np.clip((px * bx + py * by + pz * bz) * inverse_length2, 0.0, 1.0)
    return np.sqrt((px - t * bx) ** 2 + (py - t * by) ** 2 + (pz - t * bz) ** 2) - float(radius)


def vertical_cylinder(x, y, z, axis_xz, radius, y_bottom, y_top):
    """Exact field of a closed cylinder along +y, flat caps at ``y_bottom`` and ``y_top``."""
    ax, az = (float(c) for c in axis_xz)
    radial = np.sqrt((x - ax) ** 2 + (z - az) ** 2) - float(radius)
    half = 0.5 * float(y_top - y_bottom)
    axial = np.abs(y - 0.5 * float(y_top + y_bottom)) - half
    outside = np.sqrt(np.maximum(radial, 0.0) ** 2 + np.maximum(axial, 0.0) ** 2)
    return outside + np.minimum(np.maximum(radial, axial), 0.0)


def smooth_union(a, b, k: float):
    """Polynomial smooth minimum of two fields, blending over a width ``k`` (metres)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smooth_subtract(a, b, k: float):
    """Field ``a`` with the inside of ``b`` carved away, edges rounded over ``k`` (metres)."""
    return -smooth_union(-a, b, k)
