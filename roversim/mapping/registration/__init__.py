"""Map-to-map registration: ICP variants, the study's overlap estimation, global initialisation.

Use :func:`register` (``api.py``); methods by name in :data:`METHODS`; named configurations
(the study's own method, ``default``, the baselines) from :func:`preset` (``presets.py``). See
``docs/registration.md``.

"The study" is N. Takeuchi, "Registration performance evaluation and 3D terrain models for global
map generation on a field mobile robot" (master's-thesis summary): iterative overlap estimation
(Hasegawa & Kunii 2006) around Besl-McKay ICP with a k-d tree, evaluated by Monte Carlo.
"The synthetic test" in the module docstrings is an unpublished benchmark, not on roversim's own
maps (2 cores, open3d 0.20.0, small_gicp 1.0.1): a 24 m x 10 m height field
with rocks, two 6 m x 6 m maps sampled top-down at about 5 cm (about 13k points each) with 70 %
overlap, the source perturbed by yaw U(+/-30 deg) and offset U(+/-0.7 m), success = worst corner
displacement under 5 cm, 90 trials.
"""

from roversim.mapping.registration.api import (
    METHODS,
    RegistrationResult,
    Timings,
    TooFewPoints,
    register,
    resolve_config,
)
from roversim.mapping.registration.presets import preset

__all__ = ["METHODS", "RegistrationResult", "Timings", "TooFewPoints", "preset", "register",
           "resolve_config"]
