"""``synthesize``: the hair texture on G (paper Secs. 4.2–4.3).

``synthesis`` (the default) is the paper's multi-source patch-based synthesis
(:mod:`hairstudio.stages.surface.synthesis`): coarse to fine over the surface's scales, every photo
fills the surface by PatchMatch on the tangent planes and colour voting, and the photos'
results are melded by a screened Poisson solve; the patches' tangent frames follow the hair
flow the photos show (the paper's suggested smoother tangent field, instead of ``n x y``). ``blend`` projects each photo onto the
surface and blends them, weighting each view by how squarely it sees the texel (the paper's
"simplest way", kept as a baseline).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.core.stage import Progress, Stage
from hairstudio.render import dilate_texture
from hairstudio.stages.inputs.projection import sample_bilinear, view_weights
from hairstudio.stages.surface.synthesis.multisource import SynthesisSettings, synthesize_texture


METHODS = ("synthesis", "blend")


@dataclass(frozen=True)
class SynthesizeParams:
    """Parameters of ``synthesize``.

    Attributes
    ----------
    method : str, default: "synthesis"
        ``synthesis``: multi-source patch-based synthesis (the paper); ``blend``: weighted
        projection of the photos.
    iterations : tuple of int, default: (20, 10, 5, 2)
        Iterations per scale, coarse to fine (paper: 20/10/5/2). With fewer scales the
        last ones are used.
    patch_size : int, default: 7
        Patch pixels per side (m); a patch spans twice the scale's vertex spacing.
    max_rotation_degrees : float, default: 12
        Largest in-tangent-plane rotation of a source patch (paper: pi/15).
    scale_range : tuple of float, default: (0.9, 1.1)
        In-tangent-plane scaling of a source patch.
    source_angle_degrees : float, default: 60
        Largest angle between a texel's normal and the view for the texel to be in that
        photo's source region S (paper: pi/4 = 45). At 45 the texels the photos see at
        45-60 degrees (a quarter of those seen on the sample) are synthesised instead of
        copied, and the direction texture read from them is 2.5 degrees worse there;
        at 60 the final strands' orientation error beats the blend's (README).
    screening : float, default: 0.05
        Weight of the blended colours against the gradients in the Poisson solve; smaller
        keeps more of the sharpest photo's detail.
    poisson_iterations : int, default: 20
        Most conjugate-gradient steps per solve (each starts from the current texture, so
        a few dozen reach a relative residual of 0.5 %).
    view_weight_power : float, default: 4
        The view weights alpha_i of the blend are ``(normal . inverse view direction) **
        power``, normalised (paper: 1; 4, as the ``blend`` method, lets the photo that
        faces a texel most squarely dominate where two overlap).
    source_gradients_first : bool, default: True
        Texels inside some photo's S take the Poisson gradients from those photos only
        (their texture there is the photo, not a synthesis); False: from any photo, as
        the paper's argmax.
    seed : int, default: 0
        Random search and initialisation (same seed, same texture).
    flow_frames : bool, default: True
        Turn the patches' tangent frames (the paper's ``t = n x y``) in their tangent
        planes to follow the hair flow the photos show, diffused over G
        (:mod:`hairstudio.stages.surface.synthesis.flow`; the paper's suggested smoother tangent
        field): a patch's rotation is then measured from the strands, not from the slope,
        so the crown, which no photo faces, is filled with strands that run the way the
        photos see them there. False: the paper's frames.
    flow_smoothness : float, default: 4
        Weight of neighbouring vertices' flows agreeing, per edge of the scale the flow is
        solved on (the finest with vertices at least 3 mm apart).
    flow_prior : float, default: 0.05
        Weight of the paper's down-the-slope axis in the flow (what it falls back to where
        no photo sees the surface).
    facing_power : float, default: 4
        ``blend`` only: exponent of the facing weight; higher picks the most frontal view
        more sharply.
    """

    method: str = "synthesis"
    iterations: tuple = (20, 10, 5, 2)
    patch_size: int = 7
    max_rotation_degrees: float = 12.0
    scale_range: tuple = (0.9, 1.1)
    source_angle_degrees: float = 60.0
    screening: float = 0.05
    poisson_iterations: int = 20
    view_weight_power: float = 4.0
    source_gradients_first: bool = True
    seed: int = 0
    flow_frames: bool = True
    flow_smoothness: float = 4.0
    flow_prior: float = 0.05
    facing_power: float = 4.0

    def settings(self) -> SynthesisSettings:
        """The synthesis algorithm's settings."""
        return SynthesisSettings(
            patch_size=int(self.patch_size), iterations=tuple(self.iterations),
            max_angle=np.radians(self.max_rotation_degrees), min_scale=float(self.scale_range[0]),
            max_scale=float(self.scale_range[1]), source_angle=np.radians(self.source_angle_degrees),
            screening=float(self.screening), poisson_iterations=int(self.poisson_iterations),
            alpha_power=float(self.view_weight_power),
            prefer_source_gradients=bool(self.source_gradients_first), seed=int(self.seed),
            flow_frames=bool(self.flow_frames), flow_smoothness=float(self.flow_smoothness),
            flow_prior=float(self.flow_prior))


@dataclass(eq=False)
class HairTexture:
    """A colour texture over the surface's atlas.

    Parameters
    ----------
    color : (S, S, 3) uint8
        RGB, chart borders dilated.
    covered : (S, S) bool
        Texels that hold hair texture: every texel of the atlas for ``synthesis``, the
        texels some photo sees for ``blend`` (the rest is a hole).
    seen : (S, S) bool
        Texels some photo sees.
    method : str
        How it was made (``synthesis`` or ``blend``).
    seconds : dict of str to float
        Time per scale (synthesis only).
    """

    color: np.ndarray
    covered: np.ndarray
    seen: np.ndarray
    method: str = "blend"
    seconds: dict = field(default_factory=dict)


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
    return HairTexture(texture, covered, covered.copy())


class Synthesize(Stage):
    """The hair texture on the surface."""

    name, version = "synthesize", 4
    inputs = ("surface", "capture", "masks", "cameras", "head")
    Params = SynthesizeParams

    def run(self, inputs, params: SynthesizeParams):
        if params.method not in METHODS:
            raise InputError(None, f"unknown texture method {params.method!r} "
                                   f"(expected one of {', '.join(METHODS)})")
        surface = inputs["surface"]
        if params.method == "blend":
            texture = yield from blend_texture(surface, inputs["head"], inputs["capture"],
                                               inputs["masks"], inputs["cameras"],
                                               params.facing_power)
        else:
            result = yield from synthesize_texture(surface, inputs["capture"], inputs["masks"],
                                                   inputs["cameras"], inputs["head"],
                                                   params.settings())
            yield Progress(1.0, "filling the atlas' gutters")
            color = surface.fill_gutters(result.colour)
            texture = HairTexture(color, surface.valid.copy(), result.seen, "synthesis",
                                  result.seconds)
        yield Progress(1.0, "texture done", preview=texture.color)
        return texture
