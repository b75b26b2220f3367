"""Where numba keeps drapesim's compiled kernels: one folder per version of the sources.

Numba checks a cached function against the time stamp of its own source file only. A
kernel that inlines a function from another file (the membrane kernel inlines the shear
law of ``kernels/laws.py``) keeps running the old code after that other file changes,
and a run can then mix two versions of the law (docs/decisions.md). So, unless the user
chose a cache folder (``NUMBA_CACHE_DIR``), drapesim points numba at a folder named after
a digest of its compiled sources (every module with an ``@njit`` function): any change to
any of them compiles every kernel afresh, and going back to a known version finds its
kernels again. Changes elsewhere (the command line, the scenarios' orchestration) keep
the compiled kernels. The newest ``KEEP`` folders are kept, older ones removed.

This must run before numba is imported (numba reads the variable once); if numba is
already loaded, nothing changes.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

KEEP = 4
"""Cache folders (source versions) kept; each holds a few MiB."""

KERNEL_MARK = b"@njit"
"""What makes a module part of the digest: it defines numba-compiled functions."""


def source_digest(package_dir: Path) -> str:
    """First 16 hex digits of the SHA-256 of the ``*.py`` files under ``package_dir``
    that define numba kernels (contain ``KERNEL_MARK``), names and contents, in sorted
    order."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        text = path.read_bytes()
        # (this file names the mark without defining kernels)
        if KERNEL_MARK not in text or path.resolve() == Path(__file__).resolve():
            continue
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(b"\0")
        digest.update(text)
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/drapesim/numba`` (``~/.cache`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "drapesim" / "numba"


def prune(root: Path, current: Path, keep: int = KEEP) -> None:
    """Remove all but the ``keep`` most recently used folders under ``root`` (the current
    one always stays)."""
    folders = [p for p in root.iterdir() if p.is_dir() and p != current]
    folders.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for old in folders[max(keep - 1, 0):]:
        shutil.rmtree(old, ignore_errors=True)


def configure(package_dir: Path) -> Path | None:
    """Set ``NUMBA_CACHE_DIR`` to this source version's folder; returns it, or None where
    the user set the variable, numba is already imported or the folder cannot be made
    (then numba's default, next to the sources, stays)."""
    if "NUMBA_CACHE_DIR" in os.environ or "numba" in sys.modules:
        return None
    try:
        root = cache_root()
        folder = root / source_digest(package_dir)
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # marks it as the most recently used
        prune(root, folder)
    except (OSError, RuntimeError):  # RuntimeError: no home directory to be found
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    return folder
