"""Rock constellations: candidate poses from pairs of rocks seen in both maps.

On a plain with few rocks a height-grid correlation is decided by a handful of cells, and a
wrong yaw often scores as well as the true one; yet two rocks seen by both maps fix x, y and the
heading exactly (the segment between them must land on its counterpart). This is rock-landmark
matching as planetary rovers have done it (Li, Di, Howard et al. 2007, "Rock modeling and
matching for autonomous long-range Mars rover localization", J. Field Robotics 24(3)): each map's
rock points are grouped into rocks (connected cells), every pair of source rocks is matched to
every target pair of nearly the same separation, each match gives a 2D rigid pose, and a pose is
scored by how many rocks it lays on a counterpart. Poses outside the prior (odometry's yaw within
``yaw_range_deg`` and position within ``max_offset_m``) are discarded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from roversim.geometry import rot_z

CELL_M = 0.05  # rock points are grouped on cells of this size (8-connected) ...
MIN_ROCK_POINTS = 5  # ... a group of fewer points is noise, not a rock
MAX_ROCKS = 30  # the largest rocks of each map are matched
MIN_SEPARATION_M = 0.3  # a pair of rocks closer than this fixes no heading
DISTANCE_TOL_M = 0.08  # two pairs match when their separations differ by less than this
INLIER_M = 0.12  # a rock lies on its counterpart when their centres are this close
CHUNK = 2048  # poses scored at once (bounds the distance table to 2048 x 30 x 30 values)


@dataclass(frozen=True)
class Rocks:
    """Rock centres (m, (n, 2)) and sizes (points per rock), largest first."""

    xy: np.ndarray
    size: np.ndarray


def rocks(points: np.ndarray, cell_m: float = CELL_M, min_points: int = MIN_ROCK_POINTS,
          max_rocks: int = MAX_ROCKS) -> Rocks:
    """Group rock points (already separated from the ground) into rocks: connected cells."""
    p = np.asarray(points, float)
    if len(p) == 0:
        return Rocks(np.zeros((0, 2)), np.zeros(0, int))
    ij = np.floor(p[:, :2] / cell_m).astype(np.int64)
    lo = ij.min(axis=0)
    ij -= lo
    shape = tuple(int(v) + 1 for v in ij.max(axis=0))
    occ = np.zeros(shape, bool)
    occ[ij[:, 0], ij[:, 1]] = True
    labels, n = ndimage.label(occ, structure=np.ones((3, 3), bool))
    lab = labels[ij[:, 0], ij[:, 1]] - 1
    cnt = np.bincount(lab, minlength=n)
    sx = np.bincount(lab, weights=p[:, 0], minlength=n)
    sy = np.bincount(lab, weights=p[:, 1], minlength=n)
    keep = np.flatnonzero(cnt >= min_points)
    keep = keep[np.argsort(-cnt[keep], kind="stable")][:max_rocks]
    xy = np.stack([sx[keep] / cnt[keep], sy[keep] / cnt[keep]], axis=1)
    return Rocks(xy, cnt[keep])


def _pairs(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i, j = np.triu_indices(len(xy), 1)
    d = np.hypot(*(xy[j] - xy[i]).T)
    keep = d >= MIN_SEPARATION_M
    return i[keep], j[keep], d[keep]


def _consensus(rs: Rocks, rt: Rocks, c: np.ndarray, s: np.ndarray, t: np.ndarray
               ) -> np.ndarray:
    """Per pose (cos, sin, shift): the source rocks it lays within ``INLIER_M`` of a target
    rock, each counted by the square root of its points."""
    X = rs.xy[None, :, :]
    px = c[:, None] * X[..., 0] - s[:, None] * X[..., 1] + t[:, 0:1]
    py = s[:, None] * X[..., 0] + c[:, None] * X[..., 1] + t[:, 1:2]
    d2 = ((px[..., None] - rt.xy[None, None, :, 0]) ** 2
          + (py[..., None] - rt.xy[None, None, :, 1]) ** 2)
    hit = d2.min(axis=2) < INLIER_M ** 2
    return (hit * np.sqrt(rs.size)[None, :]).sum(axis=1)


def candidates(source: np.ndarray, target: np.ndarray, T0: np.ndarray, *,
               yaw_range_deg: float, max_offset_m: float, count: int = 3) -> list[np.ndarray]:
    """Up to ``count`` distinct corrections of ``T0`` (4x4 poses, best first) from rock pairs;
    ``source`` and ``target`` are rock points in their own frames. Empty when fewer than two
    rocks in either map or no pair match lies within the prior."""
    moved = source @ T0[:3, :3].T + T0[:3, 3]
    rs, rt = rocks(moved), rocks(target)
    if len(rs.xy) < 2 or len(rt.xy) < 2:
        return []
    si, sj, sd = _pairs(rs.xy)
    ti, tj, td = _pairs(rt.xy)
    if len(sd) == 0 or len(td) == 0:
        return []
    # every (source pair, target pair) of nearly equal separation, both orientations
    a, b = np.meshgrid(np.arange(len(sd)), np.arange(len(td)), indexing="ij")
    close = np.abs(sd[:, None] - td[None, :]) < DISTANCE_TOL_M
    a, b = a[close], b[close]
    if len(a) == 0:
        return []
    p0 = np.concatenate([rs.xy[si[a]], rs.xy[si[a]]])
    p1 = np.concatenate([rs.xy[sj[a]], rs.xy[sj[a]]])
    q0 = np.concatenate([rt.xy[ti[b]], rt.xy[tj[b]]])
    q1 = np.concatenate([rt.xy[tj[b]], rt.xy[ti[b]]])
    vs, vt = p1 - p0, q1 - q0
    yaw = np.arctan2(vt[:, 1], vt[:, 0]) - np.arctan2(vs[:, 1], vs[:, 0])
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    c, s = np.cos(yaw), np.sin(yaw)
    ms, mt = 0.5 * (p0 + p1), 0.5 * (q0 + q1)
    # correction: x -> R x + t, mapping the source pair's midpoint onto the target's
    t = mt - np.stack([c * ms[:, 0] - s * ms[:, 1], s * ms[:, 0] + c * ms[:, 1]], axis=1)
    origin = T0[:2, 3]
    moved_origin = np.stack([c * origin[0] - s * origin[1], s * origin[0] + c * origin[1]], 1) + t
    shift = np.hypot(*(moved_origin - origin).T)
    ok = (np.abs(yaw) <= np.deg2rad(yaw_range_deg)) & (shift <= max_offset_m)
    if not ok.any():
        return []
    yaw, t, c, s = yaw[ok], t[ok], c[ok], s[ok]
    # consensus: rocks of the source laid within INLIER_M of a target rock, weighted by size
    # (in chunks of hypotheses: the distance table is hypotheses x source x target rocks)
    score = np.concatenate([_consensus(rs, rt, c[k:k + CHUNK], s[k:k + CHUNK], t[k:k + CHUNK])
                            for k in range(0, len(yaw), CHUNK)])
    order = np.argsort(-score, kind="stable")
    out: list[np.ndarray] = []
    chosen: list[tuple[float, np.ndarray]] = []
    for k in order:
        if len(out) >= count or score[k] <= 0:
            break
        if any(abs(yaw[k] - y_) < np.deg2rad(1.0) and np.hypot(*(t[k] - t_)) < 0.1
               for y_, t_ in chosen):
            continue
        chosen.append((float(yaw[k]), t[k]))
        C = np.eye(4)
        C[:3, :3] = rot_z(float(yaw[k]))
        C[0, 3], C[1, 3] = t[k]
        out.append(C @ T0)
    return out
