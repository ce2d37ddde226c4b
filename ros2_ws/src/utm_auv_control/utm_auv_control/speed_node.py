"""Speed controller node: DVL surge speed -> propeller shaft speed command.

Subscribes sensors/dvl (DvlVelocity; used only with bottom lock), setpoint/speed
(Setpoint, m/s). Publishes cmd/propeller (PropellerCommand, rad/s) and
control/speed/state (ControllerState). One update per DVL sample (decimated to
control_period), stamped with the DVL sample's stamp.
"""
import sys

from utm_auv_msgs.msg import DvlVelocity, PropellerCommand

from .controller_node import ControllerNode, run_node, stamp_ns
from .qos import COMMAND_QOS
from .speed_controller import SpeedController


class SpeedNode(ControllerNode):
    loop_name = 'speed'

    def __init__(self, **kwargs):
        super().__init__('speed_controller', SpeedController(), **kwargs)
        self.setup('setpoint/speed', ())
        self.cmd_pub = self.create_publisher(PropellerCommand, self.topic('cmd/propeller'),
                                             COMMAND_QOS)
        self.sensor_subscription(DvlVelocity, 'sensors/dvl',
                                 lambda m: self.process(self.sync.add_primary(stamp_ns(m), m)))

    def compute(self, s):
        dvl = s.primary
        if not dvl.bottom_lock:
            return self.skip(s, 'DVL without bottom lock')
        return self.run_update(s, lambda sp: self.controller.update(
            s.stamp_ns * 1e-9, sp, dvl.velocity.x))

    def command_message(self, value):
        return PropellerCommand(angular_velocity=value)


def main(args=None):
    return run_node(SpeedNode, args)


if __name__ == '__main__':
    sys.exit(main())
