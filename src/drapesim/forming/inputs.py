"""What a forming run keeps beside its results to resume or rerun it: the resolved
configuration, the material, copies of its tool files, and their digest."""

from __future__ import annotations

import math

from drapesim.config import FormConfig
from drapesim.errors import InputError
from drapesim.forming.motion import LEGACY_PUNCH_TIME_S, default_punch_time_s, punch_table
from drapesim.forming.setup import implicit_sweeps, yarn_modulus_factor
from drapesim.materials import Fabric

RUN_INPUTS = ("config.toml", "material.toml")
"""Inputs a forming run keeps beside its results (what resumes or reruns it)."""

def run_tool_files(config: FormConfig) -> list[tuple[str, str]]:
    """(name in the run folder, source path) of each surface file the tools read: a run
    keeps a copy beside its results (tool_<role>.<ext>), so that it resumes and reruns
    without the original."""
    from pathlib import Path

    return [(f"tool_{e.role}{Path(e.file).suffix.lower()}", e.file)
            for e in config.tool if e.file is not None]


def ply_material_files(config: FormConfig, fabric: Fabric) -> list[tuple[int, str, str]]:
    """(ply index, name in the run folder, text) of the material of each ply that
    [[plies]] gives one: the run keeps it as material_ply<k>.toml (k from 1, the top)."""
    from drapesim.forming.setup import ply_fabrics
    from drapesim.materials import fabric_to_toml

    fabrics = ply_fabrics(config, fabric)
    return [(k, f"material_ply{k + 1}.toml", fabric_to_toml(fabrics[k]))
            for k, ply in enumerate(config.layup()) if ply.material is not None]


def render_run_inputs(config: FormConfig, fabric: Fabric) -> tuple[str, str]:
    """Texts of config.toml (the resolved configuration: what reruns the case, its tool
    files and ply materials named by their copies in the run folder) and material.toml
    (the material as used), in the order of RUN_INPUTS."""
    import tomli_w

    from drapesim.materials import fabric_to_toml

    data = resolved_config(config, fabric).model_dump(exclude_none=True)
    # (the files of runs without [[tool]] or [[plies]] stay as they were)
    if not config.tool:
        data.pop("tool")
    else:
        copies = iter(run_tool_files(config))
        for entry in data["tool"]:
            if "file" in entry:
                entry["file"] = next(copies)[0]
    if not config.plies:
        data.pop("plies")
    else:
        for k, name, _ in ply_material_files(config, fabric):
            data["plies"][k]["material"] = name
    return ("# resolved configuration of this run (drapesim form)\n" + tomli_w.dumps(data),
            fabric_to_toml(fabric))


def resolved_config(config: FormConfig, fabric: Fabric) -> FormConfig:
    """``config`` with the defaults that are computed from other keys and the material
    written out (the punch time, the yarn modulus factor, the implicit contact's
    sweeps), so that the rendered file reruns the same case under later defaults."""
    from drapesim.config import with_overrides

    computed = {}
    table = punch_table(config)
    if config.process.punch_time_ms is None:
        computed["process.punch_time_ms"] = (default_punch_time_s(config) * 1e3
                                             if table is None else table[-1][0])
    factor = yarn_modulus_factor(config, fabric)
    if config.numerics.yarn_modulus_factor is None:
        computed["numerics.yarn_modulus_factor"] = factor
    if config.numerics.implicit_contact_sweeps is None and (
            factor != 1.0 or config.numerics.selective_mass_step_factor != 1.0):
        # (the plain scheme has no implicit contact: nothing to write)
        computed["numerics.implicit_contact_sweeps"] = implicit_sweeps(config.numerics,
                                                                       factor)
    return with_overrides(config, **computed) if computed else config


LEGACY_DEFAULTS = {
    ("process", "punch_time_ms"): lambda raw: LEGACY_PUNCH_TIME_S * 1e3 * math.sqrt(
        raw.get("process", {}).get("punch_stroke_mm", 50.0) / 50.0),
    ("numerics", "flange_damping_per_s"): lambda raw: 0.0,
    ("tools", "fabric_compaction"): lambda raw: False,
    ("numerics", "contact_geometry_every"): lambda raw: 1,
    ("numerics", "implicit_contact_sweeps"): lambda raw: 1,
    ("numerics", "yarn_modulus_factor"): lambda raw: 1.0,
    ("numerics", "selective_mass_step_factor"): lambda raw: 1.0,
    ("numerics", "plyply_contact_implicit"): lambda raw: True,
}
"""What runs used before config.toml named these keys: a resolved config.toml without
one resumes with this value, not with today's default."""


def write_run_inputs(out, config: FormConfig, fabric: Fabric) -> None:
    """The run's inputs (render_run_inputs) and copies of its tool files beside its
    results."""
    import shutil

    from drapesim.io.results import write_text

    for name, source in run_tool_files(config):
        shutil.copyfile(source, out / name)
    for _, name, text in ply_material_files(config, fabric):
        write_text(out / name, text)
    for name, text in zip(RUN_INPUTS, render_run_inputs(config, fabric), strict=True):
        write_text(out / name, text)


def with_legacy_defaults(config: FormConfig, path) -> FormConfig:
    """Put LEGACY_DEFAULTS into ``config`` for the keys its file does not name."""
    import tomllib

    from drapesim.config import with_overrides

    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    missing = {f"{section}.{key}": value(raw)
               for (section, key), value in LEGACY_DEFAULTS.items()
               if key not in raw.get(section, {})}
    return with_overrides(config, **missing) if missing else config


def can_resume(config: FormConfig, fabric: Fabric, out) -> bool:
    """Whether ``out`` holds an unfinished run of exactly this config and material
    (its checkpoint and inputs intact)."""
    from pathlib import Path

    from drapesim.checkpoint import CHECKPOINT_NAME, read_checkpoint

    out = Path(out)
    if (out / "summary.json").exists() or not (out / CHECKPOINT_NAME).is_file():
        return False
    try:
        _, meta = read_checkpoint(out / CHECKPOINT_NAME)
        on_disk = inputs_digest(out)
    except (InputError, OSError):
        return False
    return on_disk == meta.get("inputs_sha256") == expected_inputs_digest(config, fabric)


def expected_inputs_digest(config: FormConfig, fabric: Fabric) -> str:
    """The digest (inputs_digest) that the run folder of this config and material has."""
    from drapesim.checkpoint import text_digest

    return text_digest(*render_run_inputs(config, fabric),
                       *(text for _, _, text in ply_material_files(config, fabric)),
                       *(_file_sha256(source) for _, source in run_tool_files(config)))


def inputs_digest(out) -> str:
    """Digest of the run's config.toml, material.toml, the ply materials and the tool
    files the config names (their SHA-256)."""
    import tomllib

    from drapesim.checkpoint import text_digest

    texts = [(out / n).read_text(encoding="utf-8") for n in RUN_INPUTS]
    raw = tomllib.loads(texts[0])
    for entry in raw.get("plies", []):
        if "material" in entry:
            path = out / entry["material"]
            if not path.is_file():
                raise InputError("a ply material of the run is missing (needed to resume)",
                                 path=path)
            texts.append(path.read_text(encoding="utf-8"))
    files = [out / e["file"] for e in raw.get("tool", []) if "file" in e]
    return text_digest(*texts, *(_file_sha256(f) for f in files))


def _file_sha256(path) -> str:
    import hashlib
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise InputError("a tool file of the run is missing (needed to resume)", path=path)
    return hashlib.sha256(path.read_bytes()).hexdigest()
