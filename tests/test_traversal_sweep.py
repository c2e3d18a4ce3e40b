"""Traversal sweeps: enumeration, the drive's scenario, physical invariants of the rows, the
registration's paired improvement, identical results for 1 and 2 workers (and Ray), kill -9 and
resume, one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sweep_helpers import (
    alive,
    descendants,
    kill_group,
    kill_mid_sweep,
    run_sweep,
    start_sweep,
    stop_with,
    trial_rows,
    wait_rows,
)

from roversim.config import load_scenario
from roversim.experiments.study import build_tasks, trial_count, trial_spec
from roversim.experiments.traversal_trials import TIMING_COLUMNS, columns, drive_scenario

ROOT = Path(__file__).resolve().parent.parent

# very short drives (1.8 m of odometry; stations every 0.8 m true = 0.8 / 0.9 m of odometry for
# the planner's 10 % slip: at 0, 0.89 and 1.78 m), one seed: two drives
SWEEP = """
name: trav-sweep-test
seed: 11
terrain:
  site: surveyor_vii
  shapes: [irregular]
slip:
  model: constant
localmap:
  station_spacing_m: 0.8
  planning_slip: 0.1
mapping:
  slip_prior: online
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: grid
  obstacles:
    min_height_m: 0.05
study:
  kind: traversal
traversal_study:
  axes:
    slip.ratio: [0.0, 0.3]
  seeds: 1
  methods: [none, default]
  distance_m: 1.8
"""


def _scenario(tmp_path: Path, text: str = SWEEP) -> Path:
    f = tmp_path / "sweep.yaml"
    f.write_text(text)
    return f


def _rows(out: Path) -> dict[int, dict[str, str]]:
    return trial_rows(out, drop=TIMING_COLUMNS)


def test_enumeration_one_drive_per_combination_and_seed(tmp_path):
    text = SWEEP.replace("slip.ratio: [0.0, 0.3]",
                         "slip.ratio: [0.0, 0.2, 0.4]\n    odometry.encoder_scale_error: [-0.02, 0.02]"
                         ).replace("seeds: 1", "seeds: 2")
    scen = load_scenario(_scenario(tmp_path, text))
    assert trial_count(scen) == 3 * 2 * 2 * 2 == 24
    tasks = build_tasks(scen)
    assert len(tasks) == 3 * 2 * 2  # combinations x seeds: one drive each
    assert sorted(s.trial_id for t in tasks for s in t.trials) == list(range(24))
    for t in tasks:
        assert [s.method for s in t.trials] == ["none", "default"]
        assert len({s.values for s in t.trials}) == 1
    # run order: seed 0 of all six combinations (both methods of a drive together), then seed 1
    first = build_tasks(scen, 12)
    assert [t.seed_id for t in first] == [0] * 6
    assert sorted(t.combo_id for t in first) == list(range(6))
    assert all([s.method for s in t.trials] == ["none", "default"] for t in first)
    assert [len(t.trials) for t in build_tasks(scen, 3)] == [2, 1]  # drives in order
    rest = build_tasks(scen, 24, skip={s.trial_id for t in first for s in t.trials})
    assert [t.seed_id for t in rest] == [1] * 6 and sum(len(t.trials) for t in rest) == 12
    s = trial_spec(scen, 13)  # 13 = ((combo 3) * 2 seeds + seed 0) * 2 methods + 1
    assert (s.combo_id, s.seed_id, s.method) == (3, 0, "default")
    assert dict(s.values) == {"slip.ratio": 0.2, "odometry.encoder_scale_error": 0.02}
    cols = columns(scen)
    assert "slip.ratio" in cols and "odometry.encoder_scale_error" in cols


def test_drive_scenario_applies_axes_and_pairs_seeds(tmp_path):
    scen = load_scenario(_scenario(tmp_path, SWEEP.replace("seeds: 1", "seeds: 2")))
    tasks = build_tasks(scen)
    by = {(t.combo_id, t.seed_id): t for t in tasks}
    # seed k is the same draw for every axis value, and differs between seeds
    assert by[(0, 1)].trial_seed() == by[(1, 1)].trial_seed() != by[(0, 0)].trial_seed()
    d = drive_scenario(scen, (("slip.ratio", 0.3),), 5)
    assert d.slip.ratio == 0.3 and d.seed == 5 and d.drive.distance_m == 1.8
    assert d.drive.start_yaw_deg == 0.0
    # the strip: the drive, both start margins (2 m + 0.8 m rover half length), 1.5 x 6 m ahead
    assert d.terrain.area_m == pytest.approx((1.8 + 2 * 2.8 + 9.0, 14.0))
    shp = drive_scenario(scen, (("terrain.shape", "prism5"),), 5)
    assert shp.terrain.shapes == ["prism5"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("trav")
    scen = _scenario(d)
    r = run_sweep(scen, d / "w1", "--workers", "1")
    assert r.returncode == 0, r.stderr
    return scen, _rows(d / "w1"), d / "w1"


def test_rows_obey_the_physics_and_registration_helps_at_slip(reference):
    _, ref, out = reference
    assert len(ref) == 4 and not any(r["error"] for r in ref.values())
    for r in ref.values():
        s = float(r["slip.ratio"])
        assert r["end_reason"] == "completed"
        # constant slip s: the wheels' odometry overstates the true path by the factor 1/(1-s)
        assert float(r["measured_slip"]) == pytest.approx(s, abs=0.03)
        true_path = float(r["distance_odometry_m"]) * (1 - s)
        assert float(r["distance_true_m"]) == pytest.approx(true_path, abs=0.06)
        if r["method"] == "none":  # odometry only: its errors are the drive's odometry errors
            assert r["final_position_error_m"] == r["final_position_error_odometry_m"]
            assert r["map_rmse_m"] == r["map_rmse_odometry_m"]
            assert r["converged_fraction"] == "nan"
            assert r["pairs_ok"] == r["pairs_degenerate"] == r["pairs_failed"] == "nan"
            for f in ("cells_within_tolerance", "rock_f1"):
                assert r[f"map_{f}"] == r[f"map_{f}_odometry"]
        else:  # every registered pair has a verdict, counted once
            assert sum(float(r[f"pairs_{v}"]) for v in ("ok", "degenerate", "failed")) \
                == float(r["pairs"])
        # the maps placed by the true poses: the stereo error (1-4 cm inside 6 m) keeps nearly
        # every cell of a flat strip within the score's 5 cm
        assert float(r["map_cells_within_tolerance_true_poses"]) > 0.9
    slipping = [r for r in ref.values() if r["slip.ratio"] == "0.3"]
    for r in slipping:
        # the last station is 2 x 0.8 / 0.9 m of odometry out: odometry is about 0.3 x that ahead
        assert int(r["local_maps"]) == 3
        assert float(r["final_position_error_odometry_m"]) == pytest.approx(0.3 * 1.78, abs=0.08)
        if r["method"] == "default":  # registered maps bring it back to centimetres
            assert float(r["final_position_error_m"]) < 0.1
            assert float(r["accepted_fraction"]) == 1.0
            assert float(r["slip_estimate"]) == pytest.approx(0.3, abs=0.05)
            # ... and the map's score to the sensor's ceiling (the same maps placed by the true
            # poses); odometry's 0.5 m along-track error smears the rocks (on flat ground the
            # elevation score hardly sees it: a misplaced plane is still the plane)
            f = {k: float(v) for k, v in r.items() if k.startswith("map_")}
            assert f["map_cells_within_tolerance"] == pytest.approx(
                f["map_cells_within_tolerance_true_poses"], abs=0.01)
            assert f["map_rock_f1"] == pytest.approx(f["map_rock_f1_true_poses"], abs=0.1)
            assert f["map_rock_f1"] > f["map_rock_f1_odometry"] + 0.2


def test_report_tables_and_figures(reference):
    import json

    _, ref, out = reference
    s = json.loads((out / "summary.json").read_text())
    assert s["trials_done"] == 4 and s["drives"] == 2
    g = next(g for g in s["groups"] if g["values"] == {"slip.ratio": 0.3} and g["method"] == "default")
    r = next(r for r in ref.values() if r["slip.ratio"] == "0.3" and r["method"] == "default")
    assert g["position_error_reduction_m"]["mean"] == pytest.approx(
        float(r["final_position_error_odometry_m"]) - float(r["final_position_error_m"]))
    # the group's pairs per verdict are its drive's, and with the unregistered ones all pairs
    v = g["pairs_verdicts"]
    assert [v[k] for k in ("ok", "degenerate", "failed")] == \
        [int(float(r[f"pairs_{k}"])) for k in ("ok", "degenerate", "failed")]
    assert sum(v.values()) == int(r["pairs"])
    md = (out / "summary.md").read_text()
    assert md.count("| 0.3 |") == 2 and "reduction vs odometry" in md
    assert " / ".join(str(n) for n in v.values()) in md
    import platform

    import numpy

    assert s["versions"]["numpy"] == numpy.__version__  # the sweep ran in this interpreter
    assert s["versions"]["python"] == platform.python_version()
    assert f"numpy {numpy.__version__}" in md
    for stem in ("position_error", "heading_error", "map_rmse"):
        assert (out / f"{stem}_vs_slip_ratio.png").stat().st_size > 5000


def test_summary_means_and_intervals_across_seeds(tmp_path):
    """Per combination and method: the mean across seeds and its Student-t 95 % interval; the
    baseline from each drive's odometry columns; the paired reduction on the same drives; the
    same summary whatever order the rows come in."""
    import json

    from roversim.report.traversal_study import summarize

    scen = load_scenario(_scenario(tmp_path, SWEEP.replace("seeds: 1", "seeds: 4")))
    T975_3 = 3.182446  # Student t, 97.5 % quantile, 3 degrees of freedom (4 seeds), from tables
    odo = {0: [0.1, 0.2, 0.3, 0.4], 1: [1.0, 1.2, 1.1, 0.9]}
    reg = {0: [0.15, 0.1, 0.2, 0.25], 1: [0.1, 0.3, 0.2, 0.2]}
    rows = []
    for c in (0, 1):
        for k in range(4):
            for m, e in (("none", odo[c][k]), ("default", reg[c][k])):
                rows.append({"trial_id": str(len(rows)), "combo_id": str(c), "seed_id": str(k),
                             "method": m, "error": "", "slip.ratio": ["0.0", "0.3"][c],
                             "final_position_error_odometry_m": str(odo[c][k]),
                             "final_position_error_m": str(e)})
    s = summarize(scen, rows, len(rows))
    assert len(s["groups"]) == 4  # two combinations x (odometry, default)
    # the rows in the order workers finished them: the same summary to the last bit
    shuffled = [rows[i] for i in np.random.default_rng(0).permutation(len(rows))]
    assert json.dumps(summarize(scen, shuffled, len(rows)), default=str) == json.dumps(s, default=str)
    for g in s["groups"]:
        c = g["combo_id"]
        v = np.array(odo[c] if g["method"] == "none" else reg[c])
        half = T975_3 * v.std(ddof=1) / 2.0
        e = g["final_position_error_m"]
        assert (e["mean"], e["ci95_low"], e["ci95_high"], e["n"]) == pytest.approx(
            (v.mean(), v.mean() - half, v.mean() + half, 4), rel=1e-6)
        if g["method"] == "default":
            d = np.array(odo[c]) - np.array(reg[c])
            assert g["position_error_reduction_m"]["mean"] == pytest.approx(d.mean())
            assert g["position_error_reduction_m"]["ci95_high"] == pytest.approx(
                d.mean() + T975_3 * d.std(ddof=1) / 2.0, rel=1e-6)


def test_trial_rerun_alone_reproduces_its_row(reference, tmp_path):
    import json

    _, ref, out = reference
    tid = next(i for i, r in ref.items() if r["slip.ratio"] == "0.3" and r["method"] == "default")
    r = subprocess.run([sys.executable, "-m", "roversim", "trial", str(out), "--id", str(tid),
                        "--out", str(tmp_path / "t")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    row = json.loads((tmp_path / "t" / "trial.json").read_text())
    assert repr(row["final_position_error_m"]) == ref[tid]["final_position_error_m"]
    assert len(row["pairs_detail"]) == 2 and (tmp_path / "t" / "global_map.png").is_file()
    # the row's verdict counts are those of the pairs the rerun details one by one
    labels = [p["verdict"].split("(")[0] for p in row["pairs_detail"]]
    for v in ("ok", "degenerate", "failed"):
        assert float(ref[tid][f"pairs_{v}"]) == labels.count(v)


def test_same_results_with_two_workers(reference, tmp_path):
    scen, ref, _ = reference
    r = run_sweep(scen, tmp_path / "w2", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "w2") == ref


@pytest.mark.heavy
def test_ray_executor_gives_the_same_results(reference, tmp_path):
    pytest.importorskip("ray")
    scen, ref, _ = reference
    r = run_sweep(scen, tmp_path / "ray", "--executor", "ray", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(tmp_path / "ray") == ref


def test_kill_9_then_resume_runs_every_trial_exactly_once(reference, tmp_path):
    scen, ref, _ = reference
    out = tmp_path / "killed"
    n_before = kill_mid_sweep(scen, out, workers=1, after_rows=1, cwd=ROOT)
    assert 0 < n_before < 4, n_before
    r = run_sweep(scen, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(out) == ref


def test_sigterm_stops_the_sweep_and_its_workers_and_it_resumes(reference, tmp_path):
    """SIGTERM to the coordinator (what ``timeout`` or a batch system sends) unwinds as Ctrl-C
    does: exit 143 with one line, the pool's workers ended rather than left to finish their
    drives, and the same command then completes the sweep with the rows of an uninterrupted
    one."""
    import signal
    import time

    scen, ref, _ = reference
    out = tmp_path / "term"
    p = start_sweep(scen, out, workers=2, cwd=ROOT)
    kids: dict[int, int] = {}
    try:
        wait_rows(out, 0, proc=p)
        kids = descendants(p.pid)
        _, err = stop_with(p, signal.SIGTERM, 10.0)
        assert p.returncode == 143, err
        assert err.strip().splitlines()[-1] == "roversim: terminated" and "Traceback" not in err
        deadline = time.time() + 30
        while any(alive(k, st) for k, st in kids.items()) and time.time() < deadline:
            time.sleep(0.1)
        assert not any(alive(k, st) for k, st in kids.items())
    finally:
        kill_group(p)
    r = run_sweep(scen, out, "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _rows(out) == ref


@pytest.mark.parametrize("old,new,needle", [
    ("slip.ratio: [0.0, 0.3]", "rover.mass: [1, 2]", "traversal_study.axes"),
    ("slip.ratio: [0.0, 0.3]", "slip.ratio: [0.0, 3.0]", "traversal_study.axes.slip.ratio"),
    ("methods: [none, default]", "methods: [none, magic]", "traversal_study.methods"),
    ("seeds: 1", "seeds: 0", "traversal_study.seeds"),
    # a drive that cannot start (5 km of the default strip meets tall rocks): refused before
    # the first trial (it was a row of errors per trial and exit 0)
    ("distance_m: 1.8", "distance_m: 5000.0",
     "traversal_study.distance_m: found no start with a clear corridor (slip.ratio=0.0, seed 0)"),
])
def test_bad_sweep_gives_one_line_and_exit_2(tmp_path, old, new, needle):
    f = _scenario(tmp_path, SWEEP.replace(old, new))
    r = run_sweep(f, tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr


def test_slip_prior_scales_odometry_and_gates_on_implied_slip():
    """The prior shortens odometry's increment by the slip estimate; only the translation."""
    from roversim.config import MappingConfig, RegistrationConfig
    from roversim.geometry import pose
    from roversim.mapping.pipeline import MappingPipeline

    m = MappingConfig(slip_prior="online")
    pipe = MappingPipeline.from_config(RegistrationConfig(), m, expected_slip=0.25)
    inc = pose(1.2, 0.1, 0.02, yaw=0.01)
    T = pipe.prior_increment(inc)
    assert T[:2, 3] == pytest.approx([0.9, 0.075])
    assert T[2, 3] == inc[2, 3] and np.array_equal(T[:3, :3], inc[:3, :3])
    off = MappingPipeline.from_config(RegistrationConfig(), MappingConfig(), expected_slip=0.25)
    assert np.array_equal(off.prior_increment(inc), inc)


def test_terramechanics_axes_reach_the_drive_scenario(tmp_path):
    """Soil preset, incline and payload axes: each combination's drive scenario carries them,
    and an incline swept in a sweep is the plane z = x tan(angle), no relief added by the
    scenario's dump and reload (closed form of the ground heights)."""
    from roversim.experiments.traversal_trials import validate
    from roversim.terrain.field import generate_field

    text = SWEEP.replace("slip:\n  model: constant", "slip:\n  model: terramechanics\n  soil:\n"
                         "    preset: lunar_regolith\n    c_pa: 300.0").replace(
        "  shapes: [irregular]", "  shapes: [irregular]\n  ground:\n    type: incline").replace(
        "slip.ratio: [0.0, 0.3]", "slip.soil.preset: [lrv_design, toyoura_sand]\n"
        "    terrain.ground.incline_deg: [0.0, 8.0]\n    rover.payload_kg: [0.0, 50.0]")
    scen = load_scenario(_scenario(tmp_path, text))
    validate(scen)
    assert trial_count(scen) == 8 * 2
    d = drive_scenario(scen, (("slip.soil.preset", "toyoura_sand"),
                              ("terrain.ground.incline_deg", 8.0), ("rover.payload_kg", 50.0)), 3)
    assert d.slip.soil.preset == "toyoura_sand" and d.slip.soil.c_pa == 300.0  # override kept
    assert d.terrain.ground.incline_deg == 8.0 and d.rover.payload_kg == 50.0
    assert d.drive.start_yaw_deg == 0.0  # the drive heads +x, straight up the slope
    g = generate_field(d.terrain, 0).ground
    x = np.linspace(1.0, 15.0, 29)
    y = np.full_like(x, 7.0)
    z = g.height_at(x, y)
    assert np.diff(z) / np.diff(x) == pytest.approx(np.full(28, np.tan(np.radians(8.0))), abs=1e-9)
    assert "slip.soil.preset" in columns(scen) and "terrain.ground.incline_deg" in columns(scen)


@pytest.mark.parametrize("old,new,needle", [
    ("slip.ratio: [0.0, 0.3]", "slip.soil.magic: [1, 2]", "slip.soil.preset"),
    ("slip.ratio: [0.0, 0.3]", "slip.soil.preset: [lunar_regolith, mud]", "slip.soil.preset"),
    ("slip.ratio: [0.0, 0.3]", "terrain.ground.incline_deg: [0.0, 5.0]", "terrain.ground.type"),
])
def test_bad_terramechanics_axis_is_a_config_error(tmp_path, old, new, needle):
    from roversim.errors import ConfigError
    from roversim.experiments.traversal_trials import validate

    scen = load_scenario(_scenario(tmp_path, SWEEP.replace(old, new)))
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.")):
        validate(scen)


STOCHASTIC = SWEEP.replace("  model: constant\n", "  model: stochastic\n  distribution: uniform\n")
WHEELS = SWEEP.replace("    slip.ratio: [0.0, 0.3]\n", "    odometry.gyro_bias_rad_s: [0.0, 1.0e-4]\n") \
    + "odometry:\n  heading_source: wheels\n"


@pytest.mark.parametrize("text,allowed", [
    (STOCHASTIC, "slip.low"),  # a uniform stochastic slip reads low and high, not the ratio
    (WHEELS, "odometry.encoder_scale_error"),  # heading from the wheels reads no gyro
])
def test_an_axis_no_drive_reads_is_refused(tmp_path, text, allowed):
    """Every value of such an axis drives the same drive: the rows would repeat one result
    (every digit) as if they were several."""
    from roversim.errors import ConfigError
    from roversim.experiments.traversal_trials import validate

    with pytest.raises(ConfigError, match="no drive of the sweep reads it") as e:
        validate(load_scenario(_scenario(tmp_path, text)))
    assert allowed in str(e.value)
    validate(load_scenario(_scenario(tmp_path, SWEEP)))  # a constant slip reads its ratio


def test_a_strip_sweep_refuses_a_drive_across_its_strip(tmp_path):
    """The strip field runs along +x: a drive heading elsewhere leaves it (every trial used to
    end in an error row instead of one line before the sweep)."""
    from roversim.errors import ConfigError
    from roversim.experiments.traversal_trials import validate

    text = SWEEP + "drive:\n  start_yaw_deg: 90.0\n"
    scen = load_scenario(_scenario(tmp_path, text.replace("  distance_m: 1.8\n",
                                                          "  distance_m: 1.8\n  strip_width_m: 6.0\n")))
    with pytest.raises(ConfigError, match="drive.start_yaw_deg: a strip field runs along"):
        validate(scen)
