"""What a stereo frame could have measured (roversim.sensors.camera.View) and the registration
option that leaves out the source's rock points outside the target's view, against the pinhole
geometry and noise-free captures."""

import math

import numpy as np
import pytest

from roversim.config import CameraConfig, RegistrationConfig, TerrainConfig
from roversim.experiments.pairs import make_pair
from roversim.mapping.registration import preset, register
from roversim.mapping.registration.correspondences import build_tree
from roversim.sensors.camera import CameraModel, View
from roversim.terrain.field import field_with_rocks_at


def _pair(noise: bool):
    # stations at (10, 10) and (11.2, 10), heading +x; rocks from 3 m to 7.5 m ahead of the
    # first: the ones past about 6.3 m only the second camera reaches, one straddles that edge
    tc = TerrainConfig(area_m=[30.0, 30.0], min_diameter_m=0.3, max_diameter_m=0.5,
                       shapes=["irregular"])
    x = np.array([13.0, 13.8, 14.5, 15.2, 15.9, 16.35, 16.9, 17.5])
    y = np.array([10.6, 9.4, 10.3, 9.6, 10.5, 10.0, 9.5, 10.4])
    field = field_with_rocks_at(tc, 3, x, y)
    return make_pair(field, CameraConfig(), np.random.default_rng(1), spacing_m=1.2,
                     yaw_error_deg=2.0, offset_m=0.1, station_xy=(10.0, 10.0), heading_rad=0.0,
                     noise=noise)


def test_the_view_is_the_stereo_pairs_pinhole_frustum():
    cfg = CameraConfig()
    f = (cfg.width_px / 2) / math.tan(math.radians(cfg.hfov_deg) / 2)  # from the field of view
    view = View.of(CameraModel.from_config(cfg), np.eye(4))  # points given in the optical frame
    z = 3.0
    u_min = f * cfg.baseline_m / z  # the right camera sees a left pixel u at u - f B / z
    pts = np.array([
        [0, 0, cfg.min_range_m - 0.01], [0, 0, cfg.min_range_m + 0.01],
        [0, 0, cfg.max_range_m - 0.01], [0, 0, cfg.max_range_m + 0.01],
        [(cfg.width_px / 2 - 1) * z / f, 0, z], [(cfg.width_px / 2 + 1) * z / f, 0, z],
        [(u_min + 1 - cfg.width_px / 2) * z / f, 0, z],
        [(u_min - 1 - cfg.width_px / 2) * z / f, 0, z],
        [0, (cfg.height_px / 2 - 1) * z / f, z], [0, (cfg.height_px / 2 + 1) * z / f, z],
        [0, -(cfg.height_px / 2 - 1) * z / f, z], [0, -(cfg.height_px / 2 + 1) * z / f, z],
        [0, 0, -z]])
    assert view.contains(pts).tolist() == [False, True, True, False, True, False, True, False,
                                           True, False, True, False, False]


def test_a_map_lies_in_its_own_view_and_the_other_maps_points_outside_it_have_no_counterpart():
    pair = _pair(noise=False)
    for lm, pts in ((pair.target, pair.target_points), (pair.source, pair.source_points)):
        assert lm.view.contains(pts).mean() > 0.999  # the right image's edge is checked on z_true
    moved = pair.source_points @ pair.T_true[:3, :3].T + pair.T_true[:3, 3]
    inside = pair.target.view.contains(moved)
    assert 0.5 < inside.mean() < 0.95
    d, _ = build_tree(pair.target_points).nearest(moved, 0.05)
    seen = np.isfinite(d)
    assert seen[inside].mean() > 0.9  # inside the rear camera's view: it measured them too
    assert seen[~inside].mean() < 0.1  # outside: next to nothing of the rear map (its edge)


def test_the_boundary_option_leaves_out_the_rocks_outside_the_target_view_and_only_then():
    pair = _pair(noise=True)
    src, tgt, view = pair.source_points, pair.target_points, pair.target.view
    plain = register(src, tgt, pair.T_init, seed=3, target_view=view, boundary="none")
    cut = register(src, tgt, pair.T_init, seed=3, target_view=view)  # the default cuts
    assert plain.refined_on == cut.refined_on == "obstacles"
    assert cut.refine_points[0] < 0.9 * plain.refine_points[0]  # the far rocks left out
    assert cut.refine_points[1] == plain.refine_points[1]  # the target stays whole
    assert np.hypot(*(np.linalg.inv(pair.T_true) @ cut.transform)[:2, 3]) < 0.05
    # boundary: none and the study's own method ignore the view
    for cfg in (RegistrationConfig(boundary="none"), preset("study")):
        a = register(src, tgt, pair.T_init, cfg, seed=3)
        b = register(src, tgt, pair.T_init, cfg, seed=3, target_view=view)
        np.testing.assert_array_equal(a.transform, b.transform)
    # without a view the default cuts nothing: the same answer as boundary: none
    no_view = register(src, tgt, pair.T_init, seed=3)
    np.testing.assert_array_equal(no_view.transform,
                                  register(src, tgt, pair.T_init, seed=3, boundary="none").transform)


@pytest.mark.parametrize("bad", ["frustum", ""])
def test_a_bad_boundary_is_a_config_error(bad):
    from roversim.errors import ConfigError
    pair = _pair(noise=False)
    with pytest.raises(ConfigError, match="boundary"):
        register(pair.source_points, pair.target_points, pair.T_init, boundary=bad)
