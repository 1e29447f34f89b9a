r"""Probabilistic sensor models: the beam model, the likelihood field and landmarks.

Chapter 6 of the course (Thrun, Burgard, Fox 2005, Chapter 6; the book page "Notation
and conventions", sections "Beam model", "Likelihood field", "Landmarks").

- The **beam model** (Table 6.1) explains one range reading ``z`` given the expected
  range ``z*`` (from ray casting in an :class:`~robotsense.grid.OccupancyGrid`) as a
  mixture of four causes: a hit with Gaussian noise, an unexpected obstacle in front
  (short), a failure reported as the maximum range, and a random reading. Its
  parameters are learned from data by expectation maximisation (Table 6.2).
- The **likelihood field** (Table 6.3) looks only at the end point of every beam and
  at its distance to the nearest obstacle; it is smooth in the pose and cheap, which
  makes it the model of scan matching. :func:`likelihood_field_model_reference` is the
  same, beam by beam as the table reads (the fast function is tested against it).
- The **landmark model** (:func:`landmark_detection_model`, Section 6.6 in a detection
  form with false positives) scores a detection ``(i, d, α)`` of a known landmark;
  :func:`trilaterate`, :func:`triangulate_bearings` and
  :func:`triangulate_three_bearings` recover a position (and a heading) from distances
  or bearings alone.

Scans are arrays ``(..., k)`` of ``k`` ranges (m) with beam angles ``angles`` ``(k,)``
relative to the sensor heading (rad); poses are ``(..., 3)``. The models broadcast over
the leading dimensions, so one call evaluates a scan at many poses (a particle set).
Products over beams are computed as sums of logarithms.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special

from ._raycast import grid_tables
from ._se2 import wrap as _wrap
from ._validate import (
    as_array,
    broadcast,
    require_nonnegative,
    require_positive,
    require_shape,
    scalar_or_array,
)
from .distributions import prob_normal
from .grid import OccupancyGrid, distance_field, ray_cast

__all__ = [
    "BeamParams",
    "LikelihoodFieldParams",
    "beam_components",
    "beam_model",
    "beam_range_finder_model",
    "landmark_detection_model",
    "landmark_detection_model_identity",
    "landmark_measurement",
    "learn_intrinsic_parameters",
    "likelihood_field_model",
    "likelihood_field_model_reference",
    "log_likelihood",
    "p_hit",
    "p_max",
    "p_rand",
    "p_short",
    "scan_match",
    "triangulate_bearings",
    "triangulate_three_bearings",
    "trilaterate",
]

_WEIGHT_TOL = 1e-9
_FAR_DIST = 1e100  # distance (m) that stands for "no obstacle" (outside the map, inf)
_CHUNK = 32768  # beams per block in the likelihood field (keeps temporaries in cache)


def _scalar(x: Any, name: str) -> float:
    arr = as_array(x, name)
    if arr.shape != ():
        raise ValueError(f"{name} must be a scalar (got shape {arr.shape})")
    return float(arr)


def _set_fields(obj: Any, positive: tuple[str, ...], nonnegative: tuple[str, ...]) -> float:
    """Store the fields of the frozen dataclass ``obj`` as float scalars, those named in
    ``positive`` > 0 and then those in ``nonnegative`` >= 0; the sum of the latter.

    It calls only :func:`_scalar`, which the parameter classes also call themselves: the
    library of a graded notebook's kernel (:mod:`robotsense.course.redact`) keeps the
    functions a class calls, not the functions those call in turn."""
    for name in positive:
        value = _scalar(getattr(obj, name), name)
        if not value > 0:
            raise ValueError(f"{name} must be > 0 (got {value})")
        object.__setattr__(obj, name, value)
    total = 0.0
    for name in nonnegative:
        value = _scalar(getattr(obj, name), name)
        if value < 0:
            raise ValueError(f"{name} must be >= 0 (got {value})")
        object.__setattr__(obj, name, value)
        total += value
    return total


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class BeamParams:
    r"""Intrinsic parameters of the beam model (Thrun et al. 2005, Table 6.1).

    Attributes
    ----------
    z_max : float
        Maximum range of the sensor (m), > 0.
    sigma_hit : float
        Standard deviation :math:`\sigma_{hit}` of the measurement noise (m), > 0.
    lambda_short : float
        Rate :math:`\lambda_{short}` of unexpected obstacles (1/m), > 0.
    w_hit, w_short, w_max, w_rand : float
        Mixture weights (the book's :math:`z_{hit}, z_{short}, z_{max}, z_{rand}`),
        each >= 0, summing to 1 (within 1e-9).
    max_form : {"point", "density"}, optional
        How the max-range part is written. ``"point"`` (the default, Thrun et al. 2005,
        Eq. 6.10): :math:`p_{max}(z) = 1` for :math:`z \ge z_{max}`, a probability mass
        added to densities in 1/m, so that a scan's log-likelihood ratios with max-range
        readings change with the unit of length. ``"density"``: the mass is spread
        uniformly over :math:`[z_{max}, z_{max} + z_{small}]`,
        :math:`p_{max}(z) = 1/z_{small}` there and 0 beyond, a proper density (the whole
        mixture integrates to 1 over :math:`[0, z_{max} + z_{small}]`). A sensor that
        reports "no echo" as ``z_max`` (or as ``inf``) then needs its readings clipped
        to ``z_max``.
    z_small : float, optional
        Width (m) of the max-range interval, > 0; required for ``max_form="density"``,
        must be ``None`` for ``"point"``.

    Raises
    ------
    ValueError
        Naming the parameter and the rule.
    """

    z_max: float
    sigma_hit: float
    lambda_short: float
    w_hit: float
    w_short: float
    w_max: float
    w_rand: float
    max_form: str = "point"
    z_small: float | None = None

    def __post_init__(self) -> None:
        if self.max_form not in ("point", "density"):
            raise ValueError(f"max_form must be 'point' or 'density' (got {self.max_form!r})")
        if self.max_form == "density":
            if self.z_small is None:
                raise ValueError("z_small must be given (> 0) for max_form='density'")
            z_small = _scalar(self.z_small, "z_small")
            if not z_small > 0:
                raise ValueError(f"z_small must be > 0 (got {z_small})")
            object.__setattr__(self, "z_small", z_small)
        elif self.z_small is not None:
            raise ValueError("z_small must be None for max_form='point' (a point mass)")
        total = _set_fields(
            self, ("z_max", "sigma_hit", "lambda_short"), ("w_hit", "w_short", "w_max", "w_rand")
        )
        if abs(total - 1.0) > _WEIGHT_TOL:
            raise ValueError(f"w_hit + w_short + w_max + w_rand must sum to 1 (got {total!r})")

    @property
    def weights(self) -> np.ndarray:
        """``(w_hit, w_short, w_max, w_rand)`` as an array."""
        return np.array([self.w_hit, self.w_short, self.w_max, self.w_rand])


@dataclass(frozen=True)
class LikelihoodFieldParams:
    r"""Parameters of the likelihood field model (Thrun et al. 2005, Table 6.3).

    Attributes
    ----------
    z_max : float
        Maximum range (m), > 0; readings ``z >= z_max`` are skipped.
    sigma_hit : float
        Standard deviation of the end-point noise (m), > 0.
    w_hit, w_rand : float
        Weights of the Gaussian around the nearest obstacle and of random readings;
        each >= 0, ``0 < w_hit + w_rand <= 1`` (the rest is the weight of max-range
        readings, which Table 6.3 leaves out of the product).

    Raises
    ------
    ValueError
        Naming the parameter and the rule.
    """

    z_max: float
    sigma_hit: float
    w_hit: float = 0.9
    w_rand: float = 0.1

    def __post_init__(self) -> None:
        _set_fields(self, ("z_max", "sigma_hit"), ("w_hit", "w_rand"))
        total = self.w_hit + self.w_rand
        if not 0 < total <= 1 + _WEIGHT_TOL:
            raise ValueError(f"w_hit + w_rand must be in (0, 1] (got {total!r})")


def _beam_params(params: Any, name: str = "params") -> BeamParams:
    if not isinstance(params, BeamParams):
        raise ValueError(f"{name} must be a BeamParams (got {type(params).__name__})")
    return params


def _readings(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> tuple[np.ndarray, ...]:
    """``z >= 0`` and ``0 <= z_exp <= z_max``, broadcast."""
    z_arr = require_nonnegative(z, "z")
    ze = require_nonnegative(z_exp, "z_exp")
    if np.any(ze > params.z_max):
        raise ValueError(
            f"z_exp must be <= z_max = {params.z_max} (got {ze[ze > params.z_max].flat[0]})"
        )
    return tuple(broadcast(z=z_arr, z_exp=ze))


# --------------------------------------------------------------------------- components
_PHI_ONE = 8.5  # Phi(8.5) - Phi(-8.5) is 1.0 exactly in double precision


def _hit_normaliser(ze: np.ndarray, p: BeamParams) -> np.ndarray:
    """``Phi((z_max - z*)/sigma) - Phi(-z*/sigma)``; computed only where it is not 1.0."""
    s = p.sigma_hit
    near = (ze < _PHI_ONE * s) | (p.z_max - ze < _PHI_ONE * s)
    if near.all():
        return special.ndtr((p.z_max - ze) / s) - special.ndtr(-ze / s)
    norm = np.ones(ze.shape)
    zn = ze[near]
    norm[near] = special.ndtr((p.z_max - zn) / s) - special.ndtr(-zn / s)
    return norm


def _p_hit(z: np.ndarray, ze: np.ndarray, p: BeamParams) -> np.ndarray:
    s = p.sigma_hit
    dens = np.asarray(prob_normal(z - ze, s * s)) / _hit_normaliser(ze, p)
    return np.where(z <= p.z_max, dens, 0.0)


def _p_short(z: np.ndarray, ze: np.ndarray, p: BeamParams) -> np.ndarray:
    lam = p.lambda_short
    with np.errstate(divide="ignore", invalid="ignore"):
        dens = lam * np.exp(-lam * z) / -np.expm1(-lam * ze)
    return np.where((z <= ze) & (ze > 0), dens, 0.0)


def _p_max(z: np.ndarray, p: BeamParams) -> np.ndarray:
    if p.max_form == "density":
        assert p.z_small is not None
        inside = (z >= p.z_max) & (z <= p.z_max + p.z_small)
        return np.where(inside, 1.0 / p.z_small, 0.0)
    return (z >= p.z_max).astype(float)


def _p_rand(z: np.ndarray, p: BeamParams) -> np.ndarray:
    return np.where(z < p.z_max, 1.0 / p.z_max, 0.0)


def p_hit(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""Density of a correct reading: a Gaussian around ``z_exp`` truncated to ``[0, z_max]``.

    .. math:: p_{hit}(z) = \eta\, \mathcal N(z; z^*, \sigma_{hit}^2), \qquad
              \eta = \Bigl[\Phi\Bigl(\frac{z_{max} - z^*}{\sigma_{hit}}\Bigr)
              - \Phi\Bigl(\frac{-z^*}{\sigma_{hit}}\Bigr)\Bigr]^{-1}

    for :math:`0 \le z \le z_{max}`, 0 otherwise (:math:`\Phi` the standard normal cdf;
    :math:`\mathcal N` is :func:`~robotsense.distributions.prob_normal`).

    Parameters
    ----------
    z : array_like
        Readings (m), >= 0.
    z_exp : array_like
        Expected ranges :math:`z^*` (m), in ``[0, z_max]``; broadcasts with ``z``.
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray
        Density in 1/m.

    Raises
    ------
    ValueError
        If ``z < 0``, ``z_exp`` is outside ``[0, z_max]``, the shapes do not broadcast or
        ``params`` is not a :class:`BeamParams`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (6.4)-(6.6); the book page "Notation and
    conventions", "Beam model".
    """
    p = _beam_params(params)
    z_arr, ze = _readings(z, z_exp, p)
    return scalar_or_array(_p_hit(z_arr, ze, p))


def p_short(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""Density of a reading caused by an unexpected obstacle in front of ``z_exp``.

    .. math:: p_{short}(z) = \frac{\lambda e^{-\lambda z}}{1 - e^{-\lambda z^*}}
              \quad (0 \le z \le z^*), \qquad 0 \text{ otherwise}

    (a truncated exponential, :math:`\lambda = \lambda_{short}`). For
    :math:`z^* = 0` the interval is empty and the density is 0 everywhere.

    Parameters
    ----------
    z, z_exp : array_like
        Readings and expected ranges (m), as in :func:`p_hit`.
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray
        Density in 1/m.

    Raises
    ------
    ValueError
        As :func:`p_hit`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (6.7)-(6.9).
    """
    p = _beam_params(params)
    z_arr, ze = _readings(z, z_exp, p)
    return scalar_or_array(_p_short(z_arr, ze, p))


def p_max(z: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""Point mass (or narrow uniform density) of a max-range reading (sensor failure).

    .. math:: p_{max}(z) = 1 \text{ if } z \ge z_{max}, \quad 0 \text{ otherwise}

    With ``params.max_form="point"`` (the default) a probability, not a density:
    readings at the maximum range are reported as ``z_max`` (or more), and all of them
    carry this mass. With ``max_form="density"`` the proper density
    :math:`1/z_{small}` on :math:`[z_{max}, z_{max} + z_{small}]`, 0 elsewhere.

    Parameters
    ----------
    z : array_like
        Readings (m), >= 0.
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        If ``z < 0`` or ``params`` is not a :class:`BeamParams`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (6.10).
    """
    p = _beam_params(params)
    return scalar_or_array(_p_max(require_nonnegative(z, "z"), p))


def p_rand(z: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""Density of a random (unexplained) reading: uniform on ``[0, z_max)``.

    .. math:: p_{rand}(z) = \frac{1}{z_{max}} \text{ if } 0 \le z < z_{max},
              \quad 0 \text{ otherwise}

    Parameters
    ----------
    z : array_like
        Readings (m), >= 0.
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray
        Density in 1/m.

    Raises
    ------
    ValueError
        If ``z < 0`` or ``params`` is not a :class:`BeamParams`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (6.11)-(6.12).
    """
    p = _beam_params(params)
    return scalar_or_array(_p_rand(require_nonnegative(z, "z"), p))


def beam_components(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> np.ndarray:
    r"""The four (unweighted) parts of the beam model, stacked.

    Returns ``[p_hit, p_short, p_max, p_rand]`` evaluated at ``(z, z_exp)``; the model is
    ``params.weights @ beam_components(...)``. Used by the EM learner (the
    responsibilities) and for plots of the mixture.

    Parameters
    ----------
    z, z_exp : array_like
        Readings and expected ranges (m), broadcasting to a common shape ``S``.
    params : BeamParams

    Returns
    -------
    numpy.ndarray, shape (4, *S)

    Raises
    ------
    ValueError
        As :func:`p_hit`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (6.13).
    """
    p = _beam_params(params)
    z_arr, ze = _readings(z, z_exp, p)
    return np.stack([_p_hit(z_arr, ze, p), _p_short(z_arr, ze, p), _p_max(z_arr, p),
                     _p_rand(z_arr, p)])  # fmt: skip


def _mixture(z: np.ndarray, ze: np.ndarray, p: BeamParams) -> np.ndarray:
    out = p.w_hit * _p_hit(z, ze, p)
    if p.w_short:
        out += p.w_short * _p_short(z, ze, p)
    if p.w_max:
        out += p.w_max * _p_max(z, p)
    if p.w_rand:
        out += p.w_rand * _p_rand(z, p)
    return out


def beam_model(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""The beam model of one range reading: the mixture of Table 6.1.

    .. math:: p(z \mid z^*) = w_{hit} p_{hit}(z) + w_{short} p_{short}(z)
              + w_{max} p_{max}(z) + w_{rand} p_{rand}(z)

    With ``params.max_form="point"`` (default) a density on :math:`[0, z_{max})` plus
    the point mass :math:`w_{max}` at :math:`z_{max}`:
    :math:`\int_0^{z_{max}} p\,dz + w_{max} = 1`; with ``max_form="density"`` a proper
    density, :math:`\int_0^{z_{max} + z_{small}} p\,dz = 1` (for :math:`z^* = 0`, a
    sensor inside an obstacle, :math:`p_{short}` is empty and the total is
    :math:`1 - w_{short}`).

    Parameters
    ----------
    z : array_like
        Readings (m), >= 0 (``z >= z_max`` is a max-range reading).
    z_exp : array_like
        Expected ranges (m) in ``[0, z_max]``, e.g. from
        :func:`~robotsense.grid.ray_cast`; broadcasts with ``z``.
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        As :func:`p_hit`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.1 and Eq. (6.13); the book page "Notation and
    conventions", "Beam model".
    """
    p = _beam_params(params)
    z_arr, ze = _readings(z, z_exp, p)
    return scalar_or_array(_mixture(z_arr, ze, p))


def log_likelihood(z: ArrayLike, z_exp: ArrayLike, params: BeamParams) -> float | np.ndarray:
    r"""Log-likelihood of whole scans: the sum of the logs of :func:`beam_model`.

    .. math:: \ln p(z \mid x, m) = \sum_{k=1}^{K} \ln p(z^k \mid z^{*k})

    over the last axis (the beams, assumed independent). A reading no component
    explains gives ``-inf``.

    Parameters
    ----------
    z, z_exp : array_like, shapes broadcasting to ``(..., K)``
    params : BeamParams

    Returns
    -------
    float or numpy.ndarray, shape (...)

    Raises
    ------
    ValueError
        As :func:`p_hit`, or if the inputs are scalars (there is no beam axis).

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.1 (line 8, the product over beams).
    """
    p = _beam_params(params)
    z_arr, ze = _readings(z, z_exp, p)
    if z_arr.ndim == 0:
        raise ValueError("z and z_exp must have a beam axis (got scalars)")
    with np.errstate(divide="ignore"):
        return scalar_or_array(np.log(_mixture(z_arr, ze, p)).sum(axis=-1))


# --------------------------------------------------------------------------- poses, scans
def _compose(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Pose of the sensor: ``pose ⊕ offset`` (offset in the robot frame)."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    out = np.empty(pose.shape)
    out[..., 0] = pose[..., 0] + c * offset[0] - s * offset[1]
    out[..., 1] = pose[..., 1] + s * offset[0] + c * offset[1]
    out[..., 2] = pose[..., 2] + offset[2]
    return out


def _offset(sensor_offset: Any) -> np.ndarray:
    off = as_array(sensor_offset, "sensor_offset")
    if off.shape != (3,):
        raise ValueError(
            f"sensor_offset must be (x_s, y_s, theta_s) in the robot frame (got shape {off.shape})"
        )
    return off


def _scan_pose_angles(
    scan: ArrayLike, pose: ArrayLike, angles: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Validate a scan ``(..., k)``, poses ``(..., 3)`` and angles ``(k,)``."""
    z = require_nonnegative(scan, "scan")
    if z.ndim == 0:
        raise ValueError("scan must have shape (..., k), one range per beam (got a scalar)")
    x = require_shape(pose, "pose", (3,))
    a = as_array(angles, "angles")
    if a.ndim != 1 or a.size != z.shape[-1]:
        raise ValueError(
            f"angles must have shape ({z.shape[-1]},), one angle per beam of scan "
            f"(got shape {a.shape})"
        )
    return z, x, a, _leading_shape(z, x, "scan and pose")


def _leading_shape(a: np.ndarray, b: np.ndarray, names: str) -> tuple[int, ...]:
    """The broadcast of the leading shapes (all axes but the last) of ``a`` and ``b``."""
    try:
        return np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    except ValueError:
        raise ValueError(
            f"{names} must have broadcasting leading shapes (got {a.shape[:-1]} and {b.shape[:-1]})"
        ) from None


def beam_range_finder_model(
    scan: ArrayLike,
    pose: ArrayLike,
    grid: OccupancyGrid,
    params: BeamParams,
    angles: ArrayLike,
    *,
    sensor_offset: ArrayLike = (0.0, 0.0, 0.0),
) -> float | np.ndarray:
    r"""Log-likelihood of a range scan at many poses in a grid map (Table 6.1).

    For every pose the expected ranges :math:`z^{*k}` of the beams are ray cast in
    ``grid`` (:func:`~robotsense.grid.ray_cast`, exact traversal, up to ``z_max``) from
    the sensor pose :math:`x \oplus (x_s, y_s, \theta_s)`, and

    .. math:: \ln p(z \mid x, m) = \sum_k \ln p(z^k \mid z^{*k}(x, m))

    with the mixture of :func:`beam_model`.

    Parameters
    ----------
    scan : array_like, shape (..., k)
        Ranges (m), >= 0; ``>= z_max`` means no echo. One scan for every pose, or one
        per pose (leading shapes broadcast with those of ``pose``).
    pose : array_like, shape (..., 3)
        Robot poses ``(x, y, θ)``.
    grid : OccupancyGrid
    params : BeamParams
    angles : array_like, shape (k,)
        Beam angles relative to the sensor heading (rad).
    sensor_offset : array_like, shape (3,), optional
        Pose of the sensor in the robot frame ``(x_s, y_s, θ_s)`` (m, m, rad).

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Log-likelihoods (natural log).

    Raises
    ------
    ValueError
        For a bad shape, negative or non-finite ranges, angles that do not match the
        scan, a bad ``sensor_offset``, ``grid`` or ``params``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.1 and Section 6.3.1 (expected ranges by ray
    casting); the book page "Notation and conventions", "Beam model".
    """
    p = _beam_params(params)
    z, x, a, lead = _scan_pose_angles(scan, pose, angles)
    off = _offset(sensor_offset)
    sensor = _compose(np.broadcast_to(x, lead + (3,)), off)
    n = math.prod(lead)
    z_exp = ray_cast(grid, sensor, a, p.z_max).reshape(n, a.size)
    shared = z.ndim == 1 or all(s == 1 for s in z.shape[:-1])
    zb = z.reshape(1, a.size) if shared else np.broadcast_to(z, lead + (a.size,)).reshape(n, -1)
    out = np.empty(z_exp.shape[0])
    step = max(1, _CHUNK // max(a.size, 1))  # blocks of poses: small temporaries
    with np.errstate(divide="ignore"):
        for s0 in range(0, out.size, step):
            sl = slice(s0, s0 + step)
            out[sl] = _scan_log_likelihood(zb if shared else zb[sl], z_exp[sl], p)
    return scalar_or_array(out.reshape(lead))


def _scan_log_likelihood(z: np.ndarray, ze: np.ndarray, p: BeamParams) -> np.ndarray:
    """``log(_mixture(z, ze, p)).sum(-1)`` with the parts that depend only on ``z`` once.

    ``z`` is ``(1, k)`` (one scan for every row of ``ze``) or the shape of ``ze``.
    """
    s, zm, lam = p.sigma_hit, p.z_max, p.lambda_short
    echo = z < zm
    # w_hit N(z; z*, s^2) / eta on [0, z_max]; w_max at z_max; w_rand / z_max below it
    hit_scale = np.where(z <= zm, p.w_hit / math.sqrt(2.0 * math.pi * s * s), 0.0)
    if p.max_form == "density":
        assert p.z_small is not None
        at_max = p.w_max / p.z_small
        floor = np.where(echo, p.w_rand / zm, np.where(z <= zm + p.z_small, at_max, 0.0))
    else:
        floor = np.where(echo, p.w_rand / zm, p.w_max)
    q = ze - z
    q *= q
    q *= -0.5 / (s * s)
    low = float(floor.min())
    if low > 0.0:
        # e^q below e^-60 of the floor cannot change floor + ...: cut q there (exp is
        # slow for the huge negative q of readings far from z*)
        cut = math.log(low) - math.log(2.0 * float(hit_scale.max()) + 1e-300) - 60.0
        np.maximum(q, max(cut, -745.0), out=q)
    np.exp(q, out=q)
    q *= hit_scale
    near = ze < _PHI_ONE * s
    near |= ze > zm - _PHI_ONE * s
    if near.any():  # the truncation of the Gaussian to [0, z_max] matters
        zn = ze[near]
        q[near] /= special.ndtr((zm - zn) / s) - special.ndtr(-zn / s)
    if p.w_short:
        # w_short lam e^(-lam z) / (1 - e^(-lam z*)) on [0, z*]
        x = ze * -lam
        den = np.exp(x)
        np.subtract(1.0, den, out=den)
        small = x > -1e-3  # 1 - e^(-x) loses digits: expm1 there (rare)
        if small.any():
            den[small] = -np.expm1(x[small])
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(p.w_short * lam * np.exp(-lam * z), den, out=den)
        mask = z <= ze
        mask &= ze > 0
        np.add(q, den, out=q, where=mask)
    q += floor
    np.log(q, out=q)
    return q.sum(axis=-1)


# --------------------------------------------------------------------------- learning
def learn_intrinsic_parameters(
    z: ArrayLike,
    z_exp: ArrayLike,
    init: BeamParams,
    n_iter: int = 200,
    tol: float = 1e-10,
    *,
    m_step: str = "exact",
) -> tuple[BeamParams, np.ndarray]:
    r"""Fit the beam model's parameters to readings with known expected ranges (EM).

    Expectation maximisation in the form of Table 6.2. E-step: the responsibility of
    cause :math:`c \in \{hit, short, max, rand\}` for reading :math:`z_i` is

    .. math:: e_{c,i} = \frac{w_c\, p_c(z_i \mid z^*_i)}
              {\sum_{c'} w_{c'}\, p_{c'}(z_i \mid z^*_i)}

    **weighted by the current mixture weights** :math:`w_c` (Table 6.2 normalises the
    unweighted :math:`p_c`: not EM for a mixture, nor converging to the maximum
    likelihood). The closed-form M-step of Table 6.2 (``m_step="book"``) is

    .. math:: w_c = \frac{1}{N}\sum_i e_{c,i}, \quad
              \sigma_{hit}^2 = \frac{\sum_i e_{hit,i}(z_i - z^*_i)^2}{\sum_i e_{hit,i}},
              \quad \lambda_{short} = \frac{\sum_i e_{short,i}}{\sum_i e_{short,i} z_i}

    The weights' update is exact; those of :math:`\sigma_{hit}` and :math:`\lambda_{short}`
    (an untruncated normal's and exponential's) only when :math:`\sigma_{hit} \ll z^*,
    z_{max} - z^*` and :math:`\lambda_{short} z^* \gg 1`, since :math:`p_{hit}` lives on
    :math:`[0, z_{max}]` and :math:`p_{short}` on :math:`[0, z^*]`. Otherwise
    :math:`\lambda_{short}` comes out too large (a truncated exponential's mean is below
    :math:`1/\lambda`): a true 0.70 on :math:`z^*` of a few metres comes back as about
    1.2. ``m_step="exact"`` (the default) maximises the truncated densities' part of the
    expected log-likelihood by bounded 1-D searches in :math:`\ln\sigma` and
    :math:`\ln\lambda` (true EM: about 0.7 on the same data; ``"book"`` shows the bias).
    The log-likelihood never decreases: a book update that would lower its part of the
    expected complete-data log-likelihood is moved back towards the previous value by
    geometric halving (a generalised EM step; never needed where the formulas are exact).

    Parameters
    ----------
    z : array_like, shape (n,)
        Readings (m), >= 0.
    z_exp : array_like, shape (n,)
        Their expected ranges (m), in ``[0, z_max]``.
    init : BeamParams
        Starting parameters (``z_max`` is kept fixed). A weight that starts at 0 stays 0.
    n_iter : int, optional
        Maximum number of iterations, >= 1.
    tol : float, optional
        Stop when the log-likelihood rises by at most ``tol * max(1, |L|)``, >= 0.
    m_step : {"exact", "book"}, optional
        The update of ``sigma_hit`` and ``lambda_short`` (see above), default "exact".

    Returns
    -------
    params : BeamParams
        The fitted parameters.
    log_likelihoods : numpy.ndarray, shape (iterations + 1,)
        :math:`\sum_i \ln p(z_i \mid z^*_i)` at ``init`` and after every iteration;
        never decreasing.

    Raises
    ------
    ValueError
        If ``z`` and ``z_exp`` are not 1-D of one length with at least 2 readings, a
        reading is not valid (see :func:`p_hit`), ``init`` is not a
        :class:`BeamParams`, ``n_iter < 1``, ``tol < 0`` or ``m_step`` is unknown.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.2 and Section 6.3.3; the book page "Notation and
    conventions", "Beam model".
    """
    p = _beam_params(init, "init")
    if m_step not in ("book", "exact"):
        raise ValueError(f"m_step must be 'book' or 'exact' (got {m_step!r})")
    z_arr, ze = _readings(z, z_exp, p)
    tol_f = _em_limits(z_arr, n_iter, tol)
    fitted, history = _em_iterations(z_arr, ze, p, n_iter, tol_f, m_step)
    return fitted, np.asarray(history)


def _em_limits(z: np.ndarray, n_iter: Any, tol: Any) -> float:
    """Check the readings' shape ``(n,)``, ``n >= 2``, ``n_iter >= 1`` and ``tol >= 0``."""
    if z.ndim != 1 or z.size < 2:
        raise ValueError(
            f"z and z_exp must have shape (n,) with n >= 2 readings (got shape {z.shape})"
        )
    if isinstance(n_iter, bool) or not isinstance(n_iter, (int, np.integer)) or n_iter < 1:
        raise ValueError(f"n_iter must be an integer >= 1 (got {n_iter!r})")
    tol_f = _scalar(tol, "tol")
    if tol_f < 0:
        raise ValueError(f"tol must be >= 0 (got {tol_f})")
    return tol_f


def _dens_hit(z: np.ndarray, ze: np.ndarray, zm: float, sigma: float) -> np.ndarray:
    return _p_hit(z, ze, BeamParams(zm, sigma, 1.0, 1.0, 0.0, 0.0, 0.0))


def _dens_short(z: np.ndarray, ze: np.ndarray, zm: float, lam: float) -> np.ndarray:
    return _p_short(z, ze, BeamParams(zm, 1.0, lam, 1.0, 0.0, 0.0, 0.0))


def _q_hit(sigma: float, e: np.ndarray, z: np.ndarray, ze: np.ndarray, zm: float) -> float:
    """``sum_i e_i ln p_hit(z_i)`` from the log-density (no underflow)."""
    used = e > 0
    zu, zeu = z[used], ze[used]
    norm = special.ndtr((zm - zeu) / sigma) - special.ndtr(-zeu / sigma)
    logp = -0.5 * (zu - zeu) ** 2 / sigma**2 - math.log(sigma * math.sqrt(2 * math.pi))
    return float(e[used] @ (logp - np.log(norm)))


def _q_short(lam: float, e: np.ndarray, z: np.ndarray, ze: np.ndarray) -> float:
    """``sum_i e_i ln p_short(z_i)`` (``e_i > 0`` only where ``z_i <= z*_i``)."""
    used = e > 0
    logp = math.log(lam) - lam * z[used] - np.log(-np.expm1(-lam * ze[used]))
    return float(e[used] @ logp)


def _em_iterations(
    z: np.ndarray, ze: np.ndarray, p: BeamParams, n_iter: int, tol: float, m_step: str
) -> tuple[BeamParams, list[float]]:
    """EM from ``p`` (:func:`learn_intrinsic_parameters`): the fitted parameters and the
    log-likelihood at ``p`` and after every iteration."""
    n = z.size
    zm = p.z_max
    resid2 = (z - ze) ** 2
    c_max, c_rand = _p_max(z, p), _p_rand(z, p)
    w = p.weights
    sigma, lam = p.sigma_hit, p.lambda_short
    c_hit, c_short = _dens_hit(z, ze, zm, sigma), _dens_short(z, ze, zm, lam)
    history: list[float] = []
    while True:
        weighted = np.stack([w[0] * c_hit, w[1] * c_short, w[2] * c_max, w[3] * c_rand])
        total = weighted.sum(axis=0)
        with np.errstate(divide="ignore"):
            ll = float(np.log(total).sum())
        history.append(ll)
        if len(history) > n_iter or (
            len(history) >= 2 and history[-1] - history[-2] <= tol * max(1.0, abs(ll))
        ):
            break
        # E-step
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(total > 0, weighted / total, 0.0)
        s = e.sum(axis=1)
        # M-step
        w = s / n
        if s[0] > 0:
            sig_new = math.sqrt(float(e[0] @ resid2) / s[0])
            sigma = _m_update(sigma, sig_new, lambda v, e0=e[0]: _q_hit(v, e0, z, ze, zm), m_step)
        if s[1] > 0 and float(e[1] @ z) > 0:
            lam_new = s[1] / float(e[1] @ z)
            lam = _m_update(lam, lam_new, lambda v, e1=e[1]: _q_short(v, e1, z, ze), m_step)
        c_hit, c_short = _dens_hit(z, ze, zm, sigma), _dens_short(z, ze, zm, lam)
    w = w / w.sum()
    w_hit, w_short, w_max, w_rand = (float(v) for v in w)
    fitted = BeamParams(
        zm, sigma, lam, w_hit, w_short, w_max, w_rand, max_form=p.max_form, z_small=p.z_small
    )
    return fitted, history


def _m_update(old: float, new: float, q: Any, m_step: str) -> float:
    """M-step of one positive parameter that never lowers its part ``q`` of Q.

    ``"book"``: the closed form ``new``, moved back towards ``old`` (geometric halving)
    while it would lower ``q``. ``"exact"``: the maximiser of ``q`` in ``ln`` of the
    parameter, searched within a factor 20 around both values.
    """
    q_old = q(old)
    if not new > 0 or not math.isfinite(new):
        return old
    if m_step == "exact":
        lo = math.log(min(old, new)) - 3.0
        hi = math.log(max(old, new)) + 3.0

        def neg(s: float) -> float:
            with np.errstate(all="ignore"):
                val = q(math.exp(s))
            return -val if math.isfinite(val) else 1e300

        res = optimize.minimize_scalar(
            neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}
        )
        best = math.exp(float(res.x))
        return best if -neg(float(res.x)) >= q_old else old
    cand = new
    for _ in range(40):
        if q(cand) >= q_old:
            return cand
        cand = math.sqrt(cand * old)
    return old


# --------------------------------------------------------------------------- likelihood field
def _field(field: ArrayLike, grid: OccupancyGrid) -> np.ndarray:
    """The field as a float array of the grid's shape, values >= 0 (inf allowed).

    The grid's own field (:attr:`GridTables.field <robotsense._raycast.GridTables.field>`,
    the object itself) is returned unchecked: it is built once per grid from the
    Euclidean distance transform (>= 0 or inf, never NaN, of the grid's shape) and is
    read-only, so checking its millions of cells again on every call (the MCL hot path)
    would only cost time. Any other array is checked here.
    """
    own = grid_tables(grid).field_if_built()  # never build it just for this check
    if own is not None and field is own:
        return own
    try:
        f = np.asarray(field, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError("field must be a numeric array of distances (m)") from exc
    if f.shape != grid.shape:
        raise ValueError(
            f"field must have the shape of the grid {grid.shape} (got shape {f.shape})"
        )
    if f.size and not f.min() >= 0:  # also catches NaN
        raise ValueError("field must hold distances >= 0 (no NaN)")
    return f


def _padded(f: np.ndarray) -> np.ndarray:
    """``f`` with its edge cells repeated around it, infinities replaced by a far value.

    The border only serves the interpolation of points inside the map's edge cells
    (between their centres and the map's edge); points outside the map are far anyway.
    """
    return np.pad(np.minimum(f, _FAR_DIST), 1, mode="edge")


def _field_inputs(
    scan: ArrayLike,
    pose: ArrayLike,
    angles: ArrayLike,
    field: ArrayLike,
    grid: OccupancyGrid,
    params_lf: LikelihoodFieldParams,
    sensor_offset: ArrayLike,
    interpolation: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...], np.ndarray, np.ndarray]:
    """Validate the arguments of the likelihood field: ``z, poses, a, lead, offset, field``
    (``poses`` broadcast to the leading shape ``lead`` and flattened to ``(n, 3)``)."""
    if not isinstance(grid, OccupancyGrid):
        raise ValueError(f"grid must be an OccupancyGrid (got {type(grid).__name__})")
    if not isinstance(params_lf, LikelihoodFieldParams):
        raise ValueError(
            f"params_lf must be a LikelihoodFieldParams (got {type(params_lf).__name__})"
        )
    if interpolation not in ("nearest", "bilinear"):
        raise ValueError(f"interpolation must be 'nearest' or 'bilinear' (got {interpolation!r})")
    z, x, a, lead = _scan_pose_angles(scan, pose, angles)
    poses = np.broadcast_to(x, lead + (3,)).reshape(-1, 3)
    return z, poses, a, lead, _offset(sensor_offset), _field(field, grid)


class _Mixture(NamedTuple):
    r"""The factor of one beam in Table 6.3, :math:`q(d) = w_{hit}\,\mathcal N(d; 0,
    \sigma_{hit}^2) + w_{rand}/z_{max}`, as the fast path evaluates it.

    ``q(d) = gauss_scale exp(gauss_exp d²) + floor_q``. Beyond ``d_cut`` the Gaussian part
    is below :math:`e^{-60}` of the random part, so distances are cut there (no sum
    changes, and ``exp`` is spared its slow path). ``group``: factors multiplied per log
    (1: one log per beam); every factor lies in ``[floor_q, q_max]``, so a product of
    ``group`` of them neither underflows nor overflows.
    """

    gauss_scale: float
    gauss_exp: float
    floor_q: float
    d_cut: float
    group: int

    @classmethod
    def of(cls, pr: LikelihoodFieldParams) -> _Mixture:
        var = pr.sigma_hit**2
        gauss_scale = pr.w_hit / math.sqrt(2.0 * math.pi * var)
        gauss_exp = -0.5 / var
        floor_q = pr.w_rand / pr.z_max
        d_cut = _FAR_DIST
        if floor_q > 0.0 and gauss_scale > 0.0:
            d_cut = math.sqrt((math.log(gauss_scale / floor_q) + 60.0) / -gauss_exp)
            d_cut = min(max(d_cut, 0.0), _FAR_DIST)
        q_max = gauss_scale + floor_q
        group = 1
        if floor_q > 0.0 and math.isfinite(q_max):
            group = int(min(16.0, 600.0 / max(-math.log(floor_q), math.log(q_max), 1.0)))
        return cls(gauss_scale, gauss_exp, floor_q, d_cut, group)

    def factors(self, dist: np.ndarray) -> np.ndarray:
        """``q(dist)``, computed in place in ``dist`` (distances in m, already cut)."""
        q = np.multiply(dist, dist, out=dist)
        q *= self.gauss_exp
        np.exp(q, out=q)
        q *= self.gauss_scale
        q += self.floor_q
        return q


class _EndPoints:
    """End points of the beams in the map's cell units, a chunk of poses at a time.

    With one scan for every pose the beams with an echo are kept as offsets in the sensor
    frame (cells), and the end points of a chunk are one small matrix product; with one
    scan per pose every beam is kept and ``mask`` marks those with an echo.
    """

    def __init__(
        self,
        z: np.ndarray,
        poses: np.ndarray,
        a: np.ndarray,
        off: np.ndarray,
        grid: OccupancyGrid,
        z_max: float,
        lead: tuple[int, ...],
    ) -> None:
        res = grid.resolution
        n, k = poses.shape[0], a.size
        self.z_max = z_max
        self.ab: np.ndarray | None = None
        self.zs: np.ndarray | None = None
        if z.ndim == 1 or all(s == 1 for s in z.shape[:-1]):
            z1 = z.reshape(-1)
            valid = np.flatnonzero(z1 < z_max)
            zr = z1[valid] / res
            beta = a[valid] + off[2]
            self.ab = np.stack([zr * np.cos(beta), zr * np.sin(beta), np.ones(valid.size)])
            self.per_pose = max(valid.size, 1)
        else:
            self.zs = np.broadcast_to(z, lead + (k,)).reshape(n, k)
            self.cb, self.sb = np.cos(a + off[2]), np.sin(a + off[2])
            self.per_pose = max(k, 1)
        self.res = res
        sensor = _compose(poses, np.array([off[0], off[1], 0.0]))
        self.X = (sensor[:, 0] - grid.origin[0]) / res
        self.Y = (sensor[:, 1] - grid.origin[1]) / res
        self.ct, self.st = np.cos(poses[:, 2]), np.sin(poses[:, 2])

    def chunks(self) -> Iterator[tuple[slice, np.ndarray, np.ndarray | None]]:
        """The poses ``sl`` of every chunk (about ``_CHUNK`` beams) and :meth:`chunk`."""
        n = self.X.size
        step = max(1, _CHUNK // self.per_pose)
        for s0 in range(0, n, step):
            sl = slice(s0, min(s0 + step, n))
            yield (sl, *self.chunk(sl))

    def chunk(self, sl: slice) -> tuple[np.ndarray, np.ndarray | None]:
        """``uv`` ``(2 m, w)`` (rows ``0 .. m-1``: ``u``, then ``v``) and the echo mask."""
        m = sl.stop - sl.start
        ct, st = self.ct, self.st
        if self.ab is not None:
            # rows 0..m-1: u = X + cos(th) a - sin(th) b, rows m..2m-1: v (cells)
            rot = np.empty((2 * m, 3))
            rot[:m, 0], rot[:m, 1], rot[:m, 2] = ct[sl], -st[sl], self.X[sl]
            rot[m:, 0], rot[m:, 1], rot[m:, 2] = st[sl], ct[sl], self.Y[sl]
            return rot @ self.ab, None
        assert self.zs is not None
        zz = self.zs[sl]
        mask = zz < self.z_max
        zr = np.where(mask, zz, 0.0) / self.res
        c_, s_ = ct[sl, None], st[sl, None]
        cb, sb = self.cb, self.sb
        uv = np.concatenate([zr * (c_ * cb - s_ * sb), zr * (s_ * cb + c_ * sb)])
        uv[:m] += self.X[sl, None]
        uv[m:] += self.Y[sl, None]
        return uv, mask


# The four ways of looking up the factors q of the end points ``uv`` (cells, changed in
# place), one chosen per call by :func:`_choose_lookup`.
def _halves(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Views of the column coordinates ``u`` (first half) and rows ``v`` of ``uv``."""
    m = uv.shape[0] // 2
    return uv[:m], uv[m:]


def _bordered_cells(uv: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Flat indices of the end points' cells in a table with a one-cell border, the
    points outside the map clipped into the border."""
    rows, cols = shape
    u, v = _halves(uv)
    np.floor(uv, out=uv)
    np.clip(u, -1.0, float(cols), out=u)
    np.clip(v, -1.0, float(rows), out=v)
    v += 1.0
    v *= cols + 2
    v += u
    v += 1.0
    return v.astype(np.intp)


def _q_levels(
    index: np.ndarray, qtab: np.ndarray, shape: tuple[int, int], uv: np.ndarray
) -> np.ndarray:
    """The grid's own field: the level of each end point's cell, then its factor."""
    return qtab.take(index.take(_bordered_cells(uv, shape)))


def _q_bordered(
    table: np.ndarray, mix: _Mixture, shape: tuple[int, int], uv: np.ndarray
) -> np.ndarray:
    """Any field, many end points: a table of cut distances with a border at ``d_cut``."""
    return mix.factors(table.take(_bordered_cells(uv, shape)))


def _q_direct(
    flat: np.ndarray, mix: _Mixture, shape: tuple[int, int], uv: np.ndarray
) -> np.ndarray:
    """Any field, few end points: the field itself, ``d_cut`` outside the map."""
    rows, cols = shape
    u, v = _halves(uv)
    np.floor(uv, out=uv)
    if uv.size and uv.min() >= 0 and u.max() < cols and v.max() < rows:
        v *= cols
        v += u
        dist = flat.take(v.astype(np.intp))
    else:
        inside = (u >= 0) & (u < cols) & (v >= 0) & (v < rows)
        np.clip(u, 0, cols - 1, out=u)
        np.clip(v, 0, rows - 1, out=v)
        v *= cols
        v += u
        dist = np.where(inside, flat.take(v.astype(np.intp)), mix.d_cut)
    np.minimum(dist, mix.d_cut, out=dist)
    return mix.factors(dist)


def _q_bilinear(
    padded: np.ndarray, mix: _Mixture, shape: tuple[int, int], uv: np.ndarray
) -> np.ndarray:
    """Bilinear interpolation between cell centres (:func:`_bilinear`), ``d_cut`` outside."""
    rows, cols = shape
    u, v = _halves(uv)
    outside = (u < 0) | (u >= cols) | (v < 0) | (v >= rows)
    u += 1.0  # padded table: the map's cell (0, 0) is (1, 1)
    v += 1.0
    dist = _bilinear(padded, cols + 2, float(cols + 1), float(rows + 1), u, v)
    dist[outside] = mix.d_cut  # no obstacle near: only the random part
    np.minimum(dist, mix.d_cut, out=dist)
    return mix.factors(dist)


def _level_factors(levels: np.ndarray, mix: _Mixture) -> np.ndarray:
    """``q`` of every level of the grid's field, and of "outside the map" (last entry).

    The levels are sorted: those beyond ``d_cut`` (most of them on a large map, e.g.
    62 000 of 62 400 on Killian Court) all take the value at ``d_cut``, so ``exp`` runs
    only over the near ones and the far value (computed the same way) fills the rest.
    """
    n_near = int(np.searchsorted(levels, mix.d_cut, side="right"))
    near = mix.factors(np.append(levels[:n_near], mix.d_cut))
    qtab = np.empty(levels.size + 1)
    qtab[:n_near] = near[:n_near]
    qtab[n_near:] = near[n_near]
    return qtab


def _choose_lookup(
    f: np.ndarray, grid: OccupancyGrid, interpolation: str, mix: _Mixture, n_points: int
) -> Callable[[np.ndarray], np.ndarray]:
    """The lookup of the factors for this call: ``"bilinear"``; the grid's own field by
    its levels (the mixture once per distinct distance, a few thousand); another field
    through a bordered table when the end points are many (>= a quarter of the cells),
    else directly."""
    rows, cols = grid.shape
    if interpolation == "bilinear":
        return partial(_q_bilinear, _padded(f).ravel(), mix, grid.shape)
    tables = grid_tables(grid)
    if f is tables.field or np.array_equal(f, tables.field):
        levels, index = tables.field_levels
        return partial(_q_levels, index.ravel(), _level_factors(levels, mix), grid.shape)
    if n_points >= rows * cols // 4:
        table = np.full((rows + 2, cols + 2), mix.d_cut)
        np.minimum(f, mix.d_cut, out=table[1:-1, 1:-1])
        return partial(_q_bordered, table.ravel(), mix, grid.shape)
    return partial(_q_direct, f.ravel(), mix, grid.shape)


def _log_sum(q: np.ndarray, mask: np.ndarray | None, group: int) -> np.ndarray:
    """``Σ ln q`` per row over the beams of ``mask`` (all if ``None``; ``q`` is changed).

    The row is folded in halves (multiplying them) while a product holds at most
    ``group`` factors, then one log per product.
    """
    if mask is not None:
        np.copyto(q, 1.0, where=~mask)  # ln 1 = 0: a beam without an echo adds nothing
    w, factors = q.shape[1], 1
    while w > 1 and 2 * factors <= group:
        h = w // 2
        q[:, :h] *= q[:, h : 2 * h]
        if w % 2:
            q[:, h] = q[:, w - 1]
        w, factors = h + w % 2, 2 * factors
    q = q[:, :w]
    with np.errstate(divide="ignore"):
        np.log(q, out=q)
    return q.sum(axis=1)


def likelihood_field_model(
    scan: ArrayLike,
    pose: ArrayLike,
    angles: ArrayLike,
    field: ArrayLike,
    grid: OccupancyGrid,
    params_lf: LikelihoodFieldParams,
    *,
    sensor_offset: ArrayLike = (0.0, 0.0, 0.0),
    interpolation: str = "nearest",
) -> float | np.ndarray:
    r"""Log-likelihood of a range scan at many poses by the likelihood field (Table 6.3).

    For every beam with :math:`z^k < z_{max}` the end point in the world is

    .. math::
        x_{z} &= x + x_s\cos\theta - y_s\sin\theta + z^k\cos(\theta + \theta_s + \alpha_k) \\
        y_{z} &= y + y_s\cos\theta + x_s\sin\theta + z^k\sin(\theta + \theta_s + \alpha_k)

    and, with ``dist`` the distance from the end point's cell to the nearest obstacle
    (``field``, e.g. :func:`~robotsense.grid.distance_field`),

    .. math:: \ln q = \sum_{k:\ z^k < z_{max}} \ln\Bigl(w_{hit}\,
              \mathcal N(\text{dist}_k; 0, \sigma_{hit}^2) + \frac{w_{rand}}{z_{max}}\Bigr)

    (:math:`\mathcal N`: :func:`~robotsense.distributions.prob_normal`); an end point off
    the grid has no obstacle near it. :func:`likelihood_field_model_reference` computes
    it beam by beam, as the table reads; this gives the same (to rounding) faster: end
    points by chunks of poses, one lookup of the factors chosen per call (for the
    grid's own field the mixture once per distinct distance :math:`\rho\sqrt{n}`),
    distances cut where the Gaussian part is below :math:`e^{-60}` of the random part,
    and (``w_rand > 0``) up to 16 factors per log, which neither underflow nor overflow.

    Parameters
    ----------
    scan : array_like, shape (..., k)
        Ranges (m), >= 0; beams with ``z >= z_max`` are skipped.
    pose : array_like, shape (..., 3)
        Robot poses; leading shapes broadcast with those of ``scan``.
    angles : array_like, shape (k,)
        Beam angles relative to the sensor heading (rad).
    field : array_like, shape (rows, cols)
        Distance (m) from each cell of ``grid`` to the nearest obstacle, >= 0 (``inf``:
        none); checked (shape, >= 0, no NaN) unless it is the grid's own (valid) field.
    grid : OccupancyGrid
        Gives the geometry (origin, resolution) of ``field``.
    params_lf : LikelihoodFieldParams
    sensor_offset : array_like, shape (3,), optional
        ``(x_s, y_s, θ_s)`` of the sensor in the robot frame.
    interpolation : {"nearest", "bilinear"}, optional
        ``"nearest"`` (Table 6.3) takes the field of the cell holding the end point;
        ``"bilinear"`` interpolates between the four nearest cell centres (the edge
        cells' values near the map's edge): continuous in the pose (:func:`scan_match`).

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Log-likelihoods (natural log).

    Raises
    ------
    ValueError
        For bad shapes, negative ranges or field values, a field that does not match the
        grid, an unknown ``interpolation``, or a bad ``grid`` / ``params_lf``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.3; the book page "Notation and conventions",
    "Likelihood field".
    """
    z, poses, a, lead, off, f = _field_inputs(
        scan, pose, angles, field, grid, params_lf, sensor_offset, interpolation
    )
    mix = _Mixture.of(params_lf)
    ends = _EndPoints(z, poses, a, off, grid, params_lf.z_max, lead)
    lookup = _choose_lookup(f, grid, interpolation, mix, poses.shape[0] * ends.per_pose)
    out = np.zeros(poses.shape[0])
    for sl, uv, mask in ends.chunks():
        out[sl] = _log_sum(lookup(uv), mask, mix.group)
    return scalar_or_array(out.reshape(lead))


def _field_at(f: np.ndarray, grid: OccupancyGrid, x: float, y: float, interpolation: str) -> float:
    """The field (m) at the world point ``(x, y)``; ``inf`` outside the map."""
    rows, cols = grid.shape
    u = (x - grid.origin[0]) / grid.resolution
    v = (y - grid.origin[1]) / grid.resolution
    if not (0 <= u < cols and 0 <= v < rows):
        return math.inf
    if interpolation == "nearest":
        return float(f[math.floor(v), math.floor(u)])
    # between cell centres; between an edge cell's centre and the map's edge, its value
    u = min(max(u - 0.5, 0.0), cols - 1.0)
    v = min(max(v - 0.5, 0.0), rows - 1.0)
    j0, i0 = min(math.floor(u), max(cols - 2, 0)), min(math.floor(v), max(rows - 2, 0))
    j1, i1 = min(j0 + 1, cols - 1), min(i0 + 1, rows - 1)
    fu, fv = u - j0, v - i0
    d = np.minimum(f[[i0, i0, i1, i1], [j0, j1, j0, j1]], _FAR_DIST)  # far stays far
    top = d[0] + fu * (d[1] - d[0])
    bottom = d[2] + fu * (d[3] - d[2])
    return float(top + fv * (bottom - top))


def likelihood_field_model_reference(
    scan: ArrayLike,
    pose: ArrayLike,
    angles: ArrayLike,
    field: ArrayLike,
    grid: OccupancyGrid,
    params_lf: LikelihoodFieldParams,
    *,
    sensor_offset: ArrayLike = (0.0, 0.0, 0.0),
    interpolation: str = "nearest",
) -> float | np.ndarray:
    r"""The likelihood field beam by beam, as Table 6.3 reads (a plain reference).

    Same arguments, conventions and results (to rounding) as
    :func:`likelihood_field_model`, in plain Python, one pose and one beam at a time::

        for every pose (x, y, θ):
            ln q = 0
            for every beam k with z_k < z_max:
                x_z = x + x_s cos θ − y_s sin θ + z_k cos(θ + θ_s + α_k)
                y_z = y + y_s cos θ + x_s sin θ + z_k sin(θ + θ_s + α_k)
                dist = field at (x_z, y_z)          (inf outside the map)
                ln q += ln(w_hit prob(dist, σ_hit²) + w_rand / z_max)

    with ``prob`` the zero-mean normal density
    :func:`~robotsense.distributions.prob_normal`. Meant for reading, for the chapters
    and for testing the fast function against; it is about a thousand times slower.

    Parameters
    ----------
    scan, pose, angles, field, grid, params_lf, sensor_offset, interpolation
        As for :func:`likelihood_field_model`.

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Log-likelihoods (natural log).

    Raises
    ------
    ValueError
        As :func:`likelihood_field_model`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 6.3; the book page "Notation and conventions",
    "Likelihood field".
    """
    z, poses, a, lead, off, f = _field_inputs(
        scan, pose, angles, field, grid, params_lf, sensor_offset, interpolation
    )
    pr = params_lf
    scans = np.broadcast_to(z, lead + (a.size,)).reshape(-1, a.size)
    xs, ys, ts = (float(v) for v in off)
    norm = 1.0 / math.sqrt(2.0 * math.pi * pr.sigma_hit**2)
    out = np.zeros(poses.shape[0])
    for n, (x_, y_, th) in enumerate(poses.tolist()):
        log_q = 0.0
        for z_k, alpha in zip(scans[n].tolist(), a.tolist(), strict=True):
            if z_k >= pr.z_max:
                continue
            x_z = x_ + xs * math.cos(th) - ys * math.sin(th) + z_k * math.cos(th + ts + alpha)
            y_z = y_ + ys * math.cos(th) + xs * math.sin(th) + z_k * math.sin(th + ts + alpha)
            dist = _field_at(f, grid, x_z, y_z, interpolation)
            gauss = norm * math.exp(-0.5 * dist * dist / pr.sigma_hit**2)  # prob(dist, σ²)
            q = pr.w_hit * gauss + pr.w_rand / pr.z_max
            log_q += math.log(q) if q > 0 else -math.inf
        out[n] = log_q
    return scalar_or_array(out.reshape(lead))


def _bilinear(
    table: np.ndarray, width: int, hi_u: float, hi_v: float, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """Bilinear interpolation of the padded ``table`` between cell centres (cell units)."""
    u = np.clip(u - 0.5, 0.0, hi_u - 1.0)
    v = np.clip(v - 0.5, 0.0, hi_v - 1.0)
    j0 = np.minimum(np.floor(u), hi_u - 1.0)
    i0 = np.minimum(np.floor(v), hi_v - 1.0)
    fu = u - j0
    fv = v - i0
    base = (i0 * width + j0).astype(np.intp)
    d00 = table.take(base)
    d01 = table.take(base + 1)
    d10 = table.take(base + width)
    d11 = table.take(base + width + 1)
    # far values (no obstacle) dominate any mix: keep them far without overflowing
    top = d00 + fu * (d01 - d00)
    bottom = d10 + fu * (d11 - d10)
    return np.minimum(top + fv * (bottom - top), _FAR_DIST)


# --------------------------------------------------------------------------- scan matching
def scan_match(
    scan_ref: ArrayLike,
    scan: ArrayLike,
    angles: ArrayLike,
    guess: ArrayLike,
    *,
    z_max: float,
    params_lf: LikelihoodFieldParams | None = None,
    resolution: float = 0.05,
    max_range: float | None = None,
    window: ArrayLike = (0.3, 0.3, 0.15),
    n_grid: tuple[int, int, int] = (9, 9, 13),
) -> tuple[np.ndarray, float]:
    r"""Relative pose of two range scans by maximising the likelihood field.

    The end points of ``scan_ref`` (in its own frame) become an
    :class:`~robotsense.grid.OccupancyGrid` (``resolution``) and its distance field.
    The score of a relative pose :math:`\Delta = (\Delta x, \Delta y, \Delta\theta)` (the
    pose of the second scan in the frame of the first) is the log-likelihood of
    ``scan`` at :math:`\Delta` in that field (:func:`likelihood_field_model`, bilinear
    interpolation). It is maximised coarse to fine: a grid search over
    ``guess ± window`` (``n_grid`` points per axis, all poses in one vectorised call)
    and a Nelder-Mead refinement (``scipy.optimize.minimize``) in a field widened to
    ``sigma_hit >= grid spacing``, then a second Nelder-Mead refinement with the
    requested ``sigma_hit``.

    Parameters
    ----------
    scan_ref, scan : array_like, shape (k,)
        Ranges (m) of the reference and of the second scan; ``>= z_max`` is no echo.
    angles : array_like, shape (k,)
        Beam angles (rad), shared by both scans.
    guess : array_like, shape (3,)
        Initial relative pose (e.g. from odometry).
    z_max : float
        Maximum range (m), > 0.
    params_lf : LikelihoodFieldParams, optional
        Default ``LikelihoodFieldParams(z_max, sigma_hit=0.05, w_hit=0.9, w_rand=0.1)``.
    resolution : float, optional
        Cell size of the reference grid (m), > 0.
    max_range : float, optional
        Use only readings below this range (m) from both scans (default ``z_max``):
        far points are sparse and noisy.
    window : array_like, shape (3,), optional
        Half-widths of the grid search (m, m, rad), >= 0.
    n_grid : tuple of 3 int, optional
        Grid points per axis, each >= 1 (odd numbers include the guess).

    Returns
    -------
    pose : numpy.ndarray, shape (3,)
        The relative pose, θ wrapped to ``[-π, π)``.
    score : float
        The log-likelihood at ``pose``.

    Raises
    ------
    ValueError
        For bad shapes or values (naming the argument), or a reference scan with no
        reading below ``max_range``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.4 (the likelihood field, built here from the
    first scan's end points); the book page "Notation and conventions",
    "Likelihood field".
    """
    zm, ref, z, a, g0, res, r_max, win, steps, pr = _scan_match_inputs(
        z_max, scan_ref, scan, angles, guess, resolution, max_range, window, n_grid, params_lf
    )
    grid, field, z_use = _reference_field(ref, z, a, res, r_max, zm, pr.z_max)
    cand, spacing = _search_grid(g0, win, steps, res, r_max)
    pose, value = _coarse_to_fine(z_use, a, field, grid, pr, cand, spacing)
    pose[2] = float(_wrap(pose[2]))
    return pose, value


def _scan_match_inputs(
    z_max: Any,
    scan_ref: ArrayLike,
    scan: ArrayLike,
    angles: ArrayLike,
    guess: ArrayLike,
    resolution: Any,
    max_range: Any,
    window: ArrayLike,
    n_grid: Any,
    params_lf: Any,
) -> tuple[Any, ...]:
    """The checked arguments of :func:`scan_match`, in the order of its checks."""
    zm = _scalar(z_max, "z_max")
    if not zm > 0:
        raise ValueError(f"z_max must be > 0 (got {zm})")
    ref = require_nonnegative(scan_ref, "scan_ref")
    z = require_nonnegative(scan, "scan")
    a = as_array(angles, "angles")
    if ref.ndim != 1 or z.shape != ref.shape or a.shape != ref.shape:
        raise ValueError(
            f"scan_ref, scan and angles must have the same shape (k,) (got {ref.shape}, "
            f"{z.shape}, {a.shape})"
        )
    g0 = require_shape(guess, "guess", (3,))
    if g0.shape != (3,):
        raise ValueError(f"guess must have shape (3,) (got {g0.shape})")
    res = float(require_positive(resolution, "resolution"))
    r_max = zm if max_range is None else float(require_positive(max_range, "max_range"))
    win = require_nonnegative(window, "window")
    if win.shape != (3,):
        raise ValueError(f"window must have shape (3,) (got {win.shape})")
    try:
        steps = tuple(int(s) for s in n_grid)
        bad = len(steps) != 3 or any(s < 1 for s in steps) or steps != tuple(n_grid)
    except (TypeError, ValueError):
        bad = True
    if bad:
        raise ValueError(f"n_grid must be three integers >= 1 (got {n_grid!r})")
    pr = params_lf if params_lf is not None else LikelihoodFieldParams(zm, 0.05, 0.9, 0.1)
    if not isinstance(pr, LikelihoodFieldParams):
        raise ValueError(f"params_lf must be a LikelihoodFieldParams (got {type(pr).__name__})")
    return zm, ref, z, a, g0, res, r_max, win, steps, pr


def _reference_field(
    ref: np.ndarray,
    z: np.ndarray,
    a: np.ndarray,
    res: float,
    r_max: float,
    zm: float,
    z_max_lf: float,
) -> tuple[OccupancyGrid, np.ndarray, np.ndarray]:
    """The grid of ``ref``'s end points, its distance field, and ``z`` with the readings
    at or beyond ``r_max`` set to exactly ``z_max_lf`` (skipped)."""
    use = ref < min(r_max, zm)
    if not use.any():
        raise ValueError("scan_ref must have at least one reading below max_range and z_max")
    pts = np.column_stack([ref[use] * np.cos(a[use]), ref[use] * np.sin(a[use])])
    grid = OccupancyGrid.from_points(pts, res, margin=1.0)
    z_use = np.where(z < r_max, z, np.inf)
    return grid, distance_field(grid), np.minimum(z_use, z_max_lf)


def _coarse_to_fine(
    z: np.ndarray,
    a: np.ndarray,
    field: np.ndarray,
    grid: OccupancyGrid,
    pr: LikelihoodFieldParams,
    cand: np.ndarray,
    spacing: np.ndarray,
) -> tuple[np.ndarray, float]:
    """The best of the candidates ``cand``, refined by Nelder-Mead, and its score.

    The grid search and a first refinement use a wider field (sigma at least the grid
    spacing, so that the best grid point lies in the basin), the last refinement the
    requested sigma; a refinement that lowers the score is dropped."""
    coarse = LikelihoodFieldParams(pr.z_max, max(pr.sigma_hit, float(spacing[:2].max())),
                                   pr.w_hit, pr.w_rand)  # fmt: skip

    def score(p: np.ndarray, prm: LikelihoodFieldParams) -> float | np.ndarray:
        return likelihood_field_model(z, p, a, field, grid, prm, interpolation="bilinear")

    scores = np.asarray(score(cand, coarse))
    pose = cand[int(np.argmax(scores))]
    for prm, scale in ((coarse, 0.5), (pr, 0.25)):
        start_value = float(score(pose, prm))
        simplex = np.vstack([pose, pose + np.diag(spacing * scale)])
        result = optimize.minimize(
            lambda p, prm=prm: -float(score(p, prm)),
            pose,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "xatol": 1e-5, "fatol": 1e-7, "maxiter": 2000},
        )
        if -float(result.fun) >= start_value:
            pose = np.asarray(result.x, dtype=float)
    return pose.copy(), float(score(pose, pr))


def _search_grid(
    g0: np.ndarray, win: np.ndarray, steps: tuple[int, ...], res: float, r_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """The candidates ``(n, 3)`` of the grid search ``g0 ± win`` (``steps`` per axis) and
    their spacing ``(3,)``, at least one cell (and one cell at ``r_max`` in angle)."""
    axes = [
        np.linspace(g0[i] - win[i], g0[i] + win[i], steps[i]) if steps[i] > 1 else g0[i : i + 1]
        for i in range(3)
    ]
    cand = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    spacing = np.array(
        [(2 * win[i] / (steps[i] - 1)) if steps[i] > 1 else max(win[i], 0.01) for i in range(3)]
    )
    return cand, np.maximum(spacing, [res, res, res / max(r_max, 1.0)])


# --------------------------------------------------------------------------- landmarks
def _landmarks(landmarks: ArrayLike) -> np.ndarray:
    m = require_shape(landmarks, "landmarks", (2,))
    if m.ndim != 2 or m.shape[0] < 1:
        raise ValueError(f"landmarks must have shape (n, 2), n >= 1 (got shape {m.shape})")
    return m


def _landmark_index(i: np.ndarray, n: int, name: str) -> np.ndarray:
    if np.any(i != np.round(i)) or np.any(i < 0) or np.any(i >= n):
        raise ValueError(f"{name} must hold landmark indices 0 .. {n - 1} (integers)")
    return i.astype(np.intp)


def landmark_measurement(x: ArrayLike, landmarks: ArrayLike, i: ArrayLike) -> np.ndarray:
    r"""Noise-free detection ``(i, d̂, α̂)`` of landmark ``i`` from pose ``x``.

    .. math:: \hat d = \sqrt{(m_x - x)^2 + (m_y - y)^2}, \quad
              \hat\alpha = \operatorname{atan2}(m_y - y, m_x - x) - \theta

    (:math:`\hat\alpha` wrapped to :math:`[-\pi, \pi)`), the expected measurement of
    :func:`landmark_detection_model`.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Robot poses.
    landmarks : array_like, shape (n, 2)
        Landmark positions (m).
    i : array_like of int
        Landmark indices; broadcasts with ``x[..., 0]``.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(i, d̂, α̂)`` (index as a float, m, rad).

    Raises
    ------
    ValueError
        For bad shapes or indices that are not landmarks.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.6 (the expected range and bearing of a
    feature).
    """
    xp = require_shape(x, "x", (3,))
    m = _landmarks(landmarks)
    idx = as_array(i, "i")
    idx_b, px = broadcast(i=idx, x=xp[..., 0])
    k = _landmark_index(idx_b, m.shape[0], "i")
    pose = np.broadcast_to(xp, px.shape + (3,))
    dx = m[k, 0] - pose[..., 0]
    dy = m[k, 1] - pose[..., 1]
    out = np.empty(px.shape + (3,))
    out[..., 0] = k
    out[..., 1] = np.hypot(dx, dy)
    out[..., 2] = _wrap(np.arctan2(dy, dx) - pose[..., 2])
    return out


def landmark_detection_model(
    z: ArrayLike,
    x: ArrayLike,
    landmarks: ArrayLike,
    var_d: float,
    var_alpha: float,
    z_det: float,
    z_fp: float,
    d_max: float,
) -> float | np.ndarray:
    r"""Likelihood of a landmark detection ``z = (i, d, α)`` at pose ``x``.

    .. math::
        p_{det} &= \mathcal N(\hat d - d; 0, \sigma_d^2)\,
                   \mathcal N(\operatorname{wrap}(\hat\alpha - \alpha); 0, \sigma_\alpha^2) \\
        p(z \mid x, m) &= z_{det}\, p_{det} + z_{fp}\, P_{uniform}, \qquad
        P_{uniform} = \frac{1}{2\pi d_{max}}

    with :math:`\hat d, \hat\alpha` of :func:`landmark_measurement`: a detection of the
    right landmark with Gaussian noise in distance and bearing (probability
    :math:`z_{det}`), or a false positive (probability :math:`z_{fp} = 1 - z_{det}`)
    uniform over distances :math:`[0, d_{max}]` and bearings :math:`[-\pi, \pi)`.

    This is the form of the course and of its assignment: the false positive's
    identity is not scored, so the result is a density over :math:`(d, \alpha)` for the
    reported :math:`i`. A false positive reports one of the :math:`N` landmarks at
    random; :func:`landmark_detection_model_identity` includes that factor,
    :math:`P_{uniform} = 1/(2\pi d_{max} N)`, which makes the mixture a distribution
    over :math:`(i, d, \alpha)`. The two differ in the weight of the floor against the
    Gaussian part by the factor :math:`N`.

    Parameters
    ----------
    z : array_like, shape (..., 3)
        Detections ``(i, d, α)``: landmark index, distance (m, >= 0), bearing relative
        to the heading (rad).
    x : array_like, shape (..., 3)
        Robot poses; leading shapes broadcast with those of ``z``.
    landmarks : array_like, shape (n, 2)
        Landmark positions (m).
    var_d, var_alpha : float
        Variances of the distance (m²) and bearing (rad²) noise, > 0.
    z_det, z_fp : float
        Probabilities of a true detection and of a false positive, in ``[0, 1]``, with
        ``z_det + z_fp = 1`` (within 1e-9).
    d_max : float
        Maximum detection distance (m), > 0.

    Returns
    -------
    float or numpy.ndarray, shape (...)
        A density in 1/(m rad).

    Raises
    ------
    ValueError
        For bad shapes, indices that are not landmarks, a negative distance, a
        parameter outside its range or ``z_det + z_fp != 1`` (naming it).

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.6 (the feature-based measurement model, here
    in its detection form with false positives); the book page "Notation and
    conventions", "Landmarks".
    """
    return _landmark_detection(z, x, landmarks, var_d, var_alpha, z_det, z_fp, d_max, False)


def landmark_detection_model_identity(
    z: ArrayLike,
    x: ArrayLike,
    landmarks: ArrayLike,
    var_d: float,
    var_alpha: float,
    z_det: float,
    z_fp: float,
    d_max: float,
) -> float | np.ndarray:
    r""":func:`landmark_detection_model` with the false positive's identity scored.

    .. math:: p(z \mid x, m) = z_{det}\, p_{det} + z_{fp}\, \frac{1}{2\pi d_{max} N}

    A false positive reports one of the :math:`N` = ``len(landmarks)`` identities at
    random, so its probability is spread over :math:`N \cdot [0, d_{max}] \cdot
    [-\pi, \pi)`; with this factor the false-positive term sums (over :math:`i`) and
    integrates (over :math:`d, \alpha`) to :math:`z_{fp}`. Parameters, returns and
    errors as :func:`landmark_detection_model`.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.6; the book page "Notation and conventions",
    "Landmarks".
    """
    return _landmark_detection(z, x, landmarks, var_d, var_alpha, z_det, z_fp, d_max, True)


def _landmark_detection(
    z: ArrayLike,
    x: ArrayLike,
    landmarks: ArrayLike,
    var_d: float,
    var_alpha: float,
    z_det: float,
    z_fp: float,
    d_max: float,
    per_identity: bool,
) -> float | np.ndarray:
    zz = require_shape(z, "z", (3,))
    xp = require_shape(x, "x", (3,))
    m = _landmarks(landmarks)
    vd = _scalar(var_d, "var_d")
    va = _scalar(var_alpha, "var_alpha")
    for name, value in (("var_d", vd), ("var_alpha", va)):
        if not value > 0:
            raise ValueError(f"{name} must be > 0 (got {value})")
    zd = _scalar(z_det, "z_det")
    zf = _scalar(z_fp, "z_fp")
    for name, value in (("z_det", zd), ("z_fp", zf)):
        if not 0 <= value <= 1:
            raise ValueError(f"{name} must be in [0, 1] (got {value})")
    if abs(zd + zf - 1.0) > _WEIGHT_TOL:
        raise ValueError(
            f"z_det + z_fp must be 1: a detection is true or a false positive (got {zd + zf!r})"
        )
    dm = _scalar(d_max, "d_max")
    if not dm > 0:
        raise ValueError(f"d_max must be > 0 (got {dm})")
    if np.any(zz[..., 1] < 0):
        raise ValueError("z must have distances d >= 0 (z[..., 1])")
    lead = _leading_shape(zz, xp, "z and x")
    zb = np.broadcast_to(zz, lead + (3,))
    xb = np.broadcast_to(xp, lead + (3,))
    k = _landmark_index(zb[..., 0], m.shape[0], "z[..., 0]")
    dx = m[k, 0] - xb[..., 0]
    dy = m[k, 1] - xb[..., 1]
    d_hat = np.hypot(dx, dy)
    a_hat = np.arctan2(dy, dx) - xb[..., 2]
    p_det = np.asarray(prob_normal(d_hat - zb[..., 1], vd)) * np.asarray(
        prob_normal(_wrap(a_hat - zb[..., 2]), va)
    )
    n_id = m.shape[0] if per_identity else 1
    return scalar_or_array(zd * p_det + zf / (2.0 * math.pi * dm * n_id))


def trilaterate(a: ArrayLike, d1: ArrayLike, d2: ArrayLike) -> np.ndarray:
    r"""Position from the distances to two beacons at ``(0, 0)`` and ``(a, 0)``.

    The two circles :math:`x^2 + y^2 = d_1^2` and :math:`(x - a)^2 + y^2 = d_2^2`
    intersect at

    .. math:: x = \frac{a^2 + d_1^2 - d_2^2}{2a}, \qquad y = \sqrt{\max(d_1^2 - x^2, 0)}

    and at the mirror image :math:`(x, -y)`; this returns the solution with
    :math:`y \ge 0`. When noise makes the circles miss each other (slightly), the
    :math:`\max` gives :math:`y = 0` (the point on the baseline), not NaN.

    Parameters
    ----------
    a : array_like
        Baseline (m), > 0.
    d1, d2 : array_like
        Distances to the beacons (m), >= 0. All three broadcast.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``(x, y)`` in the frame of the beacons (m).

    Raises
    ------
    ValueError
        If ``a <= 0``, a distance is negative or the shapes do not broadcast.

    References
    ----------
    Siegwart, Nourbakhsh, Scaramuzza (2011), Chapter 5 (positioning beacon systems);
    the book page "Notation and conventions", "Landmarks".
    """
    a_arr = require_positive(a, "a")
    r1 = require_nonnegative(d1, "d1")
    r2 = require_nonnegative(d2, "d2")
    a_arr, r1, r2 = broadcast(a=a_arr, d1=r1, d2=r2)
    x = (a_arr**2 + r1**2 - r2**2) / (2.0 * a_arr)
    y = np.sqrt(np.maximum(r1**2 - x**2, 0.0))
    return np.stack([x, y], axis=-1)


def triangulate_bearings(
    landmark1: ArrayLike,
    landmark2: ArrayLike,
    bearing1: ArrayLike,
    bearing2: ArrayLike,
    theta: ArrayLike = 0.0,
) -> np.ndarray:
    r"""Position from the bearings to two known landmarks, the heading known.

    The robot at :math:`p` sees landmark :math:`m_k` at bearing :math:`\beta_k`
    (relative to its heading :math:`\theta`), i.e. in the world direction
    :math:`u_k = (\cos\phi_k, \sin\phi_k)`, :math:`\phi_k = \theta + \beta_k`, at an
    unknown range :math:`r_k > 0`: :math:`m_k = p + r_k u_k`. Subtracting,
    :math:`r_1 u_1 - r_2 u_2 = m_1 - m_2 =: b`, and the cross product with :math:`u_2`
    and :math:`u_1` gives

    .. math:: r_1 = \frac{b \times u_2}{u_1 \times u_2}, \qquad
              r_2 = \frac{b \times u_1}{u_1 \times u_2}, \qquad p = m_1 - r_1 u_1,

    (:math:`a \times b = a_x b_y - a_y b_x`, :math:`u_1 \times u_2 = \sin(\phi_2 - \phi_1)`).
    Geometrically: :math:`p` is the apex of the triangle :math:`(p, m_1, m_2)` whose
    angle at :math:`p` is :math:`\gamma = \beta_2 - \beta_1`; the ranges obey the law
    of cosines, :math:`|m_1 - m_2|^2 = r_1^2 + r_2^2 - 2 r_1 r_2 \cos\gamma`,
    and, by the law of sines, :math:`r_1 = |m_1 - m_2|\sin\angle m_2 / \sin\gamma`.
    Without the heading, two bearings fix only :math:`\gamma`, and :math:`p` can be
    anywhere on a circular arc through :math:`m_1, m_2` (inscribed-angle theorem); a
    third landmark (:func:`triangulate_three_bearings`) or the heading removes the
    ambiguity.

    Parameters
    ----------
    landmark1, landmark2 : array_like, shape (..., 2)
        Landmark positions (m).
    bearing1, bearing2 : array_like
        Bearings to them relative to the heading (rad).
    theta : array_like, optional
        Heading of the robot (rad). All inputs broadcast.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        The position (m); NaN where there is no solution: the bearing lines are
        parallel (the robot on the line through the landmarks, :math:`\sin\gamma = 0`)
        or meet behind the robot (a range :math:`r_k \le 0`).

    Raises
    ------
    ValueError
        For bad shapes or non-finite input.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.6; the book page "Notation and conventions",
    "Landmarks".
    """
    m1 = require_shape(landmark1, "landmark1", (2,))
    m2 = require_shape(landmark2, "landmark2", (2,))
    b1, b2 = as_array(bearing1, "bearing1"), as_array(bearing2, "bearing2")
    th = as_array(theta, "theta")
    m1x, m1y, m2x, m2y, b1, b2, th = broadcast(
        landmark1_x=m1[..., 0],
        landmark1_y=m1[..., 1],
        landmark2_x=m2[..., 0],
        landmark2_y=m2[..., 1],
        bearing1=b1,
        bearing2=b2,
        theta=th,
    )
    phi1, phi2 = th + b1, th + b2
    u1x, u1y = np.cos(phi1), np.sin(phi1)
    u2x, u2y = np.cos(phi2), np.sin(phi2)
    bx, by = m1x - m2x, m1y - m2y
    den = u1x * u2y - u1y * u2x
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = (bx * u2y - by * u2x) / den
        r2 = (bx * u1y - by * u1x) / den
    ok = (np.abs(den) > 1e-12) & (r1 > 0) & (r2 > 0)
    px = np.where(ok, m1x - r1 * u1x, np.nan)
    py = np.where(ok, m1y - r1 * u1y, np.nan)
    return np.stack([px, py], axis=-1)


def _circle_centre(a: complex, c: complex, g: np.ndarray) -> np.ndarray:
    """Centre of the circle of points that see the chord ``a c`` under the angle ``g``."""
    rot = np.exp(2j * g)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (a * rot - c) / (rot - 1.0)


def triangulate_three_bearings(landmarks: ArrayLike, bearings: ArrayLike) -> np.ndarray:
    r"""Pose ``(x, y, θ)`` from the bearings to three known landmarks, heading unknown.

    Bearings :math:`\beta_k` are relative to the unknown heading, so only their
    differences :math:`\gamma_{12} = \beta_2 - \beta_1` and
    :math:`\gamma_{23} = \beta_3 - \beta_2` carry information about the position. By
    the inscribed-angle theorem the points that see the chord :math:`m_1 m_2` under the
    signed angle :math:`\gamma_{12}` lie on a circle through :math:`m_1, m_2` whose
    centre :math:`c_{12}` sees the chord under :math:`2\gamma_{12}`; in complex
    numbers,

    .. math:: c_{12} = \frac{m_1 e^{2i\gamma_{12}} - m_2}{e^{2i\gamma_{12}} - 1},
              \qquad
              c_{23} = \frac{m_2 e^{2i\gamma_{23}} - m_3}{e^{2i\gamma_{23}} - 1}.

    Both circles pass through :math:`m_2`; the robot is their other intersection, the
    mirror image of :math:`m_2` in the line :math:`c_{12} c_{23}`:
    :math:`p = c_{12} + u^2\,\overline{(m_2 - c_{12})}`,
    :math:`u = (c_{23} - c_{12})/|c_{23} - c_{12}|`. The heading follows from any
    bearing, :math:`\theta = \operatorname{atan2}(m_{1,y} - p_y, m_{1,x} - p_x) - \beta_1`
    (wrapped). The law of cosines on the three triangles :math:`(p, m_j, m_k)` gives
    the same point.

    Parameters
    ----------
    landmarks : array_like, shape (3, 2)
        Positions of the three landmarks (m), not on one line.
    bearings : array_like, shape (..., 3)
        Bearings to them relative to the (unknown) heading (rad).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The pose; NaN where it is not determined: the robot on the circle through the
        three landmarks (both circles coincide), a bearing difference of 0 or π (a
        circle degenerates into the line through two landmarks), or bearings that no
        position explains (the intersection sees a chord under ``γ - π``).

    Raises
    ------
    ValueError
        If ``landmarks`` is not ``(3, 2)``, the landmarks are collinear, or
        ``bearings`` is not ``(..., 3)`` or not finite.

    References
    ----------
    Thrun, Burgard, Fox (2005), Section 6.6; Siegwart, Nourbakhsh, Scaramuzza (2011),
    Chapter 5 (positioning beacon systems).
    """
    m = require_shape(landmarks, "landmarks", (2,))
    if m.shape != (3, 2):
        raise ValueError(f"landmarks must have shape (3, 2) (got shape {m.shape})")
    b = require_shape(bearings, "bearings", (3,))
    mc = m[:, 0] + 1j * m[:, 1]
    area2 = ((mc[1] - mc[0]).conjugate() * (mc[2] - mc[0])).imag
    if abs(area2) <= 1e-12 * max(1.0, float(np.abs(mc - mc[0]).max()) ** 2):
        raise ValueError("landmarks must not lie on one line (the circles would not meet)")
    g12 = _wrap(b[..., 1] - b[..., 0])
    g23 = _wrap(b[..., 2] - b[..., 1])
    c12 = _circle_centre(mc[0], mc[1], g12)
    c23 = _circle_centre(mc[1], mc[2], g23)
    d = c23 - c12
    with np.errstate(divide="ignore", invalid="ignore"):
        u = d / np.abs(d)
        p = c12 + u * u * np.conj(mc[1] - c12)
    scale = float(np.abs(mc - mc[1]).max())
    ok = np.isfinite(p) & (np.abs(d) > 1e-9 * scale) & (np.abs(p - mc[1]) > 1e-9 * scale)
    p = np.where(ok, p, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        seen12 = np.angle((mc[1] - p) / (mc[0] - p))
        seen23 = np.angle((mc[2] - p) / (mc[1] - p))
    # the intersection must see both chords under +γ (not γ - π: the other arc)
    ok &= np.abs(_wrap(seen12 - g12)) < 0.5 * np.pi
    ok &= np.abs(_wrap(seen23 - g23)) < 0.5 * np.pi
    theta = _wrap(np.angle(mc[0] - p) - b[..., 0])
    out = np.stack([p.real, p.imag, np.asarray(theta)], axis=-1)
    out[~ok] = np.nan
    return out
