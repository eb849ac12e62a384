"""``orient``: the hair direction texture on G (paper Sec. 4.4).

Each photo's 2D strand orientation (Gabor bank with confidence) is lifted onto the
surface's tangent plane at every texel the photo sees and blended over the views. The 2D
orientation has no sign; it is disambiguated root-to-tip by a growth prior (away from the
crown, a little downward), which direction strokes will override.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.stage import Progress, Stage
from hairstudio.render import dilate_texture
from hairstudio.stages.gabor import orientation_field
from hairstudio.stages.projection import sample_bilinear, view_weights


@dataclass(frozen=True)
class OrientParams:
    """Parameters of ``orient``.

    Attributes
    ----------
    gabor_iterations : int, default: 2
        Passes of the Gabor bank (each refines with the previous confidence).
    downward_bias : float, default: 0.3
        Weight of "down" in the growth prior that picks each direction's sign.
    facing_power : float, default: 4
        Exponent of the facing weight of the views.
    """

    gabor_iterations: int = 2
    downward_bias: float = 0.3
    facing_power: float = 4.0


@dataclass(eq=False)
class DirectionTexture:
    """Root-to-tip hair directions on the surface.

    Parameters
    ----------
    direction : (S, S, 3) float32
        Unit tangent directions (zero where unknown).
    confidence : (S, S) float32
        In [0, 1].
    view_angles : dict of str to (H, W) float32
        Each photo's 2D orientation, radians in [0, pi).
    view_confidence : dict of str to (H, W) float32
    """

    direction: np.ndarray
    confidence: np.ndarray
    view_angles: dict
    view_confidence: dict


def growth_prior(positions: np.ndarray, crown: np.ndarray, downward_bias: float) -> np.ndarray:
    """(N, 3) unit vectors pointing the way hair flows: away from the crown and down."""
    away = positions - crown
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
    prior = away + downward_bias * np.array([0.0, -1.0, 0.0])
    return prior / np.maximum(np.linalg.norm(prior, axis=1, keepdims=True), 1e-9)


def lift_to_tangent_plane(angle: np.ndarray, camera, normals: np.ndarray) -> np.ndarray:
    """3D directions in the tangent planes whose projections have the given image angles.

    Parameters
    ----------
    angle : (K,) float, radians (renderer convention)
    camera : Camera
    normals : (K, 3) float, unit

    Returns
    -------
    (K, 3) float64 unit vectors (sign arbitrary)
    """
    in_plane = np.cos(angle)[:, None] * camera.right + np.sin(angle)[:, None] * camera.up
    # Slide along the view direction (which keeps the projection) onto the tangent plane.
    along = normals @ camera.direction
    safe = np.where(np.abs(along) > 1e-3, along, 1e-3)
    lifted = in_plane - ((in_plane * normals).sum(axis=1) / safe)[:, None] * camera.direction
    return lifted / np.maximum(np.linalg.norm(lifted, axis=1, keepdims=True), 1e-9)


def orientation_in_mask(image: np.ndarray, hair_mask: np.ndarray, iterations: int,
                        margin: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """:func:`orientation_field` over the hair mask's bounding box only (zero elsewhere)."""
    rows, cols = np.nonzero(hair_mask)
    top, bottom = max(0, rows.min() - margin), min(hair_mask.shape[0], rows.max() + margin + 1)
    left, right = max(0, cols.min() - margin), min(hair_mask.shape[1], cols.max() + margin + 1)
    angle = np.zeros(hair_mask.shape, dtype=np.float32)
    confidence = np.zeros(hair_mask.shape, dtype=np.float32)
    angle[top:bottom, left:right], confidence[top:bottom, left:right] = orientation_field(
        image[top:bottom, left:right], iterations)
    return angle, confidence


def crown_of(head) -> np.ndarray:
    """(3,) the scalp's highest point, metres."""
    return head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])]


class Orient(Stage):
    """Direction texture from the photos' orientation fields."""

    name, version = "orient", 1
    inputs = ("surface", "capture", "masks", "cameras", "head")
    Params = OrientParams

    def run(self, inputs, params: OrientParams):
        surface, capture, head = inputs["surface"], inputs["capture"], inputs["head"]
        masks, cameras = inputs["masks"], inputs["cameras"]
        view_angles, view_confidence = {}, {}
        for step, name in enumerate(masks):
            yield Progress(0.8 * step / len(masks), f"Gabor orientation of {name}")
            view_angles[name], view_confidence[name] = orientation_in_mask(
                capture.view(name).image, masks[name], params.gabor_iterations)
        yield Progress(0.8, "lifting orientations onto the surface")
        positions = surface.positions[surface.valid].astype(np.float64)
        normals = surface.normals[surface.valid].astype(np.float64)
        prior = growth_prior(positions, crown_of(head), params.downward_bias)
        direction_sum = np.zeros_like(positions)
        weight_sum = np.zeros(len(positions))
        confidence_sum = np.zeros(len(positions))
        weights = view_weights(surface, head, masks, cameras, params.facing_power)
        for name, (index, pixels, weight) in weights.items():
            u = np.rint(pixels[:, 0]).astype(np.int64)
            v = np.rint(pixels[:, 1]).astype(np.int64)
            angle = view_angles[name][v, u]
            confidence = sample_bilinear(view_confidence[name], pixels)
            lifted = lift_to_tangent_plane(angle, cameras[name], normals[index])
            lifted *= np.sign((lifted * prior[index]).sum(axis=1) + 1e-12)[:, None]
            direction_sum[index] += (weight * confidence)[:, None] * lifted
            weight_sum[index] += weight
            confidence_sum[index] += weight * confidence
        length = np.linalg.norm(direction_sum, axis=1)
        known = (length > 1e-9) & (weight_sum > 0)
        direction = np.zeros_like(positions)
        direction[known] = direction_sum[known] / length[known, None]
        confidence = np.zeros(len(positions))
        confidence[known] = confidence_sum[known] / weight_sum[known]
        size = surface.texture_size
        direction_texture = np.zeros((size, size, 3), dtype=np.float32)
        confidence_texture = np.zeros((size, size), dtype=np.float32)
        direction_texture[surface.valid] = direction
        confidence_texture[surface.valid] = confidence
        preview, _ = dilate_texture(np.clip((direction_texture + 1) * 127.5, 0, 255).astype(np.uint8),
                                    confidence_texture > 0, 4)
        yield Progress(1.0, "direction texture done", preview=preview)
        return DirectionTexture(direction_texture, confidence_texture, view_angles, view_confidence)
