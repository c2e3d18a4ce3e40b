"""Ground models: fBm roughness hits its RMS slope, craters follow Fassett-Thomson, rocks sit on it."""

import math

import numpy as np
import pytest

from roversim.config import load_scenario
from roversim.terrain.field import generate_field
from roversim.terrain.ground import crater_profile, make_ground, rms_slope


def test_crater_profile_is_continuous_and_matches_published_floor():
    assert crater_profile(np.array([0.0]))[0] == pytest.approx(-0.181)
    for r0 in (0.2, 0.98, 1.5):
        a, b = crater_profile(np.array([r0 - 1e-9, r0 + 1e-9]))
        assert abs(a - b) < 2e-3, r0
    assert crater_profile(np.array([2.0]))[0] == 0.0
    # rim crest above the surroundings near r = 1
    assert crater_profile(np.array([1.0]))[0] > 0.03


def test_an_isolated_crater_is_0_11_of_its_diameter_deep_rim_to_floor():
    """Crater depth as morphometry measures it (rim crest to floor, Pike 1977): 0.11 D for small
    fresh lunar craters (Stopar et al. 2017), read off the built height grid of level ground."""
    scen = load_scenario(None, {"terrain.craters.enabled": True, "terrain.area_m": [60, 60],
                                "terrain.craters.min_diameter_m": 4.0})
    g = make_ground(scen.terrain, (60.0, 60.0), np.random.default_rng(3))
    c = np.array([[cr.x, cr.y, cr.diameter] for cr in g.craters])
    checked = 0
    for i, (x, y, d) in enumerate(c):
        others = np.delete(c, i, axis=0)
        far = np.hypot(others[:, 0] - x, others[:, 1] - y) > 1.5 * (d + others[:, 2]) / 2
        inside = 1.5 * d / 2 < min(x, y, 60.0 - x, 60.0 - y)
        if not (np.all(far) and inside):
            continue
        # the crest of each of 360 radii (the grid's linear interpolation rounds it off a little)
        t, rho = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False),
                             np.linspace(0.4, 0.6, 41) * d)
        crest = g.height_at(x + rho * np.cos(t), y + rho * np.sin(t)).max(axis=0)
        floor = g.height_at(np.array([x]), np.array([y]))[0]
        assert np.mean(crest) - floor == pytest.approx(0.11 * d, rel=0.03)   # 0.132 D before
        checked += 1
    assert checked >= 3


def _rough(slope_deg, hurst=0.7, seed=0):
    scen = load_scenario(None, {"terrain.ground.type": "fbm", "terrain.ground.rms_slope_deg": slope_deg,
                                "terrain.ground.hurst": hurst, "terrain.area_m": [30, 30]})
    return scen, make_ground(scen.terrain, (30.0, 30.0), np.random.default_rng(seed))


@pytest.mark.parametrize("slope", [2.0, 6.0, 12.0])
def test_fbm_rms_slope_matches_target(slope):
    scen, g = _rough(slope)
    # measured independently with a plain finite difference over the 0.5 m baseline
    h, res = g.heights, g.resolution
    s = int(round(0.5 / res))
    dzdx = (h[:, s:] - h[:, :-s]) / (s * res)
    dzdy = (h[s:, :] - h[:-s, :]) / (s * res)
    rms = math.degrees(math.atan(math.sqrt((np.mean(dzdx ** 2) + np.mean(dzdy ** 2)) / 2)))
    assert rms == pytest.approx(slope, rel=0.01)


def test_fbm_hurst_exponent_from_structure_function():
    """Height increments scale as lag^H for fractional Brownian surfaces."""
    _, g = _rough(5.0, hurst=0.6, seed=3)
    h, res = g.heights, g.resolution
    lags = np.array([1, 2, 4, 8])
    sf = [np.sqrt(np.mean((h[:, l:] - h[:, :-l]) ** 2)) for l in lags]
    slope = np.polyfit(np.log(lags * res), np.log(sf), 1)[0]
    assert slope == pytest.approx(0.6, abs=0.1)


def test_height_at_matches_the_mesh_triangles():
    from roversim._open3d import o3d

    _, g = _rough(8.0)
    V, F = g.mesh()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(V.astype(np.float32), F.astype(np.uint32))
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 30, 500), rng.uniform(0, 30, 500)
    rays = np.column_stack([x, y, np.full(500, 50.0), np.zeros(500), np.zeros(500), -np.ones(500)])
    t = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    np.testing.assert_allclose(50.0 - t, g.height_at(x, y), atol=2e-4)
    # a NaN coordinate has no height (it used to index the grid at -2^63); the rest keep theirs
    x[::7] = np.nan
    y[3::11] = np.nan
    z = g.height_at(x, y)
    unknown = np.isnan(x) | np.isnan(y)
    assert np.array_equal(np.isnan(z), unknown)
    np.testing.assert_allclose(z[~unknown], (50.0 - t)[~unknown], atol=2e-4)
    flat = make_ground(load_scenario(None).terrain, (30.0, 30.0), np.random.default_rng(0))
    assert flat.heights is None
    assert np.array_equal(np.isnan(flat.height_at(x, y)), unknown)


def test_rocks_sit_on_rough_ground_with_craters():
    scen = load_scenario(None, {"terrain.ground.type": "fbm", "terrain.ground.rms_slope_deg": 6.0,
                                "terrain.craters.enabled": True, "terrain.area_m": [40, 40]})
    field = generate_field(scen.terrain, 2)
    assert len(field.ground.craters) > 0
    gz = field.ground.height_at(field.x, field.y)
    assert np.all(field.z <= gz + 1e-9)          # base at or below the ground (burial)
    assert np.all(field.top > gz)                # and the rock sticks out
    assert np.all((gz - field.z) / field.height <= 0.9 + 1e-9)  # at least 10 % shows


def test_burial_on_flat_ground_is_uniform_up_to_half_the_height():
    scen = load_scenario(None, {"terrain.area_m": [50, 50]})
    field = generate_field(scen.terrain, 5)
    buried = -field.z / field.height
    assert buried.min() >= 0.0 and buried.max() <= 0.5
    assert buried.mean() == pytest.approx(0.25, abs=0.02)
    ratio = field.height / field.diameter
    assert ratio.min() >= 0.2 - 1e-12 and ratio.max() <= 1.0 + 1e-12
    assert ratio.mean() == pytest.approx(0.5, abs=0.02)  # H/D ~ Normal(0.5, 0.15) clipped


def test_crater_count_follows_trask_law():
    scen = load_scenario(None, {"terrain.craters.enabled": True, "terrain.craters.min_diameter_m": 1.0,
                                "terrain.craters.max_diameter_m": 10.0, "terrain.ground.resolution_m": 0.5})
    n = [len(make_ground(scen.terrain, (100.0, 100.0), np.random.default_rng(s)).craters) for s in range(3)]
    expected = 1e4 * 10 ** -1.1 * (1.0 ** -2 - 10.0 ** -2)
    for k in n:
        assert abs(k - expected) <= 3 * math.sqrt(expected)


def test_rms_slope_helper_agrees():
    _, g = _rough(4.0)
    assert math.degrees(rms_slope(g.heights, g.resolution, 0.5)) == pytest.approx(4.0, rel=1e-6)


def test_field_subset_has_the_same_rock_meshes_and_ground():
    scen = load_scenario(None, {"terrain.ground.type": "fbm", "terrain.area_m": [30, 30],
                                "terrain.shapes": ["irregular", "prism5"]})
    field = generate_field(scen.terrain, 8)
    full = field.rock_meshes()
    part = field.around(12.0, 17.0, 4.0)
    idx = field.near(12.0, 17.0, 4.0)
    assert 0 < len(part) == len(idx) < len(field)
    for k, i in enumerate(idx):
        np.testing.assert_array_equal(part.rock_meshes([k])[0][0], full[i][0])
    rng = np.random.default_rng(0)
    x, y = rng.uniform(8.5, 15.5, 200), rng.uniform(13.5, 20.5, 200)
    np.testing.assert_allclose(part.ground.height_at(x, y), field.ground.height_at(x, y), atol=1e-12)


def test_a_field_can_have_no_rocks(tmp_path):
    f = tmp_path / "rocks.csv"
    f.write_text("x_m,y_m,diameter_m,height_m,shape\n")
    scen = load_scenario(None, {"terrain.rocks_csv": str(f), "terrain.area_m": [10, 10]})
    field = generate_field(scen.terrain, 0)
    assert len(field) == 0 and field.rock_meshes() == []
    V, F, owner = field.scene_mesh()
    assert len(F) == 2 and np.all(owner == -1)
