"""Regular voxel volumes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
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
        """
        coords = self.to_index(points).T
        # map_coordinates works on the stored dtype: no copy of the (large) volume per call.
        values = self.values if self.values.dtype.kind == "f" else self.values.astype(np.float32)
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
        gradient = np.stack([self.sample(points + step * axis, fill=1.0)
                             - self.sample(points - step * axis, fill=1.0)
                             for axis in np.eye(3)], axis=1) / (2.0 * step)
        length = np.linalg.norm(gradient, axis=1, keepdims=True)
        away = points - np.asarray(centre, dtype=np.float64)
        away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
        return np.where(length > 0.1, gradient / np.maximum(length, 1e-12), away)
