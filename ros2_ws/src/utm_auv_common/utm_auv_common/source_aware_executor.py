"""The executor every node of the graph spins: rclpy's SingleThreadedExecutor with a lean
wait, and the subscriptions of :func:`message_source.subscribe_with_source` taken with
their publisher (:class:`message_source.SourceTaker`).

The wait for work is rclpy's (``Executor._wait_for_ready_callbacks``, rclpy 7.x, the
pinned Jazzy wheels and the Jazzy debs alike) without what a single thread that runs
each callback to its end does not need: the wait set is kept from one wait to the next
(:class:`_WaitPlan`), no rcl timer is made for each wait's timeout, and each callback runs
in place (:class:`_Run`) instead of as an rclpy ``Task``. ``tests/test_message_source.py``
and ``tests/test_node_runner.py`` check it against live publishers; the benchmark of one
lockstep instant (``benchmarks/bench_instant.py``) counts this module's own time as the
executor's.
"""

from __future__ import annotations

import time
from itertools import chain

from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             ShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message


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
            if gc is None:                # rclpy's SIGINT guard, gone once shut down
                continue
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
