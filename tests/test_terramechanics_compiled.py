"""The compiled wheel-soil step against its NumPy formulation (a second backend of the same
formulas): the model's integrals on random wheel states for every soil preset, and a rover's
soil contact over a sequence of steps on rolling ground with brake, release and wheels leaving
the soil. Only the order of the quadrature sums differs, so they agree to 1e-12 relative.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from roversim.rover import soil_contact
from roversim.rover.soil_compiled import forces_many, pack, y_axes
from roversim.rover.soil_contact import SoilContact
from roversim.terrain.ground import Ground
from roversim.terramechanics import SOILS, Soil, WheelSoilModel

R, B = 0.2, 0.16
FIELDS = ("load_n", "drawbar_n", "torque_nm", "lateral_n", "compaction_n", "theta_f")
SOIL_CASES = [*SOILS, "rebound_and_n1"]


def _soil(name: str) -> Soil:
    if name == "rebound_and_n1":   # the two branches no preset takes: rear contact, n(s)
        return Soil(n=0.8, rebound=0.3, n1=0.4, k_x1=0.02, k_y1=0.01)
    return SOILS[name]


def _close(a: np.ndarray, b: np.ndarray, rel: float = 1e-12) -> bool:
    return bool(np.all(np.abs(a - b) <= rel * (np.abs(b).max() + 1e-30)))


def _count_calls(monkeypatch: pytest.MonkeyPatch, kernel: str) -> list[int]:
    """A counter of the calls ``SoilContact`` makes to its compiled ``kernel`` (a spy)."""
    calls, inner = [0], getattr(soil_contact, kernel)

    def counted(*args: object) -> bool:
        calls[0] += 1
        return inner(*args)

    monkeypatch.setattr(soil_contact, kernel, counted)
    return calls


@pytest.mark.parametrize("name", SOIL_CASES)
def test_compiled_forces_equal_the_numpy_model(name):
    m = WheelSoilModel(_soil(name), R, B, grouser_height_m=0.01)
    rng = np.random.default_rng(5)
    k = 400
    z = rng.uniform(-0.01, 0.08, k)           # some wheels out of the soil
    s = rng.uniform(-1.0, 1.0, k)
    lateral = rng.uniform(-1.5, 1.5, k)
    beta = np.arctan(lateral)
    rolling = np.where(rng.random(k) < 0.2, 0.0, rng.uniform(0.0, 1.0, k))
    ref = m.forces(z, s, beta, rolling, lateral)
    got = forces_many(z, s, beta, rolling, lateral, *pack(m))
    for i, name_ in enumerate(FIELDS):
        assert _close(got[:, i], getattr(ref, name_)), name_
    assert np.all(got[z <= 0.0, :5] == 0.0)
    assert np.abs(ref.drawbar_n).max() > 1.0 and np.abs(ref.lateral_n).max() > 1.0


def _wheels(t: int, rng: np.random.Generator, ground: Ground) -> tuple[np.ndarray, ...]:
    """Six wheel states at step t: hubs near the rolling ground (three beyond its grid's edges),
    axles turned a little, hub speeds that start from rest, reverse from step 45 on, and a
    wheel that does not spin every seventh step (its direction then comes from the hub) and one
    at rest every eleventh."""
    centres = np.column_stack([np.linspace(1.0, 3.0, 6) + 0.002 * t,
                               np.array([1.0, 1.6, 1.0, 1.6, 6.3, -0.2]), np.full(6, 0.0)])
    centres[5, 0] = 6.2 + 0.002 * t
    centres[:, 2] = ground.height_at(centres[:, 0], centres[:, 1]) + rng.uniform(0.16, 0.21, 6)
    centres[0:2, 2] -= 0.03   # in the soil: the wheels that stop
    yaw = rng.uniform(-0.1, 0.1, 6)
    axles = np.column_stack([-np.sin(yaw), np.cos(yaw), rng.uniform(-0.05, 0.05, 6)])
    axles /= np.linalg.norm(axles, axis=1, keepdims=True)
    speed = min(t, 10) * 0.01 * (-1.0 if t >= 45 else 1.0)
    v = np.column_stack([speed + rng.normal(0.0, 0.01, 6), rng.normal(0.0, 0.01, 6),
                         rng.normal(0.0, 0.01, 6)])
    spin = (speed / R) * rng.uniform(0.8, 1.4, 6)
    if t % 7 == 0:
        spin[0] = 0.0
    if t % 11 == 0:          # a wheel at rest: neither hub nor rim moving
        spin[1] = 0.0
        v[1] = 0.0
    w = axles * spin[:, None]
    return centres, axles, v, w


def test_compiled_soil_step_equals_the_numpy_step(monkeypatch):
    """Both steps from the same states over 60 steps (first contact, rolling, braking for
    five steps, the release, rolling again, reversing), their own states carried: the same
    wrenches, slip, sinkage and mean slip; the compiled step is the one that ran on the
    rolling steps."""
    calls = _count_calls(monkeypatch, "rolling_wrenches")
    x = np.arange(0.0, 6.01, 0.25)
    heights = 0.05 * np.sin(x)[None, :] + 0.02 * np.cos(2.0 * x)[:, None]
    ground = Ground(resolution=0.25, heights=heights, extent=(0.0, 6.0, 0.0, 6.0))
    model = WheelSoilModel(SOILS["toyoura_sand"], R, B)
    fast, ref = (SoilContact(model, ground, 40.0, 4.0, 1.0 / 120.0, compiled=c)
                 for c in (True, False))
    rng = np.random.default_rng(11)
    out_of_soil, reversed_ = 0, 0
    for t in range(60):
        held = 30 <= t < 35
        state = _wheels(t, rng, ground)
        before = calls[0]
        got, want = fast.wrenches(*state, held=held), ref.wrenches(*state, held=held)
        assert calls[0] == before + (0 < t and not 30 <= t <= 35)   # 35: the release, NumPy
        reversed_ += int((got[2][:, 1] * state[1][:, 1] > 0.0).sum()) if t > 46 else 0
        for a, b in zip(got, want):
            assert _close(a, b), t
        assert _close(np.nan_to_num(fast.slip), np.nan_to_num(ref.slip)), t
        assert np.array_equal(fast.in_soil, ref.in_soil)
        assert _close(fast.sinkage, ref.sinkage)
        out_of_soil += int((~ref.in_soil).sum())
        if t == 40:
            assert fast.take_mean_slip() == pytest.approx(ref.take_mean_slip(), rel=1e-12)
    assert calls[0] == 53
    assert reversed_ > 0   # reversing wheels: the soil's torque about the axle changed sign
    assert 0 < out_of_soil < 300   # wheels in and out of the soil


def test_compiled_step_on_level_ground_equals_the_numpy_step():
    """The plane z = 0 (no height grid): the same wrenches from both steps."""
    model = WheelSoilModel(SOILS["lunar_regolith"], R, B)
    fast, ref = (SoilContact(model, Ground(), 22.0, 4.0, 1.0 / 120.0, compiled=c)
                 for c in (True, False))
    rng = np.random.default_rng(3)
    for t in range(20):
        c, a, v, w = _wheels(t, rng, Ground())
        c[:, 2] = rng.uniform(0.17, 0.205, 6)
        for g, r in zip(fast.wrenches(c, a, v, w), ref.wrenches(c, a, v, w)):
            assert _close(g, r), t


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("bad", ["centre", "velocity", "spin"])
def test_a_non_finite_wheel_takes_the_numpy_step_with_the_states_untouched(bad):
    """A wheel state that is not finite (a simulation that blew up): the compiled kernel
    refuses it before changing any state, and the step is the NumPy one: NaN for NaN, or,
    for a NaN hub, the ground look-up's error; then the next step agrees again."""
    x = np.arange(0.0, 6.01, 0.25)
    ground = Ground(resolution=0.25, heights=0.03 * np.sin(x)[None, :] + 0.0 * x[:, None],
                    extent=(0.0, 6.0, 0.0, 6.0))
    model = WheelSoilModel(SOILS["lunar_regolith"], R, B)
    fast, ref = (SoilContact(model, ground, 22.0, 4.0, 1.0 / 120.0, compiled=c)
                 for c in (True, False))
    rng = np.random.default_rng(8)
    for t in range(3):
        state = _wheels(t + 5, rng, ground)
        fast.wrenches(*state), ref.wrenches(*state)
    before = [a.copy() for a in (fast._s, fast._lat, fast._rolling, fast._normal)]
    c, a, v, w = (q.copy() for q in _wheels(9, rng, ground))
    {"centre": c, "velocity": v, "spin": w}[bad][2, 0] = np.nan
    normals = fast._normal
    out = fast._rolling_compiled(soil_contact.rolling_wrenches, c, a, v, w)
    assert out is None and fast._normal is normals
    for x_before, x_now in zip(before, (fast._s, fast._lat, fast._rolling, fast._normal)):
        assert np.array_equal(x_before, x_now)
    if bad == "centre":   # the NumPy step cannot look the ground up at a NaN hub: it says so
        for contact in (fast, ref):
            with pytest.raises(IndexError):
                contact.wrenches(c, a, v, w)
        return
    got, want = fast.wrenches(c, a, v, w), ref.wrenches(c, a, v, w)
    for g, r in zip(got, want):
        assert np.array_equal(np.isnan(g), np.isnan(r))
        assert _close(np.nan_to_num(g), np.nan_to_num(r))
    assert np.isnan(got[0][2]).any()   # the force on the wheel with the NaN
    state = _wheels(10, rng, ground)
    for g, r in zip(fast.wrenches(*state), ref.wrenches(*state)):
        assert np.array_equal(np.isnan(g), np.isnan(r))


def test_wheel_axles_are_the_quaternions_rotated_y_axis():
    """The axles the soil step gets from the wheels' link states: the second column of each
    unit quaternion's rotation matrix, as scipy builds it."""
    q = np.random.default_rng(4).normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows = np.zeros((50, 13))
    rows[:, 3:7] = q   # link state rows: position, quaternion (x, y, z, w), velocities
    np.testing.assert_allclose(y_axes(rows), Rotation.from_quat(q).as_matrix()[:, :, 1],
                               rtol=0, atol=1e-14)


def test_the_link_state_entry_is_the_same_step(monkeypatch):
    """``wrenches_of_links`` (the rover's one call a physics step: link-state rows, the axles
    from the quaternions inside the kernel) gives exactly what ``wrenches`` gives on the same
    wheels, and the NumPy step within 1e-12, over a rolling sequence."""
    calls = _count_calls(monkeypatch, "rolling_wrenches_of_links")
    x = np.arange(0.0, 6.01, 0.25)
    ground = Ground(resolution=0.25, heights=0.05 * np.sin(x)[None, :] + 0.02 * np.cos(x)[:, None],
                    extent=(0.0, 6.0, 0.0, 6.0))
    model = WheelSoilModel(SOILS["lunar_regolith"], R, B)
    links_fast, split_fast, links_ref = (
        SoilContact(model, ground, 22.0, 4.0, 1.0 / 120.0, compiled=c) for c in (True, True, False))
    rng = np.random.default_rng(21)
    for t in range(25):
        c, _, v, w = _wheels(t, rng, ground)
        yaw = rng.uniform(-0.2, 0.2, 6)
        q = Rotation.from_euler("xz", np.column_stack([rng.uniform(-0.05, 0.05, 6), yaw])).as_quat()
        rows = np.column_stack([c, q, v, w])
        axles = y_axes(rows)
        a = links_fast.wrenches_of_links(rows)
        b = split_fast.wrenches(c, axles, v, w)
        r = links_ref.wrenches_of_links(rows)
        for x_a, x_b, x_r in zip(a, b, r):
            assert np.array_equal(x_a, x_b), t
            assert _close(x_a, x_r), t
        assert np.array_equal(links_fast.sinkage, split_fast.sinkage)
    assert calls[0] == 24   # every step but the first, which starts the states
