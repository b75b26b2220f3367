"""Which code a run ran on: the package version, the digest of its compiled sources and,
where the package is a git checkout, the commit and whether its sources differ from it.

A run resumed from a checkpoint may finish on other code than it started on (a long
member of a mesh study spans sessions); its checkpoints and its ``summary.json`` keep
one record per session (``code``), in order.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

from drapesim import __version__
from drapesim._numba_cache import source_digest

PACKAGE_DIR = Path(__file__).resolve().parent


def _git(*args: str) -> str | None:
    """Output of ``git -C PACKAGE_DIR ARGS`` (stripped), or None where git fails."""
    try:
        done = subprocess.run(["git", "-C", str(PACKAGE_DIR), *args], capture_output=True,
                              text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def code_version() -> dict:
    """{"version", "kernel_sources", "commit", "modified"} of the running package.

    ``commit`` is the checkout's HEAD where this package's own files are tracked in it
    (None for an installed wheel, or a package that merely lies inside someone else's
    repository); ``modified`` whether the package's tracked sources differ from that
    commit (None without one). ``kernel_sources``: the digest that names the compiled
    kernels' cache (drapesim._numba_cache), the same for the same kernel sources."""
    commit = modified = None
    if _git("ls-files", "--error-unmatch", "--", str(PACKAGE_DIR / "__init__.py")):
        commit = _git("rev-parse", "HEAD")
        if commit is not None:
            status = _git("status", "--porcelain", "--untracked-files=no", "--",
                          str(PACKAGE_DIR))
            modified = None if status is None else bool(status)
    return {"version": __version__, "kernel_sources": source_digest(PACKAGE_DIR),
            "commit": commit, "modified": modified}


def code_label(record: dict) -> str:
    """One record in a few characters: the commit's first 12 hex digits (``+modified``
    where the sources differed from it), else the version and the kernels' digest."""
    if record.get("commit"):
        return record["commit"][:12] + ("+modified" if record.get("modified") else "")
    return f"{record.get('version')} kernels {record.get('kernel_sources')}"
