"""Safety supervisor: the operating envelope of the vehicle and the abort it triggers.

The envelope (SI units, marine conventions: depth positive DOWN, pitch nose-up positive):

  max_depth         m     depth from the pressure sensor must stay <= this
  min_altitude      m     altitude over the sea floor, checked only while the DVL has
                          bottom lock, must stay >= this
  max_pitch         rad   |pitch| from the inclinometer <= this
  max_roll          rad   |roll| from the inclinometer <= this
  max_mission_time  s     the mission must finish within this
  max_sensor_age    s     every supervised sensor must have given a valid sample within
                          this (DVL: a sample with bottom lock, only while the altitude
                          is within the DVL's range is expected -- see ``dvl_required``)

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

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'envelope {f.name} must be a finite number > 0, '
                                 f'got {value!r}')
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


@dataclass(frozen=True)
class Violation:
    limit: str          # the Envelope field
    value: float
    reason: str


class Supervisor:
    """Envelope checks; feed valid sensor samples, call ``check`` at every update."""

    def __init__(self, envelope: Envelope = Envelope(), sensors=SUPERVISED_SENSORS):
        self.envelope = envelope
        self.sensors = tuple(sensors)
        self.last_valid = {name: None for name in self.sensors}
        self.start = None

    def feed(self, sensor: str, t: float) -> None:
        if sensor in self.last_valid and math.isfinite(t):
            last = self.last_valid[sensor]
            if last is None or t > last:
                self.last_valid[sensor] = t

    def begin(self, t: float) -> None:
        """Start supervising at t (the mission start): a sensor never heard from is as
        old as the time since then."""
        self.start = t

    def sensor_ages(self, t: float) -> dict:
        """s since each sensor's last valid sample (or since ``begin``; 0 before it)."""
        start = t if self.start is None else self.start
        return {n: t - (last if last is not None else start)
                for n, last in self.last_valid.items()}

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
                never = self.last_valid[name] is None
                return Violation('max_sensor_age', age, (
                    f'no valid {name} sample ' + ('since the start, ' if never else '')
                    + f'for {age:.2f} s (max_sensor_age {e.max_sensor_age:g} s)'))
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
