"""The mission node's behaviour without ROS: mission clock, supervisor feed and checks,
abort and escalation, setpoints, status, diagnostics content (plain Python, no rclpy, no
message types).

``MissionRuntime`` is driven with plain values and returns plain data; the mission node
(``mission_node.py``) only turns messages into calls and the results into messages, and
the offline graph (``offline_graph.py``) can call it the same way.

Inputs (times are integer nanoseconds; ``stamp_ns`` is the sample's stamp, ``now_ns`` the
node clock when it arrived: sim time in the sim modes, wall time in real time):

  sample(name, stamp_ns, value, now_ns)   one sensor sample, ``name`` in INPUTS:
      pressure            float, absolute pressure Pa
      compass             float, heading rad (clockwise from north)
      dvl                 (vx, vy, vz, altitude) m/s and m, or None without bottom lock
      inclinometer        (pitch, roll) rad
      gyro                (x, y, z) body rates rad/s
      propeller           float, measured shaft speed rad/s
      propeller_command   float, the speed controller's command rad/s (stamp unused)
  check(now_ns)           between executor turns: the checks once per check_period
  start(now_ns)           the mission/start service
  abort(now_ns, reason)   the mission/abort service
  source_report(untrusted, text, now_ns)   a publisher that is not trusted / a flood
  operator(loop, value, enabled, now_ns)   an operator setpoint (operator/<loop>)

Each returns an ``Output``: a list, in publishing order, of
  SetpointsOut     the three setpoints in force at ``stamp_ns`` (one per update)
  StatusOut        the MissionStatus fields (without the run id)
  StageOut         a safety-stage change (supervisor.STAGE_NAMES) with its reason
  DiagnosticsOut   the supervisor's report: level OK/WARN/ERROR, message, key-values
  Event            (t, source, level, text) for the log (t: s on the clock of the input)
and, from the services, ``result`` (success, message).

Semantics (as the mission node's docstring states them):

* The mission clock is the pressure sample: each one is paired by stamp with the compass
  and DVL samples (``input_sync.StampSync``, within ``sync_slop``) and gives one update
  on its stamp, so arrival order does not matter. The mission starts at the first
  pressure sample at or after ``start_time`` (with ``autostart``; else after ``start``).
  Mission time never goes back (a stale sample counts as now).
* Every update publishes the three setpoints and the status, stamped with the pressure
  sample's stamp (lockstep: a controller pairs each of its samples with the setpoint of
  the same stamp).
* Supervisor feed: every valid sample (finite; DVL with bottom lock) goes through the
  supervisor's plausibility check on its arrival time; an implausible one is not used
  and is reported once per episode (an Event and the next diagnostics). The envelope is
  checked on every update with the latest valid readings: depth from pressure, altitude
  and speed from the DVL (with bottom lock), pitch and roll from the inclinometer,
  the shaft speed against a propeller command younger than 1 s.
* The sensor ages are judged in ``check``, once per check_period of node clock, not at
  the updates: the node calls ``check`` once it has taken every message waiting
  (``run_node``), while an update can come from a pressure sample taken before the
  other sensors' samples that waited with it (after a stall of the machine, a node
  takes one topic's backlog, then the next one's). With no pressure-driven update for
  2 check periods, ``check`` runs all the checks (a lost pressure sensor is noticed)
  and, once aborted, publishes the abort setpoints once per check_period.
* Abort (violation or ``abort``): state ABORTED with the reason, stage 1, the abort
  setpoints from then on (``supervisor.AbortPlan``: the ramp starts at the measured
  depth, never deeper than the planned one); then ``Supervisor.watch_abort`` escalates
  (stage 2, 3), each change in the status message, an Event and the diagnostics.
* Operator control (``operator``, from the operator/<loop> topics, OPERATOR_LOOPS):
  while the mission runs and has not aborted, an operator setpoint with enabled true
  takes that loop over: from the next update its setpoint is the operator's value
  (checked: speed 0 to MAX_SPEED_M_S, heading finite within +-4 pi, wrapped to
  [0, 2 pi), depth within [min_depth, max_depth]; a refused one changes nothing and is
  said why); enabled false hands the loop back to the mission. While any loop is the
  operator's, the leg's clock is paused (``MissionRunner.pause``): its end condition
  and timeout wait, and the leg goes on with the time it had left once every loop is
  back. The status lists the operator's loops (``StatusOut.operator_loops``) and its
  message says 'operator: heading 90 deg'. The supervisor checks the whole envelope
  as before (max_mission_time counts the paused time); an abort ends operator control
  and later operator setpoints are refused. ``operator_timeout`` (0: never) hands every
  loop back when no operator setpoint has come for that long (node clock).
* Diagnostics once a second: on the node clock (``check``), or in lockstep at the first
  sample instant of each second, without the sensor ages (arrival times are the
  machine's, not the run's).

Parameters: ``PARAMETERS`` declares those of the runtime (typed, with range and unit; the
defaults of the envelope and the abort plan are those of ``supervisor.Envelope`` and
``supervisor.AbortPlan``), ``check_parameters`` checks a whole set, and
``RuntimeConfig.from_parameters`` builds the configuration. ``RUNTIME_SETTABLE`` may change
while the mission flies (``check_change`` then ``apply``); the others are read at start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping

from utm_auv_common.parameters import Param, check
from utm_auv_common.periodic import Periodic

from .input_sync import StampSync
from .mission import (MAX_SPEED_M_S, STATE_NAMES, Measurement, Mission, MissionRunner,
                      check_depth_limits)
from .plausibility import Limits, Plausibility
from .supervisor import (ABORT_ACTIONS, SUPERVISED_SENSORS, AbortPlan, Envelope, Reading,
                         Supervisor)

SENSORS = ('pressure', 'compass', 'dvl', 'inclinometer', 'gyro', 'propeller')
INPUTS = SENSORS + ('propeller_command',)
OPERATOR_LOOPS = ('speed', 'heading', 'depth')
"""The loops an operator can take over (topics operator/<loop>)."""
MAX_OPERATOR_HEADING = 4.0 * math.pi     # rad, as the controllers' setpoint range
PROPELLER_COMMAND_MAX_AGE_NS = 1_000_000_000
"""An older propeller command is not compared with the shaft speed (with the speed
controller gone the plant's command watchdog acts; a stale command is no lost propeller)."""
OK, WARN, ERROR = 0, 1, 2            # diagnostic_msgs/DiagnosticStatus levels


# ------------------------------------------------------------------- parameters
_E, _A = Envelope(), AbortPlan()
_SPECS = (
    Param('start_time', 0.0,
          'mission start on the node clock (sim time from 0 in sim mode); the mission '
          'starts at the first pressure sample at or after it',
          unit='s', minimum=0.0, maximum=1.0e6, read_only=True),
    Param('autostart', True,
          'start at start_time_s; false: wait for the mission/start service '
          '(std_srvs/Trigger), e.g. from the station',
          type='bool', read_only=True),
    Param('water_density', 1025.0, 'for depth from pressure', unit='kg/m^3', minimum=990.0,
          maximum=1050.0, read_only=True),
    Param('atmospheric_pressure', 101325.0, 'for depth from pressure', unit='Pa',
          minimum=80000.0, maximum=110000.0, read_only=True),
    Param('gravity', 9.81, 'for depth from pressure', unit='m/s^2', minimum=9.7, maximum=9.9,
          read_only=True),
    Param('sync_slop', 0.025, 'largest stamp difference between paired sensor samples',
          unit='s', minimum=0.0, maximum=1.0, read_only=False),
    # Safety supervisor (see supervisor.py); SI units, depth positive down.
    Param('supervisor', True, 'check the envelope and abort on a violation', type='bool',
          read_only=True),
    Param('max_depth', _E.max_depth,
          'abort deeper than this; a mission leg deeper is refused', unit='m', minimum=1.0,
          maximum=1000.0, read_only=True),
    Param('min_depth', 1.0,
          "a mission leg shallower than this is refused, except 'depth: surface' (the "
          'hull, 0.53 m across, stays under; the abort still surfaces)',
          unit='m', minimum=0.0, maximum=1000.0, read_only=True),
    Param('min_altitude', _E.min_altitude,
          'over the sea floor (DVL with bottom lock), abort below', unit='m', minimum=0.1,
          maximum=1000.0, read_only=True),
    Param('max_pitch', _E.max_pitch, 'abort beyond |pitch|', unit='rad', minimum=0.01,
          maximum=math.pi / 2, read_only=True),
    Param('max_roll', _E.max_roll, 'abort beyond |roll|', unit='rad', minimum=0.01,
          maximum=math.pi, read_only=True),
    Param('max_mission_time', _E.max_mission_time, 'abort when the mission runs longer',
          unit='s', minimum=1.0, maximum=1.0e6, read_only=True),
    Param('max_sensor_age', _E.max_sensor_age,
          'abort when a supervised sensor gave no valid sample for longer', unit='s',
          minimum=0.01, maximum=60.0, read_only=True),
    Param('frozen_timeout', _E.frozen_timeout,
          'a supervised sensor repeating exactly the same value this long is frozen '
          '(0 = no check)',
          unit='s', minimum=0.0, maximum=60.0, read_only=True),
    Param('min_speed', _E.min_speed,
          'abort when the DVL speed stays below this (0 = off) ...', unit='m/s', minimum=0.0,
          maximum=3.0, read_only=True),
    Param('min_speed_time', _E.min_speed_time, '... for longer than this', unit='s',
          minimum=0.1, maximum=3600.0, read_only=True),
    Param('propeller_tolerance', _E.propeller_tolerance,
          'abort when the shaft speed differs from its command by more than this '
          'fraction + 5 rad/s (0 = off) ...',
          unit='', minimum=0.0, maximum=10.0, read_only=True),
    Param('propeller_time', _E.propeller_time, '... for longer than this', unit='s',
          minimum=0.1, maximum=3600.0, read_only=True),
    Param('escalation_time', _E.escalation_time,
          'during an abort: attitude beyond max_pitch_rad/max_roll_rad this long after a stage '
          'began, or sinking this long, escalates',
          unit='s', minimum=0.1, maximum=3600.0, read_only=False),
    Param('sink_margin', _E.sink_margin,
          'during an abort: deeper than the shallowest depth of the stage by more than '
          'this is sinking',
          unit='m', minimum=0.1, maximum=100.0, read_only=False),
    Param('supervised_sensors', SUPERVISED_SENSORS,
          'sensors whose age (max_sensor_age_s) is supervised', choices=SUPERVISED_SENSORS,
          read_only=True),
    Param('abort_action', _A.action,
          "'surface' (climb at abort_pitch_rad) or 'surface_now' (depth setpoint 0 at once)",
          choices=ABORT_ACTIONS, read_only=False),
    Param('abort_speed', _A.abort_speed, 'speed setpoint after an abort', unit='m/s',
          minimum=0.0, maximum=3.0, read_only=False),
    Param('abort_pitch', _A.abort_pitch, 'climb pitch of the surface ramp after an abort',
          unit='rad', minimum=0.01, maximum=math.pi / 4, read_only=False),
    Param('surfaced_depth', _A.surfaced_depth,
          'during an abort: a measured depth this shallow is surfaced (the status says so, '
          'and the speed setpoint becomes surface_speed_m_s)', unit='m', minimum=0.01,
          maximum=10.0, read_only=False),
    Param('surface_speed', _A.surface_speed,
          'speed setpoint once an abort has surfaced: 0 stops the propeller (the vehicle '
          'floats), more loiters on the abort heading', unit='m/s', minimum=0.0,
          maximum=3.0, read_only=False),
    Param('operator_timeout', 0.0,
          'operator control: with no operator setpoint for this long (node clock) every '
          'loop goes back to the mission (0 = never)', unit='s', minimum=0.0,
          maximum=3600.0, read_only=False),
    Param('check_period', 0.1,
          'node clock between sensor-age checks (at most max_sensor_age_s / 2)', unit='s',
          minimum=0.001, maximum=10.0, read_only=False),
    Param('lockstep', False,
          'lockstep sim time: the periodic diagnostics follow the sample '
          'stamps and carry no arrival-time values, so that a run is '
          'reproducible to the byte',
          type='bool', read_only=True),
)
PARAMETERS: dict[str, Param] = {s.name: s for s in _SPECS}
"""The runtime's parameters (the mission node declares them, and its own)."""

RUNTIME_SETTABLE = frozenset(n for n, s in PARAMETERS.items() if not s.read_only)
"""May change while the mission flies (none of them can loosen the envelope or abort a
mission that is within it); the others are read at start. An abort plan changed during
an abort continues from the depth setpoint reached."""


_ABORT_PARAMETERS = {f.name: 'abort_action' if f.name == 'action' else f.name
                     for f in fields(AbortPlan)}
"""AbortPlan field -> its parameter name."""


def defaults() -> dict:
    """Parameter name -> default value (string arrays as lists, as ROS holds them)."""
    return {n: list(s.default) if s.type == 'str_array' else s.default
            for n, s in PARAMETERS.items()}


def check_parameters(values: Mapping, specs: Mapping = PARAMETERS) -> str | None:
    """Why a set of parameter values (names of ``specs``; missing ones take their
    defaults) is refused, or None: each value valid for its spec; the sensor ages checked
    at least twice per max_sensor_age (check_period <= max_sensor_age / 2: with the
    pressure sensor gone, the mission clock, they are checked once per check_period);
    min_depth <= max_depth."""
    for name, value in values.items():
        if name in specs:
            reason = check(specs[name], value)
            if reason:
                return reason
    v = {**defaults(), **values}
    ros = {name: spec.ros_name for name, spec in PARAMETERS.items()}
    if v['check_period'] > v['max_sensor_age'] / 2.0:
        return (f"{ros['check_period']} {v['check_period']!r} must be at most half of "
                f"{ros['max_sensor_age']} {v['max_sensor_age']!r}")
    if v['min_depth'] > v['max_depth']:
        return (f"{ros['min_depth']} {v['min_depth']!r} must not exceed {ros['max_depth']} "
                f"{v['max_depth']!r}")
    return None


def _default(name: str):
    return PARAMETERS[name].default


@dataclass(frozen=True)
class RuntimeConfig:
    """What a MissionRuntime is built from (see PARAMETERS for the meaning and units)."""

    envelope: Envelope = Envelope()
    sensors: tuple = SUPERVISED_SENSORS
    abort_plan: AbortPlan = AbortPlan()
    supervisor: bool = _default('supervisor')
    min_depth: float = _default('min_depth')
    start_time: float = _default('start_time')
    autostart: bool = _default('autostart')
    lockstep: bool = _default('lockstep')
    check_period: float = _default('check_period')
    operator_timeout: float = _default('operator_timeout')
    sync_slop: float = _default('sync_slop')
    water_density: float = _default('water_density')
    atmospheric_pressure: float = _default('atmospheric_pressure')
    gravity: float = _default('gravity')

    @classmethod
    def from_parameters(cls, values: Mapping) -> RuntimeConfig:
        """From parameter values (PARAMETERS names; others are ignored, missing ones
        take their defaults); ValueError with the reason of check_parameters."""
        v = {**defaults(), **{k: x for k, x in values.items() if k in PARAMETERS}}
        reason = check_parameters(v)
        if reason:
            raise ValueError(reason)
        return cls(envelope=Envelope(**{f.name: float(v[f.name]) for f in fields(Envelope)}),
                   sensors=tuple(v['supervised_sensors']),
                   abort_plan=AbortPlan(**{f: v[p] if f == 'action' else float(v[p])
                                           for f, p in _ABORT_PARAMETERS.items()}),
                   **{f.name: v[f.name] for f in fields(cls)
                      if f.name not in ('envelope', 'sensors', 'abort_plan')})

    def parameters(self) -> dict:
        """The parameter values of this configuration (inverse of from_parameters)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ('envelope', 'sensors', 'abort_plan')}
        out.update({f.name: getattr(self.envelope, f.name) for f in fields(Envelope)})
        out.update({p: getattr(self.abort_plan, f) for f, p in _ABORT_PARAMETERS.items()})
        out.update(supervised_sensors=list(self.sensors))
        return out


# ------------------------------------------------------------------- outputs
@dataclass(frozen=True)
class SetpointsOut:
    stamp_ns: int
    speed: float            # m/s
    heading: float          # rad
    depth: float            # m, positive down
    enabled: bool = True
    speed_enabled: bool = True      # False: the speed loop released (propeller stopped)

    def enabled_for(self, loop: str) -> bool:
        """The ``enabled`` flag of ``loop``'s setpoint ('speed', 'heading', 'depth')."""
        return self.enabled and (loop != 'speed' or self.speed_enabled)


@dataclass(frozen=True)
class StatusOut:
    """The MissionStatus fields (state_code: the STATE_* constant, an index of
    mission.STATE_NAMES)."""

    stamp_ns: int
    state: str
    state_code: int
    leg_index: int
    leg_count: int
    leg_name: str
    time_in_leg: float
    mission_time: float
    message: str
    surfaced: bool = False          # an abort has brought the vehicle to the surface
    operator_loops: tuple = ()      # the loops whose setpoint is the operator's


@dataclass(frozen=True)
class StageOut:
    stage: int              # an index of supervisor.STAGE_NAMES
    reason: str


@dataclass(frozen=True)
class DiagnosticsOut:
    stamp_ns: int
    level: int              # OK, WARN, ERROR
    message: str
    values: tuple           # ((key, value str), ...)


@dataclass(frozen=True)
class Event:
    t: float                # s, on the clock of the input (the stamp, or now)
    source: str             # 'mission', 'supervisor', 'trust' or 'operator'
    level: str              # 'info', 'warning', 'error'
    text: str


@dataclass(frozen=True)
class ServiceResult:
    success: bool
    message: str


class Output(list):
    """What one call produced, in publishing order; ``result`` for the services."""

    result: ServiceResult | None = None

    def _of(self, kind) -> list:
        return [x for x in self if isinstance(x, kind)]

    @property
    def setpoints(self) -> list[SetpointsOut]:
        return self._of(SetpointsOut)

    @property
    def statuses(self) -> list[StatusOut]:
        return self._of(StatusOut)

    @property
    def stages(self) -> list[StageOut]:
        return self._of(StageOut)

    @property
    def diagnostics(self) -> list[DiagnosticsOut]:
        return self._of(DiagnosticsOut)

    @property
    def events(self) -> list[Event]:
        return self._of(Event)


# ------------------------------------------------------------------- runtime
def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
               for v in values)


def _valid(name: str, value):
    """The value of a usable sample in the supervisor's form (a tuple; finite; pressure
    >= 0; DVL with bottom lock), else None."""
    if value is None:
        return None
    values = tuple(value) if isinstance(value, (tuple, list)) else (value,)
    if len(values) != {'dvl': 4, 'inclinometer': 2, 'gyro': 3}.get(name, 1) \
            or not _finite(*values):
        return None
    if name == 'pressure' and values[0] < 0.0:
        return None
    return values


def _operator_text(loop: str, value: float) -> str:
    """'heading 90 deg', 'speed 1.2 m/s', 'depth 12 m'."""
    if loop == 'heading':
        return f'heading {math.degrees(value):.4g} deg'
    return f'{loop} {value:.4g} ' + ('m/s' if loop == 'speed' else 'm')


class MissionRuntime:
    """The mission node's behaviour on plain values (see the module docstring)."""

    def __init__(self, mission: Mission, config: RuntimeConfig = RuntimeConfig()):
        check_depth_limits(mission, float(config.min_depth), config.envelope.max_depth)
        self.mission = mission
        self.config = config
        self.p_atm = float(config.atmospheric_pressure)
        self.rho_g = float(config.water_density) * float(config.gravity)
        self.runner = MissionRunner(mission)
        self.supervisor_on = bool(config.supervisor)
        self.supervisor = Supervisor(config.envelope, tuple(config.sensors), Plausibility(
            Limits(atmospheric_pressure=self.p_atm, water_density=float(config.water_density),
                   gravity=float(config.gravity))))
        self.abort_plan = config.abort_plan
        self.check_period_ns = int(float(config.check_period) * 1e9)
        if self.check_period_ns <= 0:
            raise ValueError('check_period must be > 0 s')
        self.sync = StampSync(('compass', 'dvl'), slop_ns=int(float(config.sync_slop) * 1e9))
        self.lockstep = bool(config.lockstep)
        self.start_ns = int(round(float(config.start_time) * 1e9))
        self.start_requested = bool(config.autostart)
        self.last = {}                  # sensor -> latest valid value (as given)
        self.rejections = []            # implausible samples not reported yet
        self.intrusions = []            # reports of untrusted publishers, for diagnostics
        self.stage_reasons = []         # the escalations after the abort, for the status
        self.propeller_command = None   # (rad/s, arrival ns)
        self.t0_ns = None               # stamp of the mission start
        self.mission_clock = 0.0        # s, the latest mission time (never goes back)
        self.published_leg = None
        self.abort_t = None             # mission time of the abort, s
        self.abort_depth = None         # m, where the abort ramp starts
        self.surfaced_t = None          # mission time at which the abort surfaced, s
        self.abort_heading = 0.0
        self.last_t_ns = None           # newest pressure-update stamp
        self.check_schedule = Periodic()
        self.diagnostics_schedule = Periodic(aligned=self.lockstep)
        self.setpoints = None           # the SetpointsOut published last
        self.operator_setpoints = {}    # loop -> the operator's value (SI), in force
        self.operator_seen_ns = None    # node clock of the latest accepted operator setpoint
        self.route_complete_leg = None  # the waypoint leg the guidance reported complete

    # ---------------------------------------------------------------- inputs
    @property
    def stage(self) -> int:
        return self.supervisor.stage

    @property
    def state(self):
        """The mission.MissionState at the latest update."""
        return self.runner.state

    def route_complete(self, leg_index: int) -> None:
        """The guidance (guidance/state) reports the route of waypoint leg ``leg_index``
        (0-based) complete: that leg ends at the next update."""
        self.route_complete_leg = int(leg_index)

    def sample(self, name: str, stamp_ns: int, value, now_ns: int) -> Output:
        """One sample of input ``name`` (see INPUTS for the value forms) stamped
        ``stamp_ns``, arrived at ``now_ns``."""
        out = Output()
        if name == 'propeller_command':
            if _finite(value):
                self.propeller_command = (float(value), int(now_ns))
            return out
        if name not in SENSORS:
            raise ValueError(f'unknown input {name!r} (known: {", ".join(INPUTS)})')
        stamp_ns = int(stamp_ns)
        values = _valid(name, value)
        if values is not None:
            verdict = self.supervisor.feed(name, now_ns * 1e-9, values, stamp=stamp_ns * 1e-9)
            if verdict.ok:
                self.last[name] = values if len(values) > 1 else values[0]
            elif verdict.first:
                reason = f'supervisor: {verdict.reason} (stamp {stamp_ns * 1e-9:.3f} s)'
                self.rejections.append(reason)
                out.append(Event(stamp_ns * 1e-9, 'supervisor', 'warning',
                                 reason + ': not used until plausible again'))
        if name == 'pressure':
            released = self.sync.add_primary(stamp_ns, value)
        elif name in ('compass', 'dvl'):
            released = self.sync.add_secondary(name, stamp_ns, value)
        else:
            released = ()
        for synced in released:
            self._on_update(synced, now_ns, out)
        return out

    def check(self, now_ns: int) -> Output:
        """Call between executor turns: once per check_period of node clock, with no
        pressure-driven update for 2 periods, the checks (sensor ages) and, once aborted,
        the abort setpoints; not in lockstep, the diagnostics once a second."""
        out = Output()
        if now_ns <= 0:
            return out          # sim time before the first /clock
        if self.check_schedule.due(now_ns, self.check_period_ns):
            if self.last_t_ns is None or now_ns - self.last_t_ns > 2 * self.check_period_ns:
                self._supervise(now_ns, now_ns, out)
                if self.abort_t is not None:
                    self._publish_setpoints(self.runner.state, now_ns, out)
            else:
                self._check_ages(now_ns, out)
        timeout_ns = int(float(self.config.operator_timeout) * 1e9)
        if self.operator_setpoints and timeout_ns > 0 \
                and now_ns - self.operator_seen_ns > timeout_ns:
            self._end_operator_control(now_ns, (
                f'no operator setpoint for {self.config.operator_timeout:g} s '
                '(operator_timeout)'), out)
        if not self.lockstep:       # lockstep: at the sample instants
            self._periodic_diagnostics(now_ns, out)
        return out

    def operator(self, loop: str, value, enabled: bool, now_ns: int) -> Output:
        """An operator setpoint for ``loop`` (OPERATOR_LOOPS; value in SI: m/s, rad
        compass heading, m depth): enabled takes the loop over, not enabled hands it
        back to the mission (see the module docstring)."""
        if loop not in OPERATOR_LOOPS:
            raise ValueError(f'unknown loop {loop!r} (known: {", ".join(OPERATOR_LOOPS)})')
        out = Output()
        state = self.runner.state
        t = now_ns * 1e-9
        if state.state != 'running' or self.abort_t is not None:
            out.append(Event(t, 'operator', 'warning', (
                f'operator/{loop} refused: the mission is {state.state} (operator control '
                'only while it runs)')))
            return out
        if not enabled:
            if loop in self.operator_setpoints:
                del self.operator_setpoints[loop]
                self.operator_seen_ns = int(now_ns)
                out.append(Event(t, 'operator', 'info',
                                 f'{loop} back to the mission at {self.mission_clock:.1f} s'))
                if not self.operator_setpoints:
                    self._resume_mission(out)
            return out
        reason, si = self._operator_value(loop, value)
        if reason:
            out.append(Event(t, 'operator', 'warning', f'operator/{loop} refused: {reason}'))
            return out
        first = not self.operator_setpoints
        if first:
            self.runner.pause(self.mission_clock)
        new = loop not in self.operator_setpoints
        self.operator_setpoints[loop] = si
        self.operator_seen_ns = int(now_ns)
        if new:
            out.append(Event(t, 'operator', 'info', (
                f'operator takes {loop} at {self.mission_clock:.1f} s: '
                f'{_operator_text(loop, si)}'
                + ('; the leg is paused' if first else ''))))
        return out

    def _operator_value(self, loop: str, value) -> tuple:
        """(why refused or '', the value in SI)."""
        if not _finite(value):
            return f'value {value!r} is not a finite number', None
        value = float(value)
        if loop == 'speed':
            if not 0.0 <= value <= MAX_SPEED_M_S:
                return f'speed {value:g} m/s outside [0, {MAX_SPEED_M_S:g}] m/s', None
            return '', value
        if loop == 'heading':
            if abs(value) > MAX_OPERATOR_HEADING:
                return (f'heading {value:g} rad outside +-4 pi rad (a compass heading in '
                        'rad, clockwise from north)'), None
            heading = value % math.tau
            return '', 0.0 if heading >= math.tau else heading
        low, high = float(self.config.min_depth), self.config.envelope.max_depth
        if not low <= value <= high:
            return (f'depth {value:g} m outside [{low:g}, {high:g}] m (min_depth, '
                    'max_depth; positive down)'), None
        return '', value

    def _end_operator_control(self, now_ns: int, why: str, out: Output) -> None:
        loops = ', '.join(self.operator_setpoints)
        self.operator_setpoints = {}
        out.append(Event(now_ns * 1e-9, 'operator', 'warning',
                         f'operator control of {loops} ended: {why}'))
        self._resume_mission(out)

    def _resume_mission(self, out: Output) -> None:
        if self.runner.paused:
            state = self.runner.resume(self.mission_clock)
            out.append(Event(self.mission_clock, 'mission', 'info', (
                f"every loop back to the mission at {self.mission_clock:.1f} s: leg "
                f"{state.leg_index} '{state.leg_name}' goes on at "
                f'{state.time_in_leg:g} s into the leg')))

    def start(self, now_ns: int) -> Output:
        """The mission/start service: start at the next pressure sample (a mission
        waiting for it: autostart false)."""
        out = Output()
        if self.t0_ns is not None or self.start_requested:
            out.result = ServiceResult(False, f'not started: mission is {self.runner.state.state}'
                                       + (' (starts at start_time)' if self.t0_ns is None
                                          else ''))
            return out
        self.start_requested = True
        self.start_ns = 0
        out.append(Event(now_ns * 1e-9, 'mission', 'info',
                         'mission start requested (mission/start service)'))
        out.result = ServiceResult(True, 'starting at the next pressure sample')
        return out

    def abort(self, now_ns: int,
              reason: str = 'abort requested (mission/abort service)') -> Output:
        """The mission/abort service: abort at the latest update's stamp (now_ns before
        any); refused before the start and once the mission has ended."""
        out = Output()
        t_ns = self.last_t_ns if self.last_t_ns is not None else int(now_ns)
        success = self._abort(t_ns, now_ns, reason, out)
        state = self.runner.state
        out.result = ServiceResult(success, f'aborted at {state.mission_time:.2f} s' if success
                                   else f'not aborted: mission is {state.state}')
        return out

    def source_report(self, untrusted: bool, text: str, now_ns: int) -> Output:
        """A publisher that is not trusted (ERROR, in the next diagnostics) or a flood
        (WARN) on an input; the diagnostics at once (not in lockstep)."""
        out = Output([Event(now_ns * 1e-9, 'trust', 'error' if untrusted else 'warning', text)])
        if untrusted:
            self.intrusions.append(text)
        if now_ns > 0 and not self.lockstep:
            out.append(self.diagnostics(now_ns))
        return out

    # ------------------------------------------------------------ run-time changes
    def check_change(self, changes: Mapping) -> str | None:
        """Why run-time changes of parameters are refused, or None."""
        for name in changes:
            if name in PARAMETERS and name not in RUNTIME_SETTABLE:
                ros = PARAMETERS[name].ros_name
                return (f'parameter {ros} cannot change at run time: it is read at start '
                        f'(restart the node with -p {ros}:=... instead)')
        return check_parameters({**self.config.parameters(), **changes})

    def apply(self, changes: Mapping) -> None:
        """Apply run-time changes (RUNTIME_SETTABLE names) accepted by check_change."""
        reason = self.check_change(changes)
        if reason:
            raise ValueError(reason)
        config = RuntimeConfig.from_parameters({**self.config.parameters(), **changes})
        self.config = config
        self.supervisor.envelope = config.envelope
        self.sync.slop_ns = int(float(config.sync_slop) * 1e9)
        self.check_period_ns = int(float(config.check_period) * 1e9)
        if config.abort_plan != self.abort_plan and self.abort_t is not None:
            # The ramp goes on from where it is, with the new plan.
            _, _, depth = self.abort_plan.setpoints(self.mission_clock, self.abort_t,
                                                    self.abort_depth, self.abort_heading)
            self.abort_t, self.abort_depth = self.mission_clock, depth
        self.abort_plan = config.abort_plan

    # ---------------------------------------------------------------- readings
    def fresh_propeller_command(self, now_ns: int) -> float | None:
        """The latest propeller command if it arrived within 1 s (node clock), else None."""
        if self.propeller_command is None:
            return None
        value, t_ns = self.propeller_command
        return value if now_ns - t_ns <= PROPELLER_COMMAND_MAX_AGE_NS else None

    def reading(self, t_ns: int, now_ns: int) -> Reading:
        """What the supervisor looks at for an update stamped t: the latest valid values."""
        p, dvl, incl = self.last.get('pressure'), self.last.get('dvl'), \
            self.last.get('inclinometer')
        return Reading(
            depth=(p - self.p_atm) / self.rho_g if p is not None else None,
            altitude=dvl[3] if dvl is not None else None,
            pitch=incl[0] if incl is not None else None,
            roll=incl[1] if incl is not None else None,
            mission_time=(t_ns - self.t0_ns) * 1e-9 if self.t0_ns is not None else None,
            speed=dvl[0] if dvl is not None else None,
            propeller=self.last.get('propeller'),
            propeller_command=self.fresh_propeller_command(now_ns))

    def measurement(self, synced) -> Measurement:
        """The mission runner's measurement of a paired pressure sample."""
        dvl, compass, p = synced.secondary['dvl'], synced.secondary['compass'], synced.primary
        return Measurement(
            speed=dvl[0] if dvl is not None else None,
            heading=compass,
            depth=(p - self.p_atm) / self.rho_g if _finite(p) else None,
            route_complete_leg=self.route_complete_leg)

    def current_setpoints(self, t_ns: int) -> tuple:
        """(speed, heading, depth) in force at t: the leg's, or the abort plan's."""
        sp = self.runner.state.setpoints
        if self.abort_t is None:
            return sp.speed, sp.heading, sp.depth
        return self.abort_plan.setpoints((t_ns - self.t0_ns) * 1e-9, self.abort_t,
                                         self.abort_depth, self.abort_heading,
                                         surfaced=self.surfaced_t is not None)

    # ---------------------------------------------------------------- internals
    def _on_update(self, synced, now_ns: int, out: Output) -> None:
        t_ns = synced.stamp_ns
        self.last_t_ns = t_ns if self.last_t_ns is None else max(self.last_t_ns, t_ns)
        if self.t0_ns is None:
            if t_ns < self.start_ns or not self.start_requested:
                # Waiting (for start_time or the mission/start service): say so.
                self._publish_status(self.runner.state, t_ns, out)
                return
            if self.start_ns > 0 and t_ns > self.start_ns + 1_000_000:
                out.append(Event(t_ns * 1e-9, 'mission', 'warning', (
                    f'first pressure sample at {t_ns * 1e-9:.3f} s, after the start time '
                    f'{self.start_ns * 1e-9:.3f} s: the mission starts late')))
            self.t0_ns = t_ns
            self.mission_clock = 0.0
            self.supervisor.begin(now_ns * 1e-9)
            state = self.runner.start(0.0)
        else:
            # Mission time never goes back (a late or stale sample counts as now).
            t = self.mission_clock = max((t_ns - self.t0_ns) / 1e9, self.mission_clock)
            measured = self.measurement(synced)
            self.runner.update(t, measured)
            self._supervise(t_ns, now_ns, out, ages=False)
            self._watch_surfacing(t_ns, measured.depth, out)
            state = self.runner.state
        if state.leg_index != self.published_leg:
            self._log_leg(state, t_ns, out)
        self._publish_setpoints(state, t_ns, out)
        self._publish_status(state, t_ns, out)
        if self.lockstep:
            self._periodic_diagnostics(t_ns, out)

    def _supervise(self, t_ns: int, now_ns: int, out: Output, *, ages: bool = True) -> None:
        """Check the envelope (the sensor ages too with ``ages``) at t; abort on the first
        violation. After an abort, watch it and escalate when it diverges."""
        if self.supervisor_on and self.abort_t is not None:
            change = self.supervisor.watch_abort(now_ns * 1e-9, self.reading(t_ns, now_ns))
            if change is not None:
                self.stage_reasons.append(change.reason)
                out.append(Event(t_ns * 1e-9, 'supervisor', 'error',
                                 f'abort diverging at {self.mission_clock:.2f} s: '
                                 f'{change.reason}'))
                out.append(StageOut(change.stage, change.reason))
                self._publish_status(self.runner.state, t_ns, out)
                out.append(self.diagnostics(t_ns))
            return
        if not self.supervisor_on or self.t0_ns is None \
                or self.runner.state.state != 'running':
            return
        # Sensor ages on the node clock (arrival times), the rest from the readings.
        v = self.supervisor.check(now_ns * 1e-9, self.reading(t_ns, now_ns), ages=ages)
        if v is not None:
            self._abort(t_ns, now_ns, f'supervisor: {v.reason}', out)

    def _check_ages(self, now_ns: int, out: Output) -> None:
        """The sensor ages alone at now (``check``, pressure updates flowing): abort when
        one is beyond max_sensor_age."""
        if not self.supervisor_on or self.abort_t is not None or self.t0_ns is None \
                or self.runner.state.state != 'running':
            return
        v = self.supervisor.check_ages(now_ns * 1e-9)
        if v is not None:
            self._abort(now_ns, now_ns, f'supervisor: {v.reason}', out)

    def _abort(self, t_ns: int, now_ns: int, reason: str, out: Output) -> bool:
        if self.t0_ns is None or self.runner.state.finished:
            return False
        t = self.mission_clock = max((t_ns - self.t0_ns) * 1e-9, self.mission_clock)
        before = self.runner.state
        if self.operator_setpoints:
            self._end_operator_control(now_ns, 'the mission aborted', out)
        state = self.runner.abort(t, reason)
        self.abort_t = t
        # The ramp starts at the measured depth, but never deeper than the plan (a
        # bogus deep reading that caused the abort must not command a dive).
        measured = self.reading(t_ns, now_ns).depth
        planned = before.setpoints.depth
        self.abort_depth = planned if measured is None or not math.isfinite(measured) \
            else max(0.0, min(measured, planned))
        self.abort_heading = before.setpoints.heading
        out.append(Event(t_ns * 1e-9, 'supervisor', 'error',
                         f'mission aborted at {t:.2f} s in leg {before.leg_index} '
                         f"'{before.leg_name}': {reason}; action {self.abort_plan.action}"))
        change = self.supervisor.abort(now_ns * 1e-9)
        if change is not None:
            out.append(StageOut(change.stage, change.reason))
        self._publish_setpoints(state, t_ns, out)
        self._publish_status(state, t_ns, out)
        out.append(self.diagnostics(t_ns))
        return True

    def _watch_surfacing(self, t_ns: int, depth: float | None, out: Output) -> None:
        """During an abort: the first measured depth within surfaced_depth (at t) is the
        surface; from then on the status says so and the speed is surface_speed."""
        plan = self.abort_plan
        if self.abort_t is None or self.surfaced_t is not None or depth is None \
                or depth > plan.surfaced_depth:
            return
        t = self.surfaced_t = self.mission_clock
        what = ('propeller stopped' if plan.surface_speed == 0.0
                else f'loitering at {plan.surface_speed:g} m/s')
        out.append(Event(t_ns * 1e-9, 'mission', 'info', (
            f'surfaced at {t:.1f} s (depth {depth:.2f} m within surfaced_depth '
            f'{plan.surfaced_depth:g} m): {what}')))

    def _publish_setpoints(self, state, t_ns: int, out: Output) -> None:
        """The setpoints in force at t, on every update: a controller pairs each of its
        sensor samples with the setpoint of the same stamp."""
        sp = state.setpoints
        speed, heading, depth = sp.speed, sp.heading, sp.depth
        if self.abort_t is not None:
            speed, heading, depth = self.current_setpoints(t_ns)
        else:
            op = self.operator_setpoints
            speed, heading, depth = (op.get('speed', speed), op.get('heading', heading),
                                     op.get('depth', depth))
        # Surfaced with surface_speed 0: the speed loop is released (its neutral output,
        # the propeller stopped), not asked to hold 0 m/s (it would go astern).
        stopped = self.surfaced_t is not None and self.abort_plan.surface_speed == 0.0
        self.setpoints = SetpointsOut(t_ns, speed, heading, depth, True, not stopped)
        out.append(self.setpoints)

    def _log_leg(self, state, t_ns: int, out: Output) -> None:
        sp = state.setpoints
        self.published_leg = state.leg_index
        out.append(Event(t_ns * 1e-9, 'mission', 'info', (
            f"leg {state.leg_index} '{state.leg_name}' from t = "
            f'{state.mission_time - state.time_in_leg:g} s: speed {sp.speed:g} m/s, heading '
            f'{math.degrees(sp.heading):g} deg, depth {sp.depth:g} m')))

    def _publish_status(self, state, t_ns: int, out: Output) -> None:
        out.append(StatusOut(t_ns, state.state, STATE_NAMES.index(state.state),
                             state.leg_index, state.leg_count, state.leg_name,
                             state.time_in_leg, state.mission_time,
                             self.status_message(state), self.surfaced_t is not None,
                             tuple(self.operator_setpoints)))

    def status_message(self, state) -> str:
        """The state's message, with the abort's escalations after an abort, and
        'surfaced at T s' once it has surfaced."""
        surfaced = () if self.surfaced_t is None else (f'surfaced at {self.surfaced_t:.1f} s',)
        operator = () if not self.operator_setpoints else ('operator: ' + ', '.join(
            _operator_text(loop, v) for loop, v in self.operator_setpoints.items()),)
        return '; '.join((state.message, *operator, *self.stage_reasons, *surfaced))

    def _periodic_diagnostics(self, t_ns: int, out: Output) -> None:
        """The report once a second: on the node clock, or in lockstep at the first
        sample instant of each second."""
        if self.diagnostics_schedule.due(t_ns, 1_000_000_000):
            out.append(self.diagnostics(t_ns))

    def diagnostics(self, t_ns: int) -> DiagnosticsOut:
        """One report (the rejections and intrusions since the last one); in lockstep
        without the sensor ages (arrival times: the machine's, not the run's)."""
        state = self.runner.state
        level = (ERROR if state.state in ('aborted', 'failed') or self.intrusions else
                 WARN if self.rejections else OK)
        message = f'{state.state}: {self.status_message(state)}'
        if self.rejections:
            message += '; rejected: ' + '; '.join(self.rejections)
            self.rejections = []
        if self.intrusions:
            message += '; ' + '; '.join(self.intrusions)
            self.intrusions = []
        ages = {} if self.lockstep else self.supervisor.sensor_ages(t_ns * 1e-9)
        return DiagnosticsOut(t_ns, level, message, (
            ('state', state.state), ('leg', str(state.leg_index)),
            ('safety_stage', str(self.supervisor.stage)),
            *((f'age_{n}_s', f'{a:.3f}') for n, a in ages.items())))


__all__ = ['INPUTS', 'OPERATOR_LOOPS', 'PARAMETERS', 'RUNTIME_SETTABLE', 'SENSORS', 'DiagnosticsOut', 'Event',
           'MissionRuntime', 'Output', 'RuntimeConfig', 'ServiceResult', 'SetpointsOut',
           'StageOut', 'StatusOut', 'check_parameters',
           'defaults']
