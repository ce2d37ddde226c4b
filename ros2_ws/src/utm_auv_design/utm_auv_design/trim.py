"""The trim of the vehicle: the steady straight and level run at a speed and depth.

Straight and level flight at surge speed ``u`` and depth ``z`` on heading ``psi``: every
body rate zero (p = q = r = 0), the velocities and the attitude constant, the depth
constant. With the actuators at rest (each fin angle and the shaft speed equal to its
command) that is seven equations of the model's derivatives (``vehicle_model``):

    u_dot = v_dot = w_dot = p_dot = q_dot = r_dot = 0,   z_dot = 0 (level flight path)

in seven unknowns: the shaft speed n, the stern plane delta_s, the rudder delta_r
(the products of inertia and the CG offset couple roll and yaw a little), the pitch
theta and roll phi, the heave and sway speeds w and v. The bow planes stay at 0 (the
paper's vehicle dives with the stern plane alone). Solved with
``scipy.optimize.least_squares`` from the straight-run guess (n from the speed,
everything else 0); the residual of each equation is reported, and a trim whose
largest residual is not below ``tolerance`` is an error, not a result.

Units: SI, angles in radians, the marine convention of the model (NED, depth positive
down, pitch positive nose up).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from utm_auv_sim.vehicle_model import (DR, DS, N, P, PHI, PSI, Q, R, STATE_SIZE, THETA, U, V,
                                       W, Z, NpsAuv2Model, shaft_speed_for)

UNKNOWNS = ('n', 'delta_s', 'delta_r', 'theta', 'phi', 'w', 'v')
"""What the trim solves for (SI: rad/s, rad, rad, rad, rad, m/s, m/s)."""
EQUATIONS = ('u_dot', 'v_dot', 'w_dot', 'p_dot', 'q_dot', 'r_dot', 'z_dot')


class TrimError(RuntimeError):
    """No trim at the speed and depth asked (the solver's reason and residuals)."""


@dataclass(frozen=True)
class Trim:
    """A trim point: ``state`` (17, the model's order) and ``command`` (5) at which the
    derivatives of EQUATIONS vanish; ``residuals`` their values there (SI)."""

    speed: float                 # m/s
    depth: float                 # m, positive down
    heading: float               # rad
    state: tuple
    command: tuple
    residuals: dict

    @property
    def unknowns(self) -> dict:
        """UNKNOWNS -> the value solved (SI)."""
        x = self.state
        return {'n': x[N], 'delta_s': x[DS], 'delta_r': x[DR], 'theta': x[THETA],
                'phi': x[PHI], 'w': x[W], 'v': x[V]}


def _state(speed, depth, heading, unknowns) -> tuple:
    n, ds, dr, theta, phi, w, v = (float(q) for q in unknowns)
    x = [0.0] * STATE_SIZE
    x[U], x[V], x[W] = speed, v, w
    x[Z], x[PHI], x[THETA], x[PSI] = depth, phi, theta, heading
    x[DR], x[DS], x[N] = dr, ds, n
    return tuple(x)


def _command(x) -> tuple:
    return (x[DR], x[DS], 0.0, 0.0, x[N])


def _residuals(model: NpsAuv2Model, x) -> np.ndarray:
    f = model.derivatives(list(x), _command(x))
    return np.array([f[U], f[V], f[W], f[P], f[Q], f[R], f[Z]])


def trim(model: NpsAuv2Model, speed: float, depth: float, heading: float = 0.0,
         tolerance: float = 1e-9) -> Trim:
    """The trim of ``model`` at ``speed`` (m/s, > 0) and ``depth`` (m) on ``heading``
    (rad); TrimError when the solver does not bring every residual below ``tolerance``
    (SI units of each derivative) or the trim needs a fin beyond its limit."""
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f'trim speed must be a finite number > 0 m/s, got {speed!r}')
    if not math.isfinite(depth):
        raise ValueError(f'trim depth must be finite, got {depth!r}')
    params = model.params
    guess = np.array([shaft_speed_for(params, speed), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    if guess[0] > params.propeller_limit:
        raise TrimError(f'no trim at {speed:g} m/s: the straight run needs a shaft speed of '
                        f'about {guess[0]:.1f} rad/s, beyond the propeller limit '
                        f'{params.propeller_limit:.1f} rad/s')
    scale = np.array([max(1.0, guess[0]), 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])

    def fun(unknowns):
        return _residuals(model, _state(speed, depth, heading, unknowns))

    sol = least_squares(fun, guess, x_scale=scale, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        max_nfev=2000)
    x = _state(speed, depth, heading, sol.x)
    residuals = dict(zip(EQUATIONS, (float(r) for r in _residuals(model, x))))
    worst = max(abs(r) for r in residuals.values())
    if worst >= tolerance:
        raise TrimError(f'no trim at {speed:g} m/s, {depth:g} m: largest residual '
                        f'{worst:.3g} ({sol.message})')
    for name, index in (('stern plane', DS), ('rudder', DR)):
        if abs(x[index]) > params.fin_limit:
            raise TrimError(f'the trim at {speed:g} m/s needs the {name} at '
                            f'{math.degrees(x[index]):.2f} deg, beyond the fin limit '
                            f'{math.degrees(params.fin_limit):g} deg')
    if not 0.0 <= x[N] <= params.propeller_limit:
        raise TrimError(f'the trim at {speed:g} m/s needs a shaft speed of {x[N]:.1f} rad/s, '
                        f'beyond the propeller limit {params.propeller_limit:.1f} rad/s')
    return Trim(float(speed), float(depth), float(heading), x, _command(x), residuals)
