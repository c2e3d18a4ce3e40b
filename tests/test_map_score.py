"""Rock detection and the Lunar Autonomy Challenge's map score against hand counts: boxes on
a plane, where the truth is known cell by cell."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roversim.config import load_scenario
from roversim.errors import ConfigError
from roversim.mapping.gridmap import GridMap
from roversim.mapping.map_score import LAC_POINTS, score_map, true_map
from roversim.mapping.rockmap import detect_rocks

RES = 0.1
# boxes on cell edges: (x0, x1, y0, y1, height above the ground, nominal diameter)
BOXES = [(0.5, 0.8, 0.5, 0.8, 0.20, 0.3),   # A: 3 x 3 cells, a rock
         (1.2, 1.6, 1.0, 1.2, 0.10, 0.4),   # B: 4 x 2 cells, a rock
         (0.2, 0.3, 1.5, 1.6, 0.10, 0.1),   # C: one cell, smaller than the truth's 0.2 m
         (1.5, 1.8, 0.2, 0.5, 0.03, 0.3)]   # D: lower than the truth's 5 cm


def box_cells(b: tuple) -> tuple[slice, slice]:
    """(rows, columns) of a box on the RES lattice from the origin."""
    x0, x1, y0, y1 = (round(v / RES) for v in b[:4])
    return slice(y0, y1), slice(x0, x1)


def box_mesh(b: tuple, ground: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, y0, y1, h, _ = b
    V = np.array([[x, y, z] for z in (ground - 0.05, ground + h) for y in (y0, y1)
                  for x in (x0, x1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b_, c, d in quads for t in ((a, b_, c), (a, c, d))], np.int64)
    return V, F


def scene(boxes: list[tuple]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 20 m plane at z = 0 and the boxes: (V, F, face owner)."""
    Vs = [np.array([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], float)]
    Fs = [np.array([[0, 1, 2], [0, 2, 3]], np.int64)]
    owners = [np.full(2, -1)]
    off = 4
    for k, b in enumerate(boxes):
        V, F = box_mesh(b)
        Vs.append(V)
        Fs.append(F + off)
        owners.append(np.full(len(F), k))
        off += len(V)
    return np.vstack(Vs), np.vstack(Fs), np.concatenate(owners)


def plane_map(slope: float = 0.0, n: int = 40) -> GridMap:
    """An n x n map of the plane z = slope * x with BOXES on it, every cell observed exactly."""
    g = GridMap.empty((0.0, n * RES, 0.0, n * RES), RES)
    xc, _ = g.centers()
    g.elevation[:] = slope * xc[None, :]
    for b in BOXES:
        r, c = box_cells(b)
        g.elevation[r, c] += b[4]
    g.count[:] = 1
    g.variance[:] = 0.0
    return g


@pytest.mark.parametrize("slope_deg", [0.0, 6.0])
def test_detection_counts_the_boxes_taller_than_the_threshold(slope_deg: float) -> None:
    """A, B and C stand above 5 cm (17 cells, three rocks), D does not; on level ground and on
    a 6 deg incline (a level ground estimate would flag the upper part of the map)."""
    g = plane_map(math.tan(math.radians(slope_deg)))
    rm = detect_rocks(g, min_height_m=0.05, ground_block_m=2.0)
    expected = np.zeros(g.shape, bool)
    for b in BOXES[:3]:
        expected[box_cells(b)] = True
    assert rm.flag.sum() == 9 + 8 + 1
    assert np.array_equal(rm.flag, expected)
    assert len(rm.rocks) == 3
    got = sorted((round(r.x_m, 3), round(r.y_m, 3), r.cells) for r in rm.rocks)
    want = sorted((round((b[0] + b[1]) / 2, 3), round((b[2] + b[3]) / 2, 3),
                   round((b[1] - b[0]) * (b[3] - b[2]) / RES ** 2)) for b in BOXES[:3])
    assert got == want
    for r in rm.rocks:
        box = min(BOXES[:3], key=lambda b: math.hypot((b[0] + b[1]) / 2 - r.x_m,
                                                      (b[2] + b[3]) / 2 - r.y_m))
        assert r.height_m == pytest.approx(box[4], abs=0.01)  # the ground's median: mm off
        assert r.diameter_m == pytest.approx(2 * math.sqrt(r.cells * RES ** 2 / math.pi))


@pytest.mark.parametrize("slope_deg", [5.0, 10.0, 15.0])
def test_a_bare_incline_cut_mid_block_has_no_rocks(slope_deg: float) -> None:
    """A map whose edges cut the 2 m ground blocks (x 0.5-5.3 m, y 0-1.7 m) on a bare incline:
    the ground is the plane (a block's median sits at the middle of its observed part, off by
    up to slope x 0.5 m), so no cell is a rock; a 10 cm box at the uphill edge is found, 10 cm
    tall."""
    g = GridMap.empty((0.5, 5.3, 0.0, 1.7), RES)
    xc, _ = g.centers()
    plane = math.tan(math.radians(slope_deg)) * xc[None, :] * np.ones((g.shape[0], 1))
    g.elevation[:] = plane
    g.count[:] = 1
    g.variance[:] = 0.0
    rm = detect_rocks(g, min_height_m=0.05, ground_block_m=2.0)
    np.testing.assert_allclose(rm.ground, plane, atol=1e-9)
    assert rm.flag.sum() == 0
    g.elevation[5:8, -4:-1] += 0.10
    rm = detect_rocks(g, min_height_m=0.05, ground_block_m=2.0)
    assert [(r.cells, round(r.height_m, 6)) for r in rm.rocks] == [(9, 0.1)]


def test_truth_of_boxes_on_a_plane() -> None:
    """The true map: box tops as elevation; rock cells where a box of at least 0.2 m stands
    at least 5 cm above the ground (A and B; not C, too small, nor D, too low)."""
    lattice = GridMap.empty((0.0, 2.0, 0.0, 2.0), RES)
    t = true_map(scene(BOXES), np.array([b[5] for b in BOXES]), lambda x, y: np.zeros_like(x),
                 lattice, rock_min_diameter_m=0.2, rock_min_height_m=0.05)
    want_z = np.zeros(lattice.shape)
    want_rock = np.zeros(lattice.shape, bool)
    for k, b in enumerate(BOXES):
        want_z[box_cells(b)] = b[4]
        want_rock[box_cells(b)] = k < 2
    assert np.allclose(t.elevation, want_z, atol=1e-5)
    assert np.array_equal(t.rock, want_rock)


def test_lac_score_equals_the_hand_count() -> None:
    """A 20 x 20 map of the boxes: 30 cells unobserved, 12 cells 8 cm off, flags on all of A,
    half of B, box C and two ground cells. By hand: 358 of 400 cells within 5 cm (the
    challenge counts unobserved cells wrong), TP 13, FP 3, FN 4."""
    g = plane_map(0.0, n=20)
    truth = true_map(scene(BOXES), np.array([b[5] for b in BOXES]), lambda x, y: np.zeros_like(x),
                     g, rock_min_diameter_m=0.2, rock_min_height_m=0.05)
    g.count[19, :] = 0
    g.count[18, :10] = 0
    g.elevation[g.count == 0] = np.nan
    g.elevation[0, :12] += 0.08
    flag = np.zeros(g.shape, bool)
    flag[box_cells(BOXES[0])] = True
    flag[10, 12:16] = True  # the lower row of B
    flag[box_cells(BOXES[2])] = True
    flag[5, 15] = flag[8, 1] = True
    s = score_map(g, flag, truth, tolerance_m=0.05)
    assert (s.cells, s.observed_cells) == (400, 370)
    assert s.cells_within_tolerance == pytest.approx(358 / 400)
    assert s.cells_within_tolerance_observed == pytest.approx(358 / 370)
    assert (s.rock_cells_true, s.rock_tp, s.rock_fp, s.rock_fn) == (17, 13, 3, 4)
    assert s.rock_precision == pytest.approx(13 / 16)
    assert s.rock_recall == pytest.approx(13 / 17)
    assert s.rock_f1 == pytest.approx(26 / 33)
    assert s.geometric_points == pytest.approx(LAC_POINTS * 358 / 400)
    assert s.rock_points == pytest.approx(LAC_POINTS * 26 / 33)
    # scoring only the upper half: the unobserved rows, none of the rocks' flags
    half = np.zeros(g.shape, bool)
    half[10:] = True
    h = score_map(g, flag, truth, tolerance_m=0.05, area=half)
    assert (h.cells, h.observed_cells) == (200, 170)
    assert h.cells_within_tolerance == pytest.approx(170 / 200)
    # B's upper row is in the half: flagged at row 10, its row 11 missed
    assert (h.rock_tp, h.rock_fp, h.rock_fn) == (4, 1, 4)


@pytest.mark.parametrize("value, words", [
    ("[2.0, 1.0, 0.0, 1.0]", "xmin < xmax"),
    ("[0.0, 1.0e5, 0.0, 1.0e5]", "cells; at most"),
])
def test_bad_score_area_names_the_key(tmp_path, value: str, words: str) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(f"map_score:\n  area_m: {value}\n")
    with pytest.raises(ConfigError, match="map_score.area_m") as e:
        load_scenario(f)
    assert words in str(e.value) and str(f) in str(e.value)


def test_detection_does_not_depend_on_the_box_the_map_is_fused_on() -> None:
    """The same cells on a box shifted by 7 cells: the same rock cells (the ground's blocks sit
    on the world lattice, not on the box's corner)."""
    g = plane_map(math.tan(math.radians(4.0)))
    big = GridMap.empty((-0.7, 4.0, -0.3, 4.0), RES)
    big.elevation[3:, 7:] = g.elevation
    big.count[3:, 7:] = 1
    a = detect_rocks(g, 0.05, 2.0).flag
    b = detect_rocks(big, 0.05, 2.0).flag
    assert a.sum() == 18 and np.array_equal(b[3:, 7:], a) and b.sum() == a.sum()


def test_the_report_names_the_tolerance_it_scored_with():
    """report.md's rows say the tolerance the cells were scored with (they said 5 cm always)."""
    from roversim.commands.run_job import score_lines

    keys = ("cells_within_tolerance", "cells_within_tolerance_observed", "rock_precision",
            "rock_recall", "rock_f1", "geometric_points", "rock_points")
    ms = {"corrected": {"resolution_m": 0.2, "cells": 100, **dict.fromkeys(keys, 0.5)}}
    text = "\n".join(score_lines(ms, 0.10))
    assert "cells within 10 cm (scored cells)" in text and "5 cm" not in text
