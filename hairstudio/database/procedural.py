"""A procedural hairstyle generator that grows strand models on a head.

Each strand starts on the scalp, leaves it along the normal, is combed away from the
parting (or back, or forward for a fringe), then falls under gravity while it slides over
a shell around the head (its own layer of the hair's volume). Waves and curls are added as
offsets across the strand's direction. Everything follows from the style and the seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairstudio.core.strands import Strands

PARTINGS = ("centre", "side", "none")


@dataclass(frozen=True)
class HairStyle:
    """The knobs of a procedural hairstyle.

    Attributes
    ----------
    length : float, default: 0.22
        Typical strand length, metres.
    length_jitter : float, default: 0.12
        Relative random spread of the lengths.
    parting : str, default: "side"
        ``centre``, ``side`` or ``none`` (combed back).
    parting_offset : float, default: 0.03
        Side parting's distance from the midline, metres (+x: the subject's left).
    fringe : bool, default: False
        Front strands fall forward over the forehead.
    fringe_length : float, default: 0.09
        Length of the fringe strands, metres.
    volume : float, default: 0.012
        Thickness of the hair's shell around the head, metres.
    lift : float, default: 0.004
        The innermost layer's distance from the head, metres.
    gravity : float, default: 0.35
        How quickly strands turn downward (per step).
    wave_amplitude : float, default: 0.0
        Metres of the wave or curl offset (0: straight).
    wave_period : float, default: 0.04
        Arc length of one wave, metres.
    curl : bool, default: False
        Helical curls instead of planar waves.
    asymmetry : float, default: 0.0
        Extra length on the subject's left (+) or right (-), share of ``length``.
    behind_ears : bool, default: True
        Side hair is combed behind the ears rather than over them.
    hang_height : float, default: -0.02
        Below this height (metres) strands hang freely instead of lying on the head.
    """

    length: float = 0.22
    length_jitter: float = 0.12
    parting: str = "side"
    parting_offset: float = 0.03
    fringe: bool = False
    fringe_length: float = 0.09
    volume: float = 0.012
    lift: float = 0.004
    gravity: float = 0.35
    wave_amplitude: float = 0.0
    wave_period: float = 0.04
    curl: bool = False
    asymmetry: float = 0.0
    behind_ears: bool = True
    hang_height: float = -0.02


def _normalize(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-12)


def _tangential(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return vectors - (vectors * normals).sum(axis=1, keepdims=True) * normals


def comb_directions(roots: np.ndarray, normals: np.ndarray, style: HairStyle, crown: np.ndarray) -> np.ndarray:
    """(N, 3) unit tangent directions each root is combed toward."""
    x = roots[:, 0]
    if style.parting == "none":
        comb = np.tile([0.0, -0.3, -1.0], (len(roots), 1))
    else:
        parting_x = 0.0 if style.parting == "centre" else style.parting_offset
        side = np.where(x >= parting_x, 1.0, -1.0)
        comb = np.stack([side, -0.4 * np.ones_like(x), -0.15 * np.ones_like(x)], axis=1)
    # Away from the crown everywhere but on top: the sides and back simply fall.
    away = _normalize(roots - crown)
    height = np.clip((roots[:, 1] - crown[1] + 0.05) / 0.05, 0.0, 1.0)[:, None]
    comb = height * _normalize(comb) + (1 - height) * away
    # Without a fringe the front hair is combed back off the face.
    frontness = np.clip((roots[:, 2] - crown[2]) / 0.04, 0.0, 1.0)[:, None]
    comb = comb + 3.0 * frontness * np.array([0.0, 0.0, -1.0])
    if style.fringe:
        front = (roots[:, 2] > crown[2] + 0.04) & (roots[:, 1] > crown[1] - 0.06)
        comb[front] = [0.0, -0.5, 1.0]
    if style.behind_ears:
        # Side hair heads backward so it passes behind the ears.
        low_side = (np.abs(x) > 0.05) & (roots[:, 1] < crown[1] - 0.05)
        comb[low_side] += np.array([0.0, 0.0, -0.6])
    return _normalize(_tangential(_normalize(comb), normals))


def grow_style(head, style: HairStyle, strand_count: int = 6000, step: float = 0.005,
               seed: int = 0) -> Strands:
    """Grow a procedural hairstyle on a head.

    Parameters
    ----------
    head : HeadModel
    style : HairStyle
    strand_count : int, default: 6000
    step : float, default: 0.005
        Vertex spacing, metres.
    seed : int, default: 0

    Returns
    -------
    Strands
        Root to tip, roots on the scalp, no vertex inside the head.
    """
    rng = np.random.default_rng(seed)
    distance = head.signed_distance_volume()
    roots, faces = head.scalp.sample_surface(strand_count, rng)
    normals = head.scalp.face_normals()[faces]
    crown = head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])]
    lengths = style.length * (1 + style.length_jitter * rng.standard_normal(strand_count))
    lengths *= 1 + style.asymmetry * np.clip(roots[:, 0] / 0.08, -1, 1)
    if style.fringe:
        front = (roots[:, 2] > crown[2] + 0.04) & (roots[:, 1] > crown[1] - 0.06)
        lengths[front] = np.minimum(lengths[front], style.fringe_length
                                    * (1 + 0.1 * rng.standard_normal(front.sum())))
    lengths = np.clip(lengths, 2 * step, None)
    layer = style.lift + style.volume * rng.random(strand_count) ** 0.7
    steps = int(np.ceil(lengths.max() / step))
    position = roots.copy()
    heading = normals.copy()
    comb = comb_directions(roots, normals, style, crown)
    path = np.empty((steps + 1, strand_count, 3))
    path[0] = position
    down = np.array([0.0, -1.0, 0.0])
    for i in range(1, steps + 1):
        arc = i * step
        outward = _gradient(distance, position)
        # Leave the scalp along its normal, follow the comb, then gravity takes over.
        leaving = max(0.0, 1.0 - arc / 0.012)
        target = (leaving * outward + (1 - leaving) * comb
                  + style.gravity * min(1.0, arc / 0.05) * down)
        heading = _normalize(0.6 * heading + 0.4 * _normalize(target))
        previous = position
        position = position + step * heading
        # Each strand keeps to its own layer of the shell while it lies on the head (it
        # clings), and below the hang height it falls freely, only kept out of the head.
        new_distance = distance.sample(position, fill=1.0)
        correction = np.minimum(layer, arc) - new_distance
        clinging = position[:, 1] > style.hang_height
        correction = np.where(clinging, np.clip(correction, -step, step), np.clip(correction, 0.0, None))
        position = position + correction[:, None] * _gradient(distance, position)
        heading = _normalize(position - previous)
        path[i] = position
        comb = _normalize(0.9 * comb + 0.1 * heading)
    polylines = []
    counts = np.minimum(np.ceil(lengths / step).astype(int) + 1, steps + 1)
    for s in range(strand_count):
        polyline = path[:counts[s], s]
        if style.wave_amplitude > 0:
            polyline = _add_waves(polyline, style, rng.random() * 2 * np.pi, distance)
        polylines.append(polyline)
    return Strands.from_list(polylines)


def _gradient(distance, points: np.ndarray, h: float | None = None) -> np.ndarray:
    """(N, 3) unit gradient of a signed-distance Volume at points (outward from the head)."""
    h = distance.spacing if h is None else h
    offsets = np.eye(3) * h
    gradient = np.stack([distance.sample(points + o, fill=1.0) - distance.sample(points - o, fill=1.0)
                         for o in offsets], axis=1)
    return _normalize(gradient)


def _add_waves(polyline: np.ndarray, style: HairStyle, phase: float, distance) -> np.ndarray:
    """Waves (or curls) across the strand, growing in from zero at the root."""
    tangent = np.gradient(polyline, axis=0)
    tangent = _normalize(tangent)
    outward = _gradient(distance, polyline)
    side = _normalize(np.cross(tangent, outward))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    ramp = np.clip(arc / 0.04, 0.0, 1.0)
    angle = 2 * np.pi * arc / style.wave_period + phase
    offset = style.wave_amplitude * ramp[:, None] * np.sin(angle)[:, None] * side
    if style.curl:
        offset += style.wave_amplitude * ramp[:, None] * np.cos(angle)[:, None] * outward
    waved = polyline + offset
    # Curls may not dip into the head.
    inside = distance.sample(waved, fill=1.0) < 0.002
    waved[inside] = polyline[inside]
    return waved
