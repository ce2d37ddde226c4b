#!/usr/bin/env python3
"""Benchmark: the whole node graph as `scripts/run_mission.py` starts it.

    ./auv exec python benchmarks/bench_graph.py [--runs 3] [--factors 5,10,20] [--quick]

(a) lockstep speed: the paper mission (350 s simulated) with --no-figures, ``--runs``
    times with the bag recorder and as often with --no-bag; the figure is the plant's
    own "350 s simulated in X s wall" (clock start to the last instant, so start-up is
    excluded), as simulated seconds per wall second. Targets (issue 18): >= 25x with
    the bag, >= 40x without.
(b) free running: --free-run --factor F for each F of ``--factors``; kept up = the
    plant's largest command lag (sim time from a sample to the command computed from
    it arriving back) < 0.2 s, with the mission's step metrics next to lockstep's.
    Reports lockstep speed / highest factor that kept up.
(c) start-up: wall time from launching run_mission.py to the first /auv/cmd/rudder
    message at a subscriber of this script (median of the lockstep runs; target <= 3 s).
    With the bag, the subscriber is created only after the recorder's, since
    run_mission waits for one subscriber on the command topics before it starts the plant.
(d) CPU (% of one core, utime+stime from /proc/<pid>/stat) of every process of the
    run, from the first rudder command to the plant's last instant (lockstep) or until
    run_mission starts stopping the processes, and resident memory
    (VmRSS, largest sample; VmHWM) per node, for the lockstep runs and for a
    --real-time run of a 30 s mission (target <= 30 % of one core for the graph).

Every run gets its own ROS_DOMAIN_ID (150-174, one no process uses) with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; every process started is stopped (process
groups), also on errors and Ctrl-C. Prints tables and writes benchmarks/results/graph.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

import _machine
from _machine import ROOT, SCRIPTS, CLK_TCK, Probe, free_domain, machine_ticks, measured_utc, \
    read, wait_quiet

_machine.ros_benchmark()
from process_group import ProcessGroup  # noqa: E402

DOMAINS = range(150, 175)
# argv[1] basename -> label of the process in the tables
LABELS = {'run_mission.py': 'run_mission', 'plant.py': 'plant', 'speed_controller.py': 'speed',
          'heading_controller.py': 'heading', 'depth_controller.py': 'depth',
          'mission.py': 'mission', 'record_bag.py': 'recorder'}
GRAPH_NODES = ('plant', 'speed', 'heading', 'depth', 'mission', 'recorder')
RT_MISSION = """\
name: rt30
legs:
  - name: turn_and_dive
    speed: {m_s: 1.3}
    heading: {deg: 20}
    depth: {m: 14}
    end: {duration_s: 30}
"""


# ----------------------------------------------------------------- processes



def domain_processes(domain: int) -> dict:
    """pid -> label of the project's processes (scripts/*.py, benchmark roles) whose
    environment has ROS_DOMAIN_ID=domain."""
    out = {}
    key = f'ROS_DOMAIN_ID={domain}\0'.encode()
    me = os.getpid()
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        argv = read(entry / 'cmdline').split(b'\0')
        if len(argv) < 2 or key not in read(entry / 'environ'):
            continue
        script = os.path.basename(argv[1].decode(errors='replace'))
        if script in LABELS or script.startswith('bench_'):
            out[int(entry.name)] = LABELS.get(script, script)
    return out


def ros_env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_STATIC_PEERS', None)
    return env


def kill_leftovers(domain: int):
    """Processes of this run that outlived their parent (run_mission starts each node
    in its own session): SIGTERM, then SIGKILL, each by pid / its own group."""
    pids = domain_processes(domain)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + 5.0
    while pids and time.monotonic() < deadline:
        pids = {p: n for p, n in pids.items() if Path(f'/proc/{p}').exists()
                and b'zombie' not in read(Path(f'/proc/{p}/status'))[:200].lower()}
        time.sleep(0.1)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return sorted(pids.values())


def self_ticks() -> int:
    t = os.times()
    return round((t.user + t.system) * CLK_TCK)


class Sampler:
    """utime+stime and VmRSS/VmHWM of the processes of one domain, sampled together."""

    def __init__(self, domain: int, expected: set):
        self.domain = domain
        self.expected = set(expected)
        self.pids: dict[int, str] = {}
        self.samples: list = []     # (t, {pid: (ticks, rss_kb, hwm_kb)})
        self._next_scan = 0.0

    def sample(self, now: float):
        if not self.expected <= set(self.pids.values()) and now >= self._next_scan:
            self.pids.update(domain_processes(self.domain))
            self._next_scan = now + 0.3
        row = {}
        for pid in self.pids:
            stat = read(Path(f'/proc/{pid}/stat'))
            if not stat:
                continue
            fields = stat.rsplit(b')', 1)[1].split()
            if fields[0] == b'Z':
                continue
            ticks = int(fields[11]) + int(fields[12])     # utime, stime
            status = read(Path(f'/proc/{pid}/status')).decode(errors='replace')
            rss = re.search(r'VmRSS:\s+(\d+)', status)
            hwm = re.search(r'VmHWM:\s+(\d+)', status)
            row[pid] = (ticks, int(rss.group(1)) if rss else 0, int(hwm.group(1)) if hwm else 0)
        busy, steal = machine_ticks()
        row['_machine'] = (busy, 0, 0)
        row['_steal'] = (steal, 0, 0)
        row['_self'] = (self_ticks(), 0, 0)
        self.samples.append((now, row))

    def alive_until(self, label: str) -> float | None:
        pids = {p for p, n in self.pids.items() if n == label}
        ts = [t for t, row in self.samples if pids & set(row)]
        return ts[-1] if ts else None

    def all_alive_until(self) -> float | None:
        """The last sample at which every expected process was running (at the end
        run_mission stops them all at once, and they exit in any order)."""
        ts = [t for t, row in self.samples
              if self.expected <= {self.pids[p] for p in row if p in self.pids}]
        return ts[-1] if ts else None

    def usage(self, t_from: float, t_to: float) -> dict:
        """label -> {'cpu_pct', 'rss_mb', 'hwm_mb'} over [t_from, t_to]."""
        rows = [(t, r) for t, r in self.samples if t_from <= t <= t_to]
        if len(rows) < 2:
            return {}
        (ta, a), (tb, b) = rows[0], rows[-1]
        out = {}
        for pid, label in self.pids.items():
            if pid not in a or pid not in b:
                continue
            rss = max(r[pid][1] for _, r in rows if pid in r)
            name = label if label not in out else f'{label}:{pid}'
            out[name] = {'cpu_pct': 100.0 * (b[pid][0] - a[pid][0]) / CLK_TCK / (tb - ta),
                         'rss_mb': rss / 1024.0, 'hwm_mb': b[pid][2] / 1024.0}
        return out

    def background(self, t_from: float, t_to: float) -> dict:
        """Machine busy % (of one core) over the window, what processes other than
        this run's and this script used of it, and the hypervisor's steal time."""
        rows = [(t, r) for t, r in self.samples if t_from <= t <= t_to]
        if len(rows) < 2:
            return {}
        (ta, a), (tb, b) = rows[0], rows[-1]
        pct = {k: 100.0 * (b[k][0] - a[k][0]) / CLK_TCK / (tb - ta)
               for k in ('_machine', '_steal', '_self')}
        run = sum(v['cpu_pct'] for v in self.usage(t_from, t_to).values())
        return {'machine_pct': pct['_machine'], 'steal_pct': pct['_steal'],
                'bench_script_pct': pct['_self'],
                'others_pct': max(0.0, pct['_machine'] - pct['_self'] - run)}


# ----------------------------------------------------------------- one run
def fly(out: Path, domain: int, *extra: str, bag: bool = True, timeout: float = 300.0,
        mission: Path | None = None, abort_behind: float = 0.0,
        with_metrics: bool = True) -> dict:
    """Run run_mission.py once; return what was measured."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from utm_auv_msgs.msg import FinCommand
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(SCRIPTS / 'run_mission.py'), '--no-figures', '--output',
           str(out / 'run'), '--domain-id', str(domain), '--progress-every', '1000', *extra]
    if not bag:
        cmd.append('--no-bag')
    if mission is not None:
        cmd += ['--mission', str(mission)]
    expected = {'run_mission', 'plant', 'speed', 'heading', 'depth', 'mission'} | (
        {'recorder'} if bag else set())
    sampler = Sampler(domain, expected)
    probe = Probe(domain, 'bench_graph_probe')
    first = {}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

    def on_rudder(msg):
        if 'rudder' not in first:
            first['rudder'] = time.monotonic()

    plant_lag = [0.0]        # the plant's largest command lag so far, from its status

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name.endswith('plant: status'):
                for kv in status.values:
                    if kv.key == 'largest_command_lag_s':
                        plant_lag[0] = max(plant_lag[0], float(kv.value))

    subscribed = False
    # run_mission in its own session, SIGINT then SIGKILL after 15 s when stopped early.
    group = ProcessGroup(out, ros_env(domain), stop_timeout=15.0)
    t_launch_wall = time.time()
    t_launch = time.monotonic()
    proc = group.spawn('run_mission', cmd, log=out / 'run_mission.out')
    leftovers = []
    aborted = False
    if abort_behind:
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos)
    try:
        next_sample = t_launch
        while proc.poll() is None:
            now = time.monotonic()
            if now - t_launch > timeout:
                raise TimeoutError(f'run_mission did not finish within {timeout:g} s')
            if abort_behind and plant_lag[0] >= abort_behind:
                # The plant's status (every 1 s of plant time) gives its largest command
                # lag; once one lags by more than a 0.25 s wall-clock stall would explain,
                # the graph is falling behind for good: stop early.
                aborted = True
                sampler.sample(now)
                break
            if not subscribed and (not bag or probe.node.count_subscribers('/auv/cmd/rudder') >= 1):
                probe.node.create_subscription(FinCommand, '/auv/cmd/rudder', on_rudder, qos)
                subscribed = True
            if now >= next_sample:
                sampler.sample(now)
                next_sample = now + 0.25
            probe.spin_once(0.02)
        sampler.sample(time.monotonic())
    finally:
        group.stop()
        leftovers = kill_leftovers(domain)
        probe.close()
    text = group.log('run_mission')
    summary = run_summary(out / 'run')
    result = {'returncode': proc.returncode, 'leftover_processes': leftovers,
              'completed': summary.get('result') == 'completed' and not aborted,
              'aborted_falling_behind': aborted}
    # The plant's own summary file (schema utm_auv.plant_summary; run_mission passes
    # summary_file): times *_unix_s are wall clock, made relative to the launch.
    try:
        plant = json.loads(read(out / 'run' / 'plant_summary.json'))
    except ValueError:
        plant = {}
    run = plant.get('run') or {}
    if run.get('wall_time_s'):
        result.update(sim_s=run['sim_time_s'], wall_s=run['wall_time_s'],
                      speed=run['sim_time_s'] / run['wall_time_s'])
    result['max_command_lag_s'] = run.get('largest_command_lag_s')
    result['lockstep_timeouts'] = sum((run.get('lockstep_timeouts') or {}).values())
    result['overruns'] = run.get('overruns')

    def since_launch(key):
        return plant[key] - t_launch_wall if plant.get(key) is not None else None
    result['plant_up_s'] = since_launch('node_up_unix_s')
    result['clock_started_s'] = since_launch('clock_started_unix_s')
    result['duration_reached_s'] = since_launch('ended_unix_s') \
        if plant.get('ended') == 'duration' else None
    result['first_rudder_s'] = first['rudder'] - t_launch if 'rudder' in first else None
    result['run_mission_wall_s'] = summary.get('wall_time_s')
    plant_alive = sampler.alive_until('plant')
    result['plant_alive_until_s'] = plant_alive - t_launch if plant_alive else None
    # CPU window: first command to the plant's last instant (lockstep: 'duration
    # reached'; the plant then waits for acknowledgements before it exits) or to the
    # last sample with every process of the run still running.
    t_end = sampler.all_alive_until()
    if result['duration_reached_s'] is not None:
        t_end = min(t_end or 1e300, t_launch + result['duration_reached_s'])
    if 'rudder' in first and t_end is not None:
        result['usage'] = sampler.usage(first['rudder'], t_end)
        result['usage_window_s'] = t_end - first['rudder']
        result['background'] = sampler.background(first['rudder'], t_end)
    result['processes'] = {str(pid): label for pid, label in sampler.pids.items()}
    if bag and (out / 'run' / 'bag' / 'metadata.yaml').exists():
        if with_metrics and not aborted:
            result['step_metrics'] = step_metrics_of(out / 'run' / 'bag')
        if '--free-run' in extra:
            result['bag_command_lag_s'] = command_lags_from_bag(out / 'run' / 'bag')
    if not aborted and (proc.returncode != 0 or not result['completed']):
        result['error'] = text[-2000:]
    return result


def run_summary(run: Path) -> dict:
    """run_mission's <output>/run.json once it has finished ({} otherwise)."""
    try:
        doc = json.loads((run / 'run.json').read_text())
    except (OSError, ValueError):
        return {}
    return doc if doc.get('state') == 'finished' else {}


def command_lags_from_bag(bag: Path) -> dict:
    """Lag of every command at the recorder, sim time: log time (the recorder's /clock
    at receipt) - header stamp (the sample it was computed from); p50/p99/max in s."""
    import numpy as np
    import mission_report
    from rosbags.highlevel import AnyReader
    lags = []
    try:
        with AnyReader([bag], default_typestore=mission_report.typestore()) as reader:
            conns = [c for c in reader.connections if c.topic.startswith('/auv/cmd/')]
            for conn, t_log, data in reader.messages(connections=conns):
                st = reader.deserialize(data, conn.msgtype).header.stamp
                lags.append((t_log - (st.sec * 1_000_000_000 + st.nanosec)) * 1e-9)
    except Exception as exc:     # a bag cut short: report what there is
        return {'error': str(exc), 'n': len(lags)}
    if not lags:
        return {'n': 0}
    v = np.asarray(lags)
    return {'n': len(v), 'p50': float(np.percentile(v, 50)), 'p99': float(np.percentile(v, 99)),
            'max': float(v.max())}


def step_metrics_of(bag: Path) -> dict:
    import mission_report
    out = {}
    for key, (m, unit) in mission_report.manoeuvre_metrics(mission_report.read_bag(bag)).items():
        out[key] = {'unit': unit, 'rise_s': m.rise_time, 'overshoot': m.overshoot,
                    'settling_s': m.settling_time, 'settling_abs_s': m.settling_time_absolute,
                    'steady_state_error': m.steady_state_error}
    return out


# ----------------------------------------------------------------- reporting
def spread(values):
    return [min(values), max(values)] if values else None


def metric(name, unit, values, target=None, op=None, note=''):
    values = [v for v in values if v is not None]
    med = statistics.median(values) if values else None
    met = None
    if target is not None and med is not None:
        met = med >= target if op == '>=' else med <= target
    return {'benchmark': 'graph', 'metric': name, 'unit': unit, 'median': med,
            'spread': spread(values), 'n': len(values), 'samples': values,
            'target': f'{op} {target:g}' if target is not None else None,
            'target_op': op, 'target_value': target, 'met': met, 'note': note}


def fmt(v, nd=2):
    return '-' if v is None else f'{v:.{nd}f}'


def print_metrics(metrics):
    print(f"\n{'metric':<52}{'median':>10}{'spread':>20}{'target':>10}{'met':>6}")
    for m in metrics:
        sp = m['spread']
        sp = f'{sp[0]:.2f}..{sp[1]:.2f}' if sp and len(m['samples']) > 1 else '-'
        met = '-' if m['met'] is None else ('yes' if m['met'] else 'NO')
        print(f"{m['metric'] + ' [' + m['unit'] + ']':<52}{fmt(m['median']):>10}{sp:>20}"
              f"{m['target'] or '-':>10}{met:>6}")


def usage_table(title, usages):
    """Median over runs of each process's CPU % and largest RSS."""
    labels = []
    for u in usages:
        labels += [k for k in u if k not in labels]
    print(f"\n{title}\n{'process':<14}{'CPU % of a core':>16}{'RSS MB':>9}{'HWM MB':>9}")
    table = {}
    for label in labels:
        rows = [u[label] for u in usages if label in u]
        table[label] = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        t = table[label]
        print(f"{label:<14}{t['cpu_pct']:>16.1f}{t['rss_mb']:>9.1f}{t['hwm_mb']:>9.1f}")
    graph = [sum(v['cpu_pct'] for k, v in u.items() if k.split(':')[0] in GRAPH_NODES)
             for u in usages]
    everything = [sum(v['cpu_pct'] for v in u.values()) for u in usages]
    rss = [sum(v['rss_mb'] for v in u.values()) for u in usages]
    graph_rss = [sum(v['rss_mb'] for k, v in u.items() if k.split(':')[0] in GRAPH_NODES)
                 for u in usages]
    print(f"{'graph nodes':<14}{statistics.median(graph):>16.1f}"
          f"{statistics.median(graph_rss):>9.1f}")
    print(f"{'+ run_mission':<14}{statistics.median(everything):>16.1f}"
          f"{statistics.median(rss):>9.1f}")
    return table, graph, everything


# ----------------------------------------------------------------- main
def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='lockstep runs with and without bag')
    ap.add_argument('--factors', default='5,10,20', help='free-run factors, comma separated')
    ap.add_argument('--lag-limit', type=float, default=0.2, help='kept up: largest lag below, s')
    ap.add_argument('--full-free-runs', action='store_true',
                    help='fly every free run to the end, also once the plant warns that the '
                         'graph falls behind (default: stop it there, it did not keep up)')
    ap.add_argument('--rt-seconds', type=float, default=30.0, help='real-time mission length')
    ap.add_argument('--quick', action='store_true',
                    help='1 lockstep run each, free-run factors 5,10, 15 s real-time mission')
    ap.add_argument('--skip', default='', help='comma separated parts to skip: a,b,d')
    ap.add_argument('--keep', action='store_true', help='keep the run folders (bags, logs)')
    ap.add_argument('--wait-quiet', type=float, default=0.0, metavar='S',
                    help='before each run wait up to S s for the machine to be idle '
                         '(< 25 %% of a core busy): for shared machines')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/graph.json')
    args = ap.parse_args(argv)
    if args.quick:
        args.runs, args.factors, args.rt_seconds = 1, '5,10', 15.0
    factors = [float(f) for f in args.factors.split(',') if f.strip()]
    skip = set(args.skip.split(','))
    signal.signal(signal.SIGTERM, _interrupt)
    work = Path(tempfile.mkdtemp(prefix='bench_graph_'))
    used: set = set()
    runs = {'lockstep_bag': [], 'lockstep_nobag': [], 'free_run': {}, 'realtime': None}
    t0 = time.monotonic()
    load0 = os.getloadavg()

    def run(tag, *extra, **kw):
        busy = wait_quiet(args.wait_quiet)
        if busy is not None:
            print(f'[bench_graph] machine busy {busy:.0f} % of a core before {tag}', flush=True)
        d = free_domain(used, DOMAINS)
        print(f'[bench_graph] {tag} (domain {d}) ...', end=' ', flush=True)
        try:
            r = fly(work / tag, d, *extra, **kw)
        except (TimeoutError, RuntimeError, OSError) as exc:
            r = {'error': f'{type(exc).__name__}: {exc}', 'completed': False,
                 'leftover_processes': [], 'lag_warnings': 0}
            print(f'failed: {r["error"]}', end='; ')
        r['domain'] = d
        print(f"speed {fmt(r.get('speed'), 1)}x, first rudder {fmt(r.get('first_rudder_s'))} s, "
              f"lag {fmt(r.get('max_command_lag_s'), 3)} s, "
              f"{'completed' if r['completed'] else 'NOT completed'}, "
              f"other processes {fmt(r.get('background', {}).get('others_pct'), 0)} % CPU, "
              f"steal {fmt(r.get('background', {}).get('steal_pct'), 0)} %"
              + (', stopped: falling behind' if r.get('aborted_falling_behind') else '')
              + (f", leftovers {r['leftover_processes']}" if r['leftover_processes'] else ''),
              flush=True)
        return r

    try:
        if 'a' not in skip:
            for i in range(args.runs):
                runs['lockstep_bag'].append(run(f'lockstep_bag_{i}', with_metrics=i == 0))
                runs['lockstep_nobag'].append(run(f'lockstep_nobag_{i}', bag=False))
        if 'b' not in skip:
            for f in factors:
                runs['free_run'][f'{f:g}'] = run(f'free_{f:g}', '--free-run', '--factor', f'{f:g}',
                                                 timeout=350.0 / f + 120.0,
                                                 abort_behind=0.0 if args.full_free_runs
                                                 else max(1.0, 0.25 * f))
        if 'd' not in skip:
            mission = work / 'rt.yaml'
            mission.write_text(RT_MISSION.replace('30}', f'{args.rt_seconds:g}}}'))
            runs['realtime'] = run('realtime', '--real-time', mission=mission,
                                   timeout=args.rt_seconds + 120.0)
    except KeyboardInterrupt:
        print('\n[bench_graph] interrupted; processes stopped')
        return 130
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f'[bench_graph] run folders kept in {work}')

    metrics = []
    bag_runs, nobag_runs = runs['lockstep_bag'], runs['lockstep_nobag']
    lock_speed = [r.get('speed') for r in bag_runs if r['completed']]
    if bag_runs:
        metrics.append(metric('lockstep speed, with bag', 'x', lock_speed, 25, '>=',
                              'sim s per wall s, clock start to end (plant log)'))
        metrics.append(metric('lockstep speed, --no-bag', 'x',
                              [r.get('speed') for r in nobag_runs if r['completed']], 40, '>='))
        metrics.append(metric('start-up to first rudder cmd, with bag', 's',
                              [r.get('first_rudder_s') for r in bag_runs], 3, '<='))
        metrics.append(metric('start-up to first rudder cmd, --no-bag', 's',
                              [r.get('first_rudder_s') for r in nobag_runs], 3, '<='))
        for tag, rs in (('with bag', bag_runs), ('--no-bag', nobag_runs)):
            metrics.append(metric(f'start-up: launch to plant node up, {tag}', 's',
                                  [r.get('plant_up_s') for r in rs]))
            metrics.append(metric(f'start-up: plant up to clock start, {tag}', 's',
                                  [r['clock_started_s'] - r['plant_up_s'] for r in rs
                                   if None not in (r.get('clock_started_s'), r.get('plant_up_s'))]))
        metrics.append(metric('plant exit after its last instant (flush)', 's',
                              [r['plant_alive_until_s'] - r['duration_reached_s']
                               for r in bag_runs + nobag_runs
                               if None not in (r.get('plant_alive_until_s'),
                                               r.get('duration_reached_s'))]))
    free = runs['free_run']
    reference = next((r['step_metrics'] for r in bag_runs if r.get('step_metrics')), None)
    if free:
        print(f"\nfree running (kept up: largest command lag < {args.lag_limit:g} s sim time)")
        print(f"{'factor':>7}{'achieved':>10}{'max lag s':>11}{'bag lag p50/p99/max s':>24}"
              f"{'kept up':>9}{'CPU %':>7}  step metrics minus lockstep's (rise s / overshoot / "
              f"settling s / steady-state error)")
        for f, r in free.items():
            lag = r.get('max_command_lag_s')
            r['kept_up'] = bool(r['completed'] and lag is not None and lag < args.lag_limit)
            deltas = []
            for key, m in (r.get('step_metrics') or {}).items():
                ref = (reference or {}).get(key)
                if ref:
                    d = {k: (m[k] - ref[k]) if None not in (m[k], ref[k]) else None
                         for k in ('rise_s', 'overshoot', 'settling_s', 'steady_state_error')}
                    r.setdefault('step_metrics_delta', {})[key] = d
                    deltas.append(f"{key}: {fmt(d['rise_s'])} / {fmt(d['overshoot'], 3)} / "
                                  f"{fmt(d['settling_s'])} / {fmt(d['steady_state_error'], 4)}")
            cpu = sum(v['cpu_pct'] for v in r['usage'].values()) if r.get('usage') else None
            bl = r.get('bag_command_lag_s') or {}
            bls = f"{fmt(bl.get('p50'), 3)}/{fmt(bl.get('p99'), 3)}/{fmt(bl.get('max'), 2)}"
            print(f"{f:>7}{fmt(r.get('speed'), 1):>10}{fmt(lag, 3):>11}{bls:>24}"
                  f"{'yes' if r['kept_up'] else 'NO':>9}{fmt(cpu, 0):>7}  "
                  + ('; '.join(deltas) or ('stopped early: falling behind'
                                           if r.get('aborted_falling_behind') else '-')))
        ok = [float(f) for f, r in free.items() if r['kept_up']]
        best = max(ok) if ok else None
        metrics.append(metric('highest free-run factor, largest lag < 0.2 s', 'x',
                              [best] if best else [], note=f'tried {list(free)}'))
        ratio = (statistics.median(lock_speed) / best) if best and lock_speed else None
        metrics.append(metric('lockstep speed / that factor', '-', [ratio] if ratio else []))
        ok99 = [float(f) for f, r in free.items() if r['completed']
                and (r.get('bag_command_lag_s') or {}).get('p99', 1e9) < args.lag_limit]
        best99 = max(ok99) if ok99 else None
        metrics.append(metric('highest free-run factor, bag lag p99 < 0.2 s', 'x',
                              [best99] if best99 else [], note='robust to one stall'))
        if best99 and lock_speed:
            metrics.append(metric('lockstep speed / that factor (p99)', '-',
                                  [statistics.median(lock_speed) / best99]))
    all_runs = (bag_runs + nobag_runs + list(free.values())
                + ([runs['realtime']] if runs['realtime'] else []))
    metrics.append(metric('CPU of other processes during the runs', '% core',
                          [r.get('background', {}).get('others_pct') for r in all_runs],
                          note='machine busy minus this run and this script; not part of '
                               'any target: high values mean the numbers above are disturbed'))
    metrics.append(metric('CPU steal (hypervisor) during the runs', '% core',
                          [r.get('background', {}).get('steal_pct') for r in all_runs]))
    tables = {}
    if bag_runs:
        u = [r['usage'] for r in bag_runs if r.get('usage')]
        if u:
            tables['lockstep_bag'], graph, everything = usage_table(
                'lockstep, with bag: CPU from first command to the last instant '
                '(median of runs)', u)
            metrics.append(metric('CPU lockstep, graph nodes (with bag)', '% core', graph))
            metrics.append(metric('CPU lockstep, graph + run_mission', '% core', everything))
        u = [r['usage'] for r in nobag_runs if r.get('usage')]
        if u:
            tables['lockstep_nobag'], graph, _ = usage_table('lockstep, --no-bag', u)
            metrics.append(metric('CPU lockstep, graph nodes (--no-bag)', '% core', graph))
    rt = runs['realtime']
    if rt and rt.get('usage'):
        tables['realtime'], graph, everything = usage_table(
            f'--real-time, {args.rt_seconds:g} s mission, with bag: CPU from first command '
            'to the end of the mission', [rt['usage']])
        metrics.append(metric('CPU real time, graph nodes (with bag)', '% core', graph, 30, '<='))
        metrics.append(metric('CPU real time, graph + run_mission', '% core', everything, 30, '<='))
        metrics.append(metric('RSS real time, graph nodes total', 'MB', [sum(
            v['rss_mb'] for k, v in rt['usage'].items() if k.split(':')[0] in GRAPH_NODES)]))
    print_metrics(metrics)
    others = [r.get('background', {}).get('others_pct') for r in all_runs]
    others = [o for o in others if o is not None]
    if others and statistics.median(others) > 25:
        print(f'WARNING: other processes used {statistics.median(others):.0f} % of a core '
              '(median over the runs): the numbers above are disturbed')
    result = {'benchmark': 'graph', 'metrics': metrics, 'usage_tables': tables, 'runs': runs,
              'measured_utc': measured_utc(),
              'settings': vars(args) | {'json': str(args.json)},
              'total_wall_s': time.monotonic() - t0, 'loadavg_start': load0,
              'loadavg_end': os.getloadavg(), 'python': platform.python_version(),
              'machine': platform.machine(), 'cpus': os.cpu_count(),
              'time': time.strftime('%Y-%m-%d %H:%M:%S')}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=str))
    print(f'wrote {args.json} ({time.monotonic() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
