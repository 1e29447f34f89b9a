r"""Probabilistic motion models: the odometry and the velocity model.

Thrun, Burgard and Fox, *Probabilistic Robotics* (2005), Tables 5.1, 5.3 (velocity) and
5.5, 5.6 (odometry), as the book page "Notation and conventions" ("Odometry motion
model", "Velocity motion model") fixes them:

- the error distributions take the **variance** (the corrected printing of Thrun et al.:
  ``prob(a, b)`` has variance ``b``), and the noise terms are the **squared form**
  ``α1 δ̂rot1² + α2 δ̂trans²``. Some presentations of these models write the linear form
  ``α1|δrot1| + α2|δtrans|`` instead, which has two readings. Read as a *variance*
  (the slot it occupies in ``prob(a, b)``), the variance grows linearly with the
  distance: a random walk, whose standard deviation grows like the square root of
  the distance and does not depend on how a drive is cut into steps; no choice of
  ``α`` turns it into the squared form. Read as a *standard deviation*, its square
  ``α1²δrot1² + 2α1α2|δrot1||δtrans| + α2²δtrans²`` is the squared form with ``αi²``
  plus a cross term: the two agree exactly when only one term is non-zero (a pure
  turn, a straight drive) and otherwise differ by at most a factor 2 in variance.
  The squared form makes the standard deviation of one step proportional to its
  length, so the spread of a long drive depends on the step size (``n`` equal steps
  give ``1/√n`` of the one-step value); ``α`` tuned at one odometry rate do not carry
  over to another;
- the densities (:func:`motion_model_odometry`, :func:`motion_model_velocity`) take
  their variances from the hypothesis ``(x_prev, x_t)``, the samplers from the control;
- every angle difference inside a density is wrapped to ``[-π, π)``;
- :func:`relative_motion` sets ``rot1 = 0`` when ``trans < 1e-9`` (a turn on the spot);
- :func:`velocity_from_poses` uses the *signed* radius, so a clockwise turn driven
  forwards gives ``v̂ > 0`` (Thrun et al.'s unsigned ``r*`` gets its sign wrong).

A pose is ``(x, y, θ)`` (m, m, rad), arrays of shape ``(..., 3)``; everything broadcasts
over leading dimensions (many hypotheses, many particles) and scalars give floats.
Samplers take ``size=None`` and ``rng=None`` (a :class:`numpy.random.Generator`, an int
seed, or ``None`` for ``numpy.random.default_rng()``); there is no global random state.

Controls ``u`` are given either as a pair (a ``tuple`` or ``list`` of two array_likes,
``(x̄_{t-1}, x̄_t)`` for odometry, ``(v, ω)`` for velocity, each broadcasting over the
leading dimensions) or as one array of shape ``(..., 2, 3)`` (odometry) or ``(..., 2)``
(velocity).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._se2 import wrap as _wrap
from ._validate import (
    as_array,
    as_rng,
    require_nonnegative,
    require_positive,
    require_shape,
    scalar_or_array,
)
from .distributions import _shape as _size_shape
from .distributions import prob_normal, prob_triangular, sample_triangular

__all__ = [
    "OMEGA_EPS",
    "TRANS_EPS",
    "compose_motion",
    "motion_model_odometry",
    "motion_model_velocity",
    "relative_motion",
    "sample_motion_model_odometry",
    "sample_motion_model_velocity",
    "sample_odometry_delta",
    "velocity_from_poses",
]

#: Below this translation (m) :func:`relative_motion` sets ``rot1 = 0``.
TRANS_EPS = 1e-9
#: Below this turn rate (rad/s) the velocity model moves on a straight line.
OMEGA_EPS = 1e-9

_PROBS: dict[str, Callable[[ArrayLike, ArrayLike], Any]] = {
    "normal": prob_normal,
    "triangular": prob_triangular,
}

Gen = np.random.Generator | int | None
_NORMAL_3D = (2.0 * np.pi) ** 1.5
#: Three results, each a float for scalar input or an array for a batch.
_Triple = tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]


def _triple(parts: Any) -> _Triple:
    """The three items of ``parts`` (a sequence, or an array along axis 0) as floats or arrays."""
    first, second, third = parts
    return scalar_or_array(first), scalar_or_array(second), scalar_or_array(third)


# --------------------------------------------------------------------------- validation
def _check_dist(dist: Any) -> str:
    if not isinstance(dist, str) or dist not in _PROBS:
        raise ValueError(f"dist must be 'normal' or 'triangular' (got {dist!r})")
    return dist


def _alpha(alpha: ArrayLike, n: int) -> np.ndarray:
    a = require_nonnegative(alpha, "alpha")
    if a.shape != (n,):
        raise ValueError(f"alpha must hold {n} values alpha1..alpha{n} (got shape {a.shape})")
    return a


def _odometry_control(u: Any) -> tuple[np.ndarray, np.ndarray]:
    """``u`` as the two odometry poses ``(x̄_{t-1}, x̄_t)``, each ``(..., 3)``."""
    if isinstance(u, (tuple, list)) and len(u) == 2:
        return require_shape(u[0], "u[0]", (3,)), require_shape(u[1], "u[1]", (3,))
    arr = require_shape(u, "u", (2, 3))
    return arr[..., 0, :], arr[..., 1, :]


def _velocity_control(u: Any) -> tuple[np.ndarray, np.ndarray]:
    """``u`` as ``(v, ω)``."""
    if isinstance(u, (tuple, list)) and len(u) == 2:
        return as_array(u[0], "u[0]"), as_array(u[1], "u[1]")
    arr = require_shape(u, "u", (2,))
    return arr[..., 0], arr[..., 1]


def _batch(**shapes: tuple[int, ...]) -> tuple[int, ...]:
    """Broadcast the leading (batch) shapes of named arguments, naming them on failure."""
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError as exc:
        names = " and ".join(shapes)
        got = " and ".join(str(s) for s in shapes.values())
        raise ValueError(
            f"{names} must have leading dimensions that broadcast (got {got})"
        ) from exc


def _output_shape(size: Any, batch: tuple[int, ...], names: str) -> tuple[int, ...]:
    shape = _size_shape(size)
    if shape is None:
        return batch
    try:
        ok = np.broadcast_shapes(batch, shape) == shape
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(
            f"{names} must broadcast to size (got leading shape {batch} and size {shape})"
        )
    return shape


def _odometry_inputs(
    u: Any, x_prev: ArrayLike, alpha: ArrayLike, dist: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str, tuple[int, ...]]:
    """Checked ``(u0, u1, x_prev, alpha, dist, batch of u)`` of the odometry model."""
    u0, u1 = _odometry_control(u)
    xp = require_shape(x_prev, "x_prev", (3,))
    a = _alpha(alpha, 4)
    dist = _check_dist(dist)
    return u0, u1, xp, a, dist, _batch(**{"u[0]": u0.shape[:-1], "u[1]": u1.shape[:-1]})


def _velocity_inputs(
    u: Any, x_prev: ArrayLike, dt: ArrayLike, alpha: ArrayLike, dist: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, str, tuple[int, ...]]:
    """Checked ``(v, ω, x_prev, dt, alpha, dist, batch of u)`` of the velocity model."""
    v, w = _velocity_control(u)
    xp = require_shape(x_prev, "x_prev", (3,))
    t = require_positive(dt, "dt")
    a = _alpha(alpha, 6)
    dist = _check_dist(dist)
    return v, w, xp, t, a, dist, _batch(**{"u[0]": v.shape, "u[1]": w.shape})


# --------------------------------------------------------------------------- geometry
def _relative(
    p0: np.ndarray, p1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rot1, trans, rot2, trans²) from p0 to p1, no validation (fresh arrays)."""
    dx = np.asarray(p1[..., 0] - p0[..., 0])
    dy = np.asarray(p1[..., 1] - p0[..., 1])
    rot1 = np.asarray(np.arctan2(dy, dx))
    dx *= dx
    dy *= dy
    trans2 = dx
    trans2 += dy
    trans = np.asarray(np.sqrt(trans2))
    th0 = _wrap(p0[..., 2])  # a wrapped start heading keeps rot1 within one turn
    rot1 = np.asarray(np.subtract(rot1, th0, out=_into(rot1, th0)))
    rot1 = _wrap(rot1, out=rot1)
    if trans.size and trans.min() < TRANS_EPS:
        np.copyto(rot1, 0.0, where=trans < TRANS_EPS)
    rot2 = np.asarray(p1[..., 2] - th0)
    rot2 = _wrap(rot2, out=rot2)
    rot2 = np.asarray(np.subtract(rot2, rot1, out=_into(rot2, rot1)))
    rot2 = _wrap(rot2, out=rot2)
    return rot1, trans, rot2, trans2


def _compose_motion(
    x_prev: np.ndarray, rot1: np.ndarray, trans: np.ndarray, rot2: np.ndarray
) -> np.ndarray:
    """Pose after rot1, trans, rot2 from x_prev, no validation."""
    shape = np.broadcast_shapes(x_prev.shape[:-1], rot1.shape, trans.shape, rot2.shape)
    out = np.empty(shape + (3,))
    heading = np.empty(shape)
    np.add(x_prev[..., 2], rot1, out=heading)
    _fill_pose(out, x_prev, trans, heading, rot2)
    return out


def _fill_pose(
    out: np.ndarray, x_prev: np.ndarray, chord: np.ndarray, heading: np.ndarray, turn: np.ndarray
) -> None:
    """out = x_prev + chord (cos, sin)(heading), heading + turn (wrapped); ``heading``
    is overwritten."""
    heading = np.asarray(heading)
    tmp = np.asarray(np.cos(heading))
    tmp *= chord
    np.add(x_prev[..., 0], tmp, out=out[..., 0])
    np.sin(heading, out=tmp)
    tmp *= chord
    np.add(x_prev[..., 1], tmp, out=out[..., 1])
    heading += turn
    out[..., 2] = _wrap(heading, out=heading)


def relative_motion(
    p0: ArrayLike, p1: ArrayLike
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""Decompose the motion from ``p0`` to ``p1`` into a turn, a translation and a turn.

    .. math::
        \delta_{trans} = \sqrt{(x_1 - x_0)^2 + (y_1 - y_0)^2}, \quad
        \delta_{rot1} = \operatorname{atan2}(y_1 - y_0, x_1 - x_0) - \theta_0, \quad
        \delta_{rot2} = \theta_1 - \theta_0 - \delta_{rot1}

    both rotations wrapped to ``[-π, π)``. When :math:`\delta_{trans} < 10^{-9}` m the
    direction of travel is undefined and ``rot1 = 0``: the whole turn is ``rot2``.
    :func:`compose_motion` is the inverse.

    Parameters
    ----------
    p0, p1 : array_like, shape (..., 3)
        Start and end poses (m, m, rad); they broadcast.

    Returns
    -------
    rot1, trans, rot2 : float or numpy.ndarray
        Radians, metres (>= 0), radians.

    Raises
    ------
    ValueError
        If a pose does not have shape ``(..., 3)``, is not finite, or the poses do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.5 lines 2-7; the book page "Notation and
    conventions", "Odometry motion model".
    """
    a = require_shape(p0, "p0", (3,))
    b = require_shape(p1, "p1", (3,))
    _batch(p0=a.shape[:-1], p1=b.shape[:-1])
    return _triple(_relative(a, b)[:3])


def compose_motion(
    x_prev: ArrayLike, rot1: ArrayLike, trans: ArrayLike, rot2: ArrayLike
) -> np.ndarray:
    r"""Pose reached from ``x_prev`` by a turn, a translation and a turn (Table 5.6, lines 5-7).

    .. math::
        x' = x + \delta_{trans}\cos(\theta + \delta_{rot1}), \quad
        y' = y + \delta_{trans}\sin(\theta + \delta_{rot1}), \quad
        \theta' = \theta + \delta_{rot1} + \delta_{rot2}

    (θ' wrapped), lines 5-7 of Table 5.6; the inverse of :func:`relative_motion`
    (for ``trans > 0`` the round trip returns the wrapped angles; a negative ``trans``
    comes back as ``-trans`` with ``rot1 ± π``).

    Parameters
    ----------
    x_prev : array_like, shape (..., 3)
    rot1, trans, rot2 : array_like
        Radians, metres, radians; broadcast with ``x_prev[..., 0]``.

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        For a bad shape, non-finite input or shapes that do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.6.
    """
    xp = require_shape(x_prev, "x_prev", (3,))
    r1 = as_array(rot1, "rot1")
    tr = as_array(trans, "trans")
    r2 = as_array(rot2, "rot2")
    _batch(x_prev=xp.shape[:-1], rot1=r1.shape, trans=tr.shape, rot2=r2.shape)
    return _compose_motion(xp, r1, tr, r2)


# --------------------------------------------------------------------------- densities
def _sinc(x: np.ndarray) -> np.ndarray:
    """sin(x)/x (1 at 0), fresh array."""
    out = np.asarray(np.sin(x))
    with np.errstate(invalid="ignore"):
        out /= x
    zero = x == 0
    if np.any(zero):
        np.copyto(out, 1.0, where=zero)
    return out


def _into(x: np.ndarray, other: np.ndarray) -> np.ndarray | None:
    """``x`` if the result of a binary operation of ``x`` and ``other`` fits in it, else None."""
    if isinstance(x, np.ndarray) and np.broadcast_shapes(x.shape, np.shape(other)) == x.shape:
        return x
    return None


def _prob(a: np.ndarray, var: np.ndarray, dist: str) -> np.ndarray:
    """``prob(a, var)`` of ``dist``; where ``var == 0`` the Dirac limit (inf at a == 0, else 0)."""
    prob = _PROBS[dist]
    positive = var > 0
    if positive.all():
        return np.asarray(prob(a, var))
    p = np.asarray(prob(a, np.where(positive, var, 1.0)))
    return np.where(positive, p, np.where(a == 0, np.inf, 0.0))


def _density(
    errors: tuple[np.ndarray, np.ndarray, np.ndarray],
    variances: tuple[np.ndarray, np.ndarray, np.ndarray],
    dist: str,
) -> np.ndarray:
    """prob(e1, v1) prob(e2, v2) prob(e3, v3); the error arrays may be overwritten.

    For ``dist="normal"`` with all variances > 0 this is evaluated in one pass as
    ``exp(-(e1²/v1 + e2²/v2 + e3²/v3)/2) / ((2π)^{3/2} √v1 √v2 √v3)``, the same product
    as three calls of :func:`~robotsense.distributions.prob_normal` (a test checks it),
    with one ``exp`` instead of three. Otherwise the three factors come from
    :func:`_prob` (Dirac limits where a variance is 0), and a product with a zero factor
    is 0 even against an infinite one.
    """
    if dist == "normal" and all(np.size(v) and np.min(v) > 0 for v in variances):
        q: np.ndarray | None = None
        norm: np.ndarray | None = None
        for e, v in zip(errors, variances, strict=True):
            term = np.multiply(e, e, out=_into(e, e))
            term = np.asarray(np.divide(term, v, out=_into(term, v)))
            q = term if q is None else np.asarray(np.add(q, term, out=_into(q, term)))
            root = np.sqrt(v)
            norm = (
                root if norm is None else np.asarray(np.multiply(norm, root, out=_into(norm, root)))
            )
        assert q is not None and norm is not None
        q *= -0.5
        p = np.asarray(np.exp(q, out=q))
        norm = np.asarray(norm * _NORMAL_3D)
        return np.asarray(np.divide(p, norm, out=_into(p, norm)))
    p1, p2, p3 = (_prob(e, v, dist) for e, v in zip(errors, variances, strict=True))
    with np.errstate(invalid="ignore"):
        p = p1 * p2 * p3
    if np.isnan(p).any():
        p = np.where((p1 == 0) | (p2 == 0) | (p3 == 0), 0.0, p)
    return p


def _odometry_variances(
    rot1: np.ndarray, trans2: np.ndarray, rot2: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Variances of Tables 5.5/5.6 from (rot1, trans², rot2) (fresh arrays)."""
    r1 = np.asarray(rot1 * rot1)
    r2 = np.asarray(rot2 * rot2)
    at2 = np.asarray(a[1] * trans2)
    v1 = np.asarray(a[0] * r1)
    v1 = np.asarray(np.add(v1, at2, out=_into(v1, at2)))
    v3 = np.asarray(a[0] * r2)
    v3 = np.asarray(np.add(v3, at2, out=_into(v3, at2)))
    v2 = np.asarray(np.add(r1, r2, out=_into(r1, r2)))
    v2 *= a[3]
    at2 = np.multiply(trans2, a[2], out=_into(at2, trans2))
    v2 = np.asarray(np.add(v2, at2, out=_into(v2, at2)))
    return v1, v2, v3


def motion_model_odometry(
    x_t: ArrayLike, u: Any, x_prev: ArrayLike, alpha: ArrayLike, dist: str = "normal"
) -> float | np.ndarray:
    r"""Density :math:`p(x_t \mid u_t, x_{t-1})` of the odometry motion model.

    ``δ`` is :func:`relative_motion` of the odometry poses ``u = (x̄_{t-1}, x̄_t)``,
    ``δ̂`` that of the hypothesis ``(x_prev, x_t)``:

    .. math::
        p_1 = \operatorname{prob}(\operatorname{wrap}(\delta_{rot1} - \hat\delta_{rot1}),\;
              \alpha_1 \hat\delta_{rot1}^2 + \alpha_2 \hat\delta_{trans}^2) \\
        p_2 = \operatorname{prob}(\delta_{trans} - \hat\delta_{trans},\;
              \alpha_3 \hat\delta_{trans}^2 + \alpha_4 (\hat\delta_{rot1}^2 +
              \hat\delta_{rot2}^2)) \\
        p_3 = \operatorname{prob}(\operatorname{wrap}(\delta_{rot2} - \hat\delta_{rot2}),\;
              \alpha_1 \hat\delta_{rot2}^2 + \alpha_2 \hat\delta_{trans}^2) \\
        p = p_1\,p_2\,p_3

    ``prob`` takes the variance (:func:`robotsense.distributions.prob_normal` or
    :func:`~robotsense.distributions.prob_triangular`). As in Thrun et al. this is a density
    over :math:`(\delta_{rot1}, \delta_{trans}, \delta_{rot2})`; over pose space it carries
    the Jacobian :math:`1/\hat\delta_{trans}`. A variance that is exactly 0 (a zero
    ``δ̂`` component with the ``α`` that multiply it) gives the Dirac limit of its factor:
    ``inf`` if its error is exactly 0, else 0; a product with a zero factor is 0.

    Parameters
    ----------
    x_t : array_like, shape (..., 3)
        Hypothesised pose at time t.
    u : pair of array_like, or array_like of shape (..., 2, 3)
        The odometry poses ``(x̄_{t-1}, x̄_t)`` (robot-internal frame).
    x_prev : array_like, shape (..., 3)
        Pose at time t-1.
    alpha : array_like, shape (4,)
        Noise parameters ``α1..α4`` >= 0 (α1 rad²/rad², α2 rad²/m², α3 m²/m², α4 m²/rad²).
    dist : {"normal", "triangular"}
        Error distribution.

    Returns
    -------
    float or numpy.ndarray
        The density, broadcast shape of the leading dimensions.

    Raises
    ------
    ValueError
        If a pose does not have shape ``(..., 3)``, ``alpha`` is not 4 values >= 0,
        ``dist`` is unknown, an input is not finite, or shapes do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.5; the book page "Notation and conventions",
    "Odometry motion model".
    """
    xt = require_shape(x_t, "x_t", (3,))
    u0, u1, xp, a, dist, batch_u = _odometry_inputs(u, x_prev, alpha, dist)
    _batch(x_t=xt.shape[:-1], u=batch_u, x_prev=xp.shape[:-1])
    d1, dt, d2, _ = _relative(u0, u1)
    h1, ht, h2, ht2 = _relative(xp, xt)
    variances = _odometry_variances(h1, ht2, h2, a)
    e1 = np.asarray(np.subtract(d1, h1, out=_into(h1, d1)))  # h1, h2 are not needed after
    e3 = np.asarray(np.subtract(d2, h2, out=_into(h2, d2)))
    e1, e2, e3 = _wrap(e1, out=e1), np.asarray(dt - ht), _wrap(e3, out=e3)
    return scalar_or_array(_density((e1, e2, e3), variances, dist))


# --------------------------------------------------------------------------- samplers
def _noise(var: np.ndarray, shape: tuple[int, ...], gen: np.random.Generator, dist: str):
    """Zero-mean noise of shape ``(3,) + shape``; ``var`` has shape ``(3,) + batch``.

    Normal: one ``gen.standard_normal((3,) + shape)`` call scaled in place by ``sqrt(var)``
    (the draws of :func:`robotsense.distributions.sample_normal`, ``method="exact"``);
    triangular: :func:`robotsense.distributions.sample_triangular`.
    """
    var = var.reshape((3,) + (1,) * (len(shape) - (var.ndim - 1)) + var.shape[1:])
    if dist == "normal":
        z = gen.standard_normal((3,) + shape)
        z *= np.sqrt(var)
        return z
    return np.asarray(sample_triangular(var, size=(3,) + shape, rng=gen))


def _sample_delta(
    u0: np.ndarray,
    u1: np.ndarray,
    a: np.ndarray,
    shape: tuple[int, ...],
    gen: np.random.Generator,
    dist: str,
) -> np.ndarray:
    """Sampled (δ̂rot1, δ̂trans, δ̂rot2) stacked on axis 0, shape ``(3,) + shape``."""
    rot1, trans, rot2, trans2 = _relative(u0, u1)
    delta = (rot1, trans, rot2)
    var = np.stack(np.broadcast_arrays(*_odometry_variances(rot1, trans2, rot2, a)))
    z = _noise(var, shape, gen, dist)
    for k in range(3):  # δ̂ = δ − noise, in place
        np.subtract(delta[k], z[k, ...], out=z[k, ...])
    return z


def sample_odometry_delta(
    u: Any,
    alpha: ArrayLike,
    size: int | tuple[int, ...] | None = None,
    rng: Gen = None,
    dist: str = "normal",
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""Noisy relative motion ``(δ̂rot1, δ̂trans, δ̂rot2)`` for odometry ``u`` (Table 5.6, lines 2-4).

    .. math::
        \hat\delta_{rot1} = \delta_{rot1} - \operatorname{sample}(\alpha_1\delta_{rot1}^2
            + \alpha_2\delta_{trans}^2) \\
        \hat\delta_{trans} = \delta_{trans} - \operatorname{sample}(\alpha_3
            \delta_{trans}^2 + \alpha_4(\delta_{rot1}^2 + \delta_{rot2}^2)) \\
        \hat\delta_{rot2} = \delta_{rot2} - \operatorname{sample}(\alpha_1\delta_{rot2}^2
            + \alpha_2\delta_{trans}^2)

    with ``δ`` = :func:`relative_motion` of ``u`` and ``sample`` taking the variance.
    :func:`sample_motion_model_odometry` with the same ``rng`` state and output shape
    draws exactly these values and moves the robot by them (:func:`compose_motion`).

    Parameters
    ----------
    u : pair of array_like, or array_like of shape (..., 2, 3)
        The odometry poses ``(x̄_{t-1}, x̄_t)``.
    alpha : array_like, shape (4,)
        ``α1..α4`` >= 0.
    size : int or tuple of ints, optional
        Output shape; the leading shape of ``u`` must broadcast to it. ``None``: that shape.
    rng : numpy.random.Generator or int, optional
    dist : {"normal", "triangular"}

    Returns
    -------
    rot1, trans, rot2 : float or numpy.ndarray

    Raises
    ------
    ValueError
        For bad ``u``, ``alpha``, ``size``, ``rng`` or ``dist``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.6.
    """
    u0, u1 = _odometry_control(u)
    a = _alpha(alpha, 4)
    dist = _check_dist(dist)
    batch = _batch(**{"u[0]": u0.shape[:-1], "u[1]": u1.shape[:-1]})
    shape = _output_shape(size, batch, "u")
    gen = as_rng(rng)
    z = _sample_delta(u0, u1, a, shape, gen, dist)
    return _triple(z)


def sample_motion_model_odometry(
    u: Any,
    x_prev: ArrayLike,
    alpha: ArrayLike,
    size: int | tuple[int, ...] | None = None,
    rng: Gen = None,
    dist: str = "normal",
) -> np.ndarray:
    r"""Draw poses :math:`x_t \sim p(x_t \mid u_t, x_{t-1})` from the odometry motion model.

    :func:`sample_odometry_delta`, then

    .. math::
        x' = x + \hat\delta_{trans}\cos(\theta + \hat\delta_{rot1}), \quad
        y' = y + \hat\delta_{trans}\sin(\theta + \hat\delta_{rot1}), \quad
        \theta' = \theta + \hat\delta_{rot1} + \hat\delta_{rot2}

    (θ' wrapped). The noise variances come from the measured ``δ``. All draws are made
    at once: one ``(3,) + size`` array of standard normals scaled by the three standard
    deviations (or :func:`~robotsense.distributions.sample_triangular` for
    ``dist="triangular"``).

    Parameters
    ----------
    u : pair of array_like, or array_like of shape (..., 2, 3)
        The odometry poses ``(x̄_{t-1}, x̄_t)``.
    x_prev : array_like, shape (..., 3)
        Pose(s) at time t-1, e.g. the particles of a filter.
    alpha : array_like, shape (4,)
        ``α1..α4`` >= 0.
    size : int or tuple of ints, optional
        Shape of the sample (without the trailing 3); the leading shapes of ``u`` and
        ``x_prev`` must broadcast to it. ``None``: one draw per broadcast element.
    rng : numpy.random.Generator or int, optional
    dist : {"normal", "triangular"}

    Returns
    -------
    numpy.ndarray, shape size + (3,)

    Raises
    ------
    ValueError
        For bad shapes, ``alpha``, ``size``, ``rng`` or ``dist``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.6; the book page "Notation and conventions",
    "Odometry motion model".
    """
    u0, u1, xp, a, dist, batch_u = _odometry_inputs(u, x_prev, alpha, dist)
    batch = _batch(u=batch_u, x_prev=xp.shape[:-1])
    shape = _output_shape(size, batch, "u and x_prev")
    gen = as_rng(rng)
    z = _sample_delta(u0, u1, a, shape, gen, dist)
    out = np.empty(shape + (3,))
    heading = z[0, ...]
    heading += xp[..., 2]
    _fill_pose(out, xp, z[1, ...], heading, z[2, ...])
    return out


# --------------------------------------------------------------------------- velocity model
def _velocity_from_poses(
    xp: np.ndarray, xt: np.ndarray, dt: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    th = xp[..., 2]
    dx = np.asarray(xt[..., 0] - xp[..., 0])
    dy = np.asarray(xt[..., 1] - xp[..., 1])
    c, s = np.cos(th), np.sin(th)
    fwd = np.asarray(dx * c)  # end point (a, b) in the frame of x_prev
    fwd += dy * s
    dy *= c
    dx *= s
    lat = dy
    lat -= dx
    with np.errstate(divide="ignore", invalid="ignore"):
        # Δθ = 2 atan(b/a) = wrap(2 atan2(b, a)): the central angle of the arc, [-π, π]
        dtheta = np.asarray(np.divide(lat, fwd))
        np.arctan(dtheta, out=dtheta)
        dtheta *= 2.0
        np.subtract(dtheta, 2.0 * np.pi, out=dtheta, where=dtheta >= np.pi)  # +π -> -π
        # v̂ = ω̂ r̃ = (a² + b²) Δθ / (2 b δt); Δθ/(2b) -> 1/a as b -> 0 (straight line)
        q = np.asarray(np.divide(dtheta, lat))
        q *= 0.5
        v = np.asarray(fwd * fwd)
        v += lat * lat
    on_line = lat == 0
    if on_line.any():  # straight ahead or back (or no motion): ω̂ = 0, v̂ = a/δt
        np.copyto(dtheta, 0.0, where=on_line)
        with np.errstate(divide="ignore"):
            np.copyto(q, np.where(fwd != 0, 1.0 / np.where(fwd != 0, fwd, 1.0), 0.0), where=on_line)
    v *= q
    v /= dt
    omega = np.asarray(dtheta / dt)
    gamma = np.asarray(xt[..., 2] - th)
    gamma = _wrap(gamma, out=gamma)
    gamma = np.asarray(np.divide(gamma, dt, out=_into(gamma, dt)))
    gamma -= omega
    return v, omega, gamma


def velocity_from_poses(
    x_prev: ArrayLike, x_t: ArrayLike, dt: ArrayLike
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""The velocities ``(v̂, ω̂, γ̂)`` that carry ``x_prev`` to ``x_t`` in ``dt`` (Table 5.1).

    The robot moves on the circle through both positions that is tangent to the heading
    at ``x_prev``:

    .. math::
        \mu = \frac12\,\frac{(x - x')\cos\theta + (y - y')\sin\theta}
                          {(y - y')\cos\theta - (x - x')\sin\theta}, \quad
        x^* = \tfrac{x + x'}{2} + \mu(y - y'), \quad y^* = \tfrac{y + y'}{2} + \mu(x' - x) \\
        \Delta\theta = \operatorname{wrap}(\operatorname{atan2}(y' - y^*, x' - x^*)
                       - \operatorname{atan2}(y - y^*, x - x^*)), \quad
        \hat\omega = \Delta\theta/\delta t, \quad \hat v = \hat\omega\,\tilde r \\
        \tilde r = (y^* - y)\cos\theta - (x^* - x)\sin\theta, \quad
        \hat\gamma = \operatorname{wrap}(\theta' - \theta)/\delta t - \hat\omega

    ``r̃`` is the *signed* radius (positive when the centre lies to the left of
    ``x_prev``); Thrun et al.'s unsigned ``r*`` makes ``v̂`` negative for a clockwise turn
    driven forwards.

    Computed in the frame of ``x_prev`` (end point ``(a, b)`` ahead and to the left):
    ``r̃ = (a² + b²)/(2b)`` and ``Δθ = 2 atan2(sgn(a) b, |a|)``, which is the same
    angle and stays accurate as the end point nears the heading line, where the
    straight-line limit (``ω̂ = 0``, ``v̂ = a/δt``) is reached
    continuously; it is used as such only at ``b = 0``. Equal positions give
    ``v̂ = ω̂ = 0``.

    Parameters
    ----------
    x_prev, x_t : array_like, shape (..., 3)
        Poses at times t-1 and t (they broadcast).
    dt : array_like
        Time step (s), > 0.

    Returns
    -------
    v_hat, omega_hat, gamma_hat : float or numpy.ndarray
        m/s, rad/s, rad/s.

    Raises
    ------
    ValueError
        For a bad shape, ``dt <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.1 and Section 5.3.3; the book page "Notation and
    conventions", "Velocity motion model".
    """
    xp = require_shape(x_prev, "x_prev", (3,))
    xt = require_shape(x_t, "x_t", (3,))
    t = require_positive(dt, "dt")
    _batch(x_prev=xp.shape[:-1], x_t=xt.shape[:-1], dt=t.shape)
    return _triple(_velocity_from_poses(xp, xt, t))


def _velocity_variances(
    v: np.ndarray, w: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v2, w2 = v * v, w * w
    return a[0] * v2 + a[1] * w2, a[2] * v2 + a[3] * w2, a[4] * v2 + a[5] * w2


def motion_model_velocity(
    x_t: ArrayLike,
    u: Any,
    x_prev: ArrayLike,
    dt: ArrayLike,
    alpha: ArrayLike,
    dist: str = "normal",
) -> float | np.ndarray:
    r"""Density :math:`p(x_t \mid u_t, x_{t-1})` of the velocity motion model (Table 5.1).

    With ``(v̂, ω̂, γ̂)`` = :func:`velocity_from_poses` and ``u = (v, ω)``:

    .. math::
        p = \operatorname{prob}(v - \hat v,\; \alpha_1 v^2 + \alpha_2 \omega^2)\cdot
            \operatorname{prob}(\omega - \hat\omega,\; \alpha_3 v^2 + \alpha_4 \omega^2)\cdot
            \operatorname{prob}(\hat\gamma,\; \alpha_5 v^2 + \alpha_6 \omega^2)

    (variances). This is a density over ``(v̂, ω̂, γ̂)``, not over the pose: a density
    over ``(x', y', θ')`` needs the factor ``1/|det J|`` of the map from the pose to
    ``(v̂, ω̂, γ̂)``, which is not constant (for ``v = 0.8`` m/s, ``ω = 0.6`` rad/s,
    ``δt = 1.5`` s and small noise this function integrates to about 1.9 over pose
    space, as the book's chapter 5, "Probabilistic motion models", measures). Zero
    variances (``u = 0`` or zero ``α``)
    give the Dirac limit as in :func:`motion_model_odometry`.

    Parameters
    ----------
    x_t : array_like, shape (..., 3)
        Hypothesised pose at time t.
    u : pair (v, ω) or array_like of shape (..., 2)
        Commanded forward speed (m/s) and turn rate (rad/s).
    x_prev : array_like, shape (..., 3)
        Pose at time t-1.
    dt : array_like
        Time step (s), > 0.
    alpha : array_like, shape (6,)
        ``α1..α6`` >= 0.
    dist : {"normal", "triangular"}
        Error distribution (not in the signature on the book page "Notation and
        conventions"; the default is the model given there).

    Returns
    -------
    float or numpy.ndarray

    Raises
    ------
    ValueError
        For bad shapes, ``dt <= 0``, ``alpha`` not 6 values >= 0, unknown ``dist``,
        non-finite input or shapes that do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.1; the book page "Notation and conventions",
    "Velocity motion model".
    """
    xt = require_shape(x_t, "x_t", (3,))
    v, w, xp, t, a, dist, batch_u = _velocity_inputs(u, x_prev, dt, alpha, dist)
    _batch(x_t=xt.shape[:-1], u=batch_u, x_prev=xp.shape[:-1], dt=t.shape)
    v_hat, w_hat, g_hat = _velocity_from_poses(xp, xt, t)
    errors = (np.asarray(v - v_hat), np.asarray(w - w_hat), g_hat)
    return scalar_or_array(_density(errors, _velocity_variances(v, w, a), dist))


def _velocity_poses(
    z: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    xp: np.ndarray,
    t: np.ndarray,
    shape: tuple[int, ...],
) -> np.ndarray:
    """Poses of Table 5.3 lines 5-7 from the noise ``z`` of shape ``(3,) + shape``
    (overwritten): the chord form of the arc, the straight line where ``|ω̂| < 1e-9``."""
    chord = z[0, ...]
    chord += v  # v̂
    chord *= t
    dtheta = z[1, ...]
    dtheta += w  # ω̂
    straight = np.abs(dtheta) < OMEGA_EPS
    dtheta *= t
    half = np.asarray(dtheta * 0.5)
    if straight.any():  # |ω̂| < 1e-9: the straight line
        np.copyto(half, 0.0, where=straight)
    chord *= _sinc(half)  # v̂ δt sinc(ω̂ δt / 2)
    turn = z[2, ...]
    turn *= t  # γ̂ δt
    turn += dtheta
    turn -= half  # θ' = (θ + half) + (ω̂ δt + γ̂ δt - half)
    half += xp[..., 2]  # heading of the chord
    out = np.empty(shape + (3,))
    _fill_pose(out, xp, chord, half, turn)
    return out


def sample_motion_model_velocity(
    u: Any,
    x_prev: ArrayLike,
    dt: ArrayLike,
    alpha: ArrayLike,
    size: int | tuple[int, ...] | None = None,
    rng: Gen = None,
    dist: str = "normal",
) -> np.ndarray:
    r"""Draw poses from the velocity motion model (Table 5.3).

    .. math::
        \hat v = v + \operatorname{sample}(\alpha_1 v^2 + \alpha_2\omega^2), \quad
        \hat\omega = \omega + \operatorname{sample}(\alpha_3 v^2 + \alpha_4\omega^2), \quad
        \hat\gamma = \operatorname{sample}(\alpha_5 v^2 + \alpha_6\omega^2) \\
        x' = x - \tfrac{\hat v}{\hat\omega}\sin\theta
               + \tfrac{\hat v}{\hat\omega}\sin(\theta + \hat\omega\delta t), \quad
        y' = y + \tfrac{\hat v}{\hat\omega}\cos\theta
               - \tfrac{\hat v}{\hat\omega}\cos(\theta + \hat\omega\delta t), \quad
        \theta' = \theta + \hat\omega\delta t + \hat\gamma\delta t

    computed in the chord form of :func:`robotsense.odometry.arc_step` (the same arc,
    without the division by ``ω̂``); where ``|ω̂| < 1e-9`` rad/s the position moves on the
    straight line ``x' = x + v̂ δt cos θ``, ``y' = y + v̂ δt sin θ``
    (the heading still turns by ``ω̂ δt + γ̂ δt``).

    Parameters
    ----------
    u : pair (v, ω) or array_like of shape (..., 2)
        Commanded velocities (m/s, rad/s).
    x_prev : array_like, shape (..., 3)
    dt : array_like
        Time step (s), > 0.
    alpha : array_like, shape (6,)
        ``α1..α6`` >= 0.
    size : int or tuple of ints, optional
        Sample shape (without the trailing 3); the leading shapes of ``u``, ``x_prev``
        and ``dt`` must broadcast to it.
    rng : numpy.random.Generator or int, optional
    dist : {"normal", "triangular"}
        (Not in the signature on the book page "Notation and conventions"; the default
        is the model given there.)

    Returns
    -------
    numpy.ndarray, shape size + (3,)

    Raises
    ------
    ValueError
        For bad shapes, ``dt``, ``alpha``, ``size``, ``rng`` or ``dist``.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.3; the book page "Notation and conventions",
    "Velocity motion model".
    """
    v, w, xp, t, a, dist, batch_u = _velocity_inputs(u, x_prev, dt, alpha, dist)
    batch = _batch(u=batch_u, x_prev=xp.shape[:-1], dt=t.shape)
    shape = _output_shape(size, batch, "u, x_prev and dt")
    gen = as_rng(rng)
    z = _noise(np.stack(np.broadcast_arrays(*_velocity_variances(v, w, a))), shape, gen, dist)
    return _velocity_poses(z, v, w, xp, t, shape)
