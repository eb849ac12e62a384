"""Files that parse but are wrong: unknown keys and wrong types refused with the file and the
key named; full masks refused like empty ones; implausible content warned about."""

import json
import zipfile

import numpy as np
import pytest

from hairstudio.core.errors import InputError, InputWarning
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.images import write_png
from hairstudio.io.masks import check_hair_mask, check_mask_areas
from hairstudio.io.project_file import read_project, write_project
from hairstudio.io.strokes_file import parse_strokes, read_strokes
from test_cameras_file import edit, make_case


def strokes_document(**top):
    document = {"format": "hairstudio-strokes", "version": 1, "views": {}}
    document.update(top)
    return document


def test_strokes_without_views_or_with_a_misspelt_key_are_refused(tmp_path):
    path = tmp_path / "strokes.json"
    document = strokes_document()
    del document["views"]
    path.write_text(json.dumps(document))
    with pytest.raises(InputError, match=r"strokes.json: views: missing"):
        read_strokes(path)
    document["veiws"] = {"front": {"hair": [[[1, 2]]]}}
    path.write_text(json.dumps(document))
    with pytest.raises(InputError, match=r"strokes.json: veiws: unknown key"):
        read_strokes(path)
    assert parse_strokes(strokes_document()).views == {}  # {} is "no strokes", said so


def test_strokes_outside_the_image_are_clipped_with_a_warning(tmp_path):
    path = tmp_path / "strokes.json"
    path.write_text(json.dumps(strokes_document(views={
        "front": {"not_hair": [[[-5, 10], [50, 10], [130, 10]]], "hair": [[[3, 4]]]}})))
    with pytest.warns(InputWarning, match=r"strokes.json: views.front.not_hair: 1 stroke\(s\) run "
                                          r"outside the 100x80 image"):
        strokes = read_strokes(path, ["front"], {"front": (100, 80)})
    assert strokes.views["front"]["not_hair"][0] == ((0.0, 10.0), (50.0, 10.0), (99.0, 10.0))
    assert strokes.views["front"]["hair"][0] == ((3.0, 4.0),)


@pytest.mark.parametrize("value", [10**400, True, "1", None, [1, 2]])
def test_a_stroke_point_of_the_wrong_type_is_refused(value):
    with pytest.raises(InputError, match=r"views.front.hair\[0\]\[0\]: expected \[u, v\]"):
        parse_strokes(strokes_document(views={"front": {"hair": [[[value, 1]]]}}))


def test_cameras_json_refuses_unknown_keys_at_the_top_and_in_a_view(tmp_path):
    path = make_case(tmp_path)
    edit(path, lambda d: d.update(veiws=[]))
    with pytest.raises(InputError, match=r"cameras.json: veiws: unknown key"):
        read_cameras(path)
    path = make_case(tmp_path)
    edit(path, lambda d: d["views"][1].update(masks="left_mask.png"))
    with pytest.raises(InputError, match=r"cameras.json: views\[1\].masks: unknown key"):
        read_cameras(path)
    path = make_case(tmp_path)
    edit(path, lambda d: d["views"][0].update(P=[[10**400, 0, 0, 0], [0, 1, 0, 0]]))
    with pytest.raises(InputError, match=r"views\[0\] \(front\).P"):
        read_cameras(path)


def test_a_full_mask_is_refused_like_an_empty_one(tmp_path):
    path = make_case(tmp_path)
    write_png(tmp_path / "left_mask.png", np.ones((32, 32), bool))
    with pytest.raises(InputError, match=r"left_mask.png: the hair mask covers 100.0 % of the photo"):
        read_cameras(path)
    nearly = np.ones((32, 32), bool)
    nearly[0, :10] = False
    with pytest.raises(InputError, match="not a hair mask"):
        check_hair_mask("m.png", nearly)
    with pytest.raises(InputError, match="empty"):
        check_hair_mask("m.png", np.zeros((32, 32), bool))


def test_a_mask_touching_every_border_gets_a_warning(tmp_path):
    mask = np.zeros((32, 32), bool)
    mask[:, 10:20] = True
    mask[10:20, :] = True
    with pytest.warns(InputWarning, match=r"m.png: the hair mask touches all four borders"):
        check_hair_mask("m.png", mask)


def test_a_view_with_a_far_smaller_mask_gets_a_warning(tmp_path):
    big = np.zeros((100, 100), bool)
    big[10:60, 20:80] = True
    small = np.zeros((100, 100), bool)
    small[10:15, 20:30] = True
    with pytest.warns(InputWarning, match=r"b.png: the back mask covers 0.5 % of its photo"):
        check_mask_areas({"front": big, "back": small, "left": big}, {"front": "f.png", "back": "b.png"})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        check_mask_areas({"front": big, "back": big[::-1]}, {})  # alike: nothing to say


def test_the_bundled_sample_loads_without_a_warning():
    import warnings

    from hairstudio.resources import sample_cameras

    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        read_cameras(sample_cameras())


def _project(tmp_path, change):
    folder = tmp_path / "capture"
    folder.mkdir()
    path = make_case(folder)
    target = tmp_path / "p.hairstudio"
    write_project(target, read_cameras(path), "preview", {})
    with zipfile.ZipFile(target) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    document = json.loads(members["project.json"])
    change(document)
    members["project.json"] = json.dumps(document).encode()
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return target


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(parms={}), r"project.json.parms: unknown key"),
    (lambda d: d.update(params=[]), r"project.json.params: expected an object"),
    (lambda d: d.update(params={"grow": 3}), r"project.json.params: expected an object"),
    (lambda d: d.update(preset=7), r"project.json.preset: expected a preset name"),
    (lambda d: d.update(selected=[1]), r"project.json.selected"),
    (lambda d: d.update(extras="x"), r"project.json.extras"),
])
def test_a_project_with_a_wrong_key_or_type_is_refused(tmp_path, change, message):
    with pytest.raises(InputError, match=r"p.hairstudio: " + message):
        read_project(_project(tmp_path, change))


@pytest.mark.parametrize("params, message", [
    ({"grow": {"strand_count": "many"}}, r"params.grow.strand_count: expected int, not 'many'"),
    ({"grow": {"strand_count": 2.5}}, r"params.grow.strand_count: expected int"),
    ({"remesh": {"edge_length": None}}, r"params.remesh.edge_length: expected a finite number"),
    ({"remesh": {"edge_length": float("nan")}}, r"params.remesh.edge_length: expected a finite"),
    ({"segment": {"strokes": 3}}, r"params.segment.strokes: expected tuple"),
    ({"cameras": {"adjustments": [{"__type__": ["x"], "fields": {}}]}},
     r"params.cameras.adjustments: unknown parameter type"),
    ({"cameras": {"adjustments": [{"__type__": "hairstudio.stages.inputs.cameras:CameraAdjustment",
                                   "fields": {"view": "front", "shift_u": "left"}}]}},
     r"params.cameras.adjustments.shift_u: expected a finite number"),
])
def test_a_project_parameter_of_the_wrong_type_names_the_file_and_field(tmp_path, params, message):
    from hairstudio.gui.project import project_params

    path = _project(tmp_path, lambda d: d.update(params=params))
    with pytest.raises(InputError, match=r"p.hairstudio: project.json." + message):
        project_params(read_project(path), path)


def test_a_project_written_by_this_version_decodes(tmp_path):
    from hairstudio.gui.project import project_params
    from hairstudio.stages.graph import preset_params

    path = make_case(tmp_path)
    target = tmp_path / "p.hairstudio"
    params = preset_params("preview")
    write_project(target, read_cameras(path), "preview", params)
    decoded, dropped = project_params(read_project(target), target)
    assert decoded == params and dropped == []
