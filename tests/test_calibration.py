"""Tests of robotsense.calibration: infrared and sonar fits, model inversion, windowed range
models (Prorok et al. 2010, Fig. 5), update rates (Table IV)."""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from robotsense.calibration import (
    PROROK_UPDATE_RATES,
    InfraredFit,
    RangeModel,
    SonarFit,
    UpdateRate,
    air_temperature,
    fit_infrared,
    fit_sonar,
    infrared_distance,
    infrared_reading,
    rms,
    travel_between_updates,
    usable_range,
    windowed_range_model,
)
from robotsense.sensors import (
    InfraredParams,
    SonarParams,
    simulate_infrared,
    simulate_sonar,
    speed_of_sound,
)

Z = 3.29  # two-sided normal quantile, alpha = 1e-3

gains = st.floats(min_value=1e-3, max_value=1e3)
offsets = st.floats(min_value=-100.0, max_value=100.0)
distance_lists = st.lists(
    st.floats(min_value=0.01, max_value=1.0), min_size=2, max_size=50, unique=True
)


# --------------------------------------------------------------------------- infrared
def test_infrared_reading_and_distance_hand_values():
    fit = InfraredFit(a=1.5, c=30.0)
    assert infrared_reading(0.1, fit) == pytest.approx(180.0)
    assert infrared_distance(180.0, fit) == pytest.approx(0.1)
    np.testing.assert_allclose(infrared_reading([0.05, 0.5], fit), [630.0, 36.0])
    assert type(infrared_reading(0.1, fit)) is float


def test_infrared_distance_beyond_range_is_inf():
    fit = InfraredFit(a=1.5, c=30.0)
    out = infrared_distance([30.0, 10.0, 0.0, 36.0], fit)
    np.testing.assert_array_equal(out[:3], np.inf)
    assert out[3] == pytest.approx(0.5)


@given(a=gains, c=offsets, d=distance_lists)
def test_fit_infrared_recovers_parameters_from_noise_free_data(a, c, d):
    d = np.asarray(d)
    assume(np.ptp(1 / d**2) > 1e-3 * np.max(1 / d**2))  # well-conditioned design
    fit = fit_infrared(d, a / d**2 + c)
    assert fit.a == pytest.approx(a, rel=1e-8)
    assert fit.c == pytest.approx(c, rel=1e-8, abs=1e-8 * (abs(c) + a / np.min(d) ** 2))


def test_fit_infrared_exact_hand_example():
    d = np.array([0.1, 0.2])  # 1/d^2 = 100, 25; readings 180, 67.5
    fit = fit_infrared(d, [180.0, 67.5])
    assert (fit.a, fit.c) == (pytest.approx(1.5), pytest.approx(30.0))
    assert isinstance(fit.a, float) and isinstance(fit.c, float)


def test_fit_infrared_accepts_2d_data():
    d = np.linspace(0.03, 0.25, 12).reshape(3, 4)
    fit = fit_infrared(d, 2.0 / d**2 + 5.0)
    assert fit.a == pytest.approx(2.0) and fit.c == pytest.approx(5.0)


@given(a=gains, c=offsets, d=st.floats(min_value=1e-3, max_value=10.0))
def test_infrared_distance_inverts_infrared_reading(a, c, d):
    fit = InfraredFit(a, c)
    assert infrared_distance(infrared_reading(d, fit), fit) == pytest.approx(d, rel=1e-6)


def test_fit_infrared_on_simulated_data_recovers_ground_truth(rng):
    p = InfraredParams()
    d = np.repeat(np.linspace(0.03, 0.25, 23), 40)  # beyond saturation
    fit = fit_infrared(d, simulate_infrared(d, p, rng))
    assert fit.a == pytest.approx(p.gain, rel=0.02)
    assert fit.c == pytest.approx(p.offset, abs=2.0)


# --------------------------------------------------------------------------- range model
def test_windowed_range_model_hand_example():
    d = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.35, 0.4])
    z = np.array([1.0, 3.0, 5.0, 5.0, 2.0, 7.0, 9.0])
    m = windowed_range_model(d, z, width=0.1)
    np.testing.assert_allclose(m.edges, [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(m.centres, [0.05, 0.15, 0.25, 0.35])
    np.testing.assert_array_equal(m.count, [2, 2, 1, 2])  # 0.1 and 0.2 open at the right
    np.testing.assert_allclose(m.mean, [2.0, 5.0, 2.0, 8.0])
    np.testing.assert_allclose(m.std, [1.0, 0.0, 0.0, 1.0])  # ddof = 0
    assert isinstance(m, RangeModel)


def test_windowed_range_model_empty_windows_are_nan():
    m = windowed_range_model([0.0, 0.05, 0.35], [1.0, 2.0, 3.0], 0.1)
    np.testing.assert_array_equal(m.count, [2, 0, 0, 1])
    assert np.isnan(m.mean[1]) and np.isnan(m.std[2])
    assert m.mean[3] == 3.0 and m.std[3] == 0.0


def test_windowed_range_model_lo_hi_and_single_window():
    m = windowed_range_model([0.5, 0.5], [1.0, 3.0], 0.1)
    assert m.count.tolist() == [2] and m.mean.tolist() == [2.0]
    m = windowed_range_model([0.1, 0.2, 0.9], [1.0, 2.0, 3.0], 0.25, lo=0.0, hi=0.5)
    np.testing.assert_allclose(m.edges, [0.0, 0.25, 0.5])
    assert m.count.tolist() == [2, 0]  # 0.9 is outside [lo, hi]


@given(
    d=st.lists(st.floats(min_value=-10, max_value=10), min_size=1, max_size=80),
    width=st.floats(min_value=1e-3, max_value=5.0),
)
def test_windowed_range_model_every_reading_in_exactly_one_window(d, width):
    d = np.asarray(d)
    z = np.arange(d.size, dtype=float)
    m = windowed_range_model(d, z, width)
    assert m.count.sum() == d.size
    n = m.count.size
    assert m.edges.size == n + 1 and m.edges[0] == d.min() and m.edges[-1] >= d.max()
    member = (d[:, None] >= m.edges[None, :-1]) & (d[:, None] < m.edges[None, 1:])
    member[:, -1] |= d == m.edges[-1]  # last window closed
    assert np.all(member.sum(axis=1) == 1)
    np.testing.assert_array_equal(member.sum(axis=0), m.count)
    full = m.count > 0
    sums = member.T.astype(float) @ z
    np.testing.assert_allclose(m.mean[full], sums[full] / m.count[full])
    assert np.all(np.isnan(m.mean[~full])) and np.all(np.isnan(m.std[~full]))


def test_windowed_range_model_of_simulated_sonar(rng):
    d = rng.uniform(0.2, 3.8, 3000)
    p = SonarParams(p_dropout=0.0)
    z = simulate_sonar(d, params=p, rng=rng) * p.speed / 2
    m = windowed_range_model(d, z, 0.04)
    full = m.count > 1
    sigma = p.speed * p.noise_std_s / 2
    # the spread per window is the timing noise (plus the window's own width)
    expected = math.sqrt(sigma**2 + 0.04**2 / 12)
    assert np.median(m.std[full]) == pytest.approx(expected, rel=0.15)


# --------------------------------------------------------------------------- sonar
def test_fit_sonar_noise_free_exact():
    t = np.array([0.002, 0.004, 0.01])
    d = 340.0 * t / 2 - 0.017
    fit = fit_sonar(t, d)
    assert isinstance(fit, SonarFit)
    assert fit.speed == pytest.approx(340.0) and fit.offset == pytest.approx(-0.017)


def test_fit_sonar_on_simulated_data_finds_temperature_and_delay(rng):
    p = SonarParams(temperature_c=30.0, p_dropout=0.0)
    d = np.repeat(np.linspace(0.2, 3.5, 34), 30)
    t = simulate_sonar(d, params=p, rng=rng)
    fit = fit_sonar(t, d)
    assert fit.speed == pytest.approx(speed_of_sound(30.0), abs=0.5)
    assert -2 * fit.offset / fit.speed == pytest.approx(p.delay_s, abs=5e-6)
    assert air_temperature(fit.speed) == pytest.approx(30.0, abs=1.0)


def test_air_temperature_hand_values():
    assert air_temperature(343.42) == pytest.approx(20.0)
    assert air_temperature(331.3) == 0.0
    np.testing.assert_allclose(air_temperature([331.3, 355.54]), [0.0, 40.0])


@given(temp=st.floats(min_value=-273.0, max_value=1000.0))
def test_air_temperature_inverts_speed_of_sound(temp):
    assert air_temperature(speed_of_sound(temp)) == pytest.approx(temp, rel=1e-9, abs=1e-9)


@given(speed=st.floats(min_value=166.0, max_value=1000.0))
def test_speed_of_sound_inverts_air_temperature(speed):
    assert speed_of_sound(air_temperature(speed)) == pytest.approx(speed, rel=1e-12)


# --------------------------------------------------------------------------- update rates
def test_prorok_update_rates_table_iv():
    rates = {r.name: r for r in PROROK_UPDATE_RATES}
    assert len(rates) == 4 and all(isinstance(r, UpdateRate) for r in PROROK_UPDATE_RATES)
    ir = rates["infrared, all 11 sensors"]
    assert ir.mean_hz == 30.3 and ir.std_hz is None
    assert ir.period_s == pytest.approx(0.033, abs=1e-4)
    assert (
        rates["ultrasound, single sensor"].mean_hz,
        rates["ultrasound, single sensor"].std_hz,
    ) == (
        4.23,
        0.08,
    )
    assert rates["ultrasound, 5 sensors concurrent"].mean_hz == 3.8
    assert rates["ultrasound, 5 sensors concurrent"].std_hz == 0.19
    assert rates["ultrasound, 5 sensors sequential"].mean_hz == 0.74
    assert rates["ultrasound, 5 sensors sequential"].std_hz == 0.0


def test_travel_between_updates():
    assert travel_between_updates(0.05, 0.74) == pytest.approx(0.0676, abs=1e-4)
    assert travel_between_updates(0.05, 30.3) == pytest.approx(0.00165, abs=1e-5)
    np.testing.assert_allclose(travel_between_updates([0.0, 1.0], 2.0), [0.0, 0.5])


def test_rms():
    assert rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5))
    assert rms(2.0) == 2.0
    np.testing.assert_allclose(rms([[3.0, 4.0], [0.0, 0.0]], axis=1), [math.sqrt(12.5), 0.0])


# --------------------------------------------------------------------------- validation
def test_fit_infrared_validation():
    with pytest.raises(ValueError, match=r"d must be > 0 \(got 0.0\)"):
        fit_infrared([0.0, 0.1], [1.0, 2.0])
    with pytest.raises(ValueError, match="d must be > 0"):
        fit_infrared([-0.1, 0.1], [1.0, 2.0])
    with pytest.raises(ValueError, match="d and reading must have the same shape"):
        fit_infrared([0.1, 0.2, 0.3], [1.0, 2.0])
    with pytest.raises(ValueError, match="d must hold at least 2 values"):
        fit_infrared([0.1], [1.0])
    with pytest.raises(ValueError, match="d must hold at least 2 distinct distances"):
        fit_infrared([0.1, 0.1], [1.0, 2.0])
    with pytest.raises(ValueError, match="reading must be finite"):
        fit_infrared([0.1, 0.2], [1.0, np.nan])


def test_infrared_model_validation():
    fit = InfraredFit(1.5, 30.0)
    with pytest.raises(ValueError, match="d must be > 0"):
        infrared_reading(0.0, fit)
    with pytest.raises(ValueError, match="fit must be an InfraredFit"):
        infrared_reading(0.1, (1.5, 30.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="fit.a must be > 0"):
        infrared_distance(100.0, InfraredFit(-1.0, 0.0))
    with pytest.raises(ValueError, match="reading must be finite"):
        infrared_distance(np.inf, fit)


def test_windowed_range_model_validation():
    with pytest.raises(ValueError, match="width must be > 0"):
        windowed_range_model([0.1, 0.2], [1.0, 2.0], 0.0)
    with pytest.raises(ValueError, match="d and z must have the same shape"):
        windowed_range_model([0.1, 0.2], [1.0], 0.1)
    with pytest.raises(ValueError, match=r"d must hold at least 1 value \(got 0\)"):
        windowed_range_model([], [], 0.1)
    with pytest.raises(ValueError, match="lo must be <= hi"):
        windowed_range_model([0.1, 0.2], [1.0, 2.0], 0.1, lo=1.0, hi=0.5)
    with pytest.raises(ValueError, match="z must be finite"):
        windowed_range_model([0.1, 0.2], [1.0, np.nan], 0.1)


def test_fit_sonar_validation():
    with pytest.raises(ValueError, match="tof and d_true must have the same shape"):
        fit_sonar([0.01, 0.02], [1.0])
    with pytest.raises(ValueError, match="tof must be >= 0"):
        fit_sonar([-0.01, 0.02], [1.0, 2.0])
    with pytest.raises(ValueError, match="tof must hold at least 2 distinct times"):
        fit_sonar([0.01, 0.01], [1.0, 2.0])
    with pytest.raises(ValueError, match="tof must hold at least 2 values"):
        fit_sonar([0.01], [1.0])


def test_air_temperature_validation():
    with pytest.raises(ValueError, match="speed must be > 0"):
        air_temperature(0.0)
    with pytest.raises(ValueError, match="below absolute zero"):
        air_temperature(100.0)


def test_update_and_rms_validation():
    with pytest.raises(ValueError, match="rate_hz must be > 0"):
        travel_between_updates(0.05, 0.0)
    with pytest.raises(ValueError, match="speed must be >= 0"):
        travel_between_updates(-0.05, 1.0)
    with pytest.raises(ValueError, match=r"residuals must hold at least 1 value \(got 0\)"):
        rms([])
    with pytest.raises(ValueError, match="residuals must be finite"):
        rms([np.nan])
    with pytest.raises(ValueError, match="axis must be in"):
        rms([1.0, 2.0], axis=3)


def test_windowed_range_model_rounding_never_drops_the_largest_distance():
    # ceil((hi - lo) / w) = 12 here, but lo + 12 w < hi in floating point
    lo, hi, w = -0.578, 3.0220000000000002, 0.3
    assert lo + w * math.ceil((hi - lo) / w) < hi
    m = windowed_range_model([lo, hi], [1.0, 2.0], w)
    assert m.count.sum() == 2 and m.edges[-1] >= hi


# --------------------------------------------------------------------------- usable range
def _readings_for(d, errors, fit=(1.5, 30.0)):
    """Readings whose distance estimates are d + each error (one row per distance)."""
    a, c = fit
    est = np.asarray(d, dtype=float)[:, None] + np.asarray(errors, dtype=float)
    return a / est**2 + c


def test_usable_range_by_hand():
    d = np.array([0.02, 0.04, 0.06, 0.08, 0.10])
    # RMS errors (mm): sqrt((3^2 + 5^2)/2) = 4.12, 1, 2, 6, 1
    errors = np.array(
        [[0.003, -0.005], [0.001, -0.001], [0.002, 0.002], [0.006, -0.006], [0.001, 0.001]]
    )
    assert usable_range(d, _readings_for(d, errors), (1.5, 30.0), 0.005) == pytest.approx(
        (0.02, 0.06)
    )
    # a stricter criterion: 0.04-0.06 is the longest run (0.10 alone is shorter)
    assert usable_range(d, _readings_for(d, errors), (1.5, 30.0), 0.0025) == pytest.approx(
        (0.04, 0.06)
    )


def test_usable_range_rms_counts_bias_and_spread():
    d = np.array([0.05, 0.1])
    biased = _readings_for(d, [[0.004, 0.004], [0.0, 0.0]])  # bias 4 mm, no spread
    noisy = _readings_for(d, [[0.004, -0.004], [0.0, 0.0]])  # spread 4 mm, no bias
    for readings in (biased, noisy):
        assert usable_range(d, readings, (1.5, 30.0), 0.0039) == pytest.approx((0.1, 0.1))
        assert usable_range(d, readings, (1.5, 30.0), 0.004 + 1e-12) == pytest.approx((0.05, 0.1))


def test_usable_range_ties_go_to_the_run_nearest_the_sensor_and_none_gives_nan():
    d = np.array([0.02, 0.03, 0.04, 0.05, 0.06])
    errors = np.array([[0.0], [0.0], [0.01], [0.0], [0.0]])
    assert usable_range(d, _readings_for(d, errors), (1.5, 30.0), 0.005) == (0.02, 0.03)
    lo, hi = usable_range(d, _readings_for(d, errors), (1.5, 30.0), 1e-9)
    assert lo == 0.02 and hi == 0.03  # exact data: errors below rounding
    far = _readings_for(d, np.full((5, 1), 0.02))
    assert all(math.isnan(v) for v in usable_range(d, far, (1.5, 30.0), 0.005))


def test_usable_range_reading_at_or_below_offset_is_never_usable():
    d = np.array([0.05, 0.1, 0.2])
    readings = _readings_for(d, np.zeros((3, 2)))
    readings[2, 1] = 30.0  # no target seen: an infinite distance
    assert usable_range(d, readings, (1.5, 30.0), 1.0) == pytest.approx((0.05, 0.1))


def test_usable_range_accepts_an_infrared_fit_and_finds_the_simulated_sensor_range():
    d = np.round(np.arange(0.01, 0.305, 0.01), 3)
    readings = simulate_infrared(np.repeat(d[:, None], 20, axis=1), rng=7)
    lo, hi = usable_range(d, readings, InfraredFit(1.5, 30.0), 0.005)
    assert (lo, hi) == usable_range(d, readings, (1.5, 30.0), 0.005)
    # saturated below about 2 cm, noise above 10 mm beyond about 15 cm (docstring of
    # InfraredParams: sigma_d ~ sigma_r d^3 / (2 g))
    assert 0.01 <= lo <= 0.03 and 0.1 <= hi <= 0.16


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (([0.05, 0.04], [[100.0], [200.0]], (1.5, 30.0), 0.01), "strictly increasing"),
        (([0.0, 0.04], [[100.0], [200.0]], (1.5, 30.0), 0.01), "d must be > 0"),
        (([[0.05, 0.1]], [[100.0, 200.0]], (1.5, 30.0), 0.01), "1-D"),
        (([0.05, 0.1], [100.0, 200.0], (1.5, 30.0), 0.01), "readings must have shape"),
        (([0.05, 0.1], np.zeros((2, 0)), (1.5, 30.0), 0.01), "readings must have shape"),
        (([0.05, 0.1], [[100.0], [np.nan]], (1.5, 30.0), 0.01), "readings must be finite"),
        (([0.05, 0.1], [[100.0], [200.0]], (0.0, 30.0), 0.01), "a must be > 0"),
        (([0.05, 0.1], [[100.0], [200.0]], 1.5, 0.01), "fit must be the pair"),
        (([0.05, 0.1], [[100.0], [200.0]], (1.5, 30.0), 0.0), "max_error must be > 0"),
    ],
)
def test_usable_range_rejects_bad_input(args, message):
    with pytest.raises(ValueError, match=message):
        usable_range(*args)
