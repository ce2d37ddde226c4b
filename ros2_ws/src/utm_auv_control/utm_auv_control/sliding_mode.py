"""The sliding-mode law of the heading and depth loops (Healey & Lienard 1993), plain
Python.

For a linear model x_dot = A x + b u of the loop's states (deviations from the trim and
the setpoint: heading (r, psi - psi_d); depth (q, theta, z - z_d)), the design (off the
vehicle: ``utm_auv_design/sliding_mode_design.py``) places the poles of A - b k at 0
and at the wanted sliding dynamics, and takes the sliding surface s as the left
eigenvector of A - b k for the pole at 0, scaled so that s . b = 1. Then

    sigma     = s . x
    sigma_dot = s . (A x + b u) = k . x + u          (s . A = (s . b) k = k)
    u         = -k . x - eta sat(sigma / phi)        =>  sigma_dot = -eta sat(sigma / phi)

so sigma goes to the boundary layer |sigma| <= phi at the rate eta (in the actuator's
unit, rad) and stays there; on the surface (sigma = 0) the states follow the placed
sliding dynamics, whatever k . x needs. ``-k . x`` is the equivalent control, the
switching term ``-eta sat(sigma / phi)`` the robust part; the boundary layer (the
saturation instead of the sign) trades a residual error of at most about phi against
chattering. sigma is in rad s (s . b = 1: sigma_dot in the actuator's rad).

The loops give x in their own sign conventions (see heading_controller.py and
depth_controller.py); the output is the actuator command before its limit.
"""
from __future__ import annotations

import math
from typing import Sequence


def sat(x: float) -> float:
    """x clipped to [-1, 1]."""
    return -1.0 if x < -1.0 else 1.0 if x > 1.0 else x


def sliding_mode(x: Sequence[float], k: Sequence[float], s: Sequence[float],
                 eta: float, phi: float) -> tuple[float, float]:
    """(u, sigma) of the law above for the state deviation ``x``: ``k`` the equivalent-
    control gains, ``s`` the surface (s . b = 1), ``eta`` the switching gain (rad),
    ``phi`` the boundary layer (rad s, > 0)."""
    if not phi > 0.0:
        raise ValueError(f'the boundary layer must be > 0, got {phi!r}')
    sigma = math.fsum(si * xi for si, xi in zip(s, x))
    equivalent = math.fsum(ki * xi for ki, xi in zip(k, x))
    return -equivalent - eta * sat(sigma / phi), sigma
