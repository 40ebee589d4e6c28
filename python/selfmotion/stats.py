"""Paired comparison of two conditions, as in the thesis' Tables II and III (scipy underneath).

The thesis analysed with MATLAB: ``signrank`` for the Wilcoxon signed-rank test and ``swtest``
for normality. :func:`compare` follows it by default (``convention="matlab"``):

- ``T`` is the sum of the ranks of the positive differences ``a − b`` (zero differences dropped,
  ties given average ranks);
- with at most 15 non-zero differences the p-value is exact (the distribution of ``T`` over all
  2ⁿ sign assignments of the observed ranks, ties included), as ``signrank``'s default method;
  above, the normal approximation with the tie correction, and the continuity correction only
  for a one-tailed test (``signrank`` applies none two-tailed: the thesis' completion-time row,
  T = 172 with N = 26, gives z = −0.0889, p = .9292);
- normality: Shapiro–Francia when the sample's kurtosis exceeds 3, Shapiro–Wilk otherwise (as
  ``swtest``);
- the effect size ``r = z / √(2N)`` with N the number of pairs (Table III: z = 3.8351 with N = 26
  gives r = 0.5318); ``z`` is always the normal approximation, also when ``p`` is exact.

``convention="scipy"`` gives scipy's defaults instead: Shapiro–Wilk always, and
``scipy.stats.wilcoxon`` with the continuity correction on both tails.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy import stats as _st

__all__ = [
    "Comparison",
    "Equivalence",
    "GroupSummary",
    "bootstrap_ci",
    "compare",
    "cronbach_alpha",
    "effect_size",
    "exact_signed_rank_p",
    "normality",
    "power",
    "shapiro_francia",
    "signed_rank",
    "tost",
]

Alternative = Literal["two-sided", "less", "greater"]
Convention = Literal["matlab", "scipy"]

#: Up to this many non-zero differences MATLAB's ``signrank`` computes the exact p-value.
EXACT_MAX = 15


@dataclass(frozen=True)
class GroupSummary:
    """Descriptive statistics and the normality test of one condition.

    ``shapiro_w`` and ``shapiro_p`` hold the statistic and p-value of the test named in
    ``normality_test`` (``"shapiro-wilk"`` or ``"shapiro-francia"``; ``""`` when there are too
    few values or no spread)."""

    name: str
    n: int
    median: float
    mean: float
    sd: float
    shapiro_w: float
    shapiro_p: float
    normality_test: str = "shapiro-wilk"


@dataclass(frozen=True)
class Comparison:
    """Result of :func:`compare` (one row of Tables II/III).

    Attributes:
        a, b: the two conditions' summaries.
        levene_f, levene_p: Levene's test for equal variances (centred on the mean, as MATLAB's
            ``vartestn(..., 'TestType', 'LeveneAbsolute')``); NaN below 3 pairs or without spread.
        t: Wilcoxon signed-rank statistic, the sum of the ranks of positive ``a − b``.
        p: its p-value for ``alternative`` (scipy, normal approximation unless ``method`` says
            otherwise).
        z: normal approximation of ``t`` (tie and continuity corrected).
        r: effect size ``z / √(2N)``.
        n_pairs: N, the number of pairs; ``n_nonzero`` the pairs with a non-zero difference.
        alternative: ``"two-sided"``, ``"less"`` (a < b) or ``"greater"`` (a > b).
        method: ``"exact"`` or ``"approx"``, how ``p`` was computed.
        convention: ``"matlab"`` or ``"scipy"``.
    """

    a: GroupSummary
    b: GroupSummary
    levene_f: float
    levene_p: float
    t: float
    p: float
    z: float
    r: float
    n_pairs: int
    n_nonzero: int
    alternative: str
    method: str = "approx"
    convention: str = "matlab"

    def as_dict(self) -> dict[str, Any]:
        """A flat dict for tables: each group's fields prefixed by its lower-cased name
        (``ee_median``, ``nv_shapiro_p``, …), then ``levene_f``, ``wilcoxon_p``, ``z``, ``r``, …"""
        out: dict[str, Any] = {}
        for g in (self.a, self.b):
            for k, v in asdict(g).items():
                if k != "name":
                    out[f"{g.name.lower()}_{k}"] = v
        out.update(
            levene_f=self.levene_f,
            levene_p=self.levene_p,
            wilcoxon_t=self.t,
            wilcoxon_p=self.p,
            z=self.z,
            r=self.r,
            n_pairs=self.n_pairs,
            n_nonzero=self.n_nonzero,
            alternative=self.alternative,
            wilcoxon_method=self.method,
            convention=self.convention,
        )
        return out


def effect_size(z: float, n: int) -> float:
    """``r = z / √(2N)`` for a paired test over N pairs."""
    if n < 1:
        raise ValueError(f"`n`: must be ≥ 1, got {n}")
    return z / math.sqrt(2 * n)


def signed_rank(
    a: npt.ArrayLike, b: npt.ArrayLike, correction: bool = True
) -> tuple[float, float, int]:
    """``(T, z, n_nonzero)`` of the Wilcoxon signed-rank test of ``a − b`` (see module doc);
    ``correction`` applies the continuity correction to ``z``."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    d = d[d != 0]
    n = int(d.size)
    if n == 0:
        return 0.0, 0.0, 0
    ranks = _st.rankdata(np.abs(d))
    t_plus = float(np.sum(ranks[d > 0]))
    mean = n * (n + 1) / 4
    _, counts = np.unique(ranks, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24 - float(np.sum(counts**3 - counts)) / 48
    if var <= 0:
        return t_plus, 0.0, n
    diff = t_plus - mean
    if correction:
        diff -= 0.5 * np.sign(diff)
    return t_plus, float(diff / math.sqrt(var)), n


def exact_signed_rank_p(a: npt.ArrayLike, b: npt.ArrayLike, alternative: Alternative) -> float:
    """The exact p-value of the signed-rank statistic of ``a − b``: its distribution over all
    2ⁿ sign assignments of the observed (tie-averaged) ranks of the n non-zero differences.
    Refuses more than 20 (2²⁰ assignments)."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    d = d[d != 0]
    n = int(d.size)
    if n == 0:
        return 1.0
    if n > 20:
        raise ValueError(f"exact p-values are computed for at most 20 differences, got {n}")
    # Doubled ranks are integers even with ties (average ranks are multiples of 0.5).
    ranks2 = np.rint(2 * _st.rankdata(np.abs(d))).astype(np.int64)
    t2 = int(np.sum(ranks2[d > 0]))
    counts = np.zeros(int(ranks2.sum()) + 1, dtype=np.float64)
    counts[0] = 1.0
    for r in ranks2:
        shifted = np.zeros_like(counts)
        shifted[r:] = counts[: counts.size - r]
        counts = counts + shifted
    pmf = counts / counts.sum()
    lower = float(pmf[: t2 + 1].sum())
    upper = float(pmf[t2:].sum())
    if alternative == "greater":
        return min(1.0, upper)
    if alternative == "less":
        return min(1.0, lower)
    return min(1.0, 2 * min(lower, upper))


def shapiro_francia(x: npt.ArrayLike) -> tuple[float, float]:
    """The Shapiro–Francia test ``(W', p)`` (Royston 1993's normal approximation of ln(1 − W'),
    as MATLAB's ``swtest`` for leptokurtic samples); needs 5 ≤ n ≤ 5000."""
    v = np.sort(np.asarray(x, dtype=np.float64).ravel())
    n = int(v.size)
    if not 5 <= n <= 5000:
        raise ValueError(f"Shapiro–Francia needs 5..5000 values, got {n}")
    m = _st.norm.ppf((np.arange(1, n + 1) - 3 / 8) / (n + 1 / 4))
    w = float(np.dot(m, v - v.mean()) ** 2 / (np.dot(m, m) * np.sum((v - v.mean()) ** 2)))
    u, lnn = math.log(n), math.log(math.log(n))
    mu = -1.2725 + 1.0521 * (lnn - u)
    sigma = 1.0308 - 0.26758 * (lnn + 2 / u)
    z = (math.log(1 - w) - mu) / sigma if w < 1 else -math.inf
    return w, float(_st.norm.sf(z))


def normality(x: npt.ArrayLike, convention: Convention = "matlab") -> tuple[str, float, float]:
    """``(test, W, p)``: as MATLAB's ``swtest`` (Shapiro–Francia when the kurtosis exceeds 3,
    else Shapiro–Wilk) or, with ``convention="scipy"``, Shapiro–Wilk; ``("", nan, nan)`` for
    fewer than 3 values or no spread."""
    v = np.asarray(x, dtype=np.float64).ravel()
    if v.size < 3 or np.ptp(v) == 0:
        return "", math.nan, math.nan
    kurtosis = float(_st.kurtosis(v, fisher=False, bias=True))
    if convention == "matlab" and kurtosis > 3 and v.size >= 5:
        w, p = shapiro_francia(v)
        return "shapiro-francia", w, p
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _st.shapiro(v)
    return "shapiro-wilk", float(res.statistic), float(res.pvalue)


def _summary(name: str, x: npt.NDArray[np.float64], convention: Convention) -> GroupSummary:
    test, w, p = normality(x, convention)
    return GroupSummary(
        name=name,
        n=int(x.size),
        median=float(np.median(x)),
        mean=float(np.mean(x)),
        sd=float(np.std(x, ddof=1)) if x.size > 1 else math.nan,
        shapiro_w=float(w),
        shapiro_p=float(p),
        normality_test=test,
    )


def compare(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    alternative: Alternative = "two-sided",
    names: tuple[str, str] = ("EE", "NV"),
    method: Literal["approx", "exact", "auto"] = "auto",
    convention: Convention = "matlab",
) -> Comparison:
    """Compares paired samples ``a`` and ``b`` (one value per participant in each condition).

    ``alternative="greater"`` tests a > b (e.g. TA with end-effector control greater than with
    the novel controller, the thesis' one-tailed hypothesis 1); ``"less"`` tests a < b.
    ``method="auto"`` is exact up to 15 non-zero differences (MATLAB's rule; scipy's own rule with
    ``convention="scipy"``); ``convention`` is explained in the module documentation.

    Raises:
        TypeError: non-numeric input. ValueError: lengths differ, fewer than 2 pairs, NaN, or an
        unknown ``alternative``.
    """
    if convention not in ("matlab", "scipy"):
        raise ValueError(f"`convention`: expected 'matlab' or 'scipy', got {convention!r}")
    if method not in ("approx", "exact", "auto"):
        raise ValueError(f"`method`: expected 'approx', 'exact' or 'auto', got {method!r}")
    if alternative not in ("two-sided", "less", "greater"):
        raise ValueError(f"`alternative`: expected 'two-sided', 'less' or 'greater', got {alternative!r}")
    arrays = []
    for name, v in (("a", a), ("b", b)):
        arr = np.asarray(v)
        if arr.dtype.kind not in "fiu":
            raise TypeError(f"`{name}`: expected numbers, got dtype {arr.dtype}")
        arr = arr.astype(np.float64).ravel()
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"`{name}`: contains NaN or infinite values")
        arrays.append(arr)
    x, y = arrays
    if x.size != y.size:
        raise ValueError(f"`b`: paired samples must have the same length ({x.size} vs {y.size})")
    if x.size < 2:
        raise ValueError("`a`: need at least 2 pairs")
    levene_f, levene_p = math.nan, math.nan
    spread = np.concatenate([np.abs(x - x.mean()), np.abs(y - y.mean())])
    if x.size >= 3 and np.ptp(spread) > 0:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lev = _st.levene(x, y, center="mean")
        if math.isfinite(lev.statistic):
            levene_f, levene_p = float(lev.statistic), float(lev.pvalue)
    used: str
    if convention == "matlab":
        # signrank: the continuity correction only for one tail.
        t, z, n_nonzero = signed_rank(x, y, correction=alternative != "two-sided")
        used = method if method != "auto" else ("exact" if n_nonzero <= EXACT_MAX else "approx")
        if n_nonzero == 0:
            p = 1.0
        elif used == "exact":
            p = exact_signed_rank_p(x, y, alternative)
        elif alternative == "greater":
            p = float(_st.norm.sf(z))
        elif alternative == "less":
            p = float(_st.norm.cdf(z))
        else:
            p = float(min(1.0, 2 * _st.norm.sf(abs(z))))
    else:
        t, z, n_nonzero = signed_rank(x, y)
        used = method
        if n_nonzero > 0:
            res = _st.wilcoxon(
                x, y, alternative=alternative, method=method, correction=True, zero_method="wilcox"
            )
            p = float(res.pvalue)
        else:
            p = 1.0
    return Comparison(
        a=_summary(names[0], x, convention),
        b=_summary(names[1], y, convention),
        levene_f=levene_f,
        levene_p=levene_p,
        t=t,
        p=p,
        z=z,
        r=effect_size(z, int(x.size)),
        n_pairs=int(x.size),
        n_nonzero=n_nonzero,
        alternative=alternative,
        method=used,
        convention=convention,
    )


@dataclass(frozen=True)
class Equivalence:
    """Two one-sided signed-rank tests (TOST) of a paired difference against ``±margin``.

    Attributes:
        margin: the stated equivalence margin (units of the data).
        p_lower: p of H0 "median(a − b) ≤ −margin" against "> −margin".
        p_upper: p of H0 "median(a − b) ≥ +margin" against "< +margin".
        p: ``max(p_lower, p_upper)``; equivalence is shown when ``p < alpha``.
        equivalent: ``p < alpha``.
    """

    margin: float
    p_lower: float
    p_upper: float
    p: float
    equivalent: bool


def tost(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    margin: float,
    alpha: float = 0.05,
    convention: Convention = "matlab",
) -> Equivalence:
    """Equivalence of paired samples within ``±margin`` (Schuirmann's TOST, here with Wilcoxon
    signed-rank tests on the shifted differences): "no difference" shown, not merely "no
    significant difference"."""
    if not (math.isfinite(margin) and margin > 0):
        raise ValueError(f"`margin`: must be finite and positive, got {margin}")
    d = np.asarray(a, dtype=np.float64).ravel() - np.asarray(b, dtype=np.float64).ravel()
    zeros = np.zeros_like(d)
    low = compare(d + margin, zeros, alternative="greater", convention=convention).p
    high = compare(d - margin, zeros, alternative="less", convention=convention).p
    p = max(low, high)
    return Equivalence(float(margin), float(low), float(high), float(p), bool(p < alpha))


def cronbach_alpha(items: npt.ArrayLike) -> float:
    """Cronbach's α of a ``(respondents, items)`` score matrix (NaN below 2 respondents or
    2 items, or without variance)."""
    x = np.asarray(items, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"`items`: expected a 2-D array, got shape {x.shape}")
    n, k = x.shape
    if n < 2 or k < 2:
        return math.nan
    total = float(np.var(x.sum(axis=1), ddof=1))
    if total == 0:
        return math.nan
    return float(k / (k - 1) * (1 - np.var(x, axis=0, ddof=1).sum() / total))


def bootstrap_ci(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap confidence intervals, resampling participants (pairs): the median of
    ``a``, of ``b`` and the effect size ``r`` of the signed-rank test (tie and continuity
    corrected ``z``). Seeded: the same data give the same intervals."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.size != y.size or x.size < 2:
        raise ValueError("`a`, `b`: need two paired samples of the same length ≥ 2")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(resamples, x.size))
    med_a = np.median(x[idx], axis=1)
    med_b = np.median(y[idx], axis=1)
    r = np.array([signed_rank(x[i], y[i])[1] for i in idx]) / math.sqrt(2 * x.size)
    q = [(1 - level) / 2 * 100, (1 + level) / 2 * 100]

    def ci(v: npt.NDArray[np.float64]) -> tuple[float, float]:
        lo, hi = np.percentile(v, q)
        return float(lo), float(hi)

    return {"median_a": ci(med_a), "median_b": ci(med_b), "r": ci(r)}


def power(
    effect: float,
    n: int,
    alpha: float = 0.05,
    alternative: Alternative = "greater",
    simulations: int = 2000,
    seed: int = 0,
    convention: Convention = "matlab",
) -> tuple[float, float]:
    """Monte Carlo power of the Wilcoxon signed-rank test for ``n`` pairs whose differences are
    normal with standardised mean ``effect`` (Cohen's d_z): ``(power, its standard error)``."""
    if n < 2:
        raise ValueError(f"`n`: need at least 2 pairs, got {n}")
    if simulations < 1:
        raise ValueError(f"`simulations`: must be ≥ 1, got {simulations}")
    rng = np.random.default_rng(seed)
    zeros = np.zeros(n)
    hits = 0
    for _ in range(simulations):
        d = rng.normal(effect, 1.0, n)
        hits += compare(d, zeros, alternative=alternative, convention=convention).p < alpha
    p = hits / simulations
    return float(p), float(math.sqrt(p * (1 - p) / simulations))
