"""Sensor physics: what each onboard sensor measures, given the true vehicle state.

Ideal measurements (no noise) in the conventions of the messages they feed:
  * pressure: absolute pressure at the sensor, Pa = p_atm + rho g z_sensor;
  * compass: magnetic heading, rad in [0, 2 pi), clockwise from north;
  * inclinometer: pitch (nose up +) and roll (starboard down +) from the gravity
    vector seen in the body frame;
  * gyro: body angular rates, returned in FLU (REP-103) for sensor_msgs/Imu;
  * DVL: velocity over ground at the DVL (lever arm omega x r), in the DVL frame
    (FLU), with bottom lock only when the altitude is within the DVL's range;
  * propeller counter: shaft speed, rad/s.
Mounting offsets are body-frame FRD vectors (m) from the model origin.
No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from utm_auv_common.rotation import body_to_ned

from .frames import wrap_2pi
from .vehicle_model import N, P, PHI, PSI, Q, R, THETA, U, V, W, Z


@dataclass(frozen=True)
class SensorConfig:
    water_density: float = 1025.0          # kg/m^3, sea water
    gravity: float = 9.81                  # m/s^2
    atmospheric_pressure: float = 101325.0  # Pa
    pressure_offset: tuple = (0.0, 0.0, 0.0)   # m, FRD, pressure port from the origin
    dvl_offset: tuple = (0.0, 0.0, 0.0)        # m, FRD, DVL transducer from the origin
    dvl_min_altitude: float = 0.5          # m: closer than this the DVL loses lock
    dvl_max_altitude: float = 90.0         # m: bottom-track range (600 kHz class)
    sea_floor_depth: float = 60.0          # m, flat sea floor (NED z of the bottom)
    magnetic_declination: float = 0.0      # rad, east positive: magnetic = true - declination

    def __post_init__(self):
        for name in ('water_density', 'gravity', 'dvl_max_altitude'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'sensor config: {name} must be finite and > 0, got {value!r}')
        for name in ('atmospheric_pressure', 'dvl_min_altitude', 'sea_floor_depth',
                     'magnetic_declination'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f'sensor config: {name} must be finite, got {value!r}')
        for name in ('pressure_offset', 'dvl_offset'):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(c) for c in value):
                raise ValueError(f'sensor config: {name} must be 3 finite numbers')


def sensor_depth(x, offset) -> float:
    """NED depth (m) of a point at body offset ``offset`` (FRD)."""
    return x[Z] + body_to_ned(x[PHI], x[THETA], x[PSI], offset)[2]


def pressure(x, cfg: SensorConfig) -> float:
    """Absolute pressure (Pa) at the pressure port: the atmosphere when the port is out
    of the water (never less)."""
    return cfg.atmospheric_pressure + cfg.water_density * cfg.gravity * max(
        0.0, sensor_depth(x, cfg.pressure_offset))


def depth_from_pressure(p: float, water_density: float, atmospheric_pressure: float,
                        gravity: float = 9.81) -> float:
    """Depth (m, positive down) from absolute pressure (Pa): hydrostatic inversion."""
    return (p - atmospheric_pressure) / (water_density * gravity)


def compass(x, cfg: SensorConfig) -> float:
    """Magnetic heading, rad in [0, 2 pi)."""
    return wrap_2pi(x[PSI] - cfg.magnetic_declination)


def inclinometer(x) -> tuple:
    """(pitch, roll) in rad from the gravity vector in the body frame."""
    phi, theta = x[PHI], x[THETA]
    gx = -math.sin(theta)
    gy = math.cos(theta) * math.sin(phi)
    gz = math.cos(theta) * math.cos(phi)
    return math.atan2(-gx, math.hypot(gy, gz)), math.atan2(gy, gz)


def gyro_flu(x) -> tuple:
    """Body angular rate (rad/s) in FLU: (p, -q, -r)."""
    return (x[P], -x[Q], -x[R])


def dvl(x, cfg: SensorConfig):
    """(velocity FLU m/s, altitude m, bottom_lock). Velocity is None without lock."""
    ox, oy, oz = cfg.dvl_offset
    u, v, w, p, q, r = x[U], x[V], x[W], x[P], x[Q], x[R]
    # Velocity of the transducer over ground: v + omega x r (FRD).
    vx = u + q * oz - r * oy
    vy = v + r * ox - p * oz
    vz = w + p * oy - q * ox
    altitude = cfg.sea_floor_depth - sensor_depth(x, cfg.dvl_offset)
    lock = cfg.dvl_min_altitude <= altitude <= cfg.dvl_max_altitude
    if not lock:
        return None, (altitude if altitude >= 0.0 else 0.0), False
    return (vx, -vy, -vz), altitude, True


def propeller(x) -> float:
    """Shaft speed (rad/s)."""
    return x[N]


@dataclass
class SensorSchedule:
    """Which sensors are due at integration step i, for sensors at integer sub-rates
    of the integration rate (deterministic: decided by the step index only)."""

    step_rate_hz: float
    rates_hz: dict
    divisors: dict = field(init=False)

    def __post_init__(self):
        self.divisors = {}
        for name, rate in self.rates_hz.items():
            if not (math.isfinite(rate) and rate > 0):
                raise ValueError(f'{name}: rate must be > 0 Hz, got {rate!r}')
            ratio = self.step_rate_hz / rate
            if rate > self.step_rate_hz or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(
                    f'{name}: rate {rate} Hz must divide the integration rate '
                    f'{self.step_rate_hz} Hz (e.g. {self.step_rate_hz / max(1, round(ratio))} Hz)')
            self.divisors[name] = int(round(ratio))
        # The due lists repeat with the least common multiple of the divisors.
        cycle = math.lcm(*self.divisors.values()) if self.divisors else 1
        self._cycle = [[name for name, d in self.divisors.items() if i % d == 0]
                       for i in range(cycle)] if cycle <= 10_000 else None

    def next_due(self, step_index: int) -> int:
        """The first step after ``step_index`` at which any sensor is due (the next one,
        without sensors)."""
        return min(((step_index // d + 1) * d for d in self.divisors.values()),
                   default=step_index + 1)

    def due(self, step_index: int) -> list:
        if self._cycle is not None:
            return list(self._cycle[step_index % len(self._cycle)])
        return [name for name, d in self.divisors.items() if step_index % d == 0]
