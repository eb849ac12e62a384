"""The hair database: styles, determinism, cache, volumes, imports and the command line."""

import json
import os
import struct
import time

import numpy as np
import pytest

from hairstudio.cli import main
from hairstudio.core.errors import InputError
from hairstudio.database import store
from hairstudio.database.imports import import_data_models
from hairstudio.database.occupancy import OCCUPANCY_SPACING, fill_enclosed
from hairstudio.database.procedural import HairStyle, grow_style
from hairstudio.database.store import HairDatabase, UnknownModelError, read_imported
from hairstudio.database.styles import DEFAULT_COUNT, database_styles, describe_style
from hairstudio.head import HeadModel
from hairstudio.io.images import read_image
from hairstudio.io.strand_formats import read_data
from hairstudio.resources import SAMPLE_SEED, SAMPLE_STRANDS, SAMPLE_STYLE, sample_dir

TEST_COUNT = 20


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """(cache folder, database) of the first TEST_COUNT procedural models, built once."""
    folder = tmp_path_factory.mktemp("hair-cache")
    database = HairDatabase.load(folder, count=TEST_COUNT, progress=False)
    return folder, database


@pytest.fixture
def cache_env(built, monkeypatch):
    """The command line pointed at the small test database."""
    monkeypatch.setenv(store.ENV_CACHE, str(built[0]))
    monkeypatch.setenv(store.ENV_COUNT, str(TEST_COUNT))
    return built[0]


def _global_grids(models):
    """Every model's occupancy embedded in one grid on the shared lattice, (M, V) bool."""
    spacing = models[0].packed_occupancy.spacing
    firsts = [np.floor(m.packed_occupancy.origin / spacing + 0.5).astype(int) for m in models]
    lower = np.min(firsts, axis=0)
    upper = np.max([f + np.array(m.packed_occupancy.shape) for f, m in zip(firsts, models)], axis=0)
    grids = np.zeros((len(models),) + tuple(upper - lower), bool)
    for g, (first, model) in enumerate(zip(firsts, models)):
        occupied = model.packed_occupancy.occupied()
        a = first - lower
        grids[g, a[0]:a[0] + occupied.shape[0], a[1]:a[1] + occupied.shape[1],
              a[2]:a[2] + occupied.shape[2]] = occupied
    return grids.reshape(len(models), -1)


def _occupied_at(model, points):
    volume = model.occupancy
    index = np.floor((points - volume.origin) / volume.spacing + 0.5).astype(int)
    inside = np.all((index >= 0) & (index < np.array(volume.shape)), axis=1)
    hit = np.zeros(len(points), bool)
    hit[inside] = volume.values[tuple(index[inside].T)] > 0.5
    return hit


# --- the generator and the style list ---------------------------------------------------

def test_first_version_styles_grow_exactly_as_before():
    import hashlib

    # The bundled sample is grown against the bust, as make_sample does ...
    style = HairStyle(**SAMPLE_STYLE)
    strands = grow_style(HeadModel.reference(), style, SAMPLE_STRANDS, seed=SAMPLE_SEED)
    truth = read_data(sample_dir() / "truth.data")
    assert np.array_equal(strands.offsets, truth.offsets)
    assert np.array_equal(strands.points, truth.points)
    # ... and the database on the head alone: the same style grows the strands of the sample
    # made before the bust (its truth.data's hash), so stored databases stay valid.
    alone = grow_style(HeadModel.reference(body=False), style, SAMPLE_STRANDS, seed=SAMPLE_SEED)
    digest = hashlib.blake2b(alone.points.tobytes() + alone.offsets.tobytes(), digest_size=8)
    assert digest.hexdigest() == "ccfa4fcdd9b3bb05"


def test_style_list_covers_the_knobs():
    entries = database_styles(DEFAULT_COUNT)
    styles = [entry.style for entry in entries]
    assert len(set(styles)) == DEFAULT_COUNT
    assert len({entry.id for entry in entries}) == DEFAULT_COUNT
    lengths = np.array([s.length for s in styles])
    assert lengths.min() < 0.03 and lengths.max() > 0.35
    assert {s.parting for s in styles} == {"centre", "side", "none"}
    words = [describe_style(s) for s in styles]
    for word in ("straight", "wavy", "curly", "no fringe", "short fringe", "long fringe", "thin",
                 "big", "behind the ears", "over the ears", "ears out", "behind the shoulders",
                 "in front of the shoulders", "asymmetric", "blunt cut", "short sides", "buzz cut"):
        assert any(word in text for text in words), word
    assert any(abs(s.asymmetry) >= 0.1 for s in styles) and any(s.sweep != 0 for s in styles)
    assert {s.drape for s in styles} == {"free", "behind", "front"}
    volumes = np.array([s.volume for s in styles if s.length > 0.05])
    assert volumes.min() < 0.006 and volumes.max() > 0.025


def test_style_list_ties_up_some_long_hair():
    styles = [entry.style for entry in database_styles(DEFAULT_COUNT)]
    tied = [s for s in styles if s.tie != "none"]
    assert 0.1 * DEFAULT_COUNT <= len(tied) <= 0.3 * DEFAULT_COUNT
    assert {s.tie for s in tied} == {"ponytail", "bun"}
    heights = [s.tie_height for s in tied if s.tie == "ponytail"]
    assert min(heights) < 0.02 and max(heights) > 0.08  # low and high ponytails
    assert all(s.parting == "none" and not s.fringe for s in tied)
    # The suite's database (conftest: the first 40) has both.
    suite_styles = [entry.style.tie for entry in database_styles(40)]
    assert "ponytail" in suite_styles and "bun" in suite_styles
    words = [describe_style(s) for s in tied]
    assert any("low ponytail" in w for w in words) and any("high ponytail" in w for w in words)
    assert any(w.endswith("bun") or "bun," in w for w in words)


def test_style_list_is_prefix_consistent():
    assert database_styles(DEFAULT_COUNT)[:TEST_COUNT] == database_styles(TEST_COUNT)


# --- building, caching, loading -----------------------------------------------------------

def test_builds_in_two_folders_are_identical(built, tmp_path):
    folder, database = built
    again = HairDatabase.load(tmp_path, count=3, progress=False)
    assert (tmp_path / "database" / "procedural-3.npz").is_file()
    assert not (tmp_path / "database" / f"procedural-{DEFAULT_COUNT}.npz").exists()
    for first, second in zip(database.models[:3], again.models):
        assert first.id == second.id and first.description == second.description
        assert np.array_equal(first.strands.points, second.strands.points)
        assert np.array_equal(first.strands.offsets, second.strands.offsets)
        assert np.array_equal(first.packed_occupancy.bits, second.packed_occupancy.bits)
        assert first.packed_occupancy.shape == second.packed_occupancy.shape
        assert np.array_equal(first.packed_occupancy.origin, second.packed_occupancy.origin)


def test_a_daemonic_process_builds_in_a_child_with_workers(built, tmp_path, monkeypatch):
    """The window's engine and dask workers are daemonic: no worker processes of their own,
    so a plain child process builds (with its workers) and this one reads its archive."""
    folder, database = built
    monkeypatch.setattr(store, "_is_daemon", lambda: True)
    monkeypatch.setattr(store, "build_workers", lambda: 2)

    def no_build(*args, **kwargs):
        raise AssertionError("built in this process")

    monkeypatch.setattr(store, "build_procedural", no_build)
    again = HairDatabase.build(tmp_path, count=3, progress=False)
    assert (tmp_path / "database" / "procedural-3.npz").is_file()
    for first, second in zip(database.models[:3], again.models):
        assert np.array_equal(first.strands.points, second.strands.points)
        assert np.array_equal(first.packed_occupancy.bits, second.packed_occupancy.bits)


def test_second_load_reads_the_cache(built, monkeypatch):
    folder, database = built

    def no_build(*args, **kwargs):
        raise AssertionError("the database was rebuilt")

    monkeypatch.setattr(store, "build_procedural", no_build)
    start = time.perf_counter()
    loaded = HairDatabase.load(folder, count=TEST_COUNT, progress=False)
    assert time.perf_counter() - start < 1.0
    assert loaded.ids() == database.ids()
    assert np.array_equal(loaded[5].strands.points, database[5].strands.points)


def test_other_generator_version_rebuilds(tmp_path, monkeypatch):
    HairDatabase.load(tmp_path, count=1, progress=False)
    monkeypatch.setattr(store, "GENERATOR_VERSION", store.GENERATOR_VERSION + 1)
    with pytest.raises(InputError, match="database build"):
        HairDatabase.load(tmp_path, count=1, build_if_missing=False, progress=False)
    calls = []
    real_build = store.build_procedural
    monkeypatch.setattr(store, "build_procedural", lambda *a: calls.append(a) or real_build(*a))
    HairDatabase.load(tmp_path, count=1, progress=False)
    HairDatabase.load(tmp_path, count=1, progress=False)
    assert len(calls) == 1


def _as_format_version_1(path):
    """Rewrite a database archive as format version 1 wrote it (no boundary voxels)."""
    with np.load(path) as arrays:
        data = {name: arrays[name] for name in arrays.files
                if name not in ("boundary_voxels", "model_boundary")}
    index = json.loads(bytes(data["index"]).decode())
    index["format_version"] = 1
    data["index"] = np.frombuffer(json.dumps(index).encode(), np.uint8)
    np.savez(path, **data)


def test_procedural_cache_of_format_version_1_is_rebuilt(tmp_path, monkeypatch):
    """A procedural cache of format version 1 (no boundary voxels) reads, but is rebuilt."""
    HairDatabase.load(tmp_path, count=1, progress=False)
    _as_format_version_1(tmp_path / "database" / "procedural-1.npz")
    with pytest.raises(InputError, match="database build"):
        HairDatabase.load(tmp_path, count=1, build_if_missing=False, progress=False)
    calls = []
    real_build = store.build_procedural
    monkeypatch.setattr(store, "build_procedural", lambda *a: calls.append(a) or real_build(*a))
    rebuilt = HairDatabase.load(tmp_path, count=1, progress=False)
    assert len(calls) == 1 and rebuilt.models[0].packed_occupancy.known_boundary is not None


def test_cache_folder_and_count_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(store.ENV_CACHE, str(tmp_path / "c"))
    assert store.default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv(store.ENV_CACHE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert store.default_cache_dir() == tmp_path / "xdg" / "hairstudio"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert store.default_cache_dir() == tmp_path / "home" / ".cache" / "hairstudio"
    monkeypatch.delenv(store.ENV_COUNT, raising=False)
    assert store.default_count() == DEFAULT_COUNT
    monkeypatch.setenv(store.ENV_COUNT, "12")
    assert store.default_count() == 12
    monkeypatch.setenv(store.ENV_COUNT, "many")
    with pytest.raises(InputError, match=store.ENV_COUNT):
        store.default_count()


def test_lookup_by_id_and_index(built):
    database = built[1]
    assert len(database) == TEST_COUNT
    assert database["proc-004"] is database[4] and database[-1].id == f"proc-{TEST_COUNT - 1:03d}"
    with pytest.raises(UnknownModelError, match="proc-000") as error:
        database["nope"]
    assert isinstance(error.value, KeyError) and isinstance(error.value, InputError)


# --- the models ----------------------------------------------------------------------------

def test_models_are_distinct(built):
    grids = _global_grids(built[1].models).astype(np.float32)
    inter = grids @ grids.T
    sizes = np.diag(inter)
    iou = inter / (sizes[:, None] + sizes[None, :] - inter)
    np.fill_diagonal(iou, 0.0)
    assert iou.max() < 0.95, np.unravel_index(np.argmax(iou), iou.shape)


def test_no_strand_vertex_inside_the_head_or_body(built):
    head = HeadModel.reference()  # the database is grown against the bust
    for model in built[1].models:
        points = model.strands.points
        near = head.signed_distance_volume().sample(points, fill=1.0) < 0.004
        depth = head.signed_distance(points[near], bound=0.01)
        assert np.nanmin(depth, initial=1.0) > -1e-4, model.id


def test_occupancy_holds_the_strands_and_not_the_head(built):
    head = HeadModel.reference()
    distance = head.signed_distance_volume()
    for model in built[1].models:
        volume = model.occupancy
        assert volume.values.dtype == np.float32 and volume.spacing == OCCUPANCY_SPACING
        assert np.allclose(volume.origin / volume.spacing, np.round(volume.origin / volume.spacing))
        occupied = volume.values > 0.5
        assert _occupied_at(model, model.strands.points).mean() >= 0.95, model.id
        centres = volume.origin + volume.spacing * np.argwhere(occupied)
        # No voxel that is mostly head (2 mm grid of distances: half a millimetre of slack).
        assert distance.sample(centres, fill=1.0).min() > -0.5 * volume.spacing - 0.0005, model.id
        # Solid: no enclosed holes, essentially one piece, an empty border.
        assert not (fill_enclosed(occupied) & ~occupied).any(), model.id
        from scipy import ndimage
        labels, count = ndimage.label(occupied)
        assert np.bincount(labels.ravel())[1:].max() >= 0.95 * occupied.sum(), model.id
        assert not occupied[[0, -1]].any() and not occupied[:, [0, -1]].any()
        assert not occupied[:, :, [0, -1]].any()


def test_surface_voxels(built):
    database = built[1]
    points, offsets, spacing = database.surface_voxels()
    assert database.surface_voxels()[0] is points
    assert points.dtype == np.float32 and points.shape[1] == 3 and spacing == OCCUPANCY_SPACING
    assert offsets.dtype == np.int64 and len(offsets) == len(database) + 1 and offsets[-1] == len(points)
    for m, model in enumerate(database.models[:5]):
        surface = points[offsets[m]:offsets[m + 1]]
        occupied = model.occupancy.values > 0.5
        assert 0 < len(surface) < occupied.sum()
        assert _occupied_at(model, surface).all()


def test_archive_stores_the_boundary_voxels_and_reads_version_1(built, tmp_path):
    """The archive keeps every model's boundary voxels (the retrieval's silhouettes need
    them in every reconstruction); an archive of version 1, without them, still reads
    (a user's imported models) and finds them on first use, the same."""
    from hairstudio.database import archive
    from hairstudio.database.occupancy import boundary_voxels

    folder, database = built
    models = database.models[:3]
    for model in models:
        stored = model.packed_occupancy.known_boundary
        assert stored is not None and stored.dtype == np.uint16
        assert np.array_equal(stored, boundary_voxels(model.packed_occupancy.occupied()))
    path = tmp_path / "old.npz"
    archive.write_archive(path, models, {"kind": "imported", "count": 3})
    _as_format_version_1(path)
    _, read = archive.read_archive(path)
    assert [m.packed_occupancy.known_boundary for m in read] == [None] * 3
    # A model's strands are decoded on first use, the same numbers.
    assert not isinstance(read[1].stored_strands, type(models[1].strands))
    assert np.array_equal(read[1].strands.points, models[1].strands.points)
    assert np.array_equal(read[1].strands.offsets, models[1].strands.offsets)
    assert read[1].strands is read[1].strands
    for model, again in zip(models, read):
        assert np.array_equal(again.packed_occupancy.surface_points(),
                              model.packed_occupancy.surface_points())

def test_archive_maps_the_strand_points_and_refuses_a_bad_size(built, tmp_path):
    """The strand points (most of the file) are mapped, not read, and decode the same; a
    points member whose header claims more rows than it holds is an ArchiveError (mapped,
    it would read the next member's bytes as points)."""
    import io
    import zipfile

    from hairstudio.database import archive

    _, database = built
    models = database.models[:3]
    path = tmp_path / "three.npz"
    archive.write_archive(path, models, {"kind": "imported", "count": 3})
    _, read = archive.read_archive(path)
    owner = read[2].stored_strands.quantized
    while owner is not None and not isinstance(owner, np.memmap):
        owner = owner.base
    assert owner is not None  # a view of the file, not a copy
    for model, again in zip(models, read):
        assert np.array_equal(again.strands.points, model.strands.points)

    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(path) as original, zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as out:
        for info in original.infolist():
            data = original.read(info.filename)
            if info.filename == "points.npy":
                points = np.load(io.BytesIO(data))
                header = np.lib.format.header_data_from_array_1_0(points)
                header["shape"] = (len(points) + 1000, 3)
                claimed = io.BytesIO()
                np.lib.format.write_array_header_1_0(claimed, header)
                data = claimed.getvalue() + points.tobytes()
            out.writestr(info.filename, data)
    with pytest.raises(archive.ArchiveError, match="claims"):
        archive.read_archive(bad)


# --- imports ---------------------------------------------------------------------------------

def _write_data_by_hand(path, polylines, truncate=0):
    data = struct.pack("<i", len(polylines))
    for polyline in polylines:
        data += struct.pack("<i", len(polyline))
        data += b"".join(struct.pack("<fff", *map(float, p)) for p in polyline)
    path.write_bytes(data[:len(data) - truncate])


def _hair_polylines(count=300):
    """A shoulder-length procedural hairstyle's strands as a list of (K, 3) arrays."""
    strands = grow_style(HeadModel.reference(), HairStyle(length=0.25), count, seed=3)
    return [strands[i] for i in range(len(strands))]


def test_import_data_file(built, tmp_path):
    folder = tmp_path / "cache"
    models = tmp_path / "usc"
    models.mkdir()
    _write_data_by_hand(models / "strand00001.data", _hair_polylines())
    (models / "notes.txt").write_text("not a model")
    assert import_data_models(models, cache_dir=folder, progress=False) == ["usc-strand00001"]
    imported = read_imported(folder)
    assert [m.id for m in imported] == ["usc-strand00001"] and imported[0].source == "imported"
    assert len(imported[0].strands) == 300 and "strand00001.data" in imported[0].description
    occupied_share = _occupied_at(imported[0], imported[0].strands.points).mean()
    assert occupied_share >= 0.95
    # Importing again replaces the model; the procedural part loads with it.
    import_data_models(models, cache_dir=folder, progress=False)
    (folder / "database").mkdir(exist_ok=True)
    for suffix in (".npz", ".json"):
        name = f"procedural-{TEST_COUNT}{suffix}"
        (folder / "database" / name).write_bytes((built[0] / "database" / name).read_bytes())
    database = HairDatabase.load(folder, count=TEST_COUNT, build_if_missing=False, progress=False)
    assert len(database) == TEST_COUNT + 1 and database[-1].id == "usc-strand00001"
    assert len(database.surface_voxels()[1]) == TEST_COUNT + 2


def test_import_errors_name_the_file(tmp_path):
    folder = tmp_path / "cache"
    with pytest.raises(InputError, match="missing"):
        import_data_models(tmp_path / "missing", cache_dir=folder, progress=False)
    models = tmp_path / "usc"
    models.mkdir()
    _write_data_by_hand(models / "a_good.data", _hair_polylines(20))
    _write_data_by_hand(models / "b_cut.data", _hair_polylines(20), truncate=7)
    with pytest.raises(InputError, match="b_cut.data") as error:
        import_data_models(models, cache_dir=folder, progress=False)
    assert "truncated" in str(error.value)
    assert not (folder / "database" / "imported.npz").exists()  # nothing half-imported
    os.unlink(models / "b_cut.data")
    _write_data_by_hand(models / "c_huge.data", [np.array([[0, 0, 0], [0, 300.0, 0]])])
    with pytest.raises(InputError, match="c_huge.data"):
        import_data_models(models, cache_dir=folder, progress=False)
    os.unlink(models / "c_huge.data")
    _write_data_by_hand(models / "d_far.data", [np.array([[0, 1.6, 0], [0, 1.4, 0]])])
    with pytest.raises(InputError, match="d_far.data.*world frame"):
        import_data_models(models, cache_dir=folder, progress=False)


# --- the command line --------------------------------------------------------------------------

def test_cli_list(cache_env, capsys):
    assert main(["database", "list", "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == TEST_COUNT
    model_id, strands, description = lines[3].split("\t")
    assert model_id == "proc-003" and strands.endswith(" strands") and "long" in description


def test_cli_show_draws_four_views(cache_env, tmp_path, capsys):
    out = tmp_path / "pictures" / "proc-002.png"
    assert main(["database", "show", "proc-002", "-o", str(out), "--quiet"]) == 0
    image = read_image(out)
    assert image.shape == (800, 800, 3)
    background = image[2, 2].astype(int)
    for quarter in (image[:400, :400], image[:400, 400:], image[400:, :400], image[400:, 400:]):
        differs = np.abs(quarter.astype(int) - background).sum(axis=2) > 30
        assert differs.mean() > 0.05  # a head and hair in every view
    assert main(["database", "show", "proc-999", "-o", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "proc-000" in error


def test_cli_import_errors_exit_2(cache_env, tmp_path, capsys):
    assert main(["database", "import", str(tmp_path / "nowhere"), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "nowhere" in error


def test_cli_build(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv(store.ENV_CACHE, str(tmp_path))
    monkeypatch.setenv(store.ENV_COUNT, "2")
    assert main(["database", "build", "--quiet"]) == 0
    assert "built 2 procedural hair models" in capsys.readouterr().out
    assert (tmp_path / "database" / "procedural-2.npz").is_file()
    assert (tmp_path / "database" / "procedural-2.json").is_file()
