#!/usr/bin/env python3
"""Benchmark: the lossless, canonical lockstep record -- reproducibility and its cost.

    ./auv exec python benchmarks/bench_record.py [--runs 10] [--no-bag-runs 3]

Flies the paper mission in lockstep with run_mission.py ``--runs`` times with the bag
(the recorder in the plant's barrier, canonical bag), the first half on an otherwise idle
machine and the second half while two processes spin to keep both cores busy, and
``--no-bag-runs`` times without a bag on the idle machine. Prints, and writes to
benchmarks/results/record.json:
  - how many distinct sha256 the bag files (bag.mcap, metadata.yaml) have (1 = every run
    gave the same bytes), and whether every bag is complete by the recorder's own
    account (nothing lost, nothing late);
  - the real-time factor (350 s of mission / wall time of run_mission.py, start-up
    included) per condition: median and spread;
  - how often the plant waited for the recorder (from the recorder-ack count in the
    plant's run summary, which is the plant's log line: a benchmark, not a test).
"""
import argparse
import hashlib
import json
import multiprocessing
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / 'scripts'))
from _machine import free_domain, measured_utc  # noqa: E402
from process_group import ProcessGroup  # noqa: E402

MISSION_S = 350.0




def _spin(stop_at):
    while time.monotonic() < stop_at:
        pass


def fly(out: Path, domain: int, bag: bool) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out.mkdir(parents=True, exist_ok=True)
    group = ProcessGroup(out, env)
    t0 = time.monotonic()
    try:
        group.start('run_mission', 'run_mission.py', '--output', str(out), '--no-figures',
                    '--domain-id', str(domain), '--progress-every', '1000',
                    *([] if bag else ['--no-bag']), log=out / 'run_mission.out')
        code = group.wait('run_mission', timeout=900)
    finally:
        group.stop()
    wall = time.monotonic() - t0
    run = json.loads((out / 'run.json').read_text()) if (out / 'run.json').exists() else {}
    if code != 0 or run.get('result') != 'completed':
        raise SystemExit(f"run_mission failed ({code}, {run.get('result')}):\n"
                         + group.tail('run_mission', 40))
    result = {'wall_s': wall, 'rtf': MISSION_S / wall,
              'lockstep_timeout_reports': run['lockstep_timeout_reports']}
    result['recorder_waits'] = run['plant']['recorder_waits']     # the plant's own summary
    if bag:
        result['sha256'] = {name: hashlib.sha256((out / 'bag' / name).read_bytes()).hexdigest()
                            for name in ('bag.mcap', 'metadata.yaml')}
        import yaml
        meta = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
        report = json.loads(meta['rosbag2_bagfile_information']['custom_data']
                            ['utm_auv.recording'])
        result['complete'] = bool(report['complete'])
        result['messages'] = meta['rosbag2_bagfile_information']['message_count']
    return result


def stats(values):
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values),
            'samples': values}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=10, help='runs with the bag (half loaded)')
    ap.add_argument('--no-bag-runs', type=int, default=3, help='runs without a bag (idle)')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/record.json')
    args = ap.parse_args()
    used = set()
    runs = {'bag, idle': [], 'bag, both cores busy': [], 'no bag, idle': []}
    with tempfile.TemporaryDirectory(prefix='bench_record_') as tmp:
        for i in range(args.runs):
            loaded = i >= args.runs // 2
            spinners = []
            if loaded:
                spinners = [multiprocessing.Process(target=_spin,
                                                    args=(time.monotonic() + 900,), daemon=True)
                            for _ in range(2)]
                for p in spinners:
                    p.start()
            try:
                r = fly(Path(tmp) / f'bag{i}', free_domain(used, range(60, 100)), bag=True)
            finally:
                for p in spinners:
                    p.terminate()
                    p.join()
            runs['bag, both cores busy' if loaded else 'bag, idle'].append(r)
            print(f"run {i + 1}/{args.runs} {'loaded' if loaded else 'idle  '}: "
                  f"x{r['rtf']:.1f}, complete {r['complete']}, recorder waits "
                  f"{r['recorder_waits']}, {r['sha256']['bag.mcap'][:12]}", flush=True)
        for i in range(args.no_bag_runs):
            r = fly(Path(tmp) / f'nobag{i}', free_domain(used, range(60, 100)), bag=False)
            runs['no bag, idle'].append(r)
            print(f'no-bag run {i + 1}/{args.no_bag_runs}: x{r["rtf"]:.1f}', flush=True)
    bag_runs = runs['bag, idle'] + runs['bag, both cores busy']
    distinct = len({(r['sha256']['bag.mcap'], r['sha256']['metadata.yaml']) for r in bag_runs})
    result = {'benchmark': 'record', 'mission_s': MISSION_S, 'runs_with_bag': len(bag_runs),
              'measured_utc': measured_utc(),
              'distinct_bag_files': distinct,
              'all_complete': all(r['complete'] for r in bag_runs),
              'rtf': {k: stats([r['rtf'] for r in v]) for k, v in runs.items() if v},
              'recorder_waits': {k: stats([r['recorder_waits'] for r in v])
                                 for k, v in runs.items() if v and k.startswith('bag')},
              'python': platform.python_version(), 'machine': platform.machine()}
    # The summary rows (benchmarks/run_all.py, the README's Performance table).
    result['metrics'] = [
        {'metric': f'lockstep paper mission, real-time factor, {k} (start-up included)',
         'unit': 'x', **{s: v[s] for s in ('median', 'min', 'max')}, 'target': 20.0,
         'target_op': '>='} for k, v in result['rtf'].items()] + [
        {'metric': f'distinct bag files over {len(bag_runs)} runs (1 = byte-identical)',
         'unit': '', 'median': distinct, 'target': 1, 'target_op': '<='}]
    print(f"\n{'condition':<24}{'real-time factor (median, spread)':>36}")
    for k, v in result['rtf'].items():
        print(f"{k:<24}{v['median']:>20.1f}x ({v['min']:.1f}-{v['max']:.1f})")
    print(f"bag files: {distinct} distinct sha256 over {len(bag_runs)} runs; "
          f"complete: {result['all_complete']}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')
    return 0 if distinct == 1 and result['all_complete'] else 1


if __name__ == '__main__':
    sys.exit(main())
