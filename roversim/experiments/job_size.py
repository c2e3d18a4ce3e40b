"""What a job will need, estimated from its scenario before any work starts.

A user who asks for a 10 km field or an 8192 x 8192 camera should hear at once what that would
take, not after minutes at many GB and a MemoryError. :func:`estimate` predicts the peak memory
and the wall time of ``terrain``, ``drive`` and ``run`` from the counts that drive them: the
expected number of rocks of the size-frequency law (and their triangles, from the shape and mesh
detail of each size), the ground grid's triangles, the camera's pixels and the number of
stations. :func:`check_fits` refuses (a :class:`ConfigError`, exit 2) a job whose estimate
exceeds the memory this machine has available, unless the user passes ``--force``.

The per-unit costs are linear fits to peak RSS and wall time measured with
``/usr/bin/time -v`` on one 2-core machine (roversim 0.1.0, the dependency versions of
``constraints.txt``): ``terrain`` on the default 100 m and on a 200 m Surveyor VII field (0.75
and 2.57 GB, 1.13 and 4.62 M triangles), an fBm-ground field of 1.41 M ground triangles (1.06
GB), and 2 m ``drive --capture`` at 640 x 480 and 1280 x 960 (1.03 and 1.24 GB). The default
``run`` (measured 1.44 GB, 36 s) is predicted at 1.5 GB. They are estimates to within tens of
percent, good for telling a job that fits from one that is ten times too large.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roversim.config import Scenario, resolve_path, scenario_source
from roversim.errors import ConfigError
from roversim.mapping.capture import plan_stations, scenario_planned_slip
from roversim.terrain.ground import GROUND_MARGIN_M
from roversim.terrain.sfd import law_for
from roversim.terrain.shapes import irregular_subdivisions, polygon_sides

MB = 1024.0 ** 2
GB = 1024.0 ** 3

BASE_BYTES = 160 * MB             # the interpreter with numpy, PyBullet, Open3D loaded
SCENE_BYTES_PER_TRIANGLE = 520.0  # rock and ground meshes, PyBullet shapes, scene.ply buffers
SENSOR_BYTES_PER_TRIANGLE = 205.0  # the ray caster's copy of the scene (Embree BVH)
FRAME_BYTES_PER_PIXEL = 220.0     # one depth frame in flight: rays, hits, noise, points
MAP_BYTES_PER_PIXEL = 53.0        # each local map kept for registration and the global map
GRID_BYTES_PER_CELL = 100.0       # the run's global maps (registered, odometry, true poses)
SCORE_BYTES_PER_CELL = 600.0      # the map score's truth rays and their hits, per cell

BASE_S = 4.0                      # imports, figures of a small job
BUILD_S_PER_TRIANGLE = 2.1e-6     # meshes + PyBullet world
WRITE_S_PER_TRIANGLE = 4.0e-6     # scene.ply and the top-view figure
DRIVE_REALTIME_FACTOR = 20.0      # simulated seconds per wall second on the default field,
DRIVE_TIMESTEP_S = 1.0 / 120.0    # at the default physics step (the step count scales it)
MAX_SECONDS = 24 * 3600.0         # a longer job is refused without --force: a mistake, mostly
FRAME_S_PER_PIXEL = 4.0e-7        # one capture
PAIR_S_PER_PIXEL = 9.0e-7         # registering a pair, fusing and scoring its map

SPACING_CAMERA_PX = 320           # image size at which the station spacing is planned here
BASE_HEIGHT_M = 0.4               # the shipped rover's base above flat ground (rover.urdf)


@dataclass(frozen=True)
class Estimate:
    """Predicted needs of one job."""

    rocks: float
    triangles: float
    pixels: int
    stations: int
    memory_bytes: float
    seconds: float
    map_cells: float = 0.0  # cells of the global maps and of the map score

    def describe(self) -> str:
        return (f"about {self.memory_bytes / GB:.1f} GB of memory and {_duration(self.seconds)} "
                f"({self.rocks:,.0f} rocks, {self.triangles / 1e6:,.1f} M triangles"
                + (f", {self.stations} captures of {self.pixels:,} pixels" if self.stations else "")
                + (f", {self.map_cells:,.3g} map cells" if self.map_cells else "")
                + ")")


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def _triangles_of(shape: str, diameter: float) -> int:
    """Triangles of one rock's mesh (``roversim.terrain.shapes``)."""

    if shape == "irregular":
        return 20 * 4 ** irregular_subdivisions(diameter)
    return 4 * polygon_sides(shape, diameter)


def rock_load(scen: Scenario) -> tuple[float, float]:
    """(expected rocks, expected rock triangles) of the scenario's field, without drawing it."""
    tc = scen.terrain
    if tc.rocks_csv:
        return _csv_load(scen)

    law = law_for(tc.site, golombek_k=tc.golombek_k, K=tc.power_law_K_per_m2,
                  gamma=tc.power_law_gamma)
    area = tc.area_m[0] * tc.area_m[1] * tc.density_scale  # as the field draws them
    edges = np.geomspace(tc.min_diameter_m, tc.max_diameter_m,
                         max(2, int(24 * math.log10(tc.max_diameter_m / tc.min_diameter_m)) + 2))
    rocks = tris = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        n = law.expected_count(area, float(a), float(b))
        mid = math.sqrt(a * b)
        rocks += n
        tris += n * sum(_triangles_of(s, mid) for s in tc.shapes) / len(tc.shapes)
    return rocks, tris


def _csv_load(scen: Scenario) -> tuple[float, float]:
    path = resolve_path(scen, scen.terrain.rocks_csv)
    if not path.is_file():
        return 0.0, 0.0  # the loader names the missing file
    rocks = tris = 0.0
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            rocks += 1
            try:
                tris += _triangles_of((row.get("shape") or "").strip(), float(row["diameter_m"]))
            except (KeyError, TypeError, ValueError):
                tris += 320  # the loader reports the bad row
    return rocks, tris


def ground_triangles(scen: Scenario) -> float:
    """Triangles of the ground mesh: two for a flat plane, two per grid cell otherwise."""
    tc = scen.terrain
    if tc.ground.type == "flat" and not tc.craters.enabled:
        return 2.0
    m, res = GROUND_MARGIN_M, tc.ground.resolution_m
    nx = math.ceil((tc.area_m[0] + 2 * m) / res)
    ny = math.ceil((tc.area_m[1] + 2 * m) / res)
    return 2.0 * nx * ny


def estimate(scen: Scenario, command: str, *, capture: bool = False) -> Estimate:
    """Peak memory and wall time of ``command`` (``terrain``, ``drive``, ``run``)."""
    rocks, rock_tris = rock_load(scen)
    tris = rock_tris + ground_triangles(scen)
    mem = BASE_BYTES + SCENE_BYTES_PER_TRIANGLE * tris
    sec = BASE_S + BUILD_S_PER_TRIANGLE * tris + WRITE_S_PER_TRIANGLE * tris
    pixels = stations = 0
    if command in ("drive", "run"):
        dc = scen.drive
        capture = capture or command == "run"
        if capture:
            # every frame of a map's mast pan (camera.pan_deg) is cast and kept
            pixels = scen.camera.width_px * scen.camera.height_px * len(scen.camera.pan_deg)
            stations = _station_count(scen)
            # every map's points: a drive with capture keeps them all; the main job keeps only
            # the latest few (it maps while it drives) but its registration works on whole
            # maps, so this stays its bound (an 8192^2 camera passed a latest-maps-only count
            # and grew past 14 GB)
            mem += (SENSOR_BYTES_PER_TRIANGLE * tris + FRAME_BYTES_PER_PIXEL * pixels
                    + MAP_BYTES_PER_PIXEL * pixels * stations)
            sec += FRAME_S_PER_PIXEL * pixels * stations
            if command == "run":
                sec += PAIR_S_PER_PIXEL * pixels * stations
        sim_s = dc.distance_m / dc.speed_mps + (stations + 1) * (dc.settle_s + 2.0)
        sec += sim_s / (DRIVE_REALTIME_FACTOR * scen.world.timestep_s / DRIVE_TIMESTEP_S)
    grid = score = 0.0
    if command == "run":
        grid, score = map_cells(scen)
        mem += GRID_BYTES_PER_CELL * grid + SCORE_BYTES_PER_CELL * score
    return Estimate(rocks, tris, pixels, stations, mem, sec, grid + score)


def map_cells(scen: Scenario) -> tuple[float, float]:
    """Cells of the run's global maps and of its map score (``gridmap.resolution_m``,
    ``map_score``): unless ``map_score.area_m`` says otherwise, the maps cover the drive and
    the camera's reach on every side of it."""
    reach = scen.camera.max_range_m
    area = (scen.drive.distance_m + 2.0 * reach) * 2.0 * reach
    ms = scen.map_score
    if ms.area_m is not None:
        a = ms.area_m
        scored = (a[1] - a[0]) * (a[3] - a[2])
    else:
        scored = area
    return area / scen.gridmap.resolution_m ** 2, scored / ms.resolution_m ** 2


def _station_count(scen: Scenario) -> int:
    if scen.drive.stations_m:
        return len(scen.drive.stations_m)
    slip = scenario_planned_slip(scen)
    if slip >= 1.0:  # no progress: the command refuses it (check_plannable_slip)
        return 1
    # the spacing depends on the field of view, not the pixel count: plan it with the same
    # camera at a few hundred pixels, which takes milliseconds whatever the real resolution
    cam = scen.camera
    k = min(1.0, SPACING_CAMERA_PX / max(cam.width_px, cam.height_px))
    small = cam.model_copy(update={"width_px": max(8, round(k * cam.width_px)),
                                   "height_px": max(8, round(k * cam.height_px))})
    try:
        _, stations = plan_stations(small, scen.localmap, scen.drive.distance_m, BASE_HEIGHT_M,
                                    slip)
    except ValueError:  # the camera sees no ground: the capture reports it
        return 1
    return len(stations)


def check_plannable_slip(scen: Scenario, flag: str | None = None) -> float:
    """The slip stations are planned for; a ConfigError if it is 1 or more (no progress)."""

    slip = scenario_planned_slip(scen)
    if slip >= 1.0:  # planning_slip is at most 0.9: the slip model's nominal value
        key = flag or "slip.ratio"
        raise ConfigError("with a slip of 1 the rover makes no progress, so no stations can be "
                          "spaced along the drive", file=None if flag else scenario_source(scen),
                          key=key, value=slip, allowed="a slip below 1 for run / drive --capture")
    return float(slip)


def available_memory() -> float:
    """Bytes this process may still allocate: MemAvailable, or the cgroup's limit if lower."""
    avail = math.inf
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = float(line.split()[1]) * 1024.0
    except OSError:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError):
            pass
    for limit, used in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),):
        try:
            lim = Path(limit).read_text().strip()
            if lim != "max":
                avail = min(avail, float(lim) - float(Path(used).read_text()))
        except (OSError, ValueError):
            pass
    return avail


def check_fits(est: Estimate, command: str, *, force: bool = False) -> None:
    """Refuse a job that would not fit in memory or would run for more than a day (unless
    ``force``)."""
    if force:
        return
    avail = available_memory()
    if est.memory_bytes > avail:
        raise ConfigError(f"this {command} would need {est.describe()}, but the machine has "
                          f"{avail / GB:.1f} GB available; make the field, camera, drive or map "
                          "cells smaller, or pass --force to try anyway", key="resources")
    if est.seconds > MAX_SECONDS:
        raise ConfigError(f"this {command} would need {est.describe()}, more than a day; make "
                          "the field, camera or drive smaller, the speed or the physics step "
                          "larger, or pass --force to run it anyway", key="resources")


__all__ = ["Estimate", "estimate", "check_fits", "check_plannable_slip", "available_memory",
           "rock_load", "ground_triangles", "map_cells"]
