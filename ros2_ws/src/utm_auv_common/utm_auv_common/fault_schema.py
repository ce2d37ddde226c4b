"""The fault schema: what a fault is (``Fault``), how a mission file or a service request
writes one (kinds, targets, units in the keys) and its validation (``parse_fault``,
``parse_faults``, ``validate_fault``, ``FaultError`` naming the entry and field),
``describe`` for one line of text. Shared by the simulator, which injects faults
(utm_auv_sim/faults.py, ``FaultInjector``), and the onboard mission parser, which checks
a mission file's ``faults:`` list without the simulator installed. Plain Python.

Units and conventions, everything resolved to SI:
  time       a Fault's ``start`` and ``duration`` in s of simulated time (mission time =
             plant time); the injector is queried with integer ns of plant time, the
             window [start, start + duration) rounded to whole ns (start inclusive, end
             exclusive); ``duration = math.inf`` lasts until cleared / end of run
  angles     rad; fin angles as in the actuator commands
  sensors    each sensor's output units (as ``sensor_errors``): compass rad in [0, 2 pi)
             (clockwise from north, marine convention), inclinometer (pitch, roll) rad in
             (-pi, pi], gyro (p, q, r) rad/s in FLU, pressure Pa, DVL velocity (x, y, z)
             m/s in FLU, propeller shaft speed rad/s
  current    as ``OceanCurrent.at``: (speed m/s >= 0, direction the water flows TOWARDS in
             rad [0, 2 pi) clockwise from north, w_c m/s down); a current step is a NED
             velocity (north, east, down) m/s added as a vector
  pressure   m of sea water converted with rho g = 1025 kg/m^3 * 9.81 m/s^2 (1 m = 10055 Pa)

Fault list format (a YAML list, e.g. under ``faults:`` of a scenario file; units in the
keys, as in mission files; ``duration_s`` is optional for every kind, absent = until
cleared / end of run):

    - {kind: sensor_dropout, sensor: pressure, at_s: 60, duration_s: 5}   # value None
    - {kind: sensor_frozen, sensor: compass, at_s: 70, duration_s: 10}    # held value
    - {kind: sensor_bias, sensor: compass, at_s: 80, bias: {deg: 5}}      # value + bias
        # compass {deg: x} | {rad: x}; inclinometer {deg: [pitch, roll]} | {rad: [..]};
        # gyro {deg_s: [p, q, r]} | {rad_s: [..]}; pressure {pa: x} | {m: x} (m of sea
        # water); dvl {m_s: [x, y, z]}; propeller {rpm: x} | {rad_s: x}
    - {kind: fin_stuck, fin: rudder, at_s: 100, duration_s: 20, angle: {deg: 10}}
        # angle optional (absent: stuck where it is when the fault starts)
    - {kind: fin_slow, fin: stern_plane, at_s: 100, rate: {deg_s: 2}}    # rate limit
    - {kind: propeller_loss, at_s: 120, fraction: 1.0}    # 1 = the shaft stops
    - {kind: current_step, at_s: 50, velocity: {m_s: [0.3, 0.0, 0.0]}}  # NED n, e, d
    - {kind: controller_kill, controller: depth_controller, at_s: 100, restart_after_s: 5}
        # restart_after_s optional (absent: no restart)

Limits: at most MAX_FAULTS entries; at_s in [0, 1e6]; duration_s in (0, 1e6];
|bias| per axis: compass / inclinometer <= 180 deg, gyro <= 1000 deg/s, pressure
<= 1e7 Pa (~994 m), DVL <= 10 m/s, propeller <= 1000 rad/s; fin_stuck |angle| <= 90 deg;
fin_slow rate in (0, 1000] deg/s; propeller_loss fraction in (0, 1]; current_step
|component| <= 5 m/s; restart_after_s in (0, 1e6].

Text sent at run time (the plant's ~/inject_fault, run_mission.py's inject_fault) is
parsed within bounded_yaml.REQUEST_LIMITS (4096 bytes, 8 levels, 64 nodes, 8 aliases)
and files within bounded_yaml.FILE_LIMITS (1 MB, 32 levels, 20,000 nodes, 100 aliases)
before it gets here.

Unknown keys, missing keys, wrong types (a bool is not a number), NaN/Inf, values out
of range, unknown unit keys: every problem raises FaultError, whose message names the
source, the entry (numbered from 1, as a person counts them) and the field, e.g.
``scenario.yaml: fault 2 (sensor_bias): bias.deg: must be <= 180 deg, got 200``.
Only the first problem found is reported.

Composition: sensor faults apply bias, then frozen, then dropout; a stuck fin wins over
a slow fin; several propeller losses multiply (two 50 % losses leave 25 %); several
current steps add. A biased compass or inclinometer value is wrapped back into its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any
from . import quantities
from .quantities import ANGLE, ANGULAR_RATE, SHAFT_SPEED, SPEED, Unit
from .validation import (EXPONENT_READ_AS_TEXT, YAML_FLOAT_EXPONENT, ShortRepr, Where, in_range,
                         number, show)

from .units import GRAVITY, SEA_WATER_DENSITY

FAULT_KINDS = ('sensor_dropout', 'sensor_frozen', 'sensor_bias', 'fin_stuck', 'fin_slow',
               'propeller_loss', 'current_step', 'controller_kill')
SENSORS = ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller')
FINS = ('rudder', 'stern_plane', 'bow_planes')
CONTROLLERS = ('speed_controller', 'heading_controller', 'depth_controller')
CHANNELS = FINS + ('propeller',)   # actuator channels of ``FaultInjector.actuator``

MAX_FAULTS = 1000               # entries in one list / faults held by one injector
MAX_TIME_S = 1.0e6              # latest start, longest duration and restart delay
RHO_G = SEA_WATER_DENSITY * GRAVITY   # Pa per m of sea water
MAX_FIN_ANGLE = math.pi / 2     # rad (90 deg), fin_stuck angle
MAX_FIN_RATE = math.radians(1000.0)   # rad/s, fin_slow rate
MAX_CURRENT_STEP = 5.0          # m/s per NED component
_CALM = 1e-12                   # m/s: a horizontal current below this has no direction
DEG = math.pi / 180.0
RPM = math.tau / 60.0           # rad/s per rpm

_SENSOR_AXES = {'compass': 1, 'gyro': 3, 'inclinometer': 2, 'pressure': 1, 'dvl': 3,
                'propeller': 1}
# Sensor -> (unit key -> Unit), the SI key, and the |bias| limit in SI.
_BIAS_UNITS = {
    'compass': (ANGLE, 'rad', math.pi),
    'inclinometer': (ANGLE, 'rad', math.pi),
    'gyro': (ANGULAR_RATE, 'rad_s', 1000.0 * DEG),
    'pressure': ({'pa': Unit(1.0, 'Pa'), 'm': Unit(RHO_G, 'm of sea water')}, 'pa', 1.0e7),
    'dvl': (SPEED, 'm_s', 10.0),
    'propeller': ({'rpm': SHAFT_SPEED['rpm'], 'rad_s': SHAFT_SPEED['rad_s']}, 'rad_s', 1000.0),
}
_ANGLE_UNITS = ANGLE
_RATE_UNITS = ANGULAR_RATE
_VELOCITY_UNITS = SPEED

# Kind -> (target key in the entry or None, fixed target, required value key, optional).
_KIND_KEYS = {
    'sensor_dropout': ('sensor', None, (), ()),
    'sensor_frozen': ('sensor', None, (), ()),
    'sensor_bias': ('sensor', None, ('bias',), ()),
    'fin_stuck': ('fin', None, (), ('angle',)),
    'fin_slow': ('fin', None, ('rate',), ()),
    'propeller_loss': (None, 'propeller', ('fraction',), ()),
    'current_step': (None, 'current', ('velocity',), ()),
    'controller_kill': ('controller', None, (), ('restart_after_s',)),
}
_TARGETS = {'sensor': SENSORS, 'fin': FINS, 'controller': CONTROLLERS}
_ALL_TARGETS = tuple(dict.fromkeys(SENSORS + FINS + ('propeller', 'current') + CONTROLLERS))


class FaultError(ValueError):
    """A fault that cannot be injected; the message names the source, entry and field."""


# --------------------------------------------------------------------------- data model

@dataclass(frozen=True)
class Fault:
    """One fault, SI (see the module docstring for ``value`` per kind).

    kind      one of FAULT_KINDS
    target    sensor name, fin name, 'propeller', 'current' or controller name
    start     s of simulated time
    duration  s; math.inf = until cleared / end of run
    value     sensor_bias: float (compass, pressure, propeller) or tuple (gyro 3,
              inclinometer (pitch, roll), dvl 3) in sensor units; fin_stuck: angle rad or
              None (stuck where it is at the start); fin_slow: rate rad/s > 0;
              propeller_loss: fraction in (0, 1]; current_step: (north, east, down) m/s;
              controller_kill: restart delay s or None (no restart); else None
    """

    kind: str
    target: str
    start: float
    duration: float
    value: object = None

    def active(self, t: float) -> bool:
        """True when start <= t < start + duration (t in s)."""
        return self.start <= t < self.start + self.duration


# --------------------------------------------------------------------------- parsing

def parse_faults(entries: Any, source: str = '<faults>') -> tuple[Fault, ...]:
    """Validate a list of fault entries (plain dicts, as parsed YAML); None = no faults."""
    if entries is None:
        return ()
    if not isinstance(entries, list):
        raise _Where(source).error('faults', f'must be a list of fault entries, '
                                             f'got {_show(entries)}')
    if len(entries) > MAX_FAULTS:
        raise _Where(source).error('faults', f'at most {MAX_FAULTS} entries, '
                                             f'got {len(entries)}')
    return tuple(parse_fault(entry, source, index)
                 for index, entry in enumerate(entries, start=1))


def parse_fault(entry: Any, source: str = '<fault>', index: int = 1) -> Fault:
    """Validate one fault entry; ``index`` (1-based) names it in error messages."""
    where = _Where(source, _entry_label(index, entry))
    if not isinstance(entry, dict):
        raise where.error(None, f'must be a mapping with kind and at_s, got {_show(entry)}')
    if 'kind' not in entry:
        raise where.error('kind', f'missing (one of {", ".join(FAULT_KINDS)})')
    kind = entry['kind']
    if not isinstance(kind, str) or kind not in FAULT_KINDS:
        raise where.error('kind', f'unknown kind {_show(kind)} '
                                  f'(expected one of {", ".join(FAULT_KINDS)})')
    target_key, target, required, optional = _KIND_KEYS[kind]
    keys = ('kind',) + ((target_key,) if target_key else ()) + ('at_s',) + required
    _check_mapping(entry, where, keys, ('duration_s',) + optional)

    if target_key:
        target = entry[target_key]
        names = _TARGETS[target_key]
        if not isinstance(target, str) or target not in names:
            raise where.error(target_key, f'unknown {target_key} {_show(target)} '
                                          f'(expected one of {", ".join(names)})')
    start = _in_range(entry['at_s'], where, 'at_s', 's', 0.0, MAX_TIME_S)
    duration = math.inf
    if 'duration_s' in entry:
        duration = _in_range(entry['duration_s'], where, 'duration_s', 's', 0.0, MAX_TIME_S,
                             low_open=True)

    value = None
    if kind == 'sensor_bias':
        value = _bias(entry['bias'], where, target)
    elif kind == 'fin_stuck' and 'angle' in entry:
        value = _scaled(entry['angle'], where, 'angle', _ANGLE_UNITS, MAX_FIN_ANGLE,
                        symmetric=True)
    elif kind == 'fin_slow':
        value = _scaled(entry['rate'], where, 'rate', _RATE_UNITS, MAX_FIN_RATE,
                        symmetric=False)
    elif kind == 'propeller_loss':
        value = _in_range(entry['fraction'], where, 'fraction', '', 0.0, 1.0,
                          low_open=True)
    elif kind == 'current_step':
        value = _vector(entry['velocity'], where, 'velocity', _VELOCITY_UNITS, 3,
                        MAX_CURRENT_STEP)
    elif kind == 'controller_kill' and 'restart_after_s' in entry:
        value = _in_range(entry['restart_after_s'], where, 'restart_after_s', 's', 0.0,
                          MAX_TIME_S, low_open=True)
    return Fault(kind=kind, target=target, start=start, duration=duration, value=value)


def fault_to_dict(f: Fault) -> dict:
    """The entry form of a (valid) fault, SI unit keys; parse_fault() of it gives ``f``."""
    f = validate_fault(f)
    target_key, _, _, _ = _KIND_KEYS[f.kind]
    entry: dict = {'kind': f.kind}
    if target_key:
        entry[target_key] = f.target
    entry['at_s'] = f.start
    if f.duration != math.inf:
        entry['duration_s'] = f.duration
    if f.kind == 'sensor_bias':
        si_key = _BIAS_UNITS[f.target][1]
        entry['bias'] = {si_key: list(f.value) if isinstance(f.value, tuple) else f.value}
    elif f.kind == 'fin_stuck' and f.value is not None:
        entry['angle'] = {'rad': f.value}
    elif f.kind == 'fin_slow':
        entry['rate'] = {'rad_s': f.value}
    elif f.kind == 'propeller_loss':
        entry['fraction'] = f.value
    elif f.kind == 'current_step':
        entry['velocity'] = {'m_s': list(f.value)}
    elif f.kind == 'controller_kill' and f.value is not None:
        entry['restart_after_s'] = f.value
    return entry


def validate_fault(f: Any, source: str = '<fault>', index: int = 1) -> Fault:
    """Check a Fault built in code (e.g. by a ROS service) as parse_fault checks an entry;
    return it (normalised: numbers as float, vectors as tuples) or raise FaultError."""
    kind = getattr(f, 'kind', None)
    where = _Where(source, _entry_label(index, {'kind': kind}))
    if not isinstance(f, Fault):
        raise where.error(None, f'must be a Fault, got {_show(f)}')
    if not isinstance(kind, str) or kind not in FAULT_KINDS:
        raise where.error('kind', f'unknown kind {_show(kind)} '
                                  f'(expected one of {", ".join(FAULT_KINDS)})')
    target_key, fixed, _, _ = _KIND_KEYS[kind]
    names = _TARGETS[target_key] if target_key else (fixed,)
    if not isinstance(f.target, str) or f.target not in names:
        raise where.error('target', f'unknown target {_show(f.target)} for {kind} '
                                    f'(expected {" or ".join(names)})')
    start = _in_range(f.start, where, 'start', 's', 0.0, MAX_TIME_S)
    duration = f.duration
    if not (isinstance(duration, Real) and not isinstance(duration, bool)
            and duration == math.inf):
        duration = _in_range(duration, where, 'duration', 's', 0.0, MAX_TIME_S,
                             low_open=True)
    value, v = None, f.value
    if kind == 'sensor_bias':
        units, si_key, limit = _BIAS_UNITS[f.target]
        axes = _SENSOR_AXES[f.target]
        if axes == 1:
            value = _limited(v, where, 'value', units[si_key].label, limit, True)
        else:
            value = _tuple(v, where, 'value', units[si_key].label, axes, limit)
    elif kind == 'fin_stuck' and v is not None:
        value = _limited(v, where, 'value', 'rad', MAX_FIN_ANGLE, True)
    elif kind == 'fin_slow':
        value = _limited(v, where, 'value', 'rad/s', MAX_FIN_RATE, False)
    elif kind == 'propeller_loss':
        value = _in_range(v, where, 'value', '', 0.0, 1.0, low_open=True)
    elif kind == 'current_step':
        value = _tuple(v, where, 'value', 'm/s', 3, MAX_CURRENT_STEP)
    elif kind == 'controller_kill' and v is not None:
        value = _in_range(v, where, 'value', 's', 0.0, MAX_TIME_S, low_open=True)
    elif v is not None:
        raise where.error('value', f'must be None for {kind}, got {_show(v)}')
    return Fault(kind=kind, target=f.target, start=start, duration=float(duration),
                 value=value)


def describe(fault: Fault) -> str:
    """One human-readable line with units (deg, m, s, ...), for logs and diagnostics."""
    f = fault
    if f.duration == math.inf:
        when = f'from {f.start:g} s until cleared'
    else:
        when = f'from {f.start:g} s for {f.duration:g} s'
    v = f.value
    if f.kind == 'sensor_dropout':
        what = f'{f.target} sensor drops out (no samples)'
    elif f.kind == 'sensor_frozen':
        what = f'{f.target} sensor frozen at its first sample in the window'
    elif f.kind == 'sensor_bias':
        what = f'{f.target} sensor bias {_describe_bias(f.target, v)}'
    elif f.kind == 'fin_stuck':
        at = 'its angle at the start' if v is None else f'{math.degrees(v):.4g} deg'
        what = f'{f.target} stuck at {at}'
    elif f.kind == 'fin_slow':
        what = f'{f.target} rate limited to {math.degrees(v):.4g} deg/s'
    elif f.kind == 'propeller_loss':
        what = ('propeller shaft stops' if v == 1.0 else
                f'propeller loses {v * 100:.4g} % of its commanded shaft speed')
    elif f.kind == 'current_step':
        what = f'current step (N {v[0]:.4g}, E {v[1]:.4g}, D {v[2]:.4g}) m/s'
    else:
        restart = 'no restart' if v is None else f'restart after {v:g} s'
        what = f'{f.target} killed ({restart})'
        when = f'at {f.start:g} s' + ('' if f.duration == math.inf
                                      else f', fault window {f.duration:g} s')
    return f'{f.kind}: {what}, {when}'


def _describe_bias(sensor: str, v) -> str:
    if sensor in ('compass', 'inclinometer'):
        return _fmt(v, 1.0 / DEG, 'deg')
    if sensor == 'gyro':
        return _fmt(v, 1.0 / DEG, 'deg/s')
    if sensor == 'pressure':
        return f'{v:+.4g} Pa ({v / RHO_G:+.4g} m of sea water)'
    if sensor == 'dvl':
        return _fmt(v, 1.0, 'm/s')
    return f'{v:+.4g} rad/s ({v / RPM:+.4g} rpm)'


def _fmt(v, scale: float, unit: str) -> str:
    if isinstance(v, tuple):
        return '(' + ', '.join(f'{x * scale:.4g}' for x in v) + f') {unit}'
    return f'{v * scale:+.4g} {unit}'


# --------------------------------------------------------------------------- validation

class _Where(Where):
    """Where a value sits: the source, optionally the entry; builds FaultError messages."""

    error_type = FaultError


_ShortRepr, _show = ShortRepr, show


def _entry_label(index: int, entry: Any) -> str:
    kind = entry.get('kind') if isinstance(entry, dict) else None
    if isinstance(kind, str) and kind in FAULT_KINDS:
        return f'fault {index} ({kind})'
    return f'fault {index}'


def _check_mapping(value: dict, where: _Where, required: tuple, optional: tuple) -> None:
    allowed = required + optional
    for key in value:
        if key not in allowed:
            raise where.error(None, f'unknown key {_show(key)} '
                                    f'(allowed: {", ".join(allowed)})')
    for key in required:
        if key not in value:
            raise where.error(key, 'missing')


_EXPONENT_READ_AS_TEXT, _YAML_FLOAT_EXPONENT = EXPONENT_READ_AS_TEXT, YAML_FLOAT_EXPONENT
_number = number


def _in_range(value: Any, where: _Where, field: str, unit: str, low: float, high: float,
              *, low_open: bool = False) -> float:
    return in_range(value, where, field, unit, low, high, low_open=low_open)


def _limited(value: Any, where: _Where, field: str, unit: str, limit: float,
             symmetric: bool) -> float:
    """|value| <= limit (symmetric) or 0 < value <= limit, in the given unit."""
    return in_range(value, where, field, unit, -limit if symmetric else 0.0, limit,
                    low_open=not symmetric)


def _scaled(value: Any, where: _Where, field: str, units: dict, limit_si: float,
            symmetric: bool) -> float:
    """A {unit: number} mapping as SI; the limit is checked in the unit given."""
    return quantities.scalar(value, where, field, units,
                             low=-limit_si if symmetric else 0.0, high=limit_si,
                             low_open=not symmetric)


def _tuple(value: Any, where: _Where, field: str, unit: str, axes: int,
           limit: float) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != axes:
        raise where.error(field, f'must be a list of {axes} numbers, got {_show(value)}')
    return tuple(_limited(x, where, f'{field}[{i}]', unit, limit, True)
                 for i, x in enumerate(value))


def _vector(value: Any, where: _Where, field: str, units: dict, axes: int,
            limit_si: float) -> tuple:
    """A {unit: [numbers]} mapping as an SI tuple; |component| <= limit."""
    return quantities.vector(value, where, field, units, axes, low=-limit_si, high=limit_si)


def _bias(value: Any, where: _Where, sensor: str):
    units, _, limit = _BIAS_UNITS[sensor]
    axes = _SENSOR_AXES[sensor]
    if axes == 1:
        return _scaled(value, where, 'bias', units, limit, symmetric=True)
    return _vector(value, where, 'bias', units, axes, limit)
