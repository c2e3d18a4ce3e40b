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

from dataclasses import dataclass, field
from typing import Literal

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
    extra: dict = field(default_factory=dict, compare=False)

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
