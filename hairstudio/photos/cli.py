"""The ``hairstudio new`` command: its options and what it prints."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from hairstudio.photos.loading import WORKING_SIZE
from hairstudio.photos.mask_guess import HAIR_REACH


def add_new_command(commands, handler) -> None:
    """Add ``new`` to the command line's sub-commands, calling ``handler(args)``."""
    new = commands.add_parser(
        "new", help="a new project from one to four photos, with first-guess cameras and masks",
        description="Writes PROJECT_DIR with the photos (upright, longest side at most "
                    f"{WORKING_SIZE} px), cameras.json (first-guess cameras: the reference head "
                    "fitted to the face, else to the silhouette), first-guess hair masks and an "
                    "empty strokes.json; then `hairstudio gui PROJECT_DIR/cameras.json` to check "
                    "and fix them, `hairstudio reconstruct PROJECT_DIR/cameras.json -o OUT`.")
    new.add_argument("photos", nargs="+", metavar="PHOTO",
                     help="one to four photos (JPEG, PNG, WebP, TIFF)")
    new.add_argument("-o", "--output", required=True, metavar="PROJECT_DIR",
                     help="the project folder to create (must not exist, or be empty)")
    new.add_argument("--views", default=None, metavar="front,back,left,right",
                     help="each photo's view, in order (default: from the file names, else "
                          "from what the photos show)")
    new.add_argument("--hair-length", choices=tuple(HAIR_REACH), default="medium",
                     help="how far the hair may reach from the scalp (short 10 cm, medium 25 cm, "
                          "long 50 cm)")
    new.set_defaults(func=handler)


def run_new(args) -> int:
    """Run ``hairstudio new``; prints one line per view and the warnings."""
    from hairstudio.photos.project import new_project, parse_views

    started = time.perf_counter()
    views = parse_views(args.views, len(args.photos))
    cameras_json, photos = new_project(args.photos, args.output, views, args.hair_length)
    for photo in photos:
        guess = photo.guess
        print(f"{photo.view:>5}: {photo.path.name} (view from the {photo.view_source}); camera "
              f"from {guess.method}, yaw {guess.yaw_degrees:+.0f} deg, roll "
              f"{guess.roll_degrees:+.1f} deg, {guess.camera.pixels_per_metre:.0f} px/m; hair "
              f"{100 * photo.hair_mask.mean():.0f} % of the photo")
    for warning in dict.fromkeys(w for photo in photos for w in photo.warnings):
        print(f"hairstudio: warning: {warning}", file=sys.stderr)
    print(f"wrote {Path(args.output).resolve()} in {time.perf_counter() - started:.1f} s; next: "
          f"hairstudio gui {cameras_json}")
    return 0
