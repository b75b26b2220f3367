"""docs/api.md's worked example runs as written (issue 21, item 7): every ```python
block, in order, in one namespace, in an empty folder."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).parents[2] / "docs" / "api.md"


def test_the_api_page_runs_as_written(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 5, "the page lost its example"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), namespace)  # noqa: S102 (our own page)
    out = capsys.readouterr().out
    assert "names no config key" in out and "max shear" in out
    assert (tmp_path / "run" / "summary.json").is_file()
    assert (tmp_path / "shear_ply1_10mm_notebook.png").stat().st_size > 1000
