"""Tests of robotsense.gaussian: moments, moment matching, ellipses, transforms, fusion.

Statistical tests use fixed seeds, so they are deterministic. Each states the
sampling distribution its tolerance comes from; ALPHA = 1e-3 is the false-failure
probability of one test for a random seed (a correct implementation fails it that
often). A test making m comparisons gives each the level ALPHA / m (Bonferroni).
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import stats

from robotsense.distributions import prob_normal
from robotsense.gaussian import (
    correlation,
    covariance_ellipse,
    ellipse_axes,
    fit_gaussian,
    fit_normal,
    fuse_gaussians,
    fusion_weight,
    gaussian_mass_within,
    moments,
    polar_to_cartesian,
    prob_gaussian,
    sigma_points,
    transform_linear,
    transform_linearized,
    transform_monte_carlo,
    transform_unscented,
)

ALPHA = 1e-3


def z_two_sided(alpha: float) -> float:
    """Two-sided standard normal quantile: |Z| > z has probability alpha."""
    return float(stats.norm.ppf(1 - alpha / 2))


Z_ALPHA = z_two_sided(ALPHA)  # 3.29


# --------------------------------------------------------------------------- strategies
@st.composite
def spd_matrices(draw, k=None):
    """Symmetric positive definite k x k matrices M Mᵀ + 0.1 I (condition number < 400)."""
    k = draw(st.integers(1, 4)) if k is None else k
    m = draw(hnp.arrays(float, (k, k), elements=st.floats(-2, 2, allow_subnormal=False)))
    return m @ m.T + 0.1 * np.eye(k)


@st.composite
def linear_problems(draw):
    """A Gaussian (mean, cov) in k dims and a linear map A (m x k), b (m,)."""
    k = draw(st.integers(1, 4))
    m = draw(st.integers(1, 4))
    elems = st.floats(-5, 5, allow_subnormal=False)
    mean = draw(hnp.arrays(float, (k,), elements=elems))
    cov = draw(spd_matrices(k))
    a_mat = draw(hnp.arrays(float, (m, k), elements=elems))
    b = draw(hnp.arrays(float, (m,), elements=elems))
    return mean, cov, a_mat, b


def rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def mahalanobis2(x, mean, cov):
    dev = np.asarray(x) - mean
    return np.einsum("...i,ij,...j->...", dev, np.linalg.inv(cov), dev)


# --------------------------------------------------------------------------- moments
@pytest.mark.parametrize("dist", ["normal", "exponential", "uniform", "lognormal"])
def test_moments_agree_with_numpy_and_scipy_biased(rng, dist):
    z = getattr(rng, dist)(size=500)
    mean, var, skew, kurt = moments(z)
    assert mean == pytest.approx(np.mean(z), rel=1e-12)
    assert var == pytest.approx(np.var(z), rel=1e-12)
    assert skew == pytest.approx(stats.skew(z, bias=True), rel=1e-9)
    assert kurt == pytest.approx(stats.kurtosis(z, bias=True), rel=1e-9)


@given(
    z=hnp.arrays(float, st.integers(2, 40), elements=st.floats(-1e3, 1e3, allow_subnormal=False))
)
def test_moments_agree_with_scipy_on_arbitrary_data(z):
    # nearly constant data lose the higher moments to cancellation in any implementation
    assume(np.std(z) > 1e-6 * max(1.0, np.max(np.abs(z))))
    mean, var, skew, kurt = moments(z)
    assert mean == pytest.approx(np.mean(z), rel=1e-9, abs=1e-9)
    assert var == pytest.approx(np.var(z), rel=1e-9)
    assert skew == pytest.approx(stats.skew(z, bias=True), rel=1e-6, abs=1e-6)
    assert kurt == pytest.approx(stats.kurtosis(z, bias=True), rel=1e-6, abs=1e-6)


def test_weighted_moments_match_np_average_formulas(rng):
    z = rng.gamma(2.0, size=300)
    p = rng.uniform(0, 1, size=300)
    mu = np.average(z, weights=p)
    var = np.average((z - mu) ** 2, weights=p)
    skew = np.average((z - mu) ** 3, weights=p) / var**1.5
    kurt = np.average((z - mu) ** 4, weights=p) / var**2 - 3
    np.testing.assert_allclose(moments(z, p), (mu, var, skew, kurt), rtol=1e-10)
    np.testing.assert_allclose(fit_normal(z, p), (mu, var), rtol=1e-12)


def test_integer_weights_equal_repeated_samples(rng):
    z = rng.normal(size=50)
    counts = rng.integers(0, 6, size=50)
    counts[0] = 3  # not all zero
    np.testing.assert_allclose(moments(z, counts), moments(np.repeat(z, counts)), rtol=1e-10)
    np.testing.assert_allclose(fit_normal(z, counts), fit_normal(np.repeat(z, counts)))


def test_weights_are_normalised_so_any_positive_total_works(rng):
    z = rng.normal(size=20)
    p = rng.uniform(size=20)
    np.testing.assert_allclose(moments(z, p), moments(z, 1000 * p), rtol=1e-12)
    np.testing.assert_allclose(moments(z, p), moments(z, p / p.sum()), rtol=1e-12)
    np.testing.assert_allclose(moments(z, np.ones(20)), moments(z), rtol=1e-12)


def test_zero_weights_drop_samples(rng):
    z = rng.normal(size=10)
    p = np.r_[np.ones(6), np.zeros(4)]
    np.testing.assert_allclose(moments(z, p), moments(z[:6]), rtol=1e-12)


def test_moments_hand_values():
    # z = (0, 0, 0, 4): mean 1, var 3, third moment (-1-1-1+27)/4 = 6, fourth (1+1+1+81)/4 = 21
    mean, var, skew, kurt = moments([0.0, 0.0, 0.0, 4.0])
    assert (mean, var) == (1.0, 3.0)
    assert skew == pytest.approx(6 / 3**1.5)
    assert kurt == pytest.approx(21 / 9 - 3)
    # two-point distribution: skew 0, excess kurtosis -2
    assert moments([-1.0, 1.0])[2:] == pytest.approx((0.0, -2.0))


def test_moments_scalar_out_for_1d_and_row_wise_for_2d(rng):
    z = rng.normal(size=(3, 100))
    out = moments(z)
    assert all(type(v) is np.ndarray and v.shape == (3,) for v in out)
    for i in range(3):
        np.testing.assert_allclose([o[i] for o in out], moments(z[i]), rtol=1e-12)
    assert all(type(v) is float for v in moments(z[0]))


def test_moments_zero_variance_raises_but_fit_normal_gives_zero():
    with pytest.raises(ValueError, match="z has zero variance"):
        moments([2.5, 2.5, 2.5])
    with pytest.raises(ValueError, match="z has zero variance"):
        moments([0.1] * 7, p=[1, 2, 3, 4, 5, 6, 7])  # weighted mean rounds off 0.1
    assert fit_normal([2.5, 2.5, 2.5]) == (2.5, 0.0)


def test_moment_matching_recovers_normal_parameters(rng):
    # N(mu, sigma²) samples, n = 4000. Tolerances from the exact sampling distributions
    # under normality, each check at ALPHA / 4 (four checks):
    #   mean:  (x̄ - mu) / (sigma / sqrt n) ~ N(0, 1)
    #   var:   n var / sigma² ~ chi²(n - 1)  (population variance, ddof = 0)
    #   skew:  Var(g1) = 6 (n - 2) / ((n + 1)(n + 3))
    #   kurt:  E(g2) = -6 / (n + 1), Var(g2) = 24 n (n-2)(n-3) / ((n+1)² (n+3)(n+5))
    #          (g1, g2 treated as normal, which is accurate at n = 4000)
    n, mu, sigma2 = 4000, 2.0, 0.25
    z = rng.normal(mu, math.sqrt(sigma2), size=n)
    zq = z_two_sided(ALPHA / 4)
    mean, var, skew, kurt = moments(z)
    assert abs(mean - mu) < zq * math.sqrt(sigma2 / n)
    lo, hi = stats.chi2.ppf([ALPHA / 8, 1 - ALPHA / 8], n - 1) * sigma2 / n
    assert lo < var < hi
    assert abs(skew) < zq * math.sqrt(6 * (n - 2) / ((n + 1) * (n + 3)))
    kurt_sd = math.sqrt(24 * n * (n - 2) * (n - 3) / ((n + 1) ** 2 * (n + 3) * (n + 5)))
    assert abs(kurt + 6 / (n + 1)) < zq * kurt_sd
    assert fit_normal(z) == pytest.approx((mean, var), rel=1e-12)


# --------------------------------------------------------------------------- 2-D fit
def test_fit_gaussian_equals_numpy_cov_biased_and_weighted(rng):
    z = rng.normal(size=(200, 3)) @ rng.normal(size=(3, 3))
    mean, cov = fit_gaussian(z)
    np.testing.assert_allclose(mean, z.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(cov, np.cov(z.T, bias=True), rtol=1e-10)
    p = rng.uniform(size=200)
    mean_w, cov_w = fit_gaussian(z, p)
    np.testing.assert_allclose(mean_w, np.average(z, axis=0, weights=p), rtol=1e-12)
    np.testing.assert_allclose(cov_w, np.cov(z.T, aweights=p, bias=True), rtol=1e-10)
    np.testing.assert_array_equal(cov_w, cov_w.T)


def test_fit_gaussian_1d_equals_fit_normal_and_batches(rng):
    z = rng.normal(size=(4, 50, 2))
    mean, cov = fit_gaussian(z[0, :, :1])
    assert (mean[0], cov[0, 0]) == pytest.approx(fit_normal(z[0, :, 0]), rel=1e-12)
    means, covs = fit_gaussian(z)
    assert means.shape == (4, 2) and covs.shape == (4, 2, 2)
    np.testing.assert_allclose(covs[2], fit_gaussian(z[2])[1], rtol=1e-12)


def test_fit_gaussian_integer_weights_equal_repeated_points(rng):
    z = rng.normal(size=(30, 2))
    counts = rng.integers(1, 5, size=30)
    for got, want in zip(
        fit_gaussian(z, counts), fit_gaussian(np.repeat(z, counts, axis=0)), strict=True
    ):
        np.testing.assert_allclose(got, want, rtol=1e-10)


def test_moment_matching_recovers_2d_gaussian(rng):
    # n = 5000 points of N(mu, Sigma), three checks at ALPHA / 3 each, all exact or
    # standard results:
    #   n (x̄ - mu)ᵀ Sigma⁻¹ (x̄ - mu) ~ chi²(2)
    #   n tr(Sigma⁻¹ S) ~ chi²(2 (n - 1))   (n S ~ Wishart(Sigma, n - 1), S = fit cov)
    #   atanh(r) ~ N(atanh(rho), 1 / (n - 3))  (Fisher's z transform of the correlation)
    n, a = 5000, ALPHA / 3
    mu = np.array([1.0, -2.0])
    sd = np.array([0.5, 2.0])
    rho = 0.6
    sigma = np.array([[1, rho], [rho, 1]]) * np.outer(sd, sd)
    z = rng.multivariate_normal(mu, sigma, size=n)
    mean, cov = fit_gaussian(z)
    assert n * mahalanobis2(mean, mu, sigma) < stats.chi2.ppf(1 - a, 2)
    lo, hi = stats.chi2.ppf([a / 2, 1 - a / 2], 2 * (n - 1))
    assert lo < n * np.trace(np.linalg.solve(sigma, cov)) < hi
    r = correlation(cov)[0, 1]
    assert abs(math.atanh(r) - math.atanh(rho)) < z_two_sided(a) / math.sqrt(n - 3)


def test_correlation_hand_values_and_bounds():
    cov = np.array([[4.0, 3.0], [3.0, 9.0]])
    np.testing.assert_allclose(correlation(cov), [[1.0, 0.5], [0.5, 1.0]])
    # perfectly correlated points: rounding alone gives |rho| = 1 + 2e-16 without clipping
    t = np.array([0.13, -0.13, 0.64, 0.1])
    _, cov_line = fit_gaussian(np.column_stack([t, 1.9 * t]))
    rho = correlation(cov_line)
    assert np.all(np.abs(rho) <= 1.0)
    np.testing.assert_allclose(rho, np.ones((2, 2)))
    batch = correlation(np.stack([cov, np.diag([1.0, 2.0])]))
    np.testing.assert_allclose(batch[1], np.eye(2))


# --------------------------------------------------------------------------- ellipses
@given(
    cov=spd_matrices(2),
    n_std=st.floats(0.1, 5),
    mean=hnp.arrays(float, 2, elements=st.floats(-9, 9)),
)
def test_covariance_ellipse_points_have_mahalanobis_distance_n_std(cov, n_std, mean):
    x, y = covariance_ellipse(mean, cov, n_std=n_std, n_points=37)
    assert x.shape == y.shape == (37,)
    d2 = mahalanobis2(np.column_stack([x, y]), mean, cov)
    np.testing.assert_allclose(np.sqrt(d2), n_std, rtol=1e-9)
    assert (x[0], y[0]) == (x[-1], y[-1])  # closed curve


@given(cov=spd_matrices(2), n_std=st.floats(0.1, 5))
def test_covariance_ellipse_extent_equals_ellipse_axes(cov, n_std):
    axes, angle = ellipse_axes(cov)
    x, y = covariance_ellipse([0.0, 0.0], cov, n_std=n_std, n_points=2001)
    r = np.hypot(x, y)
    # the sampled curve reaches the axes' ends to within the sampling step
    # (step 2 pi / 2000, axis ratio < 13 for these matrices: relative error < 3e-4)
    assert r.max() == pytest.approx(n_std * axes[0], rel=1e-3)
    assert r.min() == pytest.approx(n_std * axes[1], rel=1e-3)


def test_ellipse_axes_hand_values():
    axes, angle = ellipse_axes(np.diag([4.0, 1.0]))
    np.testing.assert_allclose(axes, [2.0, 1.0])
    assert angle == 0.0
    axes, angle = ellipse_axes(np.diag([1.0, 4.0]))
    np.testing.assert_allclose(axes, [2.0, 1.0])
    assert angle == pytest.approx(math.pi / 2)
    axes, angle = ellipse_axes([[2.0, 1.0], [1.0, 2.0]])
    np.testing.assert_allclose(axes, [math.sqrt(3), 1.0])
    assert angle == pytest.approx(math.pi / 4)
    axes, angle = ellipse_axes(np.eye(2) * 9)
    np.testing.assert_allclose(axes, [3.0, 3.0])
    assert angle == 0.0  # a circle has no major axis: 0 by convention


@given(
    angle=st.floats(-math.pi / 2 + 1e-3, math.pi / 2),
    major=st.floats(0.1, 10),
    ratio=st.floats(0.05, 0.95),
)
def test_ellipse_axes_recovers_rotated_covariance(angle, major, ratio):
    rot = rotation(angle)
    cov = rot @ np.diag([major**2, (ratio * major) ** 2]) @ rot.T
    axes, got = ellipse_axes(cov)
    np.testing.assert_allclose(axes, [major, ratio * major], rtol=1e-9)
    assert got == pytest.approx(angle, abs=1e-9)
    assert -math.pi / 2 < got <= math.pi / 2


def test_ellipse_axes_vectorised():
    covs = np.stack([np.diag([4.0, 1.0]), np.diag([1.0, 9.0])])
    axes, angle = ellipse_axes(covs)
    np.testing.assert_allclose(axes, [[2, 1], [3, 1]])
    np.testing.assert_allclose(angle, [0, math.pi / 2])


def test_gaussian_mass_within_hand_values_and_chi2():
    np.testing.assert_allclose(
        gaussian_mass_within([1, 2, 3]), 1 - np.exp(-np.array([1, 4, 9]) / 2), rtol=1e-14
    )
    np.testing.assert_allclose(gaussian_mass_within([1, 2, 3]), [0.393, 0.865, 0.989], atol=1e-3)
    np.testing.assert_allclose(
        gaussian_mass_within([1, 2, 3], dim=1), [0.683, 0.954, 0.997], atol=1e-3
    )
    for dim in (1, 3, 6):
        k = np.linspace(0, 4, 9)
        np.testing.assert_allclose(gaussian_mass_within(k, dim), stats.chi2.cdf(k**2, dim))
    assert gaussian_mass_within(0.0) == 0.0
    assert type(gaussian_mass_within(1.0)) is float


def test_gaussian_mass_in_2d_by_monte_carlo(rng):
    # fraction of n samples inside the k-sigma ellipse: binomial, sd sqrt(m (1 - m) / n);
    # three radii at ALPHA / 3 each
    n = 20000
    mean = np.array([3.0, -1.0])
    cov = rotation(0.4) @ np.diag([4.0, 0.25]) @ rotation(0.4).T
    z = rng.multivariate_normal(mean, cov, size=n)
    d = np.sqrt(mahalanobis2(z, mean, cov))
    zq = z_two_sided(ALPHA / 3)
    for k in (1.0, 2.0, 3.0):
        m = gaussian_mass_within(k)
        assert abs(np.mean(d <= k) - m) < zq * math.sqrt(m * (1 - m) / n)


# --------------------------------------------------------------------------- density
def test_prob_gaussian_matches_scipy_and_vectorises(rng):
    mean = np.array([0.5, -1.0, 2.0])
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.5 * np.eye(3)
    x = rng.normal(size=(5, 7, 3))
    out = prob_gaussian(x, mean, cov)
    assert out.shape == (5, 7)
    np.testing.assert_allclose(out, stats.multivariate_normal(mean, cov).pdf(x), rtol=1e-10)
    assert type(prob_gaussian(mean, mean, cov)) is float


def test_prob_gaussian_1d_equals_prob_normal():
    x = np.linspace(-3, 3, 13)[:, None]
    np.testing.assert_allclose(
        prob_gaussian(x, [0.4], [[2.0]]), prob_normal(x[:, 0] - 0.4, 2.0), rtol=1e-12
    )


def test_prob_gaussian_integrates_to_one_on_a_grid():
    mean = np.array([1.0, 2.0])
    cov = np.array([[1.0, 0.8], [0.8, 2.0]])
    g = np.linspace(-9, 12, 401)
    xx, yy = np.meshgrid(g, g)
    dens = prob_gaussian(np.stack([xx, yy], axis=-1), mean, cov)
    assert dens.sum() * (g[1] - g[0]) ** 2 == pytest.approx(1.0, rel=1e-6)


# --------------------------------------------------------------------------- transforms
def test_transform_linear_hand_values():
    mean, cov = transform_linear([1.0, 2.0], np.diag([1.0, 4.0]), [[1.0, 1.0]], [0.5])
    np.testing.assert_allclose(mean, [3.5])
    np.testing.assert_allclose(cov, [[5.0]])
    # rotation by 90 degrees swaps the variances
    mean, cov = transform_linear([1.0, 0.0], np.diag([1.0, 4.0]), rotation(math.pi / 2))
    np.testing.assert_allclose(mean, [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(cov, np.diag([4.0, 1.0]), atol=1e-15)


def test_transform_linear_agrees_with_monte_carlo(rng):
    # n = 200000 samples of y = A x + b. Mean component i: error ~ N(0, S_ii / n);
    # covariance entry (i, j): sd sqrt((S_ij² + S_ii S_jj) / n) (normal theory);
    # 3 + 6 distinct comparisons, each at ALPHA / 9.
    n = 200_000
    mean = np.array([1.0, -0.5])
    cov = np.array([[0.5, 0.2], [0.2, 0.3]])
    a_mat = np.array([[1.0, 2.0], [-1.0, 0.5], [0.3, 0.0]])
    b = np.array([0.1, 0.2, -3.0])
    mean_y, cov_y = transform_linear(mean, cov, a_mat, b)
    mc_mean, mc_cov = transform_monte_carlo(lambda x: x @ a_mat.T + b, mean, cov, n, rng)
    zq = z_two_sided(ALPHA / 9)
    d = np.diag(cov_y)
    assert np.all(np.abs(mc_mean - mean_y) < zq * np.sqrt(d / n))
    iu = np.triu_indices(3)
    sd = np.sqrt((cov_y**2 + np.outer(d, d)) / n)
    assert np.all(np.abs(mc_cov - cov_y)[iu] < zq * sd[iu])


def test_transform_monte_carlo_reproducible_with_seed():
    f = polar_to_cartesian
    a = transform_monte_carlo(f, [1.0, 0.2], np.diag([0.01, 0.1]), size=1000, rng=5)
    b = transform_monte_carlo(f, [1.0, 0.2], np.diag([0.01, 0.1]), size=1000, rng=5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


@given(problem=linear_problems(), alpha=st.floats(0.1, 2), kappa=st.floats(0, 3))
def test_unscented_transform_exact_for_linear_maps(problem, alpha, kappa):
    mean, cov, a_mat, b = problem
    want_mean, want_cov = transform_linear(mean, cov, a_mat, b)
    got_mean, got_cov = transform_unscented(
        lambda x: x @ a_mat.T + b, mean, cov, alpha=alpha, kappa=kappa
    )
    scale = 1.0 + np.max(np.abs(want_cov))
    np.testing.assert_allclose(got_mean, want_mean, atol=1e-9 * (1 + np.max(np.abs(want_mean))))
    np.testing.assert_allclose(got_cov, want_cov, atol=1e-9 * scale)
    defaults = transform_unscented(lambda x: x @ a_mat.T + b, mean, cov)
    np.testing.assert_allclose(defaults[1], want_cov, atol=1e-9 * scale)


@given(problem=linear_problems())
def test_linearized_transform_exact_for_linear_maps(problem):
    mean, cov, a_mat, b = problem
    want_mean, want_cov = transform_linear(mean, cov, a_mat, b)
    f = lambda x: x @ a_mat.T + b  # noqa: E731
    scale = 1.0 + np.max(np.abs(want_cov))
    got_mean, got_cov = transform_linearized(f, mean, cov)  # numerical Jacobian
    np.testing.assert_allclose(got_mean, want_mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_cov, want_cov, atol=1e-6 * scale)
    for jac in (a_mat, lambda m: a_mat):  # the Jacobian as a matrix and as a function
        got_mean, got_cov = transform_linearized(f, mean, cov, jacobian=jac)
        np.testing.assert_allclose(got_cov, want_cov, atol=1e-12 * scale)


def test_linearized_numerical_jacobian_of_polar_map():
    r, phi = 2.0, 0.7
    cov = np.diag([0.01, 0.04])
    jac = np.array([[math.cos(phi), -r * math.sin(phi)], [math.sin(phi), r * math.cos(phi)]])
    mean_y, cov_y = transform_linearized(polar_to_cartesian, [r, phi], cov)
    np.testing.assert_allclose(mean_y, [r * math.cos(phi), r * math.sin(phi)])
    np.testing.assert_allclose(cov_y, jac @ cov @ jac.T, rtol=1e-8)


def test_sigma_points_reproduce_mean_and_covariance():
    mean = np.array([1.0, 2.0, 3.0])
    cov = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, -0.2], [0.1, -0.2, 0.5]])
    for kwargs in ({}, {"alpha": 0.5, "kappa": 1.0}, {"alpha": 1e-2, "beta": 0.0}):
        pts, wm, wc = sigma_points(mean, cov, **kwargs)
        assert pts.shape == (7, 3) and wm.shape == wc.shape == (7,)
        assert wm.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(pts[0], mean)
        # (alpha = 1e-2 gives wm[0] = -3e4: the plain weighted sum loses ~1e-12)
        np.testing.assert_allclose(wm @ pts, mean, rtol=1e-9)
        dev = pts[1:] - mean
        np.testing.assert_allclose((wc[1:, None] * dev).T @ dev, cov, rtol=1e-10)
    # defaults alpha = 1, beta = 2, kappa = 0: lambda = 0, points sqrt(k) sd out
    pts, wm, wc = sigma_points([0.0], [[4.0]])
    np.testing.assert_allclose(pts[:, 0], [0.0, 2.0, -2.0])
    np.testing.assert_allclose(wm, [0.0, 0.5, 0.5])
    np.testing.assert_allclose(wc, [2.0, 0.5, 0.5])


def test_sigma_points_accept_singular_covariance():
    pts, wm, wc = sigma_points([0.0, 0.0], [[1.0, 1.0], [1.0, 1.0]])
    dev = pts[1:]
    np.testing.assert_allclose((wc[1:, None] * dev).T @ dev, np.ones((2, 2)), atol=1e-12)


@pytest.mark.parametrize("mu, var", [(0.0, 1.0), (1.3, 0.7), (-2.0, 0.01)])
def test_unscented_transform_exact_for_1d_quadratic(mu, var):
    # y = x²: E y = mu² + var, Var y = 4 mu² var + 2 var² (Gaussian fourth moment);
    # the defaults (beta = 2 restores the kurtosis) reproduce both, linearisation not
    mean, cov = transform_unscented(lambda x: x**2, [mu], [[var]])
    assert mean[0] == pytest.approx(mu**2 + var)
    assert cov[0, 0] == pytest.approx(4 * mu**2 * var + 2 * var**2)
    lin_mean, _ = transform_linearized(lambda x: x**2, [mu], [[var]])
    assert lin_mean[0] == pytest.approx(mu**2)


def test_polar_to_cartesian_hand_values_and_shape():
    np.testing.assert_allclose(polar_to_cartesian([2.0, 0.0]), [2.0, 0.0])
    np.testing.assert_allclose(polar_to_cartesian([2.0, math.pi / 2]), [0.0, 2.0], atol=1e-15)
    assert polar_to_cartesian(np.ones((4, 5, 2))).shape == (4, 5, 2)


def test_banana_unscented_mean_closer_to_monte_carlo_than_linearized(rng):
    # range 1 m +- 2 cm, bearing 90 deg +- 0.5 rad: a banana. For independent r and phi
    # E[r cos phi, r sin phi] = mu_r e^(-var_phi / 2) (cos mu_phi, sin mu_phi), so the
    # linearised mean (which ignores the curvature) is off by 1 - e^(-1/8) = 0.12 m.
    mean = np.array([1.0, math.pi / 2])
    cov = np.diag([0.02**2, 0.5**2])
    exact = mean[0] * math.exp(-cov[1, 1] / 2) * np.array([0.0, 1.0])
    n = 200_000
    mc_mean, mc_cov = transform_monte_carlo(polar_to_cartesian, mean, cov, n, rng)
    # Monte Carlo mean within its sampling error (two components at ALPHA / 2)
    assert np.all(np.abs(mc_mean - exact) < z_two_sided(ALPHA / 2) * np.sqrt(np.diag(mc_cov) / n))
    ut_mean, ut_cov = transform_unscented(polar_to_cartesian, mean, cov)
    lin_mean, lin_cov = transform_linearized(polar_to_cartesian, mean, cov)
    ut_err = np.linalg.norm(ut_mean - mc_mean)
    lin_err = np.linalg.norm(lin_mean - mc_mean)
    assert ut_err < 0.05 * lin_err
    assert lin_err == pytest.approx(1 - math.exp(-1 / 8), abs=0.01)
    # along y (radial here) the linearisation sees only var_r; the rest of the spread
    # comes from the curvature of the arc
    assert lin_cov[1, 1] < 0.1 * mc_cov[1, 1]


# --------------------------------------------------------------------------- fusion
def test_fusion_of_two_equal_variances_gives_mean_and_half_variance():
    mean, var = fuse_gaussians([1.0, 2.0], [0.04, 0.04])
    assert mean == pytest.approx(1.5)
    assert var == pytest.approx(0.02)
    assert fuse_gaussians([1.0, 2.0], 0.04) == pytest.approx((1.5, 0.02))
    assert type(mean) is float and type(var) is float


def test_fusion_hand_values_any_number_and_order():
    # variances 1 and 4: weights 4/5 and 1/5
    assert fuse_gaussians([0.0, 10.0], [1.0, 4.0]) == pytest.approx((2.0, 0.8))
    assert fuse_gaussians([3.0], [2.0]) == (3.0, 2.0)
    assert fuse_gaussians(3.0, 2.0) == (3.0, 2.0)
    m = [1.0, 2.0, 4.0, -1.0]
    v = [0.5, 1.0, 2.0, 0.25]
    assert fuse_gaussians(m, v) == pytest.approx(fuse_gaussians(m[::-1], v[::-1]))
    # associativity: fusing in two steps gives the same as all at once
    step = fuse_gaussians(
        *zip(fuse_gaussians(m[:2], v[:2]), fuse_gaussians(m[2:], v[2:]), strict=True)
    )
    assert step == pytest.approx(fuse_gaussians(m, v))


def test_product_of_two_gaussian_densities_is_proportional_to_fused():
    mu, var = [0.3, 1.1], [0.2, 0.5]
    fm, fv = fuse_gaussians(mu, var)
    x = np.linspace(-2, 3, 41)
    ratio = (
        prob_normal(x - mu[0], var[0]) * prob_normal(x - mu[1], var[1]) / prob_normal(x - fm, fv)
    )
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-10)
    # the constant is the density of mu1 - mu2 under N(0, var1 + var2)
    assert ratio[0] == pytest.approx(prob_normal(mu[0] - mu[1], var[0] + var[1]))


def test_product_of_two_2d_gaussian_densities_is_proportional_to_fused(rng):
    means = np.array([[0.0, 1.0], [1.0, -0.5]])
    covs = np.array([[[1.0, 0.3], [0.3, 0.5]], [[0.4, -0.1], [-0.1, 2.0]]])
    fm, fc = fuse_gaussians(means, covs)
    x = rng.normal(size=(50, 2)) * 2
    ratio = prob_gaussian(x, means[0], covs[0]) * prob_gaussian(x, means[1], covs[1])
    ratio /= prob_gaussian(x, fm, fc)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)


def test_matrix_fusion_with_diagonal_covariances_is_per_component():
    means = np.array([[1.0, 5.0], [3.0, 1.0], [2.0, 2.0]])
    var = np.array([[1.0, 4.0], [2.0, 1.0], [0.5, 8.0]])
    fm, fc = fuse_gaussians(means, np.stack([np.diag(v) for v in var]))
    for j in range(2):
        m, v = fuse_gaussians(means[:, j], var[:, j])
        assert fm[j] == pytest.approx(m)
        assert fc[j, j] == pytest.approx(v)
    assert fc[0, 1] == pytest.approx(0.0, abs=1e-15)


def test_matrix_fusion_of_equal_covariances_averages():
    cov = np.array([[1.0, 0.4], [0.4, 0.8]])
    means = np.array([[0.0, 0.0], [2.0, 4.0]])
    fm, fc = fuse_gaussians(means, np.stack([cov, cov]))
    np.testing.assert_allclose(fm, [1.0, 2.0])
    np.testing.assert_allclose(fc, cov / 2)


# --------------------------------------------------------------------------- validation
F = polar_to_cartesian
MEAN2 = [1.0, 0.5]
COV2 = np.eye(2) * 0.1

BAD_CALLS = [
    (lambda: moments([]), "z must hold at least 1 value"),
    (lambda: moments(1.0), "z must hold at least 1 value"),
    (lambda: moments([1.0, np.nan]), "z must be finite"),
    (lambda: moments([1.0, 2.0], [1.0, -1.0]), r"p must be >= 0 \(got -1.0\)"),
    (lambda: moments([1.0, 2.0], [1.0, 1.0, 1.0]), "p must have the same shape"),
    (lambda: moments([1.0, 2.0], [0.0, 0.0]), "p must not be all zero"),
    (lambda: fit_normal(["a"]), "z must be numeric"),
    (lambda: fit_normal([1.0, 2.0], [0.0, 0.0]), "p must not be all zero"),
    (lambda: fit_gaussian([1.0, 2.0]), r"Z must have shape \(\.\.\., n, n\)"),
    (lambda: fit_gaussian(np.zeros((0, 2))), "Z must hold at least 1 point"),
    (lambda: fit_gaussian(np.zeros((3, 2)), [1.0, 1.0]), "p must have the same shape"),
    (lambda: correlation([[1.0, 0.0]]), "cov must be square"),
    (lambda: correlation([[1.0, 0.5], [0.0, 1.0]]), "cov must be symmetric"),
    (lambda: correlation([[0.0, 0.0], [0.0, 1.0]]), "cov must have a positive diagonal"),
    (lambda: covariance_ellipse([0.0], COV2), r"mean must have shape \(2,\)"),
    (lambda: covariance_ellipse(MEAN2, np.eye(3)), r"cov must have shape \(2, 2\)"),
    (lambda: covariance_ellipse(MEAN2, [[1, 2], [2, 1]]), "cov must be positive semi-definite"),
    (lambda: covariance_ellipse(MEAN2, [[1, 0.5], [0, 1]]), "cov must be symmetric"),
    (lambda: covariance_ellipse(MEAN2, COV2, n_std=0.0), "n_std must be > 0"),
    (lambda: covariance_ellipse(MEAN2, COV2, n_points=2), "n_points must be >= 3"),
    (lambda: covariance_ellipse(MEAN2, COV2, n_points=10.0), "n_points must be an int"),
    (lambda: ellipse_axes(np.eye(3)), r"cov must have shape \(\.\.\., 2, 2\)"),
    (lambda: ellipse_axes([[1, 2], [2, 1]]), "cov must be positive semi-definite"),
    (lambda: ellipse_axes([[1, 0.5], [0, 1]]), "cov must be symmetric"),
    (lambda: gaussian_mass_within(-1.0), "n_std must be >= 0"),
    (lambda: gaussian_mass_within(1.0, dim=0), "dim must be >= 1"),
    (lambda: gaussian_mass_within(1.0, dim=2.0), "dim must be an int"),
    (lambda: prob_gaussian([0.0, 0.0, 0.0], MEAN2, COV2), r"x must have shape \(\.\.\., 2\)"),
    (lambda: prob_gaussian([0.0, 0.0], MEAN2, np.zeros((2, 2))), "cov must be positive definite"),
    (lambda: prob_gaussian([0.0, 0.0], [[1.0, 2.0]], COV2), r"mean must have shape \(k,\)"),
    (lambda: transform_linear(MEAN2, COV2, np.eye(3)), r"A must have shape \(m, 2\)"),
    (lambda: transform_linear(MEAN2, COV2, np.eye(2), [1.0]), r"b must have shape \(2,\)"),
    (lambda: transform_linear(MEAN2, -COV2, np.eye(2)), "cov must be positive semi-definite"),
    (lambda: transform_linearized(1.0, MEAN2, COV2), "f must be callable"),
    (lambda: transform_linearized(F, MEAN2, COV2, eps=0.0), "eps must be > 0"),
    (lambda: transform_linearized(F, MEAN2, COV2, jacobian=np.eye(3)), "jacobian must have shape"),
    (lambda: transform_linearized(lambda x: x[0], MEAN2, COV2), "f must map points"),
    (lambda: transform_unscented(lambda x: x.sum(), MEAN2, COV2), "f must map points"),
    (lambda: transform_unscented(lambda x: np.nan * x, MEAN2, COV2), r"f\(points\) must be finite"),
    (lambda: transform_unscented(F, MEAN2, COV2, alpha=0.0), "alpha must be > 0"),
    (lambda: transform_unscented(F, MEAN2, COV2, kappa=-2.0), "kappa must be > -k"),
    (lambda: transform_monte_carlo(F, MEAN2, COV2, size=1), "size must be >= 2"),
    (lambda: transform_monte_carlo(F, MEAN2, COV2, rng="x"), "rng must be"),
    (lambda: polar_to_cartesian([1.0, 2.0, 3.0]), r"r_theta must have shape \(\.\.\., 2\)"),
    (lambda: fuse_gaussians([1.0, 2.0], [1.0, 0.0]), r"variances must be > 0 \(got 0.0\)"),
    (lambda: fuse_gaussians([1.0, 2.0], [1.0, 1.0, 1.0]), "variances must have the same shape"),
    (lambda: fuse_gaussians([], []), "means must hold at least 1 value"),
    (lambda: fuse_gaussians(np.zeros((2, 2)), np.ones(2)), "means and variances must have"),
    (
        lambda: fuse_gaussians(np.zeros((2, 2)), np.stack([np.eye(3)] * 2)),
        r"variances must have shape \(2, 2, 2\)",
    ),
    (
        lambda: fuse_gaussians(np.zeros((2, 2)), np.stack([np.eye(2), np.zeros((2, 2))])),
        r"variances\[1\] must be positive definite",
    ),
]


@pytest.mark.parametrize("call, message", BAD_CALLS, ids=[m for _, m in BAD_CALLS])
def test_bad_input_raises_value_error_naming_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --------------------------------------------------------------------------- fusion weight
def test_fusion_weight_by_hand():
    # z1 - mean: (-1, 1, -1, 1), z2 - mean: (-2, 2, 2, -2): var1 1, var2 4, cov 0
    z = np.array([[0.0, 0.0], [2.0, 4.0], [0.0, 4.0], [2.0, 0.0]])
    w, var = fusion_weight(z)
    assert w == pytest.approx(4 / 5) and var == pytest.approx(4 / 5)  # 1 * 4 / (1 + 4)


def test_fusion_weight_is_the_minimum_of_the_variance_of_the_linear_map():
    rng = np.random.default_rng(3)
    z = rng.multivariate_normal([1.0, 1.0], [[0.04, 0.03], [0.03, 0.09]], size=200)
    w, var = fusion_weight(z)
    _, cov = fit_gaussian(z)
    ws = np.linspace(w - 0.5, w + 0.5, 101)
    v = [transform_linear([0.0, 0.0], cov, [[u, 1 - u]])[1][0, 0] for u in ws]
    assert var == pytest.approx(transform_linear([0.0, 0.0], cov, [[w, 1 - w]])[1][0, 0])
    assert var <= min(v) + 1e-15
    assert var <= min(cov[0, 0], cov[1, 1])  # never worse than the better sensor alone


def test_fusion_weight_independent_sensors_is_inverse_variance_weighting():
    """True weight 0.09 / (0.01 + 0.09) = 0.9. With n = 4000 independent pairs the
    estimate's standard error is about 0.0047 (delta method over both sample variances
    and the sample covariance); the tolerance 0.02 is 4.2 of them: false-failure
    probability below 1e-4 for a random seed."""
    rng = np.random.default_rng(11)
    z = np.column_stack([rng.normal(0.0, 0.1, 4000), rng.normal(0.0, 0.3, 4000)])
    w, var = fusion_weight(z)
    _, cov = fit_gaussian(z)
    assert abs(w - 0.9) < 0.02
    assert var == pytest.approx(fuse_gaussians([0.0, 0.0], [cov[0, 0], cov[1, 1]])[1], rel=0.01)


def test_fusion_weight_correlated_errors_can_give_a_weight_outside_0_1():
    # sensor 2 = sensor 1 + extra noise: trust sensor 1 alone (w = 1) ... or more
    rng = np.random.default_rng(5)
    e = rng.normal(size=500)
    z = np.column_stack([e, 2.0 * e + 0.1 * rng.normal(size=500)])
    w, _ = fusion_weight(z)
    assert w > 1


@pytest.mark.parametrize(
    ("z", "message"),
    [
        (np.ones((4, 3)), r"shape \(\.\.\., n, 2\)"),
        (np.ones(2), r"shape \(\.\.\., n, 2\)"),
        (np.ones((2, 4, 2)), r"shape \(n, 2\)"),
        (np.array([[1.0, 2.0]]), "n >= 2"),
        (np.array([[1.0, 2.0], [np.inf, 1.0]]), "must be finite"),
        (np.array([[1.0, 2.0], [2.0, 3.0], [0.0, 1.0]]), "differ by a constant"),
    ],
)
def test_fusion_weight_rejects_bad_input(z, message):
    with pytest.raises(ValueError, match=message):
        fusion_weight(z)
