"""Tests of the SE+ germs (Appendix A of the paper, SPEC section 4): drillopt.se_plus.

The checks are the ensemble's analytic properties: E[G] = I, the dispersion of Eq. 29, positive
definiteness, and the second moments of SG+0 (a Wishart law with m = (p+1)/delta^2 degrees of
freedom and scale delta^2/(p+1) I: Var(G_jk) = delta^2 (1 + [j = k]) / (p+1)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import drillopt


def bound(p: int) -> float:
    """Upper bound of the dispersion, sqrt((p+1)/(p+5))."""
    return math.sqrt((p + 1) / (p + 5))


@pytest.mark.parametrize(("p", "delta"), [(1, 0.3), (2, 0.3), (5, 0.1), (13, 0.4), (20, 0.2)])
def test_mean_is_identity(p, delta):
    n = 4000
    g = drillopt.se_plus(p, delta, n, 1)
    assert g.shape == (n, p, p) and g.dtype == np.float64
    mean = g.mean(axis=0)
    se = g.std(axis=0, ddof=1) / math.sqrt(n)
    assert np.all(se > 0)
    z = np.abs(mean - np.eye(p)) / se
    assert z.max() < 6.0, f"largest deviation {z.max():.1f} standard errors"


@pytest.mark.parametrize(("p", "delta"), [(2, 0.3), (5, 0.1), (13, 0.4), (20, 0.2), (3, 0.6)])
def test_dispersion_eq29(p, delta):
    g = drillopt.se_plus(p, delta, 4000, 2)
    dev = g - np.eye(p)
    delta_hat = math.sqrt(np.mean(np.sum(dev**2, axis=(1, 2))) / p)
    assert delta_hat == pytest.approx(delta, rel=0.05)


@pytest.mark.parametrize(("p", "delta"), [(3, 0.6), (5, 0.3)])
def test_second_moments(p, delta):
    """Var(G_jk) = delta^2 / (p+1) off the diagonal and twice that on it (for every j: the
    Gamma shape of row j compensates the j - 1 Gaussian terms above it)."""
    n = 8000
    g = drillopt.se_plus(p, delta, n, 3)
    c = g - g.mean(axis=0)
    var = np.mean(c**2, axis=0) * n / (n - 1)
    se = np.sqrt((np.mean(c**4, axis=0) - np.mean(c**2, axis=0) ** 2) / n)
    expected = delta**2 / (p + 1) * (1 + np.eye(p))
    z = np.abs(var - expected) / se
    assert z.max() < 6.0, f"largest deviation {z.max():.1f} standard errors"


@pytest.mark.parametrize(
    ("p", "delta"),
    [(1, 0.5), (2, 0.3), (5, 0.3), (13, 0.4), (5, 0.999 * bound(5)), (2, 0.999 * bound(2))],
)
def test_symmetric_positive_definite(p, delta):
    g = drillopt.se_plus(p, delta, 2000, 4)
    np.testing.assert_allclose(g, np.swapaxes(g, 1, 2), rtol=1e-13, atol=0)
    assert np.all(np.linalg.eigvalsh(g) > 0)
    np.linalg.cholesky(g)  # raises LinAlgError if one sample is not positive definite


def test_gamma_shapes_zero_based():
    """E[tr G] = p with the right shapes (p+1)/(2 delta^2) - i/2, i = 0..p-1. Shapes off by
    a half (1-based (1 - j)/2 run with a 0-based j, or -j/2 with a 1-based j) move each
    E[G_jj] by +-delta^2/(p+1), hence E[tr G] = p +- p delta^2/(p+1)."""
    p, delta, n = 3, 0.6, 20000
    tr = np.trace(drillopt.se_plus(p, delta, n, 0), axis1=1, axis2=2)
    se = tr.std(ddof=1) / math.sqrt(n)
    assert abs(tr.mean() - p) < 6 * se
    shift = p * delta**2 / (p + 1)
    for wrong in (p - shift, p + shift):
        assert abs(tr.mean() - wrong) > 6 * se, "the wrong value is not excluded"


def test_reproducible_and_prefix_stable():
    a = drillopt.se_plus(4, 0.3, 10, 123)
    b = drillopt.se_plus(4, 0.3, 10, 123)
    np.testing.assert_array_equal(a, b)
    c = drillopt.se_plus(4, 0.3, 10, 124)
    assert not np.any(a == c)
    # sample s comes from stream s: the first samples do not depend on size
    np.testing.assert_array_equal(a[:3], drillopt.se_plus(4, 0.3, 3, 123))
    np.testing.assert_array_equal(a[:1], drillopt.se_plus(4, 0.3, 1, 123))
    # the samples of one call differ from one another
    assert not np.any(a[0] == a[1])


def test_zero_dispersion_is_identity():
    for p in (1, 2, 7):
        g = drillopt.se_plus(p, 0.0, 5, 9)
        np.testing.assert_array_equal(g, np.broadcast_to(np.eye(p), (5, p, p)))


def test_size_zero():
    assert drillopt.se_plus(3, 0.3, 0, 0).shape == (0, 3, 3)


@pytest.mark.parametrize(
    ("p", "delta"),
    [
        (3, bound(3)),
        (3, 0.71),
        (1, bound(1)),
        (20, bound(20) + 1e-9),
        (3, -0.1),
        (3, -1e-12),
        (3, math.nan),
        (3, math.inf),
    ],
)
def test_bad_dispersion(p, delta):
    with pytest.raises(drillopt.InvalidParameterError) as info:
        drillopt.se_plus(p, delta, 2, 0)
    assert "dispersion" in str(info.value)


def test_dispersion_just_below_bound_is_accepted():
    for p in (1, 3, 20):
        g = drillopt.se_plus(p, bound(p) * (1 - 1e-6), 3, 0)
        assert np.all(np.isfinite(g))


@pytest.mark.parametrize("dim", [0, -1])
def test_bad_dim(dim):
    with pytest.raises(drillopt.InvalidParameterError) as info:
        drillopt.se_plus(dim, 0.1, 2, 0)
    assert "dim" in str(info.value)


def test_invalid_parameter_error_is_value_error():
    with pytest.raises(ValueError):
        drillopt.se_plus(3, 0.9, 1, 0)
