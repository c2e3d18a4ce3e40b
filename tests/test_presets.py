"""Registration presets, the registration config's shape, the pipeline/metrics split.

Expectations are written out by hand (the study's keys from its section 4, the field lists of
the schema), not read back from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roversim import resources
from roversim.config import MappingConfig, RegistrationConfig, Scenario, load_scenario
from roversim.errors import ConfigError
from roversim.geometry import invert, pose
from roversim.mapping.metrics import SUCCESS_ERROR_M, level_pose, score_pairs
from roversim.mapping.pipeline import MappingPipeline, PairEstimate
from roversim.mapping.registration import preset, register


def test_the_study_preset_is_the_studys_method():
    c = preset("study")
    assert (c.method, c.inner, c.initializer, c.kernel, c.weighting) == (
        "overlap_icp", "point_to_point", "none", "none", "none")
    assert c.register_full_first and c.overlap_thresholds_m == [1.0, 0.5, 0.25, 0.1]
    assert c.obstacles.min_height_m == 0.0 and c.grid.candidates == 1
    # the base configuration does not leak into the study's method
    base = RegistrationConfig(kernel="huber", stopping={"max_iterations": 7})
    assert preset("study", base) == c
    assert preset("study", dims="2d").dof == "2d"


def test_study_callers_use_the_one_definition():
    from roversim.envs.mapped import MappedNavConfig
    from roversim.experiments import registration_trials, traversal_trials

    scen = load_scenario("study_table1")
    assert registration_trials.method_config(scen, "study") == preset("study")
    env = MappedNavConfig().registration
    assert env.model_copy(update={"obstacles": preset("study").obstacles}) == preset("study")
    assert env.obstacles.min_height_m == pytest.approx(0.03)
    # a traversal sweep registers every method on the scenario's rock points
    trav = load_scenario("slip_sweep")
    t = traversal_trials.method_config(trav, "study")
    assert t.obstacles.min_height_m == 0.05 and t.register_full_first
    assert traversal_trials.method_config(trav, "none") is None


def test_default_and_baseline_presets_build_on_the_base():
    base = RegistrationConfig(initializer="grid", kernel="cauchy", voxel_m=0.1)
    assert preset("default", base) == base
    g = preset("gicp", base)
    assert (g.method, g.initializer, g.kernel, g.voxel_m) == ("gicp", "none", "cauchy", 0.1)
    o = preset("open3d_icp+fpfh_fgr")
    assert (o.method, o.initializer) == ("open3d_icp", "fpfh_fgr")
    with pytest.raises(ConfigError, match="unknown method.*allowed: study, default, icp"):
        preset("overlap_icp+magic")


def test_unknown_study_method_names_the_study_key():
    from roversim.experiments import registration_trials

    with pytest.raises(ConfigError, match="study.methods: unknown method"):
        registration_trials.method_config(Scenario(), "ndt")


def test_every_shipped_scenario_loads():
    from roversim.experiments import registration_trials, traversal_trials

    names = resources.shipped_scenarios()
    assert len(names) == 16
    default_height = RegistrationConfig().obstacles.min_height_m
    assert load_scenario("registration_matrix").registration == RegistrationConfig()
    assert load_scenario("registration_matrix_pan").registration == RegistrationConfig()
    for n in names:
        s = load_scenario(n)
        if s.study.kind != "slope":  # slope sweeps capture no maps
            # the default 4 cm, or the 5 cm the drives' measured scenarios pin
            assert s.registration.obstacles.min_height_m in (default_height, 0.05)
        if s.study.kind == "traversal":  # every axis combination builds its drive's scenario
            traversal_trials.validate(s)
        if s.study.kind == "registration":  # every condition builds its scenario
            registration_trials.validate(s)


@pytest.mark.parametrize("key,allowed", [
    ("registration.init_candidates", "allowed: method, initializer, inner, kernel, dof,"),
    ("registration.success_error_m", "allowed: method, initializer, inner, kernel, dof,"),
    ("registration.grid.levels", "allowed: yaw_range_deg, max_offset_m, candidates"),
    ("mapping.obstacle_min_height_m", "allowed: min_overlap, max_correction_m,"),
    ("localmap.grid_reducer", "allowed: target_overlap, station_spacing_m, planning_slip"),
])
def test_a_removed_key_is_one_unknown_key_line(key, allowed):
    with pytest.raises(ConfigError) as e:
        load_scenario(None, {key: 1})
    msg = str(e.value)
    assert f"{key}: unknown key" in msg and allowed in msg and "\n" not in msg


def test_the_config_shrank():
    def leaves(model) -> int:
        n = 0
        for f in model.model_fields.values():
            ann = f.annotation
            n += leaves(ann) if isinstance(ann, type) and hasattr(ann, "model_fields") else 1
        return n

    # + boundary (the target's view, docs/registration.md)
    assert len(RegistrationConfig.model_fields) == 14 and leaves(RegistrationConfig) == 20
    assert len(MappingConfig.model_fields) == 7  # + the scan-to-map target and window


def test_nested_overrides_of_register():
    rng = np.random.default_rng(3)
    tgt = rng.uniform(0, 4, (3000, 3)) * [1, 1, 0.2]
    T = pose(0.05, 0.0, 0.0, yaw=0.01)
    src = (tgt - T[:3, 3]) @ T[:3, :3]  # inv(T) applied: the source frame
    r = register(src, tgt, np.eye(4), method="icp", initializer="none", voxel_m=0.0,
                 obstacles={"min_height_m": 0.0}, stopping={"max_iterations": 1})
    assert r.iterations == 1 and r.refined_on == "all" and r.refine_points == (3000, 3000)
    assert r.timings is not None and r.timings.refine_s >= 0.0
    with pytest.raises(ConfigError, match="registration.stopping.max_loops: unknown key"):
        register(src, tgt, np.eye(4), stopping={"max_loops": 3})


class _Map:
    """A stand-in local map: only the poses scoring reads (level frame == base frame)."""

    T_level_base = np.eye(4)
    view = None  # no camera: nothing to cut at the target's view

    def __init__(self, index: int, T_true: np.ndarray, T_odom: np.ndarray) -> None:
        self.index, self._T = index, {"true": T_true, "odom": T_odom}
        self.points = np.zeros((0, 3))

    def T_world_base(self, which: str) -> np.ndarray:
        return self._T[which]

    def points_world(self, which: str) -> np.ndarray:
        # a 1 m x 1 m patch of 10 cm cells under the map's true position
        g = np.stack(np.meshgrid(np.arange(10), np.arange(10)), -1).reshape(-1, 2) * 0.1 + 0.05
        x = self._T[which][0, 3]
        return np.column_stack([g[:, 0] + x, g[:, 1], np.zeros(len(g))])


def test_metrics_score_what_the_pipeline_estimated():
    """Truth: map 1 is 1.0 m ahead; odometry says 1.1 m; the estimate used says 1.03 m with
    0.2 deg of yaw: errors 10 cm / 0 deg before, 3 cm / 0.2 deg after, a success; the patches
    overlap in 0 of 10 columns shifted by 1 m -> 0 overlap."""
    m0 = _Map(0, np.eye(4), np.eye(4))
    m1 = _Map(1, pose(1.0, 0, 0), pose(1.1, 0, 0))
    odo = invert(level_pose(m0, "odom")) @ level_pose(m1, "odom")
    est = PairEstimate(1, odo, pose(1.03, 0.0, 0.0, yaw=math.radians(0.2)), True, True, 0.7,
                       5, 0.01, 0.1)
    (rec,) = score_pairs([m0, m1], [est])
    assert rec.error_before_m == pytest.approx(0.10) and rec.yaw_error_before_deg == 0.0
    assert rec.error_after_m == pytest.approx(0.03)
    assert rec.yaw_error_after_deg == pytest.approx(0.2)
    assert rec.success and 0.03 < SUCCESS_ERROR_M and rec.overlap_true == 0.0
    assert (rec.accepted, rec.iterations, rec.overlap_estimated) == (True, 5, 0.7)
    # 6 cm off: over the 5 cm criterion
    est6 = PairEstimate(1, odo, pose(1.06, 0.0, 0.0), True, True, 0.7, 5, 0.01, 0.1)
    assert not score_pairs([m0, m1], [est6])[0].success


def test_the_pipeline_estimate_carries_no_truth():
    fields = set(PairEstimate.__dataclass_fields__)
    assert not {f for f in fields if "error" in f or "true" in f or "success" in f}
    pipe = MappingPipeline(reg_cfg=None)
    m0 = _Map(0, np.eye(4), np.eye(4))
    m1 = _Map(1, pose(1.0, 0, 0), pose(1.1, 0, 0))
    m0.points_level = m1.points_level = lambda: np.zeros((5, 3))  # too few to register
    assert pipe.add(m0) is None
    est = pipe.add(m1)
    assert not est.accepted and math.isnan(est.overlap_estimated)
    np.testing.assert_allclose(est.T_used, pose(1.1, 0, 0))  # odometry kept
    assert score_pairs(pipe.maps, pipe.estimates)[0].error_after_m == pytest.approx(0.1)
