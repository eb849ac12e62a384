"""Tangent frames of surface points, and counter-based random numbers for numba kernels."""

from __future__ import annotations

import numba
import numpy as np

UP = np.array([0.0, 1.0, 0.0])


def tangent_frames(normals: np.ndarray, pole: float = 1e-3) -> np.ndarray:
    """Local frames ``(tangent, bitangent, normal)`` of surface points.

    The tangent is ``normalize(normal x +y)`` as in the paper (Sec. 4.3); where that cross
    product is shorter than ``pole`` (the normal nearly vertical) it is ``normal x +x``.
    ``bitangent = normal x tangent``, so each frame is right-handed.

    Parameters
    ----------
    normals : (..., 3) float
        Unit normals.
    pole : float, default: 1e-3
        Length of ``normal x +y`` below which the fallback is used.

    Returns
    -------
    (..., 3, 3) float64
        ``frames[..., 0, :]`` tangent, ``frames[..., 1, :]`` bitangent, ``frames[..., 2, :]``
        normal.
    """
    normals = np.asarray(normals, dtype=np.float64)
    tangent = np.cross(normals, UP)
    vertical = np.linalg.norm(tangent, axis=-1) < pole
    tangent[vertical] = np.cross(normals[vertical], np.array([1.0, 0.0, 0.0]))
    tangent /= np.maximum(np.linalg.norm(tangent, axis=-1, keepdims=True), 1e-12)
    bitangent = np.cross(normals, tangent)
    return np.stack([tangent, bitangent, normals], axis=-2)


@numba.njit(cache=True, inline="always")
def hash_uniform(seed, a, b, c):
    """A uniform number in [0, 1) from four integers (splitmix64 of their mix).

    Kernels draw their random numbers from (seed, view, iteration, vertex, draw) this way,
    so results do not depend on how threads are scheduled.
    """
    x = (np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15)
         ^ np.uint64(a) * np.uint64(0xBF58476D1CE4E5B9)
         ^ np.uint64(b) * np.uint64(0x94D049BB133111EB)
         ^ np.uint64(c) * np.uint64(0xD6E8FEB86659FD93))
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    x = x ^ (x >> np.uint64(31))
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)
