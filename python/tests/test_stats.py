"""selfmotion.stats.compare against scipy and the thesis' Table III."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as st

from selfmotion import stats


def test_effect_size_reproduces_table_iii() -> None:
    assert stats.effect_size(3.8351, 26) == pytest.approx(0.5318, abs=5e-5)
    assert stats.effect_size(3.6065, 26) == pytest.approx(0.5001, abs=5e-5)
    assert stats.effect_size(-3.3411, 24) == pytest.approx(-0.4822, abs=5e-5)


@pytest.mark.parametrize("alternative", ["two-sided", "greater", "less"])
def test_compare_agrees_with_scipy(rng: np.random.Generator, alternative: str) -> None:
    a = rng.lognormal(-3, 0.6, 26)
    b = a * rng.uniform(0.2, 1.1, 26)
    r = stats.compare(a, b, alternative=alternative, method="approx", convention="scipy")  # type: ignore[arg-type]
    ref = st.wilcoxon(a, b, alternative=alternative, method="approx", correction=True)
    assert r.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert r.a.median == pytest.approx(np.median(a)) and r.b.mean == pytest.approx(np.mean(b))
    assert r.a.sd == pytest.approx(np.std(a, ddof=1))
    assert r.a.shapiro_p == pytest.approx(st.shapiro(a).pvalue)
    assert r.levene_p == pytest.approx(st.levene(a, b, center="mean").pvalue)
    # T = W+: the sum of the ranks of the positive differences.
    d = a - b
    ranks = st.rankdata(np.abs(d))
    assert r.t == pytest.approx(ranks[d > 0].sum())
    # The normal approximation behind scipy's p.
    if alternative == "greater":
        assert r.p == pytest.approx(st.norm.sf(r.z), rel=1e-9)
    assert r.r == pytest.approx(r.z / np.sqrt(52))


def test_signed_rank_matlab_convention() -> None:
    # 26 pairs, every difference positive: T = 351, z = (351 − 175.5 − 0.5)/σ.
    a = np.arange(1, 27, dtype=float) + 100
    b = np.arange(1, 27, dtype=float) * 0.5
    t, z, n = stats.signed_rank(a, b)
    sigma = np.sqrt(26 * 27 * 53 / 24)
    assert (t, n) == (351.0, 26)
    assert z == pytest.approx((351 - 175.5 - 0.5) / sigma)


def test_zero_differences_are_dropped_but_counted_in_n(rng: np.random.Generator) -> None:
    a = rng.normal(size=20)
    b = a.copy()
    b[:15] -= 0.5
    r = stats.compare(a, b, alternative="greater")
    assert r.n_nonzero == 15 and r.n_pairs == 20
    assert r.r == pytest.approx(r.z / np.sqrt(40))


def test_compare_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="same length"):
        stats.compare([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="NaN"):
        stats.compare([1.0, np.nan, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="alternative"):
        stats.compare([1.0, 2.0], [2.0, 3.0], alternative="bigger")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        stats.compare(["a", "b"], ["c", "d"])


def test_as_dict_names_columns_by_group() -> None:
    r = stats.compare([1.0, 2.0, 3.5, 4.0], [0.5, 1.5, 3.0, 3.0], names=("EE", "NV"))
    d = r.as_dict()
    assert d["ee_median"] == pytest.approx(2.75) and d["nv_mean"] == pytest.approx(2.0)
    assert d["wilcoxon_t"] == r.t and d["r"] == r.r and "ee_name" not in d


def _differences_with_rank_sum(t_plus: int, n: int = 26) -> np.ndarray:
    """Differences ±1..±n whose positive ranks sum to ``t_plus`` (largest ranks first)."""
    positive: set[int] = set()
    total = 0
    for i in range(n, 0, -1):
        if total + i <= t_plus:
            positive.add(i)
            total += i
    assert total == t_plus
    return np.array([i if i in positive else -i for i in range(1, n + 1)], dtype=float)


def test_two_tailed_matlab_has_no_continuity_correction_as_the_thesis_time_row() -> None:
    # Table III, completion time: T = 172, N = 26 → MATLAB's signrank z = −0.0889, p = .9292.
    d = _differences_with_rank_sum(172)
    r = stats.compare(d, np.zeros(26), alternative="two-sided")
    assert r.t == 172 and r.method == "approx"
    assert r.z == pytest.approx(-0.0889, abs=5e-5)
    assert r.p == pytest.approx(0.9292, abs=5e-5)
    # scipy's convention corrects both tails: z = −0.0762, p = .9393.
    s = stats.compare(d, np.zeros(26), alternative="two-sided", method="approx", convention="scipy")
    assert s.z == pytest.approx(-0.0762, abs=5e-5)
    assert s.p == pytest.approx(0.9393, abs=5e-5)


def test_one_tailed_matlab_reproduces_table_iii_z_and_r() -> None:
    r = stats.compare(_differences_with_rank_sum(327), np.zeros(26), alternative="greater")
    assert r.z == pytest.approx(3.8351, abs=5e-5)
    assert r.r == pytest.approx(0.5318, abs=5e-5)
    assert r.p == pytest.approx(st.norm.sf(3.8351), rel=1e-3)


def test_exact_method_for_fifteen_or_fewer_differences() -> None:
    # All ten differences positive: T = 55 is the largest of 2¹⁰ equally likely sums.
    r = stats.compare(np.arange(1, 11, dtype=float), np.zeros(10), alternative="greater")
    assert r.method == "exact"
    assert r.p == pytest.approx(1 / 1024)
    two = stats.compare(np.arange(1, 11, dtype=float), np.zeros(10), alternative="two-sided")
    assert two.p == pytest.approx(2 / 1024)
    # Without ties it is scipy's exact distribution; with ties it still enumerates the signs.
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=12), rng.normal(size=12)
    for alternative in ("two-sided", "greater", "less"):
        ref = st.wilcoxon(a, b, method="exact", alternative=alternative).pvalue
        assert stats.exact_signed_rank_p(a, b, alternative) == pytest.approx(ref)  # type: ignore[arg-type]
    tied = stats.exact_signed_rank_p([1.0, 1.0, 2.0, 3.0, -1.0], np.zeros(5), "greater")
    # Ranks 2, 2, 4, 5, 2 (ties averaged); T = 13 of 15; P(T ≥ 13) = 4 of 32 sign patterns.
    assert tied == pytest.approx(4 / 32)
    assert stats.compare(np.arange(1, 17, dtype=float), np.zeros(16)).method == "approx"


def test_normality_follows_swtest_kurtosis_rule(rng: np.random.Generator) -> None:
    heavy = rng.standard_t(3, 40)
    light = rng.uniform(size=40)
    assert st.kurtosis(heavy, fisher=False) > 3 > st.kurtosis(light, fisher=False)
    test, w, p = stats.normality(heavy)
    assert test == "shapiro-francia"
    # W' is the squared correlation of the ordered sample with the normal scores.
    m = st.norm.ppf((np.arange(1, 41) - 3 / 8) / (40 + 1 / 4))
    assert w == pytest.approx(np.corrcoef(np.sort(heavy), m)[0, 1] ** 2)
    assert 0 < p < 1
    assert stats.normality(light)[0] == "shapiro-wilk"
    assert stats.normality(light)[2] == pytest.approx(st.shapiro(light).pvalue)
    assert stats.normality(heavy, convention="scipy")[0] == "shapiro-wilk"
    r = stats.compare(heavy, light)
    assert r.a.normality_test == "shapiro-francia" and r.b.normality_test == "shapiro-wilk"
