"""The checker of random samplers: :func:`check_sampler`.

The checks, in order: the shapes for ``size=None`` (a scalar), an int and a tuple; that
the samples come from the ``rng`` argument (the same seed gives the same samples, another
seed others; no global random state); that all samples are finite; then, on ``size``
samples drawn with ``numpy.random.default_rng(seed)``:

- the sample mean: ``|x̄ − μ| <= z σ / sqrt(n)``;
- the sample variance: ``|s² − σ²| <= z sqrt((μ4 − σ⁴) / n)`` (normal approximation,
  ``μ4`` the fourth central moment, estimated from a large reference sample or the
  student's sample); where μ or σ² are estimated from ``20 n`` reference samples,
  their sampling variance is added (``1/n`` becomes ``1/n + 1/(20 n)``);
- a Kolmogorov–Smirnov test against ``cdf`` (one-sample) or, without ``cdf``, against
  ``reference`` samples (two-sample).

The false-failure probability ``p_false`` is the probability that a correct sampler
fails these tests for a random seed; it is split evenly (Bonferroni) between the
tests, so each uses level ``p_false / k``. With the fixed seed the outcome is
deterministic.

Seven phases, one function each: the arguments of the check, the shapes, the use of the
``rng`` argument, the sample of the statistical tests, the target moments, a hint for the
moments a typical mistake gives, and the tests (mean and variance, Kolmogorov-Smirnov).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .calling import _quiet, _require_callable, _run_student
from .compare import _as_float_array, _not_real
from .core import GradingError, Hint, _name_of
from .messages import _report_warnings, _shape_text, _show, _student_facing


@_student_facing
def check_sampler(
    student: Callable,
    reference: Callable | None = None,
    *,
    args: tuple = (),
    kwargs: Mapping[str, Any] | None = None,
    name: str | None = None,
    cdf: Callable[[np.ndarray], np.ndarray] | None = None,
    mean: float | None = None,
    var: float | None = None,
    size: int = 4000,
    seed: int = 2024,
    p_false: float = 1e-3,
    hints: Sequence[Hint] = (),
    verbose: bool = True,
) -> None:
    """Check a random sampler ``student(*args, size=..., rng=..., **kwargs)`` statistically.

    The shapes, the use of the ``rng`` argument, finite samples, then the sample mean and
    variance and a Kolmogorov–Smirnov test, at a total false-failure probability
    ``p_false`` (the tests and their thresholds: :mod:`robotsense.grading.sampler`).

    Parameters
    ----------
    student : callable
        The student's sampler.
    reference : callable, optional
        The reference sampler (same call convention); gives μ, σ², μ4 and the
        two-sample KS test where ``mean``, ``var`` or ``cdf`` are not given.
    args, kwargs :
        Arguments of the distribution (e.g. ``(var,)``).
    cdf : callable, optional
        The exact cumulative distribution function.
    mean, var : float, optional
        The exact mean and variance.
    size : int
        Number of samples of the statistical tests (>= 100).
    seed : int
    p_false : float
        Total false-failure probability, in (0, 0.5).
    hints : sequence of Hint
        Typical mistakes of this sampler, tried in order when the mean or the variance
        test fails: ``transform(expected, args)`` gets ``expected = (mean, var)`` of the
        correct distribution and ``args`` (the positional arguments of the sampler) and
        returns the ``(mean, var)`` the mistaken sampler has. Its message is shown if the
        sample moments pass the two tests against these moments instead (same levels;
        the fourth moment is scaled as for a rescaled distribution). The built-in hints
        (a standard deviation used as variance, or the reverse) are tried after them.

    Raises
    ------
    AssertionError
        Naming the failed check, its statistic and threshold, and a hint (variance vs
        standard deviation, shifted mean, or one of ``hints``).
    GradingError
        If neither a reference nor enough exact moments are given.
    """
    __tracebackhide__ = True  # IPython and pytest show the student's frames only
    from scipy import stats  # local import: only the later chapters need scipy here

    name = _name_of(student, name)
    _require_callable(student, name)
    sampling = _Sampling(student, reference, name, args, dict(kwargs or {}))
    _check_sampler_arguments(reference, mean, var, size, p_false)
    _check_shapes(sampling, seed)
    _check_uses_rng(sampling, seed)
    x = _statistics_sample(sampling, size, seed)
    ref = _reference_sample(sampling, 20 * size, seed + 1000)
    target = _target_moments(x, ref, mean, var, 20 * size)
    level = p_false / (3 if (cdf is not None or ref is not None) else 2)  # Bonferroni
    z = float(stats.norm.isf(level / 2))
    hint = _moments_hint(x, target, z, hints, args)
    _check_moments(name, x, target, level, z, hint)
    result = _check_distribution(name, x, ref, cdf, level)
    if verbose:
        print(
            f"ok: {name} passes the shape, rng, mean, variance"
            f"{' and KS' if result is not None else ''} checks on {x.size} samples "
            f"(false-failure probability {p_false:g})."
        )


def _check_sampler_arguments(
    reference: Callable | None, mean: float | None, var: float | None, size: int, p_false: float
) -> None:
    if not 0 < p_false < 0.5:
        raise GradingError("grader error: p_false must be in (0, 0.5)")
    if size < 100:
        raise GradingError("grader error: size must be >= 100")
    if reference is None and (mean is None or var is None):
        raise GradingError("grader error: check_sampler needs a reference or mean and var")


def _sample(func: Callable, args: Any, kwargs: Mapping[str, Any], n: Any, s: int) -> Any:
    __tracebackhide__ = True  # noqa: F841 - IPython and pytest show the student's frames only
    return func(*copy.deepcopy(args), size=n, rng=np.random.default_rng(s), **copy.deepcopy(kwargs))


@dataclasses.dataclass(frozen=True)
class _Sampling:
    """The sampler under test, its reference and the arguments of the distribution."""

    student: Callable
    reference: Callable | None
    name: str
    args: Any
    kwargs: Mapping[str, Any]

    def draw(self, func: Callable, n: Any, s: int, who: str) -> tuple[Any, str]:
        """``func``'s samples for ``size=n`` and ``rng=default_rng(s)``, and the call as
        text; ``who`` is ``"student"`` (the reference trapped, warnings reported) or
        ``"reference"`` (a failure is the grader's)."""
        args, kwargs = self.args, self.kwargs
        shown = [_show(a, 60) for a in args] + [f"{k}={_show(v, 60)}" for k, v in kwargs.items()]
        call = f"{self.name}({', '.join([*shown, f'size={n!r}', f'rng=default_rng({s})'])})"
        trapped = [self.reference] if who == "student" and self.reference is not None else []
        run = _run_student(
            functools.partial(_sample, func, args, kwargs, n, s),
            name=self.name,
            call=call,
            trapped=trapped,
        )
        exc = run.raised
        if exc is not None:
            if who == "reference":
                raise GradingError(f"grader error: the reference raised {exc!r}") from exc
            raise AssertionError(f"{self.name}: {call} raised {type(exc).__name__}: {exc}") from exc
        if who == "student":
            _report_warnings(self.name, run.caught, call)
        return run.returned, call


def _check_shapes(sampling: _Sampling, seed: int) -> None:
    """``size=None`` gives a scalar, an int a vector, a tuple an array of that shape."""
    name = sampling.name
    for n, shape in ((None, ()), (5, (5,)), ((2, 3), (2, 3))):
        out, call = sampling.draw(sampling.student, n, seed, "student")
        problem = _not_real(out)
        arr = _as_float_array(out) if problem is None else None
        if arr is None or arr.shape != shape:
            got = (problem or "not numbers") if arr is None else _shape_text(arr.shape)
            raise AssertionError(
                f"{name}: {call} must return {_shape_text(shape)}, got {got} "
                f"({_show(out, 120)})\n  hint:     pass `size` on to the rng's methods"
            )


def _check_uses_rng(sampling: _Sampling, seed: int) -> None:
    """The same seed gives the same samples, another seed others (no global state)."""
    name = sampling.name
    first, call = sampling.draw(sampling.student, 50, seed, "student")
    second, _ = sampling.draw(sampling.student, 50, seed, "student")
    other, _ = sampling.draw(sampling.student, 50, seed + 1, "student")
    for out in (first, second, other):
        problem = _not_real(out)
        if problem is not None or _as_float_array(out) is None:
            raise AssertionError(f"{name}: {call} must return numbers, got {problem or _show(out)}")
    a, b, c = (np.asarray(_as_float_array(x)) for x in (first, second, other))
    if not np.array_equal(a, b):
        raise AssertionError(
            f"{name}: two calls with the same seed, {call}, gave different samples.\n"
            "  hint:     draw every random number from the `rng` argument "
            "(rng.uniform, rng.normal, ...), never from np.random.* or the random module"
        )
    if np.array_equal(a, c):
        raise AssertionError(
            f"{name}: calls with different seeds gave the same samples: the samples do "
            "not come from the `rng` argument"
        )


def _statistics_sample(sampling: _Sampling, size: int, seed: int) -> np.ndarray:
    """The student's ``size`` samples of the statistical tests, all finite."""
    x_raw, call = sampling.draw(sampling.student, size, seed, "student")
    x = _as_float_array(x_raw) if _not_real(x_raw) is None else None
    if x is None or x.shape != (size,) or not np.all(np.isfinite(x)):
        raise AssertionError(f"{sampling.name}: {call} must return {size} finite numbers")
    return x


def _reference_sample(sampling: _Sampling, n: int, seed: int) -> np.ndarray | None:
    """``n`` samples of the reference (None without one), for its moments and the KS test."""
    if sampling.reference is None:
        return None
    ref_raw, _ = sampling.draw(sampling.reference, n, seed, "reference")
    return np.asarray(ref_raw, dtype=float).ravel()


@dataclasses.dataclass(frozen=True)
class _Moments:
    """The moments the sample is tested against, and the spread factors of the tests."""

    mu: float
    sigma2: float
    mu4: float
    spread_mean: float  # 1/n, plus 1/n_ref where the mean is estimated from the reference
    spread_var: float


def _target_moments(
    x: np.ndarray, ref: np.ndarray | None, mean: float | None, var: float | None, n_ref: int
) -> _Moments:
    """The exact moments where given, else those of the reference's ``n_ref`` samples."""
    n = x.size
    pool = ref if ref is not None else x
    mu = float(mean) if mean is not None else float(np.mean(pool))
    sigma2 = float(var) if var is not None else float(np.var(pool))
    mu4 = float(np.mean((pool - mu) ** 4))
    # an estimated reference moment adds its own sampling variance to the difference
    spread_mean = 1 / n + (1 / n_ref if mean is None else 0.0)
    spread_var = 1 / n + (1 / n_ref if var is None else 0.0)
    return _Moments(mu, sigma2, mu4, spread_mean, spread_var)


def _moments_hint(
    x: np.ndarray, target: _Moments, z: float, hints: Sequence[Hint], args: Any
) -> str:
    """The hint line for the sample's moments: a task's hint whose moments the sample
    matches, else the variance used as a standard deviation or the reverse, else ``""``."""
    sigma2, mu4 = target.sigma2, target.mu4
    xbar, s2 = float(np.mean(x)), float(np.var(x))
    hint_var = ""
    if (
        sigma2 > 0
        and math.isclose(s2, sigma2**2, rel_tol=0.1)
        and not math.isclose(sigma2, 1.0, rel_tol=0.2)
    ):
        hint_var = (
            "  hint:     the sample variance is about var²: did you pass the variance "
            "where a standard deviation is expected (numpy's `scale` is sqrt(var))?"
        )
    elif (
        sigma2 > 0
        and math.isclose(s2, math.sqrt(sigma2), rel_tol=0.1)
        and not math.isclose(sigma2, 1.0, rel_tol=0.2)
    ):
        hint_var = (
            "  hint:     the sample variance is about sqrt(var): did you pass a standard "
            "deviation where a variance is expected?"
        )
    for hint in hints:
        try:
            with _quiet():
                wrong = hint.transform((target.mu, sigma2), copy.deepcopy(args))
            mu_w, var_w = (float(v) for v in wrong)
        except Exception:  # noqa: BLE001 - a hint that does not apply to this case
            continue
        if not (math.isfinite(mu_w) and math.isfinite(var_w) and var_w >= 0):
            continue
        mu4_w = mu4 * (var_w / sigma2) ** 2 if sigma2 > 0 else 3 * var_w**2
        near_mean = abs(xbar - mu_w) <= z * math.sqrt(var_w * target.spread_mean) + 1e-12
        near_var = (
            abs(s2 - var_w) <= z * math.sqrt(max(mu4_w - var_w**2, 0.0) * target.spread_var) + 1e-12
        )
        if near_mean and near_var:
            hint_var = f"  hint:     {hint.message}"
            break
    return hint_var


def _check_moments(
    name: str, x: np.ndarray, target: _Moments, level: float, z: float, hint_var: str
) -> None:
    """The sample mean and variance within ``z`` standard errors of the target's."""
    mu, sigma2, n = target.mu, target.sigma2, x.size
    xbar, s2 = float(np.mean(x)), float(np.var(x))
    bound_mean = z * math.sqrt(sigma2 * target.spread_mean) if sigma2 > 0 else 1e-12
    if abs(xbar - mu) > bound_mean:
        raise AssertionError(
            f"{name}: the sample mean of {n} samples is {xbar:.6g}, expected {mu:.6g} "
            f"± {bound_mean:.3g} (false-failure probability of this test {level:.1e})"
            + ("\n" + hint_var if hint_var else "")
        )
    bound_var = z * math.sqrt(max(target.mu4 - sigma2**2, 0.0) * target.spread_var) + 1e-12
    if abs(s2 - sigma2) > bound_var:
        raise AssertionError(
            f"{name}: the sample variance of {n} samples is {s2:.6g}, expected "
            f"{sigma2:.6g} ± {bound_var:.3g} (false-failure probability of this test "
            f"{level:.1e})" + ("\n" + hint_var if hint_var else "")
        )


def _check_distribution(
    name: str,
    x: np.ndarray,
    ref: np.ndarray | None,
    cdf: Callable[[np.ndarray], np.ndarray] | None,
    level: float,
) -> Any:
    """The Kolmogorov-Smirnov test against ``cdf`` or the reference's samples (its result,
    or None without either)."""
    from scipy import stats

    if cdf is not None:
        result = stats.kstest(x, cdf)
        which = "the exact distribution"
    elif ref is not None:
        result = stats.ks_2samp(x, ref)
        which = "samples of the reference"
    else:
        return None
    if result.pvalue < level:
        raise AssertionError(
            f"{name}: Kolmogorov-Smirnov test against {which}: statistic "
            f"{result.statistic:.4f}, p-value {result.pvalue:.2e} < {level:.1e} "
            "(the shape of the distribution is wrong although mean and variance pass)"
        )
    return result
