"""Compiled kernels are cached per version of the kernel sources (drapesim._numba_cache)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import drapesim
from drapesim import _numba_cache

PACKAGE = Path(drapesim.__file__).parent


def _package(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    (root / "kernels").mkdir(parents=True)
    (root / "kernels" / "laws.py").write_text("@njit\ndef f(x):\n    return x\n")
    (root / "kernels" / "membrane.py").write_text("@njit\ndef g(x):\n    return f(x)\n")
    (root / "cli.py").write_text("def main():\n    pass\n")
    return root


def test_digest_follows_the_kernel_sources_only(tmp_path):
    root = _package(tmp_path)
    before = _numba_cache.source_digest(root)
    # a change to a module without kernels keeps the compiled kernels
    (root / "cli.py").write_text("def main():\n    print('changed')\n")
    assert _numba_cache.source_digest(root) == before
    # a change to the law that another file's kernel inlines compiles everything anew
    (root / "kernels" / "laws.py").write_text("@njit\ndef f(x):\n    return -x\n")
    changed = _numba_cache.source_digest(root)
    assert changed != before
    # and going back finds the first version's folder again
    (root / "kernels" / "laws.py").write_text("@njit\ndef f(x):\n    return x\n")
    assert _numba_cache.source_digest(root) == before


def test_prune_keeps_the_newest_folders(tmp_path):
    root = tmp_path / "cache"
    folders = []
    for k in range(6):
        folder = root / f"v{k}"
        folder.mkdir(parents=True)
        stamp = time.time() - 1000 + 100 * k
        os.utime(folder, (stamp, stamp))
        folders.append(folder)
    current = folders[0]  # the oldest, but in use: it stays
    _numba_cache.prune(root, current, keep=3)
    assert sorted(p.name for p in root.iterdir()) == ["v0", "v4", "v5"]


def _cache_dir_of_a_fresh_process(env: dict) -> str:
    code = "import drapesim, os; print(os.environ.get('NUMBA_CACHE_DIR', ''))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.strip()


def test_a_fresh_process_uses_the_folder_of_its_sources(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    folder = Path(_cache_dir_of_a_fresh_process(env))
    assert folder == tmp_path / "drapesim" / "numba" / _numba_cache.source_digest(PACKAGE)
    assert folder.is_dir()
    # a folder the user chose is left alone
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    assert _cache_dir_of_a_fresh_process(env) == str(tmp_path / "mine")
