"""Waypoint legs of a mission file: the route, its acceptance radius and timeout, depth
or altitude (plain Python, no rclpy).

A waypoint leg (``utm_auv_control/mission.py`` parses the rest of the leg and calls
``parse_route`` for these fields)::

    origin: {lat: {deg: 1.4655}, lon: {deg: 103.6386}}   # top level; needed for lat/lon
    legs:
      - name: square
        speed: {m_s: 1.5}
        depth: {m: 10}                  # or altitude: {m: 8} (above the sea floor, DVL)
        waypoints:                      # at least one; flown in order
          - {north: {m: 200}, east: {m: 0}}          # local, from the origin
          - {lat: {deg: 1.4673}, lon: {deg: 103.6386}}   # with the file's origin
        acceptance_radius: {m: 5}       # 0.5 ... 500
        timeout_s: 900                  # the mission fails if the route is not done

Positions are local north/east in metres (NED plane) from the origin, the point the
vehicle's navigation starts from (0, 0). Latitude/longitude are converted on a local
flat earth around the origin (equirectangular, WGS-84 radii of curvature at the origin's
latitude): within 0.1 m per km for the few-kilometre areas of a survey. The route
starts where the vehicle is when the leg begins (or at the last waypoint of the leg
before, when that one was a waypoint leg too), so the first segment leads to waypoint 1.

Errors name the file, the leg and the field, e.g.
``survey.yaml: leg 2 ('lines'): waypoints[3].north: a bare number (40) has no unit;
write it as {m: <number>}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from utm_auv_common import bounded_yaml, quantities
from utm_auv_common.quantities import ANGLE, LENGTH
from utm_auv_common.validation import Where, in_range, show

MAX_WAYPOINTS = 10_000
MAX_DISTANCE_M = 100_000.0          # farthest waypoint from the origin accepted
MAX_ALTITUDE_M = 500.0
MIN_ACCEPTANCE_M, MAX_ACCEPTANCE_M = 0.5, 500.0
MAX_TIMEOUT_S = 1.0e6
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3

ROUTE_KEYS = ('waypoints', 'acceptance_radius', 'timeout_s', 'altitude')
"""The keys of a leg that this module parses (a leg with 'waypoints' is a waypoint leg)."""


class WaypointError(ValueError):
    """A waypoint leg that cannot be flown (message: file, leg, field)."""


@dataclass(frozen=True)
class Origin:
    """Latitude and longitude (rad) of the local north/east origin."""

    lat: float
    lon: float

    def to_local(self, lat: float, lon: float) -> tuple:
        """(north, east) m of a latitude/longitude (rad) on the local flat earth."""
        s = math.sin(self.lat)
        w = math.sqrt(1.0 - WGS84_E2 * s * s)
        meridional = WGS84_A_M * (1.0 - WGS84_E2) / w ** 3
        normal = WGS84_A_M / w
        dlon = math.remainder(lon - self.lon, math.tau)
        return (lat - self.lat) * meridional, dlon * normal * math.cos(self.lat)


@dataclass(frozen=True)
class Route:
    """A waypoint leg's route: waypoints (north, east) m, acceptance radius m, timeout s,
    altitude m above the sea floor (None: the leg holds a depth)."""

    waypoints: tuple
    acceptance_radius: float
    timeout: float
    altitude: float | None = None


def _check_keys(value: Any, where: Where, field: str, allowed: tuple) -> None:
    if not isinstance(value, dict):
        raise where.error(field, f'must be a mapping with keys {", ".join(allowed)}, '
                                 f'got {show(value)}')
    for key in value:
        if key not in allowed:
            raise where.error(field, f'unknown key {show(key)} (allowed: {", ".join(allowed)})')


def parse_origin(raw: Any, where: Where) -> Origin | None:
    """The file's ``origin: {lat: {deg: ..}, lon: {deg: ..}}`` (None when not given)."""
    if raw is None:
        return None
    _check_keys(raw, where, 'origin', ('lat', 'lon'))
    for key in ('lat', 'lon'):
        if key not in raw:
            raise where.error(f'origin.{key}', 'missing')
    return Origin(lat=quantities.scalar(raw['lat'], where, 'origin.lat', ANGLE,
                                        low=-math.radians(85.0), high=math.radians(85.0)),
                  lon=quantities.scalar(raw['lon'], where, 'origin.lon', ANGLE,
                                        low=-math.pi, high=math.pi))


def _waypoint(raw: Any, where: Where, field: str, origin: Origin | None) -> tuple:
    if isinstance(raw, dict) and ('lat' in raw or 'lon' in raw):
        _check_keys(raw, where, field, ('lat', 'lon'))
        if origin is None:
            raise where.error(field, 'a latitude/longitude waypoint needs the file\'s '
                                     'origin: {lat: {deg: ..}, lon: {deg: ..}}')
        for key in ('lat', 'lon'):
            if key not in raw:
                raise where.error(f'{field}.{key}', 'missing')
        lat = quantities.scalar(raw['lat'], where, f'{field}.lat', ANGLE,
                                low=-math.radians(85.0), high=math.radians(85.0))
        lon = quantities.scalar(raw['lon'], where, f'{field}.lon', ANGLE,
                                low=-math.pi, high=math.pi)
        point = origin.to_local(lat, lon)
    else:
        _check_keys(raw, where, field, ('north', 'east', 'lat', 'lon'))
        for key in ('north', 'east'):
            if key not in raw:
                raise where.error(f'{field}.{key}', 'missing (give north and east, or lat '
                                                    'and lon)')
        point = tuple(quantities.scalar(raw[k], where, f'{field}.{k}', LENGTH,
                                        low=-MAX_DISTANCE_M, high=MAX_DISTANCE_M)
                      for k in ('north', 'east'))
    if math.hypot(*point) > MAX_DISTANCE_M:
        raise where.error(field, f'{math.hypot(*point):.0f} m from the origin, farther '
                                 f'than {MAX_DISTANCE_M:g} m')
    return point


def parse_route(leg: dict, where: Where, origin: Origin | None) -> Route:
    """The route fields of a waypoint leg (a mapping with 'waypoints'); ``where`` names
    the file and the leg in the errors (its error type is raised)."""
    raw = leg['waypoints']
    if not isinstance(raw, list) or not raw:
        raise where.error('waypoints', f'must be a non-empty list of waypoints, got {show(raw)}')
    if len(raw) > MAX_WAYPOINTS:
        raise where.error('waypoints', f'at most {MAX_WAYPOINTS} waypoints, got {len(raw)}')
    points = []
    for i, item in enumerate(raw):
        point = _waypoint(item, where, f'waypoints[{i}]', origin)
        if points and math.dist(points[-1], point) < 1.0:
            raise where.error(f'waypoints[{i}]', f'less than 1 m from waypoints[{i - 1}] '
                                                 '(consecutive waypoints must be apart)')
        points.append(point)
    for key in ('acceptance_radius', 'timeout_s'):
        if key not in leg:
            raise where.error(key, 'missing (a waypoint leg needs acceptance_radius and '
                                   'timeout_s)')
    radius = quantities.scalar(leg['acceptance_radius'], where, 'acceptance_radius', LENGTH,
                               low=MIN_ACCEPTANCE_M, high=MAX_ACCEPTANCE_M)
    timeout = in_range(leg['timeout_s'], where, 'timeout_s', 's', 0.0, MAX_TIMEOUT_S,
                       low_open=True)
    altitude = None
    if 'altitude' in leg:
        altitude = quantities.scalar(leg['altitude'], where, 'altitude', LENGTH,
                                     low=0.0, high=MAX_ALTITUDE_M, low_open=True)
    return Route(waypoints=tuple(points), acceptance_radius=radius, timeout=timeout,
                 altitude=altitude)


class _FileWhere(Where):
    error_type = WaypointError


def routes_of_document(doc: Any, source: str) -> dict:
    """Leg index (0-based) -> Route of every waypoint leg of a parsed mission document
    (the other legs are the mission's to validate: utm_auv_control.mission)."""
    top = _FileWhere(source)
    if not isinstance(doc, dict) or not isinstance(doc.get('legs'), list):
        raise top.error('legs', 'the mission has no list of legs')
    origin = parse_origin(doc.get('origin'), top)
    routes = {}
    for index, leg in enumerate(doc['legs']):
        if isinstance(leg, dict) and 'waypoints' in leg:
            name = leg.get('name')
            label = f'leg {index + 1} ({name!r})' if isinstance(name, str) else f'leg {index + 1}'
            routes[index] = parse_route(leg, _FileWhere(source, label), origin)
    return routes


def load_routes(path) -> dict:
    """The waypoint legs of a mission file (``routes_of_document``)."""
    try:
        doc = bounded_yaml.load_file(path, str(path), 'mission file')
    except bounded_yaml.DocumentError as exc:
        raise WaypointError(str(exc)) from exc
    return routes_of_document(doc, str(path))
