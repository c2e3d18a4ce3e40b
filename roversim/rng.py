"""One seed -> independent random streams per component.

Every random choice in roversim draws from a ``numpy.random.Generator`` handed in by the caller.
Streams are derived from ``numpy.random.SeedSequence`` by *name*, not by spawn order, so adding a
component never changes the numbers another component draws, and a trial's stream depends only
on (study seed, trial index), whatever the worker count or executor.
"""

from __future__ import annotations

import hashlib
import operator

import numpy as np


def check_seed(seed: object, name: str = "seed") -> int:
    """``seed`` as a non-negative integer, or a ValueError naming ``name``: a float or a bool
    is refused rather than truncated (``1.7`` would silently be seed 1)."""
    try:
        if isinstance(seed, (bool, np.bool_)):
            raise TypeError
        s = operator.index(seed)
    except TypeError:
        raise ValueError(f"{name} must be a non-negative integer, got {seed!r}") from None
    if s < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {s}")
    return s


def _name_key(name: str) -> int:
    """A stable 32-bit integer for a component name (hashlib, not Python's salted hash)."""
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:4], "little")


def seed_sequence(seed: int, *path: str | int) -> np.random.SeedSequence:
    """The SeedSequence for ``seed`` and a path of component names or indices."""
    key = [check_seed(seed)]
    for part in path:
        key.append(_name_key(part) if isinstance(part, str) else int(part))
    return np.random.SeedSequence(key)


def generator(seed: int, *path: str | int) -> np.random.Generator:
    """An independent Generator for ``seed`` and a component path, e.g. ``generator(7, "rocks")``."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *path)))


def derive_seed(seed: int, *path: str | int) -> int:
    """A 63-bit integer seed for a sub-task (e.g. trial ``i`` of a study)."""
    return int(seed_sequence(seed, *path).generate_state(2, np.uint32).view(np.uint64)[0] >> 1)
