"""Which code a run ran on (drapesim.provenance), kept per session of a resumed run."""

from __future__ import annotations

import shutil
import subprocess

from drapesim.provenance import PACKAGE_DIR, code_label, code_version
from drapesim.run import UNKNOWN_CODE, Harness
from drapesim.sweep import headline


def _git(*args):
    return subprocess.run(["git", "-C", str(PACKAGE_DIR), *args], capture_output=True,
                          text=True, check=False)


def test_the_code_record_names_the_checkouts_commit_or_none():
    record = code_version()
    assert record["version"] and len(record["kernel_sources"]) == 16
    tracked = shutil.which("git") and _git(
        "ls-files", "--error-unmatch", str(PACKAGE_DIR / "__init__.py")).returncode == 0
    if tracked:  # an editable install in a clone (the development set-up, CI)
        assert record["commit"] == _git("rev-parse", "HEAD").stdout.strip()
        dirty = bool(_git("status", "--porcelain", "--untracked-files=no", "--",
                          str(PACKAGE_DIR)).stdout.strip())
        assert record["modified"] is dirty
        assert code_label(record).startswith(record["commit"][:12])
    else:  # an installed package: no commit to name
        assert record["commit"] is None and record["modified"] is None
        assert record["kernel_sources"] in code_label(record)


def test_a_resumed_run_appends_its_session_to_the_checkpoints_record(tmp_path):
    harness = Harness(tmp_path, "test", "digest", lambda solver: ({}, {}))
    assert harness.code == [code_version()]
    earlier = {"version": "0.0.9", "kernel_sources": "0" * 16, "commit": "a" * 40,
               "modified": True}
    harness.resume_from({"run_wall_s": 12.5, "code": [earlier]})
    assert harness.earlier_wall_s == 12.5
    assert harness.code == [earlier, code_version()]
    harness.resume_from({"run_wall_s": 1.0})  # a checkpoint from before the record
    assert harness.code == [UNKNOWN_CODE, code_version()]
    summary = {"wall_s": 1.0, "energy": {"kinetic_to_internal_max_percent": 1.0,
                                         "balance_error_percent": 0.1},
               "frames": [], "code": [earlier, earlier]}
    assert headline(summary)["code"] == "aaaaaaaaaaaa+modified then aaaaaaaaaaaa+modified"
