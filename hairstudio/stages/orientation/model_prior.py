"""A data-driven root-to-tip prior: the retrieved database model's own strands.

The automatic growth prior (:func:`~hairstudio.stages.orientation.disambiguate.growth_prior_field`:
away from the crown near the scalp, down lower down) is backwards wherever hair is tied:
on a high bun the hair runs from the nape and the sides *up* into the bun, on a ponytail
from the temples back and down to the tie. The model that ``retrieve`` picked (Sec. 4.1.1)
knows better when it is of the right family: its strands are stored root to tip. They
are carried by the deformation ``deform`` applied to G_MC (:func:`carry_points`), and at
each sample the model's strand tangents nearby give the prior's direction
(:func:`model_prior_field`); where no model strand is near (hair the model lacks), the
growth prior takes over.

Measured on issue 13's eight cases at ``preview`` (session 9), over the texels of G that
have a truth strand within 6 mm and a clear orientation: the nearest carried model
tangent points root to tip on 97.1 % of them on the bun (retrieval picked
``high bun``), 100 % on the ponytail (``low ponytail``) and 99.6-100 % on the six others,
where the growth prior is right on 27 %, 83 % and 92-97 %.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def carry_points(points: np.ndarray, before, after, neighbours: int = 8) -> np.ndarray:
    """Points moved as the deformation moved the mesh's vertices near them.

    Each point takes the inverse-distance weighted displacement of its ``neighbours``
    nearest vertices of ``before`` (G_MC), whose moved copies are ``after``'s (G_DEF:
    the same faces, new vertices).

    Parameters
    ----------
    points : (N, 3) float, metres
    before, after : TriangleMesh
        The same mesh before and after the deformation.
    neighbours : int, default: 8

    Returns
    -------
    (N, 3) float64, metres
    """
    points = np.asarray(points, dtype=np.float64)
    source = np.asarray(before.vertices, dtype=np.float64)
    displacement = np.asarray(after.vertices, dtype=np.float64) - source
    if len(points) == 0 or len(source) == 0:
        return points.copy()
    k = min(neighbours, len(source))
    distance, index = cKDTree(source).query(points, k=k, workers=-1)
    distance, index = distance.reshape(len(points), k), index.reshape(len(points), k)
    weight = 1.0 / np.maximum(distance, 1e-4)
    weight /= weight.sum(axis=1, keepdims=True)
    return points + (displacement[index] * weight[..., None]).sum(axis=1)


def strand_segments(strands) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints and unit root-to-tip tangents of every strand segment.

    Parameters
    ----------
    strands : Strands

    Returns
    -------
    midpoints : (K, 3) float64, metres
    tangents : (K, 3) float64, unit
    """
    points = np.asarray(strands.points, dtype=np.float64)
    offsets = np.asarray(strands.offsets)
    has_next = np.ones(len(points), dtype=bool)
    has_next[offsets[1:] - 1] = False   # a strand's last point
    start = np.flatnonzero(has_next)
    start = start[start + 1 < len(points)]
    step = points[start + 1] - points[start]
    length = np.linalg.norm(step, axis=1)
    ok = length > 1e-9
    return (0.5 * (points[start] + points[start + 1]))[ok], step[ok] / length[ok, None]


def model_prior_field(positions: np.ndarray, midpoints: np.ndarray, tangents: np.ndarray,
                      fallback: np.ndarray, radius: float = 0.01,
                      neighbours: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) root-to-tip prior from model strands, and the share the model decides.

    At each position the tangents of the ``neighbours`` nearest model segments within
    ``3 radius`` are averaged with Gaussian weights ``exp(-d^2 / 2 radius^2)`` of their
    distance ``d`` (the mean ``m`` is shorter than 1 where they disagree, e.g. where a
    bun's strands wind round); the model's share ``s = exp(-d_min^2 / 2 radius^2)`` of
    the nearest one's distance blends it with ``fallback``: ``s m + (1 - s) f``. The
    result is not normalised: its length (at most 1) is how sure the prior is, which
    :func:`~hairstudio.stages.orientation.disambiguate.solve_signs` weighs the prior by.

    Parameters
    ----------
    positions : (N, 3) float, metres
    midpoints, tangents : (K, 3) float
        The model's segments (:func:`strand_segments`), metres and unit.
    fallback : (N, 3) float
        The prior where no model strand is near (the growth prior), unit.
    radius : float, default: 0.01
        Metres.
    neighbours : int, default: 8

    Returns
    -------
    prior : (N, 3) float64
        Length at most 1 (``fallback``'s where no model strand is within ``3 radius``).
    share : (N,) float64
        ``s`` in [0, 1]: 1 on the model's strands, 0 far from them.
    """
    positions = np.asarray(positions, dtype=np.float64)
    fallback = np.asarray(fallback, dtype=np.float64)
    if len(midpoints) == 0 or len(positions) == 0:
        return fallback.copy(), np.zeros(len(positions))
    k = min(neighbours, len(midpoints))
    distance, index = cKDTree(midpoints).query(positions, k=k, workers=-1,
                                               distance_upper_bound=3.0 * radius)
    distance, index = distance.reshape(len(positions), k), index.reshape(len(positions), k)
    found = np.isfinite(distance)
    weight = np.where(found, np.exp(-0.5 * (np.where(found, distance, 0.0) / radius) ** 2), 0.0)
    safe = np.where(found, index, 0)
    model = (tangents[safe] * weight[..., None]).sum(axis=1)
    total = weight.sum(axis=1)
    model /= np.maximum(total, 1e-12)[:, None]
    share = weight.max(axis=1)
    prior = share[:, None] * model + (1.0 - share)[:, None] * fallback
    return prior, share
