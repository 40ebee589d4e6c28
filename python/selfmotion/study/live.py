"""Running the study with people: one ``selfmotion serve`` per trial, recording to the trial's
MCAP file with its metadata, while the participant drives the arm from the operator console or
any other client; questionnaires and preferences at the prompt or from CSV files.

What it guarantees, because the data come from people who will not come back:

- **nothing is ever overwritten**: an existing trial file stops the run unless ``resume`` (skip
  what is recorded, keep an interrupted attempt as a version and redo it) or ``redo`` names it
  (the old file is kept as ``<trial>.v1.mcap``, listed in the manifest);
- **the trial ends itself**: a watcher reads the server's state and stops the recording when the
  flange enters the red sphere (``completed``) or at the time limit (``timed_out``); the
  experimenter's Enter ends it otherwise (``aborted``: the participant gave up); a server that
  dies is a ``technical_failure`` and the trial can be retried at once;
- **every answer is saved when given**: the questionnaire after each condition and the
  preference at the end go to disk immediately (atomically), the manifest after every trial;
- **pseudonyms**: the participant number is all the study directory holds; the record the thesis
  reports (age, gender, handedness, VR experience) and the consent (date, form version) are in
  ``participants_info.csv``; the key to the person goes to a separate directory.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SelfmotionError, StudyError
from .design import CONDITION_CONFIG, CONDITIONS, Design, Trial, trial_file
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
from .records import Manifest, Profile, read_profiles, save_key, save_profile

__all__ = ["RunReport", "run_participant"]


def _server(binary: str | None) -> str:
    found = binary or shutil.which("selfmotion")
    if not found:
        raise StudyError("the `selfmotion` binary is not on PATH (build it with `cargo build --release`)")
    return found


@dataclass
class RunReport:
    """What :func:`run_participant` did: per trial file its outcome, and the files it kept as
    earlier versions."""

    outcomes: dict[str, str] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    versions: list[str] = field(default_factory=list)


def _rel(root: Path, trial: Trial) -> str:
    return str(trial_file(root, trial).relative_to(root))


def _trial_name(trial: Trial) -> str:
    return f"c{trial.condition}_{trial.kind}_{trial.index}"


def _check_design(root: Path, design: Design) -> None:
    """A study directory belongs to one design: refuse to mix."""
    if not (root / "study.json").exists():
        design.save(root)
        return
    saved = Design.load(root)
    same = (
        saved.participants == design.participants
        and saved.training_trials == design.training_trials
        and saved.experimental_trials == design.experimental_trials
        and saved.trial_time == design.trial_time
        and saved.backend == design.backend
        and saved.name == design.name
        and np.allclose(saved.scenario.q_start, design.scenario.q_start)
        and np.allclose(saved.scenario.end, design.scenario.end)
    )
    if not same:
        raise StudyError(f"{root / 'study.json'} describes another design: use a new study directory")


class _Watcher(threading.Thread):
    """Ends a trial: the flange in the red sphere, or the time limit."""

    def __init__(self, config_toml: str, design: Design, done: threading.Event) -> None:
        super().__init__(daemon=True)
        self.config_toml = config_toml
        self.design = design
        self.done = done
        self.outcome: str | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        from .. import Client

        start = time.monotonic()
        end, radius = self.design.scenario.end, self.design.scenario.sphere_radius
        client = None
        try:
            while not self.stop.is_set():
                if time.monotonic() - start >= self.design.trial_time:
                    self.outcome = "timed_out"
                    break
                if client is None:
                    try:
                        client = Client(timeout=0.2, config_toml=self.config_toml)
                    except SelfmotionError:
                        continue
                try:
                    state = client.state()
                except SelfmotionError:
                    continue
                if np.linalg.norm(state.flange[:3, 3] - end) <= radius:
                    self.outcome = "completed"
                    break
        finally:
            if client is not None:
                client.close()
            if self.outcome is not None:
                self.done.set()


def _run_trial(
    binary: str,
    config: Path,
    config_toml: str,
    path: Path,
    meta: list[str],
    design: Design,
    console: bool,
    ask: Callable[[str], str],
    say: Callable[[str], None],
    watch: bool,
) -> tuple[str, float, float, str]:
    """One recording: ``(outcome, started, ended, note)``."""
    started = time.time()
    proc = subprocess.Popen(
        [binary, "serve", "--config", str(config), "--backend", design.backend,
         "--record", str(path), *meta, *(["--console"] if console else [])],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    done = threading.Event()
    watcher = _Watcher(config_toml, design, done) if watch else None
    if watcher is not None:
        watcher.start()
    answered = threading.Event()

    def experimenter() -> None:
        try:
            ask(
                "  press Enter when the participant has reached the red sphere or gives up "
                "(the trial also ends by itself there, or at the time limit)"
            )
        except (EOFError, KeyboardInterrupt):
            pass
        answered.set()
        done.set()

    prompt = threading.Thread(target=experimenter, daemon=True)
    prompt.start()
    outcome = "aborted"
    try:
        while not done.wait(0.05):
            if proc.poll() is not None:
                break
        if watcher is not None and watcher.outcome is not None:
            outcome = watcher.outcome
    finally:
        if watcher is not None:
            watcher.stop.set()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if watcher is not None:
            watcher.join(timeout=2)
    ended = time.time()
    note = ""
    if proc.returncode not in (0, -signal.SIGINT):
        outcome = "technical_failure"
        note = (proc.stderr.read() if proc.stderr else "").strip()[-500:]
    if outcome in ("completed", "timed_out") and not answered.is_set():
        say(f"  trial ended: {outcome.replace('_', ' ')} — press Enter to go on")
        answered.wait()
    return outcome, started, ended, note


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
    resume: bool = False,
    redo: Sequence[str] = (),
    profile: Profile | None = None,
    keys_dir: str | os.PathLike[str] | None = None,
    identity: str | None = None,
    watch: bool = True,
) -> RunReport:
    """Runs one participant's session: every trial of :meth:`Design.trials`, each a
    ``selfmotion serve --record``; then the questionnaires and the preferred controller
    (prompted, or taken from the CSV files). See the module documentation for what it
    guarantees.

    ``resume`` skips trials already recorded with an outcome and redoes an interrupted one
    (kept as a version); ``redo`` names trials to record again (``"c1_experimental_2"``; the old
    file is kept as a version). ``profile`` (age, gender, handedness, VR experience, consent) is
    required for a new participant; ``identity`` (a name or e-mail) is written only to
    ``keys_dir``. ``base_config`` is TOML put before each condition's settings (services, loop,
    robot, …); ``console=True`` also serves the operator console. ``watch=False`` leaves ending
    every trial to the experimenter.

    Raises:
        StudyError: a trial file exists and neither ``resume`` nor ``redo`` covers it; a profile
        or consent is missing; the directory holds another design.
    """
    if not 1 <= participant <= design.participants:
        raise StudyError(f"participant {participant} is not in 1..{design.participants}")
    root = Path(study_dir)
    _check_design(root, design)
    binary = _server(server)
    trials = design.trials(participant)
    names = {_trial_name(t) for t in trials}
    unknown = [r for r in redo if r not in names]
    if unknown:
        raise StudyError(f"cannot redo {unknown}: participant {participant}'s trials are {sorted(names)}")
    manifest = Manifest.load(root)
    # Refuse before anything runs: an existing file is never overwritten silently.
    for t in trials:
        rel = _rel(root, t)
        if (root / rel).exists() and not resume and _trial_name(t) not in redo:
            raise StudyError(
                f"{rel} exists: use resume to continue participant {participant}, "
                f"or redo {_trial_name(t)} to record it again (the old file is kept)"
            )
    if participant not in read_profiles(root):
        if profile is None:
            raise StudyError(f"participant {participant}: no profile and consent record (age, gender, handedness, VR experience, consent date and form)")
        save_profile(root, participant, profile)
    elif profile is not None:
        save_profile(root, participant, profile)
    if identity is not None:
        if keys_dir is None:
            raise StudyError("an identity goes to a separate keys directory: give keys_dir")
        keys = Path(keys_dir)
        if keys.resolve() == root.resolve() or root.resolve() in keys.resolve().parents:
            raise StudyError("keep the keys directory outside the study directory")
        save_key(keys, design.name, participant, identity)
    given = {(a.participant, a.condition): a for a in read_answers(answers_csv)} if answers_csv else {}
    given_pref = read_preferences(preferences_csv) if preferences_csv else {}
    q_path, p_path = study_paths(root)
    report = RunReport()
    with tempfile.TemporaryDirectory() as tmp:
        configs: dict[int, tuple[Path, str]] = {}
        for c, text in CONDITION_CONFIG.items():
            full = base_config.rstrip() + "\n" + text if base_config else text
            configs[c] = (Path(tmp) / f"condition{c}.toml", full)
            configs[c][0].write_text(full)
        for k, trial in enumerate(trials):
            rel = _rel(root, trial)
            path = root / rel
            name = _trial_name(trial)
            recorded = rel in manifest.trials and path.exists()
            if path.exists():
                if resume and recorded and name not in redo:
                    report.skipped.append(rel)
                    report.outcomes[rel] = manifest.trials[rel].outcome
                else:
                    kept = manifest.keep_version(root, rel, note="redone" if name in redo else "interrupted")
                    if kept is not None:
                        report.versions.append(str(kept.relative_to(root)))
            if rel not in report.skipped:
                path.parent.mkdir(parents=True, exist_ok=True)
                meta = [f"--meta={key}={v}" for key, v in trial.metadata(design.name).items()]
                while True:
                    say(
                        f"participant {participant}, {CONDITIONS[trial.condition].label}, "
                        f"{trial.kind} trial {trial.index}: recording to {path}"
                    )
                    ask("  press Enter to start the trial")
                    config, toml_text = configs[trial.condition]
                    outcome, started, ended, note = _run_trial(
                        binary, config, toml_text, path, meta, design, console, ask, say, watch
                    )
                    manifest.record(root, rel, outcome, started, ended, note)
                    report.outcomes[rel] = outcome
                    if outcome != "technical_failure":
                        break
                    say(f"  the server failed ({note or 'no message'}); the recording is kept")
                    if ask("  retry this trial? [Y/n] ").strip().lower() in ("n", "no"):
                        break
                    kept = manifest.keep_version(root, rel, note="technical failure")
                    if kept is not None:
                        report.versions.append(str(kept.relative_to(root)))
            last_of_condition = k + 1 == len(trials) or trials[k + 1].condition != trial.condition
            if last_of_condition:
                _questionnaire(participant, trial.condition, given, q_path, ask, say)
    prefs = read_preferences(p_path) if p_path.exists() else {}
    if participant not in prefs:
        prefs[participant] = given_pref[participant] if participant in given_pref else prompt_preference(participant, ask)
        write_preferences(p_path, prefs)
    return report


def _questionnaire(
    participant: int,
    condition: int,
    given: dict[tuple[int, int], Answers],
    q_path: Path,
    ask: Callable[[str], str],
    say: Callable[[str], None],
) -> None:
    """Asks (or takes) one condition's answers and saves them at once, unless already saved."""
    answers = {(a.participant, a.condition): a for a in read_answers(q_path)} if q_path.exists() else {}
    key = (participant, condition)
    if key in answers:
        return
    if key in given:
        answers[key] = given[key]
    else:
        say(f"van der Laan questionnaire — {CONDITIONS[condition].label} (+2 next to the left word … −2 next to the right word)")
        answers[key] = prompt_answers(participant, condition, ask)
    write_answers(q_path, answers.values())
