"""``texture``: the photos blended onto G vs the paper's synthesis, with and without flow frames
(paper Figs. 5 and 8).

One pipeline, so everything upstream of the texture is computed once. Per variant: the
direction texture's confidence over G and over the texels no photo sees, and the final
strands' numbers; the figure shows each texture on G, unlit.
"""

from __future__ import annotations

import numpy as np

from hairstudio.experiments.cases import measure, reconstruct
from hairstudio.stages.graph import build_pipeline

#: Label -> changes of the synthesize node's params.
VARIANTS = {"blend": {"method": "blend"},
            "synthesis": {"method": "synthesis"},
            "synthesis, paper frames": {"method": "synthesis", "flow_frames": False}}


def tasks(case_names, variants=None) -> list:
    """One task: the variants (``variants``: labels of :data:`VARIANTS`, default all) share
    everything upstream of the texture, so they run together on one cache."""
    return [{"cases": (case_names[0],),
             "variants": tuple(label for label in VARIANTS if variants is None or label in variants)}]


def run_task(task: dict, cases: dict, preset: str, database, pipeline, log=print) -> dict:
    """Each variant on the case: its row, its texture on G and its strands."""
    case = cases[task["cases"][0]]
    rows, pictures, textures = [], {}, {}
    for label in task["variants"]:
        pipeline = build_pipeline(case.input_capture, case.head, preset, {"synthesize": VARIANTS[label]},
                                  pipeline=pipeline, database=database)
        reconstruction, seconds = reconstruct(pipeline)
        results = reconstruction.results
        surface, texture = results["remesh"], results["synthesize"]
        confidence = results["orient"].confidence[surface.valid]
        unseen = ~texture.seen[surface.valid]
        numbers = measure(reconstruction.strands, case.truth, case.capture, case.head)
        row = {"texture": label, "seconds": round(seconds, 1),
               "synthesize_seconds": round(reconstruction.seconds.get("synthesize", 0.0), 2),
               "confidence": float(confidence.mean()),
               "confidence_unseen": float(confidence[unseen].mean()) if unseen.any() else None,
               **numbers}
        rows.append(row)
        textures[label] = (surface, texture.color)
        pictures[label] = (reconstruction.strands, reconstruction.colors)
        log(f"texture {label}: confidence {row['confidence']:.3f}, held-out error "
            f"{row['error_held_out']:.2f} deg ({seconds:.0f} s)")
    return {"rows": rows, "pictures": pictures, "textures": textures}


def summary(rows: list) -> dict:
    x = list(range(len(rows)))
    return {"hairstudio": {q: (x, [np.nan if row[q] is None else row[q] for row in rows], None)
                           for q in ("confidence", "confidence_unseen", "error_held_out",
                                     "f1_4mm")}}
