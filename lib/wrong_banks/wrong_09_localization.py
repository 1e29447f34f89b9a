"""The bank of assignment 09_localization (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
The wrong sources are correct solutions of this file with one piece replaced
(:func:`_changed` checks that the piece is there).
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "09_localization"

_NORMALIZE = r'''
def normalize_log_weights(log_w):
    """Weights exp(log_w) normalised along the last axis, without underflow."""
    lw = np.asarray(log_w, dtype=float)
    if lw.ndim == 0 or lw.shape[-1] == 0:
        raise ValueError(f"log_w must have shape (..., M) with M >= 1 (got shape {lw.shape})")
    if np.any(np.isnan(lw)) or np.any(np.isposinf(lw)):
        raise ValueError("log_w must not hold NaN or +inf")
    m = np.max(lw, axis=-1, keepdims=True)
    if np.any(np.isneginf(m)):
        raise ValueError("log_w must hold at least one finite value per row (all weights are 0)")
    w = np.exp(lw - m)
    return w / np.sum(w, axis=-1, keepdims=True)
'''


_ESS = r'''
def effective_sample_size(w):
    """1 / sum(w_i^2) of normalised weights, along the last axis."""
    w = np.asarray(w, dtype=float)
    if w.ndim == 0 or w.shape[-1] == 0:
        raise ValueError(f"w must have shape (..., M) with M >= 1 (got shape {w.shape})")
    if not np.all(np.isfinite(w)):
        raise ValueError("w must be finite")
    if np.any(w < 0):
        raise ValueError("w must be >= 0")
    if np.any(np.abs(np.sum(w, axis=-1) - 1.0) > 1e-9):
        raise ValueError("w must sum to 1 within 1e-9 along the last axis")
    ess = 1.0 / np.sum(w**2, axis=-1)
    return float(ess) if ess.ndim == 0 else ess
'''


_RESAMPLE = r'''
def low_variance_resample(w, rng=None):
    """Indices of a low-variance (systematic) resampling of the weights w."""
    w = np.asarray(w, dtype=float)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"w must have shape (M,) with M >= 1 (got shape {w.shape})")
    if not np.all(np.isfinite(w)):
        raise ValueError("w must be finite")
    if np.any(w < 0):
        raise ValueError("w must be >= 0")
    if abs(np.sum(w) - 1.0) > 1e-9:
        raise ValueError(f"w must sum to 1 within 1e-9 (got {np.sum(w)})")
    rng = np.random.default_rng(rng)
    m = w.size
    r = rng.uniform(0.0, 1.0 / m)
    pointers = r + np.arange(m) / m
    idx = np.searchsorted(np.cumsum(w), pointers, side="left")
    return np.minimum(idx, m - 1)
'''


_MEAN = r'''
def weighted_mean_pose(poses, weights=None):
    """(mean x, mean y, circular mean heading) of a weighted particle set."""
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise ValueError(f"poses must have shape (M, 3) with M >= 1 (got shape {p.shape})")
    if not np.all(np.isfinite(p)):
        raise ValueError("poses must be finite")
    if weights is None:
        w = np.full(p.shape[0], 1.0 / p.shape[0])
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (p.shape[0],):
            raise ValueError(f"weights must hold one weight per pose (got shape {w.shape})")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError("weights must be finite and >= 0")
        if abs(np.sum(w) - 1.0) > 1e-9:
            raise ValueError("weights must sum to 1 within 1e-9")
    theta = math.atan2(w @ np.sin(p[:, 2]), w @ np.cos(p[:, 2]))
    if theta >= math.pi:
        theta -= 2 * math.pi
    return np.array([w @ p[:, 0], w @ p[:, 1], theta])
'''


_EKF = r'''
def ekf_localization_known_correspondences(mu, Sigma, u, z, c, landmarks, dt, alpha, var_r,
                                           var_phi):
    """One EKF localisation step (prediction, then one correction per feature)."""
    def wrap(a):
        return a - 2 * np.pi * np.floor((a + np.pi) / (2 * np.pi))

    def array(x, name, shape=None):
        a = np.asarray(x, dtype=float)
        if shape is not None and a.shape != shape:
            raise ValueError(f"{name} must have shape {shape} (got shape {a.shape})")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a

    mu = array(mu, "mu", (3,))
    Sigma = array(Sigma, "Sigma", (3, 3))
    if np.any(np.abs(Sigma - Sigma.T) > 1e-9 * max(1.0, np.abs(Sigma).max())):
        raise ValueError("Sigma must be symmetric")
    v, w = array(u, "u", (2,))
    z = array(z, "z")
    if z.size == 0:
        z = z.reshape(0, 2)
    if z.ndim != 2 or z.shape[1] != 2:
        raise ValueError(f"z must have shape (K, 2) (got shape {z.shape})")
    if np.any(z[:, 0] < 0):
        raise ValueError("the ranges of z must be >= 0")
    landmarks = array(landmarks, "landmarks")
    if landmarks.ndim != 2 or landmarks.shape[1] != 2 or len(landmarks) == 0:
        raise ValueError(f"landmarks must have shape (n, 2) (got shape {landmarks.shape})")
    c = array(c, "c").reshape(-1)
    if c.shape != (len(z),) or np.any(c != np.round(c)) or np.any(c < 0) or np.any(
            c >= len(landmarks)):
        raise ValueError("c must hold one landmark index (an integer) per feature")
    dt, var_r, var_phi = (float(array(x, n, ())) for x, n in
                          ((dt, "dt"), (var_r, "var_r"), (var_phi, "var_phi")))
    if dt <= 0 or var_r <= 0 or var_phi <= 0:
        raise ValueError("dt, var_r and var_phi must be > 0")
    a = array(alpha, "alpha", (4,))
    if np.any(a < 0):
        raise ValueError("alpha must be >= 0")

    th = mu[2]
    if abs(w) < 1e-9:
        mu_bar = mu + np.array([v * dt * math.cos(th), v * dt * math.sin(th), 0.0])
        G = np.array([[1.0, 0.0, -v * dt * math.sin(th)], [0.0, 1.0, v * dt * math.cos(th)],
                      [0.0, 0.0, 1.0]])
        V = np.array([[dt * math.cos(th), -v * dt**2 * math.sin(th) / 2],
                      [dt * math.sin(th), v * dt**2 * math.cos(th) / 2], [0.0, dt]])
    else:
        r, th2 = v / w, th + w * dt
        s, s2, co, co2 = math.sin(th), math.sin(th2), math.cos(th), math.cos(th2)
        mu_bar = mu + np.array([-r * s + r * s2, r * co - r * co2, w * dt])
        G = np.array([[1.0, 0.0, -r * co + r * co2], [0.0, 1.0, -r * s + r * s2],
                      [0.0, 0.0, 1.0]])
        V = np.array([[(-s + s2) / w, v * (s - s2) / w**2 + v * co2 * dt / w],
                      [(co - co2) / w, -v * (co - co2) / w**2 + v * s2 * dt / w],
                      [0.0, dt]])
    M = np.diag([a[0] * v**2 + a[1] * w**2, a[2] * v**2 + a[3] * w**2])
    Sigma_bar = G @ Sigma @ G.T + V @ M @ V.T
    Q = np.diag([var_r, var_phi])
    for z_i, j in zip(z, c.astype(int)):
        d = landmarks[j] - mu_bar[:2]
        q = float(d @ d)
        if q == 0.0:
            raise ValueError(f"landmark {j} lies at the predicted position")
        sq = math.sqrt(q)
        z_hat = np.array([sq, math.atan2(d[1], d[0]) - mu_bar[2]])
        H = np.array([[-sq * d[0], -sq * d[1], 0.0], [d[1], -d[0], -q]]) / q
        S = H @ Sigma_bar @ H.T + Q
        K = Sigma_bar @ H.T @ np.linalg.inv(S)
        innovation = z_i - z_hat
        innovation[1] = wrap(innovation[1])
        mu_bar = mu_bar + K @ innovation
        Sigma_bar = (np.eye(3) - K @ H) @ Sigma_bar
    mu_bar[2] = wrap(mu_bar[2])
    return mu_bar, 0.5 * (Sigma_bar + Sigma_bar.T)
'''


def _changed(source: str, old: str, new: str) -> str:
    """``source`` with the one occurrence of ``old`` replaced by ``new``."""
    if source.count(old) != 1:
        raise ValueError(f"{old!r} occurs {source.count(old)} times")
    return source.replace(old, new)


WRONG = Bank(ASSIGNMENT)
WRONG += [
    # ----------------------------------------------------------------- normalize_log_weights
    Wrong(
        "log-weights: exponentiated but not normalised",
        "normalize_log_weights",
        _changed(
            _NORMALIZE,
            "return w / np.sum(w, axis=-1, keepdims=True)",
            "return w",
        ),
        "normalize_log_weights_tests",
        hint="divide by the sum",
    ),
    Wrong(
        "log-weights: normalised in linear space (underflow at -1000)",
        "normalize_log_weights",
        _changed(_NORMALIZE, "w = np.exp(lw - m)", "w = np.exp(lw)"),
        "normalize_log_weights_tests",
        hint="subtract the largest",
    ),
    Wrong(
        "log-weights: a row of only -inf accepted",
        "normalize_log_weights",
        _changed(
            _NORMALIZE,
            """    if np.any(np.isneginf(m)):
        raise ValueError("log_w must hold at least one finite value per row (all weights are 0)")
""",
            "",
        ),
        "normalize_log_weights_hidden_tests",
    ),
    # ----------------------------------------------------------------- effective_sample_size
    Wrong(
        "effective sample size without squaring the weights",
        "effective_sample_size",
        _changed(_ESS, "np.sum(w**2, axis=-1)", "np.sum(w, axis=-1)"),
        "effective_sample_size_tests",
        hint="square the weights",
    ),
    Wrong(
        "effective sample size: weights not checked to sum to 1",
        "effective_sample_size",
        _changed(
            _ESS,
            """    if np.any(np.abs(np.sum(w, axis=-1) - 1.0) > 1e-9):
        raise ValueError("w must sum to 1 within 1e-9 along the last axis")
""",
            "",
        ),
        "effective_sample_size_hidden_tests",
    ),
    # ----------------------------------------------------------------- low_variance_resample
    Wrong(
        "resampling: multinomial (independent draws), not systematic",
        "low_variance_resample",
        _changed(
            _RESAMPLE,
            """    r = rng.uniform(0.0, 1.0 / m)
    pointers = r + np.arange(m) / m
    idx = np.searchsorted(np.cumsum(w), pointers, side="left")
    return np.minimum(idx, m - 1)""",
            "    return rng.choice(m, size=m, p=w)",
        ),
        "low_variance_resample_tests",
        hint="multinomial resampling",
    ),
    Wrong(
        "resampling: off by one in the cumulative sum (sum before particle i)",
        "low_variance_resample",
        _changed(_RESAMPLE, "np.searchsorted(np.cumsum(w),", "np.searchsorted(np.cumsum(w) - w,"),
        "low_variance_resample_tests",
        hint="off by one",
    ),
    Wrong(
        "resampling: r drawn from U(0, 1) instead of U(0, 1/M)",
        "low_variance_resample",
        _changed(_RESAMPLE, "rng.uniform(0.0, 1.0 / m)", "rng.uniform(0.0, 1.0)"),
        "low_variance_resample_tests",
        hint="not U(0, 1)",
    ),
    Wrong(
        "resampling: the table's 1-based pointers kept, U = r + m/M for m = 1 .. M",
        "low_variance_resample",
        _changed(
            _RESAMPLE,
            """    pointers = r + np.arange(m) / m
    idx = np.searchsorted(np.cumsum(w), pointers, side="left")
    return np.minimum(idx, m - 1)""",
            """    idx = []
    c, i = w[0], 0
    for k in range(1, m + 1):          # the table counts m from 1
        u = r + k / m
        while u > c and i < m - 1:
            i += 1
            c += w[i]
        idx.append(i)
    return np.array(idx)""",
        ),
        "low_variance_resample_tests",
    ),
    # ----------------------------------------------------------------- weighted_mean_pose
    Wrong(
        "pose estimate: heading averaged linearly across +-pi",
        "weighted_mean_pose",
        _changed(
            _MEAN,
            "theta = math.atan2(w @ np.sin(p[:, 2]), w @ np.cos(p[:, 2]))",
            "theta = float(w @ p[:, 2])",
        ),
        "weighted_mean_pose_tests",
        hint="as unit vectors",
    ),
    Wrong(
        "pose estimate: weights ignored (plain mean)",
        "weighted_mean_pose",
        _changed(
            _MEAN,
            "    theta = math.atan2(",
            "    w = np.full(p.shape[0], 1.0 / p.shape[0])\n    theta = math.atan2(",
        ),
        "weighted_mean_pose_tests",
        hint="weight every particle",
    ),
    Wrong(
        "pose estimate: weights not checked to sum to 1",
        "weighted_mean_pose",
        _changed(
            _MEAN,
            """        if abs(np.sum(w) - 1.0) > 1e-9:
            raise ValueError("weights must sum to 1 within 1e-9")
""",
            "",
        ),
        "weighted_mean_pose_tests",
    ),
    # ----------------------------------------------------------------- EKF
    Wrong(
        "EKF: Kalman gain with a transposed H (solve(S, H Sigma), update with H^T K)",
        "ekf_localization_known_correspondences",
        _changed(
            _EKF,
            """        K = Sigma_bar @ H.T @ np.linalg.inv(S)
        innovation = z_i - z_hat
        innovation[1] = wrap(innovation[1])
        mu_bar = mu_bar + K @ innovation
        Sigma_bar = (np.eye(3) - K @ H) @ Sigma_bar""",
            """        K = np.linalg.solve(S, H @ Sigma_bar)
        innovation = z_i - z_hat
        innovation[1] = wrap(innovation[1])
        mu_bar = mu_bar + K.T @ innovation
        Sigma_bar = (np.eye(3) - H.T @ K) @ Sigma_bar""",
        ),
        "ekf_localization_known_correspondences_tests",
    ),
    Wrong(
        "EKF: the innovation's bearing not wrapped",
        "ekf_localization_known_correspondences",
        _changed(_EKF, "        innovation[1] = wrap(innovation[1])\n", ""),
        "ekf_localization_known_correspondences_tests",
        hint="wrap the bearing",
    ),
    Wrong(
        "EKF: motion noise M from |v| and |omega| instead of their squares",
        "ekf_localization_known_correspondences",
        _changed(
            _EKF,
            "M = np.diag([a[0] * v**2 + a[1] * w**2, a[2] * v**2 + a[3] * w**2])",
            "M = np.diag([a[0] * abs(v) + a[1] * abs(w), a[2] * abs(v) + a[3] * abs(w)])",
        ),
        "ekf_localization_known_correspondences_tests",
    ),
    Wrong(
        "EKF: predicted along a straight line even when turning",
        "ekf_localization_known_correspondences",
        _changed(_EKF, "if abs(w) < 1e-9:", "if True:"),
        "ekf_localization_known_correspondences_tests",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: Correct solutions written another way (Python loops as in Thrun et al.'s tables,
#: scipy-free log-sum-exp with np.logaddexp, complex numbers for the circular mean, the
#: gain through np.linalg.solve, the Joseph form of the covariance update): they must get
#: full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "normalize_log_weights": """
def normalize_log_weights(log_w):
    lw = np.array(log_w, dtype=float)
    if lw.ndim == 0 or lw.shape[-1] == 0 or np.isnan(lw).any() or (lw == np.inf).any():
        raise ValueError("log_w must have shape (..., M), M >= 1, without NaN or +inf")
    total = np.logaddexp.reduce(lw, axis=-1, keepdims=True)
    if np.isneginf(total).any():
        raise ValueError("log_w: a row has only -inf (all weights 0)")
    return np.exp(lw - total)
""",
    "effective_sample_size": """
def effective_sample_size(w):
    w = np.asarray(w, dtype=float)
    if w.ndim == 0 or w.shape[-1] == 0 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("w must be finite weights >= 0 of shape (..., M)")
    if (abs(w.sum(axis=-1) - 1) > 1e-9).any():
        raise ValueError("w must sum to 1")
    out = 1 / np.einsum("...i,...i->...", w, w)
    return out.item() if out.ndim == 0 else out
""",
    "low_variance_resample": """
def low_variance_resample(w, rng=None):
    w = np.asarray(w, dtype=float)
    if w.ndim != 1 or len(w) == 0 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("w must be finite weights >= 0 of shape (M,)")
    if abs(w.sum() - 1) > 1e-9:
        raise ValueError("w must sum to 1")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    M = len(w)
    r = rng.uniform(0.0, 1.0 / M)
    c, i, out = w[0], 0, np.empty(M, dtype=int)
    for m in range(M):                      # Table 4.4, counting from 0
        U = r + m / M
        while U > c and i < M - 1:
            i += 1
            c += w[i]
        out[m] = i
    return out
""",
    "weighted_mean_pose": """
def weighted_mean_pose(poses, weights=None):
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.isfinite(p).all():
        raise ValueError("poses must be finite, of shape (M, 3), M >= 1")
    w = np.ones(len(p)) / len(p) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(p),) or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be one finite weight >= 0 per pose")
    if abs(w.sum() - 1) > 1e-9:
        raise ValueError("weights must sum to 1")
    heading = np.angle(np.sum(w * np.exp(1j * p[:, 2])))
    heading = -np.pi if heading >= np.pi else heading
    return np.array([np.dot(w, p[:, 0]), np.dot(w, p[:, 1]), heading])
""",
    "ekf_localization_known_correspondences": """
def ekf_localization_known_correspondences(mu, Sigma, u, z, c, landmarks, dt, alpha, var_r,
                                           var_phi):
    def wrap(a):
        return (a + np.pi) % (2 * np.pi) - np.pi

    mu, Sigma, u = (np.asarray(x, dtype=float) for x in (mu, Sigma, u))
    z, landmarks, alpha = (np.asarray(x, dtype=float) for x in (z, landmarks, alpha))
    c = np.asarray(c, dtype=float).ravel()
    if mu.shape != (3,) or Sigma.shape != (3, 3) or u.shape != (2,) or alpha.shape != (4,):
        raise ValueError("mu (3,), Sigma (3, 3), u (2,) and alpha (4,) have wrong shapes")
    if z.size == 0:
        z = z.reshape(0, 2)
    if z.ndim != 2 or z.shape[1] != 2 or landmarks.ndim != 2 or landmarks.shape[1] != 2:
        raise ValueError("z must be (K, 2) and landmarks (n, 2)")
    for name, x in (("mu", mu), ("Sigma", Sigma), ("u", u), ("z", z), ("c", c),
                    ("landmarks", landmarks), ("alpha", alpha),
                    ("dt, var_r, var_phi", np.array([dt, var_r, var_phi], dtype=float))):
        if not np.isfinite(x).all():
            raise ValueError(f"{name} must be finite")
    if not np.allclose(Sigma, Sigma.T, rtol=0, atol=1e-12):
        raise ValueError("Sigma must be symmetric")
    if len(landmarks) == 0 or (z[:, 0] < 0).any() or (alpha < 0).any():
        raise ValueError("landmarks must not be empty, ranges and alpha must be >= 0")
    if len(c) != len(z) or (c % 1 != 0).any() or (c < 0).any() or (c >= len(landmarks)).any():
        raise ValueError("c must be one landmark index per feature")
    if dt <= 0 or var_r <= 0 or var_phi <= 0:
        raise ValueError("dt, var_r and var_phi must be > 0")
    v, w = u
    th = mu[2]
    if abs(w) < 1e-9:
        move = v * dt * np.array([np.cos(th), np.sin(th), 0.0])
        G = np.eye(3)
        G[:2, 2] = v * dt * np.array([-np.sin(th), np.cos(th)])
        V = np.array([[dt * np.cos(th), -0.5 * v * dt * dt * np.sin(th)],
                      [dt * np.sin(th), 0.5 * v * dt * dt * np.cos(th)], [0.0, dt]])
    else:
        t2 = th + w * dt
        move = np.array([v / w * (np.sin(t2) - np.sin(th)), v / w * (np.cos(th) - np.cos(t2)),
                         w * dt])
        G = np.eye(3)
        G[0, 2] = v / w * (np.cos(t2) - np.cos(th))
        G[1, 2] = v / w * (np.sin(t2) - np.sin(th))
        V = np.zeros((3, 2))
        V[0, 0] = (np.sin(t2) - np.sin(th)) / w
        V[1, 0] = (np.cos(th) - np.cos(t2)) / w
        V[0, 1] = v * (np.sin(th) - np.sin(t2)) / w**2 + v * np.cos(t2) * dt / w
        V[1, 1] = -v * (np.cos(th) - np.cos(t2)) / w**2 + v * np.sin(t2) * dt / w
        V[2, 1] = dt
    M = np.diag([alpha[0] * v * v + alpha[1] * w * w, alpha[2] * v * v + alpha[3] * w * w])
    m, P = mu + move, G @ Sigma @ G.T + V @ M @ V.T
    Q = np.diag([var_r, var_phi])
    for k in range(len(z)):
        dx, dy = landmarks[int(c[k])] - m[:2]
        q = dx * dx + dy * dy
        if q == 0:
            raise ValueError("a landmark lies at the predicted position")
        H = np.array([[-dx / np.sqrt(q), -dy / np.sqrt(q), 0.0], [dy / q, -dx / q, -1.0]])
        S = H @ P @ H.T + Q
        K = np.linalg.solve(S, H @ P).T
        nu = z[k] - np.array([np.sqrt(q), np.arctan2(dy, dx) - m[2]])
        nu[1] = wrap(nu[1])
        m = m + K @ nu
        A = np.eye(3) - K @ H
        P = A @ P @ A.T + K @ Q @ K.T          # Joseph form: the same matrix, symmetric
    m[2] = wrap(m[2])
    return m, 0.5 * (P + P.T)
""",
}

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"alternatives": ALTERNATIVES}
