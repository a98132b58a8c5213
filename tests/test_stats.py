"""Tests of drillopt.stats (no engine needed)."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest

from drillopt import stats


# ------------------------------------------------------------------ binomial
@pytest.mark.parametrize(
    ("k", "n", "p", "expected"),
    [
        (0, 5, 0.5, 1 / 32),
        (1, 5, 0.5, 6 / 32),
        (2, 5, 0.5, 16 / 32),
        (4, 5, 0.5, 31 / 32),
        (5, 5, 0.5, 1.0),
        (-1, 5, 0.5, 0.0),
        (9, 10, 0.9, 1 - 0.9**10),
        (0, 10, 0.9, 0.1**10),
        (3, 10, 0.3, sum(math.comb(10, j) * 0.3**j * 0.7 ** (10 - j) for j in range(4))),
    ],
)
def test_binom_cdf_exact(k, n, p, expected):
    assert stats.binom_cdf(k, n, p) == pytest.approx(expected, rel=1e-12, abs=1e-300)


def test_binom_cdf_large_n_is_stable():
    # direct summation of comb(n, k) p^k q^(n-k) would overflow; normal approximation check
    n, p = 100_000, 0.9
    k = int(n * p)
    f = stats.binom_cdf(k, n, p)
    assert 0.5 < f < 0.51
    # far tail: finite and tiny, not 0/1 from cancellation
    tail = stats.binom_cdf(n * p - 10 * math.sqrt(n * p * (1 - p)), n, p)
    assert 0.0 < tail < 1e-20
    assert stats.binom_sf(n, n, p) == pytest.approx(p**n, rel=1e-9)


def test_binom_edge_p():
    assert stats.binom_cdf(0, 4, 0.0) == 1.0
    assert stats.binom_cdf(3, 4, 1.0) == 0.0
    with pytest.raises(ValueError):
        stats.binom_cdf(1, 4, 1.5)


# ------------------------------------------------------------------ student t
@pytest.mark.parametrize(
    ("df", "t975"),
    [(1, 12.706204736), (2, 4.302652730), (5, 2.570581836), (10, 2.228138852), (30, 2.042272456)],
)
def test_student_t_ppf_table(df, t975):
    assert stats.student_t_ppf(0.975, df) == pytest.approx(t975, rel=1e-8)
    assert stats.student_t_ppf(0.025, df) == pytest.approx(-t975, rel=1e-8)


def test_student_t_large_df_is_normal():
    z = NormalDist().inv_cdf(0.975)
    assert stats.student_t_ppf(0.975, 1e6) == pytest.approx(z, rel=1e-5)
    assert stats.student_t_cdf(0.0, 7) == pytest.approx(0.5)


# ------------------------------------------------------------------ mean_ci
def test_mean_ci_by_hand():
    v, lo, hi = stats.mean_ci([1.0, 2.0, 3.0, 4.0], 0.95)
    s = math.sqrt(5 / 3)
    half = 3.182446305 * s / 2
    assert v == 2.5
    assert lo == pytest.approx(2.5 - half, rel=1e-8)
    assert hi == pytest.approx(2.5 + half, rel=1e-8)


def test_mean_ci_single_value_and_constant():
    v, lo, hi = stats.mean_ci([3.0])
    assert v == 3.0 and math.isnan(lo) and math.isnan(hi)
    assert stats.mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)


def test_nan_is_an_error():
    with pytest.raises(ValueError, match="NaN"):
        stats.mean_ci([1.0, math.nan])
    with pytest.raises(ValueError, match="NaN"):
        stats.quantile_ci([1.0, math.nan, 2.0], 0.9)
    with pytest.raises(ValueError):
        stats.quantile_ci([], 0.9)
    with pytest.raises(ValueError):
        stats.quantile_ci([1.0, 2.0], 1.0)


@pytest.mark.parametrize("n", [5, 30])
def test_mean_ci_coverage(n):
    rng = np.random.default_rng(12345 + n)
    reps = 4000
    x = rng.exponential(2.0, size=(reps, n)) if n == 30 else rng.normal(1.0, 3.0, size=(reps, n))
    true = 2.0 if n == 30 else 1.0
    hits = 0
    for row in x:
        _, lo, hi = stats.mean_ci(row, 0.95)
        hits += lo <= true <= hi
    cover = hits / reps
    # normal data: exact 0.95 (+- 3.5 sigma binomial noise); exponential n=30: ~0.93-0.94
    assert 0.92 <= cover <= 0.965, cover


# ------------------------------------------------------------------ quantile_ci
def test_quantile_ranks_by_hand():
    # n=5, p=0.5, c=0.9, tails <= 0.05: P(B=0)=1/32 <= 0.05 < P(B<=1)=6/32 -> r=1;
    # P(B>=5)=1/32 <= 0.05 < P(B>=4)=6/32 -> s=5. Coverage 1 - 2/32.
    assert stats.quantile_ci_ranks(5, 0.5, 0.9) == (1, 5)
    assert stats.coverage_probability(5, 0.5, 1, 5) == pytest.approx(30 / 32)
    # n=10, p=0.9, c=0.95: P(B=10)=0.3487 > 0.025 -> no upper bound; P(B<=6)=0.0128 <= 0.025
    # < P(B<=7)=0.0702 -> r = 7.
    assert stats.quantile_ci_ranks(10, 0.9, 0.95) == (7, 11)
    # n=3, p=0.5, c=0.95: P(B=0)=1/8 > 0.025 -> neither bound exists
    assert stats.quantile_ci_ranks(3, 0.5, 0.95) == (0, 4)
    # n=1
    assert stats.quantile_ci_ranks(1, 0.9, 0.95) == (0, 2)


def test_quantile_ci_values_by_hand():
    x = [5.0, 1.0, 4.0, 2.0, 3.0]
    v, lo, hi = stats.quantile_ci(x, 0.5, 0.9)
    assert (v, lo, hi) == (3.0, 1.0, 5.0)
    x10 = np.arange(10.0, 0.0, -1.0)  # 10..1
    v, lo, hi = stats.quantile_ci(x10, 0.9, 0.95)
    assert v == 9.0  # X_(ceil(9)) = X_(9)
    assert lo == 7.0 and hi == math.inf
    v, lo, hi = stats.quantile_ci([1.0, 2.0, 3.0], 0.5)
    assert v == 2.0 and lo == -math.inf and hi == math.inf


def test_point_estimate_is_inverted_cdf():
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 10, 99, 100, 101):
        x = rng.normal(size=n)
        for level in (0.1, 0.29, 0.5, 0.7, 0.9, 0.95):
            v, lo, hi = stats.quantile_ci(x, level)
            assert v == np.quantile(x, level, method="inverted_cdf")
            assert lo <= v <= hi


def test_ranks_satisfy_definition():
    for n in (5, 10, 20, 50, 100, 137, 1000):
        for level in (0.5, 0.9, 0.99):
            for conf in (0.9, 0.95):
                r, s = stats.quantile_ci_ranks(n, level, conf)
                tail = (1 - conf) / 2
                assert 0 <= r < s <= n + 1
                if r >= 1:
                    assert stats.binom_cdf(r - 1, n, level) <= tail
                if r + 1 <= n:  # r is the largest such rank
                    assert stats.binom_cdf(r, n, level) > tail
                if s <= n:
                    assert stats.binom_sf(s, n, level) <= tail
                if s - 1 >= 1:  # s is the smallest such rank
                    assert stats.binom_sf(s - 1, n, level) > tail
                assert stats.coverage_probability(n, level, r, s) >= conf - 1e-12


def test_quantile_ci_coverage_by_simulation():
    rng = np.random.default_rng(2010)
    reps, n, level = 2000, 100, 0.9
    true = NormalDist().inv_cdf(level)
    x = rng.normal(size=(reps, n))
    hits = low_miss = high_miss = 0
    for row in x:
        _, lo, hi = stats.quantile_ci(row, level, 0.95)
        hits += lo <= true <= hi
        low_miss += lo > true
        high_miss += hi < true
    assert hits / reps >= 0.93
    # equal-tailed: each side misses at most ~2.5 % (+ noise)
    assert low_miss / reps <= 0.04 and high_miss / reps <= 0.04


# ------------------------------------------------------------------ running estimates
def test_running_mean_and_quantile():
    rng = np.random.default_rng(5)
    x = rng.normal(size=57)
    rm = stats.running_mean(x)
    rq = stats.running_quantile(x, 0.9)
    assert rm.shape == rq.shape == (57,)
    for k in (0, 1, 9, 56):
        assert rm[k] == pytest.approx(x[: k + 1].mean())
        assert rq[k] == np.quantile(x[: k + 1], 0.9, method="inverted_cdf")
    v, lo, hi = stats.running_quantile_ci(x, 0.9, 0.95)
    assert np.array_equal(v, rq)
    assert (stats.quantile_ci(x, 0.9)) == (v[-1], lo[-1], hi[-1])
    m, mlo, mhi = stats.running_mean_ci(x)
    assert math.isnan(mlo[0])
    ref = stats.mean_ci(x)
    assert (m[-1], mlo[-1], mhi[-1]) == pytest.approx(ref)


# ------------------------------------------------------------------ against scipy.stats
scipy_stats = pytest.importorskip("scipy.stats")


@pytest.mark.parametrize("q", [0.6, 0.9, 0.95, 0.975, 0.995])
def test_student_t_against_scipy(q):
    for df in (1, 2, 3, 4, 7, 10, 29, 30, 99, 500, 999, 1000, 5000, 1e5):
        assert stats.student_t_ppf(q, df) == pytest.approx(scipy_stats.t.ppf(q, df), rel=1e-10)
        assert stats.student_t_ppf(1 - q, df) == pytest.approx(
            scipy_stats.t.ppf(1 - q, df), rel=1e-10
        )
        for t in (-3.0, 0.3, 2.0, 6.0):
            assert stats.student_t_cdf(t, df) == pytest.approx(
                scipy_stats.t.cdf(t, df), rel=1e-10, abs=1e-300
            )
    df = np.arange(1, 10_001, dtype=float)
    np.testing.assert_allclose(stats.student_t_ppf_array(q, df), scipy_stats.t.ppf(q, df), 1e-11)


def test_binomial_tails_against_scipy():
    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(1, 5000))
        p = float(rng.uniform(0.01, 0.99))
        k = int(rng.integers(-1, n + 2))
        assert stats.binom_cdf(k, n, p) == pytest.approx(
            scipy_stats.binom.cdf(k, n, p), rel=1e-9, abs=1e-300
        )
        assert stats.binom_sf(k, n, p) == pytest.approx(
            scipy_stats.binom.sf(k - 1, n, p), rel=1e-9, abs=1e-300
        )


@pytest.mark.parametrize(("level", "confidence"), [(0.9, 0.95), (0.5, 0.9), (0.99, 0.95)])
def test_order_statistic_ranks_against_scipy(level, confidence):
    """r is the largest rank with P(B <= r - 1) <= tail, s the smallest with P(B >= s) <= tail,
    B ~ Binomial(n, level), evaluated with scipy."""
    tail = (1 - confidence) / 2
    for n in (1, 3, 10, 29, 30, 100, 101, 250, 1000, 4000):
        cdf = scipy_stats.binom.cdf(np.arange(n), n, level)  # P(B <= k), k = 0..n-1
        ok = np.nonzero(cdf <= tail)[0]
        r = int(ok[-1]) + 1 if ok.size else 0
        sf = scipy_stats.binom.sf(np.arange(n + 1) - 1, n, level)  # P(B >= k), k = 0..n
        ok = np.nonzero(sf[1:] <= tail)[0]
        s = int(ok[0]) + 1 if ok.size else n + 1
        assert stats.quantile_ci_ranks(n, level, confidence) == (r, s), n


@pytest.mark.parametrize(("level", "confidence"), [(0.9, 0.95), (0.5, 0.9), (0.1, 0.99)])
def test_running_ranks_are_the_ranks_of_each_prefix(level, confidence):
    q, r, s = stats.running_quantile_ci_ranks(1500, level, confidence)
    for m in range(1, 1501):
        assert (r[m - 1], s[m - 1]) == stats.quantile_ci_ranks(m, level, confidence), m
    sizes = np.arange(1, 1501)
    np.testing.assert_array_equal(q, np.maximum(1, np.ceil(np.round(sizes * level, 9))))


def test_running_intervals_against_direct_intervals():
    x = np.random.default_rng(8).lognormal(size=400)
    v, lo, hi = stats.running_quantile_ci(x, 0.9, 0.95)
    m, mlo, mhi = stats.running_mean_ci(x, 0.95)
    for k in (0, 1, 5, 28, 29, 99, 399):
        assert (v[k], lo[k], hi[k]) == stats.quantile_ci(x[: k + 1], 0.9, 0.95)
        ref = stats.mean_ci(x[: k + 1], 0.95)
        np.testing.assert_allclose((m[k], mlo[k], mhi[k]), ref, rtol=1e-12)


def test_stats_imports_numpy_only():
    import subprocess
    import sys

    code = "import sys; import drillopt.stats; print('scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
