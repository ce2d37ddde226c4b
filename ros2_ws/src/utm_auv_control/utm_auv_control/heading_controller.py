"""Heading loop: heading psi and gyro yaw rate r -> rudder angle delta_r (rad).

    e             = wrap(psi_setpoint - psi)      in (-pi, pi]: the shorter turn, except
                    while a turn through +-pi is latched (below)
    delta_r_unsat = -(kp * e + ki * integral(e dt) - kd * r)
    delta_r       = clip(delta_r_unsat, +-max_rudder)
    integral(e dt) only advances while |e| <= integral_band

Conventions (NED / FRD): psi from north, positive clockwise seen from above (to
starboard); r positive when turning to starboard; a positive rudder turns the vehicle
to PORT. Hence the leading minus: a positive error (turn to starboard) needs a negative
rudder, and the rate term +kd*r damps the turn. The rate comes from the gyro, not from
differentiating psi, so there is no derivative kick on setpoint steps and no wrap
problem. Anti-windup: clamping (conditional integration, ``integrate_with_clamping``).

The integral band: turns are limited by the vehicle's yaw rate, not by the rudder, so
the rudder rarely saturates in a turn and clamping alone would let the integral charge
with the whole turn (a tail proportional to the turn size, which a slow ki keeps for
minutes). Integrating only near the setpoint lets ki be large enough to remove a
steady yaw disturbance (e.g. a rudder bias) within a minute or two.

The turn latch: a heading error near +-pi (a turn of about 180 deg) changes sign with
the compass noise, and the rudder would bang between its limits. When |e| reaches
pi - turn_latch_band the direction of the turn is taken from the sign of e then and
held: e is taken the long way round (e + 2 pi d) whenever its sign is not that of the
latched direction d, until |e| < pi - 2 turn_latch_band (the turn is well under way,
the error well inside (-pi, pi)). A reset (a new start, a safe output) forgets it.

Measurement filters and the deadband (filters.py; each time constant 0 = off): the
heading from a complementary filter of compass and gyro (heading_filter_time), the yaw
rate low-passed (rate_filter_time); the rudder command held within +-output_deadband of
the demand. ``ControlOutput.measurement`` is the filtered heading.

Sliding mode (``law: sliding_mode``; sliding_mode.py): the same filtered heading and
rate, the state x = (r, psi - psi_d) with the heading deviation (the negated error, the
turn latch applied) clipped to +-smc_max_error, which bounds the turn rate the surface
asks for (the sliding pole times smc_max_error); delta_r = -smc_k . x - eta sat(sigma /
phi), sigma = smc_surface . x; no integrator. The defaults are the design of
scripts/design_loops.py for the NPS AUV II at 1.5 m/s (utm_auv_design/
sliding_mode_design.py, a test keeps them equal): the heading error decays at 0.2 1/s
on the surface, the boundary layer is a 5 deg band.

``ABORT_GAINS``: the fixed conservative set a diverging abort switches to (supervisor
stage 2, ``supervisor.LoopStage``): the PID law, kp 1, kd 10 s, no integrator.
"""

from __future__ import annotations

import math

from utm_auv_common.units import wrap_pi

from utm_auv_common.parameters import Param
from utm_auv_control.filters import Complementary, Deadband, LowPass
from utm_auv_control.parameters import (
    ControlOutput, Controller, clamp, common_parameters, fin_filter_parameters,
    integrate_with_clamping, law_parameters, require_finite)
from utm_auv_control.sliding_mode import sliding_mode

PARAMETERS: dict[str, Param] = {
    'kp': Param('kp', 1.5, 'proportional gain: rudder per heading error', unit='rad/rad',
                minimum=0.0, maximum=100.0, read_only=False),
    'ki': Param('ki', 0.02, 'integral gain: rudder per integrated heading error',
                unit='rad/(rad s)', minimum=0.0, maximum=100.0, read_only=False),
    'kd': Param('kd', 10.0, 'yaw-rate damping gain: rudder per gyro yaw rate',
                unit='rad/(rad/s)', minimum=0.0, maximum=1000.0, read_only=False),
    'integral_band': Param('integral_band', math.radians(3.0),
                           'the integrator only runs while |heading error| <= integral_band (pi: always)',
                           unit='rad', minimum=0.0, maximum=math.pi, read_only=False),
    'turn_latch_band': Param('turn_latch_band', math.radians(10.0),
                             'a heading error within this of +-pi latches the direction of '
                             'the turn until |error| < pi - 2 turn_latch_band (0: no latch)',
                             unit='rad', minimum=0.0, maximum=math.pi / 4.0, read_only=False),
    'heading_filter_time': Param('heading_filter_time', 2.0,
                                 'complementary filter of compass and gyro: the compass '
                                 'corrects the gyro-propagated heading within this time '
                                 '(0: the compass as it comes)',
                                 unit='s', minimum=0.0, maximum=60.0, read_only=False),
    **fin_filter_parameters('yaw', 'rudder'),
    'max_rudder': Param('max_rudder', math.radians(20.0), 'rudder command limit (symmetric)',
                        unit='rad', minimum=0.001, maximum=math.pi / 2.0, read_only=False),
    **law_parameters(
        states='(yaw rate r, heading deviation psi - psi_d)', k_unit='rad/(rad/s), rad/rad',
        s_unit='s^2, s', k=(1.3904810514874952, 0.0),
        s=(-8.154896505717778, -1.6309793011435558), phi=0.14189519919948934),
    'smc_max_error': Param('smc_max_error', math.radians(20.0),
                           'sliding mode: the heading deviation in the surface is clipped to '
                           '+-this (bounds the turn rate the surface asks for)',
                           unit='rad', minimum=0.01, maximum=math.pi, read_only=False),
    **common_parameters(control_period=0.1, max_dt=1.0),
}
ABORT_GAINS = {'law': 'pid', 'kp': 1.0, 'ki': 0.0, 'kd': 10.0}


wrap_angle = wrap_pi        # (-pi, pi], utm_auv_common.units


class HeadingController(Controller):
    """PID heading controller with gyro-rate damping; see the module docstring."""

    PARAMETERS = PARAMETERS
    ABORT_GAINS = ABORT_GAINS

    def reset(self) -> None:
        """Zero the integrator and forget the previous input time."""
        super().reset()
        self._integral = 0.0
        self._turn = 0          # latched turn direction: +1 starboard, -1 port, 0 none
        self._heading = Complementary(wrap=True)
        self._rate = LowPass()
        self._deadband = Deadband()

    def _latched(self, error: float) -> float:
        """The wrapped heading error with the turn latch applied (module docstring)."""
        band = self._params['turn_latch_band']
        if band <= 0.0:
            self._turn = 0
        elif self._turn == 0:
            if abs(error) >= math.pi - band:
                self._turn = 1 if error >= 0.0 else -1
        elif abs(error) < math.pi - 2.0 * band:
            self._turn = 0
        if self._turn and error * self._turn < 0.0:
            return error + 2.0 * math.pi * self._turn
        return error

    def update(self, t: float, setpoint_heading: float, measured_heading: float,
               yaw_rate: float) -> ControlOutput:
        """One step at input stamp ``t`` (s): heading setpoint and measured heading
        (rad, any range) and gyro yaw rate (rad/s, + = to starboard) -> rudder (rad,
        + = turn to port)."""
        require_finite(t=t, setpoint_heading=setpoint_heading,
                       measured_heading=measured_heading, yaw_rate=yaw_rate)
        dt = self._time_step(t)
        p = self._params
        limit = p['max_rudder']
        yaw_rate = self._rate.update(yaw_rate, dt, p['rate_filter_time'])
        heading = self._heading.update(wrap_angle(measured_heading), yaw_rate, dt,
                                       p['heading_filter_time'])
        error = self._latched(wrap_angle(setpoint_heading - heading))
        if p['law'] == 'sliding_mode':
            deviation = clamp(-error, p['smc_max_error'])
            unsaturated, sigma = sliding_mode(
                (yaw_rate, deviation), p['smc_k'], p['smc_surface'],
                p['smc_switching_gain'], p['smc_boundary_layer'])
            output = clamp(self._deadband.update(unsaturated, p['output_deadband']), limit)
            return ControlOutput(
                setpoint=setpoint_heading, measurement=heading, error=error,
                output=output, output_unsaturated=unsaturated,
                saturated=abs(unsaturated) >= limit, integral=0.0,
                inner_setpoint=math.nan, sliding_surface=sigma)
        # Work in the turn-to-starboard sense (the negated rudder); the limit is symmetric.
        unintegrated = p['kp'] * error - p['kd'] * yaw_rate
        if abs(error) <= p['integral_band']:
            self._integral = integrate_with_clamping(
                self._integral, error, dt, p['ki'], unintegrated, limit)
        unsaturated = -(unintegrated + p['ki'] * self._integral)
        output = clamp(self._deadband.update(unsaturated, p['output_deadband']), limit)
        return ControlOutput(
            setpoint=setpoint_heading, measurement=heading, error=error,
            output=output, output_unsaturated=unsaturated,
            saturated=abs(unsaturated) >= limit, integral=self._integral,
            inner_setpoint=math.nan)
