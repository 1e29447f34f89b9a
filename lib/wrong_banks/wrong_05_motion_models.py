"""The bank of assignment 05_motion_models (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "05_motion_models"

#: The correct odometry sampler with one line replaced (see ``_sampler``).
_SAMPLER = """
def sample_motion_model_odometry(u, x_prev, alpha, size=None, rng=None, dist="normal"):
    def wrap(a):
        return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))

    alpha = np.asarray(alpha, dtype=float)
    if alpha.shape != (4,) or np.any(alpha < 0) or dist not in ("normal", "triangular"):
        raise ValueError("alpha must be 4 values >= 0, dist 'normal' or 'triangular'")
    u0, u1 = (np.asarray(p, dtype=float) for p in u)
    x_prev = np.asarray(x_prev, dtype=float)
    if x_prev.shape[-1] != 3:
        raise ValueError("x_prev must have shape (..., 3)")
    if rng is None:
        rng = np.random.default_rng()
    dx, dy = u1[..., 0] - u0[..., 0], u1[..., 1] - u0[..., 1]
    trans = np.hypot(dx, dy)
    rot1 = np.where(trans < 1e-9, 0.0, wrap(np.arctan2(dy, dx) - u0[..., 2]))
    rot2 = wrap(u1[..., 2] - u0[..., 2] - rot1)
    shape = x_prev.shape[:-1] if size is None else np.atleast_1d(size)

    def sample(var):
        if dist == "normal":
            return NORMAL
        b = np.sqrt(var)
        return TRIANGULAR

    a1, a2, a3, a4 = alpha
    rot1_hat = rot1 - sample(a1 * rot1**2 + a2 * trans**2)
    trans_hat = trans - sample(a3 * trans**2 + a4 * (rot1**2 + rot2**2))
    rot2_hat = rot2 - sample(a1 * rot2**2 + a2 * trans**2)
    x = x_prev[..., 0] + trans_hat * np.cos(x_prev[..., 2] + rot1_hat)
    y = x_prev[..., 1] + trans_hat * np.sin(x_prev[..., 2] + rot1_hat)
    theta = wrap(HEADING)
    return np.stack(np.broadcast_arrays(x, y, theta), axis=-1)
"""


def _sampler(
    normal: str = "rng.normal(0.0, np.sqrt(var), size=shape)",
    triangular: str = "np.sqrt(6) / 2 * (rng.uniform(-b, b, shape) + rng.uniform(-b, b, shape))",
    heading: str = "x_prev[..., 2] + rot1_hat + rot2_hat",
) -> str:
    return (
        _SAMPLER.replace("NORMAL", normal)
        .replace("TRIANGULAR", triangular)
        .replace("HEADING", heading)
    )


#: The correct velocity model with one part replaced (see ``_velocity``).
_VELOCITY = """
def motion_model_velocity(x_t, u, x_prev, dt, alpha, dist="normal"):
    def wrap(a):
        return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))

    def prob(a, var):
        if dist == "normal":
            return np.exp(-(a**2) / (2 * var)) / np.sqrt(2 * np.pi * var)
        return np.maximum(0.0, 1 / np.sqrt(6 * var) - np.abs(a) / (6 * var))

    alpha = np.asarray(alpha, dtype=float)
    dt = np.asarray(dt, dtype=float)
    if alpha.shape != (6,) or np.any(alpha < 0) or np.any(dt <= 0):
        raise ValueError("alpha must be 6 values >= 0 and dt > 0")
    if dist not in ("normal", "triangular"):
        raise ValueError("dist must be 'normal' or 'triangular'")
    x_t, x_prev = np.asarray(x_t, dtype=float), np.asarray(x_prev, dtype=float)
    if x_t.shape[-1] != 3 or x_prev.shape[-1] != 3:
        raise ValueError("poses must have shape (..., 3)")
    v, omega = (np.asarray(c, dtype=float) for c in u)
    x, y, theta = x_prev[..., 0], x_prev[..., 1], x_prev[..., 2]
    x1, y1, theta1 = x_t[..., 0], x_t[..., 1], x_t[..., 2]
    num = (x - x1) * np.cos(theta) + (y - y1) * np.sin(theta)
    den = (y - y1) * np.cos(theta) - (x - x1) * np.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = 0.5 * num / den
        xc = (x + x1) / 2 + mu * (y - y1)
        yc = (y + y1) / 2 + mu * (x1 - x)
        dtheta = wrap(np.arctan2(y1 - yc, x1 - xc) - np.arctan2(y - yc, x - xc))
        radius = RADIUS
        omega_hat = np.where(den == 0, 0.0, dtheta / dt)
        v_line = ((x1 - x) * np.cos(theta) + (y1 - y) * np.sin(theta)) / dt
        v_hat = np.where(den == 0, v_line, omega_hat * radius)
    gamma_hat = GAMMA
    a1, a2, a3, a4, a5, a6 = alpha
    p = (prob(v - v_hat, a1 * v**2 + a2 * omega**2)
         * prob(omega - omega_hat, a3 * v**2 + a4 * omega**2)
         * prob(gamma_hat, a5 * v**2 + a6 * omega**2))
    return float(p) if np.ndim(p) == 0 else p
"""


def _velocity(
    radius: str = "(yc - y) * np.cos(theta) - (xc - x) * np.sin(theta)",
    gamma: str = "wrap(theta1 - theta) / dt - omega_hat",
) -> str:
    return _VELOCITY.replace("RADIUS", radius).replace("GAMMA", gamma)


#: The correct odometry density with the variances and the errors as parameters.
_DENSITY = """
def motion_model_odometry(x_t, u, x_prev, alpha, dist="normal"):
    def wrap(a):
        return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))

    def decompose(p0, p1):
        dx, dy = p1[..., 0] - p0[..., 0], p1[..., 1] - p0[..., 1]
        trans = np.hypot(dx, dy)
        rot1 = np.where(trans < 1e-9, 0.0, wrap(np.arctan2(dy, dx) - p0[..., 2]))
        return rot1, trans, wrap(p1[..., 2] - p0[..., 2] - rot1)

    def prob(a, var):
        if dist == "normal":
            return np.exp(-(a**2) / (2 * var)) / np.sqrt(2 * np.pi * var)
        return np.maximum(0.0, 1 / np.sqrt(6 * var) - np.abs(a) / (6 * var))

    alpha = np.asarray(alpha, dtype=float)
    if alpha.shape != (4,) or np.any(alpha < 0) or dist not in ("normal", "triangular"):
        raise ValueError("alpha must be 4 values >= 0, dist 'normal' or 'triangular'")
    u0, u1 = (np.asarray(p, dtype=float) for p in u)
    x_t, x_prev = np.asarray(x_t, dtype=float), np.asarray(x_prev, dtype=float)
    for p in (x_t, u0, u1, x_prev):
        if p.shape[-1] != 3:
            raise ValueError("poses must have shape (..., 3)")
    a1, a2, a3, a4 = alpha
    rot1, trans, rot2 = decompose(u0, u1)
    r1, t, r2 = decompose(x_prev, x_t)
    VARIANCES
    p1 = prob(ERROR1, var1)
    p2 = prob(trans - t, var2)
    p3 = prob(ERROR3, var3)
    return float(p1 * p2 * p3) if np.ndim(p1 * p2 * p3) == 0 else p1 * p2 * p3
"""

_TABLE = """var1 = a1 * r1**2 + a2 * t**2
    var2 = a3 * t**2 + a4 * (r1**2 + r2**2)
    var3 = a1 * r2**2 + a2 * t**2"""


def _density(
    variances: str = _TABLE,
    error1: str = "wrap(rot1 - r1)",
    error3: str = "wrap(rot2 - r2)",
) -> str:
    return (
        _DENSITY.replace("VARIANCES", variances).replace("ERROR1", error1).replace("ERROR3", error3)
    )


_RELATIVE = """
def relative_motion(p0, p1):
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    if p0.shape[-1] != 3 or p1.shape[-1] != 3:
        raise ValueError("poses must have shape (..., 3)")
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
        raise ValueError("poses must be finite")
    dx, dy = p1[..., 0] - p0[..., 0], p1[..., 1] - p0[..., 1]
    trans = np.hypot(dx, dy)
    rot1 = DIRECTION - p0[..., 2]
    rot1 = WRAP1
    ZERO
    rot2 = p1[..., 2] - p0[..., 2] - rot1
    rot2 = WRAP2
    if trans.ndim == 0:
        return float(rot1), float(trans), float(rot2)
    return rot1, trans, rot2
"""


def _relative(
    direction: str = "np.arctan2(dy, dx)",
    wrap: bool = True,
    zero: str = "rot1 = np.where(trans < 1e-9, 0.0, rot1)",
) -> str:
    w1 = "rot1 - 2 * np.pi * np.floor((rot1 + np.pi) / (2 * np.pi))" if wrap else "rot1"
    w2 = "rot2 - 2 * np.pi * np.floor((rot2 + np.pi) / (2 * np.pi))" if wrap else "rot2"
    return (
        _RELATIVE.replace("DIRECTION", direction)
        .replace("WRAP1", w1)
        .replace("WRAP2", w2)
        .replace("ZERO", zero)
    )


WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "atan for atan2 in relative_motion",
        "relative_motion",
        _relative(direction="np.arctan(dy / dx)"),
        "relative_motion_tests",
        hint="use atan2(dy, dx)",
    ),
    Wrong(
        "rot1 and rot2 not wrapped",
        "relative_motion",
        _relative(wrap=False),
        "relative_motion_tests",
        hint="wrap rot1 and rot2",
    ),
    Wrong(
        "rot1 not set to 0 when trans < 1e-9",
        "relative_motion",
        _relative(zero="pass"),
        "relative_motion_hidden_tests",
        hint="set rot1 = 0",
    ),
    Wrong(
        "odometry density with the linear |delta| form read as a std",
        "motion_model_odometry",
        _density(
            variances="""var1 = (a1 * np.abs(r1) + a2 * t) ** 2
    var2 = (a3 * t + a4 * (np.abs(r1) + np.abs(r2))) ** 2
    var3 = (a1 * np.abs(r2) + a2 * t) ** 2"""
        ),
        "motion_model_odometry_tests",
        hint="read as a standard",
    ),
    Wrong(
        "odometry density with the variances of the measured delta",
        "motion_model_odometry",
        _density(
            variances="""var1 = a1 * rot1**2 + a2 * trans**2
    var2 = a3 * trans**2 + a4 * (rot1**2 + rot2**2)
    var3 = a1 * rot2**2 + a2 * trans**2"""
        ),
        "motion_model_odometry_tests",
        hint="come from the hypothesis",
    ),
    Wrong(
        "angle differences in the odometry density not wrapped",
        "motion_model_odometry",
        _density(error1="rot1 - r1", error3="rot2 - r2"),
        "motion_model_odometry_tests",
        hint="wrap the angle differences",
    ),
    Wrong(
        "theta' = theta + rot1_hat: the second rotation forgotten",
        "sample_motion_model_odometry",
        _sampler(heading="x_prev[..., 2] + rot1_hat"),
        "sample_motion_model_odometry_tests",
        hint="both rotations turn",
    ),
    Wrong(
        "the variance passed to numpy as its scale (a standard deviation)",
        "sample_motion_model_odometry",
        _sampler(normal="rng.normal(0.0, var, size=shape)"),
        "sample_motion_model_odometry_tests",
        hint="about var²",
    ),
    Wrong(
        "one noise draw shared by all particles",
        "sample_motion_model_odometry",
        _sampler().replace(
            "shape = x_prev.shape[:-1] if size is None else np.atleast_1d(size)",
            "shape = () if size is None else np.atleast_1d(size)",
        ),
        "sample_motion_model_odometry_hidden_tests",
    ),
    Wrong(
        "triangular noise without the factor sqrt(6)/2",
        "sample_motion_model_odometry",
        _sampler(triangular="rng.uniform(-b, b, shape) + rng.uniform(-b, b, shape)"),
        "sample_motion_model_odometry_hidden_tests",
    ),
    Wrong(
        "velocity model with the unsigned radius",
        "motion_model_velocity",
        _velocity(radius="np.hypot(x - xc, y - yc)"),
        "motion_model_velocity_tests",
        hint="signed radius",
    ),
    Wrong(
        "final rotation gamma_hat without wrapping theta' - theta",
        "motion_model_velocity",
        _velocity(gamma="(theta1 - theta) / dt - omega_hat"),
        "motion_model_velocity_tests",
        hint="wrap theta' - theta",
    ),
]

#: The correct moments fit with its parts as parameters (see ``_moments``).
_MOMENTS = """
def fit_alpha_moments(delta, delta_ref):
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
    f = FEATURES
    a = np.zeros((len(r), 3, 4))
    a[:, 0, 0], a[:, 0, 1], a[:, 1, 2], a[:, 1, 3] = f[:, 0], f[:, 1], f[:, 1], f[:, 0] + f[:, 2]
    a[:, 2, 0], a[:, 2, 1] = f[:, 2], f[:, 1]
    return np.linalg.lstsq(a.reshape(-1, 4), (TARGET).ravel(), rcond=None)[0]
"""


def _moments(
    wrap: str = "e[:, [0, 2]] = (e[:, [0, 2]] + np.pi) % (2 * np.pi) - np.pi",
    features: str = "r**2",
    target: str = "e**2",
) -> str:
    return _MOMENTS.replace("WRAP", wrap).replace("FEATURES", features).replace("TARGET", target)


WRONG += [
    Wrong(
        "moments fit with the features of the measured motion",
        "fit_alpha_moments",
        _moments(features="d**2"),
        "fit_alpha_moments_tests",
        hint="not of the measured one",
    ),
    Wrong(
        "moments fit with the linear form |delta|",
        "fit_alpha_moments",
        _moments(features="np.abs(r)"),
        "fit_alpha_moments_tests",
        hint="linear form",
    ),
    Wrong(
        "moments fit of |e| instead of e**2",
        "fit_alpha_moments",
        _moments(target="np.abs(e)"),
        "fit_alpha_moments_tests",
    ),
    Wrong(
        "moments fit without wrapping the angle residuals",
        "fit_alpha_moments",
        _moments(wrap="pass"),
        "fit_alpha_moments_hidden_tests",
    ),
]

#: Label -> a piece of the hint the catching cell must print.


# ----------------------------------------------------------------------------- right ones
#: A correct but unvectorised sampler: a Python loop over the poses, math functions and
#: three scalar draws per pose (so its random numbers differ from the reference's). The
#: statistical tests must give it full marks, and in well under the cell timeout.
LOOP_SAMPLER = """
def sample_motion_model_odometry(u, x_prev, alpha, size=None, rng=None, dist="normal"):
    def wrap(a):
        return a - 2 * math.pi * math.floor((a + math.pi) / (2 * math.pi))

    alpha = [float(a) for a in np.ravel(alpha)]
    if len(alpha) != 4 or min(alpha) < 0 or dist not in ("normal", "triangular"):
        raise ValueError("alpha must be 4 values >= 0, dist 'normal' or 'triangular'")
    x_prev = np.asarray(x_prev, dtype=float)
    if x_prev.ndim == 0 or x_prev.shape[-1] != 3:
        raise ValueError("x_prev must have shape (..., 3)")
    rng = np.random.default_rng() if rng is None else rng
    (x0, y0, t0), (x1, y1, t1) = (np.asarray(p, dtype=float) for p in u)
    trans = math.hypot(x1 - x0, y1 - y0)
    rot1 = 0.0 if trans < 1e-9 else wrap(math.atan2(y1 - y0, x1 - x0) - t0)
    rot2 = wrap(t1 - t0 - rot1)
    a1, a2, a3, a4 = alpha
    sd = (math.sqrt(a1 * rot1**2 + a2 * trans**2),
          math.sqrt(a3 * trans**2 + a4 * (rot1**2 + rot2**2)),
          math.sqrt(a1 * rot2**2 + a2 * trans**2))

    def sample(s):
        if dist == "normal":
            return rng.normal(0.0, s)
        return math.sqrt(6) / 2 * (rng.uniform(-s, s) + rng.uniform(-s, s))

    shape = x_prev.shape[:-1] if size is None else tuple(int(n) for n in np.atleast_1d(size))
    starts = np.broadcast_to(x_prev, shape + (3,))
    out = np.empty(shape + (3,))
    for index in np.ndindex(*shape):
        x, y, theta = starts[index]
        r1 = rot1 - sample(sd[0])
        tr = trans - sample(sd[1])
        r2 = rot2 - sample(sd[2])
        out[index] = (x + tr * math.cos(theta + r1), y + tr * math.sin(theta + r1),
                      wrap(theta + r1 + r2))
    return out
"""

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"loops": {"sample_motion_model_odometry": LOOP_SAMPLER}}
