"""Wrong implementations of assignment 08_killian (merged into
``wrong_implementations.BANK`` by its ``_load_assignment_banks``).

Each entry is a whole solution cell with one typical mistake, as a student would write
it with numpy, math and scipy.optimize, and the grade_id of the test cell that must
catch it; ``HINTS`` gives a piece of the hint that cell must print.
"""

from __future__ import annotations

from wrong_implementations import Wrong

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


WRONG: list[Wrong] = [
    # ----------------------------------------------------------------- relative_pose
    Wrong(
        "relative pose: difference not rotated into the frame of a",
        "relative_pose",
        _relative(result="np.stack([dx, dy, dtheta], axis=-1)"),
        "relative_pose_tests",
    ),
    Wrong(
        "relative pose: rotated by +theta_a instead of -theta_a",
        "relative_pose",
        _relative(result="np.stack([c * dx - s * dy, s * dx + c * dy, dtheta], axis=-1)"),
        "relative_pose_tests",
    ),
    Wrong(
        "relative pose: angle difference not wrapped",
        "relative_pose",
        _relative(wrap="dtheta"),
        "relative_pose_tests",
    ),
    Wrong(
        "relative pose returned as a list",
        "relative_pose",
        _relative(result="np.stack([c * dx + s * dy, -s * dx + c * dy, dtheta], axis=-1).tolist()"),
        "relative_pose_tests",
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
    ),
    Wrong(
        "edge error: x_i seen from x_j",
        "edge_error",
        _edge("return seen_from(z, seen_from(x_j, x_i))"),
        "edge_error_tests",
    ),
    Wrong(
        "edge error: the measurement seen from the prediction",
        "edge_error",
        _edge("return seen_from(seen_from(x_i, x_j), z)"),
        "edge_error_tests",
    ),
    # ----------------------------------------------------------------- edge_chi2
    Wrong(
        "chi2: the Mahalanobis distance (square root) returned",
        "edge_chi2",
        _chi2(chi2='np.sqrt(np.einsum("...i,...ij,...j->...", e, omega, e))'),
        "edge_chi2_tests",
    ),
    Wrong(
        "chi2: the information matrix inverted (taken for a covariance)",
        "edge_chi2",
        _chi2(chi2='np.einsum("...i,...ij,...j->...", e, np.linalg.inv(omega), e)'),
        "edge_chi2_tests",
    ),
    Wrong(
        "chi2: only the diagonal of the information matrix",
        "edge_chi2",
        _chi2(chi2="np.sum(e**2 * np.diagonal(omega, axis1=-2, axis2=-1), axis=-1)"),
        "edge_chi2_tests",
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

HINTS: dict[str, str] = {
    "relative pose: difference not rotated into the frame of a": "rotation by -theta_a",
    "relative pose: rotated by +theta_a instead of -theta_a": "not by +theta_a",
    "relative pose: angle difference not wrapped": "wrap the angle difference",
    "relative pose returned as a list": "not a list",
    "edge error as the plain difference of the relative poses": "frame of the measurement",
    "edge error: x_i seen from x_j": "not x_i seen from x_j",
    "edge error: the measurement seen from the prediction": "not z seen from the prediction",
    "chi2: the Mahalanobis distance (square root) returned": "do not take its square root",
    "chi2: the information matrix inverted (taken for a covariance)": "do not invert it",
    "chi2: only the diagonal of the information matrix": "off-diagonal entries",
    "alpha fit: variances from the measured motion, not the reference": "not from the measured",
}
