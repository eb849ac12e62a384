"""Shared fixtures: the bundled sample, a small version of it, one preview reconstruction.

The whole session uses its own hairstyle database cache (a temporary folder) and a small
database (the first 40 models of the full list), so tests never touch a user's cache and
build in seconds.
"""

import os
import tempfile

import pytest

os.environ["HAIRSTUDIO_CACHE"] = tempfile.mkdtemp(prefix="hairstudio-test-cache-")
os.environ["HAIRSTUDIO_DATABASE_COUNT"] = "40"
# No background compile beside the tests (tests/core/test_precompile.py runs one).
os.environ["HAIRSTUDIO_PRECOMPILE"] = "0"

from hairstudio.cli import main
from hairstudio.resources import make_sample, sample_dir

SMALL_SIZE = 400
SMALL_STRANDS = 2500
PREVIEW_STRANDS = 3000  # the preview preset's default


@pytest.fixture(scope="session")
def preview_strands():
    """Strand count of the shared preview reconstruction."""
    return PREVIEW_STRANDS


@pytest.fixture(scope="session")
def small_sample(tmp_path_factory):
    """The sample's hairstyle rendered at 400x400 (same cameras, half the scale)."""
    folder = tmp_path_factory.mktemp("sample")
    make_sample(folder, strand_count=SMALL_STRANDS, size=SMALL_SIZE)
    return folder


@pytest.fixture(scope="session")
def preview_run(tmp_path_factory):
    """One headless reconstruction of the bundled sample (800x800) through the command line,
    on the reference head and bust (the sample was grown and photographed with them)."""
    out = tmp_path_factory.mktemp("preview-run")
    status = main(["reconstruct", str(sample_dir() / "cameras.json"), "-o", str(out),
                   "--preset", "preview", "--seed", "3", "--quiet"])
    assert status == 0
    return out
