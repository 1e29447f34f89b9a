"""The bank of assignment 07_mle (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy, math and
scipy.optimize;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "07_mle"

#: The checks every variant of the 1-D functions keeps (only the mistake differs).
_READINGS = """
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.asarray(var, dtype=float)
    if z.ndim != 1 or z.size == 0 or v.ndim > 1 or (v.ndim == 1 and v.shape != z.shape):
        raise ValueError("z must have shape (n,) and var be a scalar or of shape (n,)")
    if not np.all(np.isfinite(z)) or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError("z must be finite and var > 0")
"""

_NUMERIC_HEAD = """
    if not callable(neg_log_likelihood):
        raise ValueError("neg_log_likelihood must be callable")
    start = np.asarray(x0, dtype=float)
    if not np.all(np.isfinite(start)):
        raise ValueError("x0 must be finite")
    shape = start.shape
"""

_BEACONS = """
    b = np.asarray(beacons, dtype=float)
    r = np.asarray(ranges, dtype=float)
    v = np.asarray(var, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 2 or r.shape != (b.shape[0],):
        raise ValueError("beacons must have shape (n, 2), n >= 2, and ranges shape (n,)")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != r.shape) or np.any(v <= 0) or np.any(r < 0):
        raise ValueError("var must be > 0 and ranges >= 0")
    x = np.asarray(x0, dtype=float)
    if x.shape != (2,) or not np.all(np.isfinite(x)):
        raise ValueError("x0 must be a finite array of shape (2,)")
    w = np.broadcast_to(1.0 / v, r.shape)
"""

_JACOBIAN = """
    def jacobian(x):
        diff = x - b
        return diff / np.hypot(diff[:, 0], diff[:, 1])[:, None]

    def residuals(x):
        return np.hypot(x[0] - b[:, 0], x[1] - b[:, 1]) - r
"""

_SINGULAR_CHECK = """
    info = jacobian(x).T @ (w[:, None] * jacobian(x))
    lam = np.linalg.eigvalsh(info)
    if lam[0] <= 1e-10 * lam[-1]:
        raise ValueError("beacons must determine the position")
"""

WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "log-variance term left out of the negative log-likelihood",
        "neg_log_likelihood_gaussian",
        "def neg_log_likelihood_gaussian(theta, z, var):"
        + _READINGS
        + """
    th = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(th)):
        raise ValueError("theta must be finite")
    nll = 0.5 * np.sum((th[..., None] - z) ** 2 / v + np.log(2 * np.pi), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
        "neg_log_likelihood_gaussian_tests",
        hint="ln(sigma_i**2)",
    ),
    Wrong(
        "negative log-likelihood averaged over the readings instead of summed",
        "neg_log_likelihood_gaussian",
        "def neg_log_likelihood_gaussian(theta, z, var):"
        + _READINGS
        + """
    th = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(th)):
        raise ValueError("theta must be finite")
    nll = 0.5 * np.mean((th[..., None] - z) ** 2 / v + np.log(2 * np.pi * v), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
        "neg_log_likelihood_gaussian_tests",
        hint="do not average",
    ),
    Wrong(
        "var taken for a standard deviation (squared again)",
        "neg_log_likelihood_gaussian",
        "def neg_log_likelihood_gaussian(theta, z, var):"
        + _READINGS
        + """
    th = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(th)):
        raise ValueError("theta must be finite")
    s2 = v**2
    nll = 0.5 * np.sum((th[..., None] - z) ** 2 / s2 + np.log(2 * np.pi * s2), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
        "neg_log_likelihood_gaussian_tests",
        hint="do not square it",
    ),
    Wrong(
        "fusion weights 1/sigma instead of 1/sigma**2",
        "mle_gaussian",
        "def mle_gaussian(z, var):"
        + _READINGS
        + """
    w = np.broadcast_to(1.0 / np.sqrt(v), z.shape)
    var_hat = 1.0 / np.sum(np.broadcast_to(1.0 / v, z.shape))
    return float(np.sum(w * z) / np.sum(w)), float(var_hat)
""",
        "mle_gaussian_tests",
        hint="not by 1/sigma_i",
    ),
    Wrong(
        "a single variance not counted once per reading (var instead of var / n)",
        "mle_gaussian",
        "def mle_gaussian(z, var):"
        + _READINGS
        + """
    info = 1.0 / v  # not broadcast to the readings: a scalar var counts once
    var_hat = 1.0 / np.sum(info)
    x_hat = np.sum(info * z) / np.sum(info * np.ones_like(z))
    return float(x_hat), float(var_hat)
""",
        "mle_gaussian_tests",
        hint="sigma**2 / n",
    ),
    Wrong(
        "variance of the fused estimate is the sum of the variances",
        "mle_gaussian",
        "def mle_gaussian(z, var):"
        + _READINGS
        + """
    info = np.broadcast_to(1.0 / v, z.shape)
    x_hat = np.sum(info * z) / np.sum(info)
    return float(x_hat), float(np.sum(np.broadcast_to(v, z.shape)))
""",
        "mle_gaussian_tests",
        hint="inverse variances add up",
    ),
    Wrong(
        "minimiser returned as a 1-element array for a scalar x0",
        "mle_numeric",
        "def mle_numeric(neg_log_likelihood, x0, args=(), **kwargs):"
        + _NUMERIC_HEAD
        + """
    def objective(x):
        return float(np.asarray(neg_log_likelihood(x.reshape(shape), *args)).reshape(()))

    if not np.isfinite(objective(start.ravel())):
        raise ValueError("neg_log_likelihood must be finite at x0")
    res = optimize.minimize(objective, start.ravel(), **kwargs)
    if not res.success:
        raise RuntimeError(res.message)
    return res.x
""",
        "mle_numeric_tests",
        hint="the shape of x0",
    ),
    Wrong(
        "extra arguments args not passed to the negative log-likelihood",
        "mle_numeric",
        "def mle_numeric(neg_log_likelihood, x0, args=(), **kwargs):"
        + _NUMERIC_HEAD
        + """
    def objective(x):
        return float(np.asarray(neg_log_likelihood(x.reshape(shape))).reshape(()))

    res = optimize.minimize(objective, start.ravel(), **kwargs)
    if not res.success:
        raise RuntimeError(res.message)
    theta = res.x.reshape(shape)
    return float(theta) if theta.ndim == 0 else theta
""",
        "mle_numeric_tests",
    ),
    Wrong(
        "failure of the optimiser not reported (no RuntimeError)",
        "mle_numeric",
        "def mle_numeric(neg_log_likelihood, x0, args=(), **kwargs):"
        + _NUMERIC_HEAD
        + """
    def objective(x):
        value = np.asarray(neg_log_likelihood(x.reshape(shape), *args), dtype=float)
        if value.size != 1:
            raise ValueError("neg_log_likelihood must return one number")
        return float(value.reshape(()))

    if not np.isfinite(objective(start.ravel())):
        raise ValueError("neg_log_likelihood must be finite at x0")
    theta = optimize.minimize(objective, start.ravel(), **kwargs).x.reshape(shape)
    return float(theta) if theta.ndim == 0 else theta
""",
        "mle_numeric_hidden_tests",
    ),
    Wrong(
        "squared distances compared with squared ranges",
        "neg_log_likelihood_ranges",
        """
def neg_log_likelihood_ranges(position, beacons, ranges, var):
    b = np.asarray(beacons, dtype=float)
    r = np.asarray(ranges, dtype=float)
    x = np.asarray(position, dtype=float)
    v = np.asarray(var, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or r.shape != (len(b),) or x.shape[-1:] != (2,):
        raise ValueError("shapes of position, beacons and ranges do not match")
    if np.any(r < 0) or np.any(v <= 0) or (v.ndim == 1 and v.shape != r.shape):
        raise ValueError("ranges must be >= 0 and var > 0")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(b)) and np.all(np.isfinite(r))):
        raise ValueError("inputs must be finite")
    e = np.sum((x[..., None, :] - b) ** 2, axis=-1) - r**2
    nll = 0.5 * np.sum(e**2 / v + np.log(2 * np.pi * v), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
        "neg_log_likelihood_ranges_tests",
        hint="not a difference of squares",
    ),
    Wrong(
        "covariance not inverted (the information matrix J^T W J returned)",
        "mle_pose_from_ranges",
        "def mle_pose_from_ranges(beacons, ranges, var, x0):"
        + _BEACONS
        + _JACOBIAN
        + """
    for _ in range(100):
        jac = jacobian(x)
        step = np.linalg.solve(jac.T @ (w[:, None] * jac), jac.T @ (w * residuals(x)))
        x = x - step
        if np.linalg.norm(step) < 1e-12:
            break
"""
        + _SINGULAR_CHECK
        + """
    return x, info
""",
        "mle_pose_from_ranges_tests",
        hint="invert J^T W J",
    ),
    Wrong(
        "covariance without the weights: (J^T J)^-1",
        "mle_pose_from_ranges",
        "def mle_pose_from_ranges(beacons, ranges, var, x0):"
        + _BEACONS
        + _JACOBIAN
        + """
    fit = optimize.least_squares(lambda p: residuals(p) * np.sqrt(w), x,
                                 jac=lambda p: jacobian(p) * np.sqrt(w)[:, None],
                                 xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x = fit.x
"""
        + _SINGULAR_CHECK
        + """
    jac = jacobian(x)
    return x, np.linalg.inv(jac.T @ jac)
""",
        "mle_pose_from_ranges_tests",
        hint="not (J^T J)^-1",
    ),
    Wrong(
        "residuals divided by the variance instead of the standard deviation",
        "mle_pose_from_ranges",
        "def mle_pose_from_ranges(beacons, ranges, var, x0):"
        + _BEACONS
        + _JACOBIAN
        + """
    fit = optimize.least_squares(lambda p: residuals(p) * w, x,
                                 jac=lambda p: jacobian(p) * w[:, None],
                                 xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x = fit.x
"""
        + _SINGULAR_CHECK
        + """
    return x, np.linalg.inv(info)
""",
        "mle_pose_from_ranges_tests",
        hint="not by the variance",
    ),
    Wrong(
        "beacons that do not determine the position not detected",
        "mle_pose_from_ranges",
        "def mle_pose_from_ranges(beacons, ranges, var, x0):"
        + _BEACONS
        + _JACOBIAN
        + """
    fit = optimize.least_squares(lambda p: residuals(p) * np.sqrt(w), x,
                                 jac=lambda p: jacobian(p) * np.sqrt(w)[:, None],
                                 xtol=1e-14, ftol=1e-14, gtol=1e-14)
    jac = jacobian(fit.x)
    return fit.x, np.linalg.pinv(jac.T @ (w[:, None] * jac))
""",
        "mle_pose_from_ranges_hidden_tests",
    ),
]

_FUSE = """
def fuse_two_sensors(z_a, z_b):
    terms = []
    for name, z in (("z_a", z_a), ("z_b", z_b)):
        z = np.asarray(z, dtype=float)
        if z.ndim != 1 or z.size < 2 or not np.all(np.isfinite(z)):
            raise ValueError(f"{name} must be finite, of shape (n,), n >= 2")
        var = float(np.var(z, ddof=DDOF))
        CHECK
        terms.append((float(np.sum(z)) * WEIGHT, z.size * WEIGHT, var))
    info = INFO
    x_hat = (terms[0][0] + terms[1][0]) / (terms[0][1] + terms[1][1])
    return x_hat, 1.0 / info, terms[0][2], terms[1][2]
"""


def _fuse(
    ddof: str = "0",
    weight: str = "(1 / var)",
    info: str = "terms[0][1] + terms[1][1]",
    check: str = """if var <= 0:
            raise ValueError(f"{name} must not be all equal")""",
) -> str:
    return (
        _FUSE.replace("DDOF", ddof)
        .replace("WEIGHT", weight)
        .replace("INFO", info)
        .replace("CHECK", check)
    )


WRONG += [
    Wrong(
        "fusion with the sample variances (ddof=1)",
        "fuse_two_sensors",
        _fuse(ddof="1"),
        "fuse_two_sensors_tests",
        hint="not by n - 1",
    ),
    Wrong(
        "fusion weights 1/sigma_k instead of 1/sigma_k**2",
        "fuse_two_sensors",
        _fuse(weight="(1 / np.sqrt(var))"),
        "fuse_two_sensors_tests",
    ),
    Wrong(
        "fused variance without the number of readings",
        "fuse_two_sensors",
        _fuse(info="1 / terms[0][2] + 1 / terms[1][2]"),
        "fuse_two_sensors_tests",
        hint="every reading adds information",
    ),
    Wrong(
        "fusion accepts a sensor whose readings are all equal",
        "fuse_two_sensors",
        _fuse(check="var = max(var, 1e-300)"),
        "fuse_two_sensors_hidden_tests",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: Correct solutions written another way (np.average, a loop over the readings,
#: minimize's own args, least_squares with its default method and tolerances): they must
#: get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "neg_log_likelihood_gaussian": """
def neg_log_likelihood_gaussian(theta, z, var):
    th = np.asarray(theta, dtype=float)
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.asarray(var, dtype=float)
    if z.ndim != 1 or z.size == 0 or v.ndim > 1 or (v.ndim == 1 and v.shape != z.shape):
        raise ValueError("z must have shape (n,), var be a scalar or of shape (n,)")
    if not (np.isfinite(th).all() and np.isfinite(z).all() and np.isfinite(v).all()):
        raise ValueError("inputs must be finite")
    if (v <= 0).any():
        raise ValueError("var must be > 0")
    total = np.zeros(th.shape)
    for zi, vi in zip(z, np.broadcast_to(v, z.shape)):
        total = total + 0.5 * ((th - zi) ** 2 / vi + math.log(2 * math.pi * vi))
    return float(total) if total.ndim == 0 else total
""",
    "mle_gaussian": """
def mle_gaussian(z, var):
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.asarray(var, dtype=float)
    if z.ndim != 1 or z.size == 0 or v.ndim > 1 or (v.ndim == 1 and v.shape != z.shape):
        raise ValueError("z must have shape (n,), var be a scalar or of shape (n,)")
    if not (np.isfinite(z).all() and np.isfinite(v).all()) or (v <= 0).any():
        raise ValueError("z must be finite and var finite and > 0")
    weights = np.broadcast_to(1 / v, z.shape)
    return float(np.average(z, weights=weights)), float(1 / weights.sum())
""",
    "mle_numeric": """
def mle_numeric(neg_log_likelihood, x0, args=(), **kwargs):
    if not callable(neg_log_likelihood):
        raise ValueError("neg_log_likelihood must be callable")
    x0 = np.asarray(x0, dtype=float)
    if not np.isfinite(x0).all():
        raise ValueError("x0 must be finite")
    def f(x, *a):
        return np.asarray(neg_log_likelihood(x.reshape(x0.shape), *a)).item()
    f0 = np.asarray(neg_log_likelihood(x0, *args), dtype=float)
    if f0.size != 1 or not np.isfinite(f0).all():
        raise ValueError("neg_log_likelihood must be one finite number at x0")
    res = optimize.minimize(f, x0.ravel(), args=tuple(args), **kwargs)
    if not res.success:
        raise RuntimeError(res.message)
    return res.x.reshape(x0.shape)[()] if x0.ndim == 0 else res.x.reshape(x0.shape)
""",
    "neg_log_likelihood_ranges": """
def neg_log_likelihood_ranges(position, beacons, ranges, var):
    x, b, r, v = (np.asarray(a, dtype=float) for a in (position, beacons, ranges, var))
    if b.ndim != 2 or b.shape[1] != 2 or len(b) == 0 or r.shape != (len(b),):
        raise ValueError("beacons must have shape (n, 2) and ranges shape (n,)")
    if x.ndim == 0 or x.shape[-1] != 2:
        raise ValueError("position must have shape (..., 2)")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != r.shape):
        raise ValueError("var must be a scalar or of shape (n,)")
    if not all(np.isfinite(a).all() for a in (x, b, r, v)):
        raise ValueError("inputs must be finite")
    if (r < 0).any() or (v <= 0).any():
        raise ValueError("ranges must be >= 0 and var > 0")
    e = np.linalg.norm(x[..., np.newaxis, :] - b, axis=-1) - r
    nll = np.sum(e**2 / (2 * v) + 0.5 * np.log(2 * np.pi * v), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
    "mle_pose_from_ranges": """
def mle_pose_from_ranges(beacons, ranges, var, x0):
    b, r, v, x0 = (np.asarray(a, dtype=float) for a in (beacons, ranges, var, x0))
    if b.ndim != 2 or b.shape[1] != 2 or len(b) < 2 or r.shape != (len(b),):
        raise ValueError("beacons must have shape (n, 2), n >= 2, ranges shape (n,)")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != r.shape) or x0.shape != (2,):
        raise ValueError("var must be a scalar or of shape (n,), x0 of shape (2,)")
    if not all(np.isfinite(a).all() for a in (b, r, v, x0)):
        raise ValueError("inputs must be finite")
    if (r < 0).any() or (v <= 0).any():
        raise ValueError("ranges must be >= 0 and var > 0")
    sigma = np.sqrt(np.broadcast_to(v, r.shape))
    fit = optimize.least_squares(lambda x: (np.linalg.norm(x - b, axis=1) - r) / sigma, x0)
    diff = fit.x - b
    jac = diff / np.linalg.norm(diff, axis=1)[:, None]
    info = jac.T @ np.diag(1 / sigma**2) @ jac
    lam = np.linalg.eigvalsh(info)
    if lam[0] <= 1e-10 * lam[-1]:
        raise ValueError("the beacons do not determine the position")
    return fit.x, np.linalg.inv(info)
""",
    "fuse_two_sensors": """
def fuse_two_sensors(z_a, z_b):
    a, b = np.asarray(z_a, dtype=float), np.asarray(z_b, dtype=float)
    for name, z in (("z_a", a), ("z_b", b)):
        if z.ndim != 1 or len(z) < 2 or not np.isfinite(z).all():
            raise ValueError(f"{name} must be finite, of shape (n,), n >= 2")
        if np.ptp(z) == 0:
            raise ValueError(f"{name} must not be all equal")
    var_a = float(np.mean((a - a.mean()) ** 2))
    var_b = float(np.mean((b - b.mean()) ** 2))
    weights = np.concatenate([np.full(len(a), 1 / var_a), np.full(len(b), 1 / var_b)])
    x_hat = float(np.average(np.concatenate([a, b]), weights=weights))
    return x_hat, float(1 / weights.sum()), var_a, var_b
""",
}

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"alternatives": ALTERNATIVES}
