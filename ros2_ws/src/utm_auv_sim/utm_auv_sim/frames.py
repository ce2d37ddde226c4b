"""Frame conversions between the marine conventions of the model and REP-103/REP-105.

Model (marine): earth NED (x north, y east, z down = depth), body FRD (x forward,
y starboard, z down), zyx Euler angles (roll phi, pitch theta nose-up positive, yaw psi
clockwise from north).

ROS (REP-103/105): world ENU (x east, y north, z up), body FLU (x forward, y left, z up).

    p_ENU = (y_NED, x_NED, -z_NED)          v_FLU = (v_x, -v_y, -v_z)
    q_ENU<-FLU = q_ENU<-NED * q_NED<-FRD * q_FRD<-FLU
"""

from __future__ import annotations

import math

from utm_auv_common.units import wrap_2pi, wrap_pi  # noqa: F401 (used via frames)


def ned_to_enu(x: float, y: float, z: float) -> tuple:
    return (y, x, -z)


def frd_to_flu(x: float, y: float, z: float) -> tuple:
    return (x, -y, -z)


flu_to_frd = frd_to_flu


def quat_from_euler_zyx(roll: float, pitch: float, yaw: float) -> tuple:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def quat_multiply(a: tuple, b: tuple) -> tuple:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


_S = math.sqrt(0.5)
# Rotation taking NED vectors to ENU: swap x/y, negate z (a 180 deg turn about (1,1,0)/sqrt2).
Q_ENU_NED = (_S, _S, 0.0, 0.0)
# Rotation taking FLU vectors to FRD: 180 deg about x.
Q_FRD_FLU = (1.0, 0.0, 0.0, 0.0)


def orientation_enu_flu(roll: float, pitch: float, yaw: float) -> tuple:
    """Quaternion (x, y, z, w) of base_link (FLU) in the ENU world, from NED/FRD Euler angles."""
    q = quat_multiply(Q_ENU_NED, quat_multiply(quat_from_euler_zyx(roll, pitch, yaw), Q_FRD_FLU))
    if q[3] < 0.0:
        q = tuple(-c for c in q)
    return q


def euler_ned_frd_from_enu_flu(q: tuple) -> tuple:
    """Inverse of orientation_enu_flu: (roll, pitch, yaw) in the marine convention."""
    conj = (-Q_ENU_NED[0], -Q_ENU_NED[1], -Q_ENU_NED[2], Q_ENU_NED[3])
    qn = quat_multiply(conj, quat_multiply(q, (-Q_FRD_FLU[0], -Q_FRD_FLU[1], -Q_FRD_FLU[2],
                                                 Q_FRD_FLU[3])))
    x, y, z, w = qn
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
