"""``hairstudio evaluate``: a result's strands against ground-truth strands.

Compares ``RESULT_DIR/hair.data`` with a truth strand file at every input view and the four
45-degree diagonals (visible-mask IoU, 2D orientation error), in 3D (strand precision, recall
and F1, undirected and directed), and checks the result against the head (points inside it,
roots off the scalp). Writes ``RESULT_DIR/evaluation.json``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.eval.heldout import diagonal_cameras
from hairstudio.eval.masks import STRAND_WIDTH_PX, mask_iou, visible_hair_mask
from hairstudio.eval.strand_metrics import (
    NEIGHBOURS,
    inside_head_fraction,
    roots_off_scalp_fraction,
    sample_indices,
    strand_scores,
)
from hairstudio.head import HeadModel
from hairstudio.io.atomic import atomic_write
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.strand_formats import read_strands
from hairstudio.render import render_orientation_map

FORMAT = "hairstudio-evaluation"
VERSION = 1
RESULT_NAME = "hair.data"
REPORT_NAME = "report.json"
EVALUATION_NAME = "evaluation.json"
#: Seed of the point subsampling (same inputs, same numbers).
SEED = 0


def evaluate(result_dir, truth_path, cameras_json=None) -> dict:
    """Compare a reconstruction's strands with ground-truth strands.

    Parameters
    ----------
    result_dir : str or os.PathLike
        A folder holding ``hair.data`` (and, from ``reconstruct``, ``report.json``).
    truth_path : str or os.PathLike
        Ground-truth strands in any format :func:`hairstudio.io.strand_formats.read_strands`
        reads (``.data``, ``.hair``, ``.ply``, ``.obj``), world frame, metres.
    cameras_json : str or os.PathLike, optional
        The capture's ``cameras.json``; by default the one ``report.json`` names.

    Returns
    -------
    dict
        What ``evaluation.json`` holds: ``views`` (name to ``kind`` "input" / "held-out",
        ``iou``, ``orientation_error_deg``, ``orientation_pixels``), ``strands`` (see
        :func:`hairstudio.eval.strand_metrics.strand_scores`), ``inside_head_fraction``,
        ``inside_head_points``, ``roots_off_scalp_fraction``, file names and ``seconds``.
        Undefined numbers (no pixel to compare) are None.

    Raises
    ------
    InputError
        No result in ``result_dir``, an unreadable truth or camera file, or no camera file
        given and none recorded.
    """
    started = time.perf_counter()
    result_dir = Path(result_dir)
    result_path = result_dir / RESULT_NAME
    if not result_path.is_file():
        raise InputError(result_dir, f"no reconstruction result here ({RESULT_NAME} not found)")
    cameras_path = Path(cameras_json) if cameras_json is not None else recorded_cameras(result_dir)
    result = read_strands(result_path)
    truth = read_strands(truth_path)
    capture = read_cameras(cameras_path, load_images=False)
    head = HeadModel.reference()
    seconds = {"read": time.perf_counter() - started}

    clock = time.perf_counter()
    views = compare_views(result, truth, view_cameras(capture), head.occluder)
    seconds["views"] = time.perf_counter() - clock

    clock = time.perf_counter()
    strands = strand_scores(result, truth, seed=SEED)
    strands.update(result_strands=len(result), truth_strands=len(truth))
    seconds["strands"] = time.perf_counter() - clock

    clock = time.perf_counter()
    head_points = result.points[sample_indices(result.n_points, seed=SEED)].astype(np.float64)
    inside = inside_head_fraction(head_points, head)
    off_scalp = roots_off_scalp_fraction(result, head.scalp)
    seconds["head"] = time.perf_counter() - clock
    seconds["total"] = time.perf_counter() - started

    report = {"format": FORMAT, "version": VERSION, "result": str(result_path),
              "truth": str(truth_path), "cameras_file": str(cameras_path), "head": head.name,
              "views": views, "strands": strands, "inside_head_fraction": inside,
              "inside_head_points": len(head_points), "roots_off_scalp_fraction": off_scalp,
              "seconds": seconds}
    report = _json_safe(report)
    write_evaluation(result_dir / EVALUATION_NAME, report)
    return report


def recorded_cameras(result_dir: Path) -> Path:
    """The ``cameras_file`` that ``result_dir/report.json`` records.

    Raises
    ------
    InputError
        No report, an unreadable one, or one that names no camera file.
    """
    report_path = result_dir / REPORT_NAME
    if not report_path.is_file():
        raise InputError(report_path, "not found, so the camera file is unknown; "
                                      "give it with --cameras CAMERAS_JSON")
    try:
        recorded = json.loads(report_path.read_text(encoding="utf-8")).get("cameras_file")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError) as error:
        raise InputError(report_path, f"cannot read the report ({error}); "
                                      "give the camera file with --cameras CAMERAS_JSON") from None
    if not isinstance(recorded, str) or not recorded:
        raise InputError(report_path, "names no cameras_file; give it with --cameras CAMERAS_JSON")
    return Path(recorded)


def view_cameras(capture) -> dict:
    """Every input camera, then the four diagonals of the first, with their kind.

    Returns
    -------
    dict of str to (str, Camera)
        View name to ``("input" | "held-out", camera)``.
    """
    cameras = {view.name: ("input", view.camera) for view in capture}
    for name, camera in diagonal_cameras(capture.views[0].camera).items():
        # An input view that already sits on a diagonal keeps its own camera.
        cameras.setdefault(name, ("held-out", camera))
    return cameras


def compare_views(result, truth, cameras: dict, head_mesh) -> dict:
    """Mask IoU and orientation error of ``result`` against ``truth`` in each view.

    Parameters
    ----------
    result, truth : Strands
    cameras : dict of str to (str, Camera)
        From :func:`view_cameras`.
    head_mesh : TriangleMesh
        Hides the strands behind it.

    Returns
    -------
    dict of str to dict
        ``kind``, ``iou``, ``orientation_error_deg`` (NaN with no shared pixel) and
        ``orientation_pixels``.
    """
    views = {}
    for name, (kind, camera) in cameras.items():
        result_mask = visible_hair_mask(result, camera, head_mesh)
        truth_mask = visible_hair_mask(truth, camera, head_mesh)
        error, pixels = orientation_error(result, truth, camera, result_mask & truth_mask)
        views[name] = {"kind": kind, "iou": mask_iou(result_mask, truth_mask),
                       "orientation_error_deg": error, "orientation_pixels": pixels}
    return views


def orientation_error(result, truth, camera, visible: np.ndarray) -> tuple[float, int]:
    """Mean undirected 2D orientation difference where both strand sets are drawn.

    Parameters
    ----------
    result, truth : Strands
    camera : Camera
    visible : (H, W) bool
        Pixels where both are visible hair; the orientation maps ignore the head, so the
        pixels it hides are left out here.

    Returns
    -------
    error : float
        Degrees in [0, 90]; NaN when no pixel is shared.
    pixels : int
        Pixels compared.
    """
    result_angle, result_covered = render_orientation_map(result, camera, STRAND_WIDTH_PX)
    truth_angle, truth_covered = render_orientation_map(truth, camera, STRAND_WIDTH_PX)
    shared = visible & result_covered & truth_covered
    pixels = int(shared.sum())
    if pixels == 0:
        return float("nan"), 0
    difference = np.abs(result_angle[shared].astype(np.float64) - truth_angle[shared])
    # Orientations are lines, so pi apart is the same.
    difference = np.minimum(difference, np.pi - difference)
    return float(np.degrees(difference.mean())), pixels


def write_evaluation(path: Path, report: dict) -> None:
    """Write ``evaluation.json`` atomically (``<name>.partial``, then :func:`os.replace`)."""
    with atomic_write(path, "w") as handle:
        json.dump(report, handle, indent=2)
        handle.write("\n")


def _json_safe(value):
    """``value`` with NaN and infinities as None and numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def format_report(report: dict) -> str:
    """The evaluation as a readable table (views, then strand scores, then head checks)."""
    lines = [f"{'view':<12} {'kind':<9} {'IoU':>6} {'orient. err':>12} {'pixels':>8}"]
    for name, view in report["views"].items():
        lines.append(f"{name:<12} {view['kind']:<9} {_number(view['iou'], '6.3f')} "
                     f"{_number(view['orientation_error_deg'], '10.2f')} ° "
                     f"{view['orientation_pixels']:>8}")
    for kind in ("input", "held-out"):
        ious = [v["iou"] for v in report["views"].values() if v["kind"] == kind]
        errors = [v["orientation_error_deg"] for v in report["views"].values()
                  if v["kind"] == kind and v["orientation_error_deg"] is not None]
        if ious:
            mean_error = _number(float(np.mean(errors)) if errors else None, "10.2f")
            lines.append(f"{'mean':<12} {kind:<9} {np.mean(ious):6.3f} {mean_error} °")
    strands = report["strands"]
    lines += ["", f"strands: result {strands['result_strands']} ({strands['result_points']} "
                  f"points at {strands['step_m'] * 1000:g} mm), truth {strands['truth_strands']} "
                  f"({strands['truth_points']} points); precision on "
                  f"{strands['sampled_result_points']} sampled points, recall on "
                  f"{strands['sampled_truth_points']}",
              f"{'threshold':<14} {'precision':>9} {'recall':>7} {'F1':>6} {'dir. P':>7} "
              f"{'dir. R':>7} {'dir. F1':>7}"]
    for row in strands["thresholds"]:
        label = f"{row['distance_mm']:g} mm, {row['angle_deg']:g}°"
        lines.append(f"{label:<14} {row['precision']:9.3f} {row['recall']:7.3f} {row['f1']:6.3f} "
                     f"{row['directed_precision']:7.3f} {row['directed_recall']:7.3f} "
                     f"{row['directed_f1']:7.3f}")
    unresolved = max(max(row["unresolved_result"], row["unresolved_truth"])
                     for row in strands["thresholds"])
    if unresolved > 0:
        lines.append(f"(lower bounds: up to {_percent(unresolved)} of the sampled points had "
                     f"only non-matching neighbours among the nearest {NEIGHBOURS[-1]} and "
                     f"count as unmatched)")
    lines += ["", f"result points inside the head: {_percent(report['inside_head_fraction'])} "
                  f"(on {report['inside_head_points']} sampled points)",
              f"roots farther than 1 mm from the scalp: "
              f"{_percent(report['roots_off_scalp_fraction'])}"]
    return "\n".join(lines)


def _number(value, spec: str) -> str:
    width = int(spec.split(".")[0])
    return format(value, spec) if value is not None else "-".rjust(width)


def _percent(value) -> str:
    return f"{100 * value:.2f} %" if value is not None else "-"
