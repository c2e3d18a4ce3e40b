"""Keys removed from the schema (they became module constants) are refused like any unknown key:
one line naming the file, the key path and the keys allowed there; the env's keyword arguments
likewise. The constants keep the removed keys' defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from roversim.config import load_scenario
from roversim.envs.config import nav_config
from roversim.errors import ConfigError

REMOVED_SCENARIO_KEYS = [
    "terrain.ground.margin_m", "terrain.ground.slope_baseline_m", "terrain.irregular_roughness",
    "world.tile_m", "study.station_margin_m", "rover.physics_solver_iterations",
    "rover.physics_cone_friction", "rover.stuck_progress_fraction", "drive.heading_gain_per_s",
    "drive.control_rate_hz", "drive.start_margin_m", "drive.corridor_max_rock_height_m",
    "drive.timeout_factor", "study.success_error_m", "study.success_yaw_deg", "study.scan_sigma_m",
    "gridmap.gate_sigma", "gridmap.point_sigma_m", "gridmap.truth_samples",
    "terrain.craters.depth_ratio", "rover.max_yaw_rate_deg_s", "rover.max_accel_mps2",
    "rover.steer_rate_deg_s", "rover.drive_torque_nm",
]
REMOVED_NAV_KEYWORDS = [
    "field_margin_m", "start_clear_radius_m", "clear_rock_height_m",
    "hit_rock_height_m", "time_limit_factor", "time_limit_extra_s", "stuck_window_s",
    "stuck_progress_fraction", "patch_resolution_m", "patch_behind_m", "patch_height_clip_m",
    "map_reducer", "camera_every", "physics_hz", "control_hz", "site", "shapes", "settle_s",
]


def _nested(dotted: str, value: object) -> dict:
    out: dict = {}
    cur = out
    parts = dotted.split(".")
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return out


@pytest.mark.parametrize("key", REMOVED_SCENARIO_KEYS)
def test_a_removed_scenario_key_is_an_unknown_key(tmp_path: Path, key: str) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_nested(key, 1)), encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{f}: {key}: unknown key; allowed: ")
    assert key.rsplit(".", 1)[-1] not in msg.split("allowed: ", 1)[1].split(", ")


@pytest.mark.parametrize("key", REMOVED_NAV_KEYWORDS)
def test_a_removed_env_keyword_is_an_unknown_keyword(key: str) -> None:
    with pytest.raises(ConfigError) as e:
        nav_config(**{key: 1})
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{key}: unknown keyword argument; allowed: ")
    assert key not in msg.split("allowed: ", 1)[1].split(", ")


def test_the_constants_keep_the_removed_defaults() -> None:
    from roversim.envs import config as ec
    from roversim.experiments.registration_trials import STATION_MARGIN_M
    from roversim.rover import drive, hazards, rover, start
    from roversim.terrain import field, ground
    from roversim.world.bullet import TILE_M

    assert (ground.GROUND_MARGIN_M, ground.SLOPE_BASELINE_M, field.IRREGULAR_ROUGHNESS) == \
        (5.0, 0.5, 0.25)
    assert (TILE_M, STATION_MARGIN_M, hazards.STUCK_PROGRESS_FRACTION) == (10.0, 10.0, 0.1)
    assert (rover.PHYSICS_SOLVER_ITERATIONS, rover.PHYSICS_CONE_FRICTION,
            rover.CONTROL_RATE_HZ) == (20, False, 10.0)
    assert (drive.HEADING_GAIN_PER_S, drive.TIMEOUT_FACTOR, start.START_MARGIN_M,
            start.CORRIDOR_MAX_ROCK_HEIGHT_M) == (0.5, 3.0, 2.0, 0.25)
    assert (ec.PHYSICS_HZ, ec.CONTROL_HZ, ec.FIELD_MARGIN_M, ec.HIT_ROCK_HEIGHT_M,
            ec.CLEAR_ROCK_HEIGHT_M, ec.START_CLEAR_RADIUS_M, ec.TIME_LIMIT_FACTOR,
            ec.TIME_LIMIT_EXTRA_S, nav_config().rover.stuck_window_s, ec.PATCH_RESOLUTION_M,
            ec.PATCH_BEHIND_M,
            ec.PATCH_HEIGHT_CLIP_M, ec.MAP_REDUCER, ec.CAMERA_EVERY) == \
        (60.0, 5.0, 5.0, 0.15, 0.1, 1.2, 3.0, 30.0, 10.0, 0.1, 1.6, 3.0, "max", 2)
    w = ec.RewardConfig()
    assert (w.progress_per_m, w.goal, w.collision_per_step, w.tip_over, w.stuck, w.out_of_field,
            w.time_per_s, w.collision, w.near_miss_per_step) == \
        (1.0, 10.0, 0.1, 10.0, 10.0, 10.0, 0.05, 0.0, 0.0)
    from roversim.experiments.registration_trials import SCAN_SIGMA_M
    from roversim.mapping import gridmap, metrics

    assert (metrics.SUCCESS_ERROR_M, metrics.SUCCESS_YAW_DEG, SCAN_SIGMA_M) == (0.05, 0.5, 0.005)
    assert (gridmap.GATE_SIGMA, gridmap.POINT_SIGMA_M, gridmap.TRUTH_SAMPLES) == (2.5, 0.02, 3)
    assert ground.CRATER_DEPTH_RATIO == 0.11 and ec.SETTLE_S == 1.0
    assert (rover.MAX_YAW_RATE_DEG_S, rover.MAX_ACCEL_MPS2, rover.STEER_RATE_DEG_S) == (20.0, 0.2, 60.0)
    # the old drive torque constant (40 N m, never limiting) became the named motor rover.motor
    cfg = nav_config()
    assert cfg.field_side_m == 60.0 and cfg.physics_steps_per_control == 12


def test_an_exponent_without_a_point_is_a_number(tmp_path: Path) -> None:
    """PyYAML reads ``1e-3`` as text (YAML 1.1 wants ``1.0e-3``); a scenario reads it as the
    number YAML 1.2 and its writer mean, and a quoted one stays text and is refused."""
    f = tmp_path / "s.yaml"
    f.write_text("camera:\n  sigma_disparity_px: 2e-1\nterrain:\n  density_scale: 15E-1\n")
    scen = load_scenario(f)
    assert scen.camera.sigma_disparity_px == 0.2 and scen.terrain.density_scale == 1.5
    f.write_text('camera:\n  sigma_disparity_px: "2e-1"\n')
    with pytest.raises(ConfigError, match="camera.sigma_disparity_px: .*not text"):
        load_scenario(f)


def test_an_unknown_key_in_a_list_item_names_the_item_s_keys(tmp_path: Path) -> None:
    """A condition of a study is a list item: its unknown key lists the condition's keys (it
    listed none; the sections inside a condition are checked with the study, by name)."""
    from roversim.config import ConditionConfig

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"study": {"kind": "registration",
                                           "conditions": [{"name": "a", "bogus": 1}]}}),
                 encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: study.conditions.0.bogus: unknown key; allowed: "), msg
    assert msg.split("allowed: ", 1)[1].split(", ") == list(ConditionConfig.model_fields)
