#!/usr/bin/env python3
"""Benchmark: latency and message loss across a network link between two hosts, with
0 %, 5 % and 20 % random packet loss, for RELIABLE and BEST_EFFORT subscriptions.

    sudo ./auv exec python benchmarks/bench_link.py [--seconds 30] [--rate 10]

Two Linux network namespaces on a bridge (tests/netns.py, 198.18.0.0/24), configured
as the README's two-host section says (LOCALHOST discovery + ROS_STATIC_PEERS). The
"vehicle" host publishes sensor-like messages (sensor_msgs/FluidPressure, RELIABLE
KEEP_LAST 100, as the plant does) at --rate Hz, stamped with the wall clock; the
"station" host subscribes twice, RELIABLE and BEST_EFFORT, and records the arrival
time of each message (one kernel clock for both namespaces, so stamp-to-arrival is
the one-way latency). nftables drops the given percentage of packets at random in
both directions on the vehicle's link. Per loss level and QoS: messages lost, latency
p50 / p99 / max, and the longest gap between arrivals, against the controllers'
input_timeout (1 s): a loop stays out of its safe output only while that gap is
shorter. Prints a table and writes benchmarks/results/link.json. Needs root.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
sys.path.insert(0, str(ROOT / 'benchmarks'))
sys.path.insert(0, str(ROOT / 'scripts'))        # process_group, for netns


def role_pub(seconds: float, rate: float, warmup: float):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure
    rclpy.init()
    node = rclpy.create_node('link_pub')
    pub = node.create_publisher(FluidPressure, '/link/sample', QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    t0 = time.time()
    k = 0
    while time.time() - t0 < warmup:                 # discovery, not measured
        rclpy.spin_once(node, timeout_sec=0.05)
    start = time.time()
    while time.time() - start < seconds:
        now = time.time()
        m = FluidPressure(fluid_pressure=float(k), variance=0.0)
        m.header.stamp.sec, m.header.stamp.nanosec = int(now), int((now % 1) * 1e9)
        pub.publish(m)
        k += 1
        next_t = start + k / rate
        while time.time() < next_t:
            rclpy.spin_once(node, timeout_sec=max(0.0, next_t - time.time()))
    end = time.time() + 5.0                          # let reliable repairs finish
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'published': k}), flush=True)


def role_sub(seconds: float, out: str):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure
    rclpy.init()
    node = rclpy.create_node('link_sub')
    got = {'reliable': [], 'best_effort': []}
    for name, rel in (('reliable', ReliabilityPolicy.RELIABLE),
                      ('best_effort', ReliabilityPolicy.BEST_EFFORT)):
        node.create_subscription(FluidPressure, '/link/sample', lambda m, n=name: got[n].append(
            (int(m.fluid_pressure), m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
             time.time())), QoSProfile(depth=100, reliability=rel))
    end = time.time() + seconds
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    Path(out).write_text(json.dumps(got))


def percentile(values, q):
    if not values:
        return float('nan')
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def summarize(samples, published: int, rate: float) -> dict:
    seqs = {s for s, _, _ in samples}
    lat = [(arr - st) * 1e3 for _, st, arr in samples]
    arrivals = sorted(arr for _, _, arr in samples)
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    return {'received': len(seqs), 'lost_pct': 100.0 * (1 - len(seqs) / published),
            'latency_ms_p50': statistics.median(lat) if lat else float('nan'),
            'latency_ms_p99': percentile(lat, 99), 'latency_ms_max': max(lat, default=0.0),
            'longest_gap_s': max(gaps, default=float('inf')),
            'safe_1s_timeout': bool(gaps) and max(gaps) < 1.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--role', choices=('pub', 'sub'), help=argparse.SUPPRESS)
    ap.add_argument('--out', help=argparse.SUPPRESS)
    ap.add_argument('--seconds', type=float, default=30.0, help='measured s per loss level')
    ap.add_argument('--rate', type=float, default=10.0, help='messages per second')
    ap.add_argument('--losses', default='0,5,20', help='packet loss levels, %%')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/link.json')
    ap.add_argument('--write-readme', action='store_true',
                    help="replace the README's link table with these results")
    ap.add_argument('--readme-from-json', action='store_true',
                    help="only write the README's link table from --json (no measuring)")
    args = ap.parse_args(argv)
    warmup = 4.0
    if args.readme_from_json:
        saved = json.loads(args.json.read_text())
        args.rate, args.seconds = saved['rate_hz'], saved['seconds']
        write_readme(saved['results'], args)
        return 0
    if args.role == 'pub':
        role_pub(args.seconds, args.rate, warmup)
        return 0
    if args.role == 'sub':
        role_sub(args.seconds, args.out)
        return 0

    import netns
    why = netns.unavailable() or netns.ensure_nftables()
    if why:
        print(f'bench_link: cannot run: {why}', file=sys.stderr)
        return 2
    from ros_helpers import ros_env
    results = []
    for i, loss in enumerate(int(x) for x in args.losses.split(',')):
        hosts = netns.Hosts(f'bl{os.getpid() % 1000}{i}', ['vehicle', 'station'])
        try:
            env = ros_env(190 + i)
            veh = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                       ROS_STATIC_PEERS=hosts.addr['station'])
            sta = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                       ROS_STATIC_PEERS=hosts.addr['vehicle'])
            hosts.loss('vehicle', loss)
            tmp = Path(f'/tmp/bench_link_{os.getpid()}_{i}.json')
            me = [sys.executable, str(Path(__file__).resolve())]
            sub = hosts.popen('station', me + ['--role', 'sub', '--out', str(tmp), '--seconds',
                                               str(args.seconds + warmup + 6)], sta,
                              f'/tmp/bench_link_sub_{i}.log')
            pub = subprocess.run(['ip', 'netns', 'exec', hosts.ns['vehicle'], *me, '--role',
                                  'pub', '--seconds', str(args.seconds), '--rate',
                                  str(args.rate)], env=veh, capture_output=True, text=True,
                                 timeout=args.seconds + 60)
            sub.wait(timeout=60)
            published = json.loads(pub.stdout.strip().splitlines()[-1])['published']
            got = json.loads(tmp.read_text())
            tmp.unlink()
            for qos in ('reliable', 'best_effort'):
                row = {'loss_pct': loss, 'qos': qos, 'published': published,
                       **summarize(got[qos], published, args.rate)}
                results.append(row)
        finally:
            hosts.destroy()
    print(f'link: {args.rate:g} Hz for {args.seconds:g} s per level, loss both directions')
    print(f"{'loss':>5} {'qos':<12}{'lost':>8}{'p50 ms':>9}{'p99 ms':>9}{'max ms':>9}"
          f"{'longest gap':>13}  within 1 s input_timeout")
    for r in results:
        print(f"{r['loss_pct']:>4}% {r['qos']:<12}{r['lost_pct']:>7.1f}%"
              f"{r['latency_ms_p50']:>9.2f}{r['latency_ms_p99']:>9.1f}{r['latency_ms_max']:>9.1f}"
              f"{r['longest_gap_s']:>11.2f} s  {'yes' if r['safe_1s_timeout'] else 'NO'}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({'rate_hz': args.rate, 'seconds': args.seconds,
                                     'results': results}, indent=2))
    print(f'wrote {args.json}')
    if args.write_readme:
        write_readme(results, args)
    return 0


def link_table(results, rate: float, seconds: float) -> str:
    """The README's link table (between its link-table markers) from the results."""
    head = ('| packet loss | subscription | messages lost | latency p50 | p99 | max | '
            'longest gap | within the 1 s watchdog |\n|---|---|---|---|---|---|---|---|\n')
    rows = ''.join(
        f"| {r['loss_pct']} % | {r['qos'].upper()} | {r['lost_pct']:.1f} % | "
        f"{r['latency_ms_p50']:.2f} ms | {r['latency_ms_p99']:.1f} ms | "
        f"{r['latency_ms_max']:.1f} ms | {r['longest_gap_s']:.2f} s | "
        f"{'yes' if r['safe_1s_timeout'] else 'no'} |\n" for r in results)
    return head + rows + (f'\n{rate:g} Hz for {seconds:g} s per loss level '
                          f'({results[0]["published"]} messages).\n')


def write_readme(results, args):
    import re
    readme = ROOT / 'README.md'
    text = readme.read_text()
    begin, end = '<!-- link-table:begin -->\n', '<!-- link-table:end -->'
    pattern = re.compile(re.escape(begin) + '.*?' + re.escape(end), re.S)
    table = link_table(results, args.rate, args.seconds)
    readme.write_text(pattern.sub(lambda _: begin + table + end, text))
    print(f'wrote the link table into {readme}')


if __name__ == '__main__':
    sys.exit(main())
