#!/usr/bin/env python3
"""Run the benchmarks in turn and print one summary table.

    ./auv bench [--quick] [NAME ...]        # NAME: model, batch, offline, graph, realtime,
                                            # campaign (default all)

Each benchmark runs as its own process (same interpreter); one that takes --json
writes to a file of this run (so a benchmark someone else runs at the same time cannot
mix in), which is then copied to benchmarks/results/<name>.json. A benchmark that fails
or writes nothing shows as such, never with an old file. The table gives name, metric,
median, spread, target and whether it is met. bench_batch.py
is skipped when absent and runs with its --quick unless --full (its full run alone
takes about 13 minutes). --quick is passed to every benchmark that accepts it. The
summary also goes to benchmarks/results/summary.json.
"""
from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / 'benchmarks'
RESULTS = BENCH / 'results'
# name (= results/<name>.json), script, extra arguments by default (bench_batch's own
# default flies 3 x 600 s of 1000 vehicles, some 13 minutes alone: its --quick unless --full)
BENCHMARKS = [('model', 'bench_model.py', []), ('batch', 'bench_batch.py', ['--quick']),
              ('offline', 'bench_offline.py', []),
              ('graph', 'bench_graph.py', []), ('realtime', 'bench_realtime.py', []),
              ('campaign', 'bench_campaign.py', [])]


def mtime(path: Path):
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return None


def rows_of(name: str, data: dict) -> list:
    """Summary rows from one result file: a 'metrics' list (bench_graph/realtime style)
    or a single top-level median/min/max/target (bench_model style)."""
    rows = []
    items = data.get('metrics') if isinstance(data.get('metrics'), list) else None
    if items is None and isinstance(data.get('results'), list):
        items = data['results']
    if items is not None:
        for m in items:
            if not isinstance(m, dict) or 'median' not in m:
                continue
            rows.append({'name': name, 'metric': str(m.get('metric') or m.get('name') or '?'),
                         'unit': m.get('unit', ''), 'median': m.get('median'),
                         'spread': m.get('spread') or _minmax(m), 'target': _target(m)[0],
                         'met': m.get('met') if 'met' in m else _target(m)[1]})
        return rows
    if 'median' in data:
        target, met = _target(data)
        rows.append({'name': name, 'metric': str(data.get('benchmark', name)),
                     'unit': data.get('unit', ''), 'median': data['median'],
                     'spread': _minmax(data), 'target': target, 'met': met})
    return rows


def _minmax(m: dict):
    if 'spread' in m and isinstance(m['spread'], (list, tuple)) and len(m['spread']) == 2:
        return list(m['spread'])
    if isinstance(m.get('min'), (int, float)) and isinstance(m.get('max'), (int, float)):
        return [m['min'], m['max']]
    return None


def _target(m: dict):
    """(target text, met) of a metric; a bare number target is read as an upper bound
    (the benchmarks' times), unless target_op says otherwise."""
    t = m.get('target')
    if isinstance(t, (int, float)) and not isinstance(t, bool):
        op = m.get('target_op') or '<='
        med = m.get('median')
        met = None if not isinstance(med, (int, float)) else (med >= t if op == '>=' else med <= t)
        return f'{op} {t:g}' + ('' if m.get('target_op') else ' *'), met
    return (t if isinstance(t, str) else None), None


def fmt(v) -> str:
    if v is None:
        return '-'
    if isinstance(v, float):
        return f'{v:.3g}' if abs(v) < 100 else f'{v:.0f}'
    return str(v)


def print_summary(rows: list):
    print(f"\n{'name':<10}{'metric':<52}{'median':>10}{'spread':>18}  {'target':<26}{'met':>4}")
    print('-' * 120)
    for r in rows:
        sp = r['spread']
        sp = f'{fmt(sp[0])}..{fmt(sp[1])}' if sp and sp[0] != sp[1] else '-'
        met = '-' if r['met'] is None else ('yes' if r['met'] else 'NO')
        unit = f" [{r['unit']}]" if r.get('unit') else ''
        print(f"{r['name']:<10}{(r['metric'] + unit)[:51]:<52}{fmt(r['median']):>10}{sp:>18}  "
              f"{str(r['target'] or '-')[:25]:<26}{met:>4}")
    if any(str(r['target'] or '').endswith('*') for r in rows):
        print('* the result file gives only a number: read as an upper bound')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('names', nargs='*',
                    help='model, batch, offline, graph, realtime, campaign (default all)')
    ap.add_argument('--quick', action='store_true', help='shorter runs where supported')
    ap.add_argument('--full', action='store_true',
                    help="every benchmark with its own defaults (bench_batch's take ~13 min)")
    ap.add_argument('--wait-quiet', type=float, default=0.0, metavar='S',
                    help='passed to bench_graph and bench_realtime: wait up to S s for an '
                         'idle machine before each run/phase')
    ap.add_argument('--timeout', type=float, default=1200.0,
                    help='stop a benchmark after this many seconds')
    args = ap.parse_args(argv)
    known = [b[0] for b in BENCHMARKS]
    unknown = set(args.names) - set(known)
    if unknown:
        ap.error(f'unknown benchmark(s) {sorted(unknown)}; choose from {known}')
    # SIGTERM: like Ctrl-C (the running benchmark is told to stop its processes).
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    t_all = time.monotonic()
    rows, runs = [], []
    tmp = tempfile.TemporaryDirectory(prefix='run_all_')
    for name, script, extra in BENCHMARKS:
        if args.names and name not in args.names:
            continue
        path = BENCH / script
        if not path.exists():
            print(f'[run_all] {script}: not present, skipped')
            runs.append({'name': name, 'status': 'absent'})
            continue
        cmd = [sys.executable, str(path), *([] if args.full else extra)]
        source = path.read_text(errors='replace')
        if args.quick and "'--quick'" in source and '--quick' not in cmd:
            cmd.append('--quick')
        if args.wait_quiet > 0 and name in ('graph', 'realtime'):
            cmd += ['--wait-quiet', f'{args.wait_quiet:g}']
        print(f"\n[run_all] ===== {' '.join(cmd[1:])}", flush=True)
        # The result goes to a file of this run (others may run a benchmark at the same
        # time and write results/<name>.json), then is copied to results/<name>.json.
        final = RESULTS / f'{name}.json'
        own = Path(tmp.name) / f'{name}.json' if "'--json'" in source else final
        if own != final:
            cmd += ['--json', str(own)]
        before = mtime(own)
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, cwd=ROOT)
        status = None
        try:
            proc.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            status = f'timed out after {args.timeout:g} s'
            proc.send_signal(signal.SIGTERM)     # the benchmarks stop their processes on it
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGINT)
            proc.wait()
            print('[run_all] interrupted')
            return 130
        wall = time.monotonic() - t0
        status = status or ('ok' if proc.returncode == 0 else f'exit code {proc.returncode}')
        got = []
        if mtime(own) is not None and mtime(own) != before:
            try:
                data = json.loads(own.read_text())
                got = rows_of(name, data)
                if own != final:
                    RESULTS.mkdir(parents=True, exist_ok=True)
                    final.write_text(own.read_text())
            except (OSError, ValueError) as exc:
                print(f'[run_all] cannot read {own}: {exc}')
        runs.append({'name': name, 'status': status, 'wall_s': wall,
                     'file': str(final.relative_to(ROOT)) if got else None})
        if not got:
            got = [{'name': name, 'metric': f'no result ({status})', 'unit': '', 'median': None,
                    'spread': None, 'target': None, 'met': None}]
        rows += got
        print(f'[run_all] {name}: {status} in {wall:.0f} s', flush=True)
    print_summary(rows)
    total = time.monotonic() - t_all
    met = [r['met'] for r in rows if r['met'] is not None]
    print(f"\n{sum(met)} of {len(met)} targets met; total {total:.0f} s "
          + ' '.join(f"({r['name']} {r.get('wall_s', 0):.0f} s)" for r in runs if 'wall_s' in r))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'summary.json').write_text(json.dumps(
        {'rows': rows, 'runs': runs, 'total_wall_s': total, 'quick': args.quick,
         'time': time.strftime('%Y-%m-%d %H:%M:%S')}, indent=2))
    return 0 if all(r['status'] in ('ok', 'absent') for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
