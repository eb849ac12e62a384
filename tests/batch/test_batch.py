"""``hairstudio batch`` on dask.distributed: 6 subjects, one broken, a worker killed mid-run,
then a resumed run that redoes nothing."""

import csv
import json
import os
import shutil
import signal
import threading
import time

import pytest

from hairstudio.batch.run import DASK_CONFIG, local_cluster, run_batch
from hairstudio.batch.subjects import Subject, find_subjects, input_hash
from hairstudio.batch.tasks import STAMP_NAME
from hairstudio.cli import main
from hairstudio.core.errors import InputError

# Small and quick: the 400 px sample, its visual hull, the blended texture, 200 strands.
OPTIONS = {"strands": 200, "shape": "visual-hull", "texture": "blend"}


@pytest.fixture(scope="module")
def subjects(small_sample, tmp_path_factory):
    """A manifest of six subjects: five variants of the small sample (their seeds differ)
    and one whose cameras.json names a photo that is not there."""
    folder = tmp_path_factory.mktemp("subjects")
    broken = folder / "broken"
    shutil.copytree(small_sample, broken)
    (broken / "left.png").unlink()
    rows = [f"s{i},{small_sample / 'cameras.json'},{i}" for i in range(1, 6)]
    rows.insert(2, f"broken,{broken / 'cameras.json'},0")
    manifest = folder / "subjects.csv"
    manifest.write_text("subject,cameras,seed\n" + "\n".join(rows) + "\n")
    return manifest


def kill_a_busy_worker(cluster, client, killed: list, delay: float = 2.0) -> None:
    """Wait until a worker runs one of the good subjects, let it work ``delay`` s, then SIGKILL it.

    Only a worker whose one task is still the same subject after ``delay`` is killed, and
    never one running the broken subject (it fails within a second, and then its row says
    "failed", rightly): the subject recorded is the one the killed worker was running.
    """
    def running():
        return {address: keys[0] for address, keys in client.processing().items()
                if len(keys) == 1 and "broken" not in keys[0]}

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        first = running()
        if first:
            time.sleep(delay)
            still = {address: key for address, key in running().items() if first.get(address) == key}
            for nanny in cluster.workers.values():
                address = getattr(nanny, "worker_address", None)
                if address in still and nanny.process is not None and nanny.process.pid:
                    killed.append((still[address], nanny.process.pid))
                    os.kill(nanny.process.pid, signal.SIGKILL)
                    return
        time.sleep(0.2)


def test_batch_with_a_broken_subject_and_a_killed_worker_then_resume(subjects, tmp_path):
    import dask
    from distributed import Client

    out = tmp_path / "out"
    killed = []
    with dask.config.set(DASK_CONFIG), local_cluster(2) as cluster, Client(cluster) as client:
        killer = threading.Thread(target=kill_a_busy_worker, args=(cluster, client, killed))
        killer.start()
        document = run_batch(subjects, out, preset="preview", scheduler=cluster.scheduler_address,
                             options=OPTIONS, progress=False)
        killer.join()
    assert killed, "no worker was killed"
    rows = {row["subject"]: row for row in document["subjects"]}
    assert [row["subject"] for row in document["subjects"]] == ["s1", "s2", "broken", "s3", "s4", "s5"]
    assert document["counts"] == {"done": 5, "failed": 1, "skipped": 0}
    assert "left.png" in rows["broken"]["error"] and "\n" not in rows["broken"]["error"]
    for name in ("s1", "s2", "s3", "s4", "s5"):
        assert rows[name]["status"] == "done" and rows[name]["seconds"] > 0
        assert 0.3 < rows[name]["iou"] <= 1
        for file in ("hair.usdc", "hair.data", "report.json", STAMP_NAME):
            assert (out / name / file).is_file(), (name, file)
    # The killed worker's subject was run again by another worker and finished.
    killed_subject = killed[0][0].split("-")[1]
    assert rows[killed_subject]["status"] == "done" and rows[killed_subject]["worker"] != killed[0][1]
    assert not (out / "broken").exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    with open(out / "batch.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert [r["status"] for r in table] == ["done", "done", "failed", "done", "done", "done"]
    assert json.loads((out / "batch.json").read_text())["counts"] == document["counts"]

    # Resume: the same arguments redo nothing that is done (the broken one is tried again).
    reports = {name: (out / name / "report.json").read_bytes() for name in rows if name != "broken"}
    again = run_batch(subjects, out, preset="preview", workers=1, options=OPTIONS, progress=False)
    assert again["counts"] == {"done": 0, "failed": 1, "skipped": 5}
    assert {name: (out / name / "report.json").read_bytes() for name in reports} == reports
    assert [r["iou"] for r in again["subjects"] if r["status"] == "skipped"] == \
        [rows[n]["iou"] for n in ("s1", "s2", "s3", "s4", "s5")]


def test_subjects_from_a_folder_of_projects_and_their_hash(small_sample, tmp_path):
    for name in ("b", "a"):
        shutil.copytree(small_sample, tmp_path / "projects" / name)
    (tmp_path / "projects" / ".hidden").mkdir()
    found = find_subjects(tmp_path / "projects")
    assert [s.name for s in found] == ["a", "b"]
    first = input_hash(found[0], "preview", {})
    assert first == input_hash(found[1], "preview", {})  # same files, another folder
    assert first != input_hash(found[0], "full", {}) != input_hash(found[0], "preview", {"seed": 1})
    (tmp_path / "projects" / "a" / "front.png").write_bytes(b"changed")
    assert input_hash(found[0], "preview", {}) != first


@pytest.mark.parametrize("text, problem", [
    ("subject,cameras\n../up,x.json\n", "not a plain folder name"),
    ("subject,cameras\na,x.json\na,y.json\n", "repeat: a"),
    ("subject,cameras,seed\na,x.json,many\n", "seed 'many' is not a int"),
    ("subject,cameras\n", "no subjects"),
])
def test_bad_manifests_are_one_line_errors(tmp_path, text, problem):
    manifest = tmp_path / "m.csv"
    manifest.write_text(text)
    with pytest.raises(InputError, match=problem):
        find_subjects(manifest)


def test_json_manifest_options(tmp_path):
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([{"subject": "x", "cameras": "x/cameras.json", "strands": "300"}]))
    assert find_subjects(manifest) == [Subject("x", str((tmp_path / "x" / "cameras.json").resolve()),
                                               {"strands": 300})]


def test_cli_missing_subjects_exit_2(tmp_path, capsys):
    assert main(["batch", str(tmp_path / "none"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none" in err


def test_a_subject_of_photos_alone_is_made_a_project_in_its_task(small_sample, tmp_path):
    """A folder of photos without cameras.json: its task runs `new`, then reconstructs."""
    from hairstudio.batch.tasks import PROJECT_FOLDER, reconstruct_subject

    subjects = tmp_path / "subjects"
    shutil.copytree(small_sample, subjects / "project")
    photos = subjects / "photos-only"
    photos.mkdir()
    for view in ("front", "back", "left", "right"):
        shutil.copy(small_sample / f"{view}.png", photos / f"anna_{view}.png")
    found = {s.name: s for s in find_subjects(subjects)}
    assert found["project"].photos == ()
    subject = found["photos-only"]
    assert [os.path.basename(p) for p in subject.photos] == [
        "anna_back.png", "anna_front.png", "anna_left.png", "anna_right.png"]
    digest = input_hash(subject, "preview", OPTIONS)
    assert digest != input_hash(found["project"], "preview", OPTIONS)

    out = tmp_path / "out"
    out.mkdir()
    row = reconstruct_subject(subject.name, subject.cameras, str(out), "preview", OPTIONS, digest,
                              subject.photos)
    assert row["status"] == "done", row["error"]
    result = out / "photos-only"
    project = result / PROJECT_FOLDER
    assert {"cameras.json", "strokes.json", "front.png", "front_mask.png", "left_mask.png"} <= {
        p.name for p in project.iterdir()}
    report = json.loads((result / "report.json").read_text())
    assert report["cameras_file"] == str(project / "cameras.json")
    assert set(report["views"]) == {"front", "back", "left", "right"}
    assert 0.3 < row["iou"] <= 1
    stamp = json.loads((result / STAMP_NAME).read_text())
    assert stamp["input_hash"] == digest and len(stamp["photos"]) == 4
    assert (result / "hair.usdc").is_file() and not list(out.glob(".*"))

    # The photos changed: another hash, so a rerun would redo the subject.
    (photos / "anna_left.png").write_bytes((photos / "anna_right.png").read_bytes())
    assert input_hash(find_subjects(subjects)[1], "preview", OPTIONS) != digest


def test_manifest_rows_of_photos(small_sample, tmp_path):
    photos = tmp_path / "p"
    photos.mkdir()
    shutil.copy(small_sample / "front.png", photos / "front.png")
    (tmp_path / "empty").mkdir()
    manifest = tmp_path / "m.csv"
    manifest.write_text("subject,cameras,photos\nx,,p\n")
    (subject,) = find_subjects(manifest)
    assert subject.photos == (str((photos / "front.png").resolve()),)
    manifest.write_text("subject,cameras,photos\nx,,empty\n")
    with pytest.raises(InputError, match="holds no photos"):
        find_subjects(manifest)
