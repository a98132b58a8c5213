"""Confidence intervals of a mean and of a quantile (numpy and the standard library only).

Conventions used everywhere in drillopt:

* Every function takes a one-dimensional sample. NaN values are an error (``ValueError``):
  the caller drops failed realizations first. Infinite values are allowed in the quantile
  functions (order statistics do not care) and propagate in the mean functions.
* ``mean_ci`` is the Student-t interval ``mean +- t_{n-1, (1+c)/2} s / sqrt(n)`` with the
  unbiased standard deviation ``s``. With a single value the interval does not exist and
  ``(value, nan, nan)`` is returned. A constant sample gives a zero-width interval.
* ``quantile_ci`` gives the sample quantile ``np.quantile(x, level, method="inverted_cdf")``,
  i.e. the order statistic ``X_(ceil(n level))`` (the smallest value such that at least a
  fraction ``level`` of the sample is <= it). With this definition the empirical check
  "quantile <= limit" is exactly "at least ``level`` of the realizations satisfy the limit".
  The confidence interval is the distribution-free interval ``[X_(r), X_(s)]`` from order
  statistics: with ``B ~ Binomial(n, level)`` (the number of sample values below the true
  quantile), ``P(X_(r) <= xi < X_(s)) = P(r <= B < s)``. The interval is *equal-tailed*: ``r``
  is the largest rank with ``P(B < r) <= (1 - c)/2`` and ``s`` the smallest rank with
  ``P(B >= s) <= (1 - c)/2``, so each bound is a one-sided ``1 - (1 - c)/2`` confidence bound
  and the coverage is at least ``c`` for every continuous distribution (it is conservative
  because ranks are discrete). When ``n`` is too small for a bound to exist
  (``P(B = 0) > (1 - c)/2`` for the lower bound, ``P(B = n) > (1 - c)/2`` for the upper one),
  that bound is ``-inf`` / ``+inf``.
"""

from __future__ import annotations

import bisect
import math
from statistics import NormalDist

import numpy as np

__all__ = [
    "binom_cdf",
    "binom_sf",
    "coverage_probability",
    "mean_ci",
    "quantile_ci",
    "quantile_ci_ranks",
    "running_mean",
    "running_mean_ci",
    "running_quantile",
    "running_quantile_ci",
    "student_t_cdf",
    "student_t_ppf",
]

QUANTILE_METHOD = "inverted_cdf"


# --------------------------------------------------------------------------------------------
# input checks


def _sample(x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).ravel()
    if a.size == 0:
        raise ValueError("empty sample")
    if np.isnan(a).any():
        raise ValueError(
            f"sample contains {int(np.isnan(a).sum())} NaN value(s); drop failed realizations first"
        )
    return a


def _quantile_rank(n: int, level: float) -> int:
    """1-based rank of the ``inverted_cdf`` sample quantile, ``ceil(n level)`` (at least 1),
    with ``n level`` rounded to 9 decimals so that e.g. ``100 * 0.29`` gives rank 29."""
    return max(1, math.ceil(round(n * level, 9)))


def _check_prob(name: str, v: float) -> float:
    v = float(v)
    if not (0.0 < v < 1.0):
        raise ValueError(f"{name} must be in (0, 1), got {v!r}")
    return v


# --------------------------------------------------------------------------------------------
# binomial distribution (log space)


def _binom_logpmf(n: int, p: float) -> np.ndarray:
    """log P(B = k), k = 0..n, B ~ Binomial(n, p), 0 < p < 1."""
    k = np.arange(n + 1, dtype=np.float64)
    lg = np.vectorize(math.lgamma, otypes=[np.float64])
    log_comb = math.lgamma(n + 1.0) - lg(k + 1.0) - lg(n - k + 1.0)
    return log_comb + k * math.log(p) + (n - k) * math.log1p(-p)


def _binom_tables(n: int, p: float) -> tuple[np.ndarray, np.ndarray]:
    """(cdf, sf): cdf[k] = P(B <= k), sf[k] = P(B >= k) for k = 0..n, each summed in log
    space from its own tail so that small tail probabilities keep full relative precision."""
    lp = _binom_logpmf(n, p)
    cdf = np.exp(np.logaddexp.accumulate(lp))
    sf = np.exp(np.logaddexp.accumulate(lp[::-1])[::-1])
    return np.minimum(cdf, 1.0), np.minimum(sf, 1.0)


def _check_binom(n: int, p: float) -> tuple[int, float]:
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    p = float(p)
    if not (0.0 <= p <= 1.0):
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    return int(n), p


def binom_cdf(k: int, n: int, p: float) -> float:
    """P(B <= k) for B ~ Binomial(n, p), summed in log space (``math.lgamma``)."""
    n, p = _check_binom(n, p)
    k = math.floor(k)
    if k < 0:
        return 0.0
    if k >= n:
        return 1.0
    if p == 0.0:
        return 1.0
    if p == 1.0:
        return 0.0
    lp = _binom_logpmf(n, p)
    # sum the smaller side for precision
    if k < n * p:
        return float(min(1.0, np.exp(np.logaddexp.reduce(lp[: k + 1]))))
    return float(max(0.0, 1.0 - np.exp(np.logaddexp.reduce(lp[k + 1 :]))))


def binom_sf(k: int, n: int, p: float) -> float:
    """P(B >= k) for B ~ Binomial(n, p) (note: ``>=``, not ``>``)."""
    return 1.0 - binom_cdf(k - 1, n, p) if k > 0 else 1.0


# --------------------------------------------------------------------------------------------
# Student t distribution (regularised incomplete beta by continued fraction)


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = tiny if abs(d) < tiny else d
    d = 1.0 / d
    h = d
    for m in range(1, 10000):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = (
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    )
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def student_t_cdf(t: float, df: float) -> float:
    """CDF of Student's t distribution with ``df`` degrees of freedom."""
    if df <= 0:
        raise ValueError("df must be positive")
    if math.isinf(t):
        return 1.0 if t > 0 else 0.0
    x = df / (df + t * t)
    tail = 0.5 * _betainc(0.5 * df, 0.5, x)
    return 1.0 - tail if t > 0 else tail


def student_t_ppf(q: float, df: float) -> float:
    """Quantile of Student's t distribution (bisection on :func:`student_t_cdf`)."""
    q = _check_prob("q", q)
    if df <= 0:
        raise ValueError("df must be positive")
    if df > 1e7:
        return NormalDist().inv_cdf(q)
    if q < 0.5:
        return -student_t_ppf(1.0 - q, df)
    if q == 0.5:
        return 0.0
    lo, hi = 0.0, 1.0
    while student_t_cdf(hi, df) < q:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if student_t_cdf(mid, df) < q:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------------------------
# confidence intervals


def mean_ci(x, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(mean, low, high)``: Student-t confidence interval of the mean.

    ``n = 1`` gives ``(x[0], nan, nan)`` (no spread estimate); NaN in ``x`` is an error.
    """
    confidence = _check_prob("confidence", confidence)
    a = _sample(x)
    n = a.size
    m = float(a.mean())
    if n == 1:
        return m, math.nan, math.nan
    s = float(a.std(ddof=1))
    half = student_t_ppf(0.5 * (1.0 + confidence), n - 1) * s / math.sqrt(n)
    return m, m - half, m + half


def quantile_ci_ranks(n: int, level: float, confidence: float = 0.95) -> tuple[int, int]:
    """1-based ranks ``(r, s)`` of the equal-tailed order-statistic interval of the ``level``
    quantile, ``r = 0`` meaning ``-inf`` and ``s = n + 1`` meaning ``+inf``.

    ``r`` is the largest rank with ``P(B <= r - 1) <= (1 - confidence) / 2`` and ``s`` the
    smallest rank with ``P(B >= s) <= (1 - confidence) / 2``, ``B ~ Binomial(n, level)``.
    """
    level = _check_prob("level", level)
    confidence = _check_prob("confidence", confidence)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    tail = 0.5 * (1.0 - confidence)
    cdf, sf = _binom_tables(n, level)
    # lower: r - 1 = largest k with cdf[k] <= tail  (r = 0 if cdf[0] > tail)
    ok = np.nonzero(cdf[:n] <= tail)[0]  # k = r - 1 <= n - 1, so r <= n
    r = int(ok[-1]) + 1 if ok.size else 0
    # upper: s = smallest k >= 1 with sf[k] <= tail  (s = n + 1 if sf[n] > tail)
    ok = np.nonzero(sf[1:] <= tail)[0]
    s = int(ok[0]) + 1 if ok.size else n + 1
    return r, s


def quantile_ci(x, level: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(value, low, high)``: the sample ``level`` quantile (``inverted_cdf``) and its
    distribution-free equal-tailed confidence interval from order statistics (see the module
    docstring). A bound that cannot exist for this ``n`` is ``-inf`` / ``+inf``."""
    level = _check_prob("level", level)
    a = np.sort(_sample(x))
    n = a.size
    r, s = quantile_ci_ranks(n, level, confidence)
    value = float(a[_quantile_rank(n, level) - 1])  # == np.quantile(a, level, "inverted_cdf")
    low = float(a[r - 1]) if r >= 1 else -math.inf
    high = float(a[s - 1]) if s <= n else math.inf
    return value, low, high


def coverage_probability(n: int, level: float, r: int, s: int) -> float:
    """Exact coverage ``P(r <= B < s)`` of ``[X_(r), X_(s)]`` (``r = 0``: -inf, ``s = n+1``:
    +inf) for a continuous distribution."""
    cdf, _ = _binom_tables(n, _check_prob("level", level))
    upper = 1.0 if s - 1 >= n else float(cdf[s - 1])
    lower = 0.0 if r - 1 < 0 else float(cdf[r - 1])
    return upper - lower


# --------------------------------------------------------------------------------------------
# running estimates (convergence plots)


def running_mean(x) -> np.ndarray:
    """``out[k] = mean(x[: k + 1])``."""
    a = _sample(x)
    return np.cumsum(a) / np.arange(1, a.size + 1)


def running_mean_ci(x, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Running :func:`mean_ci`: three arrays ``(mean, low, high)``, NaN bounds at ``k = 0``."""
    a = _sample(x)
    n = a.size
    k = np.arange(1, n + 1, dtype=np.float64)
    m = np.cumsum(a) / k
    # Welford-free but stable enough: variance from shifted sums
    shift = a[0]
    d = a - shift
    s1 = np.cumsum(d)
    s2 = np.cumsum(d * d)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = (s2 - s1 * s1 / k) / (k - 1.0)
    var = np.maximum(var, 0.0)
    tq = np.array(
        [math.nan] + [student_t_ppf(0.5 * (1.0 + confidence), j - 1) for j in range(2, n + 1)]
    )
    with np.errstate(invalid="ignore"):
        half = tq * np.sqrt(var / k)
    return m, m - half, m + half


def running_quantile(x, level: float) -> np.ndarray:
    """``out[k] = quantile(x[: k + 1], level)`` with the ``inverted_cdf`` definition."""
    level = _check_prob("level", level)
    a = _sample(x)
    out = np.empty(a.size)
    srt: list[float] = []
    for k, v in enumerate(a):
        bisect.insort(srt, float(v))
        m = k + 1
        out[k] = srt[_quantile_rank(m, level) - 1]
    return out


def running_quantile_ci(
    x, level: float, confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Running :func:`quantile_ci`: three arrays ``(value, low, high)``."""
    level = _check_prob("level", level)
    a = _sample(x)
    n = a.size
    val, lo, hi = np.empty(n), np.empty(n), np.empty(n)
    srt: list[float] = []
    for k, v in enumerate(a):
        bisect.insort(srt, float(v))
        m = k + 1
        r, s = quantile_ci_ranks(m, level, confidence)
        val[k] = srt[_quantile_rank(m, level) - 1]
        lo[k] = srt[r - 1] if r >= 1 else -math.inf
        hi[k] = srt[s - 1] if s <= m else math.inf
    return val, lo, hi
