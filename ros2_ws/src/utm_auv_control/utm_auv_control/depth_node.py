"""Depth controller node: pressure depth, inclinometer pitch and gyro pitch rate ->
stern-plane command (cascade: depth -> pitch command -> stern plane).

Subscribes sensors/pressure (sensor_msgs/FluidPressure, Pa absolute; depth =
(p - atmospheric_pressure) / (water_density g), positive down), sensors/inclinometer
(pitch, nose up +), sensors/gyro (Imu FLU: q = -angular_velocity.y),
setpoint/depth (Setpoint, m; refused deeper than ``max_depth``, the supervisor's
envelope). Publishes cmd/stern_plane (FinCommand, rad) and control/depth/state. One
update per pressure sample paired by stamp.
"""
import math
import sys

from sensor_msgs.msg import FluidPressure, Imu
from utm_auv_msgs.msg import FinCommand, Inclinometer

from .controller_node import ControllerNode, run_node
from .depth_controller import DepthController
from .parameters import ParamSpec
from .plausibility import Limits
from utm_auv_common.qos import COMMAND_QOS

DEPTH_SPECS = (
    ParamSpec('water_density', 1025.0, 990.0, 1050.0, 'kg/m^3',
              'density of the water column above the vehicle'),
    ParamSpec('atmospheric_pressure', 101325.0, 80000.0, 110000.0, 'Pa',
              'atmospheric pressure at the surface'),
    ParamSpec('gravity', 9.81, 9.7, 9.9, 'm/s^2', 'local gravity'),
    ParamSpec('safe_output', math.radians(-5.0), -math.pi / 2, math.pi / 2, 'rad',
              'stern plane command while pressure, inclinometer or gyro is stale: '
              'negative = nose up, so the vehicle rises (-5 deg); within +-max_stern_plane'),
    ParamSpec('max_depth', 100.0, 0.0, 1000.0, 'm',
              'depth setpoints deeper than this are refused (the supervisor envelope: keep '
              "it equal to the mission node's max_depth)"),
)


class DepthNode(ControllerNode):
    loop_name = 'depth'

    def __init__(self, **kwargs):
        super().__init__('depth_controller', DepthController(), DEPTH_SPECS, **kwargs)
        self.setup('setpoint/depth', ('inclinometer', 'gyro'), 'pressure')
        self.cmd_pub = self.create_publisher(FinCommand, self.topic('cmd/stern_plane'),
                                             COMMAND_QOS)
        self.input_subscription(FluidPressure, 'pressure', 'sensors/pressure', primary=True)
        self.input_subscription(Inclinometer, 'inclinometer', 'sensors/inclinometer')
        self.input_subscription(Imu, 'gyro', 'sensors/gyro')

    def setpoint_range(self):
        return 0.0, float(self.node_values['max_depth'])     # m, positive down

    def plausibility_limits(self):
        v = self.node_values
        return Limits(atmospheric_pressure=v['atmospheric_pressure'],
                      water_density=v['water_density'], gravity=v['gravity'])

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_stern_plane']

    def input_value(self, name, m):
        if name == 'pressure':
            ok = math.isfinite(m.fluid_pressure) and m.fluid_pressure >= 0.0
            return m.fluid_pressure if ok else None
        if name == 'inclinometer':
            return (m.pitch, m.roll) if math.isfinite(m.pitch) else None
        v = m.angular_velocity
        return (v.x, v.y, v.z) if math.isfinite(v.y) else None

    def depth(self, pressure_pa: float) -> float:
        v = self.node_values
        return (pressure_pa - v['atmospheric_pressure']) / (v['water_density'] * v['gravity'])

    def compute(self, s):
        incl, gyro = s.secondary['inclinometer'], s.secondary['gyro']
        if incl is None or gyro is None:
            return self.skip(s, 'no inclinometer/gyro sample within sync_slop of the '
                                'pressure sample')
        if self.input_value('pressure', s.primary) is None:
            self.health.reject(f'pressure {s.primary.fluid_pressure!r} Pa is not a valid '
                               'absolute pressure')
            return self.skip(s, f'pressure {s.primary.fluid_pressure!r} Pa rejected (not a '
                                'valid absolute pressure)')
        z = self.depth(s.primary.fluid_pressure)
        q = -gyro.angular_velocity.y
        return self.run_update(s, lambda sp: self.controller.update(
            s.stamp_ns * 1e-9, sp, z, incl.pitch, q))

    def command_message(self, value):
        return FinCommand(angle=value)


def main(args=None):
    return run_node(DepthNode, args)


if __name__ == '__main__':
    sys.exit(main())
