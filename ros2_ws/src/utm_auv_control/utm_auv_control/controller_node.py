"""What the three controller nodes share: ROS parameters declared from the
controller's ParamSpecs (range descriptors, validation on set, applied at once), the
setpoint subscription, input pairing by stamp, and the controller-state publisher.

A node publishes one command per primary sensor sample, computed (at most once per
``control_period``) from inputs paired by stamp (``input_sync``), and stamps it with the
stamp of those inputs, never with the wall clock. When no update is possible (no
setpoint yet, loop released, input rejected, not due) it republishes the last output
(the neutral output before the first update), so the plant always gets one command per
sample (the lockstep mode relies on it).

Setpoints: normally the setpoint in force at t is the newest one stamped <= t (so a
`ros2 topic pub` of a Setpoint works). With ``lockstep: true`` each sample is paired
with the setpoint stamped exactly t (the mission node publishes one per sample), which
makes the result independent of message arrival order.

Watchdog (``watchdog.LoopGuard``): every input has the staleness timeout
``input_timeout`` (s, on the node clock: sim time with use_sim_time). When one is stale
(or its value has not changed for ``frozen_timeout``: a frozen sensor)
the node publishes ``safe_output`` instead of the controller's output -- on each primary
sample and, when the primary itself is missing, once per control_period on the node
clock, stamped with the clock -- reports it (ControllerState.active = false, an ERROR
on /diagnostics, a log line) and recovers by itself (controller reset, WARN->OK) as soon
as every input is fresh again.

Diagnostics: one diagnostic_msgs/DiagnosticStatus '<node>: <loop> loop' on /diagnostics
every ``diagnostics_period`` s of node clock and at every watchdog transition (see
``health.py`` for the levels).
"""

from __future__ import annotations

import math
import time
from bisect import bisect_right

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter
from utm_auv_msgs.msg import ControllerState, Setpoint

from .health import Health
from .input_sync import StampSync
from .parameters import ControlOutput, ParamSpec, validate
from .qos import DIAGNOSTICS_QOS, INPUT_QOS_BEST_EFFORT, SENSOR_QOS, SETPOINT_QOS, STATE_QOS
from .watchdog import LoopGuard

NODE_PARAMETERS = {
    'topic_namespace': ('', 'prefix for all topics; empty = the node namespace'),
}
SYNC_SLOP = ParamSpec('sync_slop', 0.025, 0.0, 1.0, 's',
                      'largest stamp difference between paired inputs (0 = exact)')
LOCKSTEP = ParamSpec('lockstep', False, type=bool,
                     description='pair each sample with the setpoint of the same stamp')
INPUT_TIMEOUT = ParamSpec('input_timeout', 1.0, 0.05, 60.0, 's',
                          'an input with no valid sample for this long is stale: the loop '
                          'flies safe_output until every input is fresh again')
FROZEN_TIMEOUT = ParamSpec('frozen_timeout', 2.0, 0.0, 60.0, 's',
                           'an input whose value has not changed at all for this long is '
                           'frozen, hence stale (0 = no frozen check)')
SATURATION_WARN_TIME = ParamSpec('saturation_warn_time', 5.0, 0.1, 3600.0, 's',
                                 'output saturated for longer than this is a WARN diagnostic')
BEST_EFFORT_INPUTS = ParamSpec('best_effort_inputs', False, type=bool,
                               description='subscribe sensors and setpoints BEST_EFFORT '
                               '(across a lossy link: no waiting for repairs; read at start)')
DIAGNOSTICS_PERIOD = ParamSpec('diagnostics_period', 1.0, 0.05, 60.0, 's',
                               'time between /diagnostics reports (node clock)')

COMMON_SPECS = (SYNC_SLOP, LOCKSTEP, INPUT_TIMEOUT, FROZEN_TIMEOUT, SATURATION_WARN_TIME,
                DIAGNOSTICS_PERIOD, BEST_EFFORT_INPUTS)
"""Node parameters of every loop (each node adds its own, e.g. safe_output)."""


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    unit = f' [{spec.unit}]' if spec.unit else ''
    d = ParameterDescriptor(description=spec.description + unit)
    if spec.type is float and spec.minimum is not None and spec.maximum is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                     to_value=float(spec.maximum))]
    elif spec.type is int and spec.minimum is not None and spec.maximum is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                        to_value=int(spec.maximum))]
    return d


class SetpointHistory:
    """Setpoints by stamp: the one in force at time t is the newest with stamp <= t."""

    def __init__(self, keep: int = 64):
        self._stamps: list = []
        self._values: list = []
        self._keep = keep

    def add(self, t_ns: int, value: float, enabled: bool):
        i = bisect_right(self._stamps, t_ns)
        if i > 0 and self._stamps[i - 1] == t_ns:
            self._values[i - 1] = (value, enabled)
        else:
            self._stamps.insert(i, t_ns)
            self._values.insert(i, (value, enabled))
        del self._stamps[:-self._keep], self._values[:-self._keep]

    def at(self, t_ns: int):
        """(value, enabled) in force at t_ns, or None before the first setpoint."""
        i = bisect_right(self._stamps, t_ns)
        return self._values[i - 1] if i else None


class ControllerNode(Node):
    """Base class; subclasses call ``setup`` and feed ``self.sync``."""

    loop_name = ''

    def __init__(self, node_name: str, controller, extra_specs=(), **kwargs):
        super().__init__(node_name, **kwargs)
        self.controller = controller
        self.specs = dict(controller.PARAMETERS)
        self.node_specs = {s.name: s for s in (*COMMON_SPECS, *extra_specs)}
        for name, spec in {**self.specs, **self.node_specs}.items():
            self.declare_parameter(name, spec.default, _descriptor(spec))
        for name, (default, description) in NODE_PARAMETERS.items():
            self.declare_parameter(name, default,
                                   ParameterDescriptor(description=description, read_only=True))
        # Values given with --ros-args / --params-file go through the same checks.
        for name in self.specs:
            value = self.get_parameter(name).value
            if value != controller.parameters[name]:
                controller.set_parameter(name, value)
        self.node_values = {name: self.get_parameter(name).value for name in self.node_specs}
        for name, value in self.node_values.items():
            reason = validate(self.node_specs, name, value)
            if reason:
                raise ValueError(reason)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        ns = self.get_parameter('topic_namespace').value.rstrip('/')
        self.prefix = f'{ns}/' if ns else ''
        self.setpoints = SetpointHistory()
        self.last_update_ns = None
        self.last_output = None
        self.updates = 0
        self.skipped = 0
        self.health = Health(saturation_warn_time=self.node_values['saturation_warn_time'])
        self.next_tick_ns = None
        self.next_diagnostics_ns = None
        self.last_primary_ns = None

    def setup(self, setpoint_topic: str, secondary_names, primary_name: str):
        """Subscriptions and publishers common to the loops; the inputs the watchdog
        supervises are the primary and the secondary ones."""
        self.lockstep = bool(self.node_values['lockstep'])
        names = tuple(secondary_names) + (('setpoint',) if self.lockstep else ())
        self.sync = StampSync(names, slop_ns=int(self.node_values['sync_slop'] * 1e9))
        self.primary_name = primary_name
        limit = self.output_limit()
        self.guard = LoopGuard((primary_name, *secondary_names),
                               self.node_values['input_timeout'],
                               self.node_values['safe_output'], limit,
                               self.node_values['frozen_timeout'])
        # Across a lossy link (best_effort_inputs) the setpoints too: the mission sends one
        # per sample, so the next comes within 0.1 s instead of after a repair.
        self.create_subscription(Setpoint, self.prefix + setpoint_topic, self._on_setpoint,
                                 INPUT_QOS_BEST_EFFORT if self.node_values['best_effort_inputs']
                                 else SETPOINT_QOS)
        self.state_pub = self.create_publisher(
            ControllerState, self.prefix + f'control/{self.loop_name}/state', STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)

    def output_limit(self, params=None) -> float:
        """The largest |command| the loop sends (its saturation), in the output unit, for
        the controller parameters ``params`` (default: those in force)."""
        raise NotImplementedError

    SETPOINT_RANGE = (-math.inf, math.inf)
    """Setpoints outside this range (the loop's unit) are rejected; see the subclasses."""
    MAX_FUTURE_S = 1.0
    """A sample stamped more than this ahead of the node clock is rejected."""

    def input_subscription(self, msg_type, name: str, topic: str, primary: bool = False):
        """Subscribe one input: valid samples feed the watchdog, every sample goes to the
        stamp pairing (so the controller sees, and rejects, the invalid ones)."""
        def callback(msg):
            t_ns = stamp_ns(msg)
            now_ns = self.get_clock().now().nanoseconds
            value = self.input_value(name, msg)
            if value is not None:
                self.guard.feed(name, now_ns * 1e-9, value)
            if primary:
                self.last_primary_ns = now_ns
                self.process(self.sync.add_primary(t_ns, msg))
            else:
                self.process(self.sync.add_secondary(name, t_ns, msg))
        return self.sensor_subscription(msg_type, topic, callback)

    def input_value(self, name: str, msg):
        """The feedback a sample carries (a float or tuple, compared for the frozen
        check), or None when it is not usable (not finite, DVL without bottom lock);
        see the subclasses."""
        raise NotImplementedError

    def topic(self, name: str) -> str:
        return self.prefix + name

    def sensor_subscription(self, msg_type, name: str, callback):
        qos = INPUT_QOS_BEST_EFFORT if self.node_values['best_effort_inputs'] else SENSOR_QOS
        return self.create_subscription(msg_type, self.prefix + name, callback, qos)

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in self.specs or p.name in self.node_specs:
                specs = self.specs if p.name in self.specs else self.node_specs
                reason = validate(specs, p.name, p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        # The safe output must stay within the output limit, whichever of them changes.
        prospective = dict(self.controller.parameters)
        prospective.update({p.name: p.value for p in params if p.name in self.specs})
        safe = next((p.value for p in params if p.name == 'safe_output'),
                    self.node_values['safe_output'])
        limit = self.output_limit(prospective)
        if abs(safe) > limit:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(p.name for p in params)}: safe_output {safe!r} would be '
                f'beyond the output limit +-{limit:g} (lower safe_output first)'))
        for p in params:
            if p.name in self.specs:
                self.controller.set_parameter(p.name, p.value)
            elif p.name in self.node_specs:
                self.node_values[p.name] = p.value
                if p.name == 'input_timeout' and hasattr(self, 'guard'):
                    self.guard.set_timeout(float(p.value))
                elif p.name == 'frozen_timeout' and hasattr(self, 'guard'):
                    self.guard.watchdog.frozen_timeout = float(p.value)
                elif p.name == 'safe_output' and hasattr(self, 'guard'):
                    self.guard.safe_output = float(p.value)
                elif p.name == 'saturation_warn_time':
                    self.health.saturation_warn_time = float(p.value)
            else:
                continue
            self.get_logger().info(f'{p.name} set to {p.value}')
        return SetParametersResult(successful=True)

    # -------------------------------------------------------------- inputs
    def _on_setpoint(self, msg: Setpoint):
        low, high = self.SETPOINT_RANGE
        if not math.isfinite(msg.value) or not low <= msg.value <= high:
            reason = (f'{self.loop_name} setpoint {msg.value!r} is not finite or outside '
                      f'[{low:g}, {high:g}]: rejected')
            self.health.reject(reason)
            self.get_logger().warning(reason)
            return
        self.setpoints.add(stamp_ns(msg), msg.value, msg.enabled)
        if self.lockstep:
            self.process(self.sync.add_secondary('setpoint', stamp_ns(msg), msg))

    def process(self, samples):
        """Publish one command per released input sample (a SyncedSample), stamped with
        the sample's stamp; ``compute`` (subclass) returns its value or None. With a
        stale input the command is the safe output."""
        for sample in samples:
            started = time.perf_counter()
            now = self.get_clock().now().nanoseconds
            if now > 0 and sample.stamp_ns > now + int(self.MAX_FUTURE_S * 1e9):
                reason = (f'sample stamped {sample.stamp_ns * 1e-9:.3f} s, more than '
                          f'{self.MAX_FUTURE_S:g} s ahead of the clock ({now * 1e-9:.3f} s)')
                self.skipped += 1
                self.health.reject(reason)
                self.get_logger().warning(f'{self.loop_name}: input rejected: {reason}',
                                          throttle_duration_sec=1.0)
                continue
            if self.guarded(now):
                value = self.guard.safe_output
            else:
                value = self.compute(sample)
            if value is None:
                continue
            cmd = self.command_message(value)
            cmd.header.stamp = sample.primary.header.stamp
            self.cmd_pub.publish(cmd)
            self.health.update_time(time.perf_counter() - started,
                                    self.controller.parameters['control_period'])
            if self.lockstep:
                self.periodic_diagnostics(sample.stamp_ns)

    def guarded(self, t_ns: int) -> bool:
        """Evaluate the watchdog at t; on a transition log, reset and report. True while
        the loop must fly its safe output."""
        d = self.guard.evaluate(t_ns * 1e-9)
        self.health.stale_reason = d.reason
        if d.transition == 'tripped':
            self.get_logger().error(f'{self.loop_name} loop: {d.reason}: flying the safe '
                                    f'output {self.guard.safe_output:g}')
            self.controller.reset()
            self.last_output = self.guard.safe_output
            self.publish_diagnostics(t_ns)
        elif d.transition == 'recovered':
            self.get_logger().info(f'{self.loop_name} loop: inputs fresh again at '
                                   f'{t_ns * 1e-9:.3f} s: control resumed')
            self.controller.reset()
            self.last_update_ns = None
            self.publish_diagnostics(t_ns)
        if d.safe:
            self.publish_inactive_state(t_ns)
        return d.safe

    def on_loop(self):
        """Called by run_node between executor turns: once per control_period of node
        clock, the watchdog of a loop whose primary input has stopped (no sample to
        trigger an update) and the periodic diagnostics."""
        now = self.get_clock().now().nanoseconds
        if now <= 0:
            return          # sim time before the first /clock
        period_ns = int(self.controller.parameters['control_period'] * 1e9)
        if self.next_tick_ns is None or now < self.next_tick_ns - 10 * period_ns:
            self.next_tick_ns = now            # first call, or the clock jumped back
        if now >= self.next_tick_ns:
            self.next_tick_ns = now + period_ns
            primary_age = (math.inf if self.last_primary_ns is None
                           else (now - self.last_primary_ns) * 1e-9)
            if primary_age > 1.5 * self.controller.parameters['control_period']                     and self.guarded(now):
                cmd = self.command_message(self.guard.safe_output)
                cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(now, 1_000_000_000)
                self.cmd_pub.publish(cmd)
        if not self.lockstep:       # lockstep: at the sample instants (process)
            self.periodic_diagnostics(now)

    def periodic_diagnostics(self, t_ns: int):
        """The report every diagnostics_period: on the node clock, or in lockstep at the
        first sample instant of each period (so it does not depend on when the clock
        messages happen to arrive)."""
        period_ns = int(self.node_values['diagnostics_period'] * 1e9)
        nxt = self.next_diagnostics_ns
        if nxt is None or t_ns >= nxt or t_ns < nxt - 2 * period_ns:
            self.next_diagnostics_ns = (t_ns // period_ns + 1) * period_ns if self.lockstep \
                else t_ns + period_ns
            self.publish_diagnostics(t_ns)

    def publish_diagnostics(self, t_ns: int):
        """One report. In lockstep it carries only values of the run itself, none of
        the machine's (input ages by arrival time, update durations), so that two runs
        give the same bag."""
        level, message, values = self.health.report(t_ns * 1e-9, timing=not self.lockstep)
        ages = {} if self.lockstep else {
            f'age_{n}_s': round(a, 3) for n, a in self.guard.watchdog.ages(t_ns * 1e-9).items()}
        values = {'updates': self.updates, 'skipped_updates': self.skipped,
                  'safe_output_trips': self.guard.trips, **ages, **values}
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        arr.status = [DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_name()}: {self.loop_name} loop',
            message=message, hardware_id='utm_auv_control',
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        self.diag_pub.publish(arr)

    def publish_inactive_state(self, t_ns: int):
        m = ControllerState(controller=self.loop_name, setpoint=math.nan,
                            measurement=math.nan, error=math.nan,
                            output=self.guard.safe_output,
                            output_unsaturated=self.guard.safe_output, saturated=False,
                            integral=0.0, inner_setpoint=math.nan, active=False)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        self.state_pub.publish(m)

    def compute(self, sample):
        """The command value for one synced sample, or None; see the subclasses."""
        raise NotImplementedError

    def command_message(self, value: float):
        """The command message carrying ``value``; see the subclasses."""
        raise NotImplementedError

    def setpoint_for(self, sample):
        """(value, enabled) in force for a synced sample, or None."""
        if self.lockstep:
            m = sample.secondary.get('setpoint')
            return None if m is None else (m.value, m.enabled)
        return self.setpoints.at(sample.stamp_ns)

    def due(self, t_ns: int) -> bool:
        """Decimation to control_period, on the input stamps."""
        if self.last_update_ns is None:
            return True
        period_ns = int(round(self.controller.parameters['control_period'] * 1e9))
        return t_ns - self.last_update_ns >= period_ns - 1000   # 1 us tolerance

    def run_update(self, sample, compute) -> float | None:
        """Call ``compute(setpoint) -> ControlOutput`` when a setpoint is in force and
        the update is due, publish the controller state, and return the command to send
        for this sample (the new output, the last one, or None before the first)."""
        t_ns = sample.stamp_ns
        sp = self.setpoint_for(sample)
        if sp is None or not sp[1] or not self.due(t_ns):
            return self.last_output
        try:
            out: ControlOutput = compute(sp[0])
        except ValueError as exc:
            self.skipped += 1
            self.health.reject(str(exc))
            self.get_logger().warning(f'{self.loop_name}: input rejected: {exc}',
                                      throttle_duration_sec=1.0)
            return self.last_output
        self.last_update_ns = t_ns
        self.last_output = out.output
        self.updates += 1
        self.health.saturation(t_ns * 1e-9, out.saturated)
        self.publish_state(t_ns, out)
        return out.output

    def skip(self, sample, what: str) -> float | None:
        """An update impossible for lack of an input: warn, keep the last output."""
        self.skipped += 1
        self.get_logger().warning(f'{what} at {sample.stamp_ns * 1e-9:.3f} s: {self.loop_name} '
                                  f'loop not updated ({self.skipped} so far)',
                                  throttle_duration_sec=5.0)
        return self.last_output

    def publish_state(self, t_ns: int, out: ControlOutput):
        m = ControllerState(controller=self.loop_name, setpoint=out.setpoint,
                            measurement=out.measurement, error=out.error, output=out.output,
                            output_unsaturated=out.output_unsaturated,
                            saturated=out.saturated, integral=out.integral,
                            inner_setpoint=out.inner_setpoint, active=True)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        self.state_pub.publish(m)


def make_executor():
    """rclpy's EventsExecutor (several times less overhead per message than the
    SingleThreadedExecutor here), driven by spin_once: in this rclpy its spin() runs no
    callbacks. UTM_AUV_EXECUTOR=single selects the SingleThreadedExecutor."""
    import os

    from rclpy.executors import SingleThreadedExecutor
    if os.environ.get('UTM_AUV_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def run_node(node_factory, args=None):
    """Spin a node until Ctrl-C / SIGTERM; configuration errors exit with code 2."""
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        on_loop = getattr(node, 'on_loop', None)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.02)
            if on_loop is not None:
                on_loop()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        if rclpy.ok():
            raise
        # Ctrl-C / SIGTERM arrived while the node was being built: a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
