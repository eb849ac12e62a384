"""``smooth``: detail removal (paper Sec. 4.1.2) -> the closed mesh G_MC.

The model's occupancy is resampled into an ``resolution``^3 grid over its bounding cube,
blurred with a Gaussian of sigma = ``sigma_fraction`` x the cube's edge, and meshed by
marching cubes at the 0.5 level (the threshold of the paper, without its staircase).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.measure import marching_cubes

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.stage import Progress, Stage
from hairstudio.core.volume import Volume


@dataclass(frozen=True)
class SmoothParams:
    """Parameters of ``smooth``.

    Attributes
    ----------
    resolution : int, default: 100
        Grid cells along the bounding cube's edge (paper: 100).
    sigma_fraction : float, default: 0.03
        Gaussian sigma as a share of the cube's edge (paper: 3/100).
    """

    resolution: int = 100
    sigma_fraction: float = 0.03


def smooth_occupancy(occupancy: Volume, resolution: int, sigma_fraction: float) -> TriangleMesh:
    """Blur an occupancy volume over its bounding cube and mesh it.

    Parameters
    ----------
    occupancy : Volume
        (NX, NY, NZ) values, > 0.5 inside.
    resolution : int
    sigma_fraction : float

    Returns
    -------
    TriangleMesh
        Closed, outward-facing, metres.
    """
    inside = np.argwhere(occupancy.values > 0.5)
    lower = occupancy.origin + occupancy.spacing * inside.min(axis=0)
    upper = occupancy.origin + occupancy.spacing * inside.max(axis=0)
    edge = float((upper - lower).max()) + 2 * occupancy.spacing
    spacing = edge / resolution
    centre = (lower + upper) / 2.0
    # A margin of 3 sigma keeps the blurred surface off the grid's border: the mesh closes.
    sigma_voxels = sigma_fraction * resolution
    pad = int(np.ceil(3 * sigma_voxels)) + 2
    cube = Volume.around(centre - edge / 2, centre + edge / 2, spacing, margin=pad)
    values = occupancy.sample(cube.grid_points(), order=1).reshape(cube.shape)
    if sigma_voxels > 0:
        values = ndimage.gaussian_filter(values, sigma_voxels, mode="constant")
    vertices, faces, _, _ = marching_cubes(values, 0.5, spacing=(spacing,) * 3)
    # skimage orders triangles clockwise seen from the high side; ours face outward.
    mesh = TriangleMesh(vertices + cube.origin, faces[:, ::-1])
    if mesh.volume() < 0:
        mesh = TriangleMesh(mesh.vertices, mesh.faces[:, ::-1])
    return mesh


class Smooth(Stage):
    """Detail removal: blur, threshold, marching cubes."""

    name, version = "smooth", 1
    inputs = ("model",)
    Params = SmoothParams

    def run(self, inputs, params: SmoothParams):
        yield Progress(0.0, "blurring the model")
        return smooth_occupancy(inputs["model"].occupancy, params.resolution, params.sigma_fraction)
