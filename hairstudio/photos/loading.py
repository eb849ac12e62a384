"""Any photo to an RGB array of the working size.

Photos come from phones and the Internet: JPEG, PNG, WebP or TIFF, 8 or 16 bits, grey, RGB
or RGBA, rotated by an EXIF tag, up to tens of megapixels. Pillow reads them all; the EXIF
orientation is applied, transparent pixels are laid over white, and a photo whose longest
side exceeds :data:`WORKING_SIZE` is scaled down (a JPEG is decoded at a reduced scale
straight away, which makes a 12-megapixel photo about four times quicker to read).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from hairstudio.core.errors import InputError

#: Longest side of a project's photos, pixels; larger photos are scaled down to it.
WORKING_SIZE = 1200

#: Smallest side a photo may have, pixels: below it there is no face or hair to see.
MIN_SIZE = 64


def read_photo(path, working_size: int = WORKING_SIZE) -> np.ndarray:
    """Read a photo as 8-bit RGB, upright, at most ``working_size`` pixels on its longest side.

    Parameters
    ----------
    path : str or os.PathLike
        A JPEG, PNG, WebP or TIFF file (anything Pillow reads).
    working_size : int, default: WORKING_SIZE
        Longest side of the result, pixels; smaller photos keep their size.

    Returns
    -------
    (H, W, 3) uint8
        RGB, the EXIF orientation applied.

    Raises
    ------
    InputError
        When the file is missing, is not an image, or is smaller than :data:`MIN_SIZE`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "photo not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                _check_size(path, image.size)
                if image.format == "JPEG":
                    # DCT scaling: decode at 1/2, 1/4 or 1/8 while still above the working size.
                    image.draft("RGB", _draft_size(image.size, working_size))
                image = ImageOps.exif_transpose(image)
                rgb = _to_rgb8(image)
    except InputError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise InputError(path, f"not a readable image ({_short(error)})") from None
    _check_size(path, rgb.shape[1::-1])
    return scale_to_working_size(rgb, working_size)


def scale_to_working_size(rgb: np.ndarray, working_size: int = WORKING_SIZE) -> np.ndarray:
    """``rgb`` scaled down (area averaging) so that its longest side is ``working_size``."""
    height, width = rgb.shape[:2]
    longest = max(height, width)
    if longest <= working_size:
        return np.ascontiguousarray(rgb)
    factor = working_size / longest
    size = (max(1, round(width * factor)), max(1, round(height * factor)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def _check_size(path: Path, size) -> None:
    width, height = size
    if min(width, height) < MIN_SIZE:
        raise InputError(path, f"the photo is only {width}x{height} pixels (at least "
                               f"{MIN_SIZE}x{MIN_SIZE} needed)")


def _draft_size(size, working_size: int) -> tuple[int, int]:
    factor = working_size / max(size)
    return (max(1, int(size[0] * factor)), max(1, int(size[1] * factor)))


def _to_rgb8(image: Image.Image) -> np.ndarray:
    """8-bit RGB of any Pillow mode: 16-bit grey scaled, alpha laid over white."""
    if image.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
        values = np.asarray(image, dtype=np.float64)
        top = 65535.0 if image.mode != "F" and values.max() > 255 else max(255.0, 1.0)
        if image.mode == "F":
            top = max(float(values.max()), 1e-12)
        grey = np.clip(values / top * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    if image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info):
        image = image.convert("RGBA")
        white = Image.new("RGBA", image.size, (255, 255, 255, 255))
        image = Image.alpha_composite(white, image)
    return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()


def _short(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
