"""Hazard detection from ground truth: tip-over (attitude) and stuck (no progress).

Tip-over: |roll| or |pitch| beyond a threshold (the static stability limits of the default rover
are about 56 deg in roll and 51 deg in pitch: the tyres' outer edges 0.58 m out and the front
wheels 0.49 m ahead of a centre of mass 0.393 m up, ``docs/rover.md``).
Stuck: over the last ``window_s`` the wheels rolled (or were commanded to roll) at least
``min_travel_m`` but the base made good, along the commanded direction of travel, less than
``fraction`` of that (slip above 1 - fraction: MER drives ran with a 40 % slip
limit, which Opportunity tripped at 44.5 % [P]). Both are edge-triggered: an event is emitted
when the condition starts; a new one only after it has cleared.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np

# stuck = the base made good less than this fraction of the wheels' travel over the window, i.e.
# slip above 90 % (MER's drive slip limit was 40 %; the margin keeps hard but moving drives
# going); formerly the keys ``rover.stuck_progress_fraction`` and the env's
# ``stuck_progress_fraction``, never set by a scenario or test
STUCK_PROGRESS_FRACTION = 0.1


@dataclass
class RoverEvent:
    """A hazard: ``kind`` is ``tip_over`` or ``stuck``; time since the rover was spawned."""

    kind: str
    t_s: float
    x_m: float
    y_m: float
    detail: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


class HazardMonitor:
    """Watches the true attitude and progress of a rover, one control step at a time."""

    def __init__(self, tip_over_deg: float, window_s: float, fraction: float,
                 min_travel_m: float = 0.05) -> None:
        self.tip_rad = math.radians(tip_over_deg)
        self.window_s = float(window_s)
        self.fraction = float(fraction)
        self.min_travel_m = float(min_travel_m)
        self._hist: deque[tuple[float, np.ndarray, float, float | None]] = deque()
        self.tipped = False
        self.stuck = False

    def reset_window(self) -> None:
        self._hist.clear()

    def update(self, t_s: float, position: np.ndarray, roll: float, pitch: float,
               wheel_travel_m: float, progress_m: float | None = None) -> list[RoverEvent]:
        """Feed the state after a step; returns the events that started now. ``progress_m``:
        the distance made good so far along the commanded direction of travel (a rover sliding
        back makes negative progress); without it, the straight-line displacement counts."""
        events = []
        tipped = abs(roll) > self.tip_rad or abs(pitch) > self.tip_rad
        if tipped and not self.tipped:
            events.append(RoverEvent("tip_over", t_s, float(position[0]), float(position[1]),
                                     {"roll_deg": math.degrees(roll), "pitch_deg": math.degrees(pitch)}))
        self.tipped = tipped
        pos = np.asarray(position, float)[:2].copy()
        self._hist.append((t_s, pos, wheel_travel_m, progress_m))
        while len(self._hist) > 1 and t_s - self._hist[1][0] >= self.window_s:
            self._hist.popleft()
        t0, p0, w0, g0 = self._hist[0]
        stuck = False
        if t_s - t0 >= self.window_s - 1e-9:
            travel = wheel_travel_m - w0
            made_good = float(np.linalg.norm(pos - p0)) if progress_m is None or g0 is None \
                else progress_m - g0
            stuck = travel >= self.min_travel_m and made_good < self.fraction * travel
            if stuck and not self.stuck:
                events.append(RoverEvent("stuck", t_s, float(pos[0]), float(pos[1]),
                                         {"window_s": t_s - t0, "wheel_travel_m": travel,
                                          "made_good_m": made_good}))
        self.stuck = stuck
        return events
