"""A Monte Carlo study: enumerate trials, run them on an executor, store, summarise.

Trials are enumerated shape x terrain x station x initial error x method (method innermost), and
numbered in that order: ``trial_id`` is the row's key, its seed is
``derive_seed(study seed, "trial", trial_id)``, and every random input of the trial (terrain,
station, initial error, sensor noise) is derived from the study seed and the trial's indices only.
So ``roversim trial DIR --id N`` reruns one trial alone, and results are identical for any worker
count and either executor.

Trials that share (shape, terrain, station) form one *task*: the pair of local maps is captured
once and registered from every initial error by every method. A task is the unit of work sent to
a worker, so a killed sweep loses at most the tasks in flight.

That is the registration kind's enumeration. Another kind enumerates its own trials by giving
its module ``trial_count(scen)``, ``trial_spec(scen, trial_id)``, ``task_key(spec)`` (trials
with equal keys share a task) and ``make_task(scenario_dict, spec)``, and optionally
``columns(scen)`` (the trials.csv header, instead of ``COLUMNS``) and ``run_order(scen)``;
see ``roversim.experiments.traversal_trials``.

Run order. Trials run in :func:`run_order`, a fixed permutation of the ids that depends on the
study only (never on the worker count or the executor), so ``--trials N`` (the first N of that
order) is a sample of the whole study, and a larger N later continues it. The registration kind
takes the (terrain, station) blocks in id order; within a block, each initial error in turn for
every shape and every method (method innermost). So the first ``shapes x methods`` trials hold
every shape and method, and a block's trials of one shape stay one task (one captured pair per
shape and station in any run). Ids, seeds and results do not change with the order.

One sweep per folder: :func:`run_study` holds ``roversim.experiments.folder_lock`` on the folder
for the whole run and refuses (``ConfigError``) a folder another live sweep is using.
"""

from __future__ import annotations

import importlib
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from roversim.config import Scenario
from roversim.errors import ConfigError
from roversim.rng import derive_seed

STUDY_KINDS = {
    "registration": "roversim.experiments.registration_trials",
    "traversal": "roversim.experiments.traversal_trials",
}


@dataclass(frozen=True)
class TrialSpec:
    """One trial's indices (all inputs derive from these and the study seed)."""

    trial_id: int
    shape: str
    terrain_id: int
    station_id: int
    error_id: int
    method: str


@dataclass
class Task:
    """Trials sharing one (shape, terrain, station): one unit of work for a worker."""

    scenario: dict[str, Any]
    shape: str
    terrain_id: int
    station_id: int
    trials: list[TrialSpec] = field(default_factory=list)

    @property
    def study_seed(self) -> int:
        return int(self.scenario["seed"])

    def trial_seed(self, spec: TrialSpec) -> int:
        return derive_seed(self.study_seed, "trial", spec.trial_id)


def trial_count(scen: Scenario) -> int:
    mod = kind_module(scen)
    if hasattr(mod, "trial_count"):
        return int(mod.trial_count(scen))
    s = scen.study
    return (len(s.shapes) * s.terrains * s.stations_per_terrain * s.errors_per_station
            * len(s.methods))


def trial_spec(scen: Scenario, trial_id: int) -> TrialSpec:
    """Decode a trial id into its indices (the inverse of the enumeration order)."""
    s = scen.study
    if not 0 <= trial_id < trial_count(scen):
        raise ConfigError("no such trial", key="--id", value=trial_id,
                          allowed=f"0 .. {trial_count(scen) - 1}")
    mod = kind_module(scen)
    if hasattr(mod, "trial_spec"):
        return mod.trial_spec(scen, trial_id)
    rest, m = divmod(trial_id, len(s.methods))
    rest, e = divmod(rest, s.errors_per_station)
    rest, st = divmod(rest, s.stations_per_terrain)
    sh, te = divmod(rest, s.terrains)
    return TrialSpec(trial_id, s.shapes[sh], te, st, e, s.methods[m])


def run_order(scen: Scenario) -> list[int]:
    """Every trial id once, in the order a sweep runs them (see the module docstring)."""
    mod = kind_module(scen)
    if hasattr(mod, "run_order"):
        return [int(i) for i in mod.run_order(scen)]
    s = scen.study
    S, T, ST, E, M = (len(s.shapes), s.terrains, s.stations_per_terrain, s.errors_per_station,
                      len(s.methods))
    return [(((sh * T + te) * ST + st) * E + e) * M + m
            for te in range(T) for st in range(ST) for e in range(E)
            for sh in range(S) for m in range(M)]


def selected_trials(scen: Scenario, max_trials: int | None = None) -> list[int]:
    """The trial ids a sweep with ``--trials max_trials`` covers: the first N of the run order."""
    order = run_order(scen)
    return order if max_trials is None else order[:max(0, max_trials)]


def build_tasks(scen: Scenario, max_trials: int | None = None,
                skip: set[int] | None = None) -> list[Task]:
    """The tasks of the first ``max_trials`` trials of the run order (all by default), minus
    the finished ones in ``skip``; tasks in order of their first trial, trials in run order."""
    skip = skip or set()
    dumped = scen.model_dump(mode="json")
    mod = kind_module(scen)
    task_key = getattr(mod, "task_key", lambda sp: (sp.shape, sp.terrain_id, sp.station_id))
    make_task = getattr(mod, "make_task", lambda d, sp: Task(d, *task_key(sp)))
    tasks: dict[Any, Any] = {}
    for tid in selected_trials(scen, max_trials):
        if tid in skip:
            continue
        spec = trial_spec(scen, tid)
        key = task_key(spec)
        if key not in tasks:
            tasks[key] = make_task(dumped, spec)
        tasks[key].trials.append(spec)
    return list(tasks.values())


def kind_module(scen: Scenario):  # noqa: ANN201
    """The module that runs this kind of study (``COLUMNS``, ``run_task``, ``validate``)."""
    return importlib.import_module(STUDY_KINDS[scen.study.kind])


def run_task_safely(task: Task) -> list[dict[str, Any]]:
    """Run a task; a trial (or the task) that raises is recorded with its error, not lost."""
    scen = Scenario.model_validate(task.scenario)
    mod = kind_module(scen)
    t0 = time.perf_counter()
    try:
        return mod.run_task(scen, task)
    except Exception as e:  # noqa: BLE001 - record and go on, as a sweep must
        msg = f"{type(e).__name__}: {e}".replace("\n", " ")[:500]
        tb = traceback.format_exc(limit=3).replace("\n", " | ")[-300:]
        dt = (time.perf_counter() - t0) / max(1, len(task.trials))
        return [mod.failed_row(scen, task, spec, f"{msg} [{tb}]", dt) for spec in task.trials]


def _write_scenario(scen: Scenario, out: Path) -> None:
    """Keep the exact study definition beside its results (for resume checks and ``trial``)."""
    import yaml

    from roversim.io import atomic_writer

    text = yaml.safe_dump(scen.model_dump(mode="json"), sort_keys=False)
    path = out / "scenario.yaml"
    if path.exists() and path.read_text(encoding="utf-8") != text and (out / "trials.csv").exists():
        raise ConfigError("this folder holds another study's trials (its scenario.yaml differs); "
                          "use a new --out folder or the same scenario and seed", file=str(path))
    with atomic_writer(path) as f:
        f.write(text)


def run_study(scen: Scenario, out: Path, *, workers: int | None = None, executor: str = "local",
              address: str | None = None, max_trials: int | None = None,
              progress: bool = True) -> dict[str, Any]:
    """Run (or resume) a study into ``out``: trials.csv, then summary.json/.md, figures and
    sweep_timing.json, all under the folder's lock (``ConfigError`` if another sweep holds it).

    The returned summary adds ``trials_selected`` (N of ``--trials N``, at most the study),
    ``trials_selected_done`` (how many of those are in trials.csv), ``trials_run`` (rows written
    by this call), ``resumed_from_trials`` and ``seconds``."""
    from roversim.experiments.executors import execute
    from roversim.experiments.folder_lock import FolderLock
    from roversim.experiments.store import TrialStore, read_trials
    from roversim.io import write_json

    t0 = time.perf_counter()
    mod = kind_module(scen)
    mod.validate(scen)
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):
        _write_scenario(scen, out)
        columns = mod.columns(scen) if hasattr(mod, "columns") else mod.COLUMNS
        selected = selected_trials(scen, max_trials)
        store = TrialStore(out / "trials.csv", columns).open()
        try:
            n_before = len(store.done)
            tasks = build_tasks(scen, max_trials, store.done)

            def on_result(rows: list[dict[str, Any]]) -> None:
                for row in rows:
                    store.append(row)

            execute(run_task_safely, tasks, on_result, executor=executor, workers=workers,
                    address=address, desc=f"{scen.name}", progress=progress,
                    weight=lambda t: len(t.trials))
            done = set(store.done)
        finally:
            store.close()
        summary = mod.write_report(scen, out, read_trials(out / "trials.csv"))
        dt = time.perf_counter() - t0
        ran = len(done) - n_before
        summary.update({"trials_selected": len(selected),
                        "trials_selected_done": len(done.intersection(selected)),
                        "trials_run": ran, "resumed_from_trials": n_before, "seconds": dt})
        write_json(out / "sweep_timing.json", {"seconds": dt, "trials_run": ran,
                                               "workers": workers, "executor": executor})
    return summary
