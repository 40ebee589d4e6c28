"""The live study runner with a real `selfmotion serve`: nothing is ever overwritten, a crash loses
no answer and no recording, resume and redo work, the trial ends itself at the red sphere or the
time limit, and the outcome, the participant record and the manifest are kept."""

from __future__ import annotations

import os
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import selfmotion_binary, server_config

from selfmotion import Client, Hand, errors, read_log
from selfmotion.study import Answers, Design, analyze, read_answers, run_participant, write_answers
from selfmotion.study.records import Manifest, Profile, sha256

PROFILE = Profile(31, "male", "left", "none", "2026-12-16", "v1.2")


def _design(**kw: object) -> Design:
    return Design(participants=2, training_trials=1, experimental_trials=1, backend="kinematic", **kw)  # type: ignore[arg-type]


def _answers(tmp: Path) -> str:
    path = tmp / "answers.csv"
    write_answers(path, [Answers(1, 1, (1,) * 9), Answers(1, 2, (2,) * 9)])
    return str(path)


class Experimenter:
    """Presses Enter: to start at once, to end after ``trial`` seconds; can crash on a prompt."""

    def __init__(self, trial: float = 0.6, crash_at: int | None = None) -> None:
        self.trial = trial
        self.crash_at = crash_at
        self.starts = 0
        self.prompts: list[str] = []

    def __call__(self, prompt: str) -> str:
        self.prompts.append(prompt)
        if "press Enter to start" in prompt:
            self.starts += 1
            if self.crash_at is not None and self.starts == self.crash_at:
                raise KeyboardInterrupt
        elif "reached the red sphere" in prompt:
            time.sleep(self.trial)
        elif "preferred" in prompt.lower() or "prefer" in prompt.lower():
            return "2"
        return ""


def _run(design: Design, out: Path, tag: str, ask: Experimenter, tmp: Path, **kw: object) -> object:
    return run_participant(
        design, out, 1, server=str(selfmotion_binary()), answers_csv=_answers(tmp), ask=ask,
        say=lambda _: None, base_config=server_config(f"{tag}-{os.getpid()}"), **kw,  # type: ignore[arg-type]
    )


def test_a_crash_mid_condition_loses_nothing_and_resume_continues(tmp_path: Path) -> None:
    out = tmp_path / "study"
    design = _design()
    # Participant 1: condition 1 (training, experimental), then condition 2: crash before its
    # second trial.
    with pytest.raises(KeyboardInterrupt):
        _run(design, out, "crash", Experimenter(crash_at=4), tmp_path, profile=PROFILE)
    manifest = Manifest.load(out)
    done = sorted(manifest.trials)
    assert done == ["p01/c1_experimental_1.mcap", "p01/c1_training_1.mcap", "p01/c2_training_1.mcap"]
    assert all(r.outcome == "aborted" and r.bytes > 0 for r in manifest.trials.values())
    # Condition 1's answers were saved when given.
    assert {(a.participant, a.condition) for a in read_answers(out / "questionnaire.csv")} == {(1, 1)}
    before = {rel: sha256(out / rel) for rel in done}
    # Running again without resume refuses: nothing is overwritten.
    with pytest.raises(errors.StudyError, match="exists"):
        _run(design, out, "again", Experimenter(), tmp_path)
    # A partial file left by a crash mid-trial is kept as a version when resuming.
    (out / "p01" / "c2_experimental_1.mcap").write_bytes(b"\x89MCAP0\r\npartial")
    report = _run(design, out, "resume", Experimenter(), tmp_path, resume=True)
    assert sorted(report.skipped) == done  # type: ignore[attr-defined]
    assert report.versions == ["p01/c2_experimental_1.v1.mcap"]  # type: ignore[attr-defined]
    assert {rel: sha256(out / rel) for rel in done} == before
    manifest = Manifest.load(out)
    assert manifest.versions["p01/c2_experimental_1.mcap"][0].outcome == "interrupted"
    assert {(a.participant, a.condition) for a in read_answers(out / "questionnaire.csv")} == {(1, 1), (1, 2)}
    assert (out / "participants_info.csv").read_text().splitlines()[1].startswith("1,31,male,left,none")
    assert not manifest.verify(out)
    # Redo one trial: the old recording stays, as a version.
    old = sha256(out / "p01" / "c1_training_1.mcap")
    report = _run(design, out, "redo", Experimenter(), tmp_path, resume=True, redo=["c1_training_1"])
    assert report.versions == ["p01/c1_training_1.v1.mcap"]  # type: ignore[attr-defined]
    assert sha256(out / "p01" / "c1_training_1.v1.mcap") == old
    # analyze refuses a tampered directory, listing the problem; --allow-incomplete goes on.
    with open(out / "p01" / "c1_experimental_1.mcap", "ab") as f:
        f.write(b"x")
    with pytest.raises(errors.StudyError) as refused:
        analyze(out)
    assert "c1_experimental_1.mcap" in str(refused.value) and "truncated" in str(refused.value)
    result = analyze(out, allow_incomplete=True)
    assert (out / "problems.md").exists() and len(result.trials) == 3


def test_a_new_participant_needs_a_profile_and_the_key_stays_outside(tmp_path: Path) -> None:
    out = tmp_path / "study"
    with pytest.raises(errors.StudyError, match="profile"):
        _run(_design(), out, "noprofile", Experimenter(), tmp_path)
    with pytest.raises(errors.StudyError, match="outside"):
        _run(_design(), out, "key", Experimenter(), tmp_path, profile=PROFILE, identity="A. Person", keys_dir=out / "keys")
    with pytest.raises(errors.StudyError):
        Profile(31, "male", "left", "none", "16.12.2026", "v1.2")


def test_the_time_limit_ends_the_trial_and_its_outcome_is_recorded(tmp_path: Path) -> None:
    out = tmp_path / "study"
    design = _design(trial_time=1.5)
    said: list[str] = []
    report = run_participant(
        design, out, 1, server=str(selfmotion_binary()), answers_csv=_answers(tmp_path),
        ask=Experimenter(trial=4.0), say=said.append, base_config=server_config(f"limit-{os.getpid()}"),
        profile=PROFILE, identity="A. Person", keys_dir=tmp_path / "keys",
    )
    assert set(report.outcomes.values()) == {"timed_out"}  # type: ignore[attr-defined]
    assert any("timed out" in s for s in said)
    log = read_log(out / "p01" / "c1_training_1.mcap", ["/state"])
    t = log["/state"]["t"].to_numpy()
    assert t[-1] - t[0] < 3.0, "the recording ended at the time limit, not at the experimenter's Enter"
    assert "A. Person" in (tmp_path / "keys" / "keys.csv").read_text()
    assert "A. Person" not in "".join(p.read_text(errors="ignore") for p in out.rglob("*.csv"))


def test_reaching_the_red_sphere_completes_the_trial(tmp_path: Path) -> None:
    design = _design(trial_time=30.0)
    # A short task: the finish sphere 6 cm above the start.
    sc = design.scenario
    design = replace(design, scenario=replace(sc, end=sc.start + np.array([0.0, 0.0, 0.06])))
    tag = f"sphere-{os.getpid()}"
    ended = threading.Event()
    config = server_config(tag)

    class Participant(Experimenter):
        """Drives the flange up with the right hand once the trial starts."""

        stop = threading.Event()

        def __call__(self, prompt: str) -> str:
            if "press Enter to start" in prompt:
                # The last trial's hand lets go before this one's starts (its client would
                # otherwise own the next server's control with a held trigger).
                self.stop.set()
                self.stop = threading.Event()
                threading.Thread(target=self.drive, args=(self.stop,), daemon=True).start()
                return ""
            if "reached the red sphere" in prompt:
                # The experimenter presses Enter only once the runner said the trial ended (at
                # the latest after a minute: then the trial was aborted and the test fails).
                ended.wait(60.0)
                ended.clear()
                return ""
            return super().__call__(prompt)

        def drive(self, stop: threading.Event) -> None:
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline:
                try:
                    client = Client(timeout=0.5, config_toml=config)
                    break
                except errors.SelfmotionError:
                    time.sleep(0.1)
            else:
                return
            with client:
                # As an operator would: the hand released, then the clutch pressed while it rises;
                # when the arm does not follow (this trial's server was not up yet to see the
                # release: the clutch engages on a press edge), let go and clutch again.
                z, t0 = 1.0, time.monotonic()
                try:
                    while time.monotonic() - t0 < 20 and not stop.is_set():
                        for _ in range(30):
                            client.send(right=Hand([0.3, -0.2, z], [0, 0, 0, 1], trigger=0.0))
                            time.sleep(0.01)
                        pressed = time.monotonic()
                        while time.monotonic() - pressed < 2 and not stop.is_set():
                            z += 0.001
                            client.send(right=Hand([0.3, -0.2, z], [0, 0, 0, 1], trigger=1.0))
                            time.sleep(0.01)
                            if client.state().mode == "end_effector":
                                pressed = time.monotonic()  # it follows: keep on
                except errors.SelfmotionError:
                    return

    def say(text: str) -> None:
        if "trial ended" in text:
            ended.set()

    report = run_participant(
        design, tmp_path / "study", 1, server=str(selfmotion_binary()), answers_csv=_answers(tmp_path),
        ask=Participant(), say=say, base_config=config, profile=PROFILE,
    )
    assert set(report.outcomes.values()) == {"completed"}, report  # type: ignore[attr-defined]
