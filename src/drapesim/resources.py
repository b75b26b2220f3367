"""What a run will need before it allocates anything: memory and disk (issue 21).

The estimates are per element and measured (docs/benchmarks.md, "Memory"): building a
forming model and stepping it peaks at 1.6–1.9 kB per element above the interpreter
(3 and 2 mm elements, 20,000 and 45,000 elements), so 2.5 kB is taken with a margin;
the interpreter with numpy, numba and the compiled kernels holds about 200 MiB.
"""

from __future__ import annotations

import math
import os

from drapesim.errors import InputError

BYTES_PER_ELEMENT = 2500
"""Peak memory per membrane element of a run (model, state, contact, scratch, output)."""

BASE_BYTES = 250 * 2**20
"""The interpreter, numpy, numba and the compiled kernels."""

OUTPUT_BYTES_PER_ELEMENT_FRAME = 250
"""A frame's VTU, grid CSV and maps per element (measured: 7.5 and 10 mm runs)."""

CHECKPOINT_BYTES_PER_ELEMENT = 700


def available_memory_bytes() -> int | None:
    """Memory the system can give a new process now (Linux MemAvailable), else the
    physical memory; None when neither can be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def run_memory_bytes(elements: int) -> int:
    return BASE_BYTES + BYTES_PER_ELEMENT * int(elements)


def check_memory(elements: int, element_size_mm: float, *, force: bool = False,
                 available_bytes: int | None = None, what: str = "--element-size") -> None:
    """Refuse (InputError) a model of ``elements`` elements that would not fit in the
    available memory, naming the estimate and the finest element size that fits
    (elements scale as 1/size²). ``force`` skips the check."""
    if force:
        return
    available = available_memory_bytes() if available_bytes is None else available_bytes
    if available is None:
        return
    need = run_memory_bytes(elements)
    if need <= available:
        return
    room = max(available - BASE_BYTES, 1)
    finest_mm = element_size_mm * math.sqrt(BYTES_PER_ELEMENT * elements / room)
    raise InputError(
        f"{what} {element_size_mm:g} mm needs about {need / 2**30:.1f} GiB "
        f"({elements:,} elements) but {available / 2**30:.1f} GiB is available; the "
        f"finest element size that fits is about {_round_up(finest_mm)} mm (--force to "
        "try anyway)")


def _round_up(value_mm: float) -> str:
    """Three significant digits, rounded up (a size that fits, not one just below)."""
    if value_mm <= 0 or not math.isfinite(value_mm):
        return f"{value_mm:g}"
    exponent = math.floor(math.log10(value_mm)) - 2
    step = 10.0 ** exponent
    return f"{math.ceil(value_mm / step - 1e-9) * step:.{max(0, -exponent)}f}"


def output_bytes(elements: int, frames: int, checkpoint: bool = True) -> int:
    """Expected size of a run's results (fixed plots and tables plus per element)."""
    return (2 * 2**20 + OUTPUT_BYTES_PER_ELEMENT_FRAME * int(elements) * int(frames)
            + (CHECKPOINT_BYTES_PER_ELEMENT * int(elements) if checkpoint else 0))
