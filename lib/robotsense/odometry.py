r"""Wheel odometry and dead reckoning: the kinematics of chapter 4 of the book, "Odometry".

A pose is ``(x, y, θ)`` in metres and radians, arrays of shape ``(..., 3)``; every
function broadcasts over the leading dimensions (many robots, many steps) and returns
headings wrapped to ``[-π, π)`` (the book page "Notation and conventions",
"Conventions" and "Odometry").

- :func:`diff_drive_step`: the midpoint update (Siegwart, Nourbakhsh & Scaramuzza 2011,
  chapter 5).
- :func:`icc_step`: the exact arc about the instantaneous centre of curvature (ICC) of a
  differential drive; :func:`instantaneous_center` gives the ICC.
- :func:`arc_step`, :func:`twist_step`: the exact pose after a constant velocity
  (unicycle, synchronous drive) or a constant body twist (mecanum, XR4000).
- :func:`integrate_odometry`, :func:`velocity_dead_reckoning`: whole logs at once.
- :func:`encoder_to_travel`: wheel travel from quadrature counts.
- :func:`calibrate_square_run`: the wheel scale and the effective wheelbase from a logged
  run around a square that ends where it started.
- :func:`mecanum_forward`, :func:`mecanum_inverse`, :func:`mecanum_residual`,
  :func:`ackermann_step`: the other drives of chapter 4 of the book, "Other drives".
- :func:`wrap_angle`: the angle convention, shared with :mod:`robotsense.motion`.

Every exact-arc function uses the chord form of the arc,

.. math:: \Delta x = v\,\delta t\,\operatorname{sinc}(\Delta\theta/2)\cos(\theta +
          \Delta\theta/2), \quad \operatorname{sinc}(u) = \sin u / u,

which equals the rotation about the ICC for every turn rate and tends to the straight line
continuously as the turn rate goes to 0 (no division by ``v_r - v_l``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._se2 import wrap as _wrap
from ._validate import as_array, broadcast, require_positive, require_shape, scalar_or_array
from .sensors import encoder_angle

__all__ = [
    "ackermann_step",
    "arc_step",
    "calibrate_square_run",
    "diff_drive_step",
    "encoder_to_travel",
    "icc_step",
    "instantaneous_center",
    "integrate_odometry",
    "mecanum_forward",
    "mecanum_inverse",
    "mecanum_residual",
    "twist_step",
    "velocity_dead_reckoning",
    "wrap_angle",
]

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- angles
def wrap_angle(theta: ArrayLike) -> float | np.ndarray:
    r"""Wrap angles to the half-open interval :math:`[-\pi, \pi)`.

    .. math:: \operatorname{wrap}(\theta) = \theta - 2\pi
              \left\lfloor \frac{\theta + \pi}{2\pi} \right\rfloor

    Angles already inside the interval are returned unchanged (exactly), so tiny
    angle differences keep their full precision; :math:`\pi` maps to :math:`-\pi`.

    Parameters
    ----------
    theta : array_like
        Angles in radians.

    Returns
    -------
    float or numpy.ndarray
        The wrapped angles, same shape.

    Raises
    ------
    ValueError
        If ``theta`` is not numeric or not finite.

    References
    ----------
    The book page "Notation and conventions", "Conventions": angles that are results are
    wrapped to ``[-π, π)``.
    """
    return scalar_or_array(_wrap(as_array(theta, "theta")))


# --------------------------------------------------------------------------- helpers
def _sinc_half(dtheta: np.ndarray) -> np.ndarray:
    """``sin(Δθ/2) / (Δθ/2)`` (1 at Δθ = 0)."""
    return np.sinc(dtheta / _TWO_PI)


def _pose(pose: ArrayLike, name: str = "pose") -> np.ndarray:
    return require_shape(pose, name, (3,))


def _step_inputs(
    pose: ArrayLike, positive: tuple[str, ...], **values: ArrayLike
) -> tuple[np.ndarray, list[np.ndarray]]:
    """``pose`` (..., 3) and the named ``values`` checked in order (finite; > 0 for those
    named in ``positive``) and broadcast with ``pose[..., 0]``."""
    p = _pose(pose)
    checked = {
        name: require_positive(value, name) if name in positive else as_array(value, name)
        for name, value in values.items()
    }
    return p, broadcast(pose=p[..., 0], **checked)[1:]


def _compose_arc(
    pose: np.ndarray, forward: np.ndarray, lateral: np.ndarray, dtheta: np.ndarray
) -> np.ndarray:
    """Pose after moving ``(forward, lateral)`` (body frame, already the chord) and
    turning by ``dtheta``; the chord is rotated by half the turn."""
    x, y, th = pose[..., 0], pose[..., 1], pose[..., 2]
    mid = th + 0.5 * dtheta
    c, s = np.cos(mid), np.sin(mid)
    shape = np.broadcast_shapes(x.shape, forward.shape, lateral.shape, dtheta.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = x + forward * c - lateral * s
    out[..., 1] = y + forward * s + lateral * c
    out[..., 2] = _wrap(th + dtheta)
    return out


# --------------------------------------------------------------------------- differential drive
def diff_drive_step(
    pose: ArrayLike, ds_left: ArrayLike, ds_right: ArrayLike, wheelbase: ArrayLike
) -> np.ndarray:
    r"""One odometry update of a differential-drive robot (midpoint rule).

    .. math::
        \Delta s = \frac{\Delta s_r + \Delta s_l}{2}, \quad
        \Delta\theta = \frac{\Delta s_r - \Delta s_l}{d}, \\
        x' = x + \Delta s \cos(\theta + \Delta\theta/2), \quad
        y' = y + \Delta s \sin(\theta + \Delta\theta/2), \quad
        \theta' = \theta + \Delta\theta

    The heading is taken half-way through the turn; the exact arc
    (:func:`icc_step`) moves :math:`\Delta s\,\operatorname{sinc}(\Delta\theta/2)` instead
    of :math:`\Delta s` along the same direction, so one step errs by
    :math:`\Delta s\,\Delta\theta^2/24` (third order in the step).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        Pose before the step: x, y in metres, θ in radians.
    ds_left, ds_right : array_like
        Distances travelled by the left and right wheels in the sampling interval
        (m, negative backwards). Broadcast with ``pose[..., 0]``.
    wheelbase : array_like
        Axle length ``d``, the distance between the wheels (m), must be > 0.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Pose after the step, θ wrapped to ``[-π, π)``.

    Raises
    ------
    ValueError
        If ``pose`` does not have shape ``(..., 3)``, ``wheelbase <= 0``, an input is not
        finite, or the inputs do not broadcast.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 5 (odometric position
    estimation); chapter 4 of the book, "One step in the midpoint form"; the book page
    "Notation and conventions", "Odometry".
    """
    p, (dl, dr, d) = _step_inputs(
        pose, ("wheelbase",), ds_left=ds_left, ds_right=ds_right, wheelbase=wheelbase
    )
    ds = 0.5 * (dr + dl)
    dtheta = (dr - dl) / d
    return _compose_arc(p, ds, np.zeros_like(ds), dtheta)


def instantaneous_center(
    pose: ArrayLike, v_left: ArrayLike, v_right: ArrayLike, wheelbase: ArrayLike
) -> tuple[np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""Instantaneous centre of curvature (ICC) of a differential-drive robot.

    .. math::
        \omega = \frac{v_r - v_l}{l}, \quad
        R = \frac{l}{2}\,\frac{v_l + v_r}{v_r - v_l}, \quad
        \mathrm{ICC} = (x - R\sin\theta,\; y + R\cos\theta)

    ``R`` is signed: positive when the ICC lies to the robot's left (turning
    counter-clockwise while driving forward). On a straight line (``v_r == v_l``)
    ``R = ±inf`` (``inf`` when both are 0) and the ICC is ``nan`` (it does not exist).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
    v_left, v_right : array_like
        Wheel speeds (m/s).
    wheelbase : array_like
        Distance ``l`` between the wheels (m), > 0.

    Returns
    -------
    icc : numpy.ndarray, shape (..., 2)
        ICC position (m).
    radius : float or numpy.ndarray
        Signed radius ``R`` (m) from the ICC to the midpoint between the wheels.
    omega : float or numpy.ndarray
        Turn rate ``ω`` (rad/s).

    Raises
    ------
    ValueError
        For a bad shape, ``wheelbase <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Chapter 4 of the book, "The exact arc about the instantaneous centre of curvature";
    the book page "Notation and conventions", "Odometry".
    """
    p, (vl, vr, l_) = _step_inputs(
        pose, ("wheelbase",), v_left=v_left, v_right=v_right, wheelbase=wheelbase
    )
    omega = (vr - vl) / l_
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = 0.5 * l_ * (vl + vr) / (vr - vl)
    straight = vr == vl
    radius = np.where(straight, np.copysign(np.inf, vl + vr + 0.0), radius)
    icc = np.empty(radius.shape + (2,))
    th = p[..., 2]
    with np.errstate(invalid="ignore"):
        icc[..., 0] = np.where(straight, np.nan, p[..., 0] - radius * np.sin(th))
        icc[..., 1] = np.where(straight, np.nan, p[..., 1] + radius * np.cos(th))
    return icc, scalar_or_array(radius), scalar_or_array(omega)


def icc_step(
    pose: ArrayLike,
    v_left: ArrayLike,
    v_right: ArrayLike,
    wheelbase: ArrayLike,
    dt: ArrayLike,
) -> np.ndarray:
    r"""Exact pose of a differential-drive robot after ``dt`` at constant wheel speeds.

    The robot rotates about the ICC (:func:`instantaneous_center`) by :math:`\omega\,\delta t`:

    .. math::
        \begin{pmatrix} x' \\ y' \\ \theta' \end{pmatrix} =
        \begin{pmatrix} \cos\omega\delta t & -\sin\omega\delta t & 0 \\
                        \sin\omega\delta t & \cos\omega\delta t & 0 \\ 0 & 0 & 1 \end{pmatrix}
        \begin{pmatrix} x - \mathrm{ICC}_x \\ y - \mathrm{ICC}_y \\ \theta \end{pmatrix} +
        \begin{pmatrix} \mathrm{ICC}_x \\ \mathrm{ICC}_y \\ \omega\delta t \end{pmatrix}

    computed in the equivalent chord form (module docstring) with
    :math:`v = (v_r + v_l)/2`, which gives the straight line
    :math:`x' = x + v\,\delta t\cos\theta` exactly when ``v_r == v_l`` and stays
    accurate for nearly equal speeds (huge ``R``).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
    v_left, v_right : array_like
        Wheel speeds (m/s).
    wheelbase : array_like
        Distance ``l`` between the wheels (m), > 0.
    dt : array_like
        Duration (s), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Pose after ``dt``, θ wrapped to ``[-π, π)``.

    Raises
    ------
    ValueError
        For a bad shape, ``wheelbase <= 0``, ``dt <= 0``, non-finite input or shapes
        that do not broadcast.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 3 (forward kinematics of a
    differential drive); chapter 4 of the book, "The exact arc about the instantaneous
    centre of curvature"; the book page "Notation and conventions", "Odometry".
    """
    p, (vl, vr, l_, t) = _step_inputs(
        pose, ("wheelbase", "dt"), v_left=v_left, v_right=v_right, wheelbase=wheelbase, dt=dt
    )
    dtheta = (vr - vl) / l_ * t
    chord = 0.5 * (vr + vl) * t * _sinc_half(dtheta)
    return _compose_arc(p, chord, np.zeros_like(chord), dtheta)


# --------------------------------------------------------------------------- constant velocity
def twist_step(
    pose: ArrayLike, v_x: ArrayLike, v_y: ArrayLike, omega: ArrayLike, dt: ArrayLike
) -> np.ndarray:
    r"""Exact pose after ``dt`` at a constant body twist ``(v_x, v_y, ω)``.

    For a holonomic base (mecanum wheels, the steered casters of the Nomadic XR4000;
    chapter 4 of the book, "Other drives") the velocity in the
    robot frame is constant; integrating :math:`\dot x = v_x\cos\theta - v_y\sin\theta`,
    :math:`\dot y = v_x\sin\theta + v_y\cos\theta`, :math:`\dot\theta = \omega` gives

    .. math::
        \begin{pmatrix} x' \\ y' \end{pmatrix} = \begin{pmatrix} x \\ y \end{pmatrix} +
        \delta t\,\operatorname{sinc}(\Delta\theta/2)\,
        \mathrm{Rot}(\theta + \Delta\theta/2) \begin{pmatrix} v_x \\ v_y \end{pmatrix},
        \quad \theta' = \theta + \Delta\theta, \quad \Delta\theta = \omega\,\delta t

    (the SE(2) exponential of the twist).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
    v_x, v_y : array_like
        Forward and leftward speed in the robot frame (m/s).
    omega : array_like
        Turn rate (rad/s, counter-clockwise positive).
    dt : array_like
        Duration (s), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        For a bad shape, ``dt <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Chapter 4 of the book, "Other drives"; Lynch and Park (2017),
    *Modern Robotics*, Section 13.4 (odometry with a constant twist).
    """
    p, (vx, vy, w, t) = _step_inputs(pose, ("dt",), v_x=v_x, v_y=v_y, omega=omega, dt=dt)
    dtheta = w * t
    k = t * _sinc_half(dtheta)
    return _compose_arc(p, vx * k, vy * k, dtheta)


def arc_step(pose: ArrayLike, v: ArrayLike, omega: ArrayLike, dt: ArrayLike) -> np.ndarray:
    r"""Exact pose after ``dt`` at constant forward speed ``v`` and turn rate ``ω``.

    .. math::
        x' = x - \frac{v}{\omega}\sin\theta + \frac{v}{\omega}\sin(\theta + \omega\delta t),
        \quad
        y' = y + \frac{v}{\omega}\cos\theta - \frac{v}{\omega}\cos(\theta + \omega\delta t),
        \quad \theta' = \theta + \omega\,\delta t

    in the chord form (module docstring); the straight line when ``ω = 0``. This is the
    motion of a unicycle, of a differential drive with ``v = (v_r + v_l)/2`` and
    ``ω = (v_r − v_l)/l``, and of a synchronous drive (chapter 4 of the book, "Other
    drives").

    Parameters
    ----------
    pose : array_like, shape (..., 3)
    v : array_like
        Forward speed (m/s).
    omega : array_like
        Turn rate (rad/s).
    dt : array_like
        Duration (s), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        For a bad shape, ``dt <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Thrun, Burgard, Fox (2005), Eq. (5.9) (the noise-free step of Table 5.3); chapter 4
    of the book, "Other drives".
    """
    p, (v_, w, t) = _step_inputs(pose, ("dt",), v=v, omega=omega, dt=dt)
    dtheta = w * t
    chord = v_ * t * _sinc_half(dtheta)
    return _compose_arc(p, chord, np.zeros_like(chord), dtheta)


def ackermann_step(
    pose: ArrayLike,
    v: ArrayLike,
    steering_angle: ArrayLike,
    wheelbase: ArrayLike,
    dt: ArrayLike,
) -> np.ndarray:
    r"""Exact pose of a car-like (Ackermann, bicycle-model) robot after ``dt``.

    The reference point is the middle of the rear axle; with steering angle
    :math:`\varphi` of the (virtual, middle) front wheel and wheelbase :math:`L`,
    the ICC lies on the rear axle line at :math:`R = L/\tan\varphi`, so

    .. math:: \omega = \frac{v \tan\varphi}{L}

    and the pose follows :func:`arc_step`.

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        Pose of the middle of the rear axle.
    v : array_like
        Speed of the rear-axle midpoint (m/s).
    steering_angle : array_like
        Steering angle (rad, positive to the left), ``|φ| < π/2``.
    wheelbase : array_like
        Distance ``L`` between the front and rear axles (m), > 0.
    dt : array_like
        Duration (s), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., 3)

    Raises
    ------
    ValueError
        If ``|steering_angle| >= π/2``, ``wheelbase <= 0``, ``dt <= 0``, etc.

    References
    ----------
    Chapter 4 of the book, "Other drives" (car-like drive); Siegwart, Nourbakhsh,
    Scaramuzza (2011), *Introduction to Autonomous Mobile Robots*, 2nd ed., Section 3.3;
    Lynch and Park (2017), Section 13.3.
    """
    p = _pose(pose)
    v_ = as_array(v, "v")
    phi = as_array(steering_angle, "steering_angle")
    bad = ~(np.abs(phi) < 0.5 * math.pi)
    if bad.any():
        raise ValueError(
            f"steering_angle must satisfy |steering_angle| < pi/2 (got {phi[bad].flat[0]})"
        )
    big_l = require_positive(wheelbase, "wheelbase")
    t = require_positive(dt, "dt")
    _, v_, phi, big_l, t = broadcast(
        pose=p[..., 0], v=v_, steering_angle=phi, wheelbase=big_l, dt=t
    )
    dtheta = v_ * np.tan(phi) / big_l * t
    chord = v_ * t * _sinc_half(dtheta)
    return _compose_arc(p, chord, np.zeros_like(chord), dtheta)


# --------------------------------------------------------------------------- logs
def _integrate(
    pose0: np.ndarray, forward: np.ndarray, dtheta: np.ndarray, exact: bool
) -> np.ndarray:
    """Chain steps along the last axis of ``forward``/``dtheta`` (vectorised cumsum)."""
    shape = np.broadcast_shapes(pose0.shape[:-1], forward.shape[:-1], dtheta.shape[:-1])
    n = forward.shape[-1]
    forward = np.broadcast_to(forward, shape + (n,))
    dtheta = np.broadcast_to(dtheta, shape + (n,))
    th0 = np.broadcast_to(pose0[..., 2], shape)[..., None]
    heading = th0 + np.cumsum(dtheta, axis=-1)  # unwrapped heading after each step
    before = np.concatenate([th0, heading[..., :-1]], axis=-1)
    mid = before + 0.5 * dtheta
    chord = forward * _sinc_half(dtheta) if exact else forward
    out = np.empty(shape + (n + 1, 3))
    out[..., 0, :] = np.broadcast_to(pose0, shape + (3,))
    out[..., 0, 2] = _wrap(out[..., 0, 2])
    out[..., 1:, 0] = np.broadcast_to(pose0[..., 0], shape)[..., None] + np.cumsum(
        chord * np.cos(mid), axis=-1
    )
    out[..., 1:, 1] = np.broadcast_to(pose0[..., 1], shape)[..., None] + np.cumsum(
        chord * np.sin(mid), axis=-1
    )
    out[..., 1:, 2] = _wrap(heading)
    return out


def _check_log_batch(pose0: np.ndarray, log: np.ndarray, name: str) -> None:
    """Raise unless the leading shapes of ``pose0`` and of the log ``name`` broadcast."""
    try:
        np.broadcast_shapes(pose0.shape[:-1], log.shape[:-1])
    except ValueError as exc:
        raise ValueError(
            f"pose0[..., 0] and {name}[..., 0] must have the same shape or broadcast "
            f"(got shapes {pose0.shape[:-1]} and {log.shape[:-1]})"
        ) from exc


def integrate_odometry(
    pose0: ArrayLike, ds_left: ArrayLike, ds_right: ArrayLike, wheelbase: ArrayLike
) -> np.ndarray:
    r"""Dead reckoning over a log of wheel travels with :func:`diff_drive_step`.

    Applies the midpoint update once per sampling interval,
    :math:`\theta_k = \theta_0 + \sum_{i \le k} \Delta\theta_i`,
    :math:`x_k = x_0 + \sum_{i \le k} \Delta s_i \cos(\theta_{i-1} + \Delta\theta_i/2)`
    (and likewise ``y``), vectorised with cumulative sums.

    Parameters
    ----------
    pose0 : array_like, shape (..., 3)
        Start pose.
    ds_left, ds_right : array_like, shape (..., n)
        Wheel travels (m) of the ``n`` intervals along the last axis; leading
        dimensions broadcast with those of ``pose0`` (many runs at once).
    wheelbase : float
        Axle length ``d`` (m), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., n + 1, 3)
        The start pose followed by the pose after every interval (θ wrapped).

    Raises
    ------
    ValueError
        For a bad shape, ``wheelbase <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 5 (odometric position
    estimation); the book page "Notation and conventions", "Odometry".
    """
    p = _pose(pose0, "pose0")
    dl = np.atleast_1d(as_array(ds_left, "ds_left"))
    dr = np.atleast_1d(as_array(ds_right, "ds_right"))
    d = require_positive(wheelbase, "wheelbase")
    if d.ndim != 0:
        raise ValueError(f"wheelbase must be a scalar (got shape {d.shape})")
    dl, dr = broadcast(ds_left=dl, ds_right=dr)
    _check_log_batch(p, dl, "ds_left")
    return _integrate(p, 0.5 * (dr + dl), (dr - dl) / d, exact=False)


def velocity_dead_reckoning(
    pose0: ArrayLike, v: ArrayLike, omega: ArrayLike, dt: ArrayLike
) -> np.ndarray:
    r"""Dead reckoning from logged velocities: exact arcs of constant ``(v, ω)``.

    The velocity-based counterpart of :func:`integrate_odometry` (chapter 4 of the book,
    "Dead reckoning from velocities"): the integrals
    :math:`x(t) = \int v\cos\theta\,dt`, :math:`y(t) = \int v\sin\theta\,dt`,
    :math:`\theta(t) = \int \omega\,dt` evaluated exactly for piecewise constant
    velocities, each interval with :func:`arc_step`.

    Parameters
    ----------
    pose0 : array_like, shape (..., 3)
        Start pose.
    v, omega : array_like, shape (..., n)
        Forward speed (m/s) and turn rate (rad/s) during each of the ``n`` intervals.
    dt : array_like, shape (..., n) or scalar
        Duration of each interval (s), > 0.

    Returns
    -------
    numpy.ndarray, shape (..., n + 1, 3)

    Raises
    ------
    ValueError
        For a bad shape, ``dt <= 0``, non-finite input or shapes that do not broadcast.

    References
    ----------
    Chapter 4 of the book, "Dead reckoning from velocities"; Thrun, Burgard, Fox (2005),
    Eq. (5.9).
    """
    p = _pose(pose0, "pose0")
    v_ = np.atleast_1d(as_array(v, "v"))
    w = np.atleast_1d(as_array(omega, "omega"))
    t = require_positive(dt, "dt")
    v_, w, t = broadcast(v=v_, omega=w, dt=t)
    _check_log_batch(p, v_, "v")
    return _integrate(p, v_ * t, w * t, exact=True)


# --------------------------------------------------------------------------- encoders
def encoder_to_travel(
    counts: ArrayLike, cpr: ArrayLike, wheel_radius: ArrayLike
) -> float | np.ndarray:
    r"""Distance a wheel rolled from its quadrature encoder counts (x4 decoding).

    .. math:: \Delta s = r\,\varphi = \frac{2\pi\,r\,\text{counts}}{4\,\text{CPR}}

    (:func:`robotsense.sensors.encoder_angle` times the wheel radius; no slip assumed).

    Parameters
    ----------
    counts : array_like
        Decoded counts (edges) in the interval, signed.
    cpr : array_like
        Cycles per revolution of the encoder disk, > 0.
    wheel_radius : array_like
        Wheel radius ``r`` (m), > 0.

    Returns
    -------
    float or numpy.ndarray
        Travel in metres (negative backwards).

    Raises
    ------
    ValueError
        If ``cpr <= 0`` or ``wheel_radius <= 0``, or an input is not finite.

    References
    ----------
    Chapter 4 of the book, "From encoder counts to wheel travel"; the book page
    "Notation and conventions", "Sensors".
    """
    r = require_positive(wheel_radius, "wheel_radius")
    phi = np.asarray(encoder_angle(counts, cpr))
    phi, r = broadcast(counts=phi, wheel_radius=r)
    return scalar_or_array(r * phi)


def calibrate_square_run(
    ds_left: ArrayLike, ds_right: ArrayLike, side: float, laps: int
) -> tuple[float, float]:
    r"""Wheel scale and effective wheelbase from a logged run around a square.

    The robot drove ``laps`` times counter-clockwise around a square of side ``side``
    (straight sides, quarter turns to the left on the spot) and ended where it started,
    facing the same way. The log holds the wheel travels :math:`\Delta s_{l,k}`,
    :math:`\Delta s_{r,k}` of every interval as the encoders report them (with the
    nominal wheel radius). Two systematic errors are estimated:

    - a common **scale** :math:`s` of both wheels (true travel = :math:`s` times the
      logged travel, e.g. worn tyres). The midpoint travelled :math:`4\,L\,N` along the
      sides (:math:`L` the side, :math:`N` the laps) and nothing in the turns on the spot:

      .. math:: s = \frac{4\,L\,N}{\sum_k (\Delta s_{l,k} + \Delta s_{r,k}) / 2};

    - the **effective wheelbase** :math:`b` (the distance between the wheels' contact
      points). The robot turned by exactly :math:`2\pi N` in total, and
      :math:`\Delta\theta_k = s(\Delta s_{r,k} - \Delta s_{l,k}) / b`:

      .. math:: b = \frac{s \sum_k (\Delta s_{r,k} - \Delta s_{l,k})}{2\pi N}.

    Dead reckoning with the wheel travels times :math:`s` and the wheelbase :math:`b`
    then closes the loop in heading and in distance travelled.

    Parameters
    ----------
    ds_left, ds_right : array_like
        Logged travels of the left and right wheel in m, 1-D of the same length n >= 1,
        finite.
    side : float
        Side of the square in m, > 0.
    laps : int
        Number of laps, an integer >= 1.

    Returns
    -------
    tuple of float
        ``(scale, wheelbase)``: the dimensionless scale :math:`s` and :math:`b` in m.

    Raises
    ------
    ValueError
        If the logs are not 1-D of the same length n >= 1 or not finite, ``side <= 0``,
        ``laps`` is not an integer >= 1, the logged midpoint travel is not > 0 or the
        logged turn :math:`\sum_k (\Delta s_{r,k} - \Delta s_{l,k})` is not > 0 (no
        counter-clockwise run).

    References
    ----------
    Borenstein & Feng (1996), "Measurement and correction of systematic odometry errors
    in mobile robots", IEEE Trans. Robotics and Automation 12(6) (the square-path test,
    UMBmark, which also separates unequal wheel diameters with a clockwise run);
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 5 (odometric position error).
    """
    dl = as_array(ds_left, "ds_left")
    dr = as_array(ds_right, "ds_right")
    if dl.ndim != 1 or dl.size == 0:
        raise ValueError(f"ds_left must be a non-empty 1-D log (got shape {dl.shape})")
    if dr.shape != dl.shape:
        raise ValueError(f"ds_right must have the shape of ds_left (got {dr.shape} and {dl.shape})")
    length = float(require_positive(side, "side"))
    if isinstance(laps, bool) or not isinstance(laps, (int, np.integer)) or laps < 1:
        raise ValueError(f"laps must be an integer >= 1 (got {laps!r})")
    travel = float(np.sum(dl + dr) / 2.0)
    if not travel > 0:
        raise ValueError(f"the logged midpoint travel must be > 0 (got {travel})")
    turn = float(np.sum(dr - dl))
    if not turn > 0:
        raise ValueError(
            "the logged turn sum(ds_right - ds_left) must be > 0: a counter-clockwise run"
        )
    scale = 4.0 * length * int(laps) / travel
    return scale, scale * turn / (_TWO_PI * int(laps))


# --------------------------------------------------------------------------- mecanum
def _mecanum_geometry(r: ArrayLike, lx: ArrayLike, ly: ArrayLike) -> tuple[np.ndarray, ...]:
    return (
        require_positive(r, "r"),
        require_positive(lx, "lx"),
        require_positive(ly, "ly"),
    )


def mecanum_forward(
    wheel_speeds: ArrayLike, r: ArrayLike, lx: ArrayLike, ly: ArrayLike
) -> np.ndarray:
    r"""Body twist of a four-wheel mecanum base from its wheel speeds.

    Wheels in the order front-left, front-right, rear-left, rear-right, rollers at
    45° ("X" seen from above, the usual layout), angular speeds
    :math:`\omega_{fl}, \omega_{fr}, \omega_{rl}, \omega_{rr}`:

    .. math::
        v_x = \frac{r}{4}(\omega_{fl} + \omega_{fr} + \omega_{rl} + \omega_{rr}), \quad
        v_y = \frac{r}{4}(-\omega_{fl} + \omega_{fr} + \omega_{rl} - \omega_{rr}), \\
        \omega = \frac{r}{4(l_x + l_y)}(-\omega_{fl} + \omega_{fr} - \omega_{rl} + \omega_{rr})

    the least-squares inverse of :func:`mecanum_inverse` (exact when the wheel speeds
    are consistent, :func:`mecanum_residual` = 0). These are signed averages of the four
    wheel speeds (a fourth average, the error term, is :func:`mecanum_residual`); the
    signs are the standard ones for rollers that form an "X" seen from above (chapter 4
    of the book, "Other drives"; Lynch and Park 2017, Section 13.2).

    Parameters
    ----------
    wheel_speeds : array_like, shape (..., 4)
        Wheel angular speeds (rad/s, positive rolling the robot forward).
    r : float
        Wheel radius (m), > 0.
    lx, ly : float
        Half the distance between the front and rear axles, and half the distance
        between the left and right wheels (m), > 0 (only ``lx + ly`` matters).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(v_x, v_y, ω)``: forward and leftward speed in the robot frame (m/s) and turn
        rate (rad/s); integrate with :func:`twist_step`.

    Raises
    ------
    ValueError
        If ``wheel_speeds`` does not have shape ``(..., 4)`` or a geometry value is <= 0.

    References
    ----------
    Lynch and Park (2017), *Modern Robotics*, Eq. (13.10) and Section 13.4 (their wheels
    numbered front-left, front-right, rear-right, rear-left); Siegwart, Nourbakhsh,
    Scaramuzza (2011), Section 3.2.
    """
    w = require_shape(wheel_speeds, "wheel_speeds", (4,))
    r_, lx_, ly_ = _mecanum_geometry(r, lx, ly)
    fl, fr, rl, rr = w[..., 0], w[..., 1], w[..., 2], w[..., 3]
    out = np.empty(np.broadcast_shapes(fl.shape, r_.shape, lx_.shape, ly_.shape) + (3,))
    out[..., 0] = 0.25 * r_ * (fl + fr + rl + rr)
    out[..., 1] = 0.25 * r_ * (-fl + fr + rl - rr)
    out[..., 2] = 0.25 * r_ / (lx_ + ly_) * (-fl + fr - rl + rr)
    return out


def mecanum_inverse(twist: ArrayLike, r: ArrayLike, lx: ArrayLike, ly: ArrayLike) -> np.ndarray:
    r"""Wheel speeds of a four-wheel mecanum base that produce a body twist.

    .. math::
        \omega_{fl} = \frac{v_x - v_y - (l_x + l_y)\omega}{r}, \quad
        \omega_{fr} = \frac{v_x + v_y + (l_x + l_y)\omega}{r}, \\
        \omega_{rl} = \frac{v_x + v_y - (l_x + l_y)\omega}{r}, \quad
        \omega_{rr} = \frac{v_x - v_y + (l_x + l_y)\omega}{r}

    Parameters
    ----------
    twist : array_like, shape (..., 3)
        ``(v_x, v_y, ω)`` in the robot frame (m/s, m/s, rad/s).
    r, lx, ly : float
        As in :func:`mecanum_forward`.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Wheel angular speeds (rad/s), order front-left, front-right, rear-left, rear-right.

    Raises
    ------
    ValueError
        If ``twist`` does not have shape ``(..., 3)`` or a geometry value is <= 0.

    References
    ----------
    Lynch and Park (2017), Eq. (13.10).
    """
    tw = require_shape(twist, "twist", (3,))
    r_, lx_, ly_ = _mecanum_geometry(r, lx, ly)
    vx, vy, k_w = tw[..., 0], tw[..., 1], (lx_ + ly_) * tw[..., 2]
    out = np.empty(np.broadcast_shapes(vx.shape, k_w.shape, r_.shape) + (4,))
    out[..., 0] = (vx - vy - k_w) / r_
    out[..., 1] = (vx + vy + k_w) / r_
    out[..., 2] = (vx + vy - k_w) / r_
    out[..., 3] = (vx - vy + k_w) / r_
    return out


def mecanum_residual(wheel_speeds: ArrayLike, r: ArrayLike) -> float | np.ndarray:
    r"""The part of four mecanum wheel speeds that no body motion explains.

    .. math:: v_{\mathrm{error}} = \frac{r}{4}(\omega_{fl} + \omega_{fr} - \omega_{rl}
              - \omega_{rr})

    Four wheels, three degrees of freedom: this combination is orthogonal to every column
    of :func:`mecanum_inverse`, so it is 0 for consistent speeds; a nonzero value (m/s)
    means the wheels fight each other and some of them slip (chapter 4 of the book,
    "Other drives", the fourth line :math:`v_\text{error}`).

    Parameters
    ----------
    wheel_speeds : array_like, shape (..., 4)
        Order front-left, front-right, rear-left, rear-right (rad/s).
    r : float
        Wheel radius (m), > 0.

    Returns
    -------
    float or numpy.ndarray
        Residual speed (m/s).

    Raises
    ------
    ValueError
        If ``wheel_speeds`` does not have shape ``(..., 4)`` or ``r <= 0``.

    References
    ----------
    Chapter 4 of the book, "Other drives"; Lynch and Park (2017), Section 13.2.
    """
    w = require_shape(wheel_speeds, "wheel_speeds", (4,))
    r_ = require_positive(r, "r")
    return scalar_or_array(0.25 * r_ * (w[..., 0] + w[..., 1] - w[..., 2] - w[..., 3]))
