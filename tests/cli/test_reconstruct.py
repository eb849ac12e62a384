"""The command line end to end at the preview preset, and its error paths."""

import json

import numpy as np
import pytest

from hairstudio.cli import main
from hairstudio.head import HeadModel
from hairstudio.io.strand_formats import read_data, read_hair

OUTPUTS = ["hair.usdc", "hair.data", "hair.hair", "hair.ply", "shape.ply", "texture.png",
           "compare.png", "report.json"] + [f"preview_{v}.png" for v in ("front", "back", "left", "right")]


def test_reconstruct_writes_every_output(preview_run):
    for name in OUTPUTS:
        assert (preview_run / name).is_file(), name
    assert not (preview_run / ".hairstudio-partial").exists()
    assert not list(preview_run.glob("*.partial"))
    # hair.obj only with --obj, hair.usda only with --usd-ascii.
    assert not (preview_run / "hair.obj").exists() and not (preview_run / "hair.usda").exists()


def test_report_has_the_contract_fields(preview_run, preview_strands):
    report = json.loads((preview_run / "report.json").read_text())
    assert report["strands"] == preview_strands
    assert set(report["stages"]) >= {"segment", "cameras", "retrieve", "smooth", "deform", "clip",
                                     "remesh", "synthesize", "orient", "field", "grow", "refine"}
    assert report["total_seconds"] > 0 and report["retrieved_model"].startswith("proc-")
    top = report["retrieval_top"]
    assert len(top) == 5 and top[0]["model"] == report["retrieved_model"]
    assert [t["distance"] for t in top] == sorted(t["distance"] for t in top)
    assert set(report["views"]) == {"front", "back", "left", "right"}
    for view in report["views"].values():
        assert set(view) == {"iou", "iou_retrieved", "iou_smoothed", "iou_deformed"}
        # Deformation fits the smoothed model's silhouettes to the masks.
        assert view["iou_deformed"] >= view["iou_smoothed"] - 0.002 and view["iou_deformed"] >= 0.93
    strands = read_data(preview_run / "hair.data")
    assert report["points"] == strands.n_points
    consistency = report["mask_consistency"]  # paper Fig. 9: the sample's masks agree
    assert consistency["consistent"] and "message" not in consistency
    for name, view in report["views"].items():
        assert consistency["iou_deformed"][name] == pytest.approx(view["iou_deformed"], abs=2e-3)


def test_strands_match_every_mask(preview_run):
    report = json.loads((preview_run / "report.json").read_text())
    # The sample with the bust, seed 3, at preview's 3,000 strands: the test database (40
    # models, grown on the bust) retrieves proc-002 and gives 0.965 / 0.987 / 0.909 / 0.894
    # (front / back / left / right); the 160-model database grown on the head alone gave
    # 0.952 / 0.974 / 0.925 / 0.939, the same 40 on the head alone 0.935 / 0.970 / 0.901 /
    # 0.856 (the right view's tips ended short of the mask's). The bounds catch regressions,
    # not seeds.
    ious = {name: view["iou"] for name, view in report["views"].items()}
    assert min(ious.values()) >= 0.84 and np.mean(list(ious.values())) >= 0.90, ious


def test_roots_on_the_scalp_and_no_point_inside_the_head_or_body(preview_run, preview_strands):
    import igl

    head = HeadModel.reference()
    strands = read_data(preview_run / "hair.data")
    assert len(strands) == preview_strands and (strands.counts >= 2).all()
    roots = strands.roots.astype(np.float64)
    squared, _, _ = igl.point_mesh_squared_distance(roots, head.scalp.vertices, head.scalp.faces)
    assert np.sqrt(squared).max() <= 0.001
    distance = head.signed_distance(strands.points.astype(np.float64), bound=0.01)
    assert np.nanmin(distance) > -1e-4


def test_formats_agree(preview_run):
    data = read_data(preview_run / "hair.data")
    hair = read_hair(preview_run / "hair.hair")
    assert np.array_equal(data.points, hair.points) and np.array_equal(data.offsets, hair.offsets)


def test_obj_and_usd_ascii_on_request(small_sample, tmp_path):
    out = tmp_path / "out"
    assert main(["reconstruct", str(small_sample / "cameras.json"), "-o", str(out), "--preset",
                 "preview", "--strands", "300", "--shape", "visual-hull", "--texture", "blend",
                 "--obj", "--usd-ascii", "--quiet"]) == 0
    assert (out / "hair.usda").is_file() and not (out / "hair.usdc").exists()
    assert (out / "hair.usda").read_text(encoding="utf-8").startswith("#usda")
    data = read_data(out / "hair.data")
    obj_records = [line for line in (out / "hair.obj").read_text().splitlines() if line.startswith("l ")]
    # Each segment an `l a b` pair: Blender 3.4's importer keeps only the ends of longer records.
    assert len(obj_records) == data.n_points - len(data)
    assert all(len(line.split()) == 3 for line in obj_records)


def test_the_strands_carry_the_photos_hair_colour(preview_run):
    from hairstudio.io.images import read_image
    from hairstudio.io.strand_formats import read_ply_colors
    from hairstudio.resources import HAIR_COLOUR

    colors = read_ply_colors(preview_run / "hair.ply")
    assert colors is not None and len(colors) == read_data(preview_run / "hair.data").n_points
    median = np.median(colors, axis=0)
    # The sample's hair was rendered in HAIR_COLOUR; its photos show it lit.
    assert np.abs(median - HAIR_COLOUR).max() < 20, median
    report = json.loads((preview_run / "report.json").read_text())
    assert report["hair_color"] == [int(c) for c in median]
    flags = int.from_bytes((preview_run / "hair.hair").read_bytes()[12:16], "little")
    assert flags & 16, "hair.hair carries the colours"
    sheet = read_image(preview_run / "compare.png")
    assert sheet.shape[0] >= 4 * 400 and sheet.shape[1] >= 3 * 400


def test_render_pictures_of_a_result(preview_run, tmp_path, capsys):
    assert main(["render", str(preview_run), "-o", str(tmp_path / "four.png"), "--size", "64"]) == 0
    from hairstudio.io.images import read_image

    four = read_image(tmp_path / "four.png")
    assert four.shape == (64, 256, 3)
    assert main(["render", str(preview_run), "--turntable", "--frames", "3", "--size", "48",
                 "-o", str(tmp_path / "turn.gif")]) == 0
    from PIL import Image

    with Image.open(tmp_path / "turn.gif") as gif:
        assert gif.n_frames == 3 and gif.size == (48, 48)
    capsys.readouterr()
    assert main(["render", str(preview_run), "-o", str(tmp_path / "turn.gif")]) == 2
    assert main(["render", str(tmp_path), "-o", str(tmp_path / "x.png")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and "turntable" in errors[0] and "hair.data" in errors[1]
    assert not list(tmp_path.glob("*.partial*"))


def test_same_seed_same_output_other_seed_other_output(small_sample, tmp_path):
    """Same seed, same bytes: here (2 threads) and in another process with 1 thread (OpenMP
    and numba), whose parallel loops must not make the result depend on scheduling."""
    import os
    import subprocess
    import sys

    args = ["reconstruct", str(small_sample / "cameras.json"), "--preset", "preview",
            "--strands", "400", "--shape", "visual-hull", "--quiet"]
    outputs = {}
    for run, seed in (("first", "3"), ("other", "4")):
        assert main(args + ["-o", str(tmp_path / run), "--seed", seed]) == 0
        outputs[run] = (tmp_path / run / "hair.data").read_bytes()
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "hairstudio.cli", *args, "-o", str(tmp_path / "again"),
                    "--seed", "3"], env=env, check=True, timeout=900)
    outputs["again"] = (tmp_path / "again" / "hair.data").read_bytes()
    for name in ("shape.ply", "texture.png"):
        assert (tmp_path / "first" / name).read_bytes() == (tmp_path / "again" / name).read_bytes(), name
    assert outputs["first"] == outputs["again"]
    assert outputs["first"] != outputs["other"]
    first = json.loads((tmp_path / "first" / "report.json").read_text())
    again = json.loads((tmp_path / "again" / "report.json").read_text())
    assert first["views"] == again["views"] and first["retrieved_model"] == "visual-hull"


def test_export_head(tmp_path, capsys):
    assert main(["export-head", str(tmp_path)]) == 0
    from hairstudio.io.mesh_files import read_mesh

    head, scalp = read_mesh(tmp_path / "head.obj"), read_mesh(tmp_path / "scalp.obj")
    assert head.is_watertight() and 0 < scalp.n_faces < head.n_faces
    body = read_mesh(tmp_path / "body.obj")
    assert body.is_watertight() and body.vertices[:, 1].min() < -0.4
    assert "body.obj" in capsys.readouterr().out


# --- bad input: one line naming the file, exit status 2, nothing that looks complete ------

def copy_sample(source, target):
    import shutil

    shutil.copytree(source, target)
    return target / "cameras.json"


def run_bad(args, capsys):
    status = main(args)
    captured = capsys.readouterr()
    return status, captured.err.strip()


@pytest.mark.parametrize("breakage, expected", [
    (lambda d: (d / "left.png").unlink(), "left.png"),
    (lambda d: (d / "back_mask.png").write_bytes(b"garbage"), "back_mask.png"),
    (lambda d: (d / "cameras.json").write_text("{"), "cameras.json"),
])
def test_bad_input_exits_2_with_one_line(small_sample, tmp_path, capsys, breakage, expected):
    cameras = copy_sample(small_sample, tmp_path / "case")
    breakage(tmp_path / "case")
    out = tmp_path / "out"
    status, err = run_bad(["reconstruct", str(cameras), "-o", str(out), "--preset", "preview",
                           "--quiet"], capsys)
    assert status == 2
    assert len(err.splitlines()) == 1 and expected in err and "Traceback" not in err
    assert not (out / "report.json").exists() and not (out / "hair.data").exists()


def test_wrong_size_empty_mask_and_invalid_camera(small_sample, tmp_path, capsys):
    from hairstudio.io.images import write_png

    cameras = copy_sample(small_sample, tmp_path / "size")
    write_png(tmp_path / "size" / "front.png", np.zeros((10, 10, 3), np.uint8))
    status, err = run_bad(["reconstruct", str(cameras), "-o", str(tmp_path / "o1")], capsys)
    assert status == 2 and "front.png" in err and "10x10" in err

    cameras = copy_sample(small_sample, tmp_path / "empty")
    write_png(tmp_path / "empty" / "right_mask.png", np.zeros((400, 400), bool))
    status, err = run_bad(["reconstruct", str(cameras), "-o", str(tmp_path / "o2")], capsys)
    assert status == 2 and "right_mask.png" in err and "empty" in err

    cameras = copy_sample(small_sample, tmp_path / "camera")
    document = json.loads(cameras.read_text())
    document["views"][2]["direction"] = [0.0, 1.0, 0.0]
    cameras.write_text(json.dumps(document))
    status, err = run_bad(["reconstruct", str(cameras), "-o", str(tmp_path / "o3")], capsys)
    assert status == 2 and "cameras.json" in err and "direction" in err


def test_bad_strand_count(small_sample, tmp_path, capsys):
    status, err = run_bad(["reconstruct", str(small_sample / "cameras.json"), "-o",
                           str(tmp_path / "o"), "--strands", "0"], capsys)
    assert status == 2 and "--strands" in err


def test_failure_while_writing_leaves_no_complete_looking_output(small_sample, tmp_path, monkeypatch):
    import hairstudio.reconstruction as reconstruction

    def broken_writer(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(reconstruction, "write_hair_usd", broken_writer)
    out = tmp_path / "out"
    with pytest.raises(OSError):
        reconstruction.reconstruct(small_sample / "cameras.json", out, preset="preview", strands=200)
    assert list(out.iterdir()) == []


def test_a_users_head_and_scalp_are_read(tmp_path):
    from hairstudio.reconstruction import load_inputs
    from hairstudio.resources import sample_dir

    assert main(["export-head", str(tmp_path)]) == 0
    _, head = load_inputs(sample_dir() / "cameras.json", tmp_path / "head.obj", tmp_path / "scalp.obj")
    reference = HeadModel.reference()
    assert head.mesh.n_faces == reference.mesh.n_faces
    assert np.allclose(head.scalp.face_areas().sum(), reference.scalp.face_areas().sum(), rtol=1e-4)


def test_a_users_body_is_read_and_a_bad_one_is_a_clear_error(tmp_path, capsys):
    from hairstudio.reconstruction import load_inputs
    from hairstudio.resources import sample_dir

    assert main(["export-head", str(tmp_path)]) == 0
    _, head = load_inputs(sample_dir() / "cameras.json", body_path=tmp_path / "body.obj")
    assert head.body.n_faces == HeadModel.reference().body.n_faces
    _, head = load_inputs(sample_dir() / "cameras.json", tmp_path / "head.obj", tmp_path / "scalp.obj")
    assert head.body is None  # a user's head has the body it is given
    _, head = load_inputs(sample_dir() / "cameras.json", body_path="none")
    assert head.body is None and head.name == "reference"
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    for name, expected in (("nobody.obj", "nobody.obj"), ("broken.obj", "body mesh is not closed")):
        status, err = run_bad(["reconstruct", str(sample_dir() / "cameras.json"), "-o",
                               str(tmp_path / "o"), "--body", str(tmp_path / name)], capsys)
        assert status == 2 and expected in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "o").exists()


def test_a_missing_user_head_is_a_clear_error(tmp_path, capsys):
    from hairstudio.resources import sample_dir

    status, err = run_bad(["reconstruct", str(sample_dir() / "cameras.json"), "-o", str(tmp_path / "o"),
                           "--head", str(tmp_path / "nohead.obj")], capsys)
    assert status == 2 and "nohead.obj" in err



def test_refine_cameras_turns_a_wrong_view_back(small_sample, tmp_path):
    """``--refine-cameras`` on the small sample with its left camera turned by 20 degrees:
    the reconstruction fits the left mask better than without the flag."""
    from hairstudio.eval.masks import strand_mask_ious
    from hairstudio.io.cameras_file import read_cameras
    from hairstudio.stages.inputs.camera_fit import turned_camera

    document = json.loads((small_sample / "cameras.json").read_text())
    capture, head = read_cameras(small_sample / "cameras.json"), HeadModel.reference()
    wrong = turned_camera(capture.cameras["left"], np.radians(20.0), 0.0, head.centre)
    for entry in document["views"]:
        entry["image"] = str(small_sample / entry["image"])
        entry["mask"] = str(small_sample / entry["mask"])
        if entry["name"] == "left":
            entry["P"], entry["direction"] = wrong.P.tolist(), wrong.direction.tolist()
    cameras_json = tmp_path / "cameras.json"
    cameras_json.write_text(json.dumps(document))
    ious = {}
    for flag in ([], ["--refine-cameras"]):
        out = tmp_path / ("refined" if flag else "plain")
        assert main(["reconstruct", str(cameras_json), "-o", str(out), "--preset", "preview",
                     "--strands", "800", "--quiet", *flag]) == 0
        report = json.loads((out / "report.json").read_text())
        assert report["options"]["refine_cameras"] is bool(flag)
        # Through the true cameras: the strands grown for the wrong left camera miss.
        ious[bool(flag)] = np.mean(list(strand_mask_ious(
            read_data(out / "hair.data"), {v.name: v.hair_mask for v in capture.views},
            capture.cameras, head.occluder).values()))
    assert ious[True] > ious[False] + 0.005  # measured: 0.920 -> 0.932
