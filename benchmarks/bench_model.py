#!/usr/bin/env python3
"""Benchmark: cost of one RK4 step of the full NPS AUV II model (the compiled kernel).

    ./auv exec python benchmarks/bench_model.py [--repeats 7] [--steps 2000]

Prints a table and writes benchmarks/results/model.json. Each repeat integrates
``steps`` RK4 steps of a turning, diving vehicle (every term of the model active) with
``NpsAuv2Model.rk4_step`` (Python in and out: a list of 17 floats back, as the plant
uses it); the figure is the median over repeats of the mean time per step, with the
spread. Baseline in the same run, repeat by repeat in turn: the same kernel source run
by the interpreter (model_kernel's ``_rk4`` and ``_rhs`` uncompiled, ``--baseline-steps``
steps a repeat); the speed-up is the ratio of the medians.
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

import types  # noqa: E402

import numpy as np  # noqa: E402

from utm_auv_sim import model_kernel  # noqa: E402
from utm_auv_sim.vehicle_model import NpsAuv2Model, RPM_TO_RAD_S, load_vehicle  # noqa: E402
from _machine import measured_utc  # noqa: E402  (benchmarks/ is on sys.path: the script's folder)

TARGET_US = 10.0
CMD = (math.radians(5.0), math.radians(-3.0), 0.0, 0.0, 1200.0 * RPM_TO_RAD_S)
CURRENT = (0.2, 0.5, 0.0)


def run(steps: int, model: NpsAuv2Model) -> float:
    x = model.initial_state(u=1.5, depth=10.0, rpm=1200.0)
    step = model.rk4_step
    t0 = time.perf_counter()
    for _ in range(steps):
        x = step(x, CMD, 0.01, CURRENT)
    return (time.perf_counter() - t0) / steps * 1e6


def interpreted_rk4():
    """model_kernel._rk4 with its _rhs, both uncompiled (their Python source)."""
    f = model_kernel._rk4.py_func
    glob = dict(vars(model_kernel), _rhs=model_kernel._rhs.py_func)
    return types.FunctionType(f.__code__, glob, f.__name__)


def run_interpreted(steps: int, model: NpsAuv2Model, rk4) -> float:
    x = np.array(model.initial_state(u=1.5, depth=10.0, rpm=1200.0))
    cmd, row, k, out = np.array(CMD), model.kernel_row, np.empty((4, 17)), np.empty(17)
    t0 = time.perf_counter()
    for _ in range(steps):
        rk4(x, cmd, 0.01, *CURRENT, row, k, out)
        x, out = out, x
    return (time.perf_counter() - t0) / steps * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=7)
    ap.add_argument('--steps', type=int, default=2000)
    ap.add_argument('--baseline-steps', type=int, default=50)
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/model.json')
    args = ap.parse_args()
    model = NpsAuv2Model(load_vehicle())
    rk4 = interpreted_rk4()
    run(200, model)   # warm-up
    run_interpreted(5, model, rk4)
    samples, baseline = [], []
    for _ in range(args.repeats):      # in turn: both under the same load
        samples.append(run(args.steps, model))
        baseline.append(run_interpreted(args.baseline_steps, model, rk4))
    med, base = statistics.median(samples), statistics.median(baseline)
    result = {'benchmark': 'model_rk4_step', 'unit': 'us/step', 'median': med,
              'measured_utc': measured_utc(),
              'min': min(samples), 'max': max(samples), 'samples': samples,
              'repeats': args.repeats, 'steps_per_repeat': args.steps,
              'target': TARGET_US, 'target_op': '<=',
              'baseline': {'what': 'the same kernel source, interpreted', 'median': base,
                           'min': min(baseline), 'max': max(baseline), 'samples': baseline,
                           'steps_per_repeat': args.baseline_steps},
              'speedup_vs_interpreted': base / med,
              'python': platform.python_version(), 'machine': platform.machine()}
    print(f"{'benchmark':<36}{'median':>10}{'min':>10}{'max':>10}{'target':>10}")
    print(f"{'RK4 step, full model (us)':<36}{med:>10.1f}{min(samples):>10.1f}"
          f"{max(samples):>10.1f}{'<= ' + format(TARGET_US, 'g'):>10}")
    print(f"{'same source interpreted (us)':<36}{base:>10.1f}{min(baseline):>10.1f}"
          f"{max(baseline):>10.1f}")
    print(f'speed-up of the compiled kernel: {base / med:.0f}x (ratio of the medians)')
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')


if __name__ == '__main__':
    main()
