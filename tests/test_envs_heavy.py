"""Heavy navigation-environment checks (issue 7 acceptance 3 and 4 on the default task).

Run with ``pytest -m heavy tests/test_envs_heavy.py -s`` to see the printed rates.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import roversim  # noqa: F401  (registers the ids)
from roversim.envs.agents import HeuristicAgent, RandomAgent, run_episode

pytestmark = pytest.mark.heavy

SEEDS = range(20)


def _rate(env_id: str, agent_cls) -> tuple[float, list]:
    env = gym.make(env_id)
    try:
        agent = agent_cls(env)
        results = [run_episode(env, agent, s) for s in SEEDS]
    finally:
        env.close()
    return float(np.mean([r.success for r in results])), results


def test_heuristic_reaches_the_goal_in_80_percent_random_agent_beside_it():
    h_rate, h = _rate("roversim/LunarNav-v0", HeuristicAgent)
    r_rate, r = _rate("roversim/LunarNav-v0", RandomAgent)
    print(f"\nLunarNav-v0, 20 seeded episodes: heuristic {h_rate:.0%} "
          f"(ends {[x.end for x in h]}, collisions {sum(x.collisions for x in h)}), "
          f"random {r_rate:.0%} (ends {[x.end for x in r]})")
    assert h_rate >= 0.8
    assert r_rate < h_rate


def test_registration_corrects_dead_reckoning_in_the_mapped_variant():
    """Same episodes, same truth: the corrected estimate ends closer to the truth than the
    raw odometry the same rover integrated (paired per episode)."""
    env = gym.make("roversim/LunarNavMapped-v0")
    try:
        agent = HeuristicAgent(env)
        loc, odo = [], []
        for s in range(6):
            obs, info = env.reset(seed=s)
            while True:
                obs, _, term, trunc, info = env.step(agent.act(obs))
                if term or trunc:
                    break
            loc.append(info["localization_error_m"])
            odo.append(info["odometry_error_m"])
    finally:
        env.close()
    print(f"\nLunarNavMapped-v0: final error corrected {np.round(loc, 2)} vs odometry "
          f"{np.round(odo, 2)}")
    assert np.mean(loc) < 0.8 * np.mean(odo)
    assert sum(a < b for a, b in zip(loc, odo)) >= 5


def test_100_resets_of_the_default_task_keep_memory_and_clients_flat():
    from test_envs import _resets_keep_memory_and_clients_flat

    _resets_keep_memory_and_clients_flat(100)


def test_60_hz_physics_keeps_the_slip_and_contacts_of_240_hz():
    """The environment steps PyBullet at 60 Hz (12 steps per 5 Hz control step); the rover
    package's reference is 240 Hz at 10 Hz. Over 20 m of a Surveyor VII field at slip 0.1 the
    measured slip agrees within 0.005 and the deepest penetration into rocks stays under 1 cm."""
    from roversim.config import SlipConfig, TerrainConfig
    from roversim.rover import Rover, drive_straight, spawn_pose
    from roversim.terrain.field import generate_field
    from roversim.world import build_world

    field = generate_field(TerrainConfig(area_m=(30.0, 14.0)), 3)
    meshes = field.rock_meshes()
    out = {}
    for hz, rate in ((240, 10.0), (60, 5.0)):
        with build_world(field, meshes=meshes, timestep_s=1.0 / hz) as world:
            r = Rover(world, spawn_pose(field, 3, 7, 0, 0.45), control_rate_hz=rate,
                      slip_cfg=SlipConfig(model="constant", ratio=0.1), track_penetration=True)
            r.reset(spawn_pose(field, 3, 7, 0, r.rest_height_m, r.body.layout.wheel_xyz[:, :2]))
            r.settle(1.0)
            r.reset_odometry()
            T0 = r.true_pose()
            log = drive_straight(world, r, 20.0, 0.3, settle_s=0.5)
            assert log.completed
            d = float(np.hypot(*(r.true_pose()[:2, 3] - T0[:2, 3])))
            out[hz] = (1.0 - d / log.odom_distance_m, r.max_penetration_m)
    print(f"\nslip / penetration: 240 Hz {out[240]}, 60 Hz {out[60]}")
    assert abs(out[60][0] - out[240][0]) < 0.005
    assert out[60][1] < 0.01
