"""The body-to-NED rotation, shared by the simulator's sensors (the pressure port's
depth) and the onboard dead reckoning (the DVL velocity into NED).

Body frame FRD (x forward, y starboard, z down), NED (north, east, down), zyx Euler
angles roll phi, pitch theta, yaw psi in rad (Fossen 2021, eq. 2.18: R = Rz(psi)
Ry(theta) Rx(phi)).
"""
from __future__ import annotations

import math


def body_to_ned(roll: float, pitch: float, yaw: float, v_frd) -> tuple:
    """The body-frame (FRD) vector ``v_frd`` rotated into NED."""
    cphi, sphi = math.cos(roll), math.sin(roll)
    cth, sth = math.cos(pitch), math.sin(pitch)
    cpsi, spsi = math.cos(yaw), math.sin(yaw)
    x, y, z = v_frd
    return ((cpsi * cth) * x + (-spsi * cphi + cpsi * sth * sphi) * y
            + (spsi * sphi + cpsi * cphi * sth) * z,
            (spsi * cth) * x + (cpsi * cphi + sphi * sth * spsi) * y
            + (-cpsi * sphi + sth * spsi * cphi) * z,
            -sth * x + cth * sphi * y + cth * cphi * z)
