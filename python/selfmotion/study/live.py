"""Running the study with people: one ``selfmotion serve`` per trial, recording to the trial's
MCAP file with its metadata, while the participant drives the arm from the operator console or
any other client; questionnaires and preferences at the prompt or from CSV files."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import StudyError
from .design import CONDITION_CONFIG, CONDITIONS, Design, trial_file
from .questionnaire import (
    Answers,
    prompt_answers,
    prompt_preference,
    read_answers,
    read_preferences,
    study_paths,
    write_answers,
    write_preferences,
)

__all__ = ["run_participant"]


def _server(binary: str | None) -> str:
    found = binary or shutil.which("selfmotion")
    if not found:
        raise StudyError("the `selfmotion` binary is not on PATH (build it with `cargo build --release`)")
    return found


def run_participant(
    design: Design,
    study_dir: str | os.PathLike[str],
    participant: int,
    server: str | None = None,
    answers_csv: str | None = None,
    preferences_csv: str | None = None,
    ask: Callable[[str], str] = input,
    say: Callable[[str], None] = print,
    base_config: str = "",
    console: bool = False,
) -> None:
    """Runs one participant's session: every trial of :meth:`Design.trials`, each a
    ``selfmotion serve --record`` the experimenter ends with Enter; then the questionnaires and
    the preferred controller (prompted, or taken from the CSV files).

    ``base_config`` is TOML put before each condition's settings (top-level keys and tables other
    than ``[teleop]``: services, loop, robot, …); ``console=True`` also serves the operator console
    (``serve --console``) for the participant's headset or browser."""
    if not 1 <= participant <= design.participants:
        raise StudyError(f"participant {participant} is not in 1..{design.participants}")
    root = Path(study_dir)
    design.save(root)
    binary = _server(server)
    given = {(a.participant, a.condition): a for a in read_answers(answers_csv)} if answers_csv else {}
    given_pref = read_preferences(preferences_csv) if preferences_csv else {}
    q_path, p_path = study_paths(root)
    answers = {(a.participant, a.condition): a for a in read_answers(q_path)} if q_path.exists() else {}
    prefs = read_preferences(p_path) if p_path.exists() else {}
    with tempfile.TemporaryDirectory() as tmp:
        configs = {}
        for c, text in CONDITION_CONFIG.items():
            configs[c] = Path(tmp) / f"condition{c}.toml"
            configs[c].write_text(base_config.rstrip() + "\n" + text if base_config else text)
        last_condition = None
        for trial in design.trials(participant):
            if last_condition is not None and trial.condition != last_condition:
                _questionnaire(participant, last_condition, given, answers, ask, say)
            last_condition = trial.condition
            path = trial_file(root, trial)
            path.parent.mkdir(parents=True, exist_ok=True)
            meta = [f"--meta={k}={v}" for k, v in trial.metadata(design.name).items()]
            say(
                f"participant {participant}, {CONDITIONS[trial.condition].label}, "
                f"{trial.kind} trial {trial.index}: recording to {path}"
            )
            ask("  press Enter to start the trial")
            proc = subprocess.Popen(
                [binary, "serve", "--config", str(configs[trial.condition]), "--backend", design.backend,
                 "--record", str(path), *meta, *(["--console"] if console else [])],
                stdout=subprocess.DEVNULL,
            )
            try:
                ask("  press Enter when the participant has reached the red sphere (or gives up)")
            finally:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            if proc.returncode not in (0, -signal.SIGINT):
                raise StudyError(f"the server exited with {proc.returncode} during {path.name}")
        if last_condition is not None:
            _questionnaire(participant, last_condition, given, answers, ask, say)
    prefs[participant] = given_pref[participant] if participant in given_pref else prompt_preference(participant, ask)
    write_answers(q_path, answers.values())
    write_preferences(p_path, prefs)


def _questionnaire(
    participant: int,
    condition: int,
    given: dict[tuple[int, int], Answers],
    answers: dict[tuple[int, int], Answers],
    ask: Callable[[str], str],
    say: Callable[[str], None],
) -> None:
    key = (participant, condition)
    if key in given:
        answers[key] = given[key]
        return
    say(f"van der Laan questionnaire — {CONDITIONS[condition].label} (+2 next to the left word … −2 next to the right word)")
    answers[key] = prompt_answers(participant, condition, ask)
