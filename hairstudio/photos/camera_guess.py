"""First-guess cameras: the reference head fitted to the face, else to the silhouette.

With a face, the reference head's landmarks (eye corners, nose tip, mouth, chin) are
projected for every candidate view direction (a yaw, every 2 degrees) and fitted to the
detected landmarks by a 2D similarity (Umeyama's least squares: scale, roll, shift); the
direction with the smallest residual wins. Without a face (the back, a profile) the
silhouette places the head: its crown is the silhouette's top less the hair's thickness
there (measured in the views with a face, else 12 mm), a profile's nose tip is the
silhouette's front-most point at face height, the back's centre is the middle of the
head's rows; the scale comes from the views with a face, since photos taken together
share their distance (else from the silhouette's width).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from hairstudio.core.camera import STANDARD_VIEWS, Camera
from hairstudio.photos.calibration import load_landmarks
from hairstudio.photos.detect import Face

#: MediaPipe face-mesh indices of each fitted landmark (a mean where several are given).
LANDMARK_INDICES = {
    "right_eye_outer": (33,), "right_eye_inner": (133,),
    "left_eye_inner": (362,), "left_eye_outer": (263,),
    "nose_tip": (1,), "mouth": (13, 14), "chin": (152,),
}

#: Nominal yaw of each standard view, degrees: the camera direction is
#: ``(-sin yaw, 0, -cos yaw)``, so 0 is the front and +90 the subject's left side.
VIEW_YAW = {"front": 0.0, "left": 90.0, "right": -90.0, "back": 180.0}

#: A landmark fit within this many degrees of a standard view's yaw, or of no roll, snaps
#: to it when the snapped fit's misfit is at most SNAP_TOLERANCE times the fit before
#: (the yaw first, then the roll on the yaw kept).
SNAP_DEGREES = 6.0
SNAP_TOLERANCE = 1.3

#: Hair over the crown assumed when no view with a face measured it, metres.
DEFAULT_HAIR_THICKNESS = 0.012

#: Head width assumed to find the scale from the silhouette alone (hair included), metres.
SILHOUETTE_HEAD_WIDTH = 0.19


@dataclass(frozen=True)
class CameraGuess:
    """A first-guess camera and how it was found.

    Attributes
    ----------
    camera : Camera
    yaw_degrees : float
        The view direction's yaw (:data:`VIEW_YAW`'s convention).
    roll_degrees : float
        Image-plane rotation, degrees, counter-clockwise.
    method : str
        How it was found, as words: ``"the face landmarks"``, ``"the face box"`` (Haar),
        ``"the profile's silhouette"``, ``"the back's silhouette"`` or ``"the silhouette
        (no face)"``.
    residual : float
        RMS landmark misfit, metres (0 without landmarks).
    """

    camera: Camera
    yaw_degrees: float
    roll_degrees: float
    method: str
    residual: float = 0.0


def yaw_direction(yaw_degrees: float) -> np.ndarray:
    """(3,) unit view direction of a yaw, degrees."""
    yaw = np.radians(yaw_degrees)
    return np.array([-np.sin(yaw), 0.0, -np.cos(yaw)])


def view_of_yaw(yaw_degrees: float) -> str:
    """The standard view nearest a yaw: front within 45 degrees, then left / right / back."""
    yaw = (yaw_degrees + 180.0) % 360.0 - 180.0
    if abs(yaw) <= 45.0:
        return "front"
    if abs(yaw) >= 135.0:
        return "back"
    return "left" if yaw > 0 else "right"


@functools.lru_cache(maxsize=4)
def reference_landmarks(head_mesh) -> dict[str, np.ndarray]:
    """The reference head's landmarks, metres, read off its front surface.

    Returns
    -------
    dict of str to (3,) float64
        The keys of :data:`LANDMARK_INDICES`, plus ``right_eye`` / ``left_eye`` (the
        corners' midpoints) and ``crown`` (the highest vertex).
    """
    vertices = np.asarray(head_mesh.vertices, dtype=np.float64)
    front = vertices[vertices[:, 2] > 0.0]

    def surface(x, y):
        near = np.hypot(front[:, 0] - x, front[:, 1] - y) < 0.004
        return np.array([x, y, front[near, 2].max()])

    points = {"right_eye_outer": surface(-0.044, 0.009), "right_eye_inner": surface(-0.020, 0.009),
              "left_eye_inner": surface(0.020, 0.009), "left_eye_outer": surface(0.044, 0.009),
              "mouth": surface(0.0, -0.052)}
    nose_zone = front[(np.abs(front[:, 0]) < 0.006) & (np.abs(front[:, 1] + 0.015) < 0.012)]
    points["nose_tip"] = points["profile_nose"] = nose_zone[np.argmax(nose_zone[:, 2])]
    chin_zone = front[(np.abs(front[:, 0]) < 0.006) & (front[:, 2] > 0.035) & (front[:, 1] < -0.07)]
    points["chin"] = chin_zone[np.argmin(chin_zone[:, 1])]
    # Where the face-landmark model puts them on this head (calibration.py), when known.
    indices, calibrated = load_landmarks()
    where = {int(index): row for row, index in enumerate(indices)}
    for name, numbers in LANDMARK_INDICES.items():
        if all(number in where for number in numbers):
            points[name] = calibrated[[where[number] for number in numbers]].mean(axis=0)
    points["right_eye"] = (points["right_eye_outer"] + points["right_eye_inner"]) / 2
    points["left_eye"] = (points["left_eye_outer"] + points["left_eye_inner"]) / 2
    points["crown"] = vertices[np.argmax(vertices[:, 1])]
    return points


def face_landmarks(face: Face) -> dict[str, np.ndarray]:
    """The detected landmarks of :data:`LANDMARK_INDICES`, pixels (eyes from a Haar box)."""
    if face.landmarks is not None:
        return {name: face.landmarks[list(indices)].mean(axis=0)
                for name, indices in LANDMARK_INDICES.items()}
    # The Haar fallback: where the landmarks sit in an average frontal face box.
    u0, v0, u1, v1 = face.box
    size = np.array([u1 - u0, v1 - v0])
    proportions = {"right_eye_outer": (0.20, 0.40), "right_eye_inner": (0.40, 0.40),
                   "left_eye_inner": (0.60, 0.40), "left_eye_outer": (0.80, 0.40),
                   "nose_tip": (0.50, 0.62), "mouth": (0.50, 0.78)}
    return {name: np.array([u0, v0]) + size * np.array(p) for name, p in proportions.items()}


def unit_camera(name: str, yaw_degrees: float, width: int, height: int) -> Camera:
    """A camera of one pixel per metre along a yaw, the world origin at pixel (0, 0)."""
    return Camera.standard(name, 1.0, (0.0, 0.0, 0.0), width, height,
                           direction=yaw_direction(yaw_degrees), principal=(0.0, 0.0))


def similarity_fit(source: np.ndarray, target: np.ndarray, rotate: bool = True):
    """Least-squares 2D similarity ``target ~ scale * R @ source + shift`` (Umeyama 1991).

    Parameters
    ----------
    source, target : (N, 2) float64
    rotate : bool, default: True
        ``False``: no rotation (R the identity), only scale and shift.

    Returns
    -------
    scale : float
    rotation : (2, 2) float64
    shift : (2,) float64
    rms : float
        Root-mean-square residual, in ``target``'s units.
    """
    mean_s, mean_t = source.mean(axis=0), target.mean(axis=0)
    centred_s, centred_t = source - mean_s, target - mean_t
    variance = (centred_s ** 2).sum() / len(source)
    if rotate:
        covariance = centred_t.T @ centred_s / len(source)
        u, sigma, vt = np.linalg.svd(covariance)
        sign = np.diag([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
        rotation = u @ sign @ vt
        scale = float((sigma * np.diag(sign)).sum() / variance)
    else:
        rotation = np.eye(2)
        scale = float((centred_s * centred_t).sum() / len(source) / variance)
    shift = mean_t - scale * rotation @ mean_s
    residual = target - (scale * source @ rotation.T + shift)
    return scale, rotation, shift, float(np.sqrt((residual ** 2).sum(axis=1).mean()))


def robust_similarity_fit(source: np.ndarray, target: np.ndarray, rounds: int = 2,
                          cutoff: float = 2.5, rotate: bool = True):
    """:func:`similarity_fit`, refitted without points ``cutoff`` times the median misfit away."""
    keep = np.ones(len(source), dtype=bool)
    for _ in range(rounds + 1):
        scale, rotation, shift, rms = similarity_fit(source[keep], target[keep], rotate)
        misfit = np.linalg.norm(target - (scale * source @ rotation.T + shift), axis=1)
        new_keep = misfit <= cutoff * max(np.median(misfit), 1e-9)
        if new_keep.sum() < 4 or (new_keep == keep).all():
            break
        keep = new_keep
    return scale, rotation, shift, rms


def _camera_from_fit(name, yaw, width, height, scale, rotation, shift) -> Camera:
    unit = unit_camera(name, yaw, width, height)
    P = np.zeros((2, 4))
    P[:, :3] = scale * rotation @ unit.P[:, :3]
    P[:, 3] = shift
    return Camera(name, P, unit.direction, width, height)


def fit_face(face: Face, head_mesh, name: str, width: int, height: int,
             yaw_range=(-80.0, 80.0), step_degrees: float = 2.0) -> CameraGuess:
    """The camera that puts the reference head's landmarks on the detected ones.

    Parameters
    ----------
    face : Face
    head_mesh : TriangleMesh
        The reference head.
    name : str
        The view's name (its camera's name).
    width, height : int
        Image size, pixels.
    yaw_range : (float, float), degrees
        Candidate yaws, both ends included; a Haar face box is fitted at yaw 0 only.

    Returns
    -------
    CameraGuess
    """
    if face.landmarks is not None:
        indices, world = load_landmarks()
        pixels = face.landmarks[indices]
        # Whole multiples of the step (0 among them), then a finer look around the best.
        yaws = step_degrees * np.arange(np.ceil(yaw_range[0] / step_degrees),
                                        np.floor(yaw_range[1] / step_degrees) + 1)
    else:
        reference, detected = reference_landmarks(head_mesh), face_landmarks(face)
        world = np.array([reference[n] for n in detected])
        pixels = np.array([detected[n] for n in detected])
        yaws = [0.0]

    def fit(yaw, rotate=True):
        unit = unit_camera(name, yaw, width, height)
        scale, rotation, shift, rms = robust_similarity_fit(unit.project(world), pixels,
                                                            rotate=rotate)
        return (rms / scale if scale > 0 else np.inf), float(yaw), scale, rotation, shift

    best = min((fit(yaw) for yaw in yaws), key=lambda result: result[0])
    if face.landmarks is not None:
        finer = best[1] + np.arange(-1.0, 1.01, 0.25) * step_degrees
        finer = finer[(finer >= yaw_range[0]) & (finer <= yaw_range[1])]
        best = min([best] + [fit(yaw) for yaw in finer], key=lambda result: result[0])
        # Snap to the nominal yaw and to no roll when the fit is nearly as good there: the
        # detector's points move a degree or two with the hair around the face, and photos
        # taken squarely (as the README asks) are best guessed square, the views consistent.
        nominal = min(VIEW_YAW.values(), key=lambda y: abs(y - best[1]))
        if abs(best[1] - nominal) <= SNAP_DEGREES:
            square = fit(nominal)
            if square[0] <= SNAP_TOLERANCE * best[0]:
                best = square
        roll = np.degrees(np.arctan2(best[3][1, 0], best[3][0, 0]))
        if abs(roll) <= SNAP_DEGREES:
            level = fit(best[1], rotate=False)
            if level[0] <= SNAP_TOLERANCE * best[0]:
                best = level
    misfit, yaw, scale, rotation, shift = best
    camera = _camera_from_fit(name, yaw, width, height, scale, rotation, shift)
    roll = float(np.degrees(np.arctan2(rotation[1, 0], rotation[0, 0])))
    return CameraGuess(camera, yaw, roll, "the face landmarks" if face.landmarks is not None else "the face box",
                       misfit)


def hair_thickness_over_crown(guess: CameraGuess, person: np.ndarray, head_mesh) -> float | None:
    """How far, metres, the silhouette reaches above the fitted head's top (None: no person)."""
    rows = np.flatnonzero(person.any(axis=1))
    if rows.size == 0:
        return None
    head_top = guess.camera.project(head_mesh.vertices)[:, 1].min()
    return float(np.clip((head_top - rows[0]) / guess.camera.pixels_per_metre, 0.0, 0.08))


def silhouette_scale(person: np.ndarray) -> float:
    """Pixels per metre from the silhouette alone: the head's rows are about 0.19 m wide."""
    rows = np.flatnonzero(person.any(axis=1))
    scale = person.shape[0] / 0.6  # a start: the image spans 0.6 m
    for _ in range(4):
        row = min(person.shape[0] - 1, rows[0] + int(0.1 * scale))
        columns = np.flatnonzero(person[row])
        if columns.size == 0:
            break
        scale = (columns[-1] - columns[0] + 1) / SILHOUETTE_HEAD_WIDTH
    return float(scale)


def head_rows(person: np.ndarray, scale: float, top_metres: float = 0.0,
              bottom_metres: float = 0.15) -> tuple[int, int]:
    """Rows from ``top_metres`` to ``bottom_metres`` below the silhouette's top."""
    top = int(np.flatnonzero(person.any(axis=1))[0])
    first = min(person.shape[0] - 1, top + int(top_metres * scale))
    return first, min(person.shape[0], max(first + 1, top + int(bottom_metres * scale)))


def fit_silhouette(person: np.ndarray, head_mesh, name: str, scale: float,
                   hair_thickness: float, yaw_degrees: float | None = None) -> CameraGuess:
    """A camera placed from the person's silhouette (no face).

    Parameters
    ----------
    person : (H, W) bool
        The person's silhouette.
    head_mesh : TriangleMesh
    name : str
        ``"back"``, ``"left"``, ``"right"`` (a profile) or ``"front"`` (a face not found).
    scale : float
        Pixels per metre.
    hair_thickness : float
        Hair above the crown, metres.
    yaw_degrees : float, optional
        Default: the view's nominal yaw (:data:`VIEW_YAW`).

    Returns
    -------
    CameraGuess
    """
    height, width = person.shape
    yaw = VIEW_YAW.get(name, 0.0) if yaw_degrees is None else yaw_degrees
    unit = unit_camera(name, yaw, width, height)
    reference = reference_landmarks(head_mesh)
    top = int(np.flatnonzero(person.any(axis=1))[0])
    crown = reference["crown"] + np.array([0.0, hair_thickness, 0.0])
    shift_v = top - scale * unit.project(crown[None])[0, 1]
    method = "the back's silhouette" if name == "back" else "the silhouette (no face)"
    first, last = head_rows(person, scale, 0.0, 0.15)
    spans = [np.flatnonzero(person[row]) for row in range(first, last)]
    spans = [s for s in spans if s.size]
    shift_u = float(np.mean([(s[0] + s[-1]) / 2 for s in spans])) - \
        scale * unit.project(np.array([[0.0, crown[1], 0.0]]))[0, 0]
    if name in ("left", "right"):
        # The nose tip: the silhouette's front-most point between brow and mouth.
        nose = reference["profile_nose"]
        first, last = head_rows(person, scale, hair_thickness + 0.10, hair_thickness + 0.19)
        faces_left = unit.project(nose[None])[0, 0] < unit.project(np.zeros((1, 3)))[0, 0]
        rows, fronts = [], []
        for row in range(first, last):
            columns = np.flatnonzero(person[row])
            if columns.size:
                rows.append(row)
                fronts.append(-columns[0] if faces_left else columns[-1])
        if rows:
            fronts = np.array(fronts)
            # The tip is round: the middle of the rows within a pixel of the front-most.
            tip_rows = np.array(rows)[fronts >= fronts.max() - 1.0]
            u_nose = -fronts.max() if faces_left else fronts.max()
            v_nose = float(np.median(tip_rows))
            nose_pixel = unit.project(nose[None])[0]
            shift_u = u_nose - scale * nose_pixel[0]
            shift_v = v_nose - scale * nose_pixel[1]
            method = "the profile's silhouette"
    P = scale * unit.P.copy()
    P[:, 3] = (shift_u, shift_v)
    return CameraGuess(Camera(name, P, unit.direction, width, height), float(yaw), 0.0, method)


def standard_direction_ok(camera: Camera, name: str) -> bool:
    """Whether a camera looks within 45 degrees of its standard view's direction."""
    if name not in STANDARD_VIEWS:
        return True
    return float(camera.direction @ np.asarray(STANDARD_VIEWS[name])) >= np.cos(np.radians(45.0))
