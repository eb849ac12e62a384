"""The undirected strand orientation of the hair texture, per texel in its tangent plane.

Paper Sec. 4.4, with the iterative refinement of Chai et al. 2012. At each sample texel
``p`` with normal ``n`` the tangent frame is ``t = normalize(n x y)``, ``b = n x t``; the
texture is read on a disc of points ``p + h (i t + j b)`` (``h`` the sample spacing, the
photos' pixel on the surface) through :mod:`hairstudio.stages.orientation.surface_lookup`, which follows
the surface across the atlas's seams, and the 32-orientation Gabor bank of
:mod:`hairstudio.stages.orientation.gabor` is applied there, not in texture space. Each pass then votes
over a small tangent-plane neighbourhood, every orientation weighted by its Gabor
confidence (the spread of the responses): the confidence-weighted mean orientation replaces
the raw peak, so noisy, weakly supported orientations take those of the well-supported
strands around them, and the resultant's length measures how coherent they are. The next
pass filters the previous pass's confidence map with the same bank (Chai et al.), and each
sample keeps the result of its most confident pass.

Cost: the orientation is computed at samples about 1.2 mm apart (one texel in a 4x4 block
at ``full``, every texel at ``preview``), each reading 227 taps per pass; the texel's block
takes its value. The field downstream is 2.5-4 mm, so nothing it uses is lost. A tap
whose affine texel is off its sample's chart is found by a walk over the mesh; the passes at
one spacing share those walks (:func:`_tap_walks`) and the votes their neighbours
(:func:`_vote_neighbours`), which were most of a pass's time.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit, prange

from hairstudio.stages.orientation.gabor import COHERENCE_SIGMA, KERNEL_RADIUS, ORIENTATIONS, tangent_bank
from hairstudio.stages.orientation.surface_lookup import (bilinear, build_lookup, locate, on_chart,
                                                          texel_near, texel_size)
from hairstudio.stages.surface.synthesis.frames import tangent_frames as surface_frames

#: Gaussian of the pre-filter (difference of Gaussians), in sample spacings.
FINE_SIGMA, COARSE_SIGMA = 0.8, 4.0


@dataclass(eq=False)
class Orientation:
    """Undirected orientations at the sample texels.

    Attributes
    ----------
    rows, cols : (N,) int64
        The sample texels.
    chart : (N,) int32
        Atlas chart of each sample.
    texel_sample : (S, S) int32
        The sample each valid texel takes its value from, -1 outside the charts.
    direction : (N, 3) float32
        Unit tangent directions (sign arbitrary).
    confidence : (N,) float32
        In [0, 1]: coherence of the confidence-weighted orientations around the sample
        times a contrast term.
    spacing : float
        Sample spacing on the surface, metres.
    stride : int
        Texels per sample along each axis of the texture.
    passes : list of (N, 3) float32 and (N,) float32
        Each pass's directions and confidence (for inspection and tests).
    """

    rows: np.ndarray
    cols: np.ndarray
    chart: np.ndarray
    texel_sample: np.ndarray
    direction: np.ndarray
    confidence: np.ndarray
    spacing: float
    stride: int
    passes: list


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent frames ``t = normalize(n x y)`` (``n x x`` near the poles), ``b = n x t``.

    The synthesis's frames (:func:`hairstudio.stages.surface.synthesis.frames.tangent_frames`),
    with the pole fallback wherever ``|n x y| < 0.2``.

    Parameters
    ----------
    normals : (..., 3) float, unit

    Returns
    -------
    t, b : (..., 3) float64 unit vectors
    """
    frames = surface_frames(normals, pole=0.2)
    return frames[..., 0, :], frames[..., 1, :]


def sample_texels(face_id: np.ndarray, chart: np.ndarray, stride: int):
    """One sample texel per (stride x stride block, chart): the one nearest the block's centre.

    Returns
    -------
    rows, cols : (N,) int64
    texel_sample : (S, S) int32
        Index of each valid texel's sample, -1 outside the charts.
    """
    size = face_id.shape[0]
    r, c = np.nonzero(face_id >= 0)
    if stride <= 1:
        texel_sample = np.full(face_id.shape, -1, np.int32)
        texel_sample[r, c] = np.arange(len(r), dtype=np.int32)
        return r.astype(np.int64), c.astype(np.int64), texel_sample
    blocks = size // stride + 1
    key = ((r // stride) * blocks + c // stride).astype(np.int64) * (int(chart.max()) + 1) \
        + chart[face_id[r, c]]
    centre = (stride - 1) / 2.0
    off = (r % stride - centre) ** 2 + (c % stride - centre) ** 2
    order = np.lexsort((off, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    group = np.cumsum(first) - 1
    texel_sample = np.full(face_id.shape, -1, np.int32)
    texel_sample[r[order], c[order]] = group.astype(np.int32)
    pick = order[first]
    return r[pick].astype(np.int64), c[pick].astype(np.int64), texel_sample


def prefilter(color: np.ndarray, covered: np.ndarray, sigma_texels: float) -> np.ndarray:
    """Difference of Gaussians of the texture's luminance over its covered texels.

    A normalised convolution (blur of the values over blur of the mask) keeps the empty
    gutters between charts from leaking in. The filter is isotropic, so doing it in
    texture space does not bias orientations; the anisotropic bank works in tangent planes.

    Parameters
    ----------
    color : (S, S, 3) uint8
    covered : (S, S) bool
    sigma_texels : float
        Texels per sample spacing (the pre-filter's sigmas are 0.8 and 4 spacings).

    Returns
    -------
    (S, S) float32, 0 where not covered
    """
    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY).astype(np.float32)
    mask = covered.astype(np.float32)
    blurred = []
    for sigma in (FINE_SIGMA * sigma_texels, COARSE_SIGMA * sigma_texels):
        values = cv2.GaussianBlur(gray * mask, (0, 0), sigma)
        weight = cv2.GaussianBlur(mask, (0, 0), sigma)
        blurred.append(values / np.maximum(weight, 1e-6))
    return ((blurred[0] - blurred[1]) * mask).astype(np.float32)


@njit(cache=True, inline="always")
def _tap_step(taps, steps, s, k):
    """Texel-space offset of tap ``k`` of sample ``s`` by its face's affine map."""
    i, j = taps[k, 0], taps[k, 1]
    return i * steps[s, 0, 0] + j * steps[s, 1, 0], i * steps[s, 0, 1] + j * steps[s, 1, 1]


@njit(cache=True, parallel=True)
def _tap_walks(rows, cols, faces, t, b, steps, positions, texel_chart, origin, to_bary,
               texel_origin, to_texel, adjacency, spacing, taps):
    """Where the Gabor taps that leave their sample's chart land, by a walk over the mesh.

    The taps ``+(i, j)`` and ``-(i, j)`` (the centre once) of every sample, in the order
    :func:`_tangent_gabor` reads them; only those whose affine texel is off the sample's
    chart are walked and kept. The passes at one spacing share them: the walks were most
    of a pass's time (a quarter of the taps at ``preview``).

    Returns
    -------
    offsets : (N + 1,) int64
        Sample ``s``'s walks are ``walks[offsets[s]:offsets[s + 1]]``.
    walks : (M, 2) float64
        Texel coordinates ``(x, y)`` of each, ``(-1, -1)`` off G (which reads 0).
    """
    count, n_taps = len(rows), len(taps)
    counts = np.zeros(count, np.int64)
    for s in prange(count):
        r, c = rows[s], cols[s]
        chart = texel_chart[r, c]
        for k in range(n_taps):
            dx, dy = _tap_step(taps, steps, s, k)
            for side in range(1 if k == 0 else 2):
                sign = 1.0 - 2.0 * side
                if not on_chart(c + sign * dx, r + sign * dy, chart, texel_chart):
                    counts[s] += 1
    offsets = np.zeros(count + 1, np.int64)
    offsets[1:] = np.cumsum(counts)
    walks = np.empty((offsets[-1], 2), np.float64)
    for s in prange(count):
        r, c, face = rows[s], cols[s], faces[s]
        chart = texel_chart[r, c]
        px, py, pz = positions[r, c, 0], positions[r, c, 1], positions[r, c, 2]
        w = offsets[s]
        for k in range(n_taps):
            i, j = taps[k, 0], taps[k, 1]
            dx, dy = _tap_step(taps, steps, s, k)
            ox = spacing * (i * t[s, 0] + j * b[s, 0])
            oy = spacing * (i * t[s, 1] + j * b[s, 1])
            oz = spacing * (i * t[s, 2] + j * b[s, 2])
            for side in range(1 if k == 0 else 2):
                sign = 1.0 - 2.0 * side
                if on_chart(c + sign * dx, r + sign * dy, chart, texel_chart):
                    continue
                x, y, _ = locate(px + sign * ox, py + sign * oy, pz + sign * oz, face, origin,
                                 to_bary, texel_origin, to_texel, adjacency)
                walks[w, 0], walks[w, 1] = x, y
                w += 1
    return offsets, walks


@njit(cache=True, parallel=True)
def _tangent_gabor(rows, cols, steps, texel_chart, offsets, walks, signal, taps, weights,
                   angles):
    """Gabor bank on tangent-plane discs: per sample the peak angle, spread and peak.

    ``steps[s]`` holds the texel-space images of ``spacing * t`` and ``spacing * b`` under
    the sample's face map, so a tap's texel is two multiply-adds away; the taps off the
    sample's chart read where :func:`_tap_walks` found them.
    """
    count = len(rows)
    n_orient, n_taps = weights.shape
    step = np.pi / n_orient
    tap_weights = np.ascontiguousarray(weights.T).astype(np.float64)
    phi = np.zeros(count, np.float32)
    spread = np.zeros(count, np.float32)
    peak_out = np.zeros(count, np.float32)
    chunk = 256
    for block in prange((count + chunk - 1) // chunk):
        values = np.empty(n_taps, np.float64)
        responses = np.empty(n_orient, np.float64)
        for s in range(block * chunk, min(count, (block + 1) * chunk)):
            r, c = rows[s], cols[s]
            chart = texel_chart[r, c]
            w = offsets[s]
            for k in range(n_taps):
                dx, dy = _tap_step(taps, steps, s, k)
                value = 0.0
                for side in range(1 if k == 0 else 2):
                    sign = 1.0 - 2.0 * side
                    x, y = c + sign * dx, r + sign * dy
                    if on_chart(x, y, chart, texel_chart):
                        value += bilinear(signal, x, y)
                    else:
                        value += bilinear(signal, walks[w, 0], walks[w, 1])
                        w += 1
                values[k] = value
            # Tap-major with one accumulator per orientation: the inner loop over the
            # orientations vectorises, and each sum still runs over the taps in order.
            responses[:] = 0.0
            for k in range(n_taps):
                value = values[k]
                for o in range(n_orient):
                    responses[o] += tap_weights[k, o] * value
            best = 0
            for o in range(n_orient):
                responses[o] = abs(responses[o])
                if responses[o] > responses[best]:
                    best = o
            top = responses[best]
            before = responses[(best - 1) % n_orient]
            after = responses[(best + 1) % n_orient]
            curvature = before - 2.0 * top + after
            offset = 0.0
            if curvature < -1e-12:
                offset = min(0.5, max(-0.5, 0.5 * (before - after) / curvature))
            phi[s] = ((best + offset) * step) % np.pi
            total = 0.0
            for o in range(n_orient):
                separation = abs(angles[o] - angles[best])
                separation = min(separation, np.pi - separation)
                total += separation * (top - responses[o]) ** 2
            spread[s] = np.sqrt(total / n_orient)
            peak_out[s] = top
    return phi, spread, peak_out


@njit(cache=True, parallel=True)
def _vote_neighbours(rows, cols, faces, t, b, steps, positions, texel_chart, origin, to_bary,
                     texel_origin, to_texel, adjacency, texel_sample, spacing, taps):
    """(N, K) int32: the sample whose texel is under each vote tap of each sample, -1 off
    G or off the samples (the passes' votes share them)."""
    count = len(rows)
    neighbours = np.full((count, len(taps)), -1, np.int32)
    for s in prange(count):
        r, c, face = rows[s], cols[s], faces[s]
        chart = texel_chart[r, c]
        for k in range(len(taps)):
            i, j = taps[k, 0], taps[k, 1]
            qx = positions[r, c, 0] + spacing * (i * t[s, 0] + j * b[s, 0])
            qy = positions[r, c, 1] + spacing * (i * t[s, 1] + j * b[s, 1])
            qz = positions[r, c, 2] + spacing * (i * t[s, 2] + j * b[s, 2])
            tr, tc = texel_near(c + i * steps[s, 0, 0] + j * steps[s, 1, 0],
                                r + i * steps[s, 0, 1] + j * steps[s, 1, 1], qx, qy, qz, face,
                                chart, texel_chart, origin, to_bary, texel_origin, to_texel,
                                adjacency)
            if tr >= 0:
                neighbours[s, k] = texel_sample[tr, tc]
    return neighbours


@njit(cache=True, parallel=True)
def _tangent_vote(t, b, neighbours, direction, weight, tap_weights):
    """Confidence-weighted mean orientation over a tangent-plane disc (doubled angles).

    ``neighbours`` as :func:`_vote_neighbours` makes them. Returns the mean direction
    (N, 3) (zero where nothing voted), the resultant length in [0, 1] (coherence) and the
    local mean of the weights (N,).
    """
    count = len(neighbours)
    mean = np.zeros((count, 3), np.float32)
    coherence = np.zeros(count, np.float32)
    local = np.zeros(count, np.float32)
    total_weight = tap_weights.sum()
    for s in prange(count):
        sum_cos, sum_sin, sum_w = 0.0, 0.0, 0.0
        for k in range(neighbours.shape[1]):
            other = neighbours[s, k]
            if other < 0:
                continue
            w = weight[other] * tap_weights[k]
            dx, dy, dz = direction[other, 0], direction[other, 1], direction[other, 2]
            u = dx * t[s, 0] + dy * t[s, 1] + dz * t[s, 2]
            v = dx * b[s, 0] + dy * b[s, 1] + dz * b[s, 2]
            norm = u * u + v * v
            if norm < 1e-12 or w <= 0.0:
                continue
            sum_cos += w * (u * u - v * v) / norm
            sum_sin += w * (2.0 * u * v) / norm
            sum_w += w
        local[s] = sum_w / total_weight
        if sum_w <= 0.0:
            continue
        coherence[s] = min(1.0, np.sqrt(sum_cos ** 2 + sum_sin ** 2) / sum_w)
        half = 0.5 * np.arctan2(sum_sin, sum_cos)
        cu, su = np.cos(half), np.sin(half)
        for a in range(3):
            mean[s, a] = cu * t[s, a] + su * b[s, a]
    return mean, coherence, local


def vote_taps(sigma: float = COHERENCE_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """Disc taps (K, 2) within 2.5 sigma and their Gaussian weights (K,) (in spacings)."""
    reach = int(np.ceil(2.5 * sigma))
    i, j = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1), indexing="ij")
    inside = i ** 2 + j ** 2 <= (2.5 * sigma) ** 2
    taps = np.stack([i[inside], j[inside]], axis=1).astype(np.float64)
    return taps, np.exp(-(taps ** 2).sum(1) / (2 * sigma ** 2))


def combine_passes(passes) -> tuple[np.ndarray, np.ndarray]:
    """The result of several passes: per sample, the most confident pass's.

    Where the first pass sees a clear strand it stays; where it is unsure a refined pass
    that is surer takes over (Chai et al. keep the best-supported orientation).

    Parameters
    ----------
    passes : list of ((N, 3) float, (N,) float)
        Each pass's unit directions and confidence.

    Returns
    -------
    direction : (N, 3) float32
    confidence : (N,) float32
    """
    directions = np.stack([direction for direction, _ in passes])
    confidence = np.stack([value for _, value in passes])
    best = np.argmax(confidence, axis=0)
    samples = np.arange(confidence.shape[1])
    return (directions[best, samples].astype(np.float32),
            confidence[best, samples].astype(np.float32))


def orientation_on_surface(surface, texture, pixel_spacing: float,
                           sample_spacing: float = 0.0012, passes: int = 3,
                           orientations: int = ORIENTATIONS,
                           kernel_radius: float = KERNEL_RADIUS):
    """The texture's orientation in the tangent planes (a generator returning Orientation).

    Parameters
    ----------
    surface : Surface
        Texel positions, normals and the atlas (``remesh``).
    texture : HairTexture
        ``color`` (S, S, 3) uint8 and ``covered`` (S, S) bool over the same atlas.
    pixel_spacing : float
        Tap spacing of the first pass, metres: the photos' pixel on the surface (a
        texture made from the photos holds nothing finer); at least one texel.
    sample_spacing : float, default: 0.0012
        Spacing of the samples the orientation is computed at, metres (a whole number of
        texels, at least one); the refining passes filter the confidence map at this
        spacing. The field downstream is 2.5-4 mm, so 1.2 mm loses nothing it uses.
    passes : int, default: 3
        Gabor passes; pass k > 1 filters pass k - 1's confidence map.
    orientations : int, default: 32
        Kernels of the Gabor bank, evenly spaced over 180 degrees (the peak is refined
        between two of them by a parabola).
    kernel_radius : float, default: 8.5
        Radius of the bank's disc of taps, in tap spacings (:func:`~.gabor.tangent_bank`).

    Yields
    ------
    Progress
    """
    from hairstudio.core.stage import Progress

    size = surface.texture_size
    if texture.color.shape[:2] != (size, size):
        raise ValueError(f"texture is {texture.color.shape[:2]}, surface atlas is {size}x{size}")
    texel = texel_size(surface.mesh, size)
    stride = max(1, int(round(sample_spacing / texel)))
    fine = max(float(pixel_spacing), texel)
    coarse = max(fine, stride * texel)
    lookup = build_lookup(surface.mesh, size)
    rows, cols, texel_sample = sample_texels(surface.face_id, lookup.chart, stride)
    positions = np.ascontiguousarray(surface.positions, dtype=np.float64)
    face_id = surface.face_id
    faces = face_id[rows, cols].astype(np.int64)
    texel_chart = np.where(face_id >= 0, lookup.chart[np.maximum(face_id, 0)], -1).astype(np.int32)
    t, b = tangent_frames(surface.normals[rows, cols])
    unit_steps = np.stack([np.einsum("nij,nj->ni", lookup.to_texel[faces], t),
                           np.einsum("nij,nj->ni", lookup.to_texel[faces], b)], axis=1)
    tables = (positions, texel_chart, lookup.origin, lookup.to_bary, lookup.texel_origin,
              lookup.to_texel, lookup.adjacency)
    angles, taps, weights = tangent_bank(orientations, kernel_radius)
    v_taps, v_weights = vote_taps()
    valid = texel_sample >= 0
    # The first pass reads the strands at the photos' pixel; where the samples are coarser
    # than that, a second pass reads the texture at the samples' spacing, and the
    # refining passes filter that pass's confidence map at the same spacing (a
    # confidence map known only at the samples holds nothing finer).
    plan = [("texture", fine)]
    if coarse > 1.01 * fine:
        plan.append(("texture", coarse))
    plan += [("confidence", coarse)] * max(0, passes - len(plan))
    results = []
    signal = None
    # The taps' walks across seams, made once per spacing: the passes at one spacing are
    # consecutive in the plan and share them; the table of an earlier spacing is dropped.
    walks, walks_spacing = None, None
    neighbours = _vote_neighbours(rows, cols, faces, t, b, unit_steps * coarse, *tables,
                                  texel_sample, coarse, v_taps)
    for k, (source, spacing) in enumerate(plan):
        yield Progress(k / len(plan), f"Gabor pass {k + 1} of {len(plan)} ({source}, "
                                      f"{spacing * 1000:.2f} mm) on {len(rows)} tangent planes")
        if source == "texture":
            signal = prefilter(texture.color, texture.covered, spacing / texel)
        steps = unit_steps * spacing
        if spacing != walks_spacing:
            walks, walks_spacing = None, spacing
            walks = _tap_walks(rows, cols, faces, t, b, steps, *tables, spacing, taps)
        phi, spread, peak = _tangent_gabor(rows, cols, steps, texel_chart, *walks,
                                           signal, taps, weights, angles)
        raw = (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b).astype(np.float32)
        mean, coherence, _ = _tangent_vote(t, b, neighbours, raw, spread, v_weights)
        strong = np.percentile(peak, 99) if peak.any() else 1.0
        contrast = np.clip(peak / max(0.1 * strong, 1e-12), 0.0, 1.0)
        results.append((mean, (coherence * contrast).astype(np.float32)))
        signal = np.zeros((size, size), np.float32)
        signal[valid] = spread[texel_sample[valid]]
    direction, confidence = combine_passes(results)
    return Orientation(rows, cols, lookup.chart[faces], texel_sample, direction, confidence,
                       coarse, stride, results)
