"""Bad input to `drapesim characterise`: one line naming the file (and line), exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from drapesim.cli import app

GOOD_CSV = "displacement_mm,force_N\n" + "".join(f"{0.5 * i:.1f},{0.2 * i:.2f}\n"
                                                  for i in range(40))
MANIFEST = """[frame]
frame_length_mm = {frame}
fabric_length_mm = {fabric}
{tests}
"""
TEST = '[[test]]\nfile = "{file}"\ndirection = "positive"\nstitched = true\n'


def _write(tmp_path, csv_text=GOOD_CSV, frame="145.0", fabric="110.0", tests=None):
    (tmp_path / "t1.csv").write_text(csv_text)
    tests = TEST.format(file="t1.csv") if tests is None else tests
    path = tmp_path / "manifest.toml"
    path.write_text(MANIFEST.format(frame=frame, fabric=fabric, tests=tests))
    return path


CASES = {
    "missing raw file": (dict(tests=TEST.format(file="nope.csv")), ["nope.csv", "not found"]),
    "missing column": (dict(csv_text="displacement_mm\n1\n2\n"), ["t1.csv", "line 1",
                                                                  "force_N"]),
    "wrong columns": (dict(csv_text="disp_in,force_lbf\n1,2\n"), ["t1.csv", "line 1",
                                                                  "displacement_mm"]),
    "non-numeric cell": (dict(csv_text=GOOD_CSV.replace("2.0,0.80", "2.0,abc")),
                         ["t1.csv", "line 6", "'abc'"]),
    "decreasing displacement": (dict(csv_text=GOOD_CSV.replace("2.5,1.00", "1.5,1.00")),
                                ["t1.csv", "line 7", "decreases"]),
    "too few fields": (dict(csv_text=GOOD_CSV.replace("3.0,1.20", "3.0")),
                       ["t1.csv", "line 8", "fields"]),
    "empty csv": (dict(csv_text=""), ["t1.csv", "empty"]),
    "no tests": (dict(tests=""), ["manifest.toml", "no tests"]),
    "zero frame length": (dict(frame="0.0"), ["manifest.toml", "frame.frame_length_mm"]),
    "negative fabric length": (dict(fabric="-110.0"), ["manifest.toml",
                                                       "frame.fabric_length_mm"]),
    "fabric larger than frame": (dict(fabric="200.0"), ["manifest.toml", "frame"]),
    "length as text": (dict(frame='"145 mm"'), ["manifest.toml", "frame.frame_length_mm"]),
    "bad direction": (dict(tests=TEST.format(file="t1.csv").replace("positive", "pos")),
                      ["manifest.toml", "test[0].direction"]),
    "beyond frame closure": (dict(csv_text=GOOD_CSV + "90.0,1.0\n"), ["t1.csv", "line 42",
                                                                       "closes"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_one_line_exit_2(tmp_path, case):
    kwargs, needles = CASES[case]
    manifest = _write(tmp_path, **kwargs)
    result = CliRunner().invoke(app, ["characterise", str(manifest), "--out",
                                      str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert not (tmp_path / "out").exists(), "no half-written results"


def test_missing_manifest(tmp_path):
    result = CliRunner().invoke(app, ["characterise", str(tmp_path / "none.toml")])
    assert result.exit_code == 2
    assert "none.toml" in result.stderr and "not found" in result.stderr


def test_real_process_prints_no_traceback(tmp_path):
    manifest = _write(tmp_path, csv_text="displacement_mm,force_N\n1,x\n")
    proc = subprocess.run([sys.executable, "-m", "drapesim", "characterise", str(manifest)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "line 2" in proc.stderr


def test_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.startswith("drapesim ")


def test_output_cut_short_by_a_closed_pipe_prints_no_traceback():
    """`drapesim material | head -1`: the reader goes away; no traceback follows."""
    proc = subprocess.Popen([sys.executable, "-m", "drapesim", "material"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the command writes anything: its first write fails
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err


def test_a_picture_frame_instability_is_reported_without_a_punch(capsys, tmp_path):
    # the picture frame's last good state has a time and no punch travel: the report
    # says its time (it raised a KeyError, a traceback, before)
    from types import SimpleNamespace

    import typer

    from drapesim import cli

    exc = SimpleNamespace(step=129, time_s=2.24e-4, problem="energy is being created",
                          where="fastest at node 1788", cause="the time step exceeds it",
                          remedy="lower the safety", last_good={"step": 100,
                                                                "time_s": 1.5e-4},
                          kept=["last_good.vtu", "checkpoint.npz"])
    with pytest.raises(typer.Exit) as stop:
        cli._report_unstable(exc, tmp_path)
    assert stop.value.exit_code == 3
    err = capsys.readouterr().err
    assert "last good state: step 100 (t = 0.15 ms)" in err
    assert "punch" not in err
