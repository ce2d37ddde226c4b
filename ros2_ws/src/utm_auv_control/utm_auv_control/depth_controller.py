"""Depth loop, a cascade: depth z -> commanded pitch -> stern plane angle delta_s (rad).

    outer:  e           = z_setpoint - z                       (m, z positive DOWN)
            theta_unsat = -(kp * e + ki * integral(e dt))       integral only while
                                                                |e| <= integral_band
            theta_cmd   = clip(theta_unsat, +-max_pitch)
    inner:  delta_s_unsat = k_theta * (theta - theta_cmd) + k_q * q
            delta_s       = clip(delta_s_unsat, +-max_stern_plane)

Conventions: theta positive nose UP, q positive when the nose pitches up; a positive
stern plane pitches the nose DOWN and the vehicle dives. A positive depth error (too
shallow) therefore commands the nose down (theta_cmd < 0); a nose above its command,
or pitching up, gives a positive (nose-down) stern plane. The outer integrator has
anti-windup by clamping (conditional integration, ``integrate_with_clamping``) against
the pitch limit; the inner loop is a PD on pitch with the gyro rate, no integrator.
``ControlOutput.inner_setpoint`` is theta_cmd; ``saturated`` refers to the stern plane
(the pitch command is limited when ``|inner_setpoint| == max_pitch``).

The integral band (0.3 m): on the way to a new depth the integrator would charge with
the whole approach and push the vehicle past the setpoint (a 2 m step overshot 0.32 m,
16 %, with the integrator always on and kp 0.12); integrating only near the setpoint, with
kp 0.09 and the measurement filters (filters.py), every step from 1 to 40 m overshoots
3 % or less (tests/test_depth_steps.py). The price: a steady disturbance that needs
more pitch trim than kp * integral_band (0.027 rad, 1.5 deg) leaves the depth error
outside the band, where the integrator does not run: the error stays at trim / kp.
Raise integral_band for such a vehicle.

Measurement filters and the deadband (filters.py; each time constant 0 = off): the
pressure depth low-passed (depth_filter_time), the pitch from a complementary filter of
inclinometer and gyro (pitch_filter_time), the pitch rate low-passed (rate_filter_time);
the stern plane command held within +-output_deadband of the demand.

Sliding mode (``law: sliding_mode``; sliding_mode.py): the same filtered depth, pitch
and pitch rate, the state x = (q, theta, z - z_d) with the depth deviation clipped to
+-max_pitch |s_theta / s_z|, so that at rest on the surface the pitch it asks for,
-s_z (z - z_d) / s_theta (``inner_setpoint``), stays within max_pitch; delta_s =
-smc_k . x - eta sat(sigma / phi), sigma = smc_surface . x; no integrator. The defaults
are the design of scripts/design_loops.py for the NPS AUV II at 1.5 m/s
(utm_auv_design/sliding_mode_design.py, a test keeps them equal): depth and pitch decay
at 0.3 and 0.5 1/s on the surface, the boundary layer is a 0.5 m band.

``ABORT_GAINS``: the fixed conservative set a diverging abort switches to (supervisor
stage 2, ``supervisor.LoopStage``): the PID law, kp 0.1 rad/m, no integrator, k_theta 2,
k_q 2 s, max_pitch 15 deg (or the configured one if lower).
"""

from __future__ import annotations

import math

from utm_auv_common.parameters import Param
from utm_auv_control.filters import Complementary, Deadband, LowPass
from utm_auv_control.parameters import (
    ControlOutput, Controller, clamp, common_parameters, fin_filter_parameters,
    integrate_with_clamping, law_parameters, require_finite)
from utm_auv_control.sliding_mode import sliding_mode

PARAMETERS: dict[str, Param] = {
    'kp': Param('kp', 0.09, 'outer loop proportional gain: pitch command per depth error',
                unit='rad/m', minimum=0.0, maximum=10.0, read_only=False),
    'ki': Param('ki', 0.002,
                'outer loop integral gain: pitch command per integrated depth error',
                unit='rad/(m s)', minimum=0.0, maximum=10.0, read_only=False),
    'integral_band': Param('integral_band', 0.3,
                           'the outer integrator only runs while |depth error| <= '
                           'integral_band (1000: always)',
                           unit='m', minimum=0.0, maximum=1000.0, read_only=False),
    'max_pitch': Param('max_pitch', math.radians(15.0), 'pitch command limit (symmetric)',
                       unit='rad', minimum=0.001, maximum=math.radians(45.0), read_only=False),
    'k_theta': Param('k_theta', 2.0, 'inner loop gain: stern plane per pitch error',
                     unit='rad/rad', minimum=0.0, maximum=100.0, read_only=False),
    'k_q': Param('k_q', 2.0, 'inner loop damping gain: stern plane per gyro pitch rate',
                 unit='rad/(rad/s)', minimum=0.0, maximum=1000.0, read_only=False),
    'depth_filter_time': Param('depth_filter_time', 0.5,
                               'low-pass time constant of the pressure depth (0: none)',
                               unit='s', minimum=0.0, maximum=60.0, read_only=False),
    'pitch_filter_time': Param('pitch_filter_time', 1.0,
                               'complementary filter of inclinometer and gyro: the '
                               'inclinometer corrects the gyro-propagated pitch within '
                               'this time (0: the inclinometer as it comes)',
                               unit='s', minimum=0.0, maximum=60.0, read_only=False),
    **fin_filter_parameters('pitch', 'stern plane'),
    'max_stern_plane': Param('max_stern_plane', math.radians(20.0),
                             'stern plane command limit (symmetric)', unit='rad',
                             minimum=0.001, maximum=math.pi / 2.0, read_only=False),
    **law_parameters(
        states='(pitch rate q, pitch theta, depth deviation z - z_d)',
        k_unit='rad/(rad/s), rad/rad, rad/m', s_unit='s^2, s, s^2/m',
        k=(1.0021332362691593, -0.4432850483749301, 0.0),
        s=(-5.607675618953621, -4.21897980865329, 0.5263352802570153),
        phi=0.26316764012850763),
    **common_parameters(control_period=0.1, max_dt=1.0),
}
ABORT_GAINS = {'law': 'pid', 'kp': 0.1, 'ki': 0.0, 'k_theta': 2.0, 'k_q': 2.0,
               'max_pitch': math.radians(15.0)}


class DepthController(Controller):
    """Cascaded depth/pitch controller; see the module docstring."""

    PARAMETERS = PARAMETERS
    ABORT_GAINS = ABORT_GAINS

    def reset(self) -> None:
        """Zero the depth integrator and forget the previous input time."""
        super().reset()
        self._integral = 0.0
        self._depth = LowPass()
        self._pitch = Complementary()
        self._rate = LowPass()
        self._deadband = Deadband()

    def update(self, t: float, setpoint_depth: float, measured_depth: float,
               pitch: float, pitch_rate: float) -> ControlOutput:
        """One step at input stamp ``t`` (s): depth setpoint and measured depth (m,
        positive down), pitch (rad, + = nose up) and gyro pitch rate (rad/s, + = nose
        pitching up) -> stern plane (rad, + = nose down)."""
        require_finite(t=t, setpoint_depth=setpoint_depth, measured_depth=measured_depth,
                       pitch=pitch, pitch_rate=pitch_rate)
        dt = self._time_step(t)
        p = self._params
        pitch_rate = self._rate.update(pitch_rate, dt, p['rate_filter_time'])
        pitch = self._pitch.update(pitch, pitch_rate, dt, p['pitch_filter_time'])
        measured_depth = self._depth.update(measured_depth, dt, p['depth_filter_time'])
        error = setpoint_depth - measured_depth
        if p['law'] == 'sliding_mode':
            s = p['smc_surface']
            reach = p['max_pitch'] * abs(s[1] / s[2]) if s[2] != 0.0 else math.inf
            deviation = clamp(-error, reach)
            unsaturated, sigma = sliding_mode(
                (pitch_rate, pitch, deviation), p['smc_k'], s,
                p['smc_switching_gain'], p['smc_boundary_layer'])
            limit = p['max_stern_plane']
            output = clamp(self._deadband.update(unsaturated, p['output_deadband']), limit)
            asked = -s[2] * deviation / s[1] if s[1] != 0.0 else math.nan
            return ControlOutput(
                setpoint=setpoint_depth, measurement=measured_depth, error=error,
                output=output, output_unsaturated=unsaturated,
                saturated=abs(unsaturated) >= limit, integral=0.0,
                inner_setpoint=asked, sliding_surface=sigma)
        # Outer loop in the nose-down sense (the negated pitch); the limit is symmetric.
        unintegrated = p['kp'] * error
        if abs(error) <= p['integral_band']:
            self._integral = integrate_with_clamping(
                self._integral, error, dt, p['ki'], unintegrated, p['max_pitch'])
        pitch_command = clamp(-(unintegrated + p['ki'] * self._integral), p['max_pitch'])
        unsaturated = p['k_theta'] * (pitch - pitch_command) + p['k_q'] * pitch_rate
        limit = p['max_stern_plane']
        output = clamp(self._deadband.update(unsaturated, p['output_deadband']), limit)
        return ControlOutput(
            setpoint=setpoint_depth, measurement=measured_depth, error=error,
            output=output, output_unsaturated=unsaturated,
            saturated=abs(unsaturated) >= limit, integral=self._integral,
            inner_setpoint=pitch_command)
