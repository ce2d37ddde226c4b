#!/usr/bin/env python3
"""How the loops fly, over seeds: fin activity, 180 deg turns, depth steps, surfacing.

    ./auv exec python3 benchmarks/bench_loop_quality.py [--seeds 4] [--json F]

The offline graph (utm_auv_bringup/offline_graph.py: the nodes' runtimes, the default
sensor errors) flies the missions of tests/test_fin_activity.py, test_turns.py,
test_depth_steps.py and test_sea_surface.py once per seed, and prints each figure as
the median and the range over the seeds:
  steady state at 10 m, 1.5 m/s (t = 60-180 s): reversals a minute and RMS rate of each
  fin command, with the loops' filters and deadband and without them;
  a 180 deg turn: rudder reversals between its limits, the largest wrong-way heading;
  depth steps of 1, 2, 5, 20 and 40 m at 1.5 m/s: overshoot in % of the step;
  an abort at 10 m (t = 30 s) with 1 % reserve buoyancy, propeller stopped: when it
  surfaced and the depth band it floats in from 60 s later.
Deterministic per seed. Writes benchmarks/results/loop_quality.json.
"""
import argparse
import json
import math
import statistics
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'benchmarks'))
sys.path.insert(0, str(ROOT / 'tests'))
import _machine  # noqa: E402

FIN_LIMIT = math.radians(20.0)


def spread(values) -> dict:
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values),
            'values': list(values)}


def text(name: str, s: dict, unit: str, fmt: str = '.3g') -> str:
    return (f'{name:48s} {s["median"]:{fmt}} {unit} (median; '
            f'{s["min"]:{fmt}}-{s["max"]:{fmt}})')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, default=4)
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/loop_quality.json')
    args = ap.parse_args()
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import parse_mission_text
    from utm_auv_control.step_metrics import fin_activity
    from utm_auv_control.supervisor import AbortPlan, Envelope
    from utm_auv_sim.vehicle_model import load_vehicle
    import test_depth_steps
    import test_fin_activity
    import test_sea_surface
    import test_turns

    seeds = range(args.seeds)
    rows = {}

    def record(key, values, unit, fmt='.3g'):
        rows[key] = dict(spread(values), unit=unit)
        print(text(key, rows[key], unit, fmt), flush=True)

    for label, params in (('filtered', None), ('unfiltered', test_fin_activity.UNFILTERED)):
        acts = [[fin_activity(t, c, limit=FIN_LIMIT) for c in (rud, stern)]
                for t, rud, stern in (test_fin_activity.steady_commands(s, params)
                                      for s in seeds)]
        for i, fin in enumerate(('rudder', 'stern plane')):
            record(f'steady {fin} reversals ({label})',
                   [a[i].reversals_per_minute for a in acts], '/min', '.0f')
            record(f'steady {fin} RMS rate ({label})',
                   [math.degrees(a[i].rms_rate) for a in acts], 'deg/s')

    turns = [OfflineGraph(parse_mission_text(test_turns.ABOUT_TURN, 'about_turn.yaml'),
                          seed=s).run() for s in seeds]
    reversals, wrong = [], []
    for tr in turns:
        sel = tr.t >= 20.0
        heading = tr.heading[sel]
        direction = math.copysign(1.0, heading[-1])
        reversals.append(test_turns.limit_reversals(tr.commands[sel, 1]))
        wrong.append(math.degrees(max(0.0, max(-direction * heading))))
    record('180 deg turn: rudder reversals between limits', reversals, '', '.0f')
    record('180 deg turn: largest wrong-way heading', wrong, 'deg')

    for step in (1, 2, 5, 20, 40):
        over = []
        for s in seeds:
            tr = OfflineGraph(parse_mission_text(test_depth_steps.step_mission(step),
                                                 'step.yaml'), seed=s).run()
            over.append(100.0 * (tr.depth[tr.t >= 60.0].max() - 10.0 - step) / step)
        record(f'depth step {step} m: overshoot', over, '% of the step')

    params = load_vehicle()
    surfaced, low, high = [], [], []
    for s in seeds:
        g = OfflineGraph(parse_mission_text(test_sea_surface.RUN, 'run.yaml'), seed=s,
                         envelope=Envelope(max_mission_time=30.0),
                         abort_plan=AbortPlan(surface_speed=0.0),
                         vehicle=params.replace(B=1.01 * params.W))
        tr = g.run(300.0)
        late = tr.t > g.mission.surfaced_t + 60.0
        surfaced.append(g.mission.surfaced_t)
        low.append(float(tr.depth[late].min()))
        high.append(float(tr.depth[late].max()))
    record('abort, 1 % buoyant, stopped: surfaced at', surfaced, 's')
    record('... then floats at depth from', low, 'm')
    record('... to', high, 'm')

    result = {'benchmark': 'loop_quality', 'measured_utc': _machine.measured_utc(),
              'seeds': args.seeds, 'figures': rows}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')


if __name__ == '__main__':
    main()
