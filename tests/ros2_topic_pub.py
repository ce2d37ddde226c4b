"""What `ros2 topic pub` (ros2cli, Jazzy) does with the options the README uses, for
machines without the ros2 CLI (the PyPI wheels have none): the same argument names and
defaults, a node of the name ``-n`` gives (else ``_ros2cli_<pid>``, as the CLI's
DirectNode), a publisher of the QoS the flags give (the CLI's publisher default:
RELIABLE, VOLATILE, KEEP_LAST 10 with `--qos-profile default`), the message filled from
the YAML values, and with ``--once``: wait for ``-w`` matching subscriptions (default 1
with --once), publish once, keep the node alive ``--keep-alive`` s (default 0.1), exit.

An option the emulation does not know is an error (argparse), so a README command that
uses another option fails its test instead of being half-run.

    python3 tests/ros2_topic_pub.py ARGS...      (ARGS: what follows `ros2 topic pub`)
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='ros2 topic pub')
    ap.add_argument('topic_name')
    ap.add_argument('message_type')
    ap.add_argument('values', nargs='?', default='{}')
    ap.add_argument('-1', '--once', action='store_true')
    ap.add_argument('-n', '--node-name')
    ap.add_argument('-w', '--wait-matching-subscriptions', type=int)
    ap.add_argument('--keep-alive', type=float, default=0.1)
    ap.add_argument('--max-wait-time-secs', type=float)
    ap.add_argument('--qos-reliability', choices=('system_default', 'reliable', 'best_effort'))
    ap.add_argument('--qos-durability',
                    choices=('system_default', 'transient_local', 'volatile'))
    ap.add_argument('--qos-depth', type=int)
    return ap


def message_class(name: str):
    """'utm_auv_msgs/msg/Setpoint' -> the message class."""
    import importlib
    package, kind, cls = name.split('/')
    if kind != 'msg':
        raise SystemExit(f'ros2 topic pub: {name!r} is not a message type')
    return getattr(importlib.import_module(f'{package}.msg'), cls)


def fill(msg, values: dict, where: str = ''):
    """Set the fields of ``msg`` from a YAML mapping, as rosidl_runtime_py's
    set_message_fields: unknown fields are errors, numbers take the field's type."""
    types = msg.get_fields_and_field_types()
    for key, value in values.items():
        if key not in types:
            raise SystemExit(f'Failed to populate field: {where}{key} is not a field of '
                             f'{type(msg).__name__}')
        current = getattr(msg, key)
        if isinstance(value, dict):
            fill(current, value, f'{where}{key}.')
        elif isinstance(current, bool):
            setattr(msg, key, bool(value))
        elif isinstance(current, float):
            setattr(msg, key, float(value))
        else:
            setattr(msg, key, type(current)(value))


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if not args.once:
        print('ros2_topic_pub.py: only --once is emulated', file=sys.stderr)
        return 2
    import rclpy
    import yaml
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    values = yaml.safe_load(args.values)
    if not isinstance(values, dict):
        print('The passed value needs to be a dictionary in YAML format', file=sys.stderr)
        return 1
    msg_type = message_class(args.message_type)
    msg = msg_type()
    fill(msg, values)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.qos_depth or 10,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    if args.qos_reliability == 'best_effort':
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if args.qos_durability == 'transient_local':
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    rclpy.init()
    node = rclpy.create_node(args.node_name or f'_ros2cli_{os.getpid()}',
                             start_parameter_services=False)
    try:
        pub = node.create_publisher(msg_type, args.topic_name, qos)
        wait = args.wait_matching_subscriptions
        if wait is None:
            wait = 1 if args.once else 0
        deadline = (time.monotonic() + args.max_wait_time_secs
                    if args.max_wait_time_secs else None)
        while pub.get_subscription_count() < wait:
            if deadline is not None and time.monotonic() > deadline:
                print('Timed out waiting for subscribers', file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'publisher: beginning loop\npublishing #1: {msg!r}', flush=True)
        pub.publish(msg)
        end = time.monotonic() + args.keep_alive
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
