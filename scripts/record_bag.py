#!/usr/bin/env python3
"""Record ROS 2 topics into a rosbag2 bag (MCAP storage, metadata version 9) that
`ros2 bag info`/`play` and rosbags read, crash-safe, with every loss reported.

    python3 scripts/record_bag.py -o output/bags/run1                # all topics under /auv
    python3 scripts/record_bag.py -o out --topics /auv/sensors/compass /clock
    python3 scripts/record_bag.py -o out --all --duration 30 --exclude /rosout_agg
    python3 scripts/record_bag.py -o out --canonical --ack-topic /auv/recorder/ack
    python3 scripts/record_bag.py --repair out                      # after a crash

Messages are recorded serialized (CDR) exactly as they arrive; the message definitions
and type hashes are those the publishers announce. The log time of a message is its
receive time on the recorder's clock (ROS time: the wall clock, or /clock with
--use-sim-time), as rosbag2 does, unless --canonical. The writing, accounting,
ordering and repair are in recorder_core.py (no rclpy); this file is the ROS node.

Crash safety. The pending chunk is written to the file at least every --flush-period
s of wall time (default 0.5), so after kill -9 at any moment the MCAP holds every
message received up to flush-period before the kill; it then lacks its summary and
footer, and `record_bag.py --repair BAG` rebuilds a readable bag from it (every
schema, channel and complete message, with type, definition, type hash and offered
QoS), prints what it recovered (messages, time span, bytes dropped) and keeps the
damaged file as <name>.mcap.damaged. A readable bag is left alone. SIGINT, SIGTERM and
SIGHUP stop the recorder: it takes what is already queued (until 0.5 s without a new
message, at most 3 s), then closes the bag.

Full disk. A write error (ENOSPC, EIO, ...) stops the recording with one line on
stderr naming the bag and the error; a reserve file in the bag folder is deleted to
make room, the MCAP is cut back to its last complete chunk and closed with summary,
footer and metadata.yaml, readable without --repair (if even that fails, the line
says to run --repair). Exit code 3.

Loss accounting. Every message's publication sequence number (from the message info)
is counted per topic and per publisher: received, first and last number, gaps. The
publisher is the message info's `publisher_gid` when the executor provides it, else
the topic's only publisher (its gid from the ROS graph, looked up again when the
number of publishers changes and every 2 s; a sequence number going back means a new
publisher took over); with several publishers
and no gid the topic's messages are counted as received only, "expected unknown (N
publishers)". Expected = last - first + 1 per publisher: the start of a topic is when
its first message arrives (what was published before the recorder subscribed is not
counted as lost), and a loss after the last message received cannot be seen; at
shutdown the drain takes everything already delivered (run_mission.py stops the
producers before the recorder). The result goes into metadata.yaml, custom_data key
`utm_auv.recording`, a compact JSON string:

    {"version": 1, "canonical": bool, "complete": bool,     # complete: no loss, none late
     "write_error": str,                                     # only after a write error
     "topics": {"/auv/sensors/compass": {"received": int, "expected": int | null,
                "lost": int, "late": int, "publishers": int,
                "note": "expected unknown (N publishers)"}},  # note only when unknown
     "totals": {"received": int, "lost": int, "late": int, "unknown": int}}

`lost` counts the missing sequence numbers (a lower bound when expected is null),
`late` the messages written out of canonical order, `publishers` the most publishers
the graph showed at once or the streams of sequence numbers seen, whichever is more,
`unknown` the topics without an expected count. The last log line says the same in words.

Canonical bags (--canonical, for lockstep sim time). The log time is the message's
header stamp (decoded from the CDR bytes; a type that does not start with a Header or
a Time, and a topic of --stamp-by-clock (default the operator's setpoints, which
`ros2 topic pub` stamps 0), gets the newest /clock instead) and messages are written in (log time, topic,
bytes) order: they are held until older than the newest /clock minus
--canonical-window (default 2 s of sim time), the rest sorted at close. A message
older than one already written is still written and counted `late`: the bag is then
not canonical (exit 4). Connections are added right before their first message (those
without messages at close, sorted by topic), offered QoS profiles are deduplicated
and sorted, chunks are cut every --flush-period of *log* time and at 1 MiB, the MCAP
header and metadata carry no wall time or version: the same messages give the same
bytes, whatever arrival order and timing (for a bag folder of the same name, which
is in metadata.yaml). Trade-off: chunk boundaries cannot follow the wall clock, so for
the kill -9 guarantee each wall-clock flush writes a tail chunk (pending records plus
every held message) after the last complete chunk, overwritten by the next flush and
cut away at close; the guarantee is the same as without --canonical, at the cost of
rewriting up to flush-period + window worth of messages per flush. Without any /clock,
everything is held until close.

Lockstep flow control (--ack-topic TOPIC): for every /clock message taken, the
recorder publishes the same rosgraph_msgs/Clock on TOPIC (RELIABLE, VOLATILE,
KEEP_LAST 100), so a plant can wait until the recorder has reached t - lag.

Exit codes: 0 complete; 1 could not run; 2 bad command line; 3 write error; 4 messages
lost or late (3 wins over 4). --repair: 0 repaired or nothing to repair, 2 not a bag,
3 write error (the damaged file is left as it was).

Cost, measured on the 2-core VM with other work on it (20 FluidPressure topics and
/clock, 4200 messages/s for 5 s; recorder CPU from /proc/PID/stat): 91-96 us of CPU
per message (the rosbags-Writer recorder before: 108-143 us), 101-124 us with
--canonical, 108-110 us with --canonical --ack-topic; a --canonical bag is 6 % larger
(a chunk per 0.5 s of sim time at 10 instants/s). An ack comes back to the /clock
publisher in 1.25 ms (p50; p99 2.3 ms). The 40 s lockstep mission of
test_lockstep_determinism took 5.7-6.2 s of wall time without the plant waiting for
the acks and 6.1-8.9 s with it (the plant waited for the recorder 3-47 times).
"""
import argparse
import importlib
import signal
import sys
import time
from pathlib import Path

import _auv_env

_auv_env.ensure()

import recorder_core as core  # noqa: E402

DEFAULT_PREFIX = '/auv'
CLOCK = '/clock'


def build_typestore():
    """Jazzy's standard types plus every interface package found on AMENT_PREFIX_PATH
    that rosbags does not know (ours)."""
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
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


STAMP_BY_CLOCK = ('*/operator/*',)
"""Topics whose stamp is no sample time: the operator's setpoints (``ros2 topic pub``
stamps them 0); in a canonical bag their log time is the newest /clock at arrival."""


def clock_stamped(topic: str, patterns) -> bool:
    """True when ``topic`` matches one of the fnmatch ``patterns``."""
    import fnmatch
    return any(fnmatch.fnmatchcase(topic, p) for p in patterns)


def starts_with_stamp(typestore, type_name: str) -> bool:
    """True if the type's first field is a std_msgs/Header or a builtin_interfaces/Time
    (then the CDR bytes start with a stamp)."""
    try:
        first = typestore.fielddefs[type_name][1][0][1]
    except (KeyError, IndexError):
        return False
    return first[1] in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


def bag_qos(profile):
    """rclpy QoSProfile -> rosbags Qos (for the metadata's offered_qos_profiles)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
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


def make_node(writer, account, args):
    """The ROS node; built here so that --repair never imports rclpy."""
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from utm_auv_common.message_source import subscribe_with_source

    class BagRecorder(Node):
        def __init__(self):
            super().__init__('bag_recorder')
            self.writer, self.account = writer, account
            self.explicit = list(args.topics or [])
            self.prefix = args.prefix.rstrip('/') + '/'
            self.record_all = args.all
            self.need_clock = args.canonical or bool(args.ack_topic)
            self.ack_topic = args.ack_topic
            self.delay = args.test_delay_per_message
            self.typestore = build_typestore()
            self.seen = {}             # topic -> 'recorded' | 'clock' | None (skipped)
            self.pub_gids = {}       # recorded topic -> gids (bytes) of its publishers
            self.subs = []
            self.ticks = 0
            self.ack_pub = None
            if self.ack_topic:
                from rosgraph_msgs.msg import Clock as ClockMsg
                self.ack_pub = self.create_publisher(ClockMsg, self.ack_topic, QoSProfile(
                    depth=100, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE))
            # Discovery runs on the wall clock: with --use-sim-time the node clock stands
            # still until /clock arrives, and the plant may wait for this recorder.
            self.create_timer(0.2, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.discover()

        def wanted(self, topic):
            if topic in args.exclude or (topic == self.ack_topic and topic not in self.explicit):
                return False
            if self.explicit:
                return topic in self.explicit
            if self.record_all:
                return not topic.startswith('/rosout') and topic != '/parameter_events'
            return topic.startswith(self.prefix) or topic == '/diagnostics'

        def discover(self):
            self.ticks += 1
            for topic, types in self.get_topic_names_and_types():
                if topic in self.seen:
                    # Publisher gids for the loss accounting: a full query (~0.3 ms) when
                    # the count (~0.05 ms) changed, and every 2 s.
                    if self.seen[topic] == 'recorded' and (
                            self.ticks % 10 == 0 or self.count_publishers(topic)
                            != len(self.pub_gids.get(topic, ()))):
                        self.refresh(topic)
                    continue
                recorded = self.wanted(topic)
                if not recorded and not (topic == CLOCK and self.need_clock):
                    continue
                if len(types) != 1:
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:
                    continue
                self.subscribe(topic, types[0], infos, recorded)

        def refresh(self, topic):
            infos = self.get_publishers_info_by_topic(topic)
            self.pub_gids[topic] = [bytes(i.endpoint_gid) for i in infos]
            self.account.publishers(topic, len(infos))
            if args.canonical and infos:
                self.writer.update_qos(topic, [bag_qos(i.qos_profile) for i in infos])

        def subscribe(self, topic, type_name, infos, recorded):
            try:
                cls = message_class(type_name)
                msgdef, _ = self.typestore.generate_msgdef(type_name, ros_version=2)
            except (ImportError, AttributeError, KeyError, ValueError) as exc:
                print(f'record_bag: {topic}: type {type_name} unknown, not recorded ({exc})',
                      file=sys.stderr, flush=True)
                self.seen[topic] = None
                return
            if recorded:
                self.writer.add_topic(topic, type_name, msgdef, str(infos[0].topic_type_hash),
                                      [bag_qos(i.qos_profile) for i in infos],
                                      stamped=starts_with_stamp(self.typestore, type_name)
                                      and not clock_stamped(topic, args.stamp_by_clock))
                self.pub_gids[topic] = [bytes(i.endpoint_gid) for i in infos]
                self.account.publishers(topic, len(infos))
            self.seen[topic] = 'recorded' if recorded else 'clock'
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            qos = QoSProfile(depth=1000,
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            # Source-aware (utm_auv_common.message_source): each message with its
            # publisher's GID and sequence number, so losses are counted per publisher
            # also on topics with several (e.g. /diagnostics).
            on_message = self.callback(topic, recorded)
            self.subs.append(subscribe_with_source(
                self, cls, topic, lambda data, src: on_message(data, {
                    'publisher_gid': src.gid,
                    'publication_sequence_number': src.sequence}), qos, raw=True))
            if recorded:
                print(f'record_bag: recording {topic} [{type_name}]', flush=True)

        def callback(self, topic, recorded):
            """A 2-argument callback: rclpy then passes the message info too."""
            is_clock = topic == CLOCK
            writer, account, clock = self.writer, self.account, self.get_clock()

            def on_message(data, info):
                if self.delay:
                    time.sleep(self.delay)
                if recorded:
                    gid = info.get('publisher_gid')
                    if gid is not None:
                        key, inferred = bytes(gid), False
                    else:
                        pubs = self.pub_gids.get(topic, ())
                        key, inferred = (pubs[0], True) if len(pubs) == 1 else (None, False)
                    account.message(topic, info.get('publication_sequence_number'), key,
                                    inferred)
                    writer.write(topic, data, clock.now().nanoseconds)
                if is_clock:
                    stamp = core.cdr_stamp_ns(data)
                    if stamp is not None:
                        writer.clock(stamp)
                    if self.ack_pub is not None:
                        self.ack_pub.publish(bytes(data))
            return on_message

    return BagRecorder()


def repair_main(path: Path) -> int:
    try:
        result = core.repair(path)
    except core.RepairError as exc:
        print(f'record_bag: error: {exc.line}', file=sys.stderr)
        return exc.code
    print(f'record_bag: {result.line}')
    return core.EXIT_OK


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('-o', '--output', type=Path,
                    help='bag directory to create (default output/bags/<date-time>)')
    ap.add_argument('--topics', nargs='+', help='record exactly these topics')
    ap.add_argument('--prefix', default=DEFAULT_PREFIX,
                    help='record every topic under this namespace (default /auv), '
                         'plus /diagnostics')
    ap.add_argument('--all', action='store_true', help='record every topic')
    ap.add_argument('--exclude', nargs='+', default=[], metavar='TOPIC',
                    help='never record these topics (e.g. /diagnostics, whose payload '
                         'carries wall-clock measurements, from a --canonical bag)')
    ap.add_argument('--duration', type=float, default=0.0,
                    help='stop after this many wall seconds (0 = until Ctrl-C)')
    ap.add_argument('--use-sim-time', action='store_true',
                    help='log times from /clock instead of the wall clock')
    ap.add_argument('--flush-period', type=float, default=0.5,
                    help='write the pending data to the file at least this often, wall '
                         'seconds (default 0.5); with --canonical also the chunk length '
                         'in log time')
    ap.add_argument('--canonical', action='store_true',
                    help='log time = header stamp, messages sorted: byte-identical bags '
                         'for identical runs (lockstep sim time)')
    ap.add_argument('--stamp-by-clock', nargs='*', default=list(STAMP_BY_CLOCK),
                    metavar='PATTERN',
                    help='--canonical: topics (fnmatch patterns) whose header stamp is no '
                         'sample time, logged at the newest /clock instead (default: '
                         + ' '.join(STAMP_BY_CLOCK) + ')')
    ap.add_argument('--canonical-window', type=float, default=2.0,
                    help='--canonical: hold messages until this much sim time older than '
                         'the newest /clock (default 2 s)')
    ap.add_argument('--ack-topic',
                    help='publish every /clock taken on this topic (rosgraph_msgs/Clock)')
    ap.add_argument('--repair', type=Path, metavar='BAG',
                    help='rebuild a readable bag from a torn MCAP (after a crash), then exit')
    ap.add_argument('--test-delay-per-message', type=float, default=0.0, metavar='S',
                    help='test hook: sleep S seconds in every message callback')
    argv = sys.argv[1:] if argv is None else list(argv)
    # Everything from --ros-args on is for rclpy; anything else unknown is an error.
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    args, ros_args = ap.parse_args(argv[:split]), argv[split:]

    def usage_error(text):
        print(f'record_bag: error: {text}', file=sys.stderr)
        return core.EXIT_USAGE

    if args.repair is not None:
        return repair_main(args.repair)
    for name in ('flush_period', 'canonical_window', 'duration', 'test_delay_per_message'):
        value = getattr(args, name)
        if not value == value or value < 0 or value == float('inf') \
                or (name == 'flush_period' and value == 0):
            return usage_error(f"--{name.replace('_', '-')}: must be a finite number "
                               f"{'> 0' if name == 'flush_period' else '>= 0'}, got {value}")
    if args.ack_topic is not None and not args.ack_topic.startswith('/'):
        return usage_error(f'--ack-topic: must be an absolute topic name, got {args.ack_topic!r}')
    output = args.output or Path('output/bags') / time.strftime('%Y%m%d-%H%M%S')
    if output.exists():
        return usage_error(f'{output} exists already: choose a new bag directory')
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return usage_error(f'{output.parent}: cannot create the directory: {exc.strerror}')

    # Stop signals from here on: our handlers, not rclpy's (its SIGINT handler shuts the
    # context down, and the recorder must still drain its queues after a signal).
    stop = {'flag': False}

    def on_signal(signum, frame):
        stop['flag'] = True

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    import contextlib
    from utm_auv_common.profiling import profiled
    profile_stack = contextlib.ExitStack()      # UTM_AUV_PROFILE: the run accounted for
    profile = profile_stack.enter_context(profiled('recorder'))
    # What takes long and touches nothing (the message types, from the index) before
    # run_mission.py's start gate (utm_auv_common.node_runtime); the bag and the domain
    # after it.
    normalize = core.zero_padding(build_typestore()) if args.canonical else None
    from utm_auv_common.node_runtime import wait_start_gate
    if not wait_start_gate(lambda: stop['flag']):
        return core.EXIT_OK
    profile.mark('gate')
    account = core.LossAccount()

    def custom_data():
        report = account.report(writer.late if args.canonical else None)
        extra = {'canonical': args.canonical}
        if writer.write_error is not None:
            extra['write_error'] = writer.write_error
        return {'utm_auv.recording': core.report_json(report, **extra)}

    try:
        writer = core.BagWriter(output, canonical=args.canonical,
                                window_ns=int(args.canonical_window * 1e9),
                                flush_period=args.flush_period, custom_data=custom_data,
                                normalize=normalize)
    except core.BagWriteError as exc:
        print(f'record_bag: error: {exc.line}', file=sys.stderr)
        return core.EXIT_WRITE_ERROR
    except OSError as exc:
        return usage_error(f'{output}: cannot create the bag directory: {exc.strerror}')

    import rclpy
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    from rclpy.signals import SignalHandlerOptions
    if args.use_sim_time:
        ros_args = (ros_args or ['--ros-args']) + ['-p', 'use_sim_time:=true']
    node = executor = None
    code = core.EXIT_OK
    try:
        from utm_auv_common.dds import apply_profile
        apply_profile()
        rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node(writer, account, args)
        t_end = time.monotonic() + args.duration if args.duration > 0 else None
        # Not the EventsExecutor: it does not serve subscriptions created after add_node,
        # and the recorder subscribes as topics appear.
        executor = SourceAwareExecutor(drain_max=1)
        executor.add_node(node)
        profile.ready()
        while not stop['flag'] and rclpy.ok() and writer.error is None:
            executor.spin_once(timeout_sec=0.05)
            writer.tick()
            if t_end is not None and time.monotonic() >= t_end:
                break
        # Stopped: take what has already arrived before closing (a recorder that fell
        # behind a fast lockstep run still has messages queued). At most 3 s: publishers
        # that are still running (e.g. on another host) never let it go idle.
        idle_since, seen = time.monotonic(), account_total(account)
        drain_end = idle_since + 3.0
        while rclpy.ok() and writer.error is None and time.monotonic() - idle_since < 0.5 \
                and time.monotonic() < drain_end:
            executor.spin_once(timeout_sec=0.05)
            writer.tick()
            if account_total(account) != seen:
                idle_since, seen = time.monotonic(), account_total(account)
    except Exception as exc:  # noqa: BLE001 - one line, never a traceback
        print(f'record_bag: error: {type(exc).__name__}: {exc}', file=sys.stderr)
        code = core.EXIT_ERROR
    finally:
        if writer.error is None:
            writer.close()
        if writer.error is not None:
            print(f'record_bag: error: {writer.error.line}', file=sys.stderr, flush=True)
            code = core.EXIT_WRITE_ERROR
        report = account.report(writer.late if args.canonical else None)
        stats = writer.stats or writer.file.stats()
        written = stats.messages
        topics = len([t for t in writer.topics.values() if t.cid is not None])
        print(f'record_bag: wrote {written} messages on {topics} topics to {output}; '
              f'{core.report_line(report, args.canonical)}', flush=True)
        if code == core.EXIT_OK and not report['complete']:
            code = core.EXIT_LOSS
        if executor is not None:
            executor.shutdown(timeout_sec=0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        profile_stack.close()
    return code


def account_total(account) -> int:
    return sum(t.received for t in account.topics.values())


if __name__ == '__main__':
    sys.exit(main())
