"""Wrong implementations of assignment 07_mle (see wrong_implementations.py).

Each entry is a whole solution cell with one typical mistake and the grade_id of the test
cell that must catch it; ``HINTS`` gives a piece of the hint that cell must print.
"""

from __future__ import annotations

from wrong_implementations import Wrong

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

WRONG: list[Wrong] = [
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
    ),
    Wrong(
        "fusion accepts a sensor whose readings are all equal",
        "fuse_two_sensors",
        _fuse(check="var = max(var, 1e-300)"),
        "fuse_two_sensors_hidden_tests",
    ),
]

HINTS: dict[str, str] = {
    "fusion with the sample variances (ddof=1)": "not by n - 1",
    "fused variance without the number of readings": "every reading adds information",
    "log-variance term left out of the negative log-likelihood": "ln(sigma_i**2)",
    "negative log-likelihood averaged over the readings instead of summed": "do not average",
    "var taken for a standard deviation (squared again)": "do not square it",
    "fusion weights 1/sigma instead of 1/sigma**2": "not by 1/sigma_i",
    "a single variance not counted once per reading (var instead of var / n)": "sigma**2 / n",
    "variance of the fused estimate is the sum of the variances": "inverse variances add up",
    "minimiser returned as a 1-element array for a scalar x0": "the shape of x0",
    "squared distances compared with squared ranges": "not a difference of squares",
    "covariance not inverted (the information matrix J^T W J returned)": "invert J^T W J",
    "covariance without the weights: (J^T J)^-1": "not (J^T J)^-1",
    "residuals divided by the variance instead of the standard deviation": "not by the variance",
}
