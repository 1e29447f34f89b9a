"""Tests of robotsense.odometry: wheel odometry, the ICC arc, dead reckoning, encoders and
the mecanum and Ackermann helpers (chapter 4 of the book, "Odometry").

All tests are deterministic (fixed seeds, derandomized hypothesis); tolerances are stated
next to each comparison.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robotsense.odometry import (
    ackermann_step,
    arc_step,
    calibrate_square_run,
    diff_drive_step,
    encoder_to_travel,
    icc_step,
    instantaneous_center,
    integrate_odometry,
    mecanum_forward,
    mecanum_inverse,
    mecanum_residual,
    twist_step,
    velocity_dead_reckoning,
    wrap_angle,
)

angles = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
coords = st.floats(min_value=-100, max_value=100, allow_nan=False)
speeds = st.floats(min_value=-3, max_value=3, allow_nan=False)
poses = st.tuples(coords, coords, st.floats(min_value=-math.pi, max_value=math.pi))


def icc_rotation(pose, v_l, v_r, l_, dt):
    """The ICC form of chapter 4, literally: rotate (x, y) about the ICC by ω dt (v_r != v_l)."""
    x, y, th = pose
    w = (v_r - v_l) / l_
    r = 0.5 * l_ * (v_l + v_r) / (v_r - v_l)
    cx, cy = x - r * math.sin(th), y + r * math.cos(th)
    c, s = math.cos(w * dt), math.sin(w * dt)
    return np.array(
        [c * (x - cx) - s * (y - cy) + cx, s * (x - cx) + c * (y - cy) + cy, th + w * dt]
    )


# --------------------------------------------------------------------------- wrap_angle
def test_wrap_angle_hand_values():
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(math.pi) == -math.pi  # half-open [-π, π)
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2, abs=1e-15)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-15)
    assert wrap_angle(20 * math.pi + 0.5) == pytest.approx(0.5, abs=1e-13)
    assert type(wrap_angle(1.0)) is float


def test_wrap_angle_keeps_in_range_angles_bit_for_bit():
    a = np.array([1e-300, -1e-20, 1e-9, 3.0, -3.14159, np.nextafter(math.pi, 0), -math.pi])
    np.testing.assert_array_equal(wrap_angle(a), a)


@given(theta=angles)
def test_wrap_angle_range_and_equivalence(theta):
    w = wrap_angle(theta)
    assert -math.pi <= w < math.pi
    k = (theta - w) / (2 * math.pi)
    assert k == pytest.approx(round(k), abs=1e-9)


def test_wrap_angle_arrays_of_all_sizes():
    a = np.linspace(-50, 50, 1001).reshape(7, 11, 13)
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert np.all((w >= -math.pi) & (w < math.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert wrap_angle(np.zeros(0)).shape == (0,)


def test_wrap_angle_rejects_non_numbers():
    with pytest.raises(ValueError, match="theta must be finite"):
        wrap_angle(np.inf)
    with pytest.raises(ValueError, match="theta must be numeric"):
        wrap_angle("north")


# --------------------------------------------------------------------------- diff drive
def test_diff_drive_step_straight_and_on_the_spot():
    np.testing.assert_allclose(diff_drive_step([1, 2, 0], 0.5, 0.5, 0.3), [1.5, 2, 0])
    np.testing.assert_allclose(
        diff_drive_step([0, 0, math.pi / 2], 1, 1, 0.3), [0, 1, math.pi / 2], atol=1e-15
    )
    # opposite wheels: turn (ds_r - ds_l)/d = 0.2/0.4 = 0.5 rad, no translation
    np.testing.assert_allclose(diff_drive_step([1, 1, 0.1], -0.1, 0.1, 0.4), [1, 1, 0.6])


def test_diff_drive_step_is_the_seed_midpoint_formula():
    pose, dl, dr, d = (0.3, -0.2, 3.0), 0.11, 0.17, 0.35
    ds, dth = (dr + dl) / 2, (dr - dl) / d
    want = [
        pose[0] + ds * math.cos(pose[2] + dth / 2),
        pose[1] + ds * math.sin(pose[2] + dth / 2),
        wrap_angle(pose[2] + dth),  # 3.0 + 0.171 > π: wrapped
    ]
    got = diff_drive_step(pose, dl, dr, d)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)
    assert got[2] < 0


def test_diff_drive_step_broadcasts_over_poses_and_readings(rng):
    p = rng.uniform(-1, 1, (5, 1, 3))
    dl = rng.uniform(0, 0.1, (1, 4))
    out = diff_drive_step(p, dl, 0.05, 0.3)
    assert out.shape == (5, 4, 3)
    np.testing.assert_allclose(out[2, 3], diff_drive_step(p[2, 0], dl[0, 3], 0.05, 0.3))


def test_icc_and_midpoint_agree_to_third_order_as_the_step_shrinks():
    pose, v_l, v_r, l_ = np.array([0.5, -1.0, 0.7]), 0.4, 0.9, 0.3
    errors = []
    for dt in (0.2, 0.1, 0.05, 0.025):
        exact = icc_step(pose, v_l, v_r, l_, dt)
        mid = diff_drive_step(pose, v_l * dt, v_r * dt, l_)
        errors.append(np.hypot(*(exact[:2] - mid[:2])))
        # same heading; position error Δs (1 - sinc(Δθ/2)) ≈ Δs Δθ²/24
        assert exact[2] == pytest.approx(mid[2], abs=1e-15)
        ds, dth = (v_l + v_r) / 2 * dt, (v_r - v_l) / l_ * dt
        assert errors[-1] == pytest.approx(ds * dth**2 / 24, rel=0.02)
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 8.0, rtol=0.05)  # halving the step divides by 2³


# --------------------------------------------------------------------------- ICC
def test_icc_step_equals_rotation_about_the_icc():
    for v_l, v_r in [(0.2, 0.5), (0.5, 0.2), (-0.3, 0.3), (-0.4, -0.1), (0.0, 0.7)]:
        pose = (1.0, 2.0, -0.4)
        got = icc_step(pose, v_l, v_r, 0.25, 0.8)
        want = icc_rotation(pose, v_l, v_r, 0.25, 0.8)
        want[2] = wrap_angle(want[2])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)


def test_icc_step_straight_line_when_wheel_speeds_are_equal():
    got = icc_step([1, 1, math.pi / 6], 0.4, 0.4, 0.3, 2.0)
    np.testing.assert_allclose(got, [1 + 0.8 * math.cos(math.pi / 6), 1.4, math.pi / 6])
    # nearly equal speeds: no cancellation, the result tends to the straight line
    near = icc_step([1, 1, math.pi / 6], 0.4, 0.4 + 1e-13, 0.3, 2.0)
    np.testing.assert_allclose(near, got, atol=1e-12)


def test_icc_step_clockwise_turn_ends_to_the_right():
    out = icc_step([0, 0, 0], 0.6, 0.2, 0.4, 1.0)  # right wheel slower: clockwise
    assert out[1] < 0 and out[2] == pytest.approx(-1.0)
    _, radius, omega = instantaneous_center([0, 0, 0], 0.6, 0.2, 0.4)
    assert radius == pytest.approx(-0.4) and omega == pytest.approx(-1.0)


def test_icc_step_vectorised_matches_loop(rng):
    p = rng.uniform(-2, 2, (50, 3))
    vl = rng.uniform(-1, 1, 50)
    vr = rng.uniform(-1, 1, 50)
    out = icc_step(p, vl, vr, 0.3, 0.5)
    for k in range(50):
        want = icc_rotation(p[k], vl[k], vr[k], 0.3, 0.5)
        want[2] = wrap_angle(want[2])
        np.testing.assert_allclose(out[k], want, rtol=1e-10, atol=1e-10)


def test_instantaneous_center_hand_values():
    icc, radius, omega = instantaneous_center([1, 0, math.pi / 2], 0.1, 0.3, 0.2)
    # ω = 0.2/0.2 = 1, R = 0.1 * 0.4 / 0.2 = 0.2; heading +y, ICC to the left at (0.8, 0)
    assert omega == pytest.approx(1.0) and radius == pytest.approx(0.2)
    np.testing.assert_allclose(icc, [0.8, 0.0], atol=1e-15)
    icc, radius, omega = instantaneous_center([0, 0, 0], 0.5, 0.5, 0.2)
    assert radius == math.inf and omega == 0.0 and np.isnan(icc).all()
    _, radius, _ = instantaneous_center([0, 0, 0], -0.5, -0.5, 0.2)
    assert radius == -math.inf


@given(pose=poses, v_l=speeds, v_r=speeds, dt=st.floats(0.01, 5))
def test_icc_step_keeps_the_distance_to_the_icc(pose, v_l, v_r, dt):
    if abs(v_r - v_l) < 1e-3:
        return
    icc, radius, _ = instantaneous_center(pose, v_l, v_r, 0.3)
    after = icc_step(pose, v_l, v_r, 0.3, dt)
    assert np.hypot(*(after[:2] - icc)) == pytest.approx(abs(radius), rel=1e-9, abs=1e-9)


# --------------------------------------------------------------------------- arcs, twists
def test_arc_step_is_icc_step_with_v_and_omega():
    a = arc_step([0.1, 0.2, 0.3], 0.5, -0.8, 0.7)
    b = icc_step([0.1, 0.2, 0.3], 0.5 + 0.8 * 0.15, 0.5 - 0.8 * 0.15, 0.3, 0.7)
    np.testing.assert_allclose(a, b, rtol=1e-14)


def test_arc_step_matches_book_formula_and_straight_limit():
    x, y, th, v, w, dt = 0.0, 1.0, 0.4, 1.3, 0.6, 0.9
    want = [
        x - v / w * math.sin(th) + v / w * math.sin(th + w * dt),
        y + v / w * math.cos(th) - v / w * math.cos(th + w * dt),
        th + w * dt,
    ]
    np.testing.assert_allclose(arc_step([x, y, th], v, w, dt), want, rtol=1e-13)
    np.testing.assert_allclose(
        arc_step([x, y, th], v, 0.0, dt),
        [x + v * dt * math.cos(th), y + v * dt * math.sin(th), th],
        rtol=1e-15,
    )


@given(pose=poses, vx=speeds, vy=speeds, w=st.floats(-3, 3), dt=st.floats(0.01, 2))
def test_twist_step_composes_like_the_exponential(pose, vx, vy, w, dt):
    # a constant twist for dt equals the same twist for dt/4, four times
    once = twist_step(pose, vx, vy, w, dt)
    p = np.array(pose, dtype=float)
    for _ in range(4):
        p = twist_step(p, vx, vy, w, dt / 4)
    np.testing.assert_allclose(p[:2], once[:2], rtol=1e-9, atol=1e-9)
    assert wrap_angle(p[2] - once[2]) == pytest.approx(0.0, abs=1e-9)


def test_twist_step_sideways_and_with_turn():
    np.testing.assert_allclose(
        twist_step([0, 0, math.pi / 2], 0.0, 1.0, 0.0, 2.0), [-2, 0, math.pi / 2], atol=1e-15
    )
    # v_y = 0 reduces to the unicycle arc
    np.testing.assert_allclose(
        twist_step([1, 2, 0.3], 0.7, 0.0, -1.1, 0.5), arc_step([1, 2, 0.3], 0.7, -1.1, 0.5)
    )


def test_ackermann_step_turn_rate_and_straight():
    out = ackermann_step([0, 0, 0], 2.0, 0.3, 1.5, 0.4)
    assert out[2] == pytest.approx(2.0 * math.tan(0.3) / 1.5 * 0.4)
    np.testing.assert_allclose(ackermann_step([0, 0, 0], 2.0, 0.0, 1.5, 0.4), [0.8, 0, 0])
    with pytest.raises(ValueError, match="steering_angle must satisfy"):
        ackermann_step([0, 0, 0], 1.0, math.pi / 2, 1.5, 0.1)


# --------------------------------------------------------------------------- logs
def test_integrate_odometry_equals_repeated_steps(rng):
    dl = rng.uniform(-0.05, 0.2, 200)
    dr = rng.uniform(-0.05, 0.2, 200)
    path = integrate_odometry([1, -2, 3.0], dl, dr, 0.33)
    assert path.shape == (201, 3)
    p = np.array([1, -2, 3.0])
    np.testing.assert_array_equal(path[0], p)
    for k in range(200):
        p = diff_drive_step(p, dl[k], dr[k], 0.33)
        np.testing.assert_allclose(path[k + 1, :2], p[:2], rtol=1e-12, atol=1e-12)
        assert wrap_angle(path[k + 1, 2] - p[2]) == pytest.approx(0.0, abs=1e-12)
    assert np.all((path[:, 2] >= -math.pi) & (path[:, 2] < math.pi))


def test_integrate_odometry_square_returns_home():
    d = 0.4
    side = np.full(10, 0.1)  # 1 m in 10 steps, then a quarter turn on the spot
    quarter = np.pi / 2 * d / 2
    dl = np.tile(np.r_[side, -quarter], 4)
    dr = np.tile(np.r_[side, quarter], 4)
    path = integrate_odometry([0, 0, 0], dl, dr, d)
    np.testing.assert_allclose(path[-1], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(path[11], [1, 0, math.pi / 2], atol=1e-12)


def test_integrate_odometry_many_runs_and_empty_log():
    dl = np.full((3, 5), 0.1)
    assert integrate_odometry(np.zeros((3, 3)), dl, dl, 0.3).shape == (3, 6, 3)
    np.testing.assert_array_equal(integrate_odometry([1, 2, 3], [], [], 0.3), [[1, 2, 3]])


def test_velocity_dead_reckoning_full_circle_and_loop(rng):
    n = 16
    path = velocity_dead_reckoning([2, 1, 0], np.ones(n), np.full(n, 2 * np.pi / 8), 0.5)
    np.testing.assert_allclose(path[-1], [2, 1, 0], atol=1e-12)  # one turn in 8 s
    radius = 8 / (2 * np.pi)
    np.testing.assert_allclose(np.hypot(path[:, 0] - 2, path[:, 1] - 1 - radius), radius)
    v = rng.uniform(-1, 1, 30)
    w = rng.uniform(-2, 2, 30)
    dt = rng.uniform(0.01, 0.3, 30)
    path = velocity_dead_reckoning([0, 0, 1], v, w, dt)
    p = np.array([0, 0, 1.0])
    for k in range(30):
        p = arc_step(p, v[k], w[k], dt[k])
    np.testing.assert_allclose(path[-1, :2], p[:2], atol=1e-12)


# --------------------------------------------------------------------------- encoders
def test_encoder_to_travel_quadrature_x4():
    # one revolution = 4 CPR counts = 2π r
    assert encoder_to_travel(4 * 512, 512, 0.05) == pytest.approx(2 * math.pi * 0.05)
    np.testing.assert_allclose(
        encoder_to_travel([-100, 0, 100], 100, 0.1), [-math.pi * 0.05, 0, math.pi * 0.05]
    )
    assert type(encoder_to_travel(10, 100, 0.1)) is float


def test_encoder_to_travel_validates():
    with pytest.raises(ValueError, match="wheel_radius must be > 0"):
        encoder_to_travel(10, 100, 0.0)
    with pytest.raises(ValueError, match="cpr must be > 0"):
        encoder_to_travel(10, -1, 0.1)


# --------------------------------------------------------------------------- mecanum
def test_mecanum_forward_hand_values():
    r, lx, ly = 0.05, 0.2, 0.15
    np.testing.assert_allclose(mecanum_forward([10, 10, 10, 10], r, lx, ly), [0.5, 0, 0])
    # strafe left: front-left and rear-right backwards
    np.testing.assert_allclose(mecanum_forward([-10, 10, 10, -10], r, lx, ly), [0, 0.5, 0])
    # spin counter-clockwise: left wheels back, right wheels forward
    np.testing.assert_allclose(
        mecanum_forward([-10, 10, -10, 10], r, lx, ly), [0, 0, 0.5 / 0.35], atol=1e-15
    )


@given(
    twist=st.tuples(speeds, speeds, st.floats(-5, 5)),
    r=st.floats(0.01, 0.5),
    lx=st.floats(0.05, 1),
    ly=st.floats(0.05, 1),
)
def test_mecanum_inverse_then_forward_round_trip(twist, r, lx, ly):
    wheels = mecanum_inverse(twist, r, lx, ly)
    np.testing.assert_allclose(mecanum_forward(wheels, r, lx, ly), twist, atol=1e-9)
    assert mecanum_residual(wheels, r) == pytest.approx(0.0, abs=1e-9)


def test_mecanum_residual_detects_fighting_wheels():
    fight = np.array([1.0, 1.0, -1.0, -1.0])  # front forward, rear backward
    np.testing.assert_allclose(mecanum_forward(fight, 0.1, 0.2, 0.2), [0, 0, 0], atol=1e-16)
    assert mecanum_residual(fight, 0.1) == pytest.approx(0.1)
    assert mecanum_forward(np.ones((6, 4)), 0.1, 0.2, 0.2).shape == (6, 3)


def test_mecanum_validates():
    with pytest.raises(ValueError, match=r"wheel_speeds must have shape \(\.\.\., 4\)"):
        mecanum_forward([1, 2, 3], 0.1, 0.2, 0.2)
    with pytest.raises(ValueError, match="r must be > 0"):
        mecanum_forward([1, 2, 3, 4], 0.0, 0.2, 0.2)
    with pytest.raises(ValueError, match="ly must be > 0"):
        mecanum_inverse([1, 2, 3], 0.1, 0.2, -0.2)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: diff_drive_step([0, 0], 0.1, 0.1, 0.3), r"pose must have shape \(\.\.\., 3\)"),
        (lambda: diff_drive_step([0, 0, 0], 0.1, 0.1, 0.0), "wheelbase must be > 0"),
        (lambda: diff_drive_step([0, 0, 0], np.nan, 0.1, 0.3), "ds_left must be finite"),
        (
            lambda: diff_drive_step(np.zeros((3, 3)), np.zeros(2), 0.1, 0.3),
            "must have the same shape or broadcast",
        ),
        (lambda: icc_step([0, 0, 0], 0.1, 0.2, 0.3, 0.0), "dt must be > 0"),
        (lambda: icc_step([0, 0, 0], 0.1, 0.2, -0.3, 1.0), "wheelbase must be > 0"),
        (lambda: icc_step([0, 0, 0], "fast", 0.2, 0.3, 1.0), "v_left must be numeric"),
        (lambda: arc_step([0, 0, 0], 1, 1, -1), "dt must be > 0"),
        (lambda: twist_step([0, 0, 0], 1, np.inf, 1, 1), "v_y must be finite"),
        (lambda: integrate_odometry([0, 0], [1], [1], 0.3), r"pose0 must have shape"),
        (lambda: integrate_odometry([0, 0, 0], [1, 2], [1, 2, 3], 0.3), "ds_left and ds_right"),
        (lambda: integrate_odometry([0, 0, 0], [1], [1], [0.3, 0.3]), "wheelbase must be a scalar"),
        (lambda: velocity_dead_reckoning([0, 0, 0], [1], [1], 0), "dt must be > 0"),
        (
            lambda: velocity_dead_reckoning(np.zeros((2, 3)), np.ones((3, 4)), 0, 1),
            "pose0.*and v.*must have the same shape or broadcast",
        ),
    ],
)
def test_bad_input_names_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# --------------------------------------------------------------------------- square run
def _square_log(side, laps, wheelbase, scale, per_side=10, per_turn=6):
    """Logged wheel travels of `laps` counter-clockwise squares driven by a robot whose true
    wheel travel is `scale` times the logged one and whose wheelbase is `wheelbase`."""
    straight = np.full(per_side, side / per_side)
    turn = np.full(per_turn, wheelbase * math.pi / 4 / per_turn)  # a quarter turn
    true_l = np.concatenate([straight, -turn] * 4 * laps)
    true_r = np.concatenate([straight, turn] * 4 * laps)
    return true_l / scale, true_r / scale


@pytest.mark.parametrize("laps", [1, 3])
def test_calibrate_square_run_recovers_scale_and_wheelbase_of_noise_free_logs(laps):
    ds_l, ds_r = _square_log(1.0, laps, 0.31, 1.02)
    scale, b = calibrate_square_run(ds_l, ds_r, 1.0, laps)
    assert scale == pytest.approx(1.02, rel=1e-12) and b == pytest.approx(0.31, rel=1e-12)


def test_calibrate_square_run_closes_the_loop_of_dead_reckoning():
    ds_l, ds_r = _square_log(2.0, 2, 0.29, 0.97)
    nominal = integrate_odometry(np.zeros(3), ds_l, ds_r, 0.30)[-1]
    scale, b = calibrate_square_run(ds_l, ds_r, 2.0, 2)
    corrected = integrate_odometry(np.zeros(3), scale * ds_l, scale * ds_r, b)[-1]
    assert np.hypot(*nominal[:2]) > 0.05  # the uncalibrated odometry does not close
    np.testing.assert_allclose(corrected, [0.0, 0.0, 0.0], atol=1e-9)


def test_calibrate_square_run_by_hand():
    # one lap of a 1 m square in one interval per side and per turn, wheelbase 0.25 m
    q = 0.25 * math.pi / 4
    ds_l = np.array([1.0, -q] * 4) / 2  # the encoders report half the true travel
    ds_r = np.array([1.0, q] * 4) / 2
    assert calibrate_square_run(ds_l, ds_r, 1.0, 1) == pytest.approx((2.0, 0.25))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((np.ones((2, 3)), np.ones((2, 3)), 1.0, 1), "1-D"),
        ((np.zeros(0), np.zeros(0), 1.0, 1), "1-D"),
        ((np.ones(3), np.ones(4), 1.0, 1), "shape of ds_left"),
        ((np.ones(3), np.ones(3), 0.0, 1), "side must be > 0"),
        ((np.ones(3), np.ones(3), 1.0, 0), "laps must be an integer"),
        ((np.ones(3), np.ones(3), 1.0, 1.5), "laps must be an integer"),
        ((np.ones(3), np.ones(3), 1.0, True), "laps must be an integer"),
        ((-np.ones(3), -np.ones(3), 1.0, 1), "midpoint travel"),
        ((np.ones(3), 0.5 * np.ones(3), 1.0, 1), "counter-clockwise"),
        ((np.ones(3), np.array([1.0, np.nan, 1.0]), 1.0, 1), "finite"),
    ],
)
def test_calibrate_square_run_rejects_bad_input(args, message):
    with pytest.raises(ValueError, match=message):
        calibrate_square_run(*args)
