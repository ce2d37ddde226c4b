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

Plausibility (``plausibility.py``): every sensor sample is checked against its physical
range and its largest rate of change. An implausible sample is rejected like a stale one
(it does not feed the watchdog, the loop keeps its last output for it) and reported once
per episode (a WARN on /diagnostics via ``Health.reject``, one log line).

Released loop (``Setpoint.enabled`` false): the loop sends ``NEUTRAL_OUTPUT`` (0: rudder
and stern plane centred, propeller stopped) on every sample, resets its controller and
publishes ControllerState.active = false; stale inputs still give the safe output.

Safety stage (std_msgs/UInt8 on ``safety/stage``, latched, from the mission node's
supervisor; ``supervisor.STAGE_NAMES``): from stage 2 the loop flies a controller with
its module's ``ABORT_GAINS``; in stage 3 it sends a fixed output (propeller 0, rudder
and stern plane their safe_output), also in place of the safe output. The stage takes
effect at the first sample after it arrives.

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
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import UInt8
from utm_auv_msgs.msg import ControllerState, Setpoint

from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.node_runtime import run_node  # noqa: F401 (the nodes' main)
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

from .health import Health
from .input_sync import StampSync
from .parameters import (ControlOutput, ParamSpec, declaration_error, fixed_at_start,
                         safe_output_direction, validate, watchdog_timing)
from .plausibility import Limits, Plausibility
from utm_auv_common.qos import (DIAGNOSTICS_QOS, INPUT_QOS_BEST_EFFORT, SENSOR_QOS,
                                SETPOINT_QOS, STATE_QOS)
from .supervisor import STAGE_NAMES, LoopStage
from .watchdog import LoopGuard

NODE_PARAMETERS = {
    'topic_namespace': ('', 'prefix for all topics; empty = the node namespace'),
    'trusted_sources': (['sensors/*=plant', 'setpoint/*=mission', 'safety/stage=mission'],
                        "the only publishers whose inputs are used, 'topic=node[|node]' "
                        "('*' at the end: every topic with that prefix; node names relative "
                        "to the node's namespace unless they start with '/'; a topic without "
                        'an entry takes any publisher); others are reported as an ERROR on '
                        '/diagnostics and ignored'),
}
MAX_INPUT_RATE_HZ = 1000.0
"""Inputs per publisher and topic above this average rate (burst 100) are dropped."""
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
        declared = [(name, spec.default, _descriptor(spec))
                    for name, spec in {**self.specs, **self.node_specs}.items()]
        declared += [(name, default, ParameterDescriptor(description=description,
                                                         read_only=True))
                     for name, (default, description) in NODE_PARAMETERS.items()]
        for name, default, descriptor in declared:
            try:
                self.declare_parameter(name, default, descriptor)
            except ParameterException as exc:     # e.g. -p kp:=fast (a string)
                raise declaration_error(name, exc) from exc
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
        reason = self._cross_check(self.controller.parameters, self.node_values)
        if reason:
            raise ValueError(reason)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        ns = self.get_parameter('topic_namespace').value.rstrip('/')
        self.prefix = f'{ns}/' if ns else ''
        self.trusted = TrustedSubscriber(self, SourcePolicy(
            trusted_map(self.get_parameter('trusted_sources').value, self.get_namespace()),
            max_rate_hz=MAX_INPUT_RATE_HZ, burst=100.0), self._on_source_report)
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
                               self.node_values['frozen_timeout'],
                               Plausibility(self.plausibility_limits()))
        self.implausible_msgs = {}          # id -> rejected message (held: ids stay unique)
        self.released = False
        self.loop_stage = LoopStage(self.controller, self.stage3_output())
        # Across a lossy link (best_effort_inputs) the setpoints too: the mission sends one
        # per sample, so the next comes within 0.1 s instead of after a repair.
        self.trusted.subscribe(Setpoint, setpoint_topic, self.prefix + setpoint_topic,
                               self._on_setpoint,
                               INPUT_QOS_BEST_EFFORT if self.node_values['best_effort_inputs']
                               else SETPOINT_QOS)
        self.trusted.subscribe(UInt8, 'safety/stage', self.prefix + 'safety/stage',
                               self._on_stage, SETPOINT_QOS)
        self.state_pub = self.create_publisher(
            ControllerState, self.prefix + f'control/{self.loop_name}/state', STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)

    def output_limit(self, params=None) -> float:
        """The largest |command| the loop sends (its saturation), in the output unit, for
        the controller parameters ``params`` (default: those in force)."""
        raise NotImplementedError

    SETPOINT_RANGE = (-math.inf, math.inf)
    """Setpoints outside this range (the loop's unit) are rejected; see the subclasses
    (and ``setpoint_range``)."""
    NEUTRAL_OUTPUT = 0.0
    """The command of a released loop (Setpoint.enabled false): rudder and stern plane
    centred, propeller stopped."""
    IMPLAUSIBLE_HELD = 512
    """Rejected messages remembered (more than the pairing buffers hold)."""

    def setpoint_range(self) -> tuple:
        """(low, high) of the accepted setpoints, in the loop's unit."""
        return self.SETPOINT_RANGE

    def plausibility_limits(self) -> Limits:
        """The plausibility limits of this loop's inputs (see plausibility.py)."""
        return Limits()

    def stage3_output(self) -> float:
        """The fixed command of safety stage 3 (the speed loop: 0, propeller stopped)."""
        return float(self.node_values['safe_output'])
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
                verdict = self.guard.feed(name, now_ns * 1e-9, value, stamp=t_ns * 1e-9)
                if not verdict.ok:
                    self._note_implausible(msg, verdict)
            if primary:
                self.last_primary_ns = now_ns
                self.process(self.sync.add_primary(t_ns, msg))
            else:
                self.process(self.sync.add_secondary(name, t_ns, msg))
        return self.sensor_subscription(msg_type, topic, callback)

    def input_value(self, name: str, msg):
        """The feedback a sample carries (a float or tuple in the form plausibility.py
        checks, compared for the frozen check), or None when it is not usable (not
        finite, DVL without bottom lock); see the subclasses."""
        raise NotImplementedError

    def _note_implausible(self, msg, verdict):
        """Remember a rejected sample (so the update does not use it); report the first
        of an episode."""
        self.implausible_msgs[id(msg)] = msg
        while len(self.implausible_msgs) > self.IMPLAUSIBLE_HELD:
            del self.implausible_msgs[next(iter(self.implausible_msgs))]
        if verdict.first:
            reason = (f'{self.loop_name} loop: {verdict.reason} '
                      f'(stamp {stamp_ns(msg) * 1e-9:.3f} s)')
            self.health.reject(reason)
            self.get_logger().warning(reason + ': rejected until plausible again')

    def implausible(self, sample) -> bool:
        """True when a sensor sample of the synced sample was rejected as implausible."""
        return any(self.implausible_msgs.get(id(m)) is m
                   for m in (sample.primary, *sample.secondary.values()) if m is not None)

    def topic(self, name: str) -> str:
        return self.prefix + name

    def sensor_subscription(self, msg_type, name: str, callback):
        qos = INPUT_QOS_BEST_EFFORT if self.node_values['best_effort_inputs'] else SENSOR_QOS
        return self.trusted.subscribe(msg_type, name, self.prefix + name, callback, qos)

    def _on_source_report(self, untrusted: bool, text: str):
        """An untrusted publisher (ERROR) or a flood (WARN) on an input, once each."""
        if untrusted:
            self.health.intrusion(text)
            self.get_logger().error(text)
        else:
            self.health.reject(text)
            self.get_logger().warning(text)
        now = self.get_clock().now().nanoseconds
        if now > 0 and not self.lockstep:
            self.publish_diagnostics(now)

    # ------------------------------------------------------------ parameters
    def _cross_check(self, controller_values: dict, node_values: dict) -> str | None:
        """Why a whole set of values is refused although each is in range, or None:
        the safe output pointing the wrong way (parameters.safe_output_direction), a
        control period too long for the input timeout (parameters.watchdog_timing)."""
        return (safe_output_direction(self.loop_name, node_values['safe_output'])
                or watchdog_timing(controller_values['control_period'],
                                   node_values['input_timeout']))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Run-time sets, all or nothing. Refused with the reason: a value of the wrong
        type, NaN/inf or out of range (parameters.validate); any change of a parameter
        read only at start (parameters.FIXED_AT_START: rclpy's use_sim_time, lockstep,
        best_effort_inputs); a combination that would blind the watchdog or misdirect
        the safe output (_cross_check, the safe output within the output limit)."""
        for p in params:
            if p.name in self.specs or p.name in self.node_specs:
                specs = self.specs if p.name in self.specs else self.node_specs
                reason = validate(specs, p.name, p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            if self.has_parameter(p.name):
                reason = fixed_at_start(p.name, p.value, self.get_parameter(p.name).value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        # The safe output must stay within the output limit, whichever of them changes.
        prospective = dict(self.controller.parameters)
        prospective.update({p.name: p.value for p in params if p.name in self.specs})
        node_prospective = dict(self.node_values)
        node_prospective.update({p.name: p.value for p in params if p.name in self.node_specs})
        safe = node_prospective['safe_output']
        limit = self.output_limit(prospective)
        if abs(safe) > limit:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(p.name for p in params)}: safe_output {safe!r} would be '
                f'beyond the output limit +-{limit:g} (lower safe_output first)'))
        reason = self._cross_check(prospective, node_prospective)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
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
                elif p.name == 'sync_slop' and hasattr(self, 'sync'):
                    self.sync.slop_ns = int(round(float(p.value) * 1e9))
            else:
                continue
            self.get_logger().info(f'{p.name} set to {p.value}')
        return SetParametersResult(successful=True)

    # -------------------------------------------------------------- inputs
    def _on_setpoint(self, msg: Setpoint):
        low, high = self.setpoint_range()
        if not math.isfinite(msg.value) or not low <= msg.value <= high:
            reason = (f'{self.loop_name} setpoint {msg.value!r} is not finite or outside '
                      f'[{low:g}, {high:g}]: rejected')
            self.health.reject(reason)
            self.get_logger().warning(reason)
            return
        self.setpoints.add(stamp_ns(msg), msg.value, msg.enabled)
        if self.lockstep:
            self.process(self.sync.add_secondary('setpoint', stamp_ns(msg), msg))

    def _on_stage(self, msg: UInt8):
        stage = int(msg.data)
        if stage >= len(STAGE_NAMES):
            reason = f'{self.loop_name}: safety stage {stage} unknown (0 to ' \
                     f'{len(STAGE_NAMES) - 1}): rejected'
            self.health.reject(reason)
            self.get_logger().warning(reason)
            return
        if stage == self.loop_stage.stage:
            return
        self.loop_stage.stage3_output = self.stage3_output()
        changed = self.loop_stage.set_stage(stage)
        if changed and self.loop_stage.controller is self.loop_stage.normal:
            # Back to the own gains: as the parameters are now (a set made in stage 2
            # acted on the abort controller).
            for name in self.specs:
                value = self.get_parameter(name).value
                if value != self.loop_stage.normal.parameters[name]:
                    self.loop_stage.normal.set_parameter(name, value)
        self.controller = self.loop_stage.controller
        fixed = self.loop_stage.fixed_output
        self.guard.safe_output = self.node_values['safe_output'] if fixed is None else fixed
        if fixed is not None:
            self.last_output = fixed
            what = f'fixed output {fixed:g}'
        elif self.controller is not self.loop_stage.normal:
            what = 'abort gains ' + ', '.join(
                f'{k} {v:g}' for k, v in self.controller.parameters.items()
                if k in type(self.controller).ABORT_GAINS)
        else:
            what = 'own gains'
        if changed:
            self.last_update_ns = None
        self.get_logger().warning(f'{self.loop_name} loop: safety stage {stage} '
                                  f'({STAGE_NAMES[stage]}): {what}')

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
        if self.loop_stage.fixed_output is not None:
            self.publish_passive_state(t_ns, math.nan if sp is None else sp[0],
                                       self.loop_stage.fixed_output)
            return self.loop_stage.fixed_output
        if sp is not None and not sp[1]:
            return self.release(t_ns, sp[0])
        if self.released:
            self.released = False
            self.get_logger().info(f'{self.loop_name} loop enabled again at {t_ns * 1e-9:.3f} s')
        if self.implausible(sample):
            self.skipped += 1
            return self.last_output
        if sp is None or not self.due(t_ns):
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

    def release(self, t_ns: int, setpoint: float) -> float:
        """A released loop (setpoint not enabled): the neutral output, controller reset."""
        if not self.released:
            self.released = True
            self.controller.reset()
            self.last_update_ns = None
            self.get_logger().info(f'{self.loop_name} loop released at {t_ns * 1e-9:.3f} s: '
                                   f'neutral output {self.NEUTRAL_OUTPUT:g}')
        self.last_output = self.NEUTRAL_OUTPUT
        self.publish_passive_state(t_ns, setpoint, self.NEUTRAL_OUTPUT)
        return self.NEUTRAL_OUTPUT

    def publish_passive_state(self, t_ns: int, setpoint: float, output: float):
        """ControllerState of a sample the controller did not compute (released loop,
        safety stage 3): active false, the fixed output."""
        m = ControllerState(controller=self.loop_name, setpoint=setpoint, measurement=math.nan,
                            error=math.nan, output=output, output_unsaturated=output,
                            saturated=False, integral=0.0, inner_setpoint=math.nan,
                            active=False)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        self.state_pub.publish(m)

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
