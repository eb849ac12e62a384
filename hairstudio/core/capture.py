"""The photographed views of one reconstruction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.camera import Camera


@dataclass(eq=False)
class View:
    """One photo with its camera.

    Parameters
    ----------
    name : str
        View name (``front``, ``back``, ``left``, ``right`` or another).
    camera : Camera
    image : (H, W, 3) uint8
        RGB photo.
    hair_mask : (H, W) bool or None
        The given hair mask; None when the ``segment`` stage must compute one.
    image_path, mask_path : str or None
        Where they came from, for messages.
    """

    name: str
    camera: Camera
    image: np.ndarray
    hair_mask: np.ndarray | None = None
    image_path: str | None = None
    mask_path: str | None = None


@dataclass(eq=False)
class Capture:
    """All views of a reconstruction, in file order.

    Parameters
    ----------
    views : tuple of View
    path : str or None
        The ``cameras.json`` they were read from.
    """

    views: tuple[View, ...]
    path: str | None = None

    def __iter__(self):
        return iter(self.views)

    def __len__(self) -> int:
        return len(self.views)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.views]

    def view(self, name: str) -> View:
        for v in self.views:
            if v.name == name:
                return v
        raise KeyError(name)

    @property
    def cameras(self) -> dict[str, Camera]:
        return {v.name: v.camera for v in self.views}
