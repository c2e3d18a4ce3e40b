"""How closely the compiled soil step follows the NumPy step, and how much any last-bit change
moves a terramechanics drive.

``python tools/soil_step_agreement.py`` drives the bench's 20 m over the default field with
``slip.model: terramechanics`` (about two minutes on 2 cores):
- once with every physics step computed both ways from the same state (the compiled step's
  result carried on): the largest relative difference of forces, points and torques;
- with the compiled step, with the NumPy step, and with the NumPy step's soil forces scaled by
  1 + 1e-15 and 1 - 1e-15: the distance of each end position from the NumPy step's.
Wheels on soil among rocks form a chaotic system, so the end positions spread by millimetres
for any change in the last bit; the compiled step should stay within that spread.
"""

from __future__ import annotations

import copy
import json
import sys
from collections.abc import Callable

import numpy as np

from roversim.config import load_scenario
from roversim.rover import drive_straight
from roversim.rover.soil_contact import SoilContact
from roversim.sim import build_field, build_simulation

DISTANCE_M = 20.0
WRENCHES = SoilContact.wrenches_of_links  # what the rover calls each physics step


def _end(scen, field, meshes, compiled: bool,  # noqa: ANN001
         wrenches: Callable = WRENCHES) -> np.ndarray:
    """The rover's end position (m) after the drive with the given soil step."""
    SoilContact.wrenches_of_links = wrenches
    saved = dict(SoilContact.__init__.__kwdefaults__)
    SoilContact.__init__.__kwdefaults__["compiled"] = compiled
    try:
        with build_simulation(scen, field=field, meshes=meshes, distance_m=DISTANCE_M) as s:
            log = drive_straight(s.world, s.rover, DISTANCE_M, scen.drive.speed_mps,
                                 heading_hold=scen.drive.heading_hold, settle_s=scen.drive.settle_s)
            if not log.completed:
                raise SystemExit(f"soil_step_agreement.py: the drive ended early: {log.end_reason}")
            return s.rover.true_pose()[:3, 3].copy()
    finally:
        SoilContact.wrenches_of_links = WRENCHES
        SoilContact.__init__.__kwdefaults__.update(saved)


def main() -> None:
    scen = load_scenario()
    scen.slip.model = "terramechanics"
    field, meshes = build_field(scen)
    worst = [0.0]

    def both(self: SoilContact, *args: np.ndarray, held: bool = False):  # noqa: ANN202
        twin = copy.deepcopy(self)
        twin.compiled = False
        want = WRENCHES(twin, *args, held=held)
        got = WRENCHES(self, *args, held=held)
        for a, b in zip(got, want):
            worst[0] = max(worst[0], float(np.abs(a - b).max() / (np.abs(b).max() + 1e-30)))
        return got

    _end(scen, field, meshes, True, both)

    def scaled(eps: float) -> Callable:
        def wrenches(self: SoilContact, *args: np.ndarray, held: bool = False):  # noqa: ANN202
            f, point, torque = WRENCHES(self, *args, held=held)
            return f * (1.0 + eps), point, torque
        return wrenches

    ref = _end(scen, field, meshes, False)
    ends = {"compiled": _end(scen, field, meshes, True),
            "numpy_forces_x(1+1e-15)": _end(scen, field, meshes, False, scaled(1e-15)),
            "numpy_forces_x(1-1e-15)": _end(scen, field, meshes, False, scaled(-1e-15))}
    print(json.dumps({"largest_relative_step_difference": worst[0],
                      "end_distance_from_numpy_mm": {k: round(1e3 * float(np.linalg.norm(v - ref)), 3)
                                                     for k, v in ends.items()}}, indent=1))


if __name__ == "__main__":
    if len(sys.argv) > 1:
        print(f"soil_step_agreement.py: takes no arguments, got {' '.join(sys.argv[1:])!r}",
              file=sys.stderr)
        raise SystemExit(2)
    main()
