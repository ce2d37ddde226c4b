"""Guidance node: between the mission node and the heading and depth loops.

A thin ROS shell around ``guidance_runtime.GuidanceRuntime``. Reads the waypoint legs of
``mission_file`` (``waypoints.load_routes``; the mission node validates the whole file)
before creating any publisher.

Subscribes sensors/compass, sensors/dvl, sensors/pressure, sensors/inclinometer (dead
reckoning; from the plant or the sensor drivers, ``trusted_sources``), navigation/fix
(geometry_msgs/PointStamped: x north, y east, m, in the mission's local frame: an
external position fix such as a USBL or a GPS at the surface), and the mission node's
mission/setpoint/heading, mission/setpoint/depth (Setpoint: the mission node's
setpoint/heading and setpoint/depth remapped there) and mission/status. Once the three
mission messages of one stamp are in, publishes setpoint/heading and setpoint/depth
(Setpoint, latched, that stamp: the LOS heading and, in an altitude leg, the depth
during a waypoint leg, the mission's values otherwise) and guidance/state
(utm_auv_msgs/GuidanceState). The mission node takes guidance/state for the end of a
waypoint leg (route_complete).
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, GuidanceState, Inclinometer,
                              MissionStatus, Setpoint)

from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.node_runtime import run_node
from utm_auv_common.parameters import Param, declare
from utm_auv_common.qos import STATE_QOS, SENSOR_QOS, SETPOINT_QOS
from utm_auv_common.stamps import set_stamp, stamp_ns
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

from .guidance_runtime import PARAMETERS as RUNTIME_PARAMETERS
from .guidance_runtime import GuidanceConfig, GuidanceRuntime
from .waypoints import WaypointError, load_routes

NODE_PARAMETERS = {s.name: s for s in (
    Param('mission_file', '', 'the mission YAML whose waypoint legs are flown'),
    Param('trusted_sources', ('sensors/*=plant', 'mission/*=mission',
                              'navigation/fix=position_fix'),
          "the only publishers whose messages are used, 'topic=node[|node]'"),
)}
PARAMETERS = {**NODE_PARAMETERS, **RUNTIME_PARAMETERS}
MAX_INPUT_RATE_HZ = 200.0


class GuidanceNode(Node):
    def __init__(self, **kwargs):
        super().__init__('guidance', **kwargs)
        values = declare(self, PARAMETERS)
        if not values['mission_file']:
            raise ValueError('mission_file: give the mission file (its waypoint legs)')
        routes = load_routes(values['mission_file'])
        self.config = GuidanceConfig.from_parameters(values)
        self.runtime = GuidanceRuntime(routes, self.config)
        self.pubs = {n: self.create_publisher(Setpoint, f'setpoint/{n}', SETPOINT_QOS)
                     for n in ('heading', 'depth')}
        self.state_pub = self.create_publisher(GuidanceState, 'guidance/state', STATE_QOS)
        self.trusted = TrustedSubscriber(self, SourcePolicy(
            trusted_map(values['trusted_sources'], self.get_namespace()),
            max_rate_hz=MAX_INPUT_RATE_HZ, burst=100.0), self._on_source_report)
        self.enabled = {}

        def sensor(msg_type, topic, name, value_of):
            self.trusted.subscribe(msg_type, topic, topic, lambda m: self.runtime.sample(
                name, stamp_ns(m), value_of(m)), SENSOR_QOS)
        sensor(CompassHeading, 'sensors/compass', 'compass', lambda m: m.heading)
        sensor(DvlVelocity, 'sensors/dvl', 'dvl', lambda m: (
            m.velocity.x, m.velocity.y, m.velocity.z, m.altitude) if m.bottom_lock else None)
        sensor(FluidPressure, 'sensors/pressure', 'pressure', lambda m: m.fluid_pressure)
        sensor(Inclinometer, 'sensors/inclinometer', 'inclinometer', lambda m: (m.pitch, m.roll))
        sensor(PointStamped, 'navigation/fix', 'fix', lambda m: (m.point.x, m.point.y))
        for loop in ('heading', 'depth'):
            self.trusted.subscribe(Setpoint, f'mission/setpoint/{loop}',
                                   f'mission/setpoint/{loop}',
                                   lambda m, loop=loop: self._mission(loop, m), SETPOINT_QOS)
        self.trusted.subscribe(MissionStatus, 'mission/status', 'mission/status',
                               lambda m: self._publish(self.runtime.mission_input(
                                   'status', stamp_ns(m),
                                   (m.leg_index, m.state == MissionStatus.STATE_RUNNING))),
                               SETPOINT_QOS)
        self.get_logger().info(f"guidance ({self.config.law}) for {values['mission_file']}: "
                               f'{len(routes)} waypoint legs')

    def _mission(self, loop: str, m: Setpoint):
        self.enabled[loop] = m.enabled
        self._publish(self.runtime.mission_input(loop, stamp_ns(m), m.value))

    def _on_source_report(self, untrusted: bool, text: str):
        (self.get_logger().error if untrusted else self.get_logger().warning)(text)

    def _publish(self, out):
        if out is None:
            return
        for loop, value in (('heading', out.heading), ('depth', out.depth)):
            msg = Setpoint(value=float(value), enabled=self.enabled.get(loop, True))
            set_stamp(msg.header.stamp, out.stamp_ns)
            self.pubs[loop].publish(msg)
        s = GuidanceState(
            active=out.active, leg_index=out.leg_index, segment_index=out.segment,
            segment_count=out.segment_count, route_complete=out.complete,
            law=self.config.law, cross_track_error=out.cross_track,
            along_track_error=out.along_track, segment_length=out.segment_length,
            integral_state=out.integral, heading_setpoint=out.heading,
            depth_setpoint=out.depth, previous_waypoint_north=out.previous[0],
            previous_waypoint_east=out.previous[1], waypoint_north=out.target[0],
            waypoint_east=out.target[1], position_north=out.north, position_east=out.east,
            position_depth=out.position_depth, distance_travelled=out.distance_m,
            unaided_time=out.unaided_s, fixes=out.fixes)
        set_stamp(s.header.stamp, out.stamp_ns)
        self.state_pub.publish(s)


def main(args=None):
    return run_node(GuidanceNode, args, error_types=(WaypointError,))


if __name__ == '__main__':
    sys.exit(main())
