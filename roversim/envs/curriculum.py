"""The curriculum: named rungs of the navigation task, from easy to the default and past it.

Each rung is a set of keyword arguments of :class:`roversim.envs.lunar_nav.LunarNavEnv`,
registered as a Gymnasium id (``roversim/LunarNav-<Rung>-v0``) whose keywords a user can still
override (``gymnasium.make("roversim/LunarNav-Easy-v0", observation="compact")``). The knobs are
the goal distance, the rock density (``terrain.density_scale``: the Surveyor VII law's rocks
per m^2 times this, the sizes unchanged) and the prescribed wheel slip:

| rung | goal | rocks | slip | reward |
|---|---|---|---|---|
| ``easy`` | 5-10 m | 0.25 x Surveyor VII | none | default |
| ``medium`` | 10-25 m | 0.5 x | uniform 0-2.5 % per metre | default |
| ``default`` (``roversim/LunarNav-v0``) | 20-50 m | 1 x | uniform 0-5 % per metre | default |
| ``dense`` | 10-20 m | 3 x | uniform 0-5 % per metre | contact costs, contact budget |

The dense rung is where the map matters: three times Surveyor VII's rocks (about 0.2 rocks
taller than 15 cm per m^2, so a straight 15 m drive meets several), contact costing 0.3 per
step and 1 per new contact, 0.02 per step for passing within 0.3 m of a tall rock, and the
episode failed (end ``contact_budget``) once rocks have touched the rover for more than 10 s in
all. The costs leave driving through the rocks to the goal worth more than standing still
(with the first version's 1 per step and 2 per contact and a 6 s budget, PPO learned to stand
still), so an agent learns to reach the goal first and to spend less contact with the map.
The budget was chosen on heuristic episodes with evaluation seeds 1,000,000-1,000,019 and no
budget: with the map, contact 0-8.4 s (median 3.6 s), none over 10 s; goal-seeking blind (the
same heuristic with its obstacle height set out of reach), 0-24.8 s (median 7.2 s), 6 of 20 over.
The rung's comparisons are reported on other seeds (``docs/envs.md``).
"""

from __future__ import annotations

from typing import Any

SLIP_EASY: dict[str, Any] = {"model": "none"}
SLIP_MEDIUM: dict[str, Any] = {"model": "stochastic", "distribution": "uniform", "low": 0.0,
                               "high": 0.025, "segment_m": 1.0}
DENSE_CONTACT_BUDGET_S = 10.0
DENSE_REWARD: dict[str, Any] = {"collision_per_step": 0.3, "collision": 1.0,
                                "near_miss_per_step": 0.02, "clearance_m": 0.3}

RUNGS: dict[str, dict[str, Any]] = {
    "easy": {"goal_distance_m": (5.0, 10.0), "terrain": {"density_scale": 0.25},
             "slip": SLIP_EASY},
    "medium": {"goal_distance_m": (10.0, 25.0), "terrain": {"density_scale": 0.5},
               "slip": SLIP_MEDIUM},
    "default": {},
    "dense": {"goal_distance_m": (10.0, 20.0), "terrain": {"density_scale": 3.0},
              "reward": DENSE_REWARD, "contact_budget_s": DENSE_CONTACT_BUDGET_S},
}

RUNG_IDS: dict[str, str] = {
    "easy": "roversim/LunarNav-Easy-v0",
    "medium": "roversim/LunarNav-Medium-v0",
    "default": "roversim/LunarNav-v0",
    "dense": "roversim/LunarNav-Dense-v0",
}


def rung_kwargs(rung: str, **overrides: Any) -> dict[str, Any]:
    """The keyword arguments of a rung, with ``overrides`` on top (dict keywords merged one
    level deep, so ``terrain={"shapes": [...]}`` keeps the rung's density)."""
    if rung not in RUNGS:
        raise KeyError(f"unknown rung {rung!r}; allowed: {', '.join(RUNGS)}")
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in RUNGS[rung].items()}
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def make_rung_env(rung: str, **overrides: Any):  # noqa: ANN201
    """The entry point of a rung's id: ``LunarNav-v0`` with :func:`rung_kwargs` (a dict keyword
    given to ``gymnasium.make`` changes those keys of the rung's section, not the whole
    section: ``terrain={"shapes": [...]}`` keeps the rung's density)."""
    from roversim.envs.lunar_nav import LunarNavEnv

    return LunarNavEnv(**rung_kwargs(rung, **overrides))
