"""Straight drives: the study's traversal, with stations where the rover stops to look.

- :func:`drive_straight` drives an existing rover a given odometry distance, holding its
  believed heading, stopping at each station distance to settle and call
  ``on_station(index, true_pose_4x4, odom_pose_4x4)`` (the seam where a depth capture plugs in).
- :func:`scenario_stations`: a scenario's station distances. Building the field, world and
  rover of a scenario is :mod:`roversim.sim`'s job (``build_simulation``, ``run_drive``).

The rover only knows its odometry: distances, stations and the heading hold all use it, so
with slip s the rover really covers about (1 - s) of the commanded distance.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from roversim.errors import ConfigError
from roversim.rover.controller import heading_hold_rate
from roversim.rover.log import DriveLog
from roversim.rover.rover import MAX_ACCEL_MPS2, MAX_YAW_RATE_DEG_S

OnStation = Callable[[int, np.ndarray, np.ndarray], None]

STOP_SPEED_MPS = 1e-3
DISTANCE_TOL_M = 1e-4
# proportional heading-hold gain (yaw rate per radian of heading error): a 2 s time constant,
# slow against the 0.1 s control step and fast against a drive of minutes (formerly the key
# ``drive.heading_gain_per_s``, never set by a scenario or test)
HEADING_GAIN_PER_S = 0.5
# a drive gives up after this many times its nominal duration (driving and settling): room for
# 60 % slip and the stops at stations (formerly the key ``drive.timeout_factor``, never set)
TIMEOUT_FACTOR = 3.0


def braking_speed(remaining_m: float, accel_mps2: float, dt: float) -> float:
    """Highest speed from which the rover, slowing by ``accel * dt`` per control step, covers
    exactly ``remaining_m`` and stops: from v = k a dt + f (0 <= f < a dt) it covers
    dt ((k + 1) v - a dt k (k + 1) / 2), solved for v."""
    if remaining_m <= 0.0:
        return 0.0
    adt = accel_mps2 * dt
    k0 = int(math.floor(math.sqrt(0.25 + 2.0 * remaining_m / (adt * dt)) - 0.5))
    v = remaining_m / dt
    for k in (k0, k0 - 1, k0 + 1):
        if k < 0:
            continue
        v = (remaining_m / dt + adt * k * (k + 1) / 2.0) / (k + 1)
        if k * adt - 1e-12 <= v <= (k + 1) * adt + 1e-12:
            return v
    return v


def _stop_and_settle(rover, log: DriveLog, settle_s: float, station: int = -1,  # noqa: ANN001
                     on_step=None, on_substep=None) -> None:  # noqa: ANN001
    """Command a stop, step until the ramp reaches zero, then ``settle_s`` more seconds braked."""
    rover.command(0.0, 0.0)
    guard = 0
    while rover.commanded != (0.0, 0.0) and guard < 10_000:
        rover.step(on_substep)
        log.record(rover)
        if on_step is not None:
            on_step(rover)
        guard += 1
    n = int(math.ceil(settle_s / rover.dt - 1e-9))
    for k in range(n):
        rover.step(on_substep)
        log.record(rover, station if k == n - 1 else -1)
        if on_step is not None:
            on_step(rover)
    if n == 0:
        log.rows[-1] = log.rows[-1][:-1] + (station,)


def drive_straight(world, rover, distance_m: float, speed_mps: float, *,  # noqa: ANN001
                   stations_m: list[float] | None = None, on_station: OnStation | None = None,
                   heading_hold: bool = True, heading_gain_per_s: float = HEADING_GAIN_PER_S,
                   settle_s: float = 1.0, timeout_s: float | None = None,
                   timeout_factor: float = TIMEOUT_FACTOR, stop_on_hazard: bool = True,
                   on_step: Callable[[object], None] | None = None,
                   on_substep: Callable[[], None] | None = None,
                   station_point_base: np.ndarray | None = None) -> DriveLog:
    """Drive ``rover`` straight ahead for ``distance_m`` of odometry at ``speed_mps``.

    At each odometry distance in ``stations_m`` (0 = before moving) the rover stops, settles
    ``settle_s`` seconds braked and calls ``on_station(index, true_pose, odom_pose)``. With
    ``heading_hold`` a proportional yaw-rate command keeps the odometry heading at its start
    value. The drive ends at the distance (then stops and settles), at ``timeout_s`` (default
    ``timeout_factor`` times the nominal duration and settling), or, with ``stop_on_hazard``, at the
    first tip-over or stuck event. ``on_step(rover)`` runs after every control step,
    ``on_substep()`` after every physics step (for checks), both while driving and settling.

    ``station_point_base``: measure station progress as the along-track displacement, in the
    odometry frame, of this point of the base frame (e.g. the mast head) instead of the wheels'
    odometry distance. A rigid rover standing with a wheel on a 10 cm rock pitches by about
    5 degrees, which swings a 1 m mast head by 9 cm; triggering stations on the head's estimated
    progress (attitude from the IMU, as the odometry pose holds it) keeps the spacing of the
    *views* even, and so the overlap of consecutive maps.
    """
    if rover.world is not world:
        raise ValueError("the rover lives in another world")
    if not distance_m > 0.0 or not speed_mps > 0.0:
        raise ConfigError("distance and speed must be positive", key="drive",
                          value=[distance_m, speed_mps])
    stations = sorted(float(s) for s in (stations_m or []))
    if any(s < 0.0 or s > distance_m for s in stations):
        raise ConfigError("stations must lie between 0 and the drive distance", key="drive.stations_m",
                          value=stations, allowed=f"[0, {distance_m:g}] m")
    targets = [(s, i) for i, s in enumerate(stations)] + [(float(distance_m), -1)]
    if timeout_s is None:
        timeout_s = timeout_factor * (distance_m / speed_mps
                                      + (len(stations) + 1) * (settle_s + 2.0)) + 10.0
    log = DriveLog(float(distance_m), float(speed_mps))
    wall0 = time.perf_counter()
    log.start(rover)
    yaw_ref = rover.odom_xy_yaw()[2]
    d0 = rover.odom_distance_m
    if station_point_base is not None:
        p_b = np.append(np.asarray(station_point_base, float), 1.0)
        along = np.array([math.cos(yaw_ref), math.sin(yaw_ref)])
        p0 = (rover.odom_pose() @ p_b)[:2]

        def progress() -> float:
            return float(along @ ((rover.odom_pose() @ p_b)[:2] - p0))
    else:
        def progress() -> float:
            return rover.odom_distance_m - d0
    a_max = MAX_ACCEL_MPS2
    w_max = math.radians(MAX_YAW_RATE_DEG_S)
    n_events = len(rover.events)
    reason = "completed"
    for target, station in targets:
        while True:
            rem = target - (progress() if station >= 0 else rover.odom_distance_m - d0)
            if rem <= DISTANCE_TOL_M:
                break
            v = min(speed_mps, braking_speed(rem, a_max, rover.dt))
            w = heading_hold_rate(rover.odom_xy_yaw()[2], yaw_ref, heading_gain_per_s, w_max) \
                if heading_hold else 0.0
            rover.command(v, w)
            rover.step(on_substep)
            log.record(rover)
            if on_step is not None:
                on_step(rover)
            new = rover.events[n_events:]
            n_events = len(rover.events)
            log.events += [e.to_dict() for e in new]
            if stop_on_hazard and new:
                reason = new[0].kind
                break
            if log.duration_s > timeout_s:
                reason = "timeout"
                break
        if reason != "completed":
            break
        _stop_and_settle(rover, log, settle_s, station, on_step, on_substep)
        if station >= 0:
            Tt, To = rover.true_pose(), rover.odom_pose()
            log.stations.append({"index": station, "odom_distance_m": rover.odom_distance_m - d0,
                                 "t_s": log.duration_s, "true_pose": Tt.tolist(),
                                 "odom_pose": To.tolist()})
            if on_station is not None:
                on_station(station, Tt, To)
    if reason != "completed":
        _stop_and_settle(rover, log, 0.0, -1, on_step, on_substep)
    log.end_reason = reason
    log.wall_s = time.perf_counter() - wall0
    if rover.track_penetration:
        log.max_penetration_m = rover.max_penetration_m
    return log


# ----------------------------------------------------------------------------------------------
# stations of a scenario


def scenario_stations(scen, distance_m: float | None = None) -> list[float]:  # noqa: ANN001
    """Station distances of a scenario's drive (``drive.stations_m``); a station past the
    drive's end (``distance_m``, default the scenario's) is a ConfigError, not dropped."""
    d = scen.drive.distance_m if distance_m is None else distance_m
    past = [s for s in scen.drive.stations_m if s > d]
    if past:
        raise ConfigError(f"station {past[0]:g} m lies past the drive's end", key="drive.stations_m",
                          value=list(scen.drive.stations_m), allowed=f"distances in [0, {d:g}] m")
    return list(scen.drive.stations_m)

