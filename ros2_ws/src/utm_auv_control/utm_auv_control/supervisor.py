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
  escalation_time   s     during an abort: how long a stage has to bring the attitude
                          back, and how long it may sink (see Escalation below)
  sink_margin       m     during an abort: deeper than the shallowest depth of the
                          stage by more than this is sinking

Sensor feed: ``feed`` takes each valid sample; with a ``Plausibility``
(``plausibility.py``) an implausible one is rejected (it does not count as fresh, and the
caller must not use its value) and the verdict is returned for the caller to report.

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

Escalation: the supervisor keeps watching after the abort (``abort`` starts stage 1,
``watch_abort`` at every update and check_period). The stages (``STAGE_NAMES``):

  0 mission         no abort
  1 abort           the abort setpoints above; the loops fly with their own gains
  2 abort gains     the loops switch to the fixed conservative gains ``ABORT_GAINS`` of
                    their controller module (``LoopStage``; limits: the lower of the
                    configured and the abort value)
  3 safe actuators  propeller stopped (0), rudder and stern plane at their safe outputs
                    (rudder 0, stern plane -5 deg: nose up), whatever the inputs

Stage 1 goes to 2, and 2 to 3, when during that stage either
  - |pitch| or |roll| is beyond max_pitch / max_roll ``escalation_time`` s or more after
    the stage began (still, or again: the stage has that long to bring the attitude
    back, so the attitude that caused the abort does not count), or
  - the depth stays more than ``sink_margin`` below the shallowest depth of the stage for
    ``escalation_time`` s (the abort is not rising).
Only fresh values count (inclinometer and pressure within max_sensor_age). Each change
is a ``StageChange`` with a reason naming the stage, the quantity and the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .plausibility import ACCEPTED, SENSORS as PLAUSIBILITY_SENSORS, Plausibility, Verdict
from .watchdog import InputWatchdog

SUPERVISED_SENSORS = ('pressure', 'compass', 'gyro', 'inclinometer', 'dvl')
ABORT_ACTIONS = ('surface', 'surface_now')
STAGE_MISSION, STAGE_ABORT, STAGE_ABORT_GAINS, STAGE_SAFE_ACTUATORS = 0, 1, 2, 3
STAGE_NAMES = ('mission', 'abort', 'abort gains', 'safe actuators')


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
    escalation_time: float = 10.0
    sink_margin: float = 1.0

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


@dataclass(frozen=True)
class StageChange:
    stage: int          # the new stage, an index of STAGE_NAMES
    reason: str         # e.g. 'stage 2 (abort gains): pitch 31.2 deg beyond max_pitch ...'


class Supervisor:
    """Envelope checks; feed valid sensor samples, call ``check`` at every update."""

    def __init__(self, envelope: Envelope = Envelope(), sensors=SUPERVISED_SENSORS,
                 plausibility: Plausibility | None = None):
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
        self.plausibility = plausibility
        self.stage = STAGE_MISSION
        self.stage_since = None
        self._shallowest = None         # m, the shallowest fresh depth of the stage
        self._sinking_since = None

    @property
    def last_valid(self) -> dict:
        return self.watchdog.last

    def feed(self, sensor: str, t: float, value=None, stamp: float | None = None) -> Verdict:
        """A valid sample of ``sensor`` (value: for the plausibility and frozen checks)
        stamped ``stamp`` (s, default t) arrived at t. An implausible one (with a
        Plausibility) is not fresh; the verdict says so."""
        if self.plausibility is not None and value is not None \
                and sensor in PLAUSIBILITY_SENSORS:
            verdict = self.plausibility.check(sensor, t if stamp is None else stamp, value)
            if not verdict.ok:
                return verdict
        if sensor in self.watchdog.last:
            self.watchdog.feed(sensor, t, value)
        return ACCEPTED

    def begin(self, t: float) -> None:
        """Start supervising at t (the mission start): a sensor never heard from is as
        old as the time since then."""
        self.watchdog.start = t

    def sensor_ages(self, t: float) -> dict:
        """s since each sensor's last valid sample or last change of a frozen value
        (since ``begin`` for one never heard from; 0 before it)."""
        return self.watchdog.ages(t)

    def check(self, t: float, reading: Reading, ages: bool = True) -> Violation | None:
        """The first violation of the envelope at t (s, the clock of the arrival times)
        by ``reading``; with ``ages``, the sensor ages too (``check_ages``)."""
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
        v = self.check_ages(t) if ages else None
        if v is not None:
            return v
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

    def check_ages(self, t: float) -> Violation | None:
        """A supervised sensor with no valid sample (or a frozen value) for longer than
        max_sensor_age at t, or None. Judge it when every sample that has arrived by t
        has been fed (see MissionRuntime.check)."""
        e = self.envelope
        for name, age in self.sensor_ages(t).items():
            if age > e.max_sensor_age:
                if self.watchdog.frozen(name, t):
                    what = f'{name} frozen (the same value) '
                else:
                    never = self.last_valid[name] is None
                    what = f'no valid {name} sample ' + ('since the start, ' if never else '')
                return Violation('max_sensor_age', age, (
                    what + f'for {age:.2f} s (max_sensor_age {e.max_sensor_age:g} s)'))
        return None

    # ------------------------------------------------------------------ escalation
    def abort(self, t: float) -> StageChange | None:
        """The mission was aborted at t (by the envelope or on request): stage 1, from
        which ``watch_abort`` escalates. None when already aborted."""
        if self.stage != STAGE_MISSION:
            return None
        self._begin_stage(STAGE_ABORT, t)
        return StageChange(STAGE_ABORT, f'stage 1 ({STAGE_NAMES[1]})')

    def _begin_stage(self, stage: int, t: float) -> None:
        self.stage, self.stage_since = stage, t
        self._shallowest = None
        self._sinking_since = None

    def _fresh(self, sensor: str, t: float) -> bool:
        ages = self.sensor_ages(t)
        return sensor not in ages or ages[sensor] <= self.envelope.max_sensor_age

    def watch_abort(self, t: float, reading: Reading) -> StageChange | None:
        """During an abort (stages 1 and 2), the next stage when the abort diverges at
        t (see the module docstring), else None."""
        if self.stage not in (STAGE_ABORT, STAGE_ABORT_GAINS):
            return None
        e = self.envelope
        why = None
        if t - self.stage_since >= e.escalation_time and self._fresh('inclinometer', t):
            for name, value, limit in (('max_pitch', reading.pitch, e.max_pitch),
                                       ('max_roll', reading.roll, e.max_roll)):
                if _known(value) and abs(value) > limit:
                    why = (f'{name[4:]} {math.degrees(value):.1f} deg beyond {name} '
                           f'{math.degrees(limit):g} deg {t - self.stage_since:.1f} s into '
                           f'stage {self.stage} (escalation_time {e.escalation_time:g} s)')
                    break
        d = reading.depth
        if why is None and self._fresh('pressure', t) and _known(d):
            if self._shallowest is None or d < self._shallowest:
                self._shallowest = d
            if d > self._shallowest + e.sink_margin:
                if self._sinking_since is None:
                    self._sinking_since = t
                if t - self._sinking_since >= e.escalation_time:
                    why = (f'depth {d:.2f} m, more than sink_margin {e.sink_margin:g} m below '
                           f'the shallowest {self._shallowest:.2f} m of stage {self.stage} for '
                           f'{t - self._sinking_since:.1f} s (escalation_time '
                           f'{e.escalation_time:g} s)')
            else:
                self._sinking_since = None
        if why is None:
            return None
        self._begin_stage(self.stage + 1, t)
        return StageChange(self.stage, f'stage {self.stage} ({STAGE_NAMES[self.stage]}): {why}')


def _known(value) -> bool:
    return value is not None and math.isfinite(value)


@dataclass(frozen=True)
class AbortPlan:
    action: str = 'surface'
    abort_speed: float = 1.0             # m/s
    abort_pitch: float = math.radians(10.0)   # rad, climb pitch of the 'surface' ramp
    surfaced_depth: float = 0.5          # m: measured this shallow, the abort has surfaced
    surface_speed: float = 0.0           # m/s once surfaced: 0 stops the propeller

    def __post_init__(self):
        if self.action not in ABORT_ACTIONS:
            raise ValueError(f'abort action must be one of {ABORT_ACTIONS}, '
                             f'got {self.action!r}')
        if not (math.isfinite(self.abort_speed) and 0.0 <= self.abort_speed <= 3.0):
            raise ValueError(f'abort_speed must be in [0, 3] m/s, got {self.abort_speed!r}')
        if not (math.isfinite(self.abort_pitch) and 0.0 < self.abort_pitch <= math.pi / 4):
            raise ValueError(f'abort_pitch must be in (0, pi/4] rad, got {self.abort_pitch!r}')
        if not (math.isfinite(self.surfaced_depth) and 0.0 < self.surfaced_depth <= 10.0):
            raise ValueError(f'surfaced_depth must be in (0, 10] m, got {self.surfaced_depth!r}')
        if not (math.isfinite(self.surface_speed) and 0.0 <= self.surface_speed <= 3.0):
            raise ValueError(f'surface_speed must be in [0, 3] m/s, got {self.surface_speed!r}')

    @property
    def climb_rate(self) -> float:
        """m/s of the depth-setpoint ramp."""
        return self.abort_speed * math.sin(self.abort_pitch)

    def setpoints(self, t: float, t_abort: float, depth_at_abort: float | None,
                  heading_setpoint: float, surfaced: bool = False):
        """(speed m/s, heading rad, depth m) to fly at t, after an abort at t_abort; once
        ``surfaced``, surface_speed at the surface (0: the propeller stopped, the vehicle
        floats; > 0: it loiters on its heading)."""
        if surfaced:
            return self.surface_speed, heading_setpoint, 0.0
        if self.action == 'surface_now' or depth_at_abort is None \
                or not math.isfinite(depth_at_abort) or self.climb_rate <= 0.0:
            depth = 0.0
        else:
            depth = max(0.0, depth_at_abort - self.climb_rate * max(0.0, t - t_abort))
        return self.abort_speed, heading_setpoint, depth


def abort_parameters(parameters: dict, abort_gains: dict) -> dict:
    """A loop's controller parameters in stage 2: ``parameters`` with the gains replaced
    by ``abort_gains``; a limit (a ``max_*`` name) is the lower of the two."""
    out = dict(parameters)
    for name, value in abort_gains.items():
        out[name] = min(value, parameters[name]) if name.startswith('max_') else value
    return out


class LoopStage:
    """What one loop flies at each stage: ``controller`` is the controller to use (the
    given one; in stages 2 and 3 a fresh one of its class with ``abort_parameters``),
    ``fixed_output`` the output of stage 3 (else None). Returning below stage 2 gives
    the original controller back, reset."""

    def __init__(self, controller, stage3_output: float):
        if not math.isfinite(stage3_output):
            raise ValueError(f'stage-3 output must be finite, got {stage3_output!r}')
        self.normal = self.controller = controller
        self.stage3_output = float(stage3_output)
        self.stage = STAGE_MISSION

    def set_stage(self, stage: int) -> bool:
        """Go to ``stage`` (an index of STAGE_NAMES); True when the controller changed."""
        if stage not in range(len(STAGE_NAMES)):
            raise ValueError(f'unknown stage {stage!r} (0 to {len(STAGE_NAMES) - 1})')
        self.stage = stage
        if stage >= STAGE_ABORT_GAINS and self.controller is self.normal:
            cls = type(self.normal)
            self.controller = cls(**abort_parameters(self.normal.parameters, cls.ABORT_GAINS))
            return True
        if stage < STAGE_ABORT_GAINS and self.controller is not self.normal:
            self.controller = self.normal
            self.normal.reset()
            return True
        return False

    @property
    def fixed_output(self) -> float | None:
        return self.stage3_output if self.stage >= STAGE_SAFE_ACTUATORS else None
