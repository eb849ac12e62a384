"""A picture that puts a result beside its photos: ``compare.png`` of ``reconstruct``.

One row per input view: the photo, the result rendered from that view, and the photo with
the outlines of both hair masks over it (the input mask in pink, the result's in yellow),
so a user sees at a glance where the hair matches and where it does not.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Outline colours, sRGB: the input hair mask and the result's visible hair.
INPUT_OUTLINE = (255, 64, 160)
RESULT_OUTLINE = (255, 220, 40)
LABEL_COLOUR = (30, 30, 30)
PANEL_GAP = 6


def mask_outline(mask: np.ndarray, thickness: int = 2) -> np.ndarray:
    """(H, W) bool pixels on the boundary of ``mask``, about ``thickness`` pixels wide
    (at least 2: one inside the mask and one outside)."""
    mask = np.asarray(mask, dtype=np.uint8)
    # A morphological gradient with a k x k square marks k - 1 pixels across the boundary;
    # a 1 x 1 square would mark none (photos at most 600 pixels high had no outlines).
    size = max(3, 2 * int(thickness) - 1)
    return cv2.morphologyEx(mask, cv2.MORPH_GRADIENT, np.ones((size, size), np.uint8)) > 0


def outline_overlay(photo: np.ndarray, input_mask: np.ndarray, result_mask: np.ndarray,
                    thickness: int = 2) -> np.ndarray:
    """The photo, dimmed, with the input mask's outline in pink and the result's in yellow.

    Parameters
    ----------
    photo : (H, W, 3) uint8
    input_mask, result_mask : (H, W) bool

    Returns
    -------
    (H, W, 3) uint8
    """
    image = (0.65 * np.asarray(photo[..., :3], np.float32) + 0.35 * 255).astype(np.uint8)
    image[mask_outline(input_mask, thickness)] = INPUT_OUTLINE
    image[mask_outline(result_mask, thickness)] = RESULT_OUTLINE
    return image


def _labelled(image: np.ndarray, text: str) -> np.ndarray:
    labelled = np.ascontiguousarray(image)
    scale = max(0.4, image.shape[0] / 900)
    cv2.putText(labelled, text, (8, int(24 * scale) + 4), cv2.FONT_HERSHEY_SIMPLEX, scale,
                LABEL_COLOUR, max(1, int(2 * scale)), cv2.LINE_AA)
    return labelled


def compare_sheet(rows, panel_height: int = 400, background=(255, 255, 255)) -> np.ndarray:
    """Photo | result | outlines, one row per view, each panel ``panel_height`` pixels high.

    Parameters
    ----------
    rows : sequence of (name, photo, preview, input_mask, result_mask, iou)
        ``photo`` and ``preview`` (H, W, 3) uint8 of the same size, the masks (H, W) bool,
        ``iou`` the mask IoU shown in the row's label (or None).
    panel_height : int
        Pixels.

    Returns
    -------
    (R * panel_height + gaps, 3 * width + gaps, 3) uint8
    """
    lines = []
    for name, photo, preview, input_mask, result_mask, iou in rows:
        height, width = photo.shape[:2]
        size = (max(1, round(width * panel_height / height)), panel_height)
        score = "" if iou is None else f"  IoU {iou:.3f}"
        panels = [_labelled(cv2.resize(np.asarray(photo[..., :3]), size, interpolation=cv2.INTER_AREA),
                            f"{name}: photo"),
                  _labelled(cv2.resize(np.asarray(preview[..., :3]), size, interpolation=cv2.INTER_AREA),
                            "result"),
                  _labelled(cv2.resize(outline_overlay(photo, input_mask, result_mask,
                                                       thickness=max(1, round(height / panel_height))),
                                       size, interpolation=cv2.INTER_AREA),
                            "mask (pink) / result (yellow)" + score)]
        gap = np.full((panel_height, PANEL_GAP, 3), background, np.uint8)
        lines.append(np.hstack([panels[0], gap, panels[1], gap, panels[2]]))
    if not lines:
        return np.full((panel_height, panel_height, 3), background, np.uint8)
    width = max(line.shape[1] for line in lines)
    padded = []
    for index, line in enumerate(lines):
        if line.shape[1] < width:
            line = np.hstack([line, np.full((panel_height, width - line.shape[1], 3), background,
                                            np.uint8)])
        padded.append(line)
        if index + 1 < len(lines):
            padded.append(np.full((PANEL_GAP, width, 3), background, np.uint8))
    return np.vstack(padded)
