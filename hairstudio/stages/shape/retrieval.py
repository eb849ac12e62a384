"""Database model search (paper Sec. 4.1.1, Eq. 1), fast enough for every keystroke.

Each model's silhouette in each input view is drawn by splatting the centres of its hair
volume's boundary voxels (a solid's silhouette is the projection of its boundary) into a
low-resolution copy of the view; hair hidden behind the head is left out, as it is left
out of the input masks. The score of a model is Eq. 1:

    dist = sum_i  sum_{j in M_i^I xor M_i^H} |D_i^I(j)|  /  A(M_i^I)

with D_i^I the distance (pixels) to the input mask's boundary.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit, prange
from scipy import ndimage

from hairstudio.core.camera import Camera
from hairstudio.stages.inputs.projection import occluder_depth


def scaled_camera(camera: Camera, factor: float) -> Camera:
    """The same view at ``factor`` times the resolution (pixel centres kept consistent)."""
    width = max(1, int(round(camera.width * factor)))
    height = max(1, int(round(camera.height * factor)))
    P = camera.P.copy()
    P[:, :3] *= factor
    P[:, 3] = factor * (camera.P[:, 3] + 0.5) - 0.5
    return Camera(camera.name, P, camera.direction.copy(), width, height)


def downsample_mask(mask: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width) bool: a pixel is hair when most of its area is."""
    return cv2.resize(mask.astype(np.float32), (width, height), interpolation=cv2.INTER_AREA) > 0.5


def boundary_distance(mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 distance in pixels to the mask's boundary, on either side."""
    return (ndimage.distance_transform_edt(mask) + ndimage.distance_transform_edt(~mask)).astype(np.float32)


@njit(cache=True, inline="always")
def _splat_view(canvas, points, start, stop, P, direction, radius, head_depth):
    height, width = canvas.shape
    for p in range(start, stop):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        u = P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3]
        v = P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3]
        depth = direction[0] * x + direction[1] * y + direction[2] * z
        u0 = max(0, int(math.ceil(u - radius)))
        u1 = min(width - 1, int(math.floor(u + radius)))
        v0 = max(0, int(math.ceil(v - radius)))
        v1 = min(height - 1, int(math.floor(v + radius)))
        for row in range(v0, v1 + 1):
            for col in range(u0, u1 + 1):
                if depth < head_depth[row, col]:
                    canvas[row, col] = True


@njit(cache=True, parallel=True)
def _scores(points, offsets, projections, directions, radii, head_depths, input_masks,
            distances, areas):
    """Eq. 1 for every model; views share one (H, W) size."""
    models = offsets.shape[0] - 1
    views, height, width = input_masks.shape
    scores = np.zeros(models)
    for m in prange(models):
        canvas = np.zeros((height, width), np.bool_)
        total = 0.0
        for i in range(views):
            canvas[:, :] = False
            _splat_view(canvas, points, offsets[m], offsets[m + 1], projections[i], directions[i],
                        radii[i], head_depths[i])
            mismatch = 0.0
            for row in range(height):
                for col in range(width):
                    if canvas[row, col] != input_masks[i, row, col]:
                        mismatch += distances[i, row, col]
            total += mismatch / areas[i]
        scores[m] = total
    return scores


@njit(cache=True)
def _splat_one(points, P, direction, radius, head_depth, height, width):
    canvas = np.zeros((height, width), np.bool_)
    _splat_view(canvas, points, 0, points.shape[0], P, direction, radius, head_depth)
    return canvas


class RetrievalViews:
    """The input views prepared once for scoring many models.

    Parameters
    ----------
    masks : dict of str to (H, W) bool
    cameras : dict of str to Camera
    head : HeadModel
    resolution : int, default: 160
        Pixels along the longer side of the low-resolution views.
    """

    def __init__(self, masks: dict, cameras: dict, head, resolution: int = 160):
        self.names = list(masks)
        # One shared low-resolution size keeps the kernel's arrays rectangular.
        longest = max(max(cameras[n].width, cameras[n].height) for n in self.names)
        self.factor = resolution / longest
        self.cameras = {n: scaled_camera(cameras[n], self.factor) for n in self.names}
        self.height = max(c.height for c in self.cameras.values())
        self.width = max(c.width for c in self.cameras.values())
        shape = (len(self.names), self.height, self.width)
        self.masks = np.zeros(shape, np.bool_)
        self.distances = np.zeros(shape, np.float32)
        self.head_depths = np.full(shape, np.inf, np.float32)
        for i, name in enumerate(self.names):
            camera = self.cameras[name]
            small = downsample_mask(masks[name], camera.width, camera.height)
            self.masks[i, :camera.height, :camera.width] = small
            self.distances[i] = boundary_distance(self.masks[i])
            self.head_depths[i, :camera.height, :camera.width] = occluder_depth(head, camera)
        self.areas = np.maximum(self.masks.reshape(len(self.names), -1).sum(axis=1), 1).astype(np.float64)
        self.projections = np.stack([self.cameras[n].P for n in self.names])
        self.directions = np.stack([self.cameras[n].direction for n in self.names])

    def radii(self, spacing: float) -> np.ndarray:
        """Splat radius per view (pixels) covering a voxel's footprint."""
        return np.array([0.5 * spacing * self.cameras[n].pixels_per_metre + 0.35 for n in self.names])


def score_models(views: RetrievalViews, points: np.ndarray, offsets: np.ndarray, spacing: float) -> np.ndarray:
    """Eq. 1 distance of every model (lower is better).

    Parameters
    ----------
    views : RetrievalViews
    points : (K, 3) float32, metres
        Boundary-voxel centres of all models, model after model.
    offsets : (M + 1,) int64
        Model ``m`` owns ``points[offsets[m]:offsets[m + 1]]``.
    spacing : float
        Voxel edge, metres.

    Returns
    -------
    (M,) float64
    """
    return _scores(np.ascontiguousarray(points, np.float32), np.ascontiguousarray(offsets, np.int64),
                   views.projections, views.directions, views.radii(spacing), views.head_depths,
                   views.masks, views.distances, views.areas)


def model_silhouette(points: np.ndarray, spacing: float, camera: Camera, head_depth: np.ndarray) -> np.ndarray:
    """(H, W) bool visible silhouette of one model's boundary voxels at full resolution."""
    radius = 0.5 * spacing * camera.pixels_per_metre + 0.35
    return _splat_one(np.ascontiguousarray(points, np.float32), camera.P, camera.direction, radius,
                      head_depth.astype(np.float32), camera.height, camera.width)
