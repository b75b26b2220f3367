"""Property-based tests of the readers: whatever a file holds, a reader returns a value or
raises the tool's own InputError — never another exception (which the command line would
show as a traceback).

Inputs are generated two ways: arbitrary text/bytes, and mutations of a valid file
(cells replaced, lines dropped or duplicated, keys renamed, values of the wrong type),
which reach much deeper into the readers than random noise does.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drapesim.characterise.reader import read_campaign, read_raw_csv
from drapesim.checkpoint import read_checkpoint
from drapesim.config import load_form_config
from drapesim.errors import InputError
from drapesim.materials import fabric_to_dict, load_material
from drapesim.post.compare import read_grid_csv

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

GRID = "row,col,x_mm,y_mm,z_mm\n" + "".join(f"{r},{c},{10.0 * c:.1f},{10.0 * r:.1f},0.5\n"
                                            for r in range(3) for c in range(3))
RAW = "displacement_mm,force_N\n" + "".join(f"{0.5 * i:.1f},{0.2 * i:.2f}\n"
                                            for i in range(30))

cells = st.one_of(st.sampled_from(["", "nan", "inf", "-1", "1e400", "abc", " ", "0x10",
                                   "1,5", "\"3\"", "-0", "999999999999"]),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.integers(-10**6, 10**6).map(str), st.text(max_size=6))


@st.composite
def mutated_csv(draw, base: str) -> str:
    """A valid CSV with a few cells, lines or the header changed."""
    lines = base.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["cell", "drop", "dup", "swap", "fields"]))
        parts = lines[i].split(",")
        if action == "cell":
            parts[draw(st.integers(0, len(parts) - 1))] = draw(cells)
            lines[i] = ",".join(parts)
        elif action == "drop" and len(lines) > 1:
            del lines[i]
        elif action == "dup":
            lines.insert(i, lines[i])
        elif action == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        else:
            lines[i] = ",".join(parts[:draw(st.integers(0, len(parts)))]
                                + draw(st.lists(cells, max_size=2)))
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\n\n", "\r\n"]))


any_text = st.one_of(st.text(max_size=300), st.binary(max_size=300))


def _write(path: Path, content) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_bytes(content.encode("utf-8", errors="surrogatepass"))
    return path


def _only_input_errors(read, path: Path) -> None:
    try:
        read(path)
    except InputError as exc:
        assert len(str(exc).strip().splitlines()) == 1, str(exc)


@SETTINGS
@given(content=st.one_of(any_text, mutated_csv(GRID)))
def test_grid_reader_raises_only_input_errors(tmp_path, content):
    _only_input_errors(read_grid_csv, _write(tmp_path / "grid.csv", content))


@SETTINGS
@given(content=st.one_of(any_text, mutated_csv(RAW)))
def test_raw_test_reader_raises_only_input_errors(tmp_path, content):
    _only_input_errors(lambda p: read_raw_csv(p, 145.0), _write(tmp_path / "t.csv", content))


# --- TOML documents: valid ones with values replaced by others of any type ---------------
toml_values = st.recursive(
    st.one_of(st.booleans(), st.integers(-10**9, 10**9),
              st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=10)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(min_size=1, max_size=8), inner,
                                            max_size=3)),
    max_leaves=6)


def _paths(doc: dict, prefix=()) -> list[tuple]:
    out = []
    for k, v in doc.items():
        out.append(prefix + (k,))
        if isinstance(v, dict):
            out.extend(_paths(v, prefix + (k,)))
    return out


@st.composite
def mutated_doc(draw, base: dict) -> dict:
    import copy

    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["value", "delete", "rename", "add"]))
        if action == "value":
            parent[path[-1]] = draw(toml_values)
        elif action == "delete":
            del parent[path[-1]]
        elif action == "rename":
            parent[path[-1] + draw(st.sampled_from(["s", "_m", "x"]))] = parent.pop(path[-1])
        else:
            parent[draw(st.text(min_size=1, max_size=8))] = draw(toml_values)
    return doc


def _toml_text(doc: dict) -> str | None:
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return None  # not representable in TOML (e.g. a None); nothing to test


CONFIG_DOC = {"mesh": {"element_size_mm": 20.0},
              "tools": {"punch_diameter_mm": 100.0, "hole_diameter_mm": 104.0,
                        "hole_edge_radius_mm": 5.0},
              "process": {"punch_stroke_mm": 50.0, "frames_mm": [10.0, 50.0],
                          "friction_tool_fabric": 0.2, "friction_fabric_fabric": 0.3,
                          "blank_holder_force": [[0.0, 1200.0], [50.0, 600.0]]},
              "blank": {"size_mm": 300.0, "plies": 2, "orientation_deg": [0.0, 90.0]},
              "material": {"name": "fcim359"}, "numerics": {"time_step_safety": 0.9},
              "checkpoint": {"every_min": 10.0}}


@SETTINGS
@given(content=st.one_of(any_text, mutated_doc(CONFIG_DOC).map(_toml_text)))
def test_config_reader_raises_only_input_errors(tmp_path, content):
    if content is None:
        return
    _only_input_errors(load_form_config, _write(tmp_path / "c.toml", content))


MATERIAL_DOC = fabric_to_dict(load_material("fcim359"))


@SETTINGS
@given(content=st.one_of(any_text, mutated_doc(MATERIAL_DOC).map(_toml_text)))
def test_material_reader_raises_only_input_errors(tmp_path, content):
    if content is None:
        return
    path = _write(tmp_path / "m.toml", content)
    try:
        fabric = load_material(path)
    except InputError:
        return
    # what it accepts is a usable law: finite F_norm over the range it is used in
    assert all(math.isfinite(float(fabric.shear.fnorm(g))) for g in np.linspace(-1, 1, 9))


MANIFEST_DOC = {"frame": {"frame_length_mm": 145.0, "fabric_length_mm": 110.0},
                "test": [{"file": "t1.csv", "direction": "positive", "stitched": True}]}


@SETTINGS
@given(content=st.one_of(any_text, mutated_doc(MANIFEST_DOC).map(_toml_text)),
       raw=st.one_of(st.just(RAW), mutated_csv(RAW)))
def test_manifest_reader_raises_only_input_errors(tmp_path, content, raw):
    if content is None:
        return
    _write(tmp_path / "t1.csv", raw)
    _only_input_errors(read_campaign, _write(tmp_path / "manifest.toml", content))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.binary(max_size=400))
def test_checkpoint_reader_raises_only_input_errors(tmp_path, content):
    # a zip header first reaches the archive parser, not only the magic-number check
    _only_input_errors(read_checkpoint, _write(tmp_path / "checkpoint.npz",
                                               b"PK\x03\x04" + content))
