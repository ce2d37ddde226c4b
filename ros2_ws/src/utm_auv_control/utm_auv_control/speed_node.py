"""Speed controller node: DVL surge speed -> propeller shaft speed command.

Subscribes sensors/dvl (DvlVelocity; used only with bottom lock), setpoint/speed
(Setpoint, m/s). Publishes cmd/propeller (PropellerCommand, rad/s) and
control/speed/state (ControllerState). One update per DVL sample (decimated to
control_period), stamped with the DVL sample's stamp.
"""
import math
import sys

from utm_auv_msgs.msg import DvlVelocity, PropellerCommand

from .controller_node import ControllerNode, run_node
from .parameters import RPM_TO_RAD_S, ParamSpec
from utm_auv_common.qos import COMMAND_QOS
from .speed_controller import SpeedController

SAFE_OUTPUT = ParamSpec('safe_output', 1000.0 * RPM_TO_RAD_S, -3000.0 * RPM_TO_RAD_S,
                        3000.0 * RPM_TO_RAD_S, 'rad/s',
                        'propeller command while the DVL is stale (keeps way on so the fins '
                        'still steer; 1000 rpm); within +-max_rpm')
SPEED_SPECS = (SAFE_OUTPUT,)


class SpeedNode(ControllerNode):
    loop_name = 'speed'

    def __init__(self, **kwargs):
        super().__init__('speed_controller', SpeedController(), SPEED_SPECS, **kwargs)
        self.setup('setpoint/speed', (), 'dvl')
        self.cmd_pub = self.create_publisher(PropellerCommand, self.topic('cmd/propeller'),
                                             COMMAND_QOS)
        self.input_subscription(DvlVelocity, 'dvl', 'sensors/dvl', primary=True)

    SETPOINT_RANGE = (-3.0, 3.0)       # m/s: the vehicle's speed range

    def stage3_output(self):
        return 0.0                     # safety stage 3: propeller stopped

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_rpm'] * RPM_TO_RAD_S

    def input_value(self, name, m):
        v = m.velocity
        return (v.x, v.y, v.z) if m.bottom_lock and math.isfinite(v.x) else None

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
