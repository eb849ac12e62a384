"""``hairstudio check-usd FILE``: does a hair file hold what DCC tools need, and what does a
real Blender make of it?

Two checks:

- with pxr, the layout of :mod:`hairstudio.io.usd_file`: Y up, metres, ``GroomAPI`` on the
  default prim, linear nonperiodic curves, per-vertex finite positive widths, an extent
  that holds every point, per-strand primvars of the right sizes;
- with Blender (``bpy``, run in a subprocess by :mod:`hairstudio.blender_import`): one
  ``CURVES`` object with the file's curve and point counts, its bounding box the file's
  turned to Blender's Z-up (``(x, y, z) -> (x, -z, y)``) within 0.1 mm, and its radius half
  the file's widths.

The Blender check needs a Python with bpy: ``$HAIRSTUDIO_BLENDER_PYTHON``, else this Python
when it has bpy, else the repository's ``.venv-blender`` (``make install`` makes it on
Python 3.11, the only version bpy 5.0's wheels are built for).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from hairstudio.io.usd_file import UsdHair, read_usd

#: Largest difference between our bounding box and Blender's, metres.
BBOX_TOLERANCE = 1e-4
#: Relative tolerance on Blender's radius against half our widths.
RADIUS_TOLERANCE = 1e-4


def blender_python() -> str | None:
    """The Python that has bpy, or None (see the module's docstring)."""
    configured = os.environ.get("HAIRSTUDIO_BLENDER_PYTHON")
    if configured:
        return configured
    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    local = Path(__file__).resolve().parent.parent / ".venv-blender" / "bin" / "python"
    return str(local) if local.is_file() else None


def check_layout(hair: UsdHair) -> list[str]:
    """Problems with the file's layout (empty when it is right)."""
    problems = []
    curves = hair.strands
    strands = curves.strands
    if hair.up_axis != "Y":
        problems.append(f"upAxis is {hair.up_axis}, not Y")
    if hair.meters_per_unit != 1.0:
        problems.append(f"metersPerUnit is {hair.meters_per_unit}, not 1")
    if "GroomAPI" not in hair.api_schemas:
        problems.append("the default prim has no GroomAPI (Unreal makes no Groom)")
    if (hair.curve_type, hair.wrap) != ("linear", "nonperiodic"):
        problems.append(f"curves are {hair.curve_type} {hair.wrap}, not linear nonperiodic")
    if hair.widths_interpolation not in ("vertex", "constant"):
        problems.append(f"widths are {hair.widths_interpolation}, not per vertex "
                        "(Blender fills the radius with garbage)")
    widths = curves.widths
    if len(widths) and not (np.isfinite(widths).all() and (widths > 0).all()):
        problems.append("widths are not all finite and positive")
    if len(strands) and strands.counts.min() < 2:
        problems.append("a curve has fewer than two vertices")
    if hair.extent is None:
        problems.append("no extent authored")
    elif strands.n_points:
        inside = (strands.points >= hair.extent[0] - 1e-6) & (strands.points <= hair.extent[1] + 1e-6)
        if not inside.all():
            problems.append("the extent does not hold every point")
    if len(curves.root_uv) and not ((curves.root_uv >= 0) & (curves.root_uv <= 1)).all():
        problems.append("groom_root_uv outside [0, 1]")
    if len(np.unique(curves.strand_ids)) != len(strands):
        problems.append("groom_id is not unique per strand")
    return problems


def blender_report(path, python: str, timeout: float = 300) -> dict:
    """What Blender imports from ``path`` (:mod:`hairstudio.blender_import`'s JSON).

    Raises
    ------
    RuntimeError
        When the Blender process fails.
    """
    script = Path(__file__).resolve().parent / "blender_import.py"
    done = subprocess.run([python, str(script), str(Path(path).resolve())], capture_output=True,
                          text=True, timeout=timeout)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"Blender ({python}) failed: {tail}")
    return json.loads(lines[-1])


def compare_with_blender(hair: UsdHair, report: dict) -> list[str]:
    """Problems with what Blender made of the strands (empty when all is as in the file)."""
    curves = [o for o in report["objects"] if o["type"] == "CURVES"]
    if len(curves) != 1:
        return [f"Blender made {len(curves)} CURVES objects, not 1 "
                f"({', '.join(o['name'] + ':' + o['type'] for o in report['objects'])})"]
    landed = curves[0]
    strands = hair.strands.strands
    problems = []
    if (landed["curves"], landed["points"]) != (len(strands), strands.n_points):
        problems.append(f"Blender has {landed['curves']} curves, {landed['points']} points; "
                        f"the file {len(strands)}, {strands.n_points}")
        return problems
    if strands.n_points:
        turned = strands.points.astype(np.float64)[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
        ours = np.concatenate([turned.min(axis=0), turned.max(axis=0)])
        theirs = np.array(landed["bbox_min"] + landed["bbox_max"])
        off = float(np.abs(ours - theirs).max())
        if off > BBOX_TOLERANCE:
            problems.append(f"Blender's bounding box is {off * 1000:.2f} mm off the file's (Z-up)")
        widths = hair.strands.widths
        expected = (float(widths.min()) / 2, float(widths.max()) / 2)
        got = (landed["radius_min"], landed["radius_max"])
        first = np.array(landed["radius_first"])
        if not landed["radius_finite"] or not np.allclose(got, expected, rtol=RADIUS_TOLERANCE) or \
                not np.allclose(first, widths[:len(first)] / 2, rtol=RADIUS_TOLERANCE):
            problems.append(f"Blender's radius {got[0]:.3g}..{got[1]:.3g} m is not half the "
                            f"widths ({expected[0]:.3g}..{expected[1]:.3g} m)")
    return problems


def check_usd(path, blender: bool = True) -> dict:
    """Both checks of the module's docstring on ``path``.

    Returns
    -------
    dict
        ``curves``, ``points``, ``problems`` (list of str), ``blender`` (its report, or None
        when not run) and ``blender_note`` (why not, or the Blender version).

    Raises
    ------
    InputError
        For a file that is not a hair USD file.
    """
    hair = read_usd(path)
    problems = check_layout(hair)
    result = {"curves": len(hair.strands.strands), "points": hair.strands.strands.n_points,
              "guides": 0 if hair.guides is None else len(hair.guides.strands),
              "meshes": sorted(hair.meshes), "problems": problems, "blender": None}
    python = blender_python() if blender else None
    if python is None:
        result["blender_note"] = ("not asked" if not blender else
                                  "no Python with bpy (set HAIRSTUDIO_BLENDER_PYTHON)")
        return result
    try:
        report = blender_report(path, python)
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as error:
        problems.append(str(error))
        result["blender_note"] = "failed"
        return result
    result["blender"] = report
    result["blender_note"] = f"Blender {report['blender']}"
    problems.extend(compare_with_blender(hair, report))
    return result


def format_check(path, result: dict) -> str:
    """The lines ``check-usd`` prints."""
    lines = [f"{path}: {result['curves']} curves, {result['points']} points, "
             f"{result['guides']} guides, meshes {', '.join(result['meshes']) or 'none'}"]
    report = result["blender"]
    if report is not None:
        landed = next(o for o in report["objects"] if o["type"] == "CURVES") if any(
            o["type"] == "CURVES" for o in report["objects"]) else None
        what = (f"a CURVES object of {landed['curves']} curves, {landed['points']} points"
                if landed else "no CURVES object")
        lines.append(f"{result['blender_note']}: {what} in {report['import_seconds']:.2f} s")
    else:
        lines.append(f"Blender: not checked ({result['blender_note']})")
    lines += [f"problem: {p}" for p in result["problems"]] or ["ok"]
    return "\n".join(lines)
