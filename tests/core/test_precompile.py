"""The first run's background compile: the signature list, and the process that compiles it."""

import inspect
import json
import os
import subprocess
import sys
import textwrap

import pytest
from numba.core import types
from numba.core.registry import CPUDispatcher

from hairstudio.core import precompile


@pytest.mark.parametrize("numba_type, spec", [
    (types.float64[:, ::1], "float64[:, ::1]"),
    (types.float32[:, :], "float32[:, :]"),
    (types.Array(types.int64, 2, "F"), "int64[::1, :]"),
    (types.boolean[:, :, ::1], "boolean[:, :, ::1]"),
    (types.uint8[::1], "uint8[::1]"),
    (types.int64, "int64"),
    (types.float32, "float32"),
    (types.boolean, "boolean"),
])
def test_a_type_round_trips_through_its_spec(numba_type, spec):
    assert precompile.type_spec(numba_type) == spec
    assert precompile.parse_signature(f"({spec},)") == (numba_type,)


def test_what_the_syntax_cannot_say_is_left_out():
    unaligned = types.Array(types.float64, 1, "C", aligned=False)
    assert precompile.type_spec(unaligned) is None
    assert precompile.type_spec(types.IntegerLiteral(3)) is None
    assert precompile.signature_spec((types.float64, unaligned)) is None
    # One argument needs the trailing comma to stay a tuple.
    assert precompile.signature_spec((types.int64[::1],)) == "(int64[::1],)"
    assert precompile.parse_signature("(int64[::1], float64)") == (types.int64[::1], types.float64)


def test_a_read_only_array_round_trips_with_its_prefix():
    read_only = types.Array(types.float32, 2, "C", readonly=True)
    assert precompile.type_spec(read_only) == "readonly float32[:, ::1]"
    spec = precompile.signature_spec((types.float64[:, ::1], read_only, types.int64))
    assert spec == "(float64[:, ::1], readonly float32[:, ::1], int64)"
    assert precompile.parse_signature(spec) == (types.float64[:, ::1], read_only, types.int64)


def test_the_shipped_list_names_kernels_with_their_arity():
    entries = precompile.read_signatures()
    names = [kernel for kernel, _ in entries]
    assert len(names) == len(set(names)) >= 40
    # The ones that cost most to compile on a first run are there.
    for heavy in ("patchmatch:search", "direction_texture:_tangent_gabor", "tracing:integrate_strands",
                  "helix:helix_detail_kernel", "raster:rasterize_segments"):
        assert any(name.endswith(heavy) for name in names), heavy
    for kernel, specs in entries:
        dispatcher = precompile.resolve(kernel)
        assert isinstance(dispatcher, CPUDispatcher), kernel
        arity = len(inspect.signature(dispatcher.py_func).parameters)
        for spec in specs:
            assert len(precompile.parse_signature(spec)) == arity, (kernel, spec)


_SMALL = "hairstudio.stages.strands.guides:_unhooked_counts"


def _small_entries():
    return [(kernel, specs) for kernel, specs in precompile.read_signatures() if kernel == _SMALL]


def test_stale_entries_are_skipped_and_the_rest_compiled():
    entries = _small_entries() + [
        ("hairstudio.stages.strands.guides:no_such_kernel", ["(int64,)"]),
        (_SMALL, ["(float64,)"]),  # wrong arity
        ("hairstudio.no_such_module:kernel", ["(int64,)"]),
    ]
    lines = []
    done, skipped = precompile.compile_listed(entries, log=lines.append)
    assert (done, skipped) == (1, 3)
    assert any("no_such_kernel" in line for line in lines)


def test_a_kernel_compiled_in_the_background_is_a_cache_hit_later(tmp_path):
    """Two fresh processes on one cache folder: the second loads what the first compiled."""
    entries = json.dumps(_small_entries())
    code = textwrap.dedent(f"""
        import json, sys
        import hairstudio
        from hairstudio.core import precompile
        entries = json.loads({entries!r})
        done, skipped = precompile.compile_listed(entries)
        dispatcher = precompile.resolve({_SMALL!r})
        print(done, skipped, sum(dispatcher.stats.cache_hits.values()),
              sum(dispatcher.stats.cache_misses.values()))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))

    def run():
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                              check=True).stdout.split()

    assert run() == ["1", "0", "0", "1"]  # compiled
    assert run() == ["1", "0", "1", "0"]  # from the cache


def test_the_worker_marks_its_folder_done_and_runs_once(tmp_path, monkeypatch):
    listing = tmp_path / "kernels.json"
    listing.write_text(json.dumps({"kernels": [{"kernel": k, "signatures": s} for k, s in _small_entries()]}))
    folder = tmp_path / "numba"
    monkeypatch.setattr(precompile, "SIGNATURES", listing)
    monkeypatch.setattr(precompile, "NICENESS", 0)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(folder))
    monkeypatch.delenv(precompile.ENV_PRECOMPILE, raising=False)
    assert precompile.main() == 0
    assert (folder / precompile.DONE_MARKER).read_text() == "1 compiled, 0 skipped\n"
    assert _SMALL in (folder / "precompile.log").read_text()
    # Done: nothing more to start, here or by a later run.
    assert precompile.start_background_compile() is None


def test_the_worker_leaves_a_folder_another_one_holds(tmp_path, monkeypatch):
    import fcntl

    folder = tmp_path / "numba"
    folder.mkdir()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(folder))
    with open(folder / "precompile.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert precompile.main() == 0
    assert not (folder / precompile.DONE_MARKER).exists()


def test_it_is_off_when_asked(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    for off in ("0", "off", "false"):
        monkeypatch.setenv(precompile.ENV_PRECOMPILE, off)
        assert not precompile.is_enabled()
        assert precompile.start_background_compile() is None
    monkeypatch.setenv(precompile.ENV_PRECOMPILE, "1")
    assert precompile.is_enabled()
