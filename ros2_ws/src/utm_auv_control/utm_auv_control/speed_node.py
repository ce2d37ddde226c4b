"""Speed controller node: DVL surge speed -> propeller shaft speed command.

Subscribes sensors/dvl (DvlVelocity; used only with bottom lock), setpoint/speed
(Setpoint, m/s). Publishes cmd/propeller (PropellerCommand, rad/s) and
control/speed/state (ControllerState). One update per DVL sample (decimated to
control_period), stamped with the DVL sample's stamp. The loop itself is
``loop_runtime.SpeedLoop``; this node only converts the messages.
"""
import math
import sys

from utm_auv_msgs.msg import DvlVelocity, PropellerCommand

from .controller_node import ControllerNode, run_node
from .loop_runtime import SPEED_SPECS, SpeedLoop  # noqa: F401 (SPEED_SPECS: the specs)
from .loop_runtime import DVL_DROPOUT, DVL_NO_LOCK
from utm_auv_common.qos import COMMAND_QOS


class SpeedNode(ControllerNode):
    loop_name = SpeedLoop.name

    def __init__(self, **kwargs):
        super().__init__('speed_controller', SpeedLoop, **kwargs)
        self.setup('setpoint/speed')
        self.cmd_pub = self.create_publisher(PropellerCommand, self.topic('cmd/propeller'),
                                             COMMAND_QOS)
        self.input_subscription(DvlVelocity, 'dvl', 'sensors/dvl')

    def input_value(self, name, m):
        v = m.velocity
        return (v.x, v.y, v.z) if m.bottom_lock and math.isfinite(v.x) else None

    def input_raw(self, name, m):
        if m.bottom_lock:
            v = m.velocity
            return (v.x, v.y, v.z)
        return DVL_DROPOUT if m.status == DvlVelocity.STATUS_DROPOUT else DVL_NO_LOCK

    def command_message(self, value):
        return PropellerCommand(angular_velocity=value)


def main(args=None):
    return run_node(SpeedNode, args)


if __name__ == '__main__':
    sys.exit(main())
