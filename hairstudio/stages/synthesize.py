"""``synthesize``: the hair texture on G (paper Secs. 4.2–4.3).

The ``blend`` method projects each photo onto the surface and blends them, weighting each
view by how squarely it sees the texel (the paper's "simplest way", kept as a baseline).
The multi-source patch-based synthesis is the ``synthesis`` method (issue 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import dilate_texture
from hairstudio.stages.projection import sample_bilinear, view_weights


@dataclass(frozen=True)
class SynthesizeParams:
    """Parameters of ``synthesize``.

    Attributes
    ----------
    method : str, default: "blend"
        ``blend``: weighted projection of the photos.
    facing_power : float, default: 4
        Exponent of the facing weight; higher picks the most frontal view more sharply.
    """

    method: str = "blend"
    facing_power: float = 4.0


@dataclass(eq=False)
class HairTexture:
    """A colour texture over the surface's atlas.

    Parameters
    ----------
    color : (S, S, 3) uint8
        RGB, chart borders dilated.
    covered : (S, S) bool
        Texels some photo saw.
    """

    color: np.ndarray
    covered: np.ndarray


def blend_texture(surface, head, capture, masks, cameras, facing_power: float):
    """Weighted projection of the photos (a generator that returns a HairTexture)."""
    weights = view_weights(surface, head, masks, cameras, facing_power)
    count = int(surface.valid.sum())
    colour_sum = np.zeros((count, 3))
    weight_sum = np.zeros(count)
    for step, (name, (index, pixels, weight)) in enumerate(weights.items()):
        yield Progress(step / max(1, len(weights)), f"projecting {name}")
        colour_sum[index] += weight[:, None] * sample_bilinear(capture.view(name).image, pixels)
        weight_sum[index] += weight
    covered_valid = weight_sum > 0
    colour = np.zeros((count, 3))
    colour[covered_valid] = colour_sum[covered_valid] / weight_sum[covered_valid, None]
    size = surface.texture_size
    texture = np.zeros((size, size, 3), dtype=np.uint8)
    covered = np.zeros((size, size), dtype=bool)
    texture[surface.valid] = np.clip(np.rint(colour), 0, 255).astype(np.uint8)
    covered[surface.valid] = covered_valid
    texture, _ = dilate_texture(texture, covered, 8)
    return HairTexture(texture, covered)


class Synthesize(Stage):
    """The hair texture on the surface."""

    name, version = "synthesize", 1
    inputs = ("surface", "capture", "masks", "cameras", "head")
    Params = SynthesizeParams

    def run(self, inputs, params: SynthesizeParams):
        if params.method != "blend":
            raise InputError(None, f"unknown texture method {params.method!r} (expected blend)")
        texture = yield from blend_texture(inputs["surface"], inputs["head"], inputs["capture"],
                                           inputs["masks"], inputs["cameras"], params.facing_power)
        yield Progress(1.0, "texture done", preview=texture.color)
        return texture
