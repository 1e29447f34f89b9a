"""Tests of robotsense.posegraph: relative poses, edge errors, chi2, the alpha fit.

The statistical test of the fit uses fixed seeds and is deterministic; its docstring
states the sampling distribution and the false-failure probability of its tolerance.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize, stats

from robotsense import datasets, motion
from robotsense.posegraph import (
    compose_pose,
    edge_chi2,
    edge_error,
    fit_alpha_moments,
    fit_odometry_alpha,
    odometry_alpha_information,
    relative_pose,
)

ALPHA = np.array([0.05, 0.002, 0.01, 0.004])

coordinate = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)
poses = st.tuples(coordinate, coordinate, angle).map(np.array)


def simulate(alpha, n, seed):
    """Reference motions and measured motions drawn from the model with ``alpha``."""
    rng = np.random.default_rng(seed)
    ref = np.column_stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(0.1, 1.0, n), rng.uniform(-0.5, 0.5, n)]
    )
    r1, t, r2 = (ref**2).T
    a1, a2, a3, a4 = alpha
    var = np.column_stack([a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t])
    measured = ref + rng.normal(0.0, np.sqrt(var))
    measured[:, 1] = np.abs(measured[:, 1])
    return measured, ref


# --------------------------------------------------------------------------- relative poses
def test_relative_pose_by_hand():
    # b is 1 m ahead of a, which faces +y: in a's frame it is at (1, 0)
    np.testing.assert_allclose(
        relative_pose([1.0, 2.0, math.pi / 2], [1.0, 3.0, math.pi / 2]), [1.0, 0.0, 0.0], atol=1e-12
    )
    # a point to the left of a robot facing +x
    np.testing.assert_allclose(relative_pose([0, 0, 0], [0.0, 2.0, 1.0]), [0.0, 2.0, 1.0])
    # a robot facing -x sees a point at larger x behind it
    np.testing.assert_allclose(
        relative_pose([0, 0, math.pi], [1.0, 0.0, 0.0]), [-1.0, 0.0, -math.pi], atol=1e-12
    )


def test_relative_pose_wraps_the_angle_and_returns_an_array():
    out = relative_pose([0.0, 0.0, -3.0], [0.0, 0.0, 3.0])
    assert isinstance(out, np.ndarray) and out.shape == (3,)
    assert out[2] == pytest.approx(6.0 - 2 * math.pi)


def test_relative_pose_broadcasts_one_pose_against_many():
    b = np.random.default_rng(1).uniform(-3, 3, size=(2, 5, 3))
    a = np.array([0.5, -1.0, 2.0])
    out = relative_pose(a, b)
    assert out.shape == (2, 5, 3)
    np.testing.assert_allclose(out[1, 3], relative_pose(a, b[1, 3]))


@settings(max_examples=60, deadline=None)
@given(poses, poses)
def test_compose_undoes_relative_pose(a, b):
    back = compose_pose(a, relative_pose(a, b))
    np.testing.assert_allclose(back[:2], b[:2], atol=1e-9)
    assert math.cos(back[2] - b[2]) == pytest.approx(1.0)


@settings(max_examples=60, deadline=None)
@given(poses, poses)
def test_relative_pose_agrees_with_the_motion_models_decomposition(a, b):
    # compose_motion(0, relative_motion(a, b)) is b seen from a (chapter 8)
    via_motion = motion.compose_motion(np.zeros(3), *motion.relative_motion(a, b))
    np.testing.assert_allclose(relative_pose(a, b)[:2], via_motion[:2], atol=1e-9)


def test_the_relative_poses_of_the_logs_vertices_match_its_edges():
    log = datasets.load_killian()
    e = log.odometry_edges
    d = relative_pose(log.poses[e.i], log.poses[e.j]) - e.measurement
    assert np.median(np.hypot(d[:, 0], d[:, 1])) < 0.005  # 2.9 mm (module docstring)
    assert np.median(np.abs(d[:, 2])) < 0.001


@pytest.mark.parametrize(
    "args",
    [
        (np.zeros(3), np.zeros(2)),
        (np.zeros((2, 3)), np.zeros((4, 3))),
        (np.array([np.nan, 0, 0]), np.zeros(3)),
        (0.0, np.zeros(3)),
    ],
)
def test_relative_and_compose_reject_bad_poses(args):
    with pytest.raises(ValueError, match="must"):
        relative_pose(*args)
    with pytest.raises(ValueError, match="must"):
        compose_pose(*args)


# --------------------------------------------------------------------------- edges
def test_edge_error_is_zero_for_poses_that_agree_with_the_measurement():
    x_i, z = np.array([1.0, 2.0, 0.3]), np.array([0.5, 0.1, 0.2])
    np.testing.assert_allclose(edge_error(x_i, compose_pose(x_i, z), z), 0.0, atol=1e-12)


def test_edge_error_is_expressed_in_the_frame_of_the_measurement():
    # the pose lies 0.1 m further along x_i's axis than measured; the measurement turns
    # by 90 degrees, so in its frame the error points along -y
    x_i, z = np.zeros(3), np.array([1.0, 0.0, math.pi / 2])
    e = edge_error(x_i, np.array([1.1, 0.0, math.pi / 2]), z)
    np.testing.assert_allclose(e, [0.0, -0.1, 0.0], atol=1e-12)


def test_edge_chi2_by_hand():
    x_i, z = np.zeros(3), np.array([1.0, 0.0, 0.0])
    x_j = np.array([1.1, -0.2, 0.05])
    omega = np.array([[4.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 100.0]])
    e = np.array([0.1, -0.2, 0.05])
    assert edge_chi2(x_i, x_j, z, omega) == pytest.approx(float(e @ omega @ e))
    assert isinstance(edge_chi2(x_i, x_j, z, omega), float)


def test_edge_chi2_of_correct_gaussian_edges_is_chi2_with_3_degrees_of_freedom():
    """Mean of 20000 chi2 values against 3; its standard deviation is sqrt(6/n).

    False-failure probability 1e-3 (z = 3.29, normal approximation of the mean).
    """
    rng = np.random.default_rng(5)
    n = 20000
    x_i = rng.uniform(-5, 5, size=(n, 3))
    cov = np.array([[0.01, 0.002, 0.0], [0.002, 0.02, 0.0], [0.0, 0.0, 0.001]])
    z_true = np.array([0.5, 0.1, 0.2])
    noise = rng.multivariate_normal(np.zeros(3), cov, size=n)
    # measurement = truth composed with noise: the error is then -noise seen from z
    z = compose_pose(z_true, noise)
    x_j = compose_pose(x_i, z_true)
    chi2 = edge_chi2(x_i, x_j, z, np.linalg.inv(cov))
    assert abs(np.mean(chi2) - 3.0) <= stats.norm.ppf(1 - 5e-4) * math.sqrt(6 / n) * 1.5


def test_edge_chi2_broadcasts_one_matrix_per_edge():
    log = datasets.load_killian()
    c = log.loop_closures
    chi2 = edge_chi2(log.poses[c.i], log.poses[c.j], c.measurement, c.information)
    assert chi2.shape == (len(c),) and np.all(chi2 >= 0)
    k = 7
    assert chi2[k] == pytest.approx(
        edge_chi2(log.poses[c.i[k]], log.poses[c.j[k]], c.measurement[k], c.information[k])
    )


@pytest.mark.parametrize(
    "omega",
    [
        -np.eye(3),
        np.diag([1.0, 0.0, 1.0]),
        np.array([[2.0, 0.5, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]),
        np.eye(2),
        np.full((3, 3), np.nan),
        np.stack([np.eye(3)] * 4),  # 4 matrices for 2 edges
    ],
)
def test_edge_chi2_rejects_bad_information(omega):
    with pytest.raises(ValueError, match="information"):
        edge_chi2(np.zeros((2, 3)), np.ones((2, 3)), np.ones(3), omega)


# --------------------------------------------------------------------------- alpha fit
def test_fit_recovers_alpha_within_its_confidence_region():
    """Wald statistic (a - alpha)^T I (a - alpha) is asymptotically chi2 with 4 dof.

    Five samples of 800 motions; each must stay below the chi2_4 quantile at
    1 - 2e-4, so the false-failure probability is 1e-3 (Bonferroni).
    """
    limit = stats.chi2.ppf(1 - 1e-3 / 5, 4)
    for seed in range(5):
        measured, ref = simulate(ALPHA, 800, seed)
        d = fit_odometry_alpha(measured, ref) - ALPHA
        assert d @ odometry_alpha_information(ref, ALPHA) @ d <= limit, seed


def test_fit_is_the_maximum_of_the_likelihood():
    measured, ref = simulate(ALPHA, 300, 9)
    alpha = fit_odometry_alpha(measured, ref)
    e = measured - ref
    r1, t, r2 = (ref**2).T

    def nll(a):
        v = np.column_stack(
            [a[0] * r1 + a[1] * t, a[2] * t + a[3] * (r1 + r2), a[0] * r2 + a[1] * t]
        )
        return 0.5 * np.sum(e**2 / v + np.log(v))

    other = optimize.minimize(
        lambda u: nll(np.exp(u)),
        np.log(np.full(4, 0.01)),
        method="Nelder-Mead",
        options={"xatol": 1e-12, "fatol": 1e-12, "maxiter": 40000, "maxfev": 40000},
    )
    np.testing.assert_allclose(alpha, np.exp(other.x), rtol=1e-4)
    for k in range(4):  # a step along any alpha increases -ln L
        for f in (0.99, 1.01):
            moved = alpha.copy()
            moved[k] *= f
            assert nll(moved) > nll(alpha)


def test_fit_wraps_the_angle_residuals():
    # rotations near +-pi: the measured angles wrapped to [-pi, pi) give the fit of the
    # same angles left unwrapped
    rng = np.random.default_rng(3)
    n = 300
    ref = np.column_stack(
        [rng.uniform(2.9, 3.1, n), rng.uniform(0.1, 1.0, n), rng.uniform(-3.1, -2.9, n)]
    )
    r1, t, r2 = (ref**2).T
    a1, a2, a3, a4 = ALPHA
    var = np.column_stack([a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t])
    unwrapped = ref + rng.normal(0.0, np.sqrt(var))
    unwrapped[:, 1] = np.abs(unwrapped[:, 1])
    wrapped = unwrapped.copy()
    wrapped[:, [0, 2]] = (wrapped[:, [0, 2]] + math.pi) % (2 * math.pi) - math.pi
    assert np.any(wrapped[:, [0, 2]] != unwrapped[:, [0, 2]])
    np.testing.assert_allclose(
        fit_odometry_alpha(wrapped, ref), fit_odometry_alpha(unwrapped, ref), rtol=1e-6
    )


def test_fit_on_the_killian_log_gives_centimetre_noise_per_half_metre_step():
    log = datasets.load_killian()
    e = log.odometry_edges
    o = np.zeros(3)
    measured = np.column_stack(motion.relative_motion(o, e.measurement))
    ref = np.column_stack(motion.relative_motion(o, relative_pose(log.poses[e.i], log.poses[e.j])))
    keep = ref[:, 1] >= 0.2
    alpha = fit_odometry_alpha(measured[keep], ref[keep])
    assert np.all(alpha > 0) and alpha.shape == (4,)
    sigma_trans = math.sqrt(alpha[2]) * 0.5
    assert 0.005 < sigma_trans < 0.03  # 1.3 cm: the edges agree with the vertices to mm-cm


@pytest.mark.parametrize(
    "change",
    [
        lambda d, r: (d[:, :2], r[:, :2]),
        lambda d, r: (d, r[:10]),
        lambda d, r: (d[:3], r[:3]),
        lambda d, r: (d * [1, -1, 1], r),
        lambda d, r: (d, r * [1, 0, 1]),
        lambda d, r: (np.where(np.eye(len(d), 3, dtype=bool), np.nan, d), r),
    ],
)
def test_fit_rejects_bad_input(change):
    measured, ref = simulate(ALPHA, 20, 0)
    with pytest.raises(ValueError, match="delta"):
        fit_odometry_alpha(*change(measured, ref))


def test_information_rejects_bad_input():
    _, ref = simulate(ALPHA, 20, 0)
    with pytest.raises(ValueError, match="alpha"):
        odometry_alpha_information(ref, [0.1, 0.1, 0.0, 0.1])
    with pytest.raises(ValueError, match="delta_ref"):
        odometry_alpha_information(ref * [1, 0, 1], ALPHA)


# --------------------------------------------------------------------------- moments fit
def test_moments_fit_is_exact_for_residuals_that_equal_their_variances():
    # e**2 = A alpha exactly: least squares returns alpha
    _, ref = simulate(ALPHA, 50, 4)
    r1, t, r2 = (ref**2).T
    a1, a2, a3, a4 = ALPHA
    var = np.column_stack([a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t])
    measured = ref + np.sqrt(var)
    np.testing.assert_allclose(fit_alpha_moments(measured, ref), ALPHA, rtol=1e-9)


def test_moments_fit_recovers_alpha_from_samples_of_the_motion_model():
    """Samples of sample_motion_model_odometry for 40 odometry motions, 100 each.


    The least-squares estimate has covariance C = (A^T A)^-1 A^T diag(2 v^2) A (A^T A)^-1
    (Var e^2 = 2 v^2 for Gaussian e); (a - alpha)^T C^-1 (a - alpha) is asymptotically
    chi2 with 4 dof: false-failure probability 1e-3 at its 0.999 quantile.
    """
    rng = np.random.default_rng(8)
    rows, refs = [], []
    for _ in range(40):
        # 0.5 to 1.5 m, turns below 0.5 rad: the sampled translation stays positive
        trans, heading = rng.uniform(0.5, 1.5), rng.uniform(-0.5, 0.5)
        end = [trans * np.cos(heading), trans * np.sin(heading), rng.uniform(-0.5, 0.5)]
        u = (np.zeros(3), np.array(end))
        delta = np.column_stack(motion.relative_motion(*u))
        poses = motion.sample_motion_model_odometry(u, np.zeros(3), ALPHA, size=100, rng=rng)
        rows.append(np.column_stack(motion.relative_motion(np.zeros(3), poses)))
        refs.append(np.repeat(delta, 100, axis=0))
    sampled, ref = np.concatenate(rows), np.concatenate(refs)
    estimate = fit_alpha_moments(sampled, ref)
    a = np.zeros((len(ref), 3, 4))
    r1, t, r2 = (ref**2).T
    a[:, 0, 0], a[:, 0, 1], a[:, 1, 2], a[:, 1, 3] = r1, t, t, r1 + r2
    a[:, 2, 0], a[:, 2, 1] = r2, t
    a = a.reshape(-1, 4)
    v = a @ ALPHA
    pinv = np.linalg.pinv(a)
    cov = pinv @ np.diag(2 * v**2) @ pinv.T
    d = estimate - ALPHA
    assert d @ np.linalg.solve(cov, d) <= stats.chi2.ppf(1 - 1e-3, 4)


def test_moments_fit_rejects_what_the_ml_fit_rejects():
    measured, ref = simulate(ALPHA, 20, 0)
    with pytest.raises(ValueError, match="delta_ref"):
        fit_alpha_moments(measured, ref * [1, 0, 1])
    with pytest.raises(ValueError, match="shape"):
        fit_alpha_moments(measured[:, :2], ref[:, :2])
