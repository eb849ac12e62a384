"""A procedural hairstyle generator that grows strand models on a head.

Each strand starts on the scalp, leaves it along the normal, is combed away from the
parting (or back, or forward for a fringe), then falls under gravity while it slides over
a shell around the head (its own layer of the hair's volume). Below the hang height it
falls freely: it may flare out, sweep to one side, or drape behind or in front of where the
shoulders would be. Waves and curls are added as offsets across the strand's direction,
and a blunt cut may end the strands at one height. Everything follows from the style and
the seed.

Every knob added after the first version defaults to "off", and the generator skips its
work entirely then (and draws its random numbers from a second stream), so the styles of
the first version -- the bundled sample among them -- grow exactly as they did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from hairstudio.core.strands import Strands

PARTINGS = ("centre", "side", "none")
DRAPES = ("free", "behind", "front")
TIES = ("none", "ponytail", "bun")

#: Bump when the generator's output for some style changes (the database rebuilds).
GENERATOR_VERSION = 3

# Where hanging hair starts to drape over the (unmodelled) shoulders, metres (world y), and
# the height by which it has reached its side of them.
_DRAPE_TOP = -0.09
_DRAPE_FULL = -0.17
# Draped hair lies at least this far behind / in front of the neck's axis, metres (world z).
_DRAPE_BACK_Z = -0.095
_DRAPE_FRONT_Z = 0.075
# Side hair is steered out of this box in front of the ear (x beyond, y between, z above).
_EAR_HALF_WIDTH = 0.055
_EAR_Y = (-0.045, 0.035)
_EAR_BACK_Z = -0.035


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
    side_ratio : float, default: 1.0
        Length multiplier of the strands on the sides, below the temples (short sides: < 1).
    back_ratio : float, default: 1.0
        Length multiplier of the strands at the back and the nape.
    cut_height : float or None, default: None
        A blunt cut: strands end where they first reach below this height (world y, metres).
    fringe_sweep : float, default: 0.0
        Sideways component of the fringe's comb (+: toward the subject's left).
    stand : float, default: 0.0
        How much strands keep pointing away from the scalp after leaving it (spiky, afro).
    flare : float, default: 0.0
        Horizontal outward drift of hanging hair per metre it falls (A-line, big hair).
    sweep : float, default: 0.0
        Sideways drift of hanging hair per metre it falls (+: the subject's left).
    drape : str, default: "free"
        Hanging hair below the chin: ``free`` (falls straight), ``behind`` (all of it behind
        the shoulders, down the back) or ``front`` (the strands from the front half of the
        head fall forward over the chest, the rest behind).
    tuck_ears : bool, default: False
        With ``behind_ears``, also steer side hair out of the region in front of the ear,
        so the ears show.
    frizz : float, default: 0.0
        Random turn added to each step's heading (messy, flyaway hair), share of a step.
    comb_up : float, default: 0.0
        Share of the comb toward the crown (1: an updo, the hair combed up from the
        hairline and the nape to the top of the head; use with little ``gravity``).
    clump_radius : float, default: 0.0
        Waves and curls in clumps: strands rooted within about this distance (metres) of
        the same clump centre share their wave's phase, as the ringlets of real curly hair
        do (0: every strand its own random phase, which no photo can show).
    tie : str, default: "none"
        ``ponytail``: all the hair is combed over the head to a tie at the back of the head
        and hangs from it in one tail; ``bun``: it is wound around the tie into a bun.
        ``length`` is then the tail's (or the bun's wound hair's), the way to the tie comes
        on top; the parting, fringe, drape and steering knobs do not apply.
    tie_height : float, default: 0.04
        World y of the tie on the back of the head's midline, metres (the reference head's
        crown is at about 0.12, its nape at about -0.06): low ponytails near 0, high ones
        near 0.1.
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
    side_ratio: float = 1.0
    back_ratio: float = 1.0
    cut_height: float | None = None
    fringe_sweep: float = 0.0
    stand: float = 0.0
    flare: float = 0.0
    sweep: float = 0.0
    drape: str = "free"
    tuck_ears: bool = False
    frizz: float = 0.0
    comb_up: float = 0.0
    clump_radius: float = 0.0
    tie: str = "none"
    tie_height: float = 0.04

    def __post_init__(self):
        if self.parting not in PARTINGS:
            raise ValueError(f"parting must be one of {PARTINGS}, not {self.parting!r}")
        if self.drape not in DRAPES:
            raise ValueError(f"drape must be one of {DRAPES}, not {self.drape!r}")
        if self.tie not in TIES:
            raise ValueError(f"tie must be one of {TIES}, not {self.tie!r}")


def _normalize(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-12)


def _tangential(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return vectors - (vectors * normals).sum(axis=1, keepdims=True) * normals


def _fringe_roots(roots: np.ndarray, crown: np.ndarray) -> np.ndarray:
    """(N,) bool: roots at the front of the head, above the forehead, that form a fringe."""
    return (roots[:, 2] > crown[2] + 0.04) & (roots[:, 1] > crown[1] - 0.06)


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
        comb[_fringe_roots(roots, crown)] = [style.fringe_sweep, -0.5, 1.0]
    if style.comb_up:
        # Toward the crown (on top, where it is near, the comb stays as it is).
        toward = _normalize(crown - roots)
        near_crown = np.clip(np.linalg.norm(crown - roots, axis=1) / 0.04, 0.0, 1.0)[:, None]
        share = style.comb_up * near_crown
        comb = (1 - share) * _normalize(comb) + share * toward
    if style.behind_ears and not style.comb_up:
        # Side hair heads backward so it passes behind the ears.
        low_side = (np.abs(x) > 0.05) & (roots[:, 1] < crown[1] - 0.05)
        comb[low_side] += np.array([0.0, 0.0, -0.6])
    return _normalize(_tangential(_normalize(comb), normals))


def strand_lengths(roots: np.ndarray, crown: np.ndarray, style: HairStyle, step: float,
                   rng: np.random.Generator) -> np.ndarray:
    """(N,) float64 target length of the strand at each root, metres."""
    count = len(roots)
    lengths = style.length * (1 + style.length_jitter * rng.standard_normal(count))
    lengths *= 1 + style.asymmetry * np.clip(roots[:, 0] / 0.08, -1, 1)
    if style.side_ratio != 1.0:
        # Below the temples and away from the midline: the sides.
        side = (np.clip((np.abs(roots[:, 0]) - 0.035) / 0.025, 0, 1)
                * np.clip((crown[1] - 0.035 - roots[:, 1]) / 0.03, 0, 1))
        lengths *= 1 + (style.side_ratio - 1) * side
    if style.back_ratio != 1.0:
        back = (np.clip((crown[2] - 0.01 - roots[:, 2]) / 0.04, 0, 1)
                * np.clip((crown[1] - 0.04 - roots[:, 1]) / 0.04, 0, 1))
        lengths *= 1 + (style.back_ratio - 1) * back
    if style.fringe:
        front = _fringe_roots(roots, crown)
        lengths[front] = np.minimum(lengths[front], style.fringe_length
                                    * (1 + 0.1 * rng.standard_normal(front.sum())))
    return np.clip(lengths, 2 * step, None)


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
        Root to tip, roots on the scalp, points (M, 3) float32 in metres. Vertices are kept
        out of the head on its 2 mm distance grid, so a rare one may dip a fraction of a
        millimetre into the skin (:func:`hairstudio.database.model.keep_off_head` fixes
        those exactly).

    Notes
    -----
    The steering zones (ears, shoulders) are placed for the reference head's proportions.
    """
    rng = np.random.default_rng(seed)
    # The knobs added after the first version draw from their own stream.
    extra_rng = np.random.default_rng([seed, 2017])
    distance = head.signed_distance_volume()
    roots, faces = head.scalp.sample_surface(strand_count, rng)
    normals = head.scalp.face_normals()[faces]
    crown = head.scalp.vertices[np.argmax(head.scalp.vertices[:, 1])]
    if style.tie != "none":
        tie, tie_normal = tie_point(head, style.tie_height)
        tail = np.clip(style.length * (1 + style.length_jitter * extra_rng.standard_normal(len(roots))),
                       2 * step, None)
        # Room for the way over the head to the tie (about half again its chord), then the tail.
        lengths = 1.5 * np.linalg.norm(roots - tie, axis=1) + tail
        path, gathered_at = _grow_tied_paths(distance, roots, normals, lengths, style, step, tie,
                                             tie_normal, extra_rng)
        # Each strand ends its tail's length after the tie, however soon it got there.
        counts = np.where(gathered_at >= 0, gathered_at + np.ceil(tail / step).astype(int) + 1,
                          np.ceil(lengths / step).astype(int) + 1)
        counts = np.minimum(counts, len(path))
    else:
        lengths = strand_lengths(roots, crown, style, step, rng)
        path = _grow_paths(distance, roots, normals, crown, lengths, style, step, rng, extra_rng)
        counts = np.minimum(np.ceil(lengths / step).astype(int) + 1, len(path))
    if style.cut_height is not None:
        counts = _blunt_cut(path, counts, style.cut_height, extra_rng)
    phases = rng.random(strand_count) * 2 * np.pi if style.wave_amplitude > 0 else None
    if phases is not None and style.clump_radius > 0:
        phases = clump_phases(head.scalp, roots, style.clump_radius, extra_rng)
    return _strands_from_paths(path, counts, style, phases, distance)


def clump_phases(scalp, roots: np.ndarray, radius: float, rng) -> np.ndarray:
    """(N,) wave phases, radians: each root takes the phase of its nearest clump centre.

    The centres are random scalp points, one per disc of ``radius`` (metres) of scalp area.
    """
    count = max(1, int(round(scalp.face_areas().sum() / (np.pi * radius ** 2))))
    centres, _ = scalp.sample_surface(count, rng)
    centre_phase = rng.random(count) * 2 * np.pi
    _, nearest = cKDTree(centres).query(roots)
    return centre_phase[nearest]


def _grow_paths(distance, roots, normals, crown, lengths, style: HairStyle, step: float,
                rng, extra_rng) -> np.ndarray:
    """(S + 1, N, 3) float64 vertices of every strand grown to the longest length, metres."""
    strand_count = len(roots)
    layer = style.lift + style.volume * rng.random(strand_count) ** 0.7
    steps = int(np.ceil(lengths.max() / step))
    position = roots.copy()
    heading = normals.copy()
    comb = comb_directions(roots, normals, style, crown)
    path = np.empty((steps + 1, strand_count, 3))
    path[0] = position
    down = np.array([0.0, -1.0, 0.0])
    drape_z = _drape_targets(roots, crown, style, extra_rng)
    for i in range(1, steps + 1):
        arc = i * step
        # Leave the scalp along its normal, follow the comb, then gravity takes over. Past
        # the first 12 mm the normal has no weight (unless the hair stands up): not drawn
        # (it was two fifths of a database build; a zero weight added nothing).
        leaving = max(0.0, 1.0 - arc / 0.012)
        fall = style.gravity * min(1.0, arc / 0.05) * down
        if leaving > 0 or style.stand:
            outward = distance_gradient(distance, position)
            target = leaving * outward + (1 - leaving) * comb + fall
        else:
            target = (1 - leaving) * comb + fall
        if style.stand:
            target = target + style.stand * outward
        heading = _normalize(0.6 * heading + 0.4 * _normalize(target))
        if style.frizz:
            heading = _normalize(heading + style.frizz * extra_rng.standard_normal(heading.shape))
        previous = position
        position = position + step * heading
        shift = None
        if style.flare or style.sweep or drape_z is not None or style.tuck_ears:
            shift = _steering_shift(position, previous, style, drape_z, step)
            position = position + shift
        # Each strand keeps to its own layer of the shell while it lies on the head (it
        # clings), and below the hang height it falls freely, only kept out of the head.
        new_distance = sample_distance(distance, position)
        correction = np.minimum(layer, arc) - new_distance
        clinging = position[:, 1] > style.hang_height
        correction = np.where(clinging, np.clip(correction, -step, step), np.clip(correction, 0.0, None))
        # Only the strands with a correction move (the others' gradient had a zero weight).
        moving = np.flatnonzero(correction)
        position[moving] += correction[moving, None] * distance_gradient(distance, position[moving])
        moved = position - previous
        if shift is not None:
            # Steering moves the strand but does not turn it: no drift builds on itself.
            moved = moved - shift
        heading = _normalize(moved)
        path[i] = position
        comb = _normalize(0.9 * comb + 0.1 * heading)
    return path


def tie_point(head, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Where tied hair is gathered: ((3,) point, (3,) unit outward normal), metres.

    The rearmost point of the head's surface on its midline at world y ``height``, lifted
    off the skin by the gathered hair's thickness (12 mm).
    """
    vertices = head.mesh.vertices
    near = vertices[(np.abs(vertices[:, 0]) < 0.015) & (np.abs(vertices[:, 1] - height) < 0.01)]
    if not len(near):
        raise ValueError(f"the head has no surface at tie height {height} m")
    back = near[np.argmin(near[:, 2])].astype(np.float64)
    normal = distance_gradient(head.signed_distance_volume(), back[None])[0]
    return back + 0.012 * normal, normal


#: Hair within this distance of the tie is gathered into it, metres.
_GATHER_RADIUS = 0.012


def _tail_centre(tie, normal, first, steps: int, step: float):
    """A ponytail's centre line: out of the tie along its normal, then down.

    Returns ``(steps + 1, 3)`` points and ``(steps + 1, 3)`` unit directions across the tail
    that turn with it (with ``first``, the tail's cross-section at each point), metres.
    """
    arc = np.arange(steps + 1) * step
    bend = np.clip(arc / 0.06, 0.0, 1.0)[:, None]
    heading = _normalize((1 - bend) * normal + bend * np.array([0.0, -1.0, 0.0]) + 0.15 * normal)
    points = tie + np.concatenate([np.zeros((1, 3)), np.cumsum(heading[:-1] * step, axis=0)])
    return points, _normalize(np.cross(heading, first))


def _grow_tied_paths(distance, roots, normals, lengths, style: HairStyle, step: float, tie,
                     tie_normal, rng) -> tuple[np.ndarray, np.ndarray]:
    """Tied hair (``style.tie``): ((S + 1, N, 3) float64 vertices, metres; (N,) int64 step
    at which each strand reached the tie, -1 for none).

    Each strand leaves the scalp along its normal and is combed over the head (on its own
    layer of the shell, as loose hair) straight toward the tie; within
    :data:`_GATHER_RADIUS` of it the strand is gathered: it keeps its place across the tail
    (or its angle around the bun) and follows the tail's centre line down, the tail
    fanning out as it falls and resting on the back (kept out of the head and body), or
    winds around the tie on a ring of its own radius, the bun growing outward as it fills.
    """
    strand_count = len(roots)
    layer = style.lift + style.volume * rng.random(strand_count) ** 0.7
    steps = int(np.ceil(lengths.max() / step))
    position, heading = roots.copy(), normals.copy()
    path = np.empty((steps + 1, strand_count, 3))
    path[0] = position
    gathered_at = np.full(strand_count, -1)
    across = np.zeros((strand_count, 3))
    # Two directions across the tie's normal: the plane of the bun's rings.
    first = _normalize(np.cross(tie_normal, [0.0, 1.0, 0.0])[None])[0]
    second = np.cross(tie_normal, first)
    centre, centre_second = _tail_centre(tie, tie_normal, first, steps, step)
    ring_radius = 0.015 + 0.02 * rng.random(strand_count)
    ring_height = 0.03 * rng.random(strand_count)
    fill = rng.random(strand_count)
    for i in range(1, steps + 1):
        arc = i * step
        loose = gathered_at < 0
        outward = distance_gradient(distance, position)
        toward = tie - position
        near = np.linalg.norm(toward, axis=1)
        # Over the head along it, then (the last few centimetres) straight into the tie.
        direct = np.clip((0.04 - near) / 0.03, 0.0, 1.0)[:, None]
        comb = (1 - direct) * _normalize(_tangential(toward, outward)) + direct * _normalize(toward)
        # Pulled tight to the tie: the hair leaves the scalp in a shorter curve than loose hair.
        leaving = max(0.0, 1.0 - arc / 0.006)
        heading = _normalize(0.6 * heading + 0.4 * _normalize(leaving * outward + (1 - leaving) * comb))
        moved = position + step * heading
        correction = np.clip(np.minimum(layer, arc) * (1 - direct[:, 0]) + 0.004 * direct[:, 0]
                             - sample_distance(distance, moved), -step, step)
        moved = moved + correction[:, None] * distance_gradient(distance, moved)
        position = np.where(loose[:, None], moved, position)
        arriving = loose & (np.linalg.norm(tie - position, axis=1) < _GATHER_RADIUS)
        if arriving.any():
            gathered_at[arriving] = i
            offset = position[arriving] - tie
            offset -= (offset @ tie_normal)[:, None] * tie_normal
            # Filling the tail's cross-section, not only its rim.
            across[arriving] = offset * np.sqrt(fill[arriving])[:, None]
        tied = ~loose | arriving
        if tied.any():
            along = (i - gathered_at[tied]) * step
            if style.tie == "bun":
                position[tied] = _bun_points(tie, tie_normal, first, second, across[tied],
                                             ring_radius[tied], ring_height[tied], along)
            else:
                # The place across the tail, turned with it as it bends down.
                fan = np.minimum(1.0 + along / 0.05, 3.5)[:, None]
                k = i - gathered_at[tied]
                place = (across[tied] @ first)[:, None] * first + (across[tied] @ second)[:, None] * centre_second[k]
                position[tied] = centre[k] + fan * place
            # Resting on the back and shoulders, never inside them.
            clearance = np.clip(0.002 - sample_distance(distance, position[tied]), 0.0, None)
            position[tied] += clearance[:, None] * distance_gradient(distance, position[tied])
        path[i] = position
    return path, gathered_at


def _bun_points(tie, normal, first, second, across, ring_radius, ring_height, along) -> np.ndarray:
    """(K, 3) gathered strands wound ``along`` metres around the tie, each on its own ring.

    A strand reaches its ring (``ring_radius`` across the tie's normal, ``ring_height``
    along it, metres) over its first 3 cm; the rings narrow away from the head, so the bun
    is a dome.
    """
    start_radius = np.linalg.norm(across, axis=1)
    start_angle = np.arctan2(across @ second, across @ first)
    reach = np.clip(along / 0.03, 0.0, 1.0)
    height = reach * ring_height
    dome = np.sqrt(np.clip(1.0 - (height / 0.035) ** 2, 0.2, 1.0))
    radius = start_radius + (ring_radius * dome - start_radius) * reach
    angle = start_angle + along / np.maximum(radius, 1e-3)
    return (tie + height[:, None] * normal + (radius * np.cos(angle))[:, None] * first
            + (radius * np.sin(angle))[:, None] * second)


def _drape_targets(roots, crown, style: HairStyle, rng) -> np.ndarray | None:
    """(N,) float64 depth (world z, metres) each strand drapes to, or None for ``free``."""
    if style.drape == "free":
        return None
    # Each strand its own depth, so the draped hair is a layer, not a sheet.
    behind = _DRAPE_BACK_Z - 0.03 * rng.random(len(roots))
    if style.drape == "behind":
        return behind
    in_front = _DRAPE_FRONT_Z + 0.03 * rng.random(len(roots))
    # The front half of the head (ahead of the ears), away from the midline.
    forward = (roots[:, 2] > crown[2] + 0.005) & (np.abs(roots[:, 0]) > 0.02)
    return np.where(forward, in_front, behind)


def _steering_shift(position, previous, style: HairStyle, drape_z, step: float) -> np.ndarray:
    """(N, 3) this step's displacement by flare, sweep, drape and ear tuck, metres."""
    shift = np.zeros_like(position)
    fall = np.clip(previous[:, 1] - position[:, 1], 0.0, None)
    hanging = position[:, 1] < style.hang_height
    if style.flare:
        radial = _normalize(position[:, [0, 2]] - np.array([0.0, -0.01]))
        shift[:, [0, 2]] += (style.flare * fall * hanging)[:, None] * radial
    if style.sweep:
        shift[:, 0] += style.sweep * fall * hanging
    if drape_z is not None:
        # Reach the drape depth between the chin and the shoulders, at most 0.8 step a step.
        strength = np.clip((_DRAPE_TOP - position[:, 1]) / (_DRAPE_TOP - _DRAPE_FULL), 0.0, 1.0)
        wanted = strength * (drape_z - position[:, 2])
        shift[:, 2] += np.clip(wanted, -0.8 * step, 0.8 * step) * hanging
    if style.tuck_ears and style.behind_ears:
        in_front_of_ear = ((np.abs(position[:, 0]) > _EAR_HALF_WIDTH)
                           & (position[:, 1] > _EAR_Y[0]) & (position[:, 1] < _EAR_Y[1])
                           & (position[:, 2] > _EAR_BACK_Z))
        shift[:, 2] -= 0.8 * step * in_front_of_ear
    return shift


def _blunt_cut(path: np.ndarray, counts: np.ndarray, cut_height: float, rng) -> np.ndarray:
    """(N,) int vertex counts after cutting every strand where it first goes below the cut."""
    cut = cut_height + 0.004 * rng.standard_normal(path.shape[1])
    below = path[:, :, 1] < cut[None, :]
    first_below = np.where(below.any(axis=0), below.argmax(axis=0), len(path))
    return np.clip(np.minimum(counts, first_below), 3, None)


def _strands_from_paths(path, counts, style: HairStyle, phases, distance) -> Strands:
    """The first ``counts[s]`` vertices of each path column as strands, waved when asked."""
    valid = np.arange(len(path))[:, None] < counts[None, :]
    # Strand after strand: the columns of the (vertex, strand) grid in turn.
    points = path.transpose(1, 0, 2)[valid.T]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    if style.wave_amplitude > 0:
        points = _add_waves(path, counts, valid, points, style, phases, distance)
    return Strands(points, offsets)


@njit(cache=True, nogil=True)
def _trilinear_at(values, origin, spacing, x, y, z, fill):
    """Trilinear value of a (NX, NY, NZ) grid at world (x, y, z); ``fill`` off the grid
    (as ``scipy.ndimage.map_coordinates(order=1, mode="constant")``)."""
    u, v, w = (x - origin[0]) / spacing, (y - origin[1]) / spacing, (z - origin[2]) / spacing
    nx, ny, nz = values.shape
    if not (0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1 and 0.0 <= w <= nz - 1):
        return fill
    i, j, k = min(int(u), nx - 2), min(int(v), ny - 2), min(int(w), nz - 2)
    fu, fv, fw = u - i, v - j, w - k
    c00 = values[i, j, k] * (1 - fu) + values[i + 1, j, k] * fu
    c10 = values[i, j + 1, k] * (1 - fu) + values[i + 1, j + 1, k] * fu
    c01 = values[i, j, k + 1] * (1 - fu) + values[i + 1, j, k + 1] * fu
    c11 = values[i, j + 1, k + 1] * (1 - fu) + values[i + 1, j + 1, k + 1] * fu
    return (c00 * (1 - fv) + c10 * fv) * (1 - fw) + (c01 * (1 - fv) + c11 * fv) * fw


@njit(cache=True, nogil=True)
def _trilinear(values, origin, spacing, points, fill):
    out = np.empty(points.shape[0])
    for n in range(points.shape[0]):
        out[n] = _trilinear_at(values, origin, spacing, points[n, 0], points[n, 1], points[n, 2], fill)
    return out


@njit(cache=True, nogil=True)
def _central_gradient(values, origin, spacing, points, h, fill):
    out = np.empty((points.shape[0], 3))
    for n in range(points.shape[0]):
        x, y, z = points[n, 0], points[n, 1], points[n, 2]
        gx = (_trilinear_at(values, origin, spacing, x + h, y, z, fill)
              - _trilinear_at(values, origin, spacing, x - h, y, z, fill))
        gy = (_trilinear_at(values, origin, spacing, x, y + h, z, fill)
              - _trilinear_at(values, origin, spacing, x, y - h, z, fill))
        gz = (_trilinear_at(values, origin, spacing, x, y, z + h, fill)
              - _trilinear_at(values, origin, spacing, x, y, z - h, fill))
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        scale = 1.0 / norm if norm > 0 else 0.0
        out[n, 0], out[n, 1], out[n, 2] = gx * scale, gy * scale, gz * scale
    return out


def _grid(distance):
    values = distance.values
    if values.dtype != np.float32 or not values.flags.c_contiguous:
        values = np.ascontiguousarray(values, np.float32)
    return values, np.asarray(distance.origin, np.float64), float(distance.spacing)


def sample_distance(distance, points: np.ndarray) -> np.ndarray:
    """(N,) float64 trilinear samples of a signed-distance Volume at points, 1.0 off its grid.

    ``distance.sample(points, fill=1.0)`` in a compiled loop: the generator samples the
    head's distance about ten times a step for every strand, and scipy's general
    ``map_coordinates`` was two thirds of a database build.
    """
    values, origin, spacing = _grid(distance)
    return _trilinear(values, origin, spacing, np.ascontiguousarray(points, np.float64), 1.0)


def distance_gradient(distance, points: np.ndarray, h: float | None = None) -> np.ndarray:
    """(N, 3) unit gradient of a signed-distance Volume at points (outward from the head):
    central differences ``h`` (default: a voxel) apart; zero where it vanishes."""
    values, origin, spacing = _grid(distance)
    h = spacing if h is None else float(h)
    return _central_gradient(values, origin, spacing, np.ascontiguousarray(points, np.float64), h, 1.0)


def _add_waves(path, counts, valid, points, style: HairStyle, phases, distance) -> np.ndarray:
    """(M, 3) strand vertices with waves (or curls) across them, growing in from zero at the root.

    Computed for all strands at once on the (vertex, strand) grid, with the same arithmetic
    as a per-strand ``np.gradient`` / ``np.cumsum`` so results do not depend on batching.
    """
    tangent = np.empty_like(path)
    tangent[1:-1] = (path[2:] - path[:-2]) / 2.0
    tangent[0] = path[1] - path[0]
    columns = np.arange(path.shape[1])
    last = counts - 1
    # A strand's last vertex takes the one-sided difference, as np.gradient does at an end.
    tangent[last, columns] = path[last, columns] - path[last - 1, columns]
    tangent = _normalize(tangent.transpose(1, 0, 2)[valid.T])
    outward = distance_gradient(distance, points)
    side = _normalize(np.cross(tangent, outward))
    segment = np.linalg.norm(np.diff(path, axis=0), axis=2)
    arc_grid = np.concatenate([np.zeros((1, path.shape[1])), np.cumsum(segment, axis=0)])
    arc = arc_grid.T[valid.T]
    phase = np.repeat(phases, counts)
    ramp = np.clip(arc / 0.04, 0.0, 1.0)
    angle = 2 * np.pi * arc / style.wave_period + phase
    offset = style.wave_amplitude * ramp[:, None] * np.sin(angle)[:, None] * side
    if style.curl:
        offset += style.wave_amplitude * ramp[:, None] * np.cos(angle)[:, None] * outward
    waved = points + offset
    # Curls may not dip into the head.
    inside = sample_distance(distance, waved) < 0.002
    waved[inside] = points[inside]
    return waved
