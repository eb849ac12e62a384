"""Regular voxel volumes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy import ndimage


@dataclass(eq=False)
class Volume:
    """Values on a regular grid of voxel centres.

    Voxel ``(i, j, k)`` has its centre at ``origin + spacing * (i, j, k)``.

    Parameters
    ----------
    values : (NX, NY, NZ) or (NX, NY, NZ, C) array
    origin : (3,) float64, metres
        Centre of voxel ``(0, 0, 0)``.
    spacing : float
        Voxel edge, metres.
    """

    values: np.ndarray
    origin: np.ndarray
    spacing: float

    def __post_init__(self):
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        self.spacing = float(self.spacing)

    @classmethod
    def around(cls, lower, upper, spacing: float, channels: int | None = None,
               dtype=np.float32, margin: int = 1) -> "Volume":
        """A zero volume covering the box ``[lower, upper]`` plus ``margin`` voxels."""
        lower = np.asarray(lower, dtype=np.float64) - margin * spacing
        upper = np.asarray(upper, dtype=np.float64) + margin * spacing
        shape = tuple(int(n) for n in np.ceil((upper - lower) / spacing).astype(int) + 1)
        if channels is not None:
            shape = shape + (channels,)
        return cls(np.zeros(shape, dtype=dtype), lower, spacing)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.values.shape[:3])

    @property
    def upper(self) -> np.ndarray:
        """(3,) float64 centre of the last voxel, metres."""
        return self.origin + self.spacing * (np.array(self.shape) - 1)

    def grid_points(self) -> np.ndarray:
        """(NX*NY*NZ, 3) float64 voxel centres, C order, metres."""
        axes = [self.origin[a] + self.spacing * np.arange(self.shape[a]) for a in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        return grid.reshape(-1, 3)

    def to_index(self, points) -> np.ndarray:
        """(N, 3) float64 continuous voxel coordinates of world points."""
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.spacing

    def sample(self, points, order: int = 1, fill: float = 0.0) -> np.ndarray:
        """Interpolate the volume at world points.

        Parameters
        ----------
        points : (N, 3) float, metres
        order : int, default: 1
            Spline order (1 is trilinear).
        fill : float, default: 0.0
            Value outside the grid.

        Returns
        -------
        (N,) or (N, C) float64
            Trilinear (``order`` 1) within the grid, ``fill`` outside it (as
            :func:`scipy.ndimage.map_coordinates` with ``mode="constant"``).
        """
        # map_coordinates works on the stored dtype: no copy of the (large) volume per call.
        values = self.values if self.values.dtype.kind == "f" else self.values.astype(np.float32)
        if order == 1 and values.flags.c_contiguous:
            # The strands' and the shapes' hot path (hundreds of thousands of points, many
            # times a run): one parallel pass instead of map_coordinates per channel.
            points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
            grid = values if values.ndim == 4 else values[..., None]
            out = _trilinear(grid, points, self.origin, self.spacing, float(fill))
            return out[:, 0] if values.ndim == 3 else out
        coords = self.to_index(points).T
        output = np.float64
        if values.ndim == 3:
            return ndimage.map_coordinates(values, coords, order=order, mode="constant",
                                           cval=fill, output=output, prefilter=order > 1)
        return np.stack([ndimage.map_coordinates(values[..., c], coords, order=order,
                                                 mode="constant", cval=fill, output=output,
                                                 prefilter=order > 1)
                         for c in range(values.shape[3])], axis=1)

    def gradient_direction(self, points, centre) -> np.ndarray:
        """Unit gradient of a scalar (distance) volume at world points.

        Central differences one voxel apart; where the gradient vanishes (a distance
        field's medial axis, or outside the grid) the direction away from ``centre``.

        Parameters
        ----------
        points : (N, 3) float, metres
        centre : (3,) float, metres

        Returns
        -------
        (N, 3) float64 unit vectors
        """
        points = np.asarray(points, dtype=np.float64)
        step = self.spacing
        values = self.values
        if values.ndim == 3 and values.dtype.kind == "f" and values.flags.c_contiguous:
            # One parallel pass (the strands' hot path), the same arithmetic as below.
            return _gradient_direction(values[..., None], np.ascontiguousarray(points).reshape(-1, 3),
                                       np.asarray(self.origin, np.float64), float(step),
                                       np.asarray(centre, dtype=np.float64))
        gradient = np.stack([self.sample(points + step * axis, fill=1.0)
                             - self.sample(points - step * axis, fill=1.0)
                             for axis in np.eye(3)], axis=1) / (2.0 * step)
        length = np.linalg.norm(gradient, axis=1, keepdims=True)
        away = points - np.asarray(centre, dtype=np.float64)
        away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
        return np.where(length > 0.1, gradient / np.maximum(length, 1e-12), away)


def sample_clamped(values: np.ndarray, coordinates: np.ndarray) -> np.ndarray:
    """Trilinear samples at voxel coordinates, clamped to the grid: what
    ``scipy.ndimage.map_coordinates(order=1, mode="nearest")`` gives per channel, in one
    parallel pass (:func:`trilinear_into`).

    Parameters
    ----------
    values : (NX, NY, NZ) or (NX, NY, NZ, C) float array
    coordinates : (N, 3) float, voxels (index space: voxel centres at whole numbers)

    Returns
    -------
    (N,) or (N, C) float64
    """
    clamped = np.clip(np.asarray(coordinates, np.float64), 0.0,
                      np.asarray(values.shape[:3], np.float64) - 1.0)
    return Volume(np.ascontiguousarray(values), np.zeros(3), 1.0).sample(clamped)


@njit(cache=True, inline="always")
def trilinear_into(values, origin, spacing, fill, px, py, pz, out, row):
    """``out[row, :]``: the trilinear sample of (NX, NY, NZ, C) ``values`` at one world point
    ``(px, py, pz)``, ``fill`` outside the voxel centres' box (for numba callers)."""
    nx, ny, nz, channels = values.shape
    x = (px - origin[0]) / spacing
    y = (py - origin[1]) / spacing
    z = (pz - origin[2]) / spacing
    if not (0.0 <= x <= nx - 1 and 0.0 <= y <= ny - 1 and 0.0 <= z <= nz - 1):
        for c in range(channels):
            out[row, c] = fill
        return
    # The cell's lower corner; on the last voxel centre, the cell below it.
    x0 = min(int(np.floor(x)), max(nx - 2, 0))
    y0 = min(int(np.floor(y)), max(ny - 2, 0))
    z0 = min(int(np.floor(z)), max(nz - 2, 0))
    tx, ty, tz = x - x0, y - y0, z - z0
    x1, y1, z1 = min(x0 + 1, nx - 1), min(y0 + 1, ny - 1), min(z0 + 1, nz - 1)
    for c in range(channels):
        low = ((1.0 - ty) * ((1.0 - tx) * values[x0, y0, z0, c] + tx * values[x1, y0, z0, c])
               + ty * ((1.0 - tx) * values[x0, y1, z0, c] + tx * values[x1, y1, z0, c]))
        high = ((1.0 - ty) * ((1.0 - tx) * values[x0, y0, z1, c] + tx * values[x1, y0, z1, c])
                + ty * ((1.0 - tx) * values[x0, y1, z1, c] + tx * values[x1, y1, z1, c]))
        out[row, c] = (1.0 - tz) * low + tz * high


@njit(cache=True, parallel=True)
def _trilinear(values, points, origin, spacing, fill):
    """(N, C) trilinear samples of (NX, NY, NZ, C) ``values`` at (N, 3) world points;
    ``fill`` where a point lies outside the voxel centres' box."""
    out = np.empty((points.shape[0], values.shape[3]))
    for i in prange(points.shape[0]):
        trilinear_into(values, origin, spacing, fill, points[i, 0], points[i, 1], points[i, 2],
                       out, i)
    return out


@njit(cache=True, parallel=True)
def _gradient_direction(values, points, origin, spacing, centre):
    """:meth:`Volume.gradient_direction` of an (NX, NY, NZ, 1) scalar volume at (N, 3)
    world points: central differences one voxel apart (1 outside the grid), else away
    from ``centre``."""
    out = np.empty((points.shape[0], 3))
    for i in prange(points.shape[0]):
        sample = np.empty((2, 1))
        gradient = np.empty(3)
        for axis in range(3):
            qx, qy, qz = points[i, 0], points[i, 1], points[i, 2]
            # ``points + step * axis`` adds exactly 0.0 to the other coordinates.
            if axis == 0:
                trilinear_into(values, origin, spacing, 1.0, qx + spacing, qy + 0.0, qz + 0.0, sample, 0)
                trilinear_into(values, origin, spacing, 1.0, qx - spacing, qy - 0.0, qz - 0.0, sample, 1)
            elif axis == 1:
                trilinear_into(values, origin, spacing, 1.0, qx + 0.0, qy + spacing, qz + 0.0, sample, 0)
                trilinear_into(values, origin, spacing, 1.0, qx - 0.0, qy - spacing, qz - 0.0, sample, 1)
            else:
                trilinear_into(values, origin, spacing, 1.0, qx + 0.0, qy + 0.0, qz + spacing, sample, 0)
                trilinear_into(values, origin, spacing, 1.0, qx - 0.0, qy - 0.0, qz - spacing, sample, 1)
            gradient[axis] = (sample[0, 0] - sample[1, 0]) / (2.0 * spacing)
        length = np.sqrt(gradient[0] * gradient[0] + gradient[1] * gradient[1]
                         + gradient[2] * gradient[2])
        if length > 0.1:
            scale = max(length, 1e-12)
            for axis in range(3):
                out[i, axis] = gradient[axis] / scale
        else:
            ax, ay, az = points[i, 0] - centre[0], points[i, 1] - centre[1], points[i, 2] - centre[2]
            away = max(np.sqrt(ax * ax + ay * ay + az * az), 1e-12)
            out[i, 0], out[i, 1], out[i, 2] = ax / away, ay / away, az / away
    return out
