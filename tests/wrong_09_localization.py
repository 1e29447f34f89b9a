"""Wrong implementations of assignment 09_localization (merged into
``wrong_implementations.BANK`` by its ``_load_assignment_banks``).

Each entry is a whole solution cell with one typical mistake, as a student would write
it with numpy and math, and the grade_id of the test cell that must catch it; ``HINTS``
gives a piece of the hint that cell must print. The sources are the correct solutions
below with one piece replaced (:func:`_changed` checks that the piece is there).
"""

from __future__ import annotations

from wrong_implementations import Wrong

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


WRONG: list[Wrong] = [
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
    ),
    Wrong(
        "log-weights: normalised in linear space (underflow at -1000)",
        "normalize_log_weights",
        _changed(_NORMALIZE, "w = np.exp(lw - m)", "w = np.exp(lw)"),
        "normalize_log_weights_tests",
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
    ),
    Wrong(
        "resampling: off by one in the cumulative sum (sum before particle i)",
        "low_variance_resample",
        _changed(_RESAMPLE, "np.searchsorted(np.cumsum(w),", "np.searchsorted(np.cumsum(w) - w,"),
        "low_variance_resample_tests",
    ),
    Wrong(
        "resampling: r drawn from U(0, 1) instead of U(0, 1/M)",
        "low_variance_resample",
        _changed(_RESAMPLE, "rng.uniform(0.0, 1.0 / m)", "rng.uniform(0.0, 1.0)"),
        "low_variance_resample_tests",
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

HINTS: dict[str, str] = {
    "log-weights: exponentiated but not normalised": "divide by the sum",
    "log-weights: normalised in linear space (underflow at -1000)": "subtract the largest",
    "effective sample size without squaring the weights": "square the weights",
    "resampling: multinomial (independent draws), not systematic": "multinomial resampling",
    "resampling: off by one in the cumulative sum (sum before particle i)": "off by one",
    "resampling: r drawn from U(0, 1) instead of U(0, 1/M)": "not U(0, 1)",
    "pose estimate: heading averaged linearly across +-pi": "as unit vectors",
    "pose estimate: weights ignored (plain mean)": "weight every particle",
    "EKF: the innovation's bearing not wrapped": "wrap the bearing",
}
