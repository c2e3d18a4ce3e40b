"""Build the default Surveyor VII field (about 10,500 irregular rocks on 100 m x 100 m) in
PyBullet, and show why the static rocks are merged into tiled mesh bodies.

Metrics: ``seconds`` (draw the field, make the meshes and build the PyBullet world; median of 3),
and, against the naive baseline of one static PyBullet body per rock built in the same run:
``build_ratio_vs_per_rock`` (baseline build time / ours) and ``step_speedup_vs_per_rock`` (time of
200 physics steps with one dynamic sphere resting on the field, baseline / ours; the per-rock
world pays for 10,000 broad-phase entries at every step). Both worlds come from the simulation
builder (``roversim.sim.build_world_for``) with the default scenario's gravity and time step.
"""

from __future__ import annotations

import statistics
import time

from roversim.config import load_scenario
from roversim.sim import build_field, build_world_for
from roversim.world import World

STEPS = 200


def _time_steps(world: World) -> float:
    """Wall time of ``STEPS`` physics steps with one 0.3 m, 10 kg sphere dropped on the field."""
    world.add_sphere(0.3, 10.0, (50.0, 50.0, 1.0))
    t0 = time.perf_counter()
    world.step(STEPS)
    return time.perf_counter() - t0


def run() -> dict[str, float]:
    scen = load_scenario(None)
    times, builds = [], []
    for k in range(3):
        t0 = time.perf_counter()
        field, meshes = build_field(scen)
        t1 = time.perf_counter()
        w = build_world_for(field, scen.world, meshes=meshes, keep_scene=False)
        t2 = time.perf_counter()
        times.append(t2 - t0)
        builds.append(t2 - t1)
        if k < 2:
            w.close()  # the last one is kept for the stepping test
    ours_step = _time_steps(w)
    w.close()
    t0 = time.perf_counter()
    with build_world_for(field, scen.world, meshes=meshes, keep_scene=False, per_rock=True) as base:
        base_build = time.perf_counter() - t0
        base_step = _time_steps(base)
    return {"seconds": statistics.median(times), "rocks": float(len(field)),
            "build_ratio_vs_per_rock": base_build / statistics.median(builds),
            "step_speedup_vs_per_rock": base_step / ours_step}
