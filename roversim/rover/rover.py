"""The ``Rover``: a rover body in a ``World`` with its controller, slip model and odometry.

Use::
    rover = Rover(world, start_pose)            # or Rover.from_scenario(world, scen, start_pose)
    rover.command(0.1, 0.0)                     # speed (m/s), yaw rate (rad/s); limits apply
    rover.step()                                # one control step = several physics steps
    rover.true_pose(), rover.odom_pose()        # 4x4, base frame (chassis box centre)

One control step: ramp the command (acceleration limit), turn the twist into steering angles
and wheel rates (``controller``), bound the drive servos by the motor's torque-speed line
(``rover.motor``), step the physics, read the joints, update the odometry from the encoders and
the hazard monitor from the truth. With the command (0, 0) the wheels brake. Slip comes one of
two ways (``slip.model``):

- terramechanics (physics): the wheels do not collide with the ground; every physics step the
  soil's forces on each wheel (``soil_contact``) are applied, so the tyres slip as the soil
  lets them and the drive encoders count the true wheel rotation;
- prescribed (``none``, ``constant``, ``stochastic``, ``slope``): the slip model gives s (from
  the wheel travel so far and the true slope along travel), each tyre rolls at (1 - s_i)
  omega_i on rigid Coulomb contact, the drive encoder counts the motor angle, tyre rotation plus
  the slip layer's s_i omega_i dt, and the steering encoder the servo angle less the lateral
  slip angle (``slip``): slip is what the encoders cannot see.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from roversim.config import OdometryConfig, RoverConfig, SlipConfig, resolve_path, scenario_source
from roversim.errors import ConfigError
from roversim.geometry import rigid_pose, rpy_from_matrix
from roversim.resources import rover_urdf
from roversim.rng import generator
from roversim.rover.body import RoverBody, configure_physics, static_friction
from roversim.rover.controller import ramp_twist, rate_limit, wheel_commands
from roversim.rover.hazards import STUCK_PROGRESS_FRACTION, HazardMonitor, RoverEvent
from roversim.rover.odometry import Odometry
from roversim.rover.slip import SlipModel
from roversim.rover.soil_contact import SoilContact
from roversim.terramechanics.motor import MOTORS
from roversim.terramechanics.soil import soil_preset
from roversim.terramechanics.wheel import WheelSoilModel

if TYPE_CHECKING:
    from roversim.world import World

# PyBullet solver settings applied to the world when a rover is created (its only moving body):
# 20 solver iterations instead of PyBullet's 50 and Bullet's two-direction friction instead of
# the friction cone are 1.5-2x faster with the same slip, rest drift and penetration figures
# (``docs/rover.md``; ``bench/drive.py`` measures the speed-up). Formerly the keys
# ``rover.physics_solver_iterations`` / ``rover.physics_cone_friction``, never set.
PHYSICS_SOLVER_ITERATIONS = 20
PHYSICS_CONE_FRICTION = False
# rate of the rover's controller (command ramps, steering, odometry, hazard checks): 10 Hz, a
# rover's usual navigation rate; formerly the key ``drive.control_rate_hz``, never set
CONTROL_RATE_HZ = 10.0
# the shipped rover's controller limits (formerly the keys rover.max_yaw_rate_deg_s,
# max_accel_mps2 and steer_rate_deg_s, set by no scenario or test): properties of the vehicle
# like its URDF, not of a scenario. 20 deg/s and 0.2 m/s^2 keep the 0.3 m/s rover's turns and
# ramps gentle; 60 deg/s steering turns a wheel through 90 degrees in 1.5 s. The drive motors
# are the named ``rover.motor`` (``roversim.terramechanics.motor``).
MAX_YAW_RATE_DEG_S = 20.0
MAX_ACCEL_MPS2 = 0.2
STEER_RATE_DEG_S = 60.0


def resolve_urdf(value: str | None, scen=None, suspension: str | None = None) -> Path:  # noqa: ANN001
    """The rover URDF of the scenario key ``rover.urdf``: None is the packaged model
    (:func:`roversim.resources.rover_urdf`) of ``suspension`` (default ``scen.rover.suspension``,
    else rigid); a path is absolute, else relative to the scenario file's folder, else to the
    working directory, and wins over ``suspension``. A missing file is a ConfigError."""

    if value is None:
        if suspension is None:
            suspension = scen.rover.suspension if scen is not None else "rigid"
        return rover_urdf(suspension)
    p = Path(value)
    cand = p if p.is_absolute() else (resolve_path(scen, value) if scen is not None
                                       else Path.cwd() / p)
    if cand.is_file():
        return cand
    raise ConfigError("rover URDF not found", file=scenario_source(scen) if scen else None,
                      key="rover.urdf", value=value,
                      allowed="null (the packaged model) or a URDF path (absolute, relative to "
                      "the scenario file or to the working directory)")


class Rover:
    """A six-wheeled rover driving in a :class:`roversim.world.World`.

    ``start_pose``: 4x4 pose of the base frame (chassis centre, x forward, z up) where the rover
    is placed; use :func:`roversim.rover.start.spawn_pose` for one resting just above the
    ground. Odometry starts at the true pose (call :meth:`reset_odometry` after settling).
    Randomness: ``slip_rng`` (stochastic/slope slip) and ``gyro_rng`` (gyro noise); defaults are
    fixed streams of seed 0, never global state.
    """

    def __init__(self, world: World, start_pose: np.ndarray, *, rover_cfg: RoverConfig | None = None,
                 slip_cfg: SlipConfig | None = None, odom_cfg: OdometryConfig | None = None,
                 control_rate_hz: float = CONTROL_RATE_HZ,
                 slip_rng: np.random.Generator | None = None,
                 gyro_rng: np.random.Generator | None = None, urdf: str | Path | None = None,
                 track_penetration: bool = False) -> None:
        start_pose = rigid_pose(start_pose, "start_pose")
        if not (math.isfinite(control_rate_hz) and control_rate_hz > 0):
            raise ValueError(f"control_rate_hz must be a positive number, got {control_rate_hz!r}")
        self.world = world
        self.cfg = rover_cfg or RoverConfig()
        slip_cfg = slip_cfg or SlipConfig()
        odom_cfg = odom_cfg or OdometryConfig()
        path = (Path(urdf) if urdf is not None
                else resolve_urdf(self.cfg.urdf, suspension=self.cfg.suspension))
        configure_physics(world.client, PHYSICS_SOLVER_ITERATIONS, PHYSICS_CONE_FRICTION)
        ground_mu = static_friction(world.client, world.static_bodies[0]) if world.static_bodies else 1.0
        self.motor = MOTORS[self.cfg.motor]
        self.body = RoverBody(world.client, path, np.asarray(start_pose, float),
                              wheel_friction=self.cfg.wheel_friction, ground_friction=ground_mu,
                              drive_effort_nm=self.motor.wheel_stall_nm, steer_effort_nm=200.0)
        self.body.add_wheel_inertia(self.motor.reflected_inertia_kg_m2)
        self.body.add_payload(self.cfg.payload_kg)
        L = self.body.layout
        self.soil = self._soil_contact(slip_cfg) if slip_cfg.model == "terramechanics" else None
        self.substeps = max(1, int(round(1.0 / (control_rate_hz * world.timestep_s))))
        self.dt = self.substeps * world.timestep_s
        self.slip = SlipModel(slip_cfg, slip_rng if slip_rng is not None else generator(0, "slip"))
        self.odometry = Odometry(L.wheel_xyz, L.wheel_radius, odom_cfg,
                                 gyro_rng if gyro_rng is not None else generator(0, "gyro"))
        self.hazards = HazardMonitor(self.cfg.tip_over_deg, self.cfg.stuck_window_s,
                                     STUCK_PROGRESS_FRACTION)
        self._left = L.wheel_xyz[:, 1] > 0.0
        # a turn on the spot rolls each wheel along its circle about the base: the mean radius
        # turns the heading's change into the wheel travel it accounts for
        self._pivot_arm_m = float(np.mean(np.hypot(L.wheel_xyz[:, 0], L.wheel_xyz[:, 1])))
        # yaw acceleration whose wheel-speed change matches the linear limit at the track's edge
        self._yaw_accel = MAX_ACCEL_MPS2 / max(float(np.abs(L.wheel_xyz[:, 1]).max()), 1e-3)
        self.track_penetration = track_penetration
        self.max_penetration_m = 0.0
        self.t_s = 0.0
        self.events: list[RoverEvent] = []
        self.wheel_travel_m = 0.0        # mean encoder travel (true motor rotation x radius)
        self.commanded_travel_m = 0.0    # integral of the commanded speed
        self.progress_m = 0.0            # true distance made good along the commanded direction
        self.slip_applied = 0.0          # s of the last step: prescribed, or measured (terramechanics)
        self._cmd = (0.0, 0.0)
        self._v = 0.0
        self._w = 0.0
        self._steer = np.zeros(len(L.steer))
        self._theta = self.body.joint_positions(L.drive)
        self.odometry.reset(self.true_pose())

    @classmethod
    def from_scenario(cls, world, scen, start_pose: np.ndarray, *,  # noqa: ANN001
                      track_penetration: bool = False) -> "Rover":
        """A rover configured by ``scen.rover/slip/odometry/drive``, random streams from its seed."""
        return cls(world, start_pose, rover_cfg=scen.rover, slip_cfg=scen.slip,
                   odom_cfg=scen.odometry, control_rate_hz=CONTROL_RATE_HZ,
                   slip_rng=generator(scen.seed, "slip"), gyro_rng=generator(scen.seed, "gyro"),
                   urdf=resolve_urdf(scen.rover.urdf, scen), track_penetration=track_penetration)

    def _soil_contact(self, slip_cfg: SlipConfig) -> SoilContact:
        """Wheel-soil forces instead of rigid wheel-ground contact (``slip.model:
        terramechanics``): the wheels stop colliding with the ground bodies (rocks stay rigid)."""
        L = self.body.layout
        soil_cfg = slip_cfg.soil
        soil = soil_preset(soil_cfg.preset, **soil_cfg.overrides())
        model = WheelSoilModel(soil, L.wheel_radius, L.wheel_width,
                               grouser_height_m=self.cfg.grouser_height_m)
        k = len(L.drive)
        self.body.ignore_contact_with(self.world.ground_bodies)
        return SoilContact(model, self.world.field.ground, L.mass_kg * self.world.gravity_mps2 / k,
                           L.mass_kg / k, self.world.timestep_s)

    def physics_step(self, n: int = 1, on_substep: Callable[[], None] | None = None) -> None:
        """``n`` physics steps, with the soil's forces on the wheels before each one."""
        body = self.body
        for _ in range(n):
            if self.soil is not None:
                body.push_wheels(*self.soil.wrenches_of_links(body.wheel_links(), held=body.braked))
            self.world.step()
            if self.track_penetration:
                self.max_penetration_m = max(self.max_penetration_m, -body.min_contact_distance())
            if on_substep is not None:
                on_substep()

    # --- description -----------------------------------------------------------------------

    @property
    def body_id(self) -> int:
        """PyBullet body id (exclude it from ray casts that should see only the terrain)."""
        return self.body.id

    @property
    def wheel_radius_m(self) -> float:
        return self.body.layout.wheel_radius

    @property
    def rest_height_m(self) -> float:
        """Height of the base frame above flat ground when resting."""
        return self.body.layout.rest_height_m

    @property
    def mass_kg(self) -> float:
        return self.body.layout.mass_kg

    # --- commands --------------------------------------------------------------------------

    def command(self, v_mps: float, yaw_rate_rps: float) -> None:
        """Set the target forward speed and yaw rate (clipped to the rover's limits); a
        non-finite command is refused (PyBullet would take it and lose the rover for good)."""
        if not (math.isfinite(v_mps) and math.isfinite(yaw_rate_rps)):
            raise ValueError(f"the rover's command must be finite, got speed {v_mps!r} m/s and "
                             f"yaw rate {yaw_rate_rps!r} rad/s")
        vmax = self.cfg.max_speed_mps
        wmax = math.radians(MAX_YAW_RATE_DEG_S)
        self._cmd = (float(np.clip(v_mps, -vmax, vmax)), float(np.clip(yaw_rate_rps, -wmax, wmax)))

    @property
    def commanded(self) -> tuple[float, float]:
        """The (speed, yaw rate) actually applied in the last step (after ramps and limits)."""
        return self._v, self._w

    def step(self, on_substep: Callable[[], None] | None = None) -> list[RoverEvent]:
        """Advance one control step; returns hazard events that started in it."""
        body, L = self.body, self.body.layout
        dt = self.dt
        self._v, self._w = ramp_twist((self._v, self._w), self._cmd, MAX_ACCEL_MPS2,
                                      self._yaw_accel, dt)
        T = self.true_pose()
        roll0, pitch0, yaw0 = rpy_from_matrix(T[:3, :3])
        slope_deg = math.degrees(-pitch0) * (1.0 if self._v >= 0.0 else -1.0)
        if self.soil is None:       # prescribed: the slip layer between motor and tyre
            s = self.slip.ratio(self.wheel_travel_m, slope_deg)
            s_i = self.slip.per_wheel(s, self._left)
            lateral = self.slip.lateral_rad
        else:                       # terramechanics: the tyre is the motor, slip is an output
            s_i = np.zeros(len(L.drive))
            lateral = 0.0
        moving = self._v != 0.0 or self._w != 0.0
        if moving:
            target, omega = wheel_commands(self._v, self._w, L.wheel_xyz, L.wheel_radius, self._steer)
            self._steer = rate_limit(self._steer, target, math.radians(STEER_RATE_DEG_S) * dt)
            vmax = self.motor.wheel_max_speed_rad_s
            effort = self.motor.torque_limit(body.joint_velocities(L.drive))
            body.apply(self._steer + lateral, np.clip((1.0 - s_i) * omega, -vmax, vmax), effort)
        else:
            omega = np.zeros(len(L.steer))
            if not body.braked:
                body.brake()
        self.physics_step(self.substeps, on_substep)
        self.slip_applied = s if self.soil is None else self.soil.take_mean_slip()
        theta = body.joint_positions(L.drive)
        d_enc = (theta - self._theta) + s_i * omega * dt   # motor = tyre + slip layer
        self._theta = theta
        self.commanded_travel_m += abs(self._v) * dt
        T1 = self.true_pose()
        roll, pitch, yaw = rpy_from_matrix(T1[:3, :3])
        dyaw = (yaw - yaw0 + math.pi) % (2.0 * math.pi) - math.pi
        # steering encoders: the servo angle, less the slip angle of the tyre on the soil
        steer_enc = body.joint_positions(L.steer) - self.slip.lateral_rad
        self.odometry.update(d_enc, steer_enc, dyaw, roll, pitch, dt)
        self.wheel_travel_m += float(np.mean(np.abs(d_enc))) * L.wheel_radius
        self.t_s += dt
        # progress along the commanded direction of travel (negative when sliding back); in a
        # turn on the spot the arc the wheels roll when the heading turns as commanded
        if self._v != 0.0:
            self.progress_m += math.copysign(1.0, self._v) * float((T1[:3, 3] - T[:3, 3]) @ T[:3, 0])
        else:
            turned = abs(dyaw) if self._w * dyaw > 0.0 else 0.0
            self.progress_m += float(np.linalg.norm(T1[:3, 3] - T[:3, 3])) + turned * self._pivot_arm_m
        # stuck: the wheels spin (wheel travel) or stall (commanded travel) without progress
        new = self.hazards.update(self.t_s, T1[:3, 3], roll, pitch,
                                  max(self.wheel_travel_m, self.commanded_travel_m), self.progress_m)
        self.events += new
        return new

    def settle(self, seconds: float) -> None:
        """Brake and let the physics run (e.g. after spawning) without moving the odometry."""
        self.command(0.0, 0.0)
        self._v = self._w = 0.0
        if not self.body.braked:
            self.body.brake()
        self.physics_step(max(0, int(round(seconds / self.world.timestep_s))))
        self._theta = self.body.joint_positions(self.body.layout.drive)
        self.hazards.reset_window()

    def reset(self, start_pose: np.ndarray) -> None:
        """Teleport the rover to ``start_pose`` at rest, braked and straight; restart the
        odometry there and clear the hazard state (slip streams continue)."""
        self.body.set_pose(rigid_pose(start_pose, "start_pose"))
        self._cmd = (0.0, 0.0)
        self._v = self._w = 0.0
        self._steer = np.zeros(len(self.body.layout.steer))
        self.body.hold_steering(self._steer)
        self.body.brake()
        self._theta = self.body.joint_positions(self.body.layout.drive)
        self.hazards = HazardMonitor(self.cfg.tip_over_deg, self.cfg.stuck_window_s,
                                     STUCK_PROGRESS_FRACTION)
        self.events = []
        self.max_penetration_m = 0.0
        self.odometry.reset(self.true_pose())

    def reset_episode(self, start_pose: np.ndarray, slip_rng: np.random.Generator,
                      gyro_rng: np.random.Generator) -> None:
        """Start a new episode in the same world: fresh slip and gyro streams (a new slip model,
        so its segment draws restart), wheel travel and clock at zero, then :meth:`reset` to
        ``start_pose``. A rover reset this way drives like a new one built with these streams."""
        self.slip = SlipModel(self.slip.cfg, slip_rng)
        self.odometry.rng = gyro_rng
        self.wheel_travel_m = 0.0
        self.commanded_travel_m = 0.0
        self.progress_m = 0.0
        self.slip_applied = 0.0
        self.t_s = 0.0
        self.reset(start_pose)

    def contacts(self) -> list:
        """The rover's contact points with other bodies after the last physics step
        (:class:`roversim.world.Contact`: other body, own link index, point, distance)."""
        return self.world.contacts(self.body.id)

    def reset_odometry(self, T: np.ndarray | None = None) -> None:
        """Restart dead reckoning at ``T`` (default: the true pose)."""
        self.odometry.reset(self.true_pose() if T is None else T)

    # --- state -----------------------------------------------------------------------------

    def true_pose(self) -> np.ndarray:
        """Ground-truth 4x4 pose of the base frame."""
        return self.body.base_pose()

    def odom_pose(self) -> np.ndarray:
        """What the rover believes its 4x4 pose is (dead reckoning)."""
        return self.odometry.pose()

    def true_xy_yaw(self) -> tuple[float, float, float]:
        T = self.true_pose()
        return float(T[0, 3]), float(T[1, 3]), float(math.atan2(T[1, 0], T[0, 0]))

    def odom_xy_yaw(self) -> tuple[float, float, float]:
        o = self.odometry
        return o.x, o.y, o.yaw

    @property
    def odom_distance_m(self) -> float:
        """Distance driven according to odometry."""
        return self.odometry.distance_m

    def speed(self) -> float:
        """True forward speed (m/s): base velocity along the base x axis."""
        v, _ = self.body.base_velocity()
        return float(v @ self.true_pose()[:3, 0])

    def link_pose(self, name: str) -> np.ndarray:
        """World pose of a named URDF link, e.g. ``camera_mount``."""
        return self.body.link_pose(self.body.layout.links[name])

    @property
    def tipped(self) -> bool:
        return self.hazards.tipped

    @property
    def stuck(self) -> bool:
        return self.hazards.stuck

    def remove(self) -> None:
        """Take the rover out of the world."""
        self.body.remove()
