#!/usr/bin/env python3
"""Blend vs patch-based synthesis on the bundled sample (issue 4's comparison).

Usage: .venv/bin/python tools/compare-textures.py [--preset preview|full] [--out DIR]
       [--views front back right ...]

Reconstructs the sample with ``--texture blend`` and ``--texture synthesis`` (one pipeline,
so everything upstream of the texture is computed once), evaluates both against the truth
strands, and prints a Markdown table: the orientation confidence over the surface and over
the texels no photo sees, the 2D orientation error of the final strands at the input and
the held-out 45-degree views, and F1. Writes ``OUT/textures.png``: the blend (top row) and
the synthesis (bottom row) on G, unlit, from the front-right and back-left diagonals
(held out) and the left view.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from hairstudio.core.camera import DIAGONAL_VIEWS, STANDARD_VIEWS, Camera
from hairstudio.core.capture import Capture
from hairstudio.eval.evaluate import evaluate
from hairstudio.io.images import write_png
from hairstudio.reconstruction import (load_database, load_inputs, make_report, run_pipeline,
                                       write_outputs)
from hairstudio.render import render_mesh_textured
from hairstudio.resources import SAMPLE_CENTRE, SAMPLE_SCALE, sample_dir
from hairstudio.stages.graph import build_pipeline

FIGURE_VIEWS = {"front_right": DIAGONAL_VIEWS["front_right"], "left": STANDARD_VIEWS["left"],
                "back_left": DIAGONAL_VIEWS["back_left"]}


def figure(surface, textures: dict, size: int = 360) -> np.ndarray:
    """Rows: the methods; columns: the figure views; G textured, unlit."""
    rows = []
    for texture in textures.values():
        row = []
        for name, direction in FIGURE_VIEWS.items():
            camera = Camera.standard(name, SAMPLE_SCALE * size / 800, SAMPLE_CENTRE, size, size,
                                     direction=direction)
            image, _ = render_mesh_textured(surface.mesh, camera, texture.color, (205, 210, 214))
            row.append(image)
        rows.append(np.concatenate(row, axis=1))
    return np.concatenate(rows, axis=0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--preset", default="full", choices=("preview", "full"))
    parser.add_argument("--out", default="bench-out/compare-textures")
    parser.add_argument("--views", nargs="+", default=None, help="use only these photos")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:K=V,...",
                        help="also a synthesis with these SynthesizeParams changes, e.g. "
                             "p4:view_weight_power=4")
    args = parser.parse_args(argv)
    out = Path(args.out)
    capture, head = load_inputs(sample_dir() / "cameras.json")
    if args.views:
        capture = Capture(tuple(capture.view(n) for n in args.views), capture.path)
    database = load_database("database")
    pipeline, rows, textures = None, [], {}
    variants = {"blend": {"method": "blend"}, "synthesis": {"method": "synthesis"}}
    for spec in args.variant:
        name, _, changes = spec.partition(":")
        variants[name] = {"method": "synthesis", **{k: eval(v) for k, v in
                                                    (c.split("=") for c in changes.split(","))}}
    for method, changes in variants.items():
        pipeline = build_pipeline(capture, head, args.preset, {"synthesize": changes},
                                  pipeline=pipeline, database=database)
        started = time.perf_counter()
        reconstruction = run_pipeline(pipeline)
        report = make_report(reconstruction, capture, head, args.preset,
                             time.perf_counter() - started, {"texture": method})
        write_outputs(out / method, reconstruction, capture, head, report)
        evaluation = evaluate(out / method, sample_dir() / "truth.data", capture.path)
        results = reconstruction.results
        surface, texture = results["remesh"], results["synthesize"]
        textures[method] = texture
        confidence = results["orient"].confidence[surface.valid]
        unseen = ~texture.seen[surface.valid]
        views = evaluation["views"]
        error = {kind: np.mean([v["orientation_error_deg"] for v in views.values()
                                if v["kind"] == kind]) for kind in ("input", "held-out")}
        iou = {kind: np.mean([v["iou"] for v in views.values() if v["kind"] == kind])
               for kind in ("input", "held-out")}
        f1 = " / ".join(f"{row['f1']:.3f}" for row in evaluation["strands"]["thresholds"])
        rows.append((method, confidence.mean(), confidence[unseen].mean() if unseen.any() else np.nan,
                     error["input"], error["held-out"], iou["input"], iou["held-out"],
                     reconstruction.seconds["synthesize"], f1))
    write_png(out / "textures.png", figure(surface, textures))
    print("| texture | confidence (surface) | confidence (unseen texels) | orientation error, "
          "input views | orientation error, 45-degree views | IoU input | IoU 45-degree | "
          "synthesize s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for method, conf, conf_unseen, e_in, e_out, i_in, i_out, seconds, _ in rows:
        print(f"| {method} | {conf:.3f} | {conf_unseen:.3f} | {e_in:.2f} deg | {e_out:.2f} deg | "
              f"{i_in:.3f} | {i_out:.3f} | {seconds:.1f} |")
    for method, *_, f1 in rows:
        print(f"{method}: F1 at (2 mm, 20), (3 mm, 30), (4 mm, 40), (10 mm, 45 deg): {f1}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
