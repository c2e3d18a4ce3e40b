"""The environments' elevation memory: each frame's points binned into its cells, the highest
(or the mean) per cell, against a per-point loop written out here."""

from __future__ import annotations

import numpy as np
import pytest

from roversim.envs.elevation import ElevationMemory


def _expected(points: np.ndarray, x0: float, y0: float, res: float, nx: int, ny: int,
              reducer: str) -> dict[int, float]:
    cells: dict[int, list[float]] = {}
    for x, y, z in points:
        ix, iy = int(np.floor((x - x0) / res)), int(np.floor((y - y0) / res))
        if 0 <= ix < nx and 0 <= iy < ny:
            cells.setdefault(iy * nx + ix, []).append(z)
    return {k: (max(v) if reducer == "max" else float(np.mean(v))) for k, v in cells.items()}


@pytest.mark.parametrize("reducer", ["max", "mean"])
def test_a_frame_sets_each_seen_cell_to_its_points_reduction(reducer):
    rng = np.random.default_rng(11)
    mem = ElevationMemory((-2.0, 3.0, -1.0, 2.0), resolution=0.25, reducer=reducer)
    first = np.column_stack([rng.uniform(-2.5, 3.5, 4000), rng.uniform(-1.5, 2.5, 4000),
                             rng.normal(0.0, 0.3, 4000)])  # some points off the grid
    n = mem.insert(first)
    exp = _expected(first, -2.0, -1.0, 0.25, mem.nx, mem.ny, reducer)
    assert n == len(exp)
    got = {int(k): float(mem.heights[k]) for k in np.flatnonzero(np.isfinite(mem.heights))}
    assert got.keys() == exp.keys()
    for k, v in exp.items():
        assert got[k] == pytest.approx(v, abs=1e-6)  # the memory holds float32
    # a second frame over part of the grid replaces the cells it sees, keeps the others
    second = np.column_stack([rng.uniform(0.0, 1.0, 300), rng.uniform(0.0, 1.0, 300),
                              rng.normal(1.0, 0.1, 300)])
    mem.insert(second)
    exp2 = _expected(second, -2.0, -1.0, 0.25, mem.nx, mem.ny, reducer)
    for k, v in {**exp, **exp2}.items():
        assert float(mem.heights[k]) == pytest.approx(v, abs=1e-6)
    assert mem.insert(np.array([[10.0, 10.0, 1.0]])) == 0 and mem.insert(np.zeros((0, 3))) == 0
