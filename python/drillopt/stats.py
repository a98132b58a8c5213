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
import functools
import math
from statistics import NormalDist

import numpy as np
import numpy.typing as npt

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
    "running_quantile_ci_ranks",
    "student_t_cdf",
    "student_t_ppf",
    "student_t_ppf_array",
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
    """P(B >= k) for B ~ Binomial(n, p) (note: ``>=``, not ``>``); the upper tail is summed
    directly in log space, so it keeps its relative precision far from the mean."""
    n, p = _check_binom(n, p)
    k = math.ceil(k)
    if k <= 0:
        return 1.0
    if k > n or p == 0.0:
        return 0.0
    if p == 1.0 or k <= n * p:
        return 1.0 - binom_cdf(k - 1, n, p)
    return float(min(1.0, np.exp(np.logaddexp.reduce(_binom_logpmf(n, p)[k:]))))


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


@functools.lru_cache(maxsize=1024)
def student_t_ppf(q: float, df: float) -> float:
    """Quantile of Student's t distribution (bisection on :func:`student_t_cdf`).

    Memoized: a study asks for the same few ``(q, df)`` (one per sample size) at every point
    and round, and each costs about fifty evaluations of the incomplete beta function."""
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
# vectorised Student t quantiles (the running intervals)

_LGAMMA = np.vectorize(math.lgamma, otypes=[np.float64])


def _betainc_array(a: npt.ArrayLike, b: npt.ArrayLike, x: npt.ArrayLike) -> np.ndarray:
    """Regularised incomplete beta ``I_x(a, b)`` element by element: the continued fraction
    of :func:`_betacf` (modified Lentz) on whole arrays, each element iterated until its own
    convergence."""
    a, b, x = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (a, b, x)))
    out = np.where(x <= 0.0, 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    if not inside.any():
        return out
    a, b, x = a[inside], b[inside], x[inside]
    swap = x >= (a + 1.0) / (a + b + 2.0)
    aa, bb, xx = np.where(swap, b, a), np.where(swap, a, b), np.where(swap, 1.0 - x, x)
    tiny = 1e-300
    qab, qap, qam = aa + bb, aa + 1.0, aa - 1.0
    c = np.ones_like(xx)
    d = 1.0 - qab * xx / qap
    d = 1.0 / np.where(np.abs(d) < tiny, tiny, d)
    h = d.copy()
    active = np.ones(xx.shape, dtype=bool)
    for m in range(1, 10000):
        m2 = 2 * m
        for num in (
            m * (bb - m) * xx / ((qam + m2) * (aa + m2)),
            -(aa + m) * (qab + m) * xx / ((aa + m2) * (qap + m2)),
        ):
            d_new = 1.0 + num * d
            d_new = 1.0 / np.where(np.abs(d_new) < tiny, tiny, d_new)
            c_new = 1.0 + num / c
            c_new = np.where(np.abs(c_new) < tiny, tiny, c_new)
            delta = d_new * c_new
            d = np.where(active, d_new, d)
            c = np.where(active, c_new, c)
            h = np.where(active, h * delta, h)
        active &= np.abs(delta - 1.0) >= 1e-15
        if not active.any():
            break
    lbt = _LGAMMA(qab) - _LGAMMA(aa) - _LGAMMA(bb) + aa * np.log(xx) + bb * np.log1p(-xx)
    front = np.exp(lbt) * h / aa
    out[inside] = np.where(swap, 1.0 - front, front)
    return out


def student_t_ppf_array(q: float, df: npt.ArrayLike) -> np.ndarray:
    """Student-t quantiles ``t_{df}(q)`` for an array of degrees of freedom (``q`` in
    ``[0.5, 1)``), to about 1e-11 relative (enough for plots; :func:`student_t_ppf`
    is the reference).

    Newton's method on the upper tail ``0.5 I_{df/(df+t^2)}(df/2, 1/2)`` from the
    Cornish-Fisher expansion (Abramowitz & Stegun 26.7.5), exact closed forms for
    ``df = 1, 2``; above ``df = 1000`` the four-term expansion itself is exact to rounding.
    """
    q = _check_prob("q", q)
    if q < 0.5:
        raise ValueError(f"q must be in [0.5, 1), got {q!r}")
    nu = np.asarray(df, dtype=np.float64)
    z = NormalDist().inv_cdf(q)
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    with np.errstate(divide="ignore"):
        t = z + g1 / nu + g2 / nu**2 + g3 / nu**3 + g4 / nu**4
    t = np.where(nu == 1.0, math.tan(math.pi * (q - 0.5)), t)
    t = np.where(nu == 2.0, (2 * q - 1) / math.sqrt(2 * q * (1 - q)), t)
    polish = (nu > 2.0) & (nu < 1000.0)
    if polish.any() and q > 0.5:
        v = nu[polish]
        tv = t[polish]
        log_norm = _LGAMMA(0.5 * (v + 1)) - _LGAMMA(0.5 * v) - 0.5 * np.log(v * math.pi)
        for _ in range(6):
            tail = 0.5 * _betainc_array(0.5 * v, 0.5, v / (v + tv * tv))
            pdf = np.exp(log_norm - 0.5 * (v + 1) * np.log1p(tv * tv / v))
            step = (tail - (1.0 - q)) / pdf
            tv = tv + step
            if np.all(np.abs(step) <= 1e-15 * np.abs(tv)):
                break
        t[polish] = tv
    return np.where(q == 0.5, 0.0, t)


# --------------------------------------------------------------------------------------------
# running estimates (convergence plots)


def running_mean(x) -> np.ndarray:
    """``out[k] = mean(x[: k + 1])``."""
    a = _sample(x)
    return np.cumsum(a) / np.arange(1, a.size + 1)


def running_mean_ci(x, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Running :func:`mean_ci`: three arrays ``(mean, low, high)``, NaN bounds at ``k = 0``.

    Vectorised: the t quantiles of every prefix come from :func:`student_t_ppf_array`.
    """
    confidence = _check_prob("confidence", confidence)
    a = _sample(x)
    n = a.size
    k = np.arange(1, n + 1, dtype=np.float64)
    m = np.cumsum(a) / k
    # variance from sums shifted by the first value (stable for a sample far from zero)
    d = a - a[0]
    s1 = np.cumsum(d)
    s2 = np.cumsum(d * d)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = (s2 - s1 * s1 / k) / (k - 1.0)
    var = np.maximum(var, 0.0)
    tq = np.full(n, math.nan)
    if n > 1:
        tq[1:] = student_t_ppf_array(0.5 * (1.0 + confidence), k[1:] - 1.0)
    with np.errstate(invalid="ignore"):
        half = tq * np.sqrt(var / k)
    return m, m - half, m + half


def running_quantile_ci_ranks(
    n: int, level: float, confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ranks of :func:`quantile_ci_ranks` and of the point estimate for every sample size
    ``m = 1 .. n``: three int arrays ``(q, r, s)``, in O(n).

    From ``m`` to ``m + 1`` each rank grows by 0 or 1 (``B_{m+1} = B_m + Bernoulli``), so
    only the binomial probability at the next candidate rank is needed, and it follows from
    the one at ``m`` by the recurrences ``P(B_{m+1} <= j) = P(B_m <= j) - p P(B_m = j)`` and
    ``P(B_{m+1} = j) = P(B_m = j) (1 - p) (m + 1) / (m + 1 - j)``.
    """
    level = _check_prob("level", level)
    confidence = _check_prob("confidence", confidence)
    n = int(n)
    p, tail = level, 0.5 * (1.0 - confidence)
    sizes = np.arange(1, n + 1)
    ranks_q = np.maximum(1, np.ceil(np.round(sizes * level, 9)).astype(np.int64))
    ranks_r = np.empty(n, dtype=np.int64)
    ranks_s = np.empty(n, dtype=np.int64)
    # lower bound: j = r is the next candidate, G = P(B_m <= j), P = P(B_m = j)
    j, big_g, pj = 0, 1.0 - p, 1.0 - p
    # upper bound: s, H = P(B_m >= s), Q = P(B_m = s - 1)
    if p <= tail:
        s, big_h, qs = 1, p, 1.0 - p
    else:
        s, big_h, qs = 2, 0.0, p
    for m in range(1, n + 1):
        if m > 1:  # from m - 1 to m
            big_g -= p * pj
            pj *= (1.0 - p) * m / (m - j)
            big_h += p * qs
            qs *= (1.0 - p) * m / (m + 1 - s)
            if big_h > tail:
                qs *= p * (m + 1 - s) / (s * (1.0 - p))  # P(B_m = s)
                big_h -= qs
                s += 1
        if j <= m - 1 and big_g <= tail:  # rank j joins: r = j + 1
            pj *= p * (m - j) / ((j + 1) * (1.0 - p))
            big_g += pj
            j += 1
        ranks_r[m - 1] = j
        ranks_s[m - 1] = s
    return ranks_q, ranks_r, ranks_s


def _running_order_statistics(a: np.ndarray, ranks: list[np.ndarray]) -> list[np.ndarray]:
    """``out[i][k]`` = the ``ranks[i][k]``-th smallest of ``a[: k + 1]`` (1-based; rank 0 is
    ``-inf`` and rank ``k + 2`` is ``+inf``)."""
    n = a.size
    outs = [np.empty(n) for _ in ranks]
    cols = [r.tolist() for r in ranks]
    srt: list[float] = []
    for k, v in enumerate(a.tolist()):
        bisect.insort(srt, v)
        for out, col in zip(outs, cols, strict=True):
            rank = col[k]
            out[k] = -math.inf if rank < 1 else (math.inf if rank > k + 1 else srt[rank - 1])
    return outs


def running_quantile(x, level: float) -> np.ndarray:
    """``out[k] = quantile(x[: k + 1], level)`` with the ``inverted_cdf`` definition."""
    level = _check_prob("level", level)
    a = _sample(x)
    sizes = np.arange(1, a.size + 1)
    ranks = np.maximum(1, np.ceil(np.round(sizes * level, 9)).astype(np.int64))
    return _running_order_statistics(a, [ranks])[0]


def running_quantile_ci(
    x, level: float, confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Running :func:`quantile_ci`: three arrays ``(value, low, high)``.

    The ranks come from :func:`running_quantile_ci_ranks` (O(n)); the order statistics of
    every prefix from one sorted list (``bisect.insort``, C memmoves).
    """
    a = _sample(x)
    q, r, s = running_quantile_ci_ranks(a.size, level, confidence)
    val, lo, hi = _running_order_statistics(a, [q, r, s])
    return val, lo, hi
