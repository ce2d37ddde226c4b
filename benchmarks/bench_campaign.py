#!/usr/bin/env python3
"""Campaign throughput: runs of the paper mission per minute on a Dask LocalCluster.

    ./auv exec python3 benchmarks/bench_campaign.py [--runs 24] [--repeats 1] [--quick] [--json F]

The campaign is utm_auv_campaign/campaigns/coefficients_20pct.yaml (the design study's
350 s mission, the hydrodynamic coefficients +-20 % by group), its first --runs runs.
For 1 worker and for one worker per core (2 here) a LocalCluster is started and warmed
up (one run per worker, not counted), then the runs are sent to it
(utm_auv_campaign.engine.run_campaign through the cluster's scheduler address) and timed
from the first submission to the last row written: runs per minute per worker count
(the median over --repeats), the speed-up of all the cores over 1 worker, and the
real-time factor of one run (the nominal run flown in this process: simulated s per
wall s, median of 3). Also the machine's busy CPU while each phase ran, in % of all
its cores, and how much of it was this benchmark's (others share the machine).
Targets (issue 16): >= 300 runs/min for the whole local cluster, a speed-up >= 1.8.
Writes benchmarks/results/campaign.json (key runs_per_minute: the whole local cluster).
--quick: 8 runs per phase.
"""
import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'benchmarks'))
import _machine  # noqa: E402

CAMPAIGN = ROOT / 'ros2_ws/src/utm_auv_campaign/utm_auv_campaign/campaigns/coefficients_20pct.yaml'
TARGET_RPM = 300.0
TARGET_SPEEDUP = 1.8


def busy_pct(before, after, wall: float) -> float:
    """Busy CPU of the whole machine between two machine_ticks() readings, % of all cores."""
    cores = os.cpu_count() or 1
    return 100.0 * (after[0] - before[0]) / _machine.CLK_TCK / wall / cores


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=24, help='runs per phase')
    ap.add_argument('--repeats', type=int, default=1)
    ap.add_argument('--quick', action='store_true', help='8 runs per phase')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/campaign.json')
    args = ap.parse_args()
    runs = 8 if args.quick else args.runs
    from distributed import Client
    from utm_auv_campaign.campaign_file import load_campaign, parse_campaign
    from utm_auv_campaign.campaign_run import fly
    from utm_auv_campaign.engine import local_cluster, run_campaign
    from utm_auv_campaign.results import Output

    base = load_campaign(CAMPAIGN)
    doc = dict(base.document, runs=runs)
    campaign = parse_campaign(doc, str(CAMPAIGN))
    duration = campaign.duration or sum(leg.end.duration for leg in campaign.mission.legs)

    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        row = fly(campaign, None)
        walls.append(time.perf_counter() - t0)
        assert row['status'] == 'ok', row['error']
    rtf = duration / statistics.median(walls)
    print(f'one run (nominal, this process): {statistics.median(walls):.2f} s wall for '
          f'{duration:g} s simulated: real-time factor {rtf:.0f}', flush=True)

    cores = os.cpu_count() or 1
    counts = sorted({1, cores})
    phases = {}
    with tempfile.TemporaryDirectory(prefix='bench_campaign_') as tmp:
        for n in counts:
            rates, loads = [], []
            with local_cluster(n) as cluster, Client(cluster) as client:
                client.wait_for_workers(n, timeout=120)
                address = cluster.scheduler_address
                warm = parse_campaign(dict(doc, runs=n, seed=doc.get('seed', 0) + 1), 'warm')
                run_campaign(warm, Output(Path(tmp) / f'warm{n}', warm), mode='scheduler',
                             scheduler=address)
                for k in range(args.repeats):
                    out = Output(Path(tmp) / f'w{n}-{k}', campaign)
                    m0, t0 = _machine.machine_ticks(), time.monotonic()
                    report = run_campaign(campaign, out, mode='scheduler', scheduler=address)
                    wall = time.monotonic() - t0
                    m1 = _machine.machine_ticks()
                    assert report.flown == runs and report.workers == n, report
                    rates.append(60.0 * runs / report.wall_s)
                    loads.append(busy_pct(m0, m1, wall))
            phases[n] = {'runs_per_minute': statistics.median(rates), 'samples': rates,
                         'machine_busy_pct': statistics.median(loads)}
            print(f'{n} worker(s): {statistics.median(rates):.1f} runs/min '
                  f'({runs} runs; machine busy {statistics.median(loads):.0f} % of '
                  f'{cores} cores)', flush=True)
    rpm = phases[cores]['runs_per_minute']
    speedup = rpm / phases[1]['runs_per_minute']
    print(f'speed-up {cores} workers / 1: {speedup:.2f} (target >= {TARGET_SPEEDUP}); '
          f'{rpm:.1f} runs/min for the local cluster (target >= {TARGET_RPM:g})')

    metrics = [{'metric': f'runs per minute, {n} worker(s)', 'unit': 'runs/min',
                'median': p['runs_per_minute'], 'min': min(p['samples']),
                'max': max(p['samples']), 'machine_busy_pct': p['machine_busy_pct'],
                **({'target': TARGET_RPM, 'target_op': '>='} if n == cores else {})}
               for n, p in phases.items()]
    metrics.append({'metric': f'speed-up, {cores} workers over 1', 'unit': '',
                    'median': speedup, 'target': TARGET_SPEEDUP, 'target_op': '>='})
    metrics.append({'metric': 'real-time factor of one run', 'unit': 'sim s / wall s',
                    'median': rtf, 'min': duration / max(walls),
                    'max': duration / min(walls)})
    result = {'benchmark': 'campaign', 'measured_utc': _machine.measured_utc(),
              'campaign': str(CAMPAIGN.relative_to(ROOT)), 'runs_per_phase': runs,
              'repeats': args.repeats, 'cores': cores, 'mission_s': duration,
              'runs_per_minute': rpm, 'speedup': speedup, 'real_time_factor': rtf,
              'metrics': metrics}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')


if __name__ == '__main__':
    main()
