"""``roversim train``: PPO on a rung of the navigation curriculum, and ``roversim train-report``.

``roversim train --rung easy --steps 200000 --seed 0 --out DIR`` trains Stable-Baselines3's PPO
(:mod:`roversim.baselines.ppo`; the optional extra ``pip install -e '.[rl]'``) for ``--steps``
environment steps on one core (from scratch, or with ``--init RUN_DIR`` from an earlier run's
policy: a curriculum, one rung after another), then plays ``--eval-episodes`` seeded episodes
with the trained policy (``--eval-policy stochastic`` by default, or ``deterministic``), the
heuristic agent and the random agent. Outputs in ``--out``: ``train.json`` (the
settings, the evaluation of the three agents with Wilson intervals, the wall time, versions),
``curve.csv`` (success rate and mean return of the last 50 training episodes at each episode's
end), ``episodes.csv`` (every training episode), ``eval.csv`` (every evaluation episode),
``curve.png``, ``model.zip`` and ``vecnormalize.pkl`` (the policy and its observation
statistics: ``PPO.load`` and ``VecNormalize.load``).

``roversim train-demos --rung dense --episodes 100 --seed S --out DIR`` records the heuristic
agent's episodes in every vector observation mode (``demos.npz``, ``demos.json``:
:mod:`roversim.baselines.imitation`); ``roversim train --demos DIR/demos.npz`` starts PPO from a
policy cloned from them (``--steps 0``: the cloned policy evaluated as it is).

``roversim train-eval RUN_DIR --eval-seed S --out DIR`` plays a trained policy again on other
seeded episodes (or with the other ``--eval-policy``), beside ``--compare`` agents: ``eval.json``
and ``eval.csv``, the same records as a training run's.

``roversim train-report RUN_DIR... --out DIR`` puts several runs (training seeds) together:
``report.json`` (each run's final success, their mean with a t interval across training seeds,
the pooled evaluation episodes with a Wilson interval, which treats the seeds' episodes as
independent although they share their seeds; the heuristic and random agents, whose episodes
do not depend on the training, counted once per set of evaluation seeds) and ``curves.png``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from roversim.commands.common import out_dir, say
from roversim.envs.curriculum import RUNG_IDS, rung_kwargs
from roversim.envs.observations import MODES
from roversim.errors import ConfigError
from roversim.io import atomic_writer, write_json
from roversim.outputs import staged_out_dir
from roversim.report.train_figs import plot_learning_curves
from roversim.stats import t_interval, wilson_interval
from roversim.versions import versions

MAX_STEPS = 10_000_000
COMPARE = ("heuristic", "random")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train PPO on a rung of the navigation curriculum (needs "
                                     "the rl extra); write train.json, curve.png, model.zip")
    p.add_argument("--rung", default="easy", help=f"curriculum rung: {', '.join(RUNG_IDS)} "
                                                  "(default easy)")
    p.add_argument("--observation", default="compact",
                   help=f"observation mode: {', '.join(MODES)} (default compact)")
    p.add_argument("--steps", type=int, default=200_000, metavar="N",
                   help="environment steps of training (default 200000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument("--init", default=None, metavar="RUN_DIR",
                   help="start from this `roversim train` folder's policy and observation "
                        "statistics (same observation mode) instead of from scratch")
    p.add_argument("--demos", default=None, metavar="FILE",
                   help="first clone the policy from these heuristic demonstrations "
                        "(`roversim train-demos`' demos.npz; a vector observation mode); "
                        "--steps 0 evaluates the cloned policy without training")
    _eval_flags(p, compare="heuristic,random")
    p.set_defaults(func=run)
    e = sub.add_parser("train-eval", help="evaluate a `roversim train` policy on other seeded "
                                          "episodes: eval.json, eval.csv")
    e.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `roversim train`")
    _eval_flags(e, compare="none")
    e.set_defaults(func=evaluate_run)
    r = sub.add_parser("train-report", help="combine several `roversim train` runs: report.json "
                                            "and curves.png")
    r.add_argument("runs", nargs="+", help="folders written by `roversim train`")
    r.add_argument("--out", required=True, help="output folder (created)")
    r.set_defaults(func=report)
    d = sub.add_parser("train-demos", help="record the heuristic agent's episodes on a rung in "
                                           "every vector observation mode: demos.npz")
    d.add_argument("--rung", default="dense", help=f"curriculum rung: {', '.join(RUNG_IDS)} "
                                                   "(default dense)")
    d.add_argument("--episodes", type=int, default=100, metavar="N",
                   help="episodes to record (default 100)")
    d.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the episodes (default 0)")
    d.add_argument("--out", required=True, help="output folder (created)")
    d.set_defaults(func=demos_run)


def _eval_flags(p: argparse.ArgumentParser, compare: str) -> None:
    p.add_argument("--eval-episodes", type=int, default=50, metavar="N",
                   help="seeded evaluation episodes per agent (default 50)")
    p.add_argument("--eval-seed", type=int, default=None, metavar="S",
                   help="evaluation episode i is reset with seed S + i (default 1000000)")
    p.add_argument("--eval-policy", default="stochastic",
                   help="evaluate the policy's samples (stochastic, the default; seeded per "
                        "episode) or its mean action (deterministic)")
    p.add_argument("--compare", default=compare, metavar="AGENTS",
                   help="agents evaluated on the same seeded episodes beside the policy: "
                        f"heuristic, random, both (comma-separated) or none (default {compare})")
    p.add_argument("--out", required=True, help="output folder (created)")


def _check_eval(args: argparse.Namespace) -> None:
    if args.eval_seed is not None and not 0 <= args.eval_seed < 2**62:
        raise ConfigError("out of range", key="--eval-seed", value=args.eval_seed,
                          allowed="0 to 2^62")
    agents = [] if args.compare == "none" else args.compare.split(",")
    bad = [a for a in agents if a not in COMPARE]
    if bad or len(set(agents)) != len(agents):
        raise ConfigError("unknown or repeated agent", key="--compare", value=args.compare,
                          allowed="heuristic, random, heuristic,random or none")
    args.compare_agents = agents
    if not 0 <= args.eval_episodes <= 10_000:
        raise ConfigError("out of range", key="--eval-episodes", value=args.eval_episodes,
                          allowed="0 to 10000")
    from roversim.baselines.ppo import EVAL_POLICIES

    if args.eval_policy not in EVAL_POLICIES:
        raise ConfigError("unknown evaluation policy", key="--eval-policy",
                          value=args.eval_policy, allowed=", ".join(EVAL_POLICIES))


def _check(args: argparse.Namespace) -> None:
    if args.rung not in RUNG_IDS:
        raise ConfigError("unknown rung", key="--rung", value=args.rung,
                          allowed=", ".join(RUNG_IDS))
    if args.observation not in MODES:
        raise ConfigError("unknown observation mode", key="--observation",
                          value=args.observation, allowed=", ".join(MODES))
    fewest = 0 if args.demos is not None else 1  # 0: the cloned policy as it is
    if not fewest <= args.steps <= MAX_STEPS:
        raise ConfigError("out of range", key="--steps", value=args.steps,
                          allowed=f"{fewest} to {MAX_STEPS}"
                          + (" (0 with --demos)" if fewest else ""))
    if args.seed < 0:
        raise ConfigError("must be >= 0", key="--seed", value=args.seed)
    _check_eval(args)
    from roversim.baselines.ppo import check_init

    if args.demos is not None and args.init is not None:
        raise ConfigError("clones a new policy; it cannot continue an earlier run",
                          key="--demos", allowed="--demos or --init, not both")
    if args.init is not None:
        check_init(Path(args.init), args.observation)
    args.demonstrations = None
    if args.demos is not None:
        from roversim.baselines.imitation import VECTOR_MODES, load

        if args.observation not in VECTOR_MODES:
            raise ConfigError("cloning takes a vector observation", key="--observation",
                              value=args.observation, allowed=", ".join(VECTOR_MODES))
        args.demonstrations = load(Path(args.demos))


def _write_rows(path: Path, rows: list[dict]) -> None:
    with atomic_writer(path) as f:
        if not rows:
            return
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _evaluate(args: argparse.Namespace, who: str, rung: str, observation: str, model: object,
              vecnorm: object) -> tuple[list[int], dict, dict]:
    """The policy and the ``--compare`` agents on the same seeded episodes."""
    from roversim.baselines import ppo

    seeds = ppo.eval_seeds(args.eval_episodes, args.eval_seed)
    evals, summaries = {}, {}
    for name in ["ppo"] + args.compare_agents:
        if not seeds:
            break
        say(args, f"{who}: evaluating {name} on {len(seeds)} seeded episodes")
        evals[name] = ppo.evaluate(name, rung, observation, seeds, model, vecnorm,
                                   policy=args.eval_policy)
        summaries[name] = ppo.success_summary(evals[name])
    return seeds, evals, summaries


def _success_line(summaries: dict) -> str:
    """``ppo 41/50, heuristic 50/50`` (or that nothing was evaluated)."""
    return ", ".join(f"{k} {s['successes']}/{s['episodes']}" for k, s in summaries.items()) \
        or "none (--eval-episodes 0)"


def _eval_rows(evals: dict) -> list[dict]:
    return [{"agent": k, **r.summary()} for k, v in evals.items() for r in v]


def evaluate_run(args: argparse.Namespace) -> int:
    """``roversim train-eval``: a trained policy on other seeded episodes."""
    _check_eval(args)
    from roversim.baselines import ppo

    folder = Path(args.run_dir)
    summary, _ = _load_run(args.run_dir, "RUN_DIR")
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (folder / name).is_file():
            raise ConfigError(f"not a `roversim train` folder (no {name})", key="RUN_DIR",
                              value=args.run_dir)
    ppo.require_sb3()
    out = out_dir(args)
    rung, obs = summary["rung"], summary["observation"]
    model, vecnorm = ppo.load(folder, rung, obs)
    seeds, evals, summaries = _evaluate(args, "roversim train-eval", rung, obs, model, vecnorm)
    result = {"run": str(folder), "rung": rung, "env": RUNG_IDS[rung], "observation": obs,
              "training_steps": summary.get("steps"), "training_seed": summary.get("seed"),
              "eval_seeds": [seeds[0], seeds[-1]] if seeds else [],
              "eval_policy": args.eval_policy, "eval": summaries,
              "versions": {**versions(), **ppo.learner_versions()}}
    with staged_out_dir(out, "train-eval") as stage:
        write_json(stage / "eval.json", result)
        _write_rows(stage / "eval.csv", _eval_rows(evals))
    line = _success_line(summaries)
    say(args, f"roversim train-eval: {line}; wrote {out}")
    return 0


def _init_record(init: Path | None) -> dict | None:
    """What a run started from: the folder, and that run's rung, seed and steps (and its own
    start, so a chain of rungs reads back to the first)."""
    if init is None:
        return None
    earlier = json.loads((init / "train.json").read_text())
    return {"run": str(init), **{k: earlier.get(k) for k in ("rung", "seed", "steps", "init")}}


def run(args: argparse.Namespace) -> int:
    _check(args)
    from roversim.baselines import ppo

    ppo.require_sb3()
    init = None if args.init is None else Path(args.init)
    out = out_dir(args)
    say(args, f"roversim train: PPO on {RUNG_IDS[args.rung]} ({args.observation} observation), "
              f"{args.steps} steps, seed {args.seed}")

    def progress(steps: int, episodes: list[dict]) -> None:
        last = episodes[-50:]
        rate = sum(e["success"] for e in last) / len(last) if last else 0.0
        say(args, f"roversim train: {steps}/{args.steps} steps, {len(episodes)} episodes, "
                  f"success of the last {len(last)} {100 * rate:.0f} %")

    tr = ppo.train(args.rung, args.observation, args.steps, args.seed, progress=progress,
                   init=init, demos=args.demonstrations)
    curve = ppo.learning_curve(tr.episodes)
    seeds, evals, summaries = _evaluate(args, "roversim train", args.rung, args.observation,
                                        tr.model, tr.vecnorm)
    summary = {"rung": args.rung, "env": RUNG_IDS[args.rung],
               "env_kwargs": rung_kwargs(args.rung), "observation": args.observation,
               "steps": tr.steps, "seed": args.seed, "training_episodes": len(tr.episodes),
               "train_wall_s": round(tr.wall_s, 1),
               "steps_per_s": round(tr.steps / tr.wall_s, 1) if tr.wall_s else None,
               "final_training_success_rate": curve[-1]["success_rate"] if curve else None,
               "init": _init_record(init),
               "demos": None if args.demos is None else {"file": str(args.demos), **tr.clone},
               "eval_seeds": [seeds[0], seeds[-1]] if seeds else [],
               "eval_policy": args.eval_policy,
               "eval": summaries, "recipe": ppo.__doc__.split("\n\n")[1],
               "versions": {**versions(), **ppo.learner_versions()}}
    with staged_out_dir(out, "train") as stage:
        ppo.save(tr, stage)
        write_json(stage / "train.json", summary)
        _write_rows(stage / "curve.csv", curve)
        _write_rows(stage / "episodes.csv", tr.episodes)
        _write_rows(stage / "eval.csv", _eval_rows(evals))
        refs = {f"{k} {100 * s['success_rate']:.0f} %": s["success_rate"]
                for k, s in summaries.items() if k != "ppo"}
        plot_learning_curves({f"seed {args.seed}": curve}, stage / "curve.png",
                             f"PPO on {RUNG_IDS[args.rung]}, {args.observation} observation",
                             refs)
    line = _success_line(summaries)
    say(args, f"roversim train: {tr.steps} steps in {tr.wall_s / 60:.1f} min; evaluation "
              f"success: {line}; wrote {out}")
    return 0


def _load_run(folder: str, key: str = "runs") -> tuple[dict, list[dict]]:
    p = Path(folder)
    if not p.is_dir():
        raise ConfigError("not a `roversim train` folder (no such folder)" if not p.exists()
                          else "not a `roversim train` folder (a file, not a folder)",
                          key=key, value=folder)
    try:
        summary = json.loads((p / "train.json").read_text())
        with open(p / "curve.csv", newline="") as f:
            curve = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        if summary["rung"] not in RUNG_IDS or summary["observation"] not in MODES:
            raise ValueError
    except FileNotFoundError:
        raise ConfigError("not a `roversim train` folder (no train.json / curve.csv)",
                          key=key, value=folder) from None
    except (ValueError, KeyError, TypeError):
        raise ConfigError("unreadable train.json or curve.csv", key=key, value=folder) from None
    return summary, curve


def report(args: argparse.Namespace) -> int:
    runs = [_load_run(f) for f in args.runs]
    out = out_dir(args)
    keys = {(s["rung"], s["observation"]) for s, _ in runs}
    if len(keys) > 1:
        raise ConfigError("the runs differ in rung or observation", key="runs",
                          value=sorted(keys))
    policies = {s.get("eval_policy", "stochastic") for s, _ in runs}
    if len(policies) > 1:  # a policy's samples and its mean action succeed at different rates
        raise ConfigError("the runs were evaluated with different --eval-policy", key="runs",
                          value=sorted(policies), allowed="runs of one evaluation policy")
    agents = sorted({a for s, _ in runs for a in s["eval"]})
    combined = {}
    for a in agents:
        with_a = [s for s, _ in runs if a in s["eval"]]
        if a != "ppo":  # untrained agents: the same seeds give the same episodes in every run
            firsts: dict[tuple, dict] = {}
            for s in with_a:
                firsts.setdefault(tuple(s["eval_seeds"]), s)
            with_a = list(firsts.values())
        rates = [s["eval"][a]["success_rate"] for s in with_a]
        k = sum(s["eval"][a]["successes"] for s in with_a)
        n = sum(s["eval"][a]["episodes"] for s in with_a)
        mean, lo, hi = t_interval(rates) if len(rates) > 1 else (rates[0], math.nan, math.nan)
        combined[a] = {"per_run_success_rate": rates, "mean_success_rate": mean,
                       "t95_across_runs": [lo, hi], "pooled_successes": k, "pooled_episodes": n,
                       "pooled_wilson95": list(wilson_interval(k, n)),
                       "contact_steps_mean_per_run": [s["eval"][a]["contact_steps_mean"]
                                                      for s in with_a]}
    rung, obs = next(iter(keys))
    summary = {"rung": rung, "observation": obs, "eval_policy": next(iter(policies)),
               "runs": [str(Path(f)) for f in args.runs],
               "seeds": [s["seed"] for s, _ in runs], "steps": [s["steps"] for s, _ in runs],
               "train_wall_min": [round(s["train_wall_s"] / 60, 1) for s, _ in runs],
               "agents": combined}
    with staged_out_dir(out, "train-report") as stage:
        write_json(stage / "report.json", summary)
        plot_learning_curves({f"seed {s['seed']}": c for s, c in runs}, stage / "curves.png",
                             f"PPO on {RUNG_IDS[rung]}, {obs} observation, {len(runs)} seeds")
    p = combined.get("ppo")
    if p:
        say(args, f"roversim train-report: ppo success {100 * p['mean_success_rate']:.0f} % "
                  f"(per run {', '.join(f'{100 * r:.0f}' for r in p['per_run_success_rate'])} %); "
                  f"wrote {out}")
    return 0


def demos_run(args: argparse.Namespace) -> int:
    """``roversim train-demos``: the heuristic agent's episodes as demonstrations."""
    if args.rung not in RUNG_IDS:
        raise ConfigError("unknown rung", key="--rung", value=args.rung,
                          allowed=", ".join(RUNG_IDS))
    if not 1 <= args.episodes <= 100_000:
        raise ConfigError("out of range", key="--episodes", value=args.episodes,
                          allowed="1 to 100000")
    if not 0 <= args.seed < 2**62:
        raise ConfigError("out of range", key="--seed", value=args.seed, allowed="0 to 2^62")
    from roversim.baselines import imitation

    out = out_dir(args)
    say(args, f"roversim train-demos: the heuristic agent on {args.episodes} episodes of "
              f"{RUNG_IDS[args.rung]}, seed {args.seed}")

    def progress(done: int, steps: int, successes: int) -> None:
        if done % 10 == 0 or done == args.episodes:
            say(args, f"roversim train-demos: {done}/{args.episodes} episodes, {steps} steps, "
                      f"{successes} goals")

    d = imitation.collect(args.rung, args.episodes, args.seed, progress)
    k = int(d.success.sum())
    lo, hi = wilson_interval(k, d.episodes)
    summary = {"rung": args.rung, "env": RUNG_IDS[args.rung], "episodes": d.episodes,
               "seed": args.seed, "steps": int(len(d.actions)), "modes": list(d.obs),
               "teacher": "heuristic", "successes": k, "success_ci95": [lo, hi],
               "ends": {e: d.end.count(e) for e in sorted(set(d.end))},
               "versions": versions()}
    with staged_out_dir(out, "train-demos") as stage:
        imitation.save(d, stage / "demos.npz")
        write_json(stage / "demos.json", summary)
    say(args, f"roversim train-demos: {len(d.actions)} steps, heuristic {k}/{d.episodes} goals; "
              f"wrote {out}")
    return 0
