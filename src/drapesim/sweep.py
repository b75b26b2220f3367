"""Parameter studies: the Cartesian product of config variants, each an independent
forming run submitted as a Dask task (`drapesim sweep`, `drapesim plot-sweep`).

Every variant writes its own run folder under the sweep folder; a variant whose folder
holds a summary.json has finished (forming writes it last) and is not run again.
``sweep.csv`` has one row per variant: the varied values, the folder, the status and the
headline figures of its summary. A failing variant is recorded with its error.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from drapesim.errors import InputError
from drapesim.provenance import code_label

SWEEP_CSV = "sweep.csv"


@dataclass(frozen=True)
class Variation:
    key: str
    """Dotted config path, e.g. mesh.element_size_mm."""
    values: tuple


def parse_vary(option: str) -> Variation:
    """KEY=V1,V2,... → Variation (values as numbers where they parse, else strings)."""
    if "=" not in option:
        raise InputError(f"--vary '{option}': expected KEY=V1,V2,... (e.g. "
                         "mesh.element_size_mm=20,10)")
    key, _, raw = option.partition("=")
    key = key.strip()
    if not re.fullmatch(r"[a-z_]+\.[a-z_0-9]+", key):
        raise InputError(f"--vary '{option}': KEY must be a dotted config path such as "
                         "process.friction_tool_fabric")
    values = []
    for text in raw.split(","):
        text = text.strip()
        if not text:
            raise InputError(f"--vary '{option}': empty value")
        try:
            number = float(text)
            values.append(int(number) if number.is_integer() and "." not in text else number)
        except ValueError:
            values.append(text)
    return Variation(key, tuple(values))


def variants(config, variations: list[Variation]) -> list[dict]:
    """The Cartesian product, each {"values": {key: value}, "config": FormConfig,
    "folder": name}; every variant validated like the config (InputError naming the
    field)."""
    from drapesim.config import with_overrides

    keys = [v.key for v in variations]
    if len(set(keys)) != len(keys):
        raise InputError("a key is varied twice")
    out = []
    for combo in itertools.product(*(v.values for v in variations)):
        values = dict(zip(keys, combo, strict=True))
        cfg = with_overrides(config, **values)
        folder = "__".join(f"{k.split('.')[-1]}-{_label(v)}" for k, v in values.items())
        out.append({"values": values, "config": cfg, "folder": folder})
    return out


def _label(value) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]", "_", f"{value:g}" if isinstance(value, float)
                  else str(value))


def run_variant(config_dict: dict, run_dir: str, numba_threads: int) -> dict:
    """Dask task: one forming run (returns its summary, or raises). A variant whose
    folder holds a checkpoint of the same configuration (an interrupted sweep)
    continues from it instead of starting again."""
    import numba

    from drapesim.config import FormConfig
    from drapesim.forming.inputs import can_resume
    from drapesim.materials import DEFAULT_MATERIAL, load_material
    from drapesim.scenarios import hemisphere

    numba.set_num_threads(max(1, min(numba_threads, numba.config.NUMBA_NUM_THREADS)))
    cfg = FormConfig.model_validate(config_dict)
    material = cfg.material.file or cfg.material.name or DEFAULT_MATERIAL
    fabric = load_material(material)
    if can_resume(cfg, fabric, Path(run_dir)):
        return hemisphere.resume(run_dir, progress=False)
    return hemisphere.run(cfg, fabric, Path(run_dir), progress=False)


def _rounded(value: float | None, digits: int) -> float | None:
    """None stays None: a ratio that was not applicable (a stroke too short for it)."""
    return None if value is None else round(value, digits)


def headline(summary: dict) -> dict:
    """The sweep table's figures of one run summary."""
    row = {"wall_s": round(summary["wall_s"], 2),
           "kinetic_to_internal_max_percent": _rounded(
               summary["energy"]["kinetic_to_internal_max_percent"], 3),
           "balance_error_percent": _rounded(summary["energy"]["balance_error_percent"], 4),
           # which code each session of the run ran on (a resumed member: several)
           "code": " then ".join(code_label(r) for r in summary.get("code", []))}
    for frame in summary["frames"]:
        label = f"{frame['punch_mm']:g}mm"
        row[f"max_positive_shear_deg_{label}"] = round(
            max(p["shear_deg"]["max_positive"] for p in frame["plies"]), 3)
        row[f"max_negative_shear_deg_{label}"] = round(
            min(p["shear_deg"]["max_negative"] for p in frame["plies"]), 3)
    return row


def _client(scheduler: str | None, workers: int | None):
    """A Dask client: to ``scheduler`` if given, else a LocalCluster of processes sized
    to the machine (one numba thread per core: workers × threads ≤ cores)."""
    from distributed import Client, LocalCluster

    cores = os.cpu_count() or 1
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        return client, None
    n = workers or cores
    if not 1 <= n <= 64:
        raise InputError(f"--workers must lie in 1..64 (got {n})")
    # dashboard on a free port: a fixed one clashes with a cluster already running
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def run_sweep(config, variations: list[Variation], out_dir, *, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True) -> list[dict]:
    """Run every unfinished variant; write DIR/sweep.csv. Returns its rows."""
    from drapesim.io.results import prepare_out_dir, write_text

    todo = variants(config, variations)  # every variant validated before anything is written
    out = prepare_out_dir(out_dir)
    rows, pending = {}, {}
    for v in todo:
        run_dir = out / v["folder"]
        done = run_dir / "summary.json"
        if done.is_file():
            rows[v["folder"]] = _row(v, "ok", json.loads(done.read_text()), ran=False)
        else:
            pending[v["folder"]] = v
    if pending:
        client, cluster = _client(scheduler, workers)
        try:
            n_workers = max(1, len(client.scheduler_info()["workers"]))
            cores_per_worker = max(1, (os.cpu_count() or 1) // n_workers)
            futures = {client.submit(run_variant, v["config"].model_dump(exclude_none=True),
                                     str(out / name), cores_per_worker, key=f"drapesim-{name}",
                                     pure=False): name for name, v in pending.items()}
            _collect(futures, pending, rows, progress)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    ordered = [rows[v["folder"]] for v in todo]
    write_text(out / SWEEP_CSV, _csv_text(ordered))
    return ordered


def _collect(futures: dict, pending: dict, rows: dict, progress: bool) -> None:
    from distributed import as_completed
    from rich.console import Console

    bar = None
    console = Console(highlight=False, markup=False, emoji=False)
    # not a terminal (a log file): one plain line per finished variant instead of a bar
    plain = progress and not console.is_terminal
    if progress and not plain:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        bar = Progress("sweep", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       console=console)
        bar.start()
        task = bar.add_task("sweep", total=len(futures))
    try:
        for done, future in enumerate(as_completed(futures), start=1):
            name = futures[future]
            try:
                rows[name] = _row(pending[name], "ok", future.result(), ran=True)
            except Exception as exc:  # a failed variant is recorded; the others go on
                message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                rows[name] = _row(pending[name], f"failed: {message}", None, ran=True)
            if bar is not None:
                bar.advance(task)
            elif plain:
                console.print(f"sweep: {done} of {len(futures)} variants done ({name}: "
                              f"{rows[name]['status']})")
    finally:
        if bar is not None:
            bar.stop()


def _row(variant: dict, status: str, summary: dict | None, *, ran: bool) -> dict:
    row = dict(variant["values"])
    row["run_folder"] = variant["folder"]
    row["status"] = status
    row["ran_in_this_sweep"] = ran
    if summary is not None:
        row.update(headline(summary))
    return row


def _csv_text(rows: list[dict]) -> str:
    import io

    columns: list[str] = []
    for r in rows:
        for k in r:
            if k not in columns:
                columns.append(k)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow(r)
    return buf.getvalue()


def read_sweep(out_dir) -> list[dict]:
    path = Path(out_dir) / SWEEP_CSV
    if not path.is_file():
        raise InputError("no sweep.csv: not a sweep folder (drapesim sweep writes it)",
                         path=out_dir)
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def split_varied_keys(rows: list[dict]) -> tuple[list[str], dict[str, str]]:
    """The config keys (dotted, columns of sweep.csv) of ``rows``: those whose value
    differs between rows, in column order, and those held at one value in every row
    (key → value), such as settings pinned by a single-valued --vary. When no key varies
    (one row), every key counts as varied, so that the variant keeps its label."""
    fixed = {"run_folder", "status", "ran_in_this_sweep"}
    keys = [k for k in rows[0] if "." in k and k not in fixed]
    varied = [k for k in keys if len({r[k] for r in rows}) > 1]
    if not varied:
        return keys, {}
    return varied, {k: rows[0][k] for k in keys if k not in varied}


def plot_sweep(out_dir) -> list[Path]:
    """sweep_boxplot.png (shear distribution of each variant at its last frame, ply 1:
    box p25–p75 with the median, whiskers p5–p95, the extremes as points) and
    sweep_max_shear.png (maximum positive and negative shear over the variants)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drapesim.io.results import save_figure

    out = Path(out_dir)
    rows = [r for r in read_sweep(out) if r["status"] == "ok"]
    if not rows:
        raise InputError("no finished variant to plot", path=out / SWEEP_CSV)
    keys, constant = split_varied_keys(rows)
    held = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in constant.items())
    held_line = f"\n{held} in every variant" if held else ""
    labels, stats, pos, neg = [], [], [], []
    for r in rows:
        summary = json.loads((out / r["run_folder"] / "summary.json").read_text())
        frame = summary["frames"][-1]
        s = frame["plies"][0]["shear_deg"]
        # one varied key: its values on the axis and its name below it
        labels.append(r[keys[0]] if len(keys) == 1 else
                      "\n".join(f"{k.split('.')[-1]}={r[k]}" for k in keys))
        stats.append({"med": s["median"], "q1": s["p25"], "q3": s["p75"],
                      "whislo": s["p5"], "whishi": s["p95"],
                      "fliers": [s["max_negative"], s["max_positive"]], "label": labels[-1]})
        pos.append(max(p["shear_deg"]["max_positive"] for p in frame["plies"]))
        neg.append(min(p["shear_deg"]["max_negative"] for p in frame["plies"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(rows) + 2), 4.8))
    ax.bxp(stats, showfliers=True)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("signed shear angle [deg]")
    ax.set_title("Shear angles inside the hole, ply 1, last frame (box p25–p75, median, "
                 "whiskers p5–p95, points: extremes)" + held_line, fontsize=9)
    ax.tick_params(axis="x", labelsize=8)
    if len(keys) == 1:
        ax.set_xlabel(keys[0])
    paths = [save_figure(fig, out / "sweep_boxplot.png")]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if len(keys) == 1:
        try:
            x = [float(r[keys[0]]) for r in rows]
            xlabel = keys[0]
        except ValueError:
            x, xlabel = list(range(len(rows))), "variant"
    else:
        x, xlabel = list(range(len(rows))), "variant"
    ax.plot(x, pos, "o-", label="max positive (stitch stretched)")
    ax.plot(x, neg, "s-", label="max negative")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("shear angle [deg]")
    ax.set_title("Extreme shear over the sweep (all plies, last frame)" + held_line,
                 fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, out / "sweep_max_shear.png"))
    return paths

