"""scripts/record_bag.py as a process with real DDS publishers: kill -9 at a random
moment then --repair keeps everything published up to 1 s before the kill; a full
disk (tmpfs) stops it with one error line and a readable bag; losses are counted and
reported; canonical bags of the same messages in different arrival orders are
byte-identical; every /clock is acknowledged on --ack-topic."""
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from ros_helpers import SCRIPTS, Probe

EXIT_WRITE_ERROR, EXIT_LOSS = 3, 4


def reliable(depth=100):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def pressure(index: int, stamp_ns: int):
    from sensor_msgs.msg import FluidPressure
    m = FluidPressure()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    m.header.frame_id = 'probe'
    m.fluid_pressure = float(index)
    return m


def clock(stamp_ns: int):
    from rosgraph_msgs.msg import Clock
    m = Clock()
    m.clock.sec, m.clock.nanosec = divmod(stamp_ns, 10 ** 9)
    return m


def start_split(procs, name: str, *args: str) -> subprocess.Popen:
    """Like procs.start, with stdout and stderr in separate files (name.out, name.err)."""
    return procs.start(name, 'record_bag.py', *args, log=procs.log_dir / f'{name}.out',
                       stderr_log=procs.log_dir / f'{name}.err')


def output(procs, name: str, stream: str) -> str:
    return (procs.log_dir / f'{name}.{stream}').read_text(errors='replace')


def wait_matched(probe, pubs, timeout=60.0):
    assert probe.spin_for(timeout, until=lambda: all(p.get_subscription_count() >= 1
                                                     for p in pubs)), 'recorder not matched'


def bag_messages(bag: Path) -> dict:
    """topic -> [(log time, deserialized message)] in file order."""
    out = {}
    with AnyReader([bag]) as reader:
        for conn, t, data in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(data, conn.msgtype)))
    return out


def metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def recording(bag: Path) -> dict:
    return json.loads(metadata(bag)['custom_data']['utm_auv.recording'])


def repair(bag: Path, env) -> str:
    done = subprocess.run([sys.executable, str(SCRIPTS / 'record_bag.py'), '--repair',
                           str(bag)], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stderr == ''
    return done.stdout


# ----------------------------------------------------------------------------- kill -9
@pytest.mark.parametrize('canonical', [False, True])
def test_kill_9_at_a_random_moment_then_repair_keeps_all_but_the_last_second(
        procs, tmp_path, canonical):
    seed = random.randrange(10 ** 6)
    rng = random.Random(seed)
    bag = tmp_path / 'bag'
    topics = ['/probe/a', '/probe/b']
    sent = []                             # (wall time published, topic, index)
    with Probe(procs.domain_id) as probe:
        pubs = {t: probe.publisher(type(pressure(0, 0)), t, reliable()) for t in topics}
        clock_pub = probe.publisher(type(clock(0)), '/clock', reliable(1))
        recorder = procs.start('recorder', 'record_bag.py', '-o', str(bag), '--prefix',
                               '/probe', *(['--canonical'] if canonical else []))
        wait_matched(probe, list(pubs.values()) + ([clock_pub] if canonical else []))
        t0 = time.monotonic()
        kill_at = t0 + rng.uniform(1.5, 5.0)
        i = 0
        # 100 instants per second of wall time, one message per topic and a /clock each:
        # sim time runs at the wall clock's pace, so in canonical mode the recorder holds
        # the last 2 s (its window) unsorted when it dies.
        while time.monotonic() < kill_at:
            stamp = i * 10_000_000
            for topic in topics:
                pubs[topic].publish(pressure(i, stamp))
                sent.append((time.monotonic(), topic, i))
            clock_pub.publish(clock(stamp))
            i += 1
            probe.spin_for(max(0.0, t0 + i * 0.01 - time.monotonic()))
        os.killpg(recorder.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        assert recorder.wait(10) == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    line = repair(bag, procs.env)
    got = bag_messages(bag)
    received = {(topic, int(m.fluid_pressure)) for topic in topics for _, m in got.get(topic, [])}
    due = {(topic, k) for t, topic, k in sent if t <= t_kill - 1.0}
    missing = sorted(due - received)
    info = f'seed {seed}, kill after {t_kill - t0:.2f} s, {len(sent)} sent: {line}'
    assert not missing, f'{len(missing)} missing, first {missing[:5]}; {info}'
    assert received <= {(topic, k) for _, topic, k in sent}, info
    n = sum(len(v) for v in got.values())
    assert f'repaired: {n} messages on ' in line
    lost_at = [t for t, topic, k in sent if (topic, k) not in received]
    print(f'kill -9 after {t_kill - t0:.2f} s: {len(lost_at)} of {len(sent)} messages not '
          'in the repaired bag' + (f', all published in the last {t_kill - min(lost_at):.3f} s'
                                   if lost_at else ''))
    assert (bag / 'bag.mcap.damaged').exists()
    if canonical:
        # Log time = header stamp.
        for topic in topics:
            assert all(t == int(round(m.fluid_pressure)) * 10_000_000 for t, m in got[topic])


# ----------------------------------------------------------------------------- full disk
@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB tmpfs, unmounted afterwards (root only)."""
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    disk = tmp_path / 'disk'
    disk.mkdir()
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(disk)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    yield disk
    if subprocess.run(['umount', str(disk)], capture_output=True).returncode != 0:
        subprocess.run(['umount', '-l', str(disk)], capture_output=True)


@pytest.mark.parametrize('canonical', [False, True])
def test_full_disk_stops_with_one_line_and_a_readable_bag(procs, small_disk, canonical):
    from sensor_msgs.msg import Image
    bag = small_disk / 'bag'
    try:
        with Probe(procs.domain_id) as probe:
            pub = probe.publisher(Image, '/probe/image', reliable())
            clock_pub = probe.publisher(type(clock(0)), '/clock', reliable(1))
            recorder = start_split(procs, 'recorder', '-o', str(bag), '--prefix', '/probe',
                                   *(['--canonical'] if canonical else []))
            wait_matched(probe, [pub] + ([clock_pub] if canonical else []))
            img = Image(height=100, width=100, encoding='mono8', step=100,
                        data=bytes(range(256)) * 39)      # 10 kB: 2 MiB in ~200 messages
            i = 0
            deadline = time.monotonic() + 60
            while recorder.poll() is None and time.monotonic() < deadline:
                img.header.stamp.sec, img.header.stamp.nanosec = divmod(i * 10 ** 7, 10 ** 9)
                pub.publish(img)
                clock_pub.publish(clock(i * 10 ** 7))
                i += 1
                probe.spin_for(0.002)
        assert recorder.wait(20) == EXIT_WRITE_ERROR, output(procs, 'recorder', 'err')
        err = output(procs, 'recorder', 'err')
        assert 'Traceback' not in err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1, err
        assert lines[0].startswith(f'record_bag: error: {bag}: write failed: No space left on '
                                   'device (ENOSPC); recording stopped; the bag is closed and '
                                   'readable with '), lines[0]
        # Readable as it is, without --repair.
        got = bag_messages(bag)['/probe/image']
        meta = metadata(bag)
        assert meta['message_count'] == len(got) > 50
        stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for _, m in got]
        assert sorted(stamps) == [k * 10 ** 7 for k in range(len(got))]   # a gapless prefix
        assert all(bytes(m.data) == bytes(img.data) for _, m in got)
        rec = recording(bag)
        assert rec['write_error'] == 'No space left on device (ENOSPC)'
        assert rec['topics']['/probe/image']['received'] >= len(got)
        assert not (bag / '.record_bag.reserve').exists()
        assert 'nothing to repair' in repair(bag, procs.env)
        out = output(procs, 'recorder', 'out')
        assert f'record_bag: wrote {len(got)} messages on 1 topics to {bag}' in out
    finally:
        procs.stop()                      # before the fixture unmounts the disk


def test_bag_that_cannot_start_is_one_line(procs, small_disk):
    filler = small_disk / 'filler'
    subprocess.run(['dd', 'if=/dev/zero', f'of={filler}', 'bs=64k', 'count=40'],
                   capture_output=True)     # fills the 2 MiB disk (dd stops at ENOSPC)
    done = subprocess.run([sys.executable, str(SCRIPTS / 'record_bag.py'), '-o',
                           str(small_disk / 'bag')], env=procs.env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == EXIT_WRITE_ERROR
    assert done.stderr.strip() == (f'record_bag: error: {small_disk / "bag"}: cannot start the '
                                   'bag: No space left on device (ENOSPC)')
    assert list((small_disk / 'bag').iterdir()) == []


# ----------------------------------------------------------------------------- loss
def test_losses_are_counted_per_publisher_and_reported(procs, tmp_path):
    """A recorder slowed to 5 ms per message behind a burst of 3000 messages: its queue
    (1000) overflows. What it lost is exactly the gaps between the first and the last
    message it received; a quiet topic is complete; a topic with two publishers has no
    expected count. Exit code 4."""
    bag = tmp_path / 'bag'
    with Probe(procs.domain_id) as probe:
        flood = probe.publisher(type(pressure(0, 0)), '/probe/flood', reliable(5))
        quiet = probe.publisher(type(pressure(0, 0)), '/probe/quiet', reliable())
        twins = [probe.publisher(type(pressure(0, 0)), '/probe/twins', reliable())
                 for _ in range(2)]
        recorder = start_split(procs, 'recorder', '-o', str(bag), '--prefix', '/probe',
                               '--test-delay-per-message', '0.005')
        wait_matched(probe, [flood, quiet] + twins)
        for k in range(10):
            quiet.publish(pressure(k, k))
            for twin in twins:
                twin.publish(pressure(k, k))
        for k in range(3000):
            flood.publish(pressure(k, k))
        probe.spin_for(2.0)
        os.killpg(recorder.pid, signal.SIGINT)
        code = recorder.wait(30)
    out = output(procs, 'recorder', 'out')
    assert code == EXIT_LOSS, out + output(procs, 'recorder', 'err')
    got = bag_messages(bag)
    index = [int(m.fluid_pressure) for _, m in got['/probe/flood']]
    expected = max(index) - min(index) + 1
    lost = expected - len(index)
    assert lost > 500
    rec = recording(bag)
    assert rec['complete'] is False
    assert rec['topics']['/probe/flood'] == {'received': len(index), 'expected': expected,
                                             'lost': lost, 'late': 0, 'publishers': 1}
    assert rec['topics']['/probe/quiet'] == {'received': 10, 'expected': 10, 'lost': 0,
                                             'late': 0, 'publishers': 1}
    # Two publishers on one topic: counted per publisher (the GID comes with each
    # message from the source-aware executor), 10 each.
    assert rec['topics']['/probe/twins'] == {'received': 20, 'expected': 20, 'lost': 0,
                                             'late': 0, 'publishers': 2}
    assert rec['totals'] == {'received': len(index) + 30, 'lost': lost, 'late': 0,
                             'unknown': 0}
    last = out.strip().splitlines()[-1]
    assert last == (f'record_bag: wrote {len(index) + 30} messages on 3 topics to {bag}; '
                    f'/probe/flood: lost {lost} of {expected} expected (received {len(index)})')


def test_a_replaced_publisher_is_not_a_loss(procs, tmp_path):
    """A node restarted: the topic's publisher goes, a new one starts again at sequence
    number 1. Identified by the graph (no gid in the message info), it is a new
    stream, not a jump back."""
    bag = tmp_path / 'bag'
    with Probe(procs.domain_id) as probe:
        first = probe.publisher(type(pressure(0, 0)), '/probe/x', reliable())
        recorder = procs.start('recorder', 'record_bag.py', '-o', str(bag), '--prefix',
                               '/probe')
        wait_matched(probe, [first])
        for k in range(60):
            first.publish(pressure(k, k))
        probe.spin_for(0.5)
        probe.node.destroy_publisher(first)
        second = probe.publisher(type(pressure(0, 0)), '/probe/x', reliable())
        wait_matched(probe, [second])
        for k in range(40):
            second.publish(pressure(100 + k, k))
        probe.spin_for(1.0)
        os.killpg(recorder.pid, signal.SIGINT)
        assert recorder.wait(20) == 0, procs.log('recorder')
    assert len(bag_messages(bag)['/probe/x']) == 100
    assert recording(bag)['topics']['/probe/x'] == {'received': 100, 'expected': 100,
                                                    'lost': 0, 'late': 0, 'publishers': 2}


# ----------------------------------------------------------------------------- canonical
def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def record_canonical(procs, bag: Path, order_seed: int, instants=150):
    """The same messages (2 topics + /clock, `instants` instants) published in an order
    and with pauses drawn from order_seed; returns the recorder's exit code."""
    rng = random.Random(order_seed)
    with Probe(procs.domain_id, name=f'probe{order_seed}') as probe:
        pubs = {t: probe.publisher(type(pressure(0, 0)), t, reliable())
                for t in ('/probe/a', '/probe/b')}
        clock_pub = probe.publisher(type(clock(0)), '/clock', reliable(1))
        acks = []
        probe.node.create_subscription(type(clock(0)), '/probe/ack',
                                       lambda m: acks.append(m.clock.sec * 10 ** 9
                                                             + m.clock.nanosec), reliable(1000))
        recorder = procs.start(bag.parent.name, 'record_bag.py', '-o', str(bag), '--topics',
                               '/probe/a', '/probe/b', '/clock', '--canonical',
                               '--ack-topic', '/probe/ack')
        wait_matched(probe, list(pubs.values()) + [clock_pub])
        assert probe.spin_for(30, until=lambda: probe.node.count_publishers('/probe/ack') > 0)
        held = []
        for i in range(instants):
            stamp = i * 100_000_000
            # As the lockstep plant does (recorder_max_lag 1 s): instant i only once the
            # recorder has taken the /clock of i - 10, so no message can trail the
            # recorder's 2 s window, however late the machine delivers it.
            behind = stamp - 1_000_000_000
            assert behind < 0 or probe.spin_for(30, until=lambda: acks and acks[-1] >= behind)
            batch = [(t, pressure(i * (1 + (t == '/probe/b')), stamp)) for t in pubs]
            rng.shuffle(batch)
            for topic, msg in batch:
                if rng.random() < 0.2:
                    held.append((topic, msg))         # published one instant later
                else:
                    pubs[topic].publish(msg)
            clock_pub.publish(clock(stamp))
            keep = held[-1:] if rng.random() < 0.5 else []     # one more instant late
            for topic, msg in held[:len(held) - len(keep)]:
                pubs[topic].publish(msg)
            held = keep
            if rng.random() < 0.1:
                probe.spin_for(rng.uniform(0, 0.05))
        for topic, msg in held:
            pubs[topic].publish(msg)
        end = instants * 100_000_000
        clock_pub.publish(clock(end))
        # Every /clock taken (the last one was published after everything else).
        assert probe.spin_for(60, until=lambda: end in acks), len(acks)
        os.killpg(recorder.pid, signal.SIGINT)
        return recorder.wait(30), acks


def test_canonical_bags_of_different_arrival_orders_are_byte_identical(procs, tmp_path):
    bags = [tmp_path / f'run{k}' / 'bag' for k in (1, 2)]
    results = [record_canonical(procs, bag, k) for k, bag in zip((1, 2), bags)]
    for (code, acks), bag in zip(results, bags):
        assert code == 0, procs.log(bag.parent.name)
        assert acks == [i * 100_000_000 for i in range(151)]      # every /clock, in order
        rec = recording(bag)
        assert rec['complete'] is True and rec['canonical'] is True
        assert rec['topics']['/probe/a'] == {'received': 150, 'expected': 150, 'lost': 0,
                                             'late': 0, 'publishers': 1}
        assert metadata(bag)['message_count'] == 451
    assert sha(bags[0] / 'bag.mcap') == sha(bags[1] / 'bag.mcap')
    assert sha(bags[0] / 'metadata.yaml') == sha(bags[1] / 'metadata.yaml')
    got = bag_messages(bags[0])
    assert [t for t, _ in got['/probe/b']] == [i * 100_000_000 for i in range(150)]
    assert [int(m.fluid_pressure) for _, m in got['/probe/b']] == [2 * i for i in range(150)]


# ----------------------------------------------------------------------------- ack, SIGHUP
def test_every_clock_is_acknowledged_and_sighup_closes_the_bag(procs, tmp_path):
    bag = tmp_path / 'bag'
    n = 300
    with Probe(procs.domain_id) as probe:
        clock_pub = probe.publisher(type(clock(0)), '/clock', reliable(1))
        acks, latency = [], []
        sent_at = {}

        def on_ack(m):
            stamp = m.clock.sec * 10 ** 9 + m.clock.nanosec
            acks.append(stamp)
            latency.append(time.monotonic() - sent_at[stamp])

        probe.node.create_subscription(type(clock(0)), '/probe/ack', on_ack, reliable(1000))
        recorder = procs.start('recorder', 'record_bag.py', '-o', str(bag), '--topics',
                               '/clock', '--ack-topic', '/probe/ack')
        wait_matched(probe, [clock_pub])
        assert probe.spin_for(30, until=lambda: probe.node.count_publishers('/probe/ack') > 0)
        for i in range(1, n + 1):
            sent_at[i * 10 ** 8] = time.monotonic()
            clock_pub.publish(clock(i * 10 ** 8))
            probe.spin_for(0.002)
        assert probe.spin_for(30, until=lambda: len(acks) >= n), len(acks)
        os.killpg(recorder.pid, signal.SIGHUP)
        assert recorder.wait(20) == 0, procs.log('recorder')
    assert acks == [i * 10 ** 8 for i in range(1, n + 1)]
    lat = sorted(latency)
    print(f'ack round trip: p50 {lat[n // 2] * 1e3:.2f} ms, p99 {lat[int(n * 0.99)] * 1e3:.2f} ms')
    got = bag_messages(bag)['/clock']
    assert [m.clock.sec * 10 ** 9 + m.clock.nanosec for _, m in got] == acks
    assert recording(bag)['topics']['/clock']['lost'] == 0
