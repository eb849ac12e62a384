"""numba's compiled kernels are cached per version of the jitted sources."""

import os
import subprocess
import sys
from pathlib import Path

from hairstudio import _numba_cache_dir


def _package(folder: Path, kernel: str, other: str) -> Path:
    package = folder / "pkg"
    package.mkdir(exist_ok=True)
    (package / "kernel.py").write_text(f"import numba\n{kernel}\n")
    (package / "other.py").write_text(other)
    return package


def test_a_change_to_any_jitted_file_gives_a_new_folder(tmp_path):
    cache = tmp_path / "cache"
    package = _package(tmp_path, "A = 1", "x = 1")
    first = _numba_cache_dir(package, cache)
    assert Path(first).is_dir() and Path(first).parent == cache
    assert _numba_cache_dir(package, cache) == first
    # A file without numba does not matter; one with numba does (its callers' caches are stale).
    _package(tmp_path, "A = 1", "x = 2")
    assert _numba_cache_dir(package, cache) == first
    _package(tmp_path, "A = 2", "x = 2")
    assert _numba_cache_dir(package, cache) != first


def test_old_folders_are_pruned(tmp_path):
    cache = tmp_path / "cache"
    folders = []
    for version in range(12):
        package = _package(tmp_path, f"A = {version}", "")
        folders.append(_numba_cache_dir(package, cache))
        os.utime(folders[-1], (1000 + version, 1000 + version))
    assert len(set(folders)) == 12
    kept = sorted(str(p) for p in cache.glob("numba-*"))
    assert len(kept) == 8 and folders[-1] in kept and folders[0] not in kept


def test_the_package_sets_numba_cache_dir(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    code = "import hairstudio, numba; print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert Path(out).parent == tmp_path / "hairstudio" and Path(out).name.startswith("numba-")
    # A folder the user chose is kept.
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == str(tmp_path / "mine")
