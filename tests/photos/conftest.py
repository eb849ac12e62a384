"""Photos for the ``new`` tests: real portraits from installed wheels, the sample renamed."""

import os
import shutil
from pathlib import Path

import matplotlib
import pytest
import skimage

from hairstudio.resources import sample_dir

DATA = Path(__file__).resolve().parent / "data"
SAMPLE_VIEWS = ("front", "back", "left", "right")


def wheel_photo(name: str) -> Path:
    """scikit-image's astronaut.png / camera.png, matplotlib's grace_hopper.jpg."""
    if name == "grace_hopper.jpg":
        return Path(matplotlib.get_data_path()) / "sample_data" / name
    return Path(os.path.dirname(skimage.__file__)) / "data" / name


@pytest.fixture(scope="session")
def anonymous_sample(tmp_path_factory):
    """The bundled sample's four photos under names that say nothing (photo0.png ...)."""
    folder = tmp_path_factory.mktemp("anonymous-sample")
    for index, view in enumerate(SAMPLE_VIEWS):
        shutil.copy(sample_dir() / f"{view}.png", folder / f"photo{index}.png")
    return [folder / f"photo{index}.png" for index in range(len(SAMPLE_VIEWS))]
