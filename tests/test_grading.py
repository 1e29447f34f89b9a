"""Unit tests of robotsense.grading: every checker passes the reference, fails on wrong
values with the input, the expected and the returned value and the hint, never crashes on
odd return values, keeps stderr clean, and lets NotImplementedError through."""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

import robotsense
from robotsense import calibration, distributions, grading, sensors
from robotsense.grading import GradingError, Hint
from robotsense.sensors import tof_distance as imported_reference


def tof_ok(t, speed):
    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float) / 2
    return float(d) if d.ndim == 0 else d


TOF_CASES = [(0.01, 343.0), (np.array([0.0, 1e-3, 2e-3]), 343.42)]


def failure(student, reference=sensors.tof_distance, cases=None, **kwargs) -> str:
    """The AssertionError message of a failing check_function."""
    with pytest.raises(AssertionError) as info:
        grading.check_function(
            student, reference, TOF_CASES if cases is None else cases, name="f", **kwargs
        )
    return str(info.value)


# ----------------------------------------------------------------------------- check_function
def test_check_function_passes_a_correct_function_and_prints_ok(capsys):
    assert (
        grading.check_function(tof_ok, sensors.tof_distance, TOF_CASES, name="tof_distance") is None
    )  # no partial-credit value
    out, err = capsys.readouterr()
    assert "ok: tof_distance matches the reference on 2 case(s)" in out
    assert "tof_distance(0.01, 343.0) -> 1.715" in out
    assert err == ""


def test_check_function_accepts_rounding_within_tolerance():
    grading.check_function(
        lambda t, s: tof_ok(t, s) * (1 + 1e-9), sensors.tof_distance, TOF_CASES, name="f"
    )
    failure(lambda t, s: tof_ok(t, s) * (1 + 1e-5))


def test_check_function_failure_shows_input_expected_returned_and_the_hint():
    message = failure(
        lambda t, speed: np.asarray(speed) * t,
        hints=[Hint("not halved", lambda expected, args: 2 * expected)],
    )
    assert "case 1 of 2" in message
    assert "input:    f(0.01, 343.0)" in message
    assert "expected: 1.715" in message
    assert "returned: 3.43" in message
    assert "hint:     not halved" in message


def test_check_function_uses_the_first_matching_hint_and_skips_failing_transforms():
    def broken(expected, args):
        raise ZeroDivisionError

    message = failure(
        lambda t, speed: 2 * tof_ok(t, speed),
        hints=[
            Hint("broken", broken),
            Hint("no", lambda e, a: 3 * e),
            Hint("yes", lambda e, a: 2 * e),
            Hint("later", lambda e, a: 2 * e),
        ],
    )
    assert "hint:     yes" in message and "later" not in message


@pytest.mark.parametrize(
    ("wrong", "words"),
    [
        (lambda t, s: -tof_ok(t, s), "sign is flipped"),
        (lambda t, s: tof_ok(t, s) / 2, "half the expected"),
        (lambda t, s: np.degrees(tof_ok(t, s)), "degrees"),
        (lambda t, s: tof_ok(t, s) ** 2, "square of the expected"),
        (lambda t, s: None, "forget the `return`"),
    ],
)
def test_check_function_recognises_generic_mistakes(wrong, words):
    assert words in failure(wrong, cases=[(0.01, 343.0)])


def test_check_function_recognises_values_in_the_wrong_order():
    # three steps forward, no invalid step: (3, 0)
    message = failure(
        lambda a, b: (0, 3), sensors.quadrature_decode, cases=[([0, 1, 1, 0], [0, 0, 1, 1])]
    )
    assert "wrong order" in message


class AlwaysEqual:
    def __eq__(self, other):
        return True

    def __ne__(self, other):
        return False

    def __float__(self):
        raise TypeError("no")


class BadRepr:
    def __repr__(self):
        raise RuntimeError("repr exploded")

    def __array__(self, *args, **kwargs):
        raise RuntimeError("array exploded")


class LyingArray(np.ndarray):
    def __eq__(self, other):
        return np.ones(np.shape(self), dtype=bool)

    def __sub__(self, other):
        return np.zeros(np.shape(self))


def _generator():
    yield 1.715


@pytest.mark.parametrize(
    "odd",
    [
        None,
        "1.715",
        AlwaysEqual(),
        BadRepr(),
        {"d": 1.715},
        {1.715},
        [1.715, 1.715],
        np.array([1.715]),
        np.array([[1.715]]),
        _generator(),
        object(),
        1.715j,
        np.array([9.0]).view(LyingArray),
        np.array(["1.715"]),
        [[1.0], [1.0, 2.0]],
    ],
    ids=lambda v: type(v).__name__,
)
def test_check_function_never_crashes_on_odd_return_values(odd):
    message = failure(lambda t, speed: odd, cases=[(0.01, 343.0)])
    assert "does not match the reference" in message


def test_check_function_compares_arrays_by_shape_and_reports_the_first_bad_index():
    def wrong(t, speed):
        d = tof_ok(t, speed)
        return d if np.ndim(d) == 0 else np.where(np.arange(d.size) == 2, 0.0, d)

    message = failure(wrong)
    assert "case 2 of 2" in message and "1 of 3 elements differ" in message
    assert "first at index 2" in message
    assert "expected an array of shape (1, 3), got an array of shape (3,)" in failure(
        lambda t, s: np.ravel(tof_ok(t, s)), cases=[(np.array([[1e-3, 2e-3, 3e-3]]), 3.0)]
    )
    assert "a scalar" in failure(lambda t, s: np.atleast_1d(tof_ok(t, s)), cases=[(0.01, 343.0)])
    assert "got a scalar" in failure(lambda t, s: 0.0, cases=[(np.array([1e-3, 2e-3]), 343.0)])


def test_check_function_matches_nan_and_signed_inf_positions():
    def ref(x):
        return np.array([np.nan, np.inf, -np.inf, 1.0]) * x

    grading.check_function(lambda x: np.array([np.nan, np.inf, -np.inf, 1.0]) * x, ref, [1.0])
    for wrong in (
        [0.0, np.inf, -np.inf, 1.0],
        [np.nan, -np.inf, -np.inf, 1.0],
        [np.nan, np.inf, -np.inf, np.nan],
        [np.nan, 1e308, -np.inf, 1.0],
    ):
        with pytest.raises(AssertionError):
            grading.check_function(lambda x, w=wrong: np.array(w), ref, [1.0], name="g")


def test_check_function_compares_integers_exactly_and_wants_integers():
    ref = sensors.quadrature_decode
    case = [([0, 1, 1, 0, 0], [0, 0, 1, 1, 0])]
    grading.check_function(lambda a, b: (np.int64(4), np.int64(0)), ref, case)
    assert "return an int" in failure(lambda a, b: (4.0, 0), ref, case)
    assert "expected 4, got 5" in failure(lambda a, b: (5, 0), ref, case)
    assert "bool" in failure(lambda a, b: (4, False), ref, case)


def test_check_function_compares_strings_exactly():
    grading.check_function(
        lambda n: ("exteroceptive", "active"), sensors.classify_sensor, ["sonar"]
    )

    class Sneaky(str):
        def __eq__(self, other):
            return True

        __hash__ = str.__hash__

    message = failure(lambda n: (Sneaky("x"), "active"), sensors.classify_sensor, ["sonar"])
    assert "expected 'exteroceptive', got 'x'" in message
    assert "expected the string" in failure(
        lambda n: (1, "active"), sensors.classify_sensor, ["sonar"]
    )


def test_check_function_accepts_a_tuple_or_attributes_for_a_dataclass_result():
    d = np.array([0.05, 0.1, 0.2])
    case = [(d, 1.5 / d**2 + 30)]

    @dataclass
    class Fit:
        a: float
        c: float

    grading.check_function(lambda d, r: (1.5, 30.0), calibration.fit_infrared, case)
    grading.check_function(lambda d, r: Fit(1.5, 30.0), calibration.fit_infrared, case)
    assert "a: expected 1.5" in failure(lambda d, r: (1.6, 30.0), calibration.fit_infrared, case)
    assert "expected 2 values (a, c)" in failure(
        lambda d, r: (1.5,), calibration.fit_infrared, case
    )
    assert "wrong order" in failure(lambda d, r: (30.0, 1.5), calibration.fit_infrared, case)
    assert "expected the tuple (a, c)" in failure(lambda d, r: 1.5, calibration.fit_infrared, case)


def test_check_function_compares_nested_arrays_of_a_dataclass_result():
    d = np.array([0.0, 0.1, 0.2, 0.9, 1.0])
    z = np.array([1.0, 2.0, 4.0, 8.0, 9.0])

    m = calibration.windowed_range_model(d, z, 0.25)  # the right answer, std's NaN -> 0

    def wrong(d, z, width):
        return m.edges, m.centres, m.mean, np.where(np.isnan(m.std), 0.0, m.std), m.count

    message = failure(wrong, calibration.windowed_range_model, cases=[(d, z, 0.25)])
    assert "std: 2 of 4 elements differ" in message


def test_check_function_reraises_not_implemented_error_unchanged():
    def stub(t, speed):
        raise NotImplementedError()

    with pytest.raises(NotImplementedError):
        grading.check_function(stub, sensors.tof_distance, TOF_CASES, name="f")


def test_check_function_reports_an_exception_of_the_student_as_a_failure():
    def crash(t, speed):
        return t / 0.0 if False else [][0]

    message = failure(crash)
    assert "raised an exception" in message and "IndexError" in message
    assert "expected: 1.715" in message


def test_check_function_sends_warnings_and_stderr_to_stdout(capsys):
    def noisy(t, speed):
        warnings.warn("careful", UserWarning, stacklevel=1)
        print("debug output", file=sys.stderr)
        with np.errstate(all="warn"):
            np.array([1.0]) / np.array([0.0])
        return tof_ok(t, speed)

    grading.check_function(noisy, sensors.tof_distance, TOF_CASES, name="noisy")
    out, err = capsys.readouterr()
    assert err == ""
    assert "UserWarning: careful" in out and "RuntimeWarning" in out
    assert "debug output" in out


def test_check_function_gives_each_side_its_own_copy_of_the_arguments(capsys):
    seen = []

    def mutating(t, speed):
        t[...] = 0.0
        return tof_ok(np.full_like(t, 1e-3), speed)

    def reference(t, speed):
        seen.append(t.copy())
        return sensors.tof_distance(t, speed)

    grading.check_function(mutating, reference, [(np.array([1e-3, 1e-3]), 343.0)], name="m")
    assert np.all(seen[0] == 1e-3)
    assert "changed its input" in capsys.readouterr().out


def test_check_function_accepts_keyword_and_single_argument_cases():
    grading.check_function(tof_ok, sensors.tof_distance, [{"t": 0.01, "speed": 343.0}])
    grading.check_function(lambda x: 331.3 + 0.606 * x, sensors.speed_of_sound, [20.0, 0.0])


def test_check_function_flags_a_broken_test_as_grading_error():
    with pytest.raises(GradingError):
        grading.check_function(tof_ok, sensors.tof_distance, [(-1.0, 343.0)], name="f")
    with pytest.raises(GradingError):
        grading.check_function(tof_ok, sensors.tof_distance, [], name="f")


def test_check_function_rejects_something_that_is_not_a_function():
    with pytest.raises(AssertionError, match="is not a function"):
        grading.check_function(None, sensors.tof_distance, TOF_CASES, name="tof_distance")


# ----------------------------------------------------------------------------- check_raises
def test_check_raises_passes_when_the_function_raises(capsys):
    def tof_strict(t, speed):
        if np.any(np.asarray(t) < 0):
            raise ValueError("t must be >= 0")
        return tof_ok(t, speed)

    grading.check_raises(tof_strict, (-1.0, 343.0), reference=sensors.tof_distance)
    assert "raised ValueError" in capsys.readouterr().out
    grading.check_raises(lambda x: {}[x], ("k",), (KeyError, ValueError), name="k")


def test_check_raises_fails_when_the_function_returns_or_raises_something_else():
    with pytest.raises(AssertionError, match="should raise ValueError, but returned -171.5"):
        grading.check_raises(tof_ok, (-1.0, 343.0), name="tof_distance")
    with pytest.raises(AssertionError, match="but raised TypeError"):
        grading.check_raises(lambda t, s: None + 1, (-1.0, 343.0), name="f")
    with pytest.raises(AssertionError, match=r"raise ValueError\("):
        grading.check_raises(tof_ok, (-1.0, 343.0), name="f")


def test_check_raises_lets_not_implemented_error_through():
    def stub(*args):
        raise NotImplementedError()

    with pytest.raises(NotImplementedError):
        grading.check_raises(stub, (-1.0, 343.0), name="f")


def test_check_raises_flags_a_reference_that_does_not_raise():
    with pytest.raises(GradingError, match="does not raise"):
        grading.check_raises(tof_ok, (1.0, 343.0), reference=sensors.tof_distance)


def test_check_raises_keeps_stderr_clean(capsys):
    def noisy(t, s):
        warnings.warn("hm", UserWarning, stacklevel=1)
        return 1.0

    with pytest.raises(AssertionError):
        grading.check_raises(noisy, (1.0, 1.0), name="noisy")
    assert capsys.readouterr().err == ""


# ----------------------------------------------------------------------------- check_signature
def test_check_signature_compares_names_order_and_defaults():
    def good(readings, value_range, axis=-1):
        return None

    def renamed(readings, range_, axis=-1):
        return None

    def default(readings, value_range, axis=0):
        return None

    grading.check_signature(good, sensors.precision)
    for bad in (renamed, default, lambda readings, value_range: None):
        with pytest.raises(AssertionError, match=r"must be `f\(readings, value_range, axis=-1\)`"):
            grading.check_signature(bad, sensors.precision, name="f")


# ----------------------------------------------------------------------------- delegation
def _delegation(student, cases=((0.01, 343.0),)) -> str:
    with pytest.raises(AssertionError) as info:
        grading.check_not_delegating(student, sensors.tof_distance, cases=list(cases))
    return str(info.value)


def test_check_not_delegating_passes_an_own_implementation(capsys):
    grading.check_not_delegating(tof_ok, sensors.tof_distance, cases=TOF_CASES)
    assert "does not refer to the robotsense library" in capsys.readouterr().out


def test_check_not_delegating_finds_a_call_through_the_module():
    def student(t, speed):
        return sensors.tof_distance(t, speed)

    message = _delegation(student)
    assert "sensors.tof_distance" in message and "robotsense.sensors" in message


def test_check_not_delegating_finds_the_full_package_path_and_an_alias():
    def full(t, speed):
        return robotsense.sensors.tof_distance(t, speed)

    def alias(t, speed):
        return imported_reference(t, speed)

    assert "robotsense.sensors.tof_distance" in _delegation(full)
    assert "the library's reference" in _delegation(alias)


def test_check_not_delegating_finds_an_import_inside_the_function():
    def student(t, speed):
        from robotsense.sensors import tof_distance

        return tof_distance(t, speed)

    assert "imports robotsense.sensors" in _delegation(student)


def test_check_not_delegating_looks_into_helpers_nested_functions_and_defaults():
    def helper(t, speed):
        return sensors.sonar_ranges(t)

    def via_helper(t, speed):
        return helper(t, speed)

    def nested(t, speed):
        def inner():
            return calibration.rms([t])

        return inner()

    def default(t, speed, _f=imported_reference):
        return _f(t, speed)

    reference = imported_reference

    def closure(t, speed):
        return reference(t, speed)

    assert "helper" in _delegation(via_helper) and "sonar_ranges" in _delegation(via_helper)
    assert "calibration.rms" in _delegation(nested)
    assert "default argument" in _delegation(default)
    assert "the library's reference" in _delegation(closure)


def test_check_not_delegating_finds_the_library_tables():
    def student(name):
        return sensors.SENSOR_CLASSES[name.lower()]

    table = sensors.SENSOR_CLASSES

    def by_name(name):
        return table[name.lower()]

    for func in (student, by_name):
        with pytest.raises(AssertionError, match="SENSOR_CLASSES"):
            grading.check_not_delegating(func, sensors.classify_sensor, cases=["sonar"])


def test_check_not_delegating_traps_dynamic_calls_at_run_time():
    def dynamic(t, speed):
        module = __import__("".join(["robot", "sense"]) + "".join([".", "sensors"]), fromlist=["x"])
        return getattr(module, "_".join(["tof", "distance"]))(t, speed)

    def swallowing(t, speed):
        try:
            return dynamic(t, speed)
        except Exception:
            return 0.0

    for func in (dynamic, swallowing):
        message = _delegation(func)
        assert "while running" in message and "robotsense.sensors.tof_distance" in message
    assert sensors.tof_distance(0.01, 343.0) == pytest.approx(1.715)  # restored
    assert sensors.sonar_ranges(0.01) == pytest.approx(1.7171)


def test_check_not_delegating_rejects_the_library_function_itself():
    with pytest.raises(AssertionError, match="library's own function"):
        grading.check_not_delegating(sensors.tof_distance, sensors.tof_distance)


def test_check_not_delegating_allows_numpy_math_and_the_grading_module():
    def student(t, speed):
        grading.Hint("x", lambda e, a: e)
        return float(np.linalg.norm([speed * t / 2])) + math.fsum([0.0])

    grading.check_not_delegating(student, sensors.tof_distance, cases=[(0.01, 343.0)])


def test_check_not_delegating_lets_not_implemented_error_through_and_ignores_others():
    def stub(t, speed):
        raise NotImplementedError()

    with pytest.raises(NotImplementedError):
        grading.check_not_delegating(stub, sensors.tof_distance, cases=[(0.01, 343.0)])
    grading.check_not_delegating(lambda t, s: 1 / 0, sensors.tof_distance, cases=[(1, 2)])


def test_check_not_delegating_survives_recursion():
    def countdown(n, speed=None):
        return 0 if n <= 0 else countdown(n - 1)

    grading.check_not_delegating(countdown, sensors.tof_distance, cases=[(3,)])


# ----------------------------------------------------------------------------- check_sampler
def normal_ok(var, size=None, rng=None):
    return rng.normal(0.0, math.sqrt(var), size=size)


def test_check_sampler_passes_a_correct_sampler(capsys):
    grading.check_sampler(normal_ok, distributions.sample_normal, args=(2.0,), name="s")
    from scipy import stats

    grading.check_sampler(
        normal_ok, args=(2.0,), cdf=stats.norm(0, math.sqrt(2)).cdf, mean=0.0, var=2.0, name="s"
    )
    out = capsys.readouterr().out
    assert "false-failure probability 0.001" in out and "KS" in out


def test_check_sampler_finds_a_standard_deviation_used_as_variance():
    def wrong(var, size=None, rng=None):
        return rng.normal(0.0, var, size=size)

    with pytest.raises(AssertionError, match="variance") as info:
        grading.check_sampler(wrong, distributions.sample_normal, args=(4.0,), name="s")
    assert "var²" in str(info.value)


def test_check_sampler_names_a_custom_hint_whose_moments_match():
    """A sum-of-12 sampler without the 1/2 has four times the variance: the hint says so."""

    def four_times(var, size=None, rng=None):
        return rng.normal(0.0, 2 * math.sqrt(var), size=size)

    hint = grading.Hint(
        "the sum of 12 uniforms needs the factor 1/2", lambda e, a: (e[0], 4 * e[1])
    )
    other = grading.Hint("never shown: wrong moments", lambda e, a: (e[0] + 10, e[1]))
    with pytest.raises(AssertionError, match="factor 1/2") as info:
        grading.check_sampler(
            four_times, distributions.sample_normal, args=(1.0,), name="s", hints=[other, hint]
        )
    assert "never shown" not in str(info.value)


def test_check_sampler_finds_the_wrong_shape_of_distribution():
    def uniform(var, size=None, rng=None):  # same mean and variance, not normal
        b = math.sqrt(3 * var)
        return rng.uniform(-b, b, size=size)

    with pytest.raises(AssertionError, match="Kolmogorov-Smirnov"):
        grading.check_sampler(uniform, distributions.sample_normal, args=(1.0,), name="s")


def test_check_sampler_requires_the_rng_argument_and_the_size():
    def global_state(var, size=None, rng=None):
        return np.random.normal(0.0, math.sqrt(var), size=size)  # noqa: NPY002 (the mistake)

    def no_size(var, size=None, rng=None):
        return rng.normal(0.0, math.sqrt(var), size=3)

    with pytest.raises(AssertionError, match="same seed"):
        grading.check_sampler(global_state, distributions.sample_normal, args=(1.0,))
    with pytest.raises(AssertionError, match="must return a scalar"):
        grading.check_sampler(no_size, distributions.sample_normal, args=(1.0,))


def test_check_sampler_finds_a_shifted_mean():
    def shifted(var, size=None, rng=None):
        return 0.2 + rng.normal(0.0, math.sqrt(var), size=size)

    with pytest.raises(AssertionError, match="sample mean"):
        grading.check_sampler(shifted, distributions.sample_normal, args=(1.0,))


def test_check_sampler_lets_not_implemented_error_through_and_needs_a_reference():
    def stub(var, size=None, rng=None):
        raise NotImplementedError()

    with pytest.raises(NotImplementedError):
        grading.check_sampler(stub, distributions.sample_normal, args=(1.0,))
    with pytest.raises(GradingError):
        grading.check_sampler(normal_ok, args=(1.0,))


def test_check_sampler_false_failure_rate_stays_below_the_stated_probability():
    """300 seeds at p_false = 0.1: a correct sampler fails at most ~0.1 of them
    (binomial(300, 0.1) exceeds 50 with probability < 1e-4; the run is deterministic)."""
    failures = 0
    for seed in range(300):
        try:
            grading.check_sampler(
                normal_ok,
                distributions.sample_normal,
                args=(1.5,),
                size=400,
                seed=seed,
                p_false=0.1,
                verbose=False,
            )
        except AssertionError:
            failures += 1
    assert failures <= 50


def test_check_function_explains_scalar_code_run_on_arrays():
    def with_math(t, speed):
        return math.fabs(speed * t / 2)

    def with_if(t, speed):
        if t < 0:
            raise ValueError("t must be >= 0")
        return speed * t / 2

    cases = [(np.array([1e-3, 2e-3]), 343.0)]
    assert "use the numpy function" in failure(with_math, cases=cases)
    assert "np.any/np.all" in failure(with_if, cases=cases)


def test_check_not_delegating_allows_what_the_task_allows():
    def uses_params(t, speed):
        return sensors.SonarParams().speed * t / 2  # the property calls speed_of_sound

    def delegates(t, speed):
        params = sensors.SonarParams()
        return sensors.tof_distance(t, params.speed)

    allow = [sensors, sensors.SonarParams]
    with pytest.raises(AssertionError, match="sensors.SonarParams"):
        grading.check_not_delegating(uses_params, sensors.tof_distance, cases=[(0.01, 1.0)])
    grading.check_not_delegating(
        uses_params, sensors.tof_distance, cases=[(0.01, 1.0)], allow=allow
    )
    with pytest.raises(AssertionError, match="robotsense.sensors.tof_distance"):
        grading.check_not_delegating(
            delegates, sensors.tof_distance, cases=[(0.01, 1.0)], allow=allow
        )


# ------------------------------------------------------- values that only pretend to be numbers
class FloatAlwaysEqual(float):
    """The right float, with comparisons that always hold."""

    def __eq__(self, other):
        return True

    def __ne__(self, other):
        return False

    __hash__ = float.__hash__


class Float64AlwaysEqual(np.float64):
    def __eq__(self, other):
        return True

    __hash__ = np.float64.__hash__


class RightArray(np.ndarray):
    """The right values in a numpy subclass that overrides comparison."""

    def __eq__(self, other):
        return np.ones(np.shape(self), dtype=bool)


class LazyArray:
    """Computes its values only when numpy converts it (e.g. by asking the library then)."""

    def __init__(self, *args):
        self.args = args

    def __array__(self, dtype=None, copy=None):
        return np.asarray(tof_ok(*self.args), dtype=dtype)


class LazyFloat:
    def __init__(self, value):
        self.value = value

    def __float__(self):
        return float(self.value)


class LazyIndex:
    def __init__(self, value):
        self.value = value

    def __index__(self):
        return self.value


ARRAY_CASE = [(np.array([1e-3, 2e-3]), 343.0)]


@pytest.mark.parametrize(
    ("returned", "cases", "words"),
    [
        (lambda t, s: FloatAlwaysEqual(tof_ok(t, s)), None, "a subclass of float"),
        (lambda t, s: Float64AlwaysEqual(tof_ok(t, s)), None, "a subclass of numpy.float64"),
        (lambda t, s: LazyFloat(tof_ok(t, s)), None, "an object of type LazyFloat"),
        (lambda t, s: LazyArray(t, s), None, "an object of type LazyArray"),
        (lambda t, s: LazyArray(t, s), ARRAY_CASE, "not a number or a numpy array"),
        (lambda t, s: tof_ok(t, s).view(RightArray), ARRAY_CASE, "a subclass of numpy.ndarray"),
        (lambda t, s: tof_ok(t, s) + 0j, ARRAY_CASE, "an array of complex numbers"),
        (lambda t, s: complex(tof_ok(t, s)), None, "the complex number"),
        (lambda t, s: np.array(tof_ok(t, s), dtype=object), ARRAY_CASE, "dtype=object"),
        (lambda t, s: [LazyFloat(x) for x in tof_ok(t, s)], ARRAY_CASE, "a list holding"),
    ],
    ids=[
        "float-subclass",
        "float64-subclass",
        "__float__",
        "__array__-scalar",
        "__array__-array",
        "ndarray-subclass",
        "complex-array",
        "complex",
        "object-array",
        "list-of-objects",
    ],
)
def test_check_function_refuses_objects_that_only_pretend_to_be_numbers(returned, cases, words):
    """Right values in disguise fail too: no code of the returned object decides a grade."""
    message = failure(returned, cases=[(0.01, 343.0)] if cases is None else cases)
    assert "does not match the reference" in message
    assert words in message, message


def test_check_function_refuses_a_bool_for_a_number():
    def one(x):
        return np.ones(np.shape(x)) if np.ndim(x) else 1.0

    for returned, words in [
        (True, "the bool True"),
        (np.True_, "the bool True"),
        (np.array([True, True]), "an array of bools"),
    ]:
        case = [np.zeros(2)] if np.ndim(returned) else [0.0]
        message = failure(lambda x, r=returned: r, one, cases=case)
        assert words in message, message
    grading.check_function(lambda x: 1, one, [0.0])  # an int is a number
    grading.check_function(lambda x: np.array([1, 1]), one, [np.zeros(2)])
    # a list of floats has the values of the array (exact_types=False: values only)
    grading.check_function(lambda x: [1.0, 1.0], one, [np.zeros(2)], exact_types=False)


@pytest.mark.parametrize(
    ("returned", "words"),
    [
        (lambda x: [1.0, 1.0], "returned: a list"),  # a list where an array is due
        (lambda x: np.ones((1, 2))[0].tolist(), "returned: a list"),
        (lambda x: (1.0, 1.0), "returned: a tuple (float, float)"),
    ],
)
def test_check_function_wants_the_kind_of_result_the_reference_returns(returned, words):
    """Values that match in the wrong container fail, by default (exact_types)."""
    message = failure(returned, lambda x: np.ones(2), cases=[np.zeros(2)])
    assert "the wrong type" in message and words in message, message
    assert "expected: a numpy array" in message


def test_exact_types_tell_a_0d_array_and_a_list_from_a_float_and_a_tuple():
    pair = lambda x: (1.0, 2.0)  # noqa: E731
    for wrong, words in [
        (lambda x: [1.0, 2.0], "returned: a list"),
        (lambda x: (np.array(1.0), 2.0), "returned: a tuple (numpy array, float)"),
    ]:
        message = failure(wrong, pair, cases=[0.0])
        assert words in message and "expected: a tuple (float, float)" in message, message
    grading.check_function(lambda x: (1, 2.0), pair, [0.0])  # an int is a number
    assert grading.result_kind(np.float64(1.0)) == "float"
    assert grading.result_kind(np.array(1.0)) == "numpy array"
    assert grading.result_kind((True, np.int64(2), "a")) == ("bool", "int", "str")


def test_check_function_refuses_integers_that_only_pretend():
    ref, case = sensors.quadrature_decode, [([0, 1, 1, 0], [0, 0, 1, 1])]  # (3, 0)
    grading.check_function(lambda a, b: (np.int64(3), np.array(0)), ref, case, exact_types=False)
    message = failure(lambda a, b: (LazyIndex(3), 0), ref, case)
    assert "expected the integer 3, got an object of type LazyIndex" in message


def test_check_function_reads_what_a_tuple_or_list_really_holds():
    class Shifty(tuple):
        def __iter__(self):
            return iter((3, 0))

        def __len__(self):
            return 2

        def __getitem__(self, i):
            return (3, 0)[i]

    ref, case = sensors.quadrature_decode, [([0, 1, 1, 0], [0, 0, 1, 1])]
    assert "expected 3, got 9" in failure(lambda a, b: Shifty((9, 9)), ref, case)
    assert "got 3 values" in failure(lambda a, b: Shifty((3, 0, 0)), ref, case)


def test_check_function_reads_stored_fields_of_a_dataclass_result_not_properties():
    d = np.array([0.05, 0.1, 0.2])
    case = [(d, 1.5 / d**2 + 30)]

    @dataclass(slots=True)
    class Slotted:
        a: float
        c: float

    class Computed:
        @property
        def a(self):
            return 1.5

        @property
        def c(self):
            return 30.0

    grading.check_function(lambda d, r: Slotted(1.5, 30.0), calibration.fit_infrared, case)
    message = failure(lambda d, r: Computed(), calibration.fit_infrared, case)
    assert "computes 'a' (property) instead of storing it" in message


def test_check_sampler_refuses_lazy_samples():
    def lazy(var, size=None, rng=None):
        samples = rng.normal(0.0, math.sqrt(var), size=size)
        return LazyFloat(samples) if size is None else LazyArray(samples, 2.0)

    with pytest.raises(AssertionError, match="an object of type LazyFloat"):
        grading.check_sampler(lazy, distributions.sample_normal, args=(1.0,), name="s")


# ------------------------------------------------------- the grader's own frames and the reference
def test_check_function_gives_no_expected_value_to_find_in_its_frames():
    def peeking(t, speed):
        frame = sys._getframe(1)
        while frame is not None:
            if "expected" in frame.f_locals:
                return frame.f_locals["expected"]
            frame = frame.f_back
        return 0.0

    assert "does not match the reference" in failure(peeking)


def test_check_function_traps_the_reference_found_in_its_frames():
    def calling(t, speed):
        frame = sys._getframe(1)
        while frame is not None:
            if callable(frame.f_locals.get("reference")):
                return frame.f_locals["reference"](t, speed)
            frame = frame.f_back
        return 0.0

    message = failure(calling)
    assert "called the library function robotsense.sensors.tof_distance" in message
    assert sensors.tof_distance(0.01, 343.0) == pytest.approx(1.715)  # restored


def test_check_function_runs_the_reference_on_inputs_the_student_cannot_change():
    def changing(t, speed):
        frame = sys._getframe(1)
        while frame is not None:
            case = frame.f_locals.get("case")
            if isinstance(case, tuple) and isinstance(case[0], np.ndarray):
                case[0][...] = 0.0  # the grader's copy: now the expected value is 0 too
            frame = frame.f_back
        return np.zeros_like(t)

    message = failure(changing, cases=ARRAY_CASE)
    assert "2 of 2 elements differ" in message


def test_check_function_refuses_a_function_that_uses_the_library():
    def delegating(t, speed):
        return sensors.tof_distance(t, speed)

    def hidden(t, speed):
        module = __import__("".join(["robot", "sense"]) + ".sensors", fromlist=["x"])
        return getattr(module, "tof_" + "distance")(t, speed)

    message = failure(delegating)
    assert "must not use the robotsense library" in message and "sensors.tof_distance" in message
    assert "called the library function robotsense.sensors.tof_distance" in failure(hidden)
    assert "library's own function" in failure(sensors.tof_distance)


def test_check_function_allows_what_the_task_allows():
    def uses_params(t, speed):
        return sensors.SonarParams().speed * t / 2

    with pytest.raises(AssertionError, match="must not use the robotsense library"):
        grading.check_function(uses_params, sensors.tof_distance, [(0.01, 343.42)], rtol=1e-2)
    grading.check_function(
        uses_params,
        sensors.tof_distance,
        [(0.01, 343.42)],
        rtol=1e-2,
        allow=[sensors, sensors.SonarParams],
    )


def test_check_raises_traps_the_reference():
    def asking(t, speed):
        frame = sys._getframe(1)
        while "reference" not in frame.f_locals:
            frame = frame.f_back
        return frame.f_locals["reference"](t, speed)

    with pytest.raises(AssertionError, match="called the library function"):
        grading.check_raises(asking, (-1.0, 343.0), reference=sensors.tof_distance, name="f")


# ----------------------------------------------------------------------------- what students see
def shown(exc: BaseException) -> list[str]:
    """The lines IPython shows for ``exc`` (its ``_render_traceback_``), ANSI codes removed."""
    import re

    assert hasattr(exc, "_render_traceback_"), "no display: IPython would print the frames"
    return [re.sub(r"\x1b\[[0-9;]*m", "", line) for line in exc._render_traceback_()]


def long_wrong(t, speed):
    return np.asarray(t, dtype=float) * np.asarray(speed, dtype=float)  # not halved


def test_failure_shows_the_message_first_in_at_most_15_short_lines():
    t = np.linspace(0.001, 0.2, 400).reshape(20, 20)
    speeds = np.linspace(330.0, 350.0, 20)
    with pytest.raises(AssertionError) as info:
        grading.check_function(
            long_wrong,
            sensors.tof_distance,
            [(t, speeds)],
            name="tof_distance",
            hints=[Hint("the time of flight is the round trip: halve it", lambda e, a: 2 * e)],
        )
    lines = shown(info.value)
    assert type(info.value) is AssertionError  # nbgrader and the banks see an AssertionError
    assert lines[0] == "tof_distance: case 1 of 1 does not match the reference."
    assert len(lines) <= grading.DISPLAY_LINES
    assert max(len(line) for line in lines) <= grading.DISPLAY_WIDTH
    text = "\n".join(lines)
    assert "hint:     the time of flight is the round trip: halve it" in text
    assert "problem:" in text and "expected:" in text and "returned:" in text
    assert "robotsense/grading" not in text and "Traceback" not in text  # no grader frame
    assert str(info.value).count("\n") == 5  # the message itself: one line per field


def test_display_lines_wraps_without_losing_words_and_caps_the_count():
    message = "f: case 1 of 1 does not match.\n  hint:     " + " ".join(["word"] * 60)
    lines = grading.display_lines(message)
    assert all(len(line) <= grading.DISPLAY_WIDTH for line in lines)
    assert " ".join(" ".join(lines[1:]).split()) == "hint: " + " ".join(["word"] * 60)
    assert all(line.startswith(" " * 12) for line in lines[2:])  # aligned under the value
    many = "\n".join(f"  line {i}" for i in range(40))
    assert len(grading.display_lines(many)) == grading.DISPLAY_LINES


def test_failure_of_a_raising_function_names_the_students_line():
    def tof_distance(t, speed):
        readings = [t]
        return readings[3] * speed

    with pytest.raises(AssertionError) as info:
        grading.check_function(tof_distance, sensors.tof_distance, TOF_CASES)
    text = "\n".join(shown(info.value))
    assert "raised:   IndexError" in text
    assert "where:    line" in text and "return readings[3] * speed" in text


def test_unanswered_task_shows_one_short_sentence_and_keeps_its_type():
    def tof_distance(t, speed):
        raise NotImplementedError()

    with pytest.raises(NotImplementedError) as info:
        grading.check_function(tof_distance, sensors.tof_distance, TOF_CASES)
    lines = shown(info.value)
    assert lines[0].startswith("NotImplementedError: tof_distance is not written yet")
    assert len(lines) <= 3 and max(map(len, lines)) <= grading.DISPLAY_WIDTH


def test_every_checker_shows_its_failures_without_frames():
    def no_raise(t, speed):
        return 0.0

    def renamed(time, speed):
        return 0.0

    calls = [
        lambda: grading.check_raises(no_raise, (-1.0, 343.0), name="tof_distance"),
        lambda: grading.check_signature(renamed, sensors.tof_distance, name="tof_distance"),
        lambda: grading.check_not_delegating(sensors.tof_distance, sensors.tof_distance),
        lambda: grading.check_sampler(
            lambda var, size=None, rng=None: np.zeros(size), args=(1.0,), mean=0.0, var=1.0
        ),
    ]
    for call in calls:
        with pytest.raises(AssertionError) as info:
            call()
        lines = shown(info.value)
        assert len(lines) <= grading.DISPLAY_LINES and max(map(len, lines)) <= 79, lines


def test_ipython_shows_the_message_and_no_frames(tmp_path):
    """In a real IPython shell (what JupyterLab's kernel runs) a failing check prints the
    message only."""
    import subprocess

    code = (
        "from IPython.core.interactiveshell import InteractiveShell\n"
        "shell = InteractiveShell.instance()\n"
        "shell.run_cell('''\n"
        "import numpy as np\n"
        "from robotsense import grading, sensors\n"
        "def tof_distance(t, speed):\n"
        "    return t * speed\n"
        "grading.check_function(tof_distance, sensors.tof_distance, [(0.01, 343.0)])\n"
        "''')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    import re

    out = re.sub(r"\x1b\[[0-9;]*m", "", out).strip()
    assert out.startswith("tof_distance: case 1 of 1 does not match the reference."), out
    assert "robotsense/grading" not in out and "Traceback" not in out and "Cell In" not in out
    assert len(out.splitlines()) <= 15


def test_passing_output_has_no_memory_addresses(capsys):
    def draw(rng, n):
        return float(n)

    grading.check_function(draw, draw.__call__, [(np.random.default_rng(1), 2)], name="draw")
    out = capsys.readouterr().out
    assert "Generator(PCG64)" in out and "0x" not in out


def test_sampler_hint_for_the_variance_passed_as_numpys_scale():
    def scale_is_var(var, size=None, rng=None):
        return rng.normal(0.0, var, size=size)  # numpy's scale is a standard deviation

    with pytest.raises(AssertionError) as info:
        grading.check_sampler(scale_is_var, args=(4.0,), mean=0.0, var=4.0, name="s")
    text = " ".join(str(info.value).split())
    assert "did you pass the variance where a standard deviation is expected" in text
    assert "treat a standard deviation as the variance" not in text


def test_sampler_hint_for_a_standard_deviation_passed_as_the_variance():
    def std_as_var(var, size=None, rng=None):
        b2 = math.sqrt(var)  # a standard deviation handed on as if it were the variance
        return rng.normal(0.0, math.sqrt(b2), size=size)

    with pytest.raises(AssertionError) as info:
        grading.check_sampler(std_as_var, args=(4.0,), mean=0.0, var=4.0, name="s")
    text = " ".join(str(info.value).split())
    assert "did you pass a standard deviation where a variance is expected" in text


def test_generic_hints_name_the_mistake_in_the_right_direction():
    def sigma(x):
        return 2.0 * x

    def returns_variance(x):
        return (2.0 * x) ** 2

    def returns_std(x):
        return math.sqrt(2.0 * x)

    text = failure(returns_variance, sigma, cases=[(3.0,)])
    assert "did you compute a variance where a standard deviation is expected" in text
    text = failure(returns_std, sigma, cases=[(8.0,)])
    assert "did you compute a standard deviation where a variance is expected" in text


# ----------------------------------------------------------------------------- the package
#: Every name the single-module robotsense.grading defined (private ones included: tests,
#: the trusted grader and the hostile cases use some of them through the package).
OLD_MODULE_NAMES = (
    "_LIBRARY _GRADING _COURSE _MAX_REPR GradingError DelegationTrap Hint _plain _show "
    "_call_text _split_case _name_of DISPLAY_WIDTH DISPLAY_LINES _FIELD_LINES _LABEL _RED "
    "_RESET _wrap_line _cut display_lines _student_line _render _show_as_message "
    "_student_facing _quiet _report_warnings _call _call_reference _require_callable "
    "_Mismatch _as_float_array _NUMPY_KINDS _plain_items _not_real _plain_int _stored_field "
    "_dataclass_fields _shape_text _numbers_text _compare _matches _generic_hints _find_hint "
    "_EXCEPTION_HINTS _exception_hint _changed_inputs _snapshot _restore _trapped_text "
    "_advice _source_view _refuse_library result_kind _number_kind _kind_text check_function "
    "check_raises _parameters_text check_signature _is_library_module_name _unwrap "
    "_DATA_TYPES _library_data _Scanner _Chain _qualified _make_trap_code _library_trapped "
    "check_not_delegating check_sampler"
).split()


def test_every_name_of_the_former_module_is_importable_from_the_package():
    missing = [n for n in OLD_MODULE_NAMES if not hasattr(grading, n)]
    assert not missing, f"no longer in robotsense.grading: {missing}"
    assert grading._GRADING == "robotsense.grading"
    assert (grading.DISPLAY_WIDTH, grading.DISPLAY_LINES, grading._MAX_REPR) == (79, 15, 400)


def test_the_public_names_say_robotsense_grading_as_their_module():
    for name in (*grading.__all__, "display_lines"):
        assert getattr(grading, name).__module__ == "robotsense.grading", name
    import pickle

    hint = pickle.loads(pickle.dumps(Hint("m", len)))
    assert type(hint) is Hint and hint.message == "m"


def test_the_packages_modules_are_grading_code_not_the_library():
    import pkgutil

    names = [m.name for m in pkgutil.iter_modules(grading.__path__, "robotsense.grading.")]
    assert "robotsense.grading.compare" in names and len(names) >= 8
    for name in ["robotsense.grading", *names]:
        assert not grading._is_library_module_name(name), name
    assert grading._is_library_module_name("robotsense.sensors")
    assert not grading._is_library_module_name("robotsense.course.trusted")
    assert grading._is_library_module_name("robotsense.gradingx")  # not the package: library


def test_the_whole_library_trap_leaves_every_grading_function_working():
    with grading._library_trapped([], whole_library=True):
        assert grading._compare(1.0, 1.0, 0.0, 0.0) is None
        assert grading.display_lines("a") == ["a"]
        with pytest.raises(grading.DelegationTrap, match="robotsense.sensors.tof_distance"):
            sensors.tof_distance(0.01, 343.0)
    assert sensors.tof_distance(0.01, 343.0) == pytest.approx(1.715)


def test_a_library_closure_is_replaced_by_a_stand_in_the_trusted_grader_recognises(
    monkeypatch,
):
    import types

    module = types.ModuleType("robotsense._fake_closure")

    def make():
        factor = 2.0

        def double(x):
            return factor * x

        return double

    double = make()
    double.__module__ = module.__name__
    module.double = double
    monkeypatch.setitem(sys.modules, module.__name__, module)
    with grading._library_trapped([], whole_library=True):
        stand_in = module.double
        assert stand_in is not double
        # robotsense.course.trusted._trapped_library reads these two attributes
        assert (stand_in.__module__, stand_in.__name__) == ("robotsense.grading", "stand_in")
        with pytest.raises(grading.DelegationTrap, match="make.<locals>.double"):
            stand_in(1.0)
    assert module.double is double and module.double(1.0) == 2.0


def test_run_student_turns_a_trapped_call_into_a_failure_and_passes_the_stub_on():
    def calls_reference(t):
        return sensors.tof_distance(t, 343.0)

    def unanswered(t):
        raise NotImplementedError()

    run = grading._run_student
    with pytest.raises(AssertionError, match="called the library function"):
        run(lambda: calls_reference(0.01), name="f", call="f(0.01)", trapped=[sensors.tof_distance])
    with pytest.raises(NotImplementedError):
        run(lambda: unanswered(0.01), name="f", call="f(0.01)")
    stub = run(lambda: unanswered(0.01), name="f", call="f(0.01)", unanswered_ok=True)
    assert isinstance(stub.raised, NotImplementedError) and stub.returned is None
    failed = run(lambda: 1 / 0, name="f", call="f()")
    assert isinstance(failed.raised, ZeroDivisionError)
    with pytest.raises(ZeroDivisionError):
        run(lambda: 1 / 0, name="f", call="f()", catch=(ValueError,))
    done = run(lambda: np.log(np.zeros(1)), name="f", call="f()")
    assert done.raised is None and done.returned[0] == -np.inf
    assert [w.category for w in done.caught] == [RuntimeWarning]


def test_compare_tries_the_comparers_in_the_order_of_its_table(monkeypatch):
    # a bool is compared as a bool (before int), a dataclass as its fields (before tuple)
    assert "(a bool)" in grading._compare(True, 1, 0.0, 0.0).problem
    assert grading._compare(calibration.InfraredFit(1.0, 2.0), (1.0, 2.0), 0.0, 0.0) is None
    from robotsense.grading import compare

    table = compare._COMPARERS
    assert [c.__name__ for _, c in table] == [
        "_compare_dataclass",
        "_compare_sequence",
        "_compare_str",
        "_compare_none",
        "_compare_bool",
        "_compare_int",
    ]
    # with int before bool, 1 would pass for True: the first assertion catches that order
    monkeypatch.setattr(compare, "_COMPARERS", (table[5], *table[:5]))
    assert grading._compare(True, 1, 0.0, 0.0) is None


def test_the_location_of_a_student_error_skips_every_module_of_the_package():
    def broken(t, speed=343.0):
        return grading.display_lines(None)  # fails inside robotsense/grading/messages.py

    with pytest.raises(AssertionError) as info:
        grading.check_function(broken, sensors.tof_distance, [(0.01, 343.0)], name="broken")
    text = "\n".join(shown(info.value))
    assert "where:    line" in text and "of broken: return grading.display_lines(None)" in text
    assert "display_lines" in text.split("where:")[1]
