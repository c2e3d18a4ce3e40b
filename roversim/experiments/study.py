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

That is the registration kind's enumeration (``roversim.experiments.registration_trials``).
Every kind is a module listed in :data:`STUDY_KINDS` that gives ``trial_count(scen)``,
``trial_spec(scen, trial_id)``, ``run_order(scen)``, ``task_key(spec)`` (trials with equal keys
share a task), ``make_task(scenario_dict, spec)``, ``columns(scen)`` (the trials.csv header),
``validate``, ``run_task``, ``failed_row``, ``write_report`` and ``rerun_trial``; see
``roversim.experiments.traversal_trials`` for the traversal kind and
``roversim.experiments.slope_trials`` for the slope kind (climbs of an incline on soil).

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

import hashlib
import json
import time
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml

from roversim.config import Scenario, resolve_path
from roversim.errors import ConfigError
from roversim.experiments import registration_trials, slope_trials, traversal_trials
from roversim.experiments.executors import execute
from roversim.experiments.folder_lock import FolderLock
from roversim.experiments.store import TrialStore, read_trials
from roversim.experiments.trials import Task
from roversim.io import write_json, write_text

#: every kind of study, by the name ``study.kind`` gives
STUDY_KINDS: dict[str, ModuleType] = {
    "registration": registration_trials,
    "traversal": traversal_trials,
    "slope": slope_trials,
}


def trial_count(scen: Scenario) -> int:
    return int(kind_module(scen).trial_count(scen))


def trial_spec(scen: Scenario, trial_id: int) -> Any:
    """Decode a trial id into its indices (the inverse of the enumeration order)."""
    n = trial_count(scen)
    if not 0 <= trial_id < n:
        raise ConfigError("no such trial", key="--id", value=trial_id, allowed=f"0 .. {n - 1}")
    return kind_module(scen).trial_spec(scen, trial_id)


def run_order(scen: Scenario) -> list[int]:
    """Every trial id once, in the order a sweep runs them (see the module docstring)."""
    return [int(i) for i in kind_module(scen).run_order(scen)]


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
    task_key, make_task = mod.task_key, mod.make_task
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


def kind_module(scen: Scenario) -> ModuleType:
    """The module that runs this kind of study (see the module docstring for its functions)."""
    return STUDY_KINDS[scen.study.kind]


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

    text = yaml.safe_dump(scen.model_dump(mode="json"), sort_keys=False)
    path = out / "scenario.yaml"
    has_trials = (out / "trials.csv").exists()
    if path.exists() and path.read_text(encoding="utf-8") != text and has_trials:
        raise ConfigError("this folder holds another study's trials (its scenario.yaml differs); "
                          "use a new --out folder or the same scenario and seed", file=str(path))
    inputs, given = out / INPUTS_FILE, input_digests(scen)
    if inputs.exists() and has_trials:
        before = json.loads(inputs.read_text(encoding="utf-8"))
        for key, digest in given.items():
            if before.get(key, digest) != digest:
                raise ConfigError("the file changed since this folder's trials were run (its "
                                  f"SHA-256 differs from {INPUTS_FILE}'s); use a new --out folder "
                                  "or the file as it was", key=key, file=str(path))
    write_text(path, text)
    write_json(inputs, given)


#: the files a study's scenario reads, with their SHA-256, beside ``scenario.yaml``: a resumed
#: study must read the same data, not only the same paths
INPUTS_FILE = "inputs.json"


def input_digests(scen: Scenario) -> dict[str, str]:
    """``{key: SHA-256}`` of each file the scenario names (``terrain.rocks_csv``,
    ``rover.urdf``; "missing" for a file that is not there)."""
    files = {"terrain.rocks_csv": scen.terrain.rocks_csv, "rover.urdf": scen.rover.urdf}
    out = {}
    for key, value in files.items():
        if value:
            f = resolve_path(scen, value)
            out[key] = hashlib.sha256(f.read_bytes()).hexdigest() if f.is_file() else "missing"
    return out


def run_study(scen: Scenario, out: Path, *, workers: int | None = None, executor: str = "local",
              address: str | None = None, max_trials: int | None = None,
              progress: bool = True) -> dict[str, Any]:
    """Run (or resume) a study into ``out``: trials.csv, then summary.json/.md, figures and
    sweep_timing.json, all under the folder's lock (``ConfigError`` if another sweep holds it).

    The returned summary adds ``trials_selected`` (N of ``--trials N``, at most the study),
    ``trials_selected_done`` (how many of those are in trials.csv), ``trials_run`` (rows written
    by this call), ``resumed_from_trials`` and ``seconds``."""

    t0 = time.perf_counter()
    mod = kind_module(scen)
    mod.validate(scen)
    out.mkdir(parents=True, exist_ok=True)
    with FolderLock(out):
        _write_scenario(scen, out)
        columns = mod.columns(scen)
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
