#!/usr/bin/env python3
"""Benchmark: throughput of the batch model (BatchModel: the compiled model kernel, one
vehicle per numba thread) and the linearity of its cost in simulated time.

    ./auv exec python benchmarks/bench_batch.py [--repeats 7] [--quick]
        [--sizes 1 10 100 1000] [--scaling-n 1000] [--short 60] [--long 600]

1. Throughput: for each batch size N, ``simulate`` of N vehicles with different
   initial states and commands (turning and diving, current 0.2 m/s, every term of the
   model active), h = 0.01 s, logging every 10th step; vehicle-steps per second =
   N * steps / wall time. Median over --repeats, with the min/max spread. Target at
   N = 1000: >= 5,000,000 vehicle-steps/s (issue 18).
2. Scaling: wall time of --short and --long seconds simulated (h = 0.01, N =
   --scaling-n, log every 100th step = 1 Hz into the preallocated log), run in turn
   --scaling-repeats times; the ratio of the medians should be long/short (10 by
   default) when the cost is linear in simulated time.

--quick: 5 repeats, scaling 6 s vs 60 s with 2 repeats. Prints tables and writes
benchmarks/results/batch.json (CPU time of the process is recorded next to the wall
time: on a shared machine their difference is time spent waiting for a core).
"""
import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros2_ws/src/utm_auv_sim'))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from utm_auv_sim.batch import BatchModel  # noqa: E402
from utm_auv_sim.vehicle_model import RPM_TO_RAD_S, NpsAuv2Model, load_vehicle  # noqa: E402
from _machine import measured_utc  # noqa: E402  (benchmarks/ is on sys.path: the script's folder)

H = 0.01
CURRENT = (0.2, 0.5, 0.0)
TARGET = 5_000_000.0




def fleet(n: int, seed: int = 0):
    """n different vehicles: speeds, depths, headings, shaft speeds and commands."""
    rng = np.random.default_rng(seed)
    scalar = NpsAuv2Model(load_vehicle())
    X = np.array([scalar.initial_state(u=rng.uniform(1.0, 1.8), depth=rng.uniform(5.0, 50.0),
                                       heading=rng.uniform(-math.pi, math.pi),
                                       rpm=rng.uniform(900.0, 1500.0)) for _ in range(n)])
    U = np.column_stack([np.radians(rng.uniform(-10, 10, n)), np.radians(rng.uniform(-5, 5, n)),
                         np.radians(rng.uniform(-2, 2, n)), np.radians(rng.uniform(-2, 2, n)),
                         rng.uniform(900.0, 1500.0, n) * RPM_TO_RAD_S])
    return X, U


def timed_run(model: BatchModel, X, U, steps: int, log_every: int):
    """(wall s, CPU s) of one simulate call."""
    w0, c0 = time.perf_counter(), time.process_time()
    model.simulate(X, U, H, steps, log_every=log_every, current=CURRENT)
    return time.perf_counter() - w0, time.process_time() - c0


def spread(values):
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values)}


def throughput(model, sizes, repeats):
    rows = []
    for n in sizes:
        X, U = fleet(n)
        steps = int(min(400, max(100, 200_000 // n)))
        timed_run(model, X, U, 20, 10)                       # warm-up (buffers, caches)
        runs = [timed_run(model, X, U, steps, 10) for _ in range(repeats)]
        rate = [n * steps / w for w, _ in runs]
        rate_cpu = [n * steps / c for _, c in runs]
        row = {'n': n, 'steps_per_repeat': steps, 'repeats': repeats,
               'vehicle_steps_per_s': spread(rate), 'samples': rate,
               'us_per_step': spread([w / steps * 1e6 for w, _ in runs]),
               'vehicle_steps_per_cpu_s': spread(rate_cpu)}
        rows.append(row)
        r = row['vehicle_steps_per_s']
        print(f"{n:>6}{steps:>8}{r['median']:>16,.0f}{r['min']:>14,.0f}{r['max']:>14,.0f}"
              f"{row['us_per_step']['median']:>12.0f}"
              f"{row['vehicle_steps_per_cpu_s']['median']:>16,.0f}", flush=True)
    return rows


def scaling(model, n, short_s, long_s, repeats):
    X, U = fleet(n)
    log_every = 100
    steps = {short_s: int(round(short_s / H)), long_s: int(round(long_s / H))}
    timed_run(model, X, U, 20, 10)
    walls = {short_s: [], long_s: []}
    cpus = {short_s: [], long_s: []}
    for _ in range(repeats):                                 # in turn: same conditions
        for sim_s in (short_s, long_s):
            w, c = timed_run(model, X, U, steps[sim_s], log_every)
            walls[sim_s].append(w)
            cpus[sim_s].append(c)
            print(f'  {sim_s:>6g} s simulated ({steps[sim_s]} steps, N = {n}): '
                  f'{w:8.2f} s wall, {c:8.2f} s CPU', flush=True)
    ratio = statistics.median(walls[long_s]) / statistics.median(walls[short_s])
    ratio_cpu = statistics.median(cpus[long_s]) / statistics.median(cpus[short_s])
    pair_ratios = [lw / sw for lw, sw in zip(walls[long_s], walls[short_s])]
    return {'n': n, 'h': H, 'log_every': log_every, 'repeats': repeats,
            'short_s': short_s, 'long_s': long_s, 'expected_ratio': long_s / short_s,
            'short_wall_s': spread(walls[short_s]), 'long_wall_s': spread(walls[long_s]),
            'short_cpu_s': spread(cpus[short_s]), 'long_cpu_s': spread(cpus[long_s]),
            'ratio': ratio, 'ratio_cpu': ratio_cpu, 'pair_ratios': pair_ratios,
            'log_bytes_long': (steps[long_s] // log_every + 1) * n * 17 * 8}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=None, help='throughput repeats (7)')
    ap.add_argument('--sizes', type=int, nargs='+', default=[1, 10, 100, 1000])
    ap.add_argument('--scaling-n', type=int, default=1000)
    ap.add_argument('--short', type=float, default=None, help='s simulated (60)')
    ap.add_argument('--long', type=float, default=None, help='s simulated (600)')
    ap.add_argument('--scaling-repeats', type=int, default=None, help='(3)')
    ap.add_argument('--quick', action='store_true',
                    help='5 repeats; scaling 6 s vs 60 s, 2 repeats')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/batch.json')
    args = ap.parse_args()
    repeats = args.repeats or (5 if args.quick else 7)
    short_s = args.short or (6.0 if args.quick else 60.0)
    long_s = args.long or (60.0 if args.quick else 600.0)
    scaling_repeats = args.scaling_repeats or (2 if args.quick else 3)
    load0 = os.getloadavg()
    model = BatchModel(load_vehicle())

    print(f'Throughput: simulate, h = {H} s, log every 10th step, median of {repeats} '
          f'(wall clock; the last column is per CPU second)')
    print(f"{'N':>6}{'steps':>8}{'veh-steps/s':>16}{'min':>14}{'max':>14}"
          f"{'us/step':>12}{'per CPU s':>16}")
    rows = throughput(model, args.sizes, repeats)
    print(f'\nScaling: {short_s:g} s vs {long_s:g} s simulated, N = {args.scaling_n}, '
          f'h = {H} s, {scaling_repeats} runs each, in turn')
    sc = scaling(model, args.scaling_n, short_s, long_s, scaling_repeats)
    print(f"cost ratio {long_s:g} s / {short_s:g} s: {sc['ratio']:.2f} wall "
          f"({sc['ratio_cpu']:.2f} CPU; per pair {', '.join(f'{r:.2f}' for r in sc['pair_ratios'])}); "
          f"linear: {sc['expected_ratio']:g}")

    expected = sc['expected_ratio']
    metrics = []
    for row in rows:
        m = {'metric': f"vehicle-steps/s at N = {row['n']}", 'unit': 'vehicle-steps/s',
             **row['vehicle_steps_per_s']}
        if row['n'] == 1000:
            m.update(target=TARGET, target_op='>=')
        metrics.append(m)
    pr = sc['pair_ratios']
    metrics.append({'metric': f"cost ratio {long_s:g} s / {short_s:g} s simulated "
                              f"(N = {sc['n']})",
                    'unit': 'ratio', 'median': sc['ratio'], 'min': min(pr), 'max': max(pr),
                    'target': f'~{expected:g} (linear, within 10 %)',
                    'met': abs(sc['ratio'] / expected - 1.0) <= 0.1})
    result = {'benchmark': 'batch_model', 'metrics': metrics, 'throughput': rows,
              'measured_utc': measured_utc(),
              'scaling': sc, 'quick': args.quick,
              'python': platform.python_version(), 'numpy': np.__version__,
              'machine': platform.machine(), 'cpus': os.cpu_count(),
              'loadavg_start': load0, 'loadavg_end': os.getloadavg(),
              'openblas_coretype': os.environ.get('OPENBLAS_CORETYPE'),
              'numba': numba.__version__, 'numba_threads': numba.get_num_threads(),
              'numba_threading_layer': numba.threading_layer()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')


if __name__ == '__main__':
    main()
