"""The mapping pipeline run during the drive (the main job's path) against the batch path
(drive, then register, fuse and score every map): the same poses, pairs, maps and scores, in
memory that keeps the points of only the latest maps; and the scan-to-map window's target."""

from __future__ import annotations

import numpy as np
import pytest

from roversim.config import Scenario, load_scenario
from roversim.experiments.traversal import (
    OnlineMapping,
    drive,
    map_rmse,
    map_scores,
    register_maps,
)
from roversim.geometry import invert, transform_points
from roversim.mapping.gridmap import GridMap, GrowingGridMap
from roversim.mapping.metrics import score_pairs

SMALL = """\
name: small
seed: 5
terrain:
  area_m: [24.0, 24.0]
drive:
  distance_m: 5.5
  speed_mps: 0.3
slip:
  model: constant
  ratio: 0.1
registration:
  method: overlap_icp
  inner: point_to_point
  initializer: none
  obstacles:
    min_height_m: 0.05
"""


@pytest.fixture(scope="module",
                params=["previous", pytest.param("window", marks=pytest.mark.heavy)])
def both(request, tmp_path_factory):
    d = tmp_path_factory.mktemp("online")
    f = d / "s.yaml"
    f.write_text(SMALL + f"mapping:\n  registration_target: {request.param}\n  window_maps: 3\n")
    scen = load_scenario(f)
    batch = drive(scen, capture=True)
    pipe = register_maps(batch)
    online = OnlineMapping(scen, out_dir=d / "out")
    live = drive(scen, capture=True, online=online)
    return scen, batch, pipe, live, online, d / "out"


def test_online_equals_batch(both) -> None:
    scen, batch, pipe, live, online, _ = both
    assert len(pipe.maps) == len(online.pipe.maps) >= 5
    for a, b in zip(pipe.poses("corrected"), online.pipe.poses("corrected")):
        assert np.array_equal(a, b)
    assert [p.to_dict() | {"seconds": 0} for p in score_pairs(pipe.maps, pipe.estimates)] == \
        [p.to_dict() | {"seconds": 0} for p in online.pairs]
    for which in ("corrected", "odom"):
        g_batch = map_rmse(batch, pipe, which)[0]
        g_live = online.global_map(which)
        assert (g_batch.x0, g_batch.y0, g_batch.shape) == (g_live.x0, g_live.y0, g_live.shape)
        assert np.array_equal(g_batch.elevation, g_live.elevation, equal_nan=True)
        assert np.array_equal(g_batch.count, g_live.count)
    s_batch, s_live = map_scores(batch, pipe), online.map_scores(live)
    for w in ("corrected", "odom", "true"):
        assert s_batch[w].score == s_live[w].score
        assert np.array_equal(s_batch[w].rocks.flag, s_live[w].rocks.flag)


def test_online_keeps_the_points_of_the_latest_maps_only(both) -> None:
    scen, _, _, live, online, out = both
    maps = live.capture.maps
    kept = [len(m.points) > 0 for m in maps]
    assert sum(kept) == online.keep_last and all(kept[-online.keep_last:])
    assert all(len(m) > 1000 for m in maps)  # released maps still know their point count
    # each map's file was written when it was captured, from its points
    assert all((out / "localmaps" / f"{m.index:03d}.ply").stat().st_size > 10_000 for m in maps)


@pytest.mark.heavy
@pytest.mark.parametrize("both", ["window"], indirect=True)
def test_window_target_is_the_newest_view_of_each_cell(both) -> None:
    """With a window of 3, the target holds the previous map's points and, of the two maps
    before it, only points in 10 cm cells the newer maps did not observe (placed by their
    corrected poses in the previous map's level frame)."""
    scen, batch, pipe, *_ = both
    assert scen.mapping.registration_target == "window"
    from roversim.mapping.pipeline import MappingPipeline

    p = MappingPipeline.from_config(scen.registration, scen.mapping, seed=scen.seed,
                                    camera_cfg=scen.camera)
    for lm in batch.capture.maps[:4]:
        p.add(lm)
    tgt = p.target_points()
    L = p.corrected_level
    own = [transform_points(invert(L[3]) @ L[j], p.maps[j].points_level()) for j in (3, 2, 1)]
    cells = [set(map(tuple, np.floor(o[:, :2] / 0.1).astype(int))) for o in own]
    expected = len(own[0]) + sum(
        int(np.sum([tuple(c) not in set().union(*cells[:k]) for c in
                    np.floor(own[k][:, :2] / 0.1).astype(int)])) for k in (1, 2))
    assert len(tgt) == expected > len(own[0])
    assert np.allclose(tgt[:len(own[0])], own[0], atol=1e-9)


def test_growing_grid_equals_one_fused_on_the_whole_extent() -> None:
    """Scans that wander over 30 m: the growing map equals GridMap.empty + fuse over their box."""
    rng = np.random.default_rng(0)
    scans = [np.column_stack([rng.uniform(x, x + 4, 500), rng.uniform(-2 + x / 3, 3 + x / 3, 500),
                              rng.normal(0, 0.05, 500)]) for x in np.arange(0, 30, 2.5)]
    g = GrowingGridMap(0.1)
    for sc in scans:
        g.fuse(sc)
    allp = np.vstack(scans)
    ext = (allp[:, 0].min() - 0.5, allp[:, 0].max() + 0.5, allp[:, 1].min() - 0.5,
           allp[:, 1].max() + 0.5)
    ref = GridMap.empty(ext, 0.1)
    for sc in scans:
        ref.fuse(sc)
    got = g.result(0.5)
    assert (got.x0, got.y0, got.shape) == (ref.x0, ref.y0, ref.shape)
    assert np.array_equal(got.elevation, ref.elevation, equal_nan=True)
    assert np.array_equal(got.variance, ref.variance, equal_nan=True)


def test_window_keys_are_validated() -> None:
    from pydantic import ValidationError
    with pytest.raises(ValidationError):
        Scenario.model_validate({"mapping": {"registration_target": "global"}})
    with pytest.raises(ValidationError):
        Scenario.model_validate({"mapping": {"window_maps": 1}})
