"""Mission files and the mission state machine, plain Python (no rclpy).

A mission is an ordered list of legs. Each leg gives a setpoint for each of the three
control loops and an end condition; the mission node publishes the setpoints of the
current leg and reports progress (utm_auv_msgs/MissionStatus).

Units and conventions (as in utm_auv_msgs/Setpoint.msg), everything resolved to SI:
  speed    surge speed through the water, m/s, 0 <= speed <= MAX_SPEED_M_S
  heading  compass heading, rad, clockwise from north (marine convention), in [0, 2*pi)
  depth    depth of the vehicle origin, m, positive DOWN, 0 <= depth <= MAX_DEPTH_M
  time     s, on the caller's clock (simulation or wall time); nothing here reads a clock

Mission file format (YAML, at most MAX_FILE_BYTES, parsed with yaml.safe_load rules):

    name: paper                        # str
    description: optional free text    # str, optional
    legs:                              # non-empty list, flown in order
      - name: speed_step               # str, unique within the mission
        speed: {m_s: 1.5}              # 0 ... 3; or: hold (keep the previous leg's value)
        heading: {deg: 0}              # -360 ... 360, or {rad: 0.0}; or: hold
        depth: {m: 10}                 # 0 ... 1000; or: hold; or: surface (0 m, the
                                       # only way under the mission node's min_depth)
        end: {duration_s: 50}          # leg ends when 50 s have passed in it (0 < d <= 1e6)
      - name: dive
        speed: hold                    # 'hold' is not allowed in the first leg
        heading: hold
        depth: {m: 30}
        end:
          reached:
            tolerance: {depth_m: 0.5}  # at least one of speed_m_s, heading_deg (<= 180),
                                       # depth_m; each > 0
            dwell_s: 10                # continuously within tolerance this long (>= 0)
            timeout_s: 120             # else the mission fails (dwell_s < t <= 1e6)
      - name: square                   # a waypoint leg (utm_auv_guidance/waypoints.py):
        speed: {m_s: 1.5}              # the guidance gives the heading setpoint along
        depth: {m: 10}                 # the route; depth, or altitude: {m: 8} (not in
        waypoints:                     # the first leg: the mission holds the depth
          - {north: {m: 200}, east: {m: 0}}   # before, the guidance sets it)
        acceptance_radius: {m: 5}
        timeout_s: 900                 # ends at the last waypoint; fails at the timeout

    origin: {lat: {deg: 1.46}, lon: {deg: 103.6}}   # optional: for lat/lon waypoints
    faults:                            # optional: faults to simulate (utm_auv_common/fault_schema.py)
      - {kind: sensor_dropout, sensor: pressure, at_s: 60, duration_s: 5}

Faults are validated with the shared fault schema (utm_auv_common/fault_schema.py); the
plant and scripts/run_mission.py inject them, the mission node ignores them.

Unknown keys, missing keys, wrong types (a bool is not a number), NaN/Inf, values out of
range, unknown unit keys, an empty or hostile file: every problem raises MissionError,
whose message names the file, the leg and the field, e.g.
``paper.yaml: leg 2 ('dive'): depth.m: must be >= 0 m, got -5``. Legs are numbered from 1
in messages, as a person counts them in the file; ``leg_index`` fields are 0-based.
Only the first problem found is reported.

The vehicle's envelope is narrower than these ranges: ``check_depth_limits`` refuses a
mission whose depth setpoints leave [min_depth, max_depth] (the mission node checks the
file against its supervisor's max_depth and its min_depth before it publishes), e.g.
``deep.yaml: leg 3 ('dive'): depth: 120 m is deeper than max_depth 100 m (the
supervisor's envelope)``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from utm_auv_common import quantities
from utm_auv_common.quantities import ANGLE, LENGTH, SPEED
from utm_auv_common.validation import (EXPONENT_READ_AS_TEXT, YAML_FLOAT_EXPONENT, ShortRepr,
                                       Where, in_range, number, show)

from utm_auv_common import bounded_yaml
from utm_auv_guidance.waypoints import Route, parse_origin, parse_route

DEFAULT_MISSION = Path(__file__).resolve().parent / 'missions' / 'paper.yaml'
"""The design study's mission (the mission node's and run_mission.py's default)."""
MAX_FILE_BYTES = 1_000_000      # larger mission files are refused before parsing
MAX_NESTING = 32                # deeper YAML nesting is refused while parsing
MAX_NAME_LENGTH = 100           # characters, mission and leg names
MAX_SPEED_M_S = 3.0             # vehicle's maximum surge speed
MAX_DEPTH_M = 1000.0            # deepest depth setpoint accepted
MAX_DURATION_S = 1.0e6          # longest duration, dwell or timeout accepted

STATE_NAMES = ('waiting', 'running', 'completed', 'aborted', 'failed')
"""MissionState.state values, in the order of the MissionStatus.msg STATE_* codes."""
_FINAL_STATES = ('completed', 'aborted', 'failed')


class MissionError(ValueError):
    """A mission file or document that cannot be flown; the message says where and why."""


# --------------------------------------------------------------------------- data model

@dataclass(frozen=True)
class Setpoints:
    """Setpoints of the three loops: speed m/s, heading rad in [0, 2*pi), depth m (down)."""

    speed: float
    heading: float
    depth: float


@dataclass(frozen=True)
class DurationEnd:
    """The leg ends when ``duration`` seconds have passed since it began."""

    duration: float


@dataclass(frozen=True)
class Tolerance:
    """Allowed |setpoint - measurement| per quantity; None = not checked.

    speed m/s, heading rad (error wrapped to (-pi, pi]), depth m.
    """

    speed: float | None = None
    heading: float | None = None
    depth: float | None = None


@dataclass(frozen=True)
class ReachedEnd:
    """The leg ends once every toleranced quantity has stayed within tolerance for
    ``dwell`` s (s, >= 0); if ``timeout`` s pass in the leg first, the mission fails."""

    tolerance: Tolerance
    dwell: float
    timeout: float


@dataclass(frozen=True)
class WaypointsEnd:
    """A waypoint leg ends when the guidance reports its route complete (the last
    waypoint reached); if ``timeout`` s pass in the leg first, the mission fails."""

    timeout: float


EndCondition = DurationEnd | ReachedEnd | WaypointsEnd


@dataclass(frozen=True)
class Leg:
    """One leg: its name, its setpoints with 'hold' resolved, and its end condition."""

    name: str
    setpoints: Setpoints
    end: EndCondition
    surface: bool = False       # depth: surface (setpoint 0 m, allowed above min_depth)
    route: Route | None = None  # a waypoint leg's route (heading from the guidance)


@dataclass(frozen=True)
class Mission:
    """A validated mission; ``source`` is the file (or label) it was read from."""

    name: str
    description: str
    legs: tuple[Leg, ...]
    source: str
    faults: tuple = ()      # utm_auv_common.fault_schema.Fault


# --------------------------------------------------------------------------- loading

def load_mission(path: str | Path) -> Mission:
    """Read, parse and validate a mission YAML file; raise MissionError on any problem.
    The file must be a regular file (a FIFO, device or /proc file is refused without
    blocking) of at most MAX_FILE_BYTES (utm_auv_common.bounded_yaml)."""
    source = str(path)
    try:
        text = bounded_yaml.read_text(path, source, 'mission file', _LIMITS)
    except bounded_yaml.DocumentError as exc:
        raise MissionError(str(exc)) from exc
    return parse_mission_text(text, source)


def parse_mission_text(text: str, source: str = '<string>') -> Mission:
    """Parse and validate mission YAML text; ``source`` names it in error messages.
    At most MAX_FILE_BYTES, MAX_NESTING levels and bounded_yaml.FILE_LIMITS nodes and
    aliases (checked before and while parsing, never by hitting the recursion limit)."""
    try:
        doc = bounded_yaml.parse(text, source, _LIMITS)
    except bounded_yaml.DocumentError as exc:
        raise MissionError(str(exc)) from exc
    return parse_mission(doc, source)


_LIMITS = bounded_yaml.Limits(size=MAX_FILE_BYTES, depth=MAX_NESTING,
                              nodes=bounded_yaml.FILE_LIMITS.nodes,
                              aliases=bounded_yaml.FILE_LIMITS.aliases)


def parse_mission(doc: Any, source: str = '<document>') -> Mission:
    """Validate an already parsed document (plain dicts, lists, str, numbers) and
    resolve it to a Mission; raise MissionError naming ``source``, leg and field."""
    top = _Where(source)
    if doc is None:
        raise top.error(None, 'file is empty (expected a mapping with name and legs)')
    _check_mapping(doc, top, None, required=('name', 'legs'),
                   optional=('description', 'faults', 'origin'))
    name = _name(doc['name'], top, 'name')
    description = doc.get('description', '')
    if not isinstance(description, str):
        raise top.error('description', f'must be a string, got {_show(description)}')
    raw_legs = doc['legs']
    if not isinstance(raw_legs, list) or not raw_legs:
        raise top.error('legs', f'must be a non-empty list of legs, got {_show(raw_legs)}')

    legs: list[Leg] = []
    index_of: dict[str, int] = {}
    origin = parse_origin(doc.get('origin'), top)
    for index, raw in enumerate(raw_legs):
        where = _Where(source, _leg_label(index, raw))
        previous = legs[-1].setpoints if legs else None
        legs.append(_waypoint_leg(raw, where, previous, index_of, origin)
                    if isinstance(raw, dict) and 'waypoints' in raw
                    else _leg(raw, where, previous, index_of))
        index_of[legs[-1].name] = index
    return Mission(name=name, description=description, legs=tuple(legs), source=source,
                   faults=_faults(doc.get('faults'), top, source))


def _faults(raw: Any, where: _Where, source: str) -> tuple:
    """The mission's faults, validated with the shared fault schema (the simulator
    injects them; a vehicle's mission file may carry none)."""
    from utm_auv_common.fault_schema import FaultError, parse_faults
    try:
        return parse_faults(raw, source)
    except FaultError as exc:
        raise MissionError(str(exc)) from exc


# --------------------------------------------------------------------------- validation

class _Where(Where):
    """Where a value sits: the file, optionally the leg; builds MissionError messages."""

    error_type = MissionError


_ShortRepr, _show = ShortRepr, show


def _leg_label(index: int, raw: Any) -> str:
    name = raw.get('name') if isinstance(raw, dict) else None
    if isinstance(name, str) and name.strip() and len(name) <= MAX_NAME_LENGTH:
        return f'leg {index + 1} ({name!r})'
    return f'leg {index + 1}'


_MISSING_HINTS = {
    'end': ' (every leg needs an end condition: duration_s or reached)',
    'speed': " (give a setpoint or 'hold')",
    'heading': " (give a setpoint or 'hold')",
    'depth': " (give a setpoint or 'hold')",
}


def _check_mapping(value: Any, where: _Where, field: str | None, *,
                   required: tuple = (), optional: tuple = ()) -> None:
    allowed = required + optional
    if not isinstance(value, dict):
        raise where.error(field, f'must be a mapping with keys {", ".join(allowed)}, '
                                 f'got {_show(value)}')
    for key in value:
        if key not in allowed:
            raise where.error(field, f'unknown key {_show(key)} '
                                     f'(allowed: {", ".join(allowed)})')
    for key in required:
        if key not in value:
            path = f'{field}.{key}' if field else key
            raise where.error(path, 'missing' + _MISSING_HINTS.get(path, ''))


def _name(value: Any, where: _Where, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise where.error(field, f'must be a non-empty string, got {_show(value)}')
    if len(value) > MAX_NAME_LENGTH:
        raise where.error(field, f'must be at most {MAX_NAME_LENGTH} characters, '
                                 f'got {len(value)}')
    return value


_EXPONENT_READ_AS_TEXT, _YAML_FLOAT_EXPONENT = EXPONENT_READ_AS_TEXT, YAML_FLOAT_EXPONENT
_number = number


def _in_range(value: Any, where: _Where, field: str, unit: str, *,
              low: float, high: float, low_open: bool = False, why_high: str = '') -> float:
    return in_range(value, where, field, unit, low, high, low_open=low_open,
                    why_high=why_high)


_HOLD = "'hold'"


def _speed(value: Any, where: _Where) -> float:
    return quantities.scalar(value, where, 'speed', SPEED, low=0.0, high=MAX_SPEED_M_S,
                             why_high=' (the maximum speed of the vehicle)',
                             alternative=_HOLD)


def _heading(value: Any, where: _Where) -> float:
    angle = quantities.scalar(value, where, 'heading', ANGLE, low=-math.tau, high=math.tau,
                              alternative=_HOLD)
    heading = angle % math.tau
    return 0.0 if heading >= math.tau else heading   # -1e-17 % tau rounds up to tau


def _depth(value: Any, where: _Where) -> float:
    return quantities.scalar(value, where, 'depth', LENGTH, low=0.0, high=MAX_DEPTH_M,
                             alternative=f"{_HOLD} or 'surface'")


_SETPOINT_PARSERS = (('speed', _speed), ('heading', _heading), ('depth', _depth))


def _leg(raw: Any, where: _Where, previous: Setpoints | None,
         index_of: dict[str, int]) -> Leg:
    """One leg; ``previous`` resolves 'hold', ``index_of`` maps earlier names to indices."""
    _check_mapping(raw, where, None, required=('name', 'speed', 'heading', 'depth', 'end'))
    name = _name(raw['name'], where, 'name')
    if name in index_of:
        raise where.error('name', f'duplicate leg name (same as leg {index_of[name] + 1})')
    resolved = {}
    surface = isinstance(raw['depth'], str) and raw['depth'] == 'surface'
    for field, parse in _SETPOINT_PARSERS:
        value = raw[field]
        if field == 'depth' and surface:
            resolved[field] = 0.0
        elif isinstance(value, str) and value == 'hold':
            if previous is None:
                raise where.error(field, "'hold' is not allowed in the first leg "
                                         '(there is no previous setpoint)')
            resolved[field] = getattr(previous, field)
        else:
            resolved[field] = parse(value, where)
    return Leg(name=name, setpoints=Setpoints(**resolved), end=_end(raw['end'], where),
               surface=surface)


def _waypoint_leg(raw: dict, where: _Where, previous: Setpoints | None,
                  index_of: dict[str, int], origin) -> Leg:
    """A waypoint leg: speed, depth or altitude, the route; its heading setpoint is the
    previous leg's (0 for a first leg) until the guidance replaces it."""
    _check_mapping(raw, where, None, required=('name', 'speed', 'waypoints'),
                   optional=('depth', 'acceptance_radius', 'timeout_s', 'altitude'))
    name = _name(raw['name'], where, 'name')
    if name in index_of:
        raise where.error('name', f'duplicate leg name (same as leg {index_of[name] + 1})')
    if ('depth' in raw) == ('altitude' in raw):
        raise where.error('depth', 'a waypoint leg gives exactly one of depth and altitude')
    route = parse_route(raw, where, origin)
    if route.altitude is not None and previous is None:
        raise where.error('altitude', 'not allowed in the first leg (the mission holds '
                                      "the depth before the guidance's altitude takes over)")
    surface = raw.get('depth') == 'surface'
    if surface:
        raise where.error('depth', "'surface' is not allowed in a waypoint leg")
    if isinstance(raw.get('depth', 'hold'), str) and raw.get('depth', 'hold') == 'hold':
        if previous is None:
            raise where.error('depth', "'hold' is not allowed in the first leg "
                                       '(there is no previous setpoint)')
        depth = previous.depth
    else:
        depth = _depth(raw['depth'], where)
    speed = previous.speed if raw['speed'] == 'hold' and previous is not None \
        else _speed(raw['speed'], where)
    setpoints = Setpoints(speed=speed, heading=previous.heading if previous else 0.0,
                          depth=depth)
    return Leg(name=name, setpoints=setpoints, end=WaypointsEnd(route.timeout), route=route)


def check_depth_limits(mission: Mission, min_depth: float, max_depth: float) -> Mission:
    """``mission`` if every leg's depth setpoint is within [min_depth, max_depth] m, else
    MissionError naming the file, the first leg outside (where the value is set: a 'hold'
    leg inherits an already checked one) and the field."""
    for value, name in ((min_depth, 'min_depth'), (max_depth, 'max_depth')):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value < 0.0:
            raise ValueError(f'{name} must be a finite number >= 0 m, got {value!r}')
    if min_depth > max_depth:
        raise ValueError(f'min_depth {min_depth:g} m must not exceed max_depth {max_depth:g} m')
    for index, leg in enumerate(mission.legs):
        where = _Where(mission.source, _leg_label(index, {'name': leg.name}))
        depth = leg.setpoints.depth
        if depth > max_depth:
            raise where.error('depth', f'{depth:g} m is deeper than max_depth {max_depth:g} m '
                                       "(the supervisor's envelope)")
        if depth < min_depth and not leg.surface:
            raise where.error('depth', f'{depth:g} m is shallower than min_depth '
                                       f'{min_depth:g} m (a leg to the surface says '
                                       "'depth: surface')")
    return mission


def _duration(value: Any, where: _Where, field: str, *, zero_allowed: bool = False) -> float:
    return _in_range(value, where, field, 's', low=0.0, high=MAX_DURATION_S,
                     low_open=not zero_allowed)


def _end(raw: Any, where: _Where) -> EndCondition:
    kinds = ('duration_s', 'reached')
    _check_mapping(raw, where, 'end', optional=kinds)
    if len(raw) != 1:
        raise where.error('end', f'give exactly one end condition ({" or ".join(kinds)}), '
                                 f'got {len(raw)}')
    if 'duration_s' in raw:
        return DurationEnd(duration=_duration(raw['duration_s'], where, 'end.duration_s'))

    reached = raw['reached']
    _check_mapping(reached, where, 'end.reached',
                   required=('tolerance', 'dwell_s', 'timeout_s'))
    tolerance = _tolerance(reached['tolerance'], where)
    dwell = _duration(reached['dwell_s'], where, 'end.reached.dwell_s', zero_allowed=True)
    timeout = _duration(reached['timeout_s'], where, 'end.reached.timeout_s')
    if dwell >= timeout:
        raise where.error('end.reached.dwell_s', f'must be < timeout_s ({timeout:g} s), '
                                                 f'got {_show(reached["dwell_s"])}')
    return ReachedEnd(tolerance=tolerance, dwell=dwell, timeout=timeout)


def _tolerance(raw: Any, where: _Where) -> Tolerance:
    field = 'end.reached.tolerance'
    keys = ('speed_m_s', 'heading_deg', 'depth_m')
    _check_mapping(raw, where, field, optional=keys)
    if not raw:
        raise where.error(field, f'give at least one of {", ".join(keys)}')
    values = {}
    if 'speed_m_s' in raw:
        values['speed'] = _in_range(raw['speed_m_s'], where, field + '.speed_m_s', 'm/s',
                                    low=0.0, high=MAX_SPEED_M_S, low_open=True)
    if 'heading_deg' in raw:
        values['heading'] = math.radians(_in_range(
            raw['heading_deg'], where, field + '.heading_deg', 'deg',
            low=0.0, high=180.0, low_open=True))
    if 'depth_m' in raw:
        values['depth'] = _in_range(raw['depth_m'], where, field + '.depth_m', 'm',
                                    low=0.0, high=MAX_DEPTH_M, low_open=True)
    return Tolerance(**values)


# --------------------------------------------------------------------------- running

@dataclass(frozen=True)
class Measurement:
    """What the vehicle measures now: speed m/s, heading rad (any range), depth m (down).

    None (or a non-finite value) means unknown; an unknown quantity is never within
    tolerance.
    """

    speed: float | None = None
    heading: float | None = None
    depth: float | None = None
    route_complete_leg: int | None = None   # the guidance: the waypoint leg completed


@dataclass(frozen=True)
class MissionState:
    """Progress of a mission at one instant (the content of MissionStatus.msg).

    state is one of STATE_NAMES; leg_index is 0-based; time_in_leg and mission_time in
    s (mission_time since start()); setpoints are the current leg's, holds resolved.
    After 'completed', 'aborted' or 'failed' the state no longer changes: the times are
    those of the end, and the setpoints those of the leg it ended in (keep holding them).
    """

    state: str
    leg_index: int
    leg_name: str
    leg_count: int
    time_in_leg: float
    mission_time: float
    setpoints: Setpoints
    message: str

    @property
    def finished(self) -> bool:
        """True once the mission has completed, been aborted or failed."""
        return self.state in _FINAL_STATES


_UNKNOWN = Measurement()


class MissionRunner:
    """The mission as a state machine of time and measurements (no clock, no I/O).

    ``start(t)`` begins leg 0 at t; each ``update(t, measurement)`` advances through
    every leg whose end condition is met by t and returns the MissionState at t.
    A duration leg ends exactly at (its start + duration); a reached leg ends exactly
    at (first sample of the current within-tolerance streak + dwell), once a sample at
    or after that time is still within tolerance; the next leg starts at that end
    time, so the schedule does not depend on the update rate. A reached leg whose end
    is not established by (its start + timeout) fails the mission at that time.
    ``pause(t)`` stops the leg's clock (an operator has taken setpoints over): while
    paused the state stays 'running' with time_in_leg frozen and no end condition is
    evaluated; ``resume(t)`` goes on with the time the leg had left (its start shifted
    by the pause; a 'reached' leg's tolerance streak starts again).
    Times must not decrease between calls. The result is a pure function of the calls.
    """

    def __init__(self, mission: Mission):
        self.mission = mission
        self._last_time: float | None = None
        self._started = False
        self._start_time = 0.0
        self._leg_index = 0
        self._leg_start = 0.0
        self._within_since: float | None = None
        self._paused_at: float | None = None
        self._state = self._snapshot('waiting', 0.0, 'waiting for start')

    @property
    def state(self) -> MissionState:
        """The MissionState returned by the latest call."""
        return self._state

    def start(self, t: float) -> MissionState:
        """Start the mission (leg 0) at time t (s); only allowed while waiting."""
        t = self._advance_clock(t)
        if self._state.state != 'waiting':
            raise RuntimeError(f'mission {self.mission.name!r} cannot start: it is '
                               f'{self._state.state}')
        self._started = True
        self._start_time = self._leg_start = t
        self._state = self._running(t)
        return self._state

    def update(self, t: float, measurement: Measurement = _UNKNOWN) -> MissionState:
        """Advance to time t (s) with the current measurement; return the state at t.

        While waiting or once finished the state is returned unchanged.
        """
        t = self._advance_clock(t)
        if self._state.state != 'running':
            return self._state
        if self._paused_at is not None:
            self._state = self._running(t)
            return self._state
        while self._state.state == 'running':
            leg = self.mission.legs[self._leg_index]
            if isinstance(leg.end, DurationEnd):
                leg_end = self._leg_start + leg.end.duration
                if t < leg_end:
                    break
                self._end_leg(leg_end)
                continue
            if isinstance(leg.end, WaypointsEnd):
                deadline = self._leg_start + leg.end.timeout
                if measurement.route_complete_leg == self._leg_index and t <= deadline:
                    self._end_leg(t)
                elif t >= deadline:
                    self._state = self._snapshot(
                        'failed', deadline, f'leg {self._leg_index + 1} ({leg.name!r}): '
                        f'timeout of {leg.end.timeout:g} s passed before the last waypoint')
                else:
                    break
                continue
            deadline = self._leg_start + leg.end.timeout
            reached_at = self._track_reached(leg, measurement, t)
            if reached_at is not None and reached_at <= deadline:
                self._end_leg(reached_at)
            elif t >= deadline:
                self._state = self._snapshot('failed', deadline,
                                             self._timeout_message(leg, measurement, deadline))
            else:
                break
        if self._state.state == 'running':
            self._state = self._running(t)
        return self._state

    @property
    def paused(self) -> bool:
        """True between pause() and resume()."""
        return self._paused_at is not None

    def pause(self, t: float) -> MissionState:
        """Stop the leg's clock at t (s); only while running and not paused."""
        t = self._advance_clock(t)
        if self._state.state != 'running' or self._paused_at is not None:
            raise RuntimeError(f'mission {self.mission.name!r} cannot pause: it is '
                               f'{"paused" if self._paused_at is not None else self._state.state}')
        self._paused_at = t
        self._state = self._running(t)
        return self._state

    def resume(self, t: float) -> MissionState:
        """Restart the leg's clock at t (s), with the time it had left at the pause; a
        finished mission stays as it is."""
        t = self._advance_clock(t)
        if self._paused_at is None:
            return self._state
        self._leg_start += t - self._paused_at
        self._within_since = None
        self._paused_at = None
        if self._state.state == 'running':
            self._state = self._running(t)
        return self._state

    def abort(self, t: float, reason: str) -> MissionState:
        """Abort at time t (s) with a human-readable reason (the state's message).

        The leg reported is the one current at the latest update. A mission that has
        already finished is not changed.
        """
        t = self._advance_clock(t)
        if not self._state.finished:
            self._state = self._snapshot('aborted', t, reason)
        return self._state

    # -- internals

    def _advance_clock(self, t: float) -> float:
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
            raise ValueError(f'time must be a finite number of seconds, got {t!r}')
        t = float(t)
        if self._last_time is not None and t < self._last_time:
            raise ValueError(f'time went backwards: {t!r} s after {self._last_time!r} s')
        self._last_time = t
        return t

    def _end_leg(self, t_end: float) -> None:
        if self._leg_index + 1 == len(self.mission.legs):
            count = len(self.mission.legs)
            self._state = self._snapshot('completed', t_end,
                                         f'all {count} legs completed')
            return
        self._leg_index += 1
        self._leg_start = t_end
        self._within_since = None

    def _track_reached(self, leg: Leg, measurement: Measurement, t: float) -> float | None:
        """Update the within-tolerance streak with the sample at t; return the time the
        dwell was satisfied, or None while it is not (yet)."""
        if _out_of_tolerance(leg, measurement):
            self._within_since = None
            return None
        if self._within_since is None:
            self._within_since = t
        reached_at = self._within_since + leg.end.dwell
        return reached_at if t >= reached_at else None

    def _timeout_message(self, leg: Leg, measurement: Measurement, deadline: float) -> str:
        label = f'leg {self._leg_index + 1} ({leg.name!r})'
        misses = _out_of_tolerance(leg, measurement)
        if misses:
            detail = 'not reached: ' + '; '.join(misses)
        else:
            held = max(0.0, deadline - self._within_since)
            detail = (f'within tolerance for only {held:g} s of the {leg.end.dwell:g} s '
                      'dwell')
        return f'{label}: timeout of {leg.end.timeout:g} s passed; {detail}'

    def _running(self, t: float) -> MissionState:
        leg = self.mission.legs[self._leg_index]
        if self._paused_at is not None:
            message = (f'leg paused at {self._paused_at - self._leg_start:g} s '
                       'into the leg (operator control)')
        elif isinstance(leg.end, DurationEnd):
            message = f'leg ends after {leg.end.duration:g} s'
        elif isinstance(leg.end, WaypointsEnd):
            message = (f'waypoint leg: {len(leg.route.waypoints)} waypoints '
                       f'(timeout {leg.end.timeout:g} s)')
        elif self._within_since is None:
            message = (f'waiting for tolerance, then {leg.end.dwell:g} s dwell '
                       f'(timeout {leg.end.timeout:g} s)')
        else:
            message = (f'within tolerance since {self._within_since - self._leg_start:g} s '
                       f'into the leg; dwell {leg.end.dwell:g} s '
                       f'(timeout {leg.end.timeout:g} s)')
        return self._snapshot('running', t, message)

    def _snapshot(self, state: str, t: float, message: str) -> MissionState:
        leg = self.mission.legs[self._leg_index]
        return MissionState(
            state=state,
            leg_index=self._leg_index,
            leg_name=leg.name,
            leg_count=len(self.mission.legs),
            time_in_leg=(min(t, self._paused_at if self._paused_at is not None else t)
                         - self._leg_start) if self._started else 0.0,
            mission_time=t - self._start_time if self._started else 0.0,
            setpoints=leg.setpoints,
            message=message,
        )


def _heading_error(setpoint: float, measured: float) -> float:
    """setpoint - measured, rad, wrapped to (-pi, pi]."""
    error = math.remainder(setpoint - measured, math.tau)
    return math.pi if error == -math.pi else error


def _out_of_tolerance(leg: Leg, measurement: Measurement) -> list[str]:
    """The toleranced quantities that are unknown or outside tolerance, described."""
    misses = []
    checks = (('speed', 'm/s', 1.0, lambda sp, m: sp - m),
              ('heading', 'deg', 180.0 / math.pi, _heading_error),
              ('depth', 'm', 1.0, lambda sp, m: sp - m))
    for quantity, unit, scale, error_of in checks:
        tolerance = getattr(leg.end.tolerance, quantity)
        if tolerance is None:
            continue
        measured = getattr(measurement, quantity)
        if measured is None or not math.isfinite(measured):
            misses.append(f'{quantity} unknown')
            continue
        error = error_of(getattr(leg.setpoints, quantity), measured)
        if abs(error) > tolerance:
            misses.append(f'{quantity} error {error * scale:.3g} {unit} '
                          f'(tolerance {tolerance * scale:.3g} {unit})')
    return misses
