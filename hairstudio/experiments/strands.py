"""``strands``: the paper's strands vs the same without helix detail vs the simple growth,
and vs the naive baseline (:mod:`hairstudio.experiments.naive`) as a yardstick.

Each case runs one pipeline (everything up to the field is computed once per case) with the
paper's strands (field, guides, skinned fill, helix detail, mask constraint), without the
detail refinement, and with the foundation's simple field and growth; the naive baseline
grows its strands from the same photos, masks and cameras.
"""

from __future__ import annotations

import time

from hairstudio.experiments.cases import measure, reconstruct
from hairstudio.experiments.naive import NaiveParams, naive_strands
from hairstudio.stages.graph import build_pipeline, strands_method_overrides

#: Label -> (strands method, further overrides).
METHODS = {"paper": ("paper", {}),
           "paper, no refine": ("paper", {"refine": {"enabled": False}}),
           "simple": ("simple", {})}
#: The naive baseline's label.
NAIVE = "naive baseline"
#: Per preset, the naive baseline's hull voxel (metres) and strand count (issue 13's table).
NAIVE_SIZES = {"full": (0.003, 10000), "preview": (0.004, 4000)}


def naive_run(case, reconstruction, preset: str):
    """The naive baseline on the photos, masks and cameras ``reconstruction`` used."""
    voxel, count = NAIVE_SIZES.get(preset, NAIVE_SIZES["preview"])
    masks, cameras = reconstruction.results["segment"], reconstruction.results["cameras"]
    images = {name: case.input_capture.view(name).image for name in masks}
    return naive_strands(images, masks, cameras, case.head,
                         NaiveParams(voxel=voxel, strand_count=count))


def tasks(case_names) -> list:
    """One task per case: its methods share everything up to the field."""
    return [{"cases": (name,)} for name in case_names]


def run_task(task: dict, cases: dict, preset: str, database, pipeline, log=print) -> dict:
    """Every method of :data:`METHODS` and the naive baseline on the task's case."""
    case = cases[task["cases"][0]]
    rows, pictures = [], {}
    for label, (method, changes) in METHODS.items():
        overrides = strands_method_overrides(method)
        for node, values in changes.items():
            overrides[node].update(values)
        pipeline = build_pipeline(case.input_capture, case.head, preset, overrides,
                                  pipeline=pipeline, database=database)
        reconstruction, seconds = reconstruct(pipeline)
        numbers = measure(reconstruction.strands, case.truth, case.capture, case.head)
        rows.append({"case": case.name, "method": label, "seconds": round(seconds, 1),
                     "refine_detail": getattr(reconstruction.results.get("refine"), "detail", None),
                     "refine_seconds": round(reconstruction.seconds.get("refine", 0.0), 2),
                     **numbers})
        pictures[f"{case.name}: {label}"] = (reconstruction.strands, reconstruction.colors)
        log(f"strands {case.name} {label}: held-out error {numbers['error_held_out']:.2f} "
            f"deg, F1 (4 mm) {numbers['f1_4mm']:.3f} ({seconds:.0f} s)")
    started = time.perf_counter()
    strands = naive_run(case, reconstruction, preset)
    seconds = time.perf_counter() - started
    numbers = measure(strands, case.truth, case.capture, case.head)
    rows.append({"case": case.name, "method": NAIVE, "seconds": round(seconds, 1), **numbers})
    pictures[f"{case.name}: {NAIVE}"] = (strands, None)
    log(f"strands {case.name} {NAIVE}: held-out error {numbers['error_held_out']:.2f} "
        f"deg, F1 (4 mm) {numbers['f1_4mm']:.3f} ({seconds:.0f} s)")
    return {"rows": rows, "pictures": pictures}


def summary(rows: list) -> dict:
    cases = list(dict.fromkeys(row["case"] for row in rows))
    result = {}
    for label in (*METHODS, NAIVE):
        chosen = {row["case"]: row for row in rows if row["method"] == label}
        result[label] = {q: (list(range(len(cases))), [chosen[c][q] for c in cases], None)
                         for q in ("error_held_out", "f1_4mm", "iou_held_out")}
    return result
