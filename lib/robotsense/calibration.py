"""Calibration: fit sensor models to ground-truth data, invert them, build range models.

Chapter 2 of the book, "Calibration" (its sections "The three steps of a calibration",
"Calibrating an infrared proximity sensor", "Calibrating a sonar" and "A range model:
the spread of the readings"; Prorok et al. 2010, Fig. 5 and Table IV). Calibration relates a
reading to the quantity it senses: set the sensor up with ground truth, tabulate
readings, fit a curve; the range model describes the spread of the readings around it.

Units are SI (metres, seconds; temperatures in °C); infrared readings are in the
sensor's reading units (ADC counts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import (
    as_array,
    broadcast,
    require_nonnegative,
    require_positive,
    require_size,
    scalar_or_array,
)
from .sensors import ABSOLUTE_ZERO_C, SPEED_OF_SOUND_0C, SPEED_OF_SOUND_SLOPE

__all__ = [
    "PROROK_UPDATE_RATES",
    "InfraredFit",
    "RangeModel",
    "SonarFit",
    "UpdateRate",
    "air_temperature",
    "fit_infrared",
    "fit_sonar",
    "infrared_distance",
    "infrared_reading",
    "rms",
    "travel_between_updates",
    "usable_range",
    "windowed_range_model",
]


def _same_shape(x: np.ndarray, y: np.ndarray, xname: str, yname: str) -> None:
    if x.shape != y.shape:
        raise ValueError(
            f"{xname} and {yname} must have the same shape (got {x.shape} and {y.shape})"
        )


def _fit_points(
    x: np.ndarray, y: ArrayLike, xname: str, yname: str, what: str
) -> tuple[np.ndarray, np.ndarray]:
    """Calibration pairs ``(x, y)`` of one shape, flattened: >= 2 of them, >= 2 distinct x."""
    y_arr = as_array(y, yname)
    _same_shape(x, y_arr, xname, yname)
    require_size(x, xname, 2)
    x, y_arr = x.ravel(), y_arr.ravel()
    if np.unique(x).size < 2:
        raise ValueError(f"{xname} must hold at least 2 distinct {what}")
    return x, y_arr


def _lstsq(columns: list[np.ndarray], y: np.ndarray) -> np.ndarray:
    design = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    return coef


# --------------------------------------------------------------------------- infrared
@dataclass(frozen=True)
class InfraredFit:
    """Calibrated infrared model ``reading = a / d² + c``.

    Attributes
    ----------
    a : float
        Gain in reading units · m² (the reading of the reflected light at 1 m).
    c : float
        Offset in reading units (the reading of a target infinitely far away).
    """

    a: float
    c: float


def fit_infrared(d: ArrayLike, reading: ArrayLike) -> InfraredFit:
    r"""Fit the inverse-square model ``reading = a / d² + c`` by linear least squares.

    The model is linear in the unknowns :math:`(a, c)` with the regressors
    :math:`(1/d^2, 1)`; :func:`numpy.linalg.lstsq` solves

    .. math:: \min_{a, c} \sum_i \left(r_i - \frac{a}{d_i^2} - c\right)^2

    Noise-free model data give :math:`(a, c)` back exactly (up to rounding). Leave
    saturated readings (near the target) out of the fit: the model does not describe
    them.

    Parameters
    ----------
    d : array_like
        Ground-truth distances in m, > 0.
    reading : array_like
        Readings (reading units), same shape as ``d``.

    Returns
    -------
    InfraredFit

    Raises
    ------
    ValueError
        If ``d <= 0``, the shapes differ, there are fewer than 2 points or fewer than
        2 distinct distances, or an input is not finite.

    References
    ----------
    Chapter 2 of the book, "Calibrating an infrared proximity sensor" ("The model" and
    "Step 3: the fit").
    """
    d_arr, r = _fit_points(require_positive(d, "d"), reading, "d", "reading", "distances")
    a, c = _lstsq([1.0 / d_arr**2, np.ones_like(d_arr)], r)
    return InfraredFit(float(a), float(c))


def _check_fit(fit: InfraredFit) -> tuple[float, float]:
    if not isinstance(fit, InfraredFit):
        raise ValueError(f"fit must be an InfraredFit (got {type(fit).__name__})")
    a = float(as_array(fit.a, "fit.a"))
    c = float(as_array(fit.c, "fit.c"))
    return a, c


def infrared_reading(d: ArrayLike, fit: InfraredFit) -> float | np.ndarray:
    r"""Reading predicted by the calibrated model, :math:`r = a / d^2 + c`.

    Parameters
    ----------
    d : array_like
        Distance in m, > 0.
    fit : InfraredFit

    Returns
    -------
    float or numpy.ndarray
        Reading units.

    Raises
    ------
    ValueError
        If ``d <= 0`` or ``fit`` is not an :class:`InfraredFit`.

    References
    ----------
    Chapter 2 of the book, "Calibrating an infrared proximity sensor" ("The model").
    """
    a, c = _check_fit(fit)
    d_arr = require_positive(d, "d")
    return scalar_or_array(a / d_arr**2 + c)


def infrared_distance(reading: ArrayLike, fit: InfraredFit) -> float | np.ndarray:
    r"""Distance from a reading by inverting the calibrated model.

    .. math:: d = \sqrt{\frac{a}{r - c}}

    A reading at or below the offset :math:`c` means "no target within range": the
    model has no finite distance for it and returns ``inf``.

    Parameters
    ----------
    reading : array_like
        Readings (reading units), finite.
    fit : InfraredFit
        Calibration with ``a > 0``.

    Returns
    -------
    float or numpy.ndarray
        Distance in m (``inf`` beyond range).

    Raises
    ------
    ValueError
        If ``fit.a <= 0`` (the model would not decrease with distance) or a reading
        is not finite.

    References
    ----------
    Chapter 2 of the book, "Calibrating an infrared proximity sensor" ("Inverting the
    curve").
    """
    a, c = _check_fit(fit)
    if not a > 0:
        raise ValueError(f"fit.a must be > 0 to invert the model (got {a})")
    r = as_array(reading, "reading")
    excess = r - c
    with np.errstate(divide="ignore"):
        out = np.where(excess > 0, np.sqrt(a / np.where(excess > 0, excess, 1.0)), np.inf)
    return scalar_or_array(out)


def usable_range(
    d: ArrayLike, readings: ArrayLike, fit: InfraredFit | tuple[float, float], max_error: float
) -> tuple[float, float]:
    r"""The range of distances in which a calibrated infrared sensor is good enough.

    At each calibration distance :math:`d_i` the sensor took :math:`n` readings
    :math:`r_{ij}`. Each reading is turned into a distance with the inverted model of
    :func:`infrared_distance`, :math:`\hat d_{ij} = \sqrt{a / (r_{ij} - c)}` (``inf`` for
    :math:`r_{ij} \le c`), and the distance is judged by the root-mean-square error of its
    estimates,

    .. math:: e_i = \sqrt{\frac1n \sum_{j=1}^{n} (\hat d_{ij} - d_i)^2},

    which holds both the bias (saturation near the sensor, a wrong fit) and the spread
    (noise far away): :math:`e_i^2 = \text{bias}_i^2 + \sigma_i^2`. A distance is usable if
    :math:`e_i \le` ``max_error``. The usable range is the longest run of consecutive
    usable calibration distances; of equally long runs the one nearest the sensor.

    Parameters
    ----------
    d : array_like
        Calibration distances in m, shape (m,), > 0 and strictly increasing.
    readings : array_like
        Readings (reading units), shape (m, n) with n >= 1: row i holds the readings at
        ``d[i]``. Finite.
    fit : InfraredFit or tuple of float
        The calibration ``(a, c)`` with ``a > 0``.
    max_error : float
        Largest acceptable RMS distance error in m, > 0.

    Returns
    -------
    tuple of float
        ``(d_lo, d_hi)``, the first and the last distance of the usable range in m;
        ``(nan, nan)`` if no distance is usable.

    Raises
    ------
    ValueError
        If ``d`` is not 1-D, empty, not > 0 or not strictly increasing, ``readings`` does
        not have shape (m, n) with n >= 1, ``fit.a <= 0``, ``max_error <= 0`` or an input
        is not finite.

    References
    ----------
    Prorok et al. (2010), Fig. 5 (calibrated range models of the Khepera III infrared
    and ultrasound sensors over their operating range); the error propagation of the
    inverted model is in the book's chapter 2, "Why the error grows with distance".
    """
    d_arr, r = _usable_range_data(d, readings)
    a, c = _usable_range_fit(fit)
    tol = float(require_positive(max_error, "max_error"))
    excess = r - c
    with np.errstate(divide="ignore"):
        est = np.where(excess > 0, np.sqrt(a / np.where(excess > 0, excess, 1.0)), np.inf)
    error = np.sqrt(np.mean((est - d_arr[:, None]) ** 2, axis=1))
    best_start, best_len = _longest_run(error <= tol)
    if best_len == 0:
        return math.nan, math.nan
    return float(d_arr[best_start]), float(d_arr[best_start + best_len - 1])


def _usable_range_data(d: ArrayLike, readings: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``d`` (m,) > 0 and strictly increasing, ``readings`` (m, n) with n >= 1."""
    d_arr = require_positive(d, "d")
    if d_arr.ndim != 1 or d_arr.size == 0:
        raise ValueError(f"d must be a non-empty 1-D array (got shape {d_arr.shape})")
    if np.any(np.diff(d_arr) <= 0):
        raise ValueError("d must be strictly increasing")
    r = as_array(readings, "readings")
    if r.ndim != 2 or r.shape[0] != d_arr.size or r.shape[1] < 1:
        raise ValueError(f"readings must have shape ({d_arr.size}, n) with n >= 1 (got {r.shape})")
    return d_arr, r


def _usable_range_fit(fit: InfraredFit | tuple[float, float]) -> tuple[float, float]:
    """``(a, c)`` of an :class:`InfraredFit` or of a pair, with ``a > 0``."""
    if isinstance(fit, InfraredFit):
        a, c = _check_fit(fit)
    else:
        try:
            a, c = (float(as_array(v, "fit")) for v in fit)
        except TypeError:
            raise ValueError(f"fit must be the pair (a, c) (got {fit!r})") from None
    if not a > 0:
        raise ValueError(f"fit: a must be > 0 to invert the model (got {a})")
    return a, c


def _longest_run(flags: np.ndarray) -> tuple[int, int]:
    """``(start, length)`` of the first longest run of True in a 1-D boolean array."""
    best_start, best_len, start = -1, 0, None
    for i, ok in enumerate([*flags.tolist(), False]):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            if i - start > best_len:
                best_start, best_len = start, i - start
            start = None
    return best_start, best_len


# --------------------------------------------------------------------------- range model
@dataclass(frozen=True)
class RangeModel:
    """A windowed range model (Prorok et al. 2010, Fig. 5).

    Attributes
    ----------
    edges : numpy.ndarray
        Window edges in m, shape (n + 1,).
    centres : numpy.ndarray
        Window centres in m, shape (n,).
    mean : numpy.ndarray
        Mean reading per window (NaN for empty windows), shape (n,).
    std : numpy.ndarray
        Population standard deviation (ddof=0) of the readings per window (NaN if
        empty), shape (n,).
    count : numpy.ndarray
        Number of readings per window (int), shape (n,).
    """

    edges: np.ndarray
    centres: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    count: np.ndarray


def windowed_range_model(
    d: ArrayLike,
    z: ArrayLike,
    width: float,
    lo: float | None = None,
    hi: float | None = None,
) -> RangeModel:
    r"""Mean and spread of readings in windows of the ground-truth distance.

    The windows have edges :math:`e_k = lo + k\,w`, :math:`k = 0..n`,
    :math:`n = \lceil (hi - lo) / w \rceil` (at least 1; one more if rounding leaves
    :math:`e_n < hi`). Window :math:`k` holds the readings whose ``d`` lies in
    :math:`[e_k, e_{k+1})`, the last window is closed :math:`[e_{n-1}, e_n]` (as in
    :func:`numpy.histogram`); readings with ``d`` outside :math:`[e_0, e_n]` are left out.
    In each window:

    .. math:: \mu_k = \frac{1}{n_k}\sum_{i \in k} z_i, \qquad
              \sigma_k = \sqrt{\frac{1}{n_k}\sum_{i \in k}(z_i - \mu_k)^2}

    Empty windows have ``mean`` and ``std`` NaN and ``count`` 0.

    Parameters
    ----------
    d : array_like
        Ground-truth distances in m.
    z : array_like
        Readings, same shape as ``d`` (any unit).
    width : float
        Window width in m, > 0.
    lo, hi : float, optional
        Range covered by the windows (default ``min(d)`` and ``max(d)``), ``lo <= hi``.

    Returns
    -------
    RangeModel

    Raises
    ------
    ValueError
        If ``width <= 0``, the shapes differ, ``d`` is empty, ``lo > hi`` or an input
        is not finite.

    References
    ----------
    Prorok et al. (2010), Fig. 5 (range models of the Khepera III infrared and
    ultrasound sensors, windows w = 40 and w = 0.04); chapter 2 of the book, "A range
    model: the spread of the readings".
    """
    d_arr = as_array(d, "d")
    z_arr = as_array(z, "z")
    _same_shape(d_arr, z_arr, "d", "z")
    require_size(d_arr, "d", 1)
    w = float(require_positive(width, "width"))
    d_arr, z_arr = d_arr.ravel(), z_arr.ravel()
    lo_v = float(d_arr.min()) if lo is None else float(as_array(lo, "lo"))
    hi_v = float(d_arr.max()) if hi is None else float(as_array(hi, "hi"))
    if lo_v > hi_v:
        raise ValueError(f"lo must be <= hi (got lo {lo_v} > hi {hi_v})")
    n = max(1, math.ceil((hi_v - lo_v) / w))
    if lo_v + w * n < hi_v:  # guard against rounding in the division
        n += 1
    edges = lo_v + w * np.arange(n + 1)
    k = np.searchsorted(edges, d_arr, side="right") - 1
    k[d_arr == edges[-1]] = n - 1
    inside = (k >= 0) & (k < n)
    k, zi = k[inside], z_arr[inside]
    count = np.bincount(k, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(k, weights=zi, minlength=n) / count
        dev = zi - mean[k]
        std = np.sqrt(np.bincount(k, weights=dev * dev, minlength=n) / count)
    mean[count == 0] = np.nan
    std[count == 0] = np.nan
    centres = 0.5 * (edges[:-1] + edges[1:])
    return RangeModel(edges=edges, centres=centres, mean=mean, std=std, count=count)


# --------------------------------------------------------------------------- sonar
@dataclass(frozen=True)
class SonarFit:
    """Calibrated sonar model ``d = speed · t / 2 + offset``.

    Attributes
    ----------
    speed : float
        Fitted speed of sound in m/s.
    offset : float
        Range offset in m (an electronics delay ``t0`` gives ``offset = -speed t0 / 2``).
    """

    speed: float
    offset: float


def fit_sonar(tof: ArrayLike, d_true: ArrayLike) -> SonarFit:
    r"""Fit ``d = speed · t / 2 + offset`` to times of flight by linear least squares.

    .. math:: \min_{v, o} \sum_i \left(d_i - \frac{v\,t_i}{2} - o\right)^2

    with the regressors :math:`(t/2, 1)`. Leave drop-outs (max-range readings) out.
    The fitted speed gives the air temperature (:func:`air_temperature`), the offset
    the electronics delay :math:`t_0 = -2o/v`.

    Parameters
    ----------
    tof : array_like
        Times of flight in s, >= 0.
    d_true : array_like
        Ground-truth distances in m, same shape as ``tof``.

    Returns
    -------
    SonarFit

    Raises
    ------
    ValueError
        If the shapes differ, ``tof < 0``, fewer than 2 points or 2 distinct times.

    References
    ----------
    Chapter 2 of the book, "Calibrating a sonar".
    """
    t, d_arr = _fit_points(require_nonnegative(tof, "tof"), d_true, "tof", "d_true", "times")
    half_speed, offset = _lstsq([t, np.ones_like(t)], d_arr)
    return SonarFit(speed=float(2.0 * half_speed), offset=float(offset))


def air_temperature(speed: ArrayLike) -> float | np.ndarray:
    r"""Air temperature from the speed of sound (inverse of ``speed_of_sound``).

    .. math:: T = \frac{c - 331.3}{0.606} \quad [°C]

    Parameters
    ----------
    speed : array_like
        Speed of sound in m/s; must exceed 165.77 m/s, the speed the linear model gives
        at absolute zero (-273.15 °C).

    Returns
    -------
    float or numpy.ndarray
        Temperature in °C.

    Raises
    ------
    ValueError
        If ``speed <= 0`` or the temperature would be at or below absolute zero.

    References
    ----------
    The book page "Notation and conventions", "Sensors" (``c(T) = 331.3 + 0.606 T``);
    chapter 2 of the book, "Calibrating a sonar".
    """
    v = require_positive(speed, "speed")
    temp = (v - SPEED_OF_SOUND_0C) / SPEED_OF_SOUND_SLOPE
    bad = ~(temp > ABSOLUTE_ZERO_C)
    if bad.any():
        v_min = SPEED_OF_SOUND_0C + SPEED_OF_SOUND_SLOPE * ABSOLUTE_ZERO_C
        raise ValueError(
            f"speed must be > {v_min:.2f} m/s, else the temperature is below absolute zero "
            f"(got {v[bad].flat[0]})"
        )
    return scalar_or_array(temp)


# --------------------------------------------------------------------------- update rates
@dataclass(frozen=True)
class UpdateRate:
    """Measured sensor update rate (Prorok et al. 2010, Section III-B4, Table IV).

    Attributes
    ----------
    name : str
    mean_hz : float
        Mean update frequency in Hz.
    std_hz : float or None
        Its standard deviation in Hz (None if not reported).
    """

    name: str
    mean_hz: float
    std_hz: float | None

    @property
    def period_s(self) -> float:
        """Mean time between two updates in s, ``1 / mean_hz``."""
        return 1.0 / self.mean_hz


#: Khepera III update rates (Prorok et al. 2010): infrared from the 33 ms update time of
#: the tech report (Section III-B4), ultrasound measured (Table IV).
PROROK_UPDATE_RATES: tuple[UpdateRate, ...] = (
    UpdateRate("infrared, all 11 sensors", 30.3, None),
    UpdateRate("ultrasound, single sensor", 4.23, 0.08),
    UpdateRate("ultrasound, 5 sensors concurrent", 3.8, 0.19),
    UpdateRate("ultrasound, 5 sensors sequential", 0.74, 0.0),
)


def travel_between_updates(speed: ArrayLike, rate_hz: ArrayLike) -> float | np.ndarray:
    r"""Distance a robot travels between two sensor updates.

    .. math:: \Delta s = \frac{v}{f}

    E.g. at 5 cm/s with sequential sonar (0.74 Hz) the robot moves 6.8 cm between
    updates, with the infrared sensors (30.3 Hz) 1.65 mm.

    Parameters
    ----------
    speed : array_like
        Robot speed in m/s, >= 0.
    rate_hz : array_like
        Update rate in Hz, > 0.

    Returns
    -------
    float or numpy.ndarray
        Distance in m.

    Raises
    ------
    ValueError
        If ``speed < 0`` or ``rate_hz <= 0``.

    References
    ----------
    Prorok et al. (2010), Section III-B4 and Table IV.
    """
    v = require_nonnegative(speed, "speed")
    f = require_positive(rate_hz, "rate_hz")
    v, f = broadcast(speed=v, rate_hz=f)
    return scalar_or_array(v / f)


def rms(residuals: ArrayLike, axis: int | None = None) -> float | np.ndarray:
    r"""Root mean square of residuals, :math:`\sqrt{\frac1n \sum_i r_i^2}`.

    Parameters
    ----------
    residuals : array_like
        Residuals (any unit), at least one value, finite.
    axis : int, optional
        Axis to reduce (default: all values).

    Returns
    -------
    float or numpy.ndarray
        Same unit as the residuals.

    Raises
    ------
    ValueError
        If ``residuals`` is empty or not finite.
    """
    r = as_array(residuals, "residuals")
    require_size(r, "residuals", 1)
    if axis is not None and (r.ndim == 0 or not -r.ndim <= axis < r.ndim):
        raise ValueError(f"axis must be in [-{r.ndim}, {r.ndim}) (got {axis})")
    return scalar_or_array(np.sqrt(np.mean(r * r, axis=axis)))
