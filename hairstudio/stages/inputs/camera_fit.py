"""Turning a view's camera until the reference bust's outline fits the photo's.

A photo shows the person, not only the hair: where the background is plain, the person's
outline (hair, face, neck and shoulders) is the pixels that differ from it. Through the
right camera, the reference head and bust drawn together with the photo's hair mask cover
that outline; through a camera turned by some degrees they do not (the shoulders narrow
and shift, the chin and neck move). :func:`fit_view_direction` searches the yaw and pitch
of the view direction about the head, coarse to fine, for the best overlap. The search
runs on a copy of the bust decimated to a few thousand triangles and on images about 200
pixels across: silhouettes at that size do not need more.

A photo whose border is not one plain colour gives no outline (:func:`person_silhouette`
returns None) and its camera is kept. So is a camera that the search cannot improve by a
clear margin: correct cameras stay exactly as they are.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.mesh import TriangleMesh
from hairstudio.render import render_mesh_mask

#: Largest colour difference (8-bit, per channel) of a background pixel from the border's.
BACKGROUND_TOLERANCE = 14
#: Share of the border that must be within the tolerance for the background to be plain.
PLAIN_BORDER = 0.97
#: The part of the left and right edges (from the top) that counts as the border.
UPPER_SIDES = 0.4
#: Image size of the search, pixels across.
SEARCH_SIZE = 200
#: Triangles of the decimated bust.
SEARCH_FACES = 8000
#: (half range, step) in degrees of the search's later rounds, around the best so far.
FINE_ROUNDS = ((8.0, 2.0), (2.0, 0.5))


@dataclass(frozen=True)
class DirectionFit:
    """What :func:`fit_view_direction` found for one view.

    Attributes
    ----------
    yaw_degrees, pitch_degrees : float
        The turn of the view direction (about the vertical axis, then about the camera's
        right axis, through the head's centre); 0 when the camera is kept.
    iou_before, iou_after : float
        Overlap of the drawn bust and hair mask with the person's outline, through the
        given camera and through the turned one (equal when it is kept).
    accepted : bool
        The turn is applied.
    reason : str
        One line for the user.
    """

    yaw_degrees: float
    pitch_degrees: float
    iou_before: float
    iou_after: float
    accepted: bool
    reason: str


def turned_camera(camera: Camera, yaw: float, pitch: float, centre) -> Camera:
    """``camera`` with its view direction turned about ``centre``.

    Parameters
    ----------
    camera : Camera
    yaw, pitch : float, radians
        About the world's vertical axis, then about the camera's right axis.
    centre : (3,) float, metres
        Stays where it was in the image.
    """
    from scipy.spatial.transform import Rotation

    turn = (Rotation.from_rotvec(yaw * np.array([0.0, 1.0, 0.0]))
            * Rotation.from_rotvec(pitch * camera.right)).as_matrix()
    centre = np.asarray(centre, dtype=np.float64)
    P = camera.P.copy()
    P[:, :3] = camera.P[:, :3] @ turn.T
    P[:, 3] = camera.P[:, 3] + (camera.P[:, :3] - P[:, :3]) @ centre
    return Camera(camera.name, P, turn @ camera.direction, camera.width, camera.height)


def person_silhouette(image: np.ndarray) -> np.ndarray | None:
    """The pixels that differ from a plain background, or None when it is not plain.

    Parameters
    ----------
    image : (H, W, 3) or (H, W, 4) uint8

    Returns
    -------
    (H, W) bool or None
        None when fewer than :data:`PLAIN_BORDER` of the border pixels (the top edge and
        the upper :data:`UPPER_SIDES` of the sides) are within :data:`BACKGROUND_TOLERANCE`
        of their median colour (a room, a street: no outline).
    """
    rgb = np.asarray(image)[..., :3].astype(np.int16)
    # The top edge and the upper part of the sides: the shoulders run out of the frame below.
    side = max(2, int(UPPER_SIDES * rgb.shape[0]))
    border = np.concatenate([rgb[0], rgb[1:side, 0], rgb[1:side, -1]])
    background = np.median(border, axis=0)
    if np.mean(np.abs(border - background).max(axis=1) <= BACKGROUND_TOLERANCE) < PLAIN_BORDER:
        return None
    person = (np.abs(rgb - background).max(axis=2) > BACKGROUND_TOLERANCE).astype(np.uint8)
    # Specks of noise are not the person; small holes (a highlight as bright as the wall) are.
    kernel = np.ones((3, 3), np.uint8)
    person = cv2.morphologyEx(person, cv2.MORPH_OPEN, kernel)
    person = cv2.morphologyEx(person, cv2.MORPH_CLOSE, kernel)
    return person.astype(bool)


@functools.lru_cache(maxsize=2)
def _search_mesh(vertices_bytes: bytes, faces_bytes: bytes, n_vertices: int) -> TriangleMesh:
    import igl

    vertices = np.frombuffer(vertices_bytes, dtype=np.float64).reshape(n_vertices, 3)
    faces = np.frombuffer(faces_bytes, dtype=np.int64).reshape(-1, 3)
    if len(faces) <= SEARCH_FACES:
        return TriangleMesh(vertices.copy(), faces.copy())
    decimated = igl.decimate(vertices, faces, SEARCH_FACES)
    return TriangleMesh(np.asarray(decimated[0], np.float64), np.asarray(decimated[1], np.int64))


def search_mesh(occluder: TriangleMesh) -> TriangleMesh:
    """``occluder`` decimated to about :data:`SEARCH_FACES` triangles (kept per mesh)."""
    vertices = np.ascontiguousarray(occluder.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(occluder.faces, dtype=np.int64)
    return _search_mesh(vertices.tobytes(), faces.tobytes(), len(vertices))


def _shrunk(camera: Camera, factor: float) -> Camera:
    # The same view in an image ``factor`` times the size (pixel centres stay centres).
    P = camera.P * factor
    P[:, 3] += 0.5 * factor - 0.5
    return Camera(camera.name, P, camera.direction, max(1, round(camera.width * factor)),
                  max(1, round(camera.height * factor)))


def _small(mask: np.ndarray, shape) -> np.ndarray:
    return cv2.resize(mask.astype(np.uint8) * 255, (shape[1], shape[0]),
                      interpolation=cv2.INTER_AREA) >= 128


def fit_view_direction(camera: Camera, hair_mask: np.ndarray, person: np.ndarray,
                       occluder: TriangleMesh, centre, range_degrees: float = 40.0,
                       coarse_step: float = 8.0, min_gain: float = 0.003,
                       min_iou: float = 0.9) -> DirectionFit:
    """The yaw and pitch that make the bust and hair mask cover the person's outline best.

    Parameters
    ----------
    camera : Camera
    hair_mask : (H, W) bool
    person : (H, W) bool
        From :func:`person_silhouette`.
    occluder : TriangleMesh
        The head and its body (``HeadModel.occluder``).
    centre : (3,) float, metres
        The head's centre: the turns are about it.
    range_degrees : float, default: 40
        Largest turn tried, each way, in yaw and in pitch.
    coarse_step : float, default: 8
        Grid step of the first round, degrees; two finer rounds follow (2 and 0.5 degrees).
    min_gain : float, default: 0.003
        The turn is applied only when it raises the overlap (IoU) by at least this.
    min_iou : float, default: 0.9
        ... and the overlap it reaches is at least this (a poor fit says the bust or the
        outline is not to be trusted).

    Returns
    -------
    DirectionFit
    """
    factor = SEARCH_SIZE / max(camera.width, camera.height)
    small = _shrunk(camera, factor)
    shape = (small.height, small.width)
    target, hair = _small(person, shape), _small(hair_mask, shape)
    mesh = search_mesh(occluder)
    scores: dict = {}

    def score(yaw: float, pitch: float) -> float:
        key = (round(yaw, 3), round(pitch, 3))
        if key not in scores:
            view = turned_camera(small, np.radians(yaw), np.radians(pitch), centre)
            drawn = render_mesh_mask(mesh, view) | hair
            scores[key] = float((drawn & target).sum() / max((drawn | target).sum(), 1))
        return scores[key]

    before = score(0.0, 0.0)
    best = (before, 0.0, 0.0)
    # A coarse grid over the whole range, then finer ones around the best so far.
    rounds = [np.arange(-range_degrees, range_degrees + 1e-9, coarse_step)]
    rounds += [np.arange(-half, half + 1e-9, step) for half, step in FINE_ROUNDS]
    for offsets in rounds:
        yaw0, pitch0 = best[1], best[2]
        for dy in offsets:
            for dp in offsets:
                yaw = float(np.clip(yaw0 + dy, -range_degrees, range_degrees))
                pitch = float(np.clip(pitch0 + dp, -range_degrees, range_degrees))
                value = score(yaw, pitch)
                if value > best[0]:
                    best = (value, yaw, pitch)
    after, yaw, pitch = best
    if after - before < min_gain:
        return DirectionFit(0.0, 0.0, before, before, False,
                            f"kept (the best turn gains {after - before:.3f} IoU)")
    if after < min_iou:
        return DirectionFit(0.0, 0.0, before, before, False,
                            f"kept (the best turn's outline IoU is {after:.3f}, under {min_iou})")
    return DirectionFit(yaw, pitch, before, after, True,
                        f"turned by yaw {yaw:+.1f}, pitch {pitch:+.1f} degrees (outline IoU "
                        f"{before:.3f} -> {after:.3f})")
