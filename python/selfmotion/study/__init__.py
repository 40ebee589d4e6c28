"""The thesis' within-subject user study: design (Table I), recording, questionnaires,
simulated participants and the analysis (Tables II–IV, Figures 8–10).

Command line: ``python -m selfmotion.study {simulate,calibrate,analyze,power,run} …`` (``--help`` for each).
"""

from __future__ import annotations

from .analysis import METRICS, Analysis, TrialMetrics, analyze, trial_metrics
from .calibration import THESIS_TARGETS, Calibration, calibrate
from .design import CONDITION_CONFIG, CONDITIONS, Condition, Design, Scenario, Trial, condition_order, trial_file
from .live import run_participant
from .operator import OPERATOR_RATE, Memory, ParticipantModel, TrialOutcome, run_trial
from .questionnaire import ITEMS, Answers, read_answers, read_preferences, write_answers, write_preferences
from .simulate import simulate_participant, simulate_study, simulated_answers

__all__ = [
    "CONDITIONS",
    "CONDITION_CONFIG",
    "ITEMS",
    "METRICS",
    "OPERATOR_RATE",
    "THESIS_TARGETS",
    "Analysis",
    "Answers",
    "Calibration",
    "Condition",
    "Design",
    "Memory",
    "ParticipantModel",
    "Scenario",
    "Trial",
    "TrialMetrics",
    "TrialOutcome",
    "analyze",
    "calibrate",
    "condition_order",
    "read_answers",
    "read_preferences",
    "run_participant",
    "run_trial",
    "simulate_participant",
    "simulate_study",
    "simulated_answers",
    "trial_file",
    "trial_metrics",
    "write_answers",
    "write_preferences",
]
