"""The registration study's condition matrix: conditions cross the study, each changes the
terrain as it says, rows carry the condition and the verdict, bad conditions are one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from roversim.config import Scenario
from roversim.errors import ConfigError
from roversim.experiments import registration_trials as rt
from roversim.experiments.trials import Task

ROOT = Path(__file__).resolve().parent.parent

STUDY = {"kind": "registration", "terrains": 1, "stations_per_terrain": 1,
         "errors_per_station": 2, "shapes": ["irregular"], "methods": ["default"],
         "yaw_errors_deg": [0.0, 10.0], "raw_maps": True, "attitude": "terrain",
         "conditions": [
             {"name": "rocky", "terrain": {"site": "surveyor_vii"}},
             {"name": "plain", "terrain": {"site": "synthterrain_low",
                                           "ground": {"type": "fbm", "rms_slope_deg": 8.0}},
              "overlap": 0.5},
             {"name": "cyl", "terrain": {"shapes": ["cylinder"]}}]}


def _scen(**study) -> Scenario:
    return Scenario.model_validate({"seed": 5, "terrain": {"area_m": [24.0, 24.0]},
                                    "study": {**STUDY, **study}})


def test_conditions_cross_the_study_and_change_what_they_name():
    scen = _scen()
    assert rt.trial_count(scen) == 3 * 2
    specs = [rt.trial_spec(scen, i) for i in range(rt.trial_count(scen))]
    assert [s.condition for s in specs] == ["rocky"] * 2 + ["plain"] * 2 + ["cyl"] * 2
    assert {s.shape for s in specs if s.condition == "cyl"} == {"cylinder"}
    plain = rt.condition_scenario(scen, "plain")
    assert plain.terrain.site == "synthterrain_low"
    assert plain.terrain.ground.type == "fbm" and plain.terrain.ground.rms_slope_deg == 8.0
    assert plain.terrain.area_m == (24.0, 24.0)  # the rest of the terrain is the scenario's
    assert plain.study.overlap == 0.5 and plain.study.attitude == "terrain"
    assert rt.condition_scenario(scen, "rocky").study.overlap == scen.study.overlap
    rt.validate(scen)


def test_rows_carry_condition_and_verdict_and_the_plain_has_no_answer():
    scen = _scen()
    rows = {}
    for name in ("rocky", "plain"):
        specs = [s for s in (rt.trial_spec(scen, i) for i in range(rt.trial_count(scen)))
                 if s.condition == name]
        task = Task(scen.model_dump(mode="json"), specs[0].shape, 0, 0, specs, condition=name)
        rows[name] = rt.run_task(scen, task)
    for name, rs in rows.items():
        assert all(r["condition"] == name and r["verdict"] and not r["error"] for r in rs)
    # the rockless rolling plain at 50 % overlap is a different pair from the rock field's
    assert rows["plain"][0]["spacing_m"] > rows["rocky"][0]["spacing_m"]
    assert np.isfinite(float(rows["plain"][0]["verdict_std_x_m"]))
    # what each scene offers: Surveyor VII's rocks against SynthTerrain's nearly rockless law
    # (about 0.006 rocks over 10 cm per m^2: a footprint of 20 m^2 holds none or one)
    assert rows["rocky"][0]["rocks_in_both"] >= 2
    assert rows["plain"][0]["rocks_in_both"] <= 1


@pytest.mark.parametrize("cond,key", [
    ({"name": "x", "terrain": {"sight": "surveyor_i"}}, "study.conditions.x.terrain.sight"),
    ({"name": "x", "terrain": {"site": "mars"}}, "study.conditions.x.terrain.site"),
    ({"name": "x", "terrain": {"shapes": ["cylinder", "prism3"]}},
     "study.conditions.x.terrain.shapes"),
])
def test_a_bad_condition_is_one_line(cond, key):
    scen = _scen(conditions=[cond])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        rt.validate(scen)


def test_a_bad_condition_exits_2_before_any_work(tmp_path):
    data = {"name": "m", "seed": 1, "study": {**STUDY, "conditions": [
        {"name": "bad", "terrain": {"ground": {"type": "fbm", "rms_slope_deg": 99}}}]}}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    r = subprocess.run([sys.executable, "-m", "roversim", "sweep", str(path), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "study.conditions.bad.terrain.ground.rms_slope_deg" in lines[0]
    assert not (tmp_path / "out" / "trials.csv").exists()


def test_the_convergence_basin_is_per_condition():
    """Two conditions at the same initial error, one always right and one always wrong, are two
    points of the basin (rates 1 and 0), not one pooled 50 % point labelled by shape alone."""
    from roversim.report.registration_study import summarize

    rows = [{"trial_id": str(i), "condition": cond, "shape": "irregular", "method": "default",
             "success": ok, "terrain_id": str(i), "station_id": "0", "init_dyaw_deg": "10.0",
             "init_dx_m": "0.1", "init_dy_m": "0.1", "final_error_m": "0.01" if ok == "1" else "1",
             "final_yaw_error_deg": "0.1" if ok == "1" else "5", "seconds": "0.1",
             "verdict": "ok" if ok == "1" else "failed", "error": ""}
            for i, (cond, ok) in enumerate([("rocky", "1"), ("rocky", "1"), ("plain", "0"),
                                            ("plain", "0")])]
    s = summarize(_scen(), rows, 4)
    for basin in (s["by_yaw"], s["by_translation"]):
        assert [(b["condition"], b["successes"], b["trials"]) for b in basin] == \
            [("rocky", 2, 2), ("plain", 0, 2)]
