r"""Localisation: particle filters (MCL, augmented MCL) and the EKF with known landmarks.

The Bayes filter of Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), run with the
book's own models: the odometry motion model of :mod:`robotsense.motion` (Table 5.6) for
the prediction and the likelihood field or the beam model of
:mod:`robotsense.sensor_models` (Tables 6.3, 6.1) for the correction.

- Weights are kept as logarithms until they are normalised
  (:func:`normalize_log_weights`, log-sum-exp: a scan of 180 beams has likelihoods far
  below the smallest double).
- :func:`effective_sample_size`, :func:`low_variance_resample` (Table 4.4) and
  :func:`multinomial_resample`; :func:`mcl_step` (Table 8.2) resamples only when the
  effective sample size falls below a threshold.
- :func:`augmented_mcl_step` (Table 8.3): short- and long-term averages of the
  measurement likelihood decide how many particles are replaced by random poses drawn
  from the free space (:func:`sample_free_poses`), for global localisation and the
  kidnapped robot.
- :func:`weighted_mean_pose`, :func:`pose_covariance` and :func:`best_cluster`: point
  estimates of a particle set (the heading as a circular mean).
- :func:`ekf_localization_known_correspondences` (Table 7.2): the EKF with the velocity
  motion model and range-bearing landmarks.

Poses are ``(x, y, θ)`` (m, m, rad) of shape ``(M, 3)`` for ``M`` particles; every
particle operation is one array operation over all particles. Randomness comes only from
the ``rng`` argument (a :class:`numpy.random.Generator`, an int seed, or ``None``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from ._raycast import grid_tables
from ._se2 import wrap as _wrap
from ._validate import as_array, as_rng, require_positive, require_shape
from .grid import OccupancyGrid
from .motion import OMEGA_EPS, sample_motion_model_odometry
from .sensor_models import (
    BeamParams,
    LikelihoodFieldParams,
    beam_range_finder_model,
    likelihood_field_model,
)

__all__ = [
    "AugmentedMCLStep",
    "Cluster",
    "MCLParams",
    "MCLStep",
    "augmented_mcl_step",
    "best_cluster",
    "effective_sample_size",
    "ekf_localization_known_correspondences",
    "low_variance_resample",
    "mcl_log_likelihood",
    "mcl_step",
    "multinomial_resample",
    "normalize_log_weights",
    "pose_covariance",
    "sample_free_poses",
    "weighted_mean_pose",
]

#: Normalised weights must sum to 1 within this (the book's page "Notation and
#: conventions", "Localisation").
WEIGHT_TOL = 1e-9
_RESAMPLERS = ("low_variance", "multinomial")

Gen = np.random.Generator | int | None


# --------------------------------------------------------------------------- weights
def normalize_log_weights(log_w: ArrayLike) -> np.ndarray:
    r"""Normalised weights from log-weights, without underflow (log-sum-exp).

    .. math:: m = \max_i \ln w_i, \qquad
              w_i = \frac{e^{\ln w_i - m}}{\sum_j e^{\ln w_j - m}}

    along the last axis. Subtracting the maximum first makes the largest term
    :math:`e^0 = 1`, so the sum is at least 1 and nothing underflows to ``0/0``, even
    for log-likelihoods of -10⁵ (a scan of many beams).

    Parameters
    ----------
    log_w : array_like, shape (..., M)
        Log-weights (natural log); ``-inf`` (weight 0) is allowed.

    Returns
    -------
    numpy.ndarray, shape (..., M)
        Non-negative weights summing to 1 along the last axis.

    Raises
    ------
    ValueError
        If ``log_w`` is a scalar or empty, holds NaN or ``+inf``, or all weights of a
        row are ``-inf`` (nothing to normalise).

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 4.3 line 9 (the normaliser η of the importance
    weights); the book's page "Notation and conventions", "Localisation"; chapter 9.
    """
    lw = as_array(log_w, "log_w", finite=False)
    if lw.ndim == 0 or lw.shape[-1] == 0:
        raise ValueError(f"log_w must have shape (..., M) with M >= 1 (got shape {lw.shape})")
    if np.isposinf(lw).any():
        raise ValueError("log_w must not hold +inf (an infinite weight cannot be normalised)")
    m = lw.max(axis=-1, keepdims=True)
    if np.isneginf(m).any():
        raise ValueError("log_w must hold at least one finite value per row (all weights are 0)")
    w = lw - m
    np.exp(w, out=w)
    w /= w.sum(axis=-1, keepdims=True)
    return w


def _weights(w: ArrayLike, name: str = "w") -> np.ndarray:
    """``w`` as normalised 1-D weights (>= 0, sum 1 within WEIGHT_TOL)."""
    arr = as_array(w, name)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must have shape (M,) with M >= 1 (got shape {arr.shape})")
    _check_normalised(arr, name)
    return arr


def _check_normalised(arr: np.ndarray, name: str) -> None:
    if (arr < 0).any():
        raise ValueError(f"{name} must be >= 0 (got {arr[arr < 0].flat[0]})")
    total = arr.sum(axis=-1)
    bad = np.abs(total - 1.0) > WEIGHT_TOL
    if np.any(bad):
        value = np.asarray(total)[bad].flat[0] if np.ndim(total) else total
        raise ValueError(
            f"{name} must sum to 1 within {WEIGHT_TOL:g} (got {float(value)!r}); "
            "normalise it with normalize_log_weights"
        )


def effective_sample_size(w: ArrayLike) -> float | np.ndarray:
    r"""Effective sample size of normalised weights.

    .. math:: M_{eff} = \frac{1}{\sum_i w_i^2}

    along the last axis: ``M`` for equal weights, 1 when one particle holds all the
    weight. A filter resamples when it falls below a fraction of ``M`` (Thrun et al.
    2005, Section 4.3.4, "selective resampling", where the variance of the weights is
    the same criterion).

    Parameters
    ----------
    w : array_like, shape (..., M)
        Normalised weights (>= 0, summing to 1 within 1e-9 along the last axis).

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Between 1 and ``M``.

    Raises
    ------
    ValueError
        If ``w`` is a scalar or empty, not finite, negative, or does not sum to 1.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 4.3.4; the book's page "Notation and
    conventions", "Localisation"; chapter 9.
    """
    arr = as_array(w, "w")
    if arr.ndim == 0 or arr.shape[-1] == 0:
        raise ValueError(f"w must have shape (..., M) with M >= 1 (got shape {arr.shape})")
    _check_normalised(arr, "w")
    out = 1.0 / np.einsum("...i,...i->...", arr, arr)
    return float(out) if np.ndim(out) == 0 else out


def low_variance_resample(w: ArrayLike, rng: Gen = None) -> np.ndarray:
    r"""Indices of a low-variance (systematic) resampling of ``w`` (Table 4.4).

    One random number :math:`r \sim U(0, 1/M)`; the pointers
    :math:`U_m = r + m/M`, :math:`m = 0 \dots M-1`, are spaced exactly :math:`1/M`
    apart, and pointer :math:`U_m` selects the smallest :math:`i` with
    :math:`c_i \ge U_m`, :math:`c = \operatorname{cumsum}(w)`
    (``searchsorted(c, U, side="left")``, clipped to ``M - 1`` against rounding in
    the last sum). A particle of weight :math:`w_i` is drawn
    :math:`\lfloor M w_i \rfloor` or :math:`\lceil M w_i \rceil` times, and equal
    weights give every particle back once, which is why its variance is lower than
    that of :func:`multinomial_resample`.

    Parameters
    ----------
    w : array_like, shape (M,)
        Normalised weights.
    rng : numpy.random.Generator or int, optional
        Exactly one number is drawn: ``rng.uniform(0.0, 1.0 / M)``.

    Returns
    -------
    numpy.ndarray of int, shape (M,)
        Non-decreasing indices into the particle set.

    Raises
    ------
    ValueError
        If ``w`` is not 1-D, empty, negative, not finite or does not sum to 1, or
        ``rng`` is not a generator or a seed.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 4.4; the book's page "Notation and
    conventions", "Localisation"; chapter 9.
    """
    arr = _weights(w)
    gen = as_rng(rng)
    m = arr.size
    r = gen.uniform(0.0, 1.0 / m)
    u = r + np.arange(m) / m
    idx = np.searchsorted(np.cumsum(arr), u, side="left")
    np.minimum(idx, m - 1, out=idx)
    return idx


def multinomial_resample(w: ArrayLike, size: int | None = None, rng: Gen = None) -> np.ndarray:
    r"""Indices drawn independently with probabilities ``w`` (multinomial resampling).

    ``rng.choice(M, size=M if size is None else size, p=w)``: every index is an
    independent draw, so the count of particle :math:`i` is binomial with mean
    :math:`M w_i` and variance :math:`M w_i (1 - w_i)`.

    Parameters
    ----------
    w : array_like, shape (M,)
        Normalised weights.
    size : int, optional
        Number of draws (>= 0); ``None``: ``M``.
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    numpy.ndarray of int, shape (size,)

    Raises
    ------
    ValueError
        For weights as in :func:`low_variance_resample`, a negative or non-integer
        ``size`` or a bad ``rng``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 4.3.4 (Table 4.3 line 9, drawing with
    replacement); the book's page "Notation and conventions", "Localisation".
    """
    arr = _weights(w)
    n = arr.size if size is None else _count(size, "size")
    gen = as_rng(rng)
    return gen.choice(arr.size, size=n, p=arr)


def _count(x: Any, name: str, minimum: int = 0) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= {minimum} (got {x!r})")
    if x < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum} (got {x})")
    return int(x)


# --------------------------------------------------------------------------- pose estimates
def _particles(poses: ArrayLike, name: str = "poses") -> np.ndarray:
    p = require_shape(poses, name, (3,))
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"{name} must have shape (M, 3) with M >= 1 (got shape {p.shape})")
    return p


def _particle_weights(poses: np.ndarray, weights: ArrayLike | None) -> np.ndarray:
    if weights is None:
        return np.full(poses.shape[0], 1.0 / poses.shape[0])
    w = _weights(weights, "weights")
    if w.size != poses.shape[0]:
        raise ValueError(f"weights must hold one weight per pose ({poses.shape[0]}) (got {w.size})")
    return w


def weighted_mean_pose(poses: ArrayLike, weights: ArrayLike | None = None) -> np.ndarray:
    r"""Weighted mean of a particle set, the heading as a circular mean.

    .. math:: \bar x = \sum_i w_i x_i, \quad \bar y = \sum_i w_i y_i, \quad
              \bar\theta = \operatorname{atan2}\Bigl(\sum_i w_i \sin\theta_i,\
              \sum_i w_i \cos\theta_i\Bigr)

    The headings are averaged as unit vectors: the linear mean of 3.1 and -3.1 rad is 0,
    pointing the wrong way, their circular mean is π. (When the headings are spread
    evenly the vector sum is near 0 and the mean heading is meaningless; the particle
    set is then better summarised by :func:`best_cluster`.)

    Parameters
    ----------
    poses : array_like, shape (M, 3)
    weights : array_like, shape (M,), optional
        Normalised weights; ``None``: equal weights.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(x̄, ȳ, θ̄)`` with θ̄ in ``[-π, π)``.

    Raises
    ------
    ValueError
        For a bad shape or weights that are not normalised or not one per pose.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 4.3 (particle sets); the book's page
    "Notation and conventions", "Localisation" (pose estimate of a particle set).
    """
    p = _particles(poses)
    w = _particle_weights(p, weights)
    return _mean(p, w)


def _mean(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    out[:2] = w @ p[:, :2]
    out[2] = float(_wrap(math.atan2(w @ np.sin(p[:, 2]), w @ np.cos(p[:, 2]))))
    return out


def _cov(p: np.ndarray, w: np.ndarray, mean: np.ndarray) -> np.ndarray:
    d = p - mean
    d[:, 2] = _wrap(d[:, 2])
    cov = (d * w[:, None]).T @ d
    return 0.5 * (cov + cov.T)


def pose_covariance(
    poses: ArrayLike, weights: ArrayLike | None = None, mean: ArrayLike | None = None
) -> np.ndarray:
    r"""Weighted covariance of a particle set about its mean pose.

    .. math:: \Sigma = \sum_i w_i\, d_i d_i^T, \qquad
              d_i = (x_i - \bar x,\ y_i - \bar y,\ \operatorname{wrap}(\theta_i - \bar\theta))

    with the mean of :func:`weighted_mean_pose` (or ``mean``); the heading differences
    are wrapped, so a set of headings around ±π has a small variance, not one of π².
    This is the plain weighted second moment (no small-sample correction): for ``M``
    equal weights it is the biased sample covariance.

    Parameters
    ----------
    poses : array_like, shape (M, 3)
    weights : array_like, shape (M,), optional
        Normalised weights; ``None``: equal weights.
    mean : array_like, shape (3,), optional
        The pose to take the differences from; ``None``: the weighted mean.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Symmetric, positive semi-definite (m², m rad, rad²).

    Raises
    ------
    ValueError
        For bad shapes or weights.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 4.3; Section 7.4 (the pose covariance an EKF
    carries, for comparison).
    """
    p = _particles(poses)
    w = _particle_weights(p, weights)
    m = _mean(p, w) if mean is None else require_shape(mean, "mean", (3,))
    if m.shape != (3,):
        raise ValueError(f"mean must have shape (3,) (got shape {m.shape})")
    return _cov(p, w, m)


@dataclass(frozen=True)
class Cluster:
    """The heaviest cluster of a particle set (see :func:`best_cluster`).

    Attributes
    ----------
    mean : numpy.ndarray, shape (3,)
        Weighted mean pose of the cluster's particles (circular mean heading).
    cov : numpy.ndarray, shape (3, 3)
        Their weighted covariance (weights renormalised within the cluster).
    weight : float
        Total weight of the cluster, in (0, 1].
    members : numpy.ndarray of bool, shape (M,)
        Which particles belong to it.
    n_clusters : int
        Number of clusters found in the whole set.
    """

    mean: np.ndarray
    cov: np.ndarray
    weight: float
    members: np.ndarray
    n_clusters: int


def best_cluster(poses: ArrayLike, weights: ArrayLike | None = None, cell: float = 1.0) -> Cluster:
    r"""The cluster of particles with the largest total weight, and its mean pose.

    The positions are binned into square cells of side ``cell``; occupied cells that
    touch (8-neighbourhood) form one cluster (``scipy.ndimage.label``), and the cluster
    with the largest total weight wins. Its mean and covariance are those of
    :func:`weighted_mean_pose` and :func:`pose_covariance` over its members with their
    weights renormalised. During global localisation, when the particles still gather
    around several places, the mean of the whole set lies between them, often inside
    a wall; the mean of the best cluster is one of the candidate places.

    Parameters
    ----------
    poses : array_like, shape (M, 3)
    weights : array_like, shape (M,), optional
        Normalised weights; ``None``: equal weights.
    cell : float, optional
        Side of the bins (m), > 0. Clusters closer than about one cell merge.

    Returns
    -------
    Cluster

    Raises
    ------
    ValueError
        For bad shapes or weights, ``cell <= 0``, or particles spread over more than
        4·10⁷ cells of this size (choose a larger ``cell``).

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 4.3.2 (density extraction from particles, the
    histogram approach); Section 8.3.
    """
    p = _particles(poses)
    w = _particle_weights(p, weights)
    c = float(require_positive(cell, "cell"))
    ij = np.floor(p[:, :2] / c).astype(np.int64)
    ij -= ij.min(axis=0)
    shape = ij.max(axis=0) + 1
    if shape[0] * shape[1] > 4e7:
        raise ValueError(
            f"cell must be larger: the particles span {shape[0]} x {shape[1]} cells of {c} m"
        )
    occupied = np.zeros((int(shape[0]), int(shape[1])), dtype=bool)
    occupied[ij[:, 0], ij[:, 1]] = True
    labels, n = ndimage.label(occupied, structure=np.ones((3, 3), dtype=bool))
    lab = labels[ij[:, 0], ij[:, 1]]
    mass = np.bincount(lab, weights=w, minlength=n + 1)
    best = int(np.argmax(mass[1:])) + 1
    members = lab == best
    wm = w[members]
    total = float(wm.sum())
    if total > 0:
        wm = wm / total
    else:  # every particle of every cluster has weight 0 (cannot happen: weights sum to 1)
        wm = np.full(wm.size, 1.0 / wm.size)
    pm = p[members]
    mean = _mean(pm, wm)
    return Cluster(mean, _cov(pm, wm, mean), total, members, int(n))


# --------------------------------------------------------------------------- MCL
@dataclass(frozen=True)
class MCLParams:
    r"""Parameters that travel together through the steps of Monte Carlo localisation.

    Attributes
    ----------
    alpha : tuple of 4 float
        Noise of the odometry motion model ``α1..α4`` >= 0 (variances, Table 5.6: α1
        rad²/rad², α2 rad²/m², α3 m²/m², α4 m²/rad²).
    sensor : LikelihoodFieldParams or BeamParams
        The measurement model: the likelihood field (Table 6.3, default choice, fast)
        or the beam model with ray casting (Table 6.1).
    ess_threshold : float, optional
        Resample when the effective sample size is below ``ess_threshold · M``; in
        ``[0, 1]``. 0 never resamples, 1 resamples at every step (as Table 8.2 does).
        Default 0.5.
    resampling : {"low_variance", "multinomial"}, optional
        The resampler (default: :func:`low_variance_resample`).
    alpha_slow, alpha_fast : float, optional
        Decay rates of the long- and short-term averages of the measurement likelihood
        in :func:`augmented_mcl_step`, ``0 < alpha_slow < alpha_fast <= 1`` (Table 8.3
        asks for ``α_slow ≪ α_fast``). Defaults 0.001 and 0.1 (ignored by
        :func:`mcl_step`).
    sensor_offset : tuple of 3 float, optional
        Pose of the range finder in the robot frame ``(x_s, y_s, θ_s)``.

    Raises
    ------
    ValueError
        Naming the parameter and the rule.
    """

    alpha: tuple[float, float, float, float]
    sensor: LikelihoodFieldParams | BeamParams
    ess_threshold: float = 0.5
    resampling: str = "low_variance"
    alpha_slow: float = 0.001
    alpha_fast: float = 0.1
    sensor_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        a = as_array(self.alpha, "alpha")
        if a.shape != (4,) or (a < 0).any():
            raise ValueError(f"alpha must be 4 values alpha1..alpha4 >= 0 (got {self.alpha!r})")
        object.__setattr__(self, "alpha", tuple(float(v) for v in a))
        if not isinstance(self.sensor, (LikelihoodFieldParams, BeamParams)):
            raise ValueError(
                "sensor must be a LikelihoodFieldParams or a BeamParams "
                f"(got {type(self.sensor).__name__})"
            )
        t = as_array(self.ess_threshold, "ess_threshold")
        if t.shape != () or not 0.0 <= float(t) <= 1.0:
            raise ValueError(
                f"ess_threshold must be a number in [0, 1] (got {self.ess_threshold!r})"
            )
        object.__setattr__(self, "ess_threshold", float(t))
        if self.resampling not in _RESAMPLERS:
            raise ValueError(
                f"resampling must be 'low_variance' or 'multinomial' (got {self.resampling!r})"
            )
        s = as_array(self.alpha_slow, "alpha_slow")
        f = as_array(self.alpha_fast, "alpha_fast")
        if s.shape != () or f.shape != () or not 0.0 < float(s) < float(f) <= 1.0:
            raise ValueError(
                "alpha_slow and alpha_fast must satisfy 0 < alpha_slow < alpha_fast <= 1 "
                f"(got {self.alpha_slow!r} and {self.alpha_fast!r})"
            )
        object.__setattr__(self, "alpha_slow", float(s))
        object.__setattr__(self, "alpha_fast", float(f))
        off = as_array(self.sensor_offset, "sensor_offset")
        if off.shape != (3,):
            raise ValueError(
                f"sensor_offset must be (x_s, y_s, theta_s) (got {self.sensor_offset!r})"
            )
        object.__setattr__(self, "sensor_offset", tuple(float(v) for v in off))


@dataclass(frozen=True)
class MCLStep:
    """The result of one :func:`mcl_step`.

    Attributes
    ----------
    poses : numpy.ndarray, shape (M, 3)
        The particles after prediction (and resampling, if it happened).
    weights : numpy.ndarray, shape (M,)
        Their normalised weights (equal after resampling).
    log_likelihood : numpy.ndarray, shape (M,)
        ``ln p(z_t | x_t, m)`` of every predicted particle (before resampling).
    ess : float
        Effective sample size of the weights before resampling.
    resampled : bool
        Whether the step resampled.
    log_w_avg : float
        ``ln Σ w_{t-1} p(z_t | x_t, m)``: the log of the average measurement
        likelihood (with equal previous weights, of Table 8.3's ``w_avg``).
    """

    poses: np.ndarray
    weights: np.ndarray
    log_likelihood: np.ndarray
    ess: float
    resampled: bool
    log_w_avg: float


@dataclass(frozen=True)
class AugmentedMCLStep(MCLStep):
    """The result of one :func:`augmented_mcl_step`: an :class:`MCLStep` and more.

    Attributes
    ----------
    log_w_slow, log_w_fast : float
        Logs of the updated long- and short-term averages ``w_slow`` and ``w_fast``.
    p_random : float
        ``max(0, 1 - w_fast / w_slow)``, the probability with which each new particle
        was a random pose.
    n_random : int
        How many particles were replaced by random poses.
    """

    log_w_slow: float = -math.inf
    log_w_fast: float = -math.inf
    p_random: float = 0.0
    n_random: int = 0


def _grid(grid: Any) -> OccupancyGrid:
    if not isinstance(grid, OccupancyGrid):
        raise ValueError(f"grid must be an OccupancyGrid (got {type(grid).__name__})")
    return grid


def _params(params: Any) -> MCLParams:
    if not isinstance(params, MCLParams):
        raise ValueError(f"params must be an MCLParams (got {type(params).__name__})")
    return params


def mcl_log_likelihood(
    poses: ArrayLike, scan: ArrayLike, angles: ArrayLike, grid: OccupancyGrid, params: MCLParams
) -> np.ndarray:
    r"""Log-likelihood :math:`\ln p(z_t \mid x^{[m]}_t, m)` of one scan at every particle.

    The likelihood field (:func:`~robotsense.sensor_models.likelihood_field_model`, on
    the grid's own distance field, so its table of levels is reused from call to call)
    or the beam model (:func:`~robotsense.sensor_models.beam_range_finder_model`),
    whichever ``params.sensor`` is; both sum the logs of the beams' densities.

    Parameters
    ----------
    poses : array_like, shape (M, 3)
    scan : array_like, shape (k,)
        Ranges (m); ``>= z_max`` is no echo.
    angles : array_like, shape (k,)
        Beam angles relative to the sensor heading (rad).
    grid : OccupancyGrid
    params : MCLParams

    Returns
    -------
    numpy.ndarray, shape (M,)

    Raises
    ------
    ValueError
        For bad shapes, a bad grid or params (from the sensor models).

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 8.2 line 5, with Table 6.3 or 6.1.
    """
    prm = _params(params)
    _grid(grid)
    p = _particles(poses)
    z = as_array(scan, "scan")
    if z.ndim != 1:
        raise ValueError(f"scan must have shape (k,), one scan for all particles (got {z.shape})")
    if isinstance(prm.sensor, LikelihoodFieldParams):
        ll = likelihood_field_model(
            z, p, angles, grid_tables(grid).field, grid, prm.sensor, sensor_offset=prm.sensor_offset
        )
    else:
        ll = beam_range_finder_model(
            z, p, grid, prm.sensor, angles, sensor_offset=prm.sensor_offset
        )
    return np.atleast_1d(np.asarray(ll, dtype=float))


def _resample_indices(w: np.ndarray, method: str, gen: np.random.Generator) -> np.ndarray:
    if method == "low_variance":
        return low_variance_resample(w, gen)
    return multinomial_resample(w, rng=gen)


def _weigh(
    poses: np.ndarray,
    weights: np.ndarray,
    u: Any,
    scan: ArrayLike,
    angles: ArrayLike,
    grid: OccupancyGrid,
    prm: MCLParams,
    gen: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Predict and weigh: (predicted, log-likelihood, new weights, ess, log_w_avg)."""
    pred = sample_motion_model_odometry(u, poses, prm.alpha, rng=gen)
    if pred.shape != poses.shape:
        raise ValueError(
            f"u must be one odometry step (x̄_{{t-1}}, x̄_t) for all particles "
            f"(got particles of shape {pred.shape})"
        )
    ll = mcl_log_likelihood(pred, scan, angles, grid, prm)
    with np.errstate(divide="ignore"):
        log_w = np.log(weights) + ll
    if np.isnan(log_w).any() or not np.isfinite(log_w).any():
        raise ValueError(
            "scan has likelihood 0 at every particle (give the sensor model a w_rand > 0)"
        )
    top = float(log_w.max())
    log_w_avg = top + math.log(float(np.exp(log_w - top).sum()))
    new_w = normalize_log_weights(log_w)
    return pred, ll, new_w, float(1.0 / (new_w @ new_w)), log_w_avg


def _state(poses: ArrayLike, weights: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
    p = _particles(poses)
    return p, _particle_weights(p, weights)


def mcl_step(
    poses: ArrayLike,
    weights: ArrayLike | None,
    u: Any,
    scan: ArrayLike,
    angles: ArrayLike,
    grid: OccupancyGrid,
    params: MCLParams,
    rng: Gen = None,
) -> MCLStep:
    r"""One step of Monte Carlo localisation (Table 8.2, with selective resampling).

    For every particle at once:

    1. prediction, :math:`x^{[m]}_t \sim p(x_t \mid u_t, x^{[m]}_{t-1})`
       (:func:`~robotsense.motion.sample_motion_model_odometry`);
    2. weighting in log space,
       :math:`\ln w^{[m]}_t = \ln w^{[m]}_{t-1} + \ln p(z_t \mid x^{[m]}_t, m)`
       (:func:`mcl_log_likelihood`), normalised by :func:`normalize_log_weights`;
    3. resampling (:func:`low_variance_resample` or :func:`multinomial_resample`)
       only if :math:`M_{eff} = 1/\sum_m (w^{[m]}_t)^2` < ``ess_threshold · M``;
       otherwise the weights are carried to the next step.

    Table 8.2 resamples at every step (``ess_threshold = 1``); resampling only when the
    weights have become uneven keeps particles that a single misleading scan would have
    thrown away, and loses less diversity (Section 4.3.4).

    Parameters
    ----------
    poses : array_like, shape (M, 3)
        Particles at time t-1.
    weights : array_like, shape (M,), or None
        Their normalised weights; ``None``: equal.
    u : pair of array_like (x̄_{t-1}, x̄_t), or array_like of shape (2, 3)
        The odometry poses of this step.
    scan : array_like, shape (k,)
        Ranges (m) at time t.
    angles : array_like, shape (k,)
        Beam angles (rad).
    grid : OccupancyGrid
        The map.
    params : MCLParams
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    MCLStep

    Raises
    ------
    ValueError
        For bad shapes, weights, ``u``, grid, params or ``rng``, or if the scan has
        likelihood 0 at every particle.

    References
    ----------
    Thrun, Burgard, Fox (2005), Tables 4.3, 8.2; Section 4.3.4 (selective resampling).
    """
    prm = _params(params)
    p, w = _state(poses, weights)
    gen = as_rng(rng)
    pred, ll, new_w, ess, log_w_avg = _weigh(p, w, u, scan, angles, grid, prm, gen)
    m = p.shape[0]
    resample = prm.ess_threshold >= 1.0 or ess < prm.ess_threshold * m
    if resample:
        idx = _resample_indices(new_w, prm.resampling, gen)
        pred = pred[idx]
        new_w = np.full(m, 1.0 / m)
    return MCLStep(pred, new_w, ll, ess, bool(resample), log_w_avg)


def _free_mask(grid: OccupancyGrid, free: ArrayLike | None) -> np.ndarray:
    if free is None:
        return ~grid.occupied
    mask = np.asarray(free)
    if mask.dtype != bool or mask.shape != grid.shape:
        raise ValueError(
            f"free must be a boolean array of the grid's shape {grid.shape} "
            f"(got {mask.dtype} of shape {mask.shape})"
        )
    return mask


def sample_free_poses(
    grid: OccupancyGrid, size: int, free: ArrayLike | None = None, rng: Gen = None
) -> np.ndarray:
    r"""Poses drawn uniformly over the free space of a map, with uniform headings.

    A cell is drawn uniformly among the free ones, the position uniformly inside it,
    the heading uniformly in :math:`[-\pi, \pi)`: a uniform density over the free area
    and the headings, the prior of global localisation and the random particles of
    augmented MCL.

    Parameters
    ----------
    grid : OccupancyGrid
    size : int
        Number of poses, >= 0.
    free : array_like of bool, shape grid.shape, optional
        The cells to draw from; ``None``: every cell that is not occupied (which, for a
        map built from scan end points, includes space that no beam has seen, e.g.
        inside walls and outside the building).
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    numpy.ndarray, shape (size, 3)

    Raises
    ------
    ValueError
        For a bad grid, ``size``, ``free`` mask (or one without a free cell) or ``rng``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 8.3.5 (random particles), Table 8.3 line 13.
    """
    _grid(grid)
    n = _count(size, "size")
    cells = np.flatnonzero(_free_mask(grid, free))
    if cells.size == 0:
        raise ValueError("free must hold at least one free cell")
    return _draw_free(grid, cells, n, as_rng(rng))


def _draw_free(
    grid: OccupancyGrid, cells: np.ndarray, n: int, gen: np.random.Generator
) -> np.ndarray:
    pick = cells[gen.integers(0, cells.size, n)]
    rows, cols = np.divmod(pick, grid.shape[1])
    u = gen.random((n, 3))
    out = np.empty((n, 3))
    out[:, 0] = grid.origin[0] + (cols + u[:, 0]) * grid.resolution
    out[:, 1] = grid.origin[1] + (rows + u[:, 1]) * grid.resolution
    out[:, 2] = (u[:, 2] - 0.5) * (2.0 * math.pi)
    _wrap(out[:, 2], out=out[:, 2])
    return out


def _log_blend(log_old: float, rate: float, log_new: float) -> float:
    """``ln((1 - rate) e^log_old + rate e^log_new)`` (``log_old`` may be ``-inf``)."""
    if rate >= 1.0:
        return log_new
    return float(np.logaddexp(math.log1p(-rate) + log_old, math.log(rate) + log_new))


def _log_averages(log_w_slow: float, log_w_fast: float) -> tuple[float, float]:
    """Checked ``ln w_slow`` and ``ln w_fast`` (``-inf`` allowed, ``+inf`` not)."""
    slow = float(as_array(log_w_slow, "log_w_slow", finite=False))
    fast = float(as_array(log_w_fast, "log_w_fast", finite=False))
    for name, v in (("log_w_slow", slow), ("log_w_fast", fast)):
        if v == math.inf:
            raise ValueError(f"{name} must be < +inf (got {v})")
    return slow, fast


def _add_random(
    pred: np.ndarray,
    m: int,
    p_random: float,
    mask: np.ndarray,
    grid: OccupancyGrid,
    gen: np.random.Generator,
) -> int:
    """Replace each of the ``m`` particles of ``pred`` (in place) with probability
    ``p_random`` by a random pose of the free cells ``mask``; the number replaced."""
    if not p_random > 0.0:
        return 0
    replace = gen.random(m) < p_random
    n_random = int(replace.sum())
    if n_random:
        cells = np.flatnonzero(mask)
        if cells.size == 0:
            raise ValueError("free must hold at least one free cell")
        pred[replace] = _draw_free(grid, cells, n_random, gen)
    return n_random


def augmented_mcl_step(
    poses: ArrayLike,
    weights: ArrayLike | None,
    log_w_slow: float,
    log_w_fast: float,
    u: Any,
    scan: ArrayLike,
    angles: ArrayLike,
    grid: OccupancyGrid,
    params: MCLParams,
    free: ArrayLike | None = None,
    rng: Gen = None,
) -> AugmentedMCLStep:
    r"""One step of augmented MCL: random particles when the likelihood drops (Table 8.3).

    Prediction and weighting as in :func:`mcl_step`; then, with
    :math:`w_{avg} = \sum_m w^{[m]}_{t-1}\, p(z_t \mid x^{[m]}_t, m)` (for equal
    previous weights the mean of the unnormalised weights, as in Table 8.3),

    .. math:: w_{slow} \mathrel{+}= \alpha_{slow}(w_{avg} - w_{slow}), \qquad
              w_{fast} \mathrel{+}= \alpha_{fast}(w_{avg} - w_{fast}),

    and every particle of the resampled set is, with probability
    :math:`\max(0,\ 1 - w_{fast}/w_{slow})`, a random pose from the free space
    (:func:`sample_free_poses`), otherwise a draw from the weighted set. When the
    short-term average of the likelihood falls below the long-term one (the scans
    suddenly fit the particles much worse: a kidnapping, or a wrong hypothesis of a
    global localisation) random particles get a chance to find the right place.

    The averages are kept as logarithms (``ln w_slow``, ``ln w_fast``), the updates
    computed as :math:`\ln((1-\alpha) w + \alpha w_{avg})` with ``logaddexp``, since the
    likelihoods of a scan underflow. Start both at ``-inf`` (Table 8.3 starts them at
    0). The step resamples when the effective sample size is below the threshold, as
    :func:`mcl_step`, and also whenever the probability of random particles is > 0
    (otherwise a kidnapped robot, whose particles all fit equally badly, would keep
    even weights and never be recovered).

    Parameters
    ----------
    poses, weights, u, scan, angles, grid, params, rng
        As in :func:`mcl_step`; ``params.alpha_slow`` and ``params.alpha_fast`` are used.
    log_w_slow, log_w_fast : float
        Logs of the averages of the previous step (``-inf`` at the start).
    free : array_like of bool, shape grid.shape, optional
        Where random particles may be placed (see :func:`sample_free_poses`).

    Returns
    -------
    AugmentedMCLStep
        With the updated ``log_w_slow`` and ``log_w_fast`` to pass to the next step.

    Raises
    ------
    ValueError
        As :func:`mcl_step`, and for averages that are NaN or ``+inf`` or a bad ``free``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 8.3 and Section 8.3.5.
    """
    prm = _params(params)
    p, w = _state(poses, weights)
    slow, fast = _log_averages(log_w_slow, log_w_fast)
    mask = _free_mask(_grid(grid), free)
    gen = as_rng(rng)
    pred, ll, new_w, ess, log_w_avg = _weigh(p, w, u, scan, angles, grid, prm, gen)
    slow = _log_blend(slow, prm.alpha_slow, log_w_avg)
    fast = _log_blend(fast, prm.alpha_fast, log_w_avg)
    p_random = max(0.0, 1.0 - math.exp(fast - slow))
    m = int(p.shape[0])
    resample = prm.ess_threshold >= 1.0 or ess < prm.ess_threshold * m or p_random > 0.0
    n_random = 0
    if resample:
        idx = _resample_indices(new_w, prm.resampling, gen)
        pred = pred[idx]
        n_random = _add_random(pred, m, p_random, mask, grid, gen)
        new_w = np.full(m, 1.0 / m)
    return AugmentedMCLStep(
        pred, new_w, ll, ess, bool(resample), log_w_avg, slow, fast, p_random, n_random
    )


# --------------------------------------------------------------------------- EKF
def _ekf_belief(
    mu: ArrayLike, Sigma: ArrayLike, u: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked ``(μ, Σ, u)`` of the EKF: shapes (3,), (3, 3) symmetric, (2,)."""
    m = as_array(mu, "mu")
    if m.shape != (3,):
        raise ValueError(f"mu must have shape (3,) (got shape {m.shape})")
    S = as_array(Sigma, "Sigma")
    if S.shape != (3, 3):
        raise ValueError(f"Sigma must have shape (3, 3) (got shape {S.shape})")
    # np.allclose(S, S.T, rtol=1e-9, atol=1e-12) for finite S, without its NaN handling
    if not (np.abs(S - S.T) <= 1e-12 + 1e-9 * np.abs(S.T)).all():
        raise ValueError("Sigma must be symmetric")
    uu = as_array(u, "u")
    if uu.shape != (2,):
        raise ValueError(f"u must be (v, omega) (got shape {uu.shape})")
    return m, S, uu


def _ekf_features(
    z: ArrayLike, c: ArrayLike, landmarks: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked features ``z`` (K, 2), landmark indices ``c`` (K,) and ``landmarks`` (n, 2)."""
    zz = as_array(z, "z")
    if zz.ndim == 1 and zz.size == 0:
        zz = zz.reshape(0, 2)
    if zz.ndim != 2 or zz.shape[1] != 2:
        raise ValueError(f"z must have shape (K, 2), (range, bearing) rows (got shape {zz.shape})")
    if (zz[:, 0] < 0).any():
        raise ValueError("z must hold ranges >= 0 in its first column")
    lm = as_array(landmarks, "landmarks")
    if lm.ndim != 2 or lm.shape[1] != 2 or lm.shape[0] == 0:
        raise ValueError(f"landmarks must have shape (n, 2), n >= 1 (got shape {lm.shape})")
    cc = as_array(c, "c").reshape(-1) if np.ndim(c) else as_array(c, "c").reshape(1)
    if cc.shape != (zz.shape[0],):
        raise ValueError(
            f"c must hold one landmark index per row of z ({zz.shape[0]}) (got shape {cc.shape})"
        )
    if (cc != np.round(cc)).any() or (cc < 0).any() or (cc >= lm.shape[0]).any():
        raise ValueError(f"c must hold landmark indices 0 .. {lm.shape[0] - 1} (integers)")
    return zz, cc.astype(np.intp), lm


def _ekf_noise(
    dt: float, alpha: ArrayLike, var_r: float, var_phi: float
) -> tuple[float, np.ndarray, float, float]:
    """Checked ``Δt``, ``α1..α4`` and the measurement variances ``σ_r², σ_φ²``."""
    t = require_positive(dt, "dt")
    if t.shape != ():
        raise ValueError(f"dt must be a scalar (got shape {t.shape})")
    a = as_array(alpha, "alpha")
    if a.shape != (4,) or (a < 0).any():
        raise ValueError(f"alpha must be 4 values alpha1..alpha4 >= 0 (got {alpha!r})")
    vr = require_positive(var_r, "var_r")
    vp = require_positive(var_phi, "var_phi")
    if vr.shape != () or vp.shape != ():
        raise ValueError("var_r and var_phi must be scalars")
    return float(t), a, float(vr), float(vp)


def _ekf_prediction(
    mu: np.ndarray, v: float, w: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """μ̄, G, V of Table 7.2 lines 2-6, evaluated without cancellation.

    With ``ε = ω Δt`` and ``sinc(x) = sin x / x`` the entries of the table are
    ``G[0, 2] = -v Δt sin(θ + ε/2) sinc(ε/2)``, ``G[1, 2] = v Δt cos(θ + ε/2) sinc(ε/2)``,
    ``V[0, 0] = Δt cos(θ + ε/2) sinc(ε/2)``, ``V[1, 0] = Δt sin(θ + ε/2) sinc(ε/2)``,
    ``V[0, 1] = v Δt² f(θ, ε)``, ``V[1, 1] = v Δt² f(θ - π/2, ε)`` with
    ``f = (cos(θ + ε) - (sin(θ + ε) - sin θ)/ε)/ε`` (for ``|ε| < 0.01`` its Taylor series
    ``-sin θ/2 - ε cos θ/3 + ε² sin θ/8 + ε³ cos θ/30 - ε⁴ sin θ/144``, error < 1e-12): the
    same numbers as the table, which loses digits as ω → 0 (``v (sin θ - sin(θ + ωΔt))/ω²``
    cancels), and for ``|ω| < 1e-9`` (``ε = 0``) its straight-line limit.
    """
    th = mu[2]
    eps = 0.0 if abs(w) < OMEGA_EPS else w * dt
    half = 0.5 * eps
    sinc = 1.0 if half == 0.0 else math.sin(half) / half
    ch, sh = math.cos(th + half) * sinc, math.sin(th + half) * sinc
    G = np.eye(3)
    G[0, 2] = -v * dt * sh
    G[1, 2] = v * dt * ch
    V = np.zeros((3, 2))
    V[0, 0], V[1, 0] = dt * ch, dt * sh
    V[0, 1] = v * dt * dt * _turn_term(th, eps)
    V[1, 1] = v * dt * dt * _turn_term(th - 0.5 * math.pi, eps)
    V[2, 1] = dt
    # μ̄ = μ + (-r sinθ + r sin(θ+ωΔt), r cosθ - r cos(θ+ωΔt), ωΔt), r = v/ω: the
    # noise-free arc (chord form), the straight line for |ω| < 1e-9
    mu_bar = np.array([mu[0] + v * dt * ch, mu[1] + v * dt * sh, th + eps])
    return mu_bar, G, V


def _turn_term(th: float, eps: float) -> float:
    """``(cos(θ + ε) - (sin(θ + ε) - sin θ)/ε)/ε``, and its series for small ``ε``."""
    if abs(eps) < 0.01:
        s, c = math.sin(th), math.cos(th)
        return -s / 2 - eps * c / 3 + eps**2 * s / 8 + eps**3 * c / 30 - eps**4 * s / 144
    return (math.cos(th + eps) - (math.sin(th + eps) - math.sin(th)) / eps) / eps


def _ekf_predict(
    m: np.ndarray, S: np.ndarray, v: float, w: float, dt: float, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """μ̄ and Σ̄ = G Σ Gᵀ + V M Vᵀ of Table 7.2 lines 2-7."""
    mu_bar, G, V = _ekf_prediction(m, v, w, dt)
    M = np.diag([a[0] * v * v + a[1] * w * w, a[2] * v * v + a[3] * w * w])
    return mu_bar, G @ S @ G.T + V @ M @ V.T


def _ekf_correction(
    mu_bar: np.ndarray,
    S_bar: np.ndarray,
    zz: np.ndarray,
    cc: np.ndarray,
    lm: np.ndarray,
    Q: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Table 7.2 lines 8-18: the features ``zz`` of landmarks ``lm[cc]`` one after another."""
    eye = np.eye(3)
    for zi, j in zip(zz, cc, strict=True):
        d = lm[j] - mu_bar[:2]
        q = float(d @ d)
        if q == 0.0:
            raise ValueError(f"landmarks[{j}] lies at the predicted position (q = 0)")
        sq = math.sqrt(q)
        # the formula of landmark_measurement(mu_bar, lm, j)[1:], on the checked inputs
        # (the public function's own checks cost more than the rest of the update)
        z_hat = np.array([np.hypot(d[0], d[1]), _wrap(np.arctan2(d[1], d[0]) - mu_bar[2])])
        H = np.array([[-sq * d[0], -sq * d[1], 0.0], [d[1], -d[0], -q]]) / q
        Sz = H @ S_bar @ H.T + Q
        K = S_bar @ H.T @ np.linalg.inv(Sz)
        innov = zi - z_hat
        innov[1] = float(_wrap(innov[1]))
        mu_bar = mu_bar + K @ innov
        S_bar = (eye - K @ H) @ S_bar
    return mu_bar, S_bar


def ekf_localization_known_correspondences(
    mu: ArrayLike,
    Sigma: ArrayLike,
    u: ArrayLike,
    z: ArrayLike,
    c: ArrayLike,
    landmarks: ArrayLike,
    dt: float,
    alpha: ArrayLike,
    var_r: float,
    var_phi: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""One step of EKF localisation with known correspondences (Table 7.2).

    Prediction with the velocity motion model, ``u = (v, ω)``; :math:`\rho = v/\omega`,
    :math:`s_k, c_k = \sin, \cos(\theta + k\,\omega\Delta t)` at :math:`\theta = \mu_\theta`:

    .. math::
        G_t = \begin{pmatrix} 1 & 0 & \rho(c_1 - c_0)\\ 0 & 1 & \rho(s_1 - s_0)\\
              0 & 0 & 1 \end{pmatrix}, \quad
        V_t = \begin{pmatrix} (s_1 - s_0)/\omega & \rho(s_0 - s_1)/\omega
              + \rho c_1\Delta t\\ (c_0 - c_1)/\omega & -\rho(c_0 - c_1)/\omega
              + \rho s_1\Delta t\\ 0 & \Delta t \end{pmatrix}, \\
        M_t = \operatorname{diag}(\alpha_1 v^2 + \alpha_2\omega^2,\ \alpha_3 v^2 +
              \alpha_4\omega^2), \quad \bar\Sigma = G_t\Sigma G_t^T + V_t M_t V_t^T, \\
        \bar\mu = \mu + (\rho(s_1 - s_0),\ \rho(c_0 - c_1),\ \omega\Delta t)^T

    written in :math:`\varepsilon = \omega\Delta t`, free of the table's cancellation as
    ω → 0, with the straight-line limits for :math:`|\omega| < 10^{-9}`. Then for each
    feature :math:`z^i = (r, \phi)` of landmark :math:`j = c^i` in turn, the bearing of
    :math:`z^i - \hat z` wrapped to :math:`[-\pi, \pi)` (no signature row):

    .. math::
        \delta = m_j - \bar\mu_{xy}, \quad q = \delta^T\delta, \quad
        \hat z = (\sqrt q,\ \operatorname{atan2}(\delta_y, \delta_x) - \bar\mu_\theta), \quad
        H = \frac1q\begin{pmatrix} -\sqrt q\,\delta_x & -\sqrt q\,\delta_y & 0\\
            \delta_y & -\delta_x & -q\end{pmatrix}, \\
        K = \bar\Sigma H^T (H\bar\Sigma H^T + \operatorname{diag}(\sigma_r^2,
            \sigma_\phi^2))^{-1}, \quad \bar\mu \mathrel{+}= K(z^i - \hat z), \quad
        \bar\Sigma = (I - KH)\bar\Sigma

    Parameters
    ----------
    mu, Sigma, u : array_like, shapes (3,), (3, 3) and (2,)
        Mean pose at t-1 (m, m, rad), its covariance (symmetric) and the control
        ``(v, ω)`` (m/s, rad/s).
    z, c : array_like, shapes (K, 2) and (K,)
        Features ``(range, bearing)`` (m, rad), ``K = 0`` for a prediction only, and the
        index of the landmark of every feature (int).
    landmarks : array_like, shape (n, 2)
        Landmark positions (m).
    alpha : array_like, shape (4,)
        ``α1..α4`` >= 0 (variances of v and ω: m²/s² per m²/s², ...).
    dt, var_r, var_phi : float
        Time step (s); variances of the range (m²) and bearing (rad²) noise; all > 0.

    Returns
    -------
    mu, Sigma : numpy.ndarray, shapes (3,) and (3, 3)
        Mean pose at t (``μ_θ`` wrapped to ``[-π, π)``) and its covariance, symmetric.

    Raises
    ------
    ValueError
        Naming the argument: bad shapes, non-finite values, an asymmetric ``Sigma``, indices
        that are not landmarks, ``dt``, ``var_r`` or ``var_phi`` <= 0, negative ``alpha`` or
        ranges, or a landmark at the predicted position (``q = 0``).

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 7.2, Sections 7.4.1-7.4.3; the book's page "Notation
    and conventions", "Localisation"; chapter 9, "EKF and MCL on a world of landmarks".
    """
    m, S, uu = _ekf_belief(mu, Sigma, u)
    zz, cc, lm = _ekf_features(z, c, landmarks)
    dt_, a, vr, vp = _ekf_noise(dt, alpha, var_r, var_phi)
    mu_bar, S_bar = _ekf_predict(m, S, float(uu[0]), float(uu[1]), dt_, a)
    mu_bar, S_bar = _ekf_correction(mu_bar, S_bar, zz, cc, lm, np.diag([vr, vp]))
    mu_bar[2] = float(_wrap(mu_bar[2]))
    return mu_bar, 0.5 * (S_bar + S_bar.T)
