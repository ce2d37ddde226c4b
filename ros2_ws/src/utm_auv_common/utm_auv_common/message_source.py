"""Which publisher sent a message: its GID and sequence number, taken with the message.

rclpy gives a subscription callback the message and at most a sequence number, not the
publisher: the publisher's GID is in rcl's ``rmw_message_info_t`` but rclpy's binding
drops it. A subscription made with :func:`subscribe_with_source` is taken by
:class:`SourceAwareExecutor` through ``rcl_take_serialized_message`` (ctypes, the rcl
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
from itertools import chain
from dataclasses import dataclass

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             ShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message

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


class SourceAwareExecutor(SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor, taking :func:`subscribe_with_source` subscriptions
    with their source; every other entity is served as rclpy serves it, with a leaner
    wait (``_wait_for_ready_callbacks``: the wait set kept between waits, callbacks run
    in place) and a ``spin_once`` that runs every callback ready after its one wait.

    One wake-up takes every message waiting on such a subscription (at most
    ``DRAIN_MAX``), in arrival order: a wait costs a node tens to hundreds of us of
    Python, so a peer flooding one topic would otherwise cost that per message and
    starve the node's timers and other topics. A flood now costs the take and the
    source check per message (tens of us); the wait is paid once per burst. ``drain_max=1`` takes one message per wake-up, as rclpy does
    (the recorder: its losses then fall where its queue overflows, between the messages
    it took, so its sequence-number gaps count them).

    The QoS event handlers (rclpy gives every publisher and subscription two, which log
    an incompatible QoS or type) join the wait set once every ``EVENTS_PERIOD_S`` of
    wall time instead of at every wake-up: they are half of the entities a node waits
    on, and rclpy's Python pays for each of them at each wake-up (``bench_instant.py``),
    while the events they report stay pending in the middleware until taken. Such a
    warning comes up to ``EVENTS_PERIOD_S`` later; messages, timers and services are
    waited on as before."""

    DRAIN_MAX = 256
    EVENTS_PERIOD_S = 0.5

    def __init__(self, *args, drain_max: int = DRAIN_MAX, **kwargs):
        super().__init__(*args, **kwargs)
        self.drain_max = max(1, int(drain_max))
        self.drained = True
        self._events_next = 0.0
        self._events_in = True
        self._plan = None

    def get_nodes(self):
        """The wait (``_wait_for_ready_callbacks``) asks for the nodes once per wait:
        here it is decided whether the QoS event handlers join that one."""
        now = time.monotonic()
        self._events_in = now >= self._events_next
        if self._events_in:
            self._events_next = now + self.EVENTS_PERIOD_S
        return super().get_nodes()

    def can_execute(self, entity) -> bool:
        """Whether ``entity`` joins the wait set now (rclpy's rule, and the QoS event
        handlers only in their turn): what ``_WaitPlan`` admits."""
        if not self._events_in and type(entity) is EventHandler:
            return False
        return super().can_execute(entity)

    # ------------------------------------------------------------ the lean wait
    def _wait_for_ready_callbacks(self, timeout_sec=None, nodes=None, condition=lambda: False):
        """rclpy's wait for work (``Executor._wait_for_ready_callbacks``), with what a
        single thread that runs each callback to its end does not need left out:

        - the wait set is built once and kept (``_WaitPlan``) while the nodes' entities,
          their callback groups' verdicts and the QoS events' turn stay the same, and
          only refilled for each wait; rclpy rebuilds every list and the wait set each
          time (the main part of a node's CPU per instant, ``bench_instant.py``);
        - no rcl timer made and destroyed for the timeout of every wait (the wait's own
          timeout, checked on the monotonic clock), no handle locks held through it
          (nothing else destroys an entity while this thread waits);
        - each callback run in place (:class:`_Run`) instead of as an rclpy ``Task``
          whose end triggers the executor's guard condition twice, which woke the next
          wait at once and built one more wait set per callback.

        Entities are served in rclpy's order (the waitables, then per node its timers,
        subscriptions, guard conditions, clients and services), each only while its
        callback group lets it (the trusted subscriber's parked groups, the QoS events'
        period). Tasks (futures' callbacks) are rclpy's, served first as rclpy serves
        them. An ``async`` callback that awaits is refused (none here does)."""
        timeout_ns = -1 if timeout_sec is None or timeout_sec < 0 else \
            int(float(timeout_sec) * 1e9)
        deadline = None if timeout_ns < 0 else time.monotonic_ns() + timeout_ns
        yielded = False
        while not yielded and not self._is_shutdown and not condition():
            use = self.get_nodes() if nodes is None else nodes
            with self._tasks_lock:
                tasks = [t for t in self._tasks if not t[0].done()]
                self._tasks = tasks
            for task, entity, node in reversed(tasks):
                if not task.executing() and not task.done() and (node is None or node in use):
                    yielded = True
                    yield task, entity, node
            plan = self._plan
            if plan is None or not plan.still_valid(use, self._events_in):
                plan = self._plan = _WaitPlan(use, self._events_in, self.can_execute,
                                              (self._guard, self._sigint_gc),
                                              self._context.handle)
            for gc in plan.node_guards:
                if gc._executor_triggered:
                    gc.trigger()                  # triggered but not served yet: again
            wait = plan.fill()
            left = -1 if deadline is None else max(0, deadline - time.monotonic_ns())
            wait.wait(left)
            if self._is_shutdown:
                raise ShutdownException()
            if not self._context.ok():
                raise ExternalShutdownException()
            ready_subs = wait.get_ready_entities('subscription')
            ready_guards = wait.get_ready_entities('guard_condition')
            ready_timers = wait.get_ready_entities('timer')
            ready_clients = wait.get_ready_entities('client')
            ready_services = wait.get_ready_entities('service')
            for gc in plan.guards:
                if gc.handle.pointer in ready_guards:
                    gc._executor_triggered = True
            if self._guard._executor_triggered:
                # Woken by the executor's guard: rclpy's nodes trigger it whenever they
                # create or destroy an entity (and add_node, a task, shutdown do): the
                # next wait set is built anew.
                self._guard._executor_triggered = False
                plan.stale = True
            ready_waitables = [w for w in plan.waitables if w.is_ready(wait)]
            for node, kinds in plan.per_node:
                timers, subs, guards, clients, services, waitables = kinds
                for item in chain(
                        ((_Run(w, self._take_waitable), w, node) for w in waitables
                         if w in ready_waitables),
                        _ready(timers, ready_timers, self._take_timer, node, timer=True),
                        _ready(subs, ready_subs, self._take_subscription, node),
                        ((_Run(e, self._take_guard_condition), e, node) for e in guards
                         if e._executor_triggered),
                        _ready(clients, ready_clients, self._take_client, node),
                        _ready(services, ready_services, self._take_service, node)):
                    yielded = True
                    yield item
            if deadline is not None and time.monotonic_ns() >= deadline:
                raise TimeoutException()
        if self._is_shutdown:
            raise ShutdownException()
        if condition():
            raise ConditionReachedException()

    def spin_ready(self, budget_s: float = 0.05) -> int:
        """Run, without waiting, every callback ready now and those that become ready
        meanwhile, for at most ``budget_s`` of wall time; returns how many ran. A node's
        clock-driven checks called after this see every message that had arrived by
        then: a node that fell behind (the machine stalled it) takes its backlog before
        it judges an input stale, instead of judging between one topic's messages and
        the next topic's.

        ``self.drained`` tells afterwards whether it stopped because nothing was ready
        (True) or because the budget was spent with work perhaps still waiting (False): a
        node that took a long backlog calls again before it judges (``run_node``)."""
        ran, deadline = 0, time.monotonic() + budget_s
        self.drained = False
        while time.monotonic() < deadline:
            n = self._run_one_wait(0.0, deadline)
            if n == 0:
                self.drained = True
                break
            ran += n
        return ran

    def spin_once(self, timeout_sec=None) -> None:
        """Wait at most ``timeout_sec`` (None: forever) for work, then run every callback
        ready after that one wait (rclpy's runs one and builds the next wait set for the
        next): a node's wake-up serves all that is waiting, in rclpy's order."""
        self._run_one_wait(timeout_sec)

    def _run_one_wait(self, timeout_sec, deadline: float | None = None) -> int:
        """One wait and the callbacks ready after it (until the monotonic ``deadline``);
        how many ran."""
        ran = 0
        try:
            for handler, _entity, _node in self._wait_for_ready_callbacks(timeout_sec):
                handler()
                if handler.exception() is not None:
                    raise handler.exception()
                ran += 1
                if deadline is not None and time.monotonic() >= deadline:
                    break
        except (TimeoutException, ShutdownException, ConditionReachedException):
            pass
        return ran

    def _take_subscription(self, sub):
        callback = getattr(sub, 'utm_source_callback', None)
        if callback is None:
            return super()._take_subscription(sub)
        taken = []
        while len(taken) < self.drain_max:
            try:
                one = sub.utm_source_taker.take(sub)
            except Exception:                     # destroyed meanwhile (InvalidHandle)
                if sub.handle is None:
                    break
                raise
            if one is None:
                break
            taken.append(one)
        if not taken:
            return None
        raw = sub.utm_source_raw

        async def _execute():
            for data, source in taken:
                callback(data if raw else deserialize_message(data, sub.msg_type), source)
        return _execute


def _ready(pairs, ready: list, take, node, timer: bool = False):
    """(handler, entity, node) of each (pointer, entity) whose pointer the wait found
    ready, when it comes to it (a timer only if still ready then: rclpy's check for
    a cancelled one)."""
    if ready:
        for ptr, e in pairs:
            if ptr in ready and (not timer or e.handle.is_timer_ready()):
                yield _Run(e, take), e, node


class _WaitPlan:
    """A wait set and what goes into it, kept from one wait to the next: the entities of
    each node the executor admits now (``admit``: its ``can_execute``), with their
    handles' pointers, and each callback group's own verdict (no group here decides per
    entity).
    ``still_valid`` says whether it still describes the nodes; ``fill`` refills the wait
    set for one wait."""

    def __init__(self, nodes, events_in: bool, admit, executor_guards: tuple,
                 context_handle):
        self.events_in = events_in
        self.admit = admit                # the executor's can_execute
        self.node_ids = tuple(map(id, nodes))
        self.stale = False
        self.groups = {}                  # group -> (an entity of it, its verdict)
        self.per_node = []                # (node, (timers, subs, guards, clients,
        self.guards = []                  #   services, waitables)) in rclpy's order
        self.waitables = []
        handles = {'subscription': [], 'guard': [], 'timer': [], 'client': [], 'service': []}
        for node in nodes:
            timers = self._admitted(node.timers, handles['timer'])
            subs = self._admitted(node.subscriptions, handles['subscription'])
            clients = self._admitted(node.clients, handles['client'])
            services = self._admitted(node.services, handles['service'])
            guards = [e for _, e in self._admitted(node.guards, handles['guard'])]
            waitables = [e for e in node.waitables if self._admit(e)]
            self.guards += guards
            self.waitables += waitables
            self.per_node.append((node, (timers, subs, guards, clients, services, waitables)))
        self.node_guards = list(self.guards)
        for gc in executor_guards:        # woken by (add_node, a task, shutdown): never served
            handles['guard'].append(gc.handle)
            self.guards.append(gc)
        counts = [len(handles['subscription']), len(handles['guard']), len(handles['timer']),
                  len(handles['client']), len(handles['service']), 0]
        for w in self.waitables:
            n = w.get_num_entities()
            counts = [counts[0] + n.num_subscriptions, counts[1] + n.num_guard_conditions,
                      counts[2] + n.num_timers, counts[3] + n.num_clients,
                      counts[4] + n.num_services, counts[5] + n.num_events]
        self.handles = handles
        self.wait_set = _rclpy.WaitSet(*counts, context_handle)

    def _admit(self, e) -> bool:
        """The executor's verdict on ``e``; its callback group's own verdict kept for
        ``still_valid``."""
        group = e.callback_group
        if group not in self.groups:
            self.groups[group] = (e, group.can_execute(e))
        return self.admit(e)

    def _admitted(self, entities, handles: list) -> list:
        """(pointer, entity) of those admitted; their handles appended to ``handles``."""
        out = []
        for e in entities:
            if not self._admit(e):
                continue
            try:
                handle = e.handle
                out.append((handle.pointer, e))
            except InvalidHandle:            # destroyed: not waited on
                continue
            handles.append(handle)
        return out

    def still_valid(self, nodes, events_in: bool) -> bool:
        """The same nodes, no entity made or destroyed since (``stale``, set by the
        executor when its guard woke it), the same turn of the events and the same
        verdict of every callback group."""
        if self.stale or events_in != self.events_in or tuple(map(id, nodes)) != self.node_ids:
            return False
        for group, (entity, verdict) in self.groups.items():
            if group.can_execute(entity) != verdict:
                return False
        return True

    def fill(self):
        w, h = self.wait_set, self.handles
        w.clear_entities()
        for x in h['subscription']:
            w.add_subscription(x)
        for x in h['client']:
            w.add_client(x)
        for x in h['service']:
            w.add_service(x)
        for x in h['timer']:
            w.add_timer(x)
        for x in h['guard']:
            w.add_guard_condition(x)
        for x in self.waitables:
            x.add_to_wait_set(w)
        return w


class _Run:
    """One ready entity's callback, run in place when called (the executor's handler:
    ``handler()``, then ``handler.exception()``): its callback group's execution begun
    and ended around the take and the callback, as rclpy's task does."""

    __slots__ = ('entity', 'take', 'error')

    def __init__(self, entity, take):
        self.entity, self.take, self.error = entity, take, None

    def __call__(self):
        group = self.entity.callback_group
        if not group.beginning_execution(self.entity):
            return
        try:
            call = self.take(self.entity)
            if call is not None:
                coroutine = call()
                try:
                    coroutine.send(None)
                except StopIteration:
                    pass
                else:
                    coroutine.close()
                    raise RuntimeError('an async callback that awaits is not supported '
                                       f'by the SourceAwareExecutor ({self.entity!r})')
        except Exception as exc:       # noqa: BLE001 -- handed to spin_once, which raises it
            self.error = exc
        finally:
            group.ending_execution(self.entity)

    def exception(self):
        return self.error

    def result(self):
        if self.error is not None:
            raise self.error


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
        verdict = self.policy.admit(key, name, gid_text(source.gid), self._clock())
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
