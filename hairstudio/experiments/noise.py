"""Cameras the user got wrong: the camera-noise experiment's draws and the noisy cases."""

from __future__ import annotations

import dataclasses

import numpy as np

from hairstudio.core.capture import Capture
from hairstudio.stages.inputs.camera_fit import turned_camera


def noisy_camera(camera, kind: str, sigma: float, rng: np.random.Generator, centre):
    """``camera`` with noise of ``kind`` (``direction``, ``direction, refined`` or
    ``in-plane``) and size ``sigma``."""
    if kind.startswith("direction"):
        yaw, pitch = np.radians(rng.normal(0.0, sigma, 2))
        return turned_camera(camera, yaw, pitch, centre)
    P = camera.P.copy()
    shift = rng.normal(0.0, sigma / 100 * camera.height, 2)
    scale = 1.0 + rng.normal(0.0, sigma / 100)
    middle = np.array([(camera.width - 1) / 2, (camera.height - 1) / 2])
    P[:, :3] *= scale
    P[:, 3] = scale * (camera.P[:, 3] - middle) + middle + shift
    return type(camera)(camera.name, P, camera.direction, camera.width, camera.height)


def noisy_capture(capture, head, kind: str, sigma: float, seed: int) -> Capture:
    """``capture`` with every view's camera given noise of ``kind`` and ``sigma`` (one
    random draw of ``seed``, view after view); the photos and masks stay."""
    rng = np.random.default_rng(seed)
    centre = head.centre
    views = tuple(dataclasses.replace(view, camera=noisy_camera(view.camera, kind, sigma, rng,
                                                                 centre))
                  for view in capture.views)
    return Capture(views, capture.path)
