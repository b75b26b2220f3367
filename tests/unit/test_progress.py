"""The progress display degrades gracefully (issue 21): plain lines in a log, no cut-off
fields on a narrow terminal."""

from __future__ import annotations

import io
import re

from rich.console import Console

from drapesim import solver
from drapesim.solver import EnergySample, _Progress

ENERGY = EnergySample(time_s=0.0, external_J=1.0, kinetic_J=0.01, stored_J=1.0,
                      hourglass_J=0.0, dissipated_J=0.0)


def test_a_log_gets_plain_lines_and_no_control_codes(monkeypatch):
    monkeypatch.setattr(solver, "PLAIN_PROGRESS_EVERY_S", 0.0)
    sink = io.StringIO()
    bar = _Progress(697_224, "forming", console=Console(file=sink, width=80))
    # the first update (after the kernels compiled) only starts the clock: the rate and
    # the ETA count from it
    for done in (1, 50_000, 400_000, 697_224):
        bar.update(done, 1e-3 * done / 2789, ENERGY)
    bar.close()
    text = sink.getvalue()
    assert "\x1b" not in text and "\r" not in text
    lines = text.strip().splitlines()
    assert len(lines) == 3
    assert lines[-1].startswith("forming: 100.0 % (697,224 of 697,224 steps")
    # no kinetic/internal ratio over the first 10 % of the run (spec §4), then the ratio
    assert "K/U -," in lines[0] and "K/U 1.00 %" in lines[1]
    eta = lines[0].split("ETA ")[1]
    assert int(eta.split(":")[0]) == 0  # hours: a fast test, not a week


def test_a_narrow_terminal_shows_fewer_fields_uncut():
    sink = io.StringIO()
    console = Console(file=sink, width=80, force_terminal=True, color_system=None)
    bar = _Progress(697_224, "forming", console=console)
    bar.update(1, 0.0, ENERGY)
    bar.update(56_000, 0.02, ENERGY)
    bar.close()
    # the last frame of the live display, control codes removed
    frames = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "\n", sink.getvalue()).split("\n")
    shown = [f for f in frames if "forming" in f][-1]
    assert len(shown) <= 80
    assert "…" not in shown and "ETA" in shown and "8%" in shown
