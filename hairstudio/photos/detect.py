"""What a photo shows: the person's silhouette, the face and its landmarks.

Three MediaPipe models, vendored under ``resources/models/mediapipe/`` (Apache-2.0; see the
README there), run through OpenCV's own TFLite reader (``cv2.dnn.readNetFromTFLite``), so
no further package is needed:

- BlazeFace (short range) finds face boxes and six key points;
- the face-landmark model places 468 points on the face in a crop around the box (twice:
  the second crop is made from the first points) and says whether the crop holds a face;
- the selfie segmenter gives the person's silhouette.

When a model cannot be loaded, OpenCV's Haar cascades (they ship inside the OpenCV wheel)
find frontal faces instead and GrabCut from the image border the silhouette; the one-line
warning in :attr:`Detector.warnings` says so.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from hairstudio.resources import RESOURCES

MODELS = RESOURCES / "models" / "mediapipe"

#: A face counts when the landmark model's presence probability is at least this.
FACE_PRESENCE = 0.5
#: A BlazeFace box counts when its score is at least this.
DETECTION_SCORE = 0.5
#: Pixels of the person's silhouette where the segmenter's probability is at least this.
PERSON_PROBABILITY = 0.5

_DETECTOR_SIZE, _LANDMARK_SIZE, _SEGMENTER_SIZE = 128, 192, 256


@dataclass(frozen=True)
class Face:
    """A face found in a photo.

    Attributes
    ----------
    box : (4,) float64
        ``(u0, v0, u1, v1)``, pixels: the detector's box.
    score : float
        Detector score in [0, 1].
    landmarks : (468, 2) float64 or None
        MediaPipe's face-mesh points, pixels (``None`` for the Haar fallback).
    presence : float
        Probability that the landmark crop holds a face (1 for the Haar fallback).
    method : str
        ``"mediapipe"`` or ``"haar"``.
    """

    box: np.ndarray
    score: float
    landmarks: np.ndarray | None
    presence: float
    method: str

    @property
    def width(self) -> float:
        """Face width, pixels: between the landmarks' cheek points (else the box's width)."""
        if self.landmarks is not None:
            return float(np.linalg.norm(self.landmarks[454] - self.landmarks[234]))
        return float(self.box[2] - self.box[0])


def _anchors() -> np.ndarray:
    """(896, 2) float64: BlazeFace's anchor centres, as a fraction of the input."""
    centres = []
    for stride, per_cell in ((8, 2), (16, 6)):
        cells = _DETECTOR_SIZE // stride
        grid = (np.arange(cells) + 0.5) / cells
        cu, cv = np.meshgrid(grid, grid)
        centres.append(np.repeat(np.stack([cu.ravel(), cv.ravel()], axis=1), per_cell, axis=0))
    return np.concatenate(centres)


@functools.lru_cache(maxsize=1)
def _networks():
    """The three networks, or ``None`` and the reason when they cannot be loaded."""
    try:
        names = ("face_detection_short_range", "face_landmark", "selfie_segmentation")
        networks = tuple(cv2.dnn.readNetFromTFLite(str(MODELS / f"{name}.tflite"))
                         for name in names)
        return networks, None
    except (cv2.error, AttributeError, OSError) as error:
        reason = str(error).strip().splitlines()[-1] if str(error).strip() else type(error).__name__
        return None, reason


@functools.lru_cache(maxsize=1)
def _haar():
    return cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")


class Detector:
    """Finds the person and the face in photos (one instance for many photos).

    Parameters
    ----------
    use_models : bool, default: True
        ``False`` uses the Haar-cascade fallback (as when the models cannot load).

    Attributes
    ----------
    warnings : list of str
        One-line warnings (a model that did not load).
    """

    def __init__(self, use_models: bool = True):
        self.warnings: list[str] = []
        self._networks = None
        if use_models:
            self._networks, reason = _networks()
            if self._networks is None:
                self.warnings.append(f"the face and person models did not load ({reason}); "
                                     "using OpenCV's Haar cascades instead (rougher guesses)")

    @property
    def method(self) -> str:
        """``"mediapipe"`` or ``"haar"``."""
        return "mediapipe" if self._networks is not None else "haar"

    # -- the person ------------------------------------------------------------------------
    def person_probability(self, rgb: np.ndarray) -> np.ndarray:
        """Probability that each pixel shows the person.

        Parameters
        ----------
        rgb : (H, W, 3) uint8

        Returns
        -------
        (H, W) float32 in [0, 1]
        """
        height, width = rgb.shape[:2]
        if self._networks is not None:
            try:
                return self._segment_person(rgb)
            except cv2.error as error:
                self._give_up_models(error)
        return _person_by_grabcut(rgb).astype(np.float32)

    def _give_up_models(self, error: cv2.error) -> None:
        """A model failed while running: the Haar fallback from now on, with a warning."""
        self._networks = None
        reason = str(error).strip().splitlines()[-1] if str(error).strip() else "cv2.error"
        self.warnings.append(f"the face and person models failed to run ({reason}); using "
                             "OpenCV's Haar cascades instead (rougher guesses)")

    def _segment_person(self, rgb: np.ndarray) -> np.ndarray:
        height, width = rgb.shape[:2]
        segmenter = self._networks[2]
        small = cv2.resize(rgb, (_SEGMENTER_SIZE, _SEGMENTER_SIZE), interpolation=cv2.INTER_AREA)
        segmenter.setInput(cv2.dnn.blobFromImage(small.astype(np.float32) / 255.0))
        probability = segmenter.forward().reshape(_SEGMENTER_SIZE, _SEGMENTER_SIZE)
        return cv2.resize(probability, (width, height), interpolation=cv2.INTER_LINEAR)

    # -- the face --------------------------------------------------------------------------
    def face(self, rgb: np.ndarray) -> Face | None:
        """The most confident face, or ``None`` where there is none.

        Parameters
        ----------
        rgb : (H, W, 3) uint8
        """
        if self._networks is not None:
            try:
                return self._model_face(rgb)
            except cv2.error as error:
                self._give_up_models(error)
        return _haar_face(rgb)

    def _model_face(self, rgb: np.ndarray) -> Face | None:
        box, score, eyes = self._detect(rgb)
        if score < DETECTION_SCORE:
            return None
        landmarks, presence = self._landmarks(rgb, box, eyes)
        if presence < FACE_PRESENCE:
            return None
        # The second crop is laid around the first points, as MediaPipe's tracking does.
        low, high = landmarks.min(axis=0), landmarks.max(axis=0)
        again, presence_again = self._landmarks(rgb, np.concatenate([low, high]),
                                                (landmarks[[33, 133]].mean(axis=0),
                                                 landmarks[[362, 263]].mean(axis=0)),
                                                enlarge=1.25)
        if presence_again >= FACE_PRESENCE:
            landmarks, presence = again, presence_again
        return Face(box, score, landmarks, presence, "mediapipe")

    def _detect(self, rgb):
        """Best BlazeFace box, score and eye key points (subject's right, left), pixels."""
        detector = self._networks[0]
        height, width = rgb.shape[:2]
        scale = _DETECTOR_SIZE / max(height, width)
        resized = cv2.resize(rgb, (max(1, round(width * scale)), max(1, round(height * scale))),
                             interpolation=cv2.INTER_AREA)
        square = np.zeros((_DETECTOR_SIZE, _DETECTOR_SIZE, 3), np.uint8)
        pad_u = (_DETECTOR_SIZE - resized.shape[1]) // 2
        pad_v = (_DETECTOR_SIZE - resized.shape[0]) // 2
        square[pad_v:pad_v + resized.shape[0], pad_u:pad_u + resized.shape[1]] = resized
        detector.setInput(cv2.dnn.blobFromImage(square.astype(np.float32) / 127.5 - 1.0))
        regressors, classes = detector.forward(["regressors", "classificators"])
        regressors = regressors.reshape(-1, 16) / _DETECTOR_SIZE
        logits = np.clip(classes.reshape(-1), -80.0, 80.0)
        best = int(np.argmax(logits))
        score = float(1.0 / (1.0 + np.exp(-logits[best])))
        anchor = _anchors()[best]
        centre = regressors[best, :2] + anchor
        half = regressors[best, 2:4] / 2
        points = regressors[best, 4:].reshape(6, 2) + anchor

        def to_pixels(fraction):
            return (np.asarray(fraction) * _DETECTOR_SIZE - (pad_u, pad_v)) / scale

        box = np.concatenate([to_pixels(centre - half), to_pixels(centre + half)])
        return box, score, (to_pixels(points[0]), to_pixels(points[1]))

    def _landmarks(self, rgb, box, eyes, enlarge: float = 1.5):
        """468 landmark pixels and the face presence, in a square crop turned upright."""
        right_eye, left_eye = (np.asarray(eye, dtype=np.float64) for eye in eyes)
        roll = np.arctan2(left_eye[1] - right_eye[1], left_eye[0] - right_eye[0])
        centre = (box[:2] + box[2:]) / 2
        side = enlarge * max(box[2] - box[0], box[3] - box[1])
        # Crop corners: a square of `side` around `centre`, turned by `roll`.
        along = np.array([np.cos(roll), np.sin(roll)]) * side / 2
        down = np.array([-np.sin(roll), np.cos(roll)]) * side / 2
        corners = np.float32([centre - along - down, centre + along - down, centre - along + down])
        target = np.float32([[0, 0], [_LANDMARK_SIZE, 0], [0, _LANDMARK_SIZE]])
        to_crop = cv2.getAffineTransform(corners, target)
        crop = cv2.warpAffine(rgb, to_crop, (_LANDMARK_SIZE, _LANDMARK_SIZE),
                              flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        network = self._networks[1]
        network.setInput(cv2.dnn.blobFromImage(crop.astype(np.float32) / 255.0))
        outputs = network.forward(network.getUnconnectedOutLayersNames())
        points = next(o for o in outputs if o.size == 468 * 3).reshape(468, 3)[:, :2]
        logit = float(np.clip(next(o for o in outputs if o.size == 1).item(), -80.0, 80.0))
        back = cv2.invertAffineTransform(to_crop)
        pixels = points.astype(np.float64) @ back[:, :2].T + back[:, 2]
        return pixels, 1.0 / (1.0 + np.exp(-logit))


def _haar_face(rgb: np.ndarray) -> Face | None:
    grey = cv2.equalizeHist(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    smallest = max(24, min(grey.shape) // 12)
    boxes = _haar().detectMultiScale(grey, scaleFactor=1.1, minNeighbors=5,
                                     minSize=(smallest, smallest))
    if len(boxes) == 0:
        return None
    u, v, w, h = max(boxes, key=lambda b: b[2] * b[3])
    return Face(np.array([u, v, u + w, v + h], dtype=np.float64), 1.0, None, 1.0, "haar")


def _person_by_grabcut(rgb: np.ndarray, size: int = 320) -> np.ndarray:
    """The person's silhouette without the segmenter: GrabCut from the image border."""
    height, width = rgb.shape[:2]
    scale = size / max(height, width)
    small = cv2.resize(rgb, (max(8, round(width * scale)), max(8, round(height * scale))),
                       interpolation=cv2.INTER_AREA)
    labels = np.full(small.shape[:2], cv2.GC_PR_FGD, np.uint8)
    border = max(2, min(small.shape[:2]) // 40)
    labels[:border], labels[:, :border], labels[:, -border:] = (cv2.GC_BGD,) * 3
    models = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.setRNGSeed(0)  # GrabCut's k-means start: the same photo, the same silhouette
    cv2.grabCut(np.ascontiguousarray(small[..., ::-1]), labels, None, *models, 4,
                cv2.GC_INIT_WITH_MASK)
    person = ((labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)).astype(np.uint8)
    return cv2.resize(person, (width, height), interpolation=cv2.INTER_NEAREST).astype(bool)
