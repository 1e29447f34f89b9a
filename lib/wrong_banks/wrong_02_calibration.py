"""The bank of assignment 02_calibration (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "02_calibration"

WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "infrared fit with 1/d instead of 1/d**2",
        "fit_infrared",
        """
def fit_infrared(d, reading):
    d = np.asarray(d, dtype=float).ravel()
    reading = np.asarray(reading, dtype=float).ravel()
    if d.shape != reading.shape or d.size < 2 or np.any(d <= 0):
        raise ValueError("bad calibration data")
    design = np.column_stack([1 / d, np.ones_like(d)])
    (a, c), *_ = np.linalg.lstsq(design, reading, rcond=None)
    return float(a), float(c)
""",
        "fit_infrared_tests",
        hint="1/d**2, not 1/d",
    ),
    Wrong(
        "infrared fit without the offset",
        "fit_infrared",
        """
def fit_infrared(d, reading):
    d = np.asarray(d, dtype=float).ravel()
    reading = np.asarray(reading, dtype=float).ravel()
    if d.shape != reading.shape or d.size < 2 or np.any(d <= 0):
        raise ValueError("bad calibration data")
    x = 1 / d**2
    a = np.sum(x * reading) / np.sum(x * x)
    return float(a), 0.0
""",
        "fit_infrared_tests",
        hint="fit the offset c",
    ),
    Wrong(
        "infrared fit taken from the library",
        "fit_infrared",
        """
def fit_infrared(d, reading):
    fit = calibration.fit_infrared(d, reading)
    return fit.a, fit.c
""",
        "fit_infrared_hidden_tests",
        hint="must not use the robotsense library",
    ),
    Wrong(
        "inverse model with the wrong square (no square root)",
        "infrared_distance",
        """
def infrared_distance(reading, fit):
    a, c = fit
    if a <= 0:
        raise ValueError("a must be > 0")
    excess = np.asarray(reading, dtype=float) - c
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(excess > 0, a / excess, np.inf)
    return float(d) if d.ndim == 0 else d
""",
        "infrared_distance_tests",
        hint="square root",
    ),
    Wrong(
        "offset not subtracted before inverting",
        "infrared_distance",
        """
def infrared_distance(reading, fit):
    a, c = fit
    if a <= 0:
        raise ValueError("a must be > 0")
    r = np.asarray(reading, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(r > c, np.sqrt(a / r), np.inf)
    return float(d) if d.ndim == 0 else d
""",
        "infrared_distance_tests",
        hint="subtract the offset",
    ),
    Wrong(
        "readings below the offset give nan, not inf",
        "infrared_distance",
        """
def infrared_distance(reading, fit):
    a, c = fit
    if a <= 0:
        raise ValueError("a must be > 0")
    d = np.sqrt(a / (np.asarray(reading, dtype=float) - c))
    return float(d) if d.ndim == 0 else d
""",
        "infrared_distance_hidden_tests",
        hint="return inf",
    ),
    Wrong(
        "sample standard deviation in each window",
        "windowed_range_model",
        """
def windowed_range_model(d, z, width, lo=None, hi=None):
    d = np.asarray(d, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if d.shape != z.shape or d.size == 0 or not width > 0:
        raise ValueError("bad input")
    lo = d.min() if lo is None else lo
    hi = d.max() if hi is None else hi
    if lo > hi:
        raise ValueError("lo must be <= hi")
    n = max(1, math.ceil((hi - lo) / width))
    edges = lo + width * np.arange(n + 1)
    mean, std, count = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=int)
    for k in range(n):
        last = k == n - 1
        inside = (d >= edges[k]) & ((d <= edges[k + 1]) if last else (d < edges[k + 1]))
        count[k] = inside.sum()
        if count[k] > 0:
            mean[k] = z[inside].mean()
            std[k] = z[inside].std(ddof=1) if count[k] > 1 else np.nan
    return edges, (edges[:-1] + edges[1:]) / 2, mean, std, count
""",
        "windowed_range_model_tests",
        hint="ddof=0",
    ),
    Wrong(
        "last window half-open: the largest distance is lost",
        "windowed_range_model",
        """
def windowed_range_model(d, z, width, lo=None, hi=None):
    d = np.asarray(d, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if d.shape != z.shape or d.size == 0 or not width > 0:
        raise ValueError("bad input")
    lo = d.min() if lo is None else lo
    hi = d.max() if hi is None else hi
    if lo > hi:
        raise ValueError("lo must be <= hi")
    n = max(1, math.ceil((hi - lo) / width))
    edges = lo + width * np.arange(n + 1)
    mean, std, count = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=int)
    for k in range(n):
        inside = (d >= edges[k]) & (d < edges[k + 1])
        count[k] = inside.sum()
        if count[k] > 0:
            mean[k] = z[inside].mean()
            std[k] = z[inside].std()
    return edges, (edges[:-1] + edges[1:]) / 2, mean, std, count
""",
        "windowed_range_model_tests",
        hint="last window is closed",
    ),
    Wrong(
        "one window too many (n = floor((hi - lo) / width) + 1)",
        "windowed_range_model",
        """
def windowed_range_model(d, z, width, lo=None, hi=None):
    d = np.asarray(d, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if d.shape != z.shape or d.size == 0 or not width > 0:
        raise ValueError("bad input")
    lo = d.min() if lo is None else lo
    hi = d.max() if hi is None else hi
    if lo > hi:
        raise ValueError("lo must be <= hi")
    n = int((hi - lo) // width) + 1
    edges = lo + width * np.arange(n + 1)
    mean, std, count = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=int)
    for k in range(n):
        last = k == n - 1
        inside = (d >= edges[k]) & ((d <= edges[k + 1]) if last else (d < edges[k + 1]))
        count[k] = inside.sum()
        if count[k] > 0:
            mean[k] = z[inside].mean()
            std[k] = z[inside].std()
    return edges, (edges[:-1] + edges[1:]) / 2, mean, std, count
""",
        "windowed_range_model_tests",
    ),
    Wrong(
        "empty windows reported as 0 instead of nan",
        "windowed_range_model",
        """
def windowed_range_model(d, z, width, lo=None, hi=None):
    d = np.asarray(d, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if d.shape != z.shape or d.size == 0 or not width > 0:
        raise ValueError("bad input")
    lo = d.min() if lo is None else lo
    hi = d.max() if hi is None else hi
    if lo > hi:
        raise ValueError("lo must be <= hi")
    n = max(1, math.ceil((hi - lo) / width))
    edges = lo + width * np.arange(n + 1)
    mean, std, count = np.zeros(n), np.zeros(n), np.zeros(n, dtype=int)
    for k in range(n):
        last = k == n - 1
        inside = (d >= edges[k]) & ((d <= edges[k + 1]) if last else (d < edges[k + 1]))
        count[k] = inside.sum()
        if count[k] > 0:
            mean[k] = z[inside].mean()
            std[k] = z[inside].std()
    return edges, (edges[:-1] + edges[1:]) / 2, mean, std, count
""",
        "windowed_range_model_hidden_tests",
    ),
    Wrong(
        "sonar time of flight not halved",
        "fit_sonar",
        """
def fit_sonar(tof, d_true):
    t = np.asarray(tof, dtype=float).ravel()
    d = np.asarray(d_true, dtype=float).ravel()
    if t.shape != d.shape or t.size < 2 or np.any(t < 0):
        raise ValueError("bad calibration data")
    design = np.column_stack([t, np.ones_like(t)])
    (speed, offset), *_ = np.linalg.lstsq(design, d, rcond=None)
    return float(speed), float(offset)
""",
        "fit_sonar_tests",
        hint="speed / 2",
    ),
    Wrong(
        "air temperature in kelvin",
        "air_temperature",
        """
def air_temperature(speed):
    v = np.asarray(speed, dtype=float)
    if np.any(v <= 0):
        raise ValueError("speed must be > 0")
    temp = (v - 331.3) / 0.606 + 273.15
    if np.any(temp <= 0):
        raise ValueError("below absolute zero")
    return float(temp) if temp.ndim == 0 else temp
""",
        "air_temperature_tests",
        hint="kelvin",
    ),
    Wrong(
        "air temperature below absolute zero accepted",
        "air_temperature",
        """
def air_temperature(speed):
    v = np.asarray(speed, dtype=float)
    if np.any(v <= 0):
        raise ValueError("speed must be > 0")
    temp = (v - 331.3) / 0.606
    return float(temp) if temp.ndim == 0 else temp
""",
        "air_temperature_hidden_tests",
    ),
]

WRONG += [
    Wrong(
        "infrared_distance returns a 0-d array for a scalar reading",
        "infrared_distance",
        """
def infrared_distance(reading, fit):
    a, c = fit
    if a <= 0:
        raise ValueError("a must be > 0")
    excess = np.asarray(reading, dtype=float) - c
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(excess > 0, np.sqrt(a / excess), np.inf)
""",
        "infrared_distance_tests",
        hint="returned: a numpy array",
    ),
    Wrong(
        "windowed_range_model returns lists, not arrays",
        "windowed_range_model",
        """
def windowed_range_model(d, z, width, lo=None, hi=None):
    d = np.asarray(d, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if d.shape != z.shape or d.size == 0 or not width > 0:
        raise ValueError("bad input")
    lo = d.min() if lo is None else lo
    hi = d.max() if hi is None else hi
    if lo > hi:
        raise ValueError("lo must be <= hi")
    n = max(1, math.ceil((hi - lo) / width))
    edges = [lo + width * k for k in range(n + 1)]
    centres, mean, std, count = [], [], [], []
    for k in range(n):
        last = k == n - 1
        inside = (d >= edges[k]) & ((d <= edges[k + 1]) if last else (d < edges[k + 1]))
        centres.append((edges[k] + edges[k + 1]) / 2)
        count.append(int(inside.sum()))
        mean.append(float(z[inside].mean()) if inside.any() else math.nan)
        std.append(float(z[inside].std()) if inside.any() else math.nan)
    return edges, centres, mean, std, count
""",
        "windowed_range_model_tests",
        hint="returned: a tuple (list",
    ),
    Wrong(
        "usable range judged by the mean error (bias) only",
        "usable_range",
        """
def usable_range(d, readings, fit, max_error):
    d = np.asarray(d, dtype=float)
    r = np.asarray(readings, dtype=float)
    if d.ndim != 1 or d.size == 0 or np.any(d <= 0) or np.any(np.diff(d) <= 0):
        raise ValueError("d must be 1-D, > 0 and increasing")
    if r.ndim != 2 or r.shape[0] != d.size or r.shape[1] < 1:
        raise ValueError("readings must have shape (m, n)")
    a, c = fit
    if a <= 0 or max_error <= 0:
        raise ValueError("a and max_error must be > 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where(r > c, np.sqrt(a / (r - c)), np.inf)
    ok = np.abs(np.mean(est - d[:, None], axis=1)) <= max_error
    best, best_length, start = None, 0, None
    for i, good in enumerate(list(ok) + [False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start > best_length:
                best, best_length = start, i - start
            start = None
    if best is None:
        return math.nan, math.nan
    return float(d[best]), float(d[best + best_length - 1])
""",
        "usable_range_tests",
        hint="the mean error (the bias) alone",
    ),
    Wrong(
        "usable range judged by the spread of the estimates only (bias ignored)",
        "usable_range",
        """
def usable_range(d, readings, fit, max_error):
    d = np.asarray(d, dtype=float)
    r = np.asarray(readings, dtype=float)
    if d.ndim != 1 or d.size == 0 or np.any(d <= 0) or np.any(np.diff(d) <= 0):
        raise ValueError("d must be 1-D, > 0 and increasing")
    if r.ndim != 2 or r.shape[0] != d.size or r.shape[1] < 1:
        raise ValueError("readings must have shape (m, n)")
    a, c = fit
    if a <= 0 or max_error <= 0:
        raise ValueError("a and max_error must be > 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where(r > c, np.sqrt(a / (r - c)), np.inf)
    ok = np.std(est, axis=1) <= max_error
    best, best_length, start = None, 0, None
    for i, good in enumerate(list(ok) + [False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start > best_length:
                best, best_length = start, i - start
            start = None
    if best is None:
        return math.nan, math.nan
    return float(d[best]), float(d[best + best_length - 1])
""",
        "usable_range_tests",
        hint="misses a bias",
    ),
    Wrong(
        "usable range from the first to the last usable distance (gaps ignored)",
        "usable_range",
        """
def usable_range(d, readings, fit, max_error):
    d = np.asarray(d, dtype=float)
    r = np.asarray(readings, dtype=float)
    if d.ndim != 1 or d.size == 0 or np.any(d <= 0) or np.any(np.diff(d) <= 0):
        raise ValueError("d must be 1-D, > 0 and increasing")
    if r.ndim != 2 or r.shape[0] != d.size or r.shape[1] < 1:
        raise ValueError("readings must have shape (m, n)")
    a, c = fit
    if a <= 0 or max_error <= 0:
        raise ValueError("a and max_error must be > 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where(r > c, np.sqrt(a / (r - c)), np.inf)
    ok = np.sqrt(np.mean((est - d[:, None]) ** 2, axis=1)) <= max_error
    if not ok.any():
        return math.nan, math.nan
    return float(d[ok][0]), float(d[ok][-1])
""",
        "usable_range_tests",
        hint="consecutive",
    ),
    Wrong(
        "usable range: of equally long runs the farthest",
        "usable_range",
        """
def usable_range(d, readings, fit, max_error):
    d = np.asarray(d, dtype=float)
    r = np.asarray(readings, dtype=float)
    if d.ndim != 1 or d.size == 0 or np.any(d <= 0) or np.any(np.diff(d) <= 0):
        raise ValueError("d must be 1-D, > 0 and increasing")
    if r.ndim != 2 or r.shape[0] != d.size or r.shape[1] < 1:
        raise ValueError("readings must have shape (m, n)")
    a, c = fit
    if a <= 0 or max_error <= 0:
        raise ValueError("a and max_error must be > 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.where(r > c, np.sqrt(a / (r - c)), np.inf)
    ok = np.sqrt(np.mean((est - d[:, None]) ** 2, axis=1)) <= max_error
    best, best_length, start = None, 0, None
    for i, good in enumerate(list(ok) + [False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start >= best_length:
                best, best_length = start, i - start
            start = None
    if best is None:
        return math.nan, math.nan
    return float(d[best]), float(d[best + best_length - 1])
""",
        "usable_range_hidden_tests",
    ),
]


# ----------------------------------------------------------------------------- right ones
#: infrared_distance without np.errstate: right values, but numpy warns (divide by zero,
#: sqrt of a negative number) for readings at or below the offset.
WARNING_SOLUTION = """
def infrared_distance(reading, fit):
    a, c = fit
    if not a > 0:
        raise ValueError("a must be > 0")
    excess = np.asarray(reading, dtype=float) - c
    d = np.where(excess > 0, np.sqrt(a / excess), np.inf)
    return float(d) if d.ndim == 0 else d
"""

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"warns": {"infrared_distance": WARNING_SOLUTION}}
