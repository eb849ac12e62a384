"""The reconstruction's hair.usdc: read back with pxr, and imported into a real Blender."""

import time

import numpy as np
import pytest

from hairstudio.cli import main
from hairstudio.head import HeadModel
from hairstudio.head.scalp_uv import scalp_uv
from hairstudio.io.strand_formats import read_data
from hairstudio.io.usd_file import read_usd
from hairstudio.usd_check import blender_python, check_layout, check_usd


def test_usdc_holds_the_strands_of_hair_data(preview_run):
    hair = read_usd(preview_run / "hair.usdc")
    data = read_data(preview_run / "hair.data")
    curves = hair.strands
    assert (data.counts >= 2).all()
    assert np.array_equal(curves.strands.points, data.points)
    assert np.array_equal(curves.strands.offsets, data.offsets)
    assert check_layout(hair) == []
    assert np.array_equal(curves.strand_ids, np.arange(len(data)))
    assert np.allclose(curves.root_uv, scalp_uv(data.roots, HeadModel.reference().centre))
    # Widths: diameters of a hair at every vertex, thinner at the tip.
    assert 1e-5 < curves.widths.min() < curves.widths.max() < 2e-4
    assert curves.widths[data.offsets[0]] > curves.widths[data.offsets[1] - 1]
    # The colour stage's colours (those of hair.ply), linear RGB.
    from hairstudio.io.strand_formats import read_ply_colors
    from hairstudio.render import srgb_to_linear

    assert np.allclose(curves.colours, srgb_to_linear(read_ply_colors(preview_run / "hair.ply")), atol=1e-6)
    assert curves.colours.std() > 0.005
    # The guides are the first strands, also written as guide curves.
    guides = hair.guides
    assert guides is not None and guides.guide and 0 < len(guides.strands) < len(data)
    assert np.array_equal(guides.strands.points, data.points[:guides.strands.n_points])
    head = HeadModel.reference()
    assert hair.meshes["head"].n_faces == head.mesh.n_faces
    assert hair.meshes["scalp"].n_faces == head.scalp.n_faces and hair.meshes["scalp"].uv is not None


def test_check_usd_command(preview_run, capsys):
    assert main(["check-usd", str(preview_run / "hair.usdc"), "--no-blender"]) == 0
    out = capsys.readouterr().out
    assert "3000 curves" in out and out.strip().endswith("ok")


@pytest.mark.skipif(blender_python() is None,
                    reason="no Python with bpy (Blender 5.0 wheels are for CPython 3.11 only)")
def test_blender_imports_native_hair(preview_run):
    started = time.perf_counter()
    result = check_usd(preview_run / "hair.usdc")
    seconds = time.perf_counter() - started
    assert result["problems"] == [], result["problems"]
    data = read_data(preview_run / "hair.data")
    report = result["blender"]
    (curves,) = [o for o in report["objects"] if o["type"] == "CURVES"]
    assert (curves["curves"], curves["points"]) == (len(data), data.n_points)
    turned = data.points.astype(np.float64)[:, [0, 2, 1]] * [1, -1, 1]
    assert np.allclose(curves["bbox_min"], turned.min(axis=0), atol=1e-4)
    assert np.allclose(curves["bbox_max"], turned.max(axis=0), atol=1e-4)
    widths = read_usd(preview_run / "hair.usdc").strands.widths
    assert np.isclose(curves["radius_max"], widths.max() / 2, rtol=1e-4)
    assert np.isclose(curves["radius_min"], widths.min() / 2, rtol=1e-4)
    assert {"surface_uv_coordinate", "groom_root_uv", "displayColor"} <= set(curves["attributes"])
    assert curves["surface_uv"] == "CURVE"
    meshes = {o["name"]: o for o in report["objects"] if o["type"] == "MESH"}
    assert set(meshes) == {"head", "scalp", "body"} and meshes["scalp"]["uv_maps"]  # the bust too
    assert seconds < 60, seconds
    print(f"Blender {report['blender']}: {curves['curves']} curves, {curves['points']} points, "
          f"import {report['import_seconds']:.2f} s, check {seconds:.1f} s")
