"""Surge speed loop: DVL surge speed u (m/s) -> propeller shaft speed command n (rad/s).

    n_unsat = n_ff + kp * e + ki * integral(e dt),   e = u_setpoint - u
    n_ff    = u_setpoint / feedforward_coefficient   (0 when feedforward is off)
    n       = clip(n_unsat, +-max_rpm converted to rad/s)

Positive n drives the vehicle ahead. The feed-forward inverts the straight-run steady
state of the NPS AUV II, u = 0.012 m/rad * n, so in a straight run the PI part only
has to shape the transient; the integrator takes up the extra drag of turns and dives.
Anti-windup: clamping (conditional integration, ``integrate_with_clamping``), applied
to the whole command including the feed-forward.

``ABORT_GAINS``: the fixed conservative set a diverging abort switches to (supervisor
stage 2, ``supervisor.LoopStage``): feed-forward on, kp 200 (rad/s)/(m/s), no integrator.
"""

from __future__ import annotations

import math

from utm_auv_common.parameters import Param
from utm_auv_control.parameters import (
    RPM_TO_RAD_S, ControlOutput, Controller, clamp, common_parameters,
    integrate_with_clamping, require_finite)

PARAMETERS: dict[str, Param] = {
    'kp': Param('kp', 500.0, 'proportional gain: shaft speed per surge speed error',
                unit='(rad/s)/(m/s)', minimum=0.0, maximum=1.0e4, read_only=False),
    'ki': Param('ki', 20.0, 'integral gain: shaft speed per integrated surge speed error',
                unit='(rad/s)/m', minimum=0.0, maximum=1.0e4, read_only=False),
    'feedforward': Param('feedforward', True,
                         'add n_ff = u_setpoint / '
                         'feedforward_coefficient_m_per_rad to the command',
                         unit='', type='bool', read_only=False),
    'feedforward_coefficient': Param('feedforward_coefficient', 0.012,
                                     'straight-run steady-state speed per shaft speed, u = c * n',
                                     unit='m/rad', minimum=1.0e-4, maximum=1.0,
                                     read_only=False),
    'max_rpm': Param('max_rpm', 1500.0,
                     'shaft speed command limit (symmetric); the command itself is in rad/s',
                     unit='rpm', minimum=1.0, maximum=3000.0, read_only=False),
    **common_parameters(control_period=0.2, max_dt=1.0),
}
ABORT_GAINS = {'kp': 200.0, 'ki': 0.0, 'feedforward': True}


class SpeedController(Controller):
    """PI surge speed controller with feed-forward; see the module docstring."""

    PARAMETERS = PARAMETERS
    ABORT_GAINS = ABORT_GAINS

    def reset(self) -> None:
        """Zero the integrator and forget the previous input time."""
        super().reset()
        self._integral = 0.0

    def update(self, t: float, setpoint_speed: float, measured_speed: float) -> ControlOutput:
        """One step at input stamp ``t`` (s): surge speed setpoint and DVL surge speed
        (m/s, body x forward) -> shaft speed command (rad/s)."""
        require_finite(t=t, setpoint_speed=setpoint_speed, measured_speed=measured_speed)
        dt = self._time_step(t)
        p = self._params
        limit = p['max_rpm'] * RPM_TO_RAD_S
        error = setpoint_speed - measured_speed
        feedforward = setpoint_speed / p['feedforward_coefficient'] if p['feedforward'] else 0.0
        unintegrated = feedforward + p['kp'] * error
        self._integral = integrate_with_clamping(
            self._integral, error, dt, p['ki'], unintegrated, limit)
        unsaturated = unintegrated + p['ki'] * self._integral
        output = clamp(unsaturated, limit)
        return ControlOutput(
            setpoint=setpoint_speed, measurement=measured_speed, error=error,
            output=output, output_unsaturated=unsaturated,
            saturated=abs(unsaturated) >= limit, integral=self._integral,
            inner_setpoint=math.nan)
