"""Wheel-soil physics against independent numbers: Bekker's closed-form sinkage, adaptive
quadrature of the same stresses, the single-wheel equilibrium found by root finding, and
physical invariants (compaction resistance, load dependence, rigid rock contact).

The PyBullet drives are short (a few metres at 0.2 m/s) so the file runs in about a minute.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from roversim.config import OdometryConfig, RoverConfig, SlipConfig, TerrainConfig
from roversim.rover import Rover, drive_straight, spawn_pose
from roversim.rover.soil_contact import SoilContact
from roversim.terrain.field import generate_field
from roversim.terrain.ground import Ground
from roversim.terramechanics import (
    SOILS,
    WheelSoilModel,
    bekker_sinkage,
    max_gradeable_slope_deg,
    soil_preset,
    steady_state,
)
from roversim.world import build_world
from roversim.world._pybullet import p

R, B = 0.2, 0.16                      # the packaged rover's wheel
MOON = 1.62
IDEAL = OdometryConfig(heading_source="wheels", gyro_bias_rad_s=0.0, gyro_noise_rad_s_rthz=0.0)
TM = SlipConfig(model="terramechanics")


def incline_field(deg: float, length: float = 24.0, width: float = 8.0, res: float = 0.5):
    """A rock-free uniform incline rising along +x (heights exactly tan(deg) x)."""
    f = generate_field(TerrainConfig(area_m=(length, width)), 0).subset(np.array([], dtype=np.int64))
    nx, ny = int(length / res) + 1, int(width / res) + 1
    h = np.tile(math.tan(math.radians(deg)) * res * np.arange(nx), (ny, 1))
    return dataclasses.replace(f, ground=Ground(resolution=res, heights=h,
                                                extent=(0.0, length, 0.0, width)))


def soil_rover(world, field, x, y, *, slip=TM, rover_cfg=None):
    r = Rover(world, spawn_pose(field, x, y, 0.0, 0.45), slip_cfg=slip, odom_cfg=IDEAL,
              rover_cfg=rover_cfg)
    r.settle(2.0)
    r.reset_odometry()
    return r


# --- acceptance 1: static sinkage against Bekker's closed form ------------------------------

@pytest.mark.parametrize("soil", ["lunar_regolith", "toyoura_sand"])
@pytest.mark.parametrize("load", [10.0, 22.0, 60.0])
def test_static_sinkage_matches_bekker(soil, load):
    m = WheelSoilModel(SOILS[soil], R, B)
    z = m.sinkage(load, 0.0, rolling=0.0)
    assert z == pytest.approx(bekker_sinkage(load, SOILS[soil], R, B), rel=0.10)


@pytest.mark.parametrize("soil", ["lunar_regolith", "toyoura_sand"])
@pytest.mark.parametrize("payload", [0.0, 40.0, 120.0])
def test_resting_rover_sinks_as_bekker_predicts(soil, payload):
    """The full rover at rest in PyBullet: its wheels' mean sinkage against Bekker's z0 for the
    mean wheel load m g / 6."""
    field = incline_field(0.0)
    with build_world(field) as world:
        r = soil_rover(world, field, 5.0, 4.0, slip=SlipConfig(model="terramechanics", soil=soil),
                       rover_cfg=RoverConfig(payload_kg=payload))
        load = r.mass_kg * MOON / 6.0
        z = float(np.mean(r.soil.sinkage))
    assert z == pytest.approx(bekker_sinkage(load, SOILS[soil], R, B), rel=0.10)


@pytest.mark.parametrize("deg", [0.0, 10.0, 20.0])
@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("z_true", [0.002, 0.008])
def test_sinkage_is_the_hubs_depth_below_an_incline(deg, compiled, z_true):
    """Geometry: a hub placed r - z from a uniform incline (along its normal) is sunk by z, on
    both paths; taking the height under the foot as the plane's distance would add r sin^2."""
    a = math.radians(deg)
    field = incline_field(deg)
    normal = np.array([-math.sin(a), 0.0, math.cos(a)])
    foot = np.array([10.1, 4.2, math.tan(a) * 10.1])
    hub = (foot + (R - z_true) * normal)[None, :]
    sc = SoilContact(WheelSoilModel(SOILS["lunar_regolith"], R, B), field.ground, 22.0, 2.0,
                     1.0 / 120.0, compiled=compiled)
    for _ in range(3):                 # the normal settles; later steps take the compiled path
        sc.wrenches(hub, np.array([[0.0, 1.0, 0.0]]), np.zeros((1, 3)), np.zeros((1, 3)))
    assert float(sc.sinkage[0]) == pytest.approx(z_true, abs=1e-9)


def test_rover_resting_on_an_incline_sinks_by_bekker_and_no_more():
    """The full rover at rest on a 15 deg incline: each hub's distance from the plane (PyBullet's
    link positions, exact geometry) is r - the sinkage the soil reports, and the mean sinkage is
    Bekker's z0 for the mean wheel load m g cos(15 deg) / 6 (the wheels neither float above the
    slope nor sink past the load's depth)."""
    a = math.radians(15.0)
    field = incline_field(15.0)
    with build_world(field) as world:
        r = soil_rover(world, field, 5.0, 4.0)
        hubs = r.body.wheel_links()[:, 0:3]
        depth = R - (hubs[:, 2] - math.tan(a) * hubs[:, 0]) * math.cos(a)
        reported = np.array(r.soil.sinkage, float)
        load = r.mass_kg * MOON * math.cos(a) / 6.0
    assert np.all(depth > 0.0)
    np.testing.assert_allclose(reported, depth, atol=2e-4)
    assert float(np.mean(depth)) == pytest.approx(bekker_sinkage(load, SOILS["lunar_regolith"], R, B),
                                                  rel=0.10)


@pytest.mark.parametrize("z", [0.002, 0.01, 0.03])
@pytest.mark.parametrize("s", [0.0, 0.3, -0.4])
def test_peak_stress_angle_is_wong_reeces_with_rear_contact(z, s):
    """Wong & Reece 1967: theta_m = (a0 + a1 s) theta_f from the vertical, also when the soil
    rebounds behind the axle (theta_r < 0), and 0 (under the axle) for a wheel at rest."""
    soil = dataclasses.replace(SOILS["lunar_regolith"], rebound=0.3)
    m = WheelSoilModel(soil, R, B)
    tf, tr, tm = (float(a) for a in m.angles(np.array(z), np.array(s)))
    assert tf == pytest.approx(math.acos(1.0 - z / R), rel=1e-12)
    assert tr == pytest.approx(-math.acos(1.0 - 0.3 * z / R), rel=1e-12)
    assert tm == pytest.approx((soil.a0 + soil.a1 * abs(s)) * tf, rel=1e-12)
    assert float(m.angles(np.array(z), np.array(s), rolling=0.0)[2]) == 0.0


# --- acceptance 2: the fixed quadrature against adaptive quadrature --------------------------

def _quad(m, pieces, z, s, beta, fn) -> float:
    """Adaptive quadrature of fn(sigma, tau, tau_y, theta) over the pieces of the contact arc."""
    return sum(quad(lambda t: fn(*m.stresses(np.array(t), z, s, beta), t), a, b, epsabs=0.0,
                    epsrel=1e-10, limit=200)[0] for a, b in pieces)


@pytest.mark.parametrize("soil", ["lunar_regolith", "toyoura_sand"])
def test_quadrature_matches_scipy_quad(soil):
    sl = dataclasses.replace(SOILS[soil], rebound=0.3)     # exercise the rear region too
    m = WheelSoilModel(sl, R, B)
    rb = R * B
    for z in (0.002, 0.01, 0.03):
        for s in (-0.3, 0.0, 0.2, 0.6, 0.95):
            for beta in (0.0, 0.2):
                tf, tr, tm = (float(a) for a in m.angles(np.array(z), np.array(s)))
                pieces = ((tr, tm), (tm, tf))
                ref = {
                    "load": rb * _quad(m, pieces, z, s, beta,
                                       lambda sg, ta, ty, t: sg * math.cos(t) + ta * math.sin(t)),
                    "drawbar": rb * _quad(m, pieces, z, s, beta,
                                          lambda sg, ta, ty, t: ta * math.cos(t) - sg * math.sin(t)),
                    "torque": R * rb * _quad(m, pieces, z, s, beta, lambda sg, ta, ty, t: ta),
                    "lateral": -rb * _quad(m, pieces, z, s, beta, lambda sg, ta, ty, t: ty),
                }
                F = m.forces(z, s, beta)
                got = {"load": F.load_n, "drawbar": F.drawbar_n, "torque": F.torque_nm,
                       "lateral": F.lateral_n}
                scale = abs(ref["load"])             # drawbar pull crosses zero: relative to load
                for k in ref:
                    err = abs(float(got[k][0]) - ref[k])
                    assert err <= 1e-3 * max(abs(ref[k]), 1e-2 * scale), (k, z, s, beta, ref[k], got[k])


# --- acceptance 4: invariants of the single wheel --------------------------------------------

@pytest.mark.parametrize("soil", list(SOILS))
def test_compaction_resistance_and_load_dependence(soil):
    m = WheelSoilModel(SOILS[soil], R, B)
    loads = [10.0, 22.0, 60.0]
    assert all(m.drawbar_at(w, 0.0) < 0.0 for w in loads)          # towed wheel resists
    sink = [m.sinkage(w, 0.1) for w in loads]
    assert sink[0] < sink[1] < sink[2]
    # slip grows with the drawbar load a wheel of given weight must pull
    need = [0.05, 0.2, 0.35]
    from scipy.optimize import brentq
    slip = [brentq(lambda s, k=k: m.drawbar_at(22.0, s) - k * 22.0, -0.5, 1.0) for k in need]
    assert slip[0] < slip[1] < slip[2]
    if SOILS[soil].c_pa >= 500.0:
        # on a cohesive soil a heavier wheel on the same slope slips more: the cohesion's share
        # of the shear strength (c times the contact area) falls with load; on the nearly
        # cohesionless regolith the longer contact of a heavier wheel mobilises shear with less
        # slip, and the trend reverses (docs/rover.md)
        on_slope = [steady_state(m, w, 10.0)[0] for w in loads]
        assert on_slope[0] < on_slope[1] < on_slope[2]
    # a cohesionless soil cannot be climbed beyond its friction angle
    cohesionless = WheelSoilModel(dataclasses.replace(SOILS[soil], c_pa=0.0), R, B)
    assert max_gradeable_slope_deg(cohesionless, 22.0) < SOILS[soil].phi_deg


# --- acceptance 3: steady slip of the whole rover on inclines --------------------------------

def steady_slip(log) -> float:
    """1 - progress / encoder distance over the second half of the drive (start-up left out);
    progress is along the rover's forward axis at the half-way point (negative: sliding back)."""
    from roversim.rover.log import COLUMNS
    a = log.array()
    c = {n: COLUMNS.index(n) for n in ("x_m", "y_m", "z_m", "pitch_rad", "yaw_rad", "odom_distance_m")}
    d = a[:, c["odom_distance_m"]]
    half = int(np.searchsorted(d, 0.5 * d[-1]))
    pitch, yaw = a[half, c["pitch_rad"]], a[half, c["yaw_rad"]]
    fwd = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), -math.sin(pitch)])
    xyz = a[:, [c["x_m"], c["y_m"], c["z_m"]]]
    return 1.0 - float((xyz[-1] - xyz[half]) @ fwd) / (d[-1] - d[half])


def test_slip_on_inclines_matches_the_single_wheel_balance():
    soil = "lunar_regolith"
    measured, predicted = [], []
    for deg in (0.0, 5.0, 10.0, 15.0, 20.0):
        field = incline_field(deg)
        with build_world(field) as world:
            # 87 % slip at 20 deg: made good stays above the stuck limit (10 % of the wheel
            # travel) only once the start-up is over, so the window is longer than the drive
            r = soil_rover(world, field, 3.0, 4.0, rover_cfg=RoverConfig(stuck_window_s=60.0))
            log = drive_straight(world, r, 2.0, 0.2, settle_s=0.0)
            weight = r.mass_kg * MOON / 6.0
        assert log.completed, (deg, log.end_reason)
        m = WheelSoilModel(soil_preset(soil), R, B)
        measured.append(steady_slip(log))
        predicted.append(steady_state(m, weight, deg)[0])
    assert np.allclose(measured, predicted, atol=0.03), (measured, predicted)
    assert np.all(np.diff(measured) > 0.0)


def test_rover_cannot_climb_beyond_the_gradeable_slope():
    m = WheelSoilModel(soil_preset("lunar_regolith"), R, B)
    field = incline_field(0.0)
    with build_world(field) as world:
        weight = Rover(world, np.eye(4), slip_cfg=TM).mass_kg * MOON / 6.0
    limit = max_gradeable_slope_deg(m, weight)
    assert 10.0 < limit < SOILS["lunar_regolith"].phi_deg
    field = incline_field(limit + 3.0)
    with build_world(field) as world:
        r = soil_rover(world, field, 3.0, 4.0)
        x0 = r.true_pose()[0, 3]
        drive_straight(world, r, 2.0, 0.2, settle_s=0.0)
        climbed = r.true_pose()[0, 3] - x0
    # the wheels turn through 2 m and the rover makes no headway up the slope (it slides back)
    assert climbed < 0.1, climbed


# --- acceptance 4: a wheel on rock gets rigid contact, not soil -------------------------------

def test_wheel_half_on_a_rock_slab_rests_on_the_rock():
    field = incline_field(0.0)
    with build_world(field) as world:
        # a 4 cm slab under the front-left wheel's outer half (wheel at x = 5.5, y = 4.5)
        slab = world.add_box((0.3, 0.04, 0.02), (5.5, 4.5 + 0.04, 0.02))
        # the rocker-bogie keeps all six wheels down (a rigid chassis would rock onto three)
        r = soil_rover(world, field, 5.0, 4.0, rover_cfg=RoverConfig(suspension="rocker_bogie"))
        names = r.body.layout.names
        k = names.index("fl")
        link = r.body.layout.wheel_links[k]
        contacts = [c for c in p.getContactPoints(bodyA=r.body_id, bodyB=slab,
                                                  physicsClientId=world.client) if c[3] == link]
        normal = sum(c[9] for c in contacts)
        assert not r.soil.in_soil[k] and r.soil.in_soil.sum() == 5
        assert contacts and 0.5 * r.mass_kg * MOON / 6 < normal < 3.0 * r.mass_kg * MOON / 6
        # the slab carries that wheel: its hub stands at the slab's top plus the radius
        hub = r.body.wheel_states()[0][k]
        assert hub[2] == pytest.approx(0.04 + R, abs=2e-3)


# --- motors with limits ------------------------------------------------------------------------

@pytest.mark.parametrize("motor, stalls", [("dc25_gear100", True), ("dc25_gear400", False)])
def test_a_motor_too_weak_for_the_slope_stalls_and_the_rover_is_stuck(motor, stalls):
    """A 231 kg rover (payload 150 kg) on 5 deg of Toyoura sand at Earth gravity sinks about
    4.5 cm, and the single-wheel model says each wheel needs about 31 N m to climb: more than the
    100:1 drive has at the commanded speed (it stalls, the rover makes no headway and is stuck),
    less than the 400:1 drive has (it climbs)."""
    from roversim.terramechanics.motor import MOTORS
    speed = 0.1
    field = incline_field(5.0)
    with build_world(field, gravity_body="earth") as world:
        cfg = RoverConfig(payload_kg=150.0, motor=motor, stuck_window_s=5.0)
        r = soil_rover(world, field, 3.0, 4.0, slip=SlipConfig(model="terramechanics",
                                                                soil="toyoura_sand"), rover_cfg=cfg)
        m = WheelSoilModel(soil_preset("toyoura_sand"), R, B)
        s, z = steady_state(m, r.mass_kg * 9.81 / 6.0, 5.0)
        need = float(m.forces(z, s).torque_nm[0])
        x0 = r.true_pose()[0, 3]
        log = drive_straight(world, r, 1.5, speed, settle_s=0.0)
        climbed = r.true_pose()[0, 3] - x0
    available = float(MOTORS[motor].torque_limit(speed / (R * (1.0 - s))))
    assert (available < need) == stalls, (available, need)
    if stalls:
        assert log.end_reason == "stuck" and climbed < 0.3, (log.end_reason, climbed)
    else:
        assert log.completed and climbed > 0.5, (log.end_reason, climbed)
