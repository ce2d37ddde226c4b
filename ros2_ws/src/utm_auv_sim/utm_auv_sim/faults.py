"""Fault injection for the plant: ``FaultInjector`` applies scheduled (or injected at run
time) failures of sensors, fins, the propeller, the ocean current and the controllers.
Plain Python (no rclpy), deterministic: the outputs are a pure function of the faults and
the sequence of calls. What a fault is and how it is written and validated (kinds,
targets, units, conventions) is the shared schema, utm_auv_common/fault_schema.py,
re-exported here.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

from utm_auv_common.fault_schema import (  # noqa: F401
    FAULT_KINDS,
    SENSORS,
    FINS,
    CONTROLLERS,
    CHANNELS,
    MAX_FAULTS,
    MAX_TIME_S,
    RHO_G,
    MAX_FIN_ANGLE,
    MAX_FIN_RATE,
    MAX_CURRENT_STEP,
    _CALM,
    DEG,
    RPM,
    _SENSOR_AXES,
    _BIAS_UNITS,
    _ANGLE_UNITS,
    _RATE_UNITS,
    _VELOCITY_UNITS,
    _KIND_KEYS,
    _TARGETS,
    _ALL_TARGETS,
    FaultError,
    Fault,
    parse_faults,
    parse_fault,
    fault_to_dict,
    validate_fault,
    describe,
    _describe_bias,
    _fmt,
    _Where,
    _ShortRepr,
    _show,
    _entry_label,
    _check_mapping,
    _EXPONENT_READ_AS_TEXT,
    _YAML_FLOAT_EXPONENT,
    _number,
    _in_range,
    _limited,
    _scaled,
    _tuple,
    _vector,
    _bias,
)
from utm_auv_common.units import wrap_2pi, wrap_pi  # noqa: F401

from .model_kernel import rate_limited

# --------------------------------------------------------------------------- injector

class _Active:
    """A fault held by the injector: its ns window, clear time and remembered value."""

    __slots__ = ('fault', 'serial', 'start_ns', 'end_ns', 'cleared_ns', 'held', 'has_held')

    def __init__(self, fault: Fault, serial: int):
        self.fault = fault
        self.serial = serial
        self.start_ns = round(fault.start * 1e9)
        self.end_ns = None if fault.duration == math.inf else \
            self.start_ns + round(fault.duration * 1e9)
        self.cleared_ns = None
        self.held = None            # frozen sample value / stuck angle, once known
        self.has_held = False

    def active(self, t_ns: int) -> bool:
        return (self.start_ns <= t_ns
                and (self.end_ns is None or t_ns < self.end_ns)
                and (self.cleared_ns is None or t_ns < self.cleared_ns))


class FaultInjector:
    """Applies active faults; time is integer ns of plant time. Pure, deterministic.

    Faults are active on [start, start + duration) (ns, rounded) and, once cleared, no
    longer from the clear time on. State (the value a frozen sensor holds, the angle a
    fin is stuck at) is remembered per fault from the first call inside its window.
    """

    def __init__(self, faults=(), fin_time_constant: float = 0.1):
        if (isinstance(fin_time_constant, bool) or not isinstance(fin_time_constant, Real)
                or not math.isfinite(fin_time_constant) or fin_time_constant <= 0.0):
            raise FaultError(f'fault injector: fin_time_constant must be a finite number '
                             f'of seconds > 0, got {_show(fin_time_constant)}')
        self.fin_time_constant = float(fin_time_constant)
        self._entries: list[_Active] = []
        self._serial = 0
        self._now_ns = 0                # latest time queried: "now" for clear()
        for fault in faults or ():
            self.add(fault)

    @property
    def faults(self) -> tuple[Fault, ...]:
        """Every fault held, in start order (also those ended or cleared)."""
        return tuple(e.fault for e in self._entries)

    @property
    def holds_faults(self) -> bool:
        """bool(faults), without building the tuple (asked at every plant step)."""
        return bool(self._entries)

    def add(self, fault: Fault) -> None:
        """Add a fault (runtime injection); validated as parse_fault validates entries."""
        if len(self._entries) >= MAX_FAULTS:
            raise FaultError(f'fault injector: already holds {MAX_FAULTS} faults '
                             f'(the maximum)')
        fault = validate_fault(fault, '<injected fault>', len(self._entries) + 1)
        self._serial += 1
        self._entries.append(_Active(fault, self._serial))
        self._entries.sort(key=lambda e: (e.start_ns, e.serial))

    def clear(self, kind: str | None = None, target: str | None = None,
              t_ns: int | None = None) -> int:
        """End the matching faults active at ``t_ns`` (default: now, the latest time the
        injector was queried at); return how many. From then on they are not active.
        Faults not yet started are left alone. None matches any kind / target."""
        if kind is not None and kind not in FAULT_KINDS:
            raise FaultError(f'clear: unknown kind {_show(kind)} '
                             f'(expected one of {", ".join(FAULT_KINDS)})')
        if target is not None and target not in _ALL_TARGETS:
            raise FaultError(f'clear: unknown target {_show(target)} '
                             f'(expected one of {", ".join(_ALL_TARGETS)})')
        now = self._now_ns if t_ns is None else self._time(t_ns)
        count = 0
        for e in self._entries:
            if ((kind is None or e.fault.kind == kind)
                    and (target is None or e.fault.target == target) and e.active(now)):
                e.cleared_ns = now
                count += 1
        return count

    def active(self, t_ns: int) -> list[Fault]:
        """The faults active at t, in start order."""
        t_ns = self._time(t_ns)
        return [e.fault for e in self._entries if e.active(t_ns)]

    def sensor(self, name: str, t_ns: int, value):
        """The sample value after sensor faults at t: None if dropped (sensor_dropout),
        the value held at the first sample inside the frozen window (sensor_frozen; if
        the first sample in the window is None, keep None), value + bias (sensor_bias;
        tuple + tuple elementwise; a None stays None). Several faults compose: bias then
        frozen then dropout. Biased compass / inclinometer angles are wrapped."""
        if name not in _SENSOR_AXES:
            raise FaultError(f'sensor: unknown sensor {_show(name)} '
                             f'(expected one of {", ".join(SENSORS)})')
        t_ns = self._time(t_ns)
        entries = [e for e in self._entries if e.fault.target == name and e.active(t_ns)
                   and e.fault.kind in ('sensor_dropout', 'sensor_frozen', 'sensor_bias')]
        if not entries:
            return value
        for e in entries:
            if e.fault.kind == 'sensor_bias' and value is not None:
                value = _add_bias(name, value, e.fault.value)
        frozen = None
        for e in entries:
            if e.fault.kind == 'sensor_frozen':
                if not e.has_held:
                    e.held, e.has_held = value, True
                if frozen is None:
                    frozen = e
        if frozen is not None:
            value = frozen.held
        if any(e.fault.kind == 'sensor_dropout' for e in entries):
            return None
        return value

    def actuator(self, channel: str, t_ns: int, commanded: float, actual: float) -> float:
        """The effective command given to the first-order actuator model for this
        integration step.

        fin_stuck: the stuck angle (the given one, or ``actual`` at the first call inside
        the window, remembered). fin_slow: actual + clip(commanded - actual,
        +-rate * fin_time_constant), so that the first-order actuator's rate
        (cmd - a) / T never exceeds ``rate`` (several: the slowest). propeller_loss
        ('propeller' channel, rad/s): commanded * (1 - fraction) (several multiply).
        Otherwise ``commanded`` unchanged. A stuck fin wins over a slow one.
        """
        if channel not in CHANNELS:
            raise FaultError(f'actuator: unknown channel {_show(channel)} '
                             f'(expected one of {", ".join(CHANNELS)})')
        t_ns = self._time(t_ns)
        entries = [e for e in self._entries if e.fault.target == channel and e.active(t_ns)]
        if not entries:
            return commanded
        if channel == 'propeller':
            for e in entries:
                if e.fault.kind == 'propeller_loss':
                    commanded = commanded * (1.0 - e.fault.value)
            return commanded
        stuck = None
        for e in entries:
            if e.fault.kind == 'fin_stuck':
                if not e.has_held:
                    e.held = e.fault.value if e.fault.value is not None else float(actual)
                    e.has_held = True
                if stuck is None:
                    stuck = e.held
        if stuck is not None:
            return stuck
        rates = [e.fault.value for e in entries if e.fault.kind == 'fin_slow']
        if not rates:
            return commanded
        return rate_limited(commanded, actual, min(rates), self.fin_time_constant)

    def current(self, t_ns: int, base: tuple) -> tuple:
        """``base`` is (speed, direction_towards_rad, w_c) as OceanCurrent.at returns;
        the same form with the active current steps (north, east, down) added as
        vectors: speed and direction of the horizontal sum (direction in [0, 2 pi),
        speed >= 0; a sum below 1e-12 m/s keeps the base direction, speed 0), w_c + down.
        Without an active step ``base`` is returned unchanged."""
        t_ns = self._time(t_ns)
        steps = [e.fault.value for e in self._entries
                 if e.fault.kind == 'current_step' and e.active(t_ns)]
        if not steps:
            return base
        speed, direction, w_c = base
        north = speed * math.cos(direction) + sum(s[0] for s in steps)
        east = speed * math.sin(direction) + sum(s[1] for s in steps)
        down = w_c + sum(s[2] for s in steps)
        total = math.hypot(north, east)
        if total < _CALM:
            return (0.0, direction, down)
        towards = math.atan2(east, north) % math.tau
        return (total, 0.0 if towards >= math.tau else towards, down)

    def kills(self, t_ns_from: int, t_ns_to: int) -> list[Fault]:
        """controller_kill faults whose start lies in [from, to), in start order (not
        those cleared at or before their start)."""
        t_from, t_to = self._time(t_ns_from), self._time(t_ns_to)
        return [e.fault for e in self._entries
                if e.fault.kind == 'controller_kill' and t_from <= e.start_ns < t_to
                and (e.cleared_ns is None or e.cleared_ns > e.start_ns)]

    def describe(self, fault: Fault) -> str:
        """One human-readable line with units (deg, m, s), for logs and diagnostics."""
        return describe(fault)

    def _time(self, t_ns) -> int:
        if type(t_ns) is not int and (not isinstance(t_ns, Integral) or isinstance(t_ns, bool)):
            raise TypeError(f'fault injector: time must be integer nanoseconds, '
                            f'got {t_ns!r}')
        t_ns = int(t_ns)
        if t_ns > self._now_ns:
            self._now_ns = t_ns
        return t_ns


def _add_bias(name: str, value, bias):
    if isinstance(bias, tuple):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') \
                or len(value) != len(bias):
            raise FaultError(f'sensor: {name} value must be a sequence of {len(bias)} '
                             f'numbers, got {_show(value)}')
        out = tuple(float(x) + b for x, b in zip(value, bias))
        if name == 'inclinometer':
            out = tuple(_wrap_pi(x) for x in out)
        return out
    if isinstance(value, bool) or not isinstance(value, Real):
        raise FaultError(f'sensor: {name} value must be a number, got {_show(value)}')
    out = value + bias
    return _wrap_2pi(out) if name == 'compass' else out


_wrap_2pi, _wrap_pi = wrap_2pi, wrap_pi
