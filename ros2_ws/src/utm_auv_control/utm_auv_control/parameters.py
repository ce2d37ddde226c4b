"""The contract shared by the three control loops and their ROS node adapters.

* ``ParamSpec`` describes one tunable parameter (default, range, unit, type). Each
  controller module has a ``PARAMETERS`` dict of them; it is the single source of the
  default values (the nodes declare their ROS parameters and YAML defaults from it).
* ``validate`` says why a value is not acceptable for a parameter (or ``None``); the
  nodes call it from their on-set-parameters callback, the controllers on every change.
* ``ControlOutput`` is what every ``update`` returns.
* ``Controller`` is the base of the three loops: validated parameters, the time step
  taken from the input stamps; ``require_finite`` checks the inputs, ``clamp`` and
  ``integrate_with_clamping`` are the saturation and anti-windup they all use.

No rclpy here: the controllers are plain Python and tested without ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class ParamSpec:
    """One controller parameter. ``minimum``/``maximum`` are inclusive; ``None`` means
    unbounded. ``type`` is ``float``, ``int`` or ``bool``."""

    name: str
    default: float | int | bool
    minimum: float | None = None
    maximum: float | None = None
    unit: str = ''
    description: str = ''
    type: type = float

    def __post_init__(self):
        if self.type not in (float, int, bool):
            raise TypeError(f'parameter {self.name}: type must be float, int or bool')
        reason = _check(self, self.default)
        if reason is not None:
            raise ValueError(f'invalid default: {reason}')
        if self.type is float:
            # A ROS parameter declared with an int default would be an INTEGER one.
            object.__setattr__(self, 'default', float(self.default))


def validate(specs: Mapping[str, ParamSpec], name: str, value) -> str | None:
    """The reason ``value`` is not acceptable for parameter ``name``, or ``None``.

    Rejected: unknown names; a wrong type (a bool is not a number; an int is accepted
    for a float, a float is not accepted for an int); NaN or infinite numbers; values
    outside [minimum, maximum].
    """
    spec = specs.get(name)
    if spec is None:
        return f'unknown parameter {name!r} (known: {", ".join(sorted(specs))})'
    return _check(spec, value)


def _check(spec: ParamSpec, value) -> str | None:
    if spec.type is bool:
        if not isinstance(value, bool):
            return f'parameter {spec.name} must be a bool (true/false), got {value!r}'
        return None
    allowed = (int,) if spec.type is int else (int, float)
    if isinstance(value, bool) or not isinstance(value, allowed):
        kind = 'an integer' if spec.type is int else 'a number'
        return f'parameter {spec.name} must be {kind}, got {value!r}'
    if not math.isfinite(value):
        return f'parameter {spec.name} must be finite, got {value!r}'
    low = -math.inf if spec.minimum is None else spec.minimum
    high = math.inf if spec.maximum is None else spec.maximum
    if not low <= value <= high:
        unit = f' {spec.unit}' if spec.unit else ''
        return (f'parameter {spec.name} = {value!r}{unit} is out of range '
                f'[{low!r}, {high!r}]{unit}')
    return None


@dataclass(frozen=True)
class ControlOutput:
    """The result of one controller update, in the loop's SI units.

    ``output`` is the saturated actuator command, ``output_unsaturated`` the value
    before clipping; ``saturated`` is True when the output is at its limit
    (``|output_unsaturated| >= limit``). ``error`` is the loop's error as the
    controller uses it (setpoint - measurement, wrapped for heading). ``integral`` is
    the integrator state (error unit times seconds). ``inner_setpoint`` is the
    commanded pitch (rad) of the depth cascade, NaN for the other loops.
    """

    setpoint: float
    measurement: float
    error: float
    output: float
    output_unsaturated: float
    saturated: bool
    integral: float
    inner_setpoint: float = math.nan


def clamp(value: float, limit: float) -> float:
    """``value`` clipped to [-limit, limit]. A NaN (e.g. inf - inf from inputs so huge
    that the arithmetic overflows) raises ValueError: the caller keeps its last output."""
    if value != value:
        raise ValueError('the output is not a number (the inputs overflow the loop '
                         'arithmetic)')
    return min(max(value, -limit), limit)


def integrate_with_clamping(integral: float, error: float, dt: float, ki: float,
                            unintegrated: float, limit: float) -> float:
    """Anti-windup by clamping for ``out = unintegrated + ki * I``; returns the new I.

    The integral takes the step ``error * dt`` unless that would carry ``out`` beyond
    +-``limit`` (further out than it is now): then it stops where ``out`` meets the
    limit, or stays put if ``out`` is already beyond it (the non-integral terms alone
    saturate). So the integrator never winds into saturation, and it may always unwind
    out of it: the output leaves the limit as soon as the error changes sign. With
    ``ki == 0`` the integral is held (it would otherwise grow unseen and jump in when
    ki is raised).
    """
    if ki == 0.0:
        return integral
    candidate = integral + error * dt
    if not (math.isfinite(candidate) and math.isfinite(unintegrated)):
        return integral         # overflowing inputs: never wind the integrator to inf
    out_now = unintegrated + ki * integral
    out_candidate = unintegrated + ki * candidate
    if abs(out_candidate) <= limit or abs(out_candidate) <= abs(out_now):
        return candidate
    if abs(out_now) >= limit:
        return integral
    return (math.copysign(limit, out_candidate) - unintegrated) / ki


class Controller:
    """Base of the control loops: parameters, input time steps, input checks.

    Subclasses set ``PARAMETERS`` and implement ``reset`` (clearing their own state and
    calling ``super().reset()``) and ``update(t, ...)``.

    Time: ``update`` gets the stamp ``t`` (s) of its inputs. The integration step is
    ``dt = t - t_previous``; it is 0 on the first call after ``reset``, when time does
    not advance (dt <= 0) and when the gap exceeds the ``max_dt`` parameter (stale
    inputs). Outputs are therefore a pure function of the sequence of (t, inputs).
    """

    PARAMETERS: Mapping[str, ParamSpec] = {}

    def __init__(self, **overrides):
        self._params = {name: spec.default for name, spec in self.PARAMETERS.items()}
        for name, value in overrides.items():
            self.set_parameter(name, value)
        self.reset()

    @property
    def parameters(self) -> dict:
        """A copy of the current parameter values."""
        return dict(self._params)

    def set_parameter(self, name: str, value) -> None:
        """Change one parameter; the next ``update`` uses it. Raises
        ValueError with the reason from ``validate`` when the value is refused."""
        reason = validate(self.PARAMETERS, name, value)
        if reason is not None:
            raise ValueError(reason)
        spec = self.PARAMETERS[name]
        self._params[name] = float(value) if spec.type is float else value

    def reset(self) -> None:
        """Forget the time of the previous update (the integrators are reset by the
        subclasses)."""
        self._t_previous = None

    def _time_step(self, t: float) -> float:
        """The integration step for inputs stamped ``t`` (see the class docstring).
        Call it after ``require_finite`` accepted all inputs, so that a refused update
        leaves the controller untouched."""
        previous, self._t_previous = self._t_previous, t
        if previous is None:
            return 0.0
        dt = t - previous
        return dt if 0.0 < dt <= self._params['max_dt'] else 0.0


def require_finite(**inputs: float) -> None:
    """Raise ValueError naming the first input that is not a finite number."""
    for name, value in inputs.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'input {name} must be a number, got {value!r}')
        if not math.isfinite(value):
            raise ValueError(f'input {name} must be finite, got {value!r}')


def common_parameters(control_period: float, max_dt: float) -> dict[str, ParamSpec]:
    """The timing parameters every loop has."""
    return {
        'control_period': ParamSpec(
            'control_period', control_period, 0.001, 10.0, 's',
            'time between updates (the node decimates its input samples to it)'),
        'max_dt': ParamSpec(
            'max_dt', max_dt, 0.001, 60.0, 's',
            'longest gap between input stamps still integrated; longer gaps (stale '
            'inputs) integrate nothing'),
    }
