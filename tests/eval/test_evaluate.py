"""``hairstudio evaluate`` on small hand-made results (300 strands, 200x200 views)."""

import json

import numpy as np
import pytest

from hairstudio.cli import main
from hairstudio.core.camera import STANDARD_VIEWS, Camera
from hairstudio.core.strands import Strands
from hairstudio.database.procedural import HairStyle, grow_style
from hairstudio.eval.evaluate import evaluate
from hairstudio.eval.strand_metrics import resample_strands
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import camera_entry, write_cameras
from hairstudio.io.images import write_png
from hairstudio.io.strand_formats import write_data

SIZE = 200


@pytest.fixture(scope="module")
def truth():
    return grow_style(HeadModel.reference(), HairStyle(length=0.1), strand_count=300, seed=1)


@pytest.fixture(scope="module")
def cameras_json(tmp_path_factory):
    folder = tmp_path_factory.mktemp("capture")
    entries = []
    for name in STANDARD_VIEWS:
        camera = Camera.standard(name, 500.0, (0, -0.03, 0), SIZE, SIZE)
        write_png(folder / f"{name}.png", np.zeros((SIZE, SIZE, 3), np.uint8))
        entries.append(camera_entry(camera, f"{name}.png"))
    path = folder / "cameras.json"
    write_cameras(path, entries)
    return path


def result_folder(parent, strands, cameras_json=None):
    """A folder like ``reconstruct``'s: hair.data and, when given, a report naming the cameras."""
    folder = parent / "result"
    folder.mkdir()
    write_data(folder / "hair.data", strands)
    if cameras_json is not None:
        (folder / "report.json").write_text(json.dumps({"cameras_file": str(cameras_json)}))
    return folder


def truth_file(parent, strands):
    path = parent / "truth.data"
    write_data(path, strands)
    return path


def f1_scores(report, key="f1"):
    return [row[key] for row in report["strands"]["thresholds"]]


def test_identical_strands_score_perfectly(tmp_path, truth, cameras_json):
    folder = result_folder(tmp_path, truth, cameras_json)
    report = evaluate(folder, truth_file(tmp_path, truth))   # cameras from report.json
    assert [view["kind"] for view in report["views"].values()] == ["input"] * 4 + ["held-out"] * 4
    for view in report["views"].values():
        assert view["iou"] == 1.0
        assert view["orientation_error_deg"] == pytest.approx(0.0, abs=1e-6)
        assert view["orientation_pixels"] > 100
    assert f1_scores(report) == [1.0] * 4
    assert f1_scores(report, "directed_f1") == [1.0] * 4
    assert report["inside_head_fraction"] < 0.01
    assert report["roots_off_scalp_fraction"] == 0.0
    written = json.loads((folder / "evaluation.json").read_text())
    assert written == json.loads(json.dumps(report))
    assert not list(folder.glob("*.partial"))


def test_reversed_truth_fails_only_the_directed_scores(tmp_path, truth, cameras_json):
    reversed_truth = Strands.from_list([strand[::-1] for strand in truth])
    report = evaluate(result_folder(tmp_path, truth), truth_file(tmp_path, reversed_truth),
                      cameras_json)
    assert min(f1_scores(report)) > 0.99
    assert max(f1_scores(report, "directed_f1")) < 0.05


def test_shifted_truth_scores_by_distance(tmp_path, truth, cameras_json):
    shifted = Strands(truth.points + np.float32([0.005, 0, 0]), truth.offsets)
    report = evaluate(result_folder(tmp_path, truth), truth_file(tmp_path, shifted), cameras_json)
    scores = f1_scores(report)
    assert scores[0] < 0.5      # 2 mm
    assert scores[-1] > 0.95    # 10 mm
    assert min(view["iou"] for view in report["views"].values()) < 1.0


def test_points_inside_the_head_are_counted(tmp_path, truth, cameras_json):
    head = HeadModel.reference()
    sunk = [strand if i % 10 else (head.centre + 0.5 * (strand - head.centre)).astype(np.float32)
            for i, strand in enumerate(truth)]
    result = Strands.from_list(sunk)
    report = evaluate(result_folder(tmp_path, result), truth_file(tmp_path, truth), cameras_json)
    expected = sum(len(strand) for strand in sunk[::10]) / result.n_points
    assert report["inside_head_fraction"] == pytest.approx(expected, abs=0.01)
    assert report["roots_off_scalp_fraction"] == pytest.approx(0.1, abs=0.01)


def test_resampling_spacing_and_tangents():
    strand = np.array([[0, 0, 0], [0.005, 0, 0], [0.005, 0.005, 0]], np.float32)
    samples = resample_strands(Strands.from_list([strand, strand[:1], strand + 1]))
    assert len(samples) == 2 * 6   # 0, 2, ..., 10 mm on each 10 mm strand; none on the lone vertex
    steps = np.linalg.norm(np.diff(samples.points[:6], axis=0), axis=1)
    assert steps[0] == pytest.approx(0.002) and steps[-1] == pytest.approx(0.002)
    np.testing.assert_allclose(samples.tangents[0], [1, 0, 0])
    np.testing.assert_allclose(samples.tangents[5], [0, 1, 0])


def test_command_prints_the_table_and_writes_the_file(tmp_path, truth, cameras_json, capsys):
    folder = result_folder(tmp_path, truth)
    status = main(["evaluate", str(folder), "--truth", str(truth_file(tmp_path, truth)),
                   "--cameras", str(cameras_json)])
    out = capsys.readouterr().out
    assert status == 0
    assert "front_left" in out and "held-out" in out and "10 mm, 45°" in out
    assert (folder / "evaluation.json").is_file()


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    return err


def test_missing_result(tmp_path, truth, cameras_json, capsys):
    missing = tmp_path / "nothing"
    status = main(["evaluate", str(missing), "--truth", str(truth_file(tmp_path, truth)),
                   "--cameras", str(cameras_json)])
    assert status == 2
    assert str(missing) in error_line(capsys)


def test_missing_truth(tmp_path, truth, cameras_json, capsys):
    folder = result_folder(tmp_path, truth)
    missing = tmp_path / "no-truth.data"
    status = main(["evaluate", str(folder), "--truth", str(missing),
                   "--cameras", str(cameras_json)])
    assert status == 2
    assert str(missing) in error_line(capsys)


def test_missing_cameras(tmp_path, truth, capsys):
    folder = result_folder(tmp_path, truth)   # no report.json and no --cameras
    status = main(["evaluate", str(folder), "--truth", str(truth_file(tmp_path, truth))])
    assert status == 2
    line = error_line(capsys)
    assert "report.json" in line and "--cameras" in line
    missing = tmp_path / "gone" / "cameras.json"
    status = main(["evaluate", str(folder), "--truth", str(truth_file(tmp_path, truth)),
                   "--cameras", str(missing)])
    assert status == 2
    assert str(missing) in error_line(capsys)
