"""The bank of assignment 06_sensor_models (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "06_sensor_models"

#: The checks of the beam model's inputs and the parts of the mixture, each with a
#: placeholder (see ``_beam``).
_CHECKS = """
    z = np.asarray(z, dtype=float)
    ze = np.asarray(z_exp, dtype=float)
    z_max = float(params.z_max)
    if np.any(~(z >= 0)):
        raise ValueError("z must be >= 0")
    if np.any(~(ze >= 0)) or np.any(ze > z_max):
        raise ValueError("z_exp must be in [0, z_max]")
    z, ze = np.broadcast_arrays(z, ze)
    erf = np.vectorize(math.erf, otypes=[float])
    s, lam = float(params.sigma_hit), float(params.lambda_short)
    eta = ETA
    hit = eta * HIT_DENS
    hit = HIT_CUT
"""

_MIXTURE = """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        short = SHORT
    short = np.where(SHORT_WHERE, short, 0.0)
    at_max = AT_MAX
    rand = np.where(RAND_WHERE, 1.0 / z_max, 0.0)
    p = (params.w_hit * hit + params.w_short * short + params.w_max * at_max
         + params.w_rand * rand)
"""

_DEFAULTS = {
    "ETA": "1.0 / (0.5 * erf((z_max - ze) / (s * math.sqrt(2)))"
    " + 0.5 * erf(ze / (s * math.sqrt(2))))",
    "HIT_DENS": "np.exp(-0.5 * ((z - ze) / s) ** 2) / math.sqrt(2 * math.pi * s * s)",
    "HIT_CUT": "np.where(z <= z_max, hit, 0.0)",
    "SHORT": "lam * np.exp(-lam * z) / (1.0 - np.exp(-lam * ze))",
    "SHORT_WHERE": "(z <= ze) & (ze > 0)",
    "AT_MAX": "np.where(z >= z_max, 1.0, 0.0)",
    "RAND_WHERE": "z < z_max",
    "LOG": """    with np.errstate(divide="ignore"):
        out = np.log(p).sum(axis=-1)""",
}


def _fill(source: str, changes: dict[str, str]) -> str:
    values = {**_DEFAULTS, **changes}
    for key in sorted(values, key=len, reverse=True):  # SHORT_WHERE before SHORT
        source = source.replace(key, values[key])
    return source


def _p_hit(**changes: str) -> str:
    return _fill(
        "\ndef p_hit(z, z_exp, params):"
        + _CHECKS
        + "    return float(hit) if hit.ndim == 0 else hit\n",
        changes,
    )


def _beam(**changes: str) -> str:
    return _fill(
        "\ndef beam_model(z, z_exp, params):"
        + _CHECKS
        + _MIXTURE
        + "    return float(p) if p.ndim == 0 else p\n",
        changes,
    )


def _log(**changes: str) -> str:
    return _fill(
        "\ndef log_likelihood(z, z_exp, params):"
        + _CHECKS
        + "    if z.ndim == 0:\n        raise ValueError('z must have a beam axis')\n"
        + _MIXTURE
        + "LOG\n    return float(out) if np.ndim(out) == 0 else out\n",
        changes,
    )


_LANDMARK = """
def landmark_detection_model(z, x, landmarks, var_d, var_alpha, z_det, z_fp, d_max):
    def wrap(a):
        return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))

    def prob(a, var):
        return np.exp(-(a**2) / (2 * var)) / np.sqrt(2 * np.pi * var)

    z = np.asarray(z, dtype=float)
    x = np.asarray(x, dtype=float)
    m = np.asarray(landmarks, dtype=float)
    if z.shape[-1] != 3 or x.shape[-1] != 3 or m.ndim != 2 or m.shape[1] != 2:
        raise ValueError("z and x must have shape (..., 3), landmarks (n, 2)")
    if not (var_d > 0 and var_alpha > 0 and 0 <= z_det <= 1 and 0 <= z_fp <= 1 and d_max > 0):
        raise ValueError("var_d, var_alpha, d_max must be > 0 and z_det, z_fp in [0, 1]")
    if np.any(z[..., 1] < 0):
        raise ValueError("the distances must be >= 0")
    i = z[..., 0]
    if np.any(i != np.round(i)) or np.any(i < 0) or np.any(i >= len(m)):
        raise ValueError("z[..., 0] must hold landmark indices")
    k = i.astype(int)
    dx = m[k, 0] - x[..., 0]
    dy = m[k, 1] - x[..., 1]
    d_hat = np.hypot(dx, dy)
    a_hat = DIRECTION - x[..., 2]
    p_det = prob(d_hat - z[..., 1], var_d) * prob(ERROR, var_alpha)
    p = z_det * p_det + z_fp / (2 * np.pi * d_max)
    return float(p) if np.ndim(p) == 0 else p
"""


def _landmark(direction: str = "np.arctan2(dy, dx)", error: str = "wrap(a_hat - z[..., 2])"):
    return _LANDMARK.replace("DIRECTION", direction).replace("ERROR", error)


_TRILATERATE = """
def trilaterate(a, d1, d2):
    a = np.asarray(a, dtype=float)
    d1 = np.asarray(d1, dtype=float)
    d2 = np.asarray(d2, dtype=float)
    if np.any(~(a > 0)) or np.any(~(d1 >= 0)) or np.any(~(d2 >= 0)):
        raise ValueError("a must be > 0 and d1, d2 >= 0")
    a, d1, d2 = np.broadcast_arrays(a, d1, d2)
    x = X
    y = Y
    return np.stack([x, y], axis=-1)
"""


def _trilaterate(
    x: str = "(a**2 + d1**2 - d2**2) / (2 * a)", y: str = "np.sqrt(np.maximum(d1**2 - x**2, 0.0))"
) -> str:
    return _TRILATERATE.replace("X", x).replace("Y", y)


WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "p_hit not normalised over [0, z_max]",
        "p_hit",
        _p_hit(ETA="1.0"),
        "p_hit_tests",
        hint="integrates to 1 on [0, z_max]",
    ),
    Wrong(
        "p_hit with sigma_hit as the variance",
        "p_hit",
        _p_hit(HIT_DENS="np.exp(-0.5 * (z - ze) ** 2 / s) / math.sqrt(2 * math.pi * s)"),
        "p_hit_tests",
        hint="sigma_hit is a standard deviation",
    ),
    Wrong(
        "p_hit not 0 beyond z_max",
        "p_hit",
        _p_hit(HIT_CUT="hit"),
        "p_hit_hidden_tests",
        hint="p_hit is 0 for readings beyond z_max",
    ),
    Wrong(
        "p_short without its normaliser",
        "beam_model",
        _beam(SHORT="lam * np.exp(-lam * z)"),
        "beam_model_tests",
        hint="p_short is a truncated exponential",
    ),
    Wrong(
        "p_short not cut at z*",
        "beam_model",
        _beam(SHORT_WHERE="ze > 0"),
        "beam_model_tests",
        hint="p_short is 0 for readings beyond z*",
    ),
    Wrong(
        "p_max as a density over all z",
        "beam_model",
        _beam(AT_MAX="np.ones_like(z)"),
        "beam_model_tests",
        hint="p_max is a point mass at z_max",
    ),
    Wrong(
        "p_rand over [0, z_max] inclusive of max readings",
        "beam_model",
        _beam(RAND_WHERE="z <= z_max"),
        "beam_model_hidden_tests",
        hint="p_rand is uniform on [0, z_max)",
    ),
    Wrong(
        "product of raw probabilities underflowing to 0",
        "log_likelihood",
        _log(
            LOG="""    with np.errstate(divide="ignore", under="ignore"):
        out = np.log(np.prod(p, axis=-1))"""
        ),
        "log_likelihood_tests",
        hint="underflows to 0",
    ),
    Wrong(
        "log-likelihood summed over all axes",
        "log_likelihood",
        _log(
            LOG="""    with np.errstate(divide="ignore"):
        out = np.log(p).sum()"""
        ),
        "log_likelihood_tests",
        hint="sum over the last axis only",
    ),
    Wrong(
        "bearing error not wrapped",
        "landmark_detection_model",
        _landmark(error="a_hat - z[..., 2]"),
        "landmark_detection_model_tests",
        hint="wrap the bearing error",
    ),
    Wrong(
        "atan for atan2 in the landmark bearing",
        "landmark_detection_model",
        _landmark(direction="np.arctan(dy / dx)"),
        "landmark_detection_model_tests",
        hint="not atan(dy / dx)",
    ),
    Wrong(
        "trilateration without the factor 2",
        "trilaterate",
        _trilaterate(x="(a**2 + d1**2 - d2**2) / a"),
        "trilaterate_tests",
        hint="x = (a^2 + d1^2 - d2^2) / (2 a)",
    ),
    Wrong(
        "trilateration that gives NaN when the circles barely miss",
        "trilaterate",
        _trilaterate(y="np.sqrt(d1**2 - x**2)"),
        "trilaterate_hidden_tests",
        hint="not NaN",
    ),
]

_CANDIDATE = """
def most_likely_candidate(z, z_exp, params):
    z = np.asarray(z, dtype=float)
    if z.ndim != 1 or z.size == 0:
        raise ValueError("z must have shape (K,), K >= 1")
    z_exp = np.asarray(z_exp, dtype=float)
    SHAPE
    ll = np.asarray(log_likelihood(z, z_exp, params), dtype=float).reshape(len(z_exp))
    if not np.any(np.isfinite(ll)):
        raise ValueError("z_exp: no candidate explains the scan")
    return INDEX, ll
"""


def _candidate(
    shape: str = """if z_exp.ndim != 2 or z_exp.shape[1] != z.size or z_exp.shape[0] == 0:
        raise ValueError("z_exp must have shape (m, K), m >= 1")""",
    index: str = "int(np.argmax(ll))",
) -> str:
    return _CANDIDATE.replace("SHAPE", shape).replace("INDEX", index)


WRONG += [
    Wrong(
        "most likely candidate: the smallest log-likelihood",
        "most_likely_candidate",
        _candidate(index="int(np.argmin(ll))"),
        "most_likely_candidate_tests",
        hint="not the smallest",
    ),
    Wrong(
        "most likely candidate chosen by the product of densities (underflow)",
        "most_likely_candidate",
        _candidate(index="int(np.argmax(np.prod(beam_model(z, z_exp, params), axis=-1)))"),
        "most_likely_candidate_tests",
        hint="underflows to 0",
    ),
    Wrong(
        "most likely candidate returned as a numpy integer",
        "most_likely_candidate",
        _candidate(index="np.argmax(ll)"),
        "most_likely_candidate_tests",
        hint="a Python int",
    ),
    Wrong(
        "most likely candidate: a 1-D z_exp accepted as one candidate",
        "most_likely_candidate",
        _candidate(
            shape="""z_exp = np.atleast_2d(z_exp)
    if z_exp.shape[1] != z.size or z_exp.shape[0] == 0:
        raise ValueError("z_exp must have shape (m, K), m >= 1")"""
        ),
        "most_likely_candidate_hidden_tests",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: A correct beam model that loops over the readings with math functions (no arrays
#: inside): the tests must give it full marks.
LOOP_BEAM = """
def beam_model(z, z_exp, params):
    z, ze = np.broadcast_arrays(np.asarray(z, dtype=float), np.asarray(z_exp, dtype=float))
    z_max, s, lam = params.z_max, params.sigma_hit, params.lambda_short
    if np.any(~(z >= 0)) or np.any(~(ze >= 0)) or np.any(ze > z_max):
        raise ValueError("z must be >= 0 and z_exp in [0, z_max]")

    def cdf(t):
        return 0.5 * (1.0 + math.erf(t / math.sqrt(2.0)))

    out = np.empty(z.shape)
    for index in np.ndindex(*z.shape):
        r, e = float(z[index]), float(ze[index])
        hit = 0.0
        if r <= z_max:
            eta = 1.0 / (cdf((z_max - e) / s) - cdf(-e / s))
            hit = eta * math.exp(-0.5 * ((r - e) / s) ** 2) / math.sqrt(2 * math.pi * s * s)
        short = lam * math.exp(-lam * r) / (1.0 - math.exp(-lam * e)) if r <= e and e > 0 else 0.0
        at_max = 1.0 if r >= z_max else 0.0
        rand = 1.0 / z_max if r < z_max else 0.0
        out[index] = (params.w_hit * hit + params.w_short * short + params.w_max * at_max
                      + params.w_rand * rand)
    return float(out) if out.ndim == 0 else out
"""

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"loops": {"beam_model": LOOP_BEAM}}
