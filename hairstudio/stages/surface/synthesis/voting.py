"""Colour voting (Sec. 4.3.2, Eq. 5): each texel averages the patches that cover it."""

from __future__ import annotations

import math

import numba

from hairstudio.stages.surface.synthesis.patchmatch import patch_axes, sample_rgb


@numba.njit(cache=True, parallel=True)
def source_patch_axes(frame_maps, sizes, pixel_size, nnf, angle, scale, out):
    """Per photo and vertex, the image-space axes of its source patch: (n, V, 4) float64."""
    for j in numba.prange(nnf.shape[1]):
        for i in range(nnf.shape[0]):
            iu = min(max(int(math.floor(nnf[i, j, 0] + 0.5)), 0), sizes[i, 1] - 1)
            iv = min(max(int(math.floor(nnf[i, j, 1] + 0.5)), 0), sizes[i, 0] - 1)
            a00, a01, a10, a11 = patch_axes(frame_maps, i, iu, iv, angle[i, j], scale[i, j],
                                            pixel_size)
            out[i, j, 0] = a00
            out[i, j, 1] = a01
            out[i, j, 2] = a10
            out[i, j, 3] = a11


@numba.njit(cache=True, parallel=True)
def vote(texel_start, entry_vertex, entry_ab, entry_gamma, axes, nnf, images, sizes,
         in_source, photo, current, out, first=0, last=-1):
    """Each photo's synthesised texture.

    Texels in the photo's S keep the photo's colour; the others are the gamma-weighted mean
    of what the patches covering them read at their position in each patch
    (``X_j(p(t))``). A texel no patch covers keeps ``current``.

    Parameters
    ----------
    texel_start, entry_vertex, entry_ab, entry_gamma
        The scale's :class:`~hairstudio.stages.surface.synthesis.patches.PatchLayout` entries.
    axes : (n, V, 4) float64
        From :func:`source_patch_axes`.
    nnf : (n, V, 2) float64
    images : (n, H, W, 3) float32
    sizes : (n, 2) int64
    in_source : (n, T) bool
    photo : (n, T, 3) float32
    current : (T, 3) float32
    out : (n, T, 3) float32
    first, last : int
        The texels to vote, ``first:last`` (``last`` -1: to the end).
    """
    if last < 0:
        last = current.shape[0]
    # One photo at a time: consecutive texels read nearby pixels of the same photo, which
    # stay in cache (interleaving the photos per texel thrashes it).
    for i in range(images.shape[0]):
        for t in numba.prange(first, last):
            if in_source[i, t]:
                out[i, t, 0] = photo[i, t, 0]
                out[i, t, 1] = photo[i, t, 1]
                out[i, t, 2] = photo[i, t, 2]
                continue
            r = 0.0
            g = 0.0
            b = 0.0
            total = 0.0
            for e in range(texel_start[t], texel_start[t + 1]):
                j = entry_vertex[e]
                a = entry_ab[e, 0]
                c = entry_ab[e, 1]
                u = nnf[i, j, 0] + axes[i, j, 0] * a + axes[i, j, 1] * c
                v = nnf[i, j, 1] + axes[i, j, 2] * a + axes[i, j, 3] * c
                sr, sg, sb = sample_rgb(images, i, sizes[i, 0], sizes[i, 1], u, v)
                gamma = entry_gamma[e]
                r += gamma * sr
                g += gamma * sg
                b += gamma * sb
                total += gamma
            if total > 0:
                out[i, t, 0] = r / total
                out[i, t, 1] = g / total
                out[i, t, 2] = b / total
            else:
                out[i, t, 0] = current[t, 0]
                out[i, t, 1] = current[t, 1]
                out[i, t, 2] = current[t, 2]
