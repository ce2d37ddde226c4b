#!/usr/bin/env python3
"""Fly issue 17's square offline with each guidance law and report the track metrics.

    python3 scripts/guidance_square.py                        # print the table
    python3 scripts/guidance_square.py --figures docs/figures # + the two figures
    python3 scripts/guidance_square.py --check | --write      # the README's guidance-table

The square: four 200 m legs (north, east, south, west from the start) at 1.5 m/s and
10 m depth, acceptance radius 15 m, a 0.3 m/s current towards east (across the first
and third legs), the plant's default sensor errors, seed 0 (deterministic). The offline
graph (utm_auv_bringup/offline_graph.py) wires the plant, the loops, the mission and the
guidance runtime; navigation is dead-reckoned from the sensors, and the metrics are
those of the TRUE track (ground truth) against the route, per leg
(utm_auv_guidance/track_metrics.py): RMS, max, steady state (mean over the leg's second
half), time to converge within 1 m, the overshoot after the turn onto the leg; and the
dead-reckoning drift at the end. About 10-30 s per law.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import _auv_env

_auv_env.ensure()

from readme_tables import README, readme_block, replace_block  # noqa: E402
from utm_auv_bringup.offline_graph import OfflineGraph, default_environment  # noqa: E402
from utm_auv_control.mission import parse_mission_text  # noqa: E402
from utm_auv_guidance.guidance_runtime import GuidanceConfig  # noqa: E402
from utm_auv_guidance.track_metrics import segment_metrics  # noqa: E402

SQUARE = '''
name: square
legs:
  - name: square
    speed: {m_s: 1.5}
    depth: {m: 10}
    waypoints:
      - {north: {m: 200}, east: {m: 0}}
      - {north: {m: 200}, east: {m: 200}}
      - {north: {m: 0}, east: {m: 200}}
      - {north: {m: 0}, east: {m: 0}}
    acceptance_radius: {m: 15}
    timeout_s: 900
'''
POINTS = [(0.0, 0.0), (200.0, 0.0), (200.0, 200.0), (0.0, 200.0), (0.0, 0.0)]
LAWS = ('los', 'ilos', 'alos')
DURATION_S = 620.0
TABLE = 'guidance-table'


def environment() -> dict:
    env = default_environment()                 # the default sensor errors
    env['ocean_current'] = {'enabled': True, 'speed': {'m_s': 0.3},
                            'direction': {'deg': 90}}
    return env


def fly(law: str) -> dict:
    """One flight: the trace, the guidance's segment per row (-1: none), the metrics of
    the true and of the dead-reckoned track, the final dead-reckoning drift."""
    graph = OfflineGraph(parse_mission_text(SQUARE, 'square.yaml'), environment=environment(),
                         guidance=GuidanceConfig(law=law))
    trace = graph.run(DURATION_S)
    segments = [g.segment if g is not None and g.active else -1 for g in trace.guidance]
    last = trace.guidance[-1]
    return {
        'law': law, 'trace': trace, 'segments': segments,
        'true': segment_metrics(trace.t, POINTS, segments, trace.north, trace.east),
        'drift_m': math.dist((last.north, last.east), (trace.north[-1], trace.east[-1])),
        'distance_m': last.distance_m,
        'completed': 'completed' in trace.mission_state,
    }


def table(flights) -> str:
    """The Markdown table of the flights (one row per law and leg)."""
    lines = ['| law | leg | RMS (m) | max (m) | steady (m) | converge (s) | overshoot (m) |',
             '|---|---|---|---|---|---|---|']
    for f in flights:
        for m in f['true']:
            converge = '—' if m.converge_s is None else f'{m.converge_s:.0f}'
            lines.append(f"| {f['law']} | {m.segment + 1} | {m.rms_m:.2f} | {m.max_m:.1f} | "
                         f'{m.steady_m:+.2f} | {converge} | {m.overshoot_m:.1f} |')
    drift = ', '.join(f"{f['law']} {f['drift_m']:.2f} m of {f['distance_m']:.0f} m"
                      for f in flights)
    return '\n'.join(lines) + f'\n\nDead-reckoning error at the end: {drift}.\n'


def figures(flights, out: Path) -> list:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot([p[1] for p in POINTS], [p[0] for p in POINTS], 'ks--', lw=0.8, label='route')
    for f in flights:                   # while the route is flown
        tr = f['trace']
        on = [i for i, k in enumerate(f['segments']) if k >= 0]
        line, = ax.plot(tr.east[on], tr.north[on], lw=1.3, label=f"{f['law']}: true track")
        g = [tr.guidance[i] for i in on]
        ax.plot([x.east for x in g], [x.north for x in g], ':', color=line.get_color(),
                lw=1.2, label=f"{f['law']}: dead-reckoned")
    ax.annotate('current 0.3 m/s', xy=(150, 160), xytext=(50, 160),
                arrowprops={'arrowstyle': '->'})
    ax.set_xlabel('east (m)')
    ax.set_ylabel('north (m)')
    ax.set_aspect('equal')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc='center', bbox_to_anchor=(0.5, 0.4))
    ax.set_title('Square in a cross current: plan view (NED)')
    fig.tight_layout()
    track = out / 'guidance_track.png'
    fig.savefig(track, dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 3.5))
    from utm_auv_guidance.track_metrics import errors_on_route
    for f in flights:
        tr = f['trace']
        _, e = errors_on_route(POINTS, f['segments'], tr.north, tr.east)
        ax.plot(tr.t, e, lw=1.2, label=f['law'])
    ax.set_xlabel('mission time (s)')
    ax.set_ylabel('cross-track error (m, true)')
    ax.set_ylim(-20, 20)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    cross = out / 'guidance_cross_track.png'
    fig.savefig(cross, dpi=100)
    plt.close(fig)
    return [track, cross]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--figures', type=Path,
                    help='write guidance_track.png and guidance_cross_track.png here')
    ap.add_argument('--check', action='store_true', help="exit 1 if the README's table is stale")
    ap.add_argument('--write', action='store_true', help="rewrite the README's table")
    args = ap.parse_args(argv)
    flights = [fly(law) for law in LAWS]
    text = table(flights)
    print(text, end='')
    for f in flights:
        if not f['completed']:
            print(f"{f['law']}: the mission did not complete", file=sys.stderr)
            return 1
    if args.figures:
        for path in figures(flights, args.figures):
            print(f'figure: {path}')
    block = readme_block(TABLE)
    if (args.check or args.write) and block is None:
        print(f'README.md has no {TABLE} markers', file=sys.stderr)
        return 2
    if args.check and block != text:
        print(f'README {TABLE} is stale: python3 scripts/guidance_square.py --write',
              file=sys.stderr)
        return 1
    if args.write and block != text:
        README.write_text(replace_block(README.read_text(), TABLE, text))
    return 0


if __name__ == '__main__':
    sys.exit(main())
