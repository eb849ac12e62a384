"""The experiments' test cases and what is measured on each result.

A case is a four-view capture with its truth strands: the bundled sample, or a procedural
hairstyle outside the database (its own knobs, seed 202; the database's seeds are 1000 + i)
rendered like the sample and built on first use under ``OUT/cases/``; ``shoulders`` is
grown against the reference bust and photographed with it (long hair over the shoulders).
A case of :data:`NOISY_CASES` is another case whose cameras the user got slightly wrong: the
reconstruction is given the turned cameras, and is measured with the true ones.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.eval.evaluate import compare_views, view_cameras
from hairstudio.eval.strand_metrics import strand_scores
from hairstudio.experiments.noise import noisy_capture
from hairstudio.io.strand_formats import read_data
from hairstudio.reconstruction import load_inputs, run_pipeline
from hairstudio.resources import make_sample, sample_dir

#: Hairstyles outside the database.
STYLES = {
    "straight": dict(length=0.24, parting="centre", volume=0.013),
    "wavy": dict(length=0.26, parting="side", parting_offset=-0.025, wave_amplitude=0.005,
                 wave_period=0.045, volume=0.015, clump_radius=0.012),
    "curly": dict(length=0.18, parting="none", curl=True, wave_amplitude=0.006, wave_period=0.04,
                  volume=0.018, clump_radius=0.015),
    "long": dict(length=0.36, parting="side", volume=0.014, drape="behind"),
    "short": dict(length=0.07, parting="side", volume=0.01),
    # Melding (paper Fig. 14) needs masks that "roughly correspond to a plausible 3D shape"
    # (Sec. 5.1): curls at the straight style's length, and waves at the sample's.
    "curly-long": dict(length=0.24, parting="centre", volume=0.011, curl=True,
                       wave_amplitude=0.004, wave_period=0.04, clump_radius=0.012),
    "sample-wavy": dict(length=0.2, parting="side", parting_offset=0.03, volume=0.014,
                        wave_amplitude=0.005, wave_period=0.045, clump_radius=0.012),
    # Kept aside for the curls from the photos (measured, never tuned on): tighter and
    # longer than "curly", parted in the centre.
    "curly-tight": dict(length=0.22, parting="centre", curl=True, wave_amplitude=0.005,
                        wave_period=0.03, volume=0.016, clump_radius=0.01),
    # Long enough to rest on the shoulders; framed to show them (BODY_CASES).
    "shoulders": dict(length=0.42, parting="centre", volume=0.014, drape="front",
                      wave_amplitude=0.003, wave_period=0.06),
    # Tied hair, with knobs the database's sampler does not draw (a slight wave in the tail).
    "ponytail": dict(length=0.27, parting="none", volume=0.007, lift=0.002, tie="ponytail",
                     tie_height=0.045, wave_amplitude=0.003, wave_period=0.05),
    "bun": dict(length=0.17, parting="none", volume=0.006, lift=0.002, tie="bun", tie_height=0.085),
    # A bob with a deep side part, over the ears, cut bluntly at the jaw.
    "bob": dict(length=0.19, parting="side", parting_offset=-0.04, volume=0.016, cut_height=-0.095,
                behind_ears=False, length_jitter=0.06),
}
#: Cases framed to show the bust (every case is grown against it and photographed with it):
#: ``make_sample``'s ``span`` (metres the image's height covers) and ``centre``.
BODY_CASES = {"shoulders": dict(span=0.7, centre=(0.0, -0.15, 0.0)),
              "ponytail": dict(span=0.55, centre=(0.0, -0.08, 0.0))}
#: Case -> (the case it photographs, degrees each view's yaw and pitch are off by (normal
#: sigma), seed of the draw): issue 13's "one with 2-degree camera noise".
NOISY_CASES = {"straight-2deg": ("straight", 2.0, 0)}
CASE_NAMES = ("sample", *STYLES, *NOISY_CASES)
CASE_SEED = 202


@dataclass(eq=False)
class Case:
    """A capture with its truth.

    Parameters
    ----------
    name : str
    capture : Capture
    head : HeadModel
    truth : Strands
        The strands the photos were rendered from.
    given : Capture or None
        The capture the reconstruction is given when it is not ``capture`` (the same photos
        with wrong cameras, :data:`NOISY_CASES`); ``capture`` holds the true cameras.
    """

    name: str
    capture: object
    head: object
    truth: object
    given: object = None

    @property
    def input_capture(self):
        """The capture a reconstruction of this case starts from."""
        return self.capture if self.given is None else self.given


def case_folder(name: str, out, size: int = 800, strand_count: int = 6000) -> Path:
    """The folder holding case ``name``'s ``cameras.json`` and ``truth.data`` (built once)."""
    if name == "sample" and size == 800 and strand_count == 6000:
        return sample_dir()
    if name not in CASE_NAMES:
        raise InputError(None, f"unknown case {name!r} (expected one of {', '.join(CASE_NAMES)})")
    if name in NOISY_CASES:
        return case_folder(NOISY_CASES[name][0], out, size, strand_count)
    from hairstudio.database.procedural import HairStyle

    # "-bust": made with the reference bust (cases made before it, on the head alone, are not reused).
    folder = Path(out) / "cases" / f"{name}-{size}px-{strand_count}-bust"
    if not (folder / "cameras.json").is_file():
        style = None if name == "sample" else HairStyle(**STYLES[name])
        seed = {} if name == "sample" else {"seed": CASE_SEED}
        framing = BODY_CASES.get(name, {})
        make_sample(folder, strand_count=strand_count, size=size, style=style, **seed, **framing)
    return folder


def load_case(name: str, out, size: int = 800, strand_count: int = 6000) -> Case:
    """Case ``name`` (see :data:`CASE_NAMES`); ``size`` and ``strand_count`` make smaller
    ones for quick runs."""
    folder = case_folder(name, out, size, strand_count)
    capture, head = load_inputs(folder / "cameras.json")
    given = None
    if name in NOISY_CASES:
        _, sigma, seed = NOISY_CASES[name]
        given = noisy_capture(capture, head, "direction", sigma, seed)
    return Case(name, capture, head, read_data(folder / "truth.data"), given)


def measure(strands, truth, capture, head, input_views=None) -> dict:
    """The numbers of one result against its truth.

    Parameters
    ----------
    strands, truth : Strands
    capture : Capture
        The case's whole capture: its views and their 45-degree diagonals are measured.
    head : HeadModel
    input_views : collection of str, optional
        The views the reconstruction saw (default all of the capture's); the others count
        as held out.

    Returns
    -------
    dict
        ``per_view`` (kind, IoU, orientation error in degrees of each view) and the means
        ``iou_input``, ``iou_held_out``, ``error_input``, ``error_held_out``, and
        ``f1_2mm``, ``f1_4mm``, ``directed_f1_10mm`` (strand F1 at (2 mm, 20 deg),
        (4 mm, 40 deg) and directed at (10 mm, 45 deg)), and ``inside_head`` (share of
        the strand points more than 0.1 mm inside the head or its body).
    """
    cameras = view_cameras(capture)
    if input_views is not None:
        cameras = {name: ("input" if name in input_views else "held-out", camera)
                   for name, (_, camera) in cameras.items()}
    views = compare_views(strands, truth, cameras, head.occluder)
    scores = strand_scores(strands, truth, seed=0)["thresholds"]
    numbers = {"per_view": {name: {"kind": v["kind"], "iou": round(float(v["iou"]), 4),
                                "error_deg": round(float(v["orientation_error_deg"]), 3)}
                         for name, v in views.items()}}
    for kind, key in (("input", "input"), ("held-out", "held_out")):
        chosen = [v for v in views.values() if v["kind"] == kind]
        numbers[f"iou_{key}"] = float(np.mean([v["iou"] for v in chosen])) if chosen else None
        numbers[f"error_{key}"] = (float(np.nanmean([v["orientation_error_deg"] for v in chosen]))
                                   if chosen else None)
    depth = head.signed_distance_volume().sample(strands.points.astype(np.float64), fill=1.0)
    numbers.update(f1_2mm=scores[0]["f1"], f1_4mm=scores[2]["f1"],
                   directed_f1_10mm=scores[3]["directed_f1"],
                   inside_head=float(np.mean(depth < -1e-4)) if len(depth) else 0.0)
    return numbers


def reconstruct(pipeline):
    """Run ``pipeline``; returns the Reconstruction and its wall seconds."""
    started = time.perf_counter()
    reconstruction = run_pipeline(pipeline)
    return reconstruction, time.perf_counter() - started
