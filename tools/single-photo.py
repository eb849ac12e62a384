"""One real photo, the whole way: `hairstudio new` on scikit-image's astronaut, then
`reconstruct --preset full`; checks the strand count, the four previews and the report.

    .venv/bin/python tools/single-photo.py [-o OUT]   (default out/single-photo)
"""

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

import skimage

from hairstudio.cli import main

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("-o", "--output", default="out/single-photo")
args = parser.parse_args()
out = Path(args.output)
shutil.rmtree(out, ignore_errors=True)
photo = Path(os.path.dirname(skimage.__file__)) / "data" / "astronaut.png"
started = time.perf_counter()
assert main(["new", str(photo), "-o", str(out / "project")]) == 0
assert main(["reconstruct", str(out / "project" / "cameras.json"), "-o", str(out / "result"),
             "--preset", "full", "--quiet"]) == 0
report = json.loads((out / "result" / "report.json").read_text())
previews = sorted(p.name for p in (out / "result").glob("preview_*.png"))
print(f"{report['strands']} strands, previews {', '.join(previews)}, report.json; "
      f"{time.perf_counter() - started:.1f} s in all")
ok = report["strands"] == 30_000 and len(previews) == 4
sys.exit(0 if ok else 1)
