"""The bank of assignment 03_gaussians (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "03_gaussians"

#: The checks every variant of moments keeps (only the mistake differs).
_MOMENTS_HEAD = """
    z = np.asarray(z, dtype=float)
    if z.ndim == 0 or z.shape[-1] == 0 or not np.all(np.isfinite(z)):
        raise ValueError("z must hold finite samples along its last axis")
    w = np.ones_like(z) if p is None else np.asarray(p, dtype=float)
    if w.shape != z.shape or np.any(w < 0) or np.any(np.sum(w, axis=-1) <= 0):
        raise ValueError("p must have the shape of z, be >= 0 and not all zero")
"""

_MOMENTS_TAIL = """
    if z.ndim == 1:
        return float(mean), float(var), float(skew), float(kurt)
    return mean, var, skew, kurt
"""

_ELLIPSE_HEAD = """
    c = np.asarray(cov, dtype=float)
    if c.shape != (2, 2) or not np.all(np.isfinite(c)) or not np.allclose(c, c.T):
        raise ValueError("cov must be a finite symmetric 2 x 2 matrix")
"""

_SUM12_HEAD = """
    if method not in ("exact", "sum12"):
        raise ValueError("method must be 'exact' or 'sum12'")
    v = np.asarray(var, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError("var must be >= 0")
    if size is not None:
        v = np.broadcast_to(v, size)
    if rng is None:
        rng = np.random.default_rng()
"""

_REJECTION_HEAD = """
    if not callable(f) or not b > 0 or not f_max > 0:
        raise ValueError("f must be callable, b > 0 and f_max > 0")
    if rng is None:
        rng = np.random.default_rng()
    n = 1 if size is None else int(np.prod(size))
"""

_REJECTION_TAIL = """
    if size is None:
        return float(out[0])
    return np.asarray(out[:n]).reshape(size)
"""

_TRANSFORM_HEAD = """
    m = np.asarray(mean, dtype=float)
    c = np.asarray(cov, dtype=float)
    a = np.asarray(A, dtype=float)
    if m.ndim != 1 or c.shape != (m.size, m.size) or a.ndim != 2 or a.shape[1] != m.size:
        raise ValueError("shapes of mean, cov and A do not match")
    if not np.allclose(c, c.T) or np.linalg.eigvalsh(c)[0] < -1e-10 * np.max(np.abs(c)):
        raise ValueError("cov must be symmetric positive semi-definite")
    off = np.zeros(a.shape[0]) if b is None else np.asarray(b, dtype=float)
    if off.shape != (a.shape[0],) or not np.all(np.isfinite(off)):
        raise ValueError("b must have shape (m,)")
"""

WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "variance with n - 1 (ddof=1) where the moments are population moments",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    w = w / np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    n = z.shape[-1]
    var = np.sum(w * dev**2, axis=-1) * n / max(n - 1, 1)
    if np.any(var == 0):
        raise ValueError("z has zero variance")
    skew = np.sum(w * dev**3, axis=-1) / var**1.5
    kurt = np.sum(w * dev**4, axis=-1) / var**2 - 3
"""
        + _MOMENTS_TAIL,
        "moments_tests",
        hint="not by n - 1",
    ),
    Wrong(
        "standard deviation returned for the variance",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    w = w / np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    std = np.sqrt(np.sum(w * dev**2, axis=-1))
    if np.any(std == 0):
        raise ValueError("z has zero variance")
    skew = np.sum(w * dev**3, axis=-1) / std**3
    kurt = np.sum(w * dev**4, axis=-1) / std**4 - 3
    var = std
"""
        + _MOMENTS_TAIL,
        "moments_tests",
        hint="not the standard deviation",
    ),
    Wrong(
        "histogram weights not normalised",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    if p is None:
        w = w / z.shape[-1]
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    var = np.sum(w * dev**2, axis=-1)
    if np.any(var == 0):
        raise ValueError("z has zero variance")
    skew = np.sum(w * dev**3, axis=-1) / var**1.5
    kurt = np.sum(w * dev**4, axis=-1) / var**2 - 3
"""
        + _MOMENTS_TAIL,
        "moments_tests",
        hint="normalise the weights",
    ),
    Wrong(
        "kurtosis not in excess (3 not subtracted)",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    w = w / np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    var = np.sum(w * dev**2, axis=-1)
    if np.any(var == 0):
        raise ValueError("z has zero variance")
    skew = np.sum(w * dev**3, axis=-1) / var**1.5
    kurt = np.sum(w * dev**4, axis=-1) / var**2
"""
        + _MOMENTS_TAIL,
        "moments_tests",
        hint="excess kurtosis",
    ),
    Wrong(
        "zero variance not rejected (nan skewness and kurtosis)",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    w = w / np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    var = np.sum(w * dev**2, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        skew = np.sum(w * dev**3, axis=-1) / var**1.5
        kurt = np.sum(w * dev**4, axis=-1) / var**2 - 3
"""
        + _MOMENTS_TAIL,
        "moments_hidden_tests",
    ),
    Wrong(
        "covariance with n - 1 (np.cov's default)",
        "fit_gaussian",
        """
def fit_gaussian(Z, p=None):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or len(Z) < 1 or not np.all(np.isfinite(Z)):
        raise ValueError("Z must have shape (n, k)")
    w = None if p is None else np.asarray(p, dtype=float)
    if w is not None and (w.shape != (len(Z),) or np.any(w < 0) or np.sum(w) <= 0):
        raise ValueError("bad weights p")
    mean = np.average(Z, axis=0, weights=w)
    cov = np.atleast_2d(np.cov(Z.T, aweights=w))
    return mean, cov
""",
        "fit_gaussian_tests",
        hint="np.cov divides by n - 1",
    ),
    Wrong(
        "semi-axes are the eigenvalues (no square root)",
        "ellipse_axes",
        "def ellipse_axes(cov):"
        + _ELLIPSE_HEAD
        + """
    a, b, d = c[0, 0], c[0, 1], c[1, 1]
    root = math.hypot((a - d) / 2, b)
    lam1, lam2 = (a + d) / 2 + root, (a + d) / 2 - root
    if lam2 < -1e-10 * np.max(np.abs(c)):
        raise ValueError("cov must be positive semi-definite")
    return np.array([lam1, max(lam2, 0.0)]), 0.5 * math.atan2(2 * b, a - d)
""",
        "ellipse_axes_tests",
        hint="square roots of the eigenvalues",
    ),
    Wrong(
        "angle of the major eigenvector not wrapped to (-pi/2, pi/2]",
        "ellipse_axes",
        "def ellipse_axes(cov):"
        + _ELLIPSE_HEAD
        + """
    lam, vec = np.linalg.eigh(c)
    if lam[0] < -1e-10 * np.max(np.abs(c)):
        raise ValueError("cov must be positive semi-definite")
    major = vec[:, 1]
    return np.sqrt(np.clip(lam[::-1], 0.0, None)), math.atan2(major[1], major[0])
""",
        "ellipse_axes_tests",
        hint="an axis has no direction",
    ),
    Wrong(
        "sum of twelve uniforms without the factor 1/2",
        "sample_normal",
        'def sample_normal(var, size=None, rng=None, method="exact"):'
        + _SUM12_HEAD
        + """
    b = np.sqrt(v)
    if method == "exact":
        x = rng.normal(0.0, 1.0, size=b.shape) * b
    else:
        x = np.sum(rng.uniform(-1.0, 1.0, size=b.shape + (12,)), axis=-1) * b
    return float(x) if x.ndim == 0 else x
""",
        "sample_normal_tests",
        hint="the 1/2 is missing",
    ),
    Wrong(
        "uniforms on (-var, var): b = var instead of sqrt(var)",
        "sample_normal",
        'def sample_normal(var, size=None, rng=None, method="exact"):'
        + _SUM12_HEAD
        + """
    if method == "exact":
        x = rng.normal(0.0, 1.0, size=v.shape) * np.sqrt(v)
    else:
        x = 0.5 * np.sum(rng.uniform(-1.0, 1.0, size=v.shape + (12,)), axis=-1) * v
    return float(x) if x.ndim == 0 else x
""",
        "sample_normal_tests",
        hint="b = sqrt(var)",
    ),
    Wrong(
        "every candidate kept (no test of y <= f(x))",
        "sample_rejection",
        "def sample_rejection(f, b, f_max, size=None, rng=None):"
        + _REJECTION_HEAD
        + """
    out = rng.uniform(-b, b, size=n)
    y = rng.uniform(0.0, f_max, size=n)
    if np.any(np.asarray(f(out)) > f_max):
        raise ValueError("f_max must bound f")
"""
        + _REJECTION_TAIL,
        "sample_rejection_tests",
        hint="keep a candidate x only if y <= f(x)",
    ),
    Wrong(
        "y drawn from rand(0, 1) instead of rand(0, f_max)",
        "sample_rejection",
        "def sample_rejection(f, b, f_max, size=None, rng=None):"
        + _REJECTION_HEAD
        + """
    out = []
    while len(out) < n:
        x = rng.uniform(-b, b)
        y = rng.uniform(0.0, 1.0)
        fx = float(f(x))
        if fx > f_max:
            raise ValueError("f_max must bound f")
        if y <= fx:
            out.append(x)
"""
        + _REJECTION_TAIL,
        "sample_rejection_tests",
        hint="draw y from rand(0, f_max)",
    ),
    Wrong(
        "a wrong bound f_max not detected",
        "sample_rejection",
        "def sample_rejection(f, b, f_max, size=None, rng=None):"
        + _REJECTION_HEAD
        + """
    out = np.empty(0)
    while out.size < n:
        x = rng.uniform(-b, b, size=2 * n + 16)
        y = rng.uniform(0.0, f_max, size=x.size)
        out = np.concatenate([out, x[y <= np.asarray(f(x))]])
"""
        + _REJECTION_TAIL,
        "sample_rejection_hidden_tests",
    ),
    Wrong(
        "covariance A cov instead of A cov A^T",
        "transform_linear",
        "def transform_linear(mean, cov, A, b=None):"
        + _TRANSFORM_HEAD
        + """
    return a @ m + off, a @ c
""",
        "transform_linear_tests",
        hint="from both sides",
    ),
]

#: The applied task: the weight of two sensors' readings with the least variance.
_FUSION_HEAD = """
def fusion_weight(Z):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 2 or Z.shape[0] < 2 or not np.all(np.isfinite(Z)):
        raise ValueError("Z must be a finite array of shape (n, 2), n >= 2")
    cov = np.cov(Z.T, bias=True)
    v1, v2, c12 = cov[0, 0], cov[1, 1], cov[0, 1]
    if v1 + v2 - 2 * c12 <= 1e-12 * (v1 + v2):
        raise ValueError("z1 - z2 has no spread")
"""

WRONG += [
    Wrong(
        "fusion weight from the inverse standard deviations",
        "fusion_weight",
        _FUSION_HEAD
        + """
    w = np.sqrt(v2) / (np.sqrt(v1) + np.sqrt(v2))
    var = w**2 * v1 + (1 - w) ** 2 * v2 + 2 * w * (1 - w) * c12
    return float(w), float(var)
""",
        "fusion_weight_tests",
        hint="not the inverse standard deviations",
    ),
    Wrong(
        "fusion weights swapped (more weight to the noisier sensor)",
        "fusion_weight",
        _FUSION_HEAD
        + """
    w = (v1 - c12) / (v1 + v2 - 2 * c12)
    var = w**2 * v1 + (1 - w) ** 2 * v2 + 2 * w * (1 - w) * c12
    return float(w), float(var)
""",
        "fusion_weight_tests",
        hint="the weights are swapped",
    ),
    Wrong(
        "fusion weight ignores the covariance of the two sensors",
        "fusion_weight",
        _FUSION_HEAD
        + """
    w = v2 / (v1 + v2)
    var = w**2 * v1 + (1 - w) ** 2 * v2
    return float(w), float(var)
""",
        "fusion_weight_tests",
        hint="keep the covariance",
    ),
    Wrong(
        "fusion weight with np.cov's sample covariance (n - 1)",
        "fusion_weight",
        """
def fusion_weight(Z):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 2 or Z.shape[0] < 2 or not np.all(np.isfinite(Z)):
        raise ValueError("Z must be a finite array of shape (n, 2), n >= 2")
    cov = np.cov(Z.T)
    v1, v2, c12 = cov[0, 0], cov[1, 1], cov[0, 1]
    if v1 + v2 - 2 * c12 <= 1e-12 * (v1 + v2):
        raise ValueError("z1 - z2 has no spread")
    w = (v2 - c12) / (v1 + v2 - 2 * c12)
    var = w**2 * v1 + (1 - w) ** 2 * v2 + 2 * w * (1 - w) * c12
    return float(w), float(var)
""",
        "fusion_weight_tests",
        hint="population covariance",
    ),
    Wrong(
        "fusion weight: readings that differ by a constant not rejected",
        "fusion_weight",
        """
def fusion_weight(Z):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 2 or Z.shape[0] < 2 or not np.all(np.isfinite(Z)):
        raise ValueError("Z must be a finite array of shape (n, 2), n >= 2")
    cov = np.cov(Z.T, bias=True)
    v1, v2, c12 = cov[0, 0], cov[1, 1], cov[0, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = (v2 - c12) / (v1 + v2 - 2 * c12)
    var = w**2 * v1 + (1 - w) ** 2 * v2 + 2 * w * (1 - w) * c12
    return float(w), float(var)
""",
        "fusion_weight_hidden_tests",
    ),
    Wrong(
        "moments returns lists for one set per row",
        "moments",
        "def moments(z, p=None):"
        + _MOMENTS_HEAD
        + """
    w = w / np.sum(w, axis=-1, keepdims=True)
    mean = np.sum(w * z, axis=-1)
    dev = z - mean[..., None]
    var = np.sum(w * dev**2, axis=-1)
    if np.any(var <= (10 * np.finfo(float).eps * np.max(np.abs(z), axis=-1)) ** 2):
        raise ValueError("z has zero variance")
    skew = np.sum(w * dev**3, axis=-1) / var**1.5
    kurt = np.sum(w * dev**4, axis=-1) / var**2 - 3
    if z.ndim == 1:
        return float(mean), float(var), float(skew), float(kurt)
    return mean.tolist(), var.tolist(), skew.tolist(), kurt.tolist()
""",
        "moments_tests",
        hint="got 'list'",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: Correct solutions written another way (numpy's weighted averages and covariance, the
#: eigen-decomposition, samplers that draw in another order or one candidate at a time,
#: the fusion weight from the variance of the difference of the readings):
#: they must get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "moments": """
def moments(z, p=None):
    z = np.asarray(z, dtype=float)
    if z.ndim == 0 or z.shape[-1] == 0 or not np.isfinite(z).all():
        raise ValueError("z must hold finite samples along its last axis")
    if p is not None:
        p = np.asarray(p, dtype=float)
        if p.shape != z.shape or not np.isfinite(p).all() or (p < 0).any():
            raise ValueError("p must have the shape of z and be >= 0")
        if (p.sum(axis=-1) <= 0).any():
            raise ValueError("p must not be all zero")
    mean = np.average(z, axis=-1, weights=p)
    dev = z - mean[..., None]
    var = np.average(dev**2, axis=-1, weights=p)
    if np.any(var <= (10 * np.finfo(float).eps * np.abs(z).max(axis=-1)) ** 2):
        raise ValueError("z has zero variance")
    skew = np.average(dev**3, axis=-1, weights=p) / var**1.5
    kurt = np.average(dev**4, axis=-1, weights=p) / var**2 - 3
    if z.ndim == 1:
        return float(mean), float(var), float(skew), float(kurt)
    return mean, var, skew, kurt
""",
    "fit_gaussian": """
def fit_gaussian(Z, p=None):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or len(Z) == 0 or not np.isfinite(Z).all():
        raise ValueError("Z must be a finite array of shape (n, k), n >= 1")
    if p is not None:
        p = np.asarray(p, dtype=float)
        if p.shape != (len(Z),) or not np.isfinite(p).all() or (p < 0).any() or p.sum() <= 0:
            raise ValueError("p must have shape (n,), be >= 0 and not all zero")
    mean = np.average(Z, axis=0, weights=p)
    cov = np.cov(Z.T, aweights=p, bias=True).reshape(Z.shape[1], Z.shape[1])
    return mean, cov
""",
    "ellipse_axes": """
def ellipse_axes(cov):
    c = np.asarray(cov, dtype=float)
    if c.shape != (2, 2) or not np.isfinite(c).all():
        raise ValueError("cov must be a finite 2 x 2 matrix")
    scale = np.abs(c).max()
    if abs(c[0, 1] - c[1, 0]) > 1e-9 * scale:
        raise ValueError("cov must be symmetric")
    lam, vec = np.linalg.eigh(c)
    if lam[0] < -1e-10 * scale:
        raise ValueError("cov must be positive semi-definite")
    if lam[1] - lam[0] <= 1e-12 * max(scale, 1e-300):
        angle = 0.0  # a circle: every direction is an axis
    else:
        angle = math.atan2(vec[1, 1], vec[0, 1])
        if angle <= -math.pi / 2:
            angle += math.pi
        elif angle > math.pi / 2:
            angle -= math.pi
    return np.sqrt(np.clip(lam[::-1], 0.0, None)), angle
""",
    "sample_normal": """
def sample_normal(var, size=None, rng=None, method="exact"):
    if method not in ("exact", "sum12"):
        raise ValueError("method must be 'exact' or 'sum12'")
    v = np.asarray(var, dtype=float)
    if not np.isfinite(v).all() or (v < 0).any():
        raise ValueError("var must be finite and >= 0")
    std = np.sqrt(v)
    if size is not None:
        shape = (size,) if isinstance(size, int) else tuple(size)
        try:
            std = np.broadcast_to(std, shape)
        except ValueError:
            raise ValueError("var must broadcast to size") from None
    shape = std.shape
    rng = np.random.default_rng() if rng is None else rng
    if method == "exact":
        x = rng.normal(0.0, std)
    else:
        x = 0.5 * np.sum(rng.uniform(-std, std, size=(12,) + shape), axis=0)
    return float(x) if np.ndim(x) == 0 else x
""",
    "sample_rejection": """
def sample_rejection(f, b, f_max, size=None, rng=None):
    if not callable(f) or not b > 0 or not f_max > 0:
        raise ValueError("f must be callable, b > 0 and f_max > 0")
    rng = np.random.default_rng() if rng is None else rng
    n = 1 if size is None else math.prod(np.atleast_1d(size).tolist())
    out = []
    while len(out) < n:  # one candidate at a time, as the slide writes it
        x = rng.uniform(-b, b)
        y = rng.uniform(0.0, f_max)
        fx = float(f(x))
        if fx > f_max:
            raise ValueError("f_max must bound f on [-b, b]")
        if y <= fx:
            out.append(x)
    return out[0] if size is None else np.array(out).reshape(size)
""",
    "transform_linear": """
def transform_linear(mean, cov, A, b=None):
    m, c, a = (np.asarray(x, dtype=float) for x in (mean, cov, A))
    if m.ndim != 1 or m.size == 0 or c.shape != (m.size, m.size):
        raise ValueError("mean must have shape (k,) and cov (k, k)")
    if a.ndim != 2 or a.shape[1] != m.size:
        raise ValueError("A must have shape (m, k)")
    off = np.zeros(len(a)) if b is None else np.asarray(b, dtype=float)
    if off.shape != (len(a),):
        raise ValueError("b must have shape (m,)")
    if not all(np.isfinite(x).all() for x in (m, c, a, off)):
        raise ValueError("inputs must be finite")
    if not np.allclose(c, c.T):
        raise ValueError("cov must be symmetric")
    lam = np.linalg.eigvalsh(c)
    if lam[0] < -1e-10 * np.abs(lam).max():
        raise ValueError("cov must be positive semi-definite")
    return np.einsum("ij,j->i", a, m) + off, np.einsum("ij,jk,lk->il", a, c, a)
""",
    "fusion_weight": """
def fusion_weight(Z):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 2 or len(Z) < 2 or not np.isfinite(Z).all():
        raise ValueError("Z must be a finite array of shape (n, 2), n >= 2")
    cov = np.cov(Z.T, bias=True)
    # the variance of the difference z1 - z2, and the minimum of the parabola v(w)
    spread = np.var(Z[:, 0] - Z[:, 1])
    if spread <= 1e-12 * np.trace(cov):
        raise ValueError("z1 - z2 has no spread")
    w = 1 - (cov[0, 0] - cov[0, 1]) / spread
    a = np.array([w, 1 - w])
    return float(w), float(max(a @ cov @ a, 0.0))
""",
}

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"alternatives": ALTERNATIVES}
