"""selfmotion.metrics on hand-made paths with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from selfmotion import errors, metrics

START = np.array([0.0, 0.0, 0.0])
END = np.array([1.0, 0.0, 0.0])


def line(n: int = 2001) -> np.ndarray:
    x = np.linspace(0, 1, n)
    return np.stack([x, np.zeros(n), np.zeros(n)], axis=1)


def test_straight_path_has_zero_accuracy_error() -> None:
    ta = metrics.trajectory_accuracy(line(), START, END)
    assert ta.value == pytest.approx(0.0, abs=1e-15)
    assert ta.barycentres.shape == (30, 3) and ta.complete
    np.testing.assert_allclose(ta.plane_positions, np.arange(1, 31) / 31)


def test_a_bump_gives_its_height() -> None:
    path = line()
    bump = 0.04
    # A smooth 4 cm bump in y, centred between two planes' worth of path.
    path[:, 1] = bump * np.exp(-(((path[:, 0] - 0.5) / 0.05) ** 2))
    ta = metrics.trajectory_accuracy(path, START, END, planes=30, tolerance=0.005)
    # The plane nearest the bump's top (x = 15/31 or 16/31) sees nearly all of it.
    expected = max(bump * np.exp(-(((i / 31 - 0.5) / 0.05) ** 2)) for i in range(1, 31))
    assert ta.value == pytest.approx(expected, abs=0.002)
    assert ta.value == pytest.approx(bump, abs=0.005)


def test_repeated_passes_through_a_plane_are_averaged() -> None:
    # Go along y = +1 cm, come back along y = −1 cm... then forward again on y = +1 cm.
    x = np.linspace(0, 1, 1001)
    fwd = np.stack([x, np.full_like(x, 0.01), np.zeros_like(x)], axis=1)
    back = np.stack([x[::-1], np.full_like(x, -0.01), np.zeros_like(x)], axis=1)
    ta = metrics.trajectory_accuracy(np.concatenate([fwd, back, fwd]), START, END)
    # Two passes at +1 cm and one at −1 cm: the barycentre sits at +1/3 cm in every plane.
    np.testing.assert_allclose(ta.barycentres[:, 1], 0.01 / 3, atol=1e-12)
    assert ta.value == pytest.approx(0.01 / 3, abs=1e-12)


def test_planes_without_points_are_reported() -> None:
    half = line()[:1000]  # stops at x ≈ 0.5
    ta = metrics.trajectory_accuracy(half, START, END)
    assert ta.empty_planes == list(range(15, 30))
    assert np.all(np.isnan(ta.barycentres[15:])) and not ta.complete


def test_accuracy_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="`path`"):
        metrics.trajectory_accuracy(np.zeros((10, 2)), START, END)
    with pytest.raises(errors.MetricsError):
        metrics.trajectory_accuracy(line(), START, START)
    with pytest.raises(ValueError, match="`planes`"):
        metrics.trajectory_accuracy(line(), START, END, planes=0)
    with pytest.raises(errors.MetricsError):
        metrics.trajectory_accuracy(line(), START, END, tolerance=-1.0)


def test_completion_time_from_leaving_start_to_reaching_end() -> None:
    t = np.linspace(0, 10, 1001)
    x = np.clip((t - 2.0) / 6.0, 0, 1)  # waits 2 s, moves for 6 s, waits
    path = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    ct = metrics.completion_time(path, t, START, END, radius=0.05)
    # Leaves the 5 cm sphere at x = 0.05 (t = 2.3 s), enters the end sphere at x = 0.95 (t = 7.7 s).
    assert ct == pytest.approx(5.4, abs=0.011)
    assert metrics.completion_time(path[:500], t[:500], START, END, radius=0.05) is None


def test_effort_of_constant_velocity_is_zero() -> None:
    t = np.arange(0, 1, 0.01)
    p = np.stack([0.1 * t, 0.05 * t, np.zeros_like(t)], axis=1)
    assert metrics.effort(p, t, mass=0.2) == pytest.approx(0.0, abs=1e-12)


def test_effort_of_uniform_acceleration_is_m_a_ds() -> None:
    # x = a t²/2 sampled at 100 Hz: every step does work m·a·Δs (Δv/Δt = a exactly).
    a, m, dt = 2.0, 0.3, 0.01
    t = np.arange(0, 1 + dt / 2, dt)
    p = np.stack([0.5 * a * t**2, np.zeros_like(t), np.zeros_like(t)], axis=1)
    w = metrics.effort_samples(p, t, mass=m)
    ds = np.diff(p[:, 0])[1:]
    np.testing.assert_allclose(w, m * a * ds, rtol=1e-9)
    assert metrics.effort(p, t, mass=m) == pytest.approx(float(np.sum(m * a * ds)))
    assert metrics.mean_absolute_work(p, t, mass=m) == pytest.approx(float(np.mean(m * a * ds)))


def test_effort_refuses_time_going_backwards() -> None:
    p = np.zeros((5, 3))
    with pytest.raises(errors.MetricsError):
        metrics.effort(p, np.array([0, 1, 1, 2, 3.0]), mass=0.2)
    with pytest.raises(ValueError, match="`times`"):
        metrics.effort(p, np.arange(4.0), mass=0.2)


def test_van_der_laan_mirrors_items_3_6_8() -> None:
    # Every box next to the positive word: usefulness = satisfaction = +2.
    best = metrics.van_der_laan([2, 2, -2, 2, 2, -2, 2, -2, 2])
    assert (best.usefulness, best.satisfaction) == (2.0, 2.0)
    worst = metrics.van_der_laan([-2, -2, 2, -2, -2, 2, -2, 2, -2])
    assert (worst.usefulness, worst.satisfaction) == (-2.0, -2.0)
    mixed = metrics.van_der_laan([1, 0, -1, 2, 0, 1, 1, 0, 2])
    assert mixed.usefulness == pytest.approx((1 + 1 + 0 + 1 + 2) / 5)
    assert mixed.satisfaction == pytest.approx((0 + 2 - 1 + 0) / 4)


def test_van_der_laan_many_and_bad_answers() -> None:
    many = metrics.van_der_laan(np.array([[2, 2, -2, 2, 2, -2, 2, -2, 2], [0] * 9]))
    np.testing.assert_array_equal(many.usefulness, [2, 0])
    with pytest.raises(errors.MetricsError):
        metrics.van_der_laan([3, 0, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="`answers`"):
        metrics.van_der_laan([0] * 8)
