"""Build the simulation: field, PyBullet world and rover, from a scenario, in one place.

Every caller that needs a simulated rover goes through here: ``roversim run`` / ``drive`` and
the traversal trials (:mod:`roversim.experiments.traversal`), the Gymnasium physics
(:mod:`roversim.envs.physics`), ``roversim terrain`` and the benchmarks. So gravity, time step,
tiling, solver settings and the order of the PyBullet calls (which the physics' bit-for-bit
reproducibility depends on) are decided once:

1. the field is drawn from ``generator(seed, ...)`` (:func:`roversim.terrain.field.generate_field`)
   and its rock meshes made (unless given);
2. the start is chosen on the field (:func:`roversim.rover.start.choose_start`);
3. the world is built from the scenario's ``world`` section (:func:`build_world_for`);
4. the rover is loaded just above the start, reset onto its wheels, settled, and its odometry
   restarted at the settled pose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any

import numpy as np

from roversim.config import Scenario, WorldConfig
from roversim.errors import ConfigError
from roversim.rng import generator
from roversim.rover.drive import (
    HEADING_GAIN_PER_S,
    TIMEOUT_FACTOR,
    OnStation,
    drive_straight,
    scenario_stations,
)
from roversim.rover.log import DriveLog
from roversim.rover.rover import Rover, resolve_urdf
from roversim.rover.start import CORRIDOR_MAX_ROCK_HEIGHT_M, START_MARGIN_M, choose_start, spawn_pose
from roversim.terrain.field import RockField, generate_field
from roversim.world import World, build_world

SPAWN_HEIGHT_M = 0.4        # base frame above the ground when the rover is first loaded
MIN_SETTLE_S = 1.0          # a drive's rover settles at least this long before it starts


@dataclass
class Simulation:
    """A field, its world and a rover standing in it, ready to drive (close it when done)."""

    field: RockField
    world: World
    rover: Rover
    start_pose: np.ndarray                 # the settled true pose the rover starts from
    meshes: list | None = None             # the rocks' (V, F) meshes the world was built from
    scenario: Scenario | None = None
    timings_s: dict[str, float] = dc_field(default_factory=dict)

    def close(self) -> None:
        """Disconnect the world's PyBullet client (idempotent)."""
        self.world.close()

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def build_world_for(field: RockField, world_cfg: WorldConfig, *, meshes: list | None = None,
                    keep_scene: bool = True, reusable: bool = False,
                    per_rock: bool = False) -> World:
    """The world of ``field`` with the gravity, time step and tiling of ``world_cfg``.

    ``reusable``: sort the broadphase's overlapping pairs (:meth:`World.sort_overlapping_pairs`),
    for a world that hosts many episodes and must step each like a fresh one. ``per_rock``: one
    body per rock instead of merged tiles (the benchmark's naive baseline)."""
    world = build_world(field, gravity_body=world_cfg.gravity_body, timestep_s=world_cfg.timestep_s,
                        meshes=meshes, keep_scene=keep_scene,
                        per_rock=per_rock)
    if reusable:
        world.sort_overlapping_pairs()
    return world


def build_field(scen: Scenario, field: RockField | None = None,
                meshes: list | None = None) -> tuple[RockField, list]:
    """The scenario's field (drawn from its seed unless given) and its rock meshes."""
    field = generate_field(scen.terrain, scen.seed) if field is None else field
    return field, (field.rock_meshes() if meshes is None else meshes)


def place_rover(rover: Rover, field: RockField, x: float, y: float, yaw: float,
                settle_s: float) -> np.ndarray:
    """Put ``rover`` on its wheels at (x, y, yaw) of ``field``, settle it braked and restart
    its odometry there; returns the settled true pose."""
    L = rover.body.layout
    rover.reset(spawn_pose(field, x, y, yaw, rover.rest_height_m, L.wheel_xyz[:, :2]))
    rover.settle(settle_s)
    rover.reset_odometry()
    return rover.true_pose()


def plan_start(scen: Scenario, field: RockField | None = None,
               distance_m: float | None = None) -> tuple[float, float, float]:
    """(x, y, heading) of the drive's start on ``field`` (default: the scenario's, drawn from
    its seed), as :func:`build_simulation` chooses it; without meshes or a world, so a sweep
    can check that its drives can start before it runs any (a ConfigError if not)."""
    dc = scen.drive
    field = generate_field(scen.terrain, scen.seed) if field is None else field
    d = dc.distance_m if distance_m is None else float(distance_m)
    yaw = None if dc.start_yaw_deg is None else math.radians(dc.start_yaw_deg)
    return choose_start(field, d, generator(scen.seed, "start_pose"), margin_m=START_MARGIN_M,
                        max_rock_height_m=CORRIDOR_MAX_ROCK_HEIGHT_M, xy=dc.start_xy_m, yaw=yaw)


def build_simulation(scen: Scenario, *, field: RockField | None = None, meshes: list | None = None,
                     distance_m: float | None = None,
                     track_penetration: bool = False) -> Simulation:
    """Field, world and rover of ``scen``, the rover settled at the drive's start.

    The start is drawn from ``generator(seed, "start_pose")`` (``roversim.rover.start``) for a
    drive of ``distance_m`` (default ``drive.distance_m``) unless ``drive.start_xy_m`` /
    ``drive.start_yaw_deg`` fix it. Bad drive settings fail before anything is built."""
    dc = scen.drive
    if dc.speed_mps > scen.rover.max_speed_mps:
        raise ConfigError("drive speed above the rover's limit", key="drive.speed_mps",
                          value=dc.speed_mps,
                          allowed=f"<= rover.max_speed_mps = {scen.rover.max_speed_mps:g}")
    resolve_urdf(scen.rover.urdf, scen)  # fail early, before building the world
    d = dc.distance_m if distance_m is None else float(distance_m)
    t0 = time.perf_counter()
    field, meshes = build_field(scen, field, meshes)
    t1 = time.perf_counter()
    x, y, h = plan_start(scen, field, d)
    world = build_world_for(field, scen.world, meshes=meshes)
    try:
        t2 = time.perf_counter()
        rover = Rover.from_scenario(world, scen, spawn_pose(field, x, y, h, SPAWN_HEIGHT_M),
                                    track_penetration=track_penetration)
        start = place_rover(rover, field, x, y, h, max(dc.settle_s, MIN_SETTLE_S))
        t3 = time.perf_counter()
    except BaseException:
        world.close()
        raise
    return Simulation(field, world, rover, start, meshes, scen,
                      {"field": t1 - t0, "world": t2 - t1, "spawn": t3 - t2})


def build_episode_simulation(field: RockField, world_cfg: WorldConfig, *, rover_cfg: Any,
                             slip_cfg: Any, odom_cfg: Any, control_rate_hz: float,
                             x: float, y: float, yaw: float = 0.0,
                             spawn_height_m: float = 0.45) -> Simulation:
    """A reusable world of ``field`` with a rover loaded at (x, y, yaw), for environments that
    run many episodes in one world: the overlapping pairs are sorted, and each episode puts the
    rover back with :meth:`Rover.reset_episode` (see :func:`start_episode`). The rover is not
    settled here; its start pose is the loaded one."""
    world = build_world_for(field, world_cfg, reusable=True)
    try:
        rover = Rover(world, spawn_pose(field, x, y, yaw, spawn_height_m), rover_cfg=rover_cfg,
                      slip_cfg=slip_cfg, odom_cfg=odom_cfg, control_rate_hz=control_rate_hz)
    except BaseException:
        world.close()
        raise
    return Simulation(field, world, rover, rover.true_pose())


def start_episode(sim: Simulation, x: float, y: float, yaw: float, seed: int,
                  settle_s: float) -> np.ndarray:
    """Start an episode of ``sim``'s rover at (x, y, yaw): slip and gyro streams of ``seed``
    (``generator(seed, "slip")``, ``generator(seed, "gyro")``), settled ``settle_s`` seconds;
    returns (and records as ``sim.start_pose``) the settled pose."""
    rover = sim.rover
    L = rover.body.layout
    rover.reset_episode(spawn_pose(sim.field, x, y, yaw, rover.rest_height_m, L.wheel_xyz[:, :2]),
                        generator(seed, "slip"), generator(seed, "gyro"))
    rover.settle(settle_s)
    rover.reset_odometry()
    sim.start_pose = rover.true_pose()
    return sim.start_pose


@dataclass
class DriveResult:
    """What :func:`run_drive` returns (the world is closed)."""

    log: DriveLog
    start_pose: np.ndarray
    field: RockField
    meshes: list | None
    scene: tuple | None
    timings_s: dict


def run_drive(scen: Scenario, *, distance_m: float | None = None,
              stations_m: list[float] | None = None, on_station: OnStation | None = None,
              field: RockField | None = None, meshes: list | None = None,
              track_penetration: bool = False) -> DriveResult:
    """Build the scenario's simulation, drive straight from its start, close the world.

    ``distance_m`` / ``stations_m`` default to the scenario's ``drive`` section."""
    dc = scen.drive
    d = dc.distance_m if distance_m is None else float(distance_m)
    stations = scenario_stations(scen, d) if stations_m is None else stations_m
    with build_simulation(scen, field=field, meshes=meshes, distance_m=d,
                          track_penetration=track_penetration) as s:
        t0 = time.perf_counter()
        log = drive_straight(s.world, s.rover, d, dc.speed_mps, stations_m=stations,
                             on_station=on_station, heading_hold=dc.heading_hold,
                             heading_gain_per_s=HEADING_GAIN_PER_S, settle_s=dc.settle_s,
                             timeout_factor=TIMEOUT_FACTOR)
        s.timings_s["drive"] = time.perf_counter() - t0
        scene = s.world.scene
    return DriveResult(log, s.start_pose, s.field, s.meshes, scene, s.timings_s)


__all__ = ["DriveResult", "Simulation", "build_episode_simulation", "build_field",
           "build_simulation", "build_world_for", "place_rover", "run_drive", "start_episode"]
