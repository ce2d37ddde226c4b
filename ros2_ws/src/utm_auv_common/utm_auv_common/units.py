"""Units, constants and conversions both sides of the graph use (no rclpy, no message
types): the simulator, the onboard loops, the mission and the tools.

Marine convention where it matters: depth positive down (NED z), compass heading
clockwise from north in [0, 2 pi); SI units and radians throughout.
"""
from __future__ import annotations

import math

RPM_TO_RAD_S = 2.0 * math.pi / 60.0      # shaft speed: rev/min -> rad/s
ATMOSPHERIC_PRESSURE_PA = 101325.0       # standard atmosphere at the sea surface
SEA_WATER_DENSITY = 1025.0               # kg/m^3
GRAVITY = 9.81                           # m/s^2
NS_PER_S = 1_000_000_000


def depth_from_pressure(pressure_pa: float, atmospheric_pa: float = ATMOSPHERIC_PRESSURE_PA,
                        density: float = SEA_WATER_DENSITY, gravity: float = GRAVITY) -> float:
    """Depth (m, positive down) from absolute pressure (Pa): (p - p_atm) / (rho g)."""
    return (pressure_pa - atmospheric_pa) / (density * gravity)


def pressure_from_depth(depth_m: float, atmospheric_pa: float = ATMOSPHERIC_PRESSURE_PA,
                        density: float = SEA_WATER_DENSITY, gravity: float = GRAVITY) -> float:
    """Absolute pressure (Pa) at ``depth_m`` (positive down)."""
    return atmospheric_pa + density * gravity * depth_m


def wrap_pi(angle: float) -> float:
    """Angle (rad) wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def wrap_2pi(angle: float) -> float:
    """Angle (rad) wrapped to [0, 2 pi) (a compass heading)."""
    a = math.fmod(angle, 2.0 * math.pi) + 0.0      # + 0.0: no -0.0
    if a < 0.0:
        a += 2.0 * math.pi
    return 0.0 if a >= 2.0 * math.pi else a
