"""Reading and writing images (PNG, JPEG) with clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from hairstudio.core.errors import InputError


def read_image(path) -> np.ndarray:
    """Read a colour image.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    (H, W, 3) uint8
        RGB.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "image file not found")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(path, "not a readable image (PNG or JPEG expected)")
    return np.ascontiguousarray(image[..., ::-1])


def read_mask(path) -> np.ndarray:
    """Read a hair mask: non-zero pixels (in any channel) are hair.

    Returns
    -------
    (H, W) bool
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "mask file not found")
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise InputError(path, "not a readable image (a PNG mask expected)")
    if mask.ndim == 3:
        channels = mask[..., :3] if mask.shape[2] >= 3 else mask
        mask = channels.max(axis=2)
    return mask > 0


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W) bool/uint8 or (H, W, 3) uint8 RGB image."""
    image = np.asarray(image)
    if image.dtype == bool:
        image = image.astype(np.uint8) * 255
    if image.ndim == 3:
        image = np.ascontiguousarray(image[..., ::-1])
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise ValueError("PNG encoding failed")
    return data.tobytes()


def write_png(path, image: np.ndarray) -> None:
    """Write an image as PNG, atomically (a temporary name, then a rename).

    Parameters
    ----------
    path : str or os.PathLike
    image : (H, W) bool or uint8, or (H, W, 3) uint8 RGB
    """
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    partial.write_bytes(encode_png(image))
    os.replace(partial, path)
