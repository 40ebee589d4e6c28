"""Paired comparison of two conditions, as in the thesis' Tables II and III (scipy underneath).

The thesis analysed with MATLAB's ``signrank``; :func:`compare` reports the Wilcoxon signed-rank
test the same way: ``T`` is the sum of the ranks of the positive differences ``a − b`` (zero
differences dropped, ties given average ranks), ``z`` its normal approximation with tie and
continuity correction, and the effect size ``r = z / √(2N)`` with N the number of pairs
(Table III: z = 3.8351 with N = 26 gives r = 0.5318).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy import stats as _st

__all__ = ["Comparison", "GroupSummary", "compare", "effect_size", "signed_rank"]

Alternative = Literal["two-sided", "less", "greater"]


@dataclass(frozen=True)
class GroupSummary:
    """Descriptive statistics and the Shapiro–Wilk normality test of one condition."""

    name: str
    n: int
    median: float
    mean: float
    sd: float
    shapiro_w: float
    shapiro_p: float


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
        )
        return out


def effect_size(z: float, n: int) -> float:
    """``r = z / √(2N)`` for a paired test over N pairs."""
    if n < 1:
        raise ValueError(f"`n`: must be ≥ 1, got {n}")
    return z / math.sqrt(2 * n)


def signed_rank(
    a: npt.ArrayLike, b: npt.ArrayLike
) -> tuple[float, float, int]:
    """``(T, z, n_nonzero)`` of the Wilcoxon signed-rank test of ``a − b`` (see module doc)."""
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
    z = (diff - 0.5 * np.sign(diff)) / math.sqrt(var)
    return t_plus, float(z), n


def _summary(name: str, x: npt.NDArray[np.float64]) -> GroupSummary:
    if x.size >= 3 and np.ptp(x) > 0:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = _st.shapiro(x)
        w, p = float(res.statistic), float(res.pvalue)
    else:
        w, p = math.nan, math.nan
    return GroupSummary(
        name=name,
        n=int(x.size),
        median=float(np.median(x)),
        mean=float(np.mean(x)),
        sd=float(np.std(x, ddof=1)) if x.size > 1 else math.nan,
        shapiro_w=float(w),
        shapiro_p=float(p),
    )


def compare(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    alternative: Alternative = "two-sided",
    names: tuple[str, str] = ("EE", "NV"),
    method: Literal["approx", "exact", "auto"] = "approx",
) -> Comparison:
    """Compares paired samples ``a`` and ``b`` (one value per participant in each condition).

    ``alternative="greater"`` tests a > b (e.g. TA with end-effector control greater than with
    the novel controller, the thesis' one-tailed hypothesis 1); ``"less"`` tests a < b.

    Raises:
        TypeError: non-numeric input. ValueError: lengths differ, fewer than 2 pairs, NaN, or an
        unknown ``alternative``.
    """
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
    t, z, n_nonzero = signed_rank(x, y)
    if n_nonzero > 0:
        res = _st.wilcoxon(x, y, alternative=alternative, method=method, correction=True, zero_method="wilcox")
        p = float(res.pvalue)
    else:
        p = 1.0
    return Comparison(
        a=_summary(names[0], x),
        b=_summary(names[1], y),
        levene_f=levene_f,
        levene_p=levene_p,
        t=t,
        p=p,
        z=z,
        r=effect_size(z, int(x.size)),
        n_pairs=int(x.size),
        n_nonzero=n_nonzero,
        alternative=alternative,
    )
