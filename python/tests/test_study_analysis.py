"""The analysis fixes of a study run with people: nearest resampling, untracked samples, the
unfinished-trial rule, equivalence, order, reliability, bootstrap intervals and power."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from selfmotion import metrics, stats
from selfmotion.study import analysis


def test_resampling_takes_the_nearest_sample_not_the_next() -> None:
    t = np.array([0.0, 0.009, 0.012, 0.020, 0.031])
    # Grid 0, 0.01, 0.02, 0.03: 0.009 is nearer to 0.01 than 0.012 is.
    assert analysis._resample(t, 100.0).tolist() == [0, 1, 3, 4]
    # Irregular sampling never skips a sample that is some grid point's nearest.
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.008, 0.012, 500))
    grid = np.arange(t[0], t[-1] + 0.005, 0.01)
    nearest = {int(np.argmin(np.abs(t - g))) for g in grid}
    assert set(analysis._resample(t, 100.0).tolist()) == nearest


def test_untracked_samples_are_left_out_of_the_effort() -> None:
    n = 200
    t = np.arange(n) * 0.01
    x = 0.3 + 0.05 * np.sin(t)
    frame = pd.DataFrame(
        {
            "t": t,
            "right.position[0]": x,
            "right.position[1]": np.full(n, -0.2),
            "right.position[2]": np.full(n, 1.0),
            "right.tracked": np.ones(n, dtype=int),
        }
    )
    # The first sample: the controller not yet tracked, at the origin.
    frame.loc[0, ["right.position[0]", "right.position[1]", "right.position[2]", "right.tracked"]] = [0, 0, 0, 0]
    times, hand = analysis._tracked_hand(frame, 100.0)
    assert times[0] == pytest.approx(0.01) and np.all(hand[:, 2] == 1.0)
    work = metrics.effort_samples(hand, times)
    # A smooth 5 cm sway: micro-joules per sample, no spike from the origin.
    assert work.max() < 1e-5
    spiked = metrics.effort_samples(frame[[f"right.position[{i}]" for i in range(3)]].to_numpy(), t)
    assert spiked.max() > 0.1


def _trials(rows: list[tuple[int, int, float, float | None, float, bool]]) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"participant": p, "condition": c, "trial": i, "trajectory_accuracy": ta,
             "completion_time": ct if ct is not None else np.nan, "effort": e, "completed": done}
            for i, (p, c, ta, ct, e, done) in enumerate(rows)
        ]
    )


def test_an_unfinished_trial_is_never_scored_as_accurate() -> None:
    exp = _trials(
        [
            (1, 1, 0.10, 40.0, 0.2, True),
            (1, 1, 0.01, None, 0.1, False),  # stalled early: few planes reached, a "good" TA
            (1, 2, 0.03, 35.0, 0.1, True),
            (2, 1, 0.08, 38.0, 0.3, True),
            (2, 2, 0.04, 36.0, 0.1, True),
        ]
    )
    excluded = analysis._per_participant(exp, "exclude", 120.0).set_index(["participant", "condition"])
    assert excluded.loc[(1, 1), "trajectory_accuracy"] == pytest.approx(0.10)
    assert excluded.loc[(1, 1), "unfinished"] == 1 and excluded.loc[(1, 1), "trials"] == 2
    worst = analysis._per_participant(exp, "worst_case", 120.0).set_index(["participant", "condition"])
    # The worst finished TA of the study, 0.10, and the time limit.
    assert worst.loc[(1, 1), "trajectory_accuracy"] == pytest.approx(0.10)
    assert worst.loc[(1, 1), "completion_time"] == pytest.approx((40.0 + 120.0) / 2)
    raw = analysis._per_participant(exp, "include", 120.0).set_index(["participant", "condition"])
    assert raw.loc[(1, 1), "trajectory_accuracy"] == pytest.approx(0.055)


def test_equivalence_needs_the_difference_inside_the_margin(rng: np.random.Generator) -> None:
    a = rng.normal(37.0, 5.0, 26)
    same = a + rng.normal(0.0, 1.0, 26)
    eq = stats.tost(a, same, margin=5.0)
    assert eq.equivalent and eq.p < 0.05
    shifted = a + 12.0 + rng.normal(0.0, 1.0, 26)
    assert not stats.tost(a, shifted, margin=5.0).equivalent
    # Few noisy pairs: not significantly different, and not shown equivalent either.
    noisy = rng.normal(37.0, 20.0, 6)
    assert not stats.tost(noisy, rng.normal(37.0, 20.0, 6), margin=5.0).equivalent
    with pytest.raises(ValueError):
        stats.tost(a, same, margin=0.0)


def test_cronbach_alpha_known_answers() -> None:
    # Parallel items: α = 1.
    assert stats.cronbach_alpha([[1, 2], [2, 3], [3, 4]]) == pytest.approx(1.0)
    # k/(k−1)·(1 − Σ var_i / var_total) by hand for a 4 × 3 matrix.
    x = np.array([[2, 1, 2], [1, 1, 0], [2, 2, 2], [0, 1, 0]], dtype=float)
    k = 3
    expected = k / (k - 1) * (1 - x.var(axis=0, ddof=1).sum() / x.sum(axis=1).var(ddof=1))
    assert stats.cronbach_alpha(x) == pytest.approx(expected)
    assert np.isnan(stats.cronbach_alpha([[1, 1]]))


def test_bootstrap_intervals_hold_the_estimate_and_are_seeded(rng: np.random.Generator) -> None:
    a = rng.lognormal(-3, 0.5, 26)
    b = a * rng.uniform(0.5, 1.3, 26)
    ci = stats.bootstrap_ci(a, b, resamples=500, seed=1)
    assert ci["median_a"][0] <= np.median(a) <= ci["median_a"][1]
    r = stats.compare(a, b, alternative="greater", convention="scipy", method="approx").r
    assert ci["r"][0] <= r <= ci["r"][1]
    assert stats.bootstrap_ci(a, b, resamples=500, seed=1) == ci


def test_power_matches_the_known_size_and_grows_with_the_effect() -> None:
    size, se = stats.power(0.0, 26, simulations=600, seed=2)
    assert abs(size - 0.05) < 4 * se + 0.01
    p5, _ = stats.power(0.5, 26, simulations=600, seed=2)
    p8, _ = stats.power(0.8, 26, simulations=600, seed=2)
    # One-tailed, α = .05, d_z = 0.5 with 26 pairs: about 0.8 (t-test 0.84, Wilcoxon ≈ 0.95 of it).
    assert 0.65 < p5 < 0.92 and p8 > p5
    done = subprocess.run(
        [sys.executable, "-m", "selfmotion.study", "power", "--effect", "0.5", "--n", "26", "--simulations", "200"],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "power of the Wilcoxon signed-rank test" in done.stdout
