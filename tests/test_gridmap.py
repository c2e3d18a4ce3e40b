"""Global elevation grid: fusion rules against hand-computed Kalman values, truth rasterisation
against an analytic box, and map error of exact samples of the mesh."""

from __future__ import annotations

import numpy as np

from roversim.geometry import se2
from roversim.mapping.gridmap import GridMap, extent_of, map_error, true_heights
from roversim.terrain.shapes import prism_mesh


def box_scene():
    """Ground square [0, 4]^2 at z = 0 and a 1 x 1 x 0.5 box centred at (2, 2)."""
    gV = np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0]], float)
    gF = np.array([[0, 1, 2], [0, 2, 3]])
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    bV, bF = prism_mesh(sq, 0.5)
    bV = bV + [2.0, 2.0, 0.0]
    return np.vstack([gV, bV]), np.vstack([gF, bF + 4])


def test_repeated_scans_follow_the_kalman_filter():
    g = GridMap.empty((0, 1, 0, 1), 0.1, gate_sigma=2.5, point_sigma_m=0.02)
    pts = np.array([[0.05, 0.05, 0.10]])
    for _ in range(4):
        g.fuse(pts)
    assert g.elevation[0, 0] == 0.10
    assert abs(g.variance[0, 0] - 0.02 ** 2 / 4) < 1e-15  # n equal measurements: r^2 / n
    assert g.count[0, 0] == 4 and np.isnan(g.elevation[5, 5]) and g.count[5, 5] == 0


def test_kalman_mean_within_gate_and_higher_wins_outside():
    g = GridMap.empty((0, 1, 0, 1), 0.1, point_sigma_m=0.02)
    g.fuse(np.array([[0.05, 0.05, 0.00]]))
    g.fuse(np.array([[0.05, 0.05, 0.03]]))  # within 2.5 * sqrt(2) * 2 cm: averaged
    assert abs(g.elevation[0, 0] - 0.015) < 1e-12
    assert abs(g.variance[0, 0] - 0.0002) < 1e-12
    g.fuse(np.array([[0.05, 0.05, 0.50]]))  # far above: the higher surface wins
    assert g.elevation[0, 0] == 0.50
    assert abs(g.variance[0, 0] - (0.0004 + 0.485 ** 2)) < 1e-12
    # the mismatch made the cell uncertain: the next scan falls in the widened gate and is
    # weighted by the Kalman gain v / (v + r^2), close to 1
    v = 0.0004 + 0.485 ** 2
    g.fuse(np.array([[0.05, 0.05, 0.0]]))
    assert abs(g.elevation[0, 0] - (0.5 - 0.5 * v / (v + 0.0004))) < 1e-12
    # a fresh confident cell keeps its height against a far lower scan
    g2 = GridMap.empty((0, 1, 0, 1), 0.1, point_sigma_m=0.02)
    g2.fuse(np.array([[0.05, 0.05, 0.4]]))
    g2.fuse(np.array([[0.05, 0.05, 0.0]]))
    assert g2.elevation[0, 0] == 0.4 and abs(g2.variance[0, 0] - (0.0004 + 0.16)) < 1e-12


def test_one_scan_keeps_the_highest_point_per_cell_and_poses_place_maps():
    g = GridMap.empty((0, 2, 0, 2), 0.5)
    pts = np.array([[0.1, 0.1, 0.0], [0.2, 0.3, 0.2], [0.1, 0.4, 0.1]])
    g.fuse_maps([pts - [1.0, 0.0, 0.0]], [se2(1.0, 0.0, 0.0)])
    assert g.elevation[0, 0] == 0.2 and g.count[0, 0] == 3


def test_true_heights_and_map_error_of_exact_samples():
    V, F = box_scene()
    g = GridMap.empty((0, 4, 0, 4), 0.1)
    x, y = np.meshgrid(np.arange(0.005, 4, 0.01), np.arange(0.005, 4, 0.01))
    x, y = x.ravel(), y.ravel()
    inside = (np.abs(x - 2) <= 0.5) & (np.abs(y - 2) <= 0.5)
    g.fuse(np.column_stack([x, y, np.where(inside, 0.5, 0.0)]))
    truth = true_heights((V, F), g, samples=3)
    assert abs(truth[0, 0]) < 1e-5 and abs(truth[20, 20] - 0.5) < 1e-5  # float32 rays
    err = map_error(g, (V, F))
    assert err["cells"] == 1600 and err["rmse_m"] < 1e-5
    # a 5 cm bias everywhere reads as a 5 cm RMSE
    g.elevation += 0.05
    assert abs(map_error(g, (V, F))["rmse_m"] - 0.05) < 1e-5


def test_extent_and_npz_fields():
    e = extent_of([np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]])], [se2(3.0, 0.0, 0.0)], 0.5)
    assert e == (2.5, 4.5, -0.5, 2.5)
    g = GridMap.empty(e, 0.1)
    d = g.to_npz_dict()
    assert set(d) == {"elevation", "variance", "count", "resolution_m", "origin_xy_m"}
    assert g.shape == (30, 20)


def test_a_point_on_a_cell_edge_lands_in_one_world_cell_whatever_the_map_origin():
    """Lattice data (x = 0.0, 0.1, ..., 2.9 on the 10 cm edges): every map puts each point in
    the world cell [k r, (k + 1) r) with k = floor(x / r), so maps of other origins, a cropped
    map and a growing map agree cell for cell (x - x0 used to round differently per origin)."""
    from roversim.mapping.gridmap import GrowingGridMap

    xs = np.round(np.arange(0.0, 3.0, 0.1), 10)
    pts = np.column_stack([xs, np.full(len(xs), 0.35), 1.0 + xs])
    maps = [GridMap.empty((x0, 4.0, 0.0, 1.0), 0.1) for x0 in (-1.0, 0.2, 0.3, -0.7)]
    for g in maps:
        g.fuse(pts)
        xc, _ = g.centers()
        cols = np.flatnonzero(g.count[3])
        k = np.floor(xs / 0.1)          # the world cell of each point (0.3 / 0.1 < 3 in floats)
        k = k[k >= round(g.x0 / 0.1)]   # those inside the map
        np.testing.assert_array_equal(np.round((xc[cols] - 0.05) / 0.1), np.unique(k))
        np.testing.assert_array_equal(g.count[3, cols], [np.sum(k == c) for c in np.unique(k)])
    ref = maps[2]
    assert np.array_equal(maps[0].cropped((0.3, 4.0, 0.0, 1.0)).count, ref.count)
    grow = GrowingGridMap(0.1)
    grow.fuse(pts)
    batch = GridMap.empty(extent_of([pts], [np.eye(4)]), 0.1)
    batch.fuse(pts)
    got = grow.result(0.5)
    assert (got.x0, got.y0) == (batch.x0, batch.y0)
    assert np.array_equal(got.count, batch.count)
