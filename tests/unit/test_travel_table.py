"""The punch's prescribed motion as a table of travels ([[tool]] travel_table)."""

from __future__ import annotations

import csv
import tomllib

import numpy as np
import pytest

from drapesim.config import FormConfig
from drapesim.forming.motion import TableMotion
from drapesim.materials import load_material
from drapesim.scenarios import hemisphere as hs

TABLE = [[0.0, 0.0], [4.0, 0.5], [8.0, 3.0], [12.0, 5.0]]
"""[time_ms, travel_mm]: slow, fast, slower again."""


def _config(table=TABLE, **process):
    return {"mesh": {"element_size_mm": 20.0}, "blank": {"plies": 1},
            "process": {"punch_stroke_mm": 5.0, "frames_mm": [3.0, 5.0], **process},
            "tool": [{"role": "punch", "shape": "hemisphere", "diameter_mm": 100.0,
                      "travel_table": table}]}


def test_the_motion_goes_through_the_rows_monotone_and_its_speed_is_its_derivative():
    clamp = 1e-3
    m = TableMotion.of_table(TABLE, clamp)
    assert m.duration_s == pytest.approx(clamp + 12e-3, rel=1e-15)
    for t_ms, u_mm in TABLE:
        assert m.offset_m(clamp + t_ms * 1e-3) == pytest.approx(u_mm * 1e-3, abs=1e-15)
    t = np.linspace(clamp, m.duration_s, 3001)
    u = np.array([m.offset_m(x) for x in t])
    assert np.all(np.diff(u) >= 0.0), "the punch never backs off"
    assert m.offset_m(0.5 * clamp) == 0.0 and m.offset_m(1.0) == 0.005
    # the speed is the travel's derivative (central differences, away from the ends)
    inner = np.linspace(clamp + 1e-4, m.duration_s - 1e-4, 401)
    step = 1e-8
    numeric = [(m.offset_m(x + step) - m.offset_m(x - step)) / (2 * step) for x in inner]
    speed = [m.velocity_m_per_s(x) for x in inner]
    np.testing.assert_allclose(speed, numeric, rtol=1e-5, atol=1e-6)
    # the frames' times: the inverse of the travel
    assert m.offset_m(m.time_at(3e-3)) == pytest.approx(3e-3, abs=1e-12)


@pytest.mark.parametrize("change, message", [
    ({"table": [[1.0, 0.0], [12.0, 5.0]]}, "starts with"),
    ({"table": [[0.0, 0.0], [8.0, 3.0], [6.0, 4.0], [12.0, 5.0]]}, "times must increase"),
    ({"table": [[0.0, 0.0], [8.0, 3.0], [10.0, 2.0], [12.0, 5.0]]}, "must not decrease"),
    ({"table": [[0.0, 0.0], [12.0, 4.0]]}, "must agree"),
    ({"punch_time_ms": 20.0}, "leave punch_time_ms out"),
])
def test_a_bad_table_is_refused(change, message):
    table = change.pop("table", TABLE)
    with pytest.raises(ValueError, match=message):
        FormConfig.model_validate(_config(table, **change))


def test_a_run_follows_its_table_and_keeps_its_energy_account(tmp_path):
    config = FormConfig.model_validate(_config())
    out = tmp_path / "run"
    summary = hs.run(config, load_material("fcim359"), out, progress=False)
    assert [f["punch_mm"] for f in summary["frames"]] == [3.0, 5.0]
    assert summary["punch_time_s"] == pytest.approx(12e-3, rel=1e-12)
    assert summary["energy"]["balance_error_percent"] < 1.0
    # the recorded punch travel is the table's motion at the recorded times
    motion = hs.build(config, load_material("fcim359")).motion
    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    for row in rows[::25]:
        assert float(row["punch_mm"]) == pytest.approx(
            motion.offset_m(float(row["time_s"])) * 1e3, rel=1e-5, abs=1e-9)
    assert float(rows[-1]["punch_mm"]) == pytest.approx(5.0, abs=0.05)
    # the run's resolved configuration reruns it (its punch phase written out)
    written = tomllib.loads((out / "config.toml").read_text())
    assert written["process"]["punch_time_ms"] == 12.0
    assert written["tool"][0]["travel_table"] == TABLE
