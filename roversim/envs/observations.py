"""What the agent observes, in seven modes: the same readings, shaped for different learners.

The task (:mod:`roversim.envs.task`) produces one set of readings per step (:class:`Readings`:
the elevation patch in metres with its known-cell mask, the goal in the believed rover frame,
odometry speed, gyro yaw rate, inclinometer attitude and the fraction of the time limit left);
:class:`Observer` turns them into the observation of the environment's ``observation`` mode.
Every mode passes Gymnasium's and Stable-Baselines3's environment checkers without a warning:
a library takes a ``uint8`` channel-first array with bounds 0-255 as an image (a CNN) and
every other array as a flat vector (an MLP).

- ``"image"`` (default), a ``Dict``: ``elevation`` ``uint8`` (2, n, n), channel 0 the height
  above the believed wheel plane coded as ``IMAGE_ZERO + round(h / IMAGE_STEP_M)`` (1 cm per
  level, 128 = the wheel plane, heights clipped to [-1.28, 1.27] m; unknown cells 128),
  channel 1 the mask (255 known, 0 not); ``goal`` (2,) m, ``speed`` (1,) m/s, ``yaw_rate``
  (1,) rad/s, ``attitude`` (2,) rad, ``time_left`` (1,) in [0, 1], all ``float32``.
  :func:`decode_image_heights` gives metres back.
- ``"metric"``, a ``Dict``: the same keys with ``elevation`` ``float32`` in metres (heights,
  0 where unknown, then the mask 0/1), flattened to (2 n n,) so that a library takes it for a
  vector; ``elevation.reshape(2, n, n)`` restores the patch.
- ``"compact"``, a ``Box`` (``STATE_SIZE + SECTORS``,) ``float32``: the state vector below,
  then for each of ``SECTORS`` = 16 sectors of 22.5 degrees around the rover (sector 0
  centred dead ahead, counter-clockwise, i.e. to the left) the distance (m) from the rover's
  centre to the nearest known patch cell higher than ``HIT_ROCK_HEIGHT_M`` (0.15 m, the
  collision height) above the wheel plane, ``SECTOR_RANGE_M`` (3 m) when there is none
  nearer; the patch reaches only ``PATCH_BEHIND_M`` (1.6 m) behind the rover, so the rear
  sectors see no farther than that. The polar obstacle histogram of the vector-field
  histogram method (Borenstein & Koren 1991) reduced to its nearest obstacle per sector.
- ``"clearance"``, the same ``Box`` as ``compact`` with each sector's number measured from the
  rover's footprint instead of its centre: the clearance (m) between the rectangle over the
  wheels' outer edges (``Readings.footprint``) and the sector's nearest tall cell centre, 0 for
  a cell over the footprint. Sectors still split the bearings from the centre. From the centre
  0.6 m at the side is a wheel touching and 0.6 m ahead is room; from the footprint one number
  means the same room in every direction (the rear sectors see at most 1.6 m less the half
  length behind).
- ``"corridor"``, the same ``Box`` as ``compact`` with each of the 16 numbers the free length
  (m) of a straight corridor along the sector's centre heading (0, 22.5, ... degrees): how far
  the rover could drive that way after turning to it on the spot. The corridor runs from the
  rover's centre along the heading, ``CORRIDOR_MARGIN_M`` (0.2 m) wider than the footprint on
  each side; its free length is the distance along it to the nearest known tall cell centre
  in it, less the footprint's half length, 0 for a cell beside or over the footprint, capped
  at ``SECTOR_RANGE_M``. The heuristic agent's corridor test (:mod:`roversim.envs.agents`)
  made an observation: a sector's nearest rock may lie off to its side, out of the way, while
  a corridor says whether the heading is drivable. The sweep of turning on the spot is not
  checked; the rear corridors see at most 1.6 m less the half length.
- ``"steering"``, a ``Box`` (``STATE_SIZE + SECTORS + 3``,): the ``corridor`` numbers, then
  the steering direction the map suggests, ``[cos(delta), sin(delta), free length]``: of
  ``STEERING_HEADINGS`` = 48 corridors (every 7.5 degrees, measured as the ``corridor`` ones),
  ``delta`` is the clear one nearest the goal's bearing (clear: free for the range, or for the
  goal's distance when the goal is nearer); when none is clear, the one free the longest
  (then nearest the goal). The vector-field-histogram rule of steering into the free valley
  nearest the target direction (Borenstein & Koren 1991), as the heuristic agent steers; the
  policy still chooses speed and turn rate, and may ignore it.
- ``"state"``, a ``Box`` (``STATE_SIZE``,) ``float32``: the map left out (the control of a
  blind agent), ``[goal_x, goal_y, goal_distance, cos(bearing), sin(bearing), speed,
  yaw_rate, roll, pitch, time_left]`` (m, m, m, -, -, m/s, rad/s, rad, rad, -).

``time_left`` is 1 at the start and 0 at the time limit: with it the truncation at the limit
is part of the state (Pardo et al. 2018, "Time limits in reinforcement learning", ICML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from roversim.envs.config import HIT_ROCK_HEIGHT_M, PATCH_HEIGHT_CLIP_M
from roversim.geometry import rectangle_distance

MODES = ("image", "metric", "compact", "clearance", "corridor", "steering", "state")
SECTOR_MODES = ("compact", "clearance", "corridor", "steering")
CORRIDOR_MODES = ("corridor", "steering")
IMAGE_STEP_M = 0.01
IMAGE_ZERO = 128
SECTORS = 16
SECTOR_RANGE_M = 3.0
CORRIDOR_MARGIN_M = 0.2
STEERING_HEADINGS = 48
STATE_KEYS = ("goal_x", "goal_y", "goal_distance", "cos_bearing", "sin_bearing", "speed",
              "yaw_rate", "roll", "pitch", "time_left")
STATE_SIZE = len(STATE_KEYS)


@dataclass
class Readings:
    """One step's readings, before they are shaped into an observation."""

    patch: np.ndarray      # (2, n, n) float32: heights (m, 0 where unknown), mask 0/1
    goal: np.ndarray       # (2,) the goal in the believed rover frame (m)
    speed: float           # m/s
    yaw_rate: float        # rad/s
    attitude: np.ndarray   # (2,) roll, pitch (rad)
    time_left: float       # fraction of the time limit left, in [0, 1]
    footprint: tuple[float, float] = (0.0, 0.0)  # rover half length, half width (m)


def encode_image_heights(heights_m: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Heights (m) and a known mask -> the ``uint8`` (2, n, n) image of the ``image`` mode."""
    code = np.rint(heights_m / IMAGE_STEP_M) + IMAGE_ZERO
    code[~known] = IMAGE_ZERO
    out = np.empty((2,) + heights_m.shape, np.uint8)
    out[0] = np.clip(code, 0, 255)
    out[1] = np.where(known, 255, 0)
    return out


def decode_image_heights(elevation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``image`` mode's ``elevation`` -> heights (m, float32; 0 where unknown) and mask."""
    e = np.asarray(elevation)
    known = e[1] > 127
    h = (e[0].astype(np.float32) - IMAGE_ZERO) * np.float32(IMAGE_STEP_M)
    return np.where(known, h, np.float32(0.0)), known


def patch_from_observation(obs: dict, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Heights (m) and known mask of the patch in an ``image`` or ``metric`` observation."""
    e = np.asarray(obs["elevation"])
    if e.dtype == np.uint8:
        return decode_image_heights(e)
    p = e.reshape(2, cells, cells)
    return p[0], p[1] > 0.5


class SectorRanges:
    """Nearest obstacle per polar sector around the rover, from the patch: its distance from
    the centre (``compact``) or its clearance from a footprint rectangle (``clearance``)."""

    def __init__(self, local_xy: np.ndarray, sectors: int = SECTORS,
                 range_m: float = SECTOR_RANGE_M, obstacle_m: float = HIT_ROCK_HEIGHT_M) -> None:
        x, y = local_xy[:, 0], local_xy[:, 1]
        width = 2.0 * math.pi / sectors
        sector = np.floor(((np.arctan2(y, x) + 0.5 * width) % (2.0 * math.pi)) / width)
        sector = np.minimum(sector.astype(np.int64), sectors - 1)
        self.order = np.argsort(sector, kind="stable")
        counts = np.bincount(sector, minlength=sectors)
        if np.any(counts == 0):
            raise ValueError("the patch is too small to hold a cell in every sector")
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.x, self.y = x[self.order], y[self.order]
        self.range_m, self.obstacle_m = float(range_m), float(obstacle_m)
        self._dist: dict[tuple[float, float], np.ndarray] = {}

    def distances(self, footprint: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Each cell's clearance from the footprint (half length, half width), capped at the
        range, in the sectors' order (kept per footprint: a rover keeps its size)."""
        key = (float(footprint[0]), float(footprint[1]))
        d = self._dist.get(key)
        if d is None:
            gap = np.maximum(rectangle_distance(self.x, self.y, *key), 0.0)
            d = self._dist[key] = np.minimum(gap, self.range_m)
        return d

    def __call__(self, heights: np.ndarray, known: np.ndarray,
                 footprint: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        obst = (known & (heights > self.obstacle_m)).ravel()[self.order]
        d = np.where(obst, self.distances(footprint), self.range_m)
        return np.minimum.reduceat(d, self.starts)


class CorridorRanges:
    """Free length of a straight corridor as wide as the footprint plus a margin on each side,
    along each sector's centre heading, from the patch (the ``corridor`` mode)."""

    def __init__(self, local_xy: np.ndarray, sectors: int = SECTORS,
                 range_m: float = SECTOR_RANGE_M, margin_m: float = CORRIDOR_MARGIN_M,
                 obstacle_m: float = HIT_ROCK_HEIGHT_M) -> None:
        self.x, self.y = local_xy[:, 0].astype(float), local_xy[:, 1].astype(float)
        self.headings = 2.0 * math.pi / sectors * np.arange(sectors)
        self.range_m, self.margin_m = float(range_m), float(margin_m)
        self.obstacle_m = float(obstacle_m)
        self._cells: dict[tuple[float, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def cells(self, footprint: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The cells of every corridor (indices, free lengths to them, each corridor's start
        in those arrays), kept per footprint."""
        key = (float(footprint[0]), float(footprint[1]))
        got = self._cells.get(key)
        if got is None:
            half_len, half_wid = key
            idx, length, starts = [], [], []
            for th in self.headings:
                along = math.cos(th) * self.x + math.sin(th) * self.y
                lateral = -math.sin(th) * self.x + math.cos(th) * self.y
                inside = np.flatnonzero((np.abs(lateral) <= half_wid + self.margin_m)
                                        & (along >= 0.0) & (along < half_len + self.range_m))
                if inside.size == 0:
                    raise ValueError("the patch is too small to hold a cell in every corridor")
                starts.append(sum(a.size for a in idx))
                idx.append(inside)
                length.append(np.clip(along[inside] - half_len, 0.0, self.range_m))
            got = self._cells[key] = (np.concatenate(idx), np.concatenate(length),
                                      np.asarray(starts, np.int64))
        return got

    def __call__(self, heights: np.ndarray, known: np.ndarray,
                 footprint: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        idx, length, starts = self.cells(footprint)
        obst = (known & (heights > self.obstacle_m)).ravel()[idx]
        return np.minimum.reduceat(np.where(obst, length, self.range_m), starts)


def steering(free_m: np.ndarray, headings: np.ndarray, goal_bearing: float, goal_distance: float,
             range_m: float = SECTOR_RANGE_M) -> tuple[float, float]:
    """The ``steering`` mode's suggestion from corridor free lengths: (heading, free length) of
    the clear corridor nearest the goal's bearing, or of the longest-free one if none is clear."""
    err = np.abs((headings - goal_bearing + math.pi) % (2.0 * math.pi) - math.pi)
    clear = free_m >= min(range_m, goal_distance)
    if clear.any():
        k = int(np.argmin(np.where(clear, err, np.inf)))
    else:
        k = int(np.lexsort((err, -free_m))[0])
    return float(headings[k]), float(free_m[k])


class Observer:
    """The observation space of a mode and the observation of each step's readings."""

    def __init__(self, mode: str, cells: int, local_xy: np.ndarray, goal_bound: float,
                 speed_bound: float, yaw_rate_bound: float) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown observation mode {mode!r}; allowed: {', '.join(MODES)}")
        self.mode, self.n = mode, int(cells)
        self.goal_bound, self.speed_bound = float(goal_bound), float(speed_bound)
        self.yaw_rate_bound = float(yaw_rate_bound)
        self.sectors: SectorRanges | CorridorRanges | None = None
        self.fine = CorridorRanges(local_xy, STEERING_HEADINGS) if mode == "steering" else None
        if mode in CORRIDOR_MODES:
            self.sectors = CorridorRanges(local_xy)
        elif mode in SECTOR_MODES:
            self.sectors = SectorRanges(local_xy)
        self.space = self._space()

    # --- spaces ---------------------------------------------------------------------------------

    def _vectors(self) -> dict[str, spaces.Box]:
        f32 = np.float32
        return {
            "goal": spaces.Box(-self.goal_bound, self.goal_bound, (2,), f32),
            "speed": spaces.Box(-self.speed_bound, self.speed_bound, (1,), f32),
            "yaw_rate": spaces.Box(-self.yaw_rate_bound, self.yaw_rate_bound, (1,), f32),
            "attitude": spaces.Box(-math.pi, math.pi, (2,), f32),
            "time_left": spaces.Box(0.0, 1.0, (1,), f32),
        }

    def _state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        g, v, w = self.goal_bound, self.speed_bound, self.yaw_rate_bound
        high = np.array([g, g, g, 1, 1, v, w, math.pi, math.pi, 1], np.float32)
        low = -high
        low[2] = low[-1] = 0.0
        return low, high

    def _space(self) -> spaces.Space:
        n = self.n
        if self.mode == "image":
            return spaces.Dict({"elevation": spaces.Box(0, 255, (2, n, n), np.uint8),
                                **self._vectors()})
        if self.mode == "metric":
            hc = PATCH_HEIGHT_CLIP_M
            low = np.concatenate([np.full(n * n, -hc), np.zeros(n * n)]).astype(np.float32)
            high = np.concatenate([np.full(n * n, hc), np.ones(n * n)]).astype(np.float32)
            return spaces.Dict({"elevation": spaces.Box(low, high, dtype=np.float32),
                                **self._vectors()})
        low, high = self._state_bounds()
        if self.mode in SECTOR_MODES:
            low = np.concatenate([low, np.zeros(SECTORS, np.float32)])
            high = np.concatenate([high, np.full(SECTORS, SECTOR_RANGE_M, np.float32)])
        if self.mode == "steering":
            low = np.concatenate([low, np.array([-1.0, -1.0, 0.0], np.float32)])
            high = np.concatenate([high, np.array([1.0, 1.0, SECTOR_RANGE_M], np.float32)])
        return spaces.Box(low, high, dtype=np.float32)

    # --- observations -----------------------------------------------------------------------

    def _state(self, r: Readings) -> np.ndarray:
        gx, gy = (float(v) for v in r.goal)
        d = math.hypot(gx, gy)
        b = math.atan2(gy, gx)
        roll, pitch = (float(a) for a in r.attitude)
        return np.array([gx, gy, min(d, self.goal_bound), math.cos(b), math.sin(b), r.speed,
                         r.yaw_rate, roll, pitch, r.time_left], np.float32)

    def observe(self, r: Readings) -> dict[str, np.ndarray] | np.ndarray:
        """The observation (fresh arrays every call: Gymnasium's checker rejects shared ones)."""
        if self.mode in ("image", "metric"):
            f32 = np.float32
            if self.mode == "image":
                elev = encode_image_heights(r.patch[0], r.patch[1] > 0.5)
            else:
                elev = r.patch.reshape(-1).copy()
            return {"elevation": elev, "goal": r.goal.astype(f32),
                    "speed": np.array([r.speed], f32), "yaw_rate": np.array([r.yaw_rate], f32),
                    "attitude": np.asarray(r.attitude, f32).copy(),
                    "time_left": np.array([r.time_left], f32)}
        state = self._state(r)
        if self.mode == "state":
            return state
        foot = r.footprint if self.mode in ("clearance", *CORRIDOR_MODES) else (0.0, 0.0)
        heights, known = r.patch[0], r.patch[1] > 0.5
        parts = [state, self.sectors(heights, known, foot).astype(np.float32)]
        if self.fine is not None:
            heading, free = steering(self.fine(heights, known, foot), self.fine.headings,
                                     math.atan2(float(r.goal[1]), float(r.goal[0])),
                                     math.hypot(float(r.goal[0]), float(r.goal[1])))
            parts.append(np.array([math.cos(heading), math.sin(heading), free], np.float32))
        return np.concatenate(parts)
