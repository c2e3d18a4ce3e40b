"""The shape-sensitivity study's machinery: conditions that change the camera, the study's
per-trial keys and the method; a fixed number of rocks in view; the paired shape difference in
the report; the shipped scenario's slice identical with one and two workers."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from roversim.config import Scenario, load_scenario
from roversim.errors import ConfigError
from roversim.experiments import registration_trials as rt
from roversim.experiments.study import run_study
from roversim.experiments.trials import Task
from roversim.mapping.metrics import SUCCESS_ERROR_M
from roversim.mapping.stations import flat_ground_points
from roversim.report.registration_study import paired_differences
from roversim.resources import scenario_path
from roversim.sensors.camera import CameraModel

STUDY = {"kind": "registration", "terrains": 2, "stations_per_terrain": 1,
         "errors_per_station": 2, "shapes": ["cylinder", "prism3"], "methods": ["study"],
         "obstacle_min_height_m": 0.05, "map_voxel_m": 0.05, "translation_error_m": 0.7}


def _scen(conditions, **study) -> Scenario:
    return Scenario.model_validate({"seed": 7, "terrain": {"area_m": [24.0, 24.0]},
                                    "study": {**STUDY, **study, "conditions": conditions}})


def test_conditions_change_camera_study_keys_and_method():
    scen = _scen([{"name": "a"},
                  {"name": "cam", "camera": {"width_px": 320, "noise": False}},
                  {"name": "yaw", "study": {"yaw_errors_deg": [0], "translation_error_m": 0.2}},
                  {"name": "m", "method": "gicp", "overlap": 0.5}])
    rt.validate(scen)
    cam = rt.condition_scenario(scen, "cam")
    assert cam.camera.width_px == 320 and not cam.camera.noise
    assert cam.camera.height_px == scen.camera.height_px  # the rest is the scenario's
    yaw = rt.condition_scenario(scen, "yaw")
    assert yaw.study.yaw_errors_deg == [0.0] and yaw.study.translation_error_m == 0.2
    assert yaw.study.shapes == scen.study.shapes and yaw.study.terrains == 2
    specs = [rt.trial_spec(scen, i) for i in range(rt.trial_count(scen))]
    assert rt.trial_count(scen) == 4 * 2 * 2 * 2
    assert {s.method for s in specs if s.condition == "m"} == {"gicp"}
    assert {s.method for s in specs if s.condition != "m"} == {"study"}
    assert rt.condition_scenario(scen, "m").study.overlap == 0.5
    # a zero yaw list gives zero initial yaw on every trial of that condition
    for s in specs:
        if s.condition == "yaw":
            y, dx, dy = rt.initial_error(yaw, s)
            assert y == 0.0 and abs(dx) <= 0.2 and abs(dy) <= 0.2


@pytest.mark.parametrize("cond,key", [
    ({"name": "x", "study": {"terrains": 3}}, "study.terrains"),
    ({"name": "x", "study": {"yaw_errors_deg": [400]}}, "study.conditions.x.study.yaw_errors_deg"),
    ({"name": "x", "camera": {"widht_px": 3}}, "study.conditions.x.camera.widht_px"),
    ({"name": "x", "method": "nosuch"}, "study.conditions.x.method"),
    ({"name": "x", "study": {"dims": "2d", "obstacle_min_height_m": 0.0, "rocks_in_view": 3}},
     "study.conditions.x.study.rocks_in_view"),
])
def test_a_bad_condition_key_is_one_line(cond, key):
    with pytest.raises((ConfigError, ValueError), match=key.replace(".", r"\.")):
        rt.validate(_scen([cond]))


def test_a_condition_method_needs_a_study_of_one_method():
    with pytest.raises(ConfigError, match=r"study\.conditions\.m\.method"):
        rt.validate(_scen([{"name": "m", "method": "gicp"}], methods=["study", "default"]))


def test_rocks_in_view_places_exactly_n_rocks_where_both_footprints_overlap():
    """The field holds exactly N rocks, the same positions and sizes for every shape, each
    centre inside both stations' flat-ground footprints (checked against the camera model's
    own ground points, independently of the overlap cells)."""
    scen = rt.condition_scenario(_scen([{"name": "v", "terrain": {"min_diameter_m": 0.3},
                                         "study": {"rocks_in_view": 5}}]), "v")
    spacing = rt._spacing_3d(scen.camera.model_dump_json(), scen.study.overlap)
    pts = flat_ground_points(CameraModel.from_config(scen.camera), rt.BASE_HEIGHT_M)[:, :2]
    fields = {}
    for shape in ("cylinder", "prism3"):
        task = Task(scen.model_dump(mode="json"), shape, 1, 0, condition="v")
        station = rt._station(scen, 1, 0)
        fields[shape] = f = rt._field_in_view(scen, task, station, spacing)
        assert len(f) == 5 and set(f.shape) == {shape}
        assert (f.diameter >= 0.3).all() and (f.diameter < scen.terrain.max_diameter_m).all()
        x0, y0, h = station
        c, s = math.cos(h), math.sin(h)
        u = c * (f.x - x0) + s * (f.y - y0)   # into the first station's base frame
        v = -s * (f.x - x0) + c * (f.y - y0)
        for second in (0.0, spacing):
            near = np.hypot(pts[:, 0][None] - (u[:, None] - second), pts[:, 1][None] - v[:, None])
            assert (near.min(axis=1) < 0.1).all()  # within a cell of a measured ground point
    a, b = fields["cylinder"], fields["prism3"]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.diameter, b.diameter)
    # and the captured maps see those rocks: every map has obstacle points
    task = Task(scen.model_dump(mode="json"), "cylinder", 1, 0,
                [rt.trial_spec(_scen([{"name": "v", "study": {"rocks_in_view": 5}}]), 0)],
                condition="v")
    pair = rt.capture_pair(scen, task)
    src, tgt = rt.thinned(scen, task, pair, 0.05)
    assert len(src) >= 5 and len(tgt) >= 5


def _row(cond, shape, station, error, success, translation=None):
    return {"condition": cond, "method": "study", "shape": shape, "terrain_id": str(station),
            "station_id": "0", "error_id": str(error), "success": "1" if success else "0",
            "success_translation": "1" if (success if translation is None else translation) else "0",
            "error": ""}


def test_paired_differences_are_the_hand_count():
    """4 stations x 2 errors: cylinder succeeds on 6 of 8 pairs, prism3 on 2 (by translation
    alone on 4); the trials of a third shape and of an unpaired extra row are not pairs."""
    scen = _scen([{"name": "a"}], shapes=["cylinder", "prism3", "irregular"])
    cyl = [1, 1, 1, 1, 1, 0, 1, 0]
    pri = [0, 0, 1, 0, 0, 0, 1, 0]
    rows = []
    for k in range(8):
        st, e = divmod(k, 2)
        rows.append(_row("a", "cylinder", st, e, cyl[k]))
        rows.append(_row("a", "prism3", st, e, pri[k], translation=pri[k] or k < 2))
    rows.append(_row("a", "cylinder", 9, 0, 1))  # no prism3 partner
    d = [x for x in paired_differences(scen, rows)
         if (x["shape_a"], x["shape_b"]) == ("cylinder", "prism3")]
    main, trans = d
    assert main["pairs"] == 8 and main["stations"] == 4
    assert main["rate_a"] == 6 / 8 and main["rate_b"] == 2 / 8 and main["difference"] == 0.5
    assert trans["rate_b"] == 4 / 8 and trans["difference"] == 0.25
    assert main["ci95_low"] <= 0.5 <= main["ci95_high"]
    assert main["criterion"].startswith(f"{100 * SUCCESS_ERROR_M:g} cm and")
    # asked the other way round, the report gets that order: prism3 minus cylinder
    back = _scen([{"name": "a"}], shapes=["cylinder", "prism3", "irregular"],
                 compare_shapes=["prism3", "cylinder"])
    d = [x for x in paired_differences(back, rows) if x["shape_a"] == "prism3"
         and x["shape_b"] == "cylinder"]
    assert len(d) == 2 and d[0]["difference"] == -0.5 and d[0]["rate_a"] == 2 / 8


def test_shapes_to_compare_are_two_the_study_runs():
    for pair in (["prism5", "irregular"], ["cylinder", "cylinder"]):
        with pytest.raises(ConfigError, match="study.compare_shapes"):
            rt.validate(_scen([{"name": "a"}], compare_shapes=pair))


SLICE = ("in_view_3", "low_res", "scan_2d", "default_method")


def test_shipped_scenario_validates_and_counts_its_registrations():
    scen = load_scenario(scenario_path("shape_sensitivity"))
    rt.validate(scen)
    s = scen.study
    assert rt.trial_count(scen) == len(s.conditions) * 4 * 50 * 20 >= 48_000
    assert set(SLICE) <= {c.name for c in s.conditions}


def test_shipped_scenario_slice_is_identical_with_one_and_two_workers(tmp_path):
    """The first station of four of the shipped conditions (a fixed number of rocks in view, a
    coarser camera, a 2D scan, the default method on raw maps) x 4 shapes x 2 initial errors,
    with 1 and 2 workers: identical rows; the report holds the paired differences and the
    figure."""
    scen = load_scenario(scenario_path("shape_sensitivity"))
    study = scen.study.model_copy(update={
        "errors_per_station": 2,
        "conditions": [c for c in scen.study.conditions if c.name in SLICE]})
    scen = scen.model_copy(update={"study": study})
    n = len(SLICE) * len(study.shapes) * 2
    outs = []
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        run_study(scen, out, workers=w, max_trials=n, progress=False)
        outs.append(out)
    rows = [list(csv.DictReader((o / "trials.csv").open())) for o in outs]
    key = lambda r: int(r["trial_id"])  # noqa: E731
    strip = lambda r: {k: v for k, v in r.items() if k != "seconds"}  # noqa: E731
    assert len(rows[0]) == n and {r["condition"] for r in rows[0]} == set(SLICE)
    assert [strip(r) for r in sorted(rows[0], key=key)] == [strip(r) for r in sorted(rows[1], key=key)]
    summary = json.loads((outs[0] / "summary.json").read_text())
    assert summary["compare_shapes"] == ["cylinder", "prism3"]
    assert {d["condition"] for d in summary["paired_differences"]} == set(SLICE)
    assert len(summary["paired_differences"]) == len(SLICE) * 6 * 2  # 6 shape pairs, 2 criteria
    assert (outs[0] / "shape_difference.png").stat().st_size > 10_000
