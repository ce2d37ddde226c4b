"""One way to run a node of this project: the plant, the three controllers and the
mission node all go through :func:`run_node`.

- Executor: :class:`~utm_auv_common.source_aware_executor.SourceAwareExecutor` (rclpy's
  SingleThreadedExecutor that also hands each trusted subscription its publisher's GID
  and takes what waits on it per wake-up, keeps its wait set between waits and runs
  every callback ready after a wait in one ``spin_once``). Not the EventsExecutor: its ``spin()`` is
  broken in this rclpy wheel and it does not serve entities created after ``add_node``.
- Periodic work: a node may define ``on_loop()``, called between executor turns (the
  controllers' and the mission node's work on the node clock) once every callback ready
  by then has run (``SourceAwareExecutor.spin_ready``, at most ``READY_BUDGET_S`` of
  wall time per turn): after a stall of the machine the node takes its backlog first, so
  a clock-driven check never judges an input stale whose samples are waiting. A backlog
  longer than one turn's budget defers ``on_loop`` to the next turn, for at most
  ``MAX_DEFER_S`` of wall time in a row (:func:`loop_due`): a peer that keeps a topic
  busy (a flood) delays the node's clock-driven checks by that much, never stops them. A node may
  define ``tick()`` with ``next_tick_time(now)`` instead (wall clock, ``time.monotonic``:
  the plant's model steps, which pace the sim clock itself). A node that sets
  ``done = True`` stops the loop.
- One clock per domain: a node on sim time, or publishing ``/clock`` (the plant), logs an
  error once when ``/clock`` has a second publisher (``clock_watch.ClockWatch``).
- Stop: SIGINT, SIGTERM and SIGHUP (a closed terminal) all mean "stop now". They are
  handled here, not by rclpy (whose handler shuts the context down at once), so that the
  node can still deliver what it has published: before the node is destroyed every
  reliable publisher waits, at most ``FLUSH_S`` in all, until its matched readers have
  acknowledged everything (``wait_for_all_acked``); a message written just before the
  stop reaches the recorder and the plant instead of dying with the writer.
- Middleware: the project's Fast DDS profile (utm_auv_common.dds) unless one is set.
- Exit codes: 0 stopped, 2 configuration error (``ValueError`` or one of
  ``error_types``, printed as ``<name>: error: ...``, never a traceback).
- Profile: with ``UTM_AUV_PROFILE=DIR`` in the environment the run is profiled and
  accounted for (``utm_auv_common.profiling``; ``benchmarks/bench_instant.py``).
- Start gate: with ``UTM_AUV_START_GATE=PATH`` in the environment the node waits, its
  imports done and before it joins the domain (``rclpy.init``), until PATH exists
  (:func:`wait_start_gate`): run_mission.py starts its processes while it looks for
  another graph on the domain, and opens the gate only when there is none.
"""
from __future__ import annotations

import os
import signal
import sys
import time

FLUSH_S = 1.0
READY_BUDGET_S = 0.05
MAX_DEFER_S = 0.5
START_GATE = 'UTM_AUV_START_GATE'
GATE_POLL_S = 0.01


def wait_start_gate(stopped, environ=None, poll_s: float = GATE_POLL_S) -> bool:
    """With ``UTM_AUV_START_GATE=PATH`` in ``environ`` (default: this process's): wait
    until PATH exists (True), or until ``stopped()`` (False, checked every ``poll_s``).
    Without it True at once."""
    path = (os.environ if environ is None else environ).get(START_GATE)
    if not path:
        return True
    while not os.path.exists(path):
        if stopped():
            return False
        time.sleep(poll_s)
    return True


def loop_due(drained: bool, deferred_since: float | None, now: float,
             max_defer_s: float = MAX_DEFER_S) -> tuple[bool, float | None]:
    """Whether a node's ``on_loop`` runs now, and since when it has been deferred: it runs
    once the executor has taken everything that was waiting (``drained``), or when it has
    been put off for ``max_defer_s`` of wall time in a row."""
    if drained:
        return True, None
    if deferred_since is None:
        return False, now
    if now - deferred_since >= max_defer_s:
        return True, None
    return False, deferred_since


def flush_publishers(node, timeout_s: float = FLUSH_S) -> bool:
    """Wait until every matched reader of the node's publishers has acknowledged all
    that was published, at most ``timeout_s`` in all; True when all were."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout_s
    done = True
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            done = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and done
        except Exception:                # a best-effort publisher, or already destroyed
            continue
    return done


class StopSignals:
    """SIGINT/SIGTERM/SIGHUP set ``requested``; the previous handlers are restored by
    :meth:`restore`."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.requested = None
        self._old = {s: signal.signal(s, self._on_signal) for s in self.SIGNALS}

    def _on_signal(self, signum, _frame):
        self.requested = signal.Signals(signum).name

    def restore(self):
        for s, handler in self._old.items():
            signal.signal(s, handler)


def run_node(node_factory, args=None, *, name: str = '', error_types: tuple = ()) -> int:
    """Build the node with ``node_factory()``, spin it until a stop signal or
    ``node.done``, deliver its last messages, destroy it. Returns the exit code."""
    from pathlib import Path
    from .profiling import profiled
    with profiled(name or Path(sys.argv[0]).stem) as profile:
        return _run_node(node_factory, args, name, error_types, profile)


def _run_node(node_factory, args, name, error_types, profile) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from .clock_watch import ClockWatch
    from .dds import apply_profile
    from .source_aware_executor import SourceAwareExecutor

    apply_profile()
    stop = StopSignals()
    if not wait_start_gate(lambda: stop.requested is not None):
        stop.restore()                   # stopped before it joined the domain
        return 0
    profile.mark('gate')
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = node_factory()
        if ClockWatch.wanted(node):
            node.utm_clock_watch = ClockWatch(node)
        executor = SourceAwareExecutor()
        executor.add_node(node)
        profile.ready()
        on_loop = getattr(node, 'on_loop', None)
        tick = getattr(node, 'tick', None)
        next_tick = time.monotonic()
        deferred_since = None
        while rclpy.ok() and stop.requested is None and not getattr(node, 'done', False):
            timeout = 0.02
            if tick is not None:
                now = time.monotonic()
                if now >= next_tick:
                    tick()
                    next_tick = node.next_tick_time(time.monotonic())
                timeout = max(0.0, min(timeout, next_tick - time.monotonic()))
            # Every callback ready after one wait (not one callback, as rclpy's): a node
            # that fell behind its clock and ticks again at once still takes its messages.
            executor.spin_once(timeout_sec=timeout)
            if on_loop is not None:
                executor.spin_ready(READY_BUDGET_S)
                due, deferred_since = loop_due(executor.drained, deferred_since,
                                               time.monotonic())
                if due:
                    on_loop()
    except (ValueError, *error_types) as exc:
        print(f'{name or "node"}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        stop.restore()
        if node is not None:
            finish = getattr(node, 'finish', None)
            if finish is not None and rclpy.ok():
                finish(stop.requested)
            if rclpy.ok():
                flush_publishers(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
