"""``meld``: different hair in different photos (paper Fig. 14).

The front photo of one hairstyle with the back and side photos of another: the result must
match each photo's own hair. Each input view is measured against the truth of the hairstyle
its photo shows, and compared with the unmelded reconstructions of either hairstyle.
"""

from __future__ import annotations

from hairstudio.core.capture import Capture
from hairstudio.eval.evaluate import compare_views
from hairstudio.experiments.cases import reconstruct
from hairstudio.stages.graph import build_pipeline

#: Label -> (the case of the front photo, the case of the back and side photos).
MELDS = {"curly front, straight back": ("curly-long", "straight"),
         "similar: wavy front, sample back": ("sample-wavy", "sample")}


def per_view(strands, cases_by_view: dict, head) -> dict:
    """Per view: IoU and orientation error against the truth of the case its photo shows."""
    numbers = {}
    for name, case in cases_by_view.items():
        camera = case.capture.view(name).camera
        view = compare_views(strands, case.truth, {name: ("input", camera)}, head.occluder)[name]
        numbers[name] = {"case": case.name, "iou": round(float(view["iou"]), 4),
                         "error_deg": round(float(view["orientation_error_deg"]), 3)}
    return numbers


def tasks(case_names, melds=None) -> list:
    """The unmelded run of every case the melds name, then each meld."""
    melds = melds or MELDS
    unmelded = dict.fromkeys(case for pair in melds.values() for case in pair)
    return ([{"cases": (case,), "meld": None} for case in unmelded]
            + [{"cases": pair, "meld": label} for label, pair in melds.items()])


def run_task(task: dict, cases: dict, preset: str, database, pipeline, log=print) -> dict:
    """An unmelded run (its per-view numbers) or a meld (its per-view numbers and strands):
    the front photo of ``cases[0]`` with the other photos of ``cases[1]``."""
    if task["meld"] is None:
        case = cases[task["cases"][0]]
        pipeline = build_pipeline(case.input_capture, case.head, preset, pipeline=pipeline,
                                  database=database)
        reconstruction, seconds = reconstruct(pipeline)
        views = per_view(reconstruction.strands, {v: case for v in case.capture.names}, case.head)
        log(f"meld: {case.name} unmelded: " + ", ".join(
            f"{n} IoU {v['iou']:.3f} err {v['error_deg']:.1f}" for n, v in views.items())
            + f" ({seconds:.0f} s)")
        return {"case": case.name, "views": views}
    front, rest = (cases[name] for name in task["cases"])
    by_view = {name: (front if name == "front" else rest) for name in rest.capture.names}
    capture = Capture(tuple(by_view[name].capture.view(name) for name in by_view),
                      rest.capture.path)
    pipeline = build_pipeline(capture, rest.head, preset, pipeline=pipeline, database=database)
    reconstruction, seconds = reconstruct(pipeline)
    return {"seconds": seconds, "views": per_view(reconstruction.strands, by_view, rest.head),
            "picture": (reconstruction.strands, reconstruction.colors)}


def collect(tasks: list, results: list, log=print) -> dict:
    """A row per meld: each view against its own photo's truth and that case's unmelded run
    (``ok``: IoU >= 0.9 and orientation error within 3 degrees of the unmelded run's)."""
    unmelded = {result["case"]: result["views"] for task, result in zip(tasks, results)
                if task["meld"] is None}
    rows, pictures = [], {}
    for task, result in zip(tasks, results):
        if task["meld"] is None:
            continue
        label, views = task["meld"], result["views"]
        for name, numbers in views.items():
            alone = unmelded[numbers["case"]][name]
            numbers.update(iou_unmelded=alone["iou"], error_unmelded_deg=alone["error_deg"],
                           ok=bool(numbers["iou"] >= 0.9
                                   and numbers["error_deg"] <= alone["error_deg"] + 3.0))
        rows.append({"meld": label, "front": task["cases"][0], "rest": task["cases"][1],
                     "seconds": round(result["seconds"], 1), "views": views,
                     "all_ok": all(v["ok"] for v in views.values())})
        pictures[label] = result["picture"]
        log(f"meld {label}: " + ", ".join(f"{n} IoU {v['iou']:.3f} err {v['error_deg']:.1f} "
                                          f"(alone {v['error_unmelded_deg']:.1f})"
                                          for n, v in views.items()))
    return {"rows": rows, "pictures": pictures}


def summary(rows: list) -> dict:
    result = {}
    for row in rows:
        names = list(row["views"])
        result[row["meld"]] = {
            "iou": (list(range(len(names))), [row["views"][n]["iou"] for n in names], None),
            "error_deg": (list(range(len(names))), [row["views"][n]["error_deg"] for n in names], None)}
        result[row["meld"] + " (unmelded)"] = {
            "iou": (list(range(len(names))), [row["views"][n]["iou_unmelded"] for n in names], None),
            "error_deg": (list(range(len(names))),
                          [row["views"][n]["error_unmelded_deg"] for n in names], None)}
    return result


def view_names(rows: list) -> list:
    return list(rows[0]["views"]) if rows else []

