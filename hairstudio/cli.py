"""The command line: ``hairstudio reconstruct | demo | export-head | make-sample | bench``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hairstudio.core.errors import InputError



def sample_cameras() -> Path:
    """The bundled sample's ``cameras.json``."""
    from hairstudio.resources import sample_dir
    return sample_dir() / "cameras.json"


def _add_reconstruct_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("preview", "full"), default="full",
                        help="full: the paper's sizes; preview: the same pipeline, smaller")
    parser.add_argument("--strands", type=int, default=None, help="number of strands")
    parser.add_argument("--seed", type=int, default=0, help="random seed (same seed, same output)")
    parser.add_argument("--shape", choices=("visual-hull",), default="visual-hull",
                        help="rough hair shape (the database method arrives with issue 3)")
    parser.add_argument("--texture", choices=("blend",), default="blend",
                        help="hair texture (patch-based synthesis arrives with issue 4)")
    parser.add_argument("--no-refine", action="store_true", help="skip strand detail refinement")
    parser.add_argument("--head", default=None, help="your own head mesh (OBJ or PLY), world frame")
    parser.add_argument("--scalp", default=None, help="the scalp part of --head (OBJ or PLY)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _run_reconstruct(cameras_json, out_dir, args) -> int:
    from hairstudio.progress import StageProgressBar
    from hairstudio.reconstruction import reconstruct

    bar = StageProgressBar(enabled=not args.quiet)
    try:
        report = reconstruct(cameras_json, out_dir, preset=args.preset, strands=args.strands,
                             seed=args.seed, shape=args.shape, texture=args.texture,
                             refine=not args.no_refine, head_path=args.head,
                             scalp_path=args.scalp, on_event=bar)
    finally:
        bar.close()
    ious = ", ".join(f"{name} {view['iou']:.3f}" for name, view in report["views"].items())
    print(f"{report['strands']} strands, {report['points']} points in {report['total_seconds']:.1f} s; "
          f"mask IoU {ious}")
    print(f"results in {Path(out_dir).resolve()}")
    return 0


def _cmd_reconstruct(args) -> int:
    return _run_reconstruct(args.cameras, args.output, args)


def _cmd_demo(args) -> int:
    if args.headless is None:
        print("the hairstudio window arrives with issue 5; running the headless demo into out/demo",
              file=sys.stderr)
        args.headless = "out/demo"
    return _run_reconstruct(sample_cameras(), args.headless, args)


def _cmd_export_head(args) -> int:
    from hairstudio.head import HeadModel
    from hairstudio.io.mesh_files import write_mesh

    out = Path(args.directory)
    out.mkdir(parents=True, exist_ok=True)
    head = HeadModel.reference()
    write_mesh(out / "head.obj", head.mesh)
    write_mesh(out / "scalp.obj", head.scalp)
    print(f"wrote {out / 'head.obj'} ({head.mesh.n_faces} faces) and "
          f"{out / 'scalp.obj'} ({head.scalp.n_faces} faces)")
    return 0


def _cmd_make_sample(args) -> int:
    from hairstudio.resources import make_sample

    make_sample(Path(args.directory))
    print(f"wrote the sample to {Path(args.directory).resolve()}")
    return 0


def _cmd_bench(args) -> int:
    from hairstudio.bench import run_benchmark

    return run_benchmark(args.presets, args.output)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hairstudio",
                                     description="Strand-level 3D hair from two to four photos.")
    commands = parser.add_subparsers(dest="command", required=True)

    reconstruct = commands.add_parser("reconstruct", help="reconstruct hair from a camera file")
    reconstruct.add_argument("cameras", help="cameras.json (see DESIGN.md)")
    reconstruct.add_argument("-o", "--output", required=True, help="output folder")
    _add_reconstruct_options(reconstruct)
    reconstruct.set_defaults(func=_cmd_reconstruct)

    demo = commands.add_parser("demo", help="reconstruct the bundled sample")
    demo.add_argument("--headless", metavar="OUTDIR", default=None,
                      help="no window: write the results to OUTDIR")
    _add_reconstruct_options(demo)
    demo.set_defaults(func=_cmd_demo)

    export_head = commands.add_parser("export-head", help="write head.obj and scalp.obj")
    export_head.add_argument("directory")
    export_head.set_defaults(func=_cmd_export_head)

    make_sample = commands.add_parser("make-sample", help="rebuild the bundled sample into a folder")
    make_sample.add_argument("directory")
    make_sample.set_defaults(func=_cmd_make_sample)

    bench = commands.add_parser("bench", help="time every stage on the bundled sample")
    bench.add_argument("--presets", nargs="+", default=["full", "preview"], choices=("full", "preview"))
    bench.add_argument("-o", "--output", default="bench-out", help="folder for the runs' outputs")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv=None) -> int:
    """Entry point; returns the exit status (2 for a user's mistake)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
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
