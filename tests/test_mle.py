"""Tests of robotsense.mle: likelihoods, closed-form and numeric MLE, ranges, noise models.

Statistical tests use fixed seeds, so they are deterministic. Each states the sampling
distribution its tolerance comes from; ALPHA = 1e-3 is the false-failure probability
of one test for a random seed, split evenly (Bonferroni) over the comparisons in it.
"""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from robotsense.distributions import prob_normal
from robotsense.gaussian import fit_gaussian, fuse_gaussians
from robotsense.mle import (
    SensorVarianceModel,
    fit_sensor_variance_model,
    fuse_two_sensors,
    likelihood_gaussian,
    mle_gaussian,
    mle_numeric,
    mle_pose_from_ranges,
    most_likely_candidate,
    neg_log_likelihood_gaussian,
    neg_log_likelihood_ranges,
    range_residuals,
)

ALPHA = 1e-3

BEACONS = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 5.0], [6.0, 5.0]])
TRUE_POSITION = np.array([2.2, 1.4])


def z_two_sided(alpha: float) -> float:
    return float(stats.norm.ppf(1 - alpha / 2))


def true_ranges(position=TRUE_POSITION, beacons=BEACONS):
    return np.hypot(*(np.asarray(position) - beacons).T)


def numeric_hessian(f, x, h=1e-4):
    """Central-difference Hessian of a scalar function of a vector."""
    k = x.size
    hess = np.empty((k, k))
    e = np.eye(k) * h
    for i in range(k):
        for j in range(k):
            hess[i, j] = (
                f(x + e[i] + e[j]) - f(x + e[i] - e[j]) - f(x - e[i] + e[j]) + f(x - e[i] - e[j])
            ) / (4 * h * h)
    return hess


# --------------------------------------------------------------------------- likelihoods
def test_likelihood_of_one_reading_is_the_normal_density():
    theta = np.linspace(-2, 2, 9)
    np.testing.assert_allclose(
        likelihood_gaussian(theta, 0.5, 0.3), prob_normal(0.5 - theta, 0.3), rtol=1e-12
    )


def test_likelihood_is_the_product_over_readings():
    z, var = np.array([1.0, 1.4, 0.7]), np.array([0.1, 0.2, 0.4])
    theta = np.array([[0.5, 1.0], [1.5, 2.0]])
    want = np.prod(prob_normal(z - theta[..., None], var), axis=-1)
    got = likelihood_gaussian(theta, z, var)
    assert got.shape == (2, 2)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert type(likelihood_gaussian(1.0, z, var)) is float


def test_neg_log_likelihood_hand_value_and_relation_to_likelihood():
    z, var = [1.0, 3.0], [1.0, 4.0]
    # theta = 2: 0.5 [1/1 + 1/4 + ln(2 pi) + ln(8 pi)]
    want = 0.5 * (1 + 0.25 + math.log(2 * math.pi) + math.log(8 * math.pi))
    assert neg_log_likelihood_gaussian(2.0, z, var) == pytest.approx(want)
    theta = np.linspace(-1, 4, 11)
    np.testing.assert_allclose(
        np.exp(-neg_log_likelihood_gaussian(theta, z, var)),
        likelihood_gaussian(theta, z, var),
        rtol=1e-12,
    )
    # a scalar variance is shared by every reading
    assert neg_log_likelihood_gaussian(0.3, z, 2.0) == pytest.approx(
        neg_log_likelihood_gaussian(0.3, z, [2.0, 2.0])
    )


def test_likelihood_is_not_a_density_over_theta():
    # int L(theta) dtheta for two readings is N(z1 - z2; 0, 2 var), not 1
    z, var = [0.0, 1.0], 0.25
    area = integrate.quad(lambda t: likelihood_gaussian(t, z, var), -10, 10)[0]
    assert area == pytest.approx(prob_normal(z[0] - z[1], 2 * var), rel=1e-8)
    assert abs(area - 1.0) > 0.5


def test_neg_log_likelihood_curvature_is_the_inverse_mle_variance():
    z, var = np.array([0.9, 1.2, 1.1]), np.array([0.04, 0.09, 0.01])
    _, var_hat = mle_gaussian(z, var)
    h = 1e-3
    f = lambda t: neg_log_likelihood_gaussian(t, z, var)  # noqa: E731
    curvature = (f(1.0 + h) - 2 * f(1.0) + f(1.0 - h)) / h**2  # exact for a quadratic
    assert curvature == pytest.approx(1 / var_hat, rel=1e-6)


# --------------------------------------------------------------------------- closed form
def test_two_equal_variance_sensors_give_mean_and_half_variance():
    assert mle_gaussian([1.0, 2.0], 0.09) == pytest.approx((1.5, 0.045))
    assert mle_gaussian([1.0, 2.0], [0.09, 0.09]) == pytest.approx((1.5, 0.045))


def test_n_equal_variance_readings_give_mean_and_var_over_n(rng):
    z = rng.normal(size=25)
    x_hat, var_hat = mle_gaussian(z, 0.5)
    assert x_hat == pytest.approx(np.mean(z))
    assert var_hat == pytest.approx(0.5 / 25)


def test_inverse_variance_weighting_hand_value_and_equals_fusion(rng):
    # variances 1 and 4: weights 4/5, 1/5
    assert mle_gaussian([0.0, 10.0], [1.0, 4.0]) == pytest.approx((2.0, 0.8))
    z = rng.normal(size=6)
    var = rng.uniform(0.1, 2, size=6)
    assert mle_gaussian(z, var) == pytest.approx(fuse_gaussians(z, var), rel=1e-14)
    assert all(type(v) is float for v in mle_gaussian(z, var))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_fusion_equals_numeric_mle(seed):
    gen = np.random.default_rng(seed)
    n = int(gen.integers(1, 8))
    z = gen.normal(5.0, 2.0, size=n)
    var = gen.uniform(0.01, 3.0, size=n)
    fused, fused_var = fuse_gaussians(z, var)
    x_num = mle_numeric(neg_log_likelihood_gaussian, 0.0, args=(z, var))
    assert type(x_num) is float
    # BFGS stops at |gradient| < 1e-5, i.e. |x - x_hat| < 1e-5 var_hat
    assert x_num == pytest.approx(fused, abs=1e-4 * math.sqrt(fused_var))
    assert x_num == pytest.approx(mle_gaussian(z, var)[0], abs=1e-4 * math.sqrt(fused_var))


def test_numeric_mle_with_other_method_and_vector_parameter(rng):
    z = rng.normal(3.0, 0.5, size=200)
    nll = lambda th: neg_log_likelihood_gaussian(th[0], z, math.exp(th[1]))  # noqa: E731
    est = mle_numeric(nll, np.array([0.0, 0.0]), method="Nelder-Mead", options={"xatol": 1e-8})
    assert est.shape == (2,)
    mu, var = np.mean(z), np.var(z)  # the closed-form MLE of mean and variance
    assert est[0] == pytest.approx(mu, abs=1e-6)
    assert math.exp(est[1]) == pytest.approx(var, rel=1e-5)


def test_mle_variance_matches_spread_of_repeated_estimates(rng):
    # 2000 repetitions of three readings with variances var; the estimates x_hat are
    # exactly N(x, var_hat): (m - 1) s² / var_hat ~ chi²(m - 1), two-sided at ALPHA
    m, x_true = 2000, 1.0
    var = np.array([0.01, 0.04, 0.09])
    z = x_true + rng.normal(size=(m, 3)) * np.sqrt(var)
    est = np.array([mle_gaussian(row, var)[0] for row in z])
    var_hat = mle_gaussian(z[0], var)[1]
    lo, hi = stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], m - 1) / (m - 1)
    assert lo < np.var(est, ddof=1) / var_hat < hi


# --------------------------------------------------------------------------- mle_numeric
def test_mle_numeric_reports_failure_and_bad_objectives():
    f = lambda x: (x - 3.0) ** 2  # noqa: E731
    assert mle_numeric(f, 0.0) == pytest.approx(3.0, abs=1e-6)
    with pytest.raises(RuntimeError, match="mle_numeric: scipy.optimize.minimize failed"):
        mle_numeric(lambda x: np.cosh(10 * (x - 3.0)), 0.0, options={"maxiter": 1})
    with pytest.raises(ValueError, match="neg_log_likelihood must be callable"):
        mle_numeric(3.0, 0.0)
    with pytest.raises(ValueError, match="neg_log_likelihood must return one number"):
        mle_numeric(lambda x: np.array([x, x]), 0.0)
    with pytest.raises(ValueError, match="neg_log_likelihood must be finite at x0"):
        mle_numeric(lambda x: np.inf, -1.0)
    with pytest.raises(ValueError, match="x0 must be finite"):
        mle_numeric(f, np.nan)


# --------------------------------------------------------------------------- ranges
def test_range_residuals_hand_values_and_shapes():
    beacons = [[0.0, 0.0], [3.0, 0.0]]
    np.testing.assert_allclose(range_residuals([0.0, 4.0], beacons, [4.0, 4.0]), [0.0, 1.0])
    grid = np.zeros((5, 6, 2))
    assert range_residuals(grid, beacons, [1.0, 1.0]).shape == (5, 6, 2)


def test_neg_log_likelihood_ranges_is_gaussian_nll_of_predicted_ranges(rng):
    ranges = true_ranges() + rng.normal(0, 0.05, size=4)
    var = np.array([0.01, 0.02, 0.0025, 0.04])
    pos = np.array([1.0, 2.0])
    pred = np.hypot(*(pos - BEACONS).T)
    want = sum(neg_log_likelihood_gaussian(pred[i], ranges[i], var[i]) for i in range(4))
    assert neg_log_likelihood_ranges(pos, BEACONS, ranges, var) == pytest.approx(want)
    grid = rng.uniform(0, 5, size=(3, 7, 2))
    surface = neg_log_likelihood_ranges(grid, BEACONS, ranges, var)
    assert surface.shape == (3, 7)
    assert surface[1, 2] == pytest.approx(
        neg_log_likelihood_ranges(grid[1, 2], BEACONS, ranges, var)
    )


@pytest.mark.parametrize("x0", [[3.0, 2.5], [0.5, 4.5], [5.5, 0.5], [10.0, 10.0]])
def test_noise_free_ranges_give_the_position_exactly(x0):
    pos, cov = mle_pose_from_ranges(BEACONS, true_ranges(), 0.01, x0)
    np.testing.assert_allclose(pos, TRUE_POSITION, atol=1e-10)
    assert cov.shape == (2, 2)
    np.testing.assert_array_equal(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_two_beacons_suffice_off_their_line():
    beacons = BEACONS[:2]
    pos, _ = mle_pose_from_ranges(beacons, true_ranges(beacons=beacons), 0.01, [2.0, 1.0])
    np.testing.assert_allclose(pos, TRUE_POSITION, atol=1e-10)


def test_covariance_is_inverse_hessian_of_the_likelihood_surface():
    # noise-free ranges: the residuals vanish, so J^T W J is the exact Hessian of -ln L
    var = np.array([0.01, 0.02, 0.0025, 0.04])
    pos, cov = mle_pose_from_ranges(BEACONS, true_ranges(), var, [3.0, 3.0])
    hess = numeric_hessian(lambda p: neg_log_likelihood_ranges(p, BEACONS, true_ranges(), var), pos)
    np.testing.assert_allclose(np.linalg.inv(cov), hess, rtol=1e-5)


def test_mle_pose_agrees_with_the_minimum_of_the_likelihood_surface(rng):
    ranges = true_ranges() + rng.normal(0, 0.1, size=4)
    pos, _ = mle_pose_from_ranges(BEACONS, ranges, 0.01, [3.0, 3.0])
    step = 0.002
    gx = np.arange(pos[0] - 0.2, pos[0] + 0.2, step)
    gy = np.arange(pos[1] - 0.2, pos[1] + 0.2, step)
    grid = np.stack(np.meshgrid(gx, gy), axis=-1)
    surface = neg_log_likelihood_ranges(grid, BEACONS, ranges, 0.01)
    best = grid[np.unravel_index(np.argmin(surface), surface.shape)]
    assert np.all(np.abs(best - pos) <= step)
    assert neg_log_likelihood_ranges(pos, BEACONS, ranges, 0.01) <= surface.min()
    # and the generic numeric MLE on the same surface finds the same point
    est = mle_numeric(neg_log_likelihood_ranges, [3.0, 3.0], args=(BEACONS, ranges, 0.01))
    np.testing.assert_allclose(est, pos, atol=1e-5)


def test_mle_pose_covariance_matches_monte_carlo(rng):
    # 400 noisy trials, sd 1 cm at 2-5 m: the estimator is close to linear, so the
    # estimates are ~ N(x, C). With S their sample covariance,
    # (m - 1) tr(C^-1 S) ~ chi²(2 (m - 1)), two-sided at ALPHA; the mean error
    # m (x̄ - x)ᵀ C⁻¹ (x̄ - x) ~ chi²(2) at ALPHA (one-sided). Two checks, ALPHA / 2 each.
    m, var = 400, np.array([1e-4, 2e-4, 1e-4, 4e-4])
    _, cov = mle_pose_from_ranges(BEACONS, true_ranges(), var, [3.0, 3.0])
    noise = rng.normal(size=(m, 4)) * np.sqrt(var)
    est = np.array(
        [mle_pose_from_ranges(BEACONS, true_ranges() + e, var, [3.0, 3.0])[0] for e in noise]
    )
    mean, s = fit_gaussian(est)
    s *= m / (m - 1)
    lo, hi = stats.chi2.ppf([ALPHA / 4, 1 - ALPHA / 4], 2 * (m - 1))
    assert lo < (m - 1) * np.trace(np.linalg.solve(cov, s)) < hi
    dev = mean - TRUE_POSITION
    assert m * dev @ np.linalg.solve(cov, dev) < stats.chi2.ppf(1 - ALPHA / 2, 2)


def test_collinear_geometry_does_not_determine_the_position():
    beacons = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    ranges = true_ranges([4.0, 0.0], beacons)
    with pytest.raises(ValueError, match="beacons must determine the position"):
        mle_pose_from_ranges(beacons, ranges, 0.01, [5.0, 0.0])


# --------------------------------------------------------------------------- noise model
def simulate_residuals(gen, a, b, n, lo=0.05, hi=1.0):
    d = gen.uniform(lo, hi, size=n)
    return d, gen.normal(size=n) * (a + b * d)


@pytest.mark.parametrize("a, b", [(0.005, 0.02), (0.02, 0.0), (0.001, 0.1)])
def test_fit_sensor_variance_model_recovers_parameters(rng, a, b):
    # the MLE is asymptotically N((a, b), I⁻¹) with I the Fisher information returned
    # as model.cov; n = 4000, each parameter at ALPHA / 2
    d, e = simulate_residuals(rng, a, b, 4000)
    model = fit_sensor_variance_model(d, e)
    assert isinstance(model, SensorVarianceModel)
    sd = np.sqrt(np.diag(model.cov))
    zq = z_two_sided(ALPHA / 2)
    assert abs(model.a - a) < zq * sd[0]
    assert abs(model.b - b) < zq * sd[1]
    assert (model.d_min, model.d_max) == (d.min(), d.max())
    assert model.var(0.5) == pytest.approx((model.a + 0.5 * model.b) ** 2)
    assert model.std(np.array([0.1, 0.2])).shape == (2,)


def test_fit_sensor_variance_model_cov_matches_spread_of_repeated_fits(rng):
    # m = 300 calibrations of n = 300 readings each. The estimates are asymptotically
    # normal with covariance model.cov, so (m - 1) s² / cov_jj ~ chi²(m - 1) for each
    # parameter, two-sided at ALPHA / 2 each: the ratio lies in about [0.74, 1.33].
    # (At n = 300 the ratio, measured over 2000 repetitions, is within 2 % of 1.)
    m, n, a, b = 300, 300, 0.005, 0.02
    fits = [fit_sensor_variance_model(*simulate_residuals(rng, a, b, n)) for _ in range(m)]
    est = np.array([[f.a, f.b] for f in fits])
    cov = np.mean([f.cov for f in fits], axis=0)
    lo, hi = stats.chi2.ppf([ALPHA / 4, 1 - ALPHA / 4], m - 1) / (m - 1)
    ratio = np.var(est, axis=0, ddof=1) / np.diag(cov)
    assert np.all((lo < ratio) & (ratio < hi))


def test_fit_sensor_variance_model_is_the_likelihood_maximum(rng):
    d, e = simulate_residuals(rng, 0.01, 0.05, 500)
    model = fit_sensor_variance_model(d, e)

    def nll(ab):
        s = ab[0] + ab[1] * d
        return np.inf if np.any(s <= 0) else np.sum(np.log(s) + 0.5 * e**2 / s**2)

    direct = mle_numeric(
        nll, [0.02, 0.02], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12}
    )
    np.testing.assert_allclose([model.a, model.b], direct, atol=1e-6)


def test_fitted_models_fuse_infrared_and_sonar_by_range(rng):
    # infrared: precise near, poor far; sonar: about constant. At 0.1 m the fused
    # estimate leans on the infrared reading, at 0.9 m on the sonar reading.
    d_ir, e_ir = simulate_residuals(rng, 0.002, 0.05, 3000)
    d_us, e_us = simulate_residuals(rng, 0.02, 0.002, 3000)
    ir = fit_sensor_variance_model(d_ir, e_ir)
    us = fit_sensor_variance_model(d_us, e_us)
    for dist, closer in ((0.1, "ir"), (0.9, "us")):
        z = {"ir": dist + 0.01, "us": dist - 0.01}
        x_hat, var_hat = mle_gaussian([z["ir"], z["us"]], [ir.var(dist), us.var(dist)])
        assert var_hat < min(ir.var(dist), us.var(dist))
        assert abs(x_hat - z[closer]) < 0.01


# --------------------------------------------------------------------------- validation
BAD_CALLS = [
    (lambda: likelihood_gaussian(0.0, [1.0, 2.0], [1.0, 0.0]), r"var must be > 0 \(got 0.0\)"),
    (lambda: likelihood_gaussian(0.0, [1.0, 2.0], [1.0, 1.0, 1.0]), "var must be a scalar or"),
    (lambda: neg_log_likelihood_gaussian(0.0, [], 1.0), "z must hold at least 1 value"),
    (lambda: neg_log_likelihood_gaussian(0.0, [[1.0]], 1.0), r"z must be a scalar or of shape"),
    (lambda: neg_log_likelihood_gaussian(np.nan, [1.0], 1.0), "theta must be finite"),
    (lambda: mle_gaussian([1.0, np.inf], 1.0), "z must be finite"),
    (lambda: mle_gaussian([1.0, 2.0], -1.0), "var must be > 0"),
    (lambda: range_residuals([0.0, 0.0, 0.0], BEACONS, np.ones(4)), "position must have shape"),
    (lambda: range_residuals([0.0, 0.0], BEACONS[:, :1], np.ones(4)), "beacons must have shape"),
    (lambda: range_residuals([0.0, 0.0], BEACONS, np.ones(3)), r"ranges must have shape \(4,\)"),
    (lambda: range_residuals([0.0, 0.0], BEACONS, -np.ones(4)), "ranges must be >= 0"),
    (lambda: neg_log_likelihood_ranges([0.0, 0.0], BEACONS, np.ones(4), 0.0), "var must be > 0"),
    (
        lambda: neg_log_likelihood_ranges([0.0, 0.0], BEACONS, np.ones(4), np.ones(3)),
        r"var must be a scalar or of shape \(4,\)",
    ),
    (
        lambda: mle_pose_from_ranges(BEACONS[:1], [1.0], 0.01, [0.0, 0.0]),
        "beacons must hold at least 2 beacons",
    ),
    (lambda: mle_pose_from_ranges(BEACONS, np.ones(4), 0.01, [0.0]), r"x0 must have shape \(2,\)"),
    (lambda: mle_pose_from_ranges(BEACONS, np.ones(4), -1.0, [0.0, 0.0]), "var must be > 0"),
    (lambda: fit_sensor_variance_model([1.0, 2.0], [0.1]), "d and residuals must have the same"),
    (lambda: fit_sensor_variance_model([1.0, 1.0], [0.1, 0.2]), "d must hold at least 2 distinct"),
    (lambda: fit_sensor_variance_model([1.0, 2.0], [0.0, 0.0]), "residuals must not all be zero"),
    (lambda: fit_sensor_variance_model([1.0, np.nan], [0.1, 0.2]), "d must be finite"),
    (lambda: fit_sensor_variance_model([1.0, 2.0], ["a", 0.2]), "residuals must be numeric"),
]


@pytest.mark.parametrize("call, message", BAD_CALLS, ids=[m for _, m in BAD_CALLS])
def test_bad_input_raises_value_error_naming_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_likelihood_of_many_dense_readings_overflows_to_inf_without_a_warning():
    """1000 readings with densities of ~75 per metre: L overflows, silently (no stderr)."""
    import warnings

    from robotsense import mle

    z = np.full(1000, 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        value = mle.likelihood_gaussian(2.0, z, 0.005**2)
    assert value == np.inf


# --------------------------------------------------------------------------- applied tasks
def test_most_likely_candidate_picks_the_pose_whose_ranges_fit():
    from robotsense.sensor_models import BeamParams, log_likelihood

    params = BeamParams(
        z_max=10.0, sigma_hit=0.2, lambda_short=0.5, w_hit=0.7, w_short=0.1, w_max=0.1, w_rand=0.1
    )
    z_exp = np.array([[2.0, 3.0, 4.0], [2.5, 3.0, 3.5], [1.0, 1.0, 1.0]])
    z = np.array([2.48, 3.05, 3.52])
    index, ll = most_likely_candidate(z, z_exp, params)
    assert index == 1 and isinstance(index, int)
    np.testing.assert_allclose(ll, log_likelihood(z, z_exp, params))
    # a tie goes to the first candidate
    assert most_likely_candidate(z, np.stack([z_exp[1], z_exp[1]]), params)[0] == 0


@pytest.mark.parametrize(
    "z, z_exp",
    [(np.array([]), np.zeros((2, 0))), (np.ones(3), np.ones((2, 4))), (np.ones(3), np.ones(3))],
)
def test_most_likely_candidate_rejects_bad_shapes(z, z_exp):
    from robotsense.sensor_models import BeamParams

    params = BeamParams(10.0, 0.2, 0.5, 0.7, 0.1, 0.1, 0.1)
    with pytest.raises(ValueError, match="z"):
        most_likely_candidate(z, z_exp, params)


def test_fuse_two_sensors_by_hand():
    # a: readings 1, 3 (var 1), b: 2, 2.2, 1.8, 2.0 (var 0.02)
    x, var, var_a, var_b = fuse_two_sensors([1.0, 3.0], [2.0, 2.2, 1.8, 2.0])
    assert var_a == pytest.approx(1.0) and var_b == pytest.approx(0.02)
    info = 2 / 1.0 + 4 / 0.02
    assert var == pytest.approx(1 / info)
    assert x == pytest.approx((4.0 / 1.0 + 8.0 / 0.02) / info)
    assert all(isinstance(v, float) for v in (x, var, var_a, var_b))


def test_fuse_two_sensors_agrees_with_mle_gaussian_given_the_variances():
    rng = np.random.default_rng(31)
    z_a, z_b = rng.normal(1.0, 0.1, 30), rng.normal(1.0, 0.3, 50)
    x, var, var_a, var_b = fuse_two_sensors(z_a, z_b)
    z = np.concatenate([z_a, z_b])
    v = np.concatenate([np.full(30, var_a), np.full(50, var_b)])
    assert (x, var) == pytest.approx(mle_gaussian(z, v))


@pytest.mark.parametrize(
    "z_a, z_b",
    [
        ([1.0], [1.0, 2.0]),
        ([1.0, 1.0], [1.0, 2.0]),
        ([[1.0, 2.0]], [1.0, 2.0]),
        ([1.0, np.nan], [1.0, 2.0]),
    ],
)
def test_fuse_two_sensors_rejects_bad_readings(z_a, z_b):
    with pytest.raises(ValueError, match="z_a"):
        fuse_two_sensors(z_a, z_b)
    with pytest.raises(ValueError, match="z_b"):
        fuse_two_sensors(z_b, z_a)
