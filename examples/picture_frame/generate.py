"""Generate the SYNTHETIC example picture-frame campaign in this folder.

The data are not measurements: every raw file is computed from the FCIM359 law shipped
with drapesim (spec §2–3), with per-specimen force scatter (3 %), small misalignment
offsets (0.008 rad), load-cell noise (0.3 N) and one planted outlier per direction.
Run: ``python examples/picture_frame/generate.py`` (fixed seed, so the files repeat).
"""

from pathlib import Path

import numpy as np

from drapesim.characterise.synthetic import campaign_plan, write_campaign
from drapesim.materials import load_material

SEED = 359


def main() -> None:
    here = Path(__file__).parent
    for old in here.glob("*.csv"):
        old.unlink()
    rng = np.random.default_rng(SEED)
    law = load_material("fcim359").shear
    tests = campaign_plan(rng, stitched_per_direction=12, unstitched_per_direction=3,
                          outliers_per_direction=1)
    manifest = write_campaign(here, law, tests, rng)
    print(f"wrote {len(tests)} synthetic tests and {manifest}")


if __name__ == "__main__":
    main()
