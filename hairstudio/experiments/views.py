"""``views``: one, two, three and four photos (paper Fig. 13; one photo as AutoHair).

The same case reconstructed from the front only, front and back, front, back and left, and
all four; every result is measured at all four views and the 45-degree diagonals, the views
it did not see counting as held out.
"""

from __future__ import annotations

from hairstudio.core.capture import Capture
from hairstudio.experiments.cases import measure, reconstruct
from hairstudio.stages.graph import build_pipeline

VIEW_SETS = {1: ("front",), 2: ("front", "back"), 3: ("front", "back", "left"),
             4: ("front", "back", "left", "right")}


def tasks(case_names, counts=None) -> list:
    """One task per view count (default 1 to 4) on the first case."""
    return [{"cases": (case_names[0],), "count": count} for count in counts or VIEW_SETS]


def run_task(task: dict, cases: dict, preset: str, database, pipeline, log=print) -> dict:
    """The case from its first ``count`` views, measured at all of them."""
    case, count = cases[task["cases"][0]], task["count"]
    names = [name for name in VIEW_SETS[count] if name in case.capture.names]
    capture = Capture(tuple(case.input_capture.view(name) for name in names),
                      case.capture.path)
    pipeline = build_pipeline(capture, case.head, preset, pipeline=pipeline, database=database)
    reconstruction, seconds = reconstruct(pipeline)
    numbers = measure(reconstruction.strands, case.truth, case.capture, case.head, names)
    row = {"views": count, "names": names, "seconds": round(seconds, 1), **numbers}
    log(f"views {count} ({', '.join(names)}): held-out IoU {row['iou_held_out']:.3f}, "
        f"error {row['error_held_out']:.2f} deg ({seconds:.0f} s)")
    return {"rows": [row], "pictures": {f"{count} view{'s' if count > 1 else ''}": (
        reconstruction.strands, reconstruction.colors)}}


def summary(rows: list) -> dict:
    x = list(range(len(rows)))
    return {"hairstudio": {q: (x, [row[q] for row in rows], None)
                           for q in ("iou_held_out", "error_held_out", "iou_input", "f1_4mm")}}
