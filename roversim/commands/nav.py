"""``roversim nav``: run an agent for seeded episodes of a navigation environment.

Episode i is ``env.reset(seed=SEED + i)``: a fresh field, start and goal, reproducible. Outputs in
``--out``: ``nav.json`` (success rate, collisions, path lengths, how episodes ended, the
environment's parameters, one record per episode), ``episodes.csv`` (the same records, one row
each), ``paths.png`` (every true and believed path in the start-goal frame) and
``episodes.png`` (the environment's top-down picture at the end of each episode, up to 20).
"""

from __future__ import annotations

import argparse
import csv
import math
import time

import gymnasium as gym

from roversim.commands.common import out_dir, progress_bar, say
from roversim.config import SEED_LIMIT
from roversim.envs.agents import AGENTS, make_agent, run_episode
from roversim.errors import ConfigError
from roversim.io import atomic_writer, write_json
from roversim.outputs import staged_out_dir
from roversim.report.nav_figs import plot_episode_images, plot_paths
from roversim.versions import versions

ENVS = ("roversim/LunarNav-v0", "roversim/LunarNavMapped-v0")
MAX_PICTURES = 20
MAX_EPISODES = 100_000  # days of stepping: more is a mistake (and nav does not resume)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("nav", help="run a heuristic or random agent in the Gymnasium navigation "
                                   "environment; write nav.json, episodes.csv, paths.png")
    p.add_argument("--episodes", type=int, default=20, metavar="N", help="episodes (default 20)")
    p.add_argument("--agent", default="heuristic", help="heuristic (default) or random")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="episode i is reset with seed S + i (default 0)")
    p.add_argument("--env", default=ENVS[0], metavar="ID",
                   help=f"environment id (default {ENVS[0]}; also {ENVS[1]})")
    p.add_argument("--slip", type=float, default=None, metavar="S",
                   help="constant slip ratio S (default: the environment's, uniform 0-5 %%)")
    p.add_argument("--goal-distance", type=float, default=None, metavar="M",
                   help="fixed goal distance in metres (default: uniform 20-50 m)")
    p.add_argument("--site", default=None, help="rock site (default surveyor_vii)")
    p.add_argument("--pose", default=None, help="estimated (default) or true: the pose the "
                                                "observation uses")
    p.set_defaults(func=run)


def _env_kwargs(args: argparse.Namespace) -> dict:
    kw: dict = {}
    if args.slip is not None:
        if not (-1.0 <= args.slip <= 1.0) or math.isnan(args.slip):
            raise ConfigError("slip ratio out of range", key="--slip", value=args.slip,
                              allowed="[-1, 1]")
        kw["slip"] = args.slip
    if args.goal_distance is not None:
        kw["goal_distance_m"] = args.goal_distance
    if args.site is not None:
        kw["terrain"] = {"site": args.site}
    if args.pose is not None:
        kw["pose"] = args.pose
    return kw


def _check(args: argparse.Namespace) -> None:
    if not 1 <= args.episodes <= MAX_EPISODES:
        raise ConfigError("out of range", key="--episodes", value=args.episodes,
                          allowed=f"1 to {MAX_EPISODES:,} (an episode takes seconds to minutes)")
    if args.agent not in AGENTS:
        raise ConfigError("unknown agent", key="--agent", value=args.agent,
                          allowed=", ".join(AGENTS))
    if args.env not in ENVS:
        raise ConfigError("unknown environment", key="--env", value=args.env,
                          allowed=", ".join(ENVS))
    if not 0 <= args.seed <= SEED_LIMIT - args.episodes:
        raise ConfigError("out of range", key="--seed", value=args.seed,
                          allowed=f"0 to {SEED_LIMIT - args.episodes} for {args.episodes} episodes "
                          "(seeds are below 2^63)")
    d = args.goal_distance
    if d is not None and not (0.0 < d <= 1000.0):  # NaN compares False
        raise ConfigError("the goal's distance out of range", key="--goal-distance", value=d,
                          allowed="0 < M <= 1000 (metres)")


#: the environment's keys the flags set, for naming the flag in an error
FLAG_OF_KEY = {"slip": "--slip", "goal_distance_m": "--goal-distance", "terrain": "--site",
               "pose": "--pose"}


def _make_env(args: argparse.Namespace, kwargs: dict) -> gym.Env:
    """The environment, a bad flag value named by its flag."""
    try:
        return gym.make(args.env, render_mode="rgb_array", **kwargs)
    except ConfigError as e:
        flag = FLAG_OF_KEY.get((e.key or "").split(".")[0])
        if flag is None:
            raise
        value = e.value if e.value is not None else getattr(args, flag[2:].replace("-", "_"))
        raise ConfigError(e.message, key=flag, value=value, allowed=e.allowed) from None


def summarize(results: list, goal_radius_m: float) -> dict:
    """Success rate, collisions, path lengths and ends over episodes."""
    n = len(results)
    ok = [r for r in results if r.success]
    ends: dict[str, int] = {}
    for r in results:
        ends[r.end] = ends.get(r.end, 0) + 1
    mean = lambda xs: (sum(xs) / len(xs)) if xs else None  # noqa: E731
    return {
        "episodes": n,
        "successes": len(ok),
        "success_rate": len(ok) / n if n else None,
        "ends": ends,
        "collisions_total": sum(r.collisions for r in results),
        "collisions_per_episode": mean([r.collisions for r in results]),
        "episodes_with_collision": sum(1 for r in results if r.collisions > 0),
        "path_length_mean_m": mean([r.path_length_m for r in results]),
        "path_length_success_mean_m": mean([r.path_length_m for r in ok]),
        "path_over_straight_line_success_mean": mean(
            [r.path_length_m / max(r.goal_distance_m - goal_radius_m, 1e-9) for r in ok]),
        "goal_distance_mean_m": mean([r.goal_distance_m for r in results]),
        "final_distance_mean_m": mean([r.final_distance_m for r in results]),
        "localization_error_final_mean_m": mean([r.localization_error_m for r in results]),
        "localization_error_per_path_m_mean": mean(
            [r.localization_error_m / r.path_length_m for r in results if r.path_length_m > 1.0]),
        "sim_time_mean_s": mean([r.sim_time_s for r in results]),
        "reward_mean": mean([r.reward for r in results]),
    }


def run(args: argparse.Namespace) -> int:
    _check(args)
    kwargs = _env_kwargs(args)

    out = out_dir(args)
    env = _make_env(args, kwargs)
    results, images, labels = [], [], []
    t0 = time.perf_counter()
    bar = progress_bar(args, args.episodes, "nav", "episodes")
    try:
        cfg = env.unwrapped.cfg
        agent = make_agent(args.agent, env, seed=args.seed)
        for i in range(args.episodes):
            seed = args.seed + i
            r = run_episode(env, agent, seed)
            results.append(r)
            if len(images) < MAX_PICTURES:
                images.append(env.render())
                labels.append(f"seed {seed}: {r.end}, {r.collisions} collisions, path "
                              f"{r.path_length_m:.1f} m, goal {r.goal_distance_m:.1f} m")
            line = (f"roversim nav: episode {i + 1}/{args.episodes} (seed {seed}): {r.end}, "
                    f"{r.steps} steps, path {r.path_length_m:.1f} m, {r.collisions} collisions, "
                    f"localization error {r.localization_error_m:.2f} m")
            if bar.disable:
                say(args, line)
            bar.update(1)
    finally:
        bar.close()
        env.close()
    wall = time.perf_counter() - t0
    summary = {"env": args.env, "agent": args.agent, "seed": args.seed,
               **summarize(results, cfg.goal_radius_m),
               "wall_s": round(wall, 2),
               "steps_per_s": sum(r.steps for r in results) / wall if wall > 0 else None,
               "env_kwargs": kwargs, "config": cfg.model_dump(mode="json"),
               "per_episode": [r.summary() for r in results], "versions": versions()}
    with staged_out_dir(out, "nav") as stage:
        write_nav_outputs(stage, args, cfg, summary, results, images, labels)
    say(args, f"roversim nav: {args.agent} agent on {args.env}: success {summary['successes']}/"
              f"{len(results)} ({100 * summary['success_rate']:.0f} %), collisions "
              f"{summary['collisions_total']}, mean path {summary['path_length_mean_m']:.1f} m "
              f"-> {out}")
    return 0


def write_nav_outputs(out, args, cfg, summary, results, images, labels) -> None:  # noqa: ANN001
    """nav.json, episodes.csv, paths.png, episodes.png."""

    write_json(out / "nav.json", summary)
    rows = [r.summary() for r in results]
    with atomic_writer(out / "episodes.csv") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else
                            " ".join(f"{x:.3f}" for x in v) if isinstance(v, tuple) else v)
                        for k, v in row.items()})
    eps = [{**r.summary(), "true_path": r.true_path, "estimated_path": r.estimated_path}
           for r in results]
    plot_paths(eps, out / "paths.png", cfg.goal_radius_m,
               f"{args.env}, {args.agent} agent: {summary['successes']}/{len(results)} reached "
               f"the goal, {summary['collisions_total']} collisions")
    plot_episode_images(images, labels, out / "episodes.png")
