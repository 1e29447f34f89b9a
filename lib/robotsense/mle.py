r"""Maximum-likelihood estimation and sensor fusion.

Chapter 7 of the book (its page "Notation and conventions", "Maximum likelihood";
Thrun, Burgard, Fox 2005, section 6.3; Siegwart, Nourbakhsh, Scaramuzza 2011,
section 5.6). The likelihood :math:`L(\theta) = p(z \mid \theta)` is a function of the
unknown :math:`\theta` for fixed readings :math:`z`; it is not a density over
:math:`\theta` and need not integrate to one. The maximum-likelihood estimate
:math:`\hat\theta = \arg\max L = \arg\min(-\ln L)` has a closed form for independent
Gaussian readings of one quantity (inverse-variance weighting, the basis of sensor
fusion) and is found numerically otherwise, e.g. for a 2-D position from ranges to
known beacons.

``var`` is always a variance (unit²). Readings are independent, so likelihoods are
products and negative log-likelihoods sums over readings.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from ._validate import (
    as_array,
    require_positive,
    require_shape,
    require_size,
    scalar_or_array,
)

__all__ = [
    "SensorVarianceModel",
    "fit_sensor_variance_model",
    "fuse_two_sensors",
    "likelihood_gaussian",
    "mle_gaussian",
    "mle_numeric",
    "mle_pose_from_ranges",
    "most_likely_candidate",
    "neg_log_likelihood_gaussian",
    "neg_log_likelihood_ranges",
    "range_residuals",
]

_LOG_2PI = math.log(2.0 * math.pi)


# --------------------------------------------------------------------------- helpers
def _readings(z: ArrayLike, var: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Readings ``z`` of shape (n,) and their variances ``var`` (> 0) broadcast to it."""
    z_arr = np.atleast_1d(as_array(z, "z"))
    if z_arr.ndim != 1:
        raise ValueError(f"z must be a scalar or of shape (n,) (got shape {z_arr.shape})")
    require_size(z_arr, "z", 1)
    v = require_positive(var, "var")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != z_arr.shape):
        raise ValueError(
            f"var must be a scalar or have the shape of z (got {v.shape} and {z_arr.shape})"
        )
    return z_arr, np.broadcast_to(v, z_arr.shape)


def _beacons(beacons: ArrayLike, ranges: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    b = require_shape(beacons, "beacons", (None, 2))
    if b.ndim != 2:
        raise ValueError(f"beacons must have shape (n, 2) (got shape {b.shape})")
    require_size(b[:, 0], "beacons", 1)
    r = as_array(ranges, "ranges")
    if r.shape != (b.shape[0],):
        raise ValueError(
            f"ranges must have shape ({b.shape[0]},), one per beacon (got shape {r.shape})"
        )
    if np.any(r < 0):
        raise ValueError(f"ranges must be >= 0 (got {r[r < 0][0]})")
    return b, r


def _range_variances(var: ArrayLike, n: int) -> np.ndarray:
    v = require_positive(var, "var")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != (n,)):
        raise ValueError(f"var must be a scalar or of shape ({n},) (got shape {v.shape})")
    return np.broadcast_to(v, (n,))


# --------------------------------------------------------------------------- 1-D Gaussian
def likelihood_gaussian(theta: ArrayLike, z: ArrayLike, var: ArrayLike) -> float | np.ndarray:
    r"""Likelihood of ``theta`` for independent Gaussian readings ``z``.

    .. math:: L(\theta) = p(z_1, \dots, z_n \mid \theta)
              = \prod_i \frac{1}{\sqrt{2\pi\sigma_i^2}}
                \exp\!\left(-\frac{(z_i - \theta)^2}{2\sigma_i^2}\right)

    A function of :math:`\theta`, not a density over it. It underflows to 0 for many
    readings or far from the data; use :func:`neg_log_likelihood_gaussian` there.

    Parameters
    ----------
    theta : array_like
        Candidate values of the quantity (vectorised; any shape).
    z : array_like, shape (n,)
        Readings (a scalar is one reading).
    var : array_like, scalar or shape (n,)
        Variances of the readings, > 0.

    Returns
    -------
    float or numpy.ndarray
        :math:`L(\theta)`, shape of ``theta`` (in 1/unit^n). A product of many
        densities leaves the range of floating point: it underflows to 0 or overflows
        to ``inf`` (silently, without a warning). Work with
        :func:`neg_log_likelihood_gaussian` for more than a handful of readings.

    Raises
    ------
    ValueError
        If ``var <= 0``, the shapes do not match or an input is not finite.

    References
    ----------
    Thrun, Burgard, Fox (2005), section 6.3 (the sensor model as a likelihood).
    """
    nll = np.asarray(neg_log_likelihood_gaussian(theta, z, var))
    with np.errstate(over="ignore", under="ignore"):
        return scalar_or_array(np.exp(-nll))


def neg_log_likelihood_gaussian(
    theta: ArrayLike, z: ArrayLike, var: ArrayLike
) -> float | np.ndarray:
    r"""Negative log-likelihood of ``theta`` for independent Gaussian readings ``z``.

    .. math:: -\ln L(\theta) = \frac12 \sum_i \left[\frac{(z_i - \theta)^2}{\sigma_i^2}
              + \ln(2\pi\sigma_i^2)\right]

    Its minimum is the inverse-variance weighted mean (:func:`mle_gaussian`) and its
    curvature :math:`\sum_i 1/\sigma_i^2` the inverse of the variance of the estimate.

    Parameters
    ----------
    theta : array_like
        Candidate values (vectorised; any shape).
    z : array_like, shape (n,)
        Readings.
    var : array_like, scalar or shape (n,)
        Variances, > 0.

    Returns
    -------
    float or numpy.ndarray
        Shape of ``theta``.

    Raises
    ------
    ValueError
        If ``var <= 0``, the shapes do not match or an input is not finite.

    References
    ----------
    Thrun, Burgard, Fox (2005), section 6.3 (the log of the likelihood as a sum).
    """
    th = as_array(theta, "theta")
    z_arr, v = _readings(z, var)
    dev2 = (th[..., None] - z_arr) ** 2
    return scalar_or_array(0.5 * np.sum(dev2 / v + np.log(v) + _LOG_2PI, axis=-1))


def mle_gaussian(z: ArrayLike, var: ArrayLike) -> tuple[float, float]:
    r"""Closed-form MLE of one quantity from independent Gaussian readings.

    .. math:: \hat x = \frac{\sum_i z_i/\sigma_i^2}{\sum_i 1/\sigma_i^2}, \qquad
              \sigma_{\hat x}^2 = \frac{1}{\sum_i 1/\sigma_i^2}

    Equal variances give the mean and :math:`\sigma^2/n` (two sonar readings:
    :math:`(z_1+z_2)/2` and :math:`\sigma^2/2`). With range-dependent variances, e.g.
    an infrared and a sonar reading, pass ``var = model.var(d)`` from
    :func:`fit_sensor_variance_model` for each sensor.

    Parameters
    ----------
    z : array_like, shape (n,)
        Readings, n >= 1.
    var : array_like, scalar or shape (n,)
        Variances, > 0.

    Returns
    -------
    x_hat, var_x_hat : float
        Estimate (unit of ``z``) and its variance (unit²).

    Raises
    ------
    ValueError
        If ``var <= 0``, ``z`` is empty, the shapes do not match or an input is not finite.

    References
    ----------
    Siegwart, Nourbakhsh, Scaramuzza (2011), section 5.6 (fusing two measurements by
    their inverse variances); the book page "Notation and conventions".
    """
    z_arr, v = _readings(z, var)
    info = 1.0 / v
    var_hat = 1.0 / np.sum(info)
    return float(var_hat * np.sum(info * z_arr)), float(var_hat)


def mle_numeric(
    neg_log_likelihood: Callable[..., ArrayLike],
    x0: ArrayLike,
    args: tuple[Any, ...] = (),
    **kwargs: Any,
) -> float | np.ndarray:
    r"""Numerical MLE: minimise a negative log-likelihood with :func:`scipy.optimize.minimize`.

    .. math:: \hat\theta = \arg\min_\theta \; -\ln L(\theta)

    ``neg_log_likelihood(theta, *args)`` is called with ``theta`` of the shape of ``x0``
    (a 0-d array for a scalar ``x0``) and must return one number. Keyword arguments
    (``method``, ``jac``, ``tol``, ``options``, ...) go to ``minimize``; the default
    method is scipy's (BFGS without bounds).

    Parameters
    ----------
    neg_log_likelihood : callable
        :math:`-\ln L(\theta)` (constants may be dropped).
    x0 : array_like
        Starting point (scalar or array).
    args : tuple, optional
        Extra arguments, e.g. ``(z, var)`` for :func:`neg_log_likelihood_gaussian`.
    **kwargs
        Passed to :func:`scipy.optimize.minimize`.

    Returns
    -------
    float or numpy.ndarray
        The minimiser, of the shape of ``x0``.

    Raises
    ------
    ValueError
        If ``neg_log_likelihood`` is not callable or does not return one finite number
        at ``x0``, or ``x0`` is not finite.
    RuntimeError
        If the optimiser reports failure (with scipy's message); try another ``x0``
        or ``method``.

    References
    ----------
    The book page "Notation and conventions", "Maximum likelihood" (a numeric MLE must
    agree with the closed form where one exists); SciPy, ``scipy.optimize.minimize``.
    """
    if not callable(neg_log_likelihood):
        raise ValueError("neg_log_likelihood must be callable")
    start = as_array(x0, "x0")
    shape = start.shape

    def objective(x: np.ndarray) -> float:
        value = np.asarray(neg_log_likelihood(x.reshape(shape), *args), dtype=float)
        if value.size != 1:
            raise ValueError(
                "neg_log_likelihood must return one number per parameter vector "
                f"(got shape {value.shape})"
            )
        return float(value.reshape(()))

    if not np.isfinite(objective(start.ravel())):
        raise ValueError("neg_log_likelihood must be finite at x0")
    res = optimize.minimize(objective, start.ravel(), **kwargs)
    if not res.success:
        raise RuntimeError(
            f"mle_numeric: scipy.optimize.minimize failed from x0 = {start.tolist()}: {res.message}"
        )
    return scalar_or_array(np.asarray(res.x).reshape(shape))


# --------------------------------------------------------------------------- ranges
def range_residuals(position: ArrayLike, beacons: ArrayLike, ranges: ArrayLike) -> np.ndarray:
    r"""Residuals of measured ranges to known beacons for candidate positions.

    .. math:: e_i(\mathbf x) = \lVert \mathbf x - \mathbf b_i \rVert - r_i

    Parameters
    ----------
    position : array_like, shape (..., 2)
        Candidate positions (m), vectorised.
    beacons : array_like, shape (n, 2)
        Beacon positions (m).
    ranges : array_like, shape (n,)
        Measured ranges (m), >= 0.

    Returns
    -------
    numpy.ndarray, shape (..., n)
        Residuals in m (predicted minus measured).

    Raises
    ------
    ValueError
        If the shapes do not match, a range is negative or an input is not finite.
    """
    b, r = _beacons(beacons, ranges)
    x = require_shape(position, "position", (2,))
    diff = x[..., None, :] - b
    return np.hypot(diff[..., 0], diff[..., 1]) - r


def neg_log_likelihood_ranges(
    position: ArrayLike, beacons: ArrayLike, ranges: ArrayLike, var: ArrayLike
) -> float | np.ndarray:
    r"""Negative log-likelihood of positions for independent Gaussian range readings.

    .. math:: -\ln L(\mathbf x) = \frac12 \sum_i \left[
              \frac{(\lVert \mathbf x - \mathbf b_i\rVert - r_i)^2}{\sigma_i^2}
              + \ln(2\pi\sigma_i^2)\right]

    Vectorised over positions, e.g. a grid of shape (ny, nx, 2) for a likelihood surface.

    Parameters
    ----------
    position : array_like, shape (..., 2)
        Candidate positions (m).
    beacons : array_like, shape (n, 2)
    ranges : array_like, shape (n,)
        Measured ranges (m), >= 0.
    var : array_like, scalar or shape (n,)
        Range variances (m²), > 0.

    Returns
    -------
    float or numpy.ndarray, shape (...)

    Raises
    ------
    ValueError
        If the shapes do not match, ``var <= 0``, a range is negative or an input is
        not finite.
    """
    e = range_residuals(position, beacons, ranges)
    v = _range_variances(var, e.shape[-1])
    return scalar_or_array(0.5 * np.sum(e**2 / v + np.log(v) + _LOG_2PI, axis=-1))


def _range_jacobian(x: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``∂e_i/∂x = (x - b_i)ᵀ / ‖x - b_i‖`` (rows of zeros at a beacon), shape (n, 2)."""
    diff = x - b
    dist = np.hypot(diff[:, 0], diff[:, 1])
    safe = np.where(dist > 0, dist, 1.0)
    return np.where(dist[:, None] > 0, diff / safe[:, None], 0.0)


def _position_covariance(jw: np.ndarray) -> np.ndarray:
    """``(Jᵀ W J)⁻¹`` (symmetrised) from the weighted Jacobian ``jw = W^{1/2} J``."""
    info = jw.T @ jw
    lam = np.linalg.eigvalsh(info)
    if lam[0] <= 1e-10 * max(lam[-1], 1e-300):
        raise ValueError(
            "beacons must determine the position: J^T W J is singular at the solution "
            "(fewer than two distinct directions to the beacons)"
        )
    cov = np.linalg.inv(info)
    return 0.5 * (cov + cov.T)


def mle_pose_from_ranges(
    beacons: ArrayLike, ranges: ArrayLike, var: ArrayLike, x0: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    r"""MLE of a 2-D position from ranges to known beacons (nonlinear least squares).

    For Gaussian range noise, maximising the likelihood is minimising
    :math:`\sum_i e_i(\mathbf x)^2/\sigma_i^2` (see :func:`range_residuals`), solved by
    :func:`scipy.optimize.least_squares` from ``x0`` with the analytic Jacobian
    :math:`\partial e_i/\partial\mathbf x = (\mathbf x - \mathbf b_i)^\mathsf{T} /
    \lVert\mathbf x - \mathbf b_i\rVert`. The covariance of the estimate is the inverse
    Fisher information at the solution,

    .. math:: \Sigma_{\hat{\mathbf x}} = (J^\mathsf{T} W J)^{-1}, \qquad
              W = \operatorname{diag}(1/\sigma_i^2)

    Ranges to fewer than two beacons, or to beacons on one line through the estimate,
    do not determine the position (:math:`J^\mathsf{T} W J` singular). With noisy
    ranges the surface can have two minima (mirror images about the beacons' line):
    ``x0`` picks one.

    Parameters
    ----------
    beacons : array_like, shape (n, 2)
        Beacon positions (m), n >= 2.
    ranges : array_like, shape (n,)
        Measured ranges (m), >= 0.
    var : array_like, scalar or shape (n,)
        Range variances (m²), > 0.
    x0 : array_like, shape (2,)
        Starting position (m).

    Returns
    -------
    position : numpy.ndarray, shape (2,)
    covariance : numpy.ndarray, shape (2, 2)
        In m².

    Raises
    ------
    ValueError
        If the shapes do not match, ``var <= 0``, a range is negative, fewer than two
        beacons are given, or the beacons do not determine the position at the solution.
    RuntimeError
        If the solver fails to converge.

    References
    ----------
    Thrun, Burgard, Fox (2005), section 6.3 (the pose that maximises the likelihood).
    """
    b, r = _beacons(beacons, ranges)
    if b.shape[0] < 2:
        raise ValueError(f"beacons must hold at least 2 beacons (got {b.shape[0]})")
    v = _range_variances(var, b.shape[0])
    start = as_array(x0, "x0")
    if start.shape != (2,):
        raise ValueError(f"x0 must have shape (2,) (got shape {start.shape})")
    w = 1.0 / np.sqrt(v)
    res = optimize.least_squares(
        lambda x: w * range_residuals(x, b, r),
        start,
        jac=lambda x: w[:, None] * _range_jacobian(x, b),
        method="lm",
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    if not res.success:
        raise RuntimeError(f"mle_pose_from_ranges: least_squares failed: {res.message}")
    return res.x, _position_covariance(w[:, None] * _range_jacobian(res.x, b))


# --------------------------------------------------------------------------- variance model
@dataclass(frozen=True, eq=False)
class SensorVarianceModel:
    r"""Range-dependent noise :math:`\sigma(d) = a + b\,d`, i.e. :math:`\sigma^2(d) = (a + b d)^2`.

    Attributes
    ----------
    a : float
        Standard deviation at distance 0 (unit of the residuals).
    b : float
        Growth of the standard deviation per metre (unit/m).
    d_min, d_max : float
        Calibrated range of distances (m); the model is fitted, and :math:`\sigma > 0`
        guaranteed, only on :math:`[d_{min}, d_{max}]`.
    cov : numpy.ndarray, shape (2, 2)
        Asymptotic covariance of :math:`(\hat a, \hat b)` (inverse Fisher information).
    """

    a: float
    b: float
    d_min: float
    d_max: float
    cov: np.ndarray

    def std(self, d: ArrayLike) -> float | np.ndarray:
        """Standard deviation :math:`a + b d` at distances ``d`` (m)."""
        return scalar_or_array(self.a + self.b * as_array(d, "d"))

    def var(self, d: ArrayLike) -> float | np.ndarray:
        """Variance :math:`(a + b d)^2` at distances ``d`` (m)."""
        return scalar_or_array((self.a + self.b * as_array(d, "d")) ** 2)


def _calibration_data(
    d: ArrayLike, residuals: ArrayLike
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Checked distances and residuals, flattened, with the smallest and largest distance."""
    d_arr = np.ravel(as_array(d, "d"))
    e = as_array(residuals, "residuals")
    if np.shape(d) != e.shape:
        raise ValueError(
            f"d and residuals must have the same shape (got {np.shape(d)} and {e.shape})"
        )
    e = np.ravel(e)
    lo, hi = (float(d_arr.min()), float(d_arr.max())) if d_arr.size else (0.0, 0.0)
    if d_arr.size < 2 or hi <= lo:
        raise ValueError("d must hold at least 2 distinct distances")
    if not np.any(e != 0):
        raise ValueError("residuals must not all be zero (the variance would be 0)")
    return d_arr, e, lo, hi


def _sigma_objective(
    design: np.ndarray, e2: np.ndarray
) -> tuple[
    Callable[[np.ndarray], float],
    Callable[[np.ndarray], np.ndarray],
    Callable[[np.ndarray], np.ndarray],
]:
    """The negative log-likelihood per reading in ``u = ln σ`` at ``(d_min, d_max)``, its
    gradient and Hessian, with ``g(s) = ln s + e²/(2 s²)`` and ``s = design @ exp(u)``
    (the chain rule)."""
    n = e2.size

    def nll(u: np.ndarray) -> float:
        s = design @ np.exp(u)
        return float(np.sum(np.log(s) + 0.5 * e2 / s**2) / n)

    def grad(u: np.ndarray) -> np.ndarray:
        q = np.exp(u)
        s = design @ q
        return (design.T @ (1.0 / s - e2 / s**3)) * q / n

    def hess(u: np.ndarray) -> np.ndarray:
        q = np.exp(u)
        s = design @ q
        g1 = 1.0 / s - e2 / s**3
        g2 = -1.0 / s**2 + 3.0 * e2 / s**4
        ds = design * q  # d s_i / d u_j
        return ((ds * g2[:, None]).T @ ds + np.diag(design.T @ g1 * q)) / n

    return nll, grad, hess


def fit_sensor_variance_model(d: ArrayLike, residuals: ArrayLike) -> SensorVarianceModel:
    r"""Fit the range-dependent noise model :math:`\sigma(d) = a + b d` by maximum likelihood.

    The calibration residuals (reading minus calibrated model, zero mean) are taken as
    independent :math:`e_i \sim \mathcal N(0, \sigma(d_i)^2)`; :math:`(a, b)` minimise

    .. math:: -\ln L(a, b) = \sum_i \left[\ln \sigma(d_i) + \frac{e_i^2}{2\sigma(d_i)^2}\right]
              + \text{const}

    The fit is parametrised by the logarithms of :math:`\sigma` at :math:`d_{min}` and
    :math:`d_{max}` (so that :math:`\sigma > 0` on the calibrated range) and minimised
    by Newton steps in a trust region (``scipy.optimize.minimize``, ``"trust-exact"``,
    analytic gradient and Hessian) from a least-squares fit of
    :math:`\sqrt{\pi/2}\,|e_i|` on :math:`d_i` (since :math:`E|e| = \sigma\sqrt{2/\pi}`).
    The returned ``cov`` is the inverse Fisher information
    :math:`\big(\sum_i \tfrac{2}{\sigma_i^2} (1, d_i)^\mathsf{T}(1, d_i)\big)^{-1}`.

    Parameters
    ----------
    d : array_like, shape (n,)
        True distances of the calibration readings (m), at least 2 distinct values.
    residuals : array_like, shape (n,)
        Residuals of the readings (any unit, e.g. m), not all zero.

    Returns
    -------
    SensorVarianceModel

    Raises
    ------
    ValueError
        If the shapes differ, ``d`` holds fewer than two distinct values, the residuals
        are all zero or an input is not finite.
    RuntimeError
        If the optimiser fails.

    References
    ----------
    Prorok et al. (2010), Fig. 5 (standard deviation of infrared and sonar readings
    growing with the distance).
    """
    d_arr, e, lo, hi = _calibration_data(d, residuals)
    t = (d_arr - lo) / (hi - lo)
    scale = math.sqrt(float(np.mean(e**2)))
    e2 = (e / scale) ** 2  # residuals in units of their rms: sigma of order 1

    # starting values: sqrt(pi/2)|e| regressed on t, clipped to a positive floor
    design = np.column_stack([1.0 - t, t])
    coef, *_ = np.linalg.lstsq(design, np.sqrt(0.5 * math.pi * e2), rcond=None)
    start = np.log(np.maximum(coef, 0.05))
    nll, grad, hess = _sigma_objective(design, e2)
    u_hat = mle_numeric(
        nll, start, jac=grad, hess=hess, method="trust-exact", options={"gtol": 1e-6}
    )
    u_hat = u_hat + math.log(scale)
    s_lo, s_hi = np.exp(u_hat)
    b = (s_hi - s_lo) / (hi - lo)
    a = s_lo - b * lo
    sigma = a + b * d_arr
    x = np.column_stack([np.ones_like(d_arr), d_arr])
    info = (x * (2.0 / sigma**2)[:, None]).T @ x
    return SensorVarianceModel(a=float(a), b=float(b), d_min=lo, d_max=hi, cov=np.linalg.inv(info))


# --------------------------------------------------------------------------- applied
def most_likely_candidate(z: ArrayLike, z_exp: ArrayLike, params: Any) -> tuple[int, np.ndarray]:
    r"""The candidate pose whose expected ranges explain a scan best (beam model).

    For candidate poses :math:`x_j` with expected ranges :math:`z^*_{jk}` (ray casting in
    the map), the log-likelihood of the scan :math:`z_1..z_K` is
    :math:`\ell_j = \sum_k \ln p(z_k \mid z^*_{jk})` with the beam model
    (:func:`robotsense.sensor_models.log_likelihood`), and the maximum-likelihood
    candidate is :math:`\arg\max_j \ell_j` (the first one on a tie): localisation by
    maximising the likelihood over a grid of poses.

    Parameters
    ----------
    z : array_like, shape (K,)
        The scan's readings (m), K >= 1.
    z_exp : array_like, shape (m, K)
        Expected ranges of the m >= 1 candidates (m).
    params : robotsense.sensor_models.BeamParams

    Returns
    -------
    index : int
        Row of ``z_exp`` of the most likely candidate.
    log_likelihoods : numpy.ndarray, shape (m,)
        :math:`\ell_j` (``-inf`` where a reading is impossible).

    Raises
    ------
    ValueError
        If ``z`` is not 1-D with at least one reading, ``z_exp`` is not of shape
        ``(m, K)``, a value is invalid for the beam model, or every candidate has
        log-likelihood ``-inf``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.1 and section 6.3.4 (the pose that maximises the
    likelihood of a scan); maximum likelihood of chapter 7.
    """
    from .sensor_models import log_likelihood

    z_arr = as_array(z, "z")
    if z_arr.ndim != 1 or z_arr.size == 0:
        raise ValueError(f"z must have shape (K,), K >= 1 (got shape {z_arr.shape})")
    ze = as_array(z_exp, "z_exp")
    if ze.ndim != 2 or ze.shape[1] != z_arr.size or ze.shape[0] == 0:
        raise ValueError(f"z_exp must have shape (m, {z_arr.size}), m >= 1 (got shape {ze.shape})")
    ll = np.asarray(log_likelihood(z_arr, ze, params), dtype=float).reshape(ze.shape[0])
    if not np.any(np.isfinite(ll)):
        raise ValueError("z_exp: no candidate explains the scan (every log-likelihood is -inf)")
    return int(np.argmax(ll)), ll


def fuse_two_sensors(z_a: ArrayLike, z_b: ArrayLike) -> tuple[float, float, float, float]:
    r"""Fuse repeated readings of one quantity by two sensors of unknown precision.

    Each sensor's variance is estimated from its own readings by maximum likelihood,
    :math:`\hat\sigma_k^2 = \frac1{n_k}\sum_i (z_{k,i} - \bar z_k)^2` (``ddof=0``), and
    the readings are fused with these variances (plug-in inverse-variance weighting,
    :func:`mle_gaussian`):

    .. math::
        \hat x = \frac{\sum_i z_{a,i}/\hat\sigma_a^2 + \sum_i z_{b,i}/\hat\sigma_b^2}
                       {n_a/\hat\sigma_a^2 + n_b/\hat\sigma_b^2}, \qquad
        \sigma_{\hat x}^2 = \frac{1}{n_a/\hat\sigma_a^2 + n_b/\hat\sigma_b^2}.

    The sensor with the smaller variance gets the larger weight per reading; the fused
    variance is smaller than either sensor's :math:`\hat\sigma_k^2 / n_k`.

    Parameters
    ----------
    z_a, z_b : array_like, shape (n_a,), (n_b,)
        Readings of the same quantity by sensors a and b (any unit), at least 2 each.

    Returns
    -------
    x_hat, var_x_hat, var_a, var_b : float
        The fused estimate, its variance, and the two sensors' estimated variances.

    Raises
    ------
    ValueError
        If an input is not 1-D with at least 2 finite readings, or its readings are all
        equal (variance 0).

    References
    ----------
    Thrun, Burgard, Fox (2005), section 6.3.2 (parameters learnt from data); Siegwart,
    Nourbakhsh, Scaramuzza (2011), section 5.6.3 (fusion by inverse-variance weighting).
    """
    sums = []
    for name, z in (("z_a", z_a), ("z_b", z_b)):
        arr = as_array(z, name)
        if arr.ndim != 1 or arr.size < 2:
            raise ValueError(f"{name} must have shape (n,) with n >= 2 (got shape {arr.shape})")
        var = float(np.var(arr))
        if not var > 0:
            raise ValueError(f"{name} must not be all equal (its variance would be 0)")
        sums.append((float(np.sum(arr)) / var, arr.size / var, var))
    info = sums[0][1] + sums[1][1]
    return (sums[0][0] + sums[1][0]) / info, 1.0 / info, sums[0][2], sums[1][2]
