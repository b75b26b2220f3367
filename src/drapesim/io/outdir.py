"""Output folders owned by one run at a time, checked before any work starts.

``owned_out_dir`` is what every command that writes a folder goes through:

- the folder is created (with its parents) and shown to be writable by writing a probe
  file, so that a read-only folder fails in the first second, not after the simulation;
- a lock file (``.drapesim.lock``: pid, host, command, start time) refuses a second run
  into a folder that a live one is writing; a lock whose process is gone (same host) is
  stale and taken over;
- result files of an earlier run (the command's own file patterns) refuse a new run
  unless ``overwrite``, which removes them first; ``resume`` keeps them (the run
  continues there);
- the disk must have room for the expected output.

Every refusal is an InputError (one line, exit code 2). The lock goes when the block
ends, however it ends; a folder this call created is removed again when the block fails
with an InputError before writing anything into it.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from drapesim.errors import InputError

LOCK_NAME = ".drapesim.lock"

FORM_RESULTS = ("summary.json", "config.toml", "material.toml", "checkpoint.npz",
                "failure.json", "history.csv", "results.pvd", "forces.png", "energies.png",
                "ply*_*mm.vtu", "shear_ply*_*mm.png", "defects_ply*_*mm.png",
                "grid_ply*_*mm.csv", "last_good_ply*.vtu", "tool_*.stl", "tool_*.obj")
"""The files a ``drapesim form`` run writes (glob patterns in its folder)."""

PICTURE_FRAME_RESULTS = ("summary.json", "curve.csv", "picture_frame.png", "energies.png",
                         "final.vtu", "picture_frame.toml", "material.toml",
                         "checkpoint.npz", "failure.json", "last_good.vtu")
DRAPE_RESULTS = ("summary.json", "grid_ply*.csv", "ply*.vtu", "shear_ply*.png")
CHARACTERISE_RESULTS = ("summary.json", "material.toml", "curves.csv", "tests.png",
                        "decomposition.png", "fit.png")
COMPARE_GRID_RESULTS = ("summary.json", "distance.png", "shear_difference.png",
                        "densities.png")

DISK_MARGIN_BYTES = 16 * 2**20
"""Room asked beyond the estimate: logs, temporary names during atomic writes."""


def earlier_results(out: Path, patterns: Sequence[str]) -> list[Path]:
    """The files in ``out`` that match the command's result patterns, sorted."""
    found = {p for pattern in patterns for p in out.glob(pattern) if p.is_file()}
    return sorted(found)


def _probe_writable(out: Path) -> None:
    probe = out / f".drapesim-probe-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"output folder is not writable ({exc.strerror})",
                         path=out) from None


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, but another user's
        return True
    return True


def _read_lock(lock: Path) -> dict:
    try:
        return json.loads(lock.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def describe_lock(held: dict) -> str:
    """Who holds a lock, in words (its record from the lock file)."""
    return (f"pid {held.get('pid')} on {held.get('host')}, drapesim "
            f"{held.get('command', '?')} since {held.get('started', '?')}")


def live_lock(out: Path) -> dict | None:
    """The record of the lock on ``out`` if its run is alive: its process still
    runs on this host, or it was taken on another host (which cannot be checked from
    here). None for no lock, an unreadable one or a stale one."""
    held = _read_lock(Path(out) / LOCK_NAME)
    pid = held.get("pid")
    if not isinstance(pid, int):
        return None
    if held.get("host") == socket.gethostname() and not _process_alive(pid):
        return None
    return held


def _take_lock(out: Path, command: str) -> Path:
    lock = out / LOCK_NAME
    record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                         "command": command,
                         "started": time.strftime("%Y-%m-%d %H:%M:%S")})
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = _read_lock(lock)
            pid, host = held.get("pid"), held.get("host")
            here = host == socket.gethostname()
            if here and isinstance(pid, int) and not _process_alive(pid):
                lock.unlink(missing_ok=True)  # stale: its run is gone
                continue
            who = describe_lock(held) if held else "an unreadable lock file"
            hint = "" if here else f" (if no run is active there, delete {LOCK_NAME})"
            raise InputError(f"busy: another run is writing to this folder ({who}); "
                             f"wait for it or choose another --out{hint}",
                             path=out) from None
        except OSError as exc:
            raise InputError(f"cannot lock the output folder ({exc.strerror})",
                             path=out) from None
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(record)
        return lock
    raise InputError("cannot lock the output folder (its lock keeps reappearing)",
                     path=out)


def _check_room(out: Path, expected_bytes: int) -> None:
    free = shutil.disk_usage(out).free
    need = int(expected_bytes) + DISK_MARGIN_BYTES
    if free < need:
        raise InputError(f"not enough disk space for the results: about "
                         f"{need / 2**20:.0f} MiB needed, {free / 2**20:.0f} MiB free",
                         path=out)


@contextlib.contextmanager
def owned_out_dir(out_dir: Path, *, command: str, results: Sequence[str],
                  overwrite: bool = False, resume: bool = False,
                  expected_bytes: int = 0) -> Iterator[Path]:
    """Create, check and lock ``out_dir`` for one run of ``command``; yields the folder.

    results: glob patterns of the files the command writes; a folder that holds some
    from an earlier run is refused unless ``overwrite`` (they are removed first) or
    ``resume`` (they stay). expected_bytes: the output's estimated size.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder (expected an output folder)",
                         path=out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder ({exc.strerror})",
                         path=out) from None
    _probe_writable(out)
    lock = _take_lock(out, command)
    try:
        if not resume:
            old = earlier_results(out, results)
            if old and not overwrite:
                names = ", ".join(p.name for p in old[:3]) + (
                    f" and {len(old) - 3} more" if len(old) > 3 else "")
                raise InputError(f"holds the results of an earlier run ({names}); give "
                                 "--overwrite to replace them, or another --out",
                                 path=out)
            for path in old:
                try:
                    path.unlink()
                except OSError as exc:
                    raise InputError(f"cannot remove the earlier result {path.name} "
                                     f"({exc.strerror})", path=out) from None
        _check_room(out, expected_bytes)
        yield out
    except InputError:
        # a mistake found before anything was written leaves no folder behind
        lock.unlink(missing_ok=True)
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    finally:
        lock.unlink(missing_ok=True)
