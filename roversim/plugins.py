"""A user's callable by name: ``package.module:function`` or an installed entry point.

One job: turn a plugin spec into the callable it names, or say in one line why it cannot. The
config validates ``registration.method`` with it (so a bad scenario or ``--method`` fails at
load, before any work); ``roversim.mapping.registration.plugins`` calls what it returns. It sits
in a bottom layer so that ``roversim.config`` may import it.

Specs:

- ``package.module:function`` (also ``package.module:Class.method``): the module is imported
  with :func:`importlib.import_module`, so it must be importable by this Python: installed, on
  ``PYTHONPATH`` or on ``sys.path`` (spawn-started pool workers get the parent's ``sys.path``;
  Ray workers on other machines need it installed there);
- a bare name: an entry point of group :data:`ENTRY_POINT_GROUP` (``roversim.registration``) of
  an installed distribution, e.g. ``[project.entry-points."roversim.registration"] mine =
  "mypkg.reg:register"``.

Every failure is a :class:`roversim.errors.ConfigError` with key ``registration.method``, the
spec as its value and what is allowed.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from functools import lru_cache
from typing import Any, Callable

from roversim.errors import ConfigError

ENTRY_POINT_GROUP = "roversim.registration"
KEY = "registration.method"
SPEC_FORM = "package.module:function"


def is_spec(name: str) -> bool:
    """Whether ``name`` is written as a ``module:attribute`` spec (well formed or not)."""
    return ":" in name


def entry_point_names() -> tuple[str, ...]:
    """The names of the installed entry points of :data:`ENTRY_POINT_GROUP`, sorted."""
    return tuple(sorted({ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}))


def allowed_entry_points() -> str:
    """The entry-point part of an ``allowed:`` text."""
    names = entry_point_names()
    listed = ", ".join(names) if names else "none installed"
    return f"an entry point of group {ENTRY_POINT_GROUP} ({listed})"


def _error(message: str, spec: str, allowed: str) -> ConfigError:
    return ConfigError(message.replace("\n", " "), key=KEY, value=spec, allowed=allowed)


def parse(spec: str) -> tuple[str, tuple[str, ...]]:
    """``(module, attribute path)`` of a ``module:attribute`` spec; ConfigError when malformed."""
    module, sep, attr = spec.partition(":")
    allowed = f"{SPEC_FORM}, dotted Python names either side of one colon"
    if not sep or ":" in attr:
        raise _error("a plugin spec needs exactly one colon", spec, allowed)
    if not module or not all(p.isidentifier() for p in module.split(".")):
        raise _error(f"malformed plugin spec: module {module!r} is not a dotted Python name",
                     spec, allowed)
    if not attr or not all(p.isidentifier() for p in attr.split(".")):
        raise _error(f"malformed plugin spec: attribute {attr!r} is not a dotted Python name",
                     spec, allowed)
    return module, tuple(attr.split("."))


def _import(module: str, spec: str) -> Any:
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise _error(f"cannot import module {module!r} ({type(e).__name__}: {e})", spec,
                     "a module this Python can import (installed, on PYTHONPATH or sys.path)"
                     ) from None
    except Exception as e:  # noqa: BLE001 - a plugin module that fails on import, any way
        raise _error(f"importing module {module!r} raised {type(e).__name__}: {e}", spec,
                     "a module that imports cleanly") from None


def _callables(obj: Any) -> str:
    names = [n for n in dir(obj) if not n.startswith("_") and callable(getattr(obj, n, None))]
    return ", ".join(names[:12]) + (", ..." if len(names) > 12 else "") if names else "none"


def _checked(obj: Any, spec: str) -> Callable[..., Any]:
    if not callable(obj):
        raise _error(f"plugin {spec!r} is of type {type(obj).__name__}, not callable", spec,
                     "a function (or any callable) taking source, target, init, options")
    return obj


@lru_cache(maxsize=64)
def load(spec: str, builtins: tuple[str, ...] = ()) -> Callable[..., Any]:
    """The callable ``spec`` names (a ``module:attribute`` spec or an entry point's name),
    imported once per process; ConfigError (key ``registration.method``) if it cannot be.
    ``builtins``: the names that are not plugins, listed in an unknown name's message."""
    if not is_spec(spec):
        eps = [ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
               if ep.name == spec]
        if not eps:
            raise _error("unknown method", spec, ", ".join(builtins) + (", " if builtins else "")
                         + f"{allowed_entry_points()} or {SPEC_FORM}")
        try:
            return _checked(eps[0].load(), spec)
        except ConfigError:
            raise
        except Exception as e:  # noqa: BLE001 - whatever loading the entry point raised
            raise _error(f"entry point {spec!r} ({eps[0].value}) cannot be loaded: "
                         f"{type(e).__name__}: {e}", spec,
                         f"an entry point whose {SPEC_FORM} imports cleanly") from None
    module, attrs = parse(spec)
    obj = _import(module, spec)
    for i, a in enumerate(attrs):
        if not hasattr(obj, a):
            where = module if i == 0 else f"{module}:{'.'.join(attrs[:i])}"
            raise _error(f"{where!r} has no attribute {a!r}", spec,
                         f"one of its callables: {_callables(obj)}")
        obj = getattr(obj, a)
    return _checked(obj, spec)


__all__ = ["ENTRY_POINT_GROUP", "SPEC_FORM", "allowed_entry_points", "entry_point_names",
           "is_spec", "load", "parse"]
