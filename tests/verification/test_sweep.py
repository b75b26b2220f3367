"""`drapesim sweep` on Dask: a local cluster, reruns, a failing variant, an external
scheduler; `drapesim plot-sweep`."""

from __future__ import annotations

import csv
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from drapesim.cli import app

TIMING = {"wall_s", "ran_in_this_sweep"}


def _table(path: Path) -> list[dict]:
    with open(path / "sweep.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _sweep(cfg, out, *extra):
    return CliRunner().invoke(app, ["sweep", str(cfg), "--vary",
                                    "process.friction_tool_fabric=0.1,0.3", "--out",
                                    str(out), "--no-progress", *extra])


@pytest.fixture(scope="module")
def config(tiny_forming_config):
    return tiny_forming_config


def test_local_sweep_reruns_nothing_and_plots(config, tmp_path):
    out = tmp_path / "s"
    result = _sweep(config, out, "--workers", "2")
    assert result.exit_code == 0, result.output
    rows = _table(out)
    assert [r["process.friction_tool_fabric"] for r in rows] == ["0.1", "0.3"]
    assert all(r["status"] == "ok" and r["ran_in_this_sweep"] == "True" for r in rows)
    # more friction, more resistance to draw-in: more shear at the same stroke
    assert float(rows[1]["max_positive_shear_deg_10mm"]) > float(
        rows[0]["max_positive_shear_deg_10mm"])
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.parent != out}
    again = _sweep(config, out, "--workers", "2")
    assert again.exit_code == 0, again.output
    assert all(r["ran_in_this_sweep"] == "False" for r in _table(out))
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.parent != out} == stamps
    plotted = CliRunner().invoke(app, ["plot-sweep", str(out)])
    assert plotted.exit_code == 0, plotted.output
    assert (out / "sweep_boxplot.png").is_file() and (out / "sweep_max_shear.png").is_file()


def test_a_failing_variant_is_recorded_and_the_other_finishes(config, tmp_path):
    # 103.9 mm passes the config check (smaller than the hole) but not, with two
    # 0.4 mm plies, the run's own check
    out = tmp_path / "f"
    result = CliRunner().invoke(app, ["sweep", str(config), "--vary",
                                      "tools.punch_diameter_mm=100,103.9", "--out", str(out),
                                      "--workers", "2", "--no-progress"])
    assert result.exit_code == 0, result.output
    rows = {r["tools.punch_diameter_mm"]: r for r in _table(out)}
    assert rows["100"]["status"] == "ok"
    assert rows["103.9"]["status"].startswith("failed:") and "fit" in rows["103.9"]["status"]


def test_bad_vary_is_refused(config, tmp_path):
    for bad in ("mesh.element_size_mm", "mesh.element_size=5", "mesh.nonsense_key=1,2",
                "mesh.element_size_mm=-5"):
        result = CliRunner().invoke(app, ["sweep", str(config), "--vary", bad, "--out",
                                          str(tmp_path / "x"), "--no-progress"])
        assert result.exit_code == 2, (bad, result.output)
        assert len(result.stderr.strip().splitlines()) == 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_gives_the_same_table(config, tmp_path):
    dask = shutil.which("dask", path=str(Path(sys.executable).parent))
    assert dask, "the dask command comes with the distributed dependency"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads",
                               "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(address, timeout="2s") as client:
                    if client.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            assert time.time() < deadline, "the local scheduler and worker did not start"
            time.sleep(0.5)
        remote = _sweep(config, tmp_path / "r", "--scheduler", address)
        assert remote.exit_code == 0, remote.output
        local = _sweep(config, tmp_path / "l", "--workers", "1")
        assert local.exit_code == 0, local.output
        strip = [[(k, v) for k, v in r.items() if k not in TIMING] for r in _table(
            tmp_path / "r")]
        assert strip == [[(k, v) for k, v in r.items() if k not in TIMING]
                         for r in _table(tmp_path / "l")]
    finally:
        worker.terminate()
        scheduler.terminate()
        worker.wait(timeout=30)
        scheduler.wait(timeout=30)
