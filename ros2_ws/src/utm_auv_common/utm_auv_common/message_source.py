"""Which publisher sent a message: its GID and sequence number, taken with the message.

rclpy gives a subscription callback the message and at most a sequence number, not the
publisher: the publisher's GID is in rcl's ``rmw_message_info_t`` but rclpy's binding
drops it. A subscription made with :func:`subscribe_with_source` is taken by the
``SourceAwareExecutor`` (``source_aware_executor.py``) through this module's
:class:`SourceTaker`: ``rcl_take_serialized_message`` (ctypes, the rcl
that rclpy itself has loaded), and its callback gets ``(msg, source)`` with a
:class:`MessageSource`. The GID is the one ``Node.get_publishers_info_by_topic`` reports
as ``endpoint_gid``, so a source can be named by its node (:class:`SourceRegistry`).

This is identity at the middleware level, not authentication: a peer that forges RTPS
writer GUIDs is not stopped by it (that needs DDS Security / SROS2 enclaves, which the
PyPI Fast DDS here is built without). It stops every ordinary ROS node on the same domain
(``ros2 topic pub``, a second graph, a stray script) from being taken for ours.

Layouts are those of ROS 2 Jazzy (rmw ``RMW_GID_STORAGE_SIZE`` 16); the executor hook is
rclpy's ``Executor._take_subscription`` (rclpy 7.x, the pinned Jazzy wheels and the Jazzy
debs alike). ``tests/test_message_source.py`` checks both against a live publisher.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

from rclpy.callback_groups import ReentrantCallbackGroup

UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'    # rmw's name for a not yet discovered node
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
GID_SIZE = 16


@dataclass(frozen=True)
class MessageSource:
    """Who sent a message: publisher GID (16 bytes), its sequence number (1, 2, ...),
    source and reception time stamps (ns, the publisher's and this host's wall clock)."""
    gid: bytes
    sequence: int
    source_ns: int
    received_ns: int


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):       # rcutils_uint8_array_t = rmw_serialized_message_t
    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):               # rmw_gid_t
    _fields_ = [('implementation_identifier', ctypes.c_char_p),
                ('data', ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):       # rmw_message_info_t
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64),
                ('publisher_gid', _Gid), ('from_intra_process', ctypes.c_bool)]


def _loaded_library(name: str) -> ctypes.CDLL:
    """The shared library ``lib<name>.so`` as this process (rclpy) has loaded it."""
    with open('/proc/self/maps') as maps:
        for line in maps:
            path = line.rsplit(None, 1)[-1]
            if path.rsplit('/', 1)[-1] == f'lib{name}.so':
                return ctypes.CDLL(path)
    return ctypes.CDLL(f'lib{name}.so')


class _Rcl:
    """The two rcl/rcutils functions used, bound once per process."""

    def __init__(self):
        import rclpy.impl.implementation_singleton  # noqa: F401  (loads rcl)
        rcl, rcutils = _loaded_library('rcl'), _loaded_library('rcutils')
        self.take = rcl.rcl_take_serialized_message
        self.take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                              ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        self.take.restype = ctypes.c_int
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        self.default_allocator = rcutils.rcutils_get_default_allocator
        self.array_init = rcutils.rcutils_uint8_array_init
        self.array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                    ctypes.POINTER(_Allocator)]
        self.array_init.restype = ctypes.c_int


_rcl: _Rcl | None = None


class SourceTaker:
    """Takes one serialized message and its source from a subscription (reused buffer)."""

    def __init__(self, capacity: int = 1024):
        global _rcl
        if _rcl is None:
            _rcl = _Rcl()
        self._array = _Uint8Array()
        allocator = _rcl.default_allocator()
        if _rcl.array_init(ctypes.byref(self._array), capacity, ctypes.byref(allocator)):
            raise MemoryError('rcutils_uint8_array_init failed')
        self._info = _MessageInfo()

    def take(self, subscription) -> tuple[bytes, MessageSource] | None:
        """(CDR bytes, source), or None when nothing is waiting."""
        with subscription.handle:
            ret = _rcl.take(subscription.handle.pointer, ctypes.byref(self._array),
                            ctypes.byref(self._info), None)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            raise RuntimeError(f'rcl_take_serialized_message on '
                               f'{subscription.topic_name}: rcl error {ret}')
        info = self._info
        data = ctypes.string_at(self._array.buffer, self._array.buffer_length)
        return data, MessageSource(bytes(info.publisher_gid.data),
                                   int(info.publication_sequence_number),
                                   int(info.source_timestamp), int(info.received_timestamp))


def subscribe_with_source(node, msg_type, topic: str, callback, qos, *, raw: bool = False,
                          callback_group=None):
    """A subscription whose ``callback(msg, source)`` also gets the :class:`MessageSource`
    (``msg`` is the CDR bytes with ``raw``). Served only by a :class:`SourceAwareExecutor`:
    any other executor raises at the first message instead of dropping the source."""
    def not_source_aware(*_):
        raise RuntimeError(f'{topic}: subscribe_with_source needs the SourceAwareExecutor')

    sub = node.create_subscription(msg_type, topic, not_source_aware, qos, raw=True,
                                   callback_group=callback_group)
    sub.utm_source_callback = callback
    sub.utm_source_raw = raw
    sub.utm_source_taker = SourceTaker()
    return sub


def gid_text(gid: bytes) -> str:
    """A GID as the hex string ``ros2 topic info -v`` shows (dot-separated bytes)."""
    return '.'.join(f'{b:02x}' for b in gid)


class SourceRegistry:
    """Names the publishers of a node's topics: GID -> fully qualified node name, from
    the ROS graph, looked up again when an unknown GID appears (at most every
    ``refresh_s`` of wall time per topic)."""

    def __init__(self, node, refresh_s: float = 0.5):
        self._node = node
        self._now = time.monotonic
        self._refresh_s = refresh_s
        self._names: dict[bytes, str] = {}
        self._looked_up: dict[str, float] = {}

    def name(self, topic: str, gid: bytes) -> str | None:
        """The publishing node's name ('/ns/node'), or None when the graph does not
        (yet) know the publisher."""
        if gid not in self._names:
            last = self._looked_up.get(topic)
            if last is None or self._now() - last >= self._refresh_s:
                self._looked_up[topic] = self._now()
                self._names.update(self.publishers(topic))
        return self._names.get(gid)

    def publishers(self, topic: str) -> dict[bytes, str]:
        """GID -> '/ns/node' of the publishers of ``topic`` whose node the graph names
        now (one whose node's discovery information has not arrived yet is left out)."""
        return {gid: name for gid, name in publisher_names(self._node, topic)
                if name is not None}


def publisher_names(node, topic: str) -> list:
    """(GID, '/ns/node') of each publisher of ``topic`` in the ROS graph now; the name is
    None for one whose node's discovery information has not arrived yet."""
    out = []
    for info in node.get_publishers_info_by_topic(node.resolve_topic_name(topic)):
        name = None
        if info.node_name != UNKNOWN_NODE_NAME:
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
        out.append((bytes(info.endpoint_gid)[:GID_SIZE], name))
    return out


class TrustedSubscriber:
    """A node's subscriptions that use a message only from a trusted publisher, within
    its rate (``trusted_sources.SourcePolicy``). ``on_report(error, text)`` is called once
    per new condition: error True for an untrusted publisher, False for a flood. A
    callback called directly with ``source=None`` (a test in this process) is trusted.

    A message from a publisher whose node the graph does not name yet (its discovery
    information trails the publisher's by moments: a latched message arrives at once) is
    held, at most ``NAME_GRACE_S`` and ``MAX_HELD`` messages, and decided when the name
    is known (looked up again whenever a message arrives, and every ``HELD_CHECK_S``
    while any is held); past that it counts as an unnamed, untrusted publisher.

    A topic on which a message was refused (untrusted, unnamed past the grace, above the
    rate) is not read for ``PARK_S`` of wall time: its subscription leaves the wait set
    (:class:`_ParkableGroup`) and its messages wait in the reader's history (commands and
    sensors keep 100, i.e. a flood of up to 10 kHz loses no trusted message in that time).
    A flood on one topic then wakes the node at most every ``PARK_S`` s instead of once per
    message, so it cannot starve the node's timers and other topics; the trusted messages
    of the flooded topic itself are delayed by up to ``PARK_S``."""

    NAME_GRACE_S = 5.0
    MAX_HELD = 50
    HELD_CHECK_S = 0.05
    PARK_S = 0.01

    def __init__(self, node, policy, on_report, clock=None):
        """``clock()``: s on the clock the rates are counted in (default: the node's ROS
        clock, i.e. sim time in the sim modes: in lockstep a burst of wall time is one
        instant, and a flood within one instant is still cut to the burst)."""
        self._node = node
        self._now = time.monotonic
        self._clock = clock or (lambda: node.get_clock().now().nanoseconds * 1e-9)
        self.policy = policy
        self.registry = SourceRegistry(node, refresh_s=0.05)
        self._on_report = on_report
        self._held: list = []          # (deadline, key, topic, source, callback, msg)
        self._parked: set = set()      # _ParkableGroup parked now
        self._unpark_timer = None      # steady clock, runs only while a topic is parked
        self._held_timer = None        # steady clock, runs only while messages are held

    def admit(self, key: str, topic: str, source: MessageSource | None,
              name: str | None = None) -> bool:
        """Use this message on ``topic`` (policy key ``key``, e.g. the relative name)?"""
        if source is None:
            return True
        if name is None:
            name = self.registry.name(topic, source.gid)
        # The GID's text is needed only for a publisher the graph does not name:
        # formatting it took 17 us a message here, the policy's check 4 us.
        verdict = self.policy.admit(key, name, '' if name else gid_text(source.gid),
                                    self._clock())
        if verdict.report:
            from .trusted_sources import trusted_for
            untrusted = bool(trusted_for(self.policy.trusted, key)) and \
                name not in trusted_for(self.policy.trusted, key)
            self._on_report(untrusted, verdict.report)
        return verdict.accepted

    def subscribe(self, msg_type, key: str, topic: str, callback, qos):
        """``callback(msg)`` for the admitted messages of ``topic``."""
        group = _ParkableGroup()

        def on_message(msg, source):
            if self._held:
                self._decide_held()
            if source is not None and self.registry.name(topic, source.gid) is None:
                if len(self._held) < self.MAX_HELD:
                    self._held.append((self._now() + self.NAME_GRACE_S, key, topic, source,
                                       callback, msg))
                    self._watch_held()
                    return
            if self.admit(key, topic, source):
                callback(msg)
            else:
                self._park(group)
        return subscribe_with_source(self._node, msg_type, topic, on_message, qos,
                                     callback_group=group)

    def _park(self, group: '_ParkableGroup'):
        group.parked_until = self._now() + self.PARK_S
        self._parked.add(group)
        if self._unpark_timer is None:
            from rclpy.clock import Clock, ClockType
            self._unpark_timer = self._node.create_timer(
                self.PARK_S, self._unpark, clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif self._unpark_timer.is_canceled():
            self._unpark_timer.reset()

    def _unpark(self):
        now = self._now()
        self._parked = {g for g in self._parked if g.parked_until > now}
        if not self._parked:
            self._unpark_timer.cancel()

    def _watch_held(self):
        """While messages are held, look their publishers up again every ``HELD_CHECK_S``
        (steady clock), not only when the next message arrives: in lockstep the plant
        sends nothing more until the command computed from a held sample has come."""
        if self._held_timer is None:
            from rclpy.clock import Clock, ClockType
            self._held_timer = self._node.create_timer(
                self.HELD_CHECK_S, self._on_held_timer,
                clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif self._held_timer.is_canceled():
            self._held_timer.reset()

    def _on_held_timer(self):
        self._decide_held()
        if not self._held:
            self._held_timer.cancel()

    def _decide_held(self):
        now, held, self._held = self._now(), self._held, []
        for item in held:
            deadline, key, topic, source, callback, msg = item
            name = self.registry.name(topic, source.gid)
            if name is None and now < deadline:
                self._held.append(item)
            elif self.admit(key, topic, source, name):
                callback(msg)


class _ParkableGroup(ReentrantCallbackGroup):
    """A subscription's callback group that keeps it out of the executor's wait set until
    ``parked_until`` (monotonic s): rclpy waits only on entities whose group can execute."""

    def __init__(self):
        super().__init__()
        self.parked_until = 0.0

    def can_execute(self, entity) -> bool:
        return time.monotonic() >= self.parked_until
