#!/usr/bin/env python3
"""Track report of a bag with waypoint legs: per leg and segment, the cross-track error
of the true track (ground_truth/odometry) and of the dead-reckoned one (guidance/state)
against the route (utm_auv_guidance/track_metrics.py).

    python3 scripts/guidance_report.py output/survey-.../bag

One row per segment flown: leg, segment (0: from where the leg began to its first
waypoint; in a survey from scripts/survey.py segment 1 of leg line_k is line k), RMS,
max and steady (mean over the segment's second half) cross-track error of the true
track, and the dead-reckoning error at the segment's end. Exit code 1 when the bag has
no guidance state of an active waypoint leg.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import _auv_env

_auv_env.ensure()

import numpy as np  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

from mission_report import typestore  # noqa: E402
from utm_auv_guidance.track_metrics import segment_metrics  # noqa: E402


def _ns(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def read(bag: Path, prefix: str = '/auv') -> dict:
    """guidance states, true positions by stamp, leg names by index."""
    p = prefix.rstrip('/') + '/'
    states, truth, names = [], {}, {}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections
                 if c.topic in (p + 'guidance/state', p + 'ground_truth/odometry',
                                p + 'mission/status')]
        for conn, _, data in reader.messages(connections=conns):
            m = reader.deserialize(data, conn.msgtype)
            if conn.topic.endswith('guidance/state'):
                states.append(m)
            elif conn.topic.endswith('odometry'):    # map ENU: x east, y north
                truth[_ns(m)] = (m.pose.pose.position.y, m.pose.pose.position.x)
            else:
                names[m.leg_index] = m.leg_name
    return {'states': states, 'truth': truth, 'names': names}


def route_of(segments) -> list:
    """The route's points (north, east) from (segment index, its start, its end) as a
    leg's states report them. A segment switched at its first update (the vehicle already
    at its waypoint, e.g. a survey's first line starting where the vehicle is) is in no
    state: its end stands in for its start (it has no samples, so no row)."""
    points = {}
    for k, start, end in segments:
        points[k], points[k + 1] = start, end
    route = [points.get(k) for k in range(max(points) + 1)]
    for k in range(len(route) - 2, -1, -1):
        if route[k] is None:
            route[k] = route[k + 1]
    return route


def line_rows(data: dict) -> list:
    """(leg index, leg name, SegmentMetrics of the true track, dead-reckoning error at the
    segment's end m) per segment of every waypoint leg flown."""
    by_leg = {}
    for s in data['states']:
        if s.active and _ns(s) in data['truth']:
            by_leg.setdefault(s.leg_index, []).append(s)
    rows = []
    for leg, states in sorted(by_leg.items()):
        route = route_of((s.segment_index, (s.previous_waypoint_north, s.previous_waypoint_east),
                          (s.waypoint_north, s.waypoint_east)) for s in states)
        t = np.array([_ns(s) * 1e-9 for s in states])
        true = np.array([data['truth'][_ns(s)] for s in states])
        segments = [s.segment_index for s in states]
        for m in segment_metrics(t, route, segments, true[:, 0], true[:, 1]):
            last = max(i for i, k in enumerate(segments) if k == m.segment)
            drift = math.dist((states[last].position_north, states[last].position_east),
                              tuple(true[last]))
            rows.append((leg, data['names'].get(leg, ''), m, drift))
    return rows


def table(rows) -> str:
    lines = ['| leg | segment | RMS (m) | max (m) | steady (m) | dead reckoning (m) |',
             '|---|---|---|---|---|---|']
    for leg, name, m, drift in rows:
        lines.append(f'| {leg + 1} {name} | {m.segment} | {m.rms_m:.2f} | {m.max_m:.1f} | '
                     f'{m.steady_m:+.2f} | {drift:.2f} |')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path)
    args = ap.parse_args(argv)
    rows = line_rows(read(args.bag))
    if not rows:
        print(f'guidance_report: {args.bag}: no waypoint leg was flown', file=sys.stderr)
        return 1
    print(table(rows), end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
