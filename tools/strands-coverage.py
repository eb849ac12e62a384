#!/usr/bin/env python3
"""Where the strands lose coverage: per case and input view, the mask IoU after each stage.

Usage: .venv/bin/python tools/strands-coverage.py CASE [CASE ...] [--out DIR] [--simple]
       [--measure] [--set NODE.FIELD=VALUE ...] [--pictures] [--preset full]

For each case (``hairstudio/experiments/cases.py``, built under ``DIR/cases`` on first use,
or reused from there) it runs the paper's strands at ``preview`` (or ``--preset``) and prints,
per input view (a case's cameras are the ones it gives the reconstruction, e.g.
``straight-2deg``'s wrong ones; the truth is drawn with the true ones):

- ``deform``, ``clip``, ``volume``: G_DEF's, G's and the field's hair volume's silhouettes
  with the head's against the mask with the head's (``deform`` is the report's
  ``iou_deformed``);
- ``vol_vis``: the hair volume's silhouette less what the head hides, against the mask;
- ``guides`` (the valid ones), ``grow`` (guides plus fill), ``final`` (after the mask
  constraint) and, with ``--simple``, the simple method's final strands: their visible hair
  masks against the mask, with the share of the mask they miss and the share outside it.

``--measure`` adds the experiment's numbers against the truth (``measure``); ``--set``
changes a parameter (``--set field.scalp_tilt_degrees=60``); ``--pictures`` writes
``DIR/pics/CASE-VIEW.png`` (grey: covered, red: missed, blue: outside the mask; one tile per
stage from ``vol_vis`` on). The stages up to ``orient`` are kept in ``DIR/cache`` (a pickle
per case, keyed by the pipeline's keys) so that tuning the strands stages reruns only them.
"""

import argparse
import ast
import pickle
import sys
import time
from pathlib import Path

import numpy as np
from skimage.measure import marching_cubes

from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.pipeline import Pipeline, ResultCache
from hairstudio.eval.masks import mask_iou, visible_hair_mask
from hairstudio.experiments.cases import load_case, measure
from hairstudio.io.images import write_png
from hairstudio.reconstruction import load_database, run_pipeline
from hairstudio.render import rasterize_mesh
from hairstudio.stages.graph import build_pipeline, preset_params, strands_method_overrides

UPSTREAM = ("segment", "cameras", "retrieve", "smooth", "deform", "clip", "remesh", "synthesize",
            "orient")


def volume_mesh(occupancy) -> TriangleMesh:
    """The hair volume's surface (occupancy 0.5)."""
    verts, faces, _, _ = marching_cubes(np.pad(occupancy.values, 1), 0.5)
    return TriangleMesh(occupancy.origin + occupancy.spacing * (verts - 1),
                        faces[:, ::-1].astype(np.int64))


def final_strands(result):
    result = getattr(result, "strands", result)
    return getattr(result, "strands", result)


def overrides_from(settings: list, preset: str) -> dict:
    presets = preset_params(preset)
    overrides = strands_method_overrides("paper")
    for item in settings:
        name, value = item.split("=", 1)
        node, field = name.split(".")
        kind = type(getattr(presets[node], field))
        if kind is bool:
            parsed = value.lower() in ("1", "true")
        elif kind in (tuple, list):  # --set refine.curl_radii=0.002,0.003
            parsed = kind(ast.literal_eval(value if "," in value else value + ","))
        else:
            parsed = kind(value)
        overrides.setdefault(node, {})[field] = parsed
    return overrides


def cached_pipeline(case, out: Path, overrides: dict, database, preset: str):
    cache = ResultCache(capacity=256)
    path = out / "cache" / f"{case.name}-{preset}.pkl"
    if path.is_file():
        for key, value in pickle.loads(path.read_bytes()).items():
            cache.put(key, value)
    pipeline = build_pipeline(case.input_capture, case.head, preset, overrides,
                              pipeline=Pipeline(cache), database=database)
    return pipeline, path


def view_row(results, head, view, stages, vol):
    masks, camera = results["segment"], results["cameras"][view]
    mask = masks[view]
    head_frame = rasterize_mesh(head.occluder, camera)
    with_head = mask | head_frame.covered
    row = {}
    for label, mesh in (("deform", results["deform"]), ("clip", results["clip"]), ("volume", vol)):
        row[label] = mask_iou(rasterize_mesh(mesh, camera).covered | head_frame.covered, with_head)
    frame = rasterize_mesh(vol, camera)
    visible = {"vol_vis": frame.covered & ~(head_frame.depth < frame.depth - 0.002)}
    for label, strands in stages.items():
        visible[label] = visible_hair_mask(strands, camera, head.occluder,
                                           head_depth=head_frame.depth.astype(np.float32))
    for label, shown in visible.items():
        row[label] = mask_iou(shown, mask)
        row[label + "_miss"] = float((mask & ~shown).sum() / max(mask.sum(), 1))
        row[label + "_extra"] = float((shown & ~mask).sum() / max(mask.sum(), 1))
    return row, visible, mask


def picture(visible: dict, mask) -> np.ndarray:
    tiles = []
    for shown in visible.values():
        tile = np.zeros(mask.shape + (3,), np.uint8)
        tile[mask & shown] = (160, 160, 160)
        tile[mask & ~shown] = (255, 0, 0)
        tile[~mask & shown] = (0, 120, 255)
        tiles.append(tile[::2, ::2])
    return np.concatenate(tiles, axis=1)


def print_case(name, seconds, rows, extra):
    summary = {k: float(np.mean([r[k] for r in rows.values()])) for k in next(iter(rows.values()))}
    columns = [k for k in summary if not k.endswith(("_miss", "_extra"))]
    print(f"== {name} ({seconds:.0f} s) {extra}")
    print("view      " + " ".join(f"{c:>8}" for c in columns))
    for view, row in list(rows.items()) + [("MEAN", summary)]:
        print(f"{view:9} " + " ".join(f"{row[c]:8.3f}" for c in columns))
    for kind in ("miss", "extra"):
        print(f"{kind:9} " + " ".join(f"{summary[c + '_' + kind]:8.3f}" if c + "_" + kind in summary
                                      else f"{'':8}" for c in columns))


def print_measure(label, numbers):
    print(f"{label}: input IoU {numbers['iou_input']:.3f}, held-out {numbers['iou_held_out']:.3f}, "
          f"error {numbers['error_input']:.2f} / {numbers['error_held_out']:.2f} deg, F1 (2 mm) "
          f"{numbers['f1_2mm']:.3f}, (4 mm) {numbers['f1_4mm']:.3f}, directed "
          f"{numbers['directed_f1_10mm']:.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="+")
    parser.add_argument("--out", default="strands-coverage")
    parser.add_argument("--simple", action="store_true")
    parser.add_argument("--measure", action="store_true")
    parser.add_argument("--pictures", action="store_true")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--preset", default="preview", choices=("preview", "full"))
    args = parser.parse_args()
    out = Path(args.out)
    database = load_database("database")
    overrides = overrides_from(args.set, args.preset)
    for name in args.cases:
        case = load_case(name, out)
        pipeline, cache_path = cached_pipeline(case, out, overrides, database, args.preset)
        started = time.perf_counter()
        reconstruction = run_pipeline(pipeline)
        seconds = time.perf_counter() - started
        results = reconstruction.results
        if not cache_path.is_file():
            keys = pipeline.keys()
            cache_path.parent.mkdir(parents=True, exist_ok=True)
            cache_path.write_bytes(pickle.dumps({keys[n]: results[n] for n in UPSTREAM}))
        guides = results["guides"]
        stages = {"guides": guides.strands.subset(np.flatnonzero(guides.valid)),
                  "grow": final_strands(results["grow"]),
                  "final": final_strands(results["constrain"])}
        if args.simple:
            simple = build_pipeline(case.input_capture, case.head, args.preset,
                                    strands_method_overrides("simple"), pipeline=pipeline,
                                    database=database)
            stages["simple"] = final_strands(run_pipeline(simple).results["constrain"])
        vol = volume_mesh(results["field"].occupancy)
        rows = {}
        for view in results["segment"]:
            rows[view], visible, mask = view_row(results, case.head, view, stages, vol)
            if args.pictures:
                (out / "pics").mkdir(parents=True, exist_ok=True)
                write_png(out / "pics" / f"{name}-{view}.png", picture(visible, mask))
        print_case(name, seconds, rows, f"guides {int(guides.valid.sum())} valid of "
                                        f"{len(guides.valid)}, {results['constrain'].counts}")
        if args.measure:
            for label in ("final", "simple") if args.simple else ("final",):
                print_measure(label, measure(stages[label], case.truth, case.capture, case.head))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
