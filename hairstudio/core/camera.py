"""Orthographic cameras (DESIGN.md, "Views and cameras").

A camera maps a world point ``X`` (metres) to a pixel ``(u, v) = P @ (X, 1)``: ``u`` is the
column, ``v`` the row, pixel centres at whole numbers, ``(0, 0)`` the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The view direction (camera toward subject) of each standard view, world frame.
STANDARD_VIEWS: dict[str, tuple[float, float, float]] = {
    "front": (0.0, 0.0, -1.0),
    "back": (0.0, 0.0, 1.0),
    "left": (-1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
}

#: The four 45-degree diagonals between the standard views, used by evaluation.
DIAGONAL_VIEWS: dict[str, tuple[float, float, float]] = {
    "front_left": (-np.sqrt(0.5), 0.0, -np.sqrt(0.5)),
    "front_right": (np.sqrt(0.5), 0.0, -np.sqrt(0.5)),
    "back_left": (-np.sqrt(0.5), 0.0, np.sqrt(0.5)),
    "back_right": (np.sqrt(0.5), 0.0, np.sqrt(0.5)),
}

_WORLD_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, eq=False)
class Camera:
    """An orthographic camera of one view.

    Parameters
    ----------
    name : str
        The view's name (``front``, ``back``, ``left``, ``right`` or any other).
    P : (2, 4) float64
        World (metres, homogeneous) to pixel matrix.
    direction : (3,) float64
        Unit vector the camera looks along, orthogonal to both rows of ``P[:, :3]``.
    width, height : int
        Image size in pixels.
    """

    name: str
    P: np.ndarray
    direction: np.ndarray
    width: int
    height: int
    _pinv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        P = np.asarray(self.P, dtype=np.float64).reshape(2, 4)
        direction = np.asarray(self.direction, dtype=np.float64).reshape(3)
        direction = direction / np.linalg.norm(direction)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "_pinv", np.linalg.pinv(P[:, :3]))

    @classmethod
    def standard(cls, name: str, scale: float, centre, width: int = 800, height: int = 800,
                 direction=None, principal=None) -> "Camera":
        """Build a standard view.

        Parameters
        ----------
        name : str
            View name; its direction comes from :data:`STANDARD_VIEWS` (or
            :data:`DIAGONAL_VIEWS`) unless ``direction`` is given.
        scale : float
            Pixels per metre.
        centre : (3,) float, metres
            World point that lands on ``principal``.
        width, height : int
            Image size in pixels.
        direction : (3,) float, optional
            View direction; must not be parallel to +y.
        principal : (2,) float, optional
            Pixel of ``centre``; default the image centre.
        """
        if direction is None:
            direction = STANDARD_VIEWS.get(name) or DIAGONAL_VIEWS[name]
        direction = np.asarray(direction, dtype=np.float64)
        direction = direction / np.linalg.norm(direction)
        right = np.cross(direction, _WORLD_UP)
        right /= np.linalg.norm(right)
        up = np.cross(right, direction)
        if principal is None:
            principal = ((width - 1) / 2.0, (height - 1) / 2.0)
        centre = np.asarray(centre, dtype=np.float64)
        P = np.zeros((2, 4))
        P[0, :3] = scale * right
        P[1, :3] = -scale * up
        P[0, 3] = principal[0] - P[0, :3] @ centre
        P[1, 3] = principal[1] - P[1, :3] @ centre
        return cls(name, P, direction, int(width), int(height))

    @property
    def right(self) -> np.ndarray:
        """(3,) unit world vector of the image's +u (column) direction."""
        return self.P[0, :3] / np.linalg.norm(self.P[0, :3])

    @property
    def up(self) -> np.ndarray:
        """(3,) unit world vector of the image's up (-v) direction."""
        return -self.P[1, :3] / np.linalg.norm(self.P[1, :3])

    @property
    def pixels_per_metre(self) -> float:
        """Mean scale of the two image axes, pixels per metre."""
        return float(np.linalg.norm(self.P[:, :3], axis=1).mean())

    def project(self, points) -> np.ndarray:
        """Project world points to pixels.

        Parameters
        ----------
        points : (N, 3) float, metres

        Returns
        -------
        (N, 2) float64
            ``(u, v)`` pixel coordinates.
        """
        points = np.asarray(points, dtype=np.float64)
        return points @ self.P[:, :3].T + self.P[:, 3]

    def depth(self, points) -> np.ndarray:
        """Distance along ``direction`` (metres, larger is farther from the camera).

        Parameters
        ----------
        points : (N, 3) float, metres

        Returns
        -------
        (N,) float64
        """
        return np.asarray(points, dtype=np.float64) @ self.direction

    def unproject(self, pixels) -> tuple[np.ndarray, np.ndarray]:
        """The ray of world points that project to each pixel.

        Parameters
        ----------
        pixels : (N, 2) float
            ``(u, v)`` pixel coordinates.

        Returns
        -------
        origins : (N, 3) float64, metres
            The point of each ray at depth 0 (the plane through the world origin).
        direction : (3,) float64
            The direction shared by all rays (:attr:`direction`).
        """
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        origins = (pixels - self.P[:, 3]) @ self._pinv.T
        origins -= np.outer(origins @ self.direction, self.direction)
        return origins, self.direction.copy()

    def project_directions(self, vectors) -> np.ndarray:
        """Image-space (du, dv) of world direction vectors (no translation).

        Parameters
        ----------
        vectors : (N, 3) float

        Returns
        -------
        (N, 2) float64
        """
        return np.asarray(vectors, dtype=np.float64) @ self.P[:, :3].T

    def image_offsets_to_world(self, offsets) -> np.ndarray:
        """World vectors in the image plane that move a point by pixel ``offsets``.

        Parameters
        ----------
        offsets : (N, 2) float, pixels

        Returns
        -------
        (N, 3) float64, metres
        """
        return np.asarray(offsets, dtype=np.float64).reshape(-1, 2) @ self._pinv.T

    def with_P(self, P) -> "Camera":
        """A copy with another projection matrix (same name, direction and size)."""
        return Camera(self.name, np.asarray(P, dtype=np.float64), self.direction.copy(),
                      self.width, self.height)

    def __repr__(self) -> str:
        return (f"Camera({self.name!r}, {self.width}x{self.height}, "
                f"direction={np.round(self.direction, 3).tolist()})")
