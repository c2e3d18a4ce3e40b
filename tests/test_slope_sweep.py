"""Slope sweeps (``study.kind: slope``): enumeration and run order, one-line errors for bad
keys and values, and a tiny run through the real machinery whose measured slip on a 10-degree
incline matches the single-wheel model and rises with slope."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from roversim.config import load_scenario
from roversim.errors import ConfigError
from roversim.experiments.slope_trials import trial_scenario
from roversim.experiments.study import build_tasks, run_order, run_study, trial_count, trial_spec
from roversim.terramechanics import WheelSoilModel, soil_preset, steady_state

ROOT = Path(__file__).resolve().parent.parent

# two climbs of 2 m (steady window after 0.6 m) on bare inclines (no relief: the path's slope is
# the incline's, so the model's prediction applies as it stands)
TINY = """
name: slope-test
seed: 5
world:
  gravity_body: moon
study:
  kind: slope
slope_study:
  slopes_deg: [0.0, 10.0]
  soils: [lunar_regolith]
  payloads_kg: [0.0]
  seeds: 1
  distance_m: 2.0
  startup_m: 0.6
  relief_rms_slope_deg: 0.0
"""


def _scenario(tmp_path: Path, text: str = TINY) -> Path:
    f = tmp_path / "slope.yaml"
    f.write_text(text)
    return f


def test_enumeration_cells_seeds_and_run_order(tmp_path: Path) -> None:
    text = TINY.replace("soils: [lunar_regolith]", "soils: [lunar_regolith, toyoura_sand]") \
        .replace("payloads_kg: [0.0]", "payloads_kg: [0.0, 80.0]").replace("seeds: 1", "seeds: 3")
    scen = load_scenario(_scenario(tmp_path, text))
    assert trial_count(scen) == 2 * 2 * 2 * 3 == 24
    specs = [trial_spec(scen, i) for i in range(24)]
    assert [(s.soil, s.payload_kg, s.slope_deg) for s in specs[:6:3]] == [
        ("lunar_regolith", 0.0, 0.0), ("lunar_regolith", 0.0, 10.0)]
    assert specs[-1].soil == "toyoura_sand" and specs[-1].payload_kg == 80.0
    assert {s.seed_id for s in specs} == {0, 1, 2}
    order = run_order(scen)
    assert sorted(order) == list(range(24))
    assert {trial_spec(scen, i).seed_id for i in order[:8]} == {0}   # seed-major
    assert len(build_tasks(scen)) == 24                               # one climb per task
    # seed k is the same relief in every cell; the trial scenario is an uphill incline
    tasks = build_tasks(scen)
    seeds = {(t.trials[0].seed_id, t.trial_seed(t.trials[0])) for t in tasks}
    assert len(seeds) == 3
    ts = trial_scenario(scen, specs[-1], 7)
    assert ts.terrain.ground.type == "incline" and ts.terrain.ground.incline_deg == 10.0
    assert ts.slip.model == "terramechanics" and ts.slip.soil.preset == "toyoura_sand"
    assert ts.rover.payload_kg == 80.0 and ts.drive.start_yaw_deg == 0.0


@pytest.mark.parametrize("old,new,key", [
    ("  seeds: 1", "  seed_count: 1", "slope_study.seed_count"),
    ("soils: [lunar_regolith]", "soils: [mud]", "slope_study.soils"),
    ("slopes_deg: [0.0, 10.0]", "slopes_deg: [0.0, 50.0]", "slope_study.slopes_deg"),
    ("payloads_kg: [0.0]", "payloads_kg: [-5.0]", "slope_study.payloads_kg"),
    ("startup_m: 0.6", "startup_m: 2.5", "slope_study"),
])
def test_bad_key_or_value_is_one_config_error(tmp_path: Path, old: str, new: str, key: str) -> None:
    with pytest.raises(ConfigError) as e:
        load_scenario(_scenario(tmp_path, TINY.replace(old, new)))
    assert key in str(e.value) and "\n" not in str(e.value)


def test_soil_parameters_a_slope_sweep_would_ignore_are_refused(tmp_path: Path) -> None:
    """The trials and the model's columns run slope_study.soils' presets as they are: a soil
    of phi 20 deg and no cohesion (which cannot climb 10 deg) gave the preset's rows exactly."""
    from roversim.experiments.slope_trials import validate

    text = TINY + ("slip:\n  model: terramechanics\n"
                   "  soil: {preset: lunar_regolith, phi_deg: 20.0, c_pa: 0.0}\n")
    with pytest.raises(ConfigError, match="slip.soil: a slope sweep runs the presets") as e:
        validate(load_scenario(_scenario(tmp_path, text)))
    assert "c_pa, phi_deg" in str(e.value)
    validate(load_scenario(_scenario(tmp_path)))


def test_tiny_run_matches_the_single_wheel_model(tmp_path: Path) -> None:
    scen = load_scenario(_scenario(tmp_path))
    out = tmp_path / "out"
    s = run_study(scen, out, workers=1, progress=False)
    assert s["trials_done"] == 2 and s["trials_failed"] == 0
    for name in ("trials.csv", "summary.csv", "summary.json", "summary.md", "slip_vs_slope.png"):
        assert (out / name).is_file(), name
    with open(out / "trials.csv", newline="") as f:
        rows = {float(r["slope_deg"]): r for r in csv.DictReader(f)}
    r10 = rows[10.0]
    load = float(r10["wheel_load_n"])
    model = WheelSoilModel(soil_preset("lunar_regolith"), float(r10["wheel_radius_m"]),
                           float(r10["wheel_width_m"]))
    expected = steady_state(model, load, 10.0)[0]
    assert abs(float(r10["steady_slip"]) - expected) < 0.03
    assert float(rows[10.0]["steady_slip"]) > float(rows[0.0]["steady_slip"]) + 0.1
    assert all(r["end_reason"] == "completed" and r["climbed"] == "1" for r in rows.values())
    summary = json.loads((out / "summary.json").read_text())
    assert [c["slope_deg"] for c in summary["cells"]] == [0.0, 10.0]
    assert summary["gradeable"][0]["steepest_climbed_all_seeds_deg"] == 10.0
    assert 15.0 < summary["gradeable"][0]["model_max_gradeable_deg"] < 30.0
    with open(out / "summary.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 2


@pytest.mark.heavy
def test_shipped_slope_sweep_runs_and_climbs_less_on_steeper_slopes(tmp_path: Path) -> None:
    """The whole shipped sweep (minutes on 2 cores): every trial runs; on every soil and load
    every seed climbs the flat, the climbed fraction never rises with slope, and no seed climbs
    a slope steeper than the single-wheel model's gradeable slope."""
    scen = load_scenario("slope_sweep")
    s = run_study(scen, tmp_path / "out", workers=2, progress=False)
    assert s["trials_done"] == trial_count(scen) and s["trials_failed"] == 0
    for g in s["gradeable"]:
        cells = [c for c in s["cells"] if c["soil"] == g["soil"] and c["payload_kg"] == g["payload_kg"]]
        cells = sorted(cells, key=lambda c: c["slope_deg"])
        rates = [c["climbed_fraction"]["rate"] for c in cells]
        assert rates[0] == 1.0 and all(b <= a for a, b in zip(rates, rates[1:])), rates
        beyond = [c for c in cells if c["slope_deg"] > g["model_max_gradeable_deg"]]
        assert beyond and all(c["climbed_fraction"]["rate"] == 0.0 for c in beyond)
