"""Measurement filters and the fin-command deadband of the control loops (plain Python).

Sensor noise would otherwise go straight to the fins: with the default sensor errors the
rudder and the stern plane reversed about 400 times a minute in steady state (rudder
std 0.8 deg, nearly white), which wears real servos and shaft seals. Each loop therefore
filters what it measures and holds its fin command through a small deadband:

* ``LowPass``: first order, time constant ``tau`` s, discretised on the input stamps
  (alpha = dt / (tau + dt)); tau 0 passes the input through.
* ``Complementary``: an angle from a rate gyro and an absolute sensor (compass heading,
  inclinometer pitch). The estimate follows the gyro over short times (no lag, little
  noise) and the absolute sensor over long ones (no drift): predicted = estimate +
  rate * dt, then moved towards the measurement by dt / (tau + dt) of the (wrapped)
  difference. The gyro gives body rates: for heading and pitch they are the Euler rates
  only near level trim (r cos(phi)/cos(theta) and q cos(phi) - r sin(phi) exactly); the
  error of that is corrected like a gyro bias, by the absolute sensor within tau.
* ``Deadband``: a play (backlash) operator of half-width ``width``: the command moves
  only when the demand leaves [command - width, command + width], so it reverses only
  when the demand reverses by more than 2 width. The offset it leaves (at most width)
  is removed by the loop's integrator.

Each is reset with its controller (a new start, a safe output) and starts from its first
input. A value that is not finite (an overflow) passes through, so that the controller
refuses the update, and is not kept. No rclpy here.
"""
from __future__ import annotations

import math

from utm_auv_common.units import wrap_pi


class LowPass:
    """First-order low-pass filter on the input stamps."""

    def __init__(self):
        self.value = None

    def reset(self) -> None:
        self.value = None

    def update(self, x: float, dt: float, tau: float) -> float:
        if self.value is None or tau <= 0.0:
            return _keep_finite(self, x)
        if dt > 0.0:
            return _keep_finite(self, self.value + dt / (tau + dt) * (x - self.value))
        return self.value



class Complementary:
    """An angle from its rate (gyro) and an absolute measurement; ``wrap`` for an angle
    that wraps at +-pi (heading)."""

    def __init__(self, wrap: bool = False):
        self.value = None
        self._wrap = wrap

    def reset(self) -> None:
        self.value = None

    def update(self, measured: float, rate: float, dt: float, tau: float) -> float:
        if self.value is None or tau <= 0.0:
            return _keep_finite(self, measured)
        predicted = self.value + rate * dt
        difference = measured - predicted
        if self._wrap and math.isfinite(difference):
            difference = wrap_pi(difference)
        value = predicted + dt / (tau + dt) * difference
        if self._wrap and math.isfinite(value):
            value = wrap_pi(value)
        return _keep_finite(self, value)


class Deadband:
    """Play operator: the output follows the demand only beyond +-width of it."""

    def __init__(self):
        self.value = None

    def reset(self) -> None:
        self.value = None

    def update(self, demand: float, width: float) -> float:
        if self.value is None or width <= 0.0 or not math.isfinite(demand):
            return _keep_finite(self, demand)
        return _keep_finite(self, min(max(self.value, demand - width), demand + width))


def _keep_finite(f, value: float) -> float:
    """Store ``value`` as the state of ``f`` if it is finite, and return it: a value
    that overflowed (the controller then refuses the update) leaves the filter as it was
    and never poisons the next updates."""
    if math.isfinite(value):
        f.value = value
    return value
