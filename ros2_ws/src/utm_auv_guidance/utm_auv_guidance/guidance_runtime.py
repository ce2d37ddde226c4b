"""The guidance node's behaviour without ROS: dead reckoning from the sensors, LOS
guidance along the route of the mission's active waypoint leg, and the setpoints the
heading (and depth) loop gets (plain Python, no rclpy, no message types).

Between the mission and the loops: the mission publishes its setpoints and status; the
guidance passes the mission's heading and depth setpoints on unchanged, except while
the mission is running a waypoint leg, where the heading setpoint is the LOS heading
(``los_guidance.LosGuidance``) and, in an altitude leg, the depth setpoint is the depth
that puts the vehicle at the leg's altitude above the sea floor (measured depth +
measured DVL altitude - the leg's altitude; without bottom lock the last one is held).

Inputs (times integer ns; values as the messages carry them):

  sample(name, stamp_ns, value)
      compass        float, magnetic heading rad (clockwise from north)
      dvl            (vx, vy, vz, altitude) FLU m/s and m, or None without bottom lock
      pressure       float, absolute pressure Pa
      inclinometer   (pitch, roll) rad
      fix            (north, east) m, an external position fix (USBL, GPS at the surface)
  update(stamp_ns, leg_index, running, heading, depth)
      the mission's setpoints of ``stamp_ns`` and its status (0-based leg, running)
  mission_input(kind, stamp_ns, value)
      the same from the mission's messages one at a time (kind 'heading', 'depth': the
      setpoint value; 'status': (leg_index, running)): ``update`` runs once the three
      of one stamp are in, whatever their arrival order (older incomplete stamps are
      dropped); returns its GuidanceOut, else None

``update`` returns a ``GuidanceOut``: the heading (compass heading, rad) and depth
setpoints for the loops, and the guidance state (``utm_auv_msgs/GuidanceState``). The
DVL samples are integrated at the update that follows them (with the compass and
inclinometer taken before it), so that one update sees every sample of its instant.
Navigation uses only the sensors: the dead-reckoned position, never the ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping

from utm_auv_common.parameters import Param, check

from .dead_reckoning import DeadReckoning
from .los_guidance import LAWS, SWITCHING, LosGuidance, LosParams
from .waypoints import Route

_L = LosParams()
_SPECS = (
    Param('law', _L.law, "guidance law: 'los' (plain line of sight), 'ilos' (integral) or "
          "'alos' (adaptive: estimates the crab angle)", choices=LAWS),
    Param('lookahead_m', _L.lookahead_m, 'look-ahead distance Delta along the segment',
          unit='m', minimum=1.0, maximum=500.0),
    Param('ilos_gain', _L.ilos_gain, 'ILOS integral gain sigma: the offset sigma y grows '
          'at sigma times Delta e / (Delta^2 + (e + sigma y)^2)', unit='m/s',
          minimum=0.0, maximum=10.0),
    Param('alos_gain', _L.alos_gain,
          'ALOS adaptation gain gamma of the crab-angle estimate', unit='rad/(m s)',
          minimum=0.0, maximum=1.0),
    Param('max_crab_rad', _L.max_crab_rad,
          'bound of the ILOS offset angle and the ALOS crab-angle estimate', unit='rad',
          minimum=0.01, maximum=1.2),
    Param('switching', _L.switching,
          "next waypoint when 'circle': within the leg's acceptance radius, or "
          "'perpendicular': within it or past the line through the waypoint "
          'perpendicular to the segment', choices=SWITCHING),
    Param('magnetic_declination_rad', 0.0,
          'true heading = compass heading + this (east positive)', unit='rad',
          minimum=-math.pi, maximum=math.pi),
    Param('dvl_hold_s', 2.0,
          'dead reckoning goes on with the last DVL velocity this long without a '
          'measurement, then stops', unit='s', minimum=0.0, maximum=60.0),
    Param('water_density_kg_m3', 1025.0, 'for depth from pressure', unit='kg/m^3',
          minimum=990.0, maximum=1050.0),
    Param('atmospheric_pressure_pa', 101325.0, 'for depth from pressure', unit='Pa',
          minimum=80000.0, maximum=110000.0),
    Param('gravity_m_s2', 9.81, 'for depth from pressure', unit='m/s^2', minimum=9.7,
          maximum=9.9),
)
PARAMETERS: dict[str, Param] = {s.name: s for s in _SPECS}


@dataclass(frozen=True)
class GuidanceConfig:
    """What a GuidanceRuntime is built from (see PARAMETERS for meaning and units)."""

    law: str = _L.law
    lookahead_m: float = _L.lookahead_m
    ilos_gain: float = _L.ilos_gain
    alos_gain: float = _L.alos_gain
    max_crab_rad: float = _L.max_crab_rad
    switching: str = _L.switching
    magnetic_declination_rad: float = 0.0
    dvl_hold_s: float = 2.0
    water_density_kg_m3: float = 1025.0
    atmospheric_pressure_pa: float = 101325.0
    gravity_m_s2: float = 9.81

    @classmethod
    def from_parameters(cls, values: Mapping) -> 'GuidanceConfig':
        """From parameter values (PARAMETERS names; missing ones take their defaults);
        ValueError naming the first refused value."""
        for name, value in values.items():
            if name in PARAMETERS:
                reason = check(PARAMETERS[name], value)
                if reason:
                    raise ValueError(reason)
        return cls(**{f.name: values[f.name] for f in fields(cls) if f.name in values})

    def los_params(self, acceptance_radius_m: float) -> LosParams:
        return LosParams(law=self.law, lookahead_m=float(self.lookahead_m),
                         ilos_gain=float(self.ilos_gain),
                         alos_gain=float(self.alos_gain),
                         max_crab_rad=float(self.max_crab_rad), switching=self.switching,
                         acceptance_radius_m=acceptance_radius_m)


@dataclass(frozen=True)
class GuidanceOut:
    """The setpoints for the loops and the guidance state at ``stamp_ns`` (SI: m, rad).
    ``active``: a waypoint leg is being flown (else the mission's setpoints pass through
    and the errors are NaN); ``segment`` 0-based (0: from the leg's start to waypoint 1);
    ``previous``/``target``: the active segment's end points (north, east) m."""

    stamp_ns: int
    heading: float
    depth: float
    active: bool
    leg_index: int
    segment: int
    segment_count: int
    cross_track: float
    along_track: float
    segment_length: float
    integral: float
    complete: bool
    previous: tuple
    target: tuple
    north: float
    east: float
    position_depth: float
    distance_m: float
    unaided_s: float
    fixes: int


_NAN2 = (math.nan, math.nan)
MISSION_KINDS = ('heading', 'depth', 'status')
MAX_PENDING = 20                        # mission stamps waiting for their other messages


class GuidanceRuntime:
    def __init__(self, routes: Mapping[int, Route], config: GuidanceConfig = GuidanceConfig()):
        self.routes = dict(routes)
        self.config = config
        self.rho_g = float(config.water_density_kg_m3) * float(config.gravity_m_s2)
        self.p_atm = float(config.atmospheric_pressure_pa)
        self.declination = float(config.magnetic_declination_rad)
        self.dr = DeadReckoning(declination_rad=self.declination,
                                max_hold_s=float(config.dvl_hold_s))
        self.altitude = None            # m, the latest DVL altitude (bottom lock)
        self.pending_dvl = []           # (t s, velocity or None) not integrated yet
        self.leg_index = None           # the waypoint leg being flown
        self.los = None
        self.completed = {}             # leg index -> its last waypoint, once complete
        self.altitude_depth = None      # the depth setpoint of an altitude leg, m
        self.mission_inputs = {}        # stamp -> {kind: value} not complete yet

    def mission_input(self, kind: str, stamp_ns: int, value) -> GuidanceOut | None:
        if kind not in MISSION_KINDS:
            raise ValueError(f'unknown mission input {kind!r}')
        pending = self.mission_inputs.setdefault(int(stamp_ns), {})
        pending[kind] = value
        if len(pending) < len(MISSION_KINDS):
            if len(self.mission_inputs) > MAX_PENDING:
                del self.mission_inputs[min(self.mission_inputs)]
            return None
        for stamp in [t for t in self.mission_inputs if t <= stamp_ns]:
            del self.mission_inputs[stamp]
        leg_index, running = pending['status']
        return self.update(int(stamp_ns), leg_index, running, pending['heading'],
                           pending['depth'])

    def sample(self, name: str, stamp_ns: int, value) -> None:
        t = stamp_ns * 1e-9
        if name == 'compass':
            self.dr.compass(value)
        elif name == 'inclinometer':
            self.dr.inclinometer(value)
        elif name == 'pressure':
            if value is not None and math.isfinite(value):
                self.dr.pressure_depth((value - self.p_atm) / self.rho_g)
        elif name == 'dvl':
            velocity = None if value is None else tuple(value[:3])
            self.altitude = value[3] if value is not None and math.isfinite(value[3]) else None
            self.pending_dvl.append((t, velocity))
        elif name == 'fix':
            self._integrate()
            self.dr.fix(t, *value)
        else:
            raise ValueError(f'unknown guidance input {name!r}')

    def _integrate(self) -> None:
        for t, velocity in sorted(self.pending_dvl, key=lambda x: x[0]):
            self.dr.dvl(t, velocity)
        self.pending_dvl.clear()

    def _start_route(self, leg_index: int) -> None:
        route = self.routes[leg_index]
        start = self.completed.get(leg_index - 1, (self.dr.north, self.dr.east))
        points = [start, *route.waypoints]
        while len(points) > 1 and math.dist(points[0], points[1]) < 1.0:
            del points[1]               # already at the first waypoint
        self.leg_index = leg_index
        self.altitude_depth = None
        self.los = (LosGuidance(points, self.config.los_params(route.acceptance_radius))
                    if len(points) > 1 else None)
        if self.los is None:
            self.completed[leg_index] = points[0]

    def update(self, stamp_ns: int, leg_index: int, running: bool, heading: float,
               depth: float) -> GuidanceOut:
        self._integrate()
        t = stamp_ns * 1e-9
        dr = self.dr.state
        active = running and leg_index in self.routes
        if active and self.leg_index != leg_index:
            self._start_route(leg_index)
        if not active:
            self.leg_index = None
            return self._out(stamp_ns, heading, depth, False, leg_index, dr, None)
        route = self.routes[leg_index]
        los_out = None
        if self.los is not None:
            los_out = self.los.update(t, dr.north, dr.east, self.dr.heading,
                                      self.dr.course)
            heading = (los_out.heading - self.declination) % math.tau
            if los_out.complete:
                self.completed.setdefault(leg_index, self.los.points[-1])
        if route.altitude is not None:
            if self.altitude is not None and math.isfinite(dr.depth):
                self.altitude_depth = max(0.0, dr.depth + self.altitude - route.altitude)
            depth = depth if self.altitude_depth is None else self.altitude_depth
        return self._out(stamp_ns, heading, depth, True, leg_index, dr, los_out)

    def _out(self, stamp_ns, heading, depth, active, leg_index, dr, los_out) -> GuidanceOut:
        los = self.los if active else None
        segment = los_out.segment if los_out is not None else 0
        return GuidanceOut(
            stamp_ns=stamp_ns, heading=heading, depth=depth, active=active,
            leg_index=leg_index, segment=segment,
            segment_count=len(los.points) - 1 if los is not None else 0,
            cross_track=los_out.cross_track if los_out is not None else math.nan,
            along_track=los_out.along_track if los_out is not None else math.nan,
            segment_length=los_out.segment_length if los_out is not None else math.nan,
            integral=los_out.integral if los_out is not None else 0.0,
            complete=active and leg_index in self.completed,
            previous=los.points[segment] if los is not None else _NAN2,
            target=los.points[segment + 1] if los is not None else _NAN2,
            north=dr.north, east=dr.east, position_depth=dr.depth,
            distance_m=dr.distance_m, unaided_s=dr.unaided_s, fixes=dr.fixes)
