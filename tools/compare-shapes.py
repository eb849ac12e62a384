#!/usr/bin/env python3
"""Database vs visual hull: mask IoU at the input views and at the held-out diagonals.

Usage: .venv/bin/python tools/compare-shapes.py [--preset preview|full] [--out DIR]

Cases: the bundled sample, hairstyles generated outside the database (other knobs and
seeds), and the bundled sample with only two (front, back) or three (front, back, left)
views. Prints a Markdown table for the README.
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from hairstudio.database.procedural import HairStyle
from hairstudio.eval.heldout import diagonal_cameras, silhouette_ious
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.strand_formats import read_data
from hairstudio.reconstruction import reconstruct
from hairstudio.resources import make_sample, sample_dir

OUTSIDE_STYLES = {
    "bob-fringe": dict(length=0.12, parting="centre", fringe=True, volume=0.016),
    "long-wavy": dict(length=0.3, parting="side", parting_offset=-0.025, wave_amplitude=0.006,
                      wave_period=0.045, volume=0.015),
    "short-back": dict(length=0.06, parting="none", volume=0.01),
}


def keep_views(cameras_json: Path, names, target: Path) -> Path:
    """A copy of a case with only some of its views."""
    shutil.copytree(cameras_json.parent, target, dirs_exist_ok=True)
    document = json.loads(cameras_json.read_text())
    document["views"] = [v for v in document["views"] if v["name"] in names]
    (target / "cameras.json").write_text(json.dumps(document, indent=2))
    return target / "cameras.json"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--preset", default="preview", choices=("preview", "full"))
    parser.add_argument("--out", default="bench-out/compare-shapes")
    args = parser.parse_args(argv)
    out = Path(args.out)
    head = HeadModel.reference()
    cases = {"sample": sample_dir() / "cameras.json"}
    for name, knobs in OUTSIDE_STYLES.items():
        folder = out / "cases" / name
        if not (folder / "cameras.json").exists():
            make_sample(folder, style=HairStyle(**knobs), seed=101)
        cases[name] = folder / "cameras.json"
    cases["sample-2-views"] = keep_views(cases["sample"], ("front", "back"), out / "cases" / "two")
    cases["sample-3-views"] = keep_views(cases["sample"], ("front", "back", "left"), out / "cases" / "three")
    rows = []
    for case, cameras_json in cases.items():
        truth = read_data(cameras_json.parent / "truth.data")
        capture = read_cameras(cameras_json, load_images=False)
        all_views = {v.name: v.camera for v in capture.views}
        held_out = diagonal_cameras(capture.views[0].camera)
        for shape in ("database", "visual-hull"):
            result = out / "runs" / f"{case}-{shape}"
            report = reconstruct(cameras_json, result, preset=args.preset, shape=shape)
            strands = read_data(result / "hair.data")
            inputs = np.mean([v["iou"] for v in report["views"].values()])
            diagonal = silhouette_ious(strands, truth, held_out, head.mesh)
            rows.append((case, shape, len(all_views), inputs, np.mean(list(diagonal.values())),
                         min(diagonal.values()), report["retrieved_model"]))
            print(rows[-1], file=sys.stderr)
    print(f"| case | shape | views | input IoU (mean) | held-out IoU (mean) | held-out IoU (min) | model |")
    print("| --- | --- | ---: | ---: | ---: | ---: | --- |")
    for case, shape, views, inputs, mean, worst, model in rows:
        print(f"| {case} | {shape} | {views} | {inputs:.3f} | {mean:.3f} | {worst:.3f} | {model} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
