"""Tests of robotsense.sensor_models: the beam model and its EM learner (Thrun et al. 2005,
Tables 6.1 and 6.2), the likelihood field and scan matching (Table 6.3), the landmark
model, trilateration and triangulation, as the book page "Notation and conventions"
(ALGORITHMS.md) fixes them.

Deterministic: every random input comes from a fixed seed. Tolerances are stated next to
each comparison; the EM tolerances are several standard errors of the estimates for the
stated number of simulated readings.
"""

import math
import warnings

import numpy as np
import pytest
from scipy import integrate, stats

from robotsense._raycast import grid_tables
from robotsense.distributions import prob_normal
from robotsense.grid import OccupancyGrid, distance_field, ray_cast
from robotsense.odometry import wrap_angle
from robotsense.sensor_models import (
    BeamParams,
    LikelihoodFieldParams,
    beam_components,
    beam_model,
    beam_range_finder_model,
    landmark_detection_model,
    landmark_detection_model_identity,
    landmark_measurement,
    learn_intrinsic_parameters,
    likelihood_field_model,
    likelihood_field_model_reference,
    log_likelihood,
    p_hit,
    p_max,
    p_rand,
    p_short,
    scan_match,
    triangulate_bearings,
    triangulate_three_bearings,
    trilaterate,
)

PARAMS = BeamParams(z_max=10.0, sigma_hit=0.2, lambda_short=0.5, w_hit=0.7, w_short=0.1,
                    w_max=0.05, w_rand=0.15)  # fmt: skip
ANGLES = np.deg2rad(np.arange(-90.0, 90.0, 2.0))


def quad(f, lo, hi, points=None):
    return integrate.quad(f, lo, hi, points=points, limit=200, epsabs=1e-12)[0]


def room(rows=80, cols=100, res=0.05):
    """Walls around a room with a pillar and a box: a map for the scan tests."""
    occ = np.zeros((rows, cols), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[30:36, 60:64] = True
    occ[55:60, 20:32] = True
    return OccupancyGrid(occ, res, (-1.0, -0.5))


def compose(a, b):
    """Pose b given in the frame of pose a, in the world frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def simulate_beams(true, n, rng, lo=2.0, hi=8.0):
    """Readings drawn from the beam model itself, expected ranges uniform on [lo, hi]."""
    z_exp = rng.uniform(lo, hi, n)
    cause = rng.choice(4, n, p=true.weights)
    z = np.empty(n)
    s, lam, zm = true.sigma_hit, true.lambda_short, true.z_max
    m = cause == 0
    z[m] = stats.truncnorm.rvs((0 - z_exp[m]) / s, (zm - z_exp[m]) / s, loc=z_exp[m], scale=s,
                               random_state=rng)  # fmt: skip
    m = cause == 1
    z[m] = -np.log1p(rng.random(m.sum()) * np.expm1(-lam * z_exp[m])) / lam  # inverse cdf
    z[cause == 2] = zm
    m = cause == 3
    z[m] = rng.uniform(0, zm, m.sum())
    return z, z_exp


# --------------------------------------------------------------------------- parameters
def test_beam_params_accepts_valid_and_exposes_weights():
    assert PARAMS.weights.sum() == pytest.approx(1.0)
    np.testing.assert_array_equal(PARAMS.weights, [0.7, 0.1, 0.05, 0.15])
    BeamParams(10.0, 0.2, 0.5, 1.0 - 3e-10, 0.0, 0.0, 0.0)  # within 1e-9 of 1


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"z_max": 0.0}, "z_max must be > 0"),
        ({"sigma_hit": -0.1}, "sigma_hit must be > 0"),
        ({"lambda_short": 0.0}, "lambda_short must be > 0"),
        ({"w_hit": -0.1, "w_rand": 0.35}, "w_hit must be >= 0"),
        ({"w_short": -0.1, "w_rand": 0.35}, "w_short must be >= 0"),
        ({"w_max": -0.05, "w_rand": 0.25}, "w_max must be >= 0"),
        ({"w_rand": -0.1, "w_hit": 0.95}, "w_rand must be >= 0"),
        ({"w_hit": 0.8}, "must sum to 1"),
        ({"w_hit": 0.7 - 1e-8}, "must sum to 1"),
        ({"z_max": np.nan}, "z_max must be finite"),
        ({"sigma_hit": [0.1, 0.2]}, "sigma_hit must be a scalar"),
        ({"w_hit": "a"}, "w_hit must be numeric"),
    ],
)
def test_beam_params_rejects_bad_values_naming_them(change, message):
    kw = dict(z_max=10.0, sigma_hit=0.2, lambda_short=0.5, w_hit=0.7, w_short=0.1, w_max=0.05,
              w_rand=0.15)  # fmt: skip
    kw.update(change)
    with pytest.raises(ValueError, match=message):
        BeamParams(**kw)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"z_max": -1.0}, "z_max must be > 0"),
        ({"sigma_hit": 0.0}, "sigma_hit must be > 0"),
        ({"w_hit": -0.1}, "w_hit must be >= 0"),
        ({"w_rand": -0.1}, "w_rand must be >= 0"),
        ({"w_hit": 0.0, "w_rand": 0.0}, r"w_hit \+ w_rand must be in \(0, 1\]"),
        ({"w_hit": 0.95, "w_rand": 0.1}, r"w_hit \+ w_rand must be in \(0, 1\]"),
    ],
)
def test_likelihood_field_params_rejects_bad_values(change, message):
    kw = dict(z_max=10.0, sigma_hit=0.2, w_hit=0.8, w_rand=0.2)
    kw.update(change)
    with pytest.raises(ValueError, match=message):
        LikelihoodFieldParams(**kw)


# --------------------------------------------------------------------------- the densities
@pytest.mark.parametrize("z_exp", [0.0, 0.05, 3.0, 9.9, 10.0])
def test_p_hit_integrates_to_one_on_0_zmax(z_exp):
    assert quad(lambda z: p_hit(z, z_exp, PARAMS), 0, 10, [z_exp]) == pytest.approx(1, abs=1e-9)
    assert p_hit(10.5, z_exp, PARAMS) == 0.0  # outside [0, z_max]


def test_p_hit_is_the_normal_away_from_the_ends():
    z = np.linspace(3.0, 5.0, 11)
    np.testing.assert_allclose(p_hit(z, 4.0, PARAMS), prob_normal(z - 4.0, 0.04), rtol=1e-12)
    # near 0 the truncation normaliser eta is 1 / (Phi(..) - Phi(-z*/sigma)) > 1
    eta = 1 / (stats.norm.cdf((10 - 0.1) / 0.2) - stats.norm.cdf(-0.1 / 0.2))
    assert p_hit(0.1, 0.1, PARAMS) == pytest.approx(eta * prob_normal(0.0, 0.04), rel=1e-12)


@pytest.mark.parametrize("z_exp", [0.05, 1.0, 3.0, 10.0])
def test_p_short_integrates_to_one_on_0_zexp(z_exp):
    assert quad(lambda z: p_short(z, z_exp, PARAMS), 0, 10, [z_exp]) == pytest.approx(1, abs=1e-9)
    assert p_short(z_exp + 1e-9, z_exp, PARAMS) == 0.0


def test_p_short_hand_value_and_empty_interval():
    lam = 0.5
    assert p_short(1.0, 2.0, PARAMS) == pytest.approx(lam * math.exp(-lam) / (1 - math.exp(-1)))
    assert np.all(p_short([0.0, 0.5], 0.0, PARAMS) == 0.0)  # z* = 0: no room in front


def test_p_rand_integrates_to_one_and_p_max_is_a_point_mass():
    assert quad(lambda z: p_rand(z, PARAMS), 0, 10) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(p_max([0.0, 5.0, 9.999, 10.0, 12.0], PARAMS), [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(p_rand([9.999, 10.0, 12.0], PARAMS), [0.1, 0.0, 0.0])


@pytest.mark.parametrize("z_exp", [0.5, 4.0, 10.0])
def test_mixture_density_plus_max_mass_is_one(z_exp):
    total = quad(lambda z: beam_model(z, z_exp, PARAMS), 0, 10, [z_exp]) + PARAMS.w_max
    assert total == pytest.approx(1.0, abs=1e-9)


def test_beam_model_is_the_weighted_sum_of_the_components(rng):
    z = rng.uniform(0, 11, (5, 7))
    z_exp = rng.uniform(0, 10, 7)
    comp = beam_components(z, z_exp, PARAMS)
    assert comp.shape == (4, 5, 7)
    np.testing.assert_allclose(comp[0], p_hit(z, z_exp, PARAMS))
    np.testing.assert_allclose(comp[1], p_short(z, z_exp, PARAMS))
    np.testing.assert_allclose(comp[2], np.broadcast_to(p_max(z, PARAMS), (5, 7)))
    np.testing.assert_allclose(beam_model(z, z_exp, PARAMS), np.tensordot(PARAMS.weights, comp, 1))
    assert type(beam_model(3.0, 3.0, PARAMS)) is float


def test_log_likelihood_sums_over_the_last_axis(rng):
    z = rng.uniform(0, 10, (3, 12))
    z_exp = rng.uniform(1, 9, (3, 12))
    expected = np.log(beam_model(z, z_exp, PARAMS)).sum(axis=-1)
    np.testing.assert_allclose(log_likelihood(z, z_exp, PARAMS), expected, rtol=1e-12)
    assert type(log_likelihood(z[0], z_exp[0], PARAMS)) is float


def test_log_likelihood_of_an_unexplained_reading_is_minus_inf_without_warning():
    only_hits = BeamParams(10.0, 0.1, 1.0, 1.0, 0.0, 0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (log of 0) would fail the test
        assert log_likelihood([5.0, 10.0], [5.0, 2.0], only_hits) == -math.inf


# ------------------------------------------------------------------ beam_range_finder_model
def test_beam_range_finder_model_casts_rays_and_sums_logs(rng):
    g = room()
    poses = np.column_stack([rng.uniform(0, 3, 6), rng.uniform(0, 2.5, 6), rng.uniform(-3, 3, 6)])
    scan = rng.uniform(0, 10, ANGLES.size)
    offset = (0.1, -0.05, 0.2)
    out = beam_range_finder_model(scan, poses, g, PARAMS, ANGLES, sensor_offset=offset)
    sensor = np.array([compose(p, offset) for p in poses])
    z_exp = ray_cast(g, sensor, ANGLES, PARAMS.z_max)
    np.testing.assert_allclose(out, log_likelihood(scan, z_exp, PARAMS), rtol=1e-12)
    # one scan per pose gives the same as one call per pose
    scans = rng.uniform(0, 10, (6, ANGLES.size))
    many = beam_range_finder_model(scans, poses, g, PARAMS, ANGLES)
    one = [beam_range_finder_model(scans[i], poses[i], g, PARAMS, ANGLES) for i in range(6)]
    np.testing.assert_allclose(many, one, rtol=1e-12)
    assert type(one[0]) is float


def test_beam_range_finder_model_prefers_the_true_pose(rng):
    g = room()
    true = np.array([1.2, 1.0, 0.4])
    scan = ray_cast(g, true, ANGLES, PARAMS.z_max) + rng.normal(0, 0.02, ANGLES.size)
    scan = np.clip(scan, 0, PARAMS.z_max)
    others = true + np.array([[0.3, 0, 0], [0, -0.3, 0], [0, 0, 0.2], [-0.2, 0.2, -0.1]])
    ll = beam_range_finder_model(scan, np.vstack([true, others]), g, PARAMS, ANGLES)
    assert np.argmax(ll) == 0


# --------------------------------------------------------------------------- EM
def test_em_recovers_known_parameters(rng):
    # lambda z* >= 4 and sigma << z*: the book's closed-form updates are (almost) exact
    true = BeamParams(10.0, 0.1, 2.0, 0.7, 0.1, 0.05, 0.15)
    z, z_exp = simulate_beams(true, 20_000, rng)
    init = BeamParams(10.0, 0.5, 1.0, 0.25, 0.25, 0.25, 0.25)
    fit, ll = learn_intrinsic_parameters(z, z_exp, init)
    assert fit.sigma_hit == pytest.approx(0.1, rel=0.05)
    assert fit.lambda_short == pytest.approx(2.0, rel=0.1)
    np.testing.assert_allclose(fit.weights, true.weights, atol=0.015)
    assert np.all(np.diff(ll) >= -1e-9 * abs(ll[-1]))  # never decreasing
    assert ll[-1] >= log_likelihood(z, z_exp, true) - 1e-6  # at least as good as the truth
    assert ll[-1] == pytest.approx(log_likelihood(z, z_exp, fit))


def test_em_log_likelihood_never_decreases_where_the_book_update_is_biased(rng):
    # lambda z* ~ 1: the truncation of p_short matters, the book's lambda is too large
    true = BeamParams(10.0, 0.15, 0.4, 0.6, 0.2, 0.05, 0.15)
    z, z_exp = simulate_beams(true, 20_000, rng)
    init = BeamParams(10.0, 0.5, 1.0, 0.25, 0.25, 0.25, 0.25)
    book, ll_book = learn_intrinsic_parameters(z, z_exp, init, m_step="book")
    exact, ll_exact = learn_intrinsic_parameters(z, z_exp, init, m_step="exact")
    for ll in (ll_book, ll_exact):
        assert np.all(np.diff(ll) >= 0)
        assert ll[0] < ll[-1]
    assert book.lambda_short > 1.5 * true.lambda_short  # the bias of the book's update
    # standard error of the exact estimate ~4 % for 20 000 readings (over seeds)
    assert exact.lambda_short == pytest.approx(true.lambda_short, rel=0.15)
    assert ll_exact[-1] >= ll_book[-1]


def test_em_keeps_a_zero_weight_and_respects_n_iter(rng):
    true = BeamParams(10.0, 0.1, 2.0, 0.8, 0.0, 0.05, 0.15)
    z, z_exp = simulate_beams(true, 2000, rng)
    fit, ll = learn_intrinsic_parameters(z, z_exp, BeamParams(10.0, 0.3, 1.0, 0.5, 0.0, 0.25, 0.25),
                                         n_iter=3)  # fmt: skip
    assert fit.w_short == 0.0
    assert ll.shape == (4,)


# --------------------------------------------------------------------------- likelihood field
def brute_force_likelihood_field(scan, pose, angles, grid, pr, offset=(0.0, 0.0, 0.0)):
    """Table 6.3 line by line, the distance computed against every occupied cell centre."""
    obstacles = grid.cell_to_world(np.argwhere(grid.occupied))
    x, y, th = pose
    xs, ys, ts = offset
    total = 0.0
    for z, a in zip(scan, angles, strict=True):
        if z >= pr.z_max:
            continue
        ex = x + xs * math.cos(th) - ys * math.sin(th) + z * math.cos(th + ts + a)
        ey = y + ys * math.cos(th) + xs * math.sin(th) + z * math.sin(th + ts + a)
        cell = grid.world_to_cell([ex, ey])
        q = pr.w_rand / pr.z_max
        if grid.in_bounds(cell):
            centre = grid.cell_to_world(cell)
            dist = np.hypot(*(obstacles - centre).T).min()
            q += pr.w_hit * prob_normal(dist, pr.sigma_hit**2)
        total += math.log(q)
    return total


def test_likelihood_field_equals_brute_force_on_small_maps(rng):
    pr = LikelihoodFieldParams(5.0, 0.3, 0.8, 0.2)
    for _ in range(3):
        occ = rng.random((12, 15)) < 0.1
        occ[3, 4] = True
        g = OccupancyGrid(occ, 0.2, (-1.0, 0.5))
        field = distance_field(g)
        poses = np.column_stack(
            [rng.uniform(-1, 2, 10), rng.uniform(0.5, 3, 10), rng.uniform(-3, 3, 10)]
        )
        angles = np.linspace(-1.5, 1.5, 9)
        scan = rng.uniform(0, 6, 9)  # some beyond z_max = 5: skipped; some end off the map
        offset = (0.1, -0.05, 0.2)
        out = likelihood_field_model(scan, poses, angles, field, g, pr, sensor_offset=offset)
        ref = [brute_force_likelihood_field(scan, p, angles, g, pr, offset) for p in poses]
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


def brute_force_with_field(scan, pose, angles, field, grid, pr):
    """Table 6.3 with a given field (m), log of every beam's factor summed."""
    x, y, th = pose
    total = 0.0
    for z, a in zip(scan, angles, strict=True):
        if z >= pr.z_max:
            continue
        cell = grid.world_to_cell([x + z * math.cos(th + a), y + z * math.sin(th + a)])
        q = pr.w_rand / pr.z_max
        if grid.in_bounds(cell):
            q += pr.w_hit * prob_normal(field[cell[0], cell[1]], pr.sigma_hit**2)
        total += math.log(q) if q > 0 else -math.inf
    return total


@pytest.mark.parametrize("n_poses", [2, 60])  # few end points, and more than a quarter of the cells
@pytest.mark.parametrize("which", ["grid's own", "another"])
def test_likelihood_field_every_way_of_computing_it_agrees_with_the_formula(rng, n_poses, which):
    # the grid's own field (looked up by levels) and any other field (computed per end
    # point, through a bordered table when the end points are many); one scan per pose
    # with max-range beams, so that the products of the factors skip them
    occ = rng.random((30, 40)) < 0.05
    g = OccupancyGrid(occ, 0.1, (0.3, -0.2))
    field = distance_field(g)
    if which == "another":
        field = field * 1.3 + rng.uniform(0, 0.1, field.shape)
    pr = LikelihoodFieldParams(4.0, 0.2, 0.7, 0.3)
    angles = np.linspace(-2.0, 2.0, 37)
    poses = np.column_stack(
        [rng.uniform(0, 3.8, n_poses), rng.uniform(-0.3, 2.4, n_poses), rng.uniform(-3, 3, n_poses)]
    )
    scans = rng.uniform(0, 5.0, (n_poses, angles.size))  # some >= z_max, some off the map
    out = likelihood_field_model(scans, poses, angles, field, g, pr)
    ref = [brute_force_with_field(scans[i], poses[i], angles, field, g, pr) for i in range(n_poses)]
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    # and one scan for all poses
    out = likelihood_field_model(scans[0], poses, angles, field, g, pr)
    ref = [brute_force_with_field(scans[0], poses[i], angles, field, g, pr) for i in range(n_poses)]
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


def test_likelihood_field_reference_is_table_6_3_line_by_line(rng):
    # the plain reference against the brute force (distances to every obstacle centre)
    pr = LikelihoodFieldParams(5.0, 0.3, 0.8, 0.2)
    occ = rng.random((12, 15)) < 0.1
    g = OccupancyGrid(occ, 0.2, (-1.0, 0.5))
    poses = np.column_stack([rng.uniform(-1, 2, 8), rng.uniform(0.5, 3, 8), rng.uniform(-3, 3, 8)])
    angles = np.linspace(-1.5, 1.5, 9)
    scan = rng.uniform(0, 6, 9)
    offset = (0.1, -0.05, 0.2)
    out = likelihood_field_model_reference(
        scan, poses, angles, distance_field(g), g, pr, sensor_offset=offset
    )
    ref = [brute_force_likelihood_field(scan, p, angles, g, pr, offset) for p in poses]
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("weights", [(0.7, 0.3), (1.0, 0.0)])  # with and without w_rand
@pytest.mark.parametrize("scans", ["one for all poses", "one per pose"])
@pytest.mark.parametrize("lookup", ["levels", "bordered", "direct", "bilinear"])
def test_likelihood_field_every_lookup_matches_the_reference(rng, lookup, scans, weights):
    # each of the fast path's four lookups (the grid's field by levels, another field
    # through a bordered table or directly, bilinear) with one scan for all poses or one
    # per pose, a sensor offset, end points off the map and max-range beams
    from robotsense.sensor_models import _choose_lookup, _Mixture

    occ = rng.random((30, 40)) < 0.05
    g = OccupancyGrid(occ, 0.1, (0.3, -0.2))
    field = distance_field(g)
    if lookup in ("bordered", "direct"):
        field = field * 1.3 + rng.uniform(0, 0.1, field.shape)
    n_poses = 2 if lookup == "direct" else 40
    how = "bilinear" if lookup == "bilinear" else "nearest"
    angles = np.linspace(-2.0, 2.0, 37)
    shape = (angles.size,) if scans == "one for all poses" else (n_poses, angles.size)
    if weights[1] > 0:  # some end points off the map, some beams >= z_max
        pr = LikelihoodFieldParams(4.0, 0.2, *weights)
        lo, hi, z_hi = (0.0, -0.3), (3.8, 2.4), 5.0
    else:  # no random part: end points in the map, not too far from obstacles
        pr = LikelihoodFieldParams(4.0, 0.5, *weights)
        lo, hi, z_hi = (1.0, 0.5), (3.6, 2.1), 0.4
    poses = np.column_stack([
        rng.uniform(lo[0], hi[0], n_poses), rng.uniform(lo[1], hi[1], n_poses),
        rng.uniform(-3, 3, n_poses),
    ])  # fmt: skip
    scan = rng.uniform(0, z_hi, shape)
    chosen = _choose_lookup(field, g, how, _Mixture.of(pr), n_poses * angles.size)
    assert chosen.func.__name__ == f"_q_{lookup}"
    args = (scan, poses, angles, field, g, pr)
    kw = {"sensor_offset": (0.05, -0.02, 0.1), "interpolation": how}
    out = likelihood_field_model(*args, **kw)
    ref = likelihood_field_model_reference(*args, **kw)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    assert np.isfinite(ref).all()


def test_likelihood_field_without_random_part_is_minus_infinity_far_from_obstacles():
    # w_rand = 0: an end point far from every obstacle has likelihood 0 (no products,
    # no cut distances that would make it tiny but positive)
    occ = np.zeros((40, 40), dtype=bool)
    occ[0, 0] = True
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    pr = LikelihoodFieldParams(10.0, 0.1, 1.0, 0.0)
    far = likelihood_field_model([3.0, 0.1], [3.5, 3.5, 0.0], [0.0, 0.0], distance_field(g), g, pr)
    assert far == -math.inf
    near = likelihood_field_model([0.1], [0.05, 0.15, 0.0], [0.0], distance_field(g), g, pr)
    assert math.isfinite(near)


def test_likelihood_field_one_scan_per_pose_and_shapes(rng):
    g = room()
    field = distance_field(g)
    pr = LikelihoodFieldParams(10.0, 0.1)
    poses = np.column_stack([rng.uniform(0, 3, 4), rng.uniform(0, 2.5, 4), rng.uniform(-3, 3, 4)])
    scans = rng.uniform(0, 12, (4, ANGLES.size))
    many = likelihood_field_model(scans, poses, ANGLES, field, g, pr)
    one = [likelihood_field_model(scans[i], poses[i], ANGLES, field, g, pr) for i in range(4)]
    np.testing.assert_allclose(many, one, rtol=1e-12)
    assert type(one[0]) is float
    assert likelihood_field_model(scans[0], poses.reshape(2, 2, 3), ANGLES, field, g, pr).shape == (
        2,
        2,
    )
    # all beams at max range: nothing to multiply, log-likelihood 0
    assert (
        likelihood_field_model(np.full(ANGLES.size, 10.0), poses, ANGLES, field, g, pr).tolist()
        == [0.0] * 4
    )


def test_likelihood_field_bilinear_is_continuous_and_exact_at_cell_centres():
    g = room()
    field = distance_field(g)
    pr = LikelihoodFieldParams(10.0, 0.1)
    # one beam ending exactly at the centre of cell (40, 50)
    centre = g.cell_to_world([40, 50])
    pose = [centre[0] - 1.0, centre[1], 0.0]
    near = likelihood_field_model([1.0], pose, [0.0], field, g, pr)
    bil = likelihood_field_model([1.0], pose, [0.0], field, g, pr, interpolation="bilinear")
    assert bil == pytest.approx(near, abs=1e-9)
    xs = pose[0] + np.linspace(0, 0.2, 401)
    ll = likelihood_field_model(
        [1.0], np.column_stack([xs, np.full(401, pose[1]), np.zeros(401)]), [0.0], field, g, pr,
        interpolation="bilinear",
    )  # fmt: skip
    assert np.abs(np.diff(ll)).max() < 0.05  # no jumps at cell boundaries (0.5 mm steps)


def test_likelihood_field_is_maximal_at_the_pose_whose_end_points_are_cell_centres():
    # The field is the distance between cell centres (distance_field), so a scan whose end
    # points are the centres of occupied cells is explained perfectly at its own pose:
    # bilinear interpolation must give dist = 0 there (a half-cell offset in _bilinear
    # would move the maximum by half a cell), the nearest cell at least a maximum.
    g = room()
    field = distance_field(g)
    pose = np.array([1.23, 1.37, 0.4])
    centres = g.cell_to_world(np.argwhere(g.occupied))
    d = centres - pose[:2]
    rng_ = np.hypot(d[:, 0], d[:, 1])
    bearing = np.arctan2(d[:, 1], d[:, 0]) - pose[2]
    pick = np.argsort(rng_)[:: max(1, len(rng_) // 60)][:60]  # 60 cells, near and far
    scan, angles = rng_[pick], bearing[pick]
    pr = LikelihoodFieldParams(10.0, 0.05, 0.9, 0.1)
    steps = np.linspace(-0.03, 0.03, 61)  # 1 mm steps
    cand = np.stack(np.meshgrid(steps, steps, [-0.002, 0.0, 0.002], indexing="ij"), -1)
    cand = pose + cand.reshape(-1, 3)
    at_pose = int(np.flatnonzero((cand == pose).all(axis=1))[0])
    for how in ("bilinear", "nearest"):
        ll = likelihood_field_model(scan, cand, angles, field, g, pr, interpolation=how)
        assert ll[at_pose] == pytest.approx(ll.max(), abs=1e-9), how
    ll = likelihood_field_model(scan, cand, angles, field, g, pr, interpolation="bilinear")
    assert int(np.argmax(ll)) == at_pose  # the only maximum


def test_likelihood_field_bilinear_at_the_edge_of_the_map():
    # a wall in the map's last column: an end point in the outer half of that column is
    # on the wall (dist 0, as with the nearest cell); one just outside the map has no
    # obstacle near it (only the uniform floor), however close the wall is
    occ = np.zeros((10, 20), dtype=bool)
    occ[:, -1] = True
    g = OccupancyGrid(occ, 0.1, (0.0, 0.0))
    field = distance_field(g)
    pr = LikelihoodFieldParams(10.0, 0.05, 0.9, 0.1)
    hit = math.log(pr.w_hit * prob_normal(0.0, pr.sigma_hit**2) + pr.w_rand / pr.z_max)
    floor = math.log(pr.w_rand / pr.z_max)
    pose = [0.5, 0.55, 0.0]
    for end, expected in [(1.975, hit), (1.999, hit), (2.001, floor), (2.5, floor), (9.0, floor)]:
        for how in ("nearest", "bilinear"):
            ll = likelihood_field_model([end - 0.5], pose, [0.0], field, g, pr, interpolation=how)
            assert ll == pytest.approx(expected, abs=1e-9), (end, how)


# --------------------------------------------------------------------------- scan matching
@pytest.mark.parametrize("delta", [(0.25, -0.1, 0.08), (-0.15, 0.12, -0.1)])
def test_scan_match_recovers_a_known_relative_pose(rng, delta):
    g = room()
    first = np.array([1.5, 1.6, -0.3])
    second = compose(first, delta)
    angles = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
    scan_a = ray_cast(g, first, angles, 20.0) + rng.normal(0, 0.005, angles.size)
    scan_b = ray_cast(g, second, angles, 20.0) + rng.normal(0, 0.005, angles.size)
    guess = np.asarray(delta) + [0.08, -0.06, 0.05]  # odometry error
    rel, score = scan_match(scan_a, scan_b, angles, guess, z_max=20.0)
    assert np.hypot(*(rel[:2] - delta[:2])) < 0.02  # m
    assert abs(wrap_angle(rel[2] - delta[2])) < 0.02  # rad
    assert score > 0


# --------------------------------------------------------------------------- landmarks
LANDMARKS = np.array([[2.0, 1.0], [-1.0, 3.0], [0.5, -2.0]])


def test_landmark_measurement_and_model_round_trip(rng):
    x = np.column_stack([rng.uniform(-3, 3, 20), rng.uniform(-3, 3, 20), rng.uniform(-3, 3, 20)])
    i = rng.integers(0, 3, 20)
    z = landmark_measurement(x, LANDMARKS, i)
    m = LANDMARKS[i]
    np.testing.assert_allclose(z[:, 1], np.hypot(m[:, 0] - x[:, 0], m[:, 1] - x[:, 1]))
    np.testing.assert_allclose(
        z[:, 2], wrap_angle(np.arctan2(m[:, 1] - x[:, 1], m[:, 0] - x[:, 0]) - x[:, 2])
    )
    # at the noise-free measurement the detection term is at its peak
    p = landmark_detection_model(z, x, LANDMARKS, 0.04, 0.01, 0.9, 0.1, 10.0)
    peak = 0.9 / (2 * math.pi * math.sqrt(0.04 * 0.01)) + 0.1 / (2 * math.pi * 10.0)
    np.testing.assert_allclose(p, peak, rtol=1e-12)
    # a measurement taken elsewhere scores lower
    moved = x + [0.3, -0.2, 0.1]
    assert np.all(landmark_detection_model(z, moved, LANDMARKS, 0.04, 0.01, 0.9, 0.1, 10.0) < p)


def test_landmark_model_hand_value_wraps_the_bearing_and_integrates_to_one():
    x = np.array([0.0, 0.0, 0.0])
    z = np.array([0, 2.1, math.atan2(1.0, 2.0) - 2 * math.pi + 0.05])  # bearing off by 2 pi
    expected = prob_normal(math.hypot(2, 1) - 2.1, 0.04) * prob_normal(-0.05, 0.01)
    assert landmark_detection_model(z, x, LANDMARKS, 0.04, 0.01, 1.0, 0.0, 10.0) == pytest.approx(
        expected
    )
    d_hat, a_hat = math.hypot(2, 1), math.atan2(1, 2)
    # +-10 standard deviations around the expected measurement, Simpson on a fine grid
    dd = np.linspace(d_hat - 2, d_hat + 2, 801)
    aa = np.linspace(a_hat - 1, a_hat + 1, 801)
    zz = np.stack(np.broadcast_arrays(0.0, dd[:, None], aa[None, :]), axis=-1)
    p = landmark_detection_model(zz, x, LANDMARKS, 0.04, 0.01, 1.0, 0.0, 10.0)
    total = integrate.simpson(integrate.simpson(p, x=aa, axis=1), x=dd)
    assert total == pytest.approx(1.0, abs=1e-6)
    # false positives only: uniform over distances [0, d_max] and bearings [-pi, pi)
    assert landmark_detection_model(z, x, LANDMARKS, 0.04, 0.01, 0.0, 1.0, 5.0) == pytest.approx(
        1 / (10 * math.pi)
    )


def test_trilaterate_exact_without_noise(rng):
    p = np.column_stack([rng.uniform(-5, 8, 50), rng.uniform(0, 6, 50)])
    a = 3.0
    d1 = np.hypot(p[:, 0], p[:, 1])
    d2 = np.hypot(p[:, 0] - a, p[:, 1])
    np.testing.assert_allclose(trilaterate(a, d1, d2), p, atol=1e-9)
    # the mirror image has the same distances; y >= 0 is returned
    np.testing.assert_allclose(trilaterate(a, d1, d2)[:, 1], np.abs(p[:, 1]), atol=1e-9)
    assert trilaterate(2.0, 1.0, 1.0).tolist() == [1.0, 0.0]


def test_trilaterate_circles_that_barely_miss_give_y_zero_not_nan():
    out = trilaterate(2.0, 0.999, 0.999)  # the circles miss by 2 mm
    assert out.tolist() == [1.0, 0.0]
    assert not np.isnan(trilaterate(2.0, [0.5, 3.0], [1.0, 0.5])).any()


def test_triangulate_bearings_exact_without_noise(rng):
    p = rng.uniform(-4, 4, (40, 2))
    m1 = rng.uniform(-6, 6, (40, 2))
    m2 = rng.uniform(-6, 6, (40, 2))
    theta = rng.uniform(-np.pi, np.pi, 40)
    b1 = np.arctan2(m1[:, 1] - p[:, 1], m1[:, 0] - p[:, 0]) - theta
    b2 = np.arctan2(m2[:, 1] - p[:, 1], m2[:, 0] - p[:, 0]) - theta
    out = triangulate_bearings(m1, m2, b1, b2, theta)
    # the law of cosines holds for the triangle (p, m1, m2)
    r1, r2 = np.hypot(*(m1 - p).T), np.hypot(*(m2 - p).T)
    gamma = b2 - b1
    np.testing.assert_allclose(
        np.hypot(*(m1 - m2).T) ** 2, r1**2 + r2**2 - 2 * r1 * r2 * np.cos(gamma)
    )
    good = np.abs(np.sin(gamma)) > 0.05  # well-conditioned triangles
    np.testing.assert_allclose(out[good], p[good], atol=1e-8)


def test_triangulate_bearings_without_a_solution_gives_nan():
    # robot on the line through the landmarks: the bearing lines coincide
    out = triangulate_bearings([1.0, 0.0], [3.0, 0.0], 0.0, 0.0)
    assert np.isnan(out).all()
    # landmark 1 seen to the left of landmark 2 although it lies to the right of it: the
    # bearing lines meet behind the robot
    assert np.isnan(
        triangulate_bearings([1.0, 1.0], [-1.0, 1.0], 3 * math.pi / 4, math.pi / 4)
    ).all()
    np.testing.assert_allclose(
        triangulate_bearings([1.0, 1.0], [-1.0, 1.0], math.pi / 4, 3 * math.pi / 4), [0.0, 0.0],
        atol=1e-12,
    )  # fmt: skip


# --------------------------------------------------------------------------- validation
GRID = OccupancyGrid(np.zeros((4, 4), dtype=bool), 1.0)
FIELD = distance_field(OccupancyGrid(np.eye(4, dtype=bool), 1.0))
LF = LikelihoodFieldParams(10.0, 0.2)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: p_hit(-1.0, 2.0, PARAMS), "z must be >= 0"),
        (lambda: p_hit(1.0, 11.0, PARAMS), "z_exp must be <= z_max"),
        (lambda: p_short(1.0, -1.0, PARAMS), "z_exp must be >= 0"),
        (lambda: p_hit(np.ones(3), np.ones(2), PARAMS), "z and z_exp must have the same shape"),
        (lambda: p_hit(1.0, 1.0, (10, 0.1)), "params must be a BeamParams"),
        (lambda: p_max(-0.1, PARAMS), "z must be >= 0"),
        (lambda: p_rand(np.nan, PARAMS), "z must be finite"),
        (lambda: beam_model(1.0, np.inf, PARAMS), "z_exp must be finite"),
        (lambda: log_likelihood(1.0, 1.0, PARAMS), "must have a beam axis"),
        (
            lambda: beam_range_finder_model([1.0, -1.0], [0, 0, 0], GRID, PARAMS, [0, 1]),
            "scan must be >= 0",
        ),
        (
            lambda: beam_range_finder_model([1.0, 1.0], [0, 0], GRID, PARAMS, [0, 1]),
            r"pose must have shape \(\.\.\., 3\)",
        ),
        (
            lambda: beam_range_finder_model([1.0, 1.0], [0, 0, 0], GRID, PARAMS, [0, 1, 2]),
            r"angles must have shape \(2,\)",
        ),
        (
            lambda: beam_range_finder_model(
                np.ones((3, 2)), np.zeros((4, 3)), GRID, PARAMS, [0, 1]
            ),
            "scan and pose must have broadcasting leading shapes",
        ),
        (
            lambda: beam_range_finder_model(
                [1.0], [0, 0, 0], GRID, PARAMS, [0], sensor_offset=(1, 2)
            ),
            "sensor_offset must be",
        ),
        (
            lambda: beam_range_finder_model([1.0], [0, 0, 0], None, PARAMS, [0]),
            "grid must be an OccupancyGrid",
        ),
        (
            lambda: beam_range_finder_model(1.0, [0, 0, 0], GRID, PARAMS, [0]),
            "scan must have shape",
        ),
        (
            lambda: learn_intrinsic_parameters([1.0], [1.0], PARAMS),
            r"z and z_exp must have shape \(n,\)",
        ),
        (
            lambda: learn_intrinsic_parameters([1.0, 2.0], [1.0, 2.0], PARAMS, n_iter=0),
            "n_iter must be an integer >= 1",
        ),
        (
            lambda: learn_intrinsic_parameters([1.0, 2.0], [1.0, 2.0], PARAMS, tol=-1.0),
            "tol must be >= 0",
        ),
        (
            lambda: learn_intrinsic_parameters([1.0, 2.0], [1.0, 2.0], PARAMS, m_step="newton"),
            "m_step must be 'book' or 'exact'",
        ),
        (
            lambda: learn_intrinsic_parameters([1.0, 2.0], [1.0, 2.0], None),
            "init must be a BeamParams",
        ),
        (
            lambda: likelihood_field_model([1.0], [0, 0, 0], [0], FIELD[:2], GRID, LF),
            "field must have the shape of the grid",
        ),
        (
            lambda: likelihood_field_model([1.0], [0, 0, 0], [0], -FIELD - 1, GRID, LF),
            "field must hold distances >= 0",
        ),
        (
            lambda: likelihood_field_model([1.0], [0, 0, 0], [0], FIELD, GRID, PARAMS),
            "params_lf must be a LikelihoodFieldParams",
        ),
        (
            lambda: likelihood_field_model([1.0], [0, 0, 0], [0], FIELD, FIELD, LF),
            "grid must be an OccupancyGrid",
        ),
        (
            lambda: likelihood_field_model(
                [1.0], [0, 0, 0], [0], FIELD, GRID, LF, interpolation="cubic"
            ),
            "interpolation must be 'nearest' or 'bilinear'",
        ),
        (
            lambda: likelihood_field_model([1.0], [0, 0, 0], [0, 1], FIELD, GRID, LF),
            r"angles must have shape \(1,\)",
        ),
        (
            lambda: scan_match([1.0, 2.0], [1.0], [0, 1], [0, 0, 0], z_max=10.0),
            "scan_ref, scan and angles must have the same shape",
        ),
        (lambda: scan_match([1.0], [1.0], [0], [0, 0], z_max=10.0), r"guess must have shape"),
        (lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=0.0), "z_max must be > 0"),
        (
            lambda: scan_match([20.0], [1.0], [0], [0, 0, 0], z_max=10.0),
            "scan_ref must have at least one reading",
        ),
        (
            lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=10.0, resolution=0),
            "resolution must be > 0",
        ),
        (
            lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=10.0, window=(1, 1)),
            r"window must have shape \(3,\)",
        ),
        (
            lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=10.0, n_grid=(3, 0, 3)),
            "n_grid must be three integers >= 1",
        ),
        (
            lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=10.0, max_range=-1),
            "max_range must be > 0",
        ),
        (lambda: scan_match([1.0], [-1.0], [0], [0, 0, 0], z_max=10.0), "scan must be >= 0"),
        (
            lambda: landmark_detection_model(
                [0, 1, 0], [0, 0, 0], LANDMARKS, 0.0, 0.1, 0.9, 0.1, 5
            ),
            "var_d must be > 0",
        ),
        (
            lambda: landmark_detection_model([0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, -1, 0.9, 0.1, 5),
            "var_alpha must be > 0",
        ),
        (
            lambda: landmark_detection_model(
                [0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 1.5, 0.1, 5
            ),
            r"z_det must be in \[0, 1\]",
        ),
        (
            lambda: landmark_detection_model(
                [0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, -0.1, 5
            ),
            r"z_fp must be in \[0, 1\]",
        ),
        (
            lambda: landmark_detection_model(
                [0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, 0.1, 0
            ),
            "d_max must be > 0",
        ),
        (
            lambda: landmark_detection_model(
                [3, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5
            ),
            r"z\[\.\.\., 0\] must hold landmark indices",
        ),
        (
            lambda: landmark_detection_model(
                [0.5, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5
            ),
            r"z\[\.\.\., 0\] must hold landmark indices",
        ),
        (
            lambda: landmark_detection_model(
                [0, -1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5
            ),
            "z must have distances d >= 0",
        ),
        (
            lambda: landmark_detection_model([0, 1], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5),
            r"z must have shape \(\.\.\., 3\)",
        ),
        (
            lambda: landmark_detection_model([0, 1, 0], [0, 0, 0], [1, 2], 0.1, 0.1, 0.9, 0.1, 5),
            r"landmarks must have shape \(n, 2\)",
        ),
        (
            lambda: landmark_detection_model(
                np.zeros((2, 3)), np.zeros((3, 3)), LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5
            ),
            "z and x must have broadcasting",
        ),
        (lambda: landmark_measurement([0, 0, 0], LANDMARKS, 7), "i must hold landmark indices"),
        (lambda: landmark_measurement([0, 0], LANDMARKS, 0), r"x must have shape \(\.\.\., 3\)"),
        (lambda: trilaterate(0.0, 1.0, 1.0), "a must be > 0"),
        (lambda: trilaterate(1.0, -1.0, 1.0), "d1 must be >= 0"),
        (lambda: trilaterate(1.0, 1.0, -1.0), "d2 must be >= 0"),
        (
            lambda: trilaterate(1.0, np.ones(2), np.ones(3)),
            "a and d1 and d2 must have the same shape",
        ),
        (lambda: triangulate_bearings([0, 0, 0], [1, 0], 0, 1), r"landmark1 must have shape"),
        (lambda: triangulate_bearings([0, 0], [1], 0, 1), r"landmark2 must have shape"),
        (lambda: triangulate_bearings([0, 0], [1, 0], np.nan, 1), "bearing1 must be finite"),
        (lambda: triangulate_bearings([0, 0], [1, 0], 0, "b"), "bearing2 must be numeric"),
        (lambda: triangulate_bearings([0, 0], [1, 0], 0, 1, np.inf), "theta must be finite"),
    ],
)
def test_every_bad_input_raises_value_error_naming_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: beam_range_finder_model(
                np.ones((3, 2)), np.zeros((4, 3)), GRID, PARAMS, [0, 1]
            ),
            "scan and pose must have broadcasting leading shapes (got (3,) and (4,))",
        ),
        (
            lambda: landmark_detection_model_identity(
                np.zeros((2, 3)), np.zeros((3, 3)), LANDMARKS, 0.1, 0.1, 0.9, 0.1, 5
            ),
            "z and x must have broadcasting leading shapes (got (2,) and (3,))",
        ),
        (
            lambda: BeamParams(10.0, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0),
            "lambda_short must be > 0 (got 0.0)",
        ),
        (
            lambda: BeamParams(10.0, 0.1, 1.0, 1.5, -0.5, 0.0, 0.0),
            "w_short must be >= 0 (got -0.5)",
        ),
        (lambda: LikelihoodFieldParams(10.0, -2), "sigma_hit must be > 0 (got -2.0)"),
        (lambda: LikelihoodFieldParams(10.0, 0.1, 0.5, -1), "w_rand must be >= 0 (got -1.0)"),
        (
            lambda: scan_match([1.0], [1.0], [0], [0, 0, 0], z_max=-3),
            "z_max must be > 0 (got -3.0)",
        ),
    ],
)
def test_shared_checks_keep_every_callers_whole_message(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert str(info.value) == message


# --------------------------------------------------------------------------- issue 14 additions
DENSITY = BeamParams(z_max=10.0, sigma_hit=0.2, lambda_short=0.5, w_hit=0.7, w_short=0.1,
                     w_max=0.05, w_rand=0.15, max_form="density", z_small=0.05)  # fmt: skip


@pytest.mark.parametrize("z_exp", [0.5, 4.0, 9.95])
def test_density_max_form_integrates_to_one_over_z_max_plus_z_small(z_exp):
    zm, zs = DENSITY.z_max, DENSITY.z_small
    total = quad(lambda z: beam_model(z, z_exp, DENSITY), 0, zm + zs, [z_exp, zm])
    assert total == pytest.approx(1.0, abs=1e-6)
    assert beam_model(zm, z_exp, DENSITY) == pytest.approx(
        DENSITY.w_max / zs + DENSITY.w_hit * p_hit(zm, z_exp, DENSITY)
    )
    assert beam_model(zm + 2 * zs, z_exp, DENSITY) == 0.0  # beyond the interval


def test_default_max_form_is_still_the_point_mass():
    assert PARAMS.max_form == "point" and PARAMS.z_small is None
    assert p_max(10.0, PARAMS) == 1.0
    assert p_max(10.0, DENSITY) == pytest.approx(1 / 0.05)


def _scaled(p, c):
    """The same sensor with every length multiplied by c (a change of unit)."""
    return BeamParams(p.z_max * c, p.sigma_hit * c, p.lambda_short / c, p.w_hit, p.w_short,
                      p.w_max, p.w_rand, max_form=p.max_form,
                      z_small=None if p.z_small is None else p.z_small * c)  # fmt: skip


def test_log_likelihood_ratio_is_unit_free_only_with_the_density_max_form(rng):
    z_exp = rng.uniform(1.0, 9.0, 40)
    scan_a = np.clip(z_exp + rng.normal(0, 0.2, 40), 0, None)
    scan_b = scan_a.copy()
    scan_a[:3] = 10.0  # three max-range readings in one scan, ten in the other
    scan_b[:10] = 10.0
    for params, unit_free in ((DENSITY, True), (PARAMS, False)):
        ratios = []
        for c in (1.0, 100.0):  # metres and centimetres
            pc = _scaled(params, c)
            ratios.append(log_likelihood(scan_a * c, z_exp * c, pc)
                          - log_likelihood(scan_b * c, z_exp * c, pc))  # fmt: skip
        if unit_free:
            assert ratios[1] == pytest.approx(ratios[0], rel=1e-9, abs=1e-9)
        else:  # 7 more max-range readings: the ratio moves by 7 ln(100)
            assert ratios[1] - ratios[0] == pytest.approx(-7 * math.log(100.0), rel=1e-9)


def test_beam_range_finder_model_uses_the_density_max_form(rng):
    g = room()
    pose = np.array([1.0, 1.0, 0.3])
    scan = ray_cast(g, pose, ANGLES, DENSITY.z_max)
    scan[::7] = DENSITY.z_max
    expected = log_likelihood(scan, ray_cast(g, pose, ANGLES, DENSITY.z_max), DENSITY)
    assert beam_range_finder_model(scan, pose, g, DENSITY, ANGLES) == pytest.approx(expected)
    point = beam_range_finder_model(scan, pose, g, PARAMS, ANGLES)
    assert point != pytest.approx(expected)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"max_form": "box"}, "max_form must be 'point' or 'density'"),
        ({"max_form": "density"}, "z_small must be given"),
        ({"max_form": "density", "z_small": 0.0}, "z_small must be > 0"),
        ({"z_small": 0.1}, "z_small must be None for max_form='point'"),
    ],
)
def test_beam_params_reject_a_bad_max_form(kw, match):
    with pytest.raises(ValueError, match=match):
        BeamParams(10.0, 0.2, 0.5, 0.7, 0.1, 0.05, 0.15, **kw)


def test_em_default_is_the_exact_m_step_and_recovers_lambda_070(rng):
    # z* of 1.5 to 4 m: lambda z* ~ 1 to 3, the truncation matters
    true = BeamParams(8.0, 0.1, 0.70, 0.7, 0.15, 0.05, 0.10)
    z, z_exp = simulate_beams(true, 20_000, rng, lo=1.5, hi=4.0)
    init = BeamParams(8.0, 0.5, 2.0, 0.25, 0.25, 0.25, 0.25)
    default, _ = learn_intrinsic_parameters(z, z_exp, init)
    exact, _ = learn_intrinsic_parameters(z, z_exp, init, m_step="exact")
    book, _ = learn_intrinsic_parameters(z, z_exp, init, m_step="book")
    assert default == exact
    # 3000 short readings: the standard error of lambda is about 5 %; 0.1 is > 2 of them
    assert default.lambda_short == pytest.approx(0.70, abs=0.1)
    assert book.lambda_short > 1.0  # the closed form's bias


def test_em_keeps_the_density_max_form(rng):
    z, z_exp = simulate_beams(PARAMS, 3000, rng)
    fit, ll = learn_intrinsic_parameters(z, z_exp, DENSITY, n_iter=20)
    assert fit.max_form == "density" and fit.z_small == DENSITY.z_small
    assert ll[-1] == pytest.approx(log_likelihood(z, z_exp, fit))
    assert np.all(np.diff(ll) >= -1e-9 * abs(ll[-1]))


def test_landmark_detection_requires_z_det_plus_z_fp_one():
    with pytest.raises(ValueError, match="z_det \\+ z_fp must be 1"):
        landmark_detection_model([0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.8, 0.1, 5)
    with pytest.raises(ValueError, match="z_det \\+ z_fp must be 1"):
        landmark_detection_model_identity([0, 1, 0], [0, 0, 0], LANDMARKS, 0.1, 0.1, 0.5, 0.6, 5)


def test_landmark_false_positive_floor_with_identities_is_divided_by_n():
    far = np.array([0.0, 9.0, 2.0])  # nowhere near landmark 0: only the floor is left
    x = np.array([0.0, 0.0, 0.0])
    n = len(LANDMARKS)
    plain = landmark_detection_model(far, x, LANDMARKS, 0.01, 0.001, 0.7, 0.3, 10.0)
    per_id = landmark_detection_model_identity(far, x, LANDMARKS, 0.01, 0.001, 0.7, 0.3, 10.0)
    assert plain == pytest.approx(0.3 / (2 * math.pi * 10.0))
    assert per_id == pytest.approx(0.3 / (2 * math.pi * 10.0 * n))


def test_landmark_uniform_identity_model_sums_to_one_over_identities():
    # with z_det = 0, the model is a distribution over (i, d, alpha): sum over i,
    # integral over d in [0, d_max] and alpha in [-pi, pi) is 1
    x = np.zeros(3)
    d_max = 4.0
    total = 0.0
    for i in range(len(LANDMARKS)):
        total += integrate.dblquad(
            lambda a, d, i=i: landmark_detection_model_identity(
                [i, d, a], x, LANDMARKS, 0.1, 0.1, 0.0, 1.0, d_max
            ),
            0, d_max, -math.pi, math.pi,
        )[0]  # fmt: skip
    assert total == pytest.approx(1.0, abs=1e-9)


THREE = np.array([[4.0, 0.0], [0.0, 3.0], [-2.0, -1.0]])


def test_three_bearings_recover_pose_and_heading(rng):
    poses = np.column_stack([rng.uniform(-3, 5, 500), rng.uniform(-3, 5, 500),
                             rng.uniform(-3, 3, 500)])  # fmt: skip
    bearings = np.stack([landmark_measurement(poses, THREE, i)[..., 2] for i in range(3)], -1)
    est = triangulate_three_bearings(THREE, bearings)
    assert est.shape == (500, 3)
    np.testing.assert_allclose(est[:, :2], poses[:, :2], atol=1e-8)
    np.testing.assert_allclose(wrap_angle(est[:, 2] - poses[:, 2]), 0.0, atol=1e-9)
    # heading unknown: turning the robot changes every bearing but not the position
    turned = triangulate_three_bearings(THREE, bearings[0] - 0.5)
    np.testing.assert_allclose(turned[:2], poses[0, :2], atol=1e-8)
    assert wrap_angle(turned[2] - poses[0, 2] - 0.5) == pytest.approx(0.0, abs=1e-9)


def test_three_bearings_agree_with_the_law_of_cosines():
    p = np.array([1.0, 0.5, 0.2])
    b = np.array([landmark_measurement(p, THREE, i)[2] for i in range(3)])
    est = triangulate_three_bearings(THREE, b)
    r = np.hypot(*(THREE - est[:2]).T)  # ranges to the three landmarks
    for j, k in ((0, 1), (1, 2), (0, 2)):
        gamma = b[k] - b[j]
        chord2 = np.sum((THREE[j] - THREE[k]) ** 2)
        assert chord2 == pytest.approx(r[j] ** 2 + r[k] ** 2 - 2 * r[j] * r[k] * math.cos(gamma))


def test_three_bearings_on_the_circle_through_the_landmarks_is_undetermined():
    # centre and radius of the circle through the three landmarks
    a, b, c = (complex(*m) for m in THREE)
    d = 2 * (a.real * (b.imag - c.imag) + b.real * (c.imag - a.imag) + c.real * (a.imag - b.imag))
    ux = (abs(a) ** 2 * (b.imag - c.imag) + abs(b) ** 2 * (c.imag - a.imag)
          + abs(c) ** 2 * (a.imag - b.imag)) / d  # fmt: skip
    uy = (abs(a) ** 2 * (c.real - b.real) + abs(b) ** 2 * (a.real - c.real)
          + abs(c) ** 2 * (b.real - a.real)) / d  # fmt: skip
    radius = abs(a - complex(ux, uy))
    on_circle = np.array([ux + radius * math.cos(2.0), uy + radius * math.sin(2.0), 0.0])
    b3 = np.array([landmark_measurement(on_circle, THREE, i)[2] for i in range(3)])
    assert np.all(np.isnan(triangulate_three_bearings(THREE, b3)))


def test_three_bearings_reject_bad_input():
    with pytest.raises(ValueError, match="must not lie on one line"):
        triangulate_three_bearings([[0, 0], [1, 1], [2, 2]], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"landmarks must have shape \(3, 2\)"):
        triangulate_three_bearings(THREE[:2], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="bearings"):
        triangulate_three_bearings(THREE, [0.1, 0.2])


def test_landmark_identity_model_equals_the_plain_one_near_the_landmark(rng):
    x = np.column_stack([rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20), rng.uniform(-3, 3, 20)])
    z = landmark_measurement(x[0], LANDMARKS, 1)
    plain = landmark_detection_model(z, x, LANDMARKS, 0.04, 0.01, 0.8, 0.2, 10.0)
    per_id = landmark_detection_model_identity(z, x, LANDMARKS, 0.04, 0.01, 0.8, 0.2, 10.0)
    floor = 0.2 / (2 * math.pi * 10.0)
    np.testing.assert_allclose(plain - per_id, floor * (1 - 1 / len(LANDMARKS)), rtol=1e-12)


def test_likelihood_field_still_refuses_a_bad_field_after_the_grids_own_was_used():
    # the grid's own field skips the per-call check (it is valid by construction); any
    # other array, even after the own field was used with the same grid, is checked
    g = OccupancyGrid(np.eye(6, dtype=bool), 0.5)
    pr = LikelihoodFieldParams(10.0, 0.2)
    good = likelihood_field_model(
        [1.0, 2.0], [[1.0, 1.0, 0.3]], [0.0, 0.5], grid_tables(g).field, g, pr
    )
    ref = likelihood_field_model(
        [1.0, 2.0], [[1.0, 1.0, 0.3]], [0.0, 0.5], distance_field(g), g, pr
    )
    np.testing.assert_array_equal(good, ref)
    bad_values = [-distance_field(g) - 1.0, np.where(np.eye(6, dtype=bool), np.nan, 1.0)]
    for bad in bad_values:
        with pytest.raises(ValueError, match="field must hold distances >= 0"):
            likelihood_field_model([1.0], [1.0, 1.0, 0.0], [0.0], bad, g, pr)
    with pytest.raises(ValueError, match="field must have the shape of the grid"):
        likelihood_field_model([1.0], [1.0, 1.0, 0.0], [0.0], grid_tables(g).field[:3], g, pr)
