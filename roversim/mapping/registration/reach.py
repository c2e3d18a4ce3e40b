"""How far a local map reaches, and the source points beyond the target's reach.

A stereo map ends where the matcher's range window ends. On a forward drive the rear map
(the target) ends inside the front one (the source), so a rock straddling the rear map's far
edge is seen whole by the front map and cut by the rear one. Overlap estimation keeps every
source point within its threshold (5 cm) of a target point, so a band of the front map's rock
that has no counterpart stays in and pulls the pose towards the cut (on a tuning pair: a 36 cm
rock seen by 548 source and 88 target points held the refinement 8 cm / 0.8 deg off the truth
when it started there). Correspondences on a scan's boundary are the classic source of this
bias, and leaving them out is the classic cure (Turk & Levoy, "Zippered polygon meshes from
range images", SIGGRAPH 1994; Rusinkiewicz & Levoy, "Efficient variants of the ICP
algorithm", 3DIM 2001).

The edge is taken from the map itself, not from a camera model: :class:`Reach` holds, per
azimuth sector around the map's frame origin, the farthest horizontal distance of its points
(ground included). :func:`within_reach` keeps the points, given in that map's frame, at least a
margin short of it (stereo maps end in noise). Only the far edge is cut, and only from the
source: cutting each map to the other's near edge and field of view as well lost as many
tuning pairs as it saved (docs/registration.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SECTOR_DEG = 1.0  # azimuth sectors: 10 cm of arc at 6 m
SECTORS = int(round(360.0 / SECTOR_DEG))


@dataclass(frozen=True)
class Reach:
    """The farthest horizontal distance (m) of a map's points per ``SECTOR_DEG`` azimuth
    sector around its frame origin (-inf where a sector holds no point)."""

    far_m: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray) -> "Reach":
        """The reach of ``(N, 3)`` points in their own frame."""
        k, r = _sector_range(points)
        far = np.full(SECTORS, -np.inf)
        np.maximum.at(far, k, r)
        return cls(far)


def _sector_range(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's azimuth sector and horizontal distance from the frame origin."""
    x, y = points[:, 0], points[:, 1]
    k = np.floor((np.arctan2(y, x) + np.pi) / np.radians(SECTOR_DEG)).astype(np.int64)
    return np.minimum(k, SECTORS - 1), np.hypot(x, y)


def within_reach(points: np.ndarray, reach: Reach, margin_m: float) -> np.ndarray:
    """Mask of ``points`` (in the frame ``reach`` was taken in) at least ``margin_m`` short of
    the farthest point of their sector (False in a sector the map does not cover)."""
    k, r = _sector_range(points)
    return r <= reach.far_m[k] - margin_m


__all__ = ["Reach", "SECTORS", "SECTOR_DEG", "within_reach"]
