"""numba's on-disk cache lives in a directory per version of the package's source."""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import sys

from worldgen import _numba_cache

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_the_digest_changes_with_any_source_file(tmp_path: pathlib.Path) -> None:
    copy = tmp_path / "worldgen"
    shutil.copytree(_numba_cache.PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = _numba_cache.source_digest(copy)
    assert before == _numba_cache.source_digest(_numba_cache.PACKAGE_ROOT)
    # A callee in another module than its caller: what numba's own cache check misses.
    density = copy / "terrain" / "density.py"
    density.write_text(density.read_text() + "\n# a changed callee\n")
    assert _numba_cache.source_digest(copy) != before
    assert len(before) == _numba_cache.DIGEST_CHARS


def _run(code: str, env: dict[str, str]) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return result.stdout.strip()


def test_kernels_are_cached_under_the_source_digest(tmp_path: pathlib.Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    code = (
        "import os, worldgen\n"
        "from worldgen.noise import opensimplex2s\n"
        "opensimplex2s.noise2(1, 0.5, 0.25)\n"
        "print(os.environ['NUMBA_CACHE_DIR'])"
    )
    chosen = pathlib.Path(_run(code, env))
    assert chosen == tmp_path / "worldgen" / "numba" / _numba_cache.source_digest()
    assert any(chosen.rglob("*.nbi")), "the kernel's index was not written there"


def test_an_explicit_numba_cache_dir_is_kept(tmp_path: pathlib.Path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "mine"))
    code = (
        "import os, numba, worldgen\nprint(os.environ['NUMBA_CACHE_DIR'], numba.config.CACHE_DIR)"
    )
    assert _run(code, env).split() == [str(tmp_path / "mine")] * 2
