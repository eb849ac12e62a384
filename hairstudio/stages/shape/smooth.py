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
    fill_head : bool, default: True
        Fill the head's inside before blurring. A hair model is a shell a few centimetres
        thick around the head, which a blur of 3/100 of the cube (about 12 mm) would eat
        away; with the head filled, G_MC is one closed blob of hair and head whose inner
        part ``clip`` removes, and the hair volume is G_DEF minus the head.
    """

    resolution: int = 100
    sigma_fraction: float = 0.03
    fill_head: bool = True


def smooth_occupancy(occupancy: Volume, resolution: int, sigma_fraction: float,
                     head=None) -> TriangleMesh:
    """Blur an occupancy volume over its bounding cube and mesh it.

    Parameters
    ----------
    occupancy : Volume
        (NX, NY, NZ) values, > 0.5 inside.
    resolution : int
    sigma_fraction : float
    head : HeadModel, optional
        When given, the head's inside counts as occupied (see ``SmoothParams.fill_head``).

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
    grid_points = cube.grid_points()
    values = occupancy.sample(grid_points, order=1).reshape(cube.shape)
    if head is not None:
        inside_head = head.signed_distance_volume().sample(grid_points, fill=1.0) < 0
        values = np.maximum(values, inside_head.reshape(cube.shape).astype(values.dtype))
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

    name, version = "smooth", 2
    inputs = ("model", "head")
    Params = SmoothParams

    def run(self, inputs, params: SmoothParams):
        yield Progress(0.0, "blurring the model")
        head = inputs["head"] if params.fill_head else None
        return smooth_occupancy(inputs["model"].occupancy, params.resolution, params.sigma_fraction, head)
