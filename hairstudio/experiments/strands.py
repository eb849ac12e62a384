"""``strands``: the paper's strands vs the same without helix detail vs the simple growth.

Each case runs one pipeline (everything up to the field is computed once per case) with the
paper's strands (field, guides, skinned fill, helix detail, mask constraint), without the
detail refinement, and with the foundation's simple field and growth.
"""

from __future__ import annotations

from hairstudio.experiments.cases import measure, reconstruct
from hairstudio.stages.graph import build_pipeline, strands_method_overrides

#: Label -> (strands method, further overrides).
METHODS = {"paper": ("paper", {}),
           "paper, no refine": ("paper", {"refine": {"enabled": False}}),
           "simple": ("simple", {})}


def run(cases: dict, preset: str, database, log=print, pipeline=None) -> dict:
    rows, pictures = [], {}
    for case in cases.values():
        for label, (method, changes) in METHODS.items():
            overrides = strands_method_overrides(method)
            for node, values in changes.items():
                overrides[node].update(values)
            pipeline = build_pipeline(case.capture, case.head, preset, overrides,
                                      pipeline=pipeline, database=database)
            reconstruction, seconds = reconstruct(pipeline)
            numbers = measure(reconstruction.strands, case.truth, case.capture, case.head)
            rows.append({"case": case.name, "method": label, "seconds": round(seconds, 1),
                         **numbers})
            pictures[f"{case.name}: {label}"] = (reconstruction.strands, reconstruction.colors)
            log(f"strands {case.name} {label}: held-out error {numbers['error_held_out']:.2f} "
                f"deg, F1 (4 mm) {numbers['f1_4mm']:.3f} ({seconds:.0f} s)")
    return {"rows": rows, "pictures": pictures}


def summary(rows: list) -> dict:
    cases = list(dict.fromkeys(row["case"] for row in rows))
    result = {}
    for label in METHODS:
        chosen = {row["case"]: row for row in rows if row["method"] == label}
        result[label] = {q: (list(range(len(cases))), [chosen[c][q] for c in cases], None)
                         for q in ("error_held_out", "f1_4mm", "iou_held_out")}
    return result
