"""The deterministic list of hairstyles the procedural database is grown from.

The list opens with hand-picked classics (buzz cut, bob, pixie, long hair behind and in front
of the shoulders, an afro...) and continues with styles drawn by a sampler over the knobs of
:class:`~hairstudio.database.procedural.HairStyle`. Entry ``i`` depends only on ``i``, so
any prefix of the list is the start of every longer list.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hairstudio.database.procedural import HairStyle

#: Models in the full procedural database (the paper's has 343).
DEFAULT_COUNT = 300
#: Share of the sampled styles of 15 cm and longer that are tied up (ponytails and buns).
TIED_SHARE = 0.25
#: Seed of the style sampler (changing it changes the database: bump GENERATOR_VERSION).
SAMPLER_SEED = 20170730


@dataclass(frozen=True)
class StyleEntry:
    """One model of the procedural database, before it is grown.

    Attributes
    ----------
    id : str
        ``proc-NNN``.
    style : HairStyle
    seed : int
        Seed of :func:`~hairstudio.database.procedural.grow_style`.
    """

    id: str
    style: HairStyle
    seed: int

    @property
    def description(self) -> str:
        return describe_style(self.style)


def _classics() -> list[HairStyle]:
    """Hand-picked styles that open the list (so even a small database has the classics)."""
    H = HairStyle
    return [
        # Buzz cut.
        H(length=0.015, length_jitter=0.1, parting="none", volume=0.003, lift=0.001),
        # Chin-length bob, over the ears.
        H(length=0.16, parting="side", parting_offset=0.035, cut_height=-0.07, length_jitter=0.05,
          behind_ears=False),
        # Long and straight, down the back.
        H(length=0.4, parting="centre", drape="behind", volume=0.01),
        # Long waves falling forward over the chest.
        H(length=0.38, parting="side", drape="front", wave_amplitude=0.005, wave_period=0.06,
          volume=0.014),
        # Pixie with a side-swept fringe.
        H(length=0.07, parting="side", parting_offset=-0.035, side_ratio=0.45, back_ratio=0.5,
          fringe=True, fringe_length=0.06, fringe_sweep=0.7),
        # Afro.
        H(length=0.12, parting="none", curl=True, wave_amplitude=0.008, wave_period=0.02,
          volume=0.028, lift=0.005, stand=0.15, gravity=0.15, hang_height=-0.2,
          length_jitter=0.08),
        # Undercut.
        H(length=0.09, parting="side", parting_offset=0.03, side_ratio=0.15, back_ratio=0.3,
          volume=0.01, stand=0.1),
        # Straight, blunt fringe and blunt ends.
        H(length=0.3, parting="centre", fringe=True, fringe_length=0.08, drape="free",
          cut_height=-0.17, length_jitter=0.05),
        # Big curls down the back.
        H(length=0.33, parting="centre", curl=True, wave_amplitude=0.01, wave_period=0.028,
          volume=0.03, flare=0.12, drape="behind"),
        # Crew cut.
        H(length=0.035, parting="none", volume=0.008, lift=0.002, stand=0.35, gravity=0.2),
        # Asymmetric bob with a long swept fringe.
        H(length=0.22, parting="side", parting_offset=0.04, asymmetry=0.45, cut_height=-0.12,
          fringe=True, fringe_length=0.1, fringe_sweep=-0.8),
        # Shoulder-length waves, ears showing.
        H(length=0.26, parting="side", parting_offset=-0.03, wave_amplitude=0.006,
          wave_period=0.05, tuck_ears=True, drape="behind", flare=0.08),
        # Mullet.
        H(length=0.12, parting="none", back_ratio=2.2, side_ratio=0.6, frizz=0.08),
        # Long, swept to one side, in front of the shoulders.
        H(length=0.4, parting="side", parting_offset=0.04, sweep=0.12, drape="front",
          behind_ears=False, volume=0.016),
        # Shag.
        H(length=0.2, parting="centre", behind_ears=False, volume=0.02, flare=0.2,
          wave_amplitude=0.004, wave_period=0.035, frizz=0.1),
        # Short with a short fringe, ears showing.
        H(length=0.14, parting="side", side_ratio=0.8, fringe=True, fringe_length=0.04,
          tuck_ears=True),
    ]


def _pick(rng, options, weights):
    weights = np.asarray(weights, np.float64)
    return options[int(rng.choice(len(options), p=weights / weights.sum()))]


def sample_style(rng: np.random.Generator) -> HairStyle:
    """One random hairstyle: length class first, then the knobs that suit it."""
    length_class = _pick(rng, ["buzz", "very short", "short", "medium", "shoulder", "long"],
                         [0.035, 0.12, 0.17, 0.22, 0.23, 0.225])
    low, high = {"buzz": (0.012, 0.025), "very short": (0.03, 0.07), "short": (0.07, 0.13),
                 "medium": (0.13, 0.22), "shoulder": (0.22, 0.32), "long": (0.32, 0.46)}[length_class]
    knobs = dict(length=float(rng.uniform(low, high)), length_jitter=float(rng.uniform(0.05, 0.18)))
    short = length_class in ("buzz", "very short")
    knobs["parting"] = _pick(rng, ["centre", "side", "none"], [1, 1.3, 0.9 if not short else 2])
    if knobs["parting"] == "side":
        knobs["parting_offset"] = float(rng.choice([-1, 1]) * rng.uniform(0.02, 0.045))
    texture = "straight" if length_class == "buzz" else _pick(rng, ["straight", "wavy", "curly"],
                                                               [0.45, 0.3, 0.25])
    if texture == "wavy":
        knobs.update(wave_amplitude=float(rng.uniform(0.003, 0.008)),
                     wave_period=float(rng.uniform(0.035, 0.07)))
    elif texture == "curly":
        knobs.update(curl=True, wave_amplitude=float(rng.uniform(0.005, 0.012)),
                     wave_period=float(rng.uniform(0.016, 0.03)))
    volume_class = _pick(rng, ["thin", "normal", "big"], [0.3, 0.45, 0.25 if texture != "curly" else 0.6])
    volume = {"thin": (0.004, 0.008), "normal": (0.008, 0.016), "big": (0.016, 0.03)}[volume_class]
    knobs["volume"] = float(rng.uniform(*volume)) * (0.3 if length_class == "buzz" else 1.0)
    knobs["lift"] = float(rng.uniform(0.001, 0.003) if short else rng.uniform(0.002, 0.007))
    knobs["gravity"] = float(rng.uniform(0.25, 0.45))
    if short and rng.random() < 0.4:
        knobs["stand"] = float(rng.uniform(0.1, 0.4))
    if length_class != "buzz":
        fringe = _pick(rng, ["none", "short", "long"], [0.5, 0.25, 0.25])
        if fringe != "none":
            knobs["fringe"] = True
            knobs["fringe_length"] = float(rng.uniform(0.035, 0.06) if fringe == "short"
                                           else rng.uniform(0.07, 0.11))
            if rng.random() < 0.5:
                knobs["fringe_sweep"] = float(rng.choice([-1, 1]) * rng.uniform(0.3, 1.0))
    knobs["behind_ears"] = bool(rng.random() < 0.55)
    if knobs["behind_ears"] and rng.random() < 0.5:
        knobs["tuck_ears"] = True
    if rng.random() < 0.25:
        knobs["asymmetry"] = float(rng.choice([-1, 1]) * rng.uniform(0.15, 0.45))
    if length_class in ("very short", "short") and rng.random() < 0.35:
        knobs["side_ratio"] = float(rng.uniform(0.15, 0.6))
        knobs["back_ratio"] = float(rng.uniform(0.3, 1.0))
    elif length_class in ("medium", "shoulder", "long") and rng.random() < 0.25:
        knobs["back_ratio"] = float(rng.uniform(1.15, 1.5))
    if length_class in ("medium", "shoulder") and rng.random() < 0.3:
        knobs["cut_height"] = float(rng.uniform(-0.14, -0.04))
    if length_class in ("shoulder", "long"):
        knobs["drape"] = _pick(rng, ["free", "behind", "front"], [0.3, 0.35, 0.35])
        if rng.random() < 0.15:
            knobs["sweep"] = float(rng.choice([-1, 1]) * rng.uniform(0.05, 0.15))
    if length_class in ("medium", "shoulder", "long") and (texture == "curly" or rng.random() < 0.25):
        knobs["flare"] = float(rng.uniform(0.04, 0.2))
    if rng.random() < 0.2:
        knobs["frizz"] = float(rng.uniform(0.04, 0.12))
    knobs["hang_height"] = float(rng.uniform(-0.04, 0.0))
    return HairStyle(**knobs)


def tie_up(style: HairStyle, rng: np.random.Generator) -> HairStyle:
    """``style`` tied into a ponytail or a bun (for :data:`TIED_SHARE` of the long enough
    ones), or ``style`` itself; ``rng`` is a stream of its own, so the untied styles are
    those of the list before ties existed."""
    if style.length < 0.15 or rng.random() >= TIED_SHARE:
        return style
    tie = _pick(rng, ["ponytail", "bun"], [0.65, 0.35])
    if tie == "ponytail":
        knobs = dict(tie_height=float(rng.uniform(-0.02, 0.11)),
                     length=float(style.length * rng.uniform(0.6, 0.95)))
    else:
        knobs = dict(tie_height=float(rng.uniform(0.0, 0.11)), length=float(rng.uniform(0.1, 0.22)))
    # Pulled tight: thinner on the head than loose hair; partings and fringes are gone.
    return dataclasses.replace(style, tie=tie, parting="none", fringe=False, drape="free",
                               cut_height=None, volume=min(style.volume, 0.01), asymmetry=0.0,
                               sweep=0.0, side_ratio=1.0, back_ratio=1.0, **knobs)


def database_styles(count: int = DEFAULT_COUNT) -> list[StyleEntry]:
    """The first ``count`` styles of the procedural database.

    Parameters
    ----------
    count : int
        Any number; entry ``i`` is the same for every ``count > i``.

    Returns
    -------
    list of StyleEntry
        Ids ``proc-000``, ``proc-001``, ...
    """
    classics = _classics()
    entries = []
    for i in range(count):
        if i < len(classics):
            style = classics[i]
        else:
            style = tie_up(sample_style(np.random.default_rng([SAMPLER_SEED, i])),
                           np.random.default_rng([SAMPLER_SEED, i, 1]))
        entries.append(StyleEntry(f"proc-{i:03d}", style, seed=1000 + i))
    return entries


def length_word(style: HairStyle) -> str:
    """``buzz cut``, ``very short``, ``short``, ``chin-length``, ``shoulder-length`` or ``long``."""
    length = style.length
    for limit, word in ((0.028, "buzz cut"), (0.07, "very short"), (0.13, "short"),
                        (0.22, "chin-length"), (0.32, "shoulder-length")):
        if length < limit:
            return word
    return "long"


def texture_word(style: HairStyle) -> str:
    """``straight``, ``wavy`` or ``curly``."""
    if style.wave_amplitude <= 0:
        return "straight"
    return "curly" if style.curl else "wavy"


def fringe_word(style: HairStyle) -> str:
    """``no fringe``, ``short fringe`` or ``long fringe``."""
    if not style.fringe:
        return "no fringe"
    return "short fringe" if style.fringe_length < 0.065 else "long fringe"


def volume_word(style: HairStyle) -> str:
    """``thin``, ``medium volume`` or ``big`` (relative to the length for very short hair)."""
    volume = style.volume / (0.3 if style.length < 0.028 else 1.0)
    if volume < 0.008:
        return "thin"
    return "medium volume" if volume < 0.016 else "big"


def describe_style(style: HairStyle) -> str:
    """A few words on a style, e.g. ``long, wavy, side parting, long fringe, big, ...``."""
    words = [length_word(style), texture_word(style),
             {"centre": "centre parting", "side": "side parting", "none": "no parting"}[style.parting],
             fringe_word(style), volume_word(style)]
    if style.length >= 0.05 and style.tie == "none":
        words.append(("ears out" if style.tuck_ears else "behind the ears") if style.behind_ears
                     else "over the ears")
    if style.tie != "none":
        words.append(("high " if style.tie_height >= 0.06 else "low ") + style.tie)
    if style.drape != "free":
        words.append("behind the shoulders" if style.drape == "behind" else "in front of the shoulders")
    if style.cut_height is not None:
        words.append("blunt cut")
    if style.side_ratio < 0.7:
        words.append("short sides")
    if style.back_ratio > 1.1:
        words.append("long at the back")
    if abs(style.asymmetry) >= 0.1 or abs(style.sweep) >= 0.05:
        words.append("asymmetric")
    if style.flare >= 0.08:
        words.append("flared")
    if style.frizz > 0:
        words.append("frizzy")
    return ", ".join(words)


def style_dict(style: HairStyle) -> dict:
    """The style's knobs as a JSON-ready dict."""
    return dataclasses.asdict(style)
