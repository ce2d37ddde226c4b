#!/usr/bin/env python3
"""Benchmark: one lockstep instant of the paper mission, split into its parts per process.

    ./auv exec python benchmarks/bench_instant.py [--runs 3] [--no-bag-runs 3] [--json F]

Flies the paper mission (350 s, 3500 instants of 0.1 s) in lockstep with
``scripts/run_mission.py`` (the node graph as separate processes, a free ROS_DOMAIN_ID
of 201-231, discovery on this machine only), with ``UTM_AUV_PROFILE`` set: every node
(the shared runner, ``utm_auv_common/node_runtime.py``) and the recorder write their own
account at their stop (``utm_auv_common/profiling.py``: CPU of the whole process and of
its main thread, and the wall-clock times of process start, imports done, node built,
stop). Three kinds of run:

1. ``--runs`` with the bag and ``--no-bag-runs`` without, not under cProfile: the
   real-time factor (350 s over run_mission.py's wall time, start-up included, as
   ``bench_record.py``; and the plant's own, clock start to the last instant), the
   start-up (launch of run_mission.py to the first rudder command at the plant, from
   the plant's summary ``first_command_unix_s``) split into its phases, and each
   process's CPU per instant in its loop (node built to stop, / 3500), main thread and
   the rest (the middleware's threads). Medians over the runs.
2. One run with the bag and ``UTM_AUV_PROFILE_CPROFILE=1`` (the paper mission's legs
   ``--profile-scale`` as long: 0.2, 70 s): every process's main thread
   under cProfile (its CPU clock), its own time split by part of the code
   (``benchmarks/instant_profile.py``: model kernel, sensor error models, message
   construction, publish, take/deserialise, executor, stamp pairing, controller update,
   mission and supervisor, recorder write, ...). cProfile slows small Python calls more
   than big ones, so each process's shares are taken from this run and applied to the
   main-thread CPU per instant of the plain runs: us per instant = share x plain CPU.
3. The imports of each node module alone (``python -X importtime``), grouped by
   top-level package: what a process pays before its node exists.

Prints a table per process and a total, and writes benchmarks/results/instant.json
(with the load average at the end of each run: the machine is shared). With --keep DIR
the runs stay in DIR and an interrupted benchmark resumes there; --reuse DIR splits the
kept runs again without flying.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _machine
from _machine import ROOT, free_domain, measured_utc

_machine.ros_benchmark()
from process_group import ProcessGroup  # noqa: E402

import instant_profile  # noqa: E402

MISSION_S = 350.0
INSTANT_S = 0.1
DOMAINS = range(201, 231)
PROCESSES = ('plant', 'speed_controller', 'heading_controller', 'depth_controller',
             'mission', 'recorder')
TARGET_RTF = {'bag': 25.0, 'no bag': 40.0}
TARGET_STARTUP_S = 3.0
# The node modules whose imports a process pays (the entry scripts import these).
IMPORTS = {'plant': 'utm_auv_sim.plant_node', 'speed_controller': 'utm_auv_control.speed_node',
           'mission': 'utm_auv_control.mission_node', 'recorder': 'recorder_core'}


PAPER = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions/paper.yaml'


def scaled_paper(path: Path, scale: float) -> Path:
    """The paper mission with every leg's duration times ``scale`` (the same three
    manoeuvres, shorter: the profiled run, which cProfile slows several times)."""
    import yaml
    doc = yaml.safe_load(PAPER.read_text())
    for leg in doc['legs']:
        leg['end']['duration_s'] = round(leg['end']['duration_s'] * scale, 3)
    doc['name'] = f"paper_x{scale:g}"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def fly(out: Path, domain: int, bag: bool, cprofile: bool, scale: float = 1.0) -> dict:
    """One run_mission.py run; what its processes and the plant wrote about it."""
    prof_dir = out / 'profile'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               UTM_AUV_PROFILE=str(prof_dir))
    env.pop('UTM_AUV_PROFILE_CPROFILE', None)
    if cprofile:
        env['UTM_AUV_PROFILE_CPROFILE'] = '1'
    out.mkdir(parents=True, exist_ok=True)
    mission = [] if scale == 1.0 else ['--mission', str(scaled_paper(out / 'mission.yaml',
                                                                     scale))]
    group = ProcessGroup(out, env)
    usage0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t_launch = time.time()
    t0 = time.monotonic()
    try:
        group.start('run_mission', 'run_mission.py', '--output', str(out / 'run'),
                    '--no-figures', '--domain-id', str(domain), '--progress-every', '1000',
                    *mission,
                    *([] if bag else ['--no-bag']), log=out / 'run_mission.out')
        code = group.wait('run_mission', timeout=1800)
    finally:
        group.stop()
    wall = time.monotonic() - t0
    usage1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    run_json = out / 'run' / 'run.json'
    run = json.loads(run_json.read_text()) if run_json.exists() else {}
    if code != 0 or run.get('result') != 'completed':
        raise SystemExit(f"run_mission failed ({code}, {run.get('result')}):\n"
                         + group.tail('run_mission', 40))
    plant = json.loads((out / 'run' / 'plant_summary.json').read_text())
    procs = {}
    for path in sorted(prof_dir.glob('*.json')):
        doc = json.loads(path.read_text())
        procs[doc['name']] = doc
        stats = path.with_suffix('.pstats')
        if stats.exists():
            doc['pstats'] = str(stats)
    missing = [p for p in PROCESSES if p not in procs and (bag or p != 'recorder')]
    if 'plant' in missing or len(missing) > 1:
        raise SystemExit(f'no profile account from {missing} in {prof_dir}')
    if missing:                  # one process that did not stop cleanly: left out of this run
        print(f'no profile account from {missing} in {prof_dir}: left out of this run',
              flush=True)
    sim_s = plant['run']['sim_time_s']
    instants = round(sim_s / INSTANT_S)
    first = plant.get('first_command_unix_s') or {}
    result = {'measured_utc': measured_utc(), 'loadavg': os.getloadavg(), 'bag': bag,
              'wall_s': wall, 'rtf': MISSION_S * scale / wall,
            'plant_rtf': plant['run']['real_time_factor'], 'sim_s': sim_s,
            'instants': instants, 't_launch_unix_s': t_launch, 'plant': plant,
            'processes': procs, 'first_rudder_unix_s': first.get('rudder'),
            'children_cpu_s': (usage1.ru_utime + usage1.ru_stime
                               - usage0.ru_utime - usage0.ru_stime),
            'missing_accounts': missing,
            'lockstep_timeouts': run.get('lockstep_timeout_reports'),
            'bag_complete': (run.get('recorder') or {}).get('bag_complete')}
    (out / 'bench_run.json').write_text(json.dumps(result, indent=2))
    return result


def flown(out: Path, reuse: bool, *args, **kwargs) -> dict:
    """``fly`` into ``out``, or with ``reuse`` what an earlier fly wrote there."""
    if reuse or (out / 'bench_run.json').exists():     # --reuse, or a --keep run resumed
        return json.loads((out / 'bench_run.json').read_text())
    if out.exists():
        import shutil
        shutil.rmtree(out)                             # a run that did not finish
    return fly(out, *args, **kwargs)


def loop_cpu(doc: dict) -> tuple[float, float]:
    """(process, main thread) CPU s of a process from its node built to its stop."""
    r, s = doc['ready'], doc['stopped']
    return s['cpu_s'] - r['cpu_s'], s['main_thread_cpu_s'] - r['main_thread_cpu_s']


def startup(r: dict) -> dict:
    """The start-up phases of a run (instant_profile.startup_phases), with the plant's
    own: its imports, its construction, built to its clock start."""
    plant = r['processes']['plant']
    phases = instant_profile.startup_phases(
        r['t_launch_unix_s'], list(r['processes'].values()),
        r['plant']['clock_started_unix_s'], r['first_rudder_unix_s'])
    phases.update(
        plant_imports_s=plant['entered']['unix_s'] - plant['started_unix_s'],
        plant_construction_s=plant['ready']['unix_s'] - plant['entered']['unix_s'],
        plant_built_to_clock_s=r['plant']['clock_started_unix_s'] - plant['ready']['unix_s'])
    return phases


def median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def stats(values):
    values = [v for v in values if v is not None]
    return {'median': statistics.median(values), 'min': min(values), 'max': max(values),
            'samples': values}


def import_times(repeats: int) -> dict:
    """process -> {'module', 'interpreter_wall_s', 'packages': {top-level package: s}}:
    the imports of each node module alone in a fresh interpreter (``-X importtime``, the
    entry scripts' environment), each module's own time summed by its top-level
    package (numba, numpy, rclpy, the message packages, ...); medians of ``repeats``."""
    out = {}
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT / 'scripts'), os.environ.get('PYTHONPATH', '')]))
    for proc, module in IMPORTS.items():
        runs = []
        for _ in range(repeats):
            t = time.monotonic()
            err = subprocess.run([sys.executable, '-X', 'importtime', '-c', f'import {module}'],
                                 env=env, capture_output=True, text=True, timeout=120).stderr
            wall = time.monotonic() - t
            packages = {}
            for line in err.splitlines():
                if not line.startswith('import time:') or '|' not in line:
                    continue
                own, _cumulative, name = line[len('import time:'):].split('|')
                if not own.strip().isdigit():
                    continue
                top = name.strip().split('.')[0]
                packages[top] = packages.get(top, 0.0) + int(own) * 1e-6
            runs.append((wall, packages))
        names = {n for _, p in runs for n in p}
        pk = {n: statistics.median(p.get(n, 0.0) for _, p in runs) for n in names}
        out[proc] = {'module': module, 'interpreter_wall_s': statistics.median(w for w, _ in runs),
                     'imports_s': sum(pk.values()),
                     'packages': dict(sorted(pk.items(), key=lambda kv: -kv[1])[:8])}
    return out


def profile_split(run: dict, plain: list) -> dict:
    """process -> rows (category, us per instant, share), from the profiled ``run``'s
    pstats and the plain runs' CPU per instant."""
    out = {}
    for name in PROCESSES:
        doc = run['processes'].get(name)
        if doc is None or 'pstats' not in doc:
            continue
        own = instant_profile.split(pstats.Stats(doc['pstats']).stats)
        cpu = median(loop_cpu(r['processes'][name])[0] / r['instants'] for r in plain
                     if name in r['processes'])
        main = median(loop_cpu(r['processes'][name])[1] / r['instants'] for r in plain
                      if name in r['processes'])
        rows = instant_profile.process_rows(own, cpu, main)
        for row in rows:
            row['profile_s'] = own.get(row['category'])
        out[name] = {'cpu_us': 1e6 * cpu, 'main_thread_us': 1e6 * main,
                     'profiled_main_thread_us': 1e6 * loop_cpu(doc)[1] / run['instants'],
                     'rows': rows}
    return out


def totals(split: dict) -> list:
    """The categories summed over the processes (us per instant)."""
    acc = {}
    for proc in split.values():
        for r in proc['rows']:
            acc[r['category']] = acc.get(r['category'], 0.0) + r['us']
    whole = sum(acc.values())
    return [{'category': c, 'us': us, 'share': us / whole}
            for c, us in sorted(acc.items(), key=lambda kv: -kv[1])]


def print_table(title: str, rows: list, total_us: float):
    print(f'\n{title}: {total_us:.0f} us of CPU per instant')
    for r in rows:
        if r['us'] >= 0.5:
            print(f"  {r['category']:<44}{r['us']:>8.0f} us{100 * r['share']:>6.1f} %")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='plain runs with the bag')
    ap.add_argument('--no-bag-runs', type=int, default=3, help='plain runs without a bag')
    ap.add_argument('--profile-scale', type=float, default=0.2,
                    help='the profiled run flies the paper mission with its legs this much '
                         'shorter (default 0.2: 70 s, 700 instants)')
    ap.add_argument('--import-repeats', type=int, default=3)
    ap.add_argument('--keep', type=Path, help='keep the runs in this folder (a run already '
                    'there is taken as it is: an interrupted benchmark resumes)')
    ap.add_argument('--reuse', type=Path, metavar='DIR',
                    help='no flight: the runs an earlier --keep DIR kept (the split again)')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/instant.json')
    args = ap.parse_args()
    used = set()
    reuse = args.reuse is not None
    with tempfile.TemporaryDirectory(prefix='bench_instant_') as tmp:
        base = args.reuse or args.keep or Path(tmp)
        bag_runs, nobag_runs = [], []
        for i in range(max(args.runs, args.no_bag_runs)):
            for bag, runs, n in ((True, bag_runs, args.runs), (False, nobag_runs,
                                                                args.no_bag_runs)):
                if i >= n:
                    continue
                r = flown(base / f"{'bag' if bag else 'nobag'}{i}", reuse,
                          free_domain(used, DOMAINS), bag, cprofile=False)
                runs.append(r)
                print(f"run {i + 1} {'bag   ' if bag else 'no bag'}: x{r['rtf']:.1f} "
                      f"(plant x{r['plant_rtf']:.1f}), start-up {startup(r)['total_s']:.2f} s, "
                      f"load {os.getloadavg()[0]:.1f}", flush=True)
        prof = flown(base / 'cprofile', reuse, free_domain(used, DOMAINS), True,
                     cprofile=True, scale=args.profile_scale)
        print(f"profiled run: x{prof['rtf']:.1f} (plant x{prof['plant_rtf']:.1f})", flush=True)
        split = profile_split(prof, bag_runs)
        imports_file = base / 'imports.json'
        if reuse and imports_file.exists():
            imports = json.loads(imports_file.read_text())
        else:
            imports = import_times(args.import_repeats)
            imports_file.write_text(json.dumps(imports, indent=2))
    loads = [r['loadavg'][0] for r in bag_runs + nobag_runs + [prof]]

    def cpu_table(runs):
        return {name: {'cpu_us': median(loop_cpu(r['processes'][name])[0] / r['instants']
                                        for r in runs if name in r['processes']) * 1e6,
                       'main_thread_us': median(loop_cpu(r['processes'][name])[1]
                                                / r['instants'] for r in runs
                                                if name in r['processes']) * 1e6}
                for name in PROCESSES if any(name in r['processes'] for r in runs)}

    conditions = {'bag': bag_runs, 'no bag': nobag_runs}
    result = {
        'benchmark': 'instant', 'measured_utc': bag_runs[0]['measured_utc'],
        'mission_s': MISSION_S,
        'instants': bag_runs[0]['instants'], 'runs': args.runs, 'no_bag_runs': args.no_bag_runs,
        'rtf': {k: stats([r['rtf'] for r in v]) for k, v in conditions.items() if v},
        'plant_rtf': {k: stats([r['plant_rtf'] for r in v]) for k, v in conditions.items() if v},
        'wall_us_per_instant': {k: median(1e6 * r['plant']['run']['wall_time_s'] / r['instants']
                                          for r in v) for k, v in conditions.items() if v},
        'startup': {k: {phase: median(startup(r)[phase] for r in v)
                        for phase in startup(v[0])} for k, v in conditions.items() if v},
        'startup_samples': {k: [startup(r)['total_s'] for r in v]
                            for k, v in conditions.items() if v},
        'cpu_per_instant': {k: cpu_table(v) for k, v in conditions.items() if v},
        'import_cpu_s': {k: {name: median(r['processes'][name]['entered']['cpu_s']
                                          for r in v if name in r['processes'])
                             for name in PROCESSES if any(name in r['processes'] for r in v)}
                         for k, v in conditions.items() if v},
        'children_cpu_us_per_instant': {k: median(1e6 * r['children_cpu_s'] / r['instants']
                                                  for r in v) for k, v in conditions.items() if v},
        'profile': split, 'profile_total': totals(split),
        'profiled_rtf': prof['rtf'], 'profiled_instants': prof['instants'],
        'profile_scale': args.profile_scale, 'imports': imports,
        'missing_accounts': {k: [r.get('missing_accounts') or [] for r in v]
                             for k, v in conditions.items()},
        'lockstep_timeouts': sum(r['lockstep_timeouts'] or 0
                                 for r in bag_runs + nobag_runs),
        'bags_complete': all(r['bag_complete'] for r in bag_runs),
        'loadavg_runs': loads, 'cpus': os.cpu_count(),
        'python': platform.python_version(), 'machine': platform.machine()}
    defaults = {a.dest: a.default for a in ap._actions}
    extra = [f"--{k.replace('_', '-')} {getattr(args, k):g}"
             for k in ('runs', 'no_bag_runs', 'profile_scale') if getattr(args, k) != defaults[k]]
    result['command'] = ' '.join(['./auv exec python benchmarks/bench_instant.py', *extra])
    result['metrics'] = [
        {'metric': f'lockstep paper mission, real-time factor, {k} (start-up included)',
         'unit': 'x', **{s: v[s] for s in ('median', 'min', 'max')},
         'target': TARGET_RTF[k], 'target_op': '>='} for k, v in result['rtf'].items()] + [
        {'metric': f'start-up, launch to first rudder command at the plant, {k}', 'unit': 's',
         'median': median(v), 'min': min(v), 'max': max(v), 'target': TARGET_STARTUP_S,
         'target_op': '<='} for k, v in result['startup_samples'].items()]

    for name, proc in split.items():
        print_table(f'{name} (plain runs with the bag; shares from the profiled run)',
                    proc['rows'], proc['cpu_us'])
    whole = sum(r['us'] for r in result['profile_total'])
    print_table('all processes', result['profile_total'], whole)
    print("\nwall time per instant (plant clock start to the last instant): "
          + ', '.join(f'{k} {v:.0f} us' for k, v in result['wall_us_per_instant'].items()))
    for k, v in result['rtf'].items():
        print(f"real-time factor, {k}: x{v['median']:.1f} ({v['min']:.1f}-{v['max']:.1f}), "
              f"plant's own x{result['plant_rtf'][k]['median']:.1f}; target x{TARGET_RTF[k]:g}")
    for k, phases in result['startup'].items():
        print(f'start-up, {k}: ' + ', '.join(f'{p} {s:.2f}' for p, s in phases.items()))
    for proc, imp in imports.items():
        print(f"imports of {imp['module']}: {imp['imports_s']:.2f} s; "
              + ', '.join(f'{n} {s:.2f}' for n, s in list(imp['packages'].items())[:5]))
    print(f'load average (1 min) at the end of each run: {min(loads):.1f}-{max(loads):.1f}')
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')
    return 0 if result['bags_complete'] else 1


if __name__ == '__main__':
    sys.exit(main())
