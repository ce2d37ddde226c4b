"""Heading controller node: compass heading and gyro yaw rate -> rudder command.

Subscribes sensors/compass (CompassHeading), sensors/gyro (sensor_msgs/Imu, FLU:
the NED/FRD yaw rate is r = -angular_velocity.z), setpoint/heading (Setpoint, rad
clockwise from north). Publishes cmd/rudder (FinCommand, rad) and
control/heading/state. One update per compass sample paired with the gyro sample of
the same stamp (within sync_slop), stamped with that stamp. The loop itself is
``loop_runtime.HeadingLoop``; this node only converts the messages.
"""
import math
import sys

from sensor_msgs.msg import Imu
from utm_auv_msgs.msg import CompassHeading, FinCommand

from .controller_node import ControllerNode, run_node
from .loop_runtime import HEADING_SPECS, HeadingLoop  # noqa: F401 (HEADING_SPECS: the specs)
from utm_auv_common.qos import COMMAND_QOS


class HeadingNode(ControllerNode):
    loop_name = HeadingLoop.name

    def __init__(self, **kwargs):
        super().__init__('heading_controller', HeadingLoop, **kwargs)
        self.setup('setpoint/heading')
        self.cmd_pub = self.create_publisher(FinCommand, self.topic('cmd/rudder'), COMMAND_QOS)
        self.input_subscription(CompassHeading, 'compass', 'sensors/compass')
        self.input_subscription(Imu, 'gyro', 'sensors/gyro')

    def input_value(self, name, m):
        if name == 'compass':
            return m.heading if math.isfinite(m.heading) else None
        v = m.angular_velocity
        return (v.x, v.y, v.z) if math.isfinite(v.z) else None

    def input_raw(self, name, m):
        if name == 'compass':
            return m.heading
        v = m.angular_velocity
        return v.x, v.y, v.z

    def command_message(self, value):
        return FinCommand(angle=value)


def main(args=None):
    return run_node(HeadingNode, args)


if __name__ == '__main__':
    sys.exit(main())
