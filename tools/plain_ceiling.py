"""What a level plain offers a registration: rocks both maps see, by rock height.

``python tools/plain_ceiling.py [--scenario NAME] SEED CONDITION [CONDITION ...]`` captures the
condition matrix's pairs (``registration_matrix`` unless ``--scenario`` names another, e.g.
``registration_matrix_pan``: the same 40 stations, fields and stereo noise as ``roversim sweep
NAME`` with that seed) and counts, per pair, the field's rocks
that stand at least 5, 4, 3, 2 and 1 cm above the ground with at least 10 points of each map on
them (``roversim.experiments.pairs.rocks_in_both``, taken from the truth). On a level plain two
such rocks fix x, y and the heading and one fixes x and y only, so the share of pairs with two
or more is a ceiling on any method that registers on rock positions, whatever its threshold.
No registration runs; a condition takes about 15 s.
"""

from __future__ import annotations

import sys

import numpy as np

from roversim.config import load_scenario
from roversim.errors import ConfigError
from roversim.experiments import registration_trials as trials
from roversim.experiments.pairs import make_pair, rocks_in_both
from roversim.experiments.trials import Task
from roversim.rng import generator

HEIGHTS_M = (0.05, 0.04, 0.03, 0.02, 0.01)


def counts(seed: int, condition: str, scenario: str = "registration_matrix") -> np.ndarray:
    """(stations, heights): rocks both maps of each station's pair see, per height."""
    scen = trials.condition_scenario(load_scenario(scenario).model_copy(
        update={"seed": seed}), condition)
    s = scen.study
    spacing = trials._spacing_3d(scen.camera.model_dump_json(), s.overlap)
    out = []
    for t in range(s.terrains):
        task = Task(scenario={"seed": seed}, shape=s.shapes[0], terrain_id=t, station_id=0,
                    condition=condition)
        x0, y0, heading = trials._station(scen, task.terrain_id, task.station_id)
        field = trials._terrain_field(scen, task.shape, task.terrain_id)
        rng = generator(seed, "noise", task.shape, task.terrain_id, task.station_id, condition)
        pr = make_pair(field, scen.camera, rng, target_overlap=s.overlap, spacing_m=spacing,
                       yaw_error_deg=0.0, offset_m=0.0, station_xy=(x0, y0), heading_rad=heading,
                       attitude=s.attitude)
        out.append([rocks_in_both(field, pr, min_height_m=h) for h in HEIGHTS_M])
    return np.asarray(out)


def main(argv: list[str]) -> int:
    scenario = "registration_matrix"
    if argv[:1] == ["--scenario"] and len(argv) > 1:
        scenario, argv = argv[1], argv[2:]
    if len(argv) < 2 or not argv[0].isdigit():
        print("usage: python tools/plain_ceiling.py [--scenario NAME] SEED CONDITION "
              "[CONDITION ...] (SEED: a non-negative integer)", file=sys.stderr)
        return 2
    seed = int(argv[0])
    try:
        names = [c.name for c in load_scenario(scenario).study.conditions]
    except ConfigError as e:
        print(f"plain_ceiling: {e}", file=sys.stderr)
        return 2
    unknown = [n for n in argv[1:] if n not in names]
    if unknown:
        print(f"plain_ceiling: {scenario}: study.conditions: unknown condition {unknown[0]!r}; "
              f"allowed: {', '.join(names)}", file=sys.stderr)
        return 2
    print("| condition | rock height | none | one | two or more | mean |")
    print("|---|---|---|---|---|---|")
    for name in argv[1:]:
        c = counts(seed, name, scenario)
        for k, h in enumerate(HEIGHTS_M):
            n = c[:, k]
            print(f"| {name} | >= {h * 100:.0f} cm | {np.mean(n == 0):.0%} | {np.mean(n == 1):.0%} "
                  f"| {np.mean(n >= 2):.0%} | {n.mean():.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
