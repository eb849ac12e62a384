"""2D hair orientation of an image with a Gabor filter bank (Chai et al. 2012).

Angles follow the renderer's convention: radians in [0, pi), counter-clockwise from the
image's +u axis with image up = -v (a horizontal line is 0, a vertical one pi/2).
"""

from __future__ import annotations

import cv2
import numpy as np

ORIENTATIONS = 32
KERNEL_SIZE = 17
SIGMA_X, SIGMA_Y, WAVELENGTH = 1.8, 2.4, 4.0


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


def difference_of_gaussians(gray: np.ndarray, fine: float = 0.8, coarse: float = 4.0) -> np.ndarray:
    """Band-pass pre-filter that keeps strand-scale detail, (H, W) float32."""
    gray = gray.astype(np.float32)
    return cv2.GaussianBlur(gray, (0, 0), fine) - cv2.GaussianBlur(gray, (0, 0), coarse)


def _refine_peak(responses: np.ndarray, best: np.ndarray, step: float) -> np.ndarray:
    """Sub-bin angle of the response peak by a parabola through its two neighbours."""
    count = responses.shape[0]
    at = lambda k: np.take_along_axis(responses, (k % count)[None], axis=0)[0]
    before, peak, after = at(best - 1), at(best), at(best + 1)
    curvature = before - 2 * peak + after
    offset = np.where(curvature < -1e-12, 0.5 * (before - after) / np.where(curvature < -1e-12, curvature, -1.0), 0.0)
    return np.mod((best + np.clip(offset, -0.5, 0.5)) * step, np.pi).astype(np.float32)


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
    angle = confidence = None
    for _ in range(max(1, iterations)):
        responses = np.stack([np.abs(cv2.filter2D(signal, cv2.CV_32F, k)) for k in kernels])
        best = responses.argmax(axis=0)
        best_response = np.take_along_axis(responses, best[None], axis=0)[0]
        # Confidence: how sharply the response peaks (the spread around the maximum).
        separation = np.abs(angles[:, None, None] - angles[best][None])
        separation = np.minimum(separation, np.pi - separation)
        spread = np.sqrt((separation * (best_response[None] - responses) ** 2).mean(axis=0))
        angle = _refine_peak(responses, best, np.pi / orientations)
        confidence = spread
        signal = spread.astype(np.float32)
    scale = np.percentile(confidence, 99) if confidence.any() else 1.0
    confidence = np.clip(confidence / max(scale, 1e-12), 0.0, 1.0).astype(np.float32)
    return angle, confidence
