"""The rover in PyBullet against physical expectations (issue 3 acceptance 1-4).

Expectations are independent of the code under test: the slip definition 1 - d_true / d_odom,
rigid-body kinematics of the commanded twist, the integral of a constant gyro bias, contact
geometry read back from PyBullet's collision queries, and analytic ground heights. Drives are
short and at the rover's top speed so the file runs in well under a minute.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from roversim.config import OdometryConfig, RoverConfig, SlipConfig, TerrainConfig
from roversim.geometry import wrap_angle
from roversim.rover import Rover, drive_straight, spawn_pose
from roversim.terrain.field import generate_field
from roversim.world import build_world
from roversim.world._pybullet import p

FAST = 0.3  # m/s, the default rover.max_speed_mps
IDEAL = OdometryConfig(heading_source="wheels", gyro_bias_rad_s=0.0, gyro_noise_rad_s_rthz=0.0)


def flat_field(area=(30.0, 30.0)):
    return generate_field(TerrainConfig(area_m=area), 0).subset(np.array([], dtype=np.int64))


def csv_field(tmp_path, rocks: list[dict], area=(20.0, 10.0)):
    """Flat ground with the given rocks (``x_m, y_m, diameter_m, height_m, shape[, z_m]``)."""
    path = tmp_path / "rocks.csv"
    cols = ["x_m", "y_m", "z_m", "yaw_rad", "diameter_m", "height_m", "shape"]
    lines = [",".join(cols)]
    for r in rocks:
        lines.append(",".join(str(r.get(c, "" if c == "z_m" else 0.0)) for c in cols))
    path.write_text("\n".join(lines) + "\n")
    return generate_field(TerrainConfig(area_m=area, rocks_csv=str(path)), 0)


def make_rover(world, field, x, y, yaw, *, slip=None, odom=IDEAL, rover_cfg=None, **kw):
    r = Rover(world, spawn_pose(field, x, y, yaw, 0.4), slip_cfg=slip or SlipConfig(model="none"),
              odom_cfg=odom, rover_cfg=rover_cfg, **kw)
    r.reset(spawn_pose(field, x, y, yaw, r.rest_height_m, r.body.layout.wheel_xyz[:, :2]))
    r.settle(1.0)
    r.reset_odometry()
    return r


# --- acceptance 1: slip --------------------------------------------------------------------

@pytest.mark.parametrize("s", [0.0, 0.1, 0.3, 0.5])
def test_constant_slip_is_measured_on_flat_ground(s):
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 5.0, 5.0, 0.7, slip=SlipConfig(model="constant", ratio=s))
        T0 = rover.true_pose()
        log = drive_straight(world, rover, 10.0, FAST, settle_s=0.5)
        T1 = rover.true_pose()
    assert log.completed and log.odom_distance_m == pytest.approx(10.0, abs=0.005)
    d_true = float(np.linalg.norm(T1[:2, 3] - T0[:2, 3]))
    assert 1.0 - d_true / log.odom_distance_m == pytest.approx(s, abs=0.02)
    assert log.measured_slip() == pytest.approx(s, abs=0.02)
    assert np.all(log.column("slip")[1:] == s)


# --- acceptance 2: rest and no sinking -----------------------------------------------------

def test_rest_drift_below_a_millimetre_in_ten_seconds():
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 10.0, 10.0, 0.7)
        T0 = rover.true_pose()
        for _ in range(100):  # 10 s of control steps at 10 Hz, braked
            rover.step()
        T1 = rover.true_pose()
        yaw = rover.true_xy_yaw()[2]
    assert np.linalg.norm(T1[:3, 3] - T0[:3, 3]) < 1e-3
    assert abs(float(wrap_angle(yaw - 0.7))) < 1e-4


def test_never_sinks_into_ground_or_rocks_on_a_rock_field():
    """Surveyor VII rocks; every physics step: contact depth, GJK distance to every static
    body, and the wheel centres' height above the analytic ground plane."""
    from roversim.rng import generator
    from roversim.rover.start import choose_start

    field = generate_field(TerrainConfig(area_m=(14.0, 14.0)), 3)
    x, y, h = choose_start(field, 5.0, generator(3, "start_pose"))
    worst = {"contact": 0.0, "closest": 0.0, "wheel": 0.0}
    rock_touches = [0]
    with build_world(field) as world:
        rover = make_rover(world, field, x, y, h, slip=SlipConfig(model="constant", ratio=0.1))
        L = rover.body.layout
        rocks = set(world.rock_bodies)

        def check() -> None:
            cps = p.getContactPoints(bodyA=rover.body_id, physicsClientId=world.client)
            worst["contact"] = min([worst["contact"]] + [c[8] for c in cps])
            rock_touches[0] += sum(c[2] in rocks for c in cps)
            for b in world.static_bodies:
                for c in p.getClosestPoints(rover.body_id, b, 0.0, physicsClientId=world.client):
                    worst["closest"] = min(worst["closest"], c[8])
            for k in L.wheel_links:
                z = p.getLinkState(rover.body_id, k, physicsClientId=world.client)[4][2]
                worst["wheel"] = min(worst["wheel"], z - L.wheel_radius)

        log = drive_straight(world, rover, 5.0, FAST, settle_s=0.5, on_substep=check)
    assert log.completed
    assert rock_touches[0] > 100, "the drive should climb some rocks"
    assert worst["contact"] > -0.01 and worst["closest"] > -0.01 and worst["wheel"] > -0.01, worst


# --- acceptance 3: gyro bias -----------------------------------------------------------------

@pytest.mark.parametrize("hold", [False, True])
def test_gyro_bias_gives_heading_error_b_times_t(hold):
    b = 2e-3
    field = flat_field()
    odom = OdometryConfig(heading_source="gyro", gyro_bias_rad_s=b, gyro_noise_rad_s_rthz=0.0)
    with build_world(field) as world:
        rover = make_rover(world, field, 5.0, 5.0, 0.3, odom=odom)
        log = drive_straight(world, rover, 8.0, FAST, heading_hold=hold, settle_s=0.5)
        err = float(wrap_angle(rover.odom_xy_yaw()[2] - rover.true_xy_yaw()[2]))
    T = log.duration_s
    assert T > 25.0
    assert err == pytest.approx(b * T, rel=0.05)


# --- acceptance 4: obstacles, tip-over, stuck -----------------------------------------------

def _chassis_rock_contacts(world, rover) -> int:
    return sum(c[2] in world.rock_bodies for c in
               p.getContactPoints(bodyA=rover.body_id, linkIndexA=-1, physicsClientId=world.client))


def test_drives_over_rocks_lower_than_its_ground_clearance(tmp_path):
    """A 0.25 m rock under the belly (clearance 0.30 m) and 0.10-0.12 m rocks under the wheels."""
    field = csv_field(tmp_path, [
        {"x_m": 5.0, "y_m": 5.0, "diameter_m": 0.5, "height_m": 0.25, "shape": "cylinder"},
        {"x_m": 6.5, "y_m": 5.5, "diameter_m": 0.3, "height_m": 0.10, "shape": "prism6"},
        {"x_m": 8.0, "y_m": 4.5, "diameter_m": 0.3, "height_m": 0.18, "z_m": -0.06,
         "shape": "irregular"},
    ])
    belly = [0]
    att = [0.0]
    with build_world(field) as world:
        rover = make_rover(world, field, 3.0, 5.0, 0.0)

        def watch(r) -> None:
            belly[0] += _chassis_rock_contacts(world, r)
            T = r.true_pose()
            att[0] = max(att[0], math.degrees(math.acos(min(1.0, T[2, 2]))))

        log = drive_straight(world, rover, 7.0, FAST, settle_s=0.5, on_step=watch)
        x_end = rover.true_xy_yaw()[0]
    assert log.completed and not log.events
    assert belly[0] == 0
    assert att[0] > 2.0, "the wheels should have climbed the low rocks"
    assert x_end > 9.0


def test_high_centred_on_a_rock_taller_than_the_clearance_is_stuck(tmp_path):
    """A 0.45 m rock between the wheel tracks: the chassis (0.30 m up) runs into it."""
    field = csv_field(tmp_path, [{"x_m": 6.0, "y_m": 5.0, "diameter_m": 0.6, "height_m": 0.45,
                                  "shape": "cylinder"}])
    cfg = RoverConfig(stuck_window_s=5.0)
    with build_world(field) as world:
        rover = make_rover(world, field, 3.0, 5.0, 0.0, rover_cfg=cfg)
        log = drive_straight(world, rover, 10.0, FAST, settle_s=0.5)
        x_end = rover.true_xy_yaw()[0]
        belly = _chassis_rock_contacts(world, rover)
    assert log.end_reason == "stuck"
    assert [e["kind"] for e in log.events] == ["stuck"]
    assert belly > 0 and x_end < 6.0 - 0.3 - 0.5 + 0.05  # chassis front (0.5 m) at the rock


def test_wall_climb_tips_the_rover_and_is_detected(tmp_path):
    """Against a 1.2 m wall, the rear wheels push the front wheels up its face (friction
    0.8: mu^2 * 2/3 of the weight > 1/3) until the pitch passes the tip-over limit."""
    field = csv_field(tmp_path, [{"x_m": 6.0, "y_m": 5.0, "diameter_m": 1.6, "height_m": 1.2,
                                  "shape": "cylinder"}])
    with build_world(field) as world:
        rover = make_rover(world, field, 3.0, 5.0, 0.0)
        log = drive_straight(world, rover, 10.0, FAST, settle_s=0.5)
    assert log.end_reason == "tip_over"
    assert abs(log.events[0]["detail"]["pitch_deg"]) > 45.0


def test_low_friction_wall_is_stuck_not_climbed(tmp_path):
    """With tyre friction 0.4 the wall cannot be climbed (0.16 * 2/3 < 1/3): stuck."""
    field = csv_field(tmp_path, [{"x_m": 6.0, "y_m": 5.0, "diameter_m": 1.6, "height_m": 1.2,
                                  "shape": "cylinder"}])
    with build_world(field) as world:
        rover = make_rover(world, field, 3.0, 5.0, 0.0,
                           rover_cfg=RoverConfig(wheel_friction=0.4, stuck_window_s=5.0))
        log = drive_straight(world, rover, 10.0, FAST, settle_s=0.5)
    assert log.end_reason == "stuck" and [e["kind"] for e in log.events] == ["stuck"]


def test_tip_over_on_a_steep_side_slope_is_detected():
    """Gravity tilted 65 deg sideways (a cross slope steeper than the rover's ~50 deg static
    limit), a kerb stops it sliding: it rolls over, and the monitor reports it."""
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 10.0, 10.0, 0.0)
        kerb = p.createCollisionShape(p.GEOM_BOX, halfExtents=[3.0, 0.05, 0.05],
                                      physicsClientId=world.client)
        p.createMultiBody(0.0, kerb, basePosition=[10.0, 10.0 - 0.68, 0.05],
                          physicsClientId=world.client)
        g, a = world.gravity_mps2, math.radians(65.0)
        p.setGravity(0.0, -g * math.sin(a), -g * math.cos(a), physicsClientId=world.client)
        events = []
        for _ in range(200):
            events += rover.step()
    assert [e.kind for e in events][:1] == ["tip_over"]
    assert abs(events[0].detail["roll_deg"]) > 45.0


def test_no_tip_over_on_a_gentle_side_slope():
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 10.0, 10.0, 0.0)
        g, a = world.gravity_mps2, math.radians(20.0)
        p.setGravity(0.0, -g * math.sin(a), -g * math.cos(a), physicsClientId=world.client)
        events = []
        for _ in range(100):
            events += rover.step()
    assert events == [] and not rover.tipped


# --- the command interface, stations, lateral slip, yaw drift --------------------------------

def test_yaw_rate_command_follows_the_twist():
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 10.0, 10.0, 0.0)
        rover.command(0.1, 0.1)            # 1 m radius
        for _ in range(200):               # 20 s
            rover.step()
        x, y, yaw = rover.true_xy_yaw()
        ox, oy, oyaw = rover.odom_xy_yaw()
        rover.command(0.0, 0.0)
        for _ in range(20):
            rover.step()
        xs, ys, _ = rover.true_xy_yaw()
    # the ramp (0.2 m/s^2, curvature held) loses 0.25 s of turning; tyre scrub a few per cent
    expected = 0.1 * (20.0 - 0.25)
    assert float(wrap_angle(yaw)) == pytest.approx(float(wrap_angle(expected)), rel=0.05)
    assert math.hypot(x - 10.0, y - 11.0) == pytest.approx(1.0, rel=0.03)  # on the 1 m circle
    # wheel odometry does not see the scrub: within 5 % of the 2 m arc and of the 2 rad turn
    assert math.hypot(ox - x, oy - y) < 0.1 and abs(float(wrap_angle(oyaw - yaw))) < 0.1
    assert math.hypot(xs - x, ys - y) < 0.02  # stopped


def test_stations_stop_settle_and_report_poses():
    field = flat_field()
    calls = []
    with build_world(field) as world:
        rover = make_rover(world, field, 5.0, 5.0, 1.0)

        def on_station(i, T_true, T_odom):
            calls.append((i, T_true.copy(), T_odom.copy(), rover.speed(), rover.odom_distance_m))
            np.testing.assert_allclose(T_true, rover.true_pose())

        log = drive_straight(world, rover, 3.0, FAST, stations_m=[0.0, 1.5, 3.0],
                             on_station=on_station, settle_s=1.0)
    assert [c[0] for c in calls] == [0, 1, 2]
    for (_i, Tt, To, v, d), target in zip(calls, [0.0, 1.5, 3.0]):
        assert abs(v) < 1e-3
        assert d == pytest.approx(target, abs=0.003)
        assert Tt.shape == (4, 4) and To.shape == (4, 4)
    assert [s["index"] for s in log.stations] == [0, 1, 2]
    assert set(log.column("station")) == {-1.0, 0.0, 1.0, 2.0}


def test_lateral_slip_crabs_the_rover_unseen_by_the_odometry():
    field = flat_field()
    with build_world(field) as world:
        rover = make_rover(world, field, 5.0, 5.0, 0.0,
                           slip=SlipConfig(model="none", lateral_slip_deg=10.0))
        x0, y0, h0 = rover.true_xy_yaw()
        drive_straight(world, rover, 5.0, FAST, settle_s=0.5)
        x, y, h = rover.true_xy_yaw()
        ox, oy, _ = rover.odom_xy_yaw()
    assert math.degrees(math.atan2(y - y0, x - x0)) == pytest.approx(10.0, abs=0.5)
    assert abs(float(wrap_angle(h - h0))) < 0.01
    assert abs(oy - y0) < 0.01 and ox - x0 == pytest.approx(5.0, abs=0.01)


def test_yaw_drift_turns_the_rover_only_the_gyro_sees_it():
    field = flat_field()
    turned = {}
    for source in ("wheels", "gyro"):
        odom = OdometryConfig(heading_source=source, gyro_bias_rad_s=0.0, gyro_noise_rad_s_rthz=0.0)
        with build_world(field) as world:
            rover = make_rover(world, field, 5.0, 5.0, 0.0, odom=odom,
                               slip=SlipConfig(model="constant", ratio=0.1, yaw_drift_dslip=0.1))
            drive_straight(world, rover, 5.0, FAST, heading_hold=True, settle_s=0.5)
            turned[source] = (rover.true_xy_yaw()[2], rover.odom_xy_yaw()[2])
    true_w, odom_w = turned["wheels"]
    assert true_w > 0.03 and abs(odom_w) < 0.1 * true_w  # left wheels slip more: turns left, unseen
    true_g, odom_g = turned["gyro"]
    # the gyro sees it and the (proportional) hold counters it: a small steady-state offset
    assert abs(true_g - odom_g) < 1e-3 and abs(true_g) < 0.2 * true_w


def _ramp(world, slope_deg: float, x0: float, y0: float) -> float:
    """A static 30 m x 6 m slab tilted up along +x, its top surface through (x0, y0, 1.5);
    returns tan(slope) (surface height = 1.5 + (x - x0) tan)."""
    a = math.radians(slope_deg)
    half = [15.0, 3.0, 0.5]
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=world.client)
    # centre below the surface point by the half thickness along the slab normal
    n = np.array([-math.sin(a), 0.0, math.cos(a)])
    c = np.array([x0, y0, 1.5]) - 0.5 * n
    quat = p.getQuaternionFromEuler([0.0, -a, 0.0])
    p.createMultiBody(0.0, box, basePosition=c.tolist(), baseOrientation=quat,
                      physicsClientId=world.client)
    return math.tan(a)


@pytest.mark.parametrize("direction", [1, -1])
def test_slope_slip_follows_benchnav_up_and_down_a_ramp(direction):
    """On a 10 deg ramp, BenchNav a=1, n=2, c=0.1 (no noise) gives s = 0.2 uphill and
    s = 0.0 downhill ([S], terrain_and_slip.md section 6); the rover really slips that much."""
    from roversim.geometry import pose

    field = flat_field()
    slip = SlipConfig(model="slope", slope_a=1.0, slope_n=2.0, slope_c=0.1, slope_noise_std=0.0)
    with build_world(field) as world:
        tan = _ramp(world, 10.0, 15.0, 10.0)
        a = math.atan(tan)
        yaw = 0.0 if direction > 0 else math.pi
        z = 1.5 + 0.4 / math.cos(a) + 0.03
        rover = Rover(world, pose(15.0, 10.0, z, 0.0, -a * direction, yaw), slip_cfg=slip,
                      odom_cfg=IDEAL)
        rover.settle(1.0)
        rover.reset_odometry()
        T0 = rover.true_pose()
        log = drive_straight(world, rover, 4.0, FAST, settle_s=0.5)
        T1 = rover.true_pose()
    expected = 0.2 if direction > 0 else 0.0
    moving = log.column("v_cmd_mps") > 0
    np.testing.assert_allclose(log.column("slip")[moving], expected, atol=0.01)
    d_true = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
    assert 1.0 - d_true / log.odom_distance_m == pytest.approx(expected, abs=0.02)
    assert (T1[2, 3] - T0[2, 3]) * direction > 0.5  # it really climbed (or descended) the ramp


@pytest.mark.parametrize(("slip", "stuck"), [(0.0, False), (0.95, True)])
def test_a_turn_on_the_spot_is_stuck_only_when_the_heading_does_not_follow(slip, stuck):
    """A pivot (v = 0, 20 deg/s) on bare flat ground for 12 s: with free wheels the heading
    turns as commanded (about 230 deg after the ramp) and the stuck hazard stays quiet; with
    95 % prescribed slip the wheels roll 20 times the arc the base turns and it fires (progress
    in a pivot is the arc its wheels roll: the turned angle times their mean radius)."""
    field = flat_field((20.0, 20.0))
    with build_world(field) as world:
        rov = Rover(world, spawn_pose(field, 10.0, 10.0, 0.0, 0.4),
                    slip_cfg=SlipConfig(model="constant", ratio=slip), odom_cfg=IDEAL)
        rov.settle(1.0)
        rov.reset_odometry()
        rov.command(0.0, math.radians(20.0))
        yaw0, turned, events = rov.true_xy_yaw()[2], 0.0, []
        for _ in range(120):
            events += rov.step()
            yaw = rov.true_xy_yaw()[2]
            turned += wrap_angle(yaw - yaw0)
            yaw0 = yaw
    kinds = [e.kind for e in events]
    assert ("stuck" in kinds) == stuck
    if not stuck:
        assert math.degrees(turned) == pytest.approx(20.0 * 12.0, abs=15.0)
