"""Sensor error models: what a real sensor adds to the ideal measurement of ``sensors.py``.

One ``SensorErrorModel`` per sensor, applied to each sample the sensor takes. Every
term can be switched on or off in the configuration; a disabled term is skipped
entirely (no arithmetic), so a sensor with all terms off returns its input unchanged,
bit for bit. The pipeline, in this order:

    y = (1 + s) * x                          scale factor s (``fraction``, or ``ppm`` / 1e6)
      + b                                    constant bias
      + b_rw(t_k)                            bias random walk:
                                               b_rw(t_k) = b_rw(t_k-1) + sigma_rw sqrt(t_k - t_k-1) N(0, 1)
                                               (b_rw = 0 at the first sample)
      + (std + proportional * |x|) N(0, 1)   white noise; |x| the Euclidean norm of the true
                                               value (DVL: "0.3 % of speed + 1 mm/s"), or
                                               std = density * sqrt(rate_hz) from a noise density
    y = wrap(y)                              angles only: compass [0, 2 pi), inclinometer (-pi, pi]
    y = step * floor(y / step + 1/2)         quantisation / resolution (compass: a value that
                                               rounds to 2 pi reads 0)
    dropout                                  the sample is lost; a dropout lasts ``burst_length``
                                               samples once it starts
    latency                                  the sample is released ``delay`` seconds after it was
                                               measured, still stamped with its measurement time

Dropout: ``probability`` is the chance that a burst starts at a sample not already
lost, so the long-run lost fraction is p N / (1 + p (N - 1)) for bursts of N. A lost
sample is still a ``Sample`` (value None, ``dropped=True``) and goes through the delay
line like the others, so the caller decides at its publication time whether to publish
nothing or an "invalid" message (e.g. a DVL message without bottom lock).

Latency: a delay line keyed by integer-ns stamps (``DelayLine.push(t_meas_ns, value)``
/ ``pop_due(t_now_ns)``); the caller releases samples every integration step.

The DVL model corrupts the velocity only; altitude and the lock flag stay ideal.

Update rate: *when* a sensor takes a sample is decided by the existing
``sensors.SensorSchedule`` (every divisor-th integration step); the error model is
called once per scheduled sample with that sample's integer-ns stamp. The rate enters
here only where a term needs it (noise given as a density, propeller counter
resolution given in pulses per revolution); pass it as ``rate_hz``.

Units: inside, everything is in the sensor's SI output units: compass and inclinometer
rad, gyro rad/s (FLU), pressure Pa, DVL m/s (DVL frame FLU), propeller rad/s. The
configuration writes every physical value with its unit as the key of a one-entry
mapping (utm_auv_common/quantities.py), ``SENSOR_UNITS`` per sensor:

    compass, inclinometer  deg | rad            gyro       deg_s | rad_s
    pressure               pa | kpa | bar       dvl        m_s | mm_s
    propeller              rad_s | rpm

    noise.std, bias.value, quantisation.step   a sensor unit       {deg: 0.5}
    noise.density            <unit>_per_sqrt_hz (per sqrt(Hz))     {deg_s_per_sqrt_hz: 0.01}
    bias_random_walk.std     <unit>_per_sqrt_s (per sqrt(s))       {deg_per_sqrt_s: 0.002}
    latency.delay            s | ms                                {s: 0.1}

Dimensionless values are bare numbers under keys that say what they are: noise
``proportional`` (fraction of the true value's norm), scale factor ``fraction`` or
``ppm``, dropout ``probability`` and ``burst_length`` (samples), quantisation
``pulses_per_revolution``. A bare number for a physical value is refused with the
accepted forms. Values are scalars (compass, pressure, propeller) or tuples (gyro 3,
DVL velocity 3, inclinometer (pitch, roll) 2); per-axis parameters (bias, scale factor,
random-walk std) accept one number for all axes or one per axis ({deg: [0.2, 0.1]}).
``DEFAULTS`` is written in the same form in SI units (rad, rad_s, pa, m_s, s), so its
numbers are the SI values themselves. A true value of ``None`` (DVL without
bottom lock) gives a sample with value ``None``; the random streams still advance, so
the samples after a lock loss are those of a run that never lost lock.

Reproducibility: one integer seed drives everything. Each (sensor, term) pair has its
own ``numpy.random.Generator`` (PCG64) seeded with
``SeedSequence(seed, spawn_key=(crc32(sensor), crc32(term)))`` -- zlib.crc32, not
Python's salted ``hash()``. A stream draws the same number of variates for every
sample whatever the other terms do, so switching one term or one sensor on or off
leaves every other term's samples unchanged; the same seed and inputs give
bit-identical outputs (for one numpy version: numpy does not promise the Generator's
variate algorithms across versions).

No rclpy here.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from numbers import Integral, Real

from utm_auv_common import quantities
from utm_auv_common.quantities import ANGLE, ANGULAR_RATE, SHAFT_SPEED, Unit, Units
from utm_auv_common.random_streams import check_seed, make_rng, stable_hash  # noqa: F401
from utm_auv_common.validation import DottedWhere

from .frames import wrap_2pi, wrap_pi

TWO_PI = 2.0 * math.pi
DEG = math.pi / 180.0

# Sensor name -> (number of axes, angle wrap: None, '2pi' = [0, 2 pi), 'pi' = (-pi, pi]).
SENSORS = {
    'compass': (1, '2pi'),
    'gyro': (3, None),
    'inclinometer': (2, 'pi'),
    'pressure': (1, None),
    'dvl': (3, None),
    'propeller': (1, None),
}

# Sensor -> the unit keys of its output quantity (what its std, bias, step are given in).
SENSOR_UNITS = {
    'compass': ANGLE,
    'gyro': ANGULAR_RATE,
    'inclinometer': ANGLE,
    'pressure': {'pa': Unit(1.0, 'Pa'), 'kpa': Unit(1.0e3, 'kPa'), 'bar': Unit(1.0e5, 'bar')},
    'dvl': {'m_s': Unit(1.0, 'm/s'), 'mm_s': Unit(1.0e-3, 'mm/s')},
    'propeller': SHAFT_SPEED,
}
DELAY_UNITS = {'s': Unit(1.0, 's'), 'ms': Unit(1.0e-3, 'ms')}


def density_units(units: Units) -> Units:
    """A noise density: the sensor's unit per sqrt(Hz) (deg_s -> deg_s_per_sqrt_hz)."""
    return {f'{k}_per_sqrt_hz': Unit(u.scale, f'{u.label}/sqrt(Hz)') for k, u in units.items()}


def random_walk_units(units: Units) -> Units:
    """A random-walk std: the sensor's unit per sqrt(s) (deg -> deg_per_sqrt_s)."""
    return {f'{k}_per_sqrt_s': Unit(u.scale, f'{u.label}/sqrt(s)') for k, u in units.items()}


TERMS = ('noise', 'bias', 'bias_random_walk', 'scale_factor', 'quantisation', 'latency',
         'dropout')

# Keys each term accepts (besides the required ``enabled``).
_TERM_KEYS = {
    'noise': ('std', 'density', 'proportional'),
    'bias': ('value',),
    'bias_random_walk': ('std',),
    'scale_factor': ('fraction', 'ppm'),
    'quantisation': ('step', 'pulses_per_revolution'),
    'latency': ('delay',),
    'dropout': ('probability', 'burst_length'),
}

# --------------------------------------------------------------------------- defaults
# Numbers of real small-AUV hardware, in the sensors' SI output units (written in the
# configuration's form, with the SI unit keys: the numbers are the SI values). Policy: random terms
# (noise, random walk, resolution) are on; systematic calibration residuals (constant
# bias, scale factor) are given but off, because each shifts the true state by an offset
# the controllers cannot see (e.g. a 0.1 % FS pressure bias is 0.5 m of true depth,
# outside the +-0.25 m mission tolerance) -- turn them on per experiment. Latency is
# given but off: see the DVL entry.
PRESSURE_FULL_SCALE = 50.0e5    # Pa: a 0-50 bar absolute transducer (~490 m of sea water).
#   A 300 m vehicle sees 1.013 + 1025 * 9.81 * 300 / 1e5 = 31.2 bar absolute; 50 bar is the
#   next usual transducer range above it and leaves margin for over-depth excursions.

DEFAULTS = {
    'compass': {
        # Fluxgate / magneto-inductive compass of the KVH C100, Honeywell HMR3000 or
        # PNI TCM class: heading accuracy about 0.5 deg RMS (calibrated), 0.1 deg
        # display resolution. The low end of the 0.5-1 deg range, as the heading loop
        # is asked to hold +-0.5 deg.
        'noise': {'enabled': True, 'std': {'rad': 0.5 * DEG}},
        # Residual deviation after hard/soft-iron calibration, ~1 deg.
        'bias': {'enabled': False, 'value': {'rad': 1.0 * DEG}},
        # Slowly changing magnetic disturbance (motor currents, vehicle magnetisation):
        # 0.002 deg/sqrt(s) = 0.12 deg after one hour (1 sigma).
        'bias_random_walk': {'enabled': True, 'std': {'rad_per_sqrt_s': 0.002 * DEG}},
        'scale_factor': {'enabled': False, 'fraction': 0.0},
        'quantisation': {'enabled': True, 'step': {'rad': 0.1 * DEG}},
        'latency': {'enabled': False, 'delay': {'s': 0.0}},
        'dropout': {'enabled': False, 'probability': 0.0, 'burst_length': 1},
    },
    'gyro': {
        # MEMS rate gyro: rate noise density 0.01 deg/s/sqrt(Hz) (= angle random walk
        # 0.6 deg/sqrt(h)), the Xsens MTi-300 datasheet value (Movella 2023; in-run bias
        # stability 10 deg/h); MEMS parts span ~0.003-0.02. Discrete std =
        # density * sqrt(rate) (the Kalibr IMU noise model, sigma_d = sigma / sqrt(dt)):
        # 0.032 deg/s at 10 Hz.
        'noise': {'enabled': True, 'density': {'rad_s_per_sqrt_hz': 0.01 * DEG}},
        # Turn-on bias residual after a stationary calibration, ~0.02 deg/s per axis.
        'bias': {'enabled': False, 'value': {'rad_s': 0.02 * DEG}},
        # Rate random walk 3e-5 deg/s/sqrt(s): the bias wanders by ~0.0018 deg/s =
        # 6.5 deg/h in an hour, the order of the in-run bias stability above (10 deg/h).
        'bias_random_walk': {'enabled': True, 'std': {'rad_s_per_sqrt_s': 3.0e-5 * DEG}},
        # MEMS scale-factor error ~0.1 % (1000 ppm).
        'scale_factor': {'enabled': False, 'ppm': 1000.0},
        # Digital output LSB of a 16-bit +-300 deg/s part: ~0.01 deg/s (below the noise).
        'quantisation': {'enabled': False, 'step': {'rad_s': 0.01 * DEG}},
        'latency': {'enabled': False, 'delay': {'s': 0.0}},
        'dropout': {'enabled': False, 'probability': 0.0, 'burst_length': 1},
    },
    'inclinometer': {
        # Dual-axis MEMS inclinometer: 0.1 deg RMS, the low end of the 0.1-0.2 deg class
        # (an MTi-300 AHRS quotes 0.2 deg RMS roll/pitch under motion; a static
        # inclinometer does better), 0.01 deg output resolution.
        'noise': {'enabled': True, 'std': {'rad': 0.1 * DEG}},
        # Mounting misalignment residual ~0.2 deg.
        'bias': {'enabled': False, 'value': {'rad': 0.2 * DEG}},
        'bias_random_walk': {'enabled': False, 'std': {'rad_per_sqrt_s': 0.0}},
        'scale_factor': {'enabled': False, 'fraction': 0.0},
        'quantisation': {'enabled': True, 'step': {'rad': 0.01 * DEG}},
        'latency': {'enabled': False, 'delay': {'s': 0.0}},
        'dropout': {'enabled': False, 'probability': 0.0, 'burst_length': 1},
    },
    'pressure': {
        # Strain-gauge / piezoresistive transducer, full scale PRESSURE_FULL_SCALE (50 bar).
        # Its "0.1 % FS" figure is the total error band (non-linearity, hysteresis,
        # temperature), a slowly varying offset rather than sample-to-sample noise: it is
        # the bias value here (5000 Pa ~ 0.5 m). The white noise is 0.01 % FS = 500 Pa
        # (~5 cm of sea water), the resolution 0.002 % FS = 100 Pa (~1 cm), the order
        # of digital-output transducers (e.g. Keller 33X class).
        'noise': {'enabled': True, 'std': {'pa': 500.0}},          # 0.01 % FS
        'bias': {'enabled': False, 'value': {'pa': 5000.0}},       # 0.1 % FS
        'bias_random_walk': {'enabled': False, 'std': {'pa_per_sqrt_s': 0.0}},
        'scale_factor': {'enabled': False, 'fraction': 0.0},
        'quantisation': {'enabled': True, 'step': {'pa': 100.0}},  # 0.002 % FS
        'latency': {'enabled': False, 'delay': {'s': 0.0}},
        'dropout': {'enabled': False, 'probability': 0.0, 'burst_length': 1},
    },
    'dvl': {
        # 600 kHz-class bottom-tracking DVL: 0.3 % of speed + 1 mm/s (1 sigma per axis;
        # Teledyne RDI Workhorse Navigator 600 quotes +-0.2 % +-1 mm/s long-term
        # accuracy, Pathfinder 600 +-0.4 % +-2 mm/s), output in whole mm/s (PD6).
        'noise': {'enabled': True, 'std': {'m_s': 0.001}, 'proportional': 0.003},
        'bias': {'enabled': False, 'value': {'m_s': 0.0}},
        'bias_random_walk': {'enabled': False, 'std': {'m_s_per_sqrt_s': 0.0}},
        # Sound-speed error ~3 m/s in 1500 m/s -> 0.2 % scale factor.
        'scale_factor': {'enabled': False, 'fraction': 0.002},
        'quantisation': {'enabled': True, 'step': {'m_s': 0.001}},
        # Ping cycle + processing: the velocity of instant t is output ~0.1 s later. Off
        # by default: in lockstep the speed command stamped t would reach the plant
        # after it has integrated past t (see the integration notes of the report).
        'latency': {'enabled': False, 'delay': {'s': 0.1}},
        # Occasional lost bottom-track pings (bad return, fish, steep slope): a burst of
        # 3 pings starts with probability 0.5 % per ping -> 1.5 % of the samples.
        'dropout': {'enabled': True, 'probability': 0.005, 'burst_length': 3},
    },
    'propeller': {
        'noise': {'enabled': False, 'std': {'rad_s': 0.0}},
        'bias': {'enabled': False, 'value': {'rad_s': 0.0}},
        'bias_random_walk': {'enabled': False, 'std': {'rad_s_per_sqrt_s': 0.0}},
        'scale_factor': {'enabled': False, 'fraction': 0.0},
        # Shaft encoder of 256 pulses per revolution counted over one sample period:
        # resolution 2 pi / (256 T) = 0.245 rad/s (2.3 rpm) at 10 Hz, 0.2 % of the
        # ~125 rad/s cruise shaft speed.
        'quantisation': {'enabled': True, 'pulses_per_revolution': 256},
        'latency': {'enabled': False, 'delay': {'s': 0.0}},
        'dropout': {'enabled': False, 'probability': 0.0, 'burst_length': 1},
    },
}


class SensorErrorConfigError(ValueError):
    """A sensor error configuration that is invalid; the message names the field."""


# ------------------------------------------------------------------ value checking
def _where(sensor: str, term: str | None = None, key: str | None = None) -> str:
    return 'sensor_errors.' + '.'.join(p for p in (sensor, term, key) if p)


class _Where(DottedWhere):
    error_type = SensorErrorConfigError


def _is_number(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _number(value, where: str, minimum=None, strict=False, maximum=None) -> float:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise SensorErrorConfigError(f'{where} must be a finite number, got {value!r}')
    value = float(value)
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise SensorErrorConfigError(
            f'{where} must be {">" if strict else ">="} {minimum:g}, got {value!r}')
    if maximum is not None and value > maximum:
        raise SensorErrorConfigError(f'{where} must be <= {maximum:g}, got {value!r}')
    return value


def _per_axis(value, size: int, where: str, minimum=None, strict=False) -> tuple:
    """A scalar for every axis or one number per axis -> tuple of ``size`` floats."""
    if isinstance(value, (list, tuple)):
        if len(value) != size:
            raise SensorErrorConfigError(
                f'{where} must be one number or a list of {size}, got {len(value)} values')
        return tuple(_number(v, f'{where}[{i}]', minimum, strict) for i, v in enumerate(value))
    return (_number(value, where, minimum, strict),) * size


def _one_of(spec: dict, keys: tuple, where: str, required: bool):
    given = [k for k in keys if k in spec]
    if len(given) > 1:
        raise SensorErrorConfigError(f'{where}: give only one of {", ".join(given)}')
    if required and not given:
        raise SensorErrorConfigError(f'{where}: needs one of {", ".join(keys)}')
    return given[0] if given else None


# --------------------------------------------------------------- term dataclasses
@dataclass(frozen=True)
class NoiseConfig:
    """White noise, sigma = std + proportional * |x| per axis."""
    enabled: bool = False
    std: float = 0.0                # per sample (density already converted)
    proportional: float = 0.0       # fraction of the true value's norm


@dataclass(frozen=True)
class BiasConfig:
    enabled: bool = False
    value: tuple = ()


@dataclass(frozen=True)
class RandomWalkConfig:
    enabled: bool = False
    std: tuple = ()                 # per sqrt(s)


@dataclass(frozen=True)
class ScaleFactorConfig:
    enabled: bool = False
    fraction: tuple = ()            # y = (1 + fraction) x


@dataclass(frozen=True)
class QuantisationConfig:
    enabled: bool = False
    step: float = 0.0


@dataclass(frozen=True)
class LatencyConfig:
    enabled: bool = False
    delay_ns: int = 0


@dataclass(frozen=True)
class DropoutConfig:
    enabled: bool = False
    probability: float = 0.0        # per sample not already in a dropout: a burst starts
    burst_length: int = 1           # samples lost per burst

    def expected_fraction(self) -> float:
        """Long-run fraction of samples lost: p N / (1 + p (N - 1))."""
        if not self.enabled:
            return 0.0
        p, n = self.probability, self.burst_length
        return p * n / (1.0 + p * (n - 1))


@dataclass(frozen=True)
class SensorErrorConfig:
    """The error model of one sensor. Build it with ``from_dict`` (validated)."""
    sensor: str
    size: int
    wrap: str | None = None
    rate_hz: float | None = None
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    bias: BiasConfig = field(default_factory=BiasConfig)
    bias_random_walk: RandomWalkConfig = field(default_factory=RandomWalkConfig)
    scale_factor: ScaleFactorConfig = field(default_factory=ScaleFactorConfig)
    quantisation: QuantisationConfig = field(default_factory=QuantisationConfig)
    latency: LatencyConfig = field(default_factory=LatencyConfig)
    dropout: DropoutConfig = field(default_factory=DropoutConfig)

    @property
    def ideal(self) -> bool:
        return not any(getattr(self, t).enabled for t in TERMS)

    @classmethod
    def ideal_for(cls, sensor: str, size: int | None = None) -> 'SensorErrorConfig':
        """All terms off: the sensor's output is exactly its ideal measurement."""
        size, wrap, _ = _sensor_shape(sensor, size, None, need_units=False)
        return cls(sensor=sensor, size=size, wrap=wrap)

    @classmethod
    def from_dict(cls, sensor: str, spec: dict | None, rate_hz: float | None = None,
                  defaults: dict | None = DEFAULTS, size: int | None = None,
                  units: Units | None = None) -> 'SensorErrorConfig':
        """Validate ``spec`` (a plain dict, e.g. parsed YAML) for ``sensor``.

        ``spec`` maps term names to term dicts, plus an optional sensor-level
        ``enabled`` (false: the whole sensor is ideal). A term dict must say
        ``enabled`` and replaces the default term as a whole (no key merging, so what
        the file says is what runs); a term not mentioned takes ``defaults[sensor]``
        (``defaults=None``: off). ``rate_hz`` is the sensor's output rate, needed by a
        noise density and by pulses_per_revolution. ``size`` and ``units`` (the unit
        keys of its output, as SENSOR_UNITS) are only for sensors not in SENSORS.
        """
        size, wrap, units = _sensor_shape(sensor, size, units)
        if spec is None:
            spec = {}
        if not isinstance(spec, dict):
            raise SensorErrorConfigError(f'{_where(sensor)} must be a mapping of error terms, '
                                         f'got {type(spec).__name__}')
        unknown = sorted(set(spec) - set(TERMS) - {'enabled'}, key=str)
        if unknown:
            raise SensorErrorConfigError(
                f'{_where(sensor)}: unknown error term(s) {unknown}; known: '
                f'{", ".join(TERMS)} (and enabled)')
        if rate_hz is not None:
            rate_hz = _number(rate_hz, f'{_where(sensor)} rate_hz', 0.0, strict=True)
        sensor_on = spec.get('enabled', True)
        if not isinstance(sensor_on, bool):
            raise SensorErrorConfigError(
                f'{_where(sensor, key="enabled")} must be true or false, got {sensor_on!r}')
        base = (defaults or {}).get(sensor, {})
        terms = {}
        for term in TERMS:
            term_spec = spec[term] if term in spec else base.get(term)
            where = _where(sensor, term)
            parsed = _parse_term(term, term_spec, where, size, rate_hz, units)
            if not sensor_on and parsed.enabled:
                parsed = type(parsed)()          # the sensor is off: every term off
            terms[term] = parsed
        return cls(sensor=sensor, size=size, wrap=wrap, rate_hz=rate_hz, **terms)


def _sensor_shape(sensor: str, size: int | None, units: Units | None,
                  need_units: bool = True):
    """(axes, wrap, unit keys) of a sensor."""
    if not isinstance(sensor, str) or not sensor:
        raise SensorErrorConfigError(f'sensor name must be a non-empty string, got {sensor!r}')
    if sensor in SENSORS:
        known_size, wrap = SENSORS[sensor]
        if size is not None and size != known_size:
            raise SensorErrorConfigError(f'{_where(sensor)}: has {known_size} axes, not {size}')
        if units is not None and units is not SENSOR_UNITS[sensor]:
            raise SensorErrorConfigError(f'{_where(sensor)}: its units are '
                                         f'{", ".join(SENSOR_UNITS[sensor])}; give no units=')
        return known_size, wrap, SENSOR_UNITS[sensor]
    if size is None or (need_units and not units):
        raise SensorErrorConfigError(
            f'unknown sensor {sensor!r}; known: {", ".join(SENSORS)} (or give size= and '
            f'units=)')
    if not isinstance(size, Integral) or isinstance(size, bool) or size < 1:
        raise SensorErrorConfigError(f'{_where(sensor)}: size must be an integer >= 1')
    return int(size), None, units


def _parse_term(term: str, spec, where: str, size: int, rate_hz, units: Units):
    cls = {'noise': NoiseConfig, 'bias': BiasConfig, 'bias_random_walk': RandomWalkConfig,
           'scale_factor': ScaleFactorConfig, 'quantisation': QuantisationConfig,
           'latency': LatencyConfig, 'dropout': DropoutConfig}[term]
    if spec is None:
        return cls()
    if not isinstance(spec, dict):
        raise SensorErrorConfigError(f'{where} must be a mapping with enabled: true/false, '
                                     f'got {spec!r}')
    allowed = _TERM_KEYS[term]
    unknown = sorted(set(spec) - set(allowed) - {'enabled'}, key=str)
    if unknown:
        raise SensorErrorConfigError(f'{where}: unknown key(s) {unknown}; allowed: enabled, '
                                     f'{", ".join(allowed)}')
    if 'enabled' not in spec:
        raise SensorErrorConfigError(f'{where}: enabled is required (true or false)')
    enabled = spec['enabled']
    if not isinstance(enabled, bool):
        raise SensorErrorConfigError(f'{where}.enabled must be true or false, got {enabled!r}')
    at = _Where(where)
    # Parameters are validated whether or not the term is enabled (errors surface early);
    # an enabled term must have what it needs.
    if term == 'noise':
        key = _one_of(spec, ('std', 'density'), where, required=enabled)
        std = 0.0
        if key == 'std':
            std = quantities.scalar(spec['std'], at, 'std', units, low=0.0)
        elif key == 'density':
            density = quantities.scalar(spec['density'], at, 'density', density_units(units),
                                        low=0.0)
            if rate_hz is None:
                if enabled:
                    raise SensorErrorConfigError(
                        f'{where}.density needs the sensor rate (rate_hz) to give a '
                        f'per-sample std; or give std')
            else:
                std = density * math.sqrt(rate_hz)
        prop = _number(spec.get('proportional', 0.0), f'{where}.proportional', 0.0)
        return NoiseConfig(enabled, std, prop)
    if term == 'bias':
        if enabled and 'value' not in spec:
            raise SensorErrorConfigError(f'{where}: needs value')
        value = (quantities.per_axis(spec['value'], at, 'value', units, size)
                 if 'value' in spec else (0.0,) * size)
        return BiasConfig(enabled, value)
    if term == 'bias_random_walk':
        if enabled and 'std' not in spec:
            raise SensorErrorConfigError(f'{where}: needs std (per sqrt(s))')
        std = (quantities.per_axis(spec['std'], at, 'std', random_walk_units(units), size,
                                   low=0.0)
               if 'std' in spec else (0.0,) * size)
        return RandomWalkConfig(enabled, std)
    if term == 'scale_factor':
        key = _one_of(spec, ('fraction', 'ppm'), where, required=enabled)
        if key is None:
            return ScaleFactorConfig(enabled, (0.0,) * size)
        frac = _per_axis(spec[key], size, f'{where}.{key}')
        if key == 'ppm':
            frac = tuple(f * 1e-6 for f in frac)
        if any(f <= -1.0 for f in frac):
            raise SensorErrorConfigError(f'{where}.{key}: a scale factor of -100 % or less '
                                         f'would invert or zero the output, got {spec[key]!r}')
        return ScaleFactorConfig(enabled, frac)
    if term == 'quantisation':
        key = _one_of(spec, ('step', 'pulses_per_revolution'), where, required=enabled)
        step = 0.0
        if key == 'step':
            step = quantities.scalar(spec['step'], at, 'step', units, low=0.0, low_open=True)
        elif key == 'pulses_per_revolution':
            ppr = spec['pulses_per_revolution']
            if not isinstance(ppr, Integral) or isinstance(ppr, bool) or ppr < 1:
                raise SensorErrorConfigError(
                    f'{where}.pulses_per_revolution must be an integer >= 1, got {ppr!r}')
            if rate_hz is None:
                if enabled:
                    raise SensorErrorConfigError(
                        f'{where}.pulses_per_revolution needs the sensor rate (rate_hz): '
                        f'the resolution is 2 pi / (pulses * sample period); or give step')
            else:
                step = TWO_PI * rate_hz / ppr
        return QuantisationConfig(enabled, step)
    if term == 'latency':
        if enabled and 'delay' not in spec:
            raise SensorErrorConfigError(f'{where}: needs delay ({{s: <number>}})')
        delay = (quantities.scalar(spec['delay'], at, 'delay', DELAY_UNITS, low=0.0,
                                   high=3600.0)
                 if 'delay' in spec else 0.0)
        return LatencyConfig(enabled, int(round(delay * 1e9)))
    # dropout
    if enabled and 'probability' not in spec:
        raise SensorErrorConfigError(f'{where}: needs probability (per sample)')
    p = _number(spec.get('probability', 0.0), f'{where}.probability', 0.0, maximum=1.0)
    n = spec.get('burst_length', 1)
    if not isinstance(n, Integral) or isinstance(n, bool) or n < 1:
        raise SensorErrorConfigError(f'{where}.burst_length must be an integer >= 1 (samples), '
                                     f'got {n!r}')
    return DropoutConfig(enabled, p, int(n))


# ------------------------------------------------------------------ random streams
# (check_seed, make_rng, stable_hash: utm_auv_common.random_streams, the one scheme
# for every seeded stream of the project.)


# --------------------------------------------------------------------- delay line
class DelayLine:
    """Samples released ``delay_ns`` after their measurement stamp (integer ns).

    ``push(t_meas_ns, value)`` in non-decreasing stamp order; ``pop_due(t_now_ns)``
    returns, oldest first, every ``(t_meas_ns, value)`` with t_meas_ns + delay_ns <=
    t_now_ns. A delay that is not a whole number of integration steps is released at the
    first step at or after its release time (the stamp is unchanged).
    """

    def __init__(self, delay_ns: int = 0):
        if not isinstance(delay_ns, Integral) or isinstance(delay_ns, bool) or delay_ns < 0:
            raise ValueError(f'delay_ns must be an integer >= 0, got {delay_ns!r}')
        self.delay_ns = int(delay_ns)
        self._queue = deque()

    def push(self, t_meas_ns: int, value) -> None:
        t = _stamp(t_meas_ns)
        if self._queue and t < self._queue[-1][0]:
            raise ValueError(f'delay line: stamp {t} ns is older than the last one pushed '
                             f'({self._queue[-1][0]} ns)')
        self._queue.append((t, value))

    def pop_due(self, t_now_ns: int) -> list:
        t_now = _stamp(t_now_ns)
        q = self._queue
        if not q or q[0][0] + self.delay_ns > t_now:
            return []                   # (called every step: mostly nothing is due)
        out = []
        while q and q[0][0] + self.delay_ns <= t_now:
            out.append(q.popleft())
        return out

    def next_release_ns(self) -> int | None:
        """When the oldest held sample is due (None: empty)."""
        return self._queue[0][0] + self.delay_ns if self._queue else None

    def __len__(self) -> int:
        return len(self._queue)


def _stamp(t_ns) -> int:
    if type(t_ns) is int:               # the common case, checked first (bool is not int)
        return t_ns
    if not isinstance(t_ns, Integral) or isinstance(t_ns, bool):
        raise TypeError(f'stamps are integer nanoseconds, got {t_ns!r}')
    return int(t_ns)


class _Draws:
    """One seeded stream read ``size`` draws per sample, taken from its generator in
    blocks of ``samples`` samples: the same floats in the same order as one call per
    sample (numpy's Generator fills an array draw by draw, with nothing cached between
    calls), for a fraction of the calls. ``draw``: the generator's ``standard_normal``
    or ``random``."""

    def __init__(self, draw, size: int, samples: int = 256):
        self._draw, self._size, self._block = draw, size, size * samples
        self._buffer: list = []
        self._next = 0

    def take(self) -> list:
        i = self._next
        if i >= len(self._buffer):
            self._buffer, i = self._draw(self._block).tolist(), 0
        self._next = i + self._size
        return self._buffer[i:i + self._size]


# ------------------------------------------------------------------------ the model
@dataclass(frozen=True)
class Sample:
    stamp_ns: int        # when it was measured
    value: object        # float or tuple of floats; None when dropped or no measurement
    dropped: bool = False

    @property
    def valid(self) -> bool:
        return self.value is not None


class SensorErrorModel:
    """The error model of one sensor (see the module docstring for the pipeline).

    ``measure(t_ns, true_value)``: corrupt one scheduled sample and put it on the
    delay line; ``release(t_now_ns)``: the samples whose publication time has come
    (call every integration step, or at least at every ``next_release_ns()``). Without
    latency a sample measured at t is released by ``release(t)``. ``corrupt`` is the
    pipeline without the delay line.
    """

    def __init__(self, config: SensorErrorConfig, seed: int):
        if not isinstance(config, SensorErrorConfig):
            raise TypeError('config must be a SensorErrorConfig (use SensorErrorConfig.from_dict)')
        self.config = config
        self.seed = check_seed(seed)
        c = config
        name = c.sensor
        self._rng_noise = _Draws(make_rng(seed, name, 'noise').standard_normal, c.size) \
            if c.noise.enabled else None
        self._rng_rw = _Draws(make_rng(seed, name, 'bias_random_walk').standard_normal,
                              c.size) if c.bias_random_walk.enabled else None
        self._rng_drop = _Draws(make_rng(seed, name, 'dropout').random, 1) \
            if c.dropout.enabled else None
        self._rw_bias = [0.0] * c.size
        self._last_ns = None
        self._burst_left = 0
        self.delay_line = DelayLine(c.latency.delay_ns if c.latency.enabled else 0)
        self.sample_count = 0
        self.dropped_count = 0

    @property
    def random_walk_bias(self) -> tuple:
        return tuple(self._rw_bias)

    def corrupt(self, t_ns: int, true_value) -> Sample:
        t = _stamp(t_ns)
        if self._last_ns is not None and t < self._last_ns:
            raise ValueError(f'{self.config.sensor}: sample stamp {t} ns is before the '
                             f'previous one ({self._last_ns} ns)')
        c = self.config
        size = c.size
        # 1. Advance every enabled stream by its fixed number of draws per sample.
        z_noise = self._rng_noise.take() if self._rng_noise else None
        if self._rng_rw is not None:
            z_rw = self._rng_rw.take()
            if self._last_ns is not None:
                root_dt = math.sqrt((t - self._last_ns) * 1e-9)
                sig = c.bias_random_walk.std
                for i in range(size):
                    self._rw_bias[i] += sig[i] * root_dt * z_rw[i]
        dropped = False
        if self._rng_drop is not None:
            u = self._rng_drop.take()[0]
            if self._burst_left > 0:
                dropped = True
                self._burst_left -= 1
            elif u < c.dropout.probability:
                dropped = True
                self._burst_left = c.dropout.burst_length - 1
        self._last_ns = t
        self.sample_count += 1
        if dropped:
            self.dropped_count += 1
        if true_value is None or dropped:
            return Sample(t, None, dropped)

        # 2. The value.
        scalar = _is_number(true_value)
        x = [true_value] if scalar else list(true_value)
        if len(x) != size:
            raise ValueError(f'{c.sensor}: expected {size} value(s), got {len(x)}')
        y = x
        changed = False
        if c.scale_factor.enabled:
            s = c.scale_factor.fraction
            y = [(1.0 + s[i]) * y[i] for i in range(size)]
            changed = True
        if c.bias.enabled:
            b = c.bias.value
            y = [y[i] + b[i] for i in range(size)]
            changed = True
        if c.bias_random_walk.enabled:
            y = [y[i] + self._rw_bias[i] for i in range(size)]
            changed = True
        if c.noise.enabled:
            n = c.noise
            sigma = n.std
            if n.proportional:
                sigma += n.proportional * math.sqrt(sum(float(v) * float(v) for v in x))
            y = [y[i] + sigma * z_noise[i] for i in range(size)]
            changed = True
        if changed and c.wrap is not None:
            wrap = wrap_2pi if c.wrap == '2pi' else wrap_pi
            y = [wrap(v) for v in y]
        if c.quantisation.enabled:
            step = c.quantisation.step
            y = [math.floor(v / step + 0.5) * step for v in y]
            if c.wrap == '2pi':
                y = [0.0 if v >= TWO_PI else v for v in y]
        if scalar:
            return Sample(t, float(y[0]), False)
        return Sample(t, tuple(float(v) for v in y), False)

    def measure(self, t_ns: int, true_value) -> Sample:
        s = self.corrupt(t_ns, true_value)
        self.delay_line.push(s.stamp_ns, s)
        return s

    def release(self, t_now_ns: int) -> list:
        """Samples due for publication at t_now_ns (oldest first), each with its
        measurement stamp."""
        line = self.delay_line
        q = line._queue
        if not q or q[0][0] + line.delay_ns > t_now_ns:      # nothing due (most steps)
            _stamp(t_now_ns)
            return []
        return [s for _, s in line.pop_due(t_now_ns)]

    def next_release_ns(self) -> int | None:
        return self.delay_line.next_release_ns()


def build_error_models(config: dict | None, seed: int, rates_hz: dict | None = None,
                       defaults: dict | None = DEFAULTS) -> dict:
    """One ``SensorErrorModel`` per sensor from a plain dict (e.g. the ``sensor_errors``
    section of a YAML file): ``{enabled: true/false, <sensor>: {<term>: {...}}}``.

    ``config=None`` -> the defaults; top-level ``enabled: false`` -> every sensor ideal.
    ``rates_hz`` maps sensor names to their output rates (as given to SensorSchedule).
    """
    seed = check_seed(seed)
    config = {} if config is None else config
    if not isinstance(config, dict):
        raise SensorErrorConfigError(f'sensor_errors must be a mapping, got '
                                     f'{type(config).__name__}')
    unknown = sorted(set(config) - set(SENSORS) - {'enabled'}, key=str)
    if unknown:
        raise SensorErrorConfigError(f'sensor_errors: unknown sensor(s) {unknown}; known: '
                                     f'{", ".join(SENSORS)} (and enabled)')
    on = config.get('enabled', True)
    if not isinstance(on, bool):
        raise SensorErrorConfigError(f'sensor_errors.enabled must be true or false, got {on!r}')
    rates_hz = rates_hz or {}
    models = {}
    for name in SENSORS:
        spec = config.get(name)
        # Off: the file's entries are still validated, the defaults are not used.
        cfg = SensorErrorConfig.from_dict(name, spec, rates_hz.get(name),
                                          defaults if on else None)
        if not on:
            cfg = SensorErrorConfig.ideal_for(name)
        models[name] = SensorErrorModel(cfg, seed)
    return models
