"""``roversim run --seeds N``: the main job over N seeds, and the median and range of its
headline figures.

One seed's run is an example; the figures a user can quote are their spread over seeds (each
seed draws another rock field, start pose and sensor noise). Seed S runs into ``DIR/seed_S/``
(a complete ``roversim run`` folder, written whole or not at all), so a killed study resumes
where it stopped: a seed folder with its ``summary.json`` is kept. ``DIR/seeds.json`` (every
seed's figures, then median, min and max of each, versions), ``seeds.csv`` (one row per seed),
``seeds.md`` and ``seeds.png`` (the figures per seed) summarise. Seeds run in parallel on a
local process pool; every seed's numbers are those of ``roversim run --seed S``.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import statistics
import sys
from pathlib import Path
from typing import Any

import yaml

from roversim.commands.common import EXIT_DRIVE_FAILED, out_dir, preflight, say, shows_progress
from roversim.commands.run_job import run_job
from roversim.config import SEED_LIMIT, Scenario, scenario_source
from roversim.errors import ConfigError
from roversim.experiments.executors import execute
from roversim.io import write_json, write_text
from roversim.outputs import MARKER, staged_out_dir, write_marker
from roversim.report.provenance import versions_line
from roversim.report.run_figs import plot_seed_metrics
from roversim.versions import versions

MAX_SEEDS = 100_000  # seeds of one ``run --seeds``: each is minutes of work; more is a sweep's job

#: (summary.json key, label, unit, scale to the unit)
METRICS = (
    ("final_position_error_corrected_m", "final position error, registered", "m", 1.0),
    ("final_position_error_odometry_m", "final position error, odometry only", "m", 1.0),
    ("map_rmse_m", "global map RMSE, registered", "cm", 100.0),
    ("map_rmse_odometry_m", "global map RMSE, odometry only", "cm", 100.0),
    ("pairs_success_fraction", "consecutive pairs under 5 cm", "%", 100.0),
    ("map_score.corrected.geometric_points", "map score: geometric points, registered", "pt", 1.0),
    ("map_score.odometry.geometric_points", "map score: geometric points, odometry only", "pt",
     1.0),
    ("map_score.true_poses.geometric_points", "map score: geometric points, true poses", "pt",
     1.0),
    ("map_score.corrected.rock_f1", "map score: rock F1, registered", "", 1.0),
    ("map_score.odometry.rock_f1", "map score: rock F1, odometry only", "", 1.0),
    ("map_score.true_poses.rock_f1", "map score: rock F1, true poses", "", 1.0),
)


def _get(s: dict[str, Any], dotted: str) -> Any:
    """A summary.json value by its dotted key (None when absent)."""
    cur: Any = s
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return None
        cur = cur[part]
    return cur


def _seed_task(task: tuple[dict[str, Any], str, int, str]) -> dict[str, Any]:
    """Run one seed into its folder (a worker's unit of work)."""
    data, source, seed, folder = task
    scen = Scenario.model_validate({**data, "seed": seed})
    scen._source = source  # type: ignore[attr-defined]  # paths inside resolve as in the file
    with staged_out_dir(Path(folder), "run") as stage:
        summary = run_job(scen, stage)
    return _row(seed, summary)


def _row(seed: int, s: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"seed": seed, "end_reason": s["drive"]["end_reason"],
                           "local_maps": s["local_maps"],
                           "seconds": s.get("timings_s", {}).get("total")}
    for key, *_ in METRICS:
        v = _get(s, key)
        row[key] = None if isinstance(v, float) and v != v else v  # NaN (no rock) -> empty
    return row


def run_seeds(args: argparse.Namespace, scen: Scenario, slip_flag: str | None) -> int:
    """Run the seeds not yet done, then write the summary; exit 3 if a drive failed."""

    n = args.seeds
    if not 1 <= n <= MAX_SEEDS:
        raise ConfigError("out of range", key="--seeds", value=n,
                          allowed=f"1 to {MAX_SEEDS:,} (a run takes minutes; more is a sweep)")
    if args.workers is not None and args.workers < 1:
        raise ConfigError("must be at least 1", key="--workers", value=args.workers)
    if scen.seed + n > SEED_LIMIT:
        raise ConfigError(f"seeds {scen.seed} to {scen.seed + n - 1} pass the largest seed",
                          key="--seeds", value=n, allowed=f"at most {SEED_LIMIT - scen.seed} "
                          f"from seed {scen.seed} (seeds are below 2^63)")
    out = out_dir(args)
    workers = min(n, args.workers or os.cpu_count() or 1)
    preflight(args, scen, "run", slip_flag=slip_flag, workers=workers, jobs=n)
    data = scen.model_dump(mode="json")
    text = yaml.safe_dump({k: v for k, v in data.items() if k != "seed"}, sort_keys=False)
    out.mkdir(parents=True, exist_ok=True)
    spec = out / "scenario.yaml"
    if spec.exists() and spec.read_text(encoding="utf-8") != text:
        raise ConfigError("this folder holds runs of another scenario (its scenario.yaml "
                          "differs); use a new --out folder", file=str(spec))
    if not (out / MARKER).exists():
        write_marker(out, "run --seeds")
    spec.write_text(text, encoding="utf-8")
    seeds = [scen.seed + i for i in range(n)]
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for s in seeds:
        f = out / f"seed_{s}" / "summary.json"
        if f.is_file():
            rows[s] = _row(s, json.loads(f.read_text(encoding="utf-8")))
        else:
            todo.append((data, scenario_source(scen), s, str(out / f"seed_{s}")))
    say(args, f"roversim run: {scen.name}: {len(todo)} of {n} seeds to run "
              f"({len(rows)} done) on {workers} worker(s) -> {out}")

    def done(row: dict[str, Any]) -> None:
        rows[row["seed"]] = row

    execute(_seed_task, todo, done, executor="local", workers=workers, desc="seeds",
            progress=shows_progress(args))
    summary = write_seed_summary(out, scen, [rows[s] for s in seeds])
    for key, label, unit, scale in METRICS:
        m = summary["metrics"][key]
        if m["median"] is not None:
            say(args, f"  {label}: median {scale * m['median']:.3g} {unit}, range "
                      f"{scale * m['min']:.3g} - {scale * m['max']:.3g} {unit}")
    failed = [r["seed"] for r in rows.values() if r["end_reason"] != "completed"]
    if failed:
        sys.stderr.write(f"roversim run: the drives of seeds {failed} did not "
                                       f"complete (exit status {EXIT_DRIVE_FAILED})\n")
        return EXIT_DRIVE_FAILED
    return 0


def write_seed_summary(out: Path, scen: Scenario, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """seeds.json, seeds.csv, seeds.md and seeds.png from the per-seed rows."""

    metrics = {}
    for key, label, _unit, _scale in METRICS:
        vals = [r[key] for r in rows if r[key] is not None]
        metrics[key] = {"label": label, "median": statistics.median(vals) if vals else None,
                        "min": min(vals) if vals else None, "max": max(vals) if vals else None,
                        "mean": statistics.fmean(vals) if vals else None,
                        "std": statistics.stdev(vals) if len(vals) > 1 else None,
                        "n": len(vals)}
    summary = {"scenario": scen.name, "seeds": [r["seed"] for r in rows], "metrics": metrics,
               "runs": rows, "versions": versions()}
    write_json(out / "seeds.json", summary)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_text(out / "seeds.csv", buf.getvalue())
    lines = [f"# roversim run: {scen.name}, seeds {rows[0]['seed']}-{rows[-1]['seed']}", "",
             f"{len(rows)} runs, one per seed (each in `seed_S/`). Median, range, and mean and "
             "standard deviation (how the Lunar Autonomy Challenge reports its map score):", "",
             "| figure | median | min | max | mean +/- std |", "|---|---|---|---|---|"]
    for key, label, unit, scale in METRICS:
        m = metrics[key]
        if m["median"] is not None:
            sd = "" if m["std"] is None else f" +/- {scale * m['std']:.3g}"
            lines.append(f"| {label} | {scale * m['median']:.3g} {unit} | "
                         f"{scale * m['min']:.3g} {unit} | {scale * m['max']:.3g} {unit} | "
                         f"{scale * m['mean']:.3g}{sd} {unit} |")
    lines += ["", "![per seed](seeds.png)", "",
              versions_line(summary["versions"]), ""]
    write_text(out / "seeds.md", "\n".join(lines))
    plot_seed_metrics(rows, [(k, label, unit, scale) for k, label, unit, scale in METRICS],
                      out / "seeds.png", f"{scen.name}: {len(rows)} seeds")
    return summary
