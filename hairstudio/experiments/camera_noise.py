"""``camera-noise``: reconstructions from cameras the user got wrong (paper Fig. 12).

Every view's direction is turned by a random yaw and pitch (about the head's centre), each
normal with sigma degrees; separately, every view is shifted and scaled in its image plane by
sigma per cent of the image height. The photos and masks stay as they are; the results are
measured with the true cameras, so the numbers say what the noise costs. The kind
``direction, refined`` draws the same turns as ``direction`` and reconstructs with the
``cameras`` stage's ``refine`` on (each view turned back until the bust fits the photo's
outline, :mod:`hairstudio.stages.inputs.camera_fit`).
"""

from __future__ import annotations

import numpy as np

from hairstudio.experiments.cases import measure, reconstruct
from hairstudio.experiments.noise import noisy_capture
from hairstudio.stages.graph import build_pipeline

#: Noise levels: degrees on the view directions, per cent of the image height in the plane.
SIGMAS = {"direction": (0, 5, 10, 25), "in-plane": (0, 1, 2, 5),
          "direction, refined": (0, 10, 25)}
UNITS = {"direction": "deg", "in-plane": "% of the image", "direction, refined": "deg"}
#: Kinds whose cameras the ``cameras`` stage refines against the photos' outlines.
REFINED = ("direction, refined",)


def tasks(case_names, seeds: int = 3, sigmas=None) -> list:
    """One task per reconstruction: every noise level and seed on the first case.

    The clean run (sigma 0) is one task whose row stands for each kind that has a level 0
    (its ``"kinds"``); it is drawn with the first of them, as the sequential runs did.
    """
    settings = [(kind, sigma, seed) for kind, levels in (sigmas or SIGMAS).items()
                for sigma in levels for seed in range(1 if sigma == 0 else seeds)]
    # A refined kind's clean run is a reconstruction of its own (the refinement may turn
    # even a true camera); the other kinds share one.
    clean = tuple(kind for kind, sigma, _ in settings if sigma == 0 and kind not in REFINED)
    result = []
    for kind, sigma, seed in settings:
        shared = sigma == 0 and kind not in REFINED
        if shared and kind != clean[0]:
            continue
        result.append({"cases": (case_names[0],), "kind": kind, "sigma": sigma, "seed": seed,
                       "kinds": clean if shared else (kind,)})
    return result


def run_task(task: dict, cases: dict, preset: str, database, pipeline, log=print) -> dict:
    """One noise draw on its case: its row and, for seed 0, the strands the figure draws."""
    case = cases[task["cases"][0]]
    kind, sigma, seed = task["kind"], task["sigma"], task["seed"]
    capture = noisy_capture(case.input_capture, case.head, kind, sigma, seed)
    overrides = {"cameras": {"refine": True}} if kind in REFINED else None
    pipeline = build_pipeline(capture, case.head, preset, overrides, pipeline=pipeline,
                              database=database)
    reconstruction, seconds = reconstruct(pipeline)
    numbers = measure(reconstruction.strands, case.truth, case.capture, case.head)
    row = {"kind": kind, "sigma": sigma, "seed": seed, "seconds": round(seconds, 1), **numbers}
    pictures = {}
    if seed == 0:
        pictures[f"{kind} {sigma} {UNITS[kind].split()[0]}"] = (reconstruction.strands,
                                                                reconstruction.colors)
    log(f"camera-noise {kind} sigma {sigma} seed {seed}: held-out IoU "
        f"{row['iou_held_out']:.3f}, error {row['error_held_out']:.2f} deg ({seconds:.0f} s)")
    return {"row": row, "pictures": pictures}


def collect(tasks: list, results: list, log=print) -> dict:
    """The rows by kind, then level and seed (the clean row under each of its kinds)."""
    by_kind: dict = {}
    pictures = {}
    for task, result in zip(tasks, results):
        for kind in task["kinds"]:
            by_kind.setdefault(kind, []).append({**result["row"], "kind": kind})
        pictures.update(result["pictures"])
    return {"rows": [row for rows in by_kind.values() for row in rows], "pictures": pictures}


def summary(rows: list) -> dict:
    """Per kind and sigma: mean and spread over the seeds of the plotted numbers."""
    table = {}
    for row in rows:
        table.setdefault(row["kind"], {}).setdefault(row["sigma"], []).append(row)
    result = {}
    for kind, by_sigma in table.items():
        result[kind] = {}
        for quantity in ("iou_held_out", "error_held_out", "iou_input", "f1_4mm"):
            x = sorted(by_sigma)
            values = [[r[quantity] for r in by_sigma[s]] for s in x]
            result[kind][quantity] = (x, [float(np.mean(v)) for v in values],
                                      [float(np.std(v)) for v in values])
    return result
