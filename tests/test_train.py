"""``roversim train`` and ``roversim train-report``: flags, the missing extra, and (heavy, rl
extra) a short PPO run whose files are complete and consistent and whose training episodes
repeat exactly for the same seed."""

from __future__ import annotations

import csv
import json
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
    rc = main(["-q", "train-report", *map(str, runs), "--out", str(tmp_path / "rep")])
    rep = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert rc == 0 and (tmp_path / "rep" / "curves.png").stat().st_size > 0
    ppo = rep["agents"]["ppo"]
    assert ppo["pooled_episodes"] == 4 and len(ppo["per_run_success_rate"]) == 2
    # the heuristic's episodes do not depend on the training: counted once, not per run
    assert rep["agents"]["heuristic"]["pooled_episodes"] == 2
