"""Tests of robotsense.localization: weights, resampling, MCL, augmented MCL, pose estimates
and the EKF (Thrun, Burgard, Fox 2005, Tables 4.3, 4.4, 7.2, 8.2, 8.3 as ALGORITHMS.md,
"Localisation", fixes them).

Deterministic: fixed seeds and a derandomized hypothesis profile. Every statistical test
states its false-failure probability, the probability that a *correct* implementation
fails it for a random seed (with the fixed seeds here the outcome is always the same):
chi-square and binomial tests are at alpha = 1e-3 (with a Bonferroni split where
several are combined); the filter tests count successes over independent trials against
a binomial bound computed from a per-trial success rate measured beforehand.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from robotsense import localization as loc
from robotsense.grid import OccupancyGrid, ray_cast
from robotsense.motion import compose_motion
from robotsense.odometry import arc_step, wrap_angle
from robotsense.sensor_models import BeamParams, LikelihoodFieldParams

ALPHA = 1e-3

weight_lists = st.lists(st.floats(min_value=0.0, max_value=1.0), min_size=1, max_size=40).filter(
    lambda v: sum(v) > 1e-3
)


def normalised(v):
    w = np.asarray(v, dtype=float)
    return w / w.sum()


# --------------------------------------------------------------------------- a small world
def room():
    """A 10 m x 8 m room of 5 cm cells with walls and three boxes (no symmetry)."""
    occ = np.zeros((160, 200), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[40:60, 30:50] = True  # box at (1.5-2.5, 2-3) m
    occ[100:140, 120:130] = True  # a wall piece at (6-6.5, 5-7) m
    occ[20:30, 150:190] = True  # a shelf at (7.5-9.5, 1-1.5) m
    return OccupancyGrid(occ, 0.05, (0.0, 0.0))


ROOM = room()
ANGLES = np.deg2rad(np.arange(-90.0, 90.0, 5.0))  # 36 beams
Z_MAX = 12.0
LF = LikelihoodFieldParams(Z_MAX, sigma_hit=0.1, w_hit=0.9, w_rand=0.1)
A4 = (0.02, 0.002, 0.01, 0.001)
PARAMS = loc.MCLParams(alpha=A4, sensor=LF)


def scan_at(pose, rng, sd=0.02):
    z = ray_cast(ROOM, np.asarray(pose, dtype=float)[None], ANGLES, Z_MAX)[0]
    return np.clip(z + rng.normal(0.0, sd, z.shape), 0.0, Z_MAX)


def square_path(start, n):
    """A path of n steps of 0.25 m that turns left by 90 deg every 8 steps."""
    path = [np.asarray(start, dtype=float)]
    for k in range(n):
        turn = math.pi / 2 if k % 8 == 7 else 0.0
        path.append(compose_motion(path[-1], 0.0, 0.25, turn))
    return np.array(path)


def odometry_steps(path):
    """Each step as the odometry pair (x̄_{t-1}, x̄_t) = (0, relative pose)."""
    origin = np.zeros(3)
    out = []
    for p0, p1 in zip(path[:-1], path[1:], strict=True):
        c, s = math.cos(p0[2]), math.sin(p0[2])
        dx, dy = p1[0] - p0[0], p1[1] - p0[1]
        out.append(
            (origin, np.array([c * dx + s * dy, -s * dx + c * dy, wrap_angle(p1[2] - p0[2])]))
        )
    return out


# --------------------------------------------------------------------------- normalisation
def test_normalize_log_weights_equals_exp_over_sum():
    lw = np.log(np.array([0.1, 0.2, 0.3, 0.4]))
    np.testing.assert_allclose(loc.normalize_log_weights(lw), [0.1, 0.2, 0.3, 0.4], rtol=1e-12)


def test_normalize_log_weights_does_not_underflow_for_huge_negative_logs():
    lw = np.array([-1e5, -1e5 + math.log(3.0), -2e5])  # exp() of each is 0 in doubles
    w = loc.normalize_log_weights(lw)
    np.testing.assert_allclose(w, [0.25, 0.75, 0.0], atol=1e-15)
    assert np.isfinite(w).all()


def test_normalize_log_weights_works_along_the_last_axis_and_keeps_zero_weights():
    lw = np.array([[0.0, 0.0, -np.inf], [math.log(2.0), 0.0, 0.0]])
    np.testing.assert_allclose(
        loc.normalize_log_weights(lw), [[0.5, 0.5, 0.0], [0.5, 0.25, 0.25]], rtol=1e-12
    )


@given(st.lists(st.floats(min_value=-700, max_value=700), min_size=1, max_size=30),
       st.floats(min_value=-1e4, max_value=1e4))  # fmt: skip
def test_normalize_log_weights_sums_to_one_and_ignores_a_common_shift(lw, shift):
    lw = np.array(lw)
    w = loc.normalize_log_weights(lw)
    assert abs(w.sum() - 1.0) < 1e-12 and (w >= 0).all()
    np.testing.assert_allclose(loc.normalize_log_weights(lw + shift), w, rtol=1e-6, atol=1e-300)


@pytest.mark.parametrize(
    ("log_w", "message"),
    [
        ([-np.inf, -np.inf], "at least one finite"),
        ([0.0, np.inf], r"\+inf"),
        ([0.0, np.nan], "NaN"),
        (1.0, r"shape \(\.\.\., M\)"),
        ([], r"shape \(\.\.\., M\)"),
        ([[0.0, 1.0], [-np.inf, -np.inf]], "at least one finite"),
        (["a"], "numeric"),
    ],
)
def test_normalize_log_weights_rejects_bad_input(log_w, message):
    with pytest.raises(ValueError, match=message) as info:
        loc.normalize_log_weights(log_w)
    assert "log_w" in str(info.value)


# --------------------------------------------------------------------------- ESS
def test_effective_sample_size_is_m_for_equal_and_one_for_a_single_weight():
    assert loc.effective_sample_size(np.full(8, 0.125)) == pytest.approx(8.0)
    assert loc.effective_sample_size([0.0, 1.0, 0.0]) == pytest.approx(1.0)
    assert loc.effective_sample_size([0.5, 0.25, 0.25]) == pytest.approx(1.0 / 0.375)


def test_effective_sample_size_broadcasts_over_rows():
    out = loc.effective_sample_size([[0.5, 0.5], [1.0, 0.0]])
    np.testing.assert_allclose(out, [2.0, 1.0])


@given(weight_lists)
def test_effective_sample_size_lies_between_one_and_m(v):
    w = normalised(v)
    ess = loc.effective_sample_size(w)
    assert 1.0 - 1e-9 <= ess <= w.size + 1e-9


@pytest.mark.parametrize(
    ("w", "message"),
    [([0.5, 0.6], "sum to 1"), ([1.2, -0.2], ">= 0"), ([0.5, np.nan], "finite"), ([], "shape")],
)
def test_effective_sample_size_rejects_unnormalised_weights(w, message):
    with pytest.raises(ValueError, match=message):
        loc.effective_sample_size(w)


# --------------------------------------------------------------------------- resampling
def test_low_variance_resample_is_table_4_4_with_one_draw():
    w = normalised([0.1, 0.0, 0.35, 0.05, 0.2, 0.3])
    idx = loc.low_variance_resample(w, np.random.default_rng(7))
    gen = np.random.default_rng(7)
    r = gen.uniform(0.0, 1.0 / w.size)
    expected = []
    c, i = w[0], 0  # Table 4.4 line by line
    for m in range(w.size):
        u = r + m / w.size
        while u > c:
            i += 1
            c += w[i]
        expected.append(i)
    np.testing.assert_array_equal(idx, expected)
    # exactly one number was drawn: both generators are in the same state now
    after = np.random.default_rng(7)
    after.uniform(0.0, 1.0 / w.size)
    assert np.random.default_rng(7).bit_generator.state != after.bit_generator.state
    gen2 = np.random.default_rng(7)
    loc.low_variance_resample(w, gen2)
    assert gen2.bit_generator.state == after.bit_generator.state


def test_low_variance_resample_returns_every_particle_once_for_equal_weights():
    for seed in range(20):
        idx = loc.low_variance_resample(np.full(50, 0.02), seed)
        np.testing.assert_array_equal(idx, np.arange(50))


def test_low_variance_resample_clips_rounding_in_the_last_sum():
    w = np.full(10, 0.1)  # cumsum ends at 0.9999999999999999 < 1
    assert np.cumsum(w)[-1] < 1.0
    idx = loc.low_variance_resample(w, np.random.default_rng(3))
    assert idx.max() <= 9


@given(weight_lists, st.integers(min_value=0, max_value=2**32 - 1))
def test_low_variance_resample_draws_each_particle_floor_or_ceil_of_m_w_times(v, seed):
    w = normalised(v)
    idx = loc.low_variance_resample(w, seed)
    assert idx.shape == (w.size,) and (np.diff(idx) >= 0).all()
    counts = np.bincount(idx, minlength=w.size)
    mw = w.size * w
    assert (counts >= np.floor(mw - 1e-9)).all() and (counts <= np.ceil(mw + 1e-9)).all()
    assert (counts[w == 0] == 0).all()


def test_low_variance_resample_is_unbiased_binomial_test():
    """P(count_i = floor(M w_i) + 1) = frac(M w_i) exactly (so the mean count is M w_i);
    a two-sided binomial test per particle at ALPHA / 5 (Bonferroni): false-failure
    probability <= 1e-3."""
    w = normalised([0.13, 0.31, 0.07, 0.29, 0.2])
    m, reps = w.size, 4000
    gen = np.random.default_rng(11)
    counts = np.array([np.bincount(loc.low_variance_resample(w, gen), minlength=m)
                       for _ in range(reps)])  # fmt: skip
    mw = m * w
    for i in range(m):
        frac = mw[i] - math.floor(mw[i])
        above = int((counts[:, i] == math.floor(mw[i]) + 1).sum())
        assert stats.binomtest(above, reps, frac).pvalue > ALPHA / m


def test_a_wrong_resampler_with_side_right_or_no_clip_would_differ():
    """The tests above catch the off-by-one of a cumsum shifted by one particle."""
    w = normalised([0.1, 0.0, 0.35, 0.05, 0.2, 0.3])
    gen = np.random.default_rng(7)
    r = gen.uniform(0.0, 1.0 / w.size)
    u = r + np.arange(w.size) / w.size
    shifted = np.searchsorted(np.concatenate([[0.0], np.cumsum(w)[:-1]]), u, side="left")
    assert not np.array_equal(shifted, loc.low_variance_resample(w, np.random.default_rng(7)))


def test_multinomial_resample_counts_follow_the_weights_chi_square():
    """Chi-square goodness of fit of 20 000 draws at ALPHA: false-failure probability 1e-3."""
    w = normalised([0.05, 0.4, 0.15, 0.1, 0.3])
    idx = loc.multinomial_resample(w, size=20000, rng=np.random.default_rng(5))
    counts = np.bincount(idx, minlength=w.size)
    assert stats.chisquare(counts, 20000 * w).pvalue > ALPHA


def test_multinomial_resample_is_rng_choice_and_defaults_to_m_draws():
    w = normalised([0.2, 0.5, 0.3])
    idx = loc.multinomial_resample(w, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(idx, np.random.default_rng(9).choice(3, size=3, p=w))


def test_multinomial_resample_varies_more_than_low_variance():
    """Variance of the count of one particle of weight 0.3 in M = 10 draws: binomial
    2.1 against 0.21 for systematic resampling; with 2000 repetitions each estimate is
    within 15 % of its value with probability > 1 - 1e-6."""
    w = np.full(10, 0.7 / 9)
    w[4] = 0.3
    gen = np.random.default_rng(1)
    c_lv = [np.sum(loc.low_variance_resample(w, gen) == 4) for _ in range(2000)]
    c_mn = [np.sum(loc.multinomial_resample(w, rng=gen) == 4) for _ in range(2000)]
    assert np.var(c_lv) < 0.3 < 1.5 < np.var(c_mn)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: loc.low_variance_resample([0.5, 0.4]), "sum to 1"),
        (lambda: loc.low_variance_resample([[0.5, 0.5]]), r"shape \(M,\)"),
        (lambda: loc.low_variance_resample([0.5, 0.5], rng="x"), "rng"),
        (lambda: loc.multinomial_resample([0.5, 0.5], size=-1), "size"),
        (lambda: loc.multinomial_resample([0.5, 0.5], size=2.5), "size"),
        (lambda: loc.multinomial_resample([1.5, -0.5]), ">= 0"),
    ],
)
def test_resamplers_reject_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --------------------------------------------------------------------------- pose estimates
def test_weighted_mean_pose_averages_headings_on_the_circle():
    poses = np.array([[0.0, 0.0, 3.1], [2.0, 4.0, -3.1]])
    mean = loc.weighted_mean_pose(poses)
    np.testing.assert_allclose(mean[:2], [1.0, 2.0])
    assert abs(wrap_angle(mean[2] - math.pi)) < 1e-12  # not the linear mean 0
    assert -math.pi <= mean[2] < math.pi


def test_weighted_mean_pose_uses_the_weights():
    poses = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, math.pi / 2]])
    mean = loc.weighted_mean_pose(poses, [0.75, 0.25])
    np.testing.assert_allclose(mean, [1.0, 0.0, math.atan2(0.25, 0.75)])


@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-0.5, 0.5)),
                min_size=1, max_size=20), st.floats(-math.pi, math.pi))  # fmt: skip
def test_mean_and_covariance_turn_with_the_headings(rows, turn):
    poses = np.array(rows)
    turned = poses.copy()
    turned[:, 2] = wrap_angle(turned[:, 2] + turn)
    m0, m1 = loc.weighted_mean_pose(poses), loc.weighted_mean_pose(turned)
    assert abs(wrap_angle(m1[2] - m0[2] - turn)) < 1e-9
    np.testing.assert_allclose(loc.pose_covariance(turned), loc.pose_covariance(poses), atol=1e-9)


def test_pose_covariance_equals_numpy_cov_and_wraps_headings(rng):
    poses = rng.normal([1.0, 2.0, 0.2], [0.3, 0.1, 0.05], (500, 3))
    w = normalised(rng.random(500))
    np.testing.assert_allclose(
        loc.pose_covariance(poses, w), np.cov(poses.T, aweights=w, bias=True), atol=1e-12
    )
    across = poses.copy()
    across[:, 2] = wrap_angle(across[:, 2] + math.pi - 0.2)  # around ±π
    cov = loc.pose_covariance(across, w)
    assert cov[2, 2] == pytest.approx(np.cov(poses.T, aweights=w, bias=True)[2, 2], rel=1e-5)


def test_best_cluster_picks_the_heavier_of_two_groups(rng):
    a = rng.normal([2.0, 2.0, 0.5], [0.1, 0.1, 0.05], (300, 3))
    b = rng.normal([8.0, 5.0, -2.0], [0.1, 0.1, 0.05], (200, 3))
    poses = np.vstack([a, b])
    w = np.concatenate([np.full(300, 0.3 / 300), np.full(200, 0.7 / 200)])
    c = loc.best_cluster(poses, w, cell=0.5)
    assert c.n_clusters == 2
    assert c.weight == pytest.approx(0.7)
    assert c.members[300:].all() and not c.members[:300].any()
    np.testing.assert_allclose(c.mean, loc.weighted_mean_pose(b), atol=1e-12)
    whole = loc.weighted_mean_pose(poses, w)
    assert np.hypot(*(whole[:2] - [8.0, 5.0])) > 1.0  # the mean of all lies between them


def test_pose_estimates_reject_bad_input():
    with pytest.raises(ValueError, match="poses"):
        loc.weighted_mean_pose(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="one weight per pose"):
        loc.weighted_mean_pose(np.zeros((3, 3)), [0.5, 0.5])
    with pytest.raises(ValueError, match="cell"):
        loc.best_cluster(np.zeros((3, 3)), cell=0.0)
    with pytest.raises(ValueError, match="mean"):
        loc.pose_covariance(np.zeros((3, 3)), mean=[0.0, 0.0])


# --------------------------------------------------------------------------- free space
def test_sample_free_poses_lies_in_free_cells_and_is_uniform_chi_square():
    """Counts per free cell of a small mask, chi-square at ALPHA, and headings by a KS
    test at ALPHA: false-failure probability <= 2e-3."""
    free = np.zeros(ROOM.shape, dtype=bool)
    free[70:74, 100:105] = True  # 20 cells
    poses = loc.sample_free_poses(ROOM, 20000, free=free, rng=np.random.default_rng(2))
    cells = ROOM.world_to_cell(poses[:, :2])
    assert free[cells[:, 0], cells[:, 1]].all()
    flat = np.ravel_multi_index(cells.T, ROOM.shape)
    counts = np.unique(flat, return_counts=True)[1]
    assert counts.size == 20 and stats.chisquare(counts).pvalue > ALPHA
    assert stats.kstest(poses[:, 2], stats.uniform(-math.pi, 2 * math.pi).cdf).pvalue > ALPHA
    assert (poses[:, 2] >= -math.pi).all() and (poses[:, 2] < math.pi).all()


def test_sample_free_poses_avoids_occupied_cells_by_default():
    poses = loc.sample_free_poses(ROOM, 5000, rng=3)
    cells = ROOM.world_to_cell(poses[:, :2])
    assert not ROOM.occupied[cells[:, 0], cells[:, 1]].any()


def test_sample_free_poses_rejects_bad_masks():
    with pytest.raises(ValueError, match="free"):
        loc.sample_free_poses(ROOM, 5, free=np.ones((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="free"):
        loc.sample_free_poses(ROOM, 5, free=np.zeros(ROOM.shape, dtype=bool))
    with pytest.raises(ValueError, match="size"):
        loc.sample_free_poses(ROOM, -1)


# --------------------------------------------------------------------------- MCL
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"alpha": (0.1, 0.1, 0.1)}, "alpha"),
        ({"alpha": (0.1, -0.1, 0.1, 0.1)}, "alpha"),
        ({"sensor": "lf"}, "sensor"),
        ({"ess_threshold": 1.5}, "ess_threshold"),
        ({"resampling": "stratified"}, "resampling"),
        ({"alpha_slow": 0.2, "alpha_fast": 0.1}, "alpha_slow"),
        ({"alpha_slow": 0.0}, "alpha_slow"),
        ({"sensor_offset": (0.0, 0.0)}, "sensor_offset"),
    ],
)
def test_mcl_params_reject_bad_values_naming_them(change, message):
    kwargs = {"alpha": A4, "sensor": LF} | change
    with pytest.raises(ValueError, match=message):
        loc.MCLParams(**kwargs)


def test_mcl_step_without_motion_noise_weighs_exactly_in_log_space():
    """alpha = 0: the prediction is the noise-free motion; the weights are then exactly
    normalize(ln w_prev + ln p(z | x)), and with ess_threshold = 0 they are carried."""
    rng = np.random.default_rng(4)
    truth = np.array([4.0, 4.0, 0.3])
    poses = truth + rng.normal(0.0, [0.3, 0.3, 0.1], (200, 3))
    w_prev = normalised(rng.random(200))
    u = (np.zeros(3), np.array([0.2, 0.0, 0.05]))
    params = loc.MCLParams(alpha=(0, 0, 0, 0), sensor=LF, ess_threshold=0.0)
    z = scan_at(compose_motion(truth, 0.0, 0.2, 0.05), rng)
    out = loc.mcl_step(poses, w_prev, u, z, ANGLES, ROOM, params, rng=5)
    moved = compose_motion(poses, 0.0, 0.2, 0.05)
    np.testing.assert_allclose(out.poses, moved, atol=1e-12)
    ll = loc.mcl_log_likelihood(moved, z, ANGLES, ROOM, params)
    np.testing.assert_allclose(out.log_likelihood, ll, rtol=1e-12)
    np.testing.assert_allclose(out.weights, loc.normalize_log_weights(np.log(w_prev) + ll),
                               rtol=1e-9, atol=1e-300)  # fmt: skip
    assert not out.resampled
    assert out.ess == pytest.approx(loc.effective_sample_size(out.weights))
    top = (np.log(w_prev) + ll).max()
    assert out.log_w_avg == pytest.approx(top + math.log(np.exp(np.log(w_prev) + ll - top).sum()))


def test_mcl_step_resamples_only_below_the_ess_threshold():
    rng = np.random.default_rng(6)
    truth = np.array([5.0, 3.5, -0.4])
    poses = truth + rng.normal(0.0, [0.5, 0.5, 0.2], (300, 3))
    u = (np.zeros(3), np.array([0.1, 0.0, 0.0]))
    z = scan_at(compose_motion(truth, 0.0, 0.1, 0.0), rng)
    never = loc.MCLParams(alpha=A4, sensor=LF, ess_threshold=0.0)
    always = loc.MCLParams(alpha=A4, sensor=LF, ess_threshold=1.0)
    a = loc.mcl_step(poses, None, u, z, ANGLES, ROOM, never, rng=1)
    b = loc.mcl_step(poses, None, u, z, ANGLES, ROOM, always, rng=1)
    assert not a.resampled and b.resampled
    np.testing.assert_allclose(b.weights, 1.0 / 300)
    # the weights were uneven: ESS far below M, and the threshold in between decides
    assert a.ess < 0.2 * 300
    mid = loc.MCLParams(alpha=A4, sensor=LF, ess_threshold=a.ess / 300 + 1e-6)
    assert loc.mcl_step(poses, None, u, z, ANGLES, ROOM, mid, rng=1).resampled
    low = loc.MCLParams(alpha=A4, sensor=LF, ess_threshold=a.ess / 300 - 1e-6)
    assert not loc.mcl_step(poses, None, u, z, ANGLES, ROOM, low, rng=1).resampled
    # resampled particles are copies of predicted ones
    pred = loc.mcl_step(poses, None, u, z, ANGLES, ROOM, never, rng=1).poses
    assert all((np.abs(pred - p).sum(axis=1) < 1e-12).any() for p in b.poses[:20])


def test_mcl_step_with_the_beam_model_prefers_the_true_pose():
    rng = np.random.default_rng(8)
    truth = np.array([3.0, 5.0, 0.8])
    poses = np.vstack([truth, truth + [0.5, 0.0, 0.0], truth + [0.0, 0.0, 0.3]])
    beam = BeamParams(Z_MAX, 0.05, 0.5, 0.8, 0.05, 0.05, 0.1)
    params = loc.MCLParams(alpha=(0, 0, 0, 0), sensor=beam, ess_threshold=0.0)
    z = scan_at(truth, rng)
    out = loc.mcl_step(poses, None, (np.zeros(3), np.zeros(3)), z, ANGLES, ROOM, params, 0)
    assert np.argmax(out.weights) == 0 and out.weights[0] > 0.99


def tracking_trial(seed, n_particles=300, params=PARAMS, steps=32):
    rng = np.random.default_rng(seed)
    start = np.array([3.0, 1.0, 0.0]) + rng.normal(0.0, [0.1, 0.1, 0.03])
    path = square_path(start, steps)
    odo = odometry_steps(path)
    # odometry with a 5 % scale error and noise: the filter must correct it
    odo = [(o0, o1 * [1.05, 1.05, 1.0] + rng.normal(0.0, [0.01, 0.01, 0.01])) for o0, o1 in odo]
    particles = path[0] + rng.normal(0.0, [0.1, 0.1, 0.05], (n_particles, 3))
    weights = None
    for k, u in enumerate(odo):
        out = loc.mcl_step(particles, weights, u, scan_at(path[k + 1], rng), ANGLES, ROOM, params,
                           rng)  # fmt: skip
        particles, weights = out.poses, out.weights
    est = loc.weighted_mean_pose(particles, weights)
    return math.hypot(*(est[:2] - path[-1, :2])), abs(wrap_angle(est[2] - path[-1, 2]))


def test_mcl_tracks_a_robot_on_a_small_synthetic_map():
    """10 seeded trials of 32 steps (8 m, four turns). Per trial, ending within 0.15 m
    and 0.1 rad succeeded in 100 of 100 seeds tried (so p >= 0.97 at 95 % confidence);
    requiring 9 of 10 gives a false-failure probability <= P(Bin(10, 0.03) >= 2) = 0.035
    at that bound, and about 1e-3 at p = 0.995."""
    ok = sum(e < 0.15 and r < 0.1 for e, r in (tracking_trial(s) for s in range(10)))
    assert ok >= 9


def test_mcl_without_resampling_degenerates():
    """The same trials with ess_threshold = 0: the weights collapse onto few particles
    that the motion noise has carried away (effective sample size near 1)."""
    never = loc.MCLParams(alpha=A4, sensor=LF, ess_threshold=0.0)
    rng = np.random.default_rng(3)
    path = square_path([3.0, 1.0, 0.0], 16)
    particles = path[0] + rng.normal(0.0, [0.1, 0.1, 0.05], (300, 3))
    weights = None
    for k, u in enumerate(odometry_steps(path)):
        out = loc.mcl_step(particles, weights, u, scan_at(path[k + 1], rng), ANGLES, ROOM, never,
                           rng)  # fmt: skip
        particles, weights = out.poses, out.weights
    assert loc.effective_sample_size(weights) < 3.0


def test_global_localisation_converges_from_particles_over_the_free_space():
    """20 000 particles uniform over the room, sigma_hit 0.3 m (a flatter likelihood keeps
    the early particle set from collapsing onto a wrong place); after 24 steps the best
    cluster lies within 0.2 m of the truth in at least 3 of 5 seeded trials. Per trial
    this succeeded for 18 of 20 seeds tried (p about 0.9): the false-failure probability
    is then P(Bin(5, 0.9) <= 2) = 0.009 (0.14 at p = 0.72, the 95 % lower bound of p)."""
    params = loc.MCLParams(alpha=A4, sensor=LikelihoodFieldParams(Z_MAX, 0.3, 0.9, 0.1))
    ok = 0
    for seed in range(5):
        rng = np.random.default_rng(100 + seed)
        path = square_path([3.0, 1.0, 0.0], 24)
        particles = loc.sample_free_poses(ROOM, 20000, rng=rng)
        weights = None
        for k, u in enumerate(odometry_steps(path)):
            out = loc.mcl_step(particles, weights, u, scan_at(path[k + 1], rng), ANGLES, ROOM,
                               params, rng)  # fmt: skip
            particles, weights = out.poses, out.weights
        c = loc.best_cluster(particles, weights, cell=0.25)
        ok += math.hypot(*(c.mean[:2] - path[-1, :2])) < 0.2
    assert ok >= 3


# --------------------------------------------------------------------------- augmented MCL
def test_augmented_mcl_updates_the_averages_in_log_space():
    rng = np.random.default_rng(12)
    truth = np.array([4.0, 3.0, 0.0])
    poses = truth + rng.normal(0.0, 0.1, (100, 3))
    z = scan_at(truth, rng)
    u = (np.zeros(3), np.zeros(3))
    params = loc.MCLParams(alpha=A4, sensor=LF, alpha_slow=0.05, alpha_fast=0.5)
    out = loc.augmented_mcl_step(poses, None, -np.inf, -np.inf, u, z, ANGLES, ROOM, params, rng=0)
    # first step from 0: w_slow = a_slow w_avg < w_fast = a_fast w_avg, no random particles
    assert out.log_w_slow == pytest.approx(math.log(0.05) + out.log_w_avg)
    assert out.log_w_fast == pytest.approx(math.log(0.5) + out.log_w_avg)
    assert out.p_random == 0.0 and out.n_random == 0
    slow, fast = math.log(2.0) + out.log_w_avg, math.log(3.0) + out.log_w_avg
    out2 = loc.augmented_mcl_step(poses, None, slow, fast, u, z, ANGLES, ROOM, params, rng=0)
    w_avg = math.exp(out2.log_w_avg - out.log_w_avg)  # relative to the first w_avg
    ws = 2.0 + 0.05 * (w_avg - 2.0)
    wf = 3.0 + 0.5 * (w_avg - 3.0)
    assert math.exp(out2.log_w_slow - out.log_w_avg) == pytest.approx(ws, rel=1e-9)
    assert math.exp(out2.log_w_fast - out.log_w_avg) == pytest.approx(wf, rel=1e-9)
    assert out2.p_random == pytest.approx(max(0.0, 1.0 - wf / ws), abs=1e-12)


def test_augmented_mcl_injects_random_particles_when_the_likelihood_drops():
    """Averages that say "the scans used to fit far better": 1 - w_fast / w_slow = 0.9,
    so about 90 % of the particles are random; binomial test at ALPHA (false-failure
    probability 1e-3), and all random ones lie in the free mask."""
    rng = np.random.default_rng(13)
    truth = np.array([4.0, 3.0, 0.0])
    poses = truth + rng.normal(0.0, 0.05, (2000, 3))
    z = scan_at(truth, rng)
    u = (np.zeros(3), np.zeros(3))
    params = loc.MCLParams(alpha=(0, 0, 0, 0), sensor=LF, alpha_slow=1e-9, alpha_fast=2e-9)
    first = loc.mcl_step(poses, None, u, z, ANGLES, ROOM, params, rng=0)
    free = np.zeros(ROOM.shape, dtype=bool)
    free[120:140, 20:40] = True  # a 1 m square far from the particles
    slow, fast = first.log_w_avg + 50.0, first.log_w_avg + 50.0 + math.log(0.1)
    out = loc.augmented_mcl_step(poses, None, slow, fast, u, z, ANGLES, ROOM, params, free, rng=1)
    assert out.p_random == pytest.approx(0.9, abs=1e-6) and out.resampled
    assert stats.binomtest(out.n_random, 2000, out.p_random).pvalue > ALPHA
    cells = ROOM.world_to_cell(out.poses[:, :2])
    in_free = free[cells[:, 0], cells[:, 1]]
    assert in_free.sum() == out.n_random


def test_augmented_mcl_recovers_a_kidnapped_robot():
    """Track 16 steps, then the robot is carried 5 m away (the odometry says nothing).
    Augmented MCL is back within 0.3 m after 40 more steps, plain MCL stays more than
    1 m off. Over 20 seeds tried: augmented recovered in 17 (p about 0.85), plain stayed
    lost in 20 (p >= 0.86 at 95 %). Requiring each in at least 2 of 5 trials gives a
    false-failure probability of P(Bin(5, 0.85) <= 1) = 0.002 for each."""
    params = loc.MCLParams(alpha=A4, sensor=LF, alpha_slow=0.01, alpha_fast=0.3)
    ok = 0
    lost = 0
    for seed in range(5):
        rng = np.random.default_rng(200 + seed)
        before = square_path([3.0, 1.0, 0.0], 16)
        after = square_path([8.0, 2.5, math.pi / 2], 40)
        odo = odometry_steps(before) + [(np.zeros(3), np.zeros(3))] + odometry_steps(after)
        truth = np.vstack([before, after])
        for augmented in (True, False):
            gen = np.random.default_rng(rng.integers(2**32))
            particles = before[0] + gen.normal(0.0, [0.1, 0.1, 0.05], (3000, 3))
            weights, slow, fast = None, -np.inf, -np.inf
            for k, u in enumerate(odo):
                z = scan_at(truth[k + 1], gen)
                if augmented:
                    out = loc.augmented_mcl_step(particles, weights, slow, fast, u, z, ANGLES,
                                                 ROOM, params, rng=gen)  # fmt: skip
                    slow, fast = out.log_w_slow, out.log_w_fast
                else:
                    out = loc.mcl_step(particles, weights, u, z, ANGLES, ROOM, params, gen)
                particles, weights = out.poses, out.weights
            c = loc.best_cluster(particles, weights, cell=0.25)
            err = math.hypot(*(c.mean[:2] - truth[-1, :2]))
            if augmented:
                ok += err < 0.3
            else:
                lost += err > 1.0
    assert ok >= 2
    assert lost >= 2  # of 5


def test_augmented_mcl_rejects_bad_averages():
    with pytest.raises(ValueError, match="log_w_slow"):
        loc.augmented_mcl_step(np.zeros((3, 3)), None, np.inf, 0.0, (np.zeros(3), np.zeros(3)),
                               np.ones(36), ANGLES, ROOM, PARAMS)  # fmt: skip
    with pytest.raises(ValueError, match="log_w_fast"):
        loc.augmented_mcl_step(np.zeros((3, 3)), None, 0.0, np.nan, (np.zeros(3), np.zeros(3)),
                               np.ones(36), ANGLES, ROOM, PARAMS)  # fmt: skip


def test_mcl_step_rejects_bad_input():
    u = (np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="params"):
        loc.mcl_step(np.zeros((3, 3)), None, u, np.ones(36), ANGLES, ROOM, LF)
    with pytest.raises(ValueError, match="grid"):
        loc.mcl_step(np.zeros((3, 3)), None, u, np.ones(36), ANGLES, "map", PARAMS)
    with pytest.raises(ValueError, match="poses"):
        loc.mcl_step(np.zeros((3, 2)), None, u, np.ones(36), ANGLES, ROOM, PARAMS)
    with pytest.raises(ValueError, match="weights"):
        loc.mcl_step(np.zeros((3, 3)), [0.5, 0.5], u, np.ones(36), ANGLES, ROOM, PARAMS)
    with pytest.raises(ValueError, match="scan"):
        loc.mcl_step(np.zeros((3, 3)), None, u, np.ones((2, 36)), ANGLES, ROOM, PARAMS)
    with pytest.raises(ValueError, match="u"):
        loc.mcl_step(np.zeros((3, 3)), None, (np.zeros((2, 3)), np.zeros(3)), np.ones(36),
                     ANGLES, ROOM, PARAMS)  # fmt: skip


# --------------------------------------------------------------------------- EKF
def test_ekf_step_by_hand_straight_line():
    """μ = 0, Σ = 0.1 I, u = (1, 0), Δt = 1, α = 0; landmark (3, 0), z = (1.8, 0.1),
    σ_r² = 0.1, σ_φ² = 0.05. By hand: μ̄ = (1, 0, 0), Σ̄ = [[.1,0,0],[0,.2,.1],[0,.1,.1]],
    ẑ = (2, 0), H = [[-1,0,0],[0,-.5,-1]], S = diag(.2, .3), K = [[-.5,0],[0,-2/3],[0,-.5]],
    μ = (1.1, -1/15, -0.05), Σ = diag(0.05, 1/15, 0.025)."""
    mu, sigma = loc.ekf_localization_known_correspondences(
        [0.0, 0.0, 0.0], 0.1 * np.eye(3), [1.0, 0.0], [[1.8, 0.1]], [0], [[3.0, 0.0]],
        1.0, [0, 0, 0, 0], 0.1, 0.05)  # fmt: skip
    np.testing.assert_allclose(mu, [1.1, -1.0 / 15.0, -0.05], atol=1e-12)
    np.testing.assert_allclose(sigma, np.diag([0.05, 1.0 / 15.0, 0.025]), atol=1e-12)


def table_7_2_prediction(mu, v, w, dt):
    th = mu[2]
    r = v / w
    mean = mu + np.array([-r * math.sin(th) + r * math.sin(th + w * dt),
                          r * math.cos(th) - r * math.cos(th + w * dt), w * dt])  # fmt: skip
    return mean


def test_ekf_prediction_matches_table_7_2_and_numerical_jacobians():
    mu = np.array([1.0, 2.0, 0.4])
    sigma = np.diag([0.04, 0.09, 0.01])
    v, w, dt = 1.5, 0.7, 0.5
    alpha = np.array([0.1, 0.02, 0.05, 0.2])
    m, s = loc.ekf_localization_known_correspondences(
        mu, sigma, [v, w], np.zeros((0, 2)), [], [[0.0, 0.0]], dt, alpha, 1.0, 1.0
    )
    expect = table_7_2_prediction(mu, v, w, dt)
    np.testing.assert_allclose(m, expect, atol=1e-12)
    h = 1e-6

    def f(x, vv, ww):
        return table_7_2_prediction(x, vv, ww, dt)

    G = np.column_stack([(f(mu + h * e, v, w) - f(mu - h * e, v, w)) / (2 * h) for e in np.eye(3)])
    V = np.column_stack([(f(mu, v + h, w) - f(mu, v - h, w)) / (2 * h),
                         (f(mu, v, w + h) - f(mu, v, w - h)) / (2 * h)])  # fmt: skip
    M = np.diag([alpha[0] * v**2 + alpha[1] * w**2, alpha[2] * v**2 + alpha[3] * w**2])
    np.testing.assert_allclose(s, G @ sigma @ G.T + V @ M @ V.T, atol=1e-8)


def test_ekf_straight_line_limit_is_continuous():
    args = (np.diag([0.04, 0.09, 0.01]), None, np.zeros((0, 2)), [], [[0.0, 0.0]], 0.5,
            [0.1, 0.02, 0.05, 0.2], 1.0, 1.0)  # fmt: skip
    mu = [1.0, 2.0, 0.4]
    m0, s0 = loc.ekf_localization_known_correspondences(mu, args[0], [1.5, 0.0], *args[2:])
    m1, s1 = loc.ekf_localization_known_correspondences(mu, args[0], [1.5, 1e-7], *args[2:])
    np.testing.assert_allclose(m0, m1, atol=1e-6)
    np.testing.assert_allclose(s0, s1, atol=1e-6)
    np.testing.assert_allclose(m0[:2], arc_step(mu, 1.5, 0.0, 0.5)[:2], atol=1e-12)


def table_7_2_covariance(mu, sigma, v, w, dt, a):
    """Lines 3-7 of Table 7.2, literally."""
    th, r = mu[2], v / w
    t1 = th + w * dt
    G = np.array([[1, 0, -r * math.cos(th) + r * math.cos(t1)],
                  [0, 1, -r * math.sin(th) + r * math.sin(t1)], [0, 0, 1]])  # fmt: skip
    V = np.array([
        [(-math.sin(th) + math.sin(t1)) / w,
         v * (math.sin(th) - math.sin(t1)) / w**2 + v * math.cos(t1) * dt / w],
        [(math.cos(th) - math.cos(t1)) / w,
         -v * (math.cos(th) - math.cos(t1)) / w**2 + v * math.sin(t1) * dt / w],
        [0, dt]])  # fmt: skip
    M = np.diag([a[0] * v**2 + a[1] * w**2, a[2] * v**2 + a[3] * w**2])
    return G @ sigma @ G.T + V @ M @ V.T


@pytest.mark.parametrize("w", [-0.5, -0.03, 0.005, 0.019, 0.0201, 0.05, 2.0])
def test_ekf_covariance_equals_table_7_2_on_both_sides_of_the_series(w):
    """Small ω·Δt use a series (no cancellation); it must agree with the table where the
    table is still accurate (|ω| >= 5e-3: cancellation error < 1e-10)."""
    mu, sigma, a = np.array([1.0, 2.0, 0.4]), np.diag([0.04, 0.09, 0.01]), [0.1, 0.02, 0.05, 0.2]
    _, s = loc.ekf_localization_known_correspondences(
        mu, sigma, [1.5, w], np.zeros((0, 2)), [], [[0.0, 0.0]], 0.5, a, 1.0, 1.0
    )
    np.testing.assert_allclose(s, table_7_2_covariance(mu, sigma, 1.5, w, 0.5, a), atol=1e-10)


def test_ekf_wraps_the_bearing_innovation():
    """A landmark straight behind: predicted bearing -π + 0.01, measured π - 0.01. The
    innovation is -0.02 rad, not 2π - 0.02: the heading moves by a little only."""
    mu = np.array([0.0, 0.0, 0.0])
    sigma = np.diag([0.01, 0.01, 0.01])
    lm = [[-2.0 * math.cos(0.01), -2.0 * math.sin(0.01)]]  # bearing -π + 0.01
    m, _ = loc.ekf_localization_known_correspondences(
        mu, sigma, [0.0, 0.0], [[2.0, math.pi - 0.01]], [0], lm, 1.0, [0, 0, 0, 0], 0.01, 0.01
    )
    assert abs(m[2]) < 0.02  # an unwrapped innovation would turn it by about 3 rad
    assert m[2] > 0  # the measured bearing is 0.02 rad smaller: the heading grows
    assert -math.pi <= m[2] < math.pi


def test_ekf_against_monte_carlo_posterior():
    """Prediction and one range-bearing update against a Monte-Carlo posterior: 250 000
    samples of the prior and the noisy controls pushed through the exact arc, weighted
    by the measurement density. With small uncertainty the linearisation is accurate:
    means within 1 cm and 2 mrad, covariances within 10 %. The standard error of each
    Monte-Carlo figure is below 1/10 of its tolerance (effective sample size > 20 000),
    so a correct EKF fails only by a 10-sigma fluctuation (probability < 1e-20)."""
    rng = np.random.default_rng(21)
    mu = np.array([0.0, 0.0, 0.2])
    sigma = np.diag([0.01, 0.01, 0.002])
    v, w, dt = 1.0, 0.3, 1.0
    alpha = np.array([0.01, 0.001, 0.001, 0.01])
    lm = np.array([[4.0, 2.0]])
    var_r, var_phi = 0.01, 0.001
    n = 250_000
    x0 = rng.multivariate_normal(mu, sigma, n)
    vs = v + rng.normal(0.0, math.sqrt(alpha[0] * v**2 + alpha[1] * w**2), n)
    ws = w + rng.normal(0.0, math.sqrt(alpha[2] * v**2 + alpha[3] * w**2), n)
    x1 = arc_step(x0, vs, ws, dt)
    # prediction only
    m_p, s_p = loc.ekf_localization_known_correspondences(
        mu, sigma, [v, w], np.zeros((0, 2)), [], lm, dt, alpha, var_r, var_phi
    )
    assert (np.abs(x1.mean(axis=0) - m_p) < [0.01, 0.01, 0.002]).all()
    np.testing.assert_allclose(np.cov(x1.T), s_p, rtol=0.1, atol=2e-4)
    # update with a measurement taken from a pose near the predicted one
    true = m_p + np.array([0.05, -0.05, 0.02])
    d = lm[0] - true[:2]
    z = np.array([[math.hypot(*d), wrap_angle(math.atan2(d[1], d[0]) - true[2])]])
    m_u, s_u = loc.ekf_localization_known_correspondences(
        mu, sigma, [v, w], z, [0], lm, dt, alpha, var_r, var_phi
    )
    dd = lm[0] - x1[:, :2]
    zr = np.hypot(dd[:, 0], dd[:, 1])
    zb = wrap_angle(np.arctan2(dd[:, 1], dd[:, 0]) - x1[:, 2])
    logw = -0.5 * ((z[0, 0] - zr) ** 2 / var_r + wrap_angle(z[0, 1] - zb) ** 2 / var_phi)
    wts = loc.normalize_log_weights(logw)
    assert loc.effective_sample_size(wts) > 20_000
    mc_mean = loc.weighted_mean_pose(x1, wts)
    np.testing.assert_allclose(mc_mean[:2], m_u[:2], atol=0.01)
    assert abs(wrap_angle(mc_mean[2] - m_u[2])) < 0.002
    np.testing.assert_allclose(loc.pose_covariance(x1, wts), s_u, rtol=0.1, atol=2e-4)
    # the update shrinks the uncertainty
    assert np.linalg.det(s_u) < np.linalg.det(s_p)


def test_ekf_sequential_updates_in_order_and_symmetric_result():
    mu = np.array([1.0, 1.0, 0.3])
    sigma = np.diag([0.2, 0.3, 0.05])
    lm = np.array([[5.0, 1.0], [1.0, 6.0], [-3.0, -2.0]])
    z = np.array([[4.1, -0.35], [5.0, 1.3], [4.4, -2.5]])
    args = ([0.5, 0.1], z, [0, 1, 2], lm, 1.0, [0.01, 0.01, 0.01, 0.01], 0.02, 0.01)
    m_all, s_all = loc.ekf_localization_known_correspondences(mu, sigma, *args)
    # the same as one prediction followed by three one-feature updates without motion
    m, s = loc.ekf_localization_known_correspondences(
        mu, sigma, [0.5, 0.1], np.zeros((0, 2)), [], lm, 1.0, [0.01] * 4, 0.02, 0.01
    )
    for i in range(3):
        m, s = loc.ekf_localization_known_correspondences(
            m, s, [0.0, 0.0], z[i : i + 1], [i], lm, 1.0, [0, 0, 0, 0], 0.02, 0.01
        )
    np.testing.assert_allclose(m_all, m, atol=1e-12)
    np.testing.assert_allclose(s_all, s, atol=1e-12)
    np.testing.assert_array_equal(s_all, s_all.T)
    assert (np.linalg.eigvalsh(s_all) > 0).all()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"mu": [0.0, 0.0]}, "mu"),
        ({"Sigma": np.eye(2)}, "Sigma"),
        ({"Sigma": [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "symmetric"),
        ({"u": [1.0]}, "u"),
        ({"z": [[1.0, 0.0, 0.0]]}, "z"),
        ({"c": [0, 1]}, "c"),
        ({"c": [5]}, "c"),
        ({"landmarks": [1.0, 2.0]}, "landmarks"),
        ({"dt": 0.0}, "dt"),
        ({"alpha": [0.1, 0.1, 0.1]}, "alpha"),
        ({"var_r": -1.0}, "var_r"),
        ({"var_phi": 0.0}, "var_phi"),
        ({"mu": [0.0, np.nan, 0.0]}, "mu"),
    ],
)
def test_ekf_rejects_bad_input_naming_the_argument(change, message):
    kwargs = {"mu": [0.0, 0.0, 0.0], "Sigma": np.eye(3), "u": [1.0, 0.1], "z": [[2.0, 0.1]],
              "c": [0], "landmarks": [[2.0, 0.0]], "dt": 1.0, "alpha": [0.1] * 4,
              "var_r": 0.1, "var_phi": 0.1} | change  # fmt: skip
    with pytest.raises(ValueError, match=message):
        loc.ekf_localization_known_correspondences(**kwargs)


def test_ekf_symmetry_check_has_the_stated_tolerance():
    # Sigma counts as symmetric within rtol 1e-9 (relative to the entry) plus atol 1e-12,
    # as np.allclose(Sigma, Sigma.T, rtol=1e-9, atol=1e-12) would say
    base = np.array([[2.0, 0.5, 0.1], [0.5, 1.0, 0.0], [0.1, 0.0, 0.3]])
    args = ([1.0, 0.1], [[2.0, 0.1]], [0], [[2.0, 0.0]], 1.0, [0.1] * 4, 0.1, 0.1)
    for off, accepted in ((0.5e-9 * 0.5, True), (1e-12, True), (3e-9 * 0.5, False)):
        sigma = base.copy()
        sigma[0, 1] += off
        assert np.allclose(sigma, sigma.T, rtol=1e-9, atol=1e-12) == accepted
        if accepted:
            _, s = loc.ekf_localization_known_correspondences([0.0, 0.0, 0.0], sigma, *args)
            np.testing.assert_array_equal(s, s.T)
        else:
            with pytest.raises(ValueError, match="Sigma must be symmetric"):
                loc.ekf_localization_known_correspondences([0.0, 0.0, 0.0], sigma, *args)
