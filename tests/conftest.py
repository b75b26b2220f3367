"""Shared fixtures: the default material and synthetic picture-frame campaigns."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from drapesim.characterise.synthetic import campaign_plan, write_campaign  # noqa: E402
from drapesim.materials import load_material  # noqa: E402


@pytest.fixture(scope="session")
def fcim359():
    return load_material("fcim359")


def make_campaign(directory, seed: int, *, outliers_per_direction: int = 2,
                  unstitched_per_direction: int = 2):
    """12 stitched tests a direction with planted outliers, plus unstitched tests."""
    rng = np.random.default_rng(seed)
    law = load_material("fcim359").shear
    tests = campaign_plan(rng, stitched_per_direction=12,
                          unstitched_per_direction=unstitched_per_direction,
                          outliers_per_direction=outliers_per_direction)
    # shuffle so that the outliers are not simply the last files of the manifest
    order = rng.permutation(len(tests))
    tests = [tests[i] for i in order]
    manifest = write_campaign(directory, law, tests, rng)
    return manifest, tests


TINY_FORMING_TOML = """
[mesh]
element_size_mm = 20.0
[process]
punch_stroke_mm = 10.0
frames_mm = [10.0]
punch_time_ms = 10.0
blank_holder_force = [[0.0, 1200.0], [10.0, 1000.0]]
"""


@pytest.fixture(scope="session")
def tiny_forming_config(tmp_path_factory):
    """A forming configuration that runs in seconds (20 mm elements, 10 mm stroke in
    10 ms): for tests of files, tables and plumbing, not of physics."""
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text(TINY_FORMING_TOML)
    return path


TWO_FRAME_FORMING_TOML = """
[mesh]
element_size_mm = 20.0
[blank]
plies = 2
[process]
punch_stroke_mm = 10.0
frames_mm = [5.0, 10.0]
punch_time_ms = 10.0
blank_holder_force = [[0.0, 1200.0], [10.0, 1000.0]]
"""


@pytest.fixture(scope="session")
def two_frame_forming_config(tmp_path_factory):
    """The tiny forming case with frames at 5 and 10 mm (file names, interruption
    between frames)."""
    path = tmp_path_factory.mktemp("two_frames") / "tiny2.toml"
    path.write_text(TWO_FRAME_FORMING_TOML)
    return path
