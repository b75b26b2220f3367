"""Reading a picture-frame test campaign: the manifest (TOML) and raw CSV files (spec §2)."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from drapesim.errors import InputError
from drapesim.frame_kinematics import max_displacement_mm
from drapesim.io.inputs import read_toml, validate

RAW_COLUMNS = ("displacement_mm", "force_N")
MIN_POINTS = 10


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class FrameSection(_Strict):
    frame_length_mm: float = Field(gt=0.0, le=5000.0,
                                   description="frame side, hinge to hinge, mm")
    fabric_length_mm: float = Field(gt=0.0, le=5000.0,
                                    description="side of the sheared central square, mm")

    @model_validator(mode="after")
    def _fits(self):
        if self.fabric_length_mm > self.frame_length_mm:
            raise ValueError("fabric_length_mm must not exceed frame_length_mm")
        return self


class TestEntry(_Strict):
    file: str = Field(min_length=1)
    direction: Literal["positive", "negative"]
    stitched: bool


class FabricSection(_Strict):
    name: str = Field(default="calibrated", min_length=1)
    base_material: str = Field(
        default="fcim359",
        description="material (name or file) whose tension, thickness, density, "
                    "compaction and shear gradient the calibrated material keeps: the "
                    "picture frame measures the shear law only")


class Manifest(_Strict):
    frame: FrameSection
    fabric: FabricSection = FabricSection()
    test: list[TestEntry] = Field(default_factory=list)


@dataclass(frozen=True)
class RawTest:
    """One picture-frame test as recorded."""

    file: str
    """File name as given in the manifest."""
    path: Path
    direction: str
    """"positive" or "negative" (spec §2)."""
    stitched: bool
    displacement_mm: np.ndarray
    """Cross-head displacement, shape [n], mm, non-decreasing."""
    force_N: np.ndarray
    """Cross-head force, shape [n], N."""

    @property
    def group(self) -> tuple[str, bool]:
        return (self.direction, self.stitched)


@dataclass(frozen=True)
class Campaign:
    manifest_path: Path
    frame_length_mm: float
    fabric_length_mm: float
    fabric: FabricSection
    tests: list[RawTest]


def read_raw_csv(path: Path, frame_length_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Read ``displacement_mm,force_N`` data; every defect raises InputError with its line.

    Extra columns (a time stamp, say) are ignored; blank lines and lines starting with
    ``#`` are skipped.
    """
    if not path.is_file():
        raise InputError("test file not found", path=path)
    d_limit = max_displacement_mm(frame_length_mm)
    disp: list[float] = []
    force: list[float] = []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = csv.reader(fh)
            header = None
            idx = None
            for lineno, row in enumerate(rows, start=1):
                if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = [c.strip() for c in row]
                    twice = sorted({c for c in header if c and header.count(c) > 1})
                    if twice:
                        raise InputError(f"column(s) {', '.join(twice)} appear more than "
                                         "once in the header", path=path, line=lineno)
                    missing = [c for c in RAW_COLUMNS if c not in header]
                    if missing:
                        raise InputError(
                            f"header has columns {header}, expected "
                            f"'{','.join(RAW_COLUMNS)}' (missing {', '.join(missing)})",
                            path=path, line=lineno)
                    idx = [header.index(c) for c in RAW_COLUMNS]
                    continue
                if len(row) != len(header):
                    raise InputError(f"{len(row)} fields, expected {len(header)}",
                                     path=path, line=lineno)
                values = []
                for name, i in zip(RAW_COLUMNS, idx, strict=True):
                    cell = row[i].strip()
                    try:
                        v = float(cell)
                    except ValueError:
                        raise InputError(f"{name} '{cell}' is not a number",
                                         path=path, line=lineno) from None
                    if not math.isfinite(v):
                        raise InputError(f"{name} '{cell}' is not finite",
                                         path=path, line=lineno)
                    values.append(v)
                d, f = values
                if d < 0.0:
                    raise InputError(f"negative displacement_mm {d:g} (expected ≥ 0)",
                                     path=path, line=lineno)
                if disp and d < disp[-1]:
                    raise InputError(f"displacement_mm decreases ({disp[-1]:g} → {d:g}); "
                                     "expected a monotone loading record",
                                     path=path, line=lineno)
                if d > d_limit:
                    raise InputError(f"displacement_mm {d:g} exceeds {d_limit:.1f} mm, where "
                                     f"a {frame_length_mm:g} mm frame closes completely",
                                     path=path, line=lineno)
                disp.append(d)
                force.append(f)
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file (expected CSV)", path=path) from None
    if header is None:
        raise InputError(f"empty file, expected header '{','.join(RAW_COLUMNS)}'", path=path)
    if len(disp) < MIN_POINTS:
        raise InputError(f"{len(disp)} data rows, expected at least {MIN_POINTS}", path=path)
    if disp[-1] <= disp[0]:
        raise InputError("displacement_mm never increases", path=path)
    return np.asarray(disp), np.asarray(force)


def read_campaign(manifest_path: Path) -> Campaign:
    """Read and validate a manifest and every raw file it lists (paths relative to it)."""
    manifest_path = Path(manifest_path)
    doc = validate(Manifest, read_toml(manifest_path), manifest_path)
    if not doc.test:
        raise InputError("lists no tests (expected [[test]] tables with file, direction, "
                         "stitched)", path=manifest_path)
    seen: set[str] = set()
    tests = []
    for i, entry in enumerate(doc.test):
        if entry.file in seen:
            raise InputError(f"file '{entry.file}' is listed twice", path=manifest_path,
                             field=f"test[{i}].file")
        seen.add(entry.file)
        path = (manifest_path.parent / entry.file)
        d, f = read_raw_csv(path, doc.frame.frame_length_mm)
        tests.append(RawTest(file=entry.file, path=path, direction=entry.direction,
                             stitched=entry.stitched, displacement_mm=d, force_N=f))
    return Campaign(manifest_path=manifest_path, frame_length_mm=doc.frame.frame_length_mm,
                    fabric_length_mm=doc.frame.fabric_length_mm, fabric=doc.fabric,
                    tests=tests)
