"""Learning baselines for the navigation environments (optional extra ``rl``:
``pip install -e '.[rl]'``, Stable-Baselines3 and PyTorch).

- :mod:`roversim.baselines.ppo`: PPO with the settings that learn the curriculum's rungs, its
  learning curve and an evaluation against the heuristic and random agents on the same seeded
  episodes (``roversim train``);
- :mod:`roversim.baselines.imitation`: the heuristic agent's demonstrations and a policy cloned
  from them, PPO's start (``roversim train-demos``, ``roversim train --demos``);
- :mod:`roversim.baselines.envs`: the rung's environment on one core that both use.
"""
