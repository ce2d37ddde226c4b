"""A lawnmower survey over a convex area, as waypoint legs of a mission (plain Python).

The area is a convex polygon of corners (north, east) m, in order around it. The lines
run parallel to the first edge (corner 0 -> corner 1), ``spacing`` apart, the first
half a spacing inside that edge, the last no farther than half a spacing from the
opposite side; each line is clipped to the polygon and flown in the direction opposite
to the one before. ``mission_document`` makes one waypoint leg per line (named
line_1, line_2, ...): its route runs from the end of the line before (the turn) to the
line's start and along the line, so a report per leg is a report per line.
"""

from __future__ import annotations

import math


class SurveyError(ValueError):
    """An area or spacing that gives no survey (the message says why)."""


def _cross(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


def lawnmower(corners, spacing: float) -> list:
    """The survey lines [((n0, e0), (n1, e1)), ...] in flying order."""
    pts = [(float(n), float(e)) for n, e in corners]
    if len(pts) < 3:
        raise SurveyError(f'an area needs at least 3 corners, got {len(pts)}')
    if not (math.isfinite(spacing) and spacing > 0):
        raise SurveyError(f'line spacing must be > 0 m, got {spacing!r}')
    signs = set()
    for i in range(len(pts)):
        a, b, c = pts[i], pts[(i + 1) % len(pts)], pts[(i + 2) % len(pts)]
        z = _cross((b[0] - a[0], b[1] - a[1]), (c[0] - b[0], c[1] - b[1]))
        if abs(z) > 1e-9:
            signs.add(z > 0)
    if len(signs) != 1:
        raise SurveyError('the corners must go around a convex area (no crossing edges, '
                          'no corner pointing inwards, not all on one line)')
    (n0, e0), (n1, e1) = pts[0], pts[1]
    length = math.hypot(n1 - n0, e1 - e0)
    if length <= 0:
        raise SurveyError('corners 1 and 2 coincide: the first edge gives the line direction')
    u = ((n1 - n0) / length, (e1 - e0) / length)
    w = (-u[1], u[0]) if signs.pop() else (u[1], -u[0])     # into the area
    across = [(p[0] - n0) * w[0] + (p[1] - e0) * w[1] for p in pts]
    width = max(across)
    count = max(1, math.ceil(width / spacing - 1e-9))
    lines = []
    for j in range(count):
        d = min((j + 0.5) * spacing, width)
        along = []
        for i in range(len(pts)):
            a, b = pts[i], pts[(i + 1) % len(pts)]
            da, db = across[i], across[(i + 1) % len(pts)]
            if (da - d) * (db - d) <= 0 and da != db:
                f = (d - da) / (db - da)
                p = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
                along.append((p[0] - n0) * u[0] + (p[1] - e0) * u[1])
        if len(along) < 2 or max(along) - min(along) < 1.0:
            continue
        ends = [(n0 + s * u[0] + d * w[0], e0 + s * u[1] + d * w[1])
                for s in (min(along), max(along))]
        lines.append(tuple(ends if len(lines) % 2 == 0 else ends[::-1]))
    if not lines:
        raise SurveyError('the area is too small for one line of at least 1 m')
    return lines


def mission_document(lines, *, speed: float, depth: float | None = None,
                     altitude: float | None = None, acceptance_radius: float = 10.0,
                     start=(0.0, 0.0), name: str = 'survey', description: str = '') -> dict:
    """The mission (a document with units in the keys) flying ``lines`` from ``start``;
    exactly one of depth and altitude (m). An altitude survey begins with a 30 s leg
    at depth ``depth or 5 m`` (the mission's altitude legs take over from a depth)."""
    if (depth is None) == (altitude is None):
        raise SurveyError('give exactly one of depth and altitude')

    def point(p):
        return {'north': {'m': round(p[0], 3)}, 'east': {'m': round(p[1], 3)}}

    legs = []
    if altitude is not None:
        legs.append({'name': 'descend', 'speed': {'m_s': speed}, 'heading': {'deg': 0},
                     'depth': {'m': 5}, 'end': {'duration_s': 30}})
    here = start
    for i, (a, b) in enumerate(lines):
        path = math.dist(here, a) + math.dist(a, b)
        leg = {'name': f'line_{i + 1}', 'speed': {'m_s': speed}}
        leg.update({'depth': {'m': depth}} if depth is not None else
                   {'altitude': {'m': altitude}})
        leg.update(waypoints=[point(a), point(b)],
                   acceptance_radius={'m': acceptance_radius},
                   timeout_s=round(2.0 * path / speed + 120.0))
        legs.append(leg)
        here = b
    doc = {'name': name}
    if description:
        doc['description'] = description
    doc['legs'] = legs
    return doc
