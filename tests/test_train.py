"""``roversim train``, ``train-eval`` and ``train-report``: flags, the missing extra, and (heavy,
rl extra) a short PPO run whose files are complete and consistent, whose training episodes
repeat exactly for the same seed and whose saved policy evaluates as it did in memory."""

from __future__ import annotations

import csv
import json
import math
import sys

import pytest

from roversim.cli import main


@pytest.mark.parametrize("argv, needle", [
    (["--rung", "hard"], "--rung: unknown rung"),
    (["--observation", "pixels"], "--observation: unknown observation mode"),
    (["--steps", "0"], "--steps: out of range"),
    (["--seed", "-1"], "--seed: must be >= 0"),
    (["--compare", "heuristic,oracle"], "--compare: unknown or repeated agent"),
    (["--eval-episodes", "-3"], "--eval-episodes: out of range"),
    (["--eval-policy", "greedy"], "--eval-policy: unknown evaluation policy"),
    (["--init", "/nonexistent/run"], "--init: not a `roversim train` folder"),
])
def test_bad_flags_are_one_line_errors_before_any_work(tmp_path, capsys, argv, needle):
    rc = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_without_the_rl_extra_one_line_names_the_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails
    rc = main(["train", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "pip install -e '.[rl]'" in err
    assert not (tmp_path / "o").exists()


def test_report_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    rc = main(["train-report", str(tmp_path / "x"), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 2 and "not a `roversim train` folder" in err and err.count("\n") == 1


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_train_eval_refuses_a_folder_that_is_not_a_run(tmp_path, capsys, kind):
    """A folder of something else, or a file given as the run folder (a traceback before)."""
    x = tmp_path / "x"
    x.mkdir() if kind == "folder" else x.write_text("not a run\n")
    for command in ("train-eval", "train-report"):
        rc = main([command, str(x), "--out", str(tmp_path / "r")])
        err = capsys.readouterr().err
        assert rc == 2 and "not a `roversim train` folder" in err and err.count("\n") == 1, err
        assert "Traceback" not in err and not (tmp_path / "r").exists()


def test_init_refuses_a_run_of_another_observation_mode(tmp_path, capsys):
    run = tmp_path / "earlier"
    run.mkdir()
    for name in ("model.zip", "vecnormalize.pkl"):
        (run / name).write_bytes(b"x")
    (run / "train.json").write_text(json.dumps({"observation": "compact"}))
    rc = main(["train", "--observation", "state", "--init", str(run), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "--init: that run's observation is 'compact'" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.heavy
def test_a_short_run_writes_consistent_files_and_repeats_for_the_same_seed(tmp_path):
    pytest.importorskip("stable_baselines3")
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        rc = main(["-q", "train", "--rung", "easy", "--steps", "2048", "--seed", "7",
                   "--eval-episodes", "2", "--compare", "heuristic", "--out", str(out)])
        assert rc == 0
        runs.append(out)
    out = runs[0]
    for name in ("train.json", "curve.csv", "episodes.csv", "eval.csv", "curve.png",
                 "model.zip", "vecnormalize.pkl"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "train.json").read_text())
    assert s["steps"] == 2048 and s["observation"] == "compact"
    assert set(s["eval"]) == {"ppo", "heuristic"} and s["eval"]["ppo"]["episodes"] == 2
    assert s["versions"]["stable_baselines3"] and s["versions"]["torch"]
    episodes = _rows(out / "episodes.csv")
    curve = _rows(out / "curve.csv")
    assert len(episodes) == len(curve) == s["training_episodes"] > 0
    # the curve's last point is the success rate of the last (up to) 50 training episodes
    last = episodes[-50:]
    assert float(curve[-1]["success_rate"]) == pytest.approx(
        sum(e["success"] == "True" for e in last) / len(last))
    assert max(int(e["steps"]) for e in episodes) <= 2048
    # same seed, same training episodes and evaluation (PyTorch on one thread, seeded)
    assert _rows(runs[1] / "episodes.csv") == episodes
    no_wall = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
    assert no_wall(_rows(runs[1] / "eval.csv")) == no_wall(_rows(out / "eval.csv"))
    # the saved policy, loaded again, plays the same evaluation episodes as it did in memory
    rc = main(["-q", "train-eval", str(out), "--eval-episodes", "2", "--compare", "heuristic",
               "--out", str(tmp_path / "again")])
    assert rc == 0
    assert no_wall(_rows(tmp_path / "again" / "eval.csv")) == no_wall(_rows(out / "eval.csv"))
    rc = main(["-q", "train-report", *map(str, runs), "--out", str(tmp_path / "rep")])
    rep = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert rc == 0 and (tmp_path / "rep" / "curves.png").stat().st_size > 0
    ppo = rep["agents"]["ppo"]
    assert ppo["pooled_episodes"] == 4 and len(ppo["per_run_success_rate"]) == 2
    # the heuristic's episodes do not depend on the training: counted once, not per run
    assert rep["agents"]["heuristic"]["pooled_episodes"] == 2


@pytest.mark.heavy
def test_init_continues_the_earlier_runs_statistics_and_stochastic_evaluation_is_seeded(tmp_path):
    """A run from ``--init`` keeps counting the earlier run's observation statistics (a fresh
    run would start its count again), and the stochastic policy's actions are Gaussian samples
    around the network's mean that repeat for the same episode seed."""
    pytest.importorskip("stable_baselines3")
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from roversim.baselines.ppo import PolicyAgent, make_env

    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["-q", "train", "--steps", "1024", "--seed", "1", "--eval-episodes", "0",
                 "--out", str(a)]) == 0
    assert main(["-q", "train", "--rung", "dense", "--steps", "1024", "--seed", "1",
                 "--eval-episodes", "0", "--init", str(a), "--out", str(b)]) == 0
    venv = DummyVecEnv([lambda: make_env("easy", "compact")])
    count = lambda run: VecNormalize.load(str(run / "vecnormalize.pkl"), venv).obs_rms.count  # noqa: E731
    steps_a = json.loads((a / "train.json").read_text())["steps"]
    steps_b = json.loads((b / "train.json").read_text())["steps"]
    # one observation per step plus the first reset's, counted from VecNormalize's 1e-4
    assert count(a) == pytest.approx(steps_a + 1 + 1e-4)
    assert count(b) == pytest.approx(count(a) + steps_b + 1)
    rec = json.loads((b / "train.json").read_text())["init"]
    assert rec["run"] == str(a) and rec["rung"] == "easy" and rec["steps"] == steps_a

    model = PPO.load(b / "model.zip", device="cpu")
    vn = VecNormalize.load(str(b / "vecnormalize.pkl"), venv)
    obs, _ = make_env("dense", "compact").reset(seed=5)
    t, _ = model.policy.obs_to_tensor(vn.normalize_obs(obs))
    with torch.no_grad():
        d = model.policy.get_distribution(t).distribution
    mu, sd = d.mean.numpy()[0], d.stddev.numpy()[0]
    agent = PolicyAgent(model, vn, "stochastic")
    draws = []
    for seed in range(2000):
        agent.reset(seed)
        draws.append(agent.act(obs))
    draws = np.array(draws)
    agent.reset(7)
    assert np.array_equal(agent.act(obs), draws[7])  # the same episode seed, the same action
    # the mean of a Gaussian clipped to [-1, 1], in closed form, and the share clipped at +1
    cdf = lambda x: 0.5 * (1 + np.vectorize(math.erf)(x / math.sqrt(2)))  # noqa: E731
    pdf = lambda x: np.exp(-x * x / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    lo, hi = (-1 - mu) / sd, (1 - mu) / sd
    expected = -cdf(lo) + (1 - cdf(hi)) + mu * (cdf(hi) - cdf(lo)) + sd * (pdf(lo) - pdf(hi))
    n = len(draws)
    assert np.all(np.abs(draws.mean(0) - expected) < 4.5 * sd / math.sqrt(n))
    share = (draws >= 1).mean(0)
    assert np.all(np.abs(share - (1 - cdf(hi))) < 4.5 * 0.5 / math.sqrt(n))
    det = PolicyAgent(model, vn, "deterministic").act(obs)
    assert np.allclose(det, np.clip(mu, -1, 1), atol=1e-6)


def test_report_refuses_runs_of_different_evaluation_policies(tmp_path, capsys):
    """A policy's samples and its mean action succeed at different rates: pooling a
    stochastic 20 % run with a deterministic 90 % one gave one 55 % rate."""
    runs = []
    for name, policy, k in (("a", "stochastic", 2), ("b", "deterministic", 9)):
        run = tmp_path / name
        run.mkdir()
        ev = {"ppo": {"success_rate": k / 10, "successes": k, "episodes": 10,
                      "contact_steps_mean": 0.0}}
        (run / "train.json").write_text(json.dumps({
            "rung": "easy", "observation": "compact", "eval_policy": policy, "eval": ev,
            "eval_seeds": list(range(10)), "seed": 0, "steps": 100, "train_wall_s": 1.0}))
        (run / "curve.csv").write_text("steps,success_rate\n100,0.5\n")
        runs.append(str(run))
    assert main(["train-report", *runs, "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "different --eval-policy" in err[0]
    assert not (tmp_path / "rep").exists()
