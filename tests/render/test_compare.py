"""compare.png's picture: the outlines of both masks over the photo."""

import numpy as np
import pytest

from hairstudio.render.compare import (INPUT_OUTLINE, RESULT_OUTLINE, compare_sheet,
                                       mask_outline)


def disc(size, radius, centre):
    rows, cols = np.mgrid[:size, :size]
    return (rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 <= radius ** 2


@pytest.mark.parametrize("thickness", [1, 2, 3, 5])
def test_an_outline_follows_the_boundary_at_every_thickness(thickness):
    mask = disc(120, 40, (60, 60))
    outline = mask_outline(mask, thickness)
    assert outline.any()
    # Only pixels near the boundary, on both sides of it, and all round the disc.
    rows, cols = np.nonzero(outline)
    distance = np.hypot(rows - 60, cols - 60)
    assert np.abs(distance - 40).max() <= max(thickness, 1) + 1
    assert (outline & mask).any() and (outline & ~mask).any()
    angles = np.arctan2(rows - 60, cols - 60)
    assert np.histogram(angles, bins=16, range=(-np.pi, np.pi))[0].min() > 0


@pytest.mark.parametrize("photo_height", [300, 512, 800, 1600])
def test_the_sheet_shows_both_outlines_for_photos_of_any_size(photo_height):
    # A 512-pixel photo (scikit-image's astronaut) drew no outline at all before.
    photo = np.full((photo_height, photo_height, 3), 128, np.uint8)
    scale = photo_height / 400
    input_mask = disc(photo_height, 120 * scale, (200 * scale, 200 * scale))
    result_mask = disc(photo_height, 100 * scale, (210 * scale, 200 * scale))
    sheet = compare_sheet([("front", photo, photo, input_mask, result_mask, 0.7)],
                          panel_height=400)
    assert sheet.shape[0] == 400
    third = sheet[:, -400:].astype(int)
    dimmed = np.array([0.65 * 128 + 0.35 * 255] * 3)
    for colour, radius in ((INPUT_OUTLINE, 120), (RESULT_OUTLINE, 100)):
        # Nearer the outline's colour than the dimmed photo's (the panel is resampled).
        near = (np.abs(third - np.array(colour)).sum(axis=2)
                < np.abs(third - dimmed).sum(axis=2))
        assert near.sum() > 2 * np.pi * radius, (colour, near.sum())
