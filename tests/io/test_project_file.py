"""Project files: everything of a session in one zip, read back the same."""

import json
import zipfile

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.stage import cache_key
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.project_file import (dataclass_types, decode_params, encode_params,
                                        read_project, write_project)
from hairstudio.io.strokes_file import parse_strokes
from hairstudio.stages.inputs.cameras import CameraAdjustment, CamerasParams
from hairstudio.stages.inputs.segment import SegmentParams

STROKES = (("front", "hair", ((10.0, 20.5), (12.0, 22.0))), ("back", "not_hair", ((1.0, 2.0),)))
ADJUSTMENTS = (CameraAdjustment("left", shift_u=3.5, scale=1.02, rotation_degrees=-1.5),)


@pytest.fixture(scope="module")
def capture(small_sample):
    return read_cameras(small_sample / "cameras.json")


def test_params_survive_json(capture):
    types = dataclass_types([CamerasParams, SegmentParams])
    for params in (CamerasParams(ADJUSTMENTS), SegmentParams(STROKES, stroke_width=5)):
        data = json.loads(json.dumps(encode_params(params)))
        back, dropped = decode_params(type(params), data, types)
        assert back == params and not dropped
        assert cache_key("x", 1, back, {}) == cache_key("x", 1, params, {})


def test_old_and_new_fields(capture):
    types = dataclass_types([SegmentParams])
    back, dropped = decode_params(SegmentParams, {"stroke_width": 3, "gone": 1}, types)
    assert back == SegmentParams(stroke_width=3) and dropped == ["gone"]
    with pytest.raises(InputError, match="unknown parameter type"):
        decode_params(CamerasParams, {"adjustments": [{"__type__": "os:system", "fields": {}}]}, types)


def test_params_written_before_the_stages_moved_still_open():
    # Projects written before stages/ was grouped by section name the old modules.
    types = dataclass_types([CamerasParams])
    data = json.loads(json.dumps(encode_params(CamerasParams(ADJUSTMENTS))))
    assert data["adjustments"][0]["__type__"] == "hairstudio.stages.inputs.cameras:CameraAdjustment"
    data["adjustments"][0]["__type__"] = "hairstudio.stages.cameras:CameraAdjustment"
    back, dropped = decode_params(CamerasParams, data, types)
    assert back == CamerasParams(ADJUSTMENTS) and not dropped


def test_a_project_holds_photos_cameras_strokes_and_params(tmp_path, capture):
    path = tmp_path / "p.hairstudio"
    params = {"segment": SegmentParams(STROKES), "cameras": CamerasParams(ADJUSTMENTS)}
    write_project(path, capture, "preview", params, "cameras", STROKES, (("front", ((1, 2), (3, 4))),))
    assert not (tmp_path / "p.hairstudio.partial").exists()
    project = read_project(path, tmp_path / "unpacked")
    assert project.preset == "preview" and project.selected == "cameras"
    assert project.capture.names == capture.names
    for before, after in zip(capture.views, project.capture.views):
        assert np.array_equal(before.image, after.image)
        assert np.array_equal(before.hair_mask, after.hair_mask)
        assert np.array_equal(before.camera.P, after.camera.P)
    types = dataclass_types([CamerasParams, SegmentParams])
    assert decode_params(CamerasParams, project.params["cameras"], types)[0] == params["cameras"]
    with zipfile.ZipFile(path) as archive:
        strokes = parse_strokes(json.loads(archive.read("strokes.json")))
    assert strokes.segment_strokes() == STROKES
    assert strokes.direction_strokes() == (("front", ((1.0, 2.0), (3.0, 4.0))),)


def test_not_a_project(tmp_path):
    path = tmp_path / "x.hairstudio"
    path.write_bytes(b"hello")
    with pytest.raises(InputError, match="not a hairstudio project"):
        read_project(path)
    with pytest.raises(InputError, match="not found"):
        read_project(tmp_path / "missing.hairstudio")
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("project.json", json.dumps({"format": "other"}))
        archive.writestr("cameras.json", "{}")
    with pytest.raises(InputError, match="format"):
        read_project(path)


def test_members_stay_in_their_folder(tmp_path, capture):
    path = tmp_path / "p.hairstudio"
    write_project(path, capture, "preview", {})
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("../evil.png", b"x")
    read_project(path, tmp_path / "unpacked")
    assert not (tmp_path / "evil.png").exists()
