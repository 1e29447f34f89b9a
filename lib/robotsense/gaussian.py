"""Moments, Gaussians, transforming and fusing them.

Chapter 3 of the book, "Representing uncertainty: moments and Gaussian moment matching"
(moments in 1-D and 2-D, moment matching, transforming variables, combining pdfs; the
book page "Notation and conventions", "Moments and Gaussians"). A set of readings is
summarised by its
weighted moments; moment matching represents it by the normal distribution with the
same mean and (co)variance. Pushing a Gaussian through a function gives the
distribution of the transformed quantity: exactly for linear maps, approximately
(linearisation, unscented transform, Monte Carlo) for nonlinear ones such as the
range-bearing to Cartesian map of the "banana" example. Multiplying Gaussian
densities (fusion) gives the inverse-variance weighted Gaussian.

Conventions
-----------
- ``var`` is a variance, ``cov`` a covariance matrix (unit squared); a ``k``-dimensional
  Gaussian has ``mean`` of shape ``(k,)`` and ``cov`` of shape ``(k, k)``.
- Weights ``p`` are normalised to sum 1 by the functions (any positive total works,
  e.g. integer counts of a histogram); they must be >= 0 and not all zero.
- Moments are *population* moments (weights ``1/n``, ``ddof=0``), as chapter 3 of the
  book writes them; multiply the variance by ``n/(n-1)`` for the unbiased sample variance.
- A nonlinear map ``f`` for the transforms is **vectorised**: it takes an array of
  ``n`` points of shape ``(n, k)`` and returns ``(n, m)`` (a 1-D result of length
  ``n`` is read as ``m = 1``), e.g. :func:`polar_to_cartesian`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import special

from ._validate import (
    as_array,
    as_rng,
    require_nonnegative,
    require_positive,
    require_shape,
    require_size,
    scalar_or_array,
)

__all__ = [
    "correlation",
    "covariance_ellipse",
    "ellipse_axes",
    "fit_gaussian",
    "fit_normal",
    "fuse_gaussians",
    "fusion_weight",
    "gaussian_mass_within",
    "moments",
    "polar_to_cartesian",
    "prob_gaussian",
    "sigma_points",
    "transform_linear",
    "transform_linearized",
    "transform_monte_carlo",
    "transform_unscented",
]

_EPS = float(np.finfo(float).eps)

VectorMap = Callable[[np.ndarray], ArrayLike]


# --------------------------------------------------------------------------- helpers
def _int_arg(x: Any, name: str, minimum: int) -> int:
    """``x`` as a Python int >= ``minimum`` (bools and floats are rejected)."""
    if not isinstance(x, numbers.Integral) or isinstance(x, bool):
        raise ValueError(f"{name} must be an int (got {x!r})")
    if x < minimum:
        raise ValueError(f"{name} must be >= {minimum} (got {x})")
    return int(x)


def _weights(p: ArrayLike | None, shape: tuple[int, ...], zname: str) -> np.ndarray:
    """Weights of shape ``shape`` (the sample axis last), normalised to sum 1 on it."""
    if p is None:
        return np.full(shape, 1.0 / shape[-1])
    w = require_nonnegative(p, "p")
    if w.shape != shape:
        raise ValueError(
            f"p must have the same shape as the samples of {zname} (got {w.shape}, need {shape})"
        )
    total = w.sum(axis=-1, keepdims=True)
    if np.any(total <= 0):
        raise ValueError("p must not be all zero")
    return w / total


def _samples(z: ArrayLike) -> np.ndarray:
    """``z`` as an array of shape ``(..., n)`` with ``n >= 1``."""
    z_arr = as_array(z, "z")
    if z_arr.ndim == 0:
        raise ValueError("z must hold at least 1 value along its last axis (got a scalar)")
    if z_arr.shape[-1] < 1:
        raise ValueError("z must hold at least 1 value along its last axis (got 0)")
    return z_arr


def _mean_vector(mean: ArrayLike, name: str = "mean") -> np.ndarray:
    m = as_array(mean, name)
    if m.ndim != 1 or m.size < 1:
        raise ValueError(f"{name} must have shape (k,) (got shape {m.shape})")
    return m


def _covariance(cov: ArrayLike, k: int, name: str = "cov", *, definite: bool = False) -> np.ndarray:
    """A symmetric positive (semi-)definite ``(k, k)`` matrix, checked."""
    c = as_array(cov, name)
    if c.shape != (k, k):
        raise ValueError(f"{name} must have shape ({k}, {k}) to match the mean (got {c.shape})")
    scale = float(np.max(np.abs(c))) if c.size else 0.0
    if not np.allclose(c, c.T, rtol=1e-9, atol=1e-12 * max(scale, 1e-300)):
        raise ValueError(f"{name} must be symmetric")
    c = 0.5 * (c + c.T)
    lam = np.linalg.eigvalsh(c)
    tol = 1e-10 * max(float(np.max(np.abs(lam))), 1e-300)
    if definite and not np.all(lam > tol):
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {lam[0]:.3g})")
    if lam[0] < -tol:
        raise ValueError(
            f"{name} must be positive semi-definite (smallest eigenvalue {lam[0]:.3g})"
        )
    return c


def _sqrt_matrix(cov: np.ndarray) -> np.ndarray:
    """A matrix square root ``S`` with ``S Sᵀ = cov``: Cholesky, or the eigen-root if singular."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        lam, vec = np.linalg.eigh(cov)
        return vec * np.sqrt(np.clip(lam, 0.0, None))


def _apply(f: VectorMap, points: np.ndarray) -> np.ndarray:
    """``f(points)`` as an ``(n, m)`` float array, checked."""
    out = f(points)
    y = as_array(out, "f(points)")
    n = points.shape[0]
    if y.ndim == 1 and y.shape[0] == n:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != n:
        raise ValueError(
            f"f must map points of shape (n, k) to (n, m) (got shape {y.shape} for {points.shape})"
        )
    return y


def _check_callable(f: Any) -> None:
    if not callable(f):
        raise ValueError("f must be callable (a vectorised map from (n, k) to (n, m))")


# --------------------------------------------------------------------------- moments
def moments(
    z: ArrayLike, p: ArrayLike | None = None
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""Weighted population mean, variance, skewness and excess kurtosis of samples.

    With weights :math:`p_i` normalised to :math:`\sum_i p_i = 1` (equal weights
    :math:`1/n` if ``p`` is None):

    .. math::
        \mu = \sum_i p_i z_i, \quad
        \sigma^2 = \sum_i p_i (z_i - \mu)^2, \quad
        \gamma_1 = \frac{\sum_i p_i (z_i - \mu)^3}{\sigma^3}, \quad
        \gamma_2 = \frac{\sum_i p_i (z_i - \mu)^4}{\sigma^4} - 3

    With equal weights these agree with ``numpy.var(z)`` (``ddof=0``),
    ``scipy.stats.skew(z, bias=True)`` and ``scipy.stats.kurtosis(z, bias=True)``
    (Fisher, excess: 0 for a normal distribution). Integer weights are the same as
    repeating each sample that many times (a histogram with counts ``p``).

    Parameters
    ----------
    z : array_like, shape (..., n)
        Samples along the last axis (leading axes are independent sets), n >= 1.
    p : array_like, shape (..., n), optional
        Weights >= 0, same shape as ``z``, not all zero; they are normalised to sum 1
        (so counts or any positive total may be passed).

    Returns
    -------
    mean, var, skew, kurt : float or numpy.ndarray
        Mean (unit of ``z``), variance (unit²), skewness and excess kurtosis
        (dimensionless); floats for 1-D ``z``, arrays of shape ``(...)`` otherwise.

    Raises
    ------
    ValueError
        If ``z`` is empty or not finite, ``p`` is negative, has another shape or is all
        zero, or a set of samples has zero variance (up to rounding,
        :math:`\sigma^2 \le (10\,\varepsilon \max|z|)^2`): then skewness and kurtosis
        are undefined (use :func:`fit_normal` for mean and variance alone).

    References
    ----------
    Chapter 3 of the book, "Moments in one dimension"; Thrun, Burgard, Fox (2005),
    Section 2.2 (expectation and covariance); the book page "Notation and conventions",
    "Moments and Gaussians".
    """
    z_arr = _samples(z)
    w = _weights(p, z_arr.shape, "z")
    mu = np.sum(w * z_arr, axis=-1)
    dev = z_arr - mu[..., None]
    m2 = np.sum(w * dev**2, axis=-1)
    scale = np.max(np.abs(z_arr), axis=-1)
    if np.any(m2 <= (10.0 * _EPS * scale) ** 2):
        raise ValueError("z has zero variance: skewness and kurtosis are undefined")
    m3 = np.sum(w * dev**3, axis=-1)
    m4 = np.sum(w * dev**4, axis=-1)
    skew = m3 / m2**1.5
    kurt = m4 / m2**2 - 3.0
    return (
        scalar_or_array(mu),
        scalar_or_array(m2),
        scalar_or_array(skew),
        scalar_or_array(kurt),
    )


def fit_normal(
    z: ArrayLike, p: ArrayLike | None = None
) -> tuple[float | np.ndarray, float | np.ndarray]:
    r"""Fit a normal distribution :math:`\mathcal N(\mu, \sigma^2)` by moment matching.

    .. math:: \mu = \sum_i p_i z_i, \qquad \sigma^2 = \sum_i p_i (z_i - \mu)^2

    with the weights normalised to sum 1 (equal weights if ``p`` is None). The variance
    is the population variance (``ddof=0``, the maximum-likelihood estimate for
    equal weights); constant samples give ``var == 0``.

    Parameters
    ----------
    z : array_like, shape (..., n)
        Samples along the last axis, n >= 1.
    p : array_like, shape (..., n), optional
        Weights >= 0, not all zero, normalised to sum 1.

    Returns
    -------
    mu, var : float or numpy.ndarray
        Mean (unit of ``z``) and variance (unit²).

    Raises
    ------
    ValueError
        If ``z`` is empty or not finite, or ``p`` is negative, of another shape or all zero.

    References
    ----------
    Chapter 3 of the book, "Fitting a normal distribution by moment matching"; the book
    page "Notation and conventions", "Moments and Gaussians".
    """
    z_arr = _samples(z)
    w = _weights(p, z_arr.shape, "z")
    mu = np.sum(w * z_arr, axis=-1)
    var = np.sum(w * (z_arr - mu[..., None]) ** 2, axis=-1)
    return scalar_or_array(mu), scalar_or_array(var)


def fit_gaussian(Z: ArrayLike, p: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""Fit a multivariate Gaussian to ``n`` points of dimension ``k`` by moment matching.

    .. math:: \boldsymbol\mu = \sum_i p_i \mathbf z_i, \qquad
              \Sigma = \sum_i p_i (\mathbf z_i - \boldsymbol\mu)
                       (\mathbf z_i - \boldsymbol\mu)^\mathsf{T}

    with weights normalised to sum 1 (equal if ``p`` is None); for equal weights
    ``cov == numpy.cov(Z.T, bias=True)``.

    Parameters
    ----------
    Z : array_like, shape (..., n, k)
        Points in rows (leading axes are independent sets), n >= 1.
    p : array_like, shape (..., n), optional
        Weights >= 0, not all zero, normalised to sum 1.

    Returns
    -------
    mean : numpy.ndarray, shape (..., k)
    cov : numpy.ndarray, shape (..., k, k)
        Population covariance (unit²), symmetric positive semi-definite.

    Raises
    ------
    ValueError
        If ``Z`` is not at least 2-D, has no points or is not finite, or ``p`` is
        negative, of shape other than ``Z.shape[:-1]`` or all zero.

    References
    ----------
    Chapter 3 of the book, "Moments in two dimensions"; Thrun, Burgard, Fox (2005),
    Section 2.2 (covariance); the book page "Notation and conventions", "Moments and
    Gaussians".
    """
    z_arr = require_shape(Z, "Z", (None, None))
    if z_arr.shape[-2] < 1:
        raise ValueError(f"Z must hold at least 1 point (got shape {z_arr.shape})")
    w = _weights(p, z_arr.shape[:-1], "Z")
    mean = np.einsum("...i,...ij->...j", w, z_arr)
    dev = z_arr - mean[..., None, :]
    cov = np.einsum("...i,...ij,...il->...jl", w, dev, dev)
    return mean, 0.5 * (cov + np.swapaxes(cov, -1, -2))


def correlation(cov: ArrayLike) -> np.ndarray:
    r"""Correlation matrix of a covariance matrix.

    .. math:: \rho_{ij} = \frac{\Sigma_{ij}}{\sqrt{\Sigma_{ii}\,\Sigma_{jj}}}

    :math:`\rho_{ii} = 1` and :math:`|\rho_{ij}| \le 1`; for 2-D data the correlation
    coefficient is ``correlation(cov)[0, 1]``.

    Parameters
    ----------
    cov : array_like, shape (..., k, k)
        Symmetric covariance matrices with a positive diagonal.

    Returns
    -------
    numpy.ndarray, shape (..., k, k)

    Raises
    ------
    ValueError
        If ``cov`` is not square, not symmetric or has a diagonal entry <= 0.

    References
    ----------
    Chapter 3 of the book, "Moments in two dimensions".
    """
    c = require_shape(cov, "cov", (None, None))
    if c.shape[-1] != c.shape[-2]:
        raise ValueError(f"cov must be square, shape (..., k, k) (got shape {c.shape})")
    ct = np.swapaxes(c, -1, -2)
    if not np.allclose(c, ct, rtol=1e-9, atol=1e-12 * max(float(np.max(np.abs(c))), 1e-300)):
        raise ValueError("cov must be symmetric")
    diag = np.diagonal(c, axis1=-2, axis2=-1)
    if np.any(diag <= 0):
        raise ValueError("cov must have a positive diagonal (variances > 0)")
    s = np.sqrt(diag)
    rho = 0.5 * (c + ct) / (s[..., :, None] * s[..., None, :])
    rho = np.clip(rho, -1.0, 1.0)
    idx = np.arange(c.shape[-1])
    rho[..., idx, idx] = 1.0
    return rho


# --------------------------------------------------------------------------- 2-D ellipses
def covariance_ellipse(
    mean: ArrayLike, cov: ArrayLike, n_std: float = 1.0, n_points: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    r"""Points of the ``n_std`` Mahalanobis contour of a 2-D Gaussian (for plotting).

    .. math:: \mathbf x(t) = \boldsymbol\mu + k\,S \begin{pmatrix}\cos t\\ \sin t\end{pmatrix},
              \qquad S S^\mathsf{T} = \Sigma,\ t \in [0, 2\pi]

    Every point has Mahalanobis distance
    :math:`\sqrt{(\mathbf x - \boldsymbol\mu)^\mathsf{T}\Sigma^{-1}(\mathbf x - \boldsymbol\mu)}
    = k`; in 2-D the ellipse holds the probability mass :func:`gaussian_mass_within`
    ``(k)`` :math:`= 1 - e^{-k^2/2}`. The curve is closed: the last point repeats the first.

    Parameters
    ----------
    mean : array_like, shape (2,)
    cov : array_like, shape (2, 2)
        Symmetric positive semi-definite (a singular ``cov`` gives a flat ellipse).
    n_std : float, optional
        Mahalanobis radius :math:`k` > 0 (default 1).
    n_points : int, optional
        Number of points, >= 3 (default 100).

    Returns
    -------
    x, y : numpy.ndarray, shape (n_points,)

    Raises
    ------
    ValueError
        If ``mean`` or ``cov`` has the wrong shape, ``cov`` is not symmetric positive
        semi-definite, ``n_std <= 0`` or ``n_points`` is not an int >= 3.

    References
    ----------
    Chapter 3 of the book, "Moments in two dimensions"; the book page "Notation and
    conventions", "Moments and Gaussians".
    """
    m = _mean_vector(mean)
    if m.shape != (2,):
        raise ValueError(f"mean must have shape (2,) (got shape {m.shape})")
    c = _covariance(cov, 2)
    k = float(require_positive(n_std, "n_std"))
    n = _int_arg(n_points, "n_points", 3)
    lam, vec = np.linalg.eigh(c)
    s = vec * np.sqrt(np.clip(lam, 0.0, None))
    t = np.linspace(0.0, 2.0 * np.pi, n)
    pts = m[:, None] + k * s @ np.vstack([np.cos(t), np.sin(t)])
    pts[:, -1] = pts[:, 0]
    return pts[0], pts[1]


def ellipse_axes(cov: ArrayLike) -> tuple[np.ndarray, float | np.ndarray]:
    r"""Semi-axes and orientation of the 1-sigma ellipse of a 2-D covariance.

    With :math:`\Sigma = \begin{pmatrix} a & b\\ b & c\end{pmatrix}` the eigenvalues are
    :math:`\lambda_{1,2} = \frac{a+c}{2} \pm \sqrt{\left(\frac{a-c}{2}\right)^2 + b^2}`,
    the semi-axes :math:`\sqrt{\lambda_1} \ge \sqrt{\lambda_2}` and the major axis makes
    the angle :math:`\alpha = \tfrac12 \operatorname{atan2}(2b, a - c)` with the x axis.
    Scale the semi-axes by ``n_std`` for the ``n_std`` ellipse.

    Parameters
    ----------
    cov : array_like, shape (..., 2, 2)
        Symmetric positive semi-definite.

    Returns
    -------
    semi_axes : numpy.ndarray, shape (..., 2)
        Lengths (unit of the mean) sorted descending: major, minor.
    angle : float or numpy.ndarray
        Angle of the major axis in rad, in :math:`(-\pi/2, \pi/2]` (an axis has no
        direction); 0 for a circle.

    Raises
    ------
    ValueError
        If ``cov`` is not of shape (..., 2, 2), not symmetric or not positive semi-definite.
    """
    c = require_shape(cov, "cov", (2, 2))
    a, b, b2, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 0], c[..., 1, 1]
    scale = max(float(np.max(np.abs(c))), 1e-300)
    if not np.allclose(b, b2, rtol=1e-9, atol=1e-12 * scale):
        raise ValueError("cov must be symmetric")
    b = 0.5 * (b + b2)
    half_sum = 0.5 * (a + d)
    root = np.hypot(0.5 * (a - d), b)
    lam1, lam2 = half_sum + root, half_sum - root
    if np.any(lam2 < -1e-10 * scale):
        raise ValueError("cov must be positive semi-definite")
    axes = np.sqrt(np.clip(np.stack([lam1, lam2], axis=-1), 0.0, None))
    angle = 0.5 * np.arctan2(2.0 * b + 0.0, a - d)
    return axes, scalar_or_array(angle)


def gaussian_mass_within(n_std: ArrayLike, dim: int = 2) -> float | np.ndarray:
    r"""Probability mass of a Gaussian within Mahalanobis distance ``n_std`` of its mean.

    The squared Mahalanobis distance of a ``dim``-dimensional Gaussian is
    :math:`\chi^2_{dim}`-distributed, so the mass is
    :math:`P(\tfrac{dim}{2}, \tfrac{k^2}{2})` (regularised lower incomplete gamma). In 1-D
    it is :math:`\operatorname{erf}(k/\sqrt2)` (0.683, 0.954, 0.997), in 2-D
    :math:`1 - e^{-k^2/2}` (0.393, 0.865, 0.989 for k = 1, 2, 3).

    Parameters
    ----------
    n_std : array_like
        Mahalanobis radius :math:`k` >= 0.
    dim : int, optional
        Dimension >= 1 (default 2).

    Returns
    -------
    float or numpy.ndarray
        Probability in [0, 1].

    Raises
    ------
    ValueError
        If ``n_std < 0`` or ``dim`` is not an int >= 1.
    """
    k = require_nonnegative(n_std, "n_std")
    n = _int_arg(dim, "dim", 1)
    return scalar_or_array(special.gammainc(0.5 * n, 0.5 * k**2))


# --------------------------------------------------------------------------- density
def prob_gaussian(x: ArrayLike, mean: ArrayLike, cov: ArrayLike) -> float | np.ndarray:
    r"""Density of the multivariate normal :math:`\mathcal N(\boldsymbol\mu, \Sigma)` at ``x``.

    .. math:: p(\mathbf x) = \frac{1}{\sqrt{\det(2\pi\Sigma)}}
              \exp\!\left(-\tfrac12 (\mathbf x - \boldsymbol\mu)^\mathsf{T}\Sigma^{-1}
              (\mathbf x - \boldsymbol\mu)\right)

    computed with the Cholesky factor of :math:`\Sigma`.

    Parameters
    ----------
    x : array_like, shape (..., k)
        Points (vectorised over the leading axes).
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive definite.

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Density in 1/unit^k; a float for a single point of shape (k,).

    Raises
    ------
    ValueError
        If the shapes do not match or ``cov`` is not symmetric positive definite.

    References
    ----------
    Thrun, Burgard, Fox (2005), eq. 2.4; chapter 3 of the book, "Fitting a normal
    distribution by moment matching".
    """
    m = _mean_vector(mean)
    k = m.size
    c = _covariance(cov, k, definite=True)
    x_arr = require_shape(x, "x", (k,))
    low = np.linalg.cholesky(c)
    dev = (x_arr - m).reshape(-1, k)
    sol = np.linalg.solve(low, dev.T)
    maha2 = np.sum(sol**2, axis=0).reshape(x_arr.shape[:-1])
    log_det = 2.0 * np.sum(np.log(np.diag(low)))
    return scalar_or_array(np.exp(-0.5 * maha2 - 0.5 * (k * math.log(2 * math.pi) + log_det)))


# --------------------------------------------------------------------------- transforms
def transform_linear(
    mean: ArrayLike, cov: ArrayLike, A: ArrayLike, b: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    r"""Gaussian of :math:`\mathbf y = A\mathbf x + \mathbf b` for :math:`\mathbf x \sim
    \mathcal N(\boldsymbol\mu, \Sigma)` (exact).

    .. math:: \boldsymbol\mu_y = A\boldsymbol\mu + \mathbf b, \qquad
              \Sigma_y = A \Sigma A^\mathsf{T}

    Parameters
    ----------
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive semi-definite.
    A : array_like, shape (m, k)
    b : array_like, shape (m,), optional
        Offset (default zero).

    Returns
    -------
    mean_y : numpy.ndarray, shape (m,)
    cov_y : numpy.ndarray, shape (m, m)

    Raises
    ------
    ValueError
        If the shapes do not match or ``cov`` is not symmetric positive semi-definite.

    References
    ----------
    Chapter 3 of the book, "Transforming variables" ("Linear maps: exact"); Thrun,
    Burgard, Fox (2005), Section 3.2 (linear Gaussian systems); the book page "Notation
    and conventions", "Moments and Gaussians".
    """
    m = _mean_vector(mean)
    k = m.size
    c = _covariance(cov, k)
    a_mat = as_array(A, "A")
    if a_mat.ndim != 2 or a_mat.shape[1] != k:
        raise ValueError(f"A must have shape (m, {k}) to match the mean (got {a_mat.shape})")
    off = np.zeros(a_mat.shape[0]) if b is None else as_array(b, "b")
    if off.shape != (a_mat.shape[0],):
        raise ValueError(f"b must have shape ({a_mat.shape[0]},) (got shape {off.shape})")
    cov_y = a_mat @ c @ a_mat.T
    return a_mat @ m + off, 0.5 * (cov_y + cov_y.T)


def transform_linearized(
    f: VectorMap,
    mean: ArrayLike,
    cov: ArrayLike,
    jacobian: Callable[[np.ndarray], ArrayLike] | ArrayLike | None = None,
    eps: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Gaussian of :math:`\mathbf y = f(\mathbf x)` by first-order linearisation (as the EKF).

    .. math:: \boldsymbol\mu_y = f(\boldsymbol\mu), \qquad \Sigma_y = J \Sigma J^\mathsf{T},
              \qquad J = \left.\frac{\partial f}{\partial \mathbf x}\right|_{\boldsymbol\mu}

    Without ``jacobian`` the Jacobian is taken by central differences,
    :math:`J_{:,j} = (f(\boldsymbol\mu + h_j\mathbf e_j) - f(\boldsymbol\mu - h_j\mathbf e_j))
    / (2h_j)` with :math:`h_j = \varepsilon \max(1, |\mu_j|)` (all ``2k`` points in one
    call of ``f``); it is exact up to rounding for linear ``f``. The mean ignores the
    curvature of ``f`` (biased for nonlinear maps, see :func:`transform_unscented`).

    Parameters
    ----------
    f : callable
        Vectorised map from points of shape (n, k) to (n, m).
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive semi-definite.
    jacobian : callable or array_like, optional
        Either a function of the mean returning the (m, k) Jacobian, or the (m, k)
        matrix itself; default: numerical central differences.
    eps : float, optional
        Relative step of the central differences, > 0 (default 1e-6).

    Returns
    -------
    mean_y : numpy.ndarray, shape (m,)
    cov_y : numpy.ndarray, shape (m, m)

    Raises
    ------
    ValueError
        If ``f`` is not callable or returns the wrong shape, the Jacobian has the wrong
        shape, ``eps <= 0`` or ``mean``/``cov`` are invalid.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 3.3 (linearisation by Taylor expansion).
    """
    _check_callable(f)
    m = _mean_vector(mean)
    k = m.size
    c = _covariance(cov, k)
    step = float(require_positive(eps, "eps"))
    y0 = _apply(f, m[None, :])[0]
    if jacobian is None:
        h = step * np.maximum(1.0, np.abs(m))
        offsets = np.diag(h)
        y = _apply(f, np.vstack([m + offsets, m - offsets]))
        jac = ((y[:k] - y[k:]) / (2.0 * h[:, None])).T
    else:
        jac = as_array(jacobian(m) if callable(jacobian) else jacobian, "jacobian")
    if jac.shape != (y0.size, k):
        raise ValueError(f"jacobian must have shape ({y0.size}, {k}) (got shape {jac.shape})")
    cov_y = jac @ c @ jac.T
    return y0, 0.5 * (cov_y + cov_y.T)


def transform_monte_carlo(
    f: VectorMap,
    mean: ArrayLike,
    cov: ArrayLike,
    size: int = 100_000,
    rng: np.random.Generator | int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Gaussian of :math:`\mathbf y = f(\mathbf x)` by sampling (moment matching the samples).

    Draws :math:`\mathbf x_j = \boldsymbol\mu + S\mathbf u_j`, :math:`\mathbf u_j \sim
    \mathcal N(0, I)`, :math:`S S^\mathsf{T} = \Sigma`, ``j = 1..size``, and returns
    :func:`fit_gaussian` of :math:`f(\mathbf x_j)` (population covariance). The error of
    the mean is about :math:`\sqrt{\operatorname{diag}\Sigma_y / N}`.

    Parameters
    ----------
    f : callable
        Vectorised map from points of shape (n, k) to (n, m).
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive semi-definite.
    size : int, optional
        Number of samples N >= 2 (default 100 000).
    rng : numpy.random.Generator or int, optional
        Random generator (or a seed); ``None`` uses ``numpy.random.default_rng()``.

    Returns
    -------
    mean_y : numpy.ndarray, shape (m,)
    cov_y : numpy.ndarray, shape (m, m)

    Raises
    ------
    ValueError
        If ``f`` is not callable or returns the wrong shape, ``size`` is not an int >= 2,
        ``rng`` is invalid or ``mean``/``cov`` are invalid.
    """
    _check_callable(f)
    m = _mean_vector(mean)
    k = m.size
    c = _covariance(cov, k)
    n = _int_arg(size, "size", 2)
    gen = as_rng(rng)
    x = m + gen.standard_normal((n, k)) @ _sqrt_matrix(c).T
    return fit_gaussian(_apply(f, x))


def sigma_points(
    mean: ArrayLike,
    cov: ArrayLike,
    alpha: float = 1.0,
    beta: float = 2.0,
    kappa: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Sigma points and weights of the scaled unscented transform.

    With :math:`\lambda = \alpha^2 (k + \kappa) - k` and :math:`S` the lower Cholesky
    factor of :math:`\Sigma` (the eigen-root for a singular :math:`\Sigma`), the
    :math:`2k+1` points are :math:`\chi_0 = \boldsymbol\mu`,
    :math:`\chi_{\pm i} = \boldsymbol\mu \pm \sqrt{k+\lambda}\, S_{:,i}`, with weights

    .. math:: w^m_0 = \frac{\lambda}{k+\lambda}, \quad
              w^c_0 = w^m_0 + 1 - \alpha^2 + \beta, \quad
              w^m_i = w^c_i = \frac{1}{2(k+\lambda)}

    Defaults: :math:`\alpha = 1`, :math:`\beta = 2`, :math:`\kappa = 0` (Wan and
    van der Merwe; the :math:`\lambda` of Thrun et al., Table 3.4). Then
    :math:`\lambda = 0`, the points lie :math:`\sqrt k` standard deviations out,
    :math:`w^m_0 = 0` and :math:`w^c_0 = \beta = 2`, which restores the fourth moment of a
    Gaussian: in 1-D mean and variance of a quadratic :math:`f` come out exact. (Julier
    and Uhlmann's :math:`\kappa = 3 - k` does the same with :math:`\beta = 0`.)

    Parameters
    ----------
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive semi-definite.
    alpha : float, optional
        Spread of the points, > 0.
    beta : float, optional
        Prior-knowledge parameter of the covariance weight of the centre point.
    kappa : float, optional
        Secondary scaling, must satisfy ``k + kappa > 0``; None (default) means 0.

    Returns
    -------
    points : numpy.ndarray, shape (2k + 1, k)
        ``mean`` first, then the ``+`` and the ``-`` points.
    wm, wc : numpy.ndarray, shape (2k + 1,)
        Weights of the mean and of the covariance; ``wm`` sums to 1.

    Raises
    ------
    ValueError
        If ``alpha <= 0``, ``k + kappa <= 0``, or ``mean``/``cov`` are invalid.

    References
    ----------
    Julier and Uhlmann (1997); Wan and van der Merwe (2000); Thrun, Burgard, Fox (2005),
    Section 3.4 and Table 3.4.
    """
    m = _mean_vector(mean)
    k = m.size
    c = _covariance(cov, k)
    a = float(require_positive(alpha, "alpha"))
    bt = float(as_array(beta, "beta"))
    kp = 0.0 if kappa is None else float(as_array(kappa, "kappa"))
    if k + kp <= 0:
        raise ValueError(f"kappa must be > -k = {-k} (got {kp})")
    lam = a * a * (k + kp) - k
    spread = math.sqrt(k + lam) * _sqrt_matrix(c)
    points = np.vstack([m, m + spread.T, m - spread.T])
    wm = np.full(2 * k + 1, 0.5 / (k + lam))
    wc = wm.copy()
    wm[0] = lam / (k + lam)
    wc[0] = wm[0] + 1.0 - a * a + bt
    return points, wm, wc


def transform_unscented(
    f: VectorMap,
    mean: ArrayLike,
    cov: ArrayLike,
    alpha: float = 1.0,
    beta: float = 2.0,
    kappa: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Gaussian of :math:`\mathbf y = f(\mathbf x)` by the unscented transform.

    Maps the :func:`sigma_points` :math:`\chi_i` through ``f`` (one call with all
    :math:`2k+1` points) and recombines

    .. math:: \boldsymbol\mu_y = \sum_i w^m_i f(\chi_i), \qquad
              \Sigma_y = \sum_i w^c_i (f(\chi_i) - \boldsymbol\mu_y)
                         (f(\chi_i) - \boldsymbol\mu_y)^\mathsf{T}

    Exact for linear ``f`` for every choice of the parameters; for nonlinear ``f`` the
    mean is correct to second order (unlike :func:`transform_linearized`). Defaults
    :math:`\alpha = 1`, :math:`\beta = 2`, :math:`\kappa = 0` (see :func:`sigma_points`).

    Parameters
    ----------
    f : callable
        Vectorised map from points of shape (n, k) to (n, m).
    mean : array_like, shape (k,)
    cov : array_like, shape (k, k)
        Symmetric positive semi-definite.
    alpha, beta, kappa : float, optional
        Parameters of :func:`sigma_points`.

    Returns
    -------
    mean_y : numpy.ndarray, shape (m,)
    cov_y : numpy.ndarray, shape (m, m)
        Symmetric; it can be indefinite for ``kappa < 0`` or ``alpha`` far from 1.

    Raises
    ------
    ValueError
        If ``f`` is not callable or returns the wrong shape, or the parameters are
        invalid (see :func:`sigma_points`).

    References
    ----------
    Julier and Uhlmann (1997); Thrun, Burgard, Fox (2005), Table 3.4.
    """
    _check_callable(f)
    points, wm, wc = sigma_points(mean, cov, alpha, beta, kappa)
    y = _apply(f, points)
    # sum_i wm_i y_i written relative to y_0 (the weights sum to 1): for small alpha
    # wm_0 is large and negative and the plain sum would cancel
    mean_y = y[0] + wm[1:] @ (y[1:] - y[0])
    dev = y - mean_y
    cov_y = (wc[:, None] * dev).T @ dev
    return mean_y, 0.5 * (cov_y + cov_y.T)


def polar_to_cartesian(r_theta: ArrayLike) -> float | np.ndarray:
    r"""Range and bearing to Cartesian coordinates, :math:`f(r, \varphi) = (r\cos\varphi,
    r\sin\varphi)`.

    The nonlinear map of the "banana" example: a Gaussian in range and bearing becomes
    a curved distribution in x and y. Vectorised, so it can be passed as ``f`` to the
    transforms.

    Parameters
    ----------
    r_theta : array_like, shape (..., 2)
        Range r (m) and bearing :math:`\varphi` (rad) in the last axis.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        x and y in m.

    Raises
    ------
    ValueError
        If the last axis is not of length 2 or an input is not finite.
    """
    rt = require_shape(r_theta, "r_theta", (2,))
    r, phi = rt[..., 0], rt[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)


# --------------------------------------------------------------------------- fusion
def fuse_gaussians(
    means: ArrayLike, variances: ArrayLike
) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
    r"""Fuse independent Gaussian estimates of one quantity (the normalised product of
    their densities).

    Scalars (``means`` and ``variances`` of shape (n,); a single variance broadcasts):

    .. math:: \sigma^2 = \Big(\sum_i \frac{1}{\sigma_i^2}\Big)^{-1}, \qquad
              \mu = \sigma^2 \sum_i \frac{\mu_i}{\sigma_i^2}

    Vectors (``means`` of shape (n, k), ``variances`` the covariances, shape (n, k, k)):

    .. math:: \Sigma = \Big(\sum_i \Sigma_i^{-1}\Big)^{-1}, \qquad
              \boldsymbol\mu = \Sigma \sum_i \Sigma_i^{-1}\boldsymbol\mu_i

    This is the maximum-likelihood estimate from independent Gaussian readings
    (inverse-variance weighting); two equal variances give the average and
    :math:`\sigma^2/2`.

    Parameters
    ----------
    means : array_like, shape (n,) or (n, k)
        Means of the n estimates, n >= 1.
    variances : array_like, shape (n,) (or a scalar) or (n, k, k)
        Variances > 0, or symmetric positive definite covariance matrices.

    Returns
    -------
    mean, var : float, float
        For scalars.
    mean, cov : numpy.ndarray, numpy.ndarray of shapes (k,) and (k, k)
        For vectors.

    Raises
    ------
    ValueError
        If the shapes do not match, a variance is <= 0 or a covariance is not
        symmetric positive definite.

    References
    ----------
    Chapter 3 of the book, "Combining pdfs: the product of two Gaussians", and chapter
    7, "Two sonar readings of one position"; Thrun, Burgard, Fox (2005), Section 3.2
    (the Kalman filter's measurement update); the book page "Notation and conventions",
    "Moments and Gaussians" and "Maximum likelihood".
    """
    mu = as_array(means, "means")
    var = as_array(variances, "variances")
    if mu.ndim <= 1 and var.ndim <= 1:
        mu = np.atleast_1d(mu)
        require_size(mu, "means", 1)
        v = require_positive(var, "variances")
        if v.ndim == 1 and v.shape != mu.shape:
            raise ValueError(
                f"variances must have the same shape as means (got {v.shape} and {mu.shape})"
            )
        info = np.broadcast_to(1.0 / v, mu.shape)
        fused_var = 1.0 / np.sum(info)
        return float(fused_var * np.sum(info * mu)), float(fused_var)
    if mu.ndim == 2 and var.ndim == 3:
        require_size(mu, "means", 1)
        n, k = mu.shape
        if var.shape != (n, k, k):
            raise ValueError(
                f"variances must have shape ({n}, {k}, {k}) to match means (got {var.shape})"
            )
        info_sum = np.zeros((k, k))
        info_mean = np.zeros(k)
        for i in range(n):
            ci = _covariance(var[i], k, f"variances[{i}]", definite=True)
            info_i = np.linalg.inv(ci)
            info_sum += info_i
            info_mean += info_i @ mu[i]
        cov = np.linalg.inv(0.5 * (info_sum + info_sum.T))
        return cov @ info_mean, 0.5 * (cov + cov.T)
    raise ValueError(
        "means and variances must have shapes (n,) and (n,) for scalars or (n, k) and "
        f"(n, k, k) for vectors (got {mu.shape} and {var.shape})"
    )


def fusion_weight(Z: ArrayLike) -> tuple[float, float]:
    r"""The weight that makes the combination of two sensors' readings least uncertain.

    Two sensors read the same quantity at the same times: row ``i`` of ``Z`` is the
    pair :math:`(z_{1,i}, z_{2,i})`. Moment matching (:func:`fit_gaussian`, population
    covariance) gives their variances and covariance,

    .. math:: \Sigma = \begin{pmatrix} \sigma_1^2 & \sigma_{12} \\
                                       \sigma_{12} & \sigma_2^2 \end{pmatrix}.

    The combination :math:`\hat z = w z_1 + (1 - w) z_2` is the linear map
    :math:`A = (w,\ 1 - w)` of the pair, so (:func:`transform_linear`) its variance is

    .. math:: v(w) = A \Sigma A^\mathsf{T}
              = w^2 \sigma_1^2 + (1 - w)^2 \sigma_2^2 + 2 w (1 - w) \sigma_{12},

    a parabola in :math:`w` with its minimum at

    .. math:: w^* = \frac{\sigma_2^2 - \sigma_{12}}{\sigma_1^2 + \sigma_2^2 - 2\sigma_{12}}.

    For independent sensors (:math:`\sigma_{12} = 0`) this is inverse-variance
    weighting, :math:`w^* = \sigma_2^2 / (\sigma_1^2 + \sigma_2^2)`, as in
    :func:`fuse_gaussians`; with correlated errors :math:`w^*` can lie outside
    :math:`[0, 1]`. :math:`w^* = 1` means: trust sensor 1 alone.

    Parameters
    ----------
    Z : array_like, shape (n, 2)
        Paired readings of the two sensors (same unit), n >= 2, finite.

    Returns
    -------
    tuple of float
        ``(w, var)``: the weight :math:`w^*` of sensor 1 and the variance
        :math:`v(w^*)` of the combination (unit²).

    Raises
    ------
    ValueError
        If ``Z`` does not have shape (n, 2) with n >= 2 or is not finite, or if the
        difference of the readings has no spread,
        :math:`\sigma_1^2 + \sigma_2^2 - 2\sigma_{12} \le 10^{-12}(\sigma_1^2 +
        \sigma_2^2)` (then every weight gives the same variance).

    References
    ----------
    Thrun, Burgard & Fox (2005), Section 3.2 (the product of Gaussians weights two
    independent estimates by their inverse variances); the variance of a linear map is
    the error propagation law (Siegwart, Nourbakhsh & Scaramuzza 2011, chapter 4).
    """
    z_arr = require_shape(Z, "Z", (None, 2))
    if z_arr.ndim != 2 or z_arr.shape[0] < 2:
        raise ValueError(f"Z must have shape (n, 2) with n >= 2 (got shape {z_arr.shape})")
    _, cov = fit_gaussian(z_arr)
    v1, v2, c12 = float(cov[0, 0]), float(cov[1, 1]), float(cov[0, 1])
    spread = v1 + v2 - 2.0 * c12
    if not spread > 1e-12 * (v1 + v2):
        raise ValueError(
            "Z: the two sensors' readings differ by a constant (no spread of z1 - z2): "
            "every weight gives the same variance"
        )
    w = (v2 - c12) / spread
    var = w * w * v1 + (1.0 - w) ** 2 * v2 + 2.0 * w * (1.0 - w) * c12
    return float(w), float(max(var, 0.0))
