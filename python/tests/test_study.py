"""The study toolkit: design, questionnaires, and a short simulated study end to end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from selfmotion import errors
from selfmotion.study import (
    Answers,
    Design,
    analyze,
    condition_order,
    read_answers,
    read_preferences,
    simulate_study,
    write_answers,
)
from selfmotion.study.questionnaire import prompt_answers


def test_counterbalanced_order_follows_table_i() -> None:
    assert condition_order(1) == (1, 2) and condition_order(2) == (2, 1)
    assert condition_order(25) == (1, 2) and condition_order(26) == (2, 1)
    with pytest.raises(ValueError):
        condition_order(0)


def test_design_has_4_training_and_3_experimental_trials_per_condition() -> None:
    d = Design()
    trials = d.trials(2)
    assert len(trials) == 14
    assert [t.condition for t in trials] == [2] * 7 + [1] * 7
    assert [t.kind for t in trials[:7]] == ["training"] * 4 + ["experimental"] * 3
    assert [t.order for t in trials] == list(range(1, 15))
    assert len(d.all_trials()) == 26 * 14


def test_design_round_trips_through_study_json(tmp_path: Path) -> None:
    d = Design(participants=4, trial_time=12.5, backend="kinematic")
    d.save(tmp_path)
    back = Design.load(tmp_path)
    assert back.participants == 4 and back.trial_time == 12.5
    np.testing.assert_array_equal(back.scenario.q_start, d.scenario.q_start)
    with pytest.raises(errors.StudyError):
        Design.load(tmp_path / "nothing-here")


def test_answers_csv_round_trip_and_validation(tmp_path: Path) -> None:
    a = [Answers(1, 1, (2, 1, -2, 0, 1, -1, 2, -2, 1)), Answers(1, 2, (0,) * 9)]
    path = tmp_path / "q.csv"
    write_answers(path, a)
    assert read_answers(path) == a
    path.write_text("participant,condition,q1,q2,q3,q4,q5,q6,q7,q8,q9\n1,1,3,0,0,0,0,0,0,0,0\n")
    with pytest.raises(errors.StudyError, match="item 1"):
        read_answers(path)
    (tmp_path / "p.csv").write_text("participant,preferred\n1,3\n")
    with pytest.raises(errors.StudyError):
        read_preferences(tmp_path / "p.csv")


def test_prompt_repeats_until_valid() -> None:
    replies = iter(["x", "5", "2", "1", "0", "-1", "-2", "2", "1", "0", "-1"])
    a = prompt_answers(3, 2, ask=lambda _: next(replies))
    assert a.items == (2, 1, 0, -1, -2, 2, 1, 0, -1)


def test_short_simulated_study_writes_every_table_and_figure(tmp_path: Path) -> None:
    design = Design(participants=2, training_trials=1, experimental_trials=1, trial_time=25.0, backend="rapier")
    out = simulate_study(design, tmp_path / "study", seed=3)
    recordings = sorted(out.glob("p*/c*_*.mcap"))
    assert len(recordings) == 2 * 2 * 2
    result = analyze(out)
    names = {f.name for f in result.files}
    for stem in ("table2", "table3", "table4"):
        assert f"{stem}.csv" in names and f"{stem}.md" in names
    for fig in ("fig8_boxplots.png", "fig9_barycentres.png", "fig10_work.png"):
        assert fig in names
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 8 and set(trials.condition) == {1, 2}
    assert np.all(trials.trajectory_accuracy >= 0)
    table2 = pd.read_csv(out / "table2.csv")
    assert set(table2.group) == {"EE", "NV"} and len(table2) == 10
    assert "excluded_trials" in table2
    table3 = pd.read_csv(out / "table3.csv")
    assert set(table3.analysis) <= {"primary", "worst-case sensitivity"}
    assert "r_ci" in table3 and "wilcoxon_method" in table3
    for extra in ("table5_order.md", "table6_reliability.md"):
        assert extra in names
    assert set(result.reliability.scale) == {"usefulness", "satisfaction"}
    assert "Table III" in (out / "table3.md").read_text()
    prefs = read_preferences(out / "preference.csv")
    assert set(prefs) == {1, 2}
    # The same seed gives the same study.
    again = simulate_study(design, tmp_path / "again", seed=3)
    a = pd.read_csv(out / "trials.csv").drop(columns="path")
    b = pd.DataFrame(analyze(again).trials).drop(columns="path").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b, check_dtype=False)


def test_command_line_simulate_and_analyze(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    cmd = [sys.executable, "-m", "selfmotion.study", "simulate", "--participants", "2", "--training", "0",
           "--experimental", "1", "--trial-time", "15", "--backend", "kinematic", "--seed", "1", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Table III" in done.stdout and (out / "fig8_boxplots.png").exists()
    again = subprocess.run([sys.executable, "-m", "selfmotion.study", "analyze", str(out), "--out", str(tmp_path / "a2")],
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "a2" / "table2.md").exists()
    bad = subprocess.run([sys.executable, "-m", "selfmotion.study", "analyze", str(tmp_path / "empty")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not a study directory" in bad.stderr


def test_live_participant_records_every_trial_with_metadata(tmp_path: Path) -> None:
    import os
    import time

    from helpers import selfmotion_binary, server_config

    from selfmotion import read_log
    from selfmotion.study import run_participant

    design = Design(participants=2, training_trials=1, experimental_trials=1, backend="kinematic")
    answers = tmp_path / "answers.csv"
    write_answers(answers, [Answers(2, 1, (1,) * 9), Answers(2, 2, (2, 2, -2, 2, 2, -2, 2, -2, 2))])
    prefs = tmp_path / "prefs.csv"
    prefs.write_text("participant,preferred\n2,2\n")
    prompts: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        if "reached the red sphere" in prompt:
            time.sleep(1.0)  # the trial runs this long
        return ""

    from selfmotion.study.records import Profile

    out = tmp_path / "live"
    run_participant(
        design, out, 2, server=str(selfmotion_binary()), answers_csv=str(answers),
        preferences_csv=str(prefs), ask=ask, say=lambda _: None,
        base_config=server_config(f"live-{os.getpid()}"),
        profile=Profile(24, "female", "right", "occasional", "2026-12-16", "v1.2"),
    )
    files = sorted(p.name for p in (out / "p02").glob("*.mcap"))
    # Participant 2 starts with condition 2 (Table I).
    assert files == ["c1_experimental_1.mcap", "c1_training_1.mcap", "c2_experimental_1.mcap", "c2_training_1.mcap"]
    log = read_log(out / "p02" / "c2_training_1.mcap", channels=["/state"])
    meta = log.session()
    assert meta["participant"] == "2" and meta["condition"] == "2" and meta["kind"] == "training"
    assert meta["order"] == "1" and len(log["/state"]) > 100
    assert len([p for p in prompts if "press Enter to start" in p]) == 4
    assert read_preferences(out / "preference.csv") == {2: 2}
    assert {(a.participant, a.condition) for a in read_answers(out / "questionnaire.csv")} == {(2, 1), (2, 2)}
