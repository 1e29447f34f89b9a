"""Tests of robotsense.motion: the odometry and velocity motion models (Thrun et al. 2005,
Tables 5.1, 5.3, 5.5, 5.6 as ALGORITHMS.md fixes them).

Deterministic: fixed seeds and a derandomized hypothesis profile. Every KS test and
chi-square bound is at alpha = 1e-3: the probability that a *correct* sampler fails it
for a random seed (with the fixed seeds here the outcome is always the same).
"""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import optimize, stats

from robotsense.distributions import prob_normal, prob_triangular
from robotsense.motion import (
    compose_motion,
    motion_model_odometry,
    motion_model_velocity,
    relative_motion,
    sample_motion_model_odometry,
    sample_motion_model_velocity,
    sample_odometry_delta,
    velocity_from_poses,
)
from robotsense.odometry import arc_step, wrap_angle

ALPHA = 1e-3
N = 4000

X_PREV = np.array([1.0, 2.0, 0.5])
DELTA = (0.3, 1.0, -0.2)  # rot1, trans, rot2 of the odometry
ODO0 = np.array([-3.0, 0.5, 2.0])  # odometry frame differs from the world frame
U = (ODO0, compose_motion(ODO0, *DELTA))
A4 = np.array([0.01, 0.02, 0.03, 0.005])
A6 = np.array([0.01, 0.002, 0.003, 0.02, 0.001, 0.002])
V, W, DT = 1.2, -0.6, 0.5

coords = st.floats(min_value=-50, max_value=50, allow_nan=False)
headings = st.floats(min_value=-math.pi, max_value=math.pi, exclude_max=True)
poses = st.tuples(coords, coords, headings)


def odometry_variances(rot1, trans, rot2, a=A4):
    return (
        a[0] * rot1**2 + a[1] * trans**2,
        a[2] * trans**2 + a[3] * (rot1**2 + rot2**2),
        a[0] * rot2**2 + a[1] * trans**2,
    )


def velocity_variances(v=V, w=W, a=A6):
    return (
        a[0] * v**2 + a[1] * w**2,
        a[2] * v**2 + a[3] * w**2,
        a[4] * v**2 + a[5] * w**2,
    )


def contract_velocity_inverse(x_prev, x_t, dt):
    """ALGORITHMS.md "Velocity motion model", line by line (x*, y*, signed radius)."""
    x, y, th = x_prev
    x1, y1, th1 = x_t
    num = (x - x1) * math.cos(th) + (y - y1) * math.sin(th)
    den = (y - y1) * math.cos(th) - (x - x1) * math.sin(th)
    if abs(den) < 1e-12:
        w_hat = 0.0
        v_hat = ((x1 - x) * math.cos(th) + (y1 - y) * math.sin(th)) / dt
    else:
        mu = 0.5 * num / den
        xs = 0.5 * (x + x1) + mu * (y - y1)
        ys = 0.5 * (y + y1) + mu * (x1 - x)
        dth = wrap_angle(math.atan2(y1 - ys, x1 - xs) - math.atan2(y - ys, x - xs))
        w_hat = dth / dt
        v_hat = w_hat * ((ys - y) * math.cos(th) - (xs - x) * math.sin(th))
    return v_hat, w_hat, wrap_angle(th1 - th) / dt - w_hat


def pose_after(x_prev, v, w, gamma, dt):
    """Noise-free velocity step plus the final rotation γ dt."""
    p = arc_step(x_prev, v, w, dt)
    p[..., 2] = wrap_angle(p[..., 2] + gamma * dt)
    return p


# --------------------------------------------------------------------------- relative motion
def test_relative_motion_hand_values():
    rot1, trans, rot2 = relative_motion([0, 0, 0], [1, 1, math.pi / 2])
    assert (rot1, trans, rot2) == pytest.approx((math.pi / 4, math.sqrt(2), math.pi / 4))
    assert all(type(c) is float for c in (rot1, trans, rot2))
    # driving backwards: rot1 = π (wrapped to -π), rot2 brings the heading back
    rot1, trans, rot2 = relative_motion([0, 0, 0], [-1, 0, 0])
    assert (rot1, trans, rot2) == pytest.approx((-math.pi, 1.0, -math.pi))


def test_relative_motion_wraps_both_rotations():
    rot1, _, rot2 = relative_motion([0, 0, 3.0], [0, 1, -3.0])
    assert rot1 == pytest.approx(wrap_angle(math.pi / 2 - 3.0))
    assert rot2 == pytest.approx(wrap_angle(-6.0 - rot1))
    assert -math.pi <= rot2 < math.pi


def test_relative_motion_turn_on_the_spot_puts_the_turn_in_rot2():
    rot1, trans, rot2 = relative_motion([1, 1, 0.2], [1 + 1e-10, 1 - 1e-10, 1.0])
    assert rot1 == 0.0 and trans < 1e-9 and rot2 == pytest.approx(0.8)
    rot1, trans, _ = relative_motion([1, 1, 0.2], [1 + 1e-8, 1, 1.0])  # above 1e-9
    assert trans == pytest.approx(1e-8) and rot1 == pytest.approx(-0.2)


@given(p0=poses, p1=poses)
def test_compose_inverts_relative_motion(p0, p1):
    back = compose_motion(p0, *relative_motion(p0, p1))
    np.testing.assert_allclose(back[:2], p1[:2], atol=1e-9)
    assert wrap_angle(back[2] - p1[2]) == pytest.approx(0.0, abs=1e-9)


@given(
    p0=poses,
    rot1=headings,
    trans=st.floats(min_value=1e-3, max_value=20),
    rot2=st.floats(min_value=-10, max_value=10),
)
def test_relative_motion_inverts_compose(p0, rot1, trans, rot2):
    got = relative_motion(p0, compose_motion(p0, rot1, trans, rot2))
    assert got[1] == pytest.approx(trans, rel=1e-9, abs=1e-9)
    assert wrap_angle(got[0] - rot1) == pytest.approx(0.0, abs=1e-7)
    assert wrap_angle(got[2] - rot2) == pytest.approx(0.0, abs=1e-7)


def test_relative_motion_broadcasts(rng):
    p1 = rng.uniform(-5, 5, (4, 6, 3))
    rot1, trans, rot2 = relative_motion(X_PREV, p1)
    assert rot1.shape == trans.shape == rot2.shape == (4, 6)
    assert relative_motion(X_PREV, p1[1, 2]) == pytest.approx((rot1[1, 2], trans[1, 2], rot2[1, 2]))


# --------------------------------------------------------------------------- odometry density
def test_motion_model_odometry_is_the_product_of_prob_normal(rng):
    x_t = X_PREV + rng.normal(0, 0.3, (200, 3)) + [0.8, 0.6, 0.1]
    h1, ht, h2 = relative_motion(X_PREV, x_t)
    v1, v2, v3 = odometry_variances(h1, ht, h2)
    want = (
        prob_normal(wrap_angle(DELTA[0] - h1), v1)
        * prob_normal(DELTA[1] - ht, v2)
        * prob_normal(wrap_angle(DELTA[2] - h2), v3)
    )
    np.testing.assert_allclose(motion_model_odometry(x_t, U, X_PREV, A4), want, rtol=1e-11)
    want_tri = (
        prob_triangular(wrap_angle(DELTA[0] - h1), v1)
        * prob_triangular(DELTA[1] - ht, v2)
        * prob_triangular(wrap_angle(DELTA[2] - h2), v3)
    )
    got_tri = motion_model_odometry(x_t, U, X_PREV, A4, dist="triangular")
    np.testing.assert_allclose(got_tri, want_tri, rtol=1e-11)
    assert (got_tri == 0).any() and (got_tri > 0).any()


def test_motion_model_odometry_uses_variances_of_the_hypothesis():
    # hypothesis = the noise-free pose: all errors 0, density = Π 1/sqrt(2π var(δ̂))
    x_t = compose_motion(X_PREV, *DELTA)
    want = np.prod([1 / math.sqrt(2 * math.pi * v) for v in odometry_variances(*DELTA)])
    assert motion_model_odometry(x_t, U, X_PREV, A4) == pytest.approx(want, rel=1e-9)
    assert type(motion_model_odometry(x_t, U, X_PREV, A4)) is float


def test_motion_model_odometry_wraps_the_angle_errors():
    # odometry turned by +π - 0.01, the hypothesis by -π + 0.01: 0.02 rad apart, not 2π
    u = ([0, 0, 0], [0, 0, math.pi - 0.01])
    near = motion_model_odometry([0.5, 0, -math.pi + 0.01], u, [0.5, 0, 0], [0.1, 0.1, 0.1, 0.1])
    assert near > 0.1


def test_odometry_density_peaks_where_the_odometry_agrees_with_the_hypothesis(rng):
    # variances depend on the hypothesis only: as a function of the measured δ the
    # density is a product of normals centred on δ̂, so δ = δ̂ is the exact maximum
    x_t = compose_motion(X_PREV, *DELTA)
    best = motion_model_odometry(x_t, U, X_PREV, A4)
    for _ in range(200):
        d = np.array(DELTA) + rng.normal(0, 0.02, 3)
        u = (ODO0, compose_motion(ODO0, *d))
        assert motion_model_odometry(x_t, u, X_PREV, A4) < best


def _peak_offset(alpha):
    """Maximiser of the density over hypotheses δ̂, minus δ, in units of σ(δ)."""

    def neg_log(h):
        return -math.log(motion_model_odometry(compose_motion(X_PREV, *h), U, X_PREV, alpha))

    res = optimize.minimize(
        neg_log, DELTA, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14}
    )
    sigma = np.sqrt(odometry_variances(*DELTA, a=alpha))
    return (res.x - DELTA) / sigma, math.exp(res.fun - neg_log(DELTA))


def test_odometry_density_peak_approaches_the_noise_free_pose_as_noise_shrinks():
    # over hypotheses δ̂ the variances grow with |δ̂| (they come from the hypothesis),
    # which moves the maximum towards smaller motions by O(σ²), i.e. O(σ) in units of σ
    big, ratio_big = _peak_offset(A4)
    small, ratio_small = _peak_offset(A4 * 0.01)
    assert -0.5 < big[1] < -0.35  # δtrans: 0.44 σ shorter; the noise-free pose has 89 %
    assert 0.85 < ratio_big < 0.92
    assert np.all(np.abs(small) < 0.06) and ratio_small > 0.998
    np.testing.assert_allclose(big / small, 10.0, rtol=0.25)  # σ is 10x smaller


def test_odometry_density_broadcasts_over_hypotheses_and_controls(rng):
    x_t = rng.uniform(0, 3, (5, 1, 3))
    u = np.stack([np.broadcast_to(ODO0, (4, 3)), rng.uniform(-1, 1, (4, 3))], axis=-2)
    out = motion_model_odometry(x_t, u, X_PREV, A4)
    assert u.shape == (4, 2, 3) and out.shape == (5, 4)
    assert out[3, 2] == pytest.approx(motion_model_odometry(x_t[3, 0], u[2], X_PREV, A4))


def test_zero_noise_gives_dirac_limits_without_nan():
    # a zero variance keeps only an exactly zero error: the hypothesis must give the
    # same δ bit for bit, as it does when it is the odometry itself
    x_t = compose_motion(X_PREV, *DELTA)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert motion_model_odometry(x_t, (X_PREV, x_t), X_PREV, np.zeros(4)) == math.inf
        assert motion_model_odometry(x_t + [1e-6, 0, 0], U, X_PREV, np.zeros(4)) == 0.0
        s = sample_motion_model_odometry(U, X_PREV, np.zeros(4), size=3, rng=1)
    np.testing.assert_allclose(s, np.broadcast_to(x_t, (3, 3)), atol=1e-15)


def test_pure_rotation_has_a_zero_rot1_variance_and_no_nan():
    # u turns on the spot: δ = (0, 0, 0.5), so var(rot1) = α1·0 + α2·0 = 0
    u = ([0, 0, 0], [0, 0, 0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        on_spot = motion_model_odometry(X_PREV + [0, 0, 0.5], u, X_PREV, A4)
        moved = motion_model_odometry(X_PREV + [0.1, 0.05, 0.5], u, X_PREV, A4)
        rots = sample_odometry_delta(u, A4, size=50, rng=3)
    assert on_spot == math.inf  # the density over δ-space is degenerate there
    assert 0 <= moved < math.inf
    np.testing.assert_array_equal(rots[0], 0.0)


# --------------------------------------------------------------------------- odometry sampler
def test_relative_motion_of_a_sample_returns_its_sampled_delta():
    d = sample_odometry_delta(U, A4, size=1000, rng=42)
    poses = sample_motion_model_odometry(U, X_PREV, A4, size=1000, rng=42)
    assert np.all(d[1] > 0)  # no negative translations at this noise level
    back = relative_motion(X_PREV, poses)
    for got, want in zip(back, d, strict=True):
        np.testing.assert_allclose(wrap_angle(got - want), 0.0, atol=1e-9)
    np.testing.assert_allclose(back[0], wrap_angle(d[0]), atol=1e-9)
    np.testing.assert_allclose(poses, compose_motion(X_PREV, *d), atol=1e-12)


@pytest.mark.parametrize("dist", ["normal", "triangular"])
def test_sampled_delta_has_the_variances_of_the_measured_delta(dist):
    d = sample_odometry_delta(U, A4, size=N, rng=7, dist=dist)
    ref = stats.norm if dist == "normal" else stats.triang(0.5, loc=-1, scale=2)
    for k, var in enumerate(odometry_variances(*DELTA)):
        e = DELTA[k] - d[k]
        if dist == "normal":
            assert stats.kstest(e / math.sqrt(var), ref.cdf).pvalue > ALPHA
        else:
            half = math.sqrt(6 * var)  # support of prob_triangular
            assert np.all(np.abs(e) <= half)
            assert stats.kstest(e / half, ref.cdf).pvalue > ALPHA


def test_sampler_and_density_agree_at_small_noise():
    # with small α the variance hardly changes over the spread of δ̂, so the histogram
    # of sampled δ̂ and the density along each δ-axis (others at their noise-free value,
    # normalised) agree; 100 000 samples, 40 bins: tolerance 5 % of the peak (the
    # statistical error at the peak is about 1.2 %)
    alpha = np.full(4, 1e-5)
    n = 100_000
    d = sample_odometry_delta(U, alpha, size=n, rng=11)
    sig = np.sqrt(odometry_variances(*DELTA, a=alpha))
    for k in range(3):
        edges = DELTA[k] + sig[k] * np.linspace(-4, 4, 41)
        hist, _ = np.histogram(d[k], bins=edges)
        hist = hist / (n * np.diff(edges))
        grid = np.linspace(edges[0], edges[-1], 801)
        h = np.tile(np.array(DELTA, dtype=float), (grid.size, 1))
        h[:, k] = grid
        hyp = compose_motion(X_PREV, h[:, 0], h[:, 1], h[:, 2])
        dens = motion_model_odometry(hyp, U, X_PREV, alpha)
        dens /= np.trapezoid(dens, grid)
        centres = 0.5 * (edges[1:] + edges[:-1])
        bins_of_density = np.interp(centres, grid, dens)
        assert np.max(np.abs(hist - bins_of_density)) < 0.05 * dens.max()


def test_sampler_shapes_and_particles(rng):
    assert sample_motion_model_odometry(U, X_PREV, A4, rng=1).shape == (3,)
    assert sample_motion_model_odometry(U, X_PREV, A4, size=10, rng=1).shape == (10, 3)
    particles = rng.uniform(-1, 1, (25, 3))
    one_each = sample_motion_model_odometry(U, particles, A4, rng=2)
    assert one_each.shape == (25, 3)
    assert sample_motion_model_odometry(U, particles, A4, size=(4, 25), rng=2).shape == (4, 25, 3)
    # each particle moves by its own draw of δ̂
    back = relative_motion(particles, one_each)
    assert np.unique(np.round(back[1], 12)).size == 25
    assert sample_motion_model_odometry(U, X_PREV, A4, size=0, rng=1).shape == (0, 3)


def test_sampler_is_reproducible_and_uses_rng():
    a = sample_motion_model_odometry(U, X_PREV, A4, size=5, rng=np.random.default_rng(3))
    b = sample_motion_model_odometry(U, X_PREV, A4, size=5, rng=np.random.default_rng(3))
    c = sample_motion_model_odometry(U, X_PREV, A4, size=5, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_sampler_headings_are_wrapped():
    u = ([0, 0, 0], [1, 0, 3.1])
    s = sample_motion_model_odometry(u, [0, 0, 3.0], [0.1, 0.1, 0.1, 0.1], size=2000, rng=5)
    assert np.all((s[:, 2] >= -math.pi) & (s[:, 2] < math.pi))
    assert (s[:, 2] < 0).any()  # 3.0 + 3.1 wraps


# --------------------------------------------------------------------------- velocity model
def test_velocity_from_poses_inverts_a_noise_free_step():
    for v, w in [(1.2, 0.6), (1.2, -0.6), (-0.8, 0.4), (-0.8, -0.4), (0.5, 3.0)]:
        x_t = arc_step(X_PREV, v, w, DT)
        assert velocity_from_poses(X_PREV, x_t, DT) == pytest.approx((v, w, 0.0), abs=1e-12)


def test_velocity_from_poses_matches_the_contract_formula(rng):
    x_prev = rng.uniform(-3, 3, (300, 3))
    x_t = x_prev + rng.uniform(-1, 1, (300, 3))
    got = np.array(velocity_from_poses(x_prev, x_t, 0.7))
    want = np.array(
        [contract_velocity_inverse(p, q, 0.7) for p, q in zip(x_prev, x_t, strict=True)]
    ).T
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_clockwise_forward_turn_gives_positive_speed_with_the_signed_radius():
    x_t = arc_step([0, 0, 0], 1.0, -0.8, 1.0)  # forward, clockwise
    v_hat, w_hat, _ = velocity_from_poses([0, 0, 0], x_t, 1.0)
    assert v_hat == pytest.approx(1.0) and w_hat == pytest.approx(-0.8)
    # the book's unsigned radius r* = |(x, y) - (x*, y*)| gets the sign of v̂ wrong
    r_star = 1.0 / 0.8
    assert w_hat * r_star == pytest.approx(-1.0)


def test_velocity_straight_line_limits():
    # end point on the heading line: ω̂ = 0, v̂ = distance / dt (forwards and backwards)
    assert velocity_from_poses([1, 1, math.pi / 4], [2, 2, math.pi / 4], 2.0) == pytest.approx(
        (math.sqrt(2) / 2, 0.0, 0.0)
    )
    assert velocity_from_poses([0, 0, 0], [-1, 0, 0], 1.0) == (-1.0, 0.0, 0.0)
    assert velocity_from_poses([0, 0, 0], [0, 0, 0.3], 1.0) == (0.0, 0.0, 0.3)
    # just off the line the result is continuous (no 0/0 in the centre of the circle)
    v_hat, w_hat, _ = velocity_from_poses([0, 0, 0], [1, 1e-13, 0], 1.0)
    assert v_hat == pytest.approx(1.0, rel=1e-12) and abs(w_hat) < 1e-12
    # sampling: ω̂ below 1e-9 moves on a straight line
    a = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = sample_motion_model_velocity((2.0, 1e-12), [0, 0, 0.5], 1.5, a, rng=1)
    np.testing.assert_array_equal(s[:2], [3 * math.cos(0.5), 3 * math.sin(0.5)])
    assert s[2] == 0.5 + 1.5e-12
    s = sample_motion_model_velocity((2.0, 2e-9), [0, 0, 0.5], 1.5, a, rng=1)  # an arc
    np.testing.assert_allclose(s, arc_step([0, 0, 0.5], 2.0, 2e-9, 1.5), rtol=1e-15)
    assert abs(s[1] - 3 * math.sin(0.5)) > 1e-9


@given(
    x_prev=poses,
    v=st.floats(min_value=-3, max_value=3).filter(lambda x: abs(x) > 1e-2),
    w=st.floats(min_value=-5, max_value=5),
    gamma=st.floats(min_value=-1, max_value=1),
    dt=st.floats(min_value=0.05, max_value=0.5),
)
def test_velocity_from_poses_round_trip(x_prev, v, w, gamma, dt):
    x_t = pose_after(x_prev, v, w, gamma, dt)
    v_hat, w_hat, g_hat = velocity_from_poses(x_prev, x_t, dt)
    assert v_hat == pytest.approx(v, rel=1e-7, abs=1e-7)
    assert w_hat == pytest.approx(w, rel=1e-7, abs=1e-6)
    assert g_hat == pytest.approx(gamma, rel=1e-7, abs=1e-6)


def test_motion_model_velocity_is_the_product_of_prob(rng):
    x_t = arc_step(X_PREV, V, W, DT) + rng.normal(0, 0.05, (100, 3))
    v_hat, w_hat, g_hat = velocity_from_poses(X_PREV, x_t, DT)
    var = velocity_variances()
    for dist, prob in [("normal", prob_normal), ("triangular", prob_triangular)]:
        want = prob(V - v_hat, var[0]) * prob(W - w_hat, var[1]) * prob(g_hat, var[2])
        got = motion_model_velocity(x_t, (V, W), X_PREV, DT, A6, dist=dist)
        np.testing.assert_allclose(got, want, rtol=1e-11)


def test_velocity_density_peaks_at_the_noise_free_pose(rng):
    best = motion_model_velocity(pose_after(X_PREV, V, W, 0, DT), (V, W), X_PREV, DT, A6)
    want = np.prod([1 / math.sqrt(2 * math.pi * v) for v in velocity_variances()])
    assert best == pytest.approx(want, rel=1e-9)
    dv, dw, dg = rng.normal(0, 0.05, (3, 500))
    nearby = pose_after(X_PREV, V + dv, W + dw, dg, DT)
    assert np.all(motion_model_velocity(nearby, (V, W), X_PREV, DT, A6) < best)


def test_velocity_control_as_pair_or_array(rng):
    x_t = rng.uniform(0, 2, (7, 3))
    u_arr = np.column_stack([np.full(7, V), np.linspace(-1, 1, 7)])
    a = motion_model_velocity(x_t, u_arr, X_PREV, DT, A6)
    b = motion_model_velocity(x_t, (V, np.linspace(-1, 1, 7)), X_PREV, DT, A6)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (7,)


@pytest.mark.parametrize("dist", ["normal", "triangular"])
def test_velocity_sampler_draws_the_stated_velocities(dist):
    s = sample_motion_model_velocity((V, W), X_PREV, DT, A6, size=N, rng=9, dist=dist)
    got = velocity_from_poses(X_PREV, s, DT)
    for k, (mean, var) in enumerate(zip((V, W, 0.0), velocity_variances(), strict=True)):
        e = got[k] - mean
        if dist == "normal":
            assert stats.kstest(e / math.sqrt(var), stats.norm.cdf).pvalue > ALPHA
        else:
            half = math.sqrt(6 * var)
            assert np.all(np.abs(e) <= half * (1 + 1e-9))
            tri = stats.triang(0.5, loc=-1, scale=2)
            assert stats.kstest(e / half, tri.cdf).pvalue > ALPHA


def test_velocity_sampler_noise_free_is_the_arc_and_shapes():
    s = sample_motion_model_velocity((V, W), X_PREV, DT, np.zeros(6), size=4, rng=1)
    np.testing.assert_allclose(s, np.broadcast_to(arc_step(X_PREV, V, W, DT), (4, 3)), atol=1e-15)
    assert sample_motion_model_velocity((V, W), X_PREV, DT, A6, rng=1).shape == (3,)
    parts = np.zeros((6, 3))
    assert sample_motion_model_velocity((V, W), parts, DT, A6, rng=1).shape == (6, 3)
    assert sample_motion_model_velocity((V, W), parts, DT, A6, size=(2, 6), rng=1).shape == (
        2,
        6,
        3,
    )


def test_velocity_zero_control_gives_dirac_limits():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert motion_model_velocity(X_PREV, (0.0, 0.0), X_PREV, DT, A6) == math.inf
        assert motion_model_velocity(X_PREV + [0.1, 0, 0], (0.0, 0.0), X_PREV, DT, A6) == 0.0


# --------------------------------------------------------------------------- validation
BAD_CALLS = [
    (lambda: motion_model_odometry([0, 0], U, X_PREV, A4), r"x_t must have shape \(\.\.\., 3\)"),
    (lambda: motion_model_odometry(X_PREV, U, [0, 0, 0, 0], A4), "x_prev must have shape"),
    (
        lambda: motion_model_odometry(X_PREV, np.zeros((3, 3)), X_PREV, A4),
        r"u must have shape \(\.\.\., 2, 3\)",
    ),
    (
        lambda: motion_model_odometry(X_PREV, ([0, 0], [0, 0, 0]), X_PREV, A4),
        r"u\[0\] must have shape",
    ),
    (lambda: motion_model_odometry(X_PREV, U, X_PREV, A4[:3]), "alpha must hold 4 values"),
    (lambda: motion_model_odometry(X_PREV, U, X_PREV, [0.1, -0.1, 0, 0]), "alpha must be >= 0"),
    (
        lambda: motion_model_odometry(X_PREV, U, X_PREV, A4, dist="uniform"),
        "dist must be 'normal' or 'triangular'",
    ),
    (
        lambda: motion_model_odometry(np.zeros((3, 3)), U, np.zeros((2, 3)), A4),
        "x_t and u and x_prev must have leading dimensions that broadcast",
    ),
    (lambda: motion_model_odometry([np.nan, 0, 0], U, X_PREV, A4), "x_t must be finite"),
    (lambda: sample_motion_model_odometry(U, X_PREV, A4, size=-1), "size must not be negative"),
    (
        lambda: sample_motion_model_odometry(U, np.zeros((5, 3)), A4, size=4),
        "u and x_prev must broadcast to size",
    ),
    (lambda: sample_motion_model_odometry(U, X_PREV, A4, rng="seed"), "rng must be"),
    (lambda: sample_motion_model_odometry(U, X_PREV, A4, dist=None), "dist must be"),
    (lambda: sample_odometry_delta(U, [1, 2, 3, 4, 5]), "alpha must hold 4 values"),
    (
        lambda: motion_model_odometry(X_PREV, (np.zeros((2, 3)), np.zeros((5, 3))), X_PREV, A4),
        r"u\[0\] and u\[1\] must have leading dimensions that broadcast",
    ),
    (lambda: relative_motion([0, 0, 0], [1, 1]), "p1 must have shape"),
    (
        lambda: compose_motion([0, 0, 0], np.zeros(2), np.zeros(3), 0),
        "must have leading dimensions that broadcast",
    ),
    (lambda: motion_model_velocity(X_PREV, (V, W), X_PREV, 0.0, A6), "dt must be > 0"),
    (lambda: motion_model_velocity(X_PREV, (V, W), X_PREV, DT, A4), "alpha must hold 6 values"),
    (
        lambda: motion_model_velocity(X_PREV, [V, W, 0], X_PREV, DT, A6),
        r"u must have shape \(\.\.\., 2\)",
    ),
    (lambda: motion_model_velocity(X_PREV, ("fast", W), X_PREV, DT, A6), r"u\[0\] must be numeric"),
    (lambda: sample_motion_model_velocity((V, W), X_PREV, -1.0, A6), "dt must be > 0"),
    (lambda: sample_motion_model_velocity((V, W), X_PREV, DT, A6, size=(2, 3)), None),
    (
        lambda: sample_motion_model_velocity((V, W), np.zeros((3, 3)), DT, A6, size=2),
        "must broadcast to size",
    ),
    (lambda: velocity_from_poses(X_PREV, [0, 0], DT), "x_t must have shape"),
]


@pytest.mark.parametrize(("call", "message"), BAD_CALLS)
def test_bad_input_names_the_argument(call, message):
    if message is None:  # a valid call: size (2, 3) with scalar inputs is fine
        assert call().shape == (2, 3, 3)
        return
    with pytest.raises(ValueError, match=message):
        call()


@given(x_t=poses, x_prev=poses)
def test_densities_are_finite_and_non_negative(x_t, x_prev):
    p = motion_model_odometry(x_t, U, x_prev, A4)
    q = motion_model_velocity(x_t, (V, W), x_prev, DT, A6)
    assert 0 <= p < math.inf and 0 <= q < math.inf


# ------------------------------------------------------------------ step size (issue 14)
@pytest.mark.parametrize(("n_steps", "sigma"), [(1, 0.20), (10, 0.2 / math.sqrt(10)), (100, 0.02)])
def test_squared_noise_form_depends_on_the_step_size(n_steps, sigma):
    # 2 m straight, alpha3 = 0.01: sigma = sqrt(alpha3) * 2 m / sqrt(n) for n equal steps
    # (the squared form); 20 000 particles give sigma within about 1 % (3 % stated)
    gen = np.random.default_rng(14)
    alpha = np.array([0.0, 0.0, 0.01, 0.0])
    particles = np.zeros((20_000, 3))
    step = 2.0 / n_steps
    for k in range(n_steps):
        u = (np.array([k * step, 0.0, 0.0]), np.array([(k + 1) * step, 0.0, 0.0]))
        particles = sample_motion_model_odometry(u, particles, alpha, rng=gen)
    assert particles[:, 0].std() == pytest.approx(sigma, rel=0.03)
    assert particles[:, 0].mean() == pytest.approx(2.0, abs=3 * sigma / math.sqrt(20_000))
