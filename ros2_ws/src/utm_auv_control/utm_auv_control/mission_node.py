"""Mission node: flies a YAML mission by publishing the three setpoints, leg by leg.

A thin ROS shell around ``mission_runtime.MissionRuntime`` (which holds the behaviour
described here, on plain values): subscriptions turn messages into runtime samples, the
services call it, and what it returns is published.

Reads the mission file before creating any publisher: a file that does not parse or
validate stops the node with one error naming the file, the leg and the field, and
nothing is published.

Subscribes sensors/pressure (the mission clock: one update per sample, on its stamp),
sensors/compass and sensors/dvl (paired with the pressure sample by stamp, within
sync_slop, for 'reached' end conditions), so results do not depend on arrival order.
Publishes setpoint/speed, setpoint/heading, setpoint/depth (Setpoint, latched) and
mission/status (MissionStatus, latched), all on every update, stamped with the
pressure sample's stamp.

Safety supervisor (``supervisor.py``): the node also subscribes sensors/inclinometer,
sensors/gyro, sensors/propeller and cmd/propeller and checks the envelope (max_depth,
min_altitude with DVL bottom lock, max_pitch, max_roll, max_mission_time, max_sensor_age
of every supervised sensor, min_speed, the propeller following its command) on every
update, and the sensor ages also once per ``check_period`` of node clock (so a lost
pressure sensor, the mission clock, is still noticed). A violation, or a call of the
service mission/abort (std_srvs/Trigger), aborts the mission: MissionStatus state
ABORTED with the reason in ``message`` (recorded in the bag like every status), an ERROR
on /diagnostics, and the abort setpoints from then on (``abort_action``: 'surface'
climbs to 0 m at about ``abort_pitch`` at ``abort_speed``; 'surface_now' steps the
depth setpoint to 0), published on every update and every check_period.

Waypoint legs: with any in the mission, the node also subscribes guidance/state
(utm_auv_msgs/GuidanceState, from the guidance node: 'guidance/state=guidance' unless
trusted_sources names it); a state with route_complete ends that waypoint leg at the
next update (``MissionRuntime.route_complete``).

Operator control: operator/speed, operator/heading, operator/depth (Setpoint, RELIABLE
TRANSIENT_LOCAL, ``qos.OPERATOR_QOS``), taken only from the nodes in ``operator_sources``
(default: ``/operator``, the node ``ros2 topic pub -n operator`` creates). ``enabled: true`` takes
that loop over (its setpoint is the operator's value from the next update, the leg is
paused), ``enabled: false`` hands it back; the stamp is not used (the setpoints are
published stamped with the pressure samples, as always). The status lists the loops
under operator control (MissionStatus.operator_loops); see mission_runtime.py.

The supervisor's sensor feed goes through a ``Plausibility`` (plausibility.py): an
implausible sample is not fresh and its value is not used (reported once per episode:
a log line and a WARN on /diagnostics). A mission file with a depth setpoint outside
[min_depth, max_depth] is refused like any invalid file (``mission.check_depth_limits``).
After an abort the supervisor keeps watching (``Supervisor.watch_abort``) and escalates
a diverging abort: the stage (supervisor.STAGE_NAMES: 0 mission, 1 abort, 2 abort gains,
3 safe actuators) is published on safety/stage (std_msgs/UInt8, latched), where the
controllers take it; each stage change is in MissionStatus.message, the log and an
ERROR on /diagnostics.

Parameters: ``PARAMETERS`` (the runtime's, ``mission_runtime.PARAMETERS``, and the node's
own), each typed with its range and unit in the descriptor; the defaults are also in
``config/mission.yaml`` (a test keeps it equal). A start-up value that is refused stops
the node with the reason. ``mission_runtime.RUNTIME_SETTABLE`` may be set at run time:
checked on set (range, type, cross-checks: check_period <= max_sensor_age / 2), applied
after the set; all others are read-only, and use_sim_time may not change.
"""

from __future__ import annotations

import sys
import uuid

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, Imu
from std_msgs.msg import UInt8
from std_srvs.srv import Trigger
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, GuidanceState, Inclinometer,
                              MissionStatus, PropellerCommand, PropellerSpeed, Setpoint)

from utm_auv_common.stamps import set_stamp, stamp_ns
from utm_auv_common.diagnostics import diagnostic_array
from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.node_runtime import run_node
from utm_auv_common.parameters import Param, by_ros_name, declare
from utm_auv_common.qos import DIAGNOSTICS_QOS, OPERATOR_QOS, SENSOR_QOS, SETPOINT_QOS
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

from .controller_node import MAX_INPUT_RATE_HZ
from .mission import DEFAULT_MISSION, load_mission
from .mission_runtime import (OPERATOR_LOOPS, PARAMETERS as RUNTIME_PARAMETERS,
                              RUNTIME_SETTABLE, DiagnosticsOut, Event, MissionRuntime,
                              RuntimeConfig, SetpointsOut, StageOut, StatusOut,
                              check_parameters)
from .parameters import fixed_at_start

NODE_PARAMETERS = {s.name: s for s in (
    Param('mission_file', '',
          'mission YAML; empty = the design study mission (missions/paper.yaml)'),
    Param('topic_namespace', '', 'prefix for all topics; empty = the node namespace'),
    Param('run_id', '',
          "the run this mission belongs to, in every MissionStatus "
          "(run_mission.py sets it); '' = a random one", max_length=64),
    Param('trusted_sources', ('sensors/*=plant', 'cmd/propeller=speed_controller'),
          "the only publishers whose messages the supervisor uses, 'topic=node[|node]' "
          "(as the controllers' trusted_sources)"),
    Param('operator_sources', ('/operator',),
          "the nodes whose operator/<loop> setpoints are taken (names relative to the "
          "node's namespace unless they start with '/'; e.g. ros2 topic pub -n operator); "
          "empty = no operator control (the topics are not subscribed)", type='str_array'),
)}
PARAMETERS = {**NODE_PARAMETERS, **RUNTIME_PARAMETERS}
CORE_NAMES = by_ros_name(PARAMETERS)
"""ROS name (with the unit suffix) -> core name."""
"""Every parameter of the mission node: name -> Param."""



def _stamped(msg, t_ns: int):
    set_stamp(msg.header.stamp, t_ns)
    return msg


class MissionNode(Node):
    def __init__(self, **kwargs):
        super().__init__('mission', **kwargs)
        values = self._declare_parameters()
        path = values['mission_file'] or str(DEFAULT_MISSION)
        mission = load_mission(path)               # MissionError: nothing published yet
        self.runtime = MissionRuntime(mission, RuntimeConfig.from_parameters(values))
        self.run_id = values['run_id'] or uuid.uuid4().hex[:12]
        self.add_on_set_parameters_callback(self._check_set)
        self.add_post_set_parameters_callback(self._apply_set)
        ns = values['topic_namespace'].rstrip('/')
        prefix = f'{ns}/' if ns else ''
        self.setpoint_pubs = {name: self.create_publisher(Setpoint, f'{prefix}setpoint/{name}',
                                                          SETPOINT_QOS)
                              for name in ('speed', 'heading', 'depth')}
        self.status_pub = self.create_publisher(MissionStatus, prefix + 'mission/status',
                                                SETPOINT_QOS)
        self.stage_pub = self.create_publisher(UInt8, prefix + 'safety/stage', SETPOINT_QOS)
        self.stage_pub.publish(UInt8(data=self.runtime.stage))
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        operators = [n for n in values['operator_sources'] if n.strip()]
        trusted = list(values['trusted_sources'])
        if operators:       # never 'any publisher': the operator topics have their entry
            trusted.append('operator/*=' + '|'.join(operators))
        guided = any(leg.route is not None for leg in mission.legs)
        if guided and not any(str(t).startswith('guidance/') for t in trusted):
            trusted.append('guidance/state=guidance')
        self.trusted = TrustedSubscriber(self, SourcePolicy(
            trusted_map(trusted, self.get_namespace()),
            max_rate_hz=MAX_INPUT_RATE_HZ, burst=100.0), self._on_source_report)

        def sub(msg_type, topic, name, value_of):
            self.trusted.subscribe(msg_type, topic, prefix + topic, lambda m: self.publish(
                self.runtime.sample(name, stamp_ns(m), value_of(m), self._now())), SENSOR_QOS)
        sub(FluidPressure, 'sensors/pressure', 'pressure', lambda m: m.fluid_pressure)
        sub(CompassHeading, 'sensors/compass', 'compass', lambda m: m.heading)
        sub(DvlVelocity, 'sensors/dvl', 'dvl', lambda m: (
            m.velocity.x, m.velocity.y, m.velocity.z, m.altitude) if m.bottom_lock else None)
        sub(Inclinometer, 'sensors/inclinometer', 'inclinometer', lambda m: (m.pitch, m.roll))
        sub(Imu, 'sensors/gyro', 'gyro', lambda m: (
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z))
        sub(PropellerSpeed, 'sensors/propeller', 'propeller', lambda m: m.angular_velocity)
        sub(PropellerCommand, 'cmd/propeller', 'propeller_command',
            lambda m: m.angular_velocity)
        if guided:          # a waypoint leg ends when the guidance reports its route done
            self.trusted.subscribe(GuidanceState, 'guidance/state', prefix + 'guidance/state',
                                   self._on_guidance, SENSOR_QOS)
        for loop in OPERATOR_LOOPS if operators else ():
            self.trusted.subscribe(
                Setpoint, f'operator/{loop}', f'{prefix}operator/{loop}',
                lambda m, loop=loop: self.publish(self.runtime.operator(
                    loop, m.value, m.enabled, self._now())), OPERATOR_QOS)
        self.create_service(Trigger, prefix + 'mission/abort', self._on_abort_request)
        self.create_service(Trigger, prefix + 'mission/start', self._on_start_request)
        self.get_logger().info(f"mission '{mission.name}' from {path}: "
                               f'{len(mission.legs)} legs')

    # ------------------------------------------------------------ parameters
    def _declare_parameters(self) -> dict:
        """Declare every parameter (typed, range, read-only unless RUNTIME_SETTABLE), check
        the start-up values each and as a set (ValueError with the reason)."""
        values = declare(self, PARAMETERS)
        reason = check_parameters(values, PARAMETERS)
        if reason:
            raise ValueError(reason)
        return values

    def _check_set(self, params) -> SetParametersResult:
        """Run-time sets: only RUNTIME_SETTABLE ones (rclpy refuses the read-only ones
        before this), checked with the values in force; use_sim_time may be set only to
        the value it has."""
        changes = {}
        for p in params:
            name = CORE_NAMES.get(p.name)
            if name in RUNTIME_SETTABLE:
                changes[name] = p.value
            elif name is not None:
                return SetParametersResult(successful=False, reason=(
                    f'parameter {p.name} cannot change at run time: it is read at start'))
            elif self.has_parameter(p.name):
                reason = fixed_at_start(p.name, p.value, self.get_parameter(p.name).value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        reason = self.runtime.check_change(changes) if changes else None
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def _apply_set(self, params) -> None:
        settable = [p for p in params if CORE_NAMES.get(p.name) in RUNTIME_SETTABLE]
        if settable:
            self.runtime.apply({CORE_NAMES[p.name]: p.value for p in settable})
            for p in settable:
                self.get_logger().info(f'{p.name} set to {p.value}')

    # ------------------------------------------------------------ inputs
    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_abort_request(self, request, response):
        out = self.runtime.abort(self._now(), 'abort requested (mission/abort service)')
        self.publish(out)
        response.success, response.message = out.result.success, out.result.message
        return response

    def _on_start_request(self, request, response):
        out = self.runtime.start(self._now())
        self.publish(out)
        response.success, response.message = out.result.success, out.result.message
        return response

    def _on_guidance(self, m: GuidanceState):
        if m.active and m.route_complete:
            self.runtime.route_complete(m.leg_index)

    def _on_source_report(self, untrusted: bool, text: str):
        """An untrusted publisher (ERROR) or a flood (WARN) on a supervised topic."""
        self.publish(self.runtime.source_report(untrusted, text, self._now()))

    def on_loop(self):
        """Between executor turns (run_node): the runtime's checks on the node clock."""
        self.publish(self.runtime.check(self._now()))

    # ------------------------------------------------------------ outputs
    def publish_diagnostics(self, t_ns: int):
        """One /diagnostics report now (see MissionRuntime.diagnostics)."""
        self._publish_diagnostics(self.runtime.diagnostics(t_ns))

    def publish(self, out):
        """Publish what the runtime returned, in its order; log its events."""
        for item in out:
            if isinstance(item, SetpointsOut):
                for name in ('speed', 'heading', 'depth'):
                    self.setpoint_pubs[name].publish(_stamped(Setpoint(
                        value=getattr(item, name), enabled=item.enabled_for(name)), item.stamp_ns))
            elif isinstance(item, StatusOut):
                self.status_pub.publish(_stamped(MissionStatus(
                    state=item.state_code, state_name=item.state, leg_index=item.leg_index,
                    leg_count=item.leg_count, leg_name=item.leg_name,
                    time_in_leg=item.time_in_leg, mission_time=item.mission_time,
                    message=item.message, surfaced=item.surfaced, run_id=self.run_id,
                    operator_loops=list(item.operator_loops)),
                    item.stamp_ns))
            elif isinstance(item, StageOut):
                self.stage_pub.publish(UInt8(data=item.stage))
            elif isinstance(item, DiagnosticsOut):
                self._publish_diagnostics(item)
            elif isinstance(item, Event):
                self._log(item)

    def _log(self, event: Event):
        # One call site per severity: rclpy refuses a call site whose severity changes.
        if event.level == 'error':
            self.get_logger().error(event.text)
        elif event.level == 'warning':
            self.get_logger().warning(event.text)
        else:
            self.get_logger().info(event.text)

    def _publish_diagnostics(self, d: DiagnosticsOut):
        self.diag_pub.publish(diagnostic_array(
            d.stamp_ns, d.level, f'{self.get_name()}: supervisor', d.message, d.values,
            'utm_auv_control'))



def main(args=None):
    return run_node(MissionNode, args)


if __name__ == '__main__':
    sys.exit(main())
