"""Every loader fuzzed (hypothesis): random bytes, random JSON, truncations, huge numbers,
NaN, deep nesting, mutations of a valid file. Each input either loads or raises the
project's InputError, never anything else, within :data:`SECONDS` and :data:`PEAK_BYTES`.

``HAIRSTUDIO_FUZZ_EXAMPLES`` scales the examples per loader (default 60; the numbers in the
README's reliability section are from 500).
"""

import json
import os
import struct
import time
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from hairstudio.core.errors import InputError, InputWarning

EXAMPLES = int(os.environ.get("HAIRSTUDIO_FUZZ_EXAMPLES", "60"))
#: Most seconds and traced bytes one input may take.
SECONDS, PEAK_BYTES = 10.0, 256 * 2**20
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
               derandomize=not os.environ.get("HAIRSTUDIO_FUZZ_RANDOM"),
                suppress_health_check=list(HealthCheck))
#: Inputs tried and how they ended, per loader (printed at the end of the module).
TALLY: dict = {}

JSON_LEAVES = st.one_of(st.none(), st.booleans(), st.integers(), st.integers(min_value=10**300),
                        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
JSON_VALUES = st.recursive(JSON_LEAVES, lambda children: st.one_of(
    st.lists(children, max_size=5), st.dictionaries(st.text(max_size=8), children, max_size=5)),
    max_leaves=25)


def outcome(loader: str, call) -> None:
    """Run ``call()``: it must return or raise InputError, in bounded time and memory."""
    tracemalloc.start()
    started = time.monotonic()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputWarning)
            call()
        ending = "loaded"
    except InputError as error:
        assert str(error), "an InputError says what is wrong"
        ending = "refused"
    finally:
        seconds = time.monotonic() - started
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    TALLY.setdefault(loader, {"loaded": 0, "refused": 0})[ending] += 1
    assert seconds < SECONDS, f"{loader} took {seconds:.1f} s"
    assert peak < PEAK_BYTES, f"{loader} took {peak / 2**20:.0f} MiB"


def mutated(data: bytes, draw) -> bytes:
    """``data`` truncated, with bytes overwritten, or with bytes inserted."""
    kind = draw(st.sampled_from(("truncate", "overwrite", "insert", "same")))
    if not data or kind == "same":
        return data
    at = draw(st.integers(0, len(data) - 1))
    if kind == "truncate":
        return data[:at]
    patch = draw(st.binary(min_size=1, max_size=8))
    if kind == "overwrite":
        return data[:at] + patch + data[at + len(patch):]
    return data[:at] + patch + data[at:]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def capture_folder(tmp_path_factory):
    """A valid two-view capture (32x32 photos and masks) to mutate."""
    from test_cameras_file import make_case

    folder = tmp_path_factory.mktemp("capture")
    make_case(folder)
    return folder


def _json_mutation(document, draw):
    """``document`` (a dict) with a key dropped, replaced by a random value, or added."""
    document = json.loads(json.dumps(document))
    target = document
    if "views" in document and draw(st.booleans()):
        views = document["views"]
        if isinstance(views, list) and views:
            target = views[draw(st.integers(0, len(views) - 1))]
        elif isinstance(views, dict) and views:
            target = views[draw(st.sampled_from(sorted(views)))]
    if not isinstance(target, dict) or not target:
        return document
    key = draw(st.sampled_from(sorted(target) + ["extra"]))
    if draw(st.booleans()) and key in target:
        del target[key]
    else:
        target[key] = draw(JSON_VALUES)
    return document


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


# --- cameras.json ----------------------------------------------------------------------
@FUZZ
@given(data=st.data())
def test_cameras_json(capture_folder, data):
    from hairstudio.io.cameras_file import read_cameras

    valid = json.loads((capture_folder / "cameras.json").read_text())
    kind = data.draw(st.sampled_from(("mutate", "mutate", "json", "bytes", "truncate", "deep")))
    if kind == "mutate":
        text = json.dumps(_json_mutation(valid, data.draw))
    elif kind == "json":
        text = json.dumps(data.draw(JSON_VALUES))
    elif kind == "deep":
        text = json.dumps({"format": "hairstudio-cameras", "version": 1, "views": "X"}).replace(
            '"X"', _deep(data.draw(st.integers(10, 100_000))))
    else:
        raw = json.dumps(valid).encode()
        text = (raw[:data.draw(st.integers(0, len(raw)))] if kind == "truncate"
                else data.draw(st.binary(max_size=200))).decode("utf-8", "replace")
    path = capture_folder / "fuzzed.json"
    path.write_text(text, encoding="utf-8")
    outcome("cameras.json", lambda: read_cameras(path))


# --- strokes.json ----------------------------------------------------------------------
@FUZZ
@given(data=st.data())
def test_strokes_json(folder, data):
    from hairstudio.io.strokes_file import read_strokes

    valid = {"format": "hairstudio-strokes", "version": 1,
             "views": {"front": {"hair": [[[1, 2], [3, 4]]], "direction": [[[5, 6], [7, 8]]]}}}
    kind = data.draw(st.sampled_from(("mutate", "mutate", "json", "bytes", "deep")))
    if kind == "mutate":
        text = json.dumps(_json_mutation(valid, data.draw))
    elif kind == "json":
        text = json.dumps(data.draw(JSON_VALUES))
    elif kind == "deep":
        text = json.dumps(valid).replace("[[[1, 2], [3, 4]]]", _deep(data.draw(st.integers(10, 100_000))))
    else:
        text = data.draw(st.binary(max_size=200)).decode("latin-1")
    path = folder / "strokes.json"
    path.write_text(text, encoding="utf-8")
    outcome("strokes.json", lambda: read_strokes(path, ["front", "left"],
                                                 {"front": (32, 32), "left": (32, 32)}))


# --- hair masks ------------------------------------------------------------------------
@FUZZ
@given(data=st.data())
def test_masks(folder, data):
    from hairstudio.io.images import encode_png, read_mask
    from hairstudio.io.masks import check_hair_mask

    kind = data.draw(st.sampled_from(("png", "png", "bytes", "mutate")))
    if kind == "bytes":
        raw = data.draw(st.binary(max_size=300))
    else:
        height, width = data.draw(st.integers(1, 40)), data.draw(st.integers(1, 40))
        fill = data.draw(st.floats(0, 1))
        rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
        raw = encode_png(rng.random((height, width)) < fill)
        if kind == "mutate":
            raw = mutated(raw, data.draw)
    path = folder / "mask.png"
    path.write_bytes(raw)
    outcome("masks", lambda: check_hair_mask(path, read_mask(path)))


# --- projects --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def project_bytes(capture_folder, tmp_path_factory):
    from hairstudio.io.cameras_file import read_cameras
    from hairstudio.io.project_file import write_project
    from hairstudio.stages.graph import preset_params

    path = tmp_path_factory.mktemp("project") / "valid.hairstudio"
    write_project(path, read_cameras(capture_folder / "cameras.json"), "preview",
                  preset_params("preview"), "segment", (("front", "hair", ((1.0, 2.0),)),))
    return path.read_bytes()


@FUZZ
@given(data=st.data())
def test_projects(folder, project_bytes, data):
    import io

    from hairstudio.gui.project import project_params
    from hairstudio.io.project_file import read_project

    kind = data.draw(st.sampled_from(("json", "json", "bytes", "mutate")))
    if kind == "json":
        with zipfile.ZipFile(io.BytesIO(project_bytes)) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
        document = json.loads(members["project.json"])
        if data.draw(st.booleans()):
            document = _json_mutation(document, data.draw)
        else:  # one stage's parameter replaced
            node = data.draw(st.sampled_from(sorted(document["params"])))
            fields = document["params"][node]
            name = data.draw(st.sampled_from(sorted(fields) + ["unknown_field"]))
            fields[name] = data.draw(JSON_VALUES)
        members["project.json"] = json.dumps(document).encode()
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as archive:
            for name, value in members.items():
                archive.writestr(name, value)
        raw = buffer.getvalue()
    elif kind == "bytes":
        raw = data.draw(st.binary(max_size=300))
    else:
        raw = mutated(project_bytes, data.draw)
    path = folder / "fuzzed.hairstudio"
    path.write_bytes(raw)

    def load():
        project = read_project(path, folder / "unpacked")
        project_params(project, path)

    outcome("projects", load)


# --- strand files ----------------------------------------------------------------------
def valid_files(folder: Path, write, value, suffixes) -> dict:
    """The bytes of ``value`` written by ``write`` in each format, by suffix."""
    for suffix in suffixes:
        write(folder / f"valid{suffix}", value)
    return {suffix: (folder / f"valid{suffix}").read_bytes() for suffix in suffixes}


@pytest.fixture(scope="module")
def strand_files(tmp_path_factory):
    from hairstudio.core.strands import Strands
    from hairstudio.io.strand_formats import write_strands

    rng = np.random.default_rng(0)
    strands = Strands.from_list([rng.normal(0, 0.05, (n, 3)).astype(np.float32) for n in (2, 5, 3)])
    return valid_files(tmp_path_factory.mktemp("strands"), write_strands, strands,
                       (".data", ".hair", ".ply", ".obj"))


@FUZZ
@given(data=st.data())
def test_strand_files(folder, strand_files, data):
    from hairstudio.io.strand_formats import read_strands

    suffix = data.draw(st.sampled_from(sorted(strand_files)))
    kind = data.draw(st.sampled_from(("mutate", "mutate", "bytes", "huge")))
    if kind == "bytes":
        raw = data.draw(st.binary(max_size=300))
    elif kind == "huge" and suffix == ".data":  # counts that promise gigabytes
        raw = struct.pack("<ii", data.draw(st.integers(0, 2**31 - 1)), data.draw(st.integers(-2**31, 2**31 - 1)))
    else:
        raw = mutated(strand_files[suffix], data.draw)
    path = folder / f"fuzzed{suffix}"
    path.write_bytes(raw)
    outcome("strand files", lambda: read_strands(path))


# --- mesh files ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mesh_files(tmp_path_factory):
    from hairstudio.core.mesh import TriangleMesh
    from hairstudio.io.mesh_files import write_mesh

    mesh = TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
                        np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))
    return valid_files(tmp_path_factory.mktemp("meshes"), write_mesh, mesh, (".obj", ".ply"))


@FUZZ
@given(data=st.data())
def test_mesh_files(folder, mesh_files, data):
    from hairstudio.io.mesh_files import read_mesh

    suffix = data.draw(st.sampled_from(sorted(mesh_files)))
    if data.draw(st.booleans()):
        raw = mutated(mesh_files[suffix], data.draw)
    elif suffix == ".obj":
        lines = data.draw(st.lists(st.sampled_from(["v 0 0 0", "v 1e400 0 0", "v nan 1 2", "f 1 2 3",
                                                    "f -1 -2 -3", "f 1/2/3 2 3 4", "vt 0.5", "f 0 1 2",
                                                    "f 99999999999999999999 1 2", "l 1 2", "# x"]),
                                   max_size=12))
        raw = "\n".join(lines).encode()
    else:
        raw = data.draw(st.binary(max_size=300))
    path = folder / f"fuzzed{suffix}"
    path.write_bytes(raw)
    outcome("mesh files", lambda: read_mesh(path))


# --- database imports ------------------------------------------------------------------
@pytest.fixture(scope="module")
def data_model(tmp_path_factory):
    """A small .data model around the reference head (a few strands from the scalp down)."""
    from hairstudio.core.strands import Strands
    from hairstudio.io.strand_formats import write_data

    folder = tmp_path_factory.mktemp("models")
    lines = [np.stack([np.full(6, x), np.linspace(0.12, 0.0, 6), np.full(6, -0.05)], 1)
             for x in np.linspace(-0.06, 0.06, 8)]
    write_data(folder / "valid.data", Strands.from_list([l.astype(np.float32) for l in lines]))
    return (folder / "valid.data").read_bytes()


@settings(FUZZ, max_examples=max(10, EXAMPLES // 3))
@given(data=st.data())
def test_database_imports(tmp_path_factory, data_model, data):
    from hairstudio.database.imports import import_data_models

    folder = tmp_path_factory.mktemp("import")
    raw = data.draw(st.binary(max_size=200)) if data.draw(st.booleans()) else mutated(data_model, data.draw)
    (folder / "model.data").write_bytes(raw)
    outcome("database imports", lambda: import_data_models(folder, folder / "cache", progress=False))


def test_zz_tally():
    """What the fuzzing tried, per loader (the README's reliability section quotes these)."""
    print("loader-fuzz:", json.dumps(TALLY))
    assert TALLY
