"""A 20 m straight drive on the default Surveyor VII field (100 m x 100 m, ~10,500 rocks),
default scenario (Moon, 1/120 s physics step, 10 Hz control, 0.1 m/s, constant slip 0.1).

Metrics (world building excluded from the real-time factors and reported on its own):
- ``realtime_factor``: simulated seconds per wall-clock second of the drive;
- ``realtime_factor_cpu``: the same per CPU second of this process (less sensitive to other
  load on the machine);
- ``realtime_factor_terramechanics``: the same drive, same run, with ``slip.model:
  terramechanics`` (lunar regolith: the wheels sink and get soil forces every physics step)
  instead of the prescribed constant slip;
- ``realtime_factor_terramechanics_numpy``: the same terramechanics drive with the soil step in
  NumPy throughout (``SoilContact(compiled=False)``, the formulation the compiled step is tested
  against), and ``terramechanics_speedup_vs_numpy`` the ratio of the two real-time factors
  (whole drives; the compiled kernels are loaded or compiled before either is timed);
- ``bare_step_realtime_factor``: the floor: the drive's own ``p.stepSimulation`` calls alone
  (each timed in the same drive: the same world, rover and contacts, step by step),
  simulated / wall seconds;
- ``fraction_of_bare_step`` = ``realtime_factor / bare_step_realtime_factor``, the share of
  the drive's wall time spent in PyBullet's step (target: at least 0.8, i.e. the controller,
  odometry, slip and hazard checks around the physics cost under a quarter of it);
- ``fraction_of_bare_step_terramechanics``: the same for the terramechanics drive (a second
  run of it, its own ``stepSimulation`` calls timed): what the soil step and the rest cost
  beside PyBullet's step, whose own speed on the machine bounds the drive's;
- ``bare_loop_realtime_factor``: for reference, a separate loop of nothing but
  ``p.stepSimulation`` from the same start (wheels driven at the drive's speed, no
  controller), as many steps as the drive took: its contacts differ from the drive's, and so
  does its speed by some per cent either way;
- ``world_build_s``: drawing the field, making the meshes and building the PyBullet world;
- ``speedup_vs_pybullet_defaults``: the same drive, same run, with PyBullet's own solver
  settings (50 iterations, friction cone) instead of the rover's (20, two-direction friction):
  their drive time / ours;
- ``speedup_vs_dt_1_240``: the same drive, same run, with half the physics step
  (``world.timestep_s = 1/240``): its drive time / ours.
"""

from __future__ import annotations

import time
from unittest import mock

import numpy as np

from roversim.config import load_scenario
from roversim.rover import drive_straight
from roversim.rover.soil_compiled import y_axes
from roversim.rover.soil_contact import SoilContact
from roversim.sim import build_field, build_simulation
from roversim.terramechanics import WheelSoilModel, soil_preset

DISTANCE_M = 20.0


def _drive(scen, field, meshes, physics: list[float] | None = None
           ) -> tuple[float, float, float, float]:
    """(simulated s, wall s, CPU s, world build s) of the drive; with ``physics`` (a list)
    every ``stepSimulation`` call is timed and the sum appended to it."""
    with build_simulation(scen, field=field, meshes=meshes, distance_m=DISTANCE_M) as s:
        step, spent = s.world.step, [0.0]
        if physics is not None:
            def timed(n: int = 1) -> None:
                for _ in range(n):
                    t0 = time.perf_counter()
                    step()  # World.step: one p.stepSimulation
                    spent[0] += time.perf_counter() - t0
            s.world.step = timed
        try:
            c0, w0 = time.process_time(), time.perf_counter()
            log = drive_straight(s.world, s.rover, DISTANCE_M, scen.drive.speed_mps,
                                 heading_hold=scen.drive.heading_hold, settle_s=scen.drive.settle_s)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        finally:
            s.world.step = step
        if not log.completed:
            raise RuntimeError(f"bench drive ended early: {log.end_reason}")
        if physics is not None:
            physics.append(spent[0])
        return log.duration_s, wall, cpu, s.timings_s["world"]


def _warm_soil_step(field) -> None:
    """Two soil steps on resting wheels, so that Numba's compile (or cache load) of the
    compiled step is not timed in the drive."""
    model = WheelSoilModel(soil_preset("lunar_regolith"), 0.2, 0.16)
    contact = SoilContact(model, field.ground, 20.0, 4.0, 1.0 / 120.0)
    hubs = np.column_stack([np.full(6, 50.0), np.full(6, 50.0), np.full(6, 0.19)])
    level = np.tile([0.0, 0.0, 0.0, 1.0], (6, 1))   # unit quaternions: the axles along y
    links, still = np.column_stack([hubs, level, np.zeros((6, 6))]), np.zeros((6, 3))
    for _ in range(2):
        contact.wrenches_of_links(links)   # the rover's entry, each physics step
        contact.wrenches(hubs, y_axes(links), still, still)


def _bare_steps(scen, field, meshes, n: int) -> float:
    """Wall seconds of ``n`` bare physics steps (``World.step``: ``p.stepSimulation`` in a
    loop) with the rover driving."""
    with build_simulation(scen, field=field, meshes=meshes, distance_m=DISTANCE_M) as s:
        s.rover.command(scen.drive.speed_mps, 0.0)
        for _ in range(20):  # the motors ramp to speed and hold it
            s.rover.step()
        w0 = time.perf_counter()
        s.world.step(n)
        return time.perf_counter() - w0


def run() -> dict[str, float]:
    scen = load_scenario()
    t0 = time.perf_counter()
    field, meshes = build_field(scen)
    t_field = time.perf_counter() - t0
    sim, wall, cpu, t_world = _drive(scen, field, meshes)
    physics: list[float] = []
    sim_p, wall_p, _, _ = _drive(scen, field, meshes, physics)
    # PyBullet's own defaults (50 iterations, friction cone) against roversim's constants
    with mock.patch.multiple("roversim.rover.rover", PHYSICS_SOLVER_ITERATIONS=50,
                             PHYSICS_CONE_FRICTION=True):
        _, wall_base, _, _ = _drive(scen, field, meshes)
    soil = scen.model_copy(deep=True)
    soil.slip.model = "terramechanics"
    _warm_soil_step(field)
    sim_t, wall_t, _, _ = _drive(soil, field, meshes)
    physics_t: list[float] = []
    _, wall_tp, _, _ = _drive(soil, field, meshes, physics_t)
    with mock.patch.object(SoilContact.__init__, "__kwdefaults__", {"compiled": False}):
        sim_n, wall_n, _, _ = _drive(soil, field, meshes)
    steps = int(round(sim / scen.world.timestep_s))
    sim_bare = steps * scen.world.timestep_s
    bare_loop = sim_bare / _bare_steps(scen, field, meshes, steps)
    fine = scen.model_copy(deep=True)
    fine.world.timestep_s = 1.0 / 240.0
    _, wall_f, _, _ = _drive(fine, field, meshes)
    return {
        "realtime_factor": sim / wall,
        "realtime_factor_cpu": sim / cpu,
        "realtime_factor_terramechanics": sim_t / wall_t,
        "realtime_factor_terramechanics_numpy": sim_n / wall_n,
        "terramechanics_speedup_vs_numpy": (sim_t / wall_t) / (sim_n / wall_n),
        "bare_step_realtime_factor": sim_p / physics[0],
        "fraction_of_bare_step": physics[0] / wall_p,
        "fraction_of_bare_step_terramechanics": physics_t[0] / wall_tp,
        "bare_loop_realtime_factor": bare_loop,
        "world_build_s": t_field + t_world,
        "speedup_vs_pybullet_defaults": wall_base / wall,
        "speedup_vs_dt_1_240": wall_f / wall,
    }
