"""The simulation builder (``roversim.sim``) and the world / rover methods it stands on.

Expectations are independent of the code under test: gravity values of the bodies (Moon 1.62,
Mars 3.71 m/s^2), flat ground at z = 0 and a sphere's analytic top, a rover standing at its
rest height on flat ground, the bit-for-bit equality of a fresh and a reused rover driven with
the same streams, and the import graph read from the source files.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from roversim.config import OdometryConfig, RoverConfig, SlipConfig, TerrainConfig, WorldConfig, load_scenario
from roversim.envs.physics import rock_contacts
from roversim.sim import build_episode_simulation, build_simulation, build_world_for, run_drive, start_episode
from roversim.terrain.field import generate_field
from roversim.world import Contact, build_world

ROOT = Path(__file__).resolve().parents[1]


def flat_field(area=(20.0, 20.0)):
    return generate_field(TerrainConfig(area_m=area), 0).subset(np.array([], dtype=np.int64))


def small_scenario(**over):
    base = {"terrain.area_m": [20.0, 20.0], "drive.distance_m": 2.0, "drive.speed_mps": 0.3,
            "drive.settle_s": 0.5, "seed": 3}
    return load_scenario(None, {**base, **over})


# --- the import graph ------------------------------------------------------------------------

def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_only_the_world_and_rover_packages_import_pybullet():
    offenders = []
    for path in [*(ROOT / "roversim").rglob("*.py"), *(ROOT / "bench").rglob("*.py")]:
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("roversim/world/", "roversim/rover/")):
            continue
        if any(m == "pybullet" or m.startswith(("pybullet.", "roversim.world._pybullet"))
               for m in _imports(path)):
            offenders.append(rel)
    assert offenders == []


def test_worlds_and_rovers_are_built_only_by_the_sim_package():
    """``build_world`` / ``Rover(`` construction outside the world, rover and sim packages
    (tests aside) would be a second place that assembles the simulation."""
    offenders = []
    for path in [*(ROOT / "roversim").rglob("*.py"), *(ROOT / "bench").rglob("*.py")]:
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("roversim/world/", "roversim/rover/", "roversim/sim/")):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else getattr(f, "attr", "")
                if name in ("build_world", "Rover", "from_scenario"):
                    offenders.append(f"{rel}:{node.lineno}:{name}")
    # bench/depth_frame.py (another engineer's file) still builds its world itself
    assert [o for o in offenders if not o.startswith("bench/depth_frame.py:")] == []


def test_the_sim_package_imports_no_layer_above_it():
    above = ("roversim.cli", "roversim.commands", "roversim.experiments", "roversim.envs")
    for path in (ROOT / "roversim" / "sim").rglob("*.py"):
        assert not [m for m in _imports(path) if m.startswith(above)], path


# --- the builder -----------------------------------------------------------------------------

@pytest.mark.parametrize("body, g", [("moon", 1.62), ("mars", 3.71)])
def test_build_simulation_uses_the_scenarios_world_and_settles_the_rover(body, g):
    scen = small_scenario(**{"world.gravity_body": body, "world.timestep_s": 1.0 / 200.0})
    with build_simulation(scen) as sim:
        assert sim.world.gravity_mps2 == g
        assert sim.world.timestep_s == 1.0 / 200.0
        # the ground under the start, from the field's own height function
        x, y = sim.start_pose[:2, 3]
        ground = float(sim.field.ground.height_at(np.array([x]), np.array([y]))[0])
        # resting on its wheels: base frame at the rest height (tyres sink a few mm at most)
        assert sim.start_pose[2, 3] - ground == pytest.approx(sim.rover.rest_height_m, abs=0.02)
        np.testing.assert_array_equal(sim.start_pose, sim.rover.true_pose())
        np.testing.assert_allclose(sim.rover.odom_pose(), sim.start_pose, atol=1e-12)
        # after the minimum 1 s settle on the Moon the suspension still rocks by mm/s
        assert sim.rover.speed() == pytest.approx(0.0, abs=1e-2)
        assert set(sim.timings_s) == {"field", "world", "spawn"}
    assert not sim.world.connected


def test_the_same_scenario_builds_the_same_simulation_bit_for_bit():
    scen = small_scenario()
    with build_simulation(scen) as a, build_simulation(scen) as b:
        np.testing.assert_array_equal(a.start_pose, b.start_pose)
        assert a.world.client != b.world.client
    with build_simulation(small_scenario(seed=4)) as c:
        assert not np.array_equal(a.start_pose[:3, 3], c.start_pose[:3, 3])


def test_run_drive_drives_the_distance_and_closes_the_world():
    scen = small_scenario(**{"slip.model": "constant", "slip.ratio": 0.2})
    res = run_drive(scen)
    s = res.log.summary()
    assert s["completed"]
    # odometry covers the commanded distance; the true path is (1 - s) of it
    assert s["distance_m"]["odometry"] == pytest.approx(2.0, abs=0.01)
    assert s["distance_m"]["true_path"] == pytest.approx(0.8 * 2.0, abs=0.08)
    assert res.scene is not None and "drive" in res.timings_s


def test_a_reset_episode_drives_like_a_fresh_simulation():
    """A rover that has driven, reset with new streams, steps bit for bit like a new rover in
    a new world (sorted overlapping pairs, fresh slip model, counters at zero)."""
    field = flat_field()
    wc = WorldConfig(timestep_s=1.0 / 60.0)
    kw = dict(rover_cfg=RoverConfig(), slip_cfg=SlipConfig(model="stochastic", segment_m=0.2),
              odom_cfg=OdometryConfig(), control_rate_hz=5.0, x=10.0, y=10.0, yaw=0.0)

    def drive(sim, n=15):
        for _ in range(n):
            sim.rover.command(0.3, 0.05)
            sim.rover.step()
        return sim.rover.true_pose(), sim.rover.odom_pose(), sim.rover.wheel_travel_m

    with build_episode_simulation(field, wc, **kw) as used:
        start_episode(used, 8.0, 9.0, 0.3, seed=1, settle_s=0.5)
        drive(used)
        start_episode(used, 10.0, 10.0, 1.0, seed=2, settle_s=0.5)
        assert used.rover.t_s == 0.0 and used.rover.wheel_travel_m == 0.0
        a = drive(used)
        with build_episode_simulation(field, wc, **kw) as fresh:
            start_episode(fresh, 10.0, 10.0, 1.0, seed=2, settle_s=0.5)
            b = drive(fresh)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2] > 0.5


# --- world queries -----------------------------------------------------------------------------

def test_ray_hits_see_through_ignored_bodies_and_contacts_report_the_ground():
    field = flat_field()
    with build_world_for(field, WorldConfig()) as w:
        ball = w.add_sphere(0.5, 1.0, (5.0, 5.0, 2.0))
        o = np.array([[5.0, 5.0, 10.0], [15.0, 15.0, 10.0]])
        e = np.array([[5.0, 5.0, -10.0], [15.0, 15.0, -10.0]])
        z = lambda f: 10.0 - 20.0 * f  # noqa: E731
        f_all = w.ray_hits(o, e)
        assert z(f_all[0]) == pytest.approx(2.5, abs=1e-3)    # the sphere's top
        assert z(f_all[1]) == pytest.approx(0.0, abs=1e-3)    # the ground
        # ignoring a body the ray misses changes nothing (seeing through a thin ignored body is
        # test_sensors.py::test_rover_body_never_occludes)
        np.testing.assert_array_equal(w.ray_hits(o[1:], e[1:], np.array([ball])), f_all[1:])
        assert w.contacts(ball) == []
        w.step(int(3.0 / w.timestep_s))                        # fall 1.5 m on the Moon, rest
        cs = w.contacts(ball)
        assert cs and all(c.other in w.ground_bodies for c in cs)
        assert all(abs(c.distance_m) < 5e-3 and abs(c.point_other[2]) < 5e-3 for c in cs)
        assert w.body_position(ball)[2] == pytest.approx(0.5, abs=5e-3)


def test_per_rock_worlds_have_one_body_per_rock_tiled_worlds_fewer():
    field = generate_field(TerrainConfig(area_m=(20.0, 20.0)), 2)
    n = len(field)
    assert n > 20
    with build_world(field, per_rock=True, keep_scene=False) as a, \
            build_world(field, keep_scene=False) as b:
        assert len(a.rock_bodies) == n
        assert len(b.rock_bodies) <= math.ceil(20.0 / 10.0) ** 2 + 2


# --- rock contacts (envs) ------------------------------------------------------------------------

def test_rock_contacts_classify_body_and_tall_rock_wheel_strikes():
    rocks, wheels = {7}, {2, 5}
    tall = np.array([[1.0, 1.0, 0.2]])      # one tall rock at (1, 1), radius 0.2 m
    c = lambda other, link, xy, d=0.0: Contact(other, link, np.array([*xy, 0.1]), d)  # noqa: E731
    assert not rock_contacts([c(3, -1, (0, 0))], rocks, wheels, tall).any       # the ground
    assert rock_contacts([c(7, -1, (5, 5))], rocks, wheels, tall).body          # chassis on a rock
    assert not rock_contacts([c(7, -1, (5, 5), 0.01)], rocks, wheels, tall).any  # 1 cm apart
    low = rock_contacts([c(7, 2, (3.0, 3.0))], rocks, wheels, tall)              # a low rock
    assert not low.any
    hit = rock_contacts([c(7, 5, (1.2, 1.0))], rocks, wheels, tall)              # within r + 5 cm
    assert hit.wheel and not hit.body
    miss = rock_contacts([c(7, 5, (1.26, 1.0))], rocks, wheels, tall)            # just outside
    assert not miss.wheel
