"""Zero-mean error densities and their samplers.

The error distributions of the probabilistic motion and sensor models (Thrun,
Burgard and Fox, *Probabilistic Robotics*, 2005, Section 5.3 and Table 5.2 for the
densities, Table 5.4 for the samplers; the book page "Notation and conventions",
"Error distributions"). As in
the corrected printing of Thrun et al., every function takes the **variance** ``var``
(``prob(a, b)`` is "an error distribution over ``a`` with mean 0 and variance
``b``"), not the standard deviation.

All functions broadcast over their array arguments; scalars in give ``float`` out.
Samplers take ``size=None`` and ``rng=None`` (``None`` means a fresh
``numpy.random.default_rng()``); there is no global random state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validate import (
    as_array,
    as_rng,
    broadcast,
    require_nonnegative,
    require_positive,
    scalar_or_array,
)

__all__ = [
    "prob_normal",
    "prob_triangular",
    "sample_normal",
    "sample_rejection",
    "sample_triangular",
]

_SQRT6 = float(np.sqrt(6.0))


def _shape(size: Any, name: str = "size") -> tuple[int, ...] | None:
    """Normalise ``size`` (None, an int or a tuple of ints) to a shape tuple."""
    if size is None:
        return None
    dims: tuple[int, ...]
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        dims = (int(size),)
    else:
        if isinstance(size, (str, bytes)) or not hasattr(size, "__iter__"):
            raise ValueError(f"{name} must be None, an int or a tuple of ints (got {size!r})")
        items = tuple(size)
        if any(not isinstance(s, (int, np.integer)) or isinstance(s, bool) for s in items):
            raise ValueError(f"{name} must be None, an int or a tuple of ints (got {size!r})")
        dims = tuple(int(s) for s in items)
    if any(s < 0 for s in dims):
        raise ValueError(f"{name} must not be negative (got {size!r})")
    return dims


def _variance_for(var: ArrayLike, size: Any) -> np.ndarray:
    """``var`` (>= 0) broadcast to the output shape given by ``size``."""
    v = require_nonnegative(var, "var")
    shape = _shape(size)
    if shape is None:
        return v
    try:
        return np.broadcast_to(v, shape)
    except ValueError as exc:
        raise ValueError(
            f"var must broadcast to size (got var of shape {v.shape} and size {shape})"
        ) from exc


def prob_normal(a: ArrayLike, var: ArrayLike) -> float | np.ndarray:
    r"""Density of a zero-mean normal distribution with variance ``var`` at ``a``.

    .. math:: \operatorname{prob}(a, \sigma^2) = \frac{1}{\sqrt{2\pi\sigma^2}}
              \exp\!\left(-\frac{a^2}{2\sigma^2}\right)

    Parameters
    ----------
    a : array_like
        Error values (in the unit of the quantity, e.g. metres or radians).
    var : array_like
        Variance :math:`\sigma^2` (unit squared), must be > 0. Broadcasts with ``a``.

    Returns
    -------
    float or numpy.ndarray
        Density in 1/unit.

    Raises
    ------
    ValueError
        If ``var <= 0`` or an input is not finite.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.2 (``prob_normal_distribution``), with the
    variance as second argument; the book page "Notation and conventions", "Error
    distributions".
    """
    a_arr = as_array(a, "a")
    v = require_positive(var, "var")
    a_arr, v = broadcast(a=a_arr, var=v)
    return scalar_or_array(np.exp(-0.5 * a_arr**2 / v) / np.sqrt(2.0 * np.pi * v))


def prob_triangular(a: ArrayLike, var: ArrayLike) -> float | np.ndarray:
    r"""Density of a zero-mean triangular distribution with variance ``var`` at ``a``.

    .. math:: \operatorname{prob}(a, \sigma^2) =
              \max\!\left(0,\ \frac{1}{\sqrt{6\sigma^2}} - \frac{|a|}{6\sigma^2}\right)

    The support is :math:`|a| \le \sqrt{6\sigma^2}`; the peak is :math:`1/\sqrt{6\sigma^2}`.

    Parameters
    ----------
    a : array_like
        Error values.
    var : array_like
        Variance, must be > 0. Broadcasts with ``a``.

    Returns
    -------
    float or numpy.ndarray
        Density in 1/unit.

    Raises
    ------
    ValueError
        If ``var <= 0`` or an input is not finite.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.2 (``prob_triangular_distribution``); the book
    page "Notation and conventions", "Error distributions".
    """
    a_arr = as_array(a, "a")
    v = require_positive(var, "var")
    a_arr, v = broadcast(a=a_arr, var=v)
    return scalar_or_array(np.maximum(0.0, 1.0 / np.sqrt(6.0 * v) - np.abs(a_arr) / (6.0 * v)))


def sample_normal(
    var: ArrayLike,
    size: int | tuple[int, ...] | None = None,
    rng: np.random.Generator | int | None = None,
    method: str = "exact",
) -> float | np.ndarray:
    r"""Draw zero-mean samples with variance ``var`` from a (near) normal distribution.

    ``method="exact"`` uses :meth:`numpy.random.Generator.normal`. ``method="sum12"``
    is Thrun et al.'s approximation by the central limit theorem (Table 5.4),

    .. math:: x = \tfrac12 \sum_{i=1}^{12} \operatorname{rand}(-b, b),
              \qquad b = \sqrt{\sigma^2},

    whose variance is exactly :math:`\tfrac14 \cdot 12 \cdot b^2/3 = \sigma^2`; its
    values always lie in :math:`[-6b, 6b]`.

    Parameters
    ----------
    var : array_like
        Variance (unit squared), must be >= 0 (0 gives exact zeros).
    size : int or tuple of ints, optional
        Output shape; ``var`` must broadcast to it. ``None`` gives the shape of ``var``.
    rng : numpy.random.Generator or int, optional
        Random generator (or a seed); ``None`` uses ``numpy.random.default_rng()``.
    method : {"exact", "sum12"}

    Returns
    -------
    float or numpy.ndarray
        Samples in the unit of the quantity.

    Raises
    ------
    ValueError
        If ``var < 0``, ``var`` does not broadcast to ``size``, or ``method`` is unknown.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.4 (``sample_normal_distribution``).
    """
    if method not in ("exact", "sum12"):
        raise ValueError(f"method must be 'exact' or 'sum12' (got {method!r})")
    v = _variance_for(var, size)
    gen = as_rng(rng)
    b = np.sqrt(v)
    if method == "exact":
        out = gen.normal(0.0, 1.0, size=b.shape) * b
    else:
        u = gen.uniform(-1.0, 1.0, size=b.shape + (12,))
        out = 0.5 * b * u.sum(axis=-1)
    return scalar_or_array(out)


def sample_triangular(
    var: ArrayLike,
    size: int | tuple[int, ...] | None = None,
    rng: np.random.Generator | int | None = None,
) -> float | np.ndarray:
    r"""Draw zero-mean samples with variance ``var`` from a triangular distribution.

    .. math:: x = \frac{\sqrt 6}{2}\left(\operatorname{rand}(-b, b)
              + \operatorname{rand}(-b, b)\right), \qquad b = \sqrt{\sigma^2}

    The sum of two uniforms is triangular on :math:`[-2b, 2b]` with variance
    :math:`2b^2/3`; the factor :math:`\sqrt6/2` scales it to support
    :math:`\pm\sqrt{6\sigma^2}` and variance :math:`\sigma^2`, the density
    :func:`prob_triangular`.

    Parameters
    ----------
    var : array_like
        Variance, must be >= 0.
    size : int or tuple of ints, optional
        Output shape (``var`` must broadcast to it); ``None`` gives the shape of ``var``.
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        If ``var < 0`` or ``var`` does not broadcast to ``size``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.4 (``sample_triangular_distribution``).
    """
    v = _variance_for(var, size)
    gen = as_rng(rng)
    b = np.sqrt(v)
    u = gen.uniform(-1.0, 1.0, size=b.shape + (2,))
    return scalar_or_array(0.5 * _SQRT6 * b * u.sum(axis=-1))


def sample_rejection(
    f: Callable[[np.ndarray], ArrayLike],
    b: float,
    f_max: float,
    size: int | tuple[int, ...] | None = None,
    rng: np.random.Generator | int | None = None,
) -> float | np.ndarray:
    r"""Draw samples from a density ``f`` on :math:`[-b, b]` by rejection sampling.

    Repeat: draw :math:`x \sim U(-b, b)` and :math:`y \sim U(0, f_{max})`; accept
    :math:`x` if :math:`y \le f(x)`. Accepted values are distributed with density
    proportional to ``f`` on :math:`[-b, b]` provided :math:`0 \le f \le f_{max}` there.
    The expected acceptance rate is :math:`\int_{-b}^{b} f / (2 b f_{max})`. The
    candidates are drawn in vectorised batches sized from the acceptance rate seen so
    far, so ``f`` must accept a 1-D array and return an array of the same length.

    Parameters
    ----------
    f : callable
        Density (need not be normalised), vectorised over a 1-D array of ``x``.
    b : float
        Half-width of the support, > 0 (unit of ``x``).
    f_max : float
        Upper bound of ``f`` on :math:`[-b, b]`, > 0.
    size : int or tuple of ints, optional
        Output shape; ``None`` gives one ``float``.
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        If ``b <= 0``, ``f_max <= 0``, ``f`` is not callable, ``f`` returns values that
        are negative, not finite or above ``f_max`` (the bound is wrong), has the wrong
        shape, or accepts nothing in 1 000 000 candidates (``f`` is ~0 on the support).

    References
    ----------
    J. von Neumann, "Various techniques used in connection with random digits",
    National Bureau of Standards Applied Mathematics Series 12 (1951), pp. 36-38 (the
    method); C. M. Bishop, *Pattern Recognition and Machine Learning* (Springer, 2006),
    Section 11.1.2 "Rejection sampling" (with a uniform proposal on ``[-b, b]``, as here).
    """
    if not callable(f):
        raise ValueError("f must be callable (a vectorised density)")
    b_val = float(require_positive(b, "b"))
    f_max_val = float(require_positive(f_max, "f_max"))
    shape = _shape(size)
    n = 1 if shape is None else int(np.prod(shape, dtype=np.int64))
    gen = as_rng(rng)
    accepted: list[np.ndarray] = []
    have = 0
    tried = 0
    acc_rate = 0.5
    while have < n:
        batch = int(min(max(64, 1.2 * (n - have) / max(acc_rate, 1e-3)), 2_000_000))
        x = gen.uniform(-b_val, b_val, size=batch)
        y = gen.uniform(0.0, f_max_val, size=batch)
        fx = np.asarray(f(x), dtype=float)
        if fx.shape != x.shape:
            raise ValueError(f"f must return one value per x (got shape {fx.shape} for {x.shape})")
        if not np.all(np.isfinite(fx)) or np.any(fx < 0):
            raise ValueError("f must return finite values >= 0")
        if np.any(fx > f_max_val * (1 + 1e-12)):
            raise ValueError(f"f_max must bound f on [-b, b] (found f(x) = {fx.max()} > {f_max})")
        keep = x[y <= fx]
        accepted.append(keep)
        have += keep.size
        tried += batch
        acc_rate = max(have / tried, 1e-3)
        if have == 0 and tried >= 1_000_000:
            raise ValueError("f must not vanish on [-b, b]: no candidate was accepted")
    out = np.concatenate(accepted)[:n] if accepted else np.empty(0)
    if shape is None:
        return float(out[0])
    return out.reshape(shape)
