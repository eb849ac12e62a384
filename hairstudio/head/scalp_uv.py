"""A UV map of the scalp: the strands' root coordinates for DCC tools and game engines.

The map is an azimuthal equidistant projection seen from above the crown: a point's
direction from the cranium centre has a polar angle ``theta`` from +y (0 on top of the
head) and an azimuth ``phi`` around +y (0 toward the face, +x the subject's left); it maps
to ``(u, v) = (0.5 + r sin phi, 0.5 + r cos phi)`` with ``r = theta / (2 pi)``. The whole
sphere fits in the unit disc, so the scalp (which reaches about 130 degrees from the crown
at the nape) has one chart without a seam, the face toward +v.
"""

from __future__ import annotations

import numpy as np

from hairstudio.core.mesh import TriangleMesh


def scalp_uv(points, centre) -> np.ndarray:
    """UV coordinates of points on (or near) the head.

    Parameters
    ----------
    points : (N, 3) array_like, metres
        World-frame points (scalp vertices, strand roots).
    centre : (3,) array_like, metres
        The cranium centre (:attr:`hairstudio.head.HeadModel.centre`).

    Returns
    -------
    (N, 2) float32
        In [0, 1]; ``v`` toward the face.
    """
    offset = np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.asarray(centre, np.float64)
    length = np.maximum(np.linalg.norm(offset, axis=1), 1e-12)
    theta = np.arccos(np.clip(offset[:, 1] / length, -1.0, 1.0))
    phi = np.arctan2(offset[:, 0], offset[:, 2])
    radius = theta / (2 * np.pi)
    return np.stack([0.5 + radius * np.sin(phi), 0.5 + radius * np.cos(phi)], axis=1).astype(np.float32)


def scalp_with_uv(scalp: TriangleMesh, centre) -> TriangleMesh:
    """The scalp mesh with :func:`scalp_uv` at its vertices (one UV per vertex)."""
    return TriangleMesh(scalp.vertices, scalp.faces, scalp_uv(scalp.vertices, centre), scalp.faces)
