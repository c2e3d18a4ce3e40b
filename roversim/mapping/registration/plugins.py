"""Calling a user's registration method (``registration.method: "package.module:function"``).

One job: call the plugin the config names and check what it gives back, so that a misbehaving
plugin is one clear line (:class:`roversim.errors.PluginError`) instead of a traceback deep in
the pipeline. Loading the spec is :mod:`roversim.plugins` (a lower layer, used by the config).

The contract (``docs/registration.md``, "Bring your own method")::

    fn(source, target, init, options) -> pose | {"transform": pose, "verdict": ..., "iterations": n}

``source`` (N, 3) and ``target`` (M, 3) float64 are the points the built-in methods refine on:
the whole maps thinned to one random point per ``voxel_m`` voxel, or, when
``obstacles.min_height_m`` > 0 and both maps have at least 30 rock points, the raw maps' rock
points thinned to one per ``obstacles.voxel_m`` voxel (z = 0 for ``dof: 2d``); with an
initialiser and fewer rock points the plugin is not called (the initialiser's pose stands).
``init`` is the 4x4 ``T_target_source`` start: odometry's guess, or the initialiser's pose when
``initializer`` is ``grid`` or ``fpfh_fgr`` (called once per start: the grid's candidates, three
on sparse rocks, and the rock constellation's pose). ``options`` is a :class:`PluginOptions`.
The pose is a finite 4x4 array mapping source points into the target frame (its last row
``0 0 0 1``); it is projected onto ``dof`` as the
Open3D and small_gicp answers are. ``verdict``: a :class:`Verdict`, a status string (``ok``,
``degenerate``, ``failed``) or a dict of Verdict fields (``{"status": "degenerate", "axes":
["x"]}``), recorded with ``source="plugin"``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from roversim.config import RegistrationConfig
from roversim.errors import PluginError
from roversim.mapping.registration.verdict import AXES, STATUSES, Verdict

KEY = "registration.method"
RETURN_FORMS = ('a finite 4x4 array, or a dict {"transform": 4x4 array, "verdict": ..., '
                '"iterations": int} (verdict and iterations optional)')
VERDICT_FORMS = (f"a Verdict, a status ({', '.join(STATUSES)}) or a dict "
                 f"{{\"status\": ..., \"axes\": [subset of {', '.join(AXES)}], ...}}")
DICT_KEYS = ("transform", "verdict", "iterations")
VERDICT_KEYS = tuple(f.name for f in dataclasses.fields(Verdict) if f.name != "source")


@dataclass(frozen=True)
class PluginOptions:
    """What a plugin is told besides the maps: the whole ``config`` (a RegistrationConfig: its
    ``stopping``, ``voxel_m``, ``kernel`` ... are the plugin's to honour or ignore), the call's
    ``seed`` (for any random choice the plugin makes: the same seed, the same answer), the
    maps' error model ``sigma`` (points of a map in its own frame -> per-point standard
    deviations in m; None when the caller gave none) and ``dof`` (``2d``, ``3d``, ``6dof``)."""

    config: RegistrationConfig
    seed: int
    sigma: Callable[[np.ndarray], np.ndarray] | None
    dof: str


@dataclass(frozen=True)
class PluginAnswer:
    """A plugin's checked answer: the 4x4 pose, its verdict (None: it gave none) and the
    iterations it reported (0 when it did not)."""

    transform: np.ndarray
    verdict: Verdict | None
    iterations: int


def _short(value: Any) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(spec: str, what: str, allowed: str) -> PluginError:
    return PluginError(f"plugin {spec!r} {what}".replace("\n", " "), key=KEY, allowed=allowed)


def _pose(spec: str, value: Any) -> np.ndarray:
    if not isinstance(value, (np.ndarray, list)):
        raise _fail(spec, f"returned a {type(value).__name__} as its pose", RETURN_FORMS)
    try:
        T = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(spec, f"returned a pose that is not numeric: {_short(value)}",
                    RETURN_FORMS) from None
    if T.shape != (4, 4):
        raise _fail(spec, f"returned a pose of shape {T.shape}", RETURN_FORMS)
    if not np.all(np.isfinite(T)):
        raise _fail(spec, "returned a pose with non-finite entries", RETURN_FORMS)
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0)):
        raise _fail(spec, f"returned a pose whose last row is {T[3].tolist()}",
                    "a homogeneous 4x4 transform (last row 0 0 0 1)")
    return T


def coerce_verdict(spec: str, value: Any) -> Verdict | None:
    """A plugin's verdict as a :class:`Verdict` with ``source="plugin"`` (None stays None)."""
    if value is None:
        return None
    try:
        if isinstance(value, Verdict):
            return dataclasses.replace(value, source="plugin")
        if isinstance(value, str):
            return Verdict(value, source="plugin")
        if isinstance(value, dict):
            bad = [k for k in value if k not in VERDICT_KEYS]
            if bad:
                raise ValueError(f"verdict keys {bad}; allowed: {', '.join(VERDICT_KEYS)}")
            fields = dict(value)
            fields["axes"] = tuple(fields.get("axes", ()))
            return Verdict(**fields, source="plugin")
    except (TypeError, ValueError) as e:
        raise _fail(spec, f"returned the verdict {_short(value)}: {e}", VERDICT_FORMS) from None
    raise _fail(spec, f"returned a {type(value).__name__} as its verdict", VERDICT_FORMS)


def check_answer(spec: str, value: Any) -> PluginAnswer:
    """What the plugin ``spec`` returned, checked (see the module); PluginError if it is not
    one of the two forms."""
    if isinstance(value, tuple):  # a (pose, verdict) pair is not one of the forms
        raise _fail(spec, f"returned a tuple of {len(value)} items", RETURN_FORMS)
    if not isinstance(value, dict):
        return PluginAnswer(_pose(spec, value), None, 0)
    bad = [k for k in value if k not in DICT_KEYS]
    if bad or "transform" not in value:
        what = f"unknown keys {bad}" if bad else "no 'transform'"
        raise _fail(spec, f"returned a dict with {what}", RETURN_FORMS)
    iterations = value.get("iterations", 0)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or iterations < 0:
        raise _fail(spec, f"returned iterations {_short(iterations)}",
                    "a non-negative int")
    return PluginAnswer(_pose(spec, value["transform"]),
                        coerce_verdict(spec, value.get("verdict")), int(iterations))


def call(fn: Callable[..., Any], spec: str, source: np.ndarray, target: np.ndarray,
         init: np.ndarray, options: PluginOptions) -> PluginAnswer:
    """Call the plugin ``fn`` (named ``spec``) on copies of the maps and the start pose (it may
    not change roversim's arrays) and check its answer; PluginError, one line, if it raises."""
    try:
        value = fn(source.copy(), target.copy(), np.array(init, dtype=np.float64), options)
    except Exception as e:  # any failure of a user's code becomes one line
        raise _fail(spec, f"raised {type(e).__name__}: {e}",
                    "a callable that returns a pose (docs/registration.md)") from e
    return check_answer(spec, value)


__all__ = ["PluginAnswer", "PluginOptions", "call", "check_answer", "coerce_verdict"]
