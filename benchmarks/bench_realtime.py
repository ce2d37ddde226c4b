#!/usr/bin/env python3
"""Benchmark: latency and jitter of the node graph in real time, each next to a bare
rclpy baseline measured in the same run.

    ./auv exec python benchmarks/bench_realtime.py [--seconds 60] [--quick]

Four phases, one after the other, each in its own ROS_DOMAIN_ID (175-199, one no
process uses) with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; every process started is
stopped (process groups), also on errors and Ctrl-C.

1. latency baseline: this process (A) publishes a utm_auv_msgs/FinCommand stamped with
   the wall clock at --ping-rate-hz from a main loop (like the plant's); a second
   process (B, `--role echo`) echoes it on another topic keeping A's stamp, with
   angle = its own relay time - the stamp (ns). A gets, per message, the round trip
   (receipt - stamp), hop A->B (angle) and hop B->A (receipt - stamp - angle). The
   one-way baseline is hop B->A: one message from a process that has just received one
   (as a controller does) to a subscriber in this process. The command path of the
   graph is two such hops (plant -> controller -> here) plus the controller's work and
   the plant's pacing, which is why its target is 2x the one-way p99.
2. graph latency: plant (time_mode realtime, 100 Hz, 10 Hz sensors), speed, heading and
   depth controllers and mission node (paper mission) for --seconds; for every command
   on cmd/{propeller,rudder,stern_plane} the delay from its header stamp (the stamp of
   the sensor sample it was computed from, on the plant's wall clock) to its receipt
   here. Also the compass samples' stamp-to-receipt (plant pacing + one hop). The first
   --warmup seconds of stamps are left out.
3. jitter baseline: a bare rclpy 50 Hz timer (create_timer, `--role timer-pub`) in its
   own process publishing CompassHeading; deviation |dt - 20 ms| of the inter-arrival
   times at a subscriber here.
4. plant jitter: the plant alone, realtime, integration_rate_hz 100, compass and gyro at
   50 Hz; the same measurement on sensors/compass.

All QoS RELIABLE, VOLATILE, KEEP_LAST 100; every process (also this one) spins a
persistent EventsExecutor with spin_once. p50/p99 are over the whole sample; the spread
is the range of the same percentile over the sample's four quarters.
Targets (issue 18): latency p50 <= 2.5x and p99 <= 2x the baseline one-way p50 and p99; jitter p50 <= 0.1 ms,
p99 <= 2x baseline p99. Prints tables and writes benchmarks/results/realtime.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import sys
import time
from pathlib import Path

import _machine
from _machine import ROOT, CLK_TCK, Probe, free_domain, machine_ticks, measured_utc, read, \
    wait_quiet

_machine.ros_benchmark()
from process_group import ProcessGroup  # noqa: E402

DOMAINS = range(175, 200)
NS = '/auv'
# Plant topics and their subscribers in the graph (as run_mission.py's CONSUMERS).
CONSUMERS = {'sensors/compass': 2, 'sensors/gyro': 3, 'sensors/inclinometer': 2,
             'sensors/pressure': 2, 'sensors/dvl': 2}
COMMANDS = ('propeller', 'rudder', 'stern_plane')




def qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def set_stamp(msg, t_ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


# ----------------------------------------------------------------- helper roles
def _role_main(setup):
    """Run a helper node: persistent EventsExecutor, spin_once loop, until SIGINT."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    rclpy.init()
    node = rclpy.create_node(f'bench_{setup.__name__}')
    try:
        setup(node)
        executor = EventsExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def echo(node):
    """B: ping -> pong, A's stamp kept, angle = relay time - stamp (ns)."""
    from utm_auv_msgs.msg import FinCommand
    pub = node.create_publisher(FinCommand, '/bench/pong', qos())

    def on_ping(msg):
        t = time.time_ns()
        out = FinCommand(angle=float(t - stamp_ns(msg)))
        out.header.stamp = msg.header.stamp
        pub.publish(out)

    node.create_subscription(FinCommand, '/bench/ping', on_ping, qos())


def timer_pub(node, rate_hz: float = 50.0):
    """A bare rclpy timer publishing stamped CompassHeading messages."""
    from utm_auv_msgs.msg import CompassHeading
    pub = node.create_publisher(CompassHeading, '/bench/compass', qos())

    def on_timer():
        pub.publish(set_stamp(CompassHeading(heading=0.0, magnetic=True), time.time_ns()))

    node.create_timer(1.0 / rate_hz, on_timer)


# ----------------------------------------------------------------- processes

def plant_summary(path: Path) -> dict:
    """The plant's own summary of its run (its summary_file: schema utm_auv.plant_summary,
    the "run" values), {} when it wrote none."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return doc.get('run') or {}


class Processes(ProcessGroup):
    """Child processes of one phase on one domain (scripts/process_group.py: each in its
    own session with its log, SIGINT then SIGKILL after 10 s on stop)."""

    def __init__(self, domain: int, log_dir: Path):
        super().__init__(log_dir, dict(os.environ, ROS_DOMAIN_ID=str(domain),
                                       PYTHONUNBUFFERED='1',
                                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))

    def script(self, name: str, script: str, *args: str):
        self.start(name, script, '--ros-args', '-r', f'__ns:={NS}', *args)

    def role(self, name: str, role: str, *args: str):
        self.spawn(name, [sys.executable, Path(__file__).resolve(), '--role', role, *args])

    def dead(self) -> dict:
        return self.exited()


def _ticks(pid) -> int | None:
    stat = read(Path(f'/proc/{pid}/stat'))
    if not stat:
        return None
    f = stat.rsplit(b')', 1)[1].split()
    return int(f[11]) + int(f[12])


class CpuWindow:
    """CPU (% of one core) of the phase's processes, of this script and of the rest of
    the machine between start() and stop()."""

    def __init__(self, procs: 'Processes'):
        self.procs = procs

    def _snap(self):
        pids = {n: p.pid for n, p in self.procs.procs.items()}
        return (time.monotonic(), machine_ticks(), _ticks(os.getpid()),
                {n: _ticks(pid) for n, pid in pids.items()})

    def start(self):
        self.a = self._snap()

    def stop(self) -> dict:
        b = self._snap()
        a = self.a
        dt = b[0] - a[0]

        def pct(x, y):
            return None if x is None or y is None else 100.0 * (y - x) / CLK_TCK / dt
        nodes = {n: pct(a[3].get(n), b[3][n]) for n in b[3]}
        mine = sum(v for v in nodes.values() if v is not None)
        machine, steal = pct(a[1][0], b[1][0]), pct(a[1][1], b[1][1])
        me = pct(a[2], b[2])
        return {'window_s': dt, 'nodes_pct': nodes, 'nodes_total_pct': mine,
                'bench_script_pct': me, 'machine_pct': machine, 'steal_pct': steal,
                'others_pct': max(0.0, machine - me - mine)}


# ----------------------------------------------------------------- statistics
def percentiles(values_ms, quarters=True) -> dict:
    import numpy as np
    v = np.asarray(values_ms, dtype=float)
    if len(v) == 0:
        return {'n': 0, 'p50': None, 'p99': None, 'max': None, 'spread_p50': None,
                'spread_p99': None}
    out = {'n': int(len(v)), 'p50': float(np.percentile(v, 50)),
           'p99': float(np.percentile(v, 99)), 'max': float(v.max()),
           'mean': float(v.mean())}
    parts = [p for p in np.array_split(v, 4) if len(p)] if quarters else []
    out['spread_p50'] = [float(min(np.percentile(p, 50) for p in parts)),
                         float(max(np.percentile(p, 50) for p in parts))] if parts else None
    out['spread_p99'] = [float(min(np.percentile(p, 99) for p in parts)),
                         float(max(np.percentile(p, 99) for p in parts))] if parts else None
    return out


def jitter_of(recv_ns: list, period_ms: float) -> tuple:
    """|inter-arrival - period| in ms, and the inter-arrival times."""
    dt = [(b - a) * 1e-6 for a, b in zip(recv_ns, recv_ns[1:])]
    return [abs(d - period_ms) for d in dt], dt


# ----------------------------------------------------------------- phases
def phase_ping(domain, work, seconds, rate_hz, warmup):
    from utm_auv_msgs.msg import FinCommand
    procs = Processes(domain, work / 'ping')
    probe = Probe(domain, 'bench_ping')
    got = []     # (recv_ns, stamp_ns, a_to_b_ns)
    try:
        procs.role('echo', 'echo')
        pub = probe.node.create_publisher(FinCommand, '/bench/ping', qos())
        probe.node.create_subscription(
            FinCommand, '/bench/pong',
            lambda m: got.append((time.time_ns(), stamp_ns(m), int(m.angle))), qos())
        if not probe.spin(30.0, lambda: pub.get_subscription_count() >= 1
                          and probe.node.count_publishers('/bench/pong') >= 1):
            raise RuntimeError(f'echo process not discovered: {procs.log("echo")[-500:]}')
        probe.spin(0.5)
        period = 1.0 / rate_hz
        cpu = CpuWindow(procs)
        cpu.start()
        t_start = time.monotonic()
        next_tick = t_start
        sent = 0
        executor = probe.executor
        while True:
            now = time.monotonic()
            if now - t_start >= warmup + seconds:
                break
            if now >= next_tick:
                pub.publish(set_stamp(FinCommand(angle=0.0), time.time_ns()))
                sent += 1
                next_tick = max(next_tick + period, now)
            executor.spin_once(timeout_sec=max(0.0, next_tick - time.monotonic()))
        probe.spin(0.5)
        usage = cpu.stop()
    finally:
        procs.stop()
        probe.close()
    t0 = got[0][1] + int(warmup * 1e9) if got else 0
    got = [g for g in got if g[1] >= t0]
    rtt = [(r - s) * 1e-6 for r, s, _ in got]
    a_to_b = [ab * 1e-6 for _, _, ab in got]
    b_to_a = [(r - s - ab) * 1e-6 for r, s, ab in got]
    return {'sent': sent, 'received_after_warmup': len(got), 'rate_hz': rate_hz, 'cpu': usage,
            'one_way_b_to_a_ms': percentiles(b_to_a), 'one_way_a_to_b_ms': percentiles(a_to_b),
            'round_trip_ms': percentiles(rtt), 'half_round_trip_ms': percentiles(
                [x / 2 for x in rtt])}


def phase_graph(domain, work, seconds, warmup, sensor_probe=True):
    from utm_auv_msgs.msg import CompassHeading, FinCommand, PropellerCommand
    procs = Processes(domain, work / 'graph')
    probe = Probe(domain, 'bench_latency_probe')
    got = {c: [] for c in COMMANDS}
    compass = []
    try:
        for loop in ('speed', 'heading', 'depth'):
            procs.script(loop, f'{loop}_controller.py')
        procs.script('mission', 'mission.py')
        for c in COMMANDS:
            probe.node.create_subscription(
                PropellerCommand if c == 'propeller' else FinCommand, f'{NS}/cmd/{c}',
                lambda m, c=c: got[c].append((time.time_ns(), stamp_ns(m))), qos())
        consumers = dict(CONSUMERS)
        if sensor_probe:
            probe.node.create_subscription(
                CompassHeading, f'{NS}/sensors/compass',
                lambda m: compass.append((time.time_ns(), stamp_ns(m))), qos())
            consumers['sensors/compass'] += 1
        ready = probe.spin(60.0, lambda: procs.dead() or all(
            probe.node.count_publishers(f'{NS}/cmd/{c}') >= 1 for c in COMMANDS))
        if not ready or procs.dead():
            raise RuntimeError(f'controllers did not come up: {procs.dead()}')
        probe.spin(1.0)       # let the command subscriptions match
        wait_for = [a for t, n in consumers.items()
                    for a in ('-p', f'wait_for_subscribers.{t.replace("/", ".")}:={n}')]
        procs.script('plant', 'plant.py', '-p', 'time_mode:=realtime',
                     '-p', f'duration_s:={warmup + seconds + 0.5}', *wait_for,
                     '-p', f'summary_file:={work / "graph" / "plant_summary.json"}')
        if not probe.spin(60.0, lambda: procs.dead() or any(got.values())):
            raise RuntimeError('no command within 60 s of starting the plant:\n'
                               + procs.log('plant')[-1000:])
        cpu = CpuWindow(procs)
        cpu.start()
        end = time.monotonic() + warmup + seconds
        probe.spin(warmup + seconds, lambda: 'plant' in procs.dead())
        usage = cpu.stop()
        probe.spin(max(0.0, end - time.monotonic()) + 30.0, lambda: 'plant' in procs.dead())
        probe.spin(0.3)
        dead = {n: c for n, c in procs.dead().items() if c != 0}
        if dead:
            raise RuntimeError(f'processes failed: {dead}\n' + procs.log('plant')[-1000:])
    finally:
        procs.stop()
        probe.close()
    plant = plant_summary(work / 'graph' / 'plant_summary.json')
    first = min(s for v in got.values() for _, s in v)
    t0 = first + int(warmup * 1e9)
    lat = {c: [(r - s) * 1e-6 for r, s in v if s >= t0] for c, v in got.items()}
    instants = {s for v in got.values() for _, s in v if s >= t0}
    return {
        'cpu': usage,
        'all_ms': percentiles([x for c in COMMANDS for x in lat[c]]),
        'per_channel_ms': {c: percentiles(lat[c]) for c in COMMANDS},
        'counts': {c: len(lat[c]) for c in COMMANDS}, 'instants': len(instants),
        'compass_stamp_to_receipt_ms': percentiles(
            [(r - s) * 1e-6 for r, s in compass if s >= t0]),
        'plant_largest_command_lag_s': plant.get('largest_command_lag_s'),
        'plant_summary': plant,
        'commands_before_warmup_max_ms': max(
            [(r - s) * 1e-6 for v in got.values() for r, s in v if s < t0], default=None)}


def _measure_arrivals(probe, topic, msg_type, seconds, procs, name, until_first=60.0):
    recv = []
    probe.node.create_subscription(
        msg_type, topic, lambda m: recv.append((time.monotonic_ns(), stamp_ns(m))), qos())
    if not probe.spin(until_first, lambda: len(recv) > 0 or procs.dead()) or not recv:
        raise RuntimeError(f'nothing received on {topic}; {name} exited: {procs.dead()}\n'
                           + procs.log(name)[-1500:])
    cpu = CpuWindow(procs)
    cpu.start()
    probe.spin(seconds)
    return recv, cpu.stop()


def phase_timer(domain, work, seconds, warmup, rate_hz):
    from utm_auv_msgs.msg import CompassHeading
    procs = Processes(domain, work / 'timer')
    probe = Probe(domain, 'bench_jitter_probe')
    try:
        procs.role('timer', 'timer-pub', '--rate', f'{rate_hz:g}')
        recv, usage = _measure_arrivals(probe, '/bench/compass', CompassHeading,
                                        warmup + seconds, procs, 'timer')
    finally:
        procs.stop()
        probe.close()
    return _jitter_result(recv, warmup, 1000.0 / rate_hz) | {'cpu': usage}


def phase_plant_jitter(domain, work, seconds, warmup, rate_hz):
    from utm_auv_msgs.msg import CompassHeading
    procs = Processes(domain, work / 'plant_jitter')
    probe = Probe(domain, 'bench_jitter_probe')
    try:
        procs.script('plant', 'plant.py', '-p', 'time_mode:=realtime',
                     '-p', 'integration_rate_hz:=100.0',
                     '-p', f'compass_rate_hz:={float(rate_hz)!r}',
                     '-p', f'gyro_rate_hz:={float(rate_hz)!r}',
                     '-p', f'duration_s:={float(warmup + seconds + 2)!r}',
                     '-p', 'wait_for_subscribers.sensors.compass:=1',
                     '-p', f'summary_file:={work / "plant_jitter" / "plant_summary.json"}')
        recv, usage = _measure_arrivals(probe, f'{NS}/sensors/compass', CompassHeading,
                                        warmup + seconds, procs, 'plant')
    finally:
        procs.stop()
        probe.close()
    out = _jitter_result(recv, warmup, 1000.0 / rate_hz) | {'cpu': usage}
    out['plant_summary'] = plant_summary(work / 'plant_jitter' / 'plant_summary.json')
    return out


def _jitter_result(recv, warmup, period_ms):
    t0 = recv[0][0] + int(warmup * 1e9)
    recv = [r for r in recv if r[0] >= t0]
    dev, dt = jitter_of([r for r, _ in recv], period_ms)
    gaps = sum(1 for a, b in zip(recv, recv[1:]) if abs((b[1] - a[1]) * 1e-6 - period_ms) > 0.5)
    return {'jitter_ms': percentiles(dev), 'interarrival_ms': percentiles(dt),
            'samples': len(recv), 'stamp_gaps': gaps, 'period_ms': period_ms}


# ----------------------------------------------------------------- report
def metric(name, unit, stats, key, target=None, target_text=None, note=''):
    value = stats.get(key)
    met = None if target is None or value is None else value <= target
    return {'benchmark': 'realtime', 'metric': name, 'unit': unit, 'median': value,
            'spread': stats.get(f'spread_{key}'), 'n': stats.get('n'),
            'target': target_text or (f'<= {target:g}' if target is not None else None),
            'target_op': '<=' if target is not None else None, 'target_value': target,
            'met': met, 'note': note}


def fmt(v, nd=3):
    return '-' if v is None else f'{v:.{nd}f}'


def print_table(title, rows):
    print(f"\n{title}\n{'':<34}{'n':>7}{'p50':>9}{'p99':>9}{'max':>9}"
          f"{'p50 quarters':>18}{'p99 quarters':>18}")
    for name, s in rows:
        q50 = f"{s['spread_p50'][0]:.3f}..{s['spread_p50'][1]:.3f}" if s.get('spread_p50') else '-'
        q99 = f"{s['spread_p99'][0]:.3f}..{s['spread_p99'][1]:.3f}" if s.get('spread_p99') else '-'
        print(f"{name:<34}{s['n']:>7}{fmt(s['p50']):>9}{fmt(s['p99']):>9}{fmt(s.get('max')):>9}"
              f"{q50:>18}{q99:>18}")


def print_metrics(metrics):
    print(f"\n{'metric':<54}{'value':>9}{'spread (quarters)':>20}  {'target':<26}{'met':>4}")
    for m in metrics:
        sp = f"{m['spread'][0]:.3f}..{m['spread'][1]:.3f}" if m['spread'] else '-'
        met = '-' if m['met'] is None else ('yes' if m['met'] else 'NO')
        print(f"{m['metric'] + ' [' + m['unit'] + ']':<54}{fmt(m['median']):>9}{sp:>20}  "
              f"{m['target'] or '-':<26}{met:>4}")


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--role', choices=('echo', 'timer-pub'), help=argparse.SUPPRESS)
    ap.add_argument('--rate', type=float, default=50.0, help=argparse.SUPPRESS)
    ap.add_argument('--seconds', type=float, default=60.0, help='graph latency phase, wall s')
    ap.add_argument('--baseline-seconds', type=float, default=30.0,
                    help='latency baseline phase, wall s')
    ap.add_argument('--jitter-seconds', type=float, default=30.0,
                    help='each jitter phase, wall s')
    ap.add_argument('--ping-rate-hz', type=float, default=30.0,
                    help='baseline ping rate (the graph sends 3 commands x 10 Hz)')
    ap.add_argument('--jitter-rate-hz', type=float, default=50.0)
    ap.add_argument('--warmup', type=float, default=2.0,
                    help='left out at the start of each phase, s')
    ap.add_argument('--no-sensor-probe', action='store_true',
                    help='do not also subscribe to sensors/compass in the latency phase')
    ap.add_argument('--quick', action='store_true', help='20 s graph, 10 s baseline, 15 s jitter')
    ap.add_argument('--wait-quiet', type=float, default=0.0, metavar='S',
                    help='before each phase wait up to S s for the machine to be idle '
                         '(< 25 %% of a core busy): for shared machines')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/realtime.json')
    args = ap.parse_args(argv)
    if args.role == 'echo':
        return _role_main(echo)
    if args.role == 'timer-pub':
        def timer(node):
            timer_pub(node, args.rate)
        timer.__name__ = 'timer_pub'
        return _role_main(timer)
    if args.quick:
        args.seconds, args.baseline_seconds, args.jitter_seconds = 20.0, 10.0, 15.0
    signal.signal(signal.SIGTERM, _interrupt)
    import tempfile
    work = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    used: set = set()
    t0 = time.monotonic()
    load0 = os.getloadavg()
    res = {}
    phases = [
        ('baseline_latency', f'latency baseline: ping/echo at {args.ping_rate_hz:g} Hz for '
         f'{args.baseline_seconds:g} s', lambda d: phase_ping(
             d, work, args.baseline_seconds, args.ping_rate_hz, args.warmup)),
        ('graph_latency', f'graph latency: plant + controllers + mission, realtime, '
         f'{args.seconds:g} s', lambda d: phase_graph(
             d, work, args.seconds, args.warmup, not args.no_sensor_probe)),
        ('baseline_jitter', f'jitter baseline: rclpy timer at {args.jitter_rate_hz:g} Hz for '
         f'{args.jitter_seconds:g} s', lambda d: phase_timer(
             d, work, args.jitter_seconds, args.warmup, args.jitter_rate_hz)),
        ('plant_jitter', f'plant jitter: compass at {args.jitter_rate_hz:g} Hz for '
         f'{args.jitter_seconds:g} s', lambda d: phase_plant_jitter(
             d, work, args.jitter_seconds, args.warmup, args.jitter_rate_hz)),
    ]
    try:
        for key, title, fn in phases:
            busy = wait_quiet(args.wait_quiet)
            print(f'[bench_realtime] {title} ...'
                  + (f' (machine busy {busy:.0f} % of a core)' if busy is not None else ''),
                  flush=True)
            try:
                res[key] = fn(free_domain(used, DOMAINS))
            except (RuntimeError, ValueError, OSError) as exc:
                print(f'[bench_realtime] {key} failed: {exc}', flush=True)
                res[key] = {'error': str(exc)}
    except KeyboardInterrupt:
        print('\n[bench_realtime] interrupted; processes stopped')
        return 130
    finally:
        import shutil
        shutil.rmtree(work, ignore_errors=True)

    empty = percentiles([])
    b = res['baseline_latency']
    g = res['graph_latency']
    bj, pj = res['baseline_jitter'], res['plant_jitter']
    if 'error' not in b or 'error' not in g:
        print_table('latency, ms (stamp to receipt)', [
            *([('baseline one-way (B->A)', b['one_way_b_to_a_ms']),
               ('baseline one-way (A->B)', b['one_way_a_to_b_ms']),
               ('baseline round trip', b['round_trip_ms'])] if 'error' not in b else []),
            *([('graph: all commands', g['all_ms']),
               *[(f'graph: cmd/{c}', g['per_channel_ms'][c]) for c in COMMANDS],
               ('graph: sensors/compass (1 hop)', g['compass_stamp_to_receipt_ms'])]
              if 'error' not in g else [])])
    if 'error' not in g:
        print(f"commands after warm-up: {g['counts']} for {g['instants']} sensor instants; "
              f"plant's largest command lag {g['plant_largest_command_lag_s']} s; "
              f"largest latency in the warm-up {fmt(g['commands_before_warmup_max_ms'])} ms")
    if 'error' not in bj or 'error' not in pj:
        print_table(f"jitter at {args.jitter_rate_hz:g} Hz, ms (|inter-arrival - period|)", [
            *([('baseline rclpy timer', bj['jitter_ms'])] if 'error' not in bj else []),
            *([('plant sensors/compass', pj['jitter_ms'])] if 'error' not in pj else [])])
        print(f"samples: baseline {bj.get('samples')}, plant {pj.get('samples')} "
              f"(stamp gaps: {bj.get('stamp_gaps')}, {pj.get('stamp_gaps')})")
    b_one = b.get('one_way_b_to_a_ms', empty)
    b_rtt = b.get('round_trip_ms', empty)
    g_all = g.get('all_ms', empty)
    bj_j = bj.get('jitter_ms', empty)
    pj_j = pj.get('jitter_ms', empty)
    print('\nCPU, % of one core, during each phase (this phase\'s processes / this script / '
          'other processes on the machine / hypervisor steal):')
    for key, r in res.items():
        c = r.get('cpu')
        if c:
            nodes = ', '.join(f'{n} {v:.1f}' for n, v in c['nodes_pct'].items() if v is not None)
            print(f"  {key:<18} {c['nodes_total_pct']:6.1f} ({nodes}) / "
                  f"{c['bench_script_pct']:5.1f} / {c['others_pct']:6.1f} / "
                  f"{c['steal_pct']:5.1f}")
    base_lat50 = b_one['p50']
    base_lat99 = b_one['p99']
    base_jit99 = bj_j['p99']
    metrics = [
        metric('latency baseline one-way p50', 'ms', b_one, 'p50'),
        metric('latency baseline one-way p99', 'ms', b_one, 'p99'),
        metric('latency baseline round trip p99', 'ms', b_rtt, 'p99'),
        metric('command latency p50', 'ms', g_all, 'p50',
               2.5 * base_lat50 if base_lat50 is not None else None,
               f'<= 2.5x base p50 ({2.5 * base_lat50:.3f})' if base_lat50 is not None else None),
        metric('command latency p99', 'ms', g_all, 'p99',
               2 * base_lat99 if base_lat99 is not None else None,
               f'<= 2x base p99 ({2 * base_lat99:.3f})' if base_lat99 is not None else None),
        metric('jitter baseline p50', 'ms', bj_j, 'p50'),
        metric('jitter baseline p99', 'ms', bj_j, 'p99'),
        metric('plant compass jitter p50', 'ms', pj_j, 'p50', 0.1),
        metric('plant compass jitter p99', 'ms', pj_j, 'p99',
               2 * base_jit99 if base_jit99 is not None else None,
               f'<= 2x base p99 ({2 * base_jit99:.3f})' if base_jit99 is not None else None),
    ]
    gc = g.get('cpu')
    if gc:
        metrics.append({'benchmark': 'realtime',
                        'metric': 'CPU real time, plant+controllers+mission',
                        'unit': '% core', 'median': gc['nodes_total_pct'], 'spread': None,
                        'n': 1, 'target': None, 'target_op': None, 'target_value': None,
                        'met': None, 'note': 'latency phase, no recorder'})
    others = [r['cpu']['others_pct'] for r in res.values() if r.get('cpu')]
    if others:
        metrics.append({'benchmark': 'realtime', 'metric': 'CPU of other processes (worst phase)',
                        'unit': '% core', 'median': max(others),
                        'spread': [min(others), max(others)], 'n': len(others), 'target': None,
                        'target_op': None, 'target_value': None, 'met': None,
                        'note': 'machine busy minus the phase and this script; high values '
                                'mean the numbers are disturbed'})
    steal = [r['cpu']['steal_pct'] for r in res.values() if r.get('cpu')]
    if steal:
        metrics.append({'benchmark': 'realtime', 'metric': 'CPU steal, hypervisor (worst phase)',
                        'unit': '% core', 'median': max(steal),
                        'spread': [min(steal), max(steal)], 'n': len(steal), 'target': None,
                        'target_op': None, 'target_value': None, 'met': None, 'note': ''})
    print_metrics(metrics)
    if others and max(others) > 25:
        print(f'WARNING: other processes used up to {max(others):.0f} % of a core during a '
              'phase: its numbers are disturbed (see the CPU lines above)')
    result = {'benchmark': 'realtime', 'metrics': metrics, 'phases': res,
              'measured_utc': measured_utc(),
              'settings': {k: (str(v) if isinstance(v, Path) else v)
                           for k, v in vars(args).items()},
              'total_wall_s': time.monotonic() - t0, 'loadavg_start': load0,
              'loadavg_end': os.getloadavg(), 'python': platform.python_version(),
              'machine': platform.machine(), 'cpus': os.cpu_count(),
              'time': time.strftime('%Y-%m-%d %H:%M:%S')}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json} ({time.monotonic() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
