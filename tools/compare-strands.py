#!/usr/bin/env python3
"""The paper's strands vs ``--strands-method simple`` on the sample and five more cases (issue 6).

Usage: .venv/bin/python tools/compare-strands.py [--preset preview|full] [--out DIR]
       [--cases sample straight ...] [--figure]

Cases: the bundled sample and five four-view cases of procedural hairstyles outside the
database (their own knobs and seed): straight, wavy, curly, long, short. The wavy and curly
ones have clumped waves (``clump_radius``: neighbouring strands share a phase, as in real
hair, so the photos show them). Each case runs one pipeline (everything up to the field is
computed once) with the paper's strands, the paper's without detail refinement, and the
simple method, and is measured against its truth strands: 2D orientation error at the input
and held-out 45-degree views, mask IoU, F1 at (4 mm, 40 deg) and directed F1 at (4 mm,
40 deg) and (10 mm, 45 deg). Prints a Markdown table for the README. ``--figure`` writes
``OUT/curly-refinement.png``: the curly case's truth and strands without and with refinement.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from hairstudio.core.camera import DIAGONAL_VIEWS, Camera
from hairstudio.database.procedural import HairStyle
from hairstudio.eval.evaluate import compare_views, view_cameras
from hairstudio.eval.strand_metrics import strand_scores
from hairstudio.io.images import write_png
from hairstudio.io.strand_formats import read_data
from hairstudio.reconstruction import load_database, load_inputs, run_pipeline
from hairstudio.render import render_strands_shaded
from hairstudio.resources import HAIR_COLOUR, SAMPLE_CENTRE, SAMPLE_SCALE, make_sample, sample_dir
from hairstudio.stages.graph import build_pipeline, strands_method_overrides

#: Hairstyles outside the database (seed 202; the database's are 1000 + i and the classics).
CASES = {
    "straight": dict(length=0.24, parting="centre", volume=0.013),
    "wavy": dict(length=0.26, parting="side", parting_offset=-0.025, wave_amplitude=0.005,
                 wave_period=0.045, volume=0.015, clump_radius=0.012),
    "curly": dict(length=0.18, parting="none", curl=True, wave_amplitude=0.006, wave_period=0.04,
                  volume=0.018, clump_radius=0.015),
    "long": dict(length=0.36, parting="side", volume=0.014, drape="behind"),
    "short": dict(length=0.07, parting="side", volume=0.01),
}
CASE_SEED = 202
#: (label, overrides on top of the strands method) per compared method.
METHODS = {
    "paper": ("paper", {}),
    "paper, no refine": ("paper", {"refine": {"enabled": False}}),
    "simple": ("simple", {}),
}
FIGURE_VIEW = "front_right"


def case_cameras(name: str, out: Path) -> Path:
    """The case's ``cameras.json`` (built on first use)."""
    if name == "sample":
        return sample_dir() / "cameras.json"
    folder = out / "cases" / name
    if not (folder / "cameras.json").exists():
        make_sample(folder, style=HairStyle(**CASES[name]), seed=CASE_SEED)
    return folder / "cameras.json"


def measure(strands, truth, capture, head) -> dict:
    """The comparison's numbers for one result."""
    views = compare_views(strands, truth, view_cameras(capture), head.mesh)
    scores = strand_scores(strands, truth, seed=0)
    by_kind = {kind: [v for v in views.values() if v["kind"] == kind] for kind in ("input", "held-out")}
    rows = scores["thresholds"]
    return {
        "error_input": np.mean([v["orientation_error_deg"] for v in by_kind["input"]]),
        "error_held_out": np.mean([v["orientation_error_deg"] for v in by_kind["held-out"]]),
        "iou_input": np.mean([v["iou"] for v in by_kind["input"]]),
        "iou_held_out": np.mean([v["iou"] for v in by_kind["held-out"]]),
        "f1_4mm": rows[2]["f1"], "directed_f1_4mm": rows[2]["directed_f1"],
        "directed_f1_10mm": rows[3]["directed_f1"],
    }


def strand_picture(strands, head, size: int = 420) -> np.ndarray:
    """The strands shaded, from the front-right diagonal."""
    camera = Camera.standard(FIGURE_VIEW, SAMPLE_SCALE * size / 800, SAMPLE_CENTRE, size, size,
                             direction=DIAGONAL_VIEWS[FIGURE_VIEW])
    return render_strands_shaded(strands, camera, head_mesh=head.mesh, hair_color=HAIR_COLOUR,
                                 width_px=1.0, seed=0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--preset", default="full", choices=("preview", "full"))
    parser.add_argument("--out", default="bench-out/compare-strands")
    parser.add_argument("--cases", nargs="+", default=["sample", *CASES],
                        choices=["sample", *CASES])
    parser.add_argument("--figure", action="store_true",
                        help="also the curly case with and without refinement (OUT/curly-refinement.png)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    database = load_database("database")
    rows = []
    for case in args.cases:
        cameras_json = case_cameras(case, out)
        capture, head = load_inputs(cameras_json)
        truth = read_data(cameras_json.parent / "truth.data")
        pipeline, pictures = None, [strand_picture(truth, head)]
        for label, (method, changes) in METHODS.items():
            overrides = strands_method_overrides(method)
            for node, values in changes.items():
                overrides[node].update(values)
            pipeline = build_pipeline(capture, head, args.preset, overrides, pipeline=pipeline,
                                      database=database)
            started = time.perf_counter()
            reconstruction = run_pipeline(pipeline)
            numbers = measure(reconstruction.strands, truth, capture, head)
            numbers.update(case=case, method=label, seconds=time.perf_counter() - started)
            rows.append(numbers)
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in numbers.items()},
                  file=sys.stderr, flush=True)
            if args.figure and case == "curly" and method == "paper":
                pictures.append(strand_picture(reconstruction.strands, head))
        if len(pictures) == 3:
            # Truth, without refinement, with: the order a reader compares them in.
            write_png(out / "curly-refinement.png",
                      np.concatenate([pictures[0], pictures[2], pictures[1]], axis=1))
    print("| case | strands | orientation error, input | orientation error, 45-degree views | "
          "IoU input | IoU 45-degree | F1 (4 mm, 40) | directed F1 (4 mm, 40) | "
          "directed F1 (10 mm, 45) |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for row in rows:
        print(f"| {row['case']} | {row['method']} | {row['error_input']:.2f} deg | "
              f"{row['error_held_out']:.2f} deg | {row['iou_input']:.3f} | {row['iou_held_out']:.3f} | "
              f"{row['f1_4mm']:.3f} | {row['directed_f1_4mm']:.3f} | {row['directed_f1_10mm']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
