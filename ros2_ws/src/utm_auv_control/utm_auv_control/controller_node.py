"""What the three controller nodes share: the ROS shell around one ``loop_runtime``
LoopRuntime (the loop's rules: pairing, decimation, watchdog, plausibility, released
loop, safety stage, setpoints, parameters; see its module docstring, the spec).

The node turns messages into values and back, nothing more:
  inputs      each sensor message -> ``runtime.sample(name, stamp, value, now)`` (the
              subclass's ``input_value``; the stamp from the header, ``now`` the node
              clock: sim time with use_sim_time); Setpoint -> ``runtime.setpoint``;
              std_msgs/UInt8 on ``safety/stage`` (latched, from the mission node's
              supervisor) -> ``runtime.set_stage``
  outputs     each ``loop_runtime.Output``: its events logged, its ControllerState on
              ``control/<loop>/state``, its command (the subclass's message) on the
              command topic, stamped with the output's stamp, never with the wall clock
  clock       ``on_loop`` (called by run_node between executor turns) ->
              ``runtime.tick`` (the safe output while the primary input is missing) and
              ``runtime.diagnostics``
  diagnostics one diagnostic_msgs/DiagnosticStatus '<node>: <loop> loop' on /diagnostics
              per ``loop_runtime.Report`` (every ``diagnostics_period`` s and at every
              watchdog transition; ``health.py`` for the levels)
  parameters  declared from the loop's Params (``utm_auv_common.parameters.declare``:
              range descriptors, start values checked); a run-time set is
              checked in the on-set callback (``runtime.check_parameters``, all or
              nothing, with the reason) and applied in the post-set callback
              (``runtime.set_parameters``), so a refused set changes nothing
  sources     inputs only from the trusted publishers (``trusted_sources``); others are
              reported (an ERROR on /diagnostics) and ignored
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import UInt8
from utm_auv_msgs.msg import ControllerState, Setpoint

from utm_auv_common.diagnostics import diagnostic_array
from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.parameters import Param, by_ros_name, declare
from utm_auv_common.stamps import set_stamp, stamp_ns  # noqa: F401 (stamp_ns: used by the nodes)
from utm_auv_common.node_runtime import run_node  # noqa: F401 (the nodes' main)
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

from .loop_runtime import COMMON_SPECS, LoopRuntime  # noqa: F401 (COMMON_SPECS: the specs)
from .parameters import fixed_at_start
from utm_auv_common.qos import (DIAGNOSTICS_QOS, INPUT_QOS_BEST_EFFORT, SENSOR_QOS,
                                SETPOINT_QOS, STATE_QOS)

NODE_PARAMETERS = {s.name: s for s in (
    Param('topic_namespace', '', 'prefix for all topics; empty = the node namespace'),
    Param('trusted_sources', ['sensors/*=plant', 'setpoint/*=mission', 'safety/stage=mission'],
          "the only publishers whose inputs are used, 'topic=node[|node]' ('*' at the end: "
          "every topic with that prefix; node names relative to the node's namespace unless "
          "they start with '/'; a topic without an entry takes any publisher); others are "
          'reported as an ERROR on /diagnostics and ignored'),
)}
"""Read at start, the same for every loop."""
MAX_INPUT_RATE_HZ = 1000.0
"""Inputs per publisher and topic above this average rate (burst 100) are dropped."""



class ControllerNode(Node):
    """Base class; subclasses give the runtime class, call ``setup``, create
    ``cmd_pub``, subscribe their inputs with ``input_subscription`` and implement
    ``input_value`` / ``input_raw`` / ``command_message``."""

    loop_name = ''

    def __init__(self, node_name: str, runtime_class: type[LoopRuntime], **kwargs):
        super().__init__(node_name, **kwargs)
        specs = runtime_class.parameter_specs()
        # Values given with --ros-args / --params-file go through the same checks
        # (ValueError naming the parameter), then the runtime's checks across them.
        values = declare(self, {**specs, **NODE_PARAMETERS})
        self.core_names = by_ros_name(specs)       # ROS name (unit suffix) -> core name
        self.runtime = runtime_class({name: values[name] for name in specs})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        ns = self.get_parameter('topic_namespace').value.rstrip('/')
        self.prefix = f'{ns}/' if ns else ''
        self.trusted = TrustedSubscriber(self, SourcePolicy(
            trusted_map(self.get_parameter('trusted_sources').value, self.get_namespace()),
            max_rate_hz=MAX_INPUT_RATE_HZ, burst=100.0), self._on_source_report)

    def setup(self, setpoint_topic: str):
        """The subscriptions and publishers common to the loops."""
        best_effort = self.runtime.node_values['best_effort_inputs']
        # Across a lossy link (best_effort_inputs) the setpoints too: the mission sends one
        # per sample, so the next comes within 0.1 s instead of after a repair.
        self.trusted.subscribe(Setpoint, setpoint_topic, self.prefix + setpoint_topic,
                               self._on_setpoint,
                               INPUT_QOS_BEST_EFFORT if best_effort else SETPOINT_QOS)
        self.trusted.subscribe(UInt8, 'safety/stage', self.prefix + 'safety/stage',
                               self._on_stage, SETPOINT_QOS)
        self.state_pub = self.create_publisher(
            ControllerState, self.prefix + f'control/{self.loop_name}/state', STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)

    def topic(self, name: str) -> str:
        return self.prefix + name

    def input_subscription(self, msg_type, name: str, topic: str):
        """Subscribe input ``name`` of the loop: every sample goes to the runtime with
        its value (``input_value``; the raw reading when that is None)."""
        runtime, clock = self.runtime, self.get_clock()
        value_of, raw_of, emit = self.input_value, self.input_raw, self._emit

        def callback(msg):
            stamp = msg.header.stamp
            t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            now_ns = clock.now().nanoseconds
            value = value_of(name, msg)
            if value is None:
                outputs = runtime.sample(name, t_ns, None, now_ns, raw_of(name, msg))
            else:
                outputs = runtime.sample(name, t_ns, value, now_ns)
            if outputs:
                emit(outputs)
        qos = INPUT_QOS_BEST_EFFORT if self.runtime.node_values['best_effort_inputs'] \
            else SENSOR_QOS
        return self.trusted.subscribe(msg_type, topic, self.prefix + topic, callback, qos)

    def input_value(self, name: str, msg):
        """The feedback a sample carries (a float or tuple in the form plausibility.py
        checks, compared for the frozen check), or None when it is not usable (not
        finite, DVL without bottom lock); see the subclasses."""
        raise NotImplementedError

    def input_raw(self, name: str, msg):
        """The reading of a sample whose ``input_value`` is None, in the same form (None
        when there is none, e.g. a DVL without bottom lock); see the subclasses."""
        raise NotImplementedError

    def command_message(self, value: float):
        """The command message carrying ``value``; see the subclasses."""
        raise NotImplementedError

    # -------------------------------------------------------------- outputs
    def _emit(self, outputs):
        """Log, publish state, command and reports of the runtime's outputs."""
        for out in outputs:
            reports = out.reports
            if out.events:
                for e in out.events:
                    self._log((e,))
                    if reports and e.kind in ('tripped', 'recovered'):
                        for report in reports:          # the transition's report
                            self._publish_report(report)
                        reports = ()
            for report in reports:
                self._publish_report(report)
            if out.state is not None:
                self.state_pub.publish(self._state_message(out.state))
            if out.command is not None:
                cmd = self.command_message(out.command)
                set_stamp(cmd.header.stamp, out.stamp_ns)
                self.cmd_pub.publish(cmd)
            if out.periodic is not None:
                self._publish_report(out.periodic)

    def _log(self, events):
        log = self.get_logger()
        for e in events:            # one call site per throttled kind
            if e.kind == 'skipped':
                log.warning(e.text, throttle_duration_sec=5.0)
            elif e.kind == 'rejected':
                log.warning(e.text, throttle_duration_sec=1.0)
            elif e.kind == 'future_stamp':
                log.warning(e.text, throttle_duration_sec=1.0)
            elif e.level == 'error':
                log.error(e.text)
            elif e.level == 'warning':
                log.warning(e.text)
            elif e.level == 'info':
                log.info(e.text)

    def _state_message(self, s) -> ControllerState:
        m = ControllerState(controller=self.loop_name, setpoint=s.setpoint,
                            measurement=s.measurement, error=s.error, output=s.output,
                            output_unsaturated=s.output_unsaturated, saturated=s.saturated,
                            integral=s.integral, inner_setpoint=s.inner_setpoint,
                            sliding_surface=s.sliding_surface, active=s.active)
        set_stamp(m.header.stamp, s.stamp_ns)
        return m

    def _publish_report(self, report):
        self.diag_pub.publish(diagnostic_array(
            report.t_ns, report.level, f'{self.get_name()}: {self.loop_name} loop',
            report.message, report.values, 'utm_auv_control'))

    def publish_diagnostics(self, t_ns: int):
        """One report now (stamped t_ns)."""
        self._publish_report(self.runtime.report(t_ns))

    def on_loop(self):
        """Called by run_node between executor turns: the runtime's clock work (the
        watchdog of a loop whose primary input has stopped, the periodic diagnostics)."""
        now = self.get_clock().now().nanoseconds
        out = self.runtime.tick(now)
        if out is not None:
            self._emit((out,))
        report = self.runtime.diagnostics(now)
        if report is not None:
            self._publish_report(report)

    # --------------------------------------------------------------- inputs
    def _on_setpoint(self, msg: Setpoint):
        outputs = self.runtime.setpoint(stamp_ns(msg), msg.value, msg.enabled,
                                        self.get_clock().now().nanoseconds)
        if outputs:
            self._emit(outputs)

    def _on_stage(self, msg: UInt8):
        events = self.runtime.set_stage(int(msg.data), self.get_clock().now().nanoseconds)
        if events:
            self._log(events)

    def _on_source_report(self, untrusted: bool, text: str):
        """An untrusted publisher (ERROR) or a flood (WARN) on an input, once each."""
        if untrusted:
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        report = self.runtime.note_source(untrusted, text, self.get_clock().now().nanoseconds)
        if report is not None:
            self._publish_report(report)

    # ----------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Check a run-time set, all or nothing (nothing is applied here): the loop's
        parameters by the runtime (type, range, fixed at start, the combination: see
        ``LoopRuntime.check_parameters``), rclpy's use_sim_time fixed at start."""
        runtime = self.runtime
        changes = {}
        for p in params:
            name = self.core_names.get(p.name)
            if name is not None:
                reason = runtime.check_value(name, p.value)
                changes[name] = p.value
            elif self.has_parameter(p.name):
                reason = fixed_at_start(p.name, p.value, self.get_parameter(p.name).value)
            else:
                reason = None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        reason = runtime.check_combination(changes) if changes else None
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list[Parameter]):
        """Apply a set that passed ``_on_set_parameters`` (rclpy has stored it)."""
        changes = {self.core_names[p.name]: p.value for p in params
                   if p.name in self.core_names}
        if changes:
            self.runtime.set_parameters(changes)
            for p in params:
                if p.name in self.core_names:
                    self.get_logger().info(f'{p.name} set to {p.value}')
