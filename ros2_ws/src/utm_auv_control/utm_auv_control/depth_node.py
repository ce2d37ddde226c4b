"""Depth controller node: pressure depth, inclinometer pitch and gyro pitch rate ->
stern-plane command (cascade: depth -> pitch command -> stern plane).

Subscribes sensors/pressure (sensor_msgs/FluidPressure, Pa absolute; depth =
(p - atmospheric_pressure) / (water_density g), positive down), sensors/inclinometer
(pitch, nose up +), sensors/gyro (Imu FLU: q = -angular_velocity.y),
setpoint/depth (Setpoint, m; refused deeper than ``max_depth``, the supervisor's
envelope). Publishes cmd/stern_plane (FinCommand, rad) and control/depth/state. One
update per pressure sample paired by stamp. The loop itself is
``loop_runtime.DepthLoop``; this node only converts the messages.
"""
import math
import sys

from sensor_msgs.msg import FluidPressure, Imu
from utm_auv_msgs.msg import FinCommand, Inclinometer

from .controller_node import ControllerNode, run_node
from .loop_runtime import DEPTH_SPECS, DepthLoop  # noqa: F401 (DEPTH_SPECS: the specs)
from utm_auv_common.qos import COMMAND_QOS


class DepthNode(ControllerNode):
    loop_name = DepthLoop.name

    def __init__(self, **kwargs):
        super().__init__('depth_controller', DepthLoop, **kwargs)
        self.setup('setpoint/depth')
        self.cmd_pub = self.create_publisher(FinCommand, self.topic('cmd/stern_plane'),
                                             COMMAND_QOS)
        self.input_subscription(FluidPressure, 'pressure', 'sensors/pressure')
        self.input_subscription(Inclinometer, 'inclinometer', 'sensors/inclinometer')
        self.input_subscription(Imu, 'gyro', 'sensors/gyro')

    def input_value(self, name, m):
        if name == 'pressure':
            ok = math.isfinite(m.fluid_pressure) and m.fluid_pressure >= 0.0
            return m.fluid_pressure if ok else None
        if name == 'inclinometer':
            return (m.pitch, m.roll) if math.isfinite(m.pitch) else None
        v = m.angular_velocity
        return (v.x, v.y, v.z) if math.isfinite(v.y) else None

    def input_raw(self, name, m):
        if name == 'pressure':
            return m.fluid_pressure
        if name == 'inclinometer':
            return m.pitch, m.roll
        v = m.angular_velocity
        return v.x, v.y, v.z

    def command_message(self, value):
        return FinCommand(angle=value)


def main(args=None):
    return run_node(DepthNode, args)


if __name__ == '__main__':
    sys.exit(main())
