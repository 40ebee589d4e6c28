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
    r = stats.compare(a, b, alternative=alternative)  # type: ignore[arg-type]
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
