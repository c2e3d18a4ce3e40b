"""A map's reach and the cut to it (roversim.mapping.registration.reach), against geometry."""

from __future__ import annotations

import numpy as np

from roversim.config import RegistrationConfig
from roversim.geometry import pose
from roversim.mapping.metrics import pose_error
from roversim.mapping.registration.api import RefineInput, _in_reach, refiner
from roversim.mapping.registration.correspondences import build_tree
from roversim.mapping.registration.reach import Reach, within_reach


def _wedge(r0: float, r1: float, half_deg: float) -> np.ndarray:
    """Flat ground points of a camera wedge: ranges r0..r1 ahead (2 cm steps), +/-half_deg
    (0.1 deg steps)."""
    r, a = np.meshgrid(np.linspace(r0, r1, int(round((r1 - r0) / 0.02)) + 1),
                       np.radians(np.linspace(-half_deg, half_deg, int(round(20 * half_deg)) + 1)))
    return np.column_stack([(r * np.cos(a)).ravel(), (r * np.sin(a)).ravel(), np.zeros(r.size)])


def test_reach_of_a_wedge_is_its_range_in_its_field_of_view() -> None:
    reach = Reach.of(_wedge(1.0, 6.0, 19.95))
    covered = np.isfinite(reach.far_m)
    ahead = reach.far_m.size // 2  # the sector just counter-clockwise of azimuth 0
    assert covered[ahead] and covered[ahead - 1]
    assert np.allclose(reach.far_m[covered], 6.0)
    assert covered.sum() == 40  # 40 one-degree sectors
    pts = np.array([[5.8, 0.1, 0.2], [5.95, 0.1, 0.2], [0.8, 0.0, 0.0], [3.0, 3.0, 0.1],
                    [-3.0, 0.0, 0.0]])
    # inside; within the 10 cm margin of the far edge; near (only the far edge counts);
    # 45 deg off and behind: sectors the map does not cover
    assert within_reach(pts, reach, 0.1).tolist() == [True, False, True, False, False]
    assert within_reach(pts, reach, 0.0).tolist() == [True, True, True, False, False]


def _cap(cx: float, cy: float, radius: float, step: float = 0.01) -> np.ndarray:
    """The surface points of a spherical rock of ``radius`` on the ground, above 5 cm."""
    g = np.arange(-radius, radius + step, step)
    x, y = np.meshgrid(g, g)
    inside = x * x + y * y < radius * radius
    z = radius + np.sqrt(radius * radius - x[inside] ** 2 - y[inside] ** 2) * 0.6
    pts = np.column_stack([x[inside] + cx, y[inside] + cy, z])
    return pts[pts[:, 2] > 0.05]


def test_a_rock_cut_by_the_rear_maps_range_no_longer_pulls_the_pose() -> None:
    """Two maps 1 m apart along x, both reaching 6 m: the rock at 6.1 m from the rear station
    is seen whole by the front map and in part by the rear one. Refined from the truth (the
    identity, noise-free points), the whole maps drift towards the cut; cut to each other's
    reach (the source's points beyond the rear map's far edge left out) they stay within a
    millimetre (both see all that is left the same)."""
    rocks = np.vstack([_cap(2.5, 0.6, 0.15), _cap(3.5, -0.8, 0.2), _cap(4.5, 0.3, 0.12),
                       _cap(6.1, -0.2, 0.3)])
    spacing = 1.0
    horizontal = np.hypot(rocks[:, 0], rocks[:, 1])
    target = rocks[horizontal <= 6.0]  # rear station at the origin
    front = rocks - [spacing, 0.0, 0.0]  # the same rocks in the front station's frame
    source = front[np.hypot(front[:, 0], front[:, 1]) <= 6.0]
    T_true = pose(spacing, 0.0, 0.0)  # source frame -> target frame
    reach_t = Reach.of(np.vstack([_wedge(1.0, 6.0, 22.0), target]))
    whole = RefineInput(source, target, build_tree(target), 3)
    refine = refiner(RegistrationConfig())
    drift = pose_error(refine(whole, T_true).T, T_true)
    cut = _in_reach(whole, T_true, reach_t)
    assert len(cut.source) < len(source)  # the front map's part of the far rock went
    kept = pose_error(refine(cut, T_true).T, T_true)
    assert drift.error_m > 0.01  # the premise: the cut rock pulls the whole maps 17 mm off
    assert kept.error_m < 1e-3 and kept.yaw_error_deg < 0.01
