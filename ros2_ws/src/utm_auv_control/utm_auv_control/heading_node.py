"""Heading controller node: compass heading and gyro yaw rate -> rudder command.

Subscribes sensors/compass (CompassHeading), sensors/gyro (sensor_msgs/Imu, FLU:
the NED/FRD yaw rate is r = -angular_velocity.z), setpoint/heading (Setpoint, rad
clockwise from north). Publishes cmd/rudder (FinCommand, rad) and
control/heading/state. One update per compass sample paired with the gyro sample of
the same stamp (within sync_slop), stamped with that stamp.
"""
import sys

from sensor_msgs.msg import Imu
from utm_auv_msgs.msg import CompassHeading, FinCommand

from .controller_node import ControllerNode, run_node, stamp_ns
from .heading_controller import HeadingController
from .qos import COMMAND_QOS


class HeadingNode(ControllerNode):
    loop_name = 'heading'

    def __init__(self, **kwargs):
        super().__init__('heading_controller', HeadingController(), **kwargs)
        self.setup('setpoint/heading', ('gyro',))
        self.cmd_pub = self.create_publisher(FinCommand, self.topic('cmd/rudder'), COMMAND_QOS)
        self.sensor_subscription(CompassHeading, 'sensors/compass',
                                 lambda m: self.process(self.sync.add_primary(stamp_ns(m), m)))
        self.sensor_subscription(Imu, 'sensors/gyro', lambda m: self.process(
            self.sync.add_secondary('gyro', stamp_ns(m), m)))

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
