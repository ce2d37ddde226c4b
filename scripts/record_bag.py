#!/usr/bin/env python3
"""Record ROS 2 topics into a rosbag2 bag (MCAP storage, metadata version 9), the
format `ros2 bag record` writes on Jazzy, so `ros2 bag info` and `ros2 bag play`
read it.

    python3 scripts/record_bag.py -o output/bags/run1                # all topics under /auv
    python3 scripts/record_bag.py -o out --topics /auv/sensors/compass /clock
    python3 scripts/record_bag.py -o out --all --duration 30

Messages are recorded serialized (CDR) exactly as they arrive; the message
definitions and type hashes are those the publishers announce. The log time of a
message is its receive time on the recorder's clock (ROS time: the wall clock, or
/clock with --use-sim-time), as rosbag2 does. On Ctrl-C or SIGTERM the recorder first takes
every message already queued, then closes the bag cleanly.
"""
import argparse
import importlib
import signal
import sys
import time
from pathlib import Path

import _auv_env

_auv_env.ensure()

import rclpy  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.interfaces import Qos  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

DEFAULT_PREFIX = '/auv'


def build_typestore():
    """Jazzy's standard types plus every interface package found on AMENT_PREFIX_PATH
    that rosbags does not know (ours)."""
    from ament_index_python.packages import get_package_share_directory
    store = get_typestore(Stores.ROS2_JAZZY)
    share = Path(get_package_share_directory('utm_auv_msgs')) / 'msg'
    types = {}
    for path in sorted(share.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'utm_auv_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def message_class(type_name: str):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def bag_qos(profile) -> Qos:
    """rclpy QoSProfile -> rosbags Qos (for the metadata's offered_qos_profiles)."""
    from rosbags.interfaces import (QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def dur(d):
        ns = d.nanoseconds
        if ns >= 2 ** 63 - 1 or ns < 0:
            return QosTime(sec=2147483647, nsec=4294967295)
        return QosTime(sec=ns // 10 ** 9, nsec=ns % 10 ** 9)

    return Qos(history=QosHistory(int(profile.history)), depth=profile.depth,
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=dur(profile.deadline), lifespan=dur(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=dur(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


class BagRecorder(Node):
    def __init__(self, output: Path, topics, prefix, record_all):
        super().__init__('bag_recorder')
        self.explicit = list(topics or [])
        self.prefix = prefix.rstrip('/') + '/'
        self.record_all = record_all
        self.typestore = build_typestore()
        self.writer = Writer(output, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.subs = []
        self.count = 0
        # Discovery runs on the wall clock: with --use-sim-time the node clock stands
        # still until /clock arrives, and the plant may wait for this recorder.
        self.create_timer(0.2, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def wanted(self, topic):
        if self.explicit:
            return topic in self.explicit
        if self.record_all:
            return not topic.startswith('/rosout') and topic != '/parameter_events'
        return topic.startswith(self.prefix) or topic == '/diagnostics'

    def discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.connections or not self.wanted(topic) or len(types) != 1:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                msgdef, _ = self.typestore.generate_msgdef(type_name, ros_version=2)
            except (ImportError, AttributeError, KeyError) as exc:
                self.get_logger().warning(f'{topic}: type {type_name} unknown, not recorded '
                                          f'({exc})')
                self.connections[topic] = None
                continue
            rihs01 = str(infos[0].topic_type_hash)
            conn = self.writer.add_connection(
                topic, type_name, msgdef=msgdef, rihs01=rihs01,
                offered_qos_profiles=[bag_qos(i.qos_profile) for i in infos])
            self.connections[topic] = conn
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            qos = QoSProfile(depth=1000,
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            self.subs.append(self.create_subscription(
                cls, topic, lambda data, c=conn: self.on_message(c, data), qos, raw=True))
            self.get_logger().info(f'recording {topic} [{type_name}]')

    def on_message(self, conn, data: bytes):
        self.writer.write(conn, self.get_clock().now().nanoseconds, data)
        self.count += 1

    def close(self):
        self.writer.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('-o', '--output', type=Path,
                    help='bag directory to create (default output/bags/<date-time>)')
    ap.add_argument('--topics', nargs='+', help='record exactly these topics')
    ap.add_argument('--prefix', default=DEFAULT_PREFIX,
                    help='record every topic under this namespace (default /auv), '
                         'plus /diagnostics')
    ap.add_argument('--all', action='store_true', help='record every topic')
    ap.add_argument('--duration', type=float, default=0.0,
                    help='stop after this many wall seconds (0 = until Ctrl-C)')
    ap.add_argument('--use-sim-time', action='store_true',
                    help='log times from /clock instead of the wall clock')
    args, ros_args = ap.parse_known_args(argv)
    output = args.output or Path('output/bags') / time.strftime('%Y%m%d-%H%M%S')
    if output.exists():
        ap.error(f'{output} exists already: choose a new bag directory')
    output.parent.mkdir(parents=True, exist_ok=True)

    if args.use_sim_time:
        ros_args += ['--ros-args', '-p', 'use_sim_time:=true']
    rclpy.init(args=ros_args)
    stop = {'flag': False}

    def on_signal(signum, frame):
        stop['flag'] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = BagRecorder(output, args.topics, args.prefix, args.all)
    t_end = time.monotonic() + args.duration if args.duration > 0 else None
    # Not the EventsExecutor: it does not serve subscriptions created after add_node,
    # and the recorder subscribes as topics appear.
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop['flag'] and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            if t_end is not None and time.monotonic() >= t_end:
                break
        # Stopped: take what has already arrived before closing (a recorder that fell
        # behind a fast lockstep run still has messages queued).
        # At most 3 s: publishers that are still running (e.g. on another host) never
        # let it go idle.
        idle_since, seen = time.monotonic(), node.count
        drain_end = idle_since + 3.0
        while rclpy.ok() and time.monotonic() - idle_since < 0.5 \
                and time.monotonic() < drain_end:
            executor.spin_once(timeout_sec=0.05)
            if node.count != seen:
                idle_since, seen = time.monotonic(), node.count
    finally:
        node.close()
        print(f'record_bag: wrote {node.count} messages on {len(node.subs)} topics to {output}',
              flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
