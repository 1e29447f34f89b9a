r"""Relative poses, pose-graph edges and odometry noise fitted to a real log.

Chapter 8 of the book, "A real robot: Killian Court" (the MIT Killian Court log,
:mod:`robotsense.datasets`). A pose graph holds poses
:math:`\mathbf x_k = (x, y, \theta)` and edges: measured relative poses
:math:`\mathbf z_{ij}`, the pose of :math:`j` seen from :math:`i`, with an information
matrix :math:`\Omega_{ij}` (inverse covariance). With the composition :math:`\oplus` and
its inverse :math:`\ominus` of 2-D poses,

.. math::
    \mathbf a \oplus \mathbf z = \begin{pmatrix} x_a + z_x\cos\theta_a - z_y\sin\theta_a \\
        y_a + z_x\sin\theta_a + z_y\cos\theta_a \\ \theta_a + z_\theta \end{pmatrix},
    \qquad
    \mathbf b \ominus \mathbf a = \begin{pmatrix}
        \phantom{-}\cos\theta_a\,(x_b - x_a) + \sin\theta_a\,(y_b - y_a) \\
        -\sin\theta_a\,(x_b - x_a) + \cos\theta_a\,(y_b - y_a) \\ \theta_b - \theta_a
    \end{pmatrix},

the error of an edge is the measured relative pose undone from the predicted one,
:math:`\mathbf e_{ij} = (\mathbf x_j \ominus \mathbf x_i) \ominus \mathbf z_{ij}`
(zero when the poses agree with the measurement), and its squared Mahalanobis length
:math:`\chi^2_{ij} = \mathbf e_{ij}^\mathsf T \Omega_{ij} \mathbf e_{ij}` is
:math:`-2 \ln` of the edge's Gaussian likelihood up to a constant (Grisetti, Kümmerle,
Stachniss, Burgard 2010, "A tutorial on graph-based SLAM"; Kümmerle et al. 2011, g2o).
Angles of results are wrapped to ``[-π, π)``.

:func:`fit_odometry_alpha` fits the noise parameters :math:`\alpha_1..\alpha_4` of the
odometry motion model (Thrun, Burgard, Fox 2005, Table 5.5; the squared form of the
book, see :mod:`robotsense.motion`) by maximum likelihood to measured motions and
reference motions, e.g. the consecutive edges of a log against the relative poses of its
optimised trajectory.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from ._se2 import wrap as _wrap
from ._validate import as_array, require_shape, scalar_or_array

__all__ = [
    "compose_pose",
    "edge_chi2",
    "edge_error",
    "fit_alpha_moments",
    "fit_odometry_alpha",
    "odometry_alpha_information",
    "relative_pose",
]

#: Bounds of ln(alpha) in the fit: alpha in [1e-12, 1e3].
_LOG_ALPHA_BOUNDS = (math.log(1e-12), math.log(1e3))


def _poses(**poses: ArrayLike) -> list[np.ndarray]:
    arrays = [require_shape(p, name, (3,)) for name, p in poses.items()]
    try:
        np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(poses, arrays, strict=True))
        raise ValueError(f"the poses must broadcast (got {shapes})") from None
    return arrays


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, _wrap(b[..., 2] - a[..., 2])], axis=-1)


def relative_pose(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    r"""The pose ``b`` seen from the pose ``a``: :math:`\mathbf b \ominus \mathbf a`.

    .. math::
        \Delta x = \cos\theta_a (x_b - x_a) + \sin\theta_a (y_b - y_a), \quad
        \Delta y = -\sin\theta_a (x_b - x_a) + \cos\theta_a (y_b - y_a), \quad
        \Delta\theta = \theta_b - \theta_a \ \text{(wrapped)}

    The inverse of :func:`compose_pose`: ``compose_pose(a, relative_pose(a, b))`` is
    ``b`` (angle wrapped). This is the convention of the g2o ``EDGE_SE2`` records of
    :mod:`robotsense.datasets`.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Poses (m, m, rad) in one frame; they broadcast.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(Δx, Δy, Δθ)`` in the frame of ``a`` (m, m, rad), always an array.

    Raises
    ------
    ValueError
        If a pose does not have shape ``(..., 3)``, is not finite, or the poses do not
        broadcast.

    References
    ----------
    Smith, Self, Cheeseman (1990), "Estimating uncertain spatial relationships in
    robotics" (the operators ⊕ and ⊖); Grisetti et al. (2010), "A tutorial on
    graph-based SLAM", eq. (30).
    """
    pa, pb = _poses(a=a, b=b)
    return _relative(pa, pb)


def compose_pose(a: ArrayLike, z: ArrayLike) -> np.ndarray:
    r"""The pose reached from ``a`` by the relative pose ``z``: :math:`\mathbf a \oplus \mathbf z`.

    .. math::
        x = x_a + z_x\cos\theta_a - z_y\sin\theta_a, \quad
        y = y_a + z_x\sin\theta_a + z_y\cos\theta_a, \quad
        \theta = \theta_a + z_\theta \ \text{(wrapped)}

    Parameters
    ----------
    a : array_like, shape (..., 3)
        Pose (m, m, rad).
    z : array_like, shape (..., 3)
        Relative pose in the frame of ``a`` (m, m, rad); broadcasts with ``a``.

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        For a bad shape, non-finite input or shapes that do not broadcast.

    References
    ----------
    Smith, Self, Cheeseman (1990); Grisetti et al. (2010).
    """
    pa, pz = _poses(a=a, z=z)
    c, s = np.cos(pa[..., 2]), np.sin(pa[..., 2])
    return np.stack(
        [
            pa[..., 0] + c * pz[..., 0] - s * pz[..., 1],
            pa[..., 1] + s * pz[..., 0] + c * pz[..., 1],
            _wrap(pa[..., 2] + pz[..., 2]),
        ],
        axis=-1,
    )


def edge_error(x_i: ArrayLike, x_j: ArrayLike, z: ArrayLike) -> np.ndarray:
    r"""Error of a pose-graph edge, :math:`(\mathbf x_j \ominus \mathbf x_i) \ominus \mathbf z`.

    The predicted relative pose :math:`\hat{\mathbf z} = \mathbf x_j \ominus \mathbf x_i`
    (see :func:`relative_pose`) seen from the measured one :math:`\mathbf z`: zero when
    the two poses agree with the measurement; its translation is expressed in the frame
    of the measurement, its angle :math:`\hat z_\theta - z_\theta` is wrapped.

    Parameters
    ----------
    x_i, x_j : array_like, shape (..., 3)
        The edge's two poses (m, m, rad).
    z : array_like, shape (..., 3)
        The measured pose of ``j`` in the frame of ``i``; everything broadcasts.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(e_x, e_y, e_θ)`` (m, m, rad).

    Raises
    ------
    ValueError
        For a bad shape, non-finite input or shapes that do not broadcast.

    References
    ----------
    Grisetti, Kümmerle, Stachniss, Burgard (2010), "A tutorial on graph-based SLAM",
    eq. (30); Kümmerle et al. (2011), g2o, ``EdgeSE2``.
    """
    pi, pj, pz = _poses(x_i=x_i, x_j=x_j, z=z)
    return _relative(pz, _relative(pi, pj))


def edge_chi2(
    x_i: ArrayLike, x_j: ArrayLike, z: ArrayLike, information: ArrayLike
) -> float | np.ndarray:
    r"""Squared Mahalanobis length of the edge error, :math:`\mathbf e^\mathsf T \Omega \mathbf e`.

    With :math:`\mathbf e` from :func:`edge_error` and the information matrix
    :math:`\Omega = \Sigma^{-1}`, :math:`\chi^2 = -2\ln p(\mathbf z \mid \mathbf x_i,
    \mathbf x_j) + \ln\det(2\pi\Sigma)` for a Gaussian edge: the edge's negative
    log-likelihood, doubled, up to a constant. For a correct edge and correct poses it
    is :math:`\chi^2_3`-distributed (mean 3).

    Parameters
    ----------
    x_i, x_j, z : array_like, shape (..., 3)
        As in :func:`edge_error`.
    information : array_like, shape (..., 3, 3)
        Symmetric positive-definite information matrices (1/m², 1/(m rad), 1/rad²);
        broadcast with the poses.

    Returns
    -------
    float or numpy.ndarray, shape (...)
        Dimensionless; a float for one edge.

    Raises
    ------
    ValueError
        For a bad shape or non-finite input, shapes that do not broadcast, or an
        information matrix that is not symmetric (to 1e-9 relative) or not positive
        definite.

    References
    ----------
    Grisetti et al. (2010), eq. (31); Thrun, Burgard, Fox (2005), section 11.4.
    """
    pi, pj, pz = _poses(x_i=x_i, x_j=x_j, z=z)
    omega = as_array(information, "information")
    if omega.ndim < 2 or omega.shape[-2:] != (3, 3):
        raise ValueError(f"information must have shape (..., 3, 3) (got {omega.shape})")
    scale = np.max(np.abs(omega), axis=(-2, -1), keepdims=True)
    if np.any(np.abs(omega - np.swapaxes(omega, -1, -2)) > 1e-9 * scale):
        raise ValueError("information must be symmetric")
    if np.any(np.linalg.eigvalsh(omega)[..., 0] <= 0):
        raise ValueError("information must be positive definite")
    e = _relative(pz, _relative(pi, pj))
    try:
        shape = np.broadcast_shapes(e.shape[:-1], omega.shape[:-2])
    except ValueError:
        raise ValueError(
            f"information {omega.shape} does not broadcast with the poses {e.shape}"
        ) from None
    e = np.broadcast_to(e, (*shape, 3))
    chi2 = np.einsum("...i,...ij,...j->...", e, omega, e)
    return scalar_or_array(chi2)


# --------------------------------------------------------------------------- noise fit
def _deltas(delta: ArrayLike, delta_ref: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    d = as_array(delta, "delta")
    r = as_array(delta_ref, "delta_ref")
    for name, a in (("delta", d), ("delta_ref", r)):
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"{name} must have shape (n, 3): rot1, trans, rot2 (got {a.shape})")
    if d.shape != r.shape:
        raise ValueError(f"delta and delta_ref must have the same shape ({d.shape}, {r.shape})")
    if d.shape[0] < 4:
        raise ValueError(f"delta must hold at least 4 motions for 4 parameters (got {len(d)})")
    if np.any(d[:, 1] < 0):
        raise ValueError("delta's translations (column 1) must be >= 0")
    if np.any(r[:, 1] <= 0):
        raise ValueError("delta_ref's translations (column 1) must be > 0")
    return d, r


def _features(r: np.ndarray) -> np.ndarray:
    """A of shape (n, 3, 4): the variances of (rot1, trans, rot2) are A @ alpha."""
    rot1, trans, rot2 = r[:, 0] ** 2, r[:, 1] ** 2, r[:, 2] ** 2
    a = np.zeros((r.shape[0], 3, 4))
    a[:, 0, 0], a[:, 0, 1] = rot1, trans
    a[:, 1, 2], a[:, 1, 3] = trans, rot1 + rot2
    a[:, 2, 0], a[:, 2, 1] = rot2, trans
    return a


def _residuals(d: np.ndarray, r: np.ndarray) -> np.ndarray:
    e = d - r
    e[:, 0] = _wrap(e[:, 0])
    e[:, 2] = _wrap(e[:, 2])
    return e


def fit_alpha_moments(delta: ArrayLike, delta_ref: ArrayLike) -> np.ndarray:
    r"""Method-of-moments estimate of :math:`\alpha_1..\alpha_4`: least squares of :math:`e^2`.

    With the residuals :math:`e = \delta - \hat\delta` (angles wrapped) and the variances
    :math:`v = A\,\alpha` of :func:`fit_odometry_alpha` (features :math:`A` from
    ``delta_ref``), :math:`E[e^2] = v`, so the linear least-squares fit

    .. math:: \hat\alpha = \arg\min_\alpha \sum_{k, c} \big(e_{kc}^2 - A_{kc}\,\alpha\big)^2

    (``numpy.linalg.lstsq`` on the :math:`3n` equations) is an unbiased estimate. It needs
    no optimiser but weighs large motions more than maximum likelihood does, and it can
    come out negative when an :math:`\alpha` is small: it is returned as it is. For
    samples of :func:`robotsense.motion.sample_motion_model_odometry`, whose variances
    come from the odometry, pass the sampled motions as ``delta`` and the odometry's
    motion as ``delta_ref``.

    Parameters
    ----------
    delta, delta_ref : array_like, shape (n, 3)
        As in :func:`fit_odometry_alpha`.

    Returns
    -------
    numpy.ndarray, shape (4,)

    Raises
    ------
    ValueError
        As :func:`fit_odometry_alpha`.

    References
    ----------
    Thrun, Burgard, Fox (2005), section 5.4 (the parameters are estimated from data);
    the method of moments: match the mean of :math:`e^2` to its expectation.
    """
    d, r = _deltas(delta, delta_ref)
    e2 = _residuals(d, r) ** 2
    alpha, *_ = np.linalg.lstsq(_features(r).reshape(-1, 4), e2.ravel(), rcond=None)
    return alpha


def fit_odometry_alpha(delta: ArrayLike, delta_ref: ArrayLike) -> np.ndarray:
    r"""Maximum-likelihood noise parameters :math:`\alpha_1..\alpha_4` of the odometry model.

    Each row of ``delta`` is a measured motion :math:`(\delta_{rot1}, \delta_{trans},
    \delta_{rot2})` (from odometry), the same row of ``delta_ref`` the reference motion
    :math:`(\hat\delta_{rot1}, \hat\delta_{trans}, \hat\delta_{rot2})` (what the robot
    really did, e.g. from an optimised trajectory). As in the density of the odometry
    motion model (Thrun et al. 2005, Table 5.5, squared form), the residuals
    :math:`e = \delta - \hat\delta` (angles wrapped) are independent Gaussians with zero
    mean and the variances, computed from the reference motion,

    .. math::
        v_1 = \alpha_1\hat\delta_{rot1}^2 + \alpha_2\hat\delta_{trans}^2, \quad
        v_2 = \alpha_3\hat\delta_{trans}^2 + \alpha_4(\hat\delta_{rot1}^2 + \hat\delta_{rot2}^2),
        \quad
        v_3 = \alpha_1\hat\delta_{rot2}^2 + \alpha_2\hat\delta_{trans}^2 .

    The estimate minimises :math:`-\ln L(\alpha) = \tfrac12 \sum_k \sum_{c=1}^3
    \left[e_{kc}^2 / v_{kc} + \ln(2\pi v_{kc})\right]`, numerically in
    :math:`u = \ln\alpha` (so that :math:`\alpha > 0`), bounded to
    :math:`10^{-12} \le \alpha \le 10^3`, with the analytic gradient (L-BFGS-B), started
    from the least-squares fit of :math:`e^2` on the variance features (the method of
    moments). There is no closed form: each :math:`\alpha` enters several variances.

    Parameters
    ----------
    delta : array_like, shape (n, 3)
        Measured motions (rad, m >= 0, rad), :math:`n \ge 4`.
    delta_ref : array_like, shape (n, 3)
        Reference motions; translations > 0 (so that every variance is positive).

    Returns
    -------
    numpy.ndarray, shape (4,)
        :math:`(\alpha_1, \alpha_2, \alpha_3, \alpha_4)`, in the units of the model
        (:math:`\alpha_1` and :math:`\alpha_3` dimensionless, :math:`\alpha_2` in
        rad²/m², :math:`\alpha_4` in m²/rad²).

    Raises
    ------
    ValueError
        If a shape is not ``(n, 3)``, the shapes differ, :math:`n < 4`, an input is not
        finite, a measured translation is negative or a reference translation is not
        positive.
    RuntimeError
        If the optimiser fails.

    References
    ----------
    Thrun, Burgard, Fox (2005), Table 5.5 and section 5.4.3 (the parameters
    :math:`\alpha` are robot-specific and are estimated from data); the maximum
    likelihood of chapter 7.
    """
    d, r = _deltas(delta, delta_ref)
    e2 = _residuals(d, r) ** 2
    a = _features(r)
    # method of moments: E[e²] = A alpha, least squares, clipped to a positive floor
    moments, *_ = np.linalg.lstsq(a.reshape(-1, 4), e2.ravel(), rcond=None)
    floor = 1e-6 * max(float(np.max(moments)), 1e-12)
    u0 = np.log(np.clip(moments, max(floor, 1e-12), 1e3))
    n = e2.size

    def nll(u: np.ndarray) -> tuple[float, np.ndarray]:
        alpha = np.exp(u)
        v = a @ alpha
        g = 0.5 * (1.0 / v - e2 / v**2)  # d(-ln L)/dv per residual
        value = 0.5 * float(np.sum(e2 / v + np.log(v)))
        return value / n, np.einsum("kc,kcj->j", g, a) * alpha / n

    res = optimize.minimize(
        nll,
        u0,
        jac=True,
        method="L-BFGS-B",
        bounds=[_LOG_ALPHA_BOUNDS] * 4,
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 2000},
    )
    if not np.all(np.isfinite(res.x)):
        raise RuntimeError(f"the fit of alpha failed: {res.message}")
    return np.exp(res.x)


def odometry_alpha_information(delta_ref: ArrayLike, alpha: ArrayLike) -> np.ndarray:
    r"""Fisher information of :math:`\alpha` for the fit of :func:`fit_odometry_alpha`.

    For zero-mean Gaussian residuals with variances :math:`v_{kc} = A_{kc}\,\alpha`
    (linear in :math:`\alpha`), :math:`I_{jl} = \tfrac12 \sum_{k,c} A_{kcj} A_{kcl} /
    v_{kc}^2`; its inverse is the asymptotic covariance of the estimate, so
    :math:`(\hat\alpha - \alpha)^\mathsf T I (\hat\alpha - \alpha)` is approximately
    :math:`\chi^2_4`-distributed for many motions.

    Parameters
    ----------
    delta_ref : array_like, shape (n, 3)
        Reference motions as in :func:`fit_odometry_alpha`.
    alpha : array_like, shape (4,)
        Noise parameters (> 0) at which the information is evaluated.

    Returns
    -------
    numpy.ndarray, shape (4, 4)

    Raises
    ------
    ValueError
        For a bad shape, a non-positive reference translation or a non-positive alpha.

    References
    ----------
    Any text on maximum likelihood, e.g. Thrun et al. (2005), section 6.3.2 (learning
    sensor model parameters).
    """
    r = as_array(delta_ref, "delta_ref")
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"delta_ref must have shape (n, 3) (got {r.shape})")
    if np.any(r[:, 1] <= 0):
        raise ValueError("delta_ref's translations (column 1) must be > 0")
    al = as_array(alpha, "alpha")
    if al.shape != (4,) or np.any(al <= 0):
        raise ValueError(f"alpha must be 4 values > 0 (got {al})")
    a = _features(r)
    v = a @ al
    return 0.5 * np.einsum("kcj,kcl,kc->jl", a, a, 1.0 / v**2)
