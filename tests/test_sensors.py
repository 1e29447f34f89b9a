"""Tests of robotsense.sensors: time of flight, characteristics, encoders, classification,
lidar specs and the simulated infrared and sonar sensors (chapter 1 of the book).

Statistical assertions on simulated data use fixed seeds (deterministic) and bounds of
3.29 standard errors (two-sided false-failure probability 1e-3 for a random seed).
"""

import math
import types

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robotsense.calibration import InfraredFit, infrared_distance
from robotsense.sensors import (
    GRAY,
    LIDARS,
    SENSOR_CLASSES,
    SPEED_OF_LIGHT,
    SPEED_OF_SOUND_0C,
    SPEED_OF_SOUND_SLOPE,
    InfraredParams,
    LidarSpec,
    SonarParams,
    accuracy,
    classify_sensor,
    dynamic_range,
    encoder_angle,
    precision,
    quadrature_decode,
    quadrature_signals,
    simulate_infrared,
    simulate_sonar,
    sonar_ranges,
    speed_of_sound,
    tof_distance,
    tof_time,
)

Z = 3.29  # two-sided normal quantile for alpha = 1e-3


# --------------------------------------------------------------------------- time of flight
def test_constants():
    assert SPEED_OF_SOUND_0C == 331.3
    assert SPEED_OF_SOUND_SLOPE == 0.606
    assert SPEED_OF_LIGHT == 299_792_458.0


def test_speed_of_sound_hand_values():
    assert speed_of_sound(20) == pytest.approx(343.42, abs=1e-12)
    assert speed_of_sound(0.0) == 331.3
    assert speed_of_sound(-10.0) == pytest.approx(325.24)
    np.testing.assert_allclose(speed_of_sound([0.0, 20.0, 40.0]), [331.3, 343.42, 355.54])
    assert type(speed_of_sound(20)) is float


def test_lidar_round_trip_time_for_30cm_distance_is_2_ns():
    # The usual lidar example, a round trip of 0.002 µs for 30 cm: a target 30 cm away,
    # a 60 cm light path, 2.0 ns. (A 30 cm *path* would take only 1.0 ns.)
    assert tof_distance(0.002e-6, SPEED_OF_LIGHT) == pytest.approx(0.3, rel=1e-3)
    assert tof_time(0.30, SPEED_OF_LIGHT) == pytest.approx(0.002e-6, rel=1e-3)
    assert tof_time(0.15, SPEED_OF_LIGHT) == pytest.approx(0.001e-6, rel=1e-3)


def test_tof_distance_halves_the_path():
    assert tof_distance(0.01, 343.42) == pytest.approx(1.7171)
    assert tof_distance(0.0, 343.0) == 0.0
    np.testing.assert_allclose(tof_distance([0.002, 0.004], [340.0, 350.0]), [0.34, 0.7])


def test_tof_time_hand_value():
    assert tof_time(1.7171, 343.42) == pytest.approx(0.01)


@given(
    d=st.floats(min_value=0, max_value=1e6, allow_nan=False),
    v=st.floats(min_value=1e-3, max_value=1e9, allow_nan=False),
)
def test_tof_time_and_distance_are_inverse(d, v):
    assert tof_distance(tof_time(d, v), v) == pytest.approx(d, rel=1e-12, abs=1e-300)


@given(t=st.floats(min_value=0, max_value=1e3), v=st.floats(min_value=1e-3, max_value=1e9))
def test_tof_distance_then_time_round_trip(t, v):
    assert tof_time(tof_distance(t, v), v) == pytest.approx(t, rel=1e-12, abs=1e-300)


def test_tof_broadcasts_over_leading_dims():
    t = np.full((4, 3), 0.01)
    assert tof_distance(t, np.array([330.0, 340.0, 350.0])).shape == (4, 3)


def test_sonar_ranges_uses_temperature():
    assert sonar_ranges(0.01) == pytest.approx(1.7171)
    assert sonar_ranges(0.01, 0.0) == pytest.approx(1.6565)


# --------------------------------------------------------------------------- characteristics
def test_accuracy_hand_values():
    assert accuracy(9.5, 10.0) == pytest.approx(0.95)
    assert accuracy(10.5, 10.0) == pytest.approx(0.95)
    assert accuracy(-9.5, -10.0) == pytest.approx(0.95)  # relative to |true|
    assert accuracy(0.0, 2.0) == 0.0
    assert accuracy(10.0, 10.0) == 1.0
    np.testing.assert_allclose(accuracy([1.0, 3.0], 2.0), [0.5, 0.5])


def test_precision_uses_population_std():
    # std (ddof=0) of [1, 2, 3] is sqrt(2/3)
    assert precision([1.0, 2.0, 3.0], 10.0) == pytest.approx(10 / math.sqrt(2 / 3))
    assert precision([5.0, 5.0, 5.0], 1.0) == math.inf
    readings = np.array([[1.0, 3.0], [0.0, 0.0], [2.0, 2.5]])
    np.testing.assert_allclose(precision(readings, 4.0), [4.0, np.inf, 16.0])
    np.testing.assert_allclose(precision(readings.T, 4.0, axis=0), [4.0, np.inf, 16.0])


def test_dynamic_range_power_and_amplitude_db():
    assert dynamic_range(1000.0, 1.0) == pytest.approx((1000.0, 30.0))
    assert dynamic_range(1000.0, 1.0, "amplitude") == pytest.approx((1000.0, 60.0))
    assert dynamic_range(2.0, 1.0)[1] == pytest.approx(3.0103, abs=1e-4)
    ratio, db = dynamic_range(5.0, 0.05, quantity="amplitude")  # e.g. 5 m / 5 cm
    assert ratio == pytest.approx(100.0) and db == pytest.approx(40.0)
    assert dynamic_range(1.0, 1.0) == (1.0, 0.0)


# --------------------------------------------------------------------------- encoders
def test_quadrature_full_forward_cycle_counts_plus_four():
    a = [0, 1, 1, 0, 0]
    b = [0, 0, 1, 1, 0]
    assert quadrature_decode(a, b) == (4, 0)


def test_quadrature_full_reverse_cycle_counts_minus_four():
    a = [0, 0, 1, 1, 0]
    b = [0, 1, 1, 0, 0]
    assert quadrature_decode(a, b) == (-4, 0)


def test_quadrature_both_channels_changing_is_one_error_no_count():
    assert quadrature_decode([0, 1], [0, 1]) == (0, 1)
    assert quadrature_decode([1, 0], [0, 1]) == (0, 1)
    # forward, invalid jump 10 -> 01, forward again
    assert quadrature_decode([0, 1, 0, 0], [0, 0, 1, 0]) == (2, 1)


def test_quadrature_repeated_samples_count_zero():
    assert quadrature_decode([0, 0, 0], [0, 0, 0]) == (0, 0)
    assert quadrature_decode([0, 0, 1, 1, 1], [0, 0, 0, 0, 1]) == (2, 0)


def test_quadrature_decode_returns_python_ints_and_handles_short_input():
    count, errors = quadrature_decode(np.array([0, 1]), np.array([0, 0]))
    assert type(count) is int and type(errors) is int
    assert quadrature_decode([], []) == (0, 0)
    assert quadrature_decode([1], [1]) == (0, 0)
    assert quadrature_decode([True, False], [False, False]) == (-1, 0)


def test_quadrature_signals_follow_gray_sequence():
    a, b = quadrature_signals([0, 1, 2, 3, 4, 3, 2])
    np.testing.assert_array_equal(a, [0, 1, 1, 0, 0, 0, 1])
    np.testing.assert_array_equal(b, [0, 0, 1, 1, 0, 1, 1])
    a, b = quadrature_signals([-1, -2])  # negative positions wrap: GRAY[-1 % 4] = (0, 1)
    assert (a[0], b[0]) == GRAY[3] and (a[1], b[1]) == GRAY[2]


@given(
    start=st.integers(-1000, 1000),
    steps=st.lists(st.sampled_from([-1, 0, 1]), min_size=0, max_size=200),
)
def test_decode_inverts_signals_for_random_walks(start, steps):
    p = start + np.concatenate([[0], np.cumsum(steps, dtype=np.int64)])
    assert quadrature_decode(*quadrature_signals(p)) == (int(p[-1] - p[0]), 0)


def test_encoder_angle_x4():
    assert encoder_angle(4 * 512, 512) == pytest.approx(2 * math.pi)
    assert encoder_angle(1, 1) == pytest.approx(math.pi / 2)
    assert encoder_angle(-100, 25) == pytest.approx(-2 * math.pi)
    np.testing.assert_allclose(encoder_angle([0, 512], 512), [0.0, math.pi / 2])


# --------------------------------------------------------------------------- classification
REQUIRED = [
    "infrared proximity",
    "sonar",
    "lidar",
    "camera",
    "microphone",
    "ambient light",
    "wheel encoder",
    "accelerometer",
    "gyroscope",
    "compass",
    "gps",
    "battery level",
    "bump switch",
    "speedometer",
    "structured-light depth camera",
    "thermometer",
]


def test_sensor_classes_complete_and_well_formed():
    assert len(SENSOR_CLASSES) >= 12
    assert set(REQUIRED) <= set(SENSOR_CLASSES)
    assert isinstance(SENSOR_CLASSES, types.MappingProxyType)
    for name, (where, how) in SENSOR_CLASSES.items():
        assert name == name.lower()
        assert where in ("proprioceptive", "exteroceptive")
        assert how in ("active", "passive")


def test_sensor_classes_follow_the_books_table():
    assert SENSOR_CLASSES["infrared proximity"] == ("exteroceptive", "active")
    assert SENSOR_CLASSES["sonar"] == ("exteroceptive", "active")
    assert SENSOR_CLASSES["lidar"] == ("exteroceptive", "active")
    assert SENSOR_CLASSES["camera"] == ("exteroceptive", "passive")
    assert SENSOR_CLASSES["microphone"] == ("exteroceptive", "passive")
    assert SENSOR_CLASSES["ambient light"] == ("exteroceptive", "passive")
    assert SENSOR_CLASSES["speedometer"][0] == "proprioceptive"
    assert SENSOR_CLASSES["battery level"][0] == "proprioceptive"
    assert SENSOR_CLASSES["accelerometer"][0] == "proprioceptive"


def test_sensor_classes_read_only():
    with pytest.raises(TypeError):
        SENSOR_CLASSES["sonar"] = ("proprioceptive", "passive")  # type: ignore[index]


def test_classify_sensor_is_case_insensitive():
    assert classify_sensor("  Sonar ") == ("exteroceptive", "active")
    assert classify_sensor("GPS") == SENSOR_CLASSES["gps"]
    assert classify_sensor("Wheel  Encoder") == SENSOR_CLASSES["wheel encoder"]


def test_classify_sensor_unknown_lists_known_names():
    with pytest.raises(ValueError, match="name must be a known sensor") as info:
        classify_sensor("tricorder")
    assert "sonar" in str(info.value) and "gyroscope" in str(info.value)
    with pytest.raises(ValueError, match="name must be a string"):
        classify_sensor(3)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- lidar
def test_lidars_have_the_figures_of_their_data_sheets():
    tb3, hokuyo, velodyne = LIDARS
    assert (tb3.fov_deg, tb3.resolution_deg, tb3.range_min_m, tb3.range_max_m) == (
        360.0,
        1.0,
        0.12,
        3.5,
    )
    assert tb3.price_usd == 500 and tb3.price_note.startswith("<")
    assert (hokuyo.fov_deg, hokuyo.resolution_deg, hokuyo.range_min_m) == (270.0, 0.25, 0.1)
    assert hokuyo.range_max_m == 30.0 and hokuyo.price_note.startswith(">")
    assert velodyne.range_min_m is None and velodyne.range_max_m == 300.0
    assert velodyne.points_per_second == 9.6e6 and velodyne.price_usd == 24000
    assert tb3.points_per_second is None
    assert [s.beams_per_scan for s in LIDARS] == [360, 1080, 3273]


def test_lidar_spec_is_frozen():
    with pytest.raises(AttributeError):
        LIDARS[0].fov_deg = 180.0  # type: ignore[misc]
    assert isinstance(LIDARS[0], LidarSpec)


# --------------------------------------------------------------------------- infrared
P_IR = InfraredParams()


def _mean_readings(d, reps, rng, **kw):
    dd = np.repeat(np.asarray(d, float)[:, None], reps, axis=1)
    return simulate_infrared(dd, rng=rng, **kw).mean(axis=1)


def test_infrared_reproducible_with_seed():
    d = np.linspace(0.01, 0.3, 50)
    np.testing.assert_array_equal(simulate_infrared(d, rng=5), simulate_infrared(d, rng=5))
    assert not np.array_equal(simulate_infrared(d, rng=5), simulate_infrared(d, rng=6))
    assert type(simulate_infrared(0.1, rng=1)) is float


def test_infrared_saturates_flat_near_the_target(rng):
    close = _mean_readings([0.006, 0.01, 0.014, 0.018], 200, rng)
    level = P_IR.adc_max - P_IR.ambient
    # only the LED-off reading is noisy there: std 4/sqrt(200) per mean
    np.testing.assert_allclose(close, level, atol=Z * P_IR.noise_std / math.sqrt(200))
    assert _mean_readings([0.03], 200, rng)[0] < 0.5 * level


def test_infrared_decreases_with_distance_in_useful_range(rng):
    d = np.arange(0.025, 0.2501, 0.025)
    means = _mean_readings(d, 200, rng)
    assert np.all(np.diff(means) < 0)
    # and follows gain/d^2 + offset (relative tolerance: noise_rel 2 %, 200 repetitions)
    expected = P_IR.gain / d**2 + P_IR.offset
    sd = np.sqrt(2 * P_IR.noise_std**2 + (P_IR.noise_rel * P_IR.gain / d**2) ** 2) / math.sqrt(200)
    assert np.all(np.abs(means - expected) < Z * sd)


def test_infrared_ambient_changes_raw_not_subtracted_reading(rng):
    d = np.repeat([0.04, 0.08, 0.16], 400)
    r_dim, on_dim, off_dim = simulate_infrared(d, rng=rng, ambient=100.0, return_raw=True)
    r_bright, on_bright, off_bright = simulate_infrared(d, rng=rng, ambient=1500.0, return_raw=True)
    assert np.mean(off_bright - off_dim) == pytest.approx(1400.0, abs=2.0)
    assert np.mean(on_bright - on_dim) == pytest.approx(1400.0, abs=5.0)
    for k in range(3):
        part = slice(400 * k, 400 * (k + 1))
        diff = r_bright[part].mean() - r_dim[part].mean()
        sd = np.sqrt(r_bright[part].var() / 400 + r_dim[part].var() / 400)
        assert abs(diff) < Z * sd


def test_infrared_bright_ambient_lowers_saturation_level(rng):
    r = simulate_infrared(np.full(100, 0.01), rng=rng, ambient=2000.0)
    assert r.mean() == pytest.approx(P_IR.adc_max - 2000.0, abs=2.0)


def test_infrared_distance_noise_grows_with_distance(rng):
    truth = InfraredFit(P_IR.gain, P_IR.offset)
    spread = []
    for d in (0.05, 0.12, 0.22):
        r = simulate_infrared(np.full(500, d), rng=rng)
        spread.append(np.std(infrared_distance(r, truth)))
    assert spread[0] < spread[1] < spread[2]
    # d^3 growth of the constant part: sigma_d ~ sqrt(2)*4 d^3/(2 gain) at 0.22 m
    assert spread[2] == pytest.approx(math.sqrt(2) * 4 * 0.22**3 / 3 * 1.0, rel=0.35)


def test_infrared_far_away_sinks_into_noise(rng):
    r = simulate_infrared(np.full(1000, 1.0), rng=rng)
    signal = P_IR.gain / 1.0**2
    assert signal < r.std()  # the reflected part is smaller than the noise
    assert np.all(r >= 0)


def test_infrared_no_reflection_at_contact(rng):
    r = simulate_infrared(np.zeros(500), rng=rng)
    assert r.mean() == pytest.approx(P_IR.offset, abs=Z * 6 / math.sqrt(500))


def test_infrared_params_and_input_validation():
    with pytest.raises(ValueError, match="d must be >= 0"):
        simulate_infrared(-0.1)
    with pytest.raises(ValueError, match="d must be finite"):
        simulate_infrared(np.inf)
    with pytest.raises(ValueError, match="ambient must be >= 0"):
        simulate_infrared(0.1, ambient=-5.0)
    with pytest.raises(ValueError, match="d and ambient must have the same shape"):
        simulate_infrared(np.ones(3), ambient=np.ones(2))
    with pytest.raises(ValueError, match="params must be an InfraredParams"):
        simulate_infrared(0.1, params=SonarParams())
    for field, value, rule in [
        ("gain", 0.0, "> 0"),
        ("ambient", -1.0, ">= 0"),
        ("adc_max", 0.0, "> 0"),
        ("noise_std", -1.0, ">= 0"),
        ("noise_rel", -0.1, ">= 0"),
        ("d_min", 0.0, "> 0"),
        ("offset", -1.0, ">= 0"),
    ]:
        with pytest.raises(ValueError, match=f"{field} must be {rule}"):
            InfraredParams(**{field: value})


# --------------------------------------------------------------------------- sonar
def test_sonar_max_tof_is_time_of_z_max():
    p = SonarParams()
    assert p.z_max == 4.0
    assert p.speed == pytest.approx(343.42)
    assert p.max_tof_s == pytest.approx(8.0 / 343.42)


def test_sonar_reproducible_with_seed():
    d = np.linspace(0.2, 3.0, 30)
    np.testing.assert_array_equal(simulate_sonar(d, rng=9), simulate_sonar(d, rng=9))
    assert type(simulate_sonar(1.0, rng=1)) is float


@pytest.mark.parametrize("temp", [-10.0, 20.0, 35.0])
def test_sonar_mean_range_unbiased_after_removing_delay(temp, rng):
    p = SonarParams(temperature_c=temp, p_dropout=0.0)
    n, d = 2000, 1.5
    t = simulate_sonar(np.full(n, d), params=p, rng=rng)
    ranges = sonar_ranges(t - p.delay_s, temp)
    sd = speed_of_sound(temp) * p.noise_std_s / 2 / math.sqrt(n)
    assert abs(ranges.mean() - d) < Z * sd
    # the wrong temperature (or a forgotten delay) is biased far beyond that bound
    assert abs(sonar_ranges(t - p.delay_s, temp + 15).mean() - d) > 10 * Z * sd
    assert abs(sonar_ranges(t, temp).mean() - d) > 10 * Z * sd


def test_sonar_random_dropouts_report_max_range_time(rng):
    p = SonarParams(p_dropout=0.3)
    n = 2000
    t = simulate_sonar(np.full(n, 1.0), params=p, rng=rng)
    at_max = t == p.max_tof_s
    assert np.all(t[~at_max] < 0.5 * p.max_tof_s)  # the others are real echoes
    frac = at_max.mean()
    assert abs(frac - 0.3) < Z * math.sqrt(0.3 * 0.7 / n)


def test_sonar_specular_dropouts_beyond_critical_angle(rng):
    p = SonarParams(p_dropout=0.0, critical_angle_deg=15.0)
    t = simulate_sonar(
        1.0, incidence_deg=np.array([0.0, 10.0, -14.9, 15.1, 40.0, -60.0]), params=p, rng=rng
    )
    assert np.all(t[:3] < p.max_tof_s)
    np.testing.assert_array_equal(t[3:], p.max_tof_s)


def test_sonar_out_of_range_reports_max_range_time(rng):
    p = SonarParams(p_dropout=0.0)
    t = simulate_sonar(np.array([3.0, 4.5, 10.0]), params=p, rng=rng)
    assert t[0] < p.max_tof_s
    np.testing.assert_array_equal(t[1:], p.max_tof_s)


def test_sonar_times_never_exceed_timeout_or_go_negative(rng):
    p = SonarParams(p_dropout=0.0, noise_std_s=1e-3)
    t = simulate_sonar(np.concatenate([np.zeros(200), np.full(200, 3.999)]), params=p, rng=rng)
    assert np.all(t >= 0) and np.all(t <= p.max_tof_s)


def test_sonar_validation():
    with pytest.raises(ValueError, match="d must be >= 0"):
        simulate_sonar(-1.0)
    with pytest.raises(ValueError, match=r"incidence_deg must be in \[-90, 90\]"):
        simulate_sonar(1.0, incidence_deg=95.0)
    with pytest.raises(ValueError, match="params must be a SonarParams"):
        simulate_sonar(1.0, params=InfraredParams())
    with pytest.raises(ValueError, match="temperature_c must be above absolute zero"):
        SonarParams(temperature_c=-300.0)
    with pytest.raises(ValueError, match="z_max must be > 0"):
        SonarParams(z_max=0.0)
    with pytest.raises(ValueError, match="delay_s must be >= 0"):
        SonarParams(delay_s=-1e-4)
    with pytest.raises(ValueError, match="noise_std_s must be >= 0"):
        SonarParams(noise_std_s=-1.0)
    with pytest.raises(ValueError, match=r"p_dropout must be in \[0, 1\]"):
        SonarParams(p_dropout=1.5)
    with pytest.raises(ValueError, match=r"critical_angle_deg must be in \[0, 90\]"):
        SonarParams(critical_angle_deg=100.0)
    with pytest.raises(ValueError, match=r"opening_angle_deg must be in \(0, 180\]"):
        SonarParams(opening_angle_deg=0.0)


# --------------------------------------------------------------------------- validation
def test_speed_of_sound_rejects_temperatures_at_or_below_absolute_zero():
    with pytest.raises(ValueError, match="temp_c must be above absolute zero"):
        speed_of_sound(-273.15)
    with pytest.raises(ValueError, match="temp_c must be above absolute zero"):
        speed_of_sound([20.0, -300.0])
    with pytest.raises(ValueError, match="temp_c must be finite"):
        speed_of_sound(np.nan)


def test_tof_validation():
    with pytest.raises(ValueError, match=r"speed must be > 0 \(got -3.0\)"):
        tof_distance(0.01, -3.0)
    with pytest.raises(ValueError, match="speed must be > 0"):
        tof_time(1.0, 0.0)
    with pytest.raises(ValueError, match="t must be >= 0"):
        tof_distance(-0.01, 343.0)
    with pytest.raises(ValueError, match="d must be >= 0"):
        tof_time(-1.0, 343.0)
    with pytest.raises(ValueError, match="t and speed must have the same shape"):
        tof_distance(np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="tof must be >= 0"):
        sonar_ranges(-1.0)


def test_characteristics_validation():
    with pytest.raises(ValueError, match="true must be != 0"):
        accuracy(1.0, 0.0)
    with pytest.raises(ValueError, match="measured must be finite"):
        accuracy(np.nan, 1.0)
    with pytest.raises(ValueError, match="value_range must be > 0"):
        precision([1.0, 2.0], 0.0)
    with pytest.raises(ValueError, match="readings must hold at least 2 values"):
        precision([1.0], 1.0)
    with pytest.raises(ValueError, match="readings must be an array"):
        precision(1.0, 1.0)
    with pytest.raises(ValueError, match="axis must be an int"):
        precision([1.0, 2.0], 1.0, axis=1)
    with pytest.raises(ValueError, match="lower must be > 0"):
        dynamic_range(10.0, 0.0)
    with pytest.raises(ValueError, match="upper must be >= lower"):
        dynamic_range(1.0, 10.0)
    with pytest.raises(ValueError, match="quantity must be 'power' or 'amplitude'"):
        dynamic_range(10.0, 1.0, quantity="energy")


def test_quadrature_validation():
    with pytest.raises(ValueError, match="a and b must have the same length"):
        quadrature_decode([0, 1, 1], [0, 0])
    with pytest.raises(ValueError, match=r"a values must be 0 or 1 \(got 2.0\)"):
        quadrature_decode([0, 2], [0, 0])
    with pytest.raises(ValueError, match="b values must be 0 or 1"):
        quadrature_decode([0, 1], [0, 0.5])
    with pytest.raises(ValueError, match="a must be a 1-D sequence"):
        quadrature_decode([[0, 1]], [[0, 0]])
    with pytest.raises(ValueError, match="b must be numeric"):
        quadrature_decode([0, 1], ["x", "y"])
    with pytest.raises(ValueError, match="position must change by at most 1"):
        quadrature_signals([0, 2])
    with pytest.raises(ValueError, match="position must hold integers"):
        quadrature_signals([0, 0.5])
    with pytest.raises(ValueError, match="position must be 1-D"):
        quadrature_signals(3)
    with pytest.raises(ValueError, match="cpr must be > 0"):
        encoder_angle(10, 0)


def test_params_none_means_defaults():
    d = np.linspace(0.02, 0.3, 10)
    np.testing.assert_array_equal(
        simulate_infrared(d, None, rng=4), simulate_infrared(d, InfraredParams(), rng=4)
    )
    np.testing.assert_array_equal(
        simulate_sonar(d, 0.0, None, rng=4), simulate_sonar(d, 0.0, SonarParams(), rng=4)
    )
