"""The run harness every scenario runs through: the run folder's checkpoints, the
signals that stop a run with one, the instability diagnostic, and the resume checks.

A checkpoint is the solver's State (drapesim.state, its stages' parts included) and its
Control (drapesim.control) serialised. A scenario builds its case and solver and hands
the harness three things: ``kind`` (the
name its checkpoints carry), a ``payload(solver) -> (arrays, meta)`` callback with what
it needs besides the solver's own state (its recorder's histories and frames), and, on
an instability, the pieces of the last good state worth keeping. The harness writes
``checkpoint.npz`` at the start, at the scenario's chosen steps, every so many minutes
and on SIGINT/SIGTERM (then raises RunInterrupted), ``failure.json`` on
SimulationUnstable, and deletes the checkpoint once the run is complete.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numba
import numpy as np

from drapesim.checkpoint import CHECKPOINT_NAME, read_checkpoint, text_digest, write_checkpoint
from drapesim.errors import InputError
from drapesim.provenance import code_version

FAILURE_NAME = "failure.json"
"""The diagnostic of a run stopped as unstable."""

UNKNOWN_CODE = {"version": None, "kernel_sources": None, "commit": None, "modified": None}
"""The code record of a session that a checkpoint of an older version did not keep."""


def inputs_digest(out: Path, names) -> str:
    """SHA-256 of the run's input files kept in ``out`` (texts, in order)."""
    return text_digest(*((Path(out) / n).read_text(encoding="utf-8") for n in names))


class Harness:
    """Checkpoints, signals and failure diagnostics of one run in folder ``out``.

    ``earlier_wall_s``: the wall time of the sessions before a resume (s)."""

    def __init__(self, out: Path, kind: str, inputs_sha256: str,
                 payload: Callable, *, earlier_wall_s: float = 0.0):
        self.out = Path(out)
        self.kind = kind
        self.inputs_sha256 = inputs_sha256
        self.payload = payload
        self.earlier_wall_s = earlier_wall_s
        self.wall0 = time.perf_counter()
        self.code: list[dict] = [code_version()]
        """The code of each session of the run, in order (drapesim.provenance)."""

    def resume_from(self, meta: dict) -> None:
        """Continue the account of a run resumed from a checkpoint's ``meta``: its wall
        time and its sessions' code, this session's appended (a checkpoint written
        before the record existed counts as one session of unknown code)."""
        self.earlier_wall_s = float(meta["run_wall_s"])
        earlier = meta.get("code") or [UNKNOWN_CODE]
        self.code = [*earlier, code_version()]

    def wall_s(self) -> float:
        """Wall time of the run so far, every session counted (s)."""
        return self.earlier_wall_s + time.perf_counter() - self.wall0

    def write(self, solver, reason: str) -> Path:
        """Write the checkpoint: the solver's State and its Control (``describe()``),
        plus the scenario's payload."""
        arrays, scalars = solver.checkpoint_data()
        extra_arrays, extra_meta = self.payload(solver)
        arrays.update(extra_arrays)
        meta = {"kind": self.kind, "reason": reason, "inputs_sha256": self.inputs_sha256,
                "threads": numba.get_num_threads(), "solver": scalars,
                "control": solver.control.describe(), **extra_meta,
                "run_wall_s": self.wall_s(), "code": self.code}
        return write_checkpoint(self.out / CHECKPOINT_NAME, arrays, meta)

    def attach(self, solver, *, at_steps=(), every_min: float = 0.0,
               resumed: bool = False) -> None:
        """Checkpoint ``solver`` at the given steps and every ``every_min`` minutes (0:
        not by the clock); a new run writes one at once, so that a run that fails early
        still leaves one."""
        solver.checkpoint_steps = set(at_steps)
        solver.checkpoint_every_s = 60.0 * every_min if every_min > 0 else None
        solver.checkpointer = self.write
        if not resumed:
            solver.checkpoint_now("start")

    @contextmanager
    def signals(self, solver):
        """SIGINT and SIGTERM ask the solver to checkpoint and stop at the next step
        boundary (RunInterrupted); a second one stops at once (the default handlers are
        back), leaving the last checkpoint as it was. Only in the main thread."""
        handlers = {}
        if threading.current_thread() is threading.main_thread():
            def _stop(signum, _frame):
                solver.stop_signal = signum
                for sig_, old_ in handlers.items():
                    signal.signal(sig_, old_)
                sys.stderr.write(f"\n{signal.Signals(signum).name}: writing a checkpoint at "
                                 "the next step (Ctrl-C again stops at once without one)\n")

            for sig in (signal.SIGINT, signal.SIGTERM):
                handlers[sig] = signal.signal(sig, _stop)
        try:
            yield
        finally:
            for sig, old in handlers.items():
                signal.signal(sig, old)

    def write_failure(self, solver, exc, keep: Callable | None = None, *,
                      extra: dict | None = None, last_good_extra: dict | None = None
                      ) -> None:
        """After an instability: ``keep(out) -> [file names]`` writes what is worth
        keeping of the last good state; failure.json gets the solver's diagnostic, the
        scenario's ``extra`` words for where it stood (and ``last_good_extra`` for the
        last good state) and the list of kept files, the checkpoint included. Sets
        exc.kept and exc.last_good."""
        from drapesim.io.results import write_json

        kept = list(keep(self.out)) if keep is not None and solver.last_good_step >= 0 else []
        if (self.out / CHECKPOINT_NAME).is_file():
            kept.append(CHECKPOINT_NAME)
        last_good = {"step": solver.last_good_step, "time_s": solver.last_good_time_s,
                     **(last_good_extra or {})}
        exc.kept = [str(self.out / k) for k in kept]
        exc.last_good = last_good
        write_json(self.out / FAILURE_NAME, {**exc.diagnostic(), **(extra or {}),
                                             "last_good": last_good, "kept": kept,
                                             "code": self.code})

    def complete(self) -> None:
        """The run is complete: its checkpoint is no longer needed."""
        (self.out / CHECKPOINT_NAME).unlink(missing_ok=True)


def read_resumable(out: Path, kind: str, inputs: tuple[str, ...], digest: Callable,
                   what: str) -> tuple[dict[str, np.ndarray], dict]:
    """The checkpoint of the interrupted run in ``out``, checked: the folder exists, the
    run is not complete, the checkpoint is of ``kind``, the input files are there and
    unchanged (``digest(out)`` against the checkpoint's). ``what`` names the command
    in the messages (``drapesim form``)."""
    out = Path(out)
    if not out.is_dir():
        raise InputError(f"not found (expected the folder of an interrupted {what} run)",
                         path=out)
    if (out / "summary.json").is_file():
        # (a checkpoint beside it is one the finished run did not get to delete)
        raise InputError("this run is complete (summary.json written); nothing to resume",
                         path=out)
    arrays, meta = read_checkpoint(out / CHECKPOINT_NAME)
    if meta.get("kind") != kind:
        raise InputError(f"checkpoint of a '{meta.get('kind')}' run, expected a {what} run",
                         path=out / CHECKPOINT_NAME)
    for name in inputs:
        if not (out / name).is_file():
            raise InputError(f"{name} of the run is missing (needed to resume)", path=out)
    if digest(out) != meta.get("inputs_sha256"):
        raise InputError(f"{' or '.join(inputs)} changed since the checkpoint was "
                         "written; restore them or start a new run", path=out)
    (out / FAILURE_NAME).unlink(missing_ok=True)
    return arrays, meta
