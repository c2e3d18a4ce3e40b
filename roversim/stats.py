"""Statistics for success rates: the Wilson score interval, a cluster bootstrap, summaries.

The Wilson interval (Wilson 1927) keeps its coverage near 95 % for small counts and rates near
0 or 1, where the normal approximation fails; with 15 trials a cell it is about +/-0.2 wide
(7/15 gives 0.25-0.70), so claims need 50-100 trials a cell (50/100 gives 0.40-0.60). It
assumes independent trials. The study's design (N. Takeuchi's registration evaluation: 50
initial errors at each of 100 stations) is clustered: whether a
station sees enough rocks decides most of its 50 outcomes, so the rate's real uncertainty comes
from the stations. :func:`cluster_interval` resamples whole stations (a percentile bootstrap,
Davison & Hinkley 1997, section 3.8) and gives that wider interval.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Hashable, Iterable, Sequence
from statistics import NormalDist

import numpy as np

Z95 = 1.959963984540054


def _flags(flags: Iterable[object], name: str = "flags") -> np.ndarray:
    """Success flags as a float array of 0s and 1s, or a ValueError: text (``"0"`` is a true
    string), NaN or other numbers are refused, not counted."""
    raw = np.asarray(list(flags) if not isinstance(flags, np.ndarray) else flags)
    if raw.size and (raw.dtype.kind not in "biuf" or raw.ndim != 1):
        raise ValueError(f"{name} must be a flat sequence of booleans or 0/1 numbers, got "
                         f"{raw.dtype} values of shape {raw.shape}")
    f = raw.astype(float)
    if not np.isin(f, (0.0, 1.0)).all():
        raise ValueError(f"{name} must be booleans or 0/1 numbers, got "
                         f"{f[~np.isin(f, (0.0, 1.0))][0]!r}")
    return f


def _check_level(level: float, n_boot: int | None = None) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level is a probability in (0, 1), e.g. 0.95, got {level!r}")
    if n_boot is not None and n_boot < 1:
        raise ValueError(f"n_boot must be at least 1, got {n_boot!r}")


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Two-sided Wilson score interval for a binomial proportion (0, 1 for no trials)."""
    whole = all(isinstance(v, numbers.Integral) or (isinstance(v, numbers.Real)
                                                    and float(v).is_integer())
                for v in (successes, trials))
    if not whole or not (0 <= successes <= max(trials, 0)) or not z > 0:
        raise ValueError(f"need whole counts 0 <= successes <= trials and z > 0, got {successes!r} of "
                         f"{trials!r}, z {z!r}")
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    # 0 of n starts at 0 and n of n ends at 1 exactly (centre -/+ half leaves rounding there)
    return (0.0 if successes == 0 else max(0.0, centre - half),
            1.0 if successes == trials else min(1.0, centre + half))


def _mean_sd(values: Sequence[float]) -> tuple[int, float, float]:
    """(n, mean, sample standard deviation); NaN where undefined."""
    n = len(values)
    if n == 0:
        return 0, math.nan, math.nan
    m = sum(values) / n
    if n == 1:
        return 1, m, math.nan
    return n, m, math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))


def mean_interval(values: Sequence[float], z: float = Z95) -> tuple[float, float, float]:
    """Mean and its normal-approximation 95 % interval (t-free; for n >= ~20)."""
    n, m, sd = _mean_sd(values)
    half = z * sd / math.sqrt(n) if n > 1 else math.nan
    return m, m - half, m + half


def t_interval(values: Sequence[float], level: float = 0.95,
               bounds: tuple[float, float] = (-math.inf, math.inf)) -> tuple[float, float, float]:
    """Mean and its Student-t interval (two-sided ``level``): for a handful of samples, where
    the normal interval of :func:`mean_interval` is too narrow (n = 4: t = 3.18, not 1.96).
    ``bounds``: the range the quantity cannot leave (a fraction's [0, 1], an error's
    [0, inf)); the interval is cut to it, which drops only impossible values (two drives'
    fractions gave -1.02 to 2.68)."""
    _check_level(level)
    n, m, sd = _mean_sd(values)
    from scipy.stats import t as student_t  # on first use: scipy.stats takes 0.9 s to import

    half = float(student_t.ppf(0.5 + level / 2.0, n - 1)) * sd / math.sqrt(n) if n > 1 else math.nan
    lo, hi = m - half, m + half
    if math.isfinite(half):
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    return m, lo, hi


def rate_summary(flags: Iterable[bool]) -> dict[str, float]:
    """Successes, trials, rate and its Wilson 95 % interval."""
    f = _flags(flags)
    k, n = int(f.sum()), len(f)
    lo, hi = wilson_interval(k, n)
    return {"successes": k, "trials": n, "rate": (k / n) if n else math.nan, "ci95_low": lo,
            "ci95_high": hi}


def _cluster_index(clusters: Sequence[Hashable]) -> np.ndarray:
    """Each trial's cluster as 0 .. m-1, in the order of the clusters' text. Labels are any
    hashable values: a number is the same cluster whatever its type (``1``, ``1.0``,
    ``np.int64(1)``), a text is never a number's cluster (``"1"`` is not ``1``)."""
    def label(c: Hashable) -> str:
        if isinstance(c, str):
            return "str:" + c
        if isinstance(c, numbers.Real) and not isinstance(c, (bool, np.bool_)):
            v = float(c)  # a whole number is one cluster as int or float (1, 1.0, np.int64(1))
            return f"num:{int(v)}" if v.is_integer() else f"num:{v!r}"
        return f"{type(c).__name__}:{c}"

    return np.unique(np.asarray([label(c) for c in clusters]), return_inverse=True)[1]


def cluster_interval(flags: Sequence[bool], clusters: Sequence[Hashable],
                     rng: np.random.Generator, n_boot: int = 2000,
                     level: float = 0.95) -> tuple[float, float]:
    """Percentile-bootstrap interval of a pooled rate, resampling whole clusters.

    Each replicate draws as many clusters as there are, with replacement, and pools their
    successes and trials. With one trial per cluster it approaches the binomial interval; with
    outcomes shared inside clusters it widens to what the number of clusters supports.
    """
    _check_level(level, n_boot)
    f = _flags(flags)
    if len(f) != len(clusters):
        raise ValueError(f"flags and clusters must have one entry per trial, got {len(f)} and "
                         f"{len(clusters)}")
    if len(f) == 0:
        return 0.0, 1.0
    inv = _cluster_index(clusters)
    succ = np.bincount(inv, weights=f)
    size = np.bincount(inv).astype(float)
    m = len(size)
    pick = rng.integers(0, m, size=(n_boot, m))
    rates = succ[pick].sum(axis=1) / size[pick].sum(axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(rates, [a, 1.0 - a])
    return float(lo), float(hi)


def station_interval(flags: Sequence[bool], clusters: Sequence[Hashable],
                     rng: np.random.Generator, n_boot: int = 2000,
                     level: float = 0.95) -> tuple[float, float]:
    """A pooled rate's interval for trials clustered by station: the wider of the
    cluster-bootstrap interval (:func:`cluster_interval`) and the Wilson interval of all the
    trials, bound by bound. Clustering can only widen a binomial interval; the bootstrap alone
    collapses to a point when every station has the same rate (a 100 % cell, or one station)
    and runs narrow at rates near 0 or 1, where Wilson's holds its coverage."""
    f = _flags(flags)
    lo, hi = cluster_interval(f, clusters, rng, n_boot, level)
    z = float(NormalDist().inv_cdf(0.5 + level / 2.0))
    wlo, whi = wilson_interval(int(f.sum()), len(f), z)
    return min(lo, wlo), max(hi, whi)


def newcombe_paired_interval(flags_a: Sequence[bool], flags_b: Sequence[bool],
                             level: float = 0.95) -> tuple[float, float]:
    """Interval of the difference of two paired rates (a minus b) from the Wilson intervals of
    the two rates: Newcombe's hybrid score interval for paired data (Newcombe 1998, Statistics
    in Medicine 17:2635, method 10, with its continuity-corrected correlation phi). Unlike a
    bootstrap it keeps a width where the outcomes leave nothing to resample: with no trial that
    the two treatments decide differently, 0 of n against 0 of n gives minus to plus Wilson's
    upper bound of 0 of n. It assumes independent pairs."""
    _check_level(level)
    a, b = _flags(flags_a, "flags_a"), _flags(flags_b, "flags_b")
    if len(a) != len(b):
        raise ValueError("flags_a and flags_b must have one entry per paired trial")
    n = len(a)
    if n == 0:
        return -1.0, 1.0
    both, only_a = int((a * b).sum()), int((a * (1 - b)).sum())
    only_b, neither = int(((1 - a) * b).sum()), int(((1 - a) * (1 - b)).sum())
    z = float(NormalDist().inv_cdf(0.5 + level / 2.0))
    p1, p2 = (both + only_a) / n, (both + only_b) / n
    l1, u1 = wilson_interval(both + only_a, n, z)
    l2, u2 = wilson_interval(both + only_b, n, z)
    margins = (both + only_a) * (only_b + neither) * (both + only_b) * (only_a + neither)
    cross = both * neither - only_a * only_b
    cross = cross - n / 2.0 if cross > n / 2.0 else min(cross, 0)
    phi = cross / math.sqrt(margins) if margins > 0 else 0.0
    low = math.sqrt(max((p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2, 0.0))
    high = math.sqrt(max((u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2, 0.0))
    return max(-1.0, p1 - p2 - low), min(1.0, p1 - p2 + high)


def paired_cluster_difference(flags_a: Sequence[bool], flags_b: Sequence[bool],
                              clusters: Sequence[Hashable], rng: np.random.Generator,
                              n_boot: int = 2000, level: float = 0.95
                              ) -> tuple[float, float, float]:
    """Difference of two paired rates (a minus b) and its interval: the wider, bound by bound,
    of a percentile bootstrap resampling whole clusters and Newcombe's paired interval
    (:func:`newcombe_paired_interval`).

    ``flags_a[i]`` and ``flags_b[i]`` are the outcomes of the same trial under two treatments
    (two rock shapes on the same station and initial error), ``clusters[i]`` its cluster (the
    station). Each replicate draws as many clusters as there are, with replacement, and takes
    the difference of the pooled rates over the same draw, so what the two treatments share
    (the station's rocks) cancels: the interval is narrower than one from two independent
    rates whenever the outcomes are positively correlated (Davison & Hinkley 1997, section 3.8,
    for the cluster bootstrap). The bootstrap alone collapses to a point where the two
    treatments decide every trial alike (0 of 16 against 0 of 16 gave "+0.0 .. +0.0"); as for
    :func:`station_interval`, clustering can only widen the independent-pairs interval."""
    _check_level(level, n_boot)
    a, b = _flags(flags_a, "flags_a"), _flags(flags_b, "flags_b")
    if len(a) != len(b) or len(a) != len(clusters):
        raise ValueError("flags_a, flags_b and clusters must have one entry per paired trial")
    if len(a) == 0:
        return math.nan, -1.0, 1.0
    inv = _cluster_index(clusters)
    sa, sb = np.bincount(inv, weights=a), np.bincount(inv, weights=b)
    size = np.bincount(inv).astype(float)
    pick = rng.integers(0, len(size), size=(n_boot, len(size)))
    diffs = (sa[pick].sum(axis=1) - sb[pick].sum(axis=1)) / size[pick].sum(axis=1)
    q = (1.0 - level) / 2.0
    lo, hi = np.quantile(diffs, [q, 1.0 - q])
    nlo, nhi = newcombe_paired_interval(a, b, level)
    return float((a.sum() - b.sum()) / len(a)), min(float(lo), nlo), max(float(hi), nhi)
