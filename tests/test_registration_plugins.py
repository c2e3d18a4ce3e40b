"""Bring your own registration method: a user's callable named ``package.module:function`` (or
an entry point) runs in register(), ``roversim run``, registration studies and traversal sweeps
beside the built-in methods; every way a plugin can be wrong is one line and exit status 2.

The plugins are ``tests/plugins/roversim_test_plugin.py`` (put on sys.path here, on PYTHONPATH
for the commands) and the documented example ``examples/open3d_gicp_plugin.py``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from roversim.cli import main
from roversim.config import RegistrationConfig, Scenario, load_scenario
from roversim.errors import ConfigError, PluginError
from roversim.experiments import registration_trials, traversal_trials
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration import preset, register, resolve_config
from roversim.mapping.registration.verdict import Verdict

ROOT = Path(__file__).resolve().parent.parent
PLUGINS = ROOT / "tests" / "plugins"
EXAMPLES = ROOT / "examples"
P = "roversim_test_plugin"


@pytest.fixture(autouse=True)
def plugin_path(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGINS))
    monkeypatch.syspath_prepend(str(EXAMPLES))


def rocks(seed: int, n: int, sample_seed: int) -> np.ndarray:
    """``n`` random points (drawn from ``sample_seed``) of a 6 m x 6 m patch of rocky ground:
    40 Gaussian bumps 5-30 cm high placed by ``seed``, 2 mm noise."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0, 6, (40, 2))
    r, h = rng.uniform(0.15, 0.4, 40), rng.uniform(0.05, 0.3, 40)
    rs = np.random.default_rng(sample_seed)
    xy = rs.uniform(0, 6, (n, 2))
    d2 = ((xy[:, None, :] - c[None]) ** 2).sum(-1)
    z = (h * np.exp(-d2 / (2 * r * r))).sum(1) + rs.normal(0, 0.002, n)
    return np.column_stack([xy, z])


def known_pair(seed: int = 1, yaw_deg: float = 4.0, t=(0.12, -0.08, 0.02)):
    """Two independent samples of one patch, the source's in a frame turned by ``yaw_deg``
    about z and shifted by ``t``: returns (source, target, T_target_source)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    T[:3, 3] = t
    target = rocks(seed, 5000, 1000 + seed)
    source = (rocks(seed, 4000, 2000 + seed) - T[:3, 3]) @ T[:3, :3]  # T^-1: source frame
    return source, target, T


# --- register() -------------------------------------------------------------------------------

def test_plugin_recovers_a_known_transform_and_fills_the_result():
    src, tgt, T_true = known_pair()
    spec = f"{P}:icp"
    r = register(src, tgt, np.eye(4), method=spec, initializer="none", voxel_m=0.0,
                 obstacles={"min_height_m": 0.0}, stopping={"max_iterations": 60})
    e = pose_error(r.transform, T_true)
    assert e.error_m < 0.01 and e.yaw_error_deg < 0.1, e
    assert r.method == spec and r.converged is True and r.iterations > 1
    assert r.verdict == Verdict("ok", source="plugin", reason="test plugin",
                                inlier_fraction=r.verdict.inlier_fraction)
    # overlap and RMSE the way the built-in methods report them: source points with a target
    # point within 10 cm at the returned pose (no thinning here: every point)
    d, _ = cKDTree(tgt).query(src @ r.transform[:3, :3].T + r.transform[:3, 3],
                              distance_upper_bound=0.1)
    ok = np.isfinite(d)
    assert r.overlap_ratio == pytest.approx(ok.mean())
    assert r.rmse_m == pytest.approx(math.sqrt(np.mean(d[ok] ** 2)))
    assert 0.9 < r.overlap_cells <= 1.0


def test_plugin_gets_the_thinned_maps_the_initialisers_start_and_its_options():
    import roversim_test_plugin as plug

    src, tgt, T_true = known_pair(2, yaw_deg=10.0, t=(0.3, 0.2, 0.0))
    sigma = lambda p: np.full(len(p), 0.01)  # noqa: E731
    plug.CALLS.clear()
    r = register(src, tgt, np.eye(4), method=f"{P}:record", initializer="grid", voxel_m=0.1,
                 obstacles={"min_height_m": 0.0}, seed=7, sigma=sigma)
    (call,) = plug.CALLS
    voxels = lambda p: len(np.unique(np.floor(p / 0.1).astype(int), axis=0))  # noqa: E731
    assert len(call["source"]) == voxels(src) and len(call["target"]) == voxels(tgt)
    assert call["source"].shape[1] == 3
    np.testing.assert_allclose(call["init"], r.T_initial)  # the grid initialiser's pose ...
    assert pose_error(r.T_initial, T_true).yaw_error_deg < 1.0  # ... near the truth, not I
    o = call["options"]
    assert (o.seed, o.sigma, o.dof, o.config.method) == (7, sigma, "3d", f"{P}:record")
    assert r.verdict == Verdict("degenerate", ("x",), source="plugin")
    assert r.iterations == 0 and r.verdict.label() == "degenerate(x)"
    # the bare-array form: no verdict of its own, roversim's assessment of the pose it returned
    # (the identity, far from the truth: almost nothing matches)
    v = register(src, tgt, np.eye(4), method=f"{P}:identity", initializer="none").verdict
    assert v is not None and v.source == "roversim" and v.status != "ok"


def test_the_documented_open3d_gicp_example_recovers_a_known_transform():
    src, tgt, T_true = known_pair(3, yaw_deg=-3.0, t=(-0.1, 0.15, 0.0))
    r = register(src, tgt, np.eye(4), method="open3d_gicp_plugin:gicp", initializer="none",
                 obstacles={"min_height_m": 0.0})
    e = pose_error(r.transform, T_true)
    assert e.error_m < 0.01 and e.yaw_error_deg < 0.1, e
    assert r.verdict.status == "ok" and r.verdict.source == "plugin"
    assert r.verdict.inlier_fraction > 0.5


def test_an_entry_point_names_a_plugin(tmp_path, monkeypatch):
    dist = tmp_path / "mine-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mine\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[roversim.registration]\nmine_icp = {P}:icp\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    src, tgt, T_true = known_pair()
    r = register(src, tgt, np.eye(4), method="mine_icp", initializer="none", voxel_m=0.0,
                 obstacles={"min_height_m": 0.0}, stopping={"max_iterations": 60})
    assert r.method == "mine_icp" and pose_error(r.transform, T_true).error_m < 0.01
    with pytest.raises(ConfigError, match=r"entry point of group roversim.registration \(mine_icp\)"):
        resolve_config(None, {"method": "not_installed"})


def test_presets_take_a_plugin_with_an_initialiser_suffix():
    c = preset(f"{P}:icp+grid", RegistrationConfig(kernel="none"))
    assert (c.method, c.initializer, c.kernel) == (f"{P}:icp", "grid", "none")
    c = preset(f"{P}:icp", dims="2d")
    assert (c.method, c.initializer, c.dof) == (f"{P}:icp", "none", "2d")
    scen = Scenario.model_validate({"traversal_study": {"methods": ["none", f"{P}:icp"]}})
    assert traversal_trials.method_config(scen, f"{P}:icp").method == f"{P}:icp"
    traversal_trials.validate(scen)


@pytest.mark.parametrize("spec, words", [
    ("no_colon", ["unknown method", "icp, overlap_icp", "package.module:function"]),
    ("a b:fn", ["malformed plugin spec", "'a b'"]),
    ("mod:fn:x", ["exactly one colon"]),
    ("roversim_no_such_module:fn", ["cannot import module 'roversim_no_such_module'",
                                    "No module named"]),
    (f"{P}:nope", ["has no attribute 'nope'", "icp"]),
    (f"{P}:NOT_CALLABLE", ["of type int, not callable"]),
])
def test_a_bad_spec_is_a_config_error_at_validation(spec, words):
    for make in (lambda: resolve_config(None, {"method": spec}),
                 lambda: register(np.zeros((20, 3)), np.zeros((20, 3)), method=spec)):
        with pytest.raises(ConfigError) as e:
            make()
        msg = str(e.value)
        assert "registration.method" in msg and "\n" not in msg and "allowed:" in msg
        assert all(w in msg for w in words), msg
    with pytest.raises(ConfigError, match="study.methods"):  # in a study: its own key
        registration_trials.method_config(Scenario(), spec)
    with pytest.raises(ConfigError, match="traversal_study.methods"):
        traversal_trials.method_config(Scenario(), spec)


@pytest.mark.parametrize("fn, words", [
    ("raises", ["raised RuntimeError: the test plugin gives up"]),
    ("wrong_shape", ["returned a pose of shape (3, 3)", "4x4"]),
    ("not_finite", ["non-finite"]),
    ("bad_verdict", ["verdict 'great'", "ok, degenerate, failed"]),
    ("a_tuple", ["returned a tuple of 2 items", "a dict {\"transform\""]),
])
def test_a_misbehaving_plugin_is_one_plugin_error_line(fn, words):
    src, tgt, _ = known_pair()
    with pytest.raises(PluginError) as e:
        register(src, tgt, np.eye(4), method=f"{P}:{fn}", initializer="none")
    msg = str(e.value)
    assert msg.startswith(f"registration.method: plugin '{P}:{fn}' ") and "\n" not in msg
    assert all(w in msg for w in words), msg


# --- the commands -----------------------------------------------------------------------------

SMALL = """\
name: small
seed: 3
terrain:
  area_m: [20.0, 20.0]
drive:
  distance_m: 1.5
  speed_mps: 0.3
"""


def cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(PLUGINS), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "roversim", "--quiet", *args],
                          capture_output=True, text=True, env=env, cwd=ROOT)


def one_line_exit_2(r: subprocess.CompletedProcess, *words: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


def test_run_with_a_plugin_method_writes_its_summary(tmp_path):
    scen = tmp_path / "small.yaml"
    scen.write_text(SMALL)
    out = tmp_path / "run"
    r = cli("run", str(scen), "--method", f"{P}:icp", "--out", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["registration"]["method"] == f"{P}:icp"
    assert len(s["pairs"]) >= 1 and all(p["converged"] for p in s["pairs"])
    assert s["pairs"][0]["error_after_m"] < s["pairs"][0]["error_before_m"]


def test_run_with_a_plugin_that_raises_exits_2_with_one_line_and_writes_nothing(tmp_path):
    """A call-time mistake shows after the drive: one line, no traceback, no output folder."""
    scen = tmp_path / "small.yaml"
    scen.write_text(SMALL)
    one_line_exit_2(cli("run", str(scen), "--method", f"{P}:raises", "--out", str(tmp_path / "o")),
                    "roversim run: error: --method: registration.method: plugin",
                    "raised RuntimeError")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(("o", ".o"))]


@pytest.mark.parametrize("spec, words", [
    ("no_colon", ["unknown method"]),
    ("roversim_no_such_module:fn", ["cannot import module"]),
    (f"{P}:nope", ["no attribute 'nope'"]),
    (f"{P}:NOT_CALLABLE", ["not callable"]),
    (f"{P}:wrong_shape", ["shape (3, 3)"]),
    (f"{P}:bad_verdict", ["verdict 'great'"]),
])
def test_run_with_a_bad_plugin_exits_2_with_one_line(tmp_path, capsys, spec, words):
    """In process (cheaper than a new Python each): load-time mistakes fail before the drive
    (no drive line on stdout), call-time ones after it; neither leaves an output."""
    scen = tmp_path / "small.yaml"
    scen.write_text(SMALL)
    assert main(["run", str(scen), "--method", spec, "--out", str(tmp_path / "o")]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
    assert lines[0].startswith("roversim run: error: ") and "registration.method" in lines[0]
    assert all(w in lines[0] for w in words), lines[0]
    call_time = spec.endswith(("wrong_shape", "bad_verdict"))
    assert ("driving" in cap.out) == call_time, cap.out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(("o", ".o"))]


STUDY = f"""
name: plugin-study
seed: 7
terrain:
  site: surveyor_vii
  area_m: [40.0, 40.0]
  burial_max_fraction: 0.0
  height_ratio_min: 0.3
study:
  dims: 2d
  terrains: 2
  errors_per_station: 5
  shapes: [irregular]
  methods: [default, "{P}:icp+grid", "{P}:raises"]
  translation_error_m: 0.3
  yaw_errors_deg: [-10, 0, 10]
  scan_rays: 720
  scan_height_m: 0.05
  scan_max_range_m: 8.0
"""


def test_a_study_runs_a_plugin_beside_a_builtin_on_two_workers(tmp_path):
    """In process, so the two spawn-started workers find the plugin only through the parent's
    sys.path (tests/plugins is not on PYTHONPATH): 30 trials, 10 per method; the raising plugin
    gives error rows and the others are untouched."""
    scen = tmp_path / "study.yaml"
    scen.write_text(STUDY)
    assert str(PLUGINS) not in os.environ.get("PYTHONPATH", "")
    out = tmp_path / "sweep"
    assert main(["--quiet", "sweep", str(scen), "--out", str(out), "--workers", "2",
                 "--no-progress"]) == 0
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    by = {m: [r for r in rows if r["method"] == m] for m in ("default", f"{P}:icp+grid",
                                                               f"{P}:raises")}
    assert [len(v) for v in by.values()] == [10, 10, 10]
    assert all(r["error"] == "" for r in by["default"] + by[f"{P}:icp+grid"])
    assert all(r["error"].startswith(f"PluginError: registration.method: plugin '{P}:raises' "
                                     "raised RuntimeError") for r in by[f"{P}:raises"])
    ok = [r["success"] == "1" for r in by[f"{P}:icp+grid"]]
    assert sum(ok) >= 7, ok  # the grid start then ICP: most of the small errors are solved
    assert {int(float(r["iterations"])) > 0 for r in by[f"{P}:icp+grid"]} == {True}
    summary = json.loads((out / "summary.json").read_text())
    assert f"{P}:icp+grid" in json.dumps(summary)


def test_a_study_with_a_bad_plugin_spec_exits_2_before_any_trial(tmp_path):
    scen = tmp_path / "study.yaml"
    scen.write_text(STUDY.replace(f'"{P}:raises"', f'"{P}:nope"'))
    one_line_exit_2(cli("sweep", str(scen), "--out", str(tmp_path / "sweep"), "--no-progress"),
                    "study.methods", "no attribute 'nope'")
    assert not (tmp_path / "sweep" / "trials.csv").exists()


def test_method_flag_overrides_a_scenario_with_a_plugin():
    s = load_scenario(None, {"registration.method": f"{P}:icp"})
    assert s.registration.method == f"{P}:icp"
    with pytest.raises(ConfigError, match="^command line: registration.method: cannot import"):
        load_scenario(None, {"registration.method": "roversim_no_such_module:fn"})


TRAVERSAL = f"""
name: plugin-traversal
seed: 11
terrain:
  site: surveyor_vii
  shapes: [irregular]
localmap:
  station_spacing_m: 0.8
  planning_slip: 0.1
study:
  kind: traversal
traversal_study:
  axes:
    slip.ratio: [0.1]
  seeds: 1
  methods: [none, "{P}:icp+grid", "{P}:raises"]
  distance_m: 1.8
"""


def test_a_traversal_sweep_places_one_drive_by_a_plugin_and_records_a_raising_one(tmp_path):
    """One drive (three local maps), placed by odometry, by the plugin after the grid
    initialiser and by a plugin that raises: that one is an error row, the others are whole."""
    scen = tmp_path / "trav.yaml"
    scen.write_text(TRAVERSAL)
    out = tmp_path / "sweep"
    assert main(["--quiet", "sweep", str(scen), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    with open(out / "trials.csv", newline="") as f:
        rows = {r["method"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"none", f"{P}:icp+grid", f"{P}:raises"}
    assert rows["none"]["error"] == "" and rows[f"{P}:icp+grid"]["error"] == ""
    assert "PluginError" in rows[f"{P}:raises"]["error"]
    assert "raised RuntimeError" in rows[f"{P}:raises"]["error"]
    plug = rows[f"{P}:icp+grid"]
    assert int(float(plug["pairs"])) >= 1 and float(plug["converged_fraction"]) == 1.0
    # registration corrects the drive's slip that odometry cannot see
    assert float(plug["final_position_error_m"]) < float(rows["none"]["final_position_error_m"])
