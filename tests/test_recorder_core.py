"""scripts/recorder_core.py without DDS: MCAP written crash-safe and repaired from any
cut, canonical bags byte-identical whatever the arrival order and flush timing, loss
accounting from sequence numbers, write errors leave a readable bag."""
import errno
import hashlib
import json
import os
import random
import shutil
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import Stores, get_typestore

import recorder_core as core

TS = get_typestore(Stores.ROS2_JAZZY)
PRESSURE = 'sensor_msgs/msg/FluidPressure'
CLOCK = 'rosgraph_msgs/msg/Clock'
INF = QosTime(2147483647, 4294967295)


def qos(depth=100, durability=QosDurability.VOLATILE):
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability, INF, INF,
               QosLiveliness.AUTOMATIC, INF, False)


def pressure(t_ns: int, value: float, frame='p') -> bytes:
    m = TS.types[PRESSURE](
        header=TS.types['std_msgs/msg/Header'](
            stamp=TS.types['builtin_interfaces/msg/Time'](sec=t_ns // 10 ** 9,
                                                          nanosec=t_ns % 10 ** 9),
            frame_id=frame),
        fluid_pressure=value, variance=0.0)
    return bytes(TS.serialize_cdr(m, PRESSURE))


def clock(t_ns: int) -> bytes:
    m = TS.types[CLOCK](clock=TS.types['builtin_interfaces/msg/Time'](
        sec=t_ns // 10 ** 9, nanosec=t_ns % 10 ** 9))
    return bytes(TS.serialize_cdr(m, CLOCK))


def add_topics(writer, names, qos_lists=None):
    msgdef, _ = TS.generate_msgdef(PRESSURE, ros_version=2)
    for i, name in enumerate(names):
        if name == '/clock':
            cdef, _ = TS.generate_msgdef(CLOCK, ros_version=2)
            writer.add_topic(name, CLOCK, cdef, TS.hash_rihs01(CLOCK), [qos(1)])
        else:
            writer.add_topic(name, PRESSURE, msgdef, TS.hash_rihs01(PRESSURE),
                             qos_lists[i] if qos_lists else [qos()])


def read(bag: Path):
    """[(topic, log time, bytes)] in the reader's order, and the connections."""
    with AnyReader([bag]) as reader:
        msgs = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        for c, _, d in reader.messages():
            reader.deserialize(d, c.msgtype)          # every message decodes
        return msgs, {c.topic: c for c in reader.connections}


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


# ----------------------------------------------------------------------------- stamps
def test_stamp_is_decoded_from_the_cdr_bytes_in_either_byte_order():
    t = 1_234 * 10 ** 9 + 567_890_123
    assert core.cdr_stamp_ns(pressure(t, 1.0)) == t
    assert core.cdr_stamp_ns(clock(t)) == t
    big = b'\x00\x00\x00\x00' + (1234).to_bytes(4, 'big') + (567_890_123).to_bytes(4, 'big')
    assert core.cdr_stamp_ns(big) == t
    assert core.cdr_stamp_ns(b'\x00\x01\x00\x00\x01\x00') is None        # too short
    assert core.cdr_stamp_ns(b'\x00\x03\x00\x00' + bytes(8)) is None      # parameter list
    negative = b'\x00\x01\x00\x00' + (-5).to_bytes(4, 'little', signed=True) + bytes(4)
    assert core.cdr_stamp_ns(negative) == 0


# ----------------------------------------------------------------------------- kill -9
def live_copy(bag: Path, dest: Path) -> Path:
    """What a kill -9 right now would leave: the bag folder as it is on disk."""
    shutil.copytree(bag, dest)
    (dest / core.RESERVE_NAME).unlink(missing_ok=True)
    (dest / f'{bag.name}.mcap').rename(dest / f'{dest.name}.mcap')
    return dest


@pytest.mark.parametrize('canonical', [False, True])
def test_every_flushed_message_survives_a_kill_and_the_repair(tmp_path, canonical):
    """A copy of the bag folder as it is on disk at some moment (what a kill -9 then
    leaves) repairs to a bag with every message received up to the last flush (in
    canonical mode also those still held for sorting), nothing else, byte for byte."""
    now = FakeClock()
    w = core.BagWriter(tmp_path / 'bag', canonical=canonical, flush_period=0.5, now=now,
                       chunk_bytes=4096)
    add_topics(w, ['/a', '/b', '/clock'])
    sent, snapshots = [], []
    flushed = 0                                          # len(sent) at the last flush
    for i in range(400):
        t = i * 50_000_000                               # 20 Hz of sim time
        for topic, data in (('/a', pressure(t, i)), ('/b', pressure(t, -i)),
                            ('/clock', clock(t))):
            w.write(topic, data, t)
            sent.append((topic, t, data))
        w.clock(t)
        now.t += 0.03                                    # 0.6x the wall clock
        last = w.last_flush
        w.tick()
        if w.last_flush != last:
            flushed = len(sent)
        if i % 37 == 5:
            snapshots.append((flushed, len(sent), live_copy(w.bag, tmp_path / f'kill{i}')))
    assert len(snapshots) == 11
    for n_flushed, n_sent, bag in snapshots:
        result = core.repair(bag)
        assert result.repaired, result.line
        assert (bag / f'{bag.name}.mcap.damaged').exists()
        msgs, conns = read(bag)
        assert len(msgs) == result.messages
        assert set(sent[:n_flushed]) <= set(msgs) <= set(sent[:n_sent])
        assert n_sent - n_flushed <= 3 * 17              # 0.5 s / 0.03 s ticks
        if n_flushed:
            assert set(conns) == {'/a', '/b', '/clock'}
        for c in conns.values():
            assert c.digest == TS.hash_rihs01(c.msgtype)
            assert c.ext.offered_qos_profiles == ([qos(1)] if c.topic == '/clock' else [qos()])
    w.close()
    msgs, _ = read(w.bag)
    assert sorted(msgs) == sorted(sent)
    assert not (w.bag / core.RESERVE_NAME).exists()
    assert core.repair(w.bag).repaired is False            # a good bag is left alone


@pytest.mark.parametrize('canonical', [False, True])
def test_stale_or_random_bytes_after_the_data_are_dropped(tmp_path, canonical):
    """Whatever follows the last complete chunk (random bytes, or a stale copy of any
    part of the file, as an interrupted overwrite could leave) adds no message that
    was not sent and loses none that was flushed."""
    now = FakeClock()
    w = core.BagWriter(tmp_path / 'bag', canonical=canonical, flush_period=0.5, now=now,
                       chunk_bytes=3000)
    add_topics(w, ['/a', '/b'])
    sent = set()
    for i in range(300):
        t = i * 50_000_000
        for topic in ('/a', '/b'):
            data = pressure(t, i, frame='f' * (i * 7 % 50))
            w.write(topic, data, t)
            sent.add((topic, t, data))
        w.clock(t)
    w.clock(10 ** 12)                         # everything released
    w.flush()
    valid = w.mcap_path.read_bytes()
    rng = random.Random(11)
    for k in range(16):
        if k % 2:
            junk = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 3000)))
        else:
            start = rng.randrange(len(valid))
            junk = valid[start:start + rng.randint(1, 5000)]
        bag = tmp_path / f'junk{k}'
        bag.mkdir()
        (bag / f'junk{k}.mcap').write_bytes(valid + junk)
        result = core.repair(bag)
        msgs = read(bag)[0]
        assert set(msgs) == sent, k
        assert result.dropped <= len(junk)
    w.close()


def test_repair_of_a_file_cut_at_any_offset_keeps_the_complete_messages_only(tmp_path):
    """Cut the MCAP of an unclosed recording at many offsets (inside chunks, records,
    indexes): the repair gives back exactly a prefix of the messages, never garbage."""
    now = FakeClock()
    w = core.BagWriter(tmp_path / 'bag', flush_period=0.1, now=now, chunk_bytes=2048)
    add_topics(w, ['/a', '/b'])
    sent = []
    for i in range(300):
        for topic in ('/a', '/b'):
            data = pressure(i * 10 ** 8, i if topic == '/a' else -i, frame='x' * (i % 40))
            w.write(topic, data, i * 10 ** 8)
            sent.append((topic, i * 10 ** 8, data))
        now.t += 0.05
        w.tick()
    w.flush()
    full = w.mcap_path.read_bytes()
    offsets = sorted(random.Random(7).sample(range(len(full)), 100)) + [len(full)]
    committed = sorted(w.file.index, key=lambda c: c.offset)
    header = len(w.file.header)
    for cut in offsets:
        bag = tmp_path / f'cut{cut}'
        bag.mkdir()
        (bag / f'cut{cut}.mcap').write_bytes(full[:cut])
        result = core.repair(bag)
        msgs = read(bag)[0] if result.messages else []
        got = set(msgs)
        assert len(got) == len(msgs) and got <= set(sent)  # nothing that was not sent
        assert sent[:len(msgs)] == [m for m in sent if m in got], cut   # a prefix
        complete = [c for c in committed if c.offset + c.length + c.index_length <= cut]
        assert len(msgs) >= sum(sum(c.counts.values()) for c in complete), cut
        good_end = (complete[-1].offset + complete[-1].length + complete[-1].index_length
                    if complete else min(cut, header))
        assert 0 <= result.dropped <= cut - good_end, cut
    w.close()


def test_repair_reports_and_refuses_clearly(tmp_path, capsys):
    import record_bag
    assert record_bag.main(['--repair', str(tmp_path / 'nope')]) == core.EXIT_USAGE
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'x.mcap').write_bytes(b'not an mcap at all')
    assert record_bag.main(['--repair', str(tmp_path / 'x')]) == core.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'record_bag: error: {tmp_path / "nope"}: no such bag directory or file',
                   f'record_bag: error: {tmp_path / "x" / "x.mcap"}: not an MCAP file '
                   '(bad magic)']
    # A 0-byte file (killed before the first write) becomes an empty, readable bag.
    (tmp_path / 'y').mkdir()
    (tmp_path / 'y' / 'y.mcap').write_bytes(b'')
    assert record_bag.main(['--repair', str(tmp_path / 'y')]) == 0
    out = capsys.readouterr().out
    assert 'repaired: 0 messages on 0 channels, no messages; 0 bytes of torn tail' in out
    assert read(tmp_path / 'y')[0] == []


def test_repair_line_says_what_was_recovered(tmp_path, capsys):
    import record_bag
    w = core.BagWriter(tmp_path / 'bag', flush_period=0.5)
    add_topics(w, ['/a'])
    for i in range(11):
        w.write('/a', pressure(i * 10 ** 8, i), 5 * 10 ** 9 + i * 10 ** 8)
    w.flush()
    size = w.mcap_path.stat().st_size
    with open(w.mcap_path, 'ab') as f:
        f.write(b'\x06' + (1000).to_bytes(8, 'little') + b'torn')      # a torn chunk
    assert record_bag.main(['--repair', str(w.bag)]) == 0
    line = capsys.readouterr().out.strip()
    assert line == (f'record_bag: {w.bag}: repaired: 11 messages on 1 channels, 1.000 s of log '
                    f'time from 5.000 s; 13 bytes of torn tail dropped; original kept as '
                    f'bag.mcap.damaged')
    assert (w.bag / 'bag.mcap.damaged').stat().st_size == size + 13
    meta = yaml.safe_load((w.bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 11
    assert json.loads(meta['custom_data']['utm_auv.repair']) == {
        'bytes_dropped': 13, 'messages': 11, 'source': 'bag.mcap.damaged'}
    assert record_bag.main(['--repair', str(w.bag)]) == 0
    assert 'nothing to repair' in capsys.readouterr().out


# ----------------------------------------------------------------------------- canonical
def canonical_run(bag: Path, order_seed, late=None, flush_every=7):
    """The fixed message set of 60 instants x 3 topics (+ /clock) offered in an order
    shuffled within 1.5 s of sim time (window 2 s), topics registered in a shuffled
    order with their publishers' QoS in a shuffled order, flushed every `flush_every`
    arrivals on a fake wall clock. `late`: one message held back until 3 s later."""
    rng = random.Random(order_seed)
    now = FakeClock()
    bag.parent.mkdir(parents=True, exist_ok=True)
    w = core.BagWriter(bag, canonical=True, window_ns=2 * 10 ** 9, flush_period=0.5, now=now,
                       chunk_bytes=8192)
    names = ['/c', '/a', '/b', '/clock']
    rng.shuffle(names)
    q2 = qos(10, QosDurability.TRANSIENT_LOCAL)
    lists = {'/a': [qos(), q2, qos()], '/b': [qos()], '/c': [q2, qos()]}
    for name in lists.values():
        rng.shuffle(name)
    add_topics(w, names, [lists.get(n) for n in names])
    arrivals = []
    for i in range(60):
        t = i * 10 ** 8
        for topic in ('/a', '/b', '/c'):
            data = pressure(t, i * {'/a': 1, '/b': 2, '/c': 3}[topic])
            delay = rng.uniform(0, 1.5e9)
            if late == (topic, i):
                delay = 3e9
            arrivals.append((t + delay, topic, data))
        arrivals.append((t, '/clock', clock(t)))
    arrivals.sort(key=lambda a: (a[0], rng.random()))
    for k, (_, topic, data) in enumerate(arrivals):
        w.write(topic, data, 0)
        if topic == '/clock':
            w.clock(core.cdr_stamp_ns(data))
        if k % flush_every == 0:
            now.t += 0.6
            w.tick()
    w.close()
    return w


def test_canonical_bags_are_byte_identical_whatever_the_arrival(tmp_path):
    runs = [canonical_run(tmp_path / f'r{seed}' / 'bag', seed, flush_every=fe)
            for seed, fe in ((1, 3), (2, 11), (3, 1000))]
    assert len({sha(r.mcap_path) for r in runs}) == 1
    assert len({sha(r.bag / 'metadata.yaml') for r in runs}) == 1
    assert all(not r.late for r in runs)
    msgs, conns = read(runs[0].bag)
    assert len(msgs) == 240
    # Log time = header stamp; the file order is (log time, topic, bytes).
    assert all(core.cdr_stamp_ns(d) == t for _, t, d in msgs)
    assert [(t, topic) for topic, t, _ in msgs] == sorted((t, topic) for topic, t, _ in msgs)
    # Connection ids follow the first message written (/a, /b, /c, /clock at t = 0).
    assert [conns[n].id for n in ('/a', '/b', '/c', '/clock')] == [1, 2, 3, 4]
    assert conns['/a'].ext.offered_qos_profiles == core.canonical_qos(
        [qos(), qos(10, QosDurability.TRANSIENT_LOCAL)])
    assert len(conns['/a'].ext.offered_qos_profiles) == 2


def test_a_message_behind_the_window_is_written_and_counted_late(tmp_path):
    good = canonical_run(tmp_path / 'good' / 'bag', 1)
    w = canonical_run(tmp_path / 'late' / 'bag', 1, late=('/b', 20))
    assert w.late == {'/b': 1}
    msgs, _ = read(w.bag)
    assert len(msgs) == 240                      # still written
    assert sha(w.mcap_path) != sha(good.mcap_path)
    stamp = 20 * 10 ** 8
    assert ('/b', stamp, pressure(stamp, 40)) in msgs


def test_canonical_tail_is_gone_from_the_closed_file(tmp_path):
    """Flushing writes tails; the closed file equals one written without any flush."""
    a = canonical_run(tmp_path / 'a' / 'bag', 5, flush_every=1)
    b = canonical_run(tmp_path / 'b' / 'bag', 5, flush_every=10 ** 6)
    assert sha(a.mcap_path) == sha(b.mcap_path)


# ----------------------------------------------------------------------------- loss
def test_loss_accounting_from_sequence_numbers():
    acc = core.LossAccount()
    for seq in [1, 2, 3, 6, 7, 5, 10]:                  # 4, 8, 9 missing; 5 came late
        acc.message('/a', seq, b'g1')
    for seq in [40, 41, 42]:                            # joined late: not lost
        acc.message('/b', seq, b'g2', inferred=True)
    for seq in [1, 2, 3]:                               # /b's publisher restarted
        acc.message('/b', seq, b'g2', inferred=True)
    acc.publishers('/c', 3)
    for seq in [1, 1, 2]:                               # three publishers, no gid
        acc.message('/c', seq, None)
    acc.message('/d', 7, b'g4')
    acc.message('/d', 7, b'g4')                         # a duplicate (gid known)
    acc.message('/d', 3, b'g4')                         # reordered before the first
    rep = acc.report(late={'/a': 2})
    assert rep['topics']['/a'] == {'received': 7, 'expected': 10, 'lost': 3, 'late': 2,
                                   'publishers': 1}
    assert rep['topics']['/b'] == {'received': 6, 'expected': 6, 'lost': 0, 'late': 0,
                                   'publishers': 2}            # before and after the restart
    assert rep['topics']['/c'] == {'received': 3, 'expected': None, 'lost': 0, 'late': 0,
                                   'publishers': 3, 'note': 'expected unknown (3 publishers)'}
    assert rep['topics']['/d'] == {'received': 3, 'expected': 5, 'lost': 3, 'late': 0,
                                   'publishers': 1}
    assert rep['totals'] == {'received': 19, 'lost': 6, 'late': 2, 'unknown': 1}
    assert rep['complete'] is False
    line = core.report_line(rep)
    assert line == ('/a: lost 3 of 10 expected, 2 late (received 7); '
                    '/d: lost 3 of 5 expected (received 3); '
                    'expected unknown on /c (3 publishers)')
    assert json.loads(core.report_json(rep, canonical=False))['totals']['lost'] == 6


def test_loss_accounting_of_a_complete_recording():
    acc = core.LossAccount()
    for seq in range(1, 101):
        acc.message('/a', seq, b'g')
        acc.message('/b', seq + 1000, b'h', inferred=True)
    acc.message('/a', 0, b'g')                           # 0: rmw without sequence numbers
    rep = acc.report()
    assert rep['complete'] is True
    assert rep['topics']['/a']['expected'] is None and rep['topics']['/a']['received'] == 101
    assert rep['topics']['/b'] == {'received': 100, 'expected': 100, 'lost': 0, 'late': 0,
                                   'publishers': 1}
    assert core.report_line(rep).startswith('complete: no message lost')


def test_gaps_filled_out_of_order_in_any_pattern():
    rng = random.Random(3)
    for _ in range(200):
        n = rng.randint(1, 60)
        seqs = [s for s in range(1, n + 1) if rng.random() < 0.7] or [1]
        arrival = seqs[:]
        rng.shuffle(arrival)
        arrival.remove(min(seqs))
        arrival.insert(0, min(seqs))          # the first one seen opens the stream
        acc = core.LossAccount()
        for s in arrival:
            acc.message('/t', s, b'g')
        t = acc.report()['topics']['/t']
        assert t['expected'] == max(seqs) - min(seqs) + 1
        assert t['lost'] == t['expected'] - len(seqs)


# ----------------------------------------------------------------------------- disk
class FullDisk:
    """A disk of `capacity` bytes under `root`: os.pwrite and os.posix_fallocate of
    recorder_core fail with ENOSPC (pwrite after writing what fits, as Linux does)
    once the files under root would exceed it. `steal`: another process takes the
    space the deleted reserve gives back."""

    def __init__(self, monkeypatch, root: Path, capacity: int, steal=False):
        self.root, self.capacity = root, capacity
        real_pwrite, real_fallocate, real_unlink = os.pwrite, os.posix_fallocate, Path.unlink

        def free():
            return self.capacity - sum(p.stat().st_size for p in root.rglob('*') if p.is_file())

        def pwrite(fd, data, offset):
            size = os.fstat(fd).st_size
            room = free() - max(0, offset + len(data) - size)
            if room >= 0:
                return real_pwrite(fd, data, offset)
            fits = len(data) + room
            if fits <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real_pwrite(fd, bytes(data[:fits]), offset)

        def fallocate(fd, offset, length):
            if free() - max(0, offset + length - os.fstat(fd).st_size) < 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real_fallocate(fd, offset, length)

        def unlink(path, missing_ok=False):
            if steal and path.name == core.RESERVE_NAME and path.exists():
                self.capacity -= path.stat().st_size
            return real_unlink(path, missing_ok=missing_ok)

        monkeypatch.setattr(core.os, 'pwrite', pwrite)
        monkeypatch.setattr(core.os, 'posix_fallocate', fallocate)
        monkeypatch.setattr(Path, 'unlink', unlink)


@pytest.mark.parametrize('canonical', [False, True])
def test_disk_full_closes_the_bag_readable(tmp_path, monkeypatch, canonical):
    FullDisk(monkeypatch, tmp_path, capacity=core.RESERVE_MIN + 60_000)
    now = FakeClock()
    w = core.BagWriter(tmp_path / 'bag', canonical=canonical, now=now, chunk_bytes=4096,
                       custom_data=lambda: {'k': 'v'})
    add_topics(w, ['/a', '/clock'])
    sent = 0
    for i in range(5000):
        t = i * 10 ** 8
        w.write('/a', pressure(t, i), t)
        w.clock(t)
        sent += 1
        now.t += 0.1
        w.tick()
        if w.error is not None:
            break
    assert w.error is not None and i < 4000
    assert w.error.line.startswith(f'{w.bag}: write failed: No space left on device (ENOSPC); '
                                   'recording stopped; the bag is closed and readable with all ')
    w.write('/a', pressure(0, 0), 0)                 # no-ops now, no second error
    w.flush()
    assert w.close() is None
    msgs, _ = read(w.bag)
    # Everything received is there (it fitted once the reserve was gone).
    assert [d for _, _, d in msgs] == [pressure(k * 10 ** 8, k) for k in range(sent)]
    meta = yaml.safe_load((w.bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == sent and meta['custom_data'] == {'k': 'v'}
    assert not (w.bag / core.RESERVE_NAME).exists()


def test_disk_full_without_room_for_the_pending_data_keeps_the_complete_chunks(
        tmp_path, monkeypatch):
    FullDisk(monkeypatch, tmp_path, capacity=100_000)
    now = FakeClock()
    w = core.BagWriter(tmp_path / "bag", now=now, chunk_bytes=60_000, reserve_min=10_000,
                       flush_period=100.0)       # chunks cut at 60 kB only
    add_topics(w, ['/a'])
    for i in range(5000):
        w.write('/a', pressure(i, i), i)
        now.t += 0.002
        w.tick()
        if w.error is not None:
            break
    on_disk = w.file.stats().messages
    assert 0 < on_disk < i + 1
    assert w.error.line.endswith(f'the bag is closed and readable with {on_disk} messages '
                                 f'({i + 1 - on_disk} received messages did not fit)')
    msgs, _ = read(w.bag)
    assert [d for _, _, d in msgs] == [pressure(k, k) for k in range(on_disk)]


def test_disk_full_with_no_room_at_all_says_to_repair(tmp_path, monkeypatch):
    disk = FullDisk(monkeypatch, tmp_path, capacity=core.RESERVE_MIN + 40_000, steal=True)
    now = FakeClock()
    w = core.BagWriter(tmp_path / 'bag', now=now, chunk_bytes=4096)
    add_topics(w, ['/a'])
    for i in range(5000):
        w.write('/a', pressure(i, i), i)
        now.t += 0.1
        w.tick()
        if w.error is not None:
            break
    assert w.error.line.endswith(f'closing it failed too (No space left on device (ENOSPC)): '
                                 f'run `record_bag.py --repair {w.bag}` when there is space')
    assert not (w.bag / 'metadata.yaml').exists()
    disk.capacity = 10 ** 9                              # space again
    result = core.repair(w.bag)
    assert result.repaired
    msgs, _ = read(w.bag)
    assert [d for _, _, d in msgs] == [pressure(k, k) for k in range(len(msgs))]
    assert len(msgs) >= i - 60
