"""Sensors: time of flight, sensor characteristics, encoders and simulated sensors.

Chapter 1 of the book, "Perception and sensors" (formulas: the book page "Notation and
conventions", "Sensors"):

- time of flight ``d = v t / 2`` and the speed of sound ``c(T) = 331.3 + 0.606 T``;
- sensor characteristics: accuracy, precision, dynamic range (Siegwart, Nourbakhsh &
  Scaramuzza 2011, chapter 4);
- quadrature encoders (chapter 1 of the book, "Shaft encoders");
- the classification of sensors (chapter 1 of the book, "Classifying sensors") and the
  three laser scanners of its section "Laser range finders (lidar)";
- simulated infrared proximity and sonar sensors with known ground truth, the data
  sets of chapter 2 of the book, "Calibration" (Prorok et al. 2010, Fig. 5).

Units are SI (metres, seconds, radians; temperatures in °C). Functions broadcast over
their array arguments; scalars in give ``float`` out.
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import (
    as_array,
    as_rng,
    broadcast,
    require_nonnegative,
    require_positive,
    scalar_or_array,
)

__all__ = [
    "ABSOLUTE_ZERO_C",
    "GRAY",
    "LIDARS",
    "SENSOR_CLASSES",
    "SPEED_OF_LIGHT",
    "SPEED_OF_SOUND_0C",
    "SPEED_OF_SOUND_SLOPE",
    "InfraredParams",
    "LidarSpec",
    "SonarParams",
    "accuracy",
    "classify_sensor",
    "dynamic_range",
    "encoder_angle",
    "precision",
    "quadrature_decode",
    "quadrature_signals",
    "simulate_infrared",
    "simulate_sonar",
    "sonar_ranges",
    "speed_of_sound",
    "tof_distance",
    "tof_time",
]

#: Speed of sound in dry air at 0 °C (m/s), of the linear model ``c(T) = 331.3 + 0.606 T``.
SPEED_OF_SOUND_0C = 331.3
#: Increase of the speed of sound per kelvin (m/s/°C) of the linear model.
SPEED_OF_SOUND_SLOPE = 0.606
#: Speed of light in vacuum (m/s, exact by the definition of the metre).
SPEED_OF_LIGHT = 299_792_458.0
#: Absolute zero in °C; temperatures must lie above it.
ABSOLUTE_ZERO_C = -273.15
#: Quadrature states (A, B) in the order of forward motion: position p has state GRAY[p % 4].
GRAY: tuple[tuple[int, int], ...] = ((0, 0), (1, 0), (1, 1), (0, 1))


# --------------------------------------------------------------------------- time of flight
def speed_of_sound(temp_c: ArrayLike) -> float | np.ndarray:
    r"""Speed of sound in air at temperature ``temp_c``.

    .. math:: c(T) = 331.3 + 0.606\,T \quad [\mathrm{m/s}], \; T \text{ in °C}

    The linear approximation of :math:`331.3\sqrt{1 + T/273.15}`, good to 0.2 %
    between -20 °C and 40 °C. At room temperature (20 °C) it gives 343.42 m/s, the
    usual round figure of 343 m/s.

    Parameters
    ----------
    temp_c : array_like
        Air temperature in °C, must be > -273.15 (absolute zero).

    Returns
    -------
    float or numpy.ndarray
        Speed in m/s.

    Raises
    ------
    ValueError
        If a temperature is not finite or not above absolute zero.

    References
    ----------
    The book page "Notation and conventions", "Sensors"; chapter 1 of the book,
    "Ultrasonic sensors (sonar)".
    """
    t = _check_temperature(temp_c, "temp_c")
    return scalar_or_array(SPEED_OF_SOUND_0C + SPEED_OF_SOUND_SLOPE * t)


def _check_temperature(temp_c: ArrayLike, name: str) -> np.ndarray:
    """``temp_c`` as a float array, or ValueError naming ``name`` unless every value is
    finite and above absolute zero."""
    t = as_array(temp_c, name)
    bad = ~(t > ABSOLUTE_ZERO_C)
    if bad.any():
        raise ValueError(
            f"{name} must be above absolute zero, > {ABSOLUTE_ZERO_C} °C (got {t[bad].flat[0]})"
        )
    return t


def tof_distance(t: ArrayLike, speed: ArrayLike) -> float | np.ndarray:
    r"""Distance to a target from the round-trip time of flight.

    .. math:: d = \frac{v\,t}{2}

    The signal travels to the target and back, so the path is :math:`2d`. Example:
    light needs 0.002 µs for the round trip to a target 30 cm away (a 60 cm path):
    ``tof_distance(2e-9, SPEED_OF_LIGHT)`` is 0.2998 m.

    Parameters
    ----------
    t : array_like
        Round-trip time of flight in s, must be >= 0.
    speed : array_like
        Propagation speed in m/s, must be > 0 (e.g. :func:`speed_of_sound`,
        :data:`SPEED_OF_LIGHT`). Broadcasts with ``t``.

    Returns
    -------
    float or numpy.ndarray
        Distance in m.

    Raises
    ------
    ValueError
        If ``t < 0`` or ``speed <= 0`` (or not finite).

    References
    ----------
    The book page "Notation and conventions", "Sensors"; chapter 1 of the book,
    "Measuring distance"; Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 4
    (time-of-flight ranging).
    """
    t_arr = require_nonnegative(t, "t")
    v = require_positive(speed, "speed")
    t_arr, v = broadcast(t=t_arr, speed=v)
    return scalar_or_array(v * t_arr / 2.0)


def tof_time(d: ArrayLike, speed: ArrayLike) -> float | np.ndarray:
    r"""Round-trip time of flight to a target at distance ``d`` (inverse of :func:`tof_distance`).

    .. math:: t = \frac{2d}{v}

    Parameters
    ----------
    d : array_like
        Distance in m, must be >= 0.
    speed : array_like
        Propagation speed in m/s, must be > 0.

    Returns
    -------
    float or numpy.ndarray
        Time in s.

    Raises
    ------
    ValueError
        If ``d < 0`` or ``speed <= 0``.

    References
    ----------
    The book page "Notation and conventions", "Sensors".
    """
    d_arr = require_nonnegative(d, "d")
    v = require_positive(speed, "speed")
    d_arr, v = broadcast(d=d_arr, speed=v)
    return scalar_or_array(2.0 * d_arr / v)


# --------------------------------------------------------------------------- characteristics
def accuracy(measured: ArrayLike, true: ArrayLike) -> float | np.ndarray:
    r"""Accuracy of a measurement: one minus the relative error.

    .. math:: \text{accuracy} = 1 - \frac{|m - v|}{|v|}

    1 is a perfect reading; it is negative when the error exceeds the true value.

    Parameters
    ----------
    measured : array_like
        Measured value(s) :math:`m`.
    true : array_like
        True value(s) :math:`v`, must be != 0. Broadcasts with ``measured``.

    Returns
    -------
    float or numpy.ndarray
        Dimensionless.

    Raises
    ------
    ValueError
        If ``true == 0`` or an input is not finite.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 4 (characterizing sensor
    performance); chapter 1 of the book, "Accuracy and precision".
    """
    m = as_array(measured, "measured")
    v = as_array(true, "true")
    if np.any(v == 0):
        raise ValueError("true must be != 0 (accuracy is relative to the true value)")
    m, v = broadcast(measured=m, true=v)
    return scalar_or_array(1.0 - np.abs(m - v) / np.abs(v))


def precision(readings: ArrayLike, value_range: ArrayLike, axis: int = -1) -> float | np.ndarray:
    r"""Precision of repeated readings: the measurement range over their spread.

    .. math:: \text{precision} = \frac{\text{range}}{\sigma}, \qquad
              \sigma = \sqrt{\tfrac1n \sum_i (z_i - \bar z)^2}

    with :math:`\sigma` the population standard deviation (``ddof=0``) of repeated
    readings of the same quantity. Readings without spread give ``inf``.

    Parameters
    ----------
    readings : array_like
        Repeated readings, at least 2 along ``axis``.
    value_range : array_like
        The sensor's measurement range (upper minus lower limit, same unit as the
        readings), must be > 0. Broadcasts with the result.
    axis : int, optional
        Axis of the repetitions (default the last).

    Returns
    -------
    float or numpy.ndarray
        Dimensionless; larger is more precise.

    Raises
    ------
    ValueError
        If ``value_range <= 0``, ``axis`` is out of range, fewer than 2 readings.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 4 (characterizing sensor
    performance: precision = range / σ); chapter 1 of the book, "Accuracy and precision".
    """
    z = as_array(readings, "readings")
    rng_ = require_positive(value_range, "value_range")
    if z.ndim == 0:
        raise ValueError("readings must be an array of repeated readings (got a scalar)")
    if not isinstance(axis, (int, np.integer)) or not -z.ndim <= axis < z.ndim:
        raise ValueError(f"axis must be an int in [-{z.ndim}, {z.ndim}) (got {axis!r})")
    ax = int(axis) % z.ndim
    if z.shape[ax] < 2:
        raise ValueError(f"readings must hold at least 2 values along axis (got {z.shape[ax]})")
    sigma = np.std(z, axis=ax)
    sigma, rng_ = broadcast(sigma=sigma, value_range=rng_)
    with np.errstate(divide="ignore"):
        out = np.where(sigma > 0, rng_ / np.where(sigma > 0, sigma, 1.0), np.inf)
    return scalar_or_array(out)


def dynamic_range(
    upper: ArrayLike, lower: ArrayLike, quantity: str = "power"
) -> tuple[float | np.ndarray, float | np.ndarray]:
    r"""Dynamic range of a sensor as a ratio and in decibels.

    .. math:: r = \frac{\text{upper}}{\text{lower}}, \qquad
              \text{dB} = 10 \log_{10} r \ (\text{power}) \quad\text{or}\quad
              20 \log_{10} r \ (\text{amplitude})

    Use ``"power"`` for power quantities (W, intensities) and ``"amplitude"`` for
    field quantities whose square is a power (voltage, current, sound pressure,
    distance readings): a ratio of 1000 is 30 dB of power or 60 dB of amplitude.

    Parameters
    ----------
    upper, lower : array_like
        Upper and lower limits of the input, ``0 < lower <= upper``.
    quantity : {"power", "amplitude"}

    Returns
    -------
    (ratio, decibels) : tuple of float or numpy.ndarray

    Raises
    ------
    ValueError
        If ``lower <= 0``, ``upper < lower`` or ``quantity`` is unknown.

    References
    ----------
    Siegwart, Nourbakhsh & Scaramuzza (2011), chapter 4 (characterizing sensor
    performance); Everett (1995); chapter 1 of the book, "Describing a sensor".
    """
    if quantity not in ("power", "amplitude"):
        raise ValueError(f"quantity must be 'power' or 'amplitude' (got {quantity!r})")
    hi = as_array(upper, "upper")
    lo = require_positive(lower, "lower")
    hi, lo = broadcast(upper=hi, lower=lo)
    bad = hi < lo
    if bad.any():
        raise ValueError(
            f"upper must be >= lower (got upper {hi[bad].flat[0]} < lower {lo[bad].flat[0]})"
        )
    ratio = hi / lo
    factor = 10.0 if quantity == "power" else 20.0
    return scalar_or_array(ratio), scalar_or_array(factor * np.log10(ratio))


# --------------------------------------------------------------------------- encoders
def _channel(x: ArrayLike, name: str) -> np.ndarray:
    """A 1-D channel of 0/1 samples as an int array."""
    arr = as_array(x, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence of samples (got shape {arr.shape})")
    bad = (arr != 0) & (arr != 1)
    if bad.any():
        raise ValueError(f"{name} values must be 0 or 1 (got {arr[bad][0]})")
    return arr.astype(np.int64)


def quadrature_decode(a: ArrayLike, b: ArrayLike) -> tuple[int, int]:
    r"""Decode the two channels of a quadrature encoder into a signed count (x4 decoding).

    The state :math:`(A, B)` runs through the Gray sequence
    ``00 -> 10 -> 11 -> 01 -> 00`` when the shaft turns forward (A leads B by 90°).
    With the state index :math:`s` (its position in that sequence, :data:`GRAY`), every
    pair of consecutive samples gives :math:`\Delta = (s_{k+1} - s_k) \bmod 4`:

    - 0: no change, counts 0;
    - 1: one step forward, +1;
    - 3: one step backward, −1;
    - 2: both channels changed at once; the direction is unknown (the encoder was
      sampled too slowly), so it counts as one **error** and 0 counts.

    Parameters
    ----------
    a, b : sequence of {0, 1}
        Samples of channel A and B, 1-D, of the same length.

    Returns
    -------
    (count, errors) : tuple of int
        Net count (edges; divide by 4·CPR for revolutions) and number of invalid steps.

    Raises
    ------
    ValueError
        If a channel is not 1-D, holds values other than 0/1, or the lengths differ.

    References
    ----------
    Chapter 1 of the book, "Shaft encoders"; Siegwart, Nourbakhsh & Scaramuzza (2011),
    chapter 4 (optical wheel encoders); the book page "Notation and conventions",
    "Sensors".
    """
    a_arr = _channel(a, "a")
    b_arr = _channel(b, "b")
    if a_arr.size != b_arr.size:
        raise ValueError(f"a and b must have the same length (got {a_arr.size} and {b_arr.size})")
    # index in GRAY: 00 -> 0, 10 -> 1, 11 -> 2, 01 -> 3
    state = np.array([[0, 3], [1, 2]])[a_arr, b_arr]
    step = np.diff(state) % 4
    count = int(np.sum(step == 1) - np.sum(step == 3))
    errors = int(np.sum(step == 2))
    return count, errors


def quadrature_signals(position: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    r"""Channel samples of a quadrature encoder at integer count positions.

    Inverse of :func:`quadrature_decode`: position :math:`p` (in counts, x4) has the
    state ``GRAY[p mod 4]`` with ``GRAY = [(0,0), (1,0), (1,1), (0,1)]``, so position 0
    is state 00 and ``quadrature_decode(*quadrature_signals(p)) == (p[-1] - p[0], 0)``.

    Parameters
    ----------
    position : sequence of int
        1-D integer positions; consecutive samples differ by at most 1 (an encoder
        sampled fast enough never skips a state).

    Returns
    -------
    (a, b) : tuple of numpy.ndarray of int
        Channel samples (0 or 1), same length as ``position``.

    Raises
    ------
    ValueError
        If ``position`` is not 1-D, not integer, or jumps by more than 1.

    References
    ----------
    Chapter 1 of the book, "Shaft encoders"; the book page "Notation and conventions",
    "Sensors".
    """
    p = as_array(position, "position")
    if p.ndim != 1:
        raise ValueError(f"position must be 1-D (got shape {p.shape})")
    if np.any(p != np.round(p)):
        raise ValueError("position must hold integers (counts)")
    p_int = p.astype(np.int64)
    jumps = np.abs(np.diff(p_int))
    if np.any(jumps > 1):
        raise ValueError(
            f"position must change by at most 1 between samples (got a jump of {jumps.max()})"
        )
    gray = np.array(GRAY, dtype=np.int64)[p_int % 4]
    return gray[:, 0].copy(), gray[:, 1].copy()


def encoder_angle(counts: ArrayLike, cpr: ArrayLike) -> float | np.ndarray:
    r"""Shaft angle from quadrature counts (x4 decoding).

    .. math:: \varphi = \frac{2\pi \cdot \text{counts}}{4 \cdot \text{CPR}} \quad [\mathrm{rad}]

    A disk with CPR slots (cycles per revolution) gives 4 edges per cycle on the two
    channels. The angle is not wrapped (it accumulates over revolutions).

    Parameters
    ----------
    counts : array_like
        Decoded counts (edges).
    cpr : array_like
        Cycles per revolution of the encoder disk, must be > 0.

    Returns
    -------
    float or numpy.ndarray
        Angle in rad.

    Raises
    ------
    ValueError
        If ``cpr <= 0``.

    References
    ----------
    The book page "Notation and conventions", "Sensors" (wheel angle
    ``2π counts / (4 CPR)``); chapter 1 of the book, "Shaft encoders".
    """
    c = as_array(counts, "counts")
    n = require_positive(cpr, "cpr")
    c, n = broadcast(counts=c, cpr=n)
    return scalar_or_array(2.0 * np.pi * c / (4.0 * n))


# --------------------------------------------------------------------------- classification
#: Sensor name -> (``"proprioceptive"`` | ``"exteroceptive"``, ``"active"`` | ``"passive"``),
#: the book's classification, chapter 1, "Classifying sensors" (read-only mapping).
SENSOR_CLASSES: Mapping[str, tuple[str, str]] = types.MappingProxyType(
    {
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
)


def classify_sensor(name: str) -> tuple[str, str]:
    """Classify a sensor as proprioceptive/exteroceptive and active/passive.

    Proprioceptive sensors measure the robot's own state (wheel rotation, acceleration,
    battery), exteroceptive ones the world. Active sensors emit energy (light, sound)
    and measure its reflection; passive sensors only receive. Optical wheel encoders
    and speedometers count as active because they shine their own LED through the
    disk; a thermometer measures the air, so it is exteroceptive.

    Parameters
    ----------
    name : str
        Sensor name, case-insensitive, surrounding blanks ignored (see
        :data:`SENSOR_CLASSES`).

    Returns
    -------
    (str, str)
        ``("proprioceptive" | "exteroceptive", "active" | "passive")``.

    Raises
    ------
    ValueError
        If the name is unknown (the message lists the known names).

    References
    ----------
    Chapter 1 of the book, "Classifying sensors"; the classification table of Siegwart,
    Nourbakhsh & Scaramuzza (2011), chapter 4. The book classes GPS as passive (the
    receiver emits nothing), where that table classes it as active (it counts the
    transmitting satellites as part of the sensing system).
    """
    if not isinstance(name, str):
        raise ValueError(f"name must be a string (got {type(name).__name__})")
    key = " ".join(name.strip().lower().split())
    if key not in SENSOR_CLASSES:
        known = ", ".join(sorted(SENSOR_CLASSES))
        raise ValueError(f"name must be a known sensor (got {name!r}); known: {known}")
    return SENSOR_CLASSES[key]


# --------------------------------------------------------------------------- lidar
@dataclass(frozen=True)
class LidarSpec:
    """Data-sheet figures of a laser scanner (chapter 1 of the book, "Laser range finders").

    Attributes
    ----------
    name : str
    fov_deg : float
        Scanning area (field of view) in degrees.
    resolution_deg : float
        Angular resolution (beam spacing) in degrees.
    range_min_m : float or None
        Minimum detection range in m (None if the data sheet does not give one).
    range_max_m : float
        Maximum detection range in m.
    price_usd : float
        Price bound in USD (see ``price_note`` for its direction).
    price_note : str
        The price as stated, e.g. ``"< USD 500"``.
    points_per_second : float or None
        Measurement rate in points/s, None if not given.
    """

    name: str
    fov_deg: float
    resolution_deg: float
    range_min_m: float | None
    range_max_m: float
    price_usd: float
    price_note: str
    points_per_second: float | None = None

    @property
    def beams_per_scan(self) -> int:
        """Number of beams in one scan, ``round(fov_deg / resolution_deg)``."""
        return round(self.fov_deg / self.resolution_deg)


#: The three scanners of chapter 1 of the book, "Laser range finders (lidar)": the book's
#: selection, with rounded figures and price bounds of the time of writing (a real
#: device's figures are those of its manufacturer's data sheet; the Hokuyo UTM-30LX's
#: are those of Hokuyo's data sheet: 270° in 1080 steps of 0.25°, 0.1 to 30 m).
LIDARS: tuple[LidarSpec, ...] = (
    LidarSpec("TurtleBot3 (LDS)", 360.0, 1.0, 0.12, 3.5, 500.0, "< USD 500"),
    LidarSpec("Hokuyo UTM-30LX", 270.0, 0.25, 0.1, 30.0, 5000.0, "> USD 5000"),
    LidarSpec("Velodyne VLS-128", 360.0, 0.11, None, 300.0, 24000.0, "> USD 24000", 9.6e6),
)


# --------------------------------------------------------------------------- infrared
@dataclass(frozen=True)
class InfraredParams:
    """Parameters of the simulated infrared proximity sensor (:func:`simulate_infrared`).

    The defaults give a Khepera-III-like sensor (12-bit ADC, useful from about 2 cm,
    where the LED-on reading saturates, to about 25 cm, where the reflected signal of
    24 counts is about 4 times the noise and a reading's distance error reaches ~3 cm).

    Attributes
    ----------
    gain : float
        Reflected intensity at 1 m, in reading units · m² (the reflected part of a
        reading is ``gain / d²``). Default 1.5 (3750 counts at 2 cm, 24 at 25 cm).
    ambient : float
        Ambient light seen by the photodiode, reading units (default 300).
    adc_max : float
        Saturation of the photodiode ADC, reading units (default 4095, 12 bit).
    noise_std : float
        Standard deviation of the additive noise of each of the two raw readings,
        reading units (default 4).
    noise_rel : float
        Relative noise of the reflected part (fluctuating reflectance, LED current),
        dimensionless (default 0.02).
    d_min : float
        Distance in m below which emitter and detector cones stop overlapping: the
        reflected part is multiplied by ``(d / d_min)**4`` so it falls to 0 at contact
        (default 0.005; the reading is saturated down to ~2.5 mm with the defaults).
    offset : float
        Light of the LED that reaches the photodiode without the target (housing
        crosstalk, floor reflection), reading units (default 30). It is there only with
        the LED on, so subtracting the ambient reading does not remove it: it is the
        constant ``c`` of the calibration model ``a / d² + c``.
    """

    gain: float = 1.5
    ambient: float = 300.0
    adc_max: float = 4095.0
    noise_std: float = 4.0
    noise_rel: float = 0.02
    d_min: float = 0.005
    offset: float = 30.0

    def __post_init__(self) -> None:
        require_positive(self.gain, "gain")
        require_nonnegative(self.ambient, "ambient")
        require_positive(self.adc_max, "adc_max")
        require_nonnegative(self.noise_std, "noise_std")
        require_nonnegative(self.noise_rel, "noise_rel")
        require_positive(self.d_min, "d_min")
        require_nonnegative(self.offset, "offset")


def simulate_infrared(
    d: ArrayLike,
    params: InfraredParams = InfraredParams(),  # noqa: B008 (frozen, immutable)
    rng: np.random.Generator | int | None = None,
    ambient: ArrayLike | None = None,
    *,
    return_raw: bool = False,
) -> float | np.ndarray | tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    r"""Simulate readings of an infrared proximity sensor facing a target at distance ``d``.

    Physics (chapter 1 of the book, "Infrared proximity sensors"): the LED lights the target
    and the photodiode measures the reflected intensity, which falls with the square
    of the distance. To remove ambient light the sensor takes two readings, one with
    the LED on and one with it off, and returns their difference:

    .. math::
        r_\text{on}  &= \operatorname{clip}\big(g\,\kappa(d)/d^2\,(1 + \nu_\text{rel}\,\epsilon_1)
                        + c_0 + A + \nu\,\epsilon_2,\ 0,\ r_\text{max}\big) \\
        r_\text{off} &= \operatorname{clip}(A + \nu\,\epsilon_3,\ 0,\ r_\text{max}) \\
        r &= \max(0,\ r_\text{on} - r_\text{off})

    with gain :math:`g`, crosstalk offset :math:`c_0`, ambient light :math:`A`, ADC
    limit :math:`r_\text{max}`, :math:`\epsilon_i \sim N(0, 1)` independent, and the
    overlap factor :math:`\kappa(d) = \min(1, (d/d_\text{min})^4)`. Consequences:

    - near the target :math:`r_\text{on}` saturates at :math:`r_\text{max}` (below
      about 2 cm with the defaults), the reading is flat at
      :math:`r_\text{max} - A` there, and brighter ambient light lowers that level;
    - in the useful range the mean reading is :math:`g/d^2 + c_0` whatever the ambient
      light (it changes the raw readings, not their difference);
    - far away :math:`g/d^2` sinks into the noise: a reading error :math:`\sigma_r`
      is a distance error :math:`\sigma_d \approx \sigma_r d^3 / (2g)` (growing with
      :math:`d^3`; the relative part adds :math:`\nu_\text{rel} d / 2`).

    Readings are not quantised to integer ADC counts.

    Parameters
    ----------
    d : array_like
        True distance to the target in m, must be >= 0.
    params : InfraredParams, optional
        Sensor parameters (defaults: a Khepera-III-like sensor, see
        :class:`InfraredParams`).
    rng : numpy.random.Generator or int, optional
        Random generator or seed (``None``: fresh ``default_rng()``).
    ambient : array_like, optional
        Ambient light in reading units (>= 0), overriding ``params.ambient``;
        broadcasts with ``d``.
    return_raw : bool, optional
        If True, also return the two raw readings (keyword only).

    Returns
    -------
    float or numpy.ndarray
        Ambient-subtracted readings :math:`r` (reading units, >= 0), shape of ``d``
        broadcast with ``ambient``. With ``return_raw=True`` the tuple
        ``(r, r_on, r_off)``.

    Raises
    ------
    ValueError
        If ``d < 0``, ``ambient < 0``, ``params`` is not an :class:`InfraredParams`.

    References
    ----------
    Chapter 1 of the book, "Infrared proximity sensors", and chapter 2, "Calibration"
    ("The model"); Prorok et al. (2010), Fig. 5(a) (Khepera III infrared range model).
    The noise, offset and overlap parameters are the book's choice.
    """
    params, d_arr, amb = _infrared_args(d, params, ambient)
    gen = as_rng(rng)
    on, off = _infrared_raw(d_arr, amb, params, gen.standard_normal((3,) + d_arr.shape))
    reading = scalar_or_array(np.maximum(on - off, 0.0))
    if return_raw:
        return reading, scalar_or_array(on), scalar_or_array(off)
    return reading


def _infrared_args(
    d: ArrayLike, params: InfraredParams | None, ambient: ArrayLike | None
) -> tuple[InfraredParams, np.ndarray, np.ndarray]:
    """The checked arguments of :func:`simulate_infrared`, ``d`` and ambient broadcast."""
    if params is None:
        params = InfraredParams()
    if not isinstance(params, InfraredParams):
        raise ValueError(f"params must be an InfraredParams (got {type(params).__name__})")
    d_arr = require_nonnegative(d, "d")
    amb = (
        np.asarray(float(params.ambient))
        if ambient is None
        else require_nonnegative(ambient, "ambient")
    )
    d_arr, amb = broadcast(d=d_arr, ambient=amb)
    return params, d_arr, amb


def _infrared_raw(
    d: np.ndarray, amb: np.ndarray, params: InfraredParams, eps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The raw readings ``(r_on, r_off)`` of :func:`simulate_infrared` for the noise ``eps``."""
    overlap = np.minimum(1.0, (d / params.d_min) ** 4)
    with np.errstate(divide="ignore", invalid="ignore"):
        reflected = np.where(d > 0, params.gain * overlap / np.where(d > 0, d, 1.0) ** 2, 0.0)
    on = reflected * (1.0 + params.noise_rel * eps[0]) + params.offset + amb
    on = np.clip(on + params.noise_std * eps[1], 0.0, params.adc_max)
    off = np.clip(amb + params.noise_std * eps[2], 0.0, params.adc_max)
    return on, off


# --------------------------------------------------------------------------- sonar
@dataclass(frozen=True)
class SonarParams:
    """Parameters of the simulated ultrasonic range finder (:func:`simulate_sonar`).

    The defaults describe a Khepera-III-like sonar (40 kHz transducer, 20 cm to 4 m).

    Attributes
    ----------
    temperature_c : float
        Air temperature in °C (default 20, c = 343.42 m/s); must be > -273.15.
    delay_s : float
        Electronics delay added to every time of flight, s (default 1e-4 s: 100 µs,
        a range bias of +1.7 cm if ignored).
    noise_std_s : float
        Standard deviation of the Gaussian timing noise, s (default 3e-5 s, about
        5 mm of range).
    z_max : float
        Maximum range in m (default 4.0); the receiver times out after
        ``2 z_max / c`` and reports that time.
    opening_angle_deg : float
        Full opening angle of the sound cone in degrees (default 30). The simulator
        takes ``d`` as the distance to the surface that returns the echo; the cone is
        described for the chapters (beam plots) and bounds ``critical_angle_deg`` from
        below for the default smooth wall.
    critical_angle_deg : float
        Angle of incidence (between beam axis and surface normal) beyond which a smooth
        surface reflects the chirp away from the receiver (specular drop-out, reported
        as max range). Default 15°, half the opening angle: the wall normal leaves the
        cone. Rough surfaces scatter back and have larger critical angles.
    p_dropout : float
        Probability of a randomly missed echo (reported as max range), in [0, 1]
        (default 0.02).
    """

    temperature_c: float = 20.0
    delay_s: float = 1e-4
    noise_std_s: float = 3e-5
    z_max: float = 4.0
    opening_angle_deg: float = 30.0
    critical_angle_deg: float = 15.0
    p_dropout: float = 0.02

    def __post_init__(self) -> None:
        _check_temperature(self.temperature_c, "temperature_c")
        require_nonnegative(self.delay_s, "delay_s")
        require_nonnegative(self.noise_std_s, "noise_std_s")
        require_positive(self.z_max, "z_max")
        if not 0 < self.opening_angle_deg <= 180:
            raise ValueError(
                f"opening_angle_deg must be in (0, 180] (got {self.opening_angle_deg})"
            )
        if not 0 <= self.critical_angle_deg <= 90:
            raise ValueError(
                f"critical_angle_deg must be in [0, 90] (got {self.critical_angle_deg})"
            )
        if not 0 <= self.p_dropout <= 1:
            raise ValueError(f"p_dropout must be in [0, 1] (got {self.p_dropout})")

    @property
    def speed(self) -> float:
        """Speed of sound at ``temperature_c`` in m/s."""
        return float(speed_of_sound(self.temperature_c))

    @property
    def max_tof_s(self) -> float:
        """Time reported for drop-outs and out-of-range targets, ``2 z_max / c(T)`` (s)."""
        return 2.0 * self.z_max / self.speed


def simulate_sonar(
    d: ArrayLike,
    incidence_deg: ArrayLike = 0.0,
    params: SonarParams = SonarParams(),  # noqa: B008 (frozen, immutable)
    rng: np.random.Generator | int | None = None,
) -> float | np.ndarray:
    r"""Simulate times of flight of an ultrasonic range finder (sonar).

    Physics (chapter 1 of the book, "Ultrasonic sensors (sonar)"): the transducer emits a
    chirp and starts a timer; the echo from the surface at distance :math:`d` returns
    after the round trip at the speed of sound :math:`c(T)` (:func:`speed_of_sound`),
    plus a constant electronics delay and Gaussian timing noise:

    .. math:: t = \frac{2d}{c(T)} + t_\text{delay} + \sigma_t\,\epsilon,
              \qquad \epsilon \sim N(0, 1)

    clipped to :math:`[0, t_\text{max}]` with :math:`t_\text{max} = 2 z_\text{max}/c(T)`
    (the receiver's timeout). The time :math:`t_\text{max}` exactly (no delay, no
    noise) is reported when no echo comes back:

    - the target is beyond range, :math:`d > z_\text{max}`;
    - specular drop-out: :math:`|\text{incidence}| > \text{critical angle}`, the
      smooth surface mirrors the chirp away;
    - a random missed echo, with probability ``p_dropout``.

    Convert to ranges with :func:`sonar_ranges` (subtract ``params.delay_s`` first, or
    calibrate it away with :func:`robotsense.calibration.fit_sonar`).

    Parameters
    ----------
    d : array_like
        True distance to the reflecting surface in m, >= 0.
    incidence_deg : array_like, optional
        Angle between the beam axis and the surface normal in degrees, in [-90, 90]
        (default 0, facing the wall). Broadcasts with ``d``.
    params : SonarParams, optional
        Sensor parameters (defaults: Khepera-III-like, ``z_max = 4`` m, 20 °C).
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    float or numpy.ndarray
        Times of flight in s.

    Raises
    ------
    ValueError
        If ``d < 0``, ``|incidence_deg| > 90`` or ``params`` is not a :class:`SonarParams`.

    References
    ----------
    Chapter 1 of the book, "Ultrasonic sensors (sonar)", and chapter 2, "Calibration"
    ("Calibrating a sonar"); Prorok et al. (2010), Fig. 5(b) (Khepera III ultrasound
    range model). The delay, noise and drop-out parameters are the book's choice.
    """
    if params is None:
        params = SonarParams()
    if not isinstance(params, SonarParams):
        raise ValueError(f"params must be a SonarParams (got {type(params).__name__})")
    d_arr = require_nonnegative(d, "d")
    inc = as_array(incidence_deg, "incidence_deg")
    if np.any(np.abs(inc) > 90):
        raise ValueError(f"incidence_deg must be in [-90, 90] (got {inc[np.abs(inc) > 90][0]})")
    d_arr, inc = broadcast(d=d_arr, incidence_deg=inc)
    gen = as_rng(rng)
    c = params.speed
    t_max = params.max_tof_s
    noise = gen.standard_normal(d_arr.shape)
    missed = gen.random(d_arr.shape) < params.p_dropout
    t = 2.0 * d_arr / c + params.delay_s + params.noise_std_s * noise
    t = np.clip(t, 0.0, t_max)
    no_echo = missed | (d_arr > params.z_max) | (np.abs(inc) > params.critical_angle_deg)
    return scalar_or_array(np.where(no_echo, t_max, t))


def sonar_ranges(tof: ArrayLike, temp_c: ArrayLike = 20.0) -> float | np.ndarray:
    r"""Ranges from sonar times of flight at air temperature ``temp_c``.

    .. math:: d = \frac{c(T)\,t}{2}, \qquad c(T) = 331.3 + 0.606\,T

    Parameters
    ----------
    tof : array_like
        Round-trip times of flight in s, >= 0.
    temp_c : array_like, optional
        Air temperature in °C (default 20), > -273.15.

    Returns
    -------
    float or numpy.ndarray
        Ranges in m.

    Raises
    ------
    ValueError
        If ``tof < 0`` or the temperature is not above absolute zero.

    References
    ----------
    The book page "Notation and conventions", "Sensors".
    """
    t = require_nonnegative(tof, "tof")
    c = as_array(speed_of_sound(temp_c), "temp_c")
    t, c = broadcast(tof=t, temp_c=c)
    return scalar_or_array(c * t / 2.0)
