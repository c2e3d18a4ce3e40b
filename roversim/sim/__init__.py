"""The simulation builder: field, PyBullet world and rover from a scenario, in one place.

Public API::

    build_simulation(scen, *, field=None, meshes=None, distance_m=None) -> Simulation
    run_drive(scen, ...) -> DriveResult              # build, drive straight, close
    build_episode_simulation(field, world_cfg, ...)  # a reusable world (environments)
    start_episode(sim, x, y, yaw, seed, settle_s)    # reset the rover for a new episode
    build_world_for(field, world_cfg, ...)           # the world alone (``roversim terrain``)

Layering: ``cli``/``commands``/``experiments``/``envs`` -> ``sim`` -> ``rover``/``sensors``/
``mapping`` -> ``world`` -> ``terrain``.
"""

from roversim.sim.builder import (
                                  DriveResult,
                                  Simulation,
                                  build_episode_simulation,
                                  build_field,
                                  build_simulation,
                                  build_world_for,
                                  place_rover,
                                  run_drive,
                                  start_episode,
)

__all__ = ["DriveResult", "Simulation", "build_episode_simulation", "build_field",
           "build_simulation", "build_world_for", "place_rover", "run_drive", "start_episode"]
