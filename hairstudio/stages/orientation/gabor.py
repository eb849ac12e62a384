"""2D hair orientation of an image with a Gabor filter bank (Chai et al. 2012).

Angles follow the renderer's convention: radians in [0, pi), counter-clockwise from the
image's +u axis with image up = -v (a horizontal line is 0, a vertical one pi/2).
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.fft
from numba import njit, prange

ORIENTATIONS = 32
KERNEL_SIZE = 17
#: Radius of :func:`tangent_bank`'s disc of taps, in tap spacings (the image bank's reach).
KERNEL_RADIUS = KERNEL_SIZE // 2 + 0.5
SIGMA_X, SIGMA_Y, WAVELENGTH = 1.8, 2.4, 4.0
COHERENCE_SIGMA = 2.0  # pixels


def _kernels(orientations: int) -> tuple[np.ndarray, list[np.ndarray]]:
    angles = np.arange(orientations) * np.pi / orientations
    kernels = []
    for angle in angles:
        # OpenCV's wave runs along theta and its stripes across it; a line at screen angle
        # `angle` (v down) is matched by a wave along angle + pi/2 in OpenCV's (x, y) frame.
        theta = -angle + np.pi / 2
        kernel = cv2.getGaborKernel((KERNEL_SIZE, KERNEL_SIZE), SIGMA_X, theta, WAVELENGTH,
                                    SIGMA_X / SIGMA_Y, 0.0, ktype=cv2.CV_32F)
        kernel -= kernel.mean()
        kernels.append(kernel / np.abs(kernel).sum())
    return angles, kernels


def bank_responses(signal: np.ndarray, kernels: list[np.ndarray]) -> np.ndarray:
    """The absolute correlation of ``signal`` with every kernel of the bank, by one FFT
    of the signal.

    What ``cv2.filter2D`` gives (correlation, reflected border ``BORDER_REFLECT_101``) up
    to the float32 FFT's rounding (about 1e-7 of the largest response, so a flat region's
    near-ties may peak at another orientation), faster for the 32 kernels of 17 x 17: the
    signal's spectrum is made once, not once per kernel.

    Parameters
    ----------
    signal : (H, W) float32
    kernels : list of (K, K) float32, K odd

    Returns
    -------
    (O, H, W) float32
    """
    half = kernels[0].shape[0] // 2
    height, width = signal.shape
    padded = cv2.copyMakeBorder(np.ascontiguousarray(signal, dtype=np.float32),
                                half, half, half, half, cv2.BORDER_REFLECT_101)
    shape = tuple(scipy.fft.next_fast_len(n, real=True) for n in padded.shape)
    spectrum = scipy.fft.rfft2(padded, shape)
    # Correlation is convolution with the kernel turned half a turn.
    flipped = np.stack(kernels)[:, ::-1, ::-1].astype(np.float32)
    responses = np.empty((len(kernels), height, width), np.float32)
    for k, kernel in enumerate(flipped):
        full = scipy.fft.irfft2(spectrum * scipy.fft.rfft2(kernel, shape), shape)
        # A kernel's response sits 2 * half later in the padded convolution.
        np.abs(full[2 * half:2 * half + height, 2 * half:2 * half + width], out=responses[k])
    return responses


def difference_of_gaussians(gray: np.ndarray, fine: float = 0.8, coarse: float = 4.0) -> np.ndarray:
    """Band-pass pre-filter that keeps strand-scale detail, (H, W) float32."""
    gray = gray.astype(np.float32)
    return cv2.GaussianBlur(gray, (0, 0), fine) - cv2.GaussianBlur(gray, (0, 0), coarse)


@njit(cache=True, parallel=True)
def _peaks(responses, angles, step):
    """Per pixel: sub-bin angle of the strongest response, and the spread around it.

    The angle is refined by a parabola through the peak and its two neighbours; the spread,
    sqrt(mean(angular distance x (peak - response)^2)), is Chai et al.'s confidence.
    """
    count, height, width = responses.shape
    angle = np.empty((height, width), np.float32)
    spread = np.empty((height, width), np.float32)
    for r in prange(height):
        for c in range(width):
            best = 0
            for k in range(1, count):
                if responses[k, r, c] > responses[best, r, c]:
                    best = k
            peak = responses[best, r, c]
            before = responses[(best - 1) % count, r, c]
            after = responses[(best + 1) % count, r, c]
            curvature = before - 2.0 * peak + after
            offset = 0.0
            if curvature < -1e-12:
                offset = min(0.5, max(-0.5, 0.5 * (before - after) / curvature))
            value = ((best + offset) * step) % np.pi
            angle[r, c] = value if value < np.pi - 1e-6 else 0.0
            total = 0.0
            for k in range(count):
                separation = abs(angles[k] - angles[best])
                separation = min(separation, np.pi - separation)
                total += separation * (peak - responses[k, r, c]) ** 2
            spread[r, c] = np.sqrt(total / count)
    return angle, spread


def orientation_field(image: np.ndarray, iterations: int = 2,
                      orientations: int = ORIENTATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Dominant strand orientation and its confidence per pixel.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB or (H, W) array
    iterations : int, default: 2
        Passes; each later pass filters the previous pass's confidence map, which
        strengthens coherent strands and suppresses noise (Chai et al. 2012).
    orientations : int, default: 32

    Returns
    -------
    angle : (H, W) float32, radians in [0, pi)
    confidence : (H, W) float32, in [0, 1]
    """
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    signal = difference_of_gaussians(gray)
    angles, kernels = _kernels(orientations)
    angle = spread = peak = None
    for _ in range(max(1, iterations)):
        responses = bank_responses(signal, kernels)
        angle, spread = _peaks(responses, angles, np.pi / orientations)
        peak = responses.max(axis=0)
        signal = spread
    # Confidence: how well the spread-weighted orientations agree over a small neighbourhood
    # (1 along clean strands, low in noise, where the per-pixel peaks point anywhere),
    # times a contrast term that trusts faint regions less.
    weight = spread.astype(np.float32)
    doubled_cos = cv2.GaussianBlur(weight * np.cos(2 * angle), (0, 0), COHERENCE_SIGMA)
    doubled_sin = cv2.GaussianBlur(weight * np.sin(2 * angle), (0, 0), COHERENCE_SIGMA)
    coherence = np.hypot(doubled_cos, doubled_sin) / (cv2.GaussianBlur(weight, (0, 0), COHERENCE_SIGMA) + 1e-12)
    strong = np.percentile(peak, 99) if peak.any() else 1.0
    contrast = np.clip(peak / max(0.1 * strong, 1e-12), 0.0, 1.0)
    confidence = np.clip(coherence * contrast, 0.0, 1.0).astype(np.float32)
    return angle, confidence


def tangent_bank(orientations: int = ORIENTATIONS, radius: float = KERNEL_RADIUS):
    """The Gabor bank on a disc of taps in a tangent plane, folded by its symmetry.

    The kernels are the image bank's (:func:`orientation_field`) in a right-handed frame
    ``(t, b)``: orientation ``phi`` is the line along ``cos(phi) t + sin(phi) b``; the wave
    runs across it. Each kernel is even, ``k(i, j) = k(-i, -j)``, so only half the taps are
    kept and the caller adds the two samples of each pair.

    Parameters
    ----------
    orientations : int, default: 32
    radius : float, default: 8.5
        Taps ``(i, j)`` with ``i^2 + j^2 <= radius^2`` (in sample spacings); the envelope is
        below 1 % of its peak beyond.

    Returns
    -------
    angles : (O,) float64, radians in [0, pi)
    taps : (P, 2) float64
        Half-disc taps ``(i, j)``, the centre ``(0, 0)`` first.
    weights : (O, P) float32
        Kernel value of each tap (the centre's once, the others' for one of the pair).
    """
    if not radius >= 1.0:
        raise ValueError(f"the Gabor disc's radius must be at least one tap, not {radius}")
    reach = int(np.floor(radius))
    i, j = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1), indexing="ij")
    inside = i ** 2 + j ** 2 <= radius ** 2
    i, j = i[inside].astype(np.float64), j[inside].astype(np.float64)
    half = (i > 0) | ((i == 0) & (j > 0))
    centre = (i == 0) & (j == 0)
    angles = np.arange(orientations) * np.pi / orientations
    taps = np.concatenate([[[0.0, 0.0]], np.stack([i[half], j[half]], axis=1)])
    weights = np.empty((orientations, len(taps)), np.float32)
    for k, phi in enumerate(angles):
        across = -i * np.sin(phi) + j * np.cos(phi)
        along = i * np.cos(phi) + j * np.sin(phi)
        kernel = (np.exp(-across ** 2 / (2 * SIGMA_X ** 2) - along ** 2 / (2 * SIGMA_Y ** 2))
                  * np.cos(2 * np.pi * across / WAVELENGTH))
        kernel -= kernel.mean()
        kernel /= np.abs(kernel).sum()
        weights[k, 0] = kernel[centre][0]
        weights[k, 1:] = kernel[half]
    return angles, taps, weights
