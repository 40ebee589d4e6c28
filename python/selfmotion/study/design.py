"""The thesis' within-subject protocol (§II-C, Table I, Fig. 4): two conditions, complete
counterbalancing, 4 training and 3 experimental trials per condition."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .. import _native
from ..errors import StudyError

__all__ = [
    "CONDITIONS",
    "CONDITION_CONFIG",
    "Condition",
    "Design",
    "Scenario",
    "Trial",
    "condition_order",
    "trial_file",
]


@dataclass(frozen=True)
class Condition:
    """One condition of the study."""

    number: int
    key: str
    label: str
    short: str


#: Condition 1: end-effector control only; condition 2: with the novel null-space controller.
CONDITIONS: dict[int, Condition] = {
    1: Condition(1, "end_effector", "End-effector controller", "EE"),
    2: Condition(2, "novel", "Novel (null-space) controller", "NV"),
}

#: Server configuration (TOML) of each condition: both halt at joint limits (the thesis'
#: baseline); only condition 2 lets the left hand engage null-space control.
CONDITION_CONFIG: dict[int, str] = {
    1: "[teleop]\nlimit_policy = \"halt\"\n[teleop.null_space]\nenabled = false\n",
    2: "[teleop]\nlimit_policy = \"halt\"\n[teleop.null_space]\nenabled = true\n",
}


@dataclass(frozen=True)
class Scenario:
    """The trajectory-following task: a straight flange path from the start to the end sphere."""

    name: str
    q_start: npt.NDArray[np.float64]
    start: npt.NDArray[np.float64]
    end: npt.NDArray[np.float64]
    sphere_radius: float
    hand_speed: float

    @classmethod
    def thesis(cls) -> Scenario:
        """The project's reproduction of the thesis' front-to-back task (A6 stalls at ≈ 83 %)."""
        return cls.from_dict(_native.thesis_scenario())

    @property
    def length(self) -> float:
        """Length of the trajectory, m."""
        return float(np.linalg.norm(self.end - self.start))

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "name": self.name,
            "q_start": self.q_start.tolist(),
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "sphere_radius": self.sphere_radius,
            "hand_speed": self.hand_speed,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """Inverse of :meth:`as_dict`."""
        return cls(
            name=str(d["name"]),
            q_start=np.asarray(d["q_start"], dtype=np.float64),
            start=np.asarray(d["start"], dtype=np.float64),
            end=np.asarray(d["end"], dtype=np.float64),
            sphere_radius=float(d["sphere_radius"]),
            hand_speed=float(d["hand_speed"]),
        )


def condition_order(participant: int) -> tuple[int, int]:
    """Table I: odd participants (2k−1) do condition 1 first, even ones (2k) condition 2 first."""
    if participant < 1:
        raise ValueError(f"`participant`: numbers start at 1, got {participant}")
    return (1, 2) if participant % 2 == 1 else (2, 1)


@dataclass(frozen=True)
class Trial:
    """One trial of one participant."""

    participant: int
    condition: int
    kind: str  # "training" or "experimental"
    index: int  # 1-based within its kind and condition
    order: int  # 1-based position in the participant's session

    @property
    def experimental(self) -> bool:
        """Whether the trial counts for the analysis."""
        return self.kind == "experimental"

    def metadata(self, study: str) -> dict[str, str]:
        """The MCAP ``selfmotion.session`` metadata of the trial."""
        return {
            "study": study,
            "participant": str(self.participant),
            "condition": str(self.condition),
            "condition_name": CONDITIONS[self.condition].key,
            "kind": self.kind,
            "trial": str(self.index),
            "order": str(self.order),
        }


def trial_file(study_dir: str | os.PathLike[str], trial: Trial) -> Path:
    """Where a trial's recording lives: ``p07/c2_experimental_3.mcap``."""
    return Path(study_dir) / f"p{trial.participant:02d}" / (
        f"c{trial.condition}_{trial.kind}_{trial.index}.mcap"
    )


@dataclass
class Design:
    """A study: participants, trials per condition, the task, and how it was run."""

    name: str = "selfmotion-study"
    participants: int = 26
    training_trials: int = 4
    experimental_trials: int = 3
    #: The longest trial, s: the thesis gave two minutes.
    trial_time: float = 120.0
    backend: Literal["kinematic", "rapier"] = "rapier"
    simulated: bool = False
    seed: int | None = None
    scenario: Scenario = field(default_factory=Scenario.thesis)
    controller_mass: float = 0.2
    sample_rate: float = 100.0
    #: Hypothesis 2 ("no difference in completion time") is tested for equivalence within
    #: ±this many seconds (TOST): a difference under 5 s — an eighth of the thesis' median
    #: completion time — is taken as practically irrelevant.
    equivalence_margin: float = 5.0

    def __post_init__(self) -> None:
        if self.participants < 1:
            raise ValueError(f"`participants`: must be ≥ 1, got {self.participants}")
        if self.training_trials < 0 or self.experimental_trials < 1:
            raise ValueError("`experimental_trials` must be ≥ 1 and `training_trials` ≥ 0")
        if not (self.equivalence_margin > 0):
            raise ValueError(f"`equivalence_margin`: must be positive, got {self.equivalence_margin}")
        if not (self.trial_time > 0):
            raise ValueError(f"`trial_time`: must be positive, got {self.trial_time}")
        if self.backend not in ("kinematic", "rapier"):
            raise ValueError(f"`backend`: expected 'kinematic' or 'rapier', got {self.backend!r}")

    def trials(self, participant: int) -> list[Trial]:
        """A participant's trials in the order they are run (Fig. 4)."""
        out: list[Trial] = []
        for condition in condition_order(participant):
            for kind, count in (("training", self.training_trials), ("experimental", self.experimental_trials)):
                for i in range(1, count + 1):
                    out.append(Trial(participant, condition, kind, i, len(out) + 1))
        return out

    def all_trials(self) -> list[Trial]:
        """Every trial of every participant."""
        return [t for p in range(1, self.participants + 1) for t in self.trials(p)]

    def save(self, study_dir: str | os.PathLike[str]) -> Path:
        """Writes ``study.json``."""
        path = Path(study_dir) / "study.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        d = asdict(self)
        d["scenario"] = self.scenario.as_dict()
        d["conditions"] = {str(k): asdict(v) for k, v in CONDITIONS.items()}
        path.write_text(json.dumps(d, indent=2) + "\n")
        return path

    @classmethod
    def load(cls, study_dir: str | os.PathLike[str]) -> Design:
        """Reads ``study.json``."""
        path = Path(study_dir) / "study.json"
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise StudyError(f"{path} not found: not a study directory") from None
        except json.JSONDecodeError as e:
            raise StudyError(f"{path}: {e}") from None
        d.pop("conditions", None)
        d["scenario"] = Scenario.from_dict(d["scenario"])
        try:
            return cls(**d)
        except TypeError as e:
            raise StudyError(f"{path}: {e}") from None
