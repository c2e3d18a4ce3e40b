"""The rover's body in PyBullet: load the URDF, find its joints, drive the motors, read state.

This is the rover package's only PyBullet module (the physics adapter); everything else in
``roversim.rover`` is plain numpy. The layout (wheel positions, radius) is read back from the
loaded body, so any URDF that follows the joint naming of ``roversim.rover.urdf``
(for each wheel ``XX``: joints ``steer_XX`` about z and ``drive_XX`` about y, whose child
link is the wheel) works, with any number of wheels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roversim.geometry import invert
from roversim.rover.soil_compiled import y_axes
from roversim.world._pybullet import p

# the rocker-bogie differential (RoverBody._couple_rockers): gear ratio of the PyBullet gear
# constraint between the rockers, its torque limit (far above the 0.85 N m per rocker it holds
# at rest on the Moon, so it never slips) and its error reduction: PyBullet's gear acts on
# velocities only; without position correction the rockers strayed 7.4e-3 rad from
# left = -right crossing tests/test_suspension.py's rock (rocker travel 0.08 rad), 4e-4 rad
# with erp 0.2
DIFFERENTIAL_GEAR_RATIO = 1.0
DIFFERENTIAL_MAX_TORQUE_NM = 10000.0
DIFFERENTIAL_ERP = 0.2


def _pose_from_pq(pos, quat) -> np.ndarray:  # noqa: ANN001
    T = np.eye(4)
    T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(quat), float).reshape(3, 3)
    T[:3, 3] = pos
    return T


def _pq_from_pose(T: np.ndarray) -> tuple[list[float], list[float]]:
    """Position and quaternion (x, y, z, w) of a 4x4 pose."""
    R = T[:3, :3]
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q) / np.linalg.norm(q)
    return [float(v) for v in T[:3, 3]], [float(v) for v in q]


@dataclass
class RoverLayout:
    """Joint indices and wheel geometry of a loaded rover (base frame, metres)."""

    names: list[str]
    steer: list[int]
    drive: list[int]
    wheel_links: list[int]
    wheel_xyz: np.ndarray        # (6, 3) wheel centres in the base frame
    wheel_radius: float
    wheel_width: float
    links: dict[str, int]        # link name -> link index
    mass_kg: float
    rest_height_m: float         # base frame above flat ground when resting on the wheels


class RoverBody:
    """A rover multibody in one PyBullet client."""

    def __init__(self, client: int, urdf: Path, pose: np.ndarray, *, wheel_friction: float,
                 ground_friction: float, drive_effort_nm: float, steer_effort_nm: float) -> None:
        self.client = client
        self.urdf = Path(urdf)
        # implicit cylinders roll smoothly (the default turns them into faceted convex hulls)
        self.id = p.loadURDF(str(urdf), flags=p.URDF_USE_INERTIA_FROM_FILE
                             | p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=client)
        if self.id < 0:
            raise RuntimeError(f"PyBullet could not load {urdf}")
        c = client
        self._local_inertial = _pose_from_pq(*p.getDynamicsInfo(self.id, -1, physicsClientId=c)[3:5])
        joints = {}
        links = {}
        for j in range(p.getNumJoints(self.id, physicsClientId=c)):
            info = p.getJointInfo(self.id, j, physicsClientId=c)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        names = [j[len("drive_"):] for j in joints if j.startswith("drive_")]
        missing = [f"steer_{n}" for n in names if f"steer_{n}" not in joints]
        if missing or len(names) < 3:
            p.removeBody(self.id, physicsClientId=c)
            raise ValueError(f"{urdf}: a rover URDF needs >= 3 wheels with joints steer_XX and "
                             f"drive_XX (missing {', '.join(missing) or 'drive_XX'})")
        self.drive_effort = float(drive_effort_nm)
        self.steer_effort = float(steer_effort_nm)
        steer = [joints[f"steer_{n}"] for n in names]
        drive = [joints[f"drive_{n}"] for n in names]
        wheel_links = drive  # the child link of a joint has the joint's index
        # geometry, read at the identity pose with all joints at zero
        self.set_pose(np.eye(4))
        base = self.base_pose()
        xyz = np.array([(invert(base) @ np.append(self.link_pose(k)[:3, 3], 1.0))[:3]
                        for k in wheel_links])
        shape = p.getCollisionShapeData(self.id, wheel_links[0], physicsClientId=c)
        if not shape:
            p.removeBody(self.id, physicsClientId=c)
            raise ValueError(f"{urdf}: wheel {names[0]} has no collision shape")
        if shape[0][2] == p.GEOM_CYLINDER:
            width, radius = float(shape[0][3][0]), float(shape[0][3][1])
        else:  # a mesh wheel: its bounding box (axle along y at zero steer)
            lo, hi = (np.asarray(v) for v in p.getAABB(self.id, wheel_links[0], physicsClientId=c))
            width, radius = float(hi[1] - lo[1]), float(0.5 * (hi[2] - lo[2]))
        mass = p.getDynamicsInfo(self.id, -1, physicsClientId=c)[0] + sum(
            p.getDynamicsInfo(self.id, j, physicsClientId=c)[0] for j in links.values())
        self.layout = RoverLayout(names, steer, drive, wheel_links, xyz, radius, width, links,
                                  float(mass), float(radius - xyz[:, 2].min()))
        # contact: PyBullet multiplies the two bodies' friction coefficients
        mu = wheel_friction / max(ground_friction, 1e-6)
        for k in wheel_links:
            # the friction anchor keeps a resting contact where it is (without it a braked
            # rover creeps a few mm per 10 s at headings off the world axes)
            p.changeDynamics(self.id, k, lateralFriction=mu, rollingFriction=0.0,
                             spinningFriction=0.0, frictionAnchor=1, physicsClientId=c)
        for j in links.values():
            p.changeDynamics(self.id, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        p.changeDynamics(self.id, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        self.set_pose(pose)
        self.hold_steering(np.zeros(len(names)))
        self.brake()
        self._couple_rockers(joints)

    def _couple_rockers(self, joints: dict[str, int]) -> None:
        """A rocker-bogie body (joints ``rocker_left``/``rocker_right``, ``bogie_left``/
        ``bogie_right``; ``roversim.rover.urdf``): make its pivots passive and add the
        differential a URDF cannot express, a gear constraint holding left angle = - right
        angle, so the chassis pitches by the mean of the two rockers."""
        c = self.client
        self.differential: int | None = None
        for name in ("rocker_left", "rocker_right", "bogie_left", "bogie_right"):
            if name in joints:  # PyBullet's default velocity motor would brake the pivot
                p.setJointMotorControl2(self.id, joints[name], p.VELOCITY_CONTROL, force=0,
                                        physicsClientId=c)
        if "rocker_left" not in joints or "rocker_right" not in joints:
            return
        self.differential = p.createConstraint(
            self.id, joints["rocker_left"], self.id, joints["rocker_right"],
            jointType=p.JOINT_GEAR, jointAxis=[0, 1, 0], parentFramePosition=[0, 0, 0],
            childFramePosition=[0, 0, 0], physicsClientId=c)
        # PyBullet's gear holds ratio * q_left + q_right at zero: ratio +1 turns them opposite
        # (tests/test_suspension.py checks it)
        p.changeConstraint(self.differential, gearRatio=DIFFERENTIAL_GEAR_RATIO,
                           maxForce=DIFFERENTIAL_MAX_TORQUE_NM, erp=DIFFERENTIAL_ERP,
                           physicsClientId=c)

    # --- state -----------------------------------------------------------------------------

    def base_pose(self) -> np.ndarray:
        """World pose of the base link frame (not its centre of mass)."""
        pos, quat = p.getBasePositionAndOrientation(self.id, physicsClientId=self.client)
        return _pose_from_pq(pos, quat) @ invert(self._local_inertial)

    def base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocity of the base link origin and angular velocity (world frame)."""
        v, w = p.getBaseVelocity(self.id, physicsClientId=self.client)
        v, w = np.asarray(v), np.asarray(w)
        T = self.base_pose()
        com = _pose_from_pq(*p.getBasePositionAndOrientation(self.id, physicsClientId=self.client))
        return v + np.cross(w, T[:3, 3] - com[:3, 3]), w

    def set_pose(self, T: np.ndarray) -> None:
        """Teleport the base link frame to ``T``, at rest, all joints at zero."""
        pos, quat = _pq_from_pose(T @ self._local_inertial)
        c = self.client
        p.resetBasePositionAndOrientation(self.id, pos, quat, physicsClientId=c)
        p.resetBaseVelocity(self.id, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for j in range(p.getNumJoints(self.id, physicsClientId=c)):
            p.resetJointState(self.id, j, 0.0, 0.0, physicsClientId=c)

    def link_pose(self, link: int) -> np.ndarray:
        """World pose of a link frame (URDF frame, not the centre of mass)."""
        st = p.getLinkState(self.id, link, computeForwardKinematics=True, physicsClientId=self.client)
        return _pose_from_pq(st[4], st[5])

    def joint_positions(self, joints: list[int]) -> np.ndarray:
        st = p.getJointStates(self.id, joints, physicsClientId=self.client)
        return np.array([s[0] for s in st])

    def joint_velocities(self, joints: list[int]) -> np.ndarray:
        st = p.getJointStates(self.id, joints, physicsClientId=self.client)
        return np.array([s[1] for s in st])

    def min_contact_distance(self) -> float:
        """Smallest signed contact distance of the rover with anything (negative = penetration;
        +inf when nothing touches)."""
        cps = p.getContactPoints(bodyA=self.id, physicsClientId=self.client)
        return min((cp[8] for cp in cps), default=float("inf"))

    def closest_distance(self, other: int, max_m: float = 0.05) -> float:
        """Signed distance to body ``other`` from the collision geometry (GJK/EPA), independent
        of the solver's contact cache; +inf beyond ``max_m``."""
        cps = p.getClosestPoints(self.id, other, max_m, physicsClientId=self.client)
        return min((cp[8] for cp in cps), default=float("inf"))

    def wheel_links(self) -> np.ndarray:
        """The wheels' world-frame link states, one (k, 13) array: centre (3), orientation
        quaternion (x, y, z, w), hub velocity (3), angular velocity (3)."""
        st = p.getLinkStates(self.id, self.layout.wheel_links, computeLinkVelocity=1,
                             computeForwardKinematics=1, physicsClientId=self.client)
        return np.array([s[0] + s[1] + s[6] + s[7] for s in st])   # one conversion

    def wheel_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World-frame wheel centres, unit axle directions (the drive joints' y axis), hub
        velocities and angular velocities, (k, 3) each."""
        a = self.wheel_links()
        return a[:, 0:3], y_axes(a), a[:, 7:10], a[:, 10:13]

    def push_wheels(self, forces: np.ndarray, points: np.ndarray, torques: np.ndarray) -> None:
        """External force at a world point and torque on each wheel for the next physics step
        (PyBullet clears them after every step)."""
        c = self.client
        for k, f, pt, tq in zip(self.layout.wheel_links, forces.tolist(), points.tolist(),
                                torques.tolist()):
            p.applyExternalForce(self.id, k, f, pt, p.WORLD_FRAME, physicsClientId=c)
            p.applyExternalTorque(self.id, k, tq, p.WORLD_FRAME, physicsClientId=c)

    def ignore_contact_with(self, bodies: list[int]) -> None:
        """No rigid contact between the wheels and ``bodies`` (soil forces replace it)."""
        for b in bodies:
            for k in self.layout.wheel_links:
                p.setCollisionFilterPair(self.id, b, k, -1, 0, physicsClientId=self.client)

    def add_payload(self, mass_kg: float) -> None:
        """Add mass to the chassis, spread like the chassis (its inertia scales with it)."""
        if mass_kg <= 0.0:
            return
        info = p.getDynamicsInfo(self.id, -1, physicsClientId=self.client)
        m0, inertia = float(info[0]), np.asarray(info[2], float)
        p.changeDynamics(self.id, -1, mass=m0 + float(mass_kg),
                         localInertiaDiagonal=(inertia * (m0 + mass_kg) / m0).tolist(),
                         physicsClientId=self.client)
        self.layout.mass_kg += float(mass_kg)

    def add_wheel_inertia(self, about_axle_kg_m2: float) -> None:
        """Add inertia about each wheel's axle (a drive's reflected rotor inertia)."""
        for k in self.layout.wheel_links:
            inertia = list(p.getDynamicsInfo(self.id, k, physicsClientId=self.client)[2])
            inertia[1] += float(about_axle_kg_m2)
            p.changeDynamics(self.id, k, localInertiaDiagonal=inertia, physicsClientId=self.client)

    # --- actuation -------------------------------------------------------------------------

    def apply(self, steer_rad: np.ndarray, wheel_rad_s: np.ndarray,
              drive_effort_nm: np.ndarray | None = None) -> None:
        """Steering servo targets and wheel (tyre) rolling rates, the drive servos bounded by
        ``drive_effort_nm`` per wheel (default: the body's drive effort)."""
        L, c = self.layout, self.client
        effort = [self.drive_effort] * len(L.drive) if drive_effort_nm is None else \
            [float(v) for v in drive_effort_nm]
        p.setJointMotorControlArray(self.id, L.steer, p.POSITION_CONTROL,
                                    targetPositions=[float(v) for v in steer_rad],
                                    forces=[self.steer_effort] * len(L.steer),
                                    positionGains=[0.3] * len(L.steer), physicsClientId=c)
        p.setJointMotorControlArray(self.id, L.drive, p.VELOCITY_CONTROL,
                                    targetVelocities=[float(v) for v in wheel_rad_s],
                                    forces=effort, physicsClientId=c)
        self.braked = False

    def brake(self) -> None:
        """Hold the wheels at their present angles (a velocity servo at zero creeps slowly)."""
        L, c = self.layout, self.client
        p.setJointMotorControlArray(self.id, L.drive, p.POSITION_CONTROL,
                                    targetPositions=[float(v) for v in self.joint_positions(L.drive)],
                                    forces=[self.drive_effort] * len(L.drive),
                                    positionGains=[1.0] * len(L.drive),
                                    physicsClientId=c)
        self.braked = True

    def hold_steering(self, steer_rad: np.ndarray) -> None:
        """Steering servo targets only (wheels untouched)."""
        n = len(self.layout.steer)
        p.setJointMotorControlArray(self.id, self.layout.steer, p.POSITION_CONTROL,
                                    targetPositions=[float(v) for v in steer_rad],
                                    forces=[self.steer_effort] * n, positionGains=[0.3] * n,
                                    physicsClientId=self.client)

    def remove(self) -> None:
        if p.isConnected(self.client):
            p.removeBody(self.id, physicsClientId=self.client)


def static_friction(client: int, body: int) -> float:
    """Lateral friction coefficient of a (static) body."""
    return float(p.getDynamicsInfo(body, -1, physicsClientId=client)[1])


def configure_physics(client: int, solver_iterations: int, cone_friction: bool) -> None:
    """Solver settings for a world whose only moving body is the rover."""
    p.setPhysicsEngineParameter(numSolverIterations=int(solver_iterations),
                                enableConeFriction=int(bool(cone_friction)), physicsClientId=client)
