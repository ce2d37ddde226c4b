#!/usr/bin/env python3
"""What a command flood from another node costs the plant: its CPU with and without it.

    ./auv exec python3 benchmarks/bench_flood.py [--windows 3] [--window-s 5] [--json F]

A plant in sim mode at x2 (ideal environment, no subscribers needed) runs on a domain of
its own; its CPU (user + system from /proc, in cores) is measured over ``--windows``
windows of ``--window-s`` s, first alone, then while scripts/intruder.py (another
process, node /intruder) floods cmd/rudder, which the plant does not trust. Prints the
medians, the intruder's send rate and the ratio; writes benchmarks/results/flood.json.
Only medians are stable here (the VM stalls now and then).
"""
import argparse
import json
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'benchmarks'))
import _machine  # noqa: E402

PLANT_ARGS = ['--ros-args', '-p', 'time_mode:=sim', '-p', 'real_time_factor:=2.0',
              '-p', 'duration_s:=100000.0', '-p', 'environment_file:=ideal',
              '-p', 'wait_for_subscribers.all:=0', '-p', 'command_timeout_s:=0.0',
              '-p', 'command_sources:=[cmd/rudder=heading_controller]']


def cpu_windows(pid: int, windows: int, window_s: float) -> list:
    out = []
    for _ in range(windows):
        c0, t0 = _machine.process_cpu_s(pid), time.monotonic()
        time.sleep(window_s)
        out.append((_machine.process_cpu_s(pid) - c0) / (time.monotonic() - t0))
    return out


def started(group, name: str, text: str, timeout_s: float = 60.0) -> None:
    """Wait until ``name`` has printed ``text`` (its start-up is done): SystemExit with its
    last lines when it ends or ``timeout_s`` passes first."""
    deadline = time.monotonic() + timeout_s
    while text not in group.log(name):
        if not group.running(name) or time.monotonic() > deadline:
            raise SystemExit(f'bench_flood: {name} did not print {text!r} within '
                             f'{timeout_s:g} s:\n' + group.tail(name))
        time.sleep(0.1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--windows', type=int, default=3)
    ap.add_argument('--window-s', type=float, default=5.0)
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/flood.json')
    args = ap.parse_args()
    _machine.ros_benchmark()
    from process_group import ProcessGroup
    env = dict(os.environ, ROS_DOMAIN_ID=str(_machine.free_domain(set(), range(201, 231))),
               PYTHONUNBUFFERED='1')
    with tempfile.TemporaryDirectory(prefix='bench_flood_') as logs, \
            ProcessGroup(logs, env, stop_signal=signal.SIGTERM) as group:
        plant = group.start('plant', 'plant.py', *PLANT_ARGS)
        started(group, 'plant', 'clock started')
        time.sleep(1.0)                          # start-up transients, not measured
        alone = cpu_windows(plant.pid, args.windows, args.window_s)
        group.start('intruder', 'intruder.py')
        started(group, 'intruder', 'sent ')      # flooding (discovery took its time)
        c0 = time.monotonic()
        flooded = cpu_windows(plant.pid, args.windows, args.window_s)
        elapsed = time.monotonic() - c0
        group.interrupt('intruder', signal.SIGTERM, timeout=20)
        sent = [int(w) for w in group.log('intruder').split() if w.isdigit()]
        rate = (sent[-1] - sent[0]) / elapsed if len(sent) > 2 else float('nan')
        if not group.running('plant'):
            raise SystemExit(f'bench_flood: the plant ended (exit {plant.returncode}):\n'
                             + group.tail('plant'))
    result = {'benchmark': 'flood', 'measured_utc': _machine.measured_utc(),
              'plant_cpu_alone_cores': statistics.median(alone),
              'plant_cpu_flooded_cores': statistics.median(flooded),
              'flood_cost_cores': statistics.median(flooded) - statistics.median(alone),
              'intruder_rate_hz': rate, 'windows': args.windows, 'window_s': args.window_s,
              'alone': alone, 'flooded': flooded}
    print(f"plant CPU alone   {result['plant_cpu_alone_cores']:.2f} cores "
          f"({min(alone):.2f}-{max(alone):.2f})")
    print(f"plant CPU flooded {result['plant_cpu_flooded_cores']:.2f} cores "
          f"({min(flooded):.2f}-{max(flooded):.2f}), intruder about {rate:.0f} Hz")
    print(f"flood cost        {result['flood_cost_cores']:.2f} cores")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')


if __name__ == '__main__':
    main()
