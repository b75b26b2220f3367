"""What the CLI and the plots say reads as written (issue 21, item 6): no markup eaten,
no emoji codes, help wrapped whole, units as in the files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from drapesim.cli import app

EXAMPLES = Path(__file__).parents[2] / "examples" / "picture_frame"


def test_brackets_in_help_are_text():
    out = CliRunner().invoke(app, ["characterise", "--help"], env={"COLUMNS": "80"}).output
    assert "([frame], [[test]])" in " ".join(out.split())
    form = CliRunner().invoke(app, ["form", "--help"], env={"COLUMNS": "80"}).output
    assert "every [checkpoint] every_min" in " ".join(form.split())


def test_help_paragraphs_are_wrapped_whole_at_80_columns():
    out = CliRunner().invoke(app, ["form", "--help"], env={"COLUMNS": "80"}).output
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= 80
    # a paragraph is refilled: no line of it ends after a word the next line continues
    # in mid-sentence with a short stub (the docstring's own line breaks are gone)
    paragraph = " ".join(line.strip() for line in lines[2:7])
    assert "shear maps, force and energy plots and summary.json to OUT" in paragraph


def test_emoji_codes_in_user_text_stay_as_written(tmp_path):
    bad = tmp_path / "a:x:b.toml"
    result = CliRunner().invoke(app, ["form", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "a:x:b.toml" in result.stderr and "❌" not in result.stderr


def test_an_element_size_at_the_arm_limit_is_allowed():
    from drapesim.scenarios.picture_frame import cruciform_mesh

    mesh, clamped, square = cruciform_mesh(0.145, 0.110, 4.375e-3, "positive")
    assert square.sum() > 0
    from drapesim.errors import InputError

    with pytest.raises(InputError, match=r"4\.4 mm is too coarse .* \(at most 4\.375 mm\)"):
        cruciform_mesh(0.145, 0.110, 4.4e-3, "positive")


def test_plots_use_the_files_unit_N_per_m(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from drapesim.characterise import calibrate, plots
    from drapesim.materials import load_material
    from drapesim.post.plots import plot_picture_frame

    cal = calibrate(EXAMPLES / "manifest.toml")
    figures = [plots.plot_tests(cal.tests, cal.averages),
               plots.plot_decomposition(cal.averages, cal.decomposition),
               plots.plot_fit(cal.averages, cal.decomposition)]
    law = load_material("fcim359").shear
    g = np.linspace(0.0, 0.8, 50)
    figures.append(plot_picture_frame(g, law.fnorm(g), law, "positive", 1.0))
    for fig in figures:
        for ax in fig.axes:
            label = ax.get_ylabel()
            if "F_" in label:
                assert "[N/m]" in label, label
    # the curves are drawn in N/m: the law's peak (about 1000 N/m at 0.5 rad) on the axis
    ax = figures[-1].axes[0]
    peak = max(float(np.max(line.get_ydata())) for line in ax.get_lines())
    assert 800.0 < peak < 1200.0  # (in N/mm it would read about 1)
