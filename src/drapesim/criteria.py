"""The quality criteria a run is judged by (spec §4), kept apart from the solver so that
the report can read them without loading the kernels."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass
class QualityLimits:
    """The run's quality criteria (spec §4): exceeded ones are warned about at the end
    of a run and marked in the report; they do not stop it."""

    kinetic_to_internal_percent: float = 5.0
    hourglass_to_internal_percent: float = 5.0
    balance_error_percent: float = 1.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def warnings(self, energy: dict) -> list[str]:
        """One sentence per criterion that ``energy`` (energy_ratio_maxima's keys)
        exceeds."""
        out = []
        for key, label, limit in (
                ("kinetic_to_internal_max_percent", "kinetic/internal energy",
                 self.kinetic_to_internal_percent),
                ("hourglass_to_internal_max_percent", "hourglass/internal energy",
                 self.hourglass_to_internal_percent),
                ("balance_error_percent", "energy balance error",
                 self.balance_error_percent)):
            value = energy.get(key)
            if value is not None and value > limit:
                out.append(f"{label} reached {value:.2f} %, above the {limit:g} % limit")
        return out
