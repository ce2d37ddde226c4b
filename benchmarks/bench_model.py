#!/usr/bin/env python3
"""Benchmark: cost of one RK4 step of the full NPS AUV II model (pure Python).

    ./auv exec python benchmarks/bench_model.py [--repeats 7] [--steps 2000]

Prints a table and writes benchmarks/results/model.json. Each repeat integrates
``steps`` RK4 steps of a turning, diving vehicle (every term of the model active);
the figure is the median over repeats of the mean time per step, with the spread.
"""
import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'ros2_ws/src/utm_auv_sim'))

from utm_auv_sim.vehicle_model import NpsAuv2Model, RPM_TO_RAD_S, load_vehicle  # noqa: E402
from _machine import measured_utc  # noqa: E402  (benchmarks/ is on sys.path: the script's folder)




def run(steps: int, model: NpsAuv2Model) -> float:
    x = model.initial_state(u=1.5, depth=10.0, rpm=1200.0)
    cmd = (math.radians(5.0), math.radians(-3.0), 0.0, 0.0, 1200.0 * RPM_TO_RAD_S)
    step = model.rk4_step
    t0 = time.perf_counter()
    for _ in range(steps):
        x = step(x, cmd, 0.01, (0.2, 0.5, 0.0))
    return (time.perf_counter() - t0) / steps * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=7)
    ap.add_argument('--steps', type=int, default=2000)
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/model.json')
    args = ap.parse_args()
    model = NpsAuv2Model(load_vehicle())
    run(200, model)   # warm-up
    samples = [run(args.steps, model) for _ in range(args.repeats)]
    med = statistics.median(samples)
    result = {'benchmark': 'model_rk4_step', 'unit': 'us/step', 'median': med,
              'measured_utc': measured_utc(),
              'min': min(samples), 'max': max(samples), 'samples': samples,
              'repeats': args.repeats, 'steps_per_repeat': args.steps,
              'target': 60.0, 'python': platform.python_version(),
              'machine': platform.machine()}
    print(f"{'benchmark':<28}{'median':>10}{'min':>10}{'max':>10}{'target':>10}")
    print(f"{'RK4 step, full model (us)':<28}{med:>10.1f}{min(samples):>10.1f}"
          f"{max(samples):>10.1f}{'<= 60':>10}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')


if __name__ == '__main__':
    main()
