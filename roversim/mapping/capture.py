"""Local maps along a drive: plan the stations, capture at each, write ``DIR/localmaps/``.

:class:`StationCapture` is an ``on_station(index, true_pose, odom_pose)`` callback for
``roversim.rover.drive.drive_straight``: at each station it renders the depth camera from the
rover's **true** pose, keeps the map with its odometry pose, and records the achieved overlap
with the previous map (``roversim.mapping.stations``). :meth:`StationCapture.write` writes

- ``localmaps/NNN.ply``: the map's points in the rover's base frame at capture (metres);
- ``localmaps/NNN_depth.png``: the depth image (viridis from min to max range, black = none);
  with a mast pan (``camera.pan_deg``) one per frame, ``NNN_depth_K.png`` in pan order;
- ``localmaps/poses.csv``: ``index, x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad`` (true base
  pose), ``odom_x_m, odom_y_m, odom_yaw_rad`` (odometry), ``overlap_prev`` (achieved overlap
  with the previous map, NaN for the first), ``odom_z_m, odom_roll_rad, odom_pitch_rad,
  n_points``.

:func:`write_base_poses` writes other poses of the same maps in the true pose's columns
(``roversim run``: ``localmaps/poses_corrected.csv``, the poses the registration gave).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from roversim.geometry import rpy_from_matrix
from roversim.io import atomic_writer, write_ply
from roversim.mapping.localmap import LocalMap, capture_local_map
from roversim.mapping.stations import overlap_fraction, station_distances, station_spacing
from roversim.rng import generator
from roversim.rover.urdf import RoverGeometry
from roversim.sensors import CameraModel, DepthCamera
from roversim.terramechanics import WheelSoilModel, soil_preset, steady_state
from roversim.world.bullet import GRAVITY_MPS2

if TYPE_CHECKING:
    from roversim.config import CameraConfig, LocalMapConfig, RoverConfig, Scenario, SlipConfig
    from roversim.sensors.depth import DepthCamera
    from roversim.world import World

# The local maps' elevation-grid cell and the unit of the true overlap: 10 cm, the study's map
# cell (former key localmap.grid_resolution_m, set by no scenario or test; likewise
# localmap.grid_reducer, the per-cell highest point of ANYbotics elevation_mapping).
CELL_M = 0.1

POSE_COLUMNS = ("index", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "odom_x_m",
                "odom_y_m", "odom_yaw_rad", "overlap_prev", "odom_z_m", "odom_roll_rad",
                "odom_pitch_rad", "n_points")


def nominal_slip(slip_cfg: SlipConfig | None, *, gravity_mps2: float | None = None,
                 rover_cfg: RoverConfig | None = None) -> float:
    """The slip a planner expects from a ``SlipConfig``: 0 (none), ``ratio`` (constant), the
    distribution's mean clipped to [low, high] (stochastic), ``slope_c`` (slope, flat ground).

    ``terramechanics``: the single-wheel steady state on flat ground
    (:func:`roversim.terramechanics.steady_state`) of the configured soil under the packaged
    rover's wheel (``roversim.rover.urdf.RoverGeometry``: radius, width, total mass) carrying
    one wheel's share of the weight, (mass + ``rover_cfg.payload_kg``) g / wheels, with
    ``rover_cfg.grouser_height_m``; ``gravity_mps2`` defaults to the Moon's. It assumes level
    ground, equal wheel loads and a steady drive (no rocks, slope or acceleration), and a custom
    ``rover.urdf`` is planned for as the packaged rover.
    """
    if slip_cfg is None or slip_cfg.model == "none":
        return 0.0
    if slip_cfg.model == "constant":
        return float(slip_cfg.ratio)
    if slip_cfg.model == "stochastic":
        m = slip_cfg.mean if slip_cfg.distribution == "normal" else 0.5 * (slip_cfg.low + slip_cfg.high)
        return float(min(max(m, slip_cfg.low), slip_cfg.high))
    if slip_cfg.model == "terramechanics":
        return _terramechanics_slip(slip_cfg, GRAVITY_MPS2["moon"] if gravity_mps2 is None
                                    else float(gravity_mps2), rover_cfg)
    return float(slip_cfg.slope_c)


def _terramechanics_slip(slip_cfg: SlipConfig, gravity_mps2: float,
                         rover_cfg: RoverConfig | None) -> float:
    """Flat-ground steady-state slip of one packaged-rover wheel in ``slip_cfg.soil``."""
    geo = RoverGeometry()
    payload = rover_cfg.payload_kg if rover_cfg is not None else 0.0
    grouser = rover_cfg.grouser_height_m if rover_cfg is not None else 0.0
    soil = soil_preset(slip_cfg.soil.preset, **slip_cfg.soil.overrides())
    model = WheelSoilModel(soil, geo.wheel_radius, geo.wheel_width, grouser_height_m=grouser)
    wheels = 2 * len(geo.axles_x)
    s, _ = steady_state(model, (geo.total_mass + payload) * gravity_mps2 / wheels, 0.0)
    return float(s)


def planned_slip(localmap_cfg: LocalMapConfig, slip_cfg: SlipConfig | None, *,
                 gravity_mps2: float | None = None, rover_cfg: RoverConfig | None = None) -> float:
    """The slip the station planner and the slip prior expect: ``localmap.planning_slip`` when
    set, else the slip model's nominal value (:func:`nominal_slip`; gravity and rover are
    used by the terramechanics model only)."""
    if localmap_cfg.planning_slip is not None:
        return float(localmap_cfg.planning_slip)
    return nominal_slip(slip_cfg, gravity_mps2=gravity_mps2, rover_cfg=rover_cfg)


def scenario_planned_slip(scen: Scenario) -> float:
    """:func:`planned_slip` of a scenario: its localmap, slip, rover and world gravity."""
    return planned_slip(scen.localmap, scen.slip, gravity_mps2=GRAVITY_MPS2[scen.world.gravity_body],
                        rover_cfg=scen.rover)


def plan_stations(camera_cfg: CameraConfig, localmap_cfg: LocalMapConfig, distance_m: float,
                  base_height_m: float, slip: float = 0.0) -> tuple[float, list[float]]:
    """(odometry spacing, station odometry distances) for a straight drive of ``distance_m``.

    The true spacing is ``localmap.station_spacing_m`` when set, else the one that gives
    ``localmap.target_overlap`` (:func:`roversim.mapping.stations.station_spacing`) for a base
    ``base_height_m`` above flat ground (the rover's rest height). Stations are odometry
    distances and the rover really moves (1 - slip) of them, so the odometry spacing is the
    true one divided by (1 - slip), ``slip`` the planner's (:func:`planned_slip`).
    """

    s = localmap_cfg.station_spacing_m
    if s is None:
        s = station_spacing(CameraModel.from_config(camera_cfg), localmap_cfg.target_overlap,
                            base_height_m, CELL_M)
    s_odom = float(s) / (1.0 - float(slip))
    return s_odom, [float(d) for d in station_distances(distance_m, s_odom)]


def depth_png_bytes(depth: np.ndarray, vmin: float, vmax: float) -> bytes:
    """A PNG of a depth image: viridis from ``vmin`` to ``vmax`` metres, black where NaN."""
    import matplotlib  # on first use: a sweep's workers capture maps but never draw them

    matplotlib.use("Agg")
    from matplotlib import colormaps
    from matplotlib.image import imsave

    x = np.clip((np.asarray(depth, float) - vmin) / max(vmax - vmin, 1e-9), 0.0, 1.0)
    rgba = colormaps["viridis"](np.nan_to_num(x, nan=0.0))
    rgba[~np.isfinite(depth)] = (0.0, 0.0, 0.0, 1.0)
    buf = io.BytesIO()
    imsave(buf, (rgba * 255).astype(np.uint8), format="png")
    return buf.getvalue()


class StationCapture:
    """Capture a local map at every station of a drive (an ``on_station`` callback)."""

    def __init__(self, sensor: DepthCamera, rng: np.random.Generator | None, *,
                 grid_resolution_m: float = CELL_M, grid_reducer: str = "max",
                 keep_depth: bool = True) -> None:
        self.on_map: Callable[[LocalMap], None] | None = None
        self.keep_last: int | None = None
        self.out_dir: Path | None = None
        self._written: set[int] = set()
        self.sensor = sensor
        self.rng = rng
        self.grid_resolution_m = grid_resolution_m
        self.grid_reducer = grid_reducer
        self.keep_depth = keep_depth
        self.maps: list[LocalMap] = []
        self.overlaps: list[float] = []

    @classmethod
    def for_world(cls, world: World, scen: Scenario, *, ignore_bodies: Iterable[int] = (),
                  rng: np.random.Generator | None = None) -> "StationCapture":
        """The scenario's camera over ``world``; noise from ``generator(seed, "camera")``."""

        cam = DepthCamera.from_config(scen.camera, world, ignore_bodies=ignore_bodies)
        rng = generator(scen.seed, "camera") if rng is None else rng
        return cls(cam, rng)

    def __call__(self, index: int, T_world_base_true: np.ndarray,
                 T_world_base_odom: np.ndarray) -> LocalMap:
        lm = capture_local_map(self.sensor, T_world_base_true, T_world_base_odom, self.rng,
                               index=index, grid_resolution_m=self.grid_resolution_m,
                               grid_reducer=self.grid_reducer, keep_depth=self.keep_depth)
        prev = self.maps[-1] if self.maps else None
        self.overlaps.append(float("nan") if prev is None else
                             overlap_fraction(lm, prev, self.grid_resolution_m, "true"))
        self.maps.append(lm)
        if self.out_dir is not None:
            self._write_map(self.out_dir / "localmaps", lm)
        if self.on_map is not None:
            self.on_map(lm)
        if self.keep_last is not None:
            for old in self.maps[:-self.keep_last]:
                old.release()
        return lm

    def stream(self, on_map: Callable[[LocalMap], None] | None, keep_last: int | None = None,
               out_dir: str | Path | None = None) -> None:
        """Hand each map to ``on_map`` as it is captured (e.g. register and fuse it now),
        write its files into ``out_dir/localmaps/`` at once, and keep the points of only the
        ``keep_last`` latest maps (:meth:`LocalMap.release`): a long drive's memory then grows
        with its maps' poses, not with their points."""
        self.on_map, self.keep_last = on_map, keep_last
        self.out_dir = None if out_dir is None else Path(out_dir)

    def _write_map(self, d: Path, lm: LocalMap) -> None:
        d.mkdir(parents=True, exist_ok=True)
        m = self.sensor.model
        write_ply(d / f"{lm.index:03d}.ply", lm.points)
        if lm.depth is not None and lm.depth.ndim == 2:
            with atomic_writer(d / f"{lm.index:03d}_depth.png", "wb") as f:
                f.write(depth_png_bytes(lm.depth, m.min_range_m, m.max_range_m))
        elif lm.depth is not None:  # a mast pan: one image per frame, in pan order
            for k, depth in enumerate(lm.depth):
                with atomic_writer(d / f"{lm.index:03d}_depth_{k}.png", "wb") as f:
                    f.write(depth_png_bytes(depth, m.min_range_m, m.max_range_m))
        self._written.add(id(lm))

    def summary(self) -> dict:
        ov = [o for o in self.overlaps if not math.isnan(o)]
        return {"local_maps": len(self.maps),
                "overlap_prev": self.overlaps,
                "overlap_mean": float(np.mean(ov)) if ov else None,
                "overlap_min": float(np.min(ov)) if ov else None,
                "overlap_max": float(np.max(ov)) if ov else None,
                "points_per_map": [len(m) for m in self.maps],
                "backend": getattr(self.sensor.caster, "name", "?"),
                "noise": self.sensor.noise is not None}

    def write(self, out_dir: str | Path) -> Path:
        """Write ``out_dir/localmaps/`` (see the module docstring); returns that folder."""
        d = Path(out_dir) / "localmaps"
        d.mkdir(parents=True, exist_ok=True)
        for lm in self.maps:
            if id(lm) not in self._written or self.out_dir != Path(out_dir):
                self._write_map(d, lm)
        with atomic_writer(d / "poses.csv") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(POSE_COLUMNS)
            for lm, ov in zip(self.maps, self.overlaps):
                Tt, To = lm.T_world_base_true, lm.T_world_base_odom
                rt, ro = rpy_from_matrix(Tt[:3, :3]), rpy_from_matrix(To[:3, :3])
                w.writerow([lm.index, *(f"{v:.6f}" for v in (*Tt[:3, 3], *rt)),
                            f"{To[0, 3]:.6f}", f"{To[1, 3]:.6f}", f"{ro[2]:.6f}",
                            "nan" if math.isnan(ov) else f"{ov:.4f}",
                            f"{To[2, 3]:.6f}", f"{ro[0]:.6f}", f"{ro[1]:.6f}", len(lm)])
        return d


BASE_POSE_COLUMNS = POSE_COLUMNS[:7]


def write_base_poses(path: str | Path, indices: Iterable[int], poses: Iterable[np.ndarray]) -> None:
    """``index, x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad`` of each map's 4x4 base pose."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_writer(path) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(BASE_POSE_COLUMNS)
        for k, T in zip(indices, poses):
            w.writerow([k, *(f"{v:.6f}" for v in (*T[:3, 3], *rpy_from_matrix(T[:3, :3])))])


def read_poses_csv(path: str | Path) -> list[dict[str, float]]:
    """Rows of a ``poses.csv`` as dicts of floats (``index`` and ``n_points`` as ints)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = []
        for r in csv.DictReader(f):
            rows.append({k: (int(v) if k in ("index", "n_points") else float(v)) for k, v in r.items()})
        return rows
