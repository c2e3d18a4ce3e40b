"""The unit of a registration study: a trial's indices and a task (the trials sharing one
captured pair of local maps). Shared by the study runner and the registration kind."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from roversim.rng import derive_seed


@dataclass(frozen=True)
class TrialSpec:
    """One trial's indices (all inputs derive from these and the study seed)."""

    trial_id: int
    shape: str
    terrain_id: int
    station_id: int
    error_id: int
    method: str
    condition: str = ""  # the study's condition (``study.conditions``), "" without a matrix


class StudyTask:
    """What every kind's task shares: the study's scenario (a dict, to pickle to workers) and
    the study seed every trial seed derives from."""

    scenario: dict[str, Any]

    @property
    def study_seed(self) -> int:
        return int(self.scenario["seed"])


@dataclass
class Task(StudyTask):
    """Trials sharing one (condition, shape, terrain, station): one unit of work for a worker."""

    scenario: dict[str, Any]
    shape: str
    terrain_id: int
    station_id: int
    trials: list[TrialSpec] = field(default_factory=list)
    condition: str = ""

    def trial_seed(self, spec: TrialSpec) -> int:
        return derive_seed(self.study_seed, "trial", spec.trial_id)
