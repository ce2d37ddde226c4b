"""Dead reckoning from the vehicle's own sensors (plain Python, no rclpy).

Position north/east (m, local NED plane) integrated from the DVL's velocity over ground,
rotated from the body frame into NED with the compass heading (true heading = magnetic
heading + ``declination_rad``, east positive) and the inclinometer's pitch and roll
(zyx Euler angles, NED/FRD); depth (m, positive down) from the pressure sensor. Nothing
here sees the simulator's ground truth.

Inputs as the messages carry them: the DVL velocity in its frame, FLU (REP-103: x
forward, y left, z up; converted here to FRD), the DVL assumed at the vehicle origin
(no lever-arm correction); compass rad clockwise from north; pitch nose-up +, roll
starboard-down +.

``dvl(t, velocity)`` integrates from the previous DVL instant to t with the previous
velocity over ground (rectangle rule, the velocity measured at the start of the
interval), so a sample acts only on the time after it. A DVL sample without a velocity
(no bottom lock, dropout: None) keeps the last velocity for at most ``max_hold_s``; after
that the position stops (``velocity`` None, ``unaided_s`` counts the time without a
velocity). ``fix(t, north, east)`` replaces the position with an external fix (USBL, GPS
at the surface); ``distance_m`` is the distance travelled, for the drift per distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from utm_auv_common.rotation import body_to_ned


@dataclass(frozen=True)
class DeadReckoningState:
    """Estimated position north, east, depth (m) at time t (s)."""

    t: float
    north: float
    east: float
    depth: float
    distance_m: float
    unaided_s: float
    fixes: int


class DeadReckoning:
    def __init__(self, north: float = 0.0, east: float = 0.0, *, declination_rad: float = 0.0,
                 max_hold_s: float = 2.0):
        self.north, self.east, self.depth = float(north), float(east), math.nan
        self.declination = float(declination_rad)
        self.max_hold_s = float(max_hold_s)
        self.heading = None             # true heading rad
        self.pitch = self.roll = 0.0
        self.t = None                   # time of the last DVL instant
        self.velocity = None            # NED (north, east) m/s over ground in force
        self._held_since = None
        self.distance_m = 0.0
        self.unaided_s = 0.0
        self.fixes = 0

    def compass(self, heading: float | None) -> None:
        if heading is not None and math.isfinite(heading):
            self.heading = heading + self.declination

    def inclinometer(self, pitch_roll) -> None:
        if pitch_roll is not None and all(map(math.isfinite, pitch_roll)):
            self.pitch, self.roll = pitch_roll

    def pressure_depth(self, depth: float | None) -> None:
        if depth is not None and math.isfinite(depth):
            self.depth = depth

    def fix(self, t: float, north: float, east: float) -> None:
        """An external position fix at t (s): the position from now on starts there."""
        self._advance(t)
        self.north, self.east = float(north), float(east)
        self.fixes += 1

    def dvl(self, t: float, velocity_flu) -> None:
        """A DVL instant at t (s): integrate up to t, then take its velocity (FLU m/s,
        or None without a measurement) for the time after t."""
        self._advance(t)
        usable = (velocity_flu is not None and all(map(math.isfinite, velocity_flu))
                  and self.heading is not None)
        if usable:
            vx, vy, vz = velocity_flu
            n, e, _ = body_to_ned(self.roll, self.pitch, self.heading, (vx, -vy, -vz))
            self.velocity = (n, e)
            self._held_since = None
        elif self.velocity is not None:
            if self._held_since is None:
                self._held_since = t
            elif t - self._held_since >= self.max_hold_s:
                self.velocity = None

    def _advance(self, t: float) -> None:
        if self.t is not None and t > self.t:
            dt = t - self.t
            if self.velocity is not None and self._held_since is not None:
                dt = max(0.0, min(dt, self._held_since + self.max_hold_s - self.t))
            if self.velocity is not None:
                self.north += self.velocity[0] * dt
                self.east += self.velocity[1] * dt
                self.distance_m += math.hypot(*self.velocity) * dt
            self.unaided_s += (t - self.t) - (dt if self.velocity is not None else 0.0)
        if self.t is None or t > self.t:
            self.t = t

    @property
    def course(self) -> float | None:
        """Course over ground (rad, clockwise from north, true) of the velocity in
        force; None without one or below 0.2 m/s."""
        if self.velocity is None or math.hypot(*self.velocity) < 0.2:
            return None
        return math.atan2(self.velocity[1], self.velocity[0]) % math.tau

    @property
    def state(self) -> DeadReckoningState:
        return DeadReckoningState(t=self.t if self.t is not None else math.nan,
                                  north=self.north, east=self.east, depth=self.depth,
                                  distance_m=self.distance_m, unaided_s=self.unaided_s,
                                  fixes=self.fixes)
