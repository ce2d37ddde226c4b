"""The recording core of scripts/record_bag.py, without rclpy: an MCAP writer that is
safe against kill -9 and a full disk, per-publisher loss accounting from sequence
numbers, canonical (byte-reproducible) message order, and the repair of a torn MCAP.

The MCAP written here has the layout rosbags 0.11.9 writes (and `ros2 bag` reads):
magic, header (profile "ros2"), then chunks (uncompressed, each followed by one
message index per channel), then a rosbag2 metadata record, DataEnd, the summary
(schemas, channels, chunk indexes, metadata index, statistics, summary offsets),
footer, magic. Schema and channel records are written inside the chunk where their
first message is, as rosbags does, so a torn file still defines every channel before
its messages. Differences, all within the MCAP spec: every chunk carries the CRC-32 of
its records (the repair relies on it to tell a complete chunk from leftover bytes);
message indexes are sorted by log time; channel metadata holds `topic_type_hash`
besides `offered_qos_profiles` (as rosbag2's own MCAP plugin writes), so the type
hash survives a crash.

Writes go straight to the file descriptor (os.pwrite, no Python buffer): a complete
chunk is in the kernel's page cache, where a kill -9 cannot take it, as soon as the
call returns. What can be lost is only what is still in this process's memory:

* the pending chunk, closed and written at least every `flush_period` s of wall time
  (`BagWriter.tick`);
* in canonical mode also the messages held for sorting. Canonical chunk boundaries
  must not depend on wall time, so there each flush writes a *tail* instead: one
  extra chunk, after the last complete one, holding the pending chunk's records plus
  every held message (with provisional schema/channel records for connections not
  added yet). The next flush writes the chunks completed since then *over* that tail
  and a new tail after them, in one pwrite (the file only grows: the new bytes hold
  everything the old tail held, so no stale bytes are left behind; were it shorter,
  it is truncated). Close writes the last chunks over the tail and the summary after
  them. The final file never contains a tail, a file cut by kill -9 ends with one,
  and `repair` reads it like any other chunk.

rosbags' own McapWriter is not used: cutting the file back to a known offset after a
write error, writing the summary of exactly the chunks on disk, and the tail all need
control of offsets and of the index that its private state does not give.

A write error (ENOSPC, EIO, ...) makes the writer stop and *salvage*: it deletes a
reserve file (`.record_bag.reserve` in the bag folder, at least 256 KiB and twice the
expected size of summary and metadata, preallocated with posix_fallocate and grown as
the index grows), truncates the MCAP to the end of the last complete chunk, writes
what is still in memory if it fits, else only the summary, footer and metadata.yaml.
The bag is then readable without --repair; only if even that fails does the error
say to run --repair.
"""
from __future__ import annotations

import errno
import heapq
import functools
import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, NamedTuple

import yaml

MAGIC = b'\x89MCAP0\r\n'
LIBRARY = 'utm_auv record_bag'        # no version, no date: canonical bags compare equal
RESERVE_NAME = '.record_bag.reserve'
RESERVE_MIN = 256 * 1024
CHUNK_BYTES = 1 << 20
U64_MAX = 2 ** 64 - 1

EXIT_OK = 0           # complete: every message expected was received (and in order)
EXIT_ERROR = 1        # could not run (e.g. ROS failed to start); repair: nothing to repair from
EXIT_USAGE = 2        # bad command line or input path
EXIT_WRITE_ERROR = 3  # the disk refused a write; what was written so far is kept readable
EXIT_LOSS = 4         # recorded, but messages were lost or (--canonical) arrived late

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_STATISTICS = 7, 8, 9, 11
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 12, 13, 14, 15

_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_MSG_HEAD = struct.Struct('<BQHIQQ')   # opcode, record length, channel, sequence, log, publish


def _record(op: int, body: bytes) -> bytes:
    return bytes((op,)) + _U64.pack(len(body)) + body


def _string(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _map(entries: dict) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in entries.items())
    return _U32.pack(len(body)) + body


def schema_record(sid: int, name: str, encoding: str, data: str) -> bytes:
    return _record(OP_SCHEMA, _U16.pack(sid) + _string(name) + _string(encoding)
                   + _string(data))


def channel_record(cid: int, sid: int, topic: str, metadata: dict) -> bytes:
    return _record(OP_CHANNEL, struct.pack('<HH', cid, sid) + _string(topic) + _string('cdr')
                   + _map(metadata))


def message_record(cid: int, log_time: int, data: bytes, publish_time: int | None = None) -> bytes:
    head = _MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), cid, 0, log_time,
                          log_time if publish_time is None else publish_time)
    return head + data


def chunk_record(records: bytes, start: int, end: int) -> bytes:
    body = (struct.pack('<QQQI', start, end, len(records), zlib.crc32(records))
            + _string('') + _U64.pack(len(records)) + records)
    return _record(OP_CHUNK, body)


def cdr_stamp_ns(data: bytes) -> int | None:
    """The stamp at the start of a CDR message (std_msgs/Header.stamp, or the
    builtin_interfaces/Time of rosgraph_msgs/Clock) in ns: int32 sec + uint32 nanosec
    right after the 4-byte encapsulation header, byte order from its id. None for a
    message too short or in an encoding where the first member does not follow the
    header directly (parameter lists). Negative times are clamped to 0."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1, 6, 7):
        return None
    sec, nsec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return max(0, sec * 1_000_000_000 + nsec)


def qos_yaml(profiles: list) -> str:
    """rosbags Qos list -> the YAML string of channel metadata (v9 keys)."""
    return _qos_yaml(tuple(profiles))


@functools.lru_cache(maxsize=1024)
def _qos_yaml(profiles: tuple) -> str:
    """qos_yaml, once per set of profiles (Qos is a NamedTuple): the canonical writer
    asks again for every topic without a connection yet at every flush, and PyYAML's
    dump took most of the recorder's time (``benchmarks/bench_instant.py``)."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    if not profiles:
        return ''
    return yaml.safe_dump(dump_qos_v9(list(profiles)), default_flow_style=False,
                          sort_keys=False).strip()


def canonical_qos(profiles: list) -> list:
    """Profiles deduplicated and sorted: the same set of publishers gives the same list
    whatever order (and however many of each) discovery found them in."""
    unique = {qos_yaml([p]): p for p in profiles}
    return [unique[k] for k in sorted(unique)]


def msgdef_encoding(msgdef: str) -> str:
    return 'ros2idl' if msgdef.startswith('=' * 80 + '\nIDL: ') else 'ros2msg'


class ChunkIndex(NamedTuple):
    start: int                 # message log times, 0/0 for a chunk without messages
    end: int
    offset: int                # of the chunk record in the file
    length: int                # of the chunk record
    index_offsets: tuple       # ((channel id, offset of its message index), ...)
    index_length: int          # bytes of message indexes after the chunk
    size: int                  # uncompressed = compressed records size
    counts: dict               # channel id -> messages


@dataclass
class Stats:
    counts: dict               # channel id -> messages
    start: int
    end: int
    chunks: int

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


class McapFile:
    """One MCAP file, written append-only through a raw file descriptor. Raises OSError
    on a write error and stays consistent: `end` is the end of the last complete chunk
    (with its message indexes) on disk, `index` describes exactly those chunks."""

    def __init__(self, path: Path, chunk_bytes: int = CHUNK_BYTES,
                 reserve: Path | None = None, reserve_min: int = RESERVE_MIN):
        self.path = Path(path)
        self.chunk_bytes = chunk_bytes
        self.reserve, self.reserve_min, self.reserve_size = reserve, reserve_min, 0
        self.schemas: list[bytes] = []            # records, schema id = position + 1
        self.channels: list[bytes] = []           # records, channel id = position + 1
        self.index: list[ChunkIndex] = []         # chunks on disk
        self.closed: list[tuple[bytes, ChunkIndex]] = []   # complete, not on disk yet
        self.fd = None
        self.grow_reserve()
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        self.header = MAGIC + _record(OP_HEADER, _string('ros2') + _string(LIBRARY))
        self.end = 0                              # complete data on disk
        self.length = 0                           # file length (complete data + tail)
        self.next_offset = len(self.header)       # where the next closed chunk goes
        self._new_chunk()
        self._pwrite(self.header, 0)
        self.end = self.length = len(self.header)

    # -- records
    def add_schema(self, name: str, encoding: str, data: str) -> int:
        sid = len(self.schemas) + 1
        rec = schema_record(sid, name, encoding, data)
        self.schemas.append(rec)
        self.buf += rec
        return sid

    def add_channel(self, topic: str, sid: int, metadata: dict) -> int:
        cid = len(self.channels) + 1
        rec = channel_record(cid, sid, topic, metadata)
        self.channels.append(rec)
        self.buf += rec
        return cid

    def write(self, cid: int, log_time: int, data: bytes, publish_time: int | None = None) -> bool:
        """Append a message to the pending chunk; True when that closed the chunk
        (it reached chunk_bytes)."""
        self.msgidx.setdefault(cid, []).append((log_time, len(self.buf)))
        self.buf += message_record(cid, log_time, data, publish_time)
        self.cstart = min(self.cstart, log_time)
        self.cend = max(self.cend, log_time)
        if len(self.buf) >= self.chunk_bytes:
            self.close_chunk()
            return True
        return False

    @property
    def pending_messages(self) -> int:
        return sum(len(v) for v in self.msgidx.values())

    def _new_chunk(self):
        self.buf = bytearray()
        self.msgidx: dict[int, list] = {}
        self.cstart, self.cend = U64_MAX, 0

    def close_chunk(self):
        """Pending records -> a complete chunk (+ message indexes) waiting for commit()."""
        if not self.buf:
            return
        records = bytes(self.buf)
        start, end = (self.cstart, self.cend) if self.msgidx else (0, 0)
        chunk = chunk_record(records, start, end)
        parts, offsets = [chunk], []
        pos = self.next_offset + len(chunk)
        for cid in sorted(self.msgidx):
            entries = sorted(self.msgidx[cid])
            flat = [v for e in entries for v in e]
            rec = _record(OP_MESSAGE_INDEX, struct.pack(f'<HI{len(flat)}Q', cid, 8 * len(flat),
                                                        *flat))
            offsets.append((cid, pos))
            pos += len(rec)
            parts.append(rec)
        ci = ChunkIndex(start, end, self.next_offset, len(chunk), tuple(offsets),
                        pos - self.next_offset - len(chunk), len(records),
                        {cid: len(v) for cid, v in self.msgidx.items()})
        self.closed.append((b''.join(parts), ci))
        self.next_offset = pos
        self._new_chunk()

    def tail(self, extra: bytes = b'', start: int = U64_MAX, end: int = 0) -> bytes:
        """A chunk of the pending records plus `extra` records, for crash safety only."""
        records = bytes(self.buf) + extra
        if not records:
            return b''
        start, end = min(start, self.cstart), max(end, self.cend)
        return chunk_record(records, *((start, end) if end >= start else (0, 0)))

    def commit(self, tail: bytes = b''):
        """Write the closed chunks at the end of the complete data and `tail` after them,
        in one call; drop whatever longer tail was there before."""
        data = b''.join(d for d, _ in self.closed)
        if data or tail:
            self.grow_reserve()
            self._pwrite(data + tail, self.end)
        self.end += len(data)
        self.index.extend(ci for _, ci in self.closed)
        self.closed = []
        new_length = self.end + len(tail)
        if self.length > new_length:
            os.ftruncate(self.fd, new_length)
        self.length = new_length

    # -- summary
    def stats(self) -> Stats:
        counts: dict[int, int] = {}
        for ci in self.index:
            for cid, n in ci.counts.items():
                counts[cid] = counts.get(cid, 0) + n
        timed = [ci for ci in self.index if ci.counts]
        return Stats(counts, min((c.start for c in timed), default=0),
                     max((c.end for c in timed), default=0), len(self.index))

    def summary(self, metadata_text: str) -> bytes:
        """Everything after the last chunk: rosbag2 metadata record, DataEnd, summary
        section, footer, magic; offsets relative to `self.end`."""
        st = self.stats()
        out = bytearray()
        meta_start = self.end
        out += _record(OP_METADATA, _string('rosbag2')
                       + _map({'serialized_metadata': metadata_text}))
        meta_len = len(out)
        out += _record(OP_DATA_END, _U32.pack(0))
        groups = []

        def group(op, records):
            start = self.end + len(out)
            for rec in records:
                out.extend(rec)
            if self.end + len(out) != start:
                groups.append((op, start, self.end + len(out) - start))

        summary_start = self.end + len(out)
        group(OP_SCHEMA, self.schemas)
        group(OP_CHANNEL, self.channels)
        group(OP_CHUNK_INDEX, [_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQ', c.start, c.end, c.offset, c.length)
            + _U32.pack(10 * len(c.index_offsets))
            + b''.join(struct.pack('<HQ', cid, off) for cid, off in c.index_offsets)
            + _U64.pack(c.index_length) + _string('') + struct.pack('<QQ', c.size, c.size))
            for c in self.index])
        group(OP_METADATA_INDEX, [_record(OP_METADATA_INDEX, struct.pack(
            '<QQ', meta_start, meta_len) + _string('rosbag2'))])
        counts = sorted(st.counts.items())
        group(OP_STATISTICS, [_record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQ', st.messages, len(self.schemas), len(self.channels), 0, 1, st.chunks,
            st.start, st.end) + _U32.pack(10 * len(counts))
            + b''.join(struct.pack('<HQ', cid, n) for cid, n in counts))])
        offsets_start = self.end + len(out)
        for op, start, length in groups:
            out += _record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, start, length))
        out += _record(OP_FOOTER, struct.pack('<QQI', summary_start, offsets_start, 0))
        out += MAGIC
        return bytes(out)

    def finish(self, metadata_text: Callable[[Stats], str]):
        """Close the pending chunk, write everything and the summary, close the file.
        The reserve is deleted afterwards (metadata.yaml is written next)."""
        self.close_chunk()
        self.commit()
        self._write_summary(metadata_text)
        self.release_reserve()

    def _write_summary(self, metadata_text):
        summary = self.summary(metadata_text(self.stats()))
        self._pwrite(summary, self.end)
        if self.length > self.end + len(summary):
            os.ftruncate(self.fd, self.end + len(summary))
        self.length = self.end + len(summary)
        self.close_fd()

    def salvage(self, metadata_text: Callable[[Stats], str]) -> str:
        """After a write error: make the file a complete MCAP again. Returns 'all'
        (everything received is in it), 'chunks' (the complete chunks, the data still in
        memory dropped) or raises OSError (the file is not closed: --repair it)."""
        self.release_reserve()
        try:
            os.ftruncate(self.fd, self.end)
            self.length = self.end
            self.close_chunk()
            self.commit()
            self._write_summary(metadata_text)
            return 'all'
        except OSError:
            pass
        self.closed = []
        self._new_chunk()
        self.next_offset = self.end
        os.ftruncate(self.fd, self.end)
        self.length = self.end
        self._write_summary(metadata_text)
        return 'chunks'

    def close_fd(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    # -- disk
    def _pwrite(self, data: bytes, offset: int):
        view = memoryview(data)
        while view:
            n = os.pwrite(self.fd, view, offset)
            if n <= 0:
                raise OSError(errno.EIO, os.strerror(errno.EIO))
            view, offset = view[n:], offset + n

    def expected_tail_bytes(self) -> int:
        """A generous estimate of summary + metadata record + metadata.yaml."""
        per_channel = 1200
        return (sum(map(len, self.schemas)) + sum(map(len, self.channels))
                + (len(self.index) + len(self.closed) + 1) * (100 + 10 * len(self.channels))
                + 2 * (4096 + per_channel * len(self.channels)))

    def grow_reserve(self):
        if self.reserve is None:
            return
        need = max(self.reserve_min, 2 * self.expected_tail_bytes())
        if need <= self.reserve_size:
            return
        size = max(need, self.reserve_size * 3 // 2)
        fd = os.open(self.reserve, os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            os.posix_fallocate(fd, 0, size)
        finally:
            os.close(fd)
        self.reserve_size = size

    def release_reserve(self):
        if self.reserve is not None:
            try:
                self.reserve.unlink()
            except FileNotFoundError:
                pass
            self.reserve_size = 0
            self.reserve = None


# ----------------------------------------------------------------------------- metadata
@dataclass
class Topic:
    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    qos: list                      # rosbags Qos
    stamped: bool = True           # starts with a Header or a Time (canonical log time)
    cid: int | None = None


def channel_metadata(topic: Topic) -> dict:
    return {'offered_qos_profiles': qos_yaml(topic.qos), 'topic_type_hash': topic.rihs01}


def bag_metadata(mcap_name: str, topics: list, stats: Stats, custom_data: dict) -> dict:
    """metadata.yaml content (rosbag2 version 9) for `topics` (Topic with cid set) and
    the statistics of what is in the file."""
    from rosbags.rosbag2.metadata import dump_qos_v9
    count = stats.messages
    start = stats.start if count else 0
    duration = stats.end - stats.start if count else 0
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'relative_file_paths': [mcap_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': dump_qos_v9(list(t.qos)),
                                'type_description_hash': t.rihs01},
             'message_count': stats.counts.get(t.cid, 0)}
            for t in sorted(topics, key=lambda t: t.cid)],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': mcap_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': dict(custom_data),
        'ros_distro': 'jazzy',
    }}


def dump_yaml(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def write_text_atomic(path: Path, text: str):
    tmp = path.with_name(path.name + '.tmp')
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


# ----------------------------------------------------------------------------- writer
class BagWriteError(Exception):
    """A write to the bag failed; `line` is the one line to print."""

    def __init__(self, line: str, oserror: OSError):
        super().__init__(line)
        self.line = line
        self.oserror = oserror


def _oserror_text(exc: OSError) -> str:
    name = errno.errorcode.get(exc.errno, '') if exc.errno else ''
    return f'{exc.strerror or exc} ({name})' if name else str(exc.strerror or exc)


class BagWriter:
    """A rosbag2 bag directory with one MCAP file, written crash-safe.

    Normal mode: `write(topic, data, receive_ns)` logs at the receive time, in arrival
    order; connections are added when the topic is (discovery order, as rosbag2 does);
    the pending chunk is closed and written at every `tick` `flush_period` s apart.

    Canonical mode: the message bytes are first passed through `normalize` (msgtype,
    bytes) -> bytes when given: the publisher's CDR alignment padding is whatever its
    buffer held (Fast DDS does not clear it), so equal messages can differ in those
    bytes; record_bag re-serializes them with zero padding (`zero_padding`). The log
    time is the message's stamp. Messages are held and written
    in (log time, topic, bytes) order once older than the newest /clock (`clock()`)
    minus `window_ns`; the rest, sorted, at close. A message sorting before one already
    written is still written, and counted in `late`. A connection is added right
    before its first message is written, and the topics that never had one at close,
    sorted by name, so ids and positions follow from the messages alone. Offered QoS
    profiles are deduplicated and sorted, and accumulate until the connection is
    added. Chunks are cut when the log time enters a new `flush_period` interval of
    log (sim) time and at 1 MiB, never on wall time; `tick` writes a tail (module
    docstring). So the same messages give the same bytes, whatever arrival order and
    timing, for a bag directory of the same name.

    A write error salvages the file (module docstring), sets `error` (a
    BagWriteError) and makes later writes no-ops; `close` then returns at once.
    """

    def __init__(self, bag: Path, *, canonical: bool = False, window_ns: int = 2_000_000_000,
                 flush_period: float = 0.5, chunk_bytes: int = CHUNK_BYTES,
                 reserve_min: int = RESERVE_MIN, custom_data: Callable[[], dict] = dict,
                 now: Callable[[], float] | None = None,
                 normalize: Callable[[str, bytes], bytes] | None = None):
        import time
        self.bag = Path(bag)
        self.canonical = canonical
        self.normalize = normalize
        self.window_ns = int(window_ns)
        self.flush_period = float(flush_period)
        self.period_ns = max(1, int(round(self.flush_period * 1e9)))
        self.custom_data = custom_data
        self.now = now or time.monotonic
        self.topics: dict[str, Topic] = {}
        self.schema_ids: dict[str, int] = {}
        self.heap: list = []
        self.clock_ns: int | None = None
        self.last_key = None
        self.bucket = None
        self.late: dict[str, int] = {}
        self.written = 0
        self.dirty = False
        self.error: BagWriteError | None = None
        self.write_error: str | None = None
        self.stats: Stats | None = None          # of the closed (or salvaged) file
        self.closed = False
        self.bag.mkdir()
        self.mcap_path = self.bag / f'{self.bag.name}.mcap'
        try:
            self.file = McapFile(self.mcap_path, chunk_bytes, reserve=self.bag / RESERVE_NAME,
                                 reserve_min=reserve_min)
        except OSError as exc:
            for leftover in (self.bag / RESERVE_NAME, self.mcap_path):
                try:
                    leftover.unlink()
                except OSError:
                    pass
            raise BagWriteError(f'{self.bag}: cannot start the bag: {_oserror_text(exc)}',
                                exc) from None
        self.last_flush = self.now()

    # -- topics
    def add_topic(self, name: str, msgtype: str, msgdef: str, rihs01: str, qos: list,
                  stamped: bool = True) -> Topic:
        topic = Topic(name, msgtype, msgdef, rihs01,
                      canonical_qos(qos) if self.canonical else list(qos), stamped)
        self.topics[name] = topic
        if not self.canonical:
            self._guard(self._add_connection, topic)
        return topic

    def update_qos(self, name: str, qos: list):
        """Canonical mode: more publishers seen before the connection is added."""
        topic = self.topics[name]
        if self.canonical and topic.cid is None:
            topic.qos = canonical_qos(topic.qos + list(qos))

    def _add_connection(self, topic: Topic):
        sid = self.schema_ids.get(topic.msgtype)
        if sid is None:
            sid = self.file.add_schema(topic.msgtype, msgdef_encoding(topic.msgdef), topic.msgdef)
            self.schema_ids[topic.msgtype] = sid
        topic.cid = self.file.add_channel(topic.name, sid, channel_metadata(topic))

    # -- messages
    def write(self, name: str, data: bytes, receive_ns: int = 0):
        if self.error is not None or self.closed:
            return
        topic = self.topics[name]
        if not self.canonical:
            self._guard(self._write_now, topic, receive_ns, data)
            return
        if self.normalize is not None:
            data = self.normalize(topic.msgtype, data)
        stamp = cdr_stamp_ns(data) if topic.stamped else None
        if stamp is None:
            stamp = self.clock_ns or 0
        heapq.heappush(self.heap, (stamp, name, bytes(data)))
        self.dirty = True

    def _write_now(self, topic, log_time, data):
        self.written += 1
        self.dirty = True
        if self.file.write(topic.cid, log_time, data):
            self.file.commit()

    def clock(self, stamp_ns: int):
        """Canonical mode: the newest /clock; writes what is older than it - window."""
        if self.error is not None or self.closed or not self.canonical:
            return
        if self.clock_ns is None or stamp_ns > self.clock_ns:
            self.clock_ns = stamp_ns
        self._guard(self._release, self.clock_ns - self.window_ns)

    def _release(self, before):
        heap = self.heap
        while heap and heap[0][0] < before:
            self._emit(*heapq.heappop(heap))

    def _emit(self, log_time, name, data):
        key = (log_time, name, data)
        if self.last_key is not None and key < self.last_key:
            self.late[name] = self.late.get(name, 0) + 1
        else:
            self.last_key = key
        bucket = log_time // self.period_ns
        if bucket != self.bucket and self.file.pending_messages:
            self.file.close_chunk()
        self.bucket = bucket
        topic = self.topics[name]
        if topic.cid is None:
            self._add_connection(topic)
        self.file.write(topic.cid, log_time, data)
        self.written += 1
        self.dirty = True

    # -- flushing
    def tick(self):
        """Call often; flushes when flush_period s of wall time have passed."""
        now = self.now()
        if now - self.last_flush >= self.flush_period:
            self.last_flush = now
            self.flush()

    def flush(self):
        if self.error is not None or self.closed:
            return
        self._guard(self._flush)

    def _flush(self):
        if not self.canonical:
            self.file.close_chunk()
            self.file.commit()
        elif self.dirty or self.file.closed:
            self.file.commit(self._tail())
        self.dirty = False

    def _tail(self) -> bytes:
        """Pending records + provisional connections + every held message, as a chunk."""
        f = self.file
        extra = bytearray()
        ids = {t.name: t.cid for t in self.topics.values() if t.cid is not None}
        schemas = dict(self.schema_ids)
        next_sid, next_cid = len(f.schemas) + 1, len(f.channels) + 1
        held = sorted(self.heap)
        for name in sorted({n for _, n, _ in held} - set(ids)):
            topic = self.topics[name]
            if topic.msgtype not in schemas:
                schemas[topic.msgtype] = next_sid
                extra += schema_record(next_sid, topic.msgtype, msgdef_encoding(topic.msgdef),
                                       topic.msgdef)
                next_sid += 1
            extra += channel_record(next_cid, schemas[topic.msgtype], name,
                                    channel_metadata(topic))
            ids[name] = next_cid
            next_cid += 1
        for stamp, name, data in held:
            extra += message_record(ids[name], stamp, data)
        if held:
            return f.tail(bytes(extra), held[0][0], held[-1][0])
        return f.tail(bytes(extra))

    # -- closing
    def close(self) -> Stats | None:
        """Write everything and the summary, then metadata.yaml. None after an error."""
        if self.error is not None or self.closed:
            return None
        self._guard(self._close)
        return None if self.error is not None else self.stats

    def _close(self):
        if self.canonical:
            self._release(U64_MAX + 1)
            for topic in sorted(self.topics.values(), key=lambda t: t.name):
                if topic.cid is None:
                    self._add_connection(topic)
        self.file.finish(self._metadata_text)
        self.stats = self.file.stats()
        write_text_atomic(self.bag / 'metadata.yaml', dump_yaml(self._metadata(self.stats)))
        self.closed = True

    def _metadata(self, stats: Stats) -> dict:
        topics = [t for t in self.topics.values() if t.cid is not None]
        return bag_metadata(self.mcap_path.name, topics, stats, self.custom_data())

    def _metadata_text(self, stats: Stats) -> str:
        return dump_yaml(self._metadata(stats)['rosbag2_bagfile_information']).strip()

    def _guard(self, fn, *args):
        """Run a step that writes; on OSError salvage the bag and record the error."""
        try:
            fn(*args)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError):
        what = f'{self.bag}: write failed: {_oserror_text(exc)}; recording stopped'
        self.write_error = _oserror_text(exc)        # for custom_data, written next
        if self.canonical and self.file.fd is not None:
            # In memory only: the held messages and the connections still missing go
            # into the pending chunk, which salvage writes if it fits.
            self._release(U64_MAX + 1)
            for topic in sorted(self.topics.values(), key=lambda t: t.name):
                if topic.cid is None:
                    self._add_connection(topic)
        try:
            if self.file.fd is None:          # the MCAP is complete: metadata.yaml failed
                self.file.release_reserve()
                kept = 'all'
            else:
                kept = self.file.salvage(self._metadata_text)
            self.stats = self.file.stats()
            write_text_atomic(self.bag / 'metadata.yaml', dump_yaml(self._metadata(self.stats)))
            n = self.stats.messages
            if kept == 'all':
                line = f'{what}; the bag is closed and readable with all {n} messages'
            else:
                line = (f'{what}; the bag is closed and readable with {n} messages '
                        f'({self.written - n} received messages did not fit)')
        except OSError as exc2:
            line = (f'{what}; closing it failed too ({_oserror_text(exc2)}): run '
                    f'`record_bag.py --repair {self.bag}` when there is space')
        self.file.close_fd()
        self.file.release_reserve()
        self.heap = []
        self.error = BagWriteError(line, exc)


# ----------------------------------------------------------------------------- loss
class Stream:
    """Sequence numbers of one publisher: first/last seen, missing ranges."""
    __slots__ = ('first', 'last', 'received', 'gaps', 'duplicates')

    def __init__(self, seq: int):
        self.first = self.last = seq
        self.received = 1
        self.gaps: list[list[int]] = []       # [lo, hi], sorted, disjoint, inside first..last
        self.duplicates = 0

    @property
    def expected(self) -> int:
        return self.last - self.first + 1

    @property
    def lost(self) -> int:
        return sum(hi - lo + 1 for lo, hi in self.gaps)

    def add(self, seq: int, restartable: bool) -> bool:
        """Take a sequence number; False if it cannot belong to this stream (a lower
        number, not filling a gap, from a publisher identified only by its topic:
        a new publisher took over)."""
        if seq == self.last + 1:
            self.last = seq
        elif seq > self.last:
            self.gaps.append([self.last + 1, seq - 1])
            self.last = seq
        else:
            for i, (lo, hi) in enumerate(self.gaps):
                if lo <= seq <= hi:
                    if lo == hi:
                        del self.gaps[i]
                    elif seq == lo:
                        self.gaps[i][0] = seq + 1
                    elif seq == hi:
                        self.gaps[i][1] = seq - 1
                    else:
                        self.gaps[i:i + 1] = [[lo, seq - 1], [seq + 1, hi]]
                    break
            else:
                if restartable:
                    return False
                if seq < self.first:      # reordered ahead of the first one seen
                    if seq < self.first - 1:
                        self.gaps.insert(0, [seq + 1, self.first - 1])
                    self.first = seq
                else:
                    self.duplicates += 1
        self.received += 1
        return True


@dataclass
class TopicAccount:
    received: int = 0
    unattributed: int = 0
    publishers: int = 0                               # most publishers seen at once
    streams: dict = field(default_factory=dict)       # key -> [Stream, ...] (sessions)


class LossAccount:
    """Per topic and publisher: received, first/last sequence number, gaps.

    `message(topic, seq, publisher, inferred)`: `publisher` is the publisher's gid
    (bytes) when the message info carries it (inferred False), else the gid of the
    topic's only publisher as the graph shows it (inferred True), else None: counted
    as received only. An inferred publisher whose sequence number goes back (not into
    a gap) is taken as a new publisher of the topic (a restarted node) and starts a new
    stream. The start of a stream is its first message received: messages published
    before the recorder subscribed are not counted as lost. Sequence numbers after the
    last one received are not known either: at shutdown the recorder takes everything
    already delivered (the drain), and run_mission stops the producers first.
    """

    def __init__(self):
        self.topics: dict[str, TopicAccount] = {}

    def topic(self, name: str) -> TopicAccount:
        acc = self.topics.get(name)
        if acc is None:
            acc = self.topics[name] = TopicAccount()
        return acc

    def publishers(self, name: str, count: int):
        acc = self.topic(name)
        acc.publishers = max(acc.publishers, count)

    def message(self, name: str, seq, publisher, inferred: bool = False):
        acc = self.topic(name)
        acc.received += 1
        if publisher is None or not seq or seq >= U64_MAX:
            acc.unattributed += 1
            return
        sessions = acc.streams.get(publisher)
        if sessions is None:
            acc.streams[publisher] = [Stream(seq)]
        elif not sessions[-1].add(seq, inferred):
            sessions.append(Stream(seq))

    def report(self, late: dict | None = None) -> dict:
        """{'topics': {name: {...}}, 'totals': {...}, 'complete': bool}; see record_bag.py."""
        late = late or {}
        topics = {}
        for name in sorted(set(self.topics) | set(late)):
            acc = self.topic(name)
            streams = [s for sessions in acc.streams.values() for s in sessions]
            lost = sum(s.lost for s in streams)
            entry = {'received': acc.received, 'lost': lost, 'late': late.get(name, 0),
                     'publishers': max(acc.publishers, len(streams))}
            if acc.unattributed:
                entry['expected'] = None
                entry['note'] = f"expected unknown ({entry['publishers']} publishers)"
            else:
                entry['expected'] = sum(s.expected for s in streams)
            topics[name] = entry
        totals = {k: sum(t[k] for t in topics.values()) for k in ('received', 'lost', 'late')}
        totals['unknown'] = sum(1 for t in topics.values() if t['expected'] is None)
        return {'topics': topics, 'totals': totals,
                'complete': totals['lost'] == 0 and totals['late'] == 0}


def report_json(report: dict, **extra) -> str:
    return json.dumps({'version': 1, **extra, **report}, sort_keys=True, separators=(',', ':'))


def zero_padding(typestore) -> Callable[[str, bytes], bytes]:
    """(msgtype, CDR bytes) -> the same message serialized again by rosbags, with
    every alignment padding byte zero (and the same encapsulation, little-endian)."""
    def normalize(msgtype: str, data: bytes) -> bytes:
        try:
            return bytes(typestore.serialize_cdr(typestore.deserialize_cdr(data, msgtype),
                                                 msgtype))
        except Exception:          # not decodable with the announced type: keep it as is
            return bytes(data)
    return normalize


def report_line(report: dict, canonical: bool = False) -> str:
    """The loss part of the final log line."""
    bad = [(n, t) for n, t in report['topics'].items() if t['lost'] or t['late']]
    unknown = [(n, t) for n, t in report['topics'].items() if t['expected'] is None]
    parts = []
    if not bad:
        parts.append('complete: no message lost' + (', none late' if canonical else ''))
    for name, t in bad:
        words = []
        if t['lost']:
            words.append(f"lost {t['lost']} of {t['expected']} expected"
                         if t['expected'] is not None else f"lost at least {t['lost']}")
        if t['late']:
            words.append(f"{t['late']} late")
        parts.append(f"{name}: {', '.join(words)} (received {t['received']})")
    if unknown:
        parts.append('expected unknown on ' + ', '.join(
            f"{n} ({t['publishers']} publishers)" for n, t in unknown))
    return '; '.join(parts)


# ----------------------------------------------------------------------------- repair
class RepairError(Exception):
    def __init__(self, line: str, code: int = EXIT_USAGE):
        super().__init__(line)
        self.line, self.code = line, code


@dataclass
class Scan:
    messages: int          # complete messages found
    start: int | None      # their log time span
    end: int | None
    channels: int
    good_end: int          # offset after the last record taken
    dropped: int           # bytes from there to the end (0 when an old summary follows)
    size: int


class _Bad(Exception):
    """The bytes at this point are not a valid record."""


def _read_string(buf, pos: int, end: int) -> tuple[str, int]:
    if pos + 4 > end:
        raise _Bad
    n = _U32.unpack_from(buf, pos)[0]
    if pos + 4 + n > end:
        raise _Bad
    try:
        return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n
    except UnicodeDecodeError:
        raise _Bad from None


def _read_map(buf, pos: int, end: int) -> tuple[dict, int]:
    if pos + 4 > end:
        raise _Bad
    n = _U32.unpack_from(buf, pos)[0]
    stop = pos + 4 + n
    if stop > end:
        raise _Bad
    out, pos = {}, pos + 4
    while pos < stop:
        key, pos = _read_string(buf, pos, stop)
        value, pos = _read_string(buf, pos, stop)
        out[key] = value
    return out, stop


class _Scanner:
    """Validates records and hands them, in file order, to `sink` (an object with
    schema(sid, name, encoding, data), channel(cid, sid, topic, metadata) and
    message(cid, log_time, publish_time, data)); the records of a chunk only once the
    chunk (or, when torn, its complete records) has been read."""

    def __init__(self, sink):
        self.sink = sink
        self.schemas, self.channels = {}, {}
        self.count, self.tmin, self.tmax = 0, None, None

    def record(self, op: int, buf, pos: int, end: int, out: list, bounds=None):
        """Validate one schema, channel or message record body at buf[pos:end] and
        append it to `out`."""
        if op == OP_SCHEMA:
            if end - pos < 2:
                raise _Bad
            sid = _U16.unpack_from(buf, pos)[0]
            name, p = _read_string(buf, pos + 2, end)
            encoding, p = _read_string(buf, p, end)
            data, p = _read_string(buf, p, end)
            if p != end or sid == 0:
                raise _Bad
            self.schemas[sid] = name
            out.append((OP_SCHEMA, sid, name, encoding, data))
        elif op == OP_CHANNEL:
            if end - pos < 4:
                raise _Bad
            cid, sid = struct.unpack_from('<HH', buf, pos)
            topic, p = _read_string(buf, pos + 4, end)
            _, p = _read_string(buf, p, end)
            metadata, p = _read_map(buf, p, end)
            if p != end or (sid and sid not in self.schemas):
                raise _Bad
            self.channels[cid] = topic
            out.append((OP_CHANNEL, cid, sid, topic, metadata))
        elif op == OP_MESSAGE:
            if end - pos < 22:
                raise _Bad
            cid, _, log_time, pub_time = struct.unpack_from('<HIQQ', buf, pos)
            if cid not in self.channels:
                raise _Bad
            if bounds is not None and not bounds[0] <= log_time <= bounds[1]:
                raise _Bad
            out.append((OP_MESSAGE, cid, log_time, pub_time, bytes(buf[pos + 22:end])))
        else:
            raise _Bad

    def emit(self, records: list):
        for rec in records:
            if rec[0] == OP_SCHEMA:
                self.sink.schema(*rec[1:])
            elif rec[0] == OP_CHANNEL:
                self.sink.channel(*rec[1:])
            else:
                self.sink.message(*rec[1:])
                self.count += 1
                t = rec[2]
                self.tmin = t if self.tmin is None else min(self.tmin, t)
                self.tmax = t if self.tmax is None else max(self.tmax, t)

    def chunk(self, buf, pos: int, end: int, complete: bool) -> bool:
        """A chunk body at buf[pos:end] (end = the end of the file when torn). A
        complete chunk must be valid to its end (and match its CRC), else nothing of it
        is kept; a torn one keeps its complete records. False when torn."""
        if end - pos < 28:
            raise _Bad
        start, stop, usize, crc = struct.unpack_from('<QQQI', buf, pos)
        compression, p = _read_string(buf, pos + 28, end)
        if p + 8 > end:
            raise _Bad
        csize = _U64.unpack_from(buf, p)[0]
        p += 8
        if complete:
            if p + csize != end:
                raise _Bad
            records = bytes(buf[p:end])
            if compression:
                from rosbags.rosbag2.storage_mcap import decompress
                try:
                    records = decompress(records, compression, usize, crc)
                except Exception:
                    raise _Bad from None
            elif len(records) != usize or (crc and zlib.crc32(records) != crc):
                raise _Bad
        else:
            if compression:
                raise _Bad                       # a torn compressed chunk is lost
            records = bytes(buf[p:min(end, p + csize)])
        before = dict(self.schemas), dict(self.channels)
        out, q = [], 0
        try:
            while q < len(records):
                if q + 9 > len(records):
                    raise _Bad
                op, n = records[q], _U64.unpack_from(records, q + 1)[0]
                if q + 9 + n > len(records):
                    raise _Bad
                self.record(op, records, q + 9, q + 9 + n, out, (start, stop))
                q += 9 + n
        except _Bad:
            if complete:
                self.schemas, self.channels = before
                raise
            self.emit(out)
            return False
        self.emit(out)
        return True


def scan_mcap(path: Path, sink) -> Scan:
    """Read an MCAP front to back and hand every schema, channel and complete message
    to `sink`, up to the first record that is torn or not valid (the tail a crash
    leaves), or to the end of the data section."""
    import mmap
    size = Path(path).stat().st_size
    with open(path, 'rb') as f:
        if size == 0:
            return Scan(0, None, None, 0, 0, 0, 0)
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return _scan(path, data, size, _Scanner(sink))


def _scan(path, data, size: int, sc: _Scanner) -> Scan:
    if size < len(MAGIC):
        if not MAGIC.startswith(bytes(data[:size])):
            raise RepairError(f'{path}: not an MCAP file (bad magic)')
        return Scan(0, None, None, 0, 0, size, size)
    if bytes(data[:8]) != MAGIC:
        raise RepairError(f'{path}: not an MCAP file (bad magic)')
    pos = good = 8
    header_seen = False
    while pos + 9 <= size:
        op = data[pos]
        n = _U64.unpack_from(data, pos + 1)[0]
        body, end = pos + 9, pos + 9 + n
        torn = end > size
        try:
            if not header_seen:
                if op != OP_HEADER or torn:
                    raise _Bad
                profile, _ = _read_string(data, body, end)
                if profile != 'ros2':
                    raise RepairError(f'{path}: MCAP profile {profile!r}, not a ROS 2 bag')
                header_seen = True
            elif op == OP_CHUNK:
                if not sc.chunk(data, body, min(end, size), complete=not torn):
                    break
            elif torn:
                break
            elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
                out = []
                sc.record(op, data, body, end, out)
                sc.emit(out)
            elif op in (OP_DATA_END, OP_FOOTER):
                good = size            # the rest is the old summary, not lost data
                break
            elif op in (OP_MESSAGE_INDEX, OP_METADATA, OP_ATTACHMENT):
                pass
            else:
                raise _Bad
        except _Bad:
            break
        pos = good = end
    return Scan(sc.count, sc.tmin, sc.tmax, len(sc.channels), min(good, size),
                size - good if good < size else 0, size)


class _RepairSink:
    """Writes what the scanner finds into a new McapFile, ids renumbered in order."""

    def __init__(self, out: McapFile):
        from rosbags.rosbag2.metadata import parse_qos
        self.parse_qos = parse_qos
        self.out = out
        self.sids, self.cids = {}, {}          # old id -> (new id, definition)
        self.names = {}                        # new schema id -> type name
        self.topics: list[Topic] = []

    def schema(self, sid, name, encoding, data):
        if self.sids.get(sid, (None, None))[1] != (name, encoding, data):
            new = self.out.add_schema(name, encoding, data)
            self.sids[sid] = (new, (name, encoding, data))
            self.names[new] = name

    def channel(self, cid, sid, topic, metadata):
        new_sid = self.sids[sid][0] if sid in self.sids else 0
        if self.cids.get(cid, (None, None))[1] != (new_sid, topic, metadata):
            new = self.out.add_channel(topic, new_sid, metadata)
            self.cids[cid] = (new, (new_sid, topic, metadata))
            self.topics.append(Topic(topic, self.names.get(new_sid, ''), '',
                                     metadata.get('topic_type_hash', ''),
                                     self.parse_qos(metadata.get('offered_qos_profiles', '')),
                                     cid=new))

    def message(self, cid, log_time, publish_time, data):
        if self.out.write(self.cids[cid][0], log_time, data, publish_time):
            self.out.commit()


def bag_is_readable(bag: Path) -> bool:
    from rosbags.rosbag2 import Reader
    try:
        with Reader(bag):
            return True
    except Exception:
        return False


def find_mcap(path: Path) -> tuple[Path, Path]:
    """(bag directory, its MCAP file) for a bag directory or an .mcap path."""
    path = Path(path)
    if not path.exists():
        raise RepairError(f'{path}: no such bag directory or file')
    if path.is_file():
        if path.suffix != '.mcap':
            raise RepairError(f'{path}: not an .mcap file or a bag directory')
        return path.parent, path
    mcaps = sorted(path.glob('*.mcap'))
    meta = path / 'metadata.yaml'
    if meta.exists():
        try:
            names = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information'][
                'relative_file_paths']
            listed = [path / Path(n).name for n in names if (path / Path(n).name).exists()]
            if len(listed) == 1:
                return path, listed[0]
        except Exception:
            pass
    if not mcaps:
        raise RepairError(f'{path}: no .mcap file in this bag directory')
    if len(mcaps) > 1:
        raise RepairError(f'{path}: {len(mcaps)} .mcap files; name the one to repair')
    return path, mcaps[0]


def _keep_aside(path: Path) -> Path:
    target = path.with_name(path.name + '.damaged')
    k = 1
    while target.exists():
        target = path.with_name(f'{path.name}.damaged.{k}')
        k += 1
    path.rename(target)
    return target


@dataclass
class RepairResult:
    repaired: bool
    line: str
    messages: int = 0
    dropped: int = 0


def repair(path: Path) -> RepairResult:
    """Rebuild a readable bag (MCAP with summary + metadata.yaml) from a torn MCAP,
    keeping the original as <name>.damaged. A readable bag is left alone."""
    bag, mcap = find_mcap(path)
    if (bag / 'metadata.yaml').exists() and bag_is_readable(bag):
        return RepairResult(False, f'{bag}: nothing to repair (the bag reads back as it is)')
    with open(mcap, 'rb') as f:                 # refuse what is not an MCAP before moving it
        head = f.read(8)
    if head[:len(MAGIC)] != MAGIC[:len(head)]:
        raise RepairError(f'{mcap}: not an MCAP file (bad magic)')
    aside = [(mcap, _keep_aside(mcap))]
    meta = bag / 'metadata.yaml'
    if meta.exists():
        aside.append((meta, _keep_aside(meta)))
    out = None
    try:
        out = McapFile(mcap)
        sink = _RepairSink(out)
        scan = scan_mcap(aside[0][1], sink)
        info = {'source': aside[0][1].name, 'messages': scan.messages,
                'bytes_dropped': scan.dropped}
        custom = {'utm_auv.repair': json.dumps(info, sort_keys=True, separators=(',', ':'))}
        holder = {}

        def text(stats):
            holder['meta'] = bag_metadata(mcap.name, sink.topics, stats, custom)
            return dump_yaml(holder['meta']['rosbag2_bagfile_information']).strip()

        out.finish(text)
        write_text_atomic(meta, dump_yaml(holder['meta']))
    except (OSError, RepairError) as exc:
        if out is not None:
            out.close_fd()
        for original, moved in aside:
            try:
                original.unlink(missing_ok=True)
                moved.rename(original)
            except OSError:
                pass
        if isinstance(exc, RepairError):
            raise
        raise RepairError(f'{bag}: repair failed writing {mcap.name}: {_oserror_text(exc)}; '
                          'the damaged file is unchanged', EXIT_WRITE_ERROR) from None
    (bag / RESERVE_NAME).unlink(missing_ok=True)        # left by a killed recorder
    span = (f'{(scan.end - scan.start) * 1e-9:.3f} s of log time from '
            f'{scan.start * 1e-9:.3f} s' if scan.messages else 'no messages')
    line = (f'{bag}: repaired: {scan.messages} messages on {scan.channels} '
            f'channels, {span}; {scan.dropped} bytes of torn tail dropped; '
            f'original kept as {aside[0][1].name}')
    return RepairResult(True, line, scan.messages, scan.dropped)
