"""Checkpoint files: everything a run needs to continue bitwise, in one ``.npz``.

The file holds named float/int arrays (the solver's state, the contact state, the
histories) and one JSON document of scalars and bookkeeping (``meta.json``, stored as
bytes). Arrays are saved without compression: a forming run checkpoints about 0.67 KB
per element (≈ 120 MB at 1 mm), and writing must not stall the run. Writing is atomic
(temporary name, then rename), so an interrupted write leaves the previous checkpoint
intact.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from drapesim.errors import InputError
from drapesim.io.results import atomic_write

CHECKPOINT_NAME = "checkpoint.npz"
FORMAT_VERSION = 1
_META = "meta.json"


def text_digest(*texts: str) -> str:
    """SHA-256 of the given texts (the run's config.toml and material.toml)."""
    h = hashlib.sha256()
    for t in texts:
        h.update(t.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()


def write_checkpoint(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write arrays and the JSON-able ``meta`` atomically to ``path``."""
    meta = {"format_version": FORMAT_VERSION, **meta}
    payload = {name: np.ascontiguousarray(a) for name, a in arrays.items()}
    if _META in payload:
        raise ValueError(f"'{_META}' is reserved")
    payload[_META] = np.frombuffer(json.dumps(meta, allow_nan=False).encode(), dtype=np.uint8)

    def write(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            np.savez(fh, **payload)

    return atomic_write(Path(path), write)


def read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, meta) of a checkpoint; a missing, damaged or foreign file raises
    InputError."""
    arrays = _read_members(Path(path), None)
    return arrays, _decode_meta(arrays.pop(_META, None), path)


def read_checkpoint_meta(path: Path) -> dict:
    """The meta document of a checkpoint alone: an .npz loads its members on access,
    so the arrays (about 120 MB at 1 mm) are not read. Errors as read_checkpoint."""
    return _decode_meta(_read_members(Path(path), (_META,)).get(_META), path)


def _read_members(path: Path, names) -> dict[str, np.ndarray]:
    """The named members of the checkpoint's .npz (all for None; absent ones left
    out); a missing or damaged file raises InputError."""
    if not path.is_file():
        raise InputError("no checkpoint here (expected a folder of an interrupted "
                         "drapesim form run)", path=path)
    try:
        with np.load(path, allow_pickle=False) as data:
            wanted = data.files if names is None else [n for n in names if n in data.files]
            return {name: data[name] for name in wanted}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"damaged checkpoint ({exc})", path=path) from None


def _decode_meta(raw, path: Path) -> dict:
    """The JSON document stored as bytes in the checkpoint, checked for its format."""
    try:
        meta = json.loads(bytes(raw).decode()) if raw is not None else None
    except (UnicodeDecodeError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict):
        raise InputError("damaged checkpoint (no readable meta.json)", path=path)
    if meta.get("format_version") != FORMAT_VERSION:
        raise InputError(f"checkpoint format {meta.get('format_version')!r}, this drapesim "
                         f"reads format {FORMAT_VERSION}", path=path)
    return meta


def require(arrays: dict[str, np.ndarray], names, what: str, path: Path) -> None:
    """Every name must be present (a checkpoint of another kind of run lacks some)."""
    missing = [n for n in names if n not in arrays]
    if missing:
        raise InputError(f"checkpoint lacks {what} array(s) {', '.join(missing[:3])} "
                         "(written by another kind of run?)", path=path)
