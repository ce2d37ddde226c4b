"""Heading controller node: compass heading and gyro yaw rate -> rudder command.

Subscribes sensors/compass (CompassHeading), sensors/gyro (sensor_msgs/Imu, FLU:
the NED/FRD yaw rate is r = -angular_velocity.z), setpoint/heading (Setpoint, rad
clockwise from north). Publishes cmd/rudder (FinCommand, rad) and
control/heading/state. One update per compass sample paired with the gyro sample of
the same stamp (within sync_slop), stamped with that stamp.
"""
import math
import sys

from sensor_msgs.msg import Imu
from utm_auv_msgs.msg import CompassHeading, FinCommand

from .controller_node import ControllerNode, run_node
from .heading_controller import HeadingController
from .parameters import ParamSpec
from utm_auv_common.qos import COMMAND_QOS

SAFE_OUTPUT = ParamSpec('safe_output', 0.0, -math.pi / 2, math.pi / 2, 'rad',
                        'rudder command while the compass or gyro is stale (0 = neutral); '
                        'within +-max_rudder')
HEADING_SPECS = (SAFE_OUTPUT,)


class HeadingNode(ControllerNode):
    loop_name = 'heading'

    def __init__(self, **kwargs):
        super().__init__('heading_controller', HeadingController(), HEADING_SPECS, **kwargs)
        self.setup('setpoint/heading', ('gyro',), 'compass')
        self.cmd_pub = self.create_publisher(FinCommand, self.topic('cmd/rudder'), COMMAND_QOS)
        self.input_subscription(CompassHeading, 'compass', 'sensors/compass', primary=True)
        self.input_subscription(Imu, 'gyro', 'sensors/gyro')

    SETPOINT_RANGE = (-4 * math.pi, 4 * math.pi)    # rad

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_rudder']

    def input_value(self, name, m):
        if name == 'compass':
            return m.heading if math.isfinite(m.heading) else None
        v = m.angular_velocity
        return (v.x, v.y, v.z) if math.isfinite(v.z) else None

    def compute(self, s):
        gyro = s.secondary['gyro']
        if gyro is None:
            return self.skip(s, 'no gyro sample within sync_slop of the compass sample')
        r = -gyro.angular_velocity.z
        return self.run_update(s, lambda sp: self.controller.update(
            s.stamp_ns * 1e-9, sp, s.primary.heading, r))

    def command_message(self, value):
        return FinCommand(angle=value)


def main(args=None):
    return run_node(HeadingNode, args)


if __name__ == '__main__':
    sys.exit(main())
