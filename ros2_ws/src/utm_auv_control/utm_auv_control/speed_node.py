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
        self.sensor_subscription(DvlVelocity, 'sensors/dvl', self.on_dvl)

    def on_dvl(self, msg: DvlVelocity):
        if not msg.bottom_lock:
            self.get_logger().warning('DVL has no bottom lock: speed loop not updated',
                                      throttle_duration_sec=5.0)
            return
        t = stamp_ns(msg)
        out = self.run_update(t, lambda sp: self.controller.update(t * 1e-9, sp, msg.velocity.x))
        if out is not None:
            cmd = PropellerCommand(angular_velocity=out.output)
            cmd.header.stamp = msg.header.stamp
            self.cmd_pub.publish(cmd)


def main(args=None):
    return run_node(SpeedNode, args)


if __name__ == '__main__':
    sys.exit(main())
