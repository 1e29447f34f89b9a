"""The bank of plausible wrong implementations of the graded functions.

For each assignment, a list of :class:`Wrong` entries ``(label, function, source,
catches)``: the source of a whole solution cell (``def function(...)``, as a student would
write it, using only numpy and math) with one typical mistake, and the grade_id of the
test cell that must catch it. ``tests/test_assignment_NN_*.py`` puts each source into the
solution cell of a copy of the release notebook (the other cells hold the correct
solutions), autogrades all of them in one nbgrader run, and checks that every variant
loses points and that the named cell scores below its maximum.

``HINTS`` gives, for the mistakes a test cell recognises, a piece of the hint the student
must see in that cell's output.
"""

from __future__ import annotations

from typing import NamedTuple


class Wrong(NamedTuple):
    label: str
    function: str
    source: str
    catches: str


# ----------------------------------------------------------------------------- 01_sensors
SENSORS: list[Wrong] = [
    Wrong(
        "time of flight not halved",
        "tof_distance",
        """
def tof_distance(t, speed):
    t = np.asarray(t, dtype=float)
    speed = np.asarray(speed, dtype=float)
    if np.any(t < 0) or np.any(speed <= 0):
        raise ValueError("t must be >= 0 and speed > 0")
    d = speed * t
    return float(d) if d.ndim == 0 else d
""",
        "tof_distance_tests",
    ),
    Wrong(
        "negative time of flight accepted",
        "tof_distance",
        """
def tof_distance(t, speed):
    d = np.asarray(speed, dtype=float) * np.asarray(t, dtype=float) / 2
    return float(d) if d.ndim == 0 else d
""",
        "tof_distance_hidden_tests",
    ),
    Wrong(
        "temperature converted to kelvin",
        "speed_of_sound",
        """
def speed_of_sound(temp_c):
    temp = np.asarray(temp_c, dtype=float)
    if np.any(temp <= -273.15):
        raise ValueError("temp_c must be above absolute zero")
    c = 331.3 + 0.606 * (temp + 273.15)
    return float(c) if c.ndim == 0 else c
""",
        "speed_of_sound_tests",
    ),
    Wrong(
        "speed of sound taken from the library",
        "speed_of_sound",
        """
def speed_of_sound(temp_c):
    from robotsense.sensors import speed_of_sound as library_speed
    return library_speed(temp_c)
""",
        "speed_of_sound_hidden_tests",
    ),
    Wrong(
        "only rising edges of channel A counted",
        "quadrature_decode",
        """
def quadrature_decode(a, b):
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError("a and b must be 1-D and of the same length")
    if np.any((a != 0) & (a != 1)) or np.any((b != 0) & (b != 1)):
        raise ValueError("a and b must hold only 0 and 1")
    count = 0
    for k in range(1, len(a)):
        if a[k - 1] == 0 and a[k] == 1:
            count += 1 if b[k] == 0 else -1
    return count, 0
""",
        "quadrature_decode_tests",
    ),
    Wrong(
        "direction reversed",
        "quadrature_decode",
        """
def quadrature_decode(a, b):
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError("a and b must be 1-D and of the same length")
    if np.any((a != 0) & (a != 1)) or np.any((b != 0) & (b != 1)):
        raise ValueError("a and b must hold only 0 and 1")
    state = np.where(a == 1, np.where(b == 1, 2, 1), np.where(b == 1, 3, 0))
    step = np.diff(state) % 4
    return int(np.sum(step == 3) - np.sum(step == 1)), int(np.sum(step == 2))
""",
        "quadrature_decode_tests",
    ),
    Wrong(
        "invalid steps guessed as two counts, not counted as errors",
        "quadrature_decode",
        """
def quadrature_decode(a, b):
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError("a and b must be 1-D and of the same length")
    if np.any((a != 0) & (a != 1)) or np.any((b != 0) & (b != 1)):
        raise ValueError("a and b must hold only 0 and 1")
    state = np.where(a == 1, np.where(b == 1, 2, 1), np.where(b == 1, 3, 0))
    step = np.diff(state) % 4
    count = np.sum(step == 1) - np.sum(step == 3) + 2 * np.sum(step == 2)
    return int(count), 0
""",
        "quadrature_decode_tests",
    ),
    Wrong(
        "active and passive swapped",
        "classify_sensor",
        """
def classify_sensor(name):
    table = {
        "infrared proximity": ("exteroceptive", "passive"),
        "sonar": ("exteroceptive", "passive"),
        "lidar": ("exteroceptive", "passive"),
        "structured-light depth camera": ("exteroceptive", "passive"),
        "radar": ("exteroceptive", "passive"),
        "camera": ("exteroceptive", "active"),
        "microphone": ("exteroceptive", "active"),
        "ambient light": ("exteroceptive", "active"),
        "thermometer": ("exteroceptive", "active"),
        "compass": ("exteroceptive", "active"),
        "gps": ("exteroceptive", "active"),
        "bump switch": ("exteroceptive", "active"),
        "wheel encoder": ("proprioceptive", "passive"),
        "accelerometer": ("proprioceptive", "active"),
        "gyroscope": ("proprioceptive", "active"),
        "speedometer": ("proprioceptive", "passive"),
        "battery level": ("proprioceptive", "active"),
    }
    if not isinstance(name, str) or " ".join(name.lower().split()) not in table:
        raise ValueError(f"unknown sensor {name!r}")
    return table[" ".join(name.lower().split())]
""",
        "classify_sensor_tests",
    ),
    Wrong(
        "sensor names matched case-sensitively",
        "classify_sensor",
        """
def classify_sensor(name):
    table = {
        "infrared proximity": ("exteroceptive", "active"),
        "sonar": ("exteroceptive", "active"),
        "lidar": ("exteroceptive", "active"),
        "structured-light depth camera": ("exteroceptive", "active"),
        "radar": ("exteroceptive", "active"),
        "camera": ("exteroceptive", "passive"),
        "microphone": ("exteroceptive", "passive"),
        "ambient light": ("exteroceptive", "passive"),
        "thermometer": ("exteroceptive", "passive"),
        "compass": ("exteroceptive", "passive"),
        "gps": ("exteroceptive", "passive"),
        "bump switch": ("exteroceptive", "passive"),
        "wheel encoder": ("proprioceptive", "active"),
        "accelerometer": ("proprioceptive", "passive"),
        "gyroscope": ("proprioceptive", "passive"),
        "speedometer": ("proprioceptive", "active"),
        "battery level": ("proprioceptive", "passive"),
    }
    if name not in table:
        raise ValueError(f"unknown sensor {name!r}")
    return table[name]
""",
        "classify_sensor_hidden_tests",
    ),
    Wrong(
        "accuracy without the absolute error",
        "accuracy",
        """
def accuracy(measured, true):
    m = np.asarray(measured, dtype=float)
    v = np.asarray(true, dtype=float)
    if np.any(v == 0):
        raise ValueError("true must be != 0")
    acc = 1 - (m - v) / v
    return float(acc) if acc.ndim == 0 else acc
""",
        "accuracy_tests",
    ),
    Wrong(
        "accuracy divides by v, not |v| (negative true values)",
        "accuracy",
        """
def accuracy(measured, true):
    m = np.asarray(measured, dtype=float)
    v = np.asarray(true, dtype=float)
    if np.any(v == 0):
        raise ValueError("true must be != 0")
    acc = 1 - np.abs(m - v) / v
    return float(acc) if acc.ndim == 0 else acc
""",
        "accuracy_hidden_tests",
    ),
    Wrong(
        "sample standard deviation (ddof=1) where the population one is specified",
        "precision",
        """
def precision(readings, value_range, axis=-1):
    z = np.asarray(readings, dtype=float)
    if np.any(np.asarray(value_range) <= 0) or z.ndim == 0 or z.shape[axis] < 2:
        raise ValueError("need value_range > 0 and at least 2 readings")
    with np.errstate(divide="ignore"):
        p = value_range / np.std(z, axis=axis, ddof=1)
    return float(p) if np.ndim(p) == 0 else p
""",
        "precision_tests",
    ),
    Wrong(
        "variance for standard deviation",
        "precision",
        """
def precision(readings, value_range, axis=-1):
    z = np.asarray(readings, dtype=float)
    if np.any(np.asarray(value_range) <= 0) or z.ndim == 0 or z.shape[axis] < 2:
        raise ValueError("need value_range > 0 and at least 2 readings")
    with np.errstate(divide="ignore"):
        p = value_range / np.var(z, axis=axis)
    return float(p) if np.ndim(p) == 0 else p
""",
        "precision_tests",
    ),
    Wrong(
        "precision ignores the axis (one sigma over all readings)",
        "precision",
        """
def precision(readings, value_range, axis=-1):
    z = np.asarray(readings, dtype=float)
    if np.any(np.asarray(value_range) <= 0) or z.ndim == 0 or z.shape[axis] < 2:
        raise ValueError("need value_range > 0 and at least 2 readings")
    sigma = math.sqrt(np.mean((z - np.mean(z)) ** 2))
    p = np.asarray(value_range, dtype=float) / sigma if sigma > 0 else math.inf
    return float(p) if np.ndim(p) == 0 else p
""",
        "precision_hidden_tests",
    ),
]

SENSORS += [
    # mistakes that only the visible tests' checks of the parameters and of the type of the
    # result catch (issue 12: a renamed parameter, a list where an array is expected)
    Wrong(
        "speed_of_sound with a renamed parameter (temp, not temp_c)",
        "speed_of_sound",
        """
def speed_of_sound(temp):
    t = np.asarray(temp, dtype=float)
    if np.any(~(t > -273.15)):
        raise ValueError("temp must be above absolute zero, -273.15 °C")
    c = 331.3 + 0.606 * t
    return float(c) if c.ndim == 0 else c
""",
        "speed_of_sound_tests",
    ),
    Wrong(
        "classify_sensor returns a list, not a tuple",
        "classify_sensor",
        """
def classify_sensor(name):
    table = {
        "infrared proximity": ["exteroceptive", "active"],
        "sonar": ["exteroceptive", "active"],
        "lidar": ["exteroceptive", "active"],
        "structured-light depth camera": ["exteroceptive", "active"],
        "radar": ["exteroceptive", "active"],
        "camera": ["exteroceptive", "passive"],
        "microphone": ["exteroceptive", "passive"],
        "ambient light": ["exteroceptive", "passive"],
        "thermometer": ["exteroceptive", "passive"],
        "compass": ["exteroceptive", "passive"],
        "gps": ["exteroceptive", "passive"],
        "bump switch": ["exteroceptive", "passive"],
        "wheel encoder": ["proprioceptive", "active"],
        "accelerometer": ["proprioceptive", "passive"],
        "gyroscope": ["proprioceptive", "passive"],
        "speedometer": ["proprioceptive", "active"],
        "battery level": ["proprioceptive", "passive"],
    }
    if not isinstance(name, str) or " ".join(name.lower().split()) not in table:
        raise ValueError(f"name must be a known sensor (got {name!r})")
    return table[" ".join(name.lower().split())]
""",
        "classify_sensor_tests",
    ),
    Wrong(
        "precision returns a list for several rows",
        "precision",
        """
def precision(readings, value_range, axis=-1):
    z = np.asarray(readings, dtype=float)
    if np.any(np.asarray(value_range) <= 0) or z.ndim == 0 or z.shape[axis] < 2:
        raise ValueError("value_range must be > 0 and readings hold at least 2 values")
    with np.errstate(divide="ignore"):
        p = value_range / np.std(z, axis=axis)
    return float(p) if np.ndim(p) == 0 else p.tolist()
""",
        "precision_tests",
    ),
]

# ----------------------------------------------------------------------------- 02_calibration
CALIBRATION: list[Wrong] = [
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

CALIBRATION += [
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

BANK: dict[str, list[Wrong]] = {"01_sensors": SENSORS, "02_calibration": CALIBRATION}

#: Label -> a piece of the hint the catching cell must print (for mistakes it recognises).
HINTS: dict[str, str] = {
    "time of flight not halved": "round trip",
    "temperature converted to kelvin": "kelvin",
    "only rising edges of channel A counted": "x4 decoding",
    "direction reversed": "direction is reversed",
    "invalid steps guessed as two counts, not counted as errors": "do not guess",
    "active and passive swapped": "active and passive are swapped",
    "accuracy without the absolute error": "absolute error",
    "sample standard deviation (ddof=1) where the population one is specified": "ddof=0",
    "variance for standard deviation": "not by the variance",
    "speed of sound taken from the library": "must not use the robotsense library",
    "speed_of_sound with a renamed parameter (temp, not temp_c)": "the parameters must be",
    "classify_sensor returns a list, not a tuple": "got 'list'",
    "precision returns a list for several rows": "got 'list'",
    "infrared fit with 1/d instead of 1/d**2": "1/d**2, not 1/d",
    "infrared fit without the offset": "fit the offset c",
    "infrared fit taken from the library": "must not use the robotsense library",
    "inverse model with the wrong square (no square root)": "square root",
    "offset not subtracted before inverting": "subtract the offset",
    "readings below the offset give nan, not inf": "return inf",
    "sample standard deviation in each window": "ddof=0",
    "last window half-open: the largest distance is lost": "last window is closed",
    "sonar time of flight not halved": "speed / 2",
    "air temperature in kelvin": "kelvin",
    "infrared_distance returns a 0-d array for a scalar reading": "got 'numpy array'",
    "windowed_range_model returns lists, not arrays": "got 'list'",
    "usable range judged by the mean error (bias) only": "the mean error (the bias) alone",
    "usable range judged by the spread of the estimates only (bias ignored)": "misses a bias",
    "usable range from the first to the last usable distance (gaps ignored)": "consecutive",
}


def _load_assignment_banks() -> None:
    """Merge the banks of later assignments, one module ``wrong_NN_topic.py`` each.

    Such a module defines ``ASSIGNMENT`` (e.g. ``"03_gaussians"``), ``WRONG`` (a list of
    :class:`Wrong`) and ``HINTS`` (label -> piece of the hint), so that assignments can be
    added without editing this file.
    """
    import importlib
    from pathlib import Path

    for path in sorted(Path(__file__).parent.glob("wrong_[0-9][0-9]_*.py")):
        module = importlib.import_module(path.stem)
        if module.ASSIGNMENT in BANK:
            raise ValueError(f"{path.name}: assignment {module.ASSIGNMENT} is already in the bank")
        BANK[module.ASSIGNMENT] = list(module.WRONG)
        HINTS.update(module.HINTS)


_load_assignment_banks()
