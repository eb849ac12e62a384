"""Shared fixtures: a small version of the bundled sample and one preview reconstruction."""

import pytest

from hairstudio.cli import main
from hairstudio.resources import make_sample

SMALL_SIZE = 400
SMALL_STRANDS = 2500
PREVIEW_STRANDS = 1200


@pytest.fixture(scope="session")
def small_sample(tmp_path_factory):
    """The sample's hairstyle rendered at 400x400 (same cameras, half the scale)."""
    folder = tmp_path_factory.mktemp("sample")
    make_sample(folder, strand_count=SMALL_STRANDS, size=SMALL_SIZE)
    return folder


@pytest.fixture(scope="session")
def preview_run(small_sample, tmp_path_factory):
    """One headless reconstruction of the small sample through the command line."""
    out = tmp_path_factory.mktemp("preview-run")
    status = main(["reconstruct", str(small_sample / "cameras.json"), "-o", str(out),
                   "--preset", "preview", "--strands", str(PREVIEW_STRANDS), "--seed", "3", "--quiet"])
    assert status == 0
    return out
