"""Any photo in: EXIF orientation, bit depths, alpha, formats, very large and tiny photos."""

import numpy as np
import pytest
from PIL import Image

from hairstudio.core.errors import InputError
from hairstudio.photos.loading import read_photo


def _gradient(width, height):
    u = np.linspace(0, 255, width)[None, :].repeat(height, 0)
    v = np.linspace(0, 255, height)[:, None].repeat(width, 1)
    return np.stack([u, v, 255 - u], axis=2).astype(np.uint8)


def test_exif_orientation_is_applied(tmp_path):
    rgb = _gradient(120, 80)
    image = Image.fromarray(rgb)
    exif = image.getexif()
    exif[0x0112] = 6  # "rotate 90 degrees clockwise to view"
    image.save(tmp_path / "phone.jpg", exif=exif, quality=95)
    photo = read_photo(tmp_path / "phone.jpg")
    assert photo.shape == (120, 80, 3)  # portrait once turned upright
    # Turned clockwise: the stored image's left column is now the top row.
    assert np.abs(photo[0, :, :].astype(int) - rgb[::-1, 0, :].astype(int)).mean() < 8


@pytest.mark.parametrize("suffix", ["png", "webp", "tiff"])
def test_formats_and_grey_and_alpha(tmp_path, suffix):
    rgb = _gradient(100, 90)
    Image.fromarray(rgb).save(tmp_path / f"rgb.{suffix}")
    assert read_photo(tmp_path / f"rgb.{suffix}").shape == (90, 100, 3)
    Image.fromarray(rgb[..., 0]).save(tmp_path / f"grey.{suffix}")
    grey = read_photo(tmp_path / f"grey.{suffix}")
    assert grey.shape == (90, 100, 3) and (grey[..., 0] == grey[..., 2]).all()
    rgba = np.dstack([rgb, np.full((90, 100), 0, np.uint8)])
    Image.fromarray(rgba, "RGBA").save(tmp_path / f"clear.{suffix}")
    assert (read_photo(tmp_path / f"clear.{suffix}") == 255).all()  # laid over white


def test_sixteen_bit_grey(tmp_path):
    values = (np.linspace(0, 65535, 100 * 80).reshape(80, 100)).astype(np.uint16)
    Image.fromarray(values).save(tmp_path / "deep.png")
    photo = read_photo(tmp_path / "deep.png")
    assert photo.dtype == np.uint8 and photo[0, 0, 0] == 0 and photo[-1, -1, 0] == 255


def test_large_photo_scaled_to_the_working_size(tmp_path):
    Image.fromarray(_gradient(3000, 2000)).save(tmp_path / "big.jpg", quality=90)
    assert read_photo(tmp_path / "big.jpg", working_size=1200).shape == (800, 1200, 3)
    assert read_photo(tmp_path / "big.jpg", working_size=4000).shape == (2000, 3000, 3)


def test_bad_files(tmp_path):
    (tmp_path / "notes.jpg").write_text("not a photo")
    Image.fromarray(np.zeros((1, 1, 3), np.uint8)).save(tmp_path / "dot.png")
    for name, words in (("notes.jpg", "not a readable image"), ("dot.png", "only 1x1"),
                        ("missing.png", "not found")):
        with pytest.raises(InputError) as error:
            read_photo(tmp_path / name)
        assert name in str(error.value) and words in str(error.value)


@pytest.mark.parametrize("suffix", ["png", "tiff"])
def test_sixteen_bit_colour(tmp_path, suffix):
    import cv2

    values = np.zeros((80, 100, 3), np.uint16)
    values[..., 2] = 65535  # red (OpenCV writes BGR)
    values[..., 1] = 32896  # half green
    cv2.imwrite(str(tmp_path / f"deep.{suffix}"), values)
    photo = read_photo(tmp_path / f"deep.{suffix}")
    assert photo.dtype == np.uint8
    assert abs(int(photo[0, 0, 0]) - 255) <= 1 and abs(int(photo[0, 0, 1]) - 128) <= 1
    assert photo[0, 0, 2] == 0
