"""Does a registration know its answer? The confidence verdict every result carries.

A pose is only as good as the problem it solves is well posed. Three pieces of evidence, all
measured on the problem itself (never on the truth):

- **observability**: the information matrix of the point-to-plane residuals over the inlier
  pairs at the final pose, ``H = sum_i J_i^T J_i`` with ``J_i = [n_i, (p_i x n_i)_z]`` over
  (x, y, z, yaw) (Gelfand et al. 2003, "Geometrically stable sampling for the ICP algorithm";
  Zhang, Kaess & Singh 2016, "On degeneracy of optimization-based state estimation problems").
  Flat ground constrains z only; one round rock constrains x and y but hardly yaw. The predicted
  standard deviation of each axis is ``sigma sqrt((H^-1)_kk)`` with ``sigma`` the residuals' RMS,
  inflated for the correlation of neighbouring stereo points;
- **uniqueness**: the global initialiser's peak ratio, how far the best correlation peak stands
  above the best one at another pose (1 = a tie: the answer is a coin toss);
- **support**: the inlier fraction, source points with a target point within the inlier radius
  at the final pose.

``ok``: every axis constrained, a unique peak, enough support. ``degenerate``: the pose is
determined except along ``axes`` (the pipeline may use the constrained directions only).
``failed``: no support, no unique answer or a non-finite pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Status = Literal["ok", "degenerate", "failed"]
STATUSES: tuple[str, ...] = ("ok", "degenerate", "failed")
AXES: tuple[str, ...] = ("x", "y", "z", "yaw")


@dataclass(frozen=True)
class Verdict:
    """A registration's confidence: ``status``, the unconstrained ``axes`` (for
    ``degenerate``), a one-line ``reason`` and the evidence it was decided on (NaN where a
    method gave none): predicted standard deviations ``std_x_m``, ``std_y_m``, ``std_yaw_deg``,
    the initialiser's ``peak_ratio`` and the ``inlier_fraction``."""

    status: Status
    axes: tuple[str, ...] = ()
    reason: str = ""
    std_x_m: float = float("nan")
    std_y_m: float = float("nan")
    std_yaw_deg: float = float("nan")
    peak_ratio: float = float("nan")
    inlier_fraction: float = float("nan")
    source: str = "roversim"  # who decided: roversim's assessment or a plugin's own
    std_z_m: float = float("nan")
    pairs: int = 0  # matched pairs the evidence rests on
    centroid: tuple[float, float, float] | None = None  # of the matched points, target frame

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"verdict status {self.status!r}; allowed: {', '.join(STATUSES)}")
        bad = [a for a in self.axes if a not in AXES]
        if bad:
            raise ValueError(f"verdict axes {bad}; allowed: {', '.join(AXES)}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def label(self) -> str:
        """``ok``, ``failed`` or ``degenerate(x,yaw)``: the one-cell form of study rows."""
        return f"degenerate({','.join(self.axes)})" if self.status == "degenerate" else self.status


# Thresholds of the verdict, chosen on the tuning pairs of docs/registration.md ("Beyond the
# default terrain": 300 pairs, 15 conditions, fields seeded 5000-5019) as the most pairs marked
# ok while nearly every ok lies within 10 cm and 1 deg, >= 95 % of them are successes and
# >= 95 % of the failures are not ok (with the final registration there: 72 ok, 100 % within,
# 97.2 % successes, 97.4 % of failures not ok); reported on the condition matrix's own seeds,
# never looked at while choosing:
OK_STD_XY_M = 0.0075  # ok: every horizontal axis predicted within 7.5 mm (1 sigma) ...
OK_STD_YAW_DEG = 0.2  # ... the yaw within 0.2 deg ...
OK_STD_Z_M = 0.02  # ... the height within 2 cm ...
OK_INLIER_FRACTION = 0.3  # ... and 30 % of the judged points within 5 cm of a counterpart
# The initialiser's peak ratio is recorded but decides only a tie: on these maps the best NCC
# peak stands 0.1-3 % above the runner-up on successes and failures alike (measured).
OK_PEAK_RATIO = 1.0
FAILED_INLIER_FRACTION = 0.05  # under this: no support at all
FAILED_PEAK_RATIO = 1.0  # a tie (or worse) with another pose: no unique answer
DEGENERATE_FACTOR = 3.0  # an axis this many times over its ok bound is "degenerate"
CELL_M = 0.1  # pairs within one 10 cm cell count as one measurement (correlated stereo errors)
SIGMA_FLOOR_M = 0.002  # the residual RMS is taken as at least this (noise-free maps)


@dataclass(frozen=True)
class Observability:
    """The information of the point-to-plane problem at a pose: predicted standard deviations
    (x, y, z at the inlier centroid, yaw) and the inlier fraction."""

    std_x_m: float
    std_y_m: float
    std_z_m: float
    std_yaw_deg: float
    inlier_fraction: float
    pairs: int
    centroid: tuple[float, float, float] | None = None  # of the inliers, in the target frame


def observability(moved: np.ndarray, target: np.ndarray, normals: np.ndarray,
                  nn_dist: np.ndarray, nn_idx: np.ndarray, radius_m: float) -> Observability:
    """The problem's observability from source points ``moved`` into the target frame, their
    nearest target points (``nn_dist`` / ``nn_idx``, inf beyond ``radius_m``) and the target's
    unit ``normals``: the information matrix of the point-to-plane residuals over (x, y, z, yaw)
    about the inlier centroid, its inverse scaled by the residual variance and by the points per
    occupied ``CELL_M`` cell (neighbouring stereo points share their errors)."""
    ok = np.isfinite(nn_dist) & (nn_dist <= radius_m)
    n_in = int(ok.sum())
    frac = n_in / max(len(moved), 1)
    inf = float("inf")
    if n_in < 6:
        return Observability(inf, inf, inf, inf, frac, n_in)
    p = moved[ok]
    q = target[nn_idx[ok]]
    n = normals[nn_idx[ok]]
    c = p.mean(axis=0)
    pc = p - c
    e = np.einsum("ij,ij->i", n, p - q)
    sigma = max(float(np.sqrt(np.mean(e * e))), SIGMA_FLOOR_M)
    J = np.column_stack([n[:, 0], n[:, 1], n[:, 2], pc[:, 0] * n[:, 1] - pc[:, 1] * n[:, 0]])
    H = J.T @ J
    cells = len(np.unique(np.floor(p[:, :2] / CELL_M).astype(np.int64) @ np.array([1, 1 << 32])))
    scale = sigma * sigma * n_in / max(cells, 1)
    w, V = np.linalg.eigh(H)
    # a null direction gets a vanishing eigenvalue, hence an enormous (not infinite) variance
    w = np.maximum(w, 1e-12 * max(float(w.max()), 1e-300))
    var = (V ** 2 / w) @ np.ones(4) * scale
    std = np.sqrt(var)
    return Observability(float(std[0]), float(std[1]), float(std[2]),
                         float(np.degrees(std[3])), frac, n_in, tuple(float(x) for x in c))


def decide(obs: Observability, peak_ratio: float = float("nan"), finite: bool = True,
           axes: tuple[str, ...] = AXES) -> Verdict:
    """The verdict from the evidence (the thresholds above; NaN peak ratio = no initialiser)
    over the ``axes`` the problem solves (planar scans: x, y, yaw)."""
    ev = dict(std_x_m=obs.std_x_m, std_y_m=obs.std_y_m, std_yaw_deg=obs.std_yaw_deg,
              peak_ratio=peak_ratio, inlier_fraction=obs.inlier_fraction,
              std_z_m=obs.std_z_m, pairs=obs.pairs, centroid=obs.centroid)
    if not finite:
        return Verdict("failed", reason="the pose is not finite", **ev)
    if obs.inlier_fraction < FAILED_INLIER_FRACTION:
        return Verdict("failed", reason=f"{100 * obs.inlier_fraction:.0f} % of the points have "
                       "a counterpart", **ev)
    if np.isfinite(peak_ratio) and peak_ratio <= FAILED_PEAK_RATIO:
        return Verdict("failed", reason=f"another pose scores as well (peak ratio "
                       f"{peak_ratio:.3f})", **ev)
    bounds = {"x": (obs.std_x_m, OK_STD_XY_M), "y": (obs.std_y_m, OK_STD_XY_M),
              "z": (obs.std_z_m, OK_STD_Z_M), "yaw": (obs.std_yaw_deg, OK_STD_YAW_DEG)}
    weak = tuple(a for a in axes if not bounds[a][0] <= DEGENERATE_FACTOR * bounds[a][1])
    if weak:
        return Verdict("degenerate", weak, "unconstrained along " + ", ".join(weak), **ev)
    loose = [a for a in axes if not bounds[a][0] <= bounds[a][1]]
    if loose:
        return Verdict("degenerate", tuple(loose), "weakly constrained along "
                       + ", ".join(loose), **ev)
    if np.isfinite(peak_ratio) and peak_ratio < OK_PEAK_RATIO:
        return Verdict("degenerate", ("x", "y", "yaw"), f"the initialiser's peak is barely "
                       f"unique (ratio {peak_ratio:.3f})", **ev)
    if obs.inlier_fraction < OK_INLIER_FRACTION:
        return Verdict("degenerate", ("x", "y", "yaw"), f"only {100 * obs.inlier_fraction:.0f} % "
                       "of the points have a counterpart", **ev)
    return Verdict("ok", reason="every axis constrained", **ev)
