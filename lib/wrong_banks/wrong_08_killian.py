"""The bank of assignment 08_killian (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy, math and
scipy.optimize;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "08_killian"

#: The correct relative pose with its parts as parameters (see ``_relative``).
_RELATIVE = """
def relative_pose(a, b):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    CHECKS
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dtheta = b[..., 2] - a[..., 2]
    dtheta = WRAP
    return RESULT
"""

_POSE_CHECKS = """for name, p in (("a", a), ("b", b)):
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3)")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be finite")
    np.broadcast_shapes(a.shape, b.shape)"""


def _relative(
    checks: str = _POSE_CHECKS,
    wrap: str = "dtheta - 2 * np.pi * np.floor((dtheta + np.pi) / (2 * np.pi))",
    result: str = "np.stack([c * dx + s * dy, -s * dx + c * dy, dtheta], axis=-1)",
) -> str:
    return _RELATIVE.replace("CHECKS", checks).replace("WRAP", wrap).replace("RESULT", result)


#: The correct edge error; ERROR is the last line (see ``_edge``).
_EDGE = """
def edge_error(x_i, x_j, z):
    def seen_from(a, b):
        dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
        c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
        dtheta = b[..., 2] - a[..., 2]
        dtheta = dtheta - 2 * np.pi * np.floor((dtheta + np.pi) / (2 * np.pi))
        return np.stack([c * dx + s * dy, -s * dx + c * dy, dtheta], axis=-1)

    def wrap(t):
        return t - 2 * np.pi * np.floor((t + np.pi) / (2 * np.pi))

    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3)")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be finite")
    np.broadcast_shapes(x_i.shape, x_j.shape, z.shape)
    ERROR
"""


def _edge(error: str) -> str:
    return _EDGE.replace("ERROR", error)


#: The correct chi2; CHECKS are the checks of the information matrix, CHI2 the form.
_CHI2 = """
def edge_chi2(x_i, x_j, z, information):
    def seen_from(a, b):
        dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
        c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
        dtheta = b[..., 2] - a[..., 2]
        dtheta = dtheta - 2 * np.pi * np.floor((dtheta + np.pi) / (2 * np.pi))
        return np.stack([c * dx + s * dy, -s * dx + c * dy, dtheta], axis=-1)

    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3)")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be finite")
    omega = np.asarray(information, dtype=float)
    if omega.ndim < 2 or omega.shape[-2:] != (3, 3) or not np.all(np.isfinite(omega)):
        raise ValueError("information must be finite, of shape (..., 3, 3)")
    CHECKS
    e = seen_from(z, seen_from(x_i, x_j))
    shape = np.broadcast_shapes(e.shape[:-1], omega.shape[:-2])
    e = np.broadcast_to(e, shape + (3,))
    chi2 = CHI2
    return float(chi2) if chi2.ndim == 0 else chi2
"""

_OMEGA_CHECKS = """scale = np.abs(omega).max()
    if np.any(np.abs(omega - np.swapaxes(omega, -1, -2)) > 1e-9 * scale):
        raise ValueError("information must be symmetric")
    if np.any(np.linalg.eigvalsh(omega)[..., 0] <= 0):
        raise ValueError("information must be positive definite")"""


def _chi2(
    checks: str = _OMEGA_CHECKS, chi2: str = 'np.einsum("...i,...ij,...j->...", e, omega, e)'
) -> str:
    return _CHI2.replace("CHECKS", checks).replace("CHI2", chi2)


#: The correct fit with its parts as parameters (see ``_fit``).
_FIT = """
def fit_odometry_alpha(delta, delta_ref):
    d = np.asarray(delta, dtype=float)
    r = np.asarray(delta_ref, dtype=float)
    for name, a in (("delta", d), ("delta_ref", r)):
        if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, of shape (n, 3)")
    if d.shape != r.shape or len(d) < 4:
        raise ValueError("delta and delta_ref must have the same shape (n, 3), n >= 4")
    if np.any(d[:, 1] < 0) or np.any(r[:, 1] <= 0):
        raise ValueError("translations must be >= 0 (delta) and > 0 (delta_ref)")
    e = d - r
    WRAP
    e2 = e**2
    f = FEATURES
    features = np.zeros((len(r), 3, 4))
    features[:, 0, 0], features[:, 0, 1] = f[:, 0] ** POWER, f[:, 1] ** POWER
    features[:, 1, 2], features[:, 1, 3] = f[:, 1] ** POWER, f[:, 0] ** POWER + f[:, 2] ** POWER
    features[:, 2, 0], features[:, 2, 1] = f[:, 2] ** POWER, f[:, 1] ** POWER
    start, *_ = np.linalg.lstsq(features.reshape(-1, 4), e2.ravel(), rcond=None)
    start = np.clip(start, max(1e-6 * start.max(), 1e-12), 1e3)
    MOMENTS

    def nll(u):
        alpha = np.exp(u)
        v = features @ alpha
        return NLL / e2.size

    bounds = [(math.log(1e-12), math.log(1e3))] * 4
    fit = optimize.minimize(nll, np.log(start), method="L-BFGS-B", bounds=bounds,
                            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 5000})
    return np.exp(fit.x)
"""


def _fit(
    wrap: str = "e[:, [0, 2]] = (e[:, [0, 2]] + np.pi) % (2 * np.pi) - np.pi",
    features: str = "np.abs(r)",
    power: str = "2",
    moments: str = "",
    nll: str = "0.5 * np.sum(e2 / v + np.log(v))",
) -> str:
    return (
        _FIT.replace("WRAP", wrap)
        .replace("FEATURES", features)
        .replace("POWER", power)
        .replace("MOMENTS", moments)
        .replace("NLL", nll)
    )


WRONG = Bank(ASSIGNMENT)
WRONG += [
    # ----------------------------------------------------------------- relative_pose
    Wrong(
        "relative pose: difference not rotated into the frame of a",
        "relative_pose",
        _relative(result="np.stack([dx, dy, dtheta], axis=-1)"),
        "relative_pose_tests",
        hint="rotation by -theta_a",
    ),
    Wrong(
        "relative pose: rotated by +theta_a instead of -theta_a",
        "relative_pose",
        _relative(result="np.stack([c * dx - s * dy, s * dx + c * dy, dtheta], axis=-1)"),
        "relative_pose_tests",
        hint="not by +theta_a",
    ),
    Wrong(
        "relative pose: angle difference not wrapped",
        "relative_pose",
        _relative(wrap="dtheta"),
        "relative_pose_tests",
        hint="wrap the angle difference",
    ),
    Wrong(
        "relative pose returned as a list",
        "relative_pose",
        _relative(result="np.stack([c * dx + s * dy, -s * dx + c * dy, dtheta], axis=-1).tolist()"),
        "relative_pose_tests",
        hint="not a list",
    ),
    Wrong(
        "relative pose: non-finite poses accepted",
        "relative_pose",
        _relative(
            checks="""for name, p in (("a", a), ("b", b)):
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3)")
    np.broadcast_shapes(a.shape, b.shape)"""
        ),
        "relative_pose_hidden_tests",
    ),
    # ----------------------------------------------------------------- edge_error
    Wrong(
        "edge error as the plain difference of the relative poses",
        "edge_error",
        _edge("d = seen_from(x_i, x_j) - z\n    d[..., 2] = wrap(d[..., 2])\n    return d"),
        "edge_error_tests",
        hint="frame of the measurement",
    ),
    Wrong(
        "edge error: x_i seen from x_j",
        "edge_error",
        _edge("return seen_from(z, seen_from(x_j, x_i))"),
        "edge_error_tests",
        hint="not x_i seen from x_j",
    ),
    Wrong(
        "edge error: the measurement seen from the prediction",
        "edge_error",
        _edge("return seen_from(seen_from(x_i, x_j), z)"),
        "edge_error_tests",
        hint="not z seen from the prediction",
    ),
    # ----------------------------------------------------------------- edge_chi2
    Wrong(
        "chi2: the Mahalanobis distance (square root) returned",
        "edge_chi2",
        _chi2(chi2='np.sqrt(np.einsum("...i,...ij,...j->...", e, omega, e))'),
        "edge_chi2_tests",
        hint="do not take its square root",
    ),
    Wrong(
        "chi2: the information matrix inverted (taken for a covariance)",
        "edge_chi2",
        _chi2(chi2='np.einsum("...i,...ij,...j->...", e, np.linalg.inv(omega), e)'),
        "edge_chi2_tests",
        hint="do not invert it",
    ),
    Wrong(
        "chi2: only the diagonal of the information matrix",
        "edge_chi2",
        _chi2(chi2="np.sum(e**2 * np.diagonal(omega, axis1=-2, axis2=-1), axis=-1)"),
        "edge_chi2_tests",
        hint="off-diagonal entries",
    ),
    Wrong(
        "chi2: information not checked for symmetry",
        "edge_chi2",
        _chi2(
            checks="""if np.any(np.linalg.eigvalsh(omega)[..., 0] <= 0):
        raise ValueError("information must be positive definite")"""
        ),
        "edge_chi2_hidden_tests",
    ),
    # ----------------------------------------------------------------- fit_odometry_alpha
    Wrong(
        "alpha fit: variances from the measured motion, not the reference",
        "fit_odometry_alpha",
        _fit(features="np.abs(d)"),
        "fit_odometry_alpha_tests",
        hint="not from the measured",
    ),
    Wrong(
        "alpha fit: the lecture form |delta| (linear) as the variance",
        "fit_odometry_alpha",
        _fit(power="1"),
        "fit_odometry_alpha_tests",
    ),
    Wrong(
        "alpha fit: the method of moments (least squares of e**2), not maximum likelihood",
        "fit_odometry_alpha",
        _fit(moments="return start"),
        "fit_odometry_alpha_tests",
    ),
    Wrong(
        "alpha fit: the log-variance term left out of -ln L",
        "fit_odometry_alpha",
        _fit(nll="0.5 * np.sum(e2 / v)"),
        "fit_odometry_alpha_tests",
    ),
    Wrong(
        "alpha fit: angle residuals not wrapped",
        "fit_odometry_alpha",
        _fit(wrap="pass"),
        "fit_odometry_alpha_hidden_tests",
    ),
    Wrong(
        "alpha fit: a reference motion without translation accepted",
        "fit_odometry_alpha",
        _fit().replace("np.any(r[:, 1] <= 0)", "np.any(r[:, 1] < 0)"),
        "fit_odometry_alpha_tests",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: Correct solutions written another way (math on lists of poses via np.vectorize-free
#: loops, a rotation matrix, Nelder-Mead with tight tolerances from another start): they
#: must get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "relative_pose": """
def relative_pose(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 0 or b.ndim == 0 or a.shape[-1] != 3 or b.shape[-1] != 3:
        raise ValueError("a and b must have shape (..., 3)")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("a and b must be finite")
    shape = np.broadcast_shapes(a.shape, b.shape)
    a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
    rot_t = np.stack([np.stack([np.cos(a[..., 2]), np.sin(a[..., 2])], -1),
                      np.stack([-np.sin(a[..., 2]), np.cos(a[..., 2])], -1)], -2)
    xy = np.einsum("...ij,...j->...i", rot_t, b[..., :2] - a[..., :2])
    dtheta = np.arctan2(np.sin(b[..., 2] - a[..., 2]), np.cos(b[..., 2] - a[..., 2]))
    dtheta = np.where(dtheta >= np.pi, dtheta - 2 * np.pi, dtheta)
    return np.concatenate([xy, dtheta[..., None]], axis=-1)
""",
    "edge_error": """
def edge_error(x_i, x_j, z):
    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3 or not np.isfinite(p).all():
            raise ValueError(f"{name} must be finite, of shape (..., 3)")
    np.broadcast_shapes(x_i.shape, x_j.shape, z.shape)
    # the prediction in the world frame, then rotated into the frame of z composed on x_i
    t = x_i[..., 2] + z[..., 2]
    zx = x_i[..., 0] + np.cos(x_i[..., 2]) * z[..., 0] - np.sin(x_i[..., 2]) * z[..., 1]
    zy = x_i[..., 1] + np.sin(x_i[..., 2]) * z[..., 0] + np.cos(x_i[..., 2]) * z[..., 1]
    dx, dy = x_j[..., 0] - zx, x_j[..., 1] - zy
    angle = x_j[..., 2] - t
    angle = (angle + np.pi) % (2 * np.pi) - np.pi
    return np.stack([np.cos(t) * dx + np.sin(t) * dy, -np.sin(t) * dx + np.cos(t) * dy,
                     angle], axis=-1)
""",
    "edge_chi2": """
def edge_chi2(x_i, x_j, z, information):
    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3 or not np.isfinite(p).all():
            raise ValueError(f"{name} must be finite, of shape (..., 3)")
    omega = np.asarray(information, dtype=float)
    if omega.ndim < 2 or omega.shape[-2:] != (3, 3) or not np.isfinite(omega).all():
        raise ValueError("information must be finite, of shape (..., 3, 3)")
    if not np.allclose(omega, np.swapaxes(omega, -1, -2), rtol=0, atol=1e-9 * np.abs(omega).max()):
        raise ValueError("information must be symmetric")
    try:
        np.linalg.cholesky(omega)
    except np.linalg.LinAlgError:
        raise ValueError("information must be positive definite") from None
    c, s = np.cos(x_i[..., 2]), np.sin(x_i[..., 2])
    dx, dy = x_j[..., 0] - x_i[..., 0], x_j[..., 1] - x_i[..., 1]
    px, py, pt = c * dx + s * dy, -s * dx + c * dy, x_j[..., 2] - x_i[..., 2]
    c, s = np.cos(z[..., 2]), np.sin(z[..., 2])
    dx, dy = px - z[..., 0], py - z[..., 1]
    e = np.stack([c * dx + s * dy, -s * dx + c * dy,
                  (pt - z[..., 2] + np.pi) % (2 * np.pi) - np.pi], axis=-1)
    chi2 = np.sum(e * np.sum(omega * e[..., None, :], axis=-1), axis=-1)
    return float(chi2) if np.ndim(chi2) == 0 else chi2
""",
    "fit_odometry_alpha": """
def fit_odometry_alpha(delta, delta_ref):
    d, r = np.asarray(delta, dtype=float), np.asarray(delta_ref, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape != r.shape or len(d) < 4:
        raise ValueError("delta and delta_ref must have the same shape (n, 3), n >= 4")
    if not (np.isfinite(d).all() and np.isfinite(r).all()):
        raise ValueError("delta and delta_ref must be finite")
    if (d[:, 1] < 0).any() or (r[:, 1] <= 0).any():
        raise ValueError("translations must be >= 0 (delta) and > 0 (delta_ref)")
    e = d - r
    e[:, 0] = np.arctan2(np.sin(e[:, 0]), np.cos(e[:, 0]))
    e[:, 2] = np.arctan2(np.sin(e[:, 2]), np.cos(e[:, 2]))
    r1, t, r2 = (r**2).T

    def variances(alpha):
        a1, a2, a3, a4 = alpha
        return np.column_stack([a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t])

    def nll(u):
        v = variances(np.exp(u))
        return 0.5 * np.sum(e**2 / v + np.log(2 * np.pi * v))

    u = np.log(np.full(4, 1e-2))
    for _ in range(3):     # restarts: Nelder-Mead stalls in 4 dimensions
        fit = optimize.minimize(nll, u, method="Nelder-Mead",
                                options={"xatol": 1e-11, "fatol": 1e-12, "maxiter": 40000,
                                         "maxfev": 40000})
        u = fit.x
    return np.exp(np.clip(u, np.log(1e-12), np.log(1e3)))
""",
}

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"alternatives": ALTERNATIVES}
