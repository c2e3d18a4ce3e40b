"""A whole traversal: field -> world -> straight drive with slip -> local maps at stations ->
registration -> corrected trajectory -> global map. The main job (``roversim run``), the drive
command and the traversal sweeps all run through here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roversim.config import Scenario
from roversim.geometry import transform_points
from roversim.mapping.capture import StationCapture, plan_stations, scenario_planned_slip
from roversim.mapping.gridmap import GridMap, GrowingGridMap, extent_of, map_error
from roversim.mapping.localmap import LocalMap
from roversim.mapping.map_score import MapScore, TrueMap, score_map, true_map
from roversim.mapping.metrics import PairRecord, score_pair
from roversim.mapping.pipeline import MappingPipeline, level_pose
from roversim.mapping.rockmap import RockMap, detect_rocks
from roversim.rover.drive import HEADING_GAIN_PER_S, TIMEOUT_FACTOR, drive_straight, scenario_stations
from roversim.sim import build_simulation
from roversim.versions import versions


def mast_point(scen: Scenario) -> tuple[float, float, float]:
    """The camera head in the base frame: capture stations are triggered on its progress."""
    return (scen.camera.mast_x_m, 0.0, scen.camera.mast_height_m)


@dataclass
class Traversal:
    """What a drive produced (the world itself is closed when the drive ends)."""

    scen: Scenario
    log: Any                      # roversim.rover.DriveLog
    summary: dict[str, Any]       # the drive summary (drive.json)
    field: Any                    # RockField
    meshes: list
    scene: tuple[np.ndarray, np.ndarray, np.ndarray]
    capture: StationCapture | None = None
    spacing_odom_m: float | None = None
    stations_m: list[float] = field(default_factory=list)
    pipeline: MappingPipeline | None = None
    timings_s: dict[str, float] = field(default_factory=dict)


def drive(scen: Scenario, *, capture: bool = True,
          on_progress: Callable[[float], None] | None = None,
          online: "OnlineMapping | None" = None) -> Traversal:
    """Build the scenario's simulation (:func:`roversim.sim.build_simulation`), drive
    straight, capture a local map at every station.

    ``on_progress(odometry_m)`` is called after every control step (for a progress bar).
    ``online`` (an :class:`OnlineMapping`) registers and fuses each map as it is captured and
    keeps the points of only the latest few (a long drive in bounded memory).

    Stations come from ``drive.stations_m``, or with ``capture`` they are spaced for
    ``localmap.target_overlap`` and stretched by 1 / (1 - expected slip), because stations are
    odometry distances (``roversim.mapping.capture.plan_stations``).
    """
    dc = scen.drive
    with build_simulation(scen) as s:
        cap = StationCapture.for_world(s.world, scen, ignore_bodies=[s.rover.body_id]) \
            if capture else None
        if cap is not None and online is not None:
            cap.stream(online.add, online.keep_last, online.out_dir)
        stations, spacing = scenario_stations(scen), None
        if capture and not stations:
            spacing, stations = plan_stations(scen.camera, scen.localmap, dc.distance_m,
                                              s.rover.rest_height_m,
                                              scenario_planned_slip(scen))
        t0 = time.perf_counter()
        d0 = s.rover.odom_distance_m
        on_step = None if on_progress is None else \
            (lambda rover: on_progress(rover.odom_distance_m - d0))
        log = drive_straight(s.world, s.rover, dc.distance_m, dc.speed_mps,
                             stations_m=stations, on_station=cap, on_step=on_step,
                             heading_hold=dc.heading_hold, heading_gain_per_s=HEADING_GAIN_PER_S,
                             settle_s=dc.settle_s, timeout_factor=TIMEOUT_FACTOR,
                             station_point_base=mast_point(scen) if cap else None)
        drive_s = time.perf_counter() - t0  # the drive's own time: not the online mapping's
        if online is not None:
            drive_s -= online.registration_s + online.fusion_s
        rover = s.rover
        summary = log.summary()
        summary.update({
            "scenario": scen.name,
            "seed": scen.seed,
            "slip_model": scen.slip.model_dump(),
            "odometry_model": scen.odometry.model_dump(),
            "gravity_body": scen.world.gravity_body,
            "start_pose": s.start_pose.tolist(),
            "rover": {"urdf": str(rover.body.urdf), "mass_kg": rover.mass_kg,
                      "wheel_radius_m": rover.wheel_radius_m, "rest_height_m": rover.rest_height_m,
                      "wheels": len(rover.body.layout.drive)},
            "timings_s": {**{k: round(v, 3) for k, v in s.timings_s.items()},
                          "drive": round(drive_s, 3)},
            "realtime_factor": log.duration_s / drive_s if drive_s > 0 else None,
            "versions": versions(),
        })
        if cap is not None:
            summary["local_maps"] = {**cap.summary(), "spacing_odom_m": spacing,
                                     "target_overlap": scen.localmap.target_overlap,
                                     "stations_m": stations}
        trav = Traversal(scen, log, summary, s.field, s.meshes, s.world.scene, cap, spacing,
                         stations, timings_s={**s.timings_s, "drive": drive_s})
    return trav


def register_maps(trav: Traversal, reg_cfg=None,  # noqa: ANN001
                  on_map: Callable[[int], None] | None = None,
                  mapping: Any = None) -> MappingPipeline:
    """Register the traversal's local maps in order (each onto the previous, or a window, from
    odometry) with ``reg_cfg`` and the ``mapping`` section (defaults: the scenario's);
    ``on_map(k)`` is called after the k-th map is placed."""
    if trav.capture is None:
        raise ValueError("the traversal captured no local maps")
    cfg = trav.scen.registration if reg_cfg is None else reg_cfg
    t0 = time.perf_counter()
    planned = scenario_planned_slip(trav.scen)
    pipe = MappingPipeline.from_config(cfg, trav.scen.mapping if mapping is None else mapping,
                                       seed=trav.scen.seed,
                                       expected_slip=planned, camera_cfg=trav.scen.camera)
    for k, lm in enumerate(trav.capture.maps):
        pipe.add(lm)
        if on_map is not None:
            on_map(k)
    trav.pipeline = pipe
    trav.timings_s["registration"] = time.perf_counter() - t0
    return pipe


def odometry_only(trav: Traversal) -> MappingPipeline:
    """The traversal's local maps placed by odometry alone (no registration): its corrected
    poses are the odometry poses, for a paired "no registration" baseline of the same drive."""

    if trav.capture is None:
        raise ValueError("the traversal captured no local maps")
    pipe = MappingPipeline(reg_cfg=None, seed=trav.scen.seed)
    for lm in trav.capture.maps:
        pipe.maps.append(lm)
        pipe.corrected_level.append(level_pose(lm, "odom"))
    return pipe


def map_rmse(trav: Traversal, pipe: MappingPipeline, which: str = "corrected"):  # noqa: ANN201
    """(global map, its error against the true scene) with the ``which`` poses
    (``roversim.mapping.gridmap.map_error``: RMSE over observed cells)."""

    grid = pipe.global_map(trav.scen.gridmap, which)
    return grid, map_error(grid, trav.scene)


@dataclass(frozen=True)
class ScoredMap:
    """One pose source's map on the score's lattice, its rock layer and its score."""

    grid: GridMap
    rocks: RockMap
    score: MapScore
    truth: TrueMap
    area: np.ndarray  # the scored cells (bool, the grid's shape)


class OnlineMapping:
    """The mapping pipeline run while the rover drives: each local map is registered as it is
    captured (:meth:`MappingPipeline.add`), scored against the truth of its pair, and fused into
    growing global maps (``roversim.mapping.gridmap.GrowingGridMap``) of the corrected, odometry
    and true poses, at the global map's and the map score's resolutions; only the latest maps
    keep their points (the registration's target window and the new one), so memory grows with
    the area covered, not with the drive. The results equal the batch path's
    (:func:`register_maps` after :func:`drive`, then :func:`map_rmse` and :func:`map_scores`)
    cell for cell."""

    def __init__(self, scen: Scenario, out_dir: Any = None) -> None:
        self.scen = scen
        self.out_dir = out_dir
        self.pipe = MappingPipeline.from_config(scen.registration, scen.mapping, seed=scen.seed,
                                                expected_slip=scenario_planned_slip(scen),
                                                camera_cfg=scen.camera)
        m = scen.mapping
        self.keep_last = (m.window_maps if m.registration_target == "window" else 1) + 1
        res_g, res_s = scen.gridmap.resolution_m, scen.map_score.resolution_m
        self.grids = {**{(w, "map"): GrowingGridMap(res_g) for w in ("corrected", "odom", "true")},
                      **{(w, "score"): GrowingGridMap(res_s) for w in ("corrected", "odom", "true")}}
        self.pairs: list[PairRecord] = []
        self.registration_s = 0.0
        self.fusion_s = 0.0

    def add(self, lm: LocalMap) -> None:
        t0 = time.perf_counter()
        est = self.pipe.add(lm)
        if est is not None:
            self.pairs.append(score_pair(self.pipe.maps[-2], lm, est))
        t1 = time.perf_counter()
        k = len(self.pipe.maps) - 1
        poses = {"corrected": self.pipe.corrected_base_pose(k), "odom": lm.T_world_base("odom"),
                 "true": lm.T_world_base("true")}
        world = {w: transform_points(T, lm.points) for w, T in poses.items()}
        for (w, _), g in self.grids.items():
            g.fuse(world[w])
        self.registration_s += t1 - t0
        self.fusion_s += time.perf_counter() - t1

    def global_map(self, which: str = "corrected") -> GridMap:
        """The global map of ``which`` poses (``corrected``, ``odom`` or ``true``: the map's
        floor, what the sensor gives with perfect poses), as :meth:`MappingPipeline.global_map`
        would fuse it."""
        return self.grids[(which, "map")].result(margin=0.5)

    def map_scores(self, trav: Traversal) -> dict[str, "ScoredMap"]:
        """:func:`map_scores` from the growing score grids."""
        cfg = self.scen.map_score
        true = self.grids[("true", "score")]
        box = (true.lo[0], true.hi[0], true.lo[1], true.hi[1]) if cfg.area_m is None else None
        frame = _frame(trav, box, None if box is None else true.grid.cropped(box).observed)
        return {w: _scored(trav, frame, self.grids[(w, "score")].grid.cropped(frame.box))
                for w in ("corrected", "odom", "true")}


@dataclass(frozen=True)
class ScoreFrame:
    """What every map of one drive is scored on: the lattice's box, the scored cells and the
    truth there (``roversim.mapping.map_score``)."""

    box: tuple[float, float, float, float]
    area: np.ndarray
    truth: TrueMap


def score_frame(trav: Traversal, pipe: MappingPipeline) -> ScoreFrame:
    """The drive's score frame: the box ``map_score.area_m`` (every cell scored) or, unset, the
    cells the maps placed by the true poses observe (the box around them). It depends on the
    drive only, so every method's map is scored on the same cells."""
    cfg = trav.scen.map_score
    pts = [m.points for m in pipe.maps]
    if cfg.area_m is not None:
        return _frame(trav, None, None)
    box = extent_of(pts, pipe.poses("true"), margin=0.0)
    return _frame(trav, box, _fused(pts, pipe.poses("true"), box, cfg.resolution_m).observed)


def _frame(trav: Traversal, box: tuple[float, float, float, float] | None,
           area: np.ndarray | None) -> ScoreFrame:
    """The frame over ``box`` and its scored cells ``area``; None: ``map_score.area_m``, every
    cell of it."""
    cfg = trav.scen.map_score
    if box is None:
        box = cfg.area_m
        area = np.ones(GridMap.empty(box, cfg.resolution_m).shape, bool)
    truth = true_map(trav.scene, trav.field.diameter, trav.field.ground.height_at,
                     GridMap.empty(box, cfg.resolution_m), cfg.rock_min_diameter_m,
                     cfg.rock_min_height_m)
    return ScoreFrame(box, area, truth)


def _fused(pts: list[np.ndarray], poses: list[np.ndarray],
           box: tuple[float, float, float, float], resolution: float) -> GridMap:
    g = GridMap.empty(box, resolution)
    g.fuse_maps(pts, poses)
    return g


def scored_map(trav: Traversal, frame: ScoreFrame, pipe: MappingPipeline,
               which: str = "corrected") -> ScoredMap:
    """The map fused from ``pipe``'s ``which`` poses on ``frame``, its rocks and its score."""
    cfg = trav.scen.map_score
    return _scored(trav, frame, _fused([m.points for m in pipe.maps], pipe.poses(which),
                                       frame.box, cfg.resolution_m))


def _scored(trav: Traversal, frame: ScoreFrame, grid: GridMap) -> ScoredMap:
    cfg = trav.scen.map_score
    rocks = detect_rocks(grid, cfg.rock_min_height_m, cfg.ground_block_m)
    return ScoredMap(grid, rocks, score_map(grid, rocks.flag, frame.truth, cfg.tolerance_m,
                                            frame.area), frame.truth, frame.area)


def map_scores(trav: Traversal, pipe: MappingPipeline,
               which: tuple[str, ...] = ("corrected", "odom", "true")) -> dict[str, ScoredMap]:
    """The Lunar Autonomy Challenge's map score (``roversim.mapping.map_score``) of the maps
    fused from each of ``which`` poses, on one frame (:func:`score_frame`)."""
    frame = score_frame(trav, pipe)
    return {w: scored_map(trav, frame, pipe, w) for w in which}


def final_errors(pipe: MappingPipeline) -> dict[str, float]:
    """Horizontal position and heading error of the last map's pose: odometry and corrected."""
    out: dict[str, float] = {}
    if not pipe.maps:
        return out
    T_true = pipe.maps[-1].T_world_base("true")
    for which in ("odom", "corrected"):
        T = pipe.poses(which)[-1]
        dyaw = math.atan2(T[1, 0], T[0, 0]) - math.atan2(T_true[1, 0], T_true[0, 0])
        dyaw = (dyaw + math.pi) % (2 * math.pi) - math.pi
        name = "odometry" if which == "odom" else "corrected"
        out[f"final_position_error_{name}_m"] = float(math.hypot(T[0, 3] - T_true[0, 3],
                                                                 T[1, 3] - T_true[1, 3]))
        out[f"final_heading_error_{name}_deg"] = abs(math.degrees(dyaw))
    return out
