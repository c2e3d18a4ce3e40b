"""Local maps from a mast pan (``camera.pan_deg``): the panned mount against the pan-tilt
geometry, the fan's flat-ground footprint against the single frame's turned about the mast,
a panned capture against its frames rendered one by one, the union of their views, the station
spacing against the overlap's definition, and the keys' validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from roversim.config import CameraConfig, TerrainConfig, load_scenario
from roversim.errors import ConfigError
from roversim.experiments.pairs import make_pair, pair_spacing
from roversim.geometry import pose, rot_rpy
from roversim.mapping.localmap import capture_local_map
from roversim.mapping.stations import flat_ground_points, predicted_overlap
from roversim.sensors import DepthCamera
from roversim.sensors.camera import CameraModel, View, Views
from roversim.terrain.field import field_with_rocks_at

FAN = [-36.0, 0.0, 36.0]
SHIPPED_FAN = [-72.0, -36.0, 0.0, 36.0, 72.0]
SMALL = dict(width_px=160, height_px=120)


def _plane(half: float = 40.0, z: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A square of ground at height ``z`` as an Embree scene (two triangles, owner -1)."""
    V = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return V, F, np.full(2, -1, np.int64)


def _axis_angles(T: np.ndarray) -> tuple[float, float]:
    """(azimuth, depression) of the optical axis (third column) of a 4x4 frame, radians."""
    a = T[:3, 2]
    return math.atan2(a[1], a[0]), math.atan2(-a[2], math.hypot(a[0], a[1]))


def _head(T: np.ndarray, baseline: float) -> np.ndarray:
    """The mast head (the stereo pair's midpoint) of a left-camera frame."""
    return T[:3, 3] + T[:3, 0] * baseline / 2.0


@pytest.mark.parametrize("stabilized", [True, False])
def test_an_unpanned_mount_is_the_level_mount(stabilized: bool) -> None:
    m = CameraModel.from_config(CameraConfig(stabilized=stabilized))
    assert m.mount(None, 0.0) is m.T_base_cam
    assert np.allclose(m.mount(np.eye(3), 0.0), m.T_base_cam, atol=1e-12)


@pytest.mark.parametrize("stabilized", [True, False])
@pytest.mark.parametrize("pan_deg", [-72.0, -36.0, 20.0, 90.0, 180.0])
def test_a_panned_mount_turns_the_pair_about_the_mast_head(stabilized: bool, pan_deg: float) -> None:
    cfg = CameraConfig(stabilized=stabilized, pitch_deg=25.0)
    m = CameraModel.from_config(cfg)
    T = m.mount(None, math.radians(pan_deg))
    az, dep = _axis_angles(T)
    assert math.remainder(az - math.radians(pan_deg), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert dep == pytest.approx(math.radians(25.0), abs=1e-12)
    assert np.allclose(_head(T, cfg.baseline_m), (cfg.mast_x_m, 0.0, cfg.mast_height_m), atol=1e-12)
    assert T[2, 0] == pytest.approx(0.0, abs=1e-12)  # the baseline stays horizontal on level ground
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)


def test_a_stabilized_pan_on_a_tilted_rover_points_below_the_horizon_at_heading_plus_pan() -> None:
    m = CameraModel.from_config(CameraConfig(pitch_deg=30.0))
    heading, pan = 0.7, math.radians(-36.0)
    R = rot_rpy(0.08, -0.12, heading)
    T_world = np.eye(4)
    T_world[:3, :3] = R
    T_world_cam = T_world @ m.mount(R, pan)
    az, dep = _axis_angles(T_world_cam)
    assert math.remainder(az - heading - pan, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert dep == pytest.approx(math.radians(30.0), abs=1e-12)


def test_the_fans_flat_ground_footprint_is_the_single_frames_turned_about_the_mast() -> None:
    one = CameraModel.from_config(CameraConfig(**SMALL))
    fan = CameraModel.from_config(CameraConfig(pan_deg=FAN, **SMALL))
    single = flat_ground_points(one, 0.4)
    mast = np.array([CameraConfig().mast_x_m, 0.0, 0.0])
    turned = [(single - mast) @ rot_rpy(0.0, 0.0, math.radians(p)).T + mast for p in FAN]
    assert np.allclose(flat_ground_points(fan, 0.4), np.concatenate(turned), atol=1e-9)
    assert np.allclose(flat_ground_points(fan, 0.4)[:, 2], -0.4, atol=1e-9)


def test_a_panned_capture_is_its_frames_rendered_one_by_one() -> None:
    cfg = CameraConfig(pan_deg=FAN, **SMALL)
    cam = DepthCamera.from_config(cfg, scene=_plane(), noise=True)
    T = pose(1.0, -2.0, 0.4, 0.0, 0.0, 0.3)
    lm = capture_local_map(cam, T, T, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    frames = [cam.render(T, rng, T, math.radians(p)) for p in FAN]
    assert np.array_equal(lm.points, np.concatenate([f.points_base() for f in frames]))
    assert lm.depth.shape == (3, cfg.height_px, cfg.width_px)
    assert isinstance(lm.view, Views) and len(lm.view.views) == 3
    assert lm.view.contains(lm.points_level()).mean() > 0.999
    # noise-free, each frame on the plane is the unpanned frame turned about the mast head,
    # pixel for pixel (the plane does not change under a turn about the vertical)
    exact = DepthCamera.from_config(cfg, scene=_plane(), noise=False)
    ahead = exact.render(T, None, T, 0.0).points_base()
    mast = np.array([cfg.mast_x_m, 0.0, 0.0])
    for p in FAN:
        pts = exact.render(T, None, T, math.radians(p)).points_base()
        turned = (ahead - mast) @ rot_rpy(0.0, 0.0, math.radians(p)).T + mast
        assert len(pts) == len(ahead) and np.allclose(pts, turned, atol=1e-4)
        assert np.allclose(pts[:, 2], -0.4, atol=1e-4)
    # the unpanned camera's capture is its one frame, as before the pan existed
    one = DepthCamera.from_config(CameraConfig(**SMALL), scene=_plane(), noise=True)
    lm1 = capture_local_map(one, T, T, np.random.default_rng(5))
    f1 = one.render(T, np.random.default_rng(5), T)
    assert np.array_equal(lm1.points, f1.points_base()) and isinstance(lm1.view, View)


def test_the_views_of_a_pan_are_the_union_of_its_frames() -> None:
    m = CameraModel.from_config(CameraConfig())
    views = [View.of(m, m.mount(None, math.radians(p))) for p in FAN]
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-7, 7, 4000), rng.uniform(-7, 7, 4000),
                           rng.uniform(-1, 1, 4000)])
    each = np.array([v.contains(pts) for v in views])
    assert np.array_equal(Views(tuple(views)).contains(pts), each.any(axis=0))
    assert each.sum(axis=1).min() > 50 and (each.sum(axis=0) == 1).sum() > 150  # each adds its own


def test_the_fans_spacing_gives_the_target_overlap_on_flat_ground() -> None:
    cfg = CameraConfig(pan_deg=FAN, **SMALL)
    s = pair_spacing(cfg, 0.7)
    m = CameraModel.from_config(cfg)
    assert predicted_overlap(m, 0.4, s) == pytest.approx(0.7, abs=0.01)
    # a captured pair on a rockless plain, the true poses: the cells both maps observe
    tc = TerrainConfig(area_m=[30.0, 30.0], min_diameter_m=0.3, max_diameter_m=0.5)
    field = field_with_rocks_at(tc, 1, np.zeros(0), np.zeros(0))
    pair = make_pair(field, cfg, np.random.default_rng(3), spacing_m=s, station_xy=(15.0, 15.0),
                     heading_rad=1.1, noise=False)
    assert pair.overlap_true == pytest.approx(0.7, abs=0.03)
    single = pair_spacing(CameraConfig(**SMALL), 0.7)
    assert s > single  # the side frames move across their width: more of them stays in common


def _load(tmp_path: Path, pans: object) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"camera": {"pan_deg": pans}}), encoding="utf-8")
    load_scenario(f)


@pytest.mark.parametrize("pans, words", [([0.0, 200.0], "[-180, 180]"), ([10.0, 10.0], "distinct"),
                                         ([], "at least 1"), ("left", "valid array")])
def test_a_bad_pan_is_one_line_naming_the_key(tmp_path: Path, pans: object, words: str) -> None:
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, pans)
    msg = str(e.value)
    assert "\n" not in msg and "camera.pan_deg" in msg and words in msg


def test_the_shipped_pan_matrix_is_the_matrix_with_the_fan() -> None:
    one, fan = load_scenario("registration_matrix"), load_scenario("registration_matrix_pan")
    assert fan.camera.pan_deg == SHIPPED_FAN and one.camera.pan_deg == [0.0]
    assert fan.study.conditions == one.study.conditions and fan.seed != one.seed
    assert fan.camera.model_copy(update={"pan_deg": [0.0]}) == one.camera


@pytest.mark.heavy
def test_on_a_sparse_plain_the_fans_maps_share_the_rocks_one_frames_lack() -> None:
    """Level Chang'e-3 (0.2 rocks of 10 cm or more per m^2): one frame's pairs mostly share
    fewer than two rocks, which leaves the heading free; the five-frame fan's share several,
    and the default registration recovers the known transform on them."""
    from roversim.config import Scenario
    from roversim.experiments import registration_trials as rt
    from roversim.experiments.trials import Task

    study = {"kind": "registration", "terrains": 6, "stations_per_terrain": 1,
             "errors_per_station": 1, "shapes": ["irregular"], "methods": ["default"],
             "yaw_errors_deg": [-10.0, 10.0], "raw_maps": True, "attitude": "terrain",
             "conditions": [{"name": "one", "terrain": {"site": "change3"}},
                            {"name": "fan", "terrain": {"site": "change3"},
                             "camera": {"pan_deg": SHIPPED_FAN}}]}
    scen = Scenario.model_validate({"seed": 77, "terrain": {"area_m": [30.0, 30.0]},
                                    "study": study})
    rows: dict[str, list[dict]] = {"one": [], "fan": []}
    specs = [rt.trial_spec(scen, i) for i in range(rt.trial_count(scen))]
    for s in specs:
        task = Task(scen.model_dump(mode="json"), s.shape, s.terrain_id, s.station_id, [s],
                    condition=s.condition)
        rows[s.condition] += rt.run_task(scen, task)
    one = [int(r["rocks_in_both"]) for r in rows["one"]]
    fan = [int(r["rocks_in_both"]) for r in rows["fan"]]
    assert [r["station_x_m"] for r in rows["one"]] == [r["station_x_m"] for r in rows["fan"]]
    assert sum(fan) >= 2 * sum(one) and sum(n >= 2 for n in fan) >= 5
    assert sum(bool(int(r["success"])) for r in rows["fan"]) >= 5
    assert all(bool(int(r["success"])) for r in rows["fan"] if r["verdict"] == "ok")
