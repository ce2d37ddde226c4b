"""Line-of-sight guidance along a route of waypoints (plain Python, no rclpy).

Positions are local north/east in metres (NED plane, from the mission's origin); headings
are true headings in rad, clockwise from north (marine convention), in [0, 2 pi).

The route is a polyline p0, p1, ..., pn (p0: where the vehicle was when the route began).
The active segment k runs from p_k to p_{k+1}, at path angle alpha_k = atan2(dE, dN). In
the segment's frame the vehicle's along-track and cross-track errors are

    s = (N - N_k) cos(alpha) + (E - E_k) sin(alpha)       along the segment, m
    e = -(N - N_k) sin(alpha) + (E - E_k) cos(alpha)      cross-track, m, + to starboard
                                                          of the segment (right of it)

and the desired heading with look-ahead distance Delta (m) is, per ``law``:

    los    psi_d = alpha - atan(e / Delta)
    ilos   psi_d = alpha - atan((e + sigma y) / Delta),
           dy/dt = Delta e / (Delta^2 + (e + sigma y)^2)          (Borhaug et al. 2008)
    alos   psi_d = alpha - beta_hat - atan(e / Delta),
           dbeta_hat/dt = gamma Delta e / sqrt(Delta^2 + e^2)      (Fossen 2023)

Plain LOS steers the vehicle's heading, not its course, onto the line: in a cross current
the vehicle settles where its LOS angle equals the crab angle beta the current imposes,
e = Delta tan(beta) off the line. ILOS integrates the cross-track error into an equivalent
offset, ALOS estimates the crab angle itself; both bring e to zero. Their states are
bounded (|sigma y| <= Delta tan(max_crab), |beta_hat| <= max_crab), start from zero on
every segment (the crab angle depends on the segment's direction; with ``seed_crab`` and
a course over ground given, they start from the measured crab angle, course - heading,
once the vehicle is settled on the segment: within Delta / 4 of the line, its heading
within 0.3 freeze_heading_error_rad of the desired one), and are frozen while
the vehicle turns (conditional integration: its heading, when given, more than
``freeze_heading_error_rad`` from the desired heading of the last update) or is farther
than Delta off the line: a turn's overshoot is no crab angle, and would wind them up.

Waypoint switching: from segment k to k+1 when p_{k+1} is reached, by ``switching``
'circle' (the vehicle within ``acceptance_radius`` of p_{k+1}) or 'perpendicular'
(within the circle, or past the line through p_{k+1} perpendicular to the segment:
s >= segment length). At most one waypoint per update, and only the next one: a waypoint
is never skipped, even when the vehicle is already within the circle of a later one.
Reaching the last waypoint completes the route; the heading then holds the last
segment's path angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LAWS = ('los', 'ilos', 'alos')
SWITCHING = ('circle', 'perpendicular')


@dataclass(frozen=True)
class LosParams:
    """The guidance law and its parameters (SI; see the module docstring)."""

    law: str = 'alos'
    lookahead_m: float = 20.0                 # Delta
    ilos_gain: float = 0.6                    # sigma, m/s (y is in s: dy/dt is 1)
    alos_gain: float = 0.0015                 # gamma, rad/(m s)
    max_crab_rad: float = math.radians(30.0)  # bound of the integral / adaptive state
    switching: str = 'perpendicular'
    acceptance_radius_m: float = 5.0
    freeze_heading_error_rad: float = math.radians(10.0)
    seed_crab: bool = True

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f'law must be one of {", ".join(LAWS)}, got {self.law!r}')
        if self.switching not in SWITCHING:
            raise ValueError(f'switching must be one of {", ".join(SWITCHING)}, '
                             f'got {self.switching!r}')
        for name in ('lookahead_m', 'acceptance_radius_m', 'max_crab_rad',
                     'freeze_heading_error_rad'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {v!r}')
        for name in ('ilos_gain', 'alos_gain'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {v!r}')


@dataclass(frozen=True)
class LosOutput:
    """One guidance update: desired true heading (rad, [0, 2 pi)), the errors (m) on the
    active segment, its index (0: p0 -> p1), whether it switched in this update, and
    whether the route is complete; ``integral`` is sigma y (ilos, m) or beta_hat (alos,
    rad), 0 for los."""

    heading: float
    cross_track: float
    along_track: float
    segment: int
    segment_length: float
    switched: bool
    complete: bool
    integral: float


def wrap_2pi(angle: float) -> float:
    a = angle % math.tau
    return 0.0 if a >= math.tau else a


def segment_errors(start, end, north: float, east: float) -> tuple:
    """(along-track s, cross-track e, path angle alpha, length) of a position on the
    segment start -> end (m, m, rad, m); e positive to starboard of the segment."""
    dn, de = end[0] - start[0], end[1] - start[1]
    alpha = math.atan2(de, dn)
    ca, sa = math.cos(alpha), math.sin(alpha)
    pn, pe = north - start[0], east - start[1]
    return pn * ca + pe * sa, -pn * sa + pe * ca, alpha, math.hypot(dn, de)


class LosGuidance:
    """LOS / ILOS / ALOS along ``points`` (p0 first, at least two, consecutive points
    apart), one ``update(t, north, east)`` per navigation sample; t in s, never
    decreasing (the integrators step by the time since the last update)."""

    def __init__(self, points, params: LosParams = LosParams()):
        pts = [(float(n), float(e)) for n, e in points]
        if len(pts) < 2:
            raise ValueError('a route needs at least two points (the start and a waypoint)')
        for i in range(1, len(pts)):
            if math.dist(pts[i - 1], pts[i]) <= 0.0:
                raise ValueError(f'route points {i - 1} and {i} coincide')
        self.points = tuple(pts)
        self.params = params
        self.segment = 0
        self.complete = False
        self._state = 0.0               # sigma y (ilos) or beta_hat (alos)
        self._t = None
        self._heading_d = None          # the desired heading of the last update
        self._seeded = False            # the state seeded on this segment

    @property
    def waypoint_index(self) -> int:
        """Index (into points) of the waypoint being steered to."""
        return min(self.segment + 1, len(self.points) - 1)

    def _reached(self, s: float, length: float, north: float, east: float) -> bool:
        target = self.points[self.segment + 1]
        if math.dist(target, (north, east)) <= self.params.acceptance_radius_m:
            return True
        return self.params.switching == 'perpendicular' and s >= length

    def update(self, t: float, north: float, east: float, heading: float | None = None,
               course: float | None = None) -> LosOutput:
        p = self.params
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        switched = False
        k = self.segment
        s, e, alpha, length = segment_errors(self.points[k], self.points[k + 1], north, east)
        if not self.complete and self._reached(s, length, north, east):
            switched = True
            if k + 2 < len(self.points):
                self.segment = k = k + 1
                self._state = 0.0
                self._seeded = False
                s, e, alpha, length = segment_errors(self.points[k], self.points[k + 1],
                                                     north, east)
            else:
                self.complete = True
        delta = p.lookahead_m
        heading_error = (0.0 if heading is None or self._heading_d is None
                         else abs(math.remainder(heading - self._heading_d, math.tau)))
        if abs(e) > 0.5 * delta or heading_error > p.freeze_heading_error_rad:
            dt = 0.0                    # turning, or far off the line: no wind-up
        elif not self._seeded and abs(e) < 0.25 * delta \
                and heading_error < 0.3 * p.freeze_heading_error_rad:
            self._seeded = True
            if p.seed_crab and heading is not None and course is not None:
                crab = max(-p.max_crab_rad, min(p.max_crab_rad,
                                                math.remainder(course - heading, math.tau)))
                self._state = crab if p.law == 'alos' else delta * math.tan(crab)
        if self.complete or p.law == 'los':
            heading_d = alpha - math.atan(e / delta)
        elif p.law == 'ilos':
            offset_max = delta * math.tan(p.max_crab_rad)
            rate = delta * e / (delta * delta + (e + self._state) ** 2)
            self._state = max(-offset_max, min(offset_max,
                                               self._state + p.ilos_gain * rate * dt))
            heading_d = alpha - math.atan((e + self._state) / delta)
        else:
            rate = p.alos_gain * delta * e / math.hypot(delta, e)
            self._state = max(-p.max_crab_rad, min(p.max_crab_rad, self._state + rate * dt))
            heading_d = alpha - self._state - math.atan(e / delta)
        self._heading_d = heading_d = wrap_2pi(heading_d)
        return LosOutput(heading=heading_d, cross_track=e, along_track=s,
                         segment=k, segment_length=length, switched=switched,
                         complete=self.complete,
                         integral=0.0 if p.law == 'los' else self._state)
