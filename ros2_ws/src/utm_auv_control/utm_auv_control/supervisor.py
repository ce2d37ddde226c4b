"""Safety supervisor: the operating envelope of the vehicle and the abort it triggers.

The envelope (SI units, marine conventions: depth positive DOWN, pitch nose-up positive):

  max_depth         m     depth from the pressure sensor must stay <= this
  min_altitude      m     altitude over the sea floor, checked only while the DVL has
                          bottom lock, must stay >= this
  max_pitch         rad   |pitch| from the inclinometer <= this
  max_roll          rad   |roll| from the inclinometer <= this
  max_mission_time  s     the mission must finish within this
  max_sensor_age    s     every supervised sensor must have given a valid sample within
                          this (DVL: with bottom lock -- leave 'dvl' out of the supervised
                          sensors where the sea floor is out of the DVL's range); a sensor
                          whose value has not changed for ``frozen_timeout`` is frozen and
                          its age counts from its last change
  min_speed         m/s   DVL speed over ground must not stay below this for longer than
                          ``min_speed_time`` s, 0 = off
  propeller_tolerance     the measured shaft speed must follow the command within
                          ``propeller_tolerance`` * |command| + 5 rad/s; a larger
                          difference for longer than ``propeller_time`` s is a lost
                          propeller (0 = off)

``Supervisor.check(t, reading)`` returns the first violation (a ``Violation`` with a
reason naming the limit and the value) or None. Checks take the readings the mission
node holds at t; a quantity that is unknown is not checked against its limit, but its
sensor's age is.

Abort: ``AbortPlan`` turns the abort into setpoints. Action 'surface' (default) holds
the heading setpoint, sets the speed to ``abort_speed`` and brings the depth setpoint
to 0 at the climb rate of a vehicle at ``abort_speed`` flying at ``abort_pitch``
(ramp from the depth at the abort: z_sp(t) = max(0, z_abort - abort_speed sin(abort_pitch)
(t - t_abort))), so the ascent is flown at about that pitch and no faster.
'surface_now' steps the depth setpoint to 0 at once (the depth loop's pitch limit then
bounds the climb). With the depth sensor lost the depth loop flies its own safe output
(a nose-up stern plane), which also makes the vehicle rise.

No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .watchdog import InputWatchdog

SUPERVISED_SENSORS = ('pressure', 'compass', 'gyro', 'inclinometer', 'dvl')
ABORT_ACTIONS = ('surface', 'surface_now')


@dataclass(frozen=True)
class Envelope:
    max_depth: float = 100.0
    min_altitude: float = 2.0
    max_pitch: float = math.radians(30.0)
    max_roll: float = math.radians(30.0)
    max_mission_time: float = 3600.0
    max_sensor_age: float = 2.0
    frozen_timeout: float = 2.0
    min_speed: float = 0.3
    min_speed_time: float = 5.0
    propeller_tolerance: float = 0.3
    propeller_time: float = 3.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0 \
                    or (value == 0.0 and f.name not in ('frozen_timeout', 'min_speed',
                                                           'propeller_tolerance')):
                raise ValueError(f'envelope {f.name} must be a finite number > 0 '
                                 f'(frozen_timeout, min_speed, propeller_tolerance: >= 0, 0 = off), got {value!r}')
        if self.max_pitch > math.pi / 2 or self.max_roll > math.pi:
            raise ValueError('envelope max_pitch must be <= pi/2 rad and max_roll <= pi rad')


@dataclass(frozen=True)
class Reading:
    """What the supervisor looks at, at one instant; None = unknown."""

    depth: float | None = None
    altitude: float | None = None       # only when the DVL has bottom lock
    pitch: float | None = None
    roll: float | None = None
    mission_time: float | None = None
    speed: float | None = None          # DVL surge speed over ground, with bottom lock
    propeller: float | None = None      # measured shaft speed, rad/s
    propeller_command: float | None = None   # commanded shaft speed, rad/s


@dataclass(frozen=True)
class Violation:
    limit: str          # the Envelope field
    value: float
    reason: str


class Supervisor:
    """Envelope checks; feed valid sensor samples, call ``check`` at every update."""

    def __init__(self, envelope: Envelope = Envelope(), sensors=SUPERVISED_SENSORS):
        unknown = set(sensors) - set(SUPERVISED_SENSORS)
        if unknown:
            raise ValueError(f'supervised sensors: unknown {sorted(unknown)} (known: '
                             f'{", ".join(SUPERVISED_SENSORS)})')
        self.envelope = envelope
        self.sensors = tuple(sensors)
        self.watchdog = InputWatchdog({n: envelope.max_sensor_age for n in self.sensors},
                                      envelope.frozen_timeout)
        self.slow_since = None
        self.mismatch_since = None

    @property
    def last_valid(self) -> dict:
        return self.watchdog.last

    def feed(self, sensor: str, t: float, value=None) -> None:
        """A valid sample of ``sensor`` (value: for the frozen check) arrived at t."""
        if sensor in self.watchdog.last:
            self.watchdog.feed(sensor, t, value)

    def begin(self, t: float) -> None:
        """Start supervising at t (the mission start): a sensor never heard from is as
        old as the time since then."""
        self.watchdog.start = t

    def sensor_ages(self, t: float) -> dict:
        """s since each sensor's last valid sample or last change of a frozen value
        (since ``begin`` for one never heard from; 0 before it)."""
        return self.watchdog.ages(t)

    def check(self, t: float, reading: Reading) -> Violation | None:
        e = self.envelope
        d = reading.depth
        if _known(d) and d > e.max_depth:
            return Violation('max_depth', d, f'depth {d:.2f} m exceeds max_depth '
                                             f'{e.max_depth:g} m')
        a = reading.altitude
        if _known(a) and a < e.min_altitude:
            return Violation('min_altitude', a, f'altitude {a:.2f} m below min_altitude '
                                                f'{e.min_altitude:g} m')
        for name, value, limit in (('max_pitch', reading.pitch, e.max_pitch),
                                   ('max_roll', reading.roll, e.max_roll)):
            if _known(value) and abs(value) > limit:
                what = name[4:]
                return Violation(name, value, f'{what} {math.degrees(value):.1f} deg beyond '
                                              f'{name} {math.degrees(limit):g} deg')
        mt = reading.mission_time
        if _known(mt) and mt > e.max_mission_time:
            return Violation('max_mission_time', mt, f'mission time {mt:.1f} s exceeds '
                                                     f'max_mission_time {e.max_mission_time:g} s')
        for name, age in self.sensor_ages(t).items():
            if age > e.max_sensor_age:
                if self.watchdog.frozen(name, t):
                    what = f'{name} frozen (the same value) '
                else:
                    never = self.last_valid[name] is None
                    what = f'no valid {name} sample ' + ('since the start, ' if never else '')
                return Violation('max_sensor_age', age, (
                    what + f'for {age:.2f} s (max_sensor_age {e.max_sensor_age:g} s)'))
        u = reading.speed
        if e.min_speed > 0.0 and _known(u):
            if u >= e.min_speed:
                self.slow_since = None
            else:
                if self.slow_since is None:
                    self.slow_since = t
                if t - self.slow_since > e.min_speed_time:
                    return Violation('min_speed', u, (
                        f'speed {u:.2f} m/s below min_speed {e.min_speed:g} m/s for '
                        f'{t - self.slow_since:.1f} s'))
        n, n_cmd = reading.propeller, reading.propeller_command
        if e.propeller_tolerance > 0.0 and _known(n) and _known(n_cmd):
            if abs(n - n_cmd) <= e.propeller_tolerance * abs(n_cmd) + 5.0:
                self.mismatch_since = None
            else:
                if self.mismatch_since is None:
                    self.mismatch_since = t
                if t - self.mismatch_since > e.propeller_time:
                    rpm = 60.0 / (2.0 * math.pi)
                    return Violation('propeller_tolerance', n, (
                        f'propeller at {n * rpm:.0f} rpm, commanded {n_cmd * rpm:.0f} rpm, '
                        f'for {t - self.mismatch_since:.1f} s (propeller lost)'))
        return None


def _known(value) -> bool:
    return value is not None and math.isfinite(value)


@dataclass(frozen=True)
class AbortPlan:
    action: str = 'surface'
    abort_speed: float = 1.0             # m/s
    abort_pitch: float = math.radians(10.0)   # rad, climb pitch of the 'surface' ramp

    def __post_init__(self):
        if self.action not in ABORT_ACTIONS:
            raise ValueError(f'abort action must be one of {ABORT_ACTIONS}, '
                             f'got {self.action!r}')
        if not (math.isfinite(self.abort_speed) and 0.0 <= self.abort_speed <= 3.0):
            raise ValueError(f'abort_speed must be in [0, 3] m/s, got {self.abort_speed!r}')
        if not (math.isfinite(self.abort_pitch) and 0.0 < self.abort_pitch <= math.pi / 4):
            raise ValueError(f'abort_pitch must be in (0, pi/4] rad, got {self.abort_pitch!r}')

    @property
    def climb_rate(self) -> float:
        """m/s of the depth-setpoint ramp."""
        return self.abort_speed * math.sin(self.abort_pitch)

    def setpoints(self, t: float, t_abort: float, depth_at_abort: float | None,
                  heading_setpoint: float):
        """(speed m/s, heading rad, depth m) to fly at t, after an abort at t_abort."""
        if self.action == 'surface_now' or depth_at_abort is None \
                or not math.isfinite(depth_at_abort) or self.climb_rate <= 0.0:
            depth = 0.0
        else:
            depth = max(0.0, depth_at_abort - self.climb_rate * max(0.0, t - t_abort))
        return self.abort_speed, heading_setpoint, depth
