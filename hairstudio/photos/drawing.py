"""Pictures of the guesses: the hair mask in pink, the reference head's outline in yellow."""

from __future__ import annotations

import cv2
import numpy as np

from hairstudio.photos.camera_guess import reference_landmarks
from hairstudio.render import render_mesh_mask

MASK_COLOUR = (255, 70, 170)
HEAD_COLOUR = (255, 210, 60)
LANDMARK_COLOUR = (60, 255, 120)


def draw_guess(rgb: np.ndarray, camera, head, hair_mask: np.ndarray | None = None,
               face_landmarks: np.ndarray | None = None, label: str | None = None) -> np.ndarray:
    """The photo with a guess drawn on it.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    camera : Camera
    head : HeadModel
    hair_mask : (H, W) bool, optional
        Tinted pink, its outline drawn.
    face_landmarks : (468, 2) float64, optional
        Detected landmarks, drawn as small green dots; the fitted head's eyes, nose tip and
        mouth as yellow crosses.
    label : str, optional
        Written in the top-left corner.

    Returns
    -------
    (H, W, 3) uint8
    """
    picture = rgb.astype(np.float32)
    line = max(1, round(max(rgb.shape[:2]) / 400))
    if hair_mask is not None:
        picture[hair_mask] = 0.55 * picture[hair_mask] + 0.45 * np.array(MASK_COLOUR)
    picture = np.ascontiguousarray(np.clip(picture, 0, 255).astype(np.uint8))
    if hair_mask is not None:
        contours, _ = cv2.findContours(hair_mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(picture, contours, -1, MASK_COLOUR, line)
    head_mask = render_mesh_mask(head.mesh, camera).astype(np.uint8)
    contours, _ = cv2.findContours(head_mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(picture, contours, -1, HEAD_COLOUR, line + 1)
    if face_landmarks is not None:
        for u, v in np.round(face_landmarks).astype(int):
            cv2.circle(picture, (u, v), line, LANDMARK_COLOUR, -1)
    landmarks = reference_landmarks(head.mesh)
    fitted = camera.project(np.array([landmarks[n] for n in ("right_eye", "left_eye",
                                                             "nose_tip", "mouth")]))
    facing = np.array([landmarks[n] for n in ("right_eye", "left_eye", "nose_tip", "mouth")])
    if float(np.mean(facing @ -camera.direction)) > 0:  # the face turned toward the camera
        for u, v in np.round(fitted).astype(int):
            cv2.drawMarker(picture, (u, v), HEAD_COLOUR, cv2.MARKER_CROSS, 6 * line, line)
    if label:
        cv2.putText(picture, label, (8 * line, 22 * line), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * line,
                    (0, 0, 0), 3 * line, cv2.LINE_AA)
        cv2.putText(picture, label, (8 * line, 22 * line), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * line,
                    (255, 255, 255), line, cv2.LINE_AA)
    return picture
