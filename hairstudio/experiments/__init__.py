"""The paper's experiments as commands: ``hairstudio experiment NAME -o DIR``.

Each writes ``DIR/NAME.json`` (every run's numbers), ``DIR/NAME.png`` (an image grid: a row
per setting, a column per input view and held-out 45-degree view, the truth on top) and
``DIR/NAME_plot.png`` (the numbers plotted), and returns a Markdown table.

- :mod:`.camera_noise` — Fig. 12: noise on the view directions and in the image plane;
- :mod:`.views` — Fig. 13: one to four photos;
- :mod:`.meld` — Fig. 14: different hair in different photos;
- :mod:`.texture` — Figs. 5 and 8: blend vs synthesis vs synthesis without flow frames;
- :mod:`.strands` — the paper's strands vs no refinement vs the simple growth;
- :mod:`.cases` — the cases (the sample, procedural styles outside the database) and
  what is measured; :mod:`.noise` — cameras the user got wrong; :mod:`.figures` — the grids and plots; :mod:`.parallel` — each
  experiment's settings as tasks, run here or in worker processes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.experiments import camera_noise, figures, meld, parallel, strands, texture, views
from hairstudio.experiments.cases import CASE_NAMES, load_case
from hairstudio.io.images import write_png
from hairstudio.io.atomic import atomic_write

EXPERIMENTS = {"camera-noise": camera_noise, "views": views, "meld": meld, "texture": texture,
               "strands": strands}
#: Cases each experiment runs on when none are named.
DEFAULT_CASES = {"camera-noise": ("sample",), "views": ("sample",), "meld": (),
                 "texture": ("sample",),
                 "strands": ("shoulders", "ponytail", "bun", "curly", "wavy", "short", "bob", "long",
                             "straight-2deg")}


def run_experiment(name: str, out, preset: str = "full", case_names=None, seeds: int = 3,
                   case_size: int = 800, case_strands: int = 6000, log=print,
                   options: dict | None = None, jobs: int | None = 1) -> str:
    """Run experiment ``name``; write its files into ``out``; return its Markdown table.

    Parameters
    ----------
    name : str
        One of :data:`EXPERIMENTS`.
    out : str or os.PathLike
        Folder for the files (and the generated cases, under ``out/cases``).
    preset : str
    case_names : sequence of str, optional
        Cases to run on (default :data:`DEFAULT_CASES`; ``meld`` takes the cases its melds
        name).
    seeds : int
        ``camera-noise``: random draws per noise level.
    case_size, case_strands : int
        Photo size and truth strand count of generated cases (smaller for quick runs).
    log : callable
        Gets a line per run.
    options : dict, optional
        Passed on to the experiment's ``tasks`` (e.g. ``sigmas``, ``counts``, ``melds``,
        ``variants``: fewer settings for a quick run); ``pipeline``: one whose result cache
        the runs share with ``jobs`` 1, so settings that two experiments have in common are
        computed once.
    jobs : int or None, default: 1
        Worker processes for the independent settings (:mod:`.parallel`; None: one per
        core); 1 runs them one after another in this process. The numbers do not depend
        on it.
    """
    if name not in EXPERIMENTS:
        raise InputError(None, f"unknown experiment {name!r} (expected one of "
                               f"{', '.join(EXPERIMENTS)})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    module = EXPERIMENTS[name]
    names = tuple(case_names or DEFAULT_CASES[name])
    options = dict(options or {})
    pipeline = options.pop("pipeline", None)
    if name == "meld":
        melds = options.get("melds") or meld.MELDS
        names = tuple(dict.fromkeys(c for pair in melds.values() for c in pair))
    if name == "camera-noise":
        options.setdefault("seeds", seeds)
    cases = {case: load_case(case, out, case_size, case_strands) for case in names}
    first = next(iter(cases.values()))
    tasks = module.tasks(names, **options)
    setup = parallel.Setup(preset, str(out), case_size, case_strands)
    results = parallel.run_tasks(module, tasks, setup, cases, jobs or parallel.default_jobs(),
                                 pipeline, log)
    result = getattr(module, "collect", parallel.concatenate)(tasks, results, log)
    if name in ("camera-noise", "views", "texture"):
        truth_rows = [("truth", first.truth)]
    else:
        truth_rows = [(f"truth: {case.name}", case.truth) for case in cases.values()]
    rows = result["rows"]
    _write_json(out / f"{name}.json", {"experiment": name, "preset": preset,
                                        "cases": list(names), "rows": rows})
    write_png(out / f"{name}.png", _figure(name, result, first, truth_rows))
    _plot(name, rows, out / f"{name}_plot.png")
    return table(name, rows)


def _write_json(path: Path, document: dict) -> None:
    def plain(value):
        if isinstance(value, (np.floating, np.integer)):
            return value.item()
        raise TypeError(type(value).__name__)

    with atomic_write(path, "w") as handle:
        handle.write(json.dumps(document, indent=1, default=plain) + "\n")


def _figure(name: str, result: dict, first, truth_rows) -> np.ndarray:
    cameras = figures.grid_cameras(first.capture)
    kinds = {view: "input" for view in first.capture.names}
    head = first.head
    if name == "texture":
        from hairstudio.render import render_mesh_textured

        lines = []
        for label, (surface, color) in result["textures"].items():
            cells = [render_mesh_textured(surface.mesh, camera, color, figures.BACKGROUND)[0]
                     for camera in cameras.values()]
            label_cell = np.full((cells[0].shape[0], figures.LABEL_WIDTH, 3), figures.BACKGROUND,
                                 np.uint8)
            lines.append(np.hstack([figures._text(label_cell, figures.wrapped(label)), *cells]))
        return figures.grid(lines, cameras, kinds)
    lines = []
    pictures = result["pictures"]
    if name == "strands":
        for label, truth in truth_rows:
            case = label.split(": ", 1)[1]
            lines.append(figures.strands_row(truth, cameras, head, label))
            lines += [figures.strands_row(s, cameras, head, key, colors)
                      for key, (s, colors) in pictures.items() if key.startswith(case + ":")]
        return figures.grid(lines, cameras, kinds)
    lines = [figures.strands_row(truth, cameras, head, label) for label, truth in truth_rows]
    lines += [figures.strands_row(s, cameras, head, label, colors)
              for label, (s, colors) in pictures.items()]
    return figures.grid(lines, cameras, kinds)


LABELS = {"iou_held_out": "held-out IoU", "error_held_out": "held-out orientation error (deg)",
          "iou_input": "input IoU", "f1_4mm": "F1 (4 mm, 40 deg)", "iou": "IoU",
          "error_deg": "orientation error (deg)", "confidence": "direction confidence",
          "confidence_unseen": "confidence, unseen texels"}


def _plot(name: str, rows: list, path: Path) -> None:
    module = EXPERIMENTS[name]
    series = module.summary(rows)
    quantities = list(dict.fromkeys(q for s in series.values() for q in s))
    ylabels = {q: LABELS.get(q, q) for q in quantities}
    if name == "camera-noise":
        # Two kinds of noise on one x axis would mix units: sigma as a share of its top level.
        for kind, by_quantity in series.items():
            top = max(camera_noise.SIGMAS[kind]) or 1
            for quantity, (x, mean, spread) in by_quantity.items():
                by_quantity[quantity] = ([s / top for s in x], mean, spread)
        figures.plot(path, series, "sigma / largest sigma (direction 25 deg, in-plane 5 %)",
                     ylabels, "camera noise")
    elif name == "views":
        figures.plot(path, series, "photos", ylabels, "number of views",
                     x_ticks=[str(row["views"]) for row in rows])
    elif name == "meld":
        figures.plot(path, series, "input view", ylabels, "melded hair: each view against its own photo",
                     x_ticks=meld.view_names(rows), kind="bar")
    elif name == "texture":
        figures.plot(path, series, "texture", ylabels, "texture",
                     x_ticks=[row["texture"] for row in rows], kind="bar")
    else:
        cases = list(dict.fromkeys(row["case"] for row in rows))
        figures.plot(path, series, "case", ylabels, "strands", x_ticks=cases, kind="bar")


def _number(value, digits: int = 3) -> str:
    return "–" if value is None or (isinstance(value, float) and np.isnan(value)) else f"{value:.{digits}f}"


def table(name: str, rows: list) -> str:
    """The experiment's Markdown table."""
    common = ("| {setting} | {iou_input} | {iou_held_out} | {error_input} | {error_held_out} | "
              "{f1_2mm} | {f1_4mm} | {directed_f1_10mm} |")
    header = ("| {first} | input IoU | held-out IoU | orientation error, input | held-out | "
              "F1 (2 mm, 20) | F1 (4 mm, 40) | directed F1 (10 mm, 45) |\n"
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")

    def line(setting, row):
        return common.format(setting=setting, iou_input=_number(row["iou_input"]),
                             iou_held_out=_number(row["iou_held_out"]),
                             error_input=_number(row["error_input"], 2),
                             error_held_out=_number(row["error_held_out"], 2),
                             f1_2mm=_number(row["f1_2mm"]), f1_4mm=_number(row["f1_4mm"]),
                             directed_f1_10mm=_number(row["directed_f1_10mm"]))

    if name == "camera-noise":
        lines = [header.format(first="noise (mean of seeds)")]
        for kind, by_sigma in _group(rows, "kind", "sigma").items():
            for sigma, group in by_sigma.items():
                mean = {k: float(np.mean([r[k] for r in group])) for k in
                        ("iou_input", "iou_held_out", "error_input", "error_held_out", "f1_2mm",
                         "f1_4mm", "directed_f1_10mm")}
                lines.append(line(f"{kind} {sigma} {camera_noise.UNITS[kind]} ({len(group)})", mean))
        return "\n".join(lines)
    if name == "views":
        return "\n".join([header.format(first="views")]
                         + [line(f"{r['views']} ({', '.join(r['names'])})", r) for r in rows])
    if name == "strands":
        keys = ("iou_input", "iou_held_out", "error_input", "error_held_out", "f1_2mm", "f1_4mm",
                "directed_f1_10mm", "inside_head")
        header = header.replace(" |\n", " | inside head |\n", 1) + " ---: |"
        lines = [header.format(first="case, strands")]
        lines += [line(f"{r['case']}, {r['method']}", r) + f" {100 * r['inside_head']:.1f} % |"
                  for r in rows]
        for method, group in _group(rows, "method", "method").items():
            group = group[method]
            mean = {k: float(np.nanmean([r[k] for r in group])) for k in keys}
            lines.append(line(f"**mean of {len(group)}, {method}**", mean)
                         + f" {100 * mean['inside_head']:.1f} % |")
        return "\n".join(lines)
    if name == "texture":
        lines = ["| texture | confidence | confidence, unseen texels | orientation error, input | "
                 "held-out | F1 (4 mm, 40) | synthesize s |",
                 "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        lines += [f"| {r['texture']} | {_number(r['confidence'])} | {_number(r['confidence_unseen'])} | "
                  f"{_number(r['error_input'], 2)} | {_number(r['error_held_out'], 2)} | "
                  f"{_number(r['f1_4mm'])} | {r['synthesize_seconds']:.1f} |" for r in rows]
        return "\n".join(lines)
    lines = ["| meld | view (its photo's hair) | IoU | orientation error | unmelded IoU | "
             "unmelded error | met |", "| --- | --- | ---: | ---: | ---: | ---: | --- |"]
    for r in rows:
        for view, v in r["views"].items():
            lines.append(f"| {r['meld']} | {view} ({v['case']}) | {v['iou']:.3f} | "
                         f"{v['error_deg']:.2f} | {v['iou_unmelded']:.3f} | "
                         f"{v['error_unmelded_deg']:.2f} | {'yes' if v['ok'] else 'no'} |")
    return "\n".join(lines)


def _group(rows, first: str, second: str) -> dict:
    grouped: dict = {}
    for row in rows:
        grouped.setdefault(row[first], {}).setdefault(row[second], []).append(row)
    return grouped
