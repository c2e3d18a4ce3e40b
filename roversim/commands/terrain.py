"""``roversim terrain``: draw a rock field, build it in PyBullet, write its files and figures."""

from __future__ import annotations

import argparse
import time

from roversim.commands import common
from roversim.io import write_json, write_ply
from roversim.outputs import staged_out_dir
from roversim.report.terrain_figs import plot_rocks_top, plot_size_frequency
from roversim.sim import build_world_for
from roversim.terrain.field import generate_field, write_rocks_csv
from roversim.versions import versions


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("terrain", help="generate a rock field and write rocks.csv, scene.ply, figures")
    common.add_scenario_args(p)
    p.add_argument("--site", default=None, help="size-frequency preset (e.g. surveyor_vii)")
    p.add_argument("--shape", default=None, action="append",
                   help="rock shape (prismN, cylinder, irregular); repeat for a mix")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scen = common.scenario_from_args(args, {"terrain.site": args.site, "terrain.shapes": args.shape})
    out = common.out_dir(args)
    common.preflight(args, scen, "terrain")
    with staged_out_dir(out, "terrain") as stage:
        with common.progress_bar(args, 4, "terrain", "steps") as bar:
            n_rocks, n_tris = write_terrain(scen, stage, bar)
    common.say(args, f"roversim terrain: {n_rocks} rocks, {n_tris} triangles -> {out}")
    return 0


def write_terrain(scen, out, bar) -> tuple[int, int]:  # noqa: ANN001
    """Draw, build and write the field into ``out``; (rocks, triangles). ``bar`` counts the
    four steps: field, meshes, PyBullet world, files."""

    t0 = time.perf_counter()
    field = generate_field(scen.terrain, scen.seed)
    bar.update(1)
    meshes = field.rock_meshes()
    bar.update(1)
    t1 = time.perf_counter()
    with build_world_for(field, scen.world, meshes=meshes) as world:
        t2 = time.perf_counter()
        V, F, _ = world.scene
        n_bodies = len(world.static_bodies)
    bar.update(1)
    write_rocks_csv(field, out / "rocks.csv")
    write_ply(out / "scene.ply", V, F)
    tc = scen.terrain
    law = field.law
    write_json(out / "terrain.json", {
        "model": None if law is None else {"site": law.name, "kind": law.kind, "K_per_m2": law.K,
                                           "gamma": law.gamma, "golombek_k": law.k,
                                           "source": law.source},
        "rocks_csv": tc.rocks_csv,
        "area_m": list(tc.area_m),
        "diameter_range_m": [tc.min_diameter_m, tc.max_diameter_m],
        "shapes": list(tc.shapes),
        "ground": tc.ground.model_dump(),
        "craters": {**tc.craters.model_dump(), "count": len(field.ground.craters)},
        "seed": scen.seed,
        "counts": {"rocks": len(field), **field.counts_at_least([0.1, 0.2, 0.5, 1.0])},
        "expected_counts": None if law is None else {
            f">={d:g}m": law.expected_count(tc.area_m[0] * tc.area_m[1] * tc.density_scale, d,
                                            tc.max_diameter_m)
            for d in (0.1, 0.2, 0.5, 1.0) if d >= tc.min_diameter_m},
        "scene": {"vertices": len(V), "triangles": len(F), "pybullet_static_bodies": n_bodies},
        "timings_s": {"generate": round(t1 - t0, 3), "pybullet_build": round(t2 - t1, 3)},
        "versions": versions(),
    })
    plot_rocks_top(field, out / "rocks_top.png", meshes)
    plot_size_frequency(field, out / "size_frequency.png", tc.min_diameter_m, tc.max_diameter_m,
                        tc.density_scale)
    bar.update(1)
    return len(field), len(F)
