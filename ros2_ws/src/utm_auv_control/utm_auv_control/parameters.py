"""The contract shared by the three control loops and their ROS node adapters.

* Each controller module has a ``PARAMETERS`` dict of ``utm_auv_common.parameters.Param``
  (default, range, unit, type: the one parameter declaration of every node); it is the
  single source of the default values (the nodes declare their ROS parameters and YAML
  defaults from it).
* ``validate`` says why a value is not acceptable for a parameter (or ``None``); the
  nodes call it from their on-set-parameters callback, the controllers on every change.
* ``fixed_at_start``, ``watchdog_timing`` and ``safe_output_direction`` are the checks
  beyond one value's range that the nodes apply at start and to every run-time set, so
  that no parameter set can blind a safety check (see their docstrings).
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

from utm_auv_common.parameters import Param, check
from utm_auv_common.units import RPM_TO_RAD_S  # noqa: E402,F401


def validate(specs: Mapping[str, Param], name: str, value) -> str | None:
    """The reason ``value`` is not acceptable for parameter ``name``, or ``None``: an
    unknown name, or what ``utm_auv_common.parameters.check`` refuses (a wrong type -- a
    bool is not a number, an int is accepted for a float, a float is not an int --, NaN or
    infinite numbers, values outside [minimum, maximum])."""
    spec = specs.get(name)
    if spec is None:
        return f'unknown parameter {name!r} (known: {", ".join(sorted(specs))})'
    return check(spec, value)


@dataclass(frozen=True)
class ControlOutput:
    """The result of one controller update, in the loop's SI units.

    ``output`` is the saturated actuator command, ``output_unsaturated`` the value
    before clipping; ``saturated`` is True when the output is at its limit
    (``|output_unsaturated| >= limit``). ``error`` is the loop's error as the
    controller uses it (setpoint - measurement, wrapped for heading). ``integral`` is
    the integrator state (error unit times seconds). ``inner_setpoint`` is the
    commanded pitch (rad) of the depth cascade, NaN for the other loops (the sliding-
    mode depth law: the pitch its surface asks for at rest). ``sliding_surface`` is
    sigma of the sliding-mode law (sliding_mode.py), NaN for the PID laws.
    """

    setpoint: float
    measurement: float
    error: float
    output: float
    output_unsaturated: float
    saturated: bool
    integral: float
    inner_setpoint: float = math.nan
    sliding_surface: float = math.nan     # sigma of the sliding-mode law (rad s); NaN: pid


LAWS = ('pid', 'sliding_mode')


def law_parameters(states: str, k_unit: str, s_unit: str, k: tuple, s: tuple,
                   phi: float) -> dict:
    """The ``law`` choice and the sliding-mode law's parameters of a fin loop
    (sliding_mode.py), with the designed defaults ``k``, ``s`` and ``phi``."""
    n = len(k)
    return {
        'law': Param('law', 'pid', "control law: 'pid' (kp, ki, ...) or 'sliding_mode' "
                     '(smc_*, sliding_mode.py); chosen at start', choices=LAWS),
        'smc_k': Param('smc_k', k, f'sliding mode: equivalent-control gains on {states}',
                       unit=k_unit, type='float_array', length=n, minimum=-1000.0,
                       maximum=1000.0, read_only=False),
        'smc_surface': Param('smc_surface', s,
                             f'sliding mode: the surface sigma = s . {states}, s . b = 1 '
                             '(scripts/design_loops.py)', unit=s_unit, type='float_array',
                             length=n, minimum=-1000.0, maximum=1000.0, read_only=False),
        'smc_switching_gain': Param('smc_switching_gain', 0.2,
                                    'sliding mode: the switching term eta sat(sigma / phi), '
                                    'eta', unit='rad', minimum=0.0, maximum=1.0,
                                    read_only=False),
        'smc_boundary_layer': Param('smc_boundary_layer', phi,
                                    'sliding mode: the boundary layer phi of sat(sigma / phi)',
                                    unit='rad s', minimum=1e-6, maximum=100.0,
                                    read_only=False),
    }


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

    PARAMETERS: Mapping[str, Param] = {}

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
        self._params[name] = float(value) if spec.type == 'float' else value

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


FIXED_AT_START = {
    'use_sim_time': 'the node clock (wall time, or /clock in the sim modes) is chosen at '
                    'start-up; switching it would stop the watchdogs and diagnostics',
    'lockstep': 'the input pairing is built at start-up',
    'best_effort_inputs': 'the subscriptions are made at start-up',
}
"""Parameters that may not change at run time (the nodes refuse a set to another value):
rclpy's own ``use_sim_time`` and what a node reads only when it starts."""


def fixed_at_start(name: str, value, current, fixed: Mapping[str, str] = FIXED_AT_START
                   ) -> str | None:
    """The reason a run-time set of ``name`` from ``current`` to ``value`` is refused
    because the parameter is read only at start-up, or None (not fixed, or no change)."""
    if name not in fixed or (type(value) is type(current) and value == current):
        return None
    return (f'parameter {name} cannot change at run time (it is {current!r}): '
            f'{fixed[name]}; restart the node with -p {name}:=... instead')


def watchdog_timing(control_period: float, input_timeout: float) -> str | None:
    """Why a control period / input timeout pair is refused, or None.

    With the primary input gone, a controller node evaluates its watchdog once per
    control period, so the safe output starts up to one control period after the input
    timeout. ``control_period <= input_timeout / 2`` keeps that delay within half the
    timeout (the loop trips at most 1.5 input_timeout after the last sample).
    """
    if control_period > input_timeout / 2.0:
        return (f'control_period_s {control_period!r} must be at most half of '
                f'input_timeout_s {input_timeout!r} (the watchdog is evaluated once per '
                'control period; lower control_period_s or raise input_timeout_s)')
    return None


def safe_output_direction(loop: str, value: float) -> str | None:
    """Why a loop's safe output points the wrong way, or None: the depth loop's must
    not pitch the vehicle nose down (<= 0 rad: it should rise when its inputs are lost),
    the speed loop's must not drive astern (>= 0 rad/s: way on keeps the fins working)."""
    if loop == 'depth' and value > 0.0:
        return (f'parameter safe_output_rad = {value!r} rad would dive while the depth inputs '
                'are lost: it must be <= 0 (nose up or level)')
    if loop == 'speed' and value < 0.0:
        return (f'parameter safe_output_rad_s = {value!r} rad/s would drive astern while the DVL '
                'is lost: it must be >= 0 (ahead or stopped)')
    return None


def common_parameters(control_period: float, max_dt: float) -> dict[str, Param]:
    """The timing parameters every loop has."""
    return {
        'control_period': Param('control_period', control_period,
                                'time between updates (the node decimates its input samples to it)',
                                unit='s', minimum=0.001, maximum=10.0, read_only=False),
        'max_dt': Param('max_dt', max_dt,
                        'longest gap between input stamps still integrated; longer gaps (stale '
                        'inputs) integrate nothing',
                        unit='s', minimum=0.001, maximum=60.0, read_only=False),
    }


def fin_filter_parameters(rate: str, fin: str) -> dict[str, Param]:
    """The gyro-rate filter and the fin-command deadband of a fin loop (filters.py):
    ``rate`` names the gyro rate ('yaw', 'pitch'), ``fin`` the command ('rudder')."""
    return {
        'rate_filter_time': Param('rate_filter_time', 0.3,
                                  f'low-pass time constant of the gyro {rate} rate (0: none)',
                                  unit='s', minimum=0.0, maximum=10.0, read_only=False),
        'output_deadband': Param('output_deadband', math.radians(0.2),
                                 f'the {fin} command moves only when the demand leaves '
                                 '+-this of it (0: none)',
                                 unit='rad', minimum=0.0, maximum=math.radians(5.0),
                                 read_only=False),
    }
