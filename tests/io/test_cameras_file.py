import json

import numpy as np
import pytest

from hairstudio.core.camera import Camera
from hairstudio.core.errors import InputError
from hairstudio.io.cameras_file import camera_entry, read_cameras, write_cameras
from hairstudio.io.images import write_png


def make_case(folder, views=("front", "left"), size=32, with_masks=True):
    entries = []
    for name in views:
        camera = Camera.standard(name, 100.0, (0, 0, 0), size, size)
        image = np.full((size, size, 3), 100, np.uint8)
        write_png(folder / f"{name}.png", image)
        mask_name = None
        if with_masks:
            mask = np.zeros((size, size), bool)
            mask[4:20, 6:24] = True
            write_png(folder / f"{name}_mask.png", mask)
            mask_name = f"{name}_mask.png"
        entries.append(camera_entry(camera, f"{name}.png", mask_name))
    write_cameras(folder / "cameras.json", entries)
    return folder / "cameras.json"


def edit(path, change):
    document = json.loads(path.read_text())
    change(document)
    path.write_text(json.dumps(document))


def test_round_trip_reads_cameras_images_and_masks(tmp_path):
    path = make_case(tmp_path)
    capture = read_cameras(path)
    assert capture.names == ["front", "left"]
    front = capture.view("front")
    assert np.allclose(front.camera.P, Camera.standard("front", 100.0, (0, 0, 0), 32, 32).P)
    assert front.image.shape == (32, 32, 3) and front.hair_mask.sum() == 16 * 18
    assert not (tmp_path / "cameras.json.partial").exists()


def test_a_view_without_a_mask_is_allowed(tmp_path):
    capture = read_cameras(make_case(tmp_path, with_masks=False))
    assert capture.view("front").hair_mask is None


@pytest.mark.parametrize("change, expected", [
    (lambda d: d["views"][0].__setitem__("P", [[1, 0, 0]]), "views[0] (front).P"),
    (lambda d: d["views"][1].__setitem__("direction", [0, 0, 1]), "not orthogonal"),
    (lambda d: d["views"][0].__setitem__("direction", [0, 0, -2]), "not a unit vector"),
    (lambda d: d["views"][0].__setitem__("width", 0), "width"),
    (lambda d: d["views"][1].__setitem__("name", "front"), "appears twice"),
    (lambda d: d.__setitem__("format", "something"), "not a camera file"),
    (lambda d: d.__setitem__("views", []), "views"),
    (lambda d: d["views"][0].__setitem__("P", [[1, 0, 0, 0], [2, 0, 0, 0]]), "parallel"),
])
def test_bad_fields_name_the_file_and_field(tmp_path, change, expected):
    path = make_case(tmp_path)
    edit(path, change)
    with pytest.raises(InputError) as error:
        read_cameras(path)
    assert str(path) in str(error.value) and expected in str(error.value)


def test_missing_image_names_the_image(tmp_path):
    path = make_case(tmp_path)
    (tmp_path / "left.png").unlink()
    with pytest.raises(InputError, match="left.png"):
        read_cameras(path)


def test_wrong_image_size_and_empty_mask(tmp_path):
    path = make_case(tmp_path)
    write_png(tmp_path / "front.png", np.zeros((10, 12, 3), np.uint8))
    with pytest.raises(InputError, match="12x10"):
        read_cameras(path)
    path = make_case(tmp_path)
    write_png(tmp_path / "left_mask.png", np.zeros((32, 32), bool))
    with pytest.raises(InputError, match="left_mask.png.*empty"):
        read_cameras(path)


def test_unreadable_files(tmp_path):
    path = make_case(tmp_path)
    (tmp_path / "front.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="front.png.*not a readable image"):
        read_cameras(path)
    path.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_cameras(path)
    with pytest.raises(InputError, match="not found"):
        read_cameras(tmp_path / "missing.json")
