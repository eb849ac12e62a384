"""The command line: ``hairstudio reconstruct | demo | export-head | make-sample | bench | database``."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from pathlib import Path

from hairstudio.core.errors import InputError, InputWarning
from hairstudio.resources import sample_cameras


def _add_reconstruct_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("preview", "full"), default="full",
                        help="full: the paper's sizes; preview: the same pipeline, smaller")
    parser.add_argument("--strands", type=int, default=None, help="number of strands")
    parser.add_argument("--seed", type=int, default=0, help="random seed (same seed, same output)")
    parser.add_argument("--shape", choices=("database", "visual-hull"), default="database",
                        help="rough hair shape: the best hairstyle-database model fitted to the "
                             "masks (paper Sec. 4.1), or the masks' visual hull")
    parser.add_argument("--texture", choices=("synthesis", "blend"), default="synthesis",
                        help="hair texture: multi-source patch-based synthesis (paper Secs. "
                             "4.2-4.3), or the photos projected and blended (baseline)")
    parser.add_argument("--no-refine", action="store_true", help="skip strand detail refinement")
    parser.add_argument("--refine-cameras", action="store_true",
                        help="turn each view's camera until the reference bust fits the person's "
                             "outline in the photo (photos on a plain background; a view that "
                             "does not fit clearly better is kept)")
    parser.add_argument("--strands-method", choices=("paper", "simple"), default="paper",
                        help="paper: direction and normal fields, guide strands, skinned fill, "
                             "helix detail and the mask constraint (Sec. 4.4-4.6); simple: the "
                             "foundation's field and growth")
    parser.add_argument("--head", default=None, help="your own head mesh (OBJ or PLY), world frame")
    parser.add_argument("--scalp", default=None, help="the scalp part of --head (OBJ or PLY)")
    parser.add_argument("--body", default=None,
                        help="your own body mesh (neck, shoulders, chest, back; closed OBJ or PLY), "
                             "world frame, or 'none' for the head alone (photos with no body in "
                             "them); default: the reference bust with the reference head, none "
                             "with --head")
    parser.add_argument("--strokes", default=None, metavar="STROKES_JSON",
                        help="user strokes (default: a strokes.json beside the cameras file)")
    parser.add_argument("--debug", action="store_true",
                        help="also write OUTDIR/debug/ (the direction texture from five views)")
    parser.add_argument("--obj", action="store_true",
                        help="also write hair.obj (each segment an `l a b` record; large and slow)")
    parser.add_argument("--usd-ascii", action="store_true",
                        help="write the USD curves as text, hair.usda, instead of hair.usdc")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _run_reconstruct(cameras_json, out_dir, args) -> int:
    from hairstudio.progress import StageProgressBar
    from hairstudio.reconstruction import reconstruct

    bar = StageProgressBar(enabled=not args.quiet)
    try:
        report = reconstruct(cameras_json, out_dir, preset=args.preset, strands=args.strands,
                             seed=args.seed, shape=args.shape, texture=args.texture,
                             refine=not args.no_refine, head_path=args.head,
                             scalp_path=args.scalp, body_path=args.body, on_event=bar, strokes_path=args.strokes,
                             debug=args.debug, strands_method=args.strands_method,
                             obj=args.obj, usd_ascii=args.usd_ascii,
                             refine_cameras=args.refine_cameras)
    finally:
        bar.close()
    ious = ", ".join(f"{name} {view['iou']:.3f}" for name, view in report["views"].items())
    print(f"{report['strands']} strands, {report['points']} points in {report['total_seconds']:.1f} s; "
          f"mask IoU {ious}")
    print(f"results in {Path(out_dir).resolve()}")
    return 0


def _cmd_reconstruct(args) -> int:
    return _run_reconstruct(args.cameras, args.output, args)


def display_available() -> bool:
    """Whether a window can open here (an X or Wayland display on Linux)."""
    if sys.platform.startswith(("win", "darwin")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _cmd_new(args) -> int:
    from hairstudio.photos.cli import run_new

    return run_new(args)


def _cmd_demo(args) -> int:
    if args.headless is None and not display_available():
        print("hairstudio: no display for the window; running the headless demo into out/demo "
              "(hairstudio demo --headless OUTDIR chooses the folder)", file=sys.stderr)
        args.headless = "out/demo"
    if args.headless is not None:
        args.preset = args.preset or "full"
        return _run_reconstruct(sample_cameras(), args.headless, args)
    from hairstudio.gui.app import run_gui

    return run_gui(sample_cameras(), preset=args.preset or "preview")


def _cmd_gui(args) -> int:
    if not display_available():
        raise InputError(None, "the window needs a display (set DISPLAY, or run it under xvfb-run)")
    from hairstudio.gui.app import run_gui

    return run_gui(args.path, preset=args.preset)


def _cmd_export_head(args) -> int:
    from hairstudio.head import HeadModel
    from hairstudio.io.mesh_files import write_mesh

    out = Path(args.directory)
    out.mkdir(parents=True, exist_ok=True)
    head = HeadModel.reference()
    write_mesh(out / "head.obj", head.mesh)
    write_mesh(out / "scalp.obj", head.scalp)
    write_mesh(out / "body.obj", head.body)
    print(f"wrote {out / 'head.obj'} ({head.mesh.n_faces} faces), "
          f"{out / 'scalp.obj'} ({head.scalp.n_faces} faces) and "
          f"{out / 'body.obj'} ({head.body.n_faces} faces)")
    return 0


def _cmd_make_sample(args) -> int:
    from hairstudio.resources import make_sample

    make_sample(Path(args.directory))
    print(f"wrote the sample to {Path(args.directory).resolve()}")
    return 0


def _cmd_bench(args) -> int:
    from hairstudio.bench import bench_batch, format_batch, run_benchmark

    if args.batch:
        print(format_batch(bench_batch(Path(args.output) / "batch", subjects=args.batch_subjects)))
        return 0
    return run_benchmark(args.presets, args.output, args.texture_sizes)


def _cmd_database_build(args) -> int:
    from hairstudio.database.store import HairDatabase, procedural_path

    database = HairDatabase.build(count=args.count, progress=not args.quiet)
    procedural = sum(model.source == "procedural" for model in database)
    print(f"built {procedural} procedural hair models ({len(database) - procedural} imported) "
          f"in {procedural_path(database.folder, procedural)}")
    return 0


def _cmd_database_list(args) -> int:
    from hairstudio.database.store import HairDatabase

    database = HairDatabase.load(progress=not args.quiet)
    for model in database:
        print(f"{model.id}\t{len(model.strands)} strands\t{model.description}")
    return 0


def _cmd_database_import(args) -> int:
    from hairstudio.database.imports import import_data_models
    from hairstudio.database.store import imported_path

    ids = import_data_models(args.directory, progress=not args.quiet)
    print(f"imported {len(ids)} hair model{'s' if len(ids) != 1 else ''} into {imported_path()}: "
          + ", ".join(ids))
    return 0


def _cmd_database_show(args) -> int:
    from hairstudio.database.preview import render_model_sheet
    from hairstudio.database.store import HairDatabase
    from hairstudio.head import HeadModel
    from hairstudio.io.images import write_png

    model = HairDatabase.load(progress=not args.quiet)[args.id]
    sheet = render_model_sheet(model.strands, HeadModel.reference().mesh, size=args.size,
                               title=model.id)
    out = Path(args.output)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_png(out, sheet)
    except OSError as error:
        raise InputError(out, f"cannot write the picture ({error.strerror or error})") from error
    print(f"wrote {out} (front, back, left, right of {model.id}: {model.description})")
    return 0


def _cmd_experiment(args) -> int:
    from hairstudio.experiments import run_experiment

    log = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    table = run_experiment(args.name, args.output, args.preset, args.cases, args.seeds,
                           args.case_size, args.case_strands, log, jobs=args.jobs)
    print(table)
    out = Path(args.output)
    print(f"wrote {out / (args.name + '.png')}, {out / (args.name + '_plot.png')} and "
          f"{out / (args.name + '.json')}")
    return 0


def _cmd_render(args) -> int:
    from hairstudio.pictures import render_result

    written = render_result(args.result_dir, args.output, args.turntable, args.frames, args.size)
    what = f"a turntable of {args.frames} frames" if args.turntable else "front, left, back, right"
    print(f"wrote {written} ({what})")
    return 0


def _cmd_evaluate(args) -> int:
    from hairstudio.eval.evaluate import EVALUATION_NAME, evaluate, format_report

    report = evaluate(args.result_dir, args.truth, args.cameras)
    print(format_report(report))
    print(f"wrote {Path(args.result_dir) / EVALUATION_NAME} "
          f"({report['seconds']['total']:.1f} s)")
    return 0


def _cmd_batch(args) -> int:
    from hairstudio.batch.run import format_table, run_batch

    options = {"seed": args.seed, "strands": args.strands, "shape": args.shape,
               "texture": args.texture, "strands_method": args.strands_method}
    document = run_batch(args.subjects, args.output, preset=args.preset, scheduler=args.scheduler,
                         workers=args.workers, options=options, progress=not args.quiet)
    print(format_table(document))
    print(f"tables in {Path(args.output).resolve() / 'batch.json'} and batch.csv")
    return 1 if document["counts"]["failed"] else 0


def _add_batch_command(commands) -> None:
    batch = commands.add_parser(
        "batch", help="reconstruct many subjects on dask.distributed",
        description="SUBJECTS: a folder of subject folders (each a project with cameras.json, or "
                    "one to four photos, which the subject's task makes a project of first, as "
                    "`hairstudio new` does, in OUT/<subject>/project/) or a CSV / JSON manifest "
                    "(columns subject, cameras or photos (a folder), and optional seed, strands, "
                    "shape, texture, strands_method). Each subject lands in OUT/<subject>/ when complete; "
                    "OUT/batch.json and OUT/batch.csv list every subject's status, seconds, mask "
                    "IoU and error. A rerun skips the subjects already done with the same "
                    "inputs. Exit status 1 when a subject failed.")
    batch.add_argument("subjects", metavar="SUBJECTS",
                       help="folder of projects (or of photos), or manifest .csv/.json")
    batch.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    batch.add_argument("--preset", choices=("preview", "full"), default="preview")
    batch.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing dask scheduler (tcp://host:8786); OUT must be a folder "
                            "every worker can write. Default: a LocalCluster on this machine")
    batch.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the LocalCluster (default: one per core)")
    batch.add_argument("--seed", type=int, default=None)
    batch.add_argument("--strands", type=int, default=None)
    batch.add_argument("--shape", choices=("database", "visual-hull"), default=None)
    batch.add_argument("--texture", choices=("synthesis", "blend"), default=None)
    batch.add_argument("--strands-method", choices=("paper", "simple"), default=None)
    batch.add_argument("--quiet", action="store_true", help="no progress bar")
    batch.set_defaults(func=_cmd_batch)


def _cmd_check_usd(args) -> int:
    from hairstudio.usd_check import check_usd, format_check

    result = check_usd(args.file, blender=not args.no_blender)
    print(format_check(args.file, result))
    return 1 if result["problems"] else 0


def _add_database_command(commands) -> None:
    database = commands.add_parser(
        "database", help="the hair database retrieval searches (build, list, import, show)",
        description="The hair database, cached in $HAIRSTUDIO_CACHE (default "
                    "$XDG_CACHE_HOME/hairstudio or ~/.cache/hairstudio); "
                    "$HAIRSTUDIO_DATABASE_COUNT sets its number of procedural models (300).")
    actions = database.add_subparsers(dest="database_command", required=True)
    build = actions.add_parser("build", help="grow the procedural models now and cache them")
    build.add_argument("--count", type=int, default=None,
                       help="procedural models (default $HAIRSTUDIO_DATABASE_COUNT or 300)")
    build.set_defaults(func=_cmd_database_build)
    listing = actions.add_parser("list", help="one line per model: id, strands, description")
    listing.set_defaults(func=_cmd_database_list)
    add = actions.add_parser("import", help="add every USC-HairSalon .data file of a folder "
                                            "(world frame, metres)")
    add.add_argument("directory")
    add.set_defaults(func=_cmd_database_import)
    show = actions.add_parser("show", help="draw a model from the four views into a PNG")
    show.add_argument("id", help="a model id, e.g. proc-007 (see `hairstudio database list`)")
    show.add_argument("-o", "--output", required=True, help="PNG file to write")
    show.add_argument("--size", type=int, default=400, help="pixels of each view (default 400)")
    show.set_defaults(func=_cmd_database_show)
    for sub in (build, listing, add, show):
        sub.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hairstudio",
                                     description="Strand-level 3D hair from two to four photos.")
    commands = parser.add_subparsers(dest="command", required=True)

    reconstruct = commands.add_parser("reconstruct", help="reconstruct hair from a camera file")
    reconstruct.add_argument("cameras", help="cameras.json (see DESIGN.md)")
    reconstruct.add_argument("-o", "--output", required=True, help="output folder")
    _add_reconstruct_options(reconstruct)
    reconstruct.set_defaults(func=_cmd_reconstruct)

    from hairstudio.photos.cli import add_new_command

    add_new_command(commands, _cmd_new)

    demo = commands.add_parser("demo", help="the window on the bundled sample (or --headless)")
    demo.add_argument("--headless", metavar="OUTDIR", default=None,
                      help="no window: write the results to OUTDIR")
    _add_reconstruct_options(demo)
    # The window starts at preview (interactive); the headless demo at full.
    demo.set_defaults(func=_cmd_demo, preset=None)

    gui = commands.add_parser("gui", help="the hairstudio window",
                              description="The window: segmentation strokes, camera fitting, "
                                          "direction strokes, every stage's result in 3D.")
    gui.add_argument("path", nargs="?", default=None, metavar="CAMERAS_JSON | PROJECT",
                     help="a cameras.json or a .hairstudio project (default: the last one, "
                          "or the bundled sample)")
    gui.add_argument("--preset", choices=("preview", "full"), default=None,
                     help="parameter sizes (default: the project's, else preview)")
    gui.set_defaults(func=_cmd_gui)

    export_head = commands.add_parser("export-head", help="write head.obj, scalp.obj and body.obj")
    export_head.add_argument("directory")
    export_head.set_defaults(func=_cmd_export_head)

    make_sample = commands.add_parser("make-sample", help="rebuild the bundled sample into a folder")
    make_sample.add_argument("directory")
    make_sample.set_defaults(func=_cmd_make_sample)

    bench = commands.add_parser("bench", help="time every stage on the bundled sample")
    bench.add_argument("--presets", nargs="*", default=["full", "preview"], choices=("full", "preview"),
                       help="presets to run after timing `new` (none: `new` only)")
    bench.add_argument("-o", "--output", default="bench-out", help="folder for the runs' outputs")
    bench.add_argument("--texture-sizes", nargs="*", type=int, default=[], metavar="S",
                       help="also time the texture synthesis alone at these texture sizes "
                            "(e.g. 512 1024 2048)")
    bench.add_argument("--batch", action="store_true",
                       help="instead: `batch` throughput at preview with 1 and then 2 workers")
    bench.add_argument("--batch-subjects", type=int, default=4, metavar="N",
                       help="subjects of --batch (the sample with N seeds; default 4)")
    bench.set_defaults(func=_cmd_bench)

    _add_database_command(commands)
    _add_batch_command(commands)

    evaluate = commands.add_parser(
        "evaluate", help="compare a result's strands with ground-truth strands",
        description="Mask IoU and 2D orientation error at the input views and the four 45° "
                    "diagonals, strand precision/recall/F1 (undirected and directed), points "
                    "inside the head, roots off the scalp; writes RESULT_DIR/evaluation.json.")
    evaluate.add_argument("result_dir", metavar="RESULT_DIR", help="a folder holding hair.data")
    evaluate.add_argument("--truth", required=True, metavar="STRANDS",
                          help="ground-truth strands (.data, .hair, .ply or .obj)")
    evaluate.add_argument("--cameras", default=None, metavar="CAMERAS_JSON",
                          help="the capture's cameras.json (default: the one report.json names)")
    evaluate.set_defaults(func=_cmd_evaluate)

    check = commands.add_parser(
        "check-usd", help="check a hair.usdc / hair.usda (with pxr, and in Blender when bpy is there)",
        description="Checks the file's layout with pxr and imports it into Blender (bpy, in a "
                    "subprocess: $HAIRSTUDIO_BLENDER_PYTHON, this Python, or .venv-blender): "
                    "one CURVES object with the file's counts, bounding box and radius. "
                    "Exit status 1 when something is wrong.")
    check.add_argument("file", metavar="FILE", help="a .usdc, .usda or .usd file")
    check.add_argument("--no-blender", action="store_true", help="only the pxr check")
    check.set_defaults(func=_cmd_check_usd)

    from hairstudio.experiments.cases import CASE_NAMES

    experiment = commands.add_parser(
        "experiment", help="the paper's experiments: figures and numbers",
        description="Runs the reconstructions of one experiment, measures them against the "
                    "truth, and writes DIR/NAME.png (results beside the truth in the input and "
                    "held-out views), DIR/NAME_plot.png and DIR/NAME.json; prints the table.")
    experiment.add_argument("name", choices=("camera-noise", "views", "meld", "texture", "strands"))
    experiment.add_argument("-o", "--output", required=True, metavar="DIR")
    experiment.add_argument("--preset", choices=("preview", "full"), default="full")
    experiment.add_argument("--cases", nargs="+", choices=CASE_NAMES, default=None,
                            help="cases to run on (default: the sample; strands: shoulders, ponytail, "
                                 "bun, curly, wavy, short, bob, long, and straight-2deg (cameras 2 degrees "
                                 "off); meld: its pairs)")
    experiment.add_argument("--seeds", type=int, default=3, help="camera-noise: draws per level")
    experiment.add_argument("--case-size", type=int, default=800, help=argparse.SUPPRESS)
    experiment.add_argument("--case-strands", type=int, default=6000, help=argparse.SUPPRESS)
    experiment.add_argument("--jobs", type=int, default=None, metavar="N",
                            help="worker processes for the independent settings, Numba threads "
                                 "shared out among them (default: one per core; 1: one after "
                                 "another in this process)")
    experiment.add_argument("--quiet", action="store_true", help="no line per run")
    experiment.set_defaults(func=_cmd_experiment)

    render = commands.add_parser(
        "render", help="pictures of a result: four views, or a turntable (.gif, .mp4)",
        description="The result's strands in their own colours (hair.ply's) over the reference "
                    "head: a PNG of the front, left, back and right views, or with --turntable "
                    "frames all around the head as an animated GIF or an MP4.")
    render.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by reconstruct")
    render.add_argument("-o", "--output", required=True, metavar="FILE",
                        help="a .png, or with --turntable a .gif or .mp4")
    render.add_argument("--turntable", action="store_true", help="views all around the head")
    render.add_argument("--frames", type=int, default=36, help="frames of a turntable (36)")
    render.add_argument("--size", type=int, default=480, help="pixels of each view (480)")
    render.set_defaults(func=_cmd_render)
    return parser


@contextlib.contextmanager
def input_warnings_printed():
    """Print each InputWarning (an implausible input) as one line on stderr, every time."""
    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, InputWarning):
            print(f"hairstudio: warning: {message}", file=sys.stderr)
        else:
            original(message, category, filename, lineno, file, line)

    original = warnings.showwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always", InputWarning)
        warnings.showwarning = show
        yield


def main(argv=None) -> int:
    """Entry point; returns the exit status (2 for a user's mistake)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with input_warnings_printed():
            return args.func(args)
    except InputError as error:
        print(f"hairstudio: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hairstudio: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `hairstudio ... | head`: the reader left, nothing to say
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
