"""Plausibility of the sensor samples the controllers and the supervisor read.

A finite sample can still be impossible: a gyro at 10 rad/s, a DVL at 1e6 m/s with bottom
lock, a compass at 7 rad. Such a sample is rejected like a stale one: it does not feed
the watchdog (so if it persists, the loop flies its safe output after ``input_timeout``
and the supervisor aborts after ``max_sensor_age``), the controller does not use it
(the loop keeps its last output for that sample), and it is reported once per episode
(the first rejected sample after a plausible one, with its value), not once per sample.

The limits, one place for all of them (SI units; the defaults of ``Limits``):

| sensor | checked | physical range | largest change from the last accepted sample |
|---|---|---|---|
| compass | heading | [0, 2π) rad | 3 rad/s · Δt + 0.1 rad (difference wrapped to (−π, π]) |
| gyro | body rates ω (x, y, z) | \\|ω\\| ≤ 3 rad/s | \\|Δω\\| ≤ 10 rad/s² · Δt + 0.1 rad/s |
| inclinometer | pitch, roll | pitch [−π/2, π/2], roll [−π, π] rad | 3 rad/s · Δt + 0.05 rad each (roll wrapped) |
| pressure | absolute pressure p | [50 kPa, p_atm + ρ g · 1000 m] (≈ 101.6 bar) | depth (Δp / ρ g): 5 m/s · Δt + 0.5 m |
| DVL (bottom lock) | velocity v; altitude | \\|v\\| ≤ 10 m/s; altitude [0, 1000] m | \\|Δv\\| ≤ 5 m/s² · Δt + 0.5 m/s (altitude: range only) |
| propeller | shaft speed n | \\|n\\| ≤ 314.16 rad/s (2 × the 1500 rpm limit) | none (the shaft follows a command step within 0.1 s) |

Δt is the difference of the sample stamps (s) between the sample and the last accepted
sample of that sensor; a rejected sample does not move that reference, so the allowed
change grows with the time since and a real jump is accepted once Δt covers it (a
90° compass step after 0.5 s, a 490 m pressure-depth jump only after 98 s: the sensor is
treated as lost meanwhile). The first in-range sample is accepted as the reference. The
offsets (0.1 rad, 0.5 m, ...) are well above the sensors' noise and resolution (compass
0.5° RMS, pressure 500 Pa ≈ 5 cm, gyro 0.03 °/s at 10 Hz) and above a 0.1 % FS
pressure-bias step (0.5 m).

Values are given per sensor as a number or a tuple: compass (heading,), gyro (x, y, z)
in FLU, inclinometer (pitch, roll), pressure (p,), DVL (vx, vy, vz[, altitude]),
propeller (n,). A non-finite value is implausible too.

No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from utm_auv_common.units import wrap_pi

SENSORS = ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller')
_LENGTHS = {'compass': (1,), 'gyro': (3,), 'inclinometer': (2,), 'pressure': (1,),
            'dvl': (3, 4), 'propeller': (1,)}


@dataclass(frozen=True)
class Limits:
    """The plausibility limits (see the module docstring's table)."""

    max_body_rate: float = 3.0                  # rad/s, |omega|
    max_angular_acceleration: float = 10.0      # rad/s^2, |d omega / dt|
    rate_margin: float = 0.1                    # rad/s, allowed on top of it
    max_heading_rate: float = 3.0               # rad/s
    heading_margin: float = 0.1                 # rad
    max_attitude_rate: float = 3.0              # rad/s, pitch and roll
    attitude_margin: float = 0.05               # rad
    min_pressure: float = 50_000.0              # Pa (half an atmosphere)
    max_depth: float = 1000.0                   # m, deepest plausible pressure depth
    max_depth_rate: float = 5.0                 # m/s
    depth_margin: float = 0.5                   # m
    max_velocity: float = 10.0                  # m/s, |v| of the DVL
    max_acceleration: float = 5.0               # m/s^2, |dv / dt| of the DVL
    velocity_margin: float = 0.5                # m/s
    max_altitude: float = 1000.0                # m
    max_shaft_speed: float = 2.0 * 1500.0 * 2.0 * math.pi / 60.0   # rad/s
    atmospheric_pressure: float = 101325.0      # Pa
    water_density: float = 1025.0               # kg/m^3
    gravity: float = 9.81                       # m/s^2

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'plausibility limit {f.name} must be a finite number > 0, '
                                 f'got {value!r}')
        if self.min_pressure >= self.max_pressure:
            raise ValueError('plausibility min_pressure must be below the pressure at '
                             'max_depth')

    @property
    def rho_g(self) -> float:
        return self.water_density * self.gravity

    @property
    def max_pressure(self) -> float:
        """Pa, the absolute pressure at max_depth."""
        return self.atmospheric_pressure + self.rho_g * self.max_depth


@dataclass(frozen=True)
class Verdict:
    ok: bool
    reason: str = ''        # why the sample is implausible (names the sensor and the value)
    first: bool = False     # the first rejection since the last plausible sample: report it


ACCEPTED = Verdict(True)


_wrap = wrap_pi


class Plausibility:
    """Range and rate-of-change checks of every sensor, with the reference (the last
    accepted sample) and the reporting state of each; one instance per consumer."""

    def __init__(self, limits: Limits = Limits()):
        self.limits = limits
        self.reference = {}                 # sensor -> (stamp s, values)
        self.rejecting = {name: False for name in SENSORS}
        self.rejected = {name: 0 for name in SENSORS}

    def check(self, sensor: str, stamp: float, value) -> Verdict:
        """The verdict on one sample of ``sensor`` stamped ``stamp`` (s) with ``value``
        (see the module docstring for the forms); an accepted sample becomes the
        reference of the rate check (unless it is stamped before the reference)."""
        if sensor not in self.rejecting:
            raise KeyError(f'unknown sensor {sensor!r} (known: {", ".join(SENSORS)})')
        values = tuple(value) if isinstance(value, (tuple, list)) else (value,)
        reason = self._range(sensor, values)
        ref = self.reference.get(sensor)
        if reason is None and ref is not None and math.isfinite(stamp):
            reason = self._change(sensor, values, ref[1], abs(stamp - ref[0]))
        if reason is None:
            self.rejecting[sensor] = False
            if ref is None or (math.isfinite(stamp) and stamp >= ref[0]):
                self.reference[sensor] = (stamp if math.isfinite(stamp) else -math.inf,
                                          values)
            return ACCEPTED
        first = not self.rejecting[sensor]
        self.rejecting[sensor] = True
        self.rejected[sensor] += 1
        return Verdict(False, f'{sensor} {reason}: implausible', first)

    # ------------------------------------------------------------------ ranges
    def _range(self, sensor: str, v: tuple) -> str | None:
        if len(v) not in _LENGTHS[sensor]:
            return f'sample has {len(v)} values, expected {" or ".join(map(str, _LENGTHS[sensor]))}'
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                return f'value {x!r} is not a finite number'
        lim = self.limits
        if sensor == 'compass':
            if not 0.0 <= v[0] < 2.0 * math.pi:
                return f'heading {v[0]:.4g} rad outside [0, 2pi)'
        elif sensor == 'gyro':
            norm = math.hypot(*v)
            if norm > lim.max_body_rate:
                return (f'body rate |w| {norm:.4g} rad/s beyond {lim.max_body_rate:g} rad/s '
                        f'(x, y, z = {v[0]:.4g}, {v[1]:.4g}, {v[2]:.4g})')
        elif sensor == 'inclinometer':
            if not -math.pi / 2 <= v[0] <= math.pi / 2:
                return f'pitch {v[0]:.4g} rad outside [-pi/2, pi/2]'
            if not -math.pi <= v[1] <= math.pi:
                return f'roll {v[1]:.4g} rad outside [-pi, pi]'
        elif sensor == 'pressure':
            if not lim.min_pressure <= v[0] <= lim.max_pressure:
                return (f'{v[0]:.6g} Pa outside [{lim.min_pressure:.6g}, '
                        f'{lim.max_pressure:.6g}] Pa (max depth {lim.max_depth:g} m)')
        elif sensor == 'dvl':
            norm = math.hypot(*v[:3])
            if norm > lim.max_velocity:
                return f'velocity |v| {norm:.4g} m/s beyond {lim.max_velocity:g} m/s'
            if len(v) == 4 and not 0.0 <= v[3] <= lim.max_altitude:
                return f'altitude {v[3]:.4g} m outside [0, {lim.max_altitude:g}] m'
        elif abs(v[0]) > lim.max_shaft_speed:
            return f'shaft speed {v[0]:.4g} rad/s beyond +-{lim.max_shaft_speed:.5g} rad/s'
        return None

    # ------------------------------------------------------------ rates of change
    def _change(self, sensor: str, v: tuple, ref: tuple, dt: float) -> str | None:
        lim = self.limits

        def too_fast(what, change, rate, margin, unit):
            allowed = rate * dt + margin
            if change > allowed:
                return (f'{what} changed by {change:.4g} {unit} in {dt:.3g} s (at most '
                        f'{rate:g} {unit}/s * dt + {margin:g} {unit} = {allowed:.4g} {unit})')
            return None

        if sensor == 'compass':
            return too_fast('heading', abs(_wrap(v[0] - ref[0])), lim.max_heading_rate,
                            lim.heading_margin, 'rad')
        if sensor == 'gyro':
            return too_fast('body rate', math.dist(v, ref), lim.max_angular_acceleration,
                            lim.rate_margin, 'rad/s')
        if sensor == 'inclinometer':
            return (too_fast('pitch', abs(v[0] - ref[0]), lim.max_attitude_rate,
                             lim.attitude_margin, 'rad')
                    or too_fast('roll', abs(_wrap(v[1] - ref[1])), lim.max_attitude_rate,
                                lim.attitude_margin, 'rad'))
        if sensor == 'pressure':
            return too_fast('depth', abs(v[0] - ref[0]) / lim.rho_g, lim.max_depth_rate,
                            lim.depth_margin, 'm')
        if sensor == 'dvl':
            return too_fast('velocity', math.dist(v[:3], ref[:3]), lim.max_acceleration,
                            lim.velocity_margin, 'm/s')
        return None
