"""Writing result files atomically: a temporary name in the same folder, then a rename.

A reader (or a crashed run) therefore never sees a half-written file; the run writes
``summary.json`` last so that a folder with a summary is a complete one.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from drapesim.errors import InputError

# mkstemp creates files readable by their owner only; results get the permissions of a
# file opened normally (0666 less the umask)
_UMASK = os.umask(0)
os.umask(_UMASK)


def prepare_out_dir(out_dir: Path, stale: tuple[str, ...] = ("summary.json",)) -> Path:
    """Create the output folder (and parents); a file in the way is an input error.

    A folder reused for a new run loses the ``stale`` files of the old one first — above
    all its summary.json, which would make the folder look complete while the new run is
    still writing.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("exists and is not a folder (expected an output folder)",
                         path=out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder ({exc.strerror})",
                         path=out_dir) from None
    for name in stale:
        (out_dir / name).unlink(missing_ok=True)
    return out_dir


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp_path)`` and rename the result onto ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, 0o666 & ~_UMASK)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(path: Path, data) -> Path:
    return write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a matplotlib figure atomically (format from the suffix) and close it."""
    import matplotlib.pyplot as plt

    fmt = Path(path).suffix.lstrip(".") or "png"
    try:
        return atomic_write(path, lambda p: fig.savefig(p, format=fmt, dpi=dpi,
                                                        bbox_inches="tight"))
    finally:
        plt.close(fig)

