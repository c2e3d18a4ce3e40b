"""The simulated side of the navigation environment: field, world, rover, camera, local map.

:class:`NavPhysics` owns everything that exists whatever the task: the rock field and its
PyBullet world (one per field, built on first use and kept), the rover (reset in place every
episode, with fresh random streams), the decimated depth camera, the rover's pose estimate
(:mod:`roversim.envs.localization`) and its elevation memory. The task
(:mod:`roversim.envs.task`) reads it and never the other way round, as in dm_control.

Contacts with rocks are read from the rover (``Rover.contacts``) after every control step
(``RockContact``): a *body strike* is any contact of a rock with a link that is not a wheel
(chassis, steering brackets, mast, camera bar); a *wheel strike* is a wheel touching a rock that stands
more than ``HIT_ROCK_HEIGHT_M`` (0.15 m, half the chassis clearance) above the ground. Rocks are merged
into tile bodies, so a contact is assigned to the rocks whose footprint (plus 5 cm) holds its
point. Wheels rolling over lower rocks are ordinary driving, not collisions.

Stuck: over the last ``rover.stuck_window_s`` (10 s) the drive encoders counted at least 5 cm but the wheel
centres really moved (path length, turns included) less than ``STUCK_PROGRESS_FRACTION`` of it,
i.e. a slip above 90 % by default. The rover's own hazard monitor compares straight-line
displacement and would call a turn on the spot "stuck"; its tip-over flag is used as it is.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from roversim.config import WorldConfig
from roversim.envs.config import (
    CAMERA_EVERY,
    CONTROL_HZ,
    HIT_ROCK_HEIGHT_M,
    MAP_REDUCER,
    PATCH_BEHIND_M,
    PATCH_HEIGHT_CLIP_M,
    PATCH_RESOLUTION_M,
    PHYSICS_HZ,
    SETTLE_S,
    NavConfig,
)
from roversim.envs.elevation import ElevationMemory, PatchSampler
from roversim.envs.localization import make_localizer
from roversim.geometry import rectangle_distance, rot_z, yaw_of
from roversim.rng import generator
from roversim.rover.hazards import STUCK_PROGRESS_FRACTION
from roversim.rover.start import exposed_height
from roversim.sensors import DepthCamera
from roversim.sim import Simulation, build_episode_simulation, start_episode
from roversim.terrain.field import generate_field
from roversim.world import Contact

STUCK_MIN_TRAVEL_M = 0.05
MAP_MARGIN_M = 20.0           # the memory grid reaches this far past the field (drift)
FOOTPRINT_SLACK_M = 0.05


@dataclass
class RockContact:
    """Rock contacts at the end of one control step."""

    body: bool = False     # a rock touches the chassis, a steering bracket, the mast...
    wheel: bool = False    # a wheel touches a rock higher than the obstacle height

    @property
    def any(self) -> bool:
        return self.body or self.wheel


def rock_contacts(contacts: list[Contact], rocks: set[int], wheels: set[int],
                  tall_xyr: np.ndarray) -> RockContact:
    """Classify the rover's contacts (``Rover.contacts()``) with the bodies ``rocks`` (see the
    module docstring); ``wheels`` are the wheel link indices, ``tall_xyr`` (K, 3) the centres
    and radii of the rocks higher than the obstacle height. Only touching contacts (separation
    at most 1 mm) count."""
    out = RockContact()
    wheel_pts = []
    for c in contacts:
        if c.other not in rocks or c.distance_m > 1e-3:
            continue
        if c.link in wheels:
            wheel_pts.append(c.point_other[:2])
        else:
            out.body = True
    if wheel_pts and len(tall_xyr):
        P = np.asarray(wheel_pts)
        d = np.hypot(P[:, 0, None] - tall_xyr[None, :, 0], P[:, 1, None] - tall_xyr[None, :, 1])
        out.wheel = bool(np.any(d <= tall_xyr[None, :, 2] + FOOTPRINT_SLACK_M))
    return out


class StuckMonitor:
    """Encoder travel against the true path of the wheel centres over a sliding window."""

    def __init__(self, wheel_xy: np.ndarray, window_s: float, fraction: float) -> None:
        self.wheel_xy = np.asarray(wheel_xy, float)[:, :2]
        self.window_s, self.fraction = float(window_s), float(fraction)
        self.reset(0.0, np.eye(4), 0.0)

    def _wheels(self, T: np.ndarray) -> np.ndarray:
        return self.wheel_xy @ T[:2, :2].T + T[:2, 3]

    def reset(self, t_s: float, T_true: np.ndarray, encoder_m: float) -> None:
        self._prev = self._wheels(T_true)
        self._moved = 0.0
        self._hist: deque[tuple[float, float, float]] = deque([(t_s, encoder_m, 0.0)])
        self.stuck = False

    def update(self, t_s: float, T_true: np.ndarray, encoder_m: float) -> bool:
        w = self._wheels(T_true)
        self._moved += float(np.mean(np.hypot(*(w - self._prev).T)))
        self._prev = w
        self._hist.append((t_s, encoder_m, self._moved))
        while len(self._hist) > 1 and t_s - self._hist[1][0] >= self.window_s - 1e-9:
            self._hist.popleft()
        t0, e0, m0 = self._hist[0]
        travel = encoder_m - e0
        self.stuck = (t_s - t0 >= self.window_s - 1e-9 and travel >= STUCK_MIN_TRAVEL_M
                      and self._moved - m0 < self.fraction * travel)
        return self.stuck


@dataclass
class LoadedField:
    """One field's simulation (world and rover) and camera, kept for the environment's
    lifetime."""

    seed: int
    sim: Simulation
    camera: DepthCamera
    rocks: set[int]
    wheels: set[int]
    tall_xyr: np.ndarray
    footprint: tuple[float, float]   # half length, half width of the rover (m)

    @property
    def field(self):  # noqa: ANN201
        return self.sim.field

    @property
    def world(self):  # noqa: ANN201
        return self.sim.world

    @property
    def rover(self):  # noqa: ANN201
        return self.sim.rover


def make_patch_sampler(cfg: NavConfig) -> PatchSampler:
    """The agent's patch of the elevation memory: ``patch_cells`` cells of 10 cm a side."""
    return PatchSampler(cfg.patch_cells, PATCH_RESOLUTION_M, PATCH_BEHIND_M, PATCH_HEIGHT_CLIP_M)


def footprint_clearance(T: np.ndarray, half_x: float, half_y: float,
                        rocks_xyr: np.ndarray) -> float:
    """Smallest gap (m) between the rover's footprint (a ``2 half_x`` x ``2 half_y`` rectangle
    at pose ``T``) and the footprint circles of ``rocks_xyr`` (negative: overlapping;
    infinite when there are no rocks)."""
    if not len(rocks_xyr):
        return math.inf
    dx, dy = rocks_xyr[:, 0] - T[0, 3], rocks_xyr[:, 1] - T[1, 3]
    c, s = T[0, 0], T[1, 0]
    n = math.hypot(c, s) or 1.0
    c, s = c / n, s / n
    gap = rectangle_distance(c * dx + s * dy, -s * dx + c * dy, half_x, half_y)
    return float(np.min(gap - rocks_xyr[:, 2]))


class NavPhysics:
    """Field, world, rover, camera, pose estimate and elevation memory of one environment.

    The environment's fields (``fields`` of them, seeds ``cfg.field_seeds()``) are built on
    first use and then kept: PyBullet does not free the memory of triangle-mesh shapes when a
    client disconnects (about 200 bytes per triangle, bullet3 issue 2898), so rebuilding worlds
    would grow the process by tens of MB per episode. The rover is reset in place at each
    episode (a new body would leak its collision shapes too); with sorted overlapping pairs
    (``World.sort_overlapping_pairs``) a reused world and rover step bit for bit like new ones.
    The world and rover come from :func:`roversim.sim.build_episode_simulation`, on the Moon
    with the environment's physics rate.
    """

    def __init__(self, cfg: NavConfig, localizer_factory=None) -> None:  # noqa: ANN001

        self.cfg = cfg
        if cfg.threads > 0:  # one environment per core: BLAS on as many threads as asked
            from threadpoolctl import threadpool_limits

            threadpool_limits(limits=cfg.threads)
        self._localizer_factory = localizer_factory or make_localizer
        self._pool: dict[int, LoadedField] = {}
        self.active: LoadedField | None = None
        self.localizer = None
        self.terrain_cfg = cfg.terrain_config()
        self.camera_cfg = cfg.camera_config()
        # the environment's world: the Moon at its physics rate (default tiling)
        self.world_cfg = WorldConfig(gravity_body="moon", timestep_s=1.0 / PHYSICS_HZ)
        ax, ay = cfg.field_area_m
        M = MAP_MARGIN_M
        self.memory = ElevationMemory((-M, ax + M, -M, ay + M), PATCH_RESOLUTION_M, MAP_REDUCER)
        self.sampler = make_patch_sampler(cfg)
        self.contact = RockContact()
        self.stuck_monitor: StuckMonitor | None = None
        self.t_s = 0.0
        self.steps = 0
        self.frames = 0
        self._camera_rng: np.random.Generator | None = None
        self._tick = 0
        self._pose_tick = -1
        self._pose = np.eye(4)

    # --- building ---------------------------------------------------------------------------

    @property
    def field(self):  # noqa: ANN201
        return self.active.field if self.active else None

    @property
    def world(self):  # noqa: ANN201
        return self.active.world if self.active else None

    @property
    def camera(self):  # noqa: ANN201
        return self.active.camera if self.active else None

    @property
    def rover(self):  # noqa: ANN201
        return self.active.rover if self.active else None

    @property
    def field_seed(self) -> int | None:
        return self.active.seed if self.active else None

    @property
    def worlds_built(self) -> int:
        return len(self._pool)

    def load_field(self, index: int) -> bool:
        """Make field ``index`` (of ``cfg.fields``) the active one, building it on first use.

        Returns True when a new world was built."""
        self._tick += 1
        if index in self._pool:
            self.active = self._pool[index]
            return False
        cfg = self.cfg
        seed = cfg.field_seeds()[index]
        field = generate_field(self.terrain_cfg, seed)
        side = cfg.field_side_m
        sim = build_episode_simulation(field, self.world_cfg, rover_cfg=cfg.rover,
                                       slip_cfg=cfg.slip, odom_cfg=cfg.odometry,
                                       control_rate_hz=CONTROL_HZ, x=0.5 * side,
                                       y=0.5 * side, yaw=0.0, spawn_height_m=0.45)
        try:
            camera = DepthCamera.from_config(self.camera_cfg, sim.world, backend="embree",
                                             threads=cfg.threads)
            tall = exposed_height(field) > HIT_ROCK_HEIGHT_M if len(field) else \
                np.zeros(0, bool)
            tall_xyr = np.column_stack([field.x[tall], field.y[tall], 0.5 * field.diameter[tall]])
        except BaseException:
            sim.close()
            raise
        L = sim.rover.body.layout
        footprint = (float(np.max(np.abs(L.wheel_xyz[:, 0]))) + L.wheel_radius,
                     float(np.max(np.abs(L.wheel_xyz[:, 1]))) + 0.5 * L.wheel_width)
        self._pool[index] = LoadedField(seed, sim, camera, set(sim.world.rock_bodies),
                                        set(L.wheel_links), tall_xyr, footprint)
        self.active = self._pool[index]
        return True

    def spawn(self, x: float, y: float, yaw: float, episode_seed: int) -> None:
        """Put the active field's rover at (x, y, yaw), at rest, with fresh slip and gyro
        streams; settle it; odometry and the estimate start at its pose; clear the map."""
        cfg = self.cfg
        rover = self.rover
        start_episode(self.active.sim, x, y, yaw, episode_seed, SETTLE_S)
        L = rover.body.layout
        self._tick += 1
        self.t_s = 0.0
        self.steps = 0
        self.frames = 0
        self._camera_rng = generator(episode_seed, "camera")
        self.localizer = self._localizer_factory(cfg, self, episode_seed)
        self.localizer.reset(rover.true_pose())
        self.stuck_monitor = StuckMonitor(L.wheel_xyz, cfg.rover.stuck_window_s,
                                          STUCK_PROGRESS_FRACTION)
        self.stuck_monitor.reset(0.0, rover.true_pose(), rover.wheel_travel_m)
        self.contact = RockContact()
        self.memory.clear()

    # --- the loop ----------------------------------------------------------------------------

    def step(self, v_mps: float, yaw_rate_rps: float) -> None:
        """One control step with the commanded twist; then contacts, stuck, estimate, camera."""
        r = self.rover
        r.command(v_mps, yaw_rate_rps)
        r.step()
        self._tick += 1
        self.t_s += r.dt
        self.steps += 1
        a = self.active
        self.contact = rock_contacts(r.contacts(), a.rocks, a.wheels, a.tall_xyr)
        self.stuck_monitor.update(self.t_s, self.true_pose(), r.wheel_travel_m)
        self.localizer.step(self)
        if self.steps % CAMERA_EVERY == 0:
            self.look()

    def look(self, pan_rad: float = 0.0) -> int:
        """One depth frame into the elevation memory (pan: mast head turned from the heading)."""
        T_true, T_est = self.true_pose(), self.estimated_pose()
        if pan_rad:
            # a pan-tilt head turned by pan: render from the base frame turned about the
            # vertical axis through the mast head, then bring the points back to the base frame
            P = self._pan(pan_rad)
            frame = self.camera.render(T_true @ P, self._camera_rng, T_est @ P)
            pts = frame.points_base() @ P[:3, :3].T + P[:3, 3]
        else:
            frame = self.camera.render(T_true, self._camera_rng, T_est)
            pts = frame.points_base()
        world_pts = pts @ T_est[:3, :3].T + T_est[:3, 3]
        self.frames += 1
        self.localizer.on_frame(self, pts, T_true, T_est)
        return self.memory.insert(world_pts)

    def _pan(self, pan_rad: float) -> np.ndarray:
        """Base-frame rotation by ``pan_rad`` about the vertical axis through the mast head."""
        m = np.array([self.camera_cfg.mast_x_m, 0.0, self.camera_cfg.mast_height_m])
        P = np.eye(4)
        P[:3, :3] = rot_z(pan_rad)
        P[:3, 3] = m - P[:3, :3] @ m
        return P

    def panorama(self) -> None:
        """Turn the mast head around once (``panorama_views`` frames) before the first step."""
        n = self.cfg.panorama_views
        for k in range(n):
            self.look(2.0 * math.pi * k / n)
        self.localizer.on_start(self)

    # --- readings ------------------------------------------------------------------------------

    def true_pose(self) -> np.ndarray:
        """The rover's true pose, read from PyBullet once per step (a copy)."""
        if self._pose_tick != self._tick:
            self._pose = self.rover.true_pose()
            self._pose_tick = self._tick
        return self._pose.copy()

    def odom_pose(self) -> np.ndarray:
        return self.rover.odom_pose()

    def estimated_pose(self) -> np.ndarray:
        """The pose the rover believes (what the observation and the local map use)."""
        return self.localizer.pose(self)

    def patch(self) -> np.ndarray:
        """The elevation patch around the believed pose (fresh (2, n, n) float32 array)."""
        T = self.estimated_pose()
        plane = T[2, 3] - self.rover.rest_height_m
        return self.sampler.patch(self.memory, T[0, 3], T[1, 3], yaw_of(T), plane)

    def footprint_half_m(self) -> tuple[float, float]:
        """Half length and half width (m) of the rover's footprint: the rectangle over the
        wheels' outer edges, centred on the base frame (read once, when the field is built)."""
        return self.active.footprint

    def clearance_m(self) -> float:
        """Gap between the rover's true footprint (wheel outer edges) and the nearest rock
        taller than ``HIT_ROCK_HEIGHT_M`` (negative when they overlap)."""
        return footprint_clearance(self.true_pose(), *self.footprint_half_m(),
                                   self.active.tall_xyr)

    @property
    def tipped(self) -> bool:
        return self.rover.tipped

    @property
    def stuck(self) -> bool:
        return self.stuck_monitor.stuck

    def in_field(self, margin_m: float = 0.0) -> bool:
        x, y = self.true_pose()[:2, 3]
        ax, ay = self.cfg.field_area_m
        return margin_m <= x <= ax - margin_m and margin_m <= y <= ay - margin_m

    # --- teardown --------------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect every PyBullet client this environment opened (idempotent)."""
        for lf in self._pool.values():
            lf.world.close()
        self._pool.clear()
        self.active = None
        self.localizer = None
