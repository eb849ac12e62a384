"""``photo_orientation``: each photo's 2D hair orientation, for the curls from the photos.

The Gabor bank of :mod:`hairstudio.stages.orientation.gabor` over each hair mask's bounding
box, as ``(cos, sin)`` of twice the angle times the confidence (angles of lines, which
average without the pi ambiguity). It needs only the photos and the masks, so the pipeline
runs it beside the shape and texture stages (:attr:`~hairstudio.core.stage.Stage.background`)
and ``refine`` finds it done; an edit of ``refine`` does not redo it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.parallel import each_view_in_parallel
from hairstudio.core.stage import Progress, Stage
from hairstudio.stages.orientation.gabor import ORIENTATIONS
from hairstudio.stages.orientation.orient import orientation_in_mask


@dataclass(frozen=True)
class PhotoOrientationParams:
    """Parameters of ``photo_orientation``.

    Attributes
    ----------
    iterations : int, default: 1
        Passes of the Gabor bank; each later one filters the previous one's confidence.
    orientations : int, default: 32
        Orientations of the bank (the peak is refined between them).
    """

    iterations: int = 1
    orientations: int = ORIENTATIONS


def view_orientations(capture, masks, iterations: int = 1) -> dict:
    """Per view ``(cos, sin)`` of twice the photo's Gabor angle, times its confidence.

    Parameters
    ----------
    capture : Capture
    masks : dict of str to (H, W) bool
    iterations : int, default: 1

    Returns
    -------
    dict of str to (2, H, W) float32
        Zero outside the hair mask; in ``masks``' order.
    """
    return dict(zip(masks, each_view_in_parallel(
        lambda name: doubled_orientation(capture.view(name).image, masks[name], iterations),
        list(masks))))


def doubled_orientation(image: np.ndarray, hair_mask: np.ndarray, iterations: int,
                        orientations: int = ORIENTATIONS) -> np.ndarray:
    """(2, H, W) float32 ``(cos, sin)`` of twice one photo's Gabor angle times its
    confidence, zero outside ``hair_mask``."""
    angle, confidence = orientation_in_mask(image, hair_mask, iterations,
                                            orientations=orientations)
    weight = np.where(hair_mask, np.clip(confidence, 0.0, 1.0), 0.0).astype(np.float32)
    return np.stack([weight * np.cos(2 * angle), weight * np.sin(2 * angle)])


class PhotoOrientation(Stage):
    """The photos' Gabor orientation in their hair masks (on a worker thread)."""

    name, version = "photo_orientation", 2
    inputs = ("capture", "masks")
    Params = PhotoOrientationParams
    background = True

    def run(self, inputs, params: PhotoOrientationParams):
        capture, masks = inputs["capture"], inputs["masks"]
        views = {}
        # A view at a time, with a yield between: on its worker thread a cancel waits for
        # one photo at most (0.3-0.5 s), not four.
        for step, name in enumerate(masks):
            yield Progress(step / len(masks), f"Gabor orientation of the {name} photo")
            views[name] = doubled_orientation(capture.view(name).image, masks[name],
                                              params.iterations, params.orientations)
        return views
