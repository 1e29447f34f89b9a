"""The bank of assignment 01_sensors (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "01_sensors"

WRONG = Bank(ASSIGNMENT)
WRONG += [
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
        hint="round trip",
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
        hint="kelvin",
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
        hint="must not use the robotsense library",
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
        hint="x4 decoding",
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
        hint="direction is reversed",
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
        hint="do not guess",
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
        hint="active and passive are swapped",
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
        hint="absolute error",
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
        hint="ddof=0",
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
        hint="not by the variance",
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

WRONG += [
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
        hint="the parameters must be",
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
        hint="returned: a list",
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
        hint="got 'list'",
    ),
]
