"""Is a hair mask plausible? Refusals and warnings about the masks a capture comes with.

A mask with no hair pixel, or one that covers (nearly) the whole photo, cannot be a hair
mask: both are refused with an :class:`~hairstudio.core.errors.InputError` naming the file
(a white or inverted PNG is the usual mistake). Content that loads but looks wrong gets an
:class:`~hairstudio.core.errors.InputWarning` naming the file: a mask touching all four
borders of its photo (the hair is cut by the frame on every side, or the mask is inverted),
or a view whose mask is far smaller, relative to its photo, than the other views' (a mask
of another person, or of a crop).
"""

from __future__ import annotations

import numpy as np

from hairstudio.core.errors import InputError, warn_input

#: A mask covering more than this share of its photo is refused like an empty one.
FULL_MASK_FRACTION = 0.98
#: A view whose mask covers less than this share of the median of the other views' covered
#: shares gets a warning (on the bundled sample the smallest, the front, is 0.55 of it).
SMALL_MASK_RATIO = 0.2


def check_hair_mask(path, mask: np.ndarray) -> None:
    """Refuse an empty or (nearly) full hair mask; warn when it touches all four borders.

    Parameters
    ----------
    path : str or os.PathLike or None
        The mask's file, named in the message.
    mask : (H, W) bool

    Raises
    ------
    InputError
        When no pixel is hair, or more than :data:`FULL_MASK_FRACTION` of them are.
    """
    if not mask.any():
        raise InputError(path, "the hair mask is empty (no non-zero pixel)")
    covered = float(mask.mean())
    if covered > FULL_MASK_FRACTION:
        raise InputError(path, f"the hair mask covers {100 * covered:.1f} % of the photo: that is "
                               "not a hair mask (white or inverted?); hair is non-zero, the rest zero")
    if mask[0].any() and mask[-1].any() and mask[:, 0].any() and mask[:, -1].any():
        warn_input(path, "the hair mask touches all four borders of the photo (inverted, or the "
                         "hair cut by the frame on every side?)")


def check_mask_areas(masks: dict, paths: dict) -> None:
    """Warn about a view whose mask is far smaller than the others' (shares of each photo).

    Parameters
    ----------
    masks : dict of str to (H, W) bool
        By view, at least two views to compare.
    paths : dict of str to str
        The mask file of each view, for the message.
    """
    if len(masks) < 2:
        return
    shares = {name: float(mask.mean()) for name, mask in masks.items()}
    for name, share in shares.items():
        others = [s for other, s in shares.items() if other != name]
        median = float(np.median(others))
        if median > 0 and share < SMALL_MASK_RATIO * median:
            warn_input(paths.get(name), f"the {name} mask covers {100 * share:.1f} % of its photo, "
                                        f"far less than the other views' ({100 * median:.1f} %): "
                                        "a mask of another photo, or a crop?")
