"""Result files are written atomically; a reused folder loses its old summary first."""

from __future__ import annotations

import pytest

from drapesim.io.results import atomic_write, prepare_out_dir, write_json, write_text


def test_a_write_that_fails_midway_leaves_the_old_file_and_no_temporary(tmp_path):
    target = write_text(tmp_path / "curve.csv", "old\n")

    def half_then_crash(tmp):
        tmp.write_text("new but trunc")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, half_then_crash)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.csv"]


def test_a_write_that_fails_before_the_first_file_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "summary.json", lambda tmp: (_ for _ in ()).throw(
            KeyboardInterrupt()))
    assert list(tmp_path.iterdir()) == []


def test_reusing_a_folder_removes_the_old_summary_first(tmp_path):
    write_json(tmp_path / "summary.json", {"steps": 1})
    write_text(tmp_path / "curve.csv", "kept until overwritten\n")
    prepare_out_dir(tmp_path)
    assert not (tmp_path / "summary.json").exists()
    assert (tmp_path / "curve.csv").exists()


def test_non_finite_numbers_never_reach_a_summary(tmp_path):
    with pytest.raises(ValueError):
        write_json(tmp_path / "summary.json", {"rmse_percent": float("nan")})
    assert not (tmp_path / "summary.json").exists()


def test_results_get_the_usual_permissions_not_the_temporary_files(tmp_path):
    import os

    umask = os.umask(0)
    os.umask(umask)
    path = write_text(tmp_path / "summary.json", "{}\n")
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
