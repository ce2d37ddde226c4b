"""Mission node: flies a YAML mission by publishing the three setpoints, leg by leg.

Reads the mission file before creating any publisher: a file that does not parse or
validate stops the node with one error naming the file, the leg and the field, and
nothing is published.

Subscribes sensors/pressure (the mission clock: one update per sample, on its stamp),
sensors/compass and sensors/dvl (paired with the pressure sample by stamp, within
sync_slop, for 'reached' end conditions), so results do not depend on arrival order.
Publishes setpoint/speed, setpoint/heading, setpoint/depth (Setpoint, latched) and
mission/status (MissionStatus, latched), all on every update, stamped with the
pressure sample's stamp.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from utm_auv_msgs.msg import CompassHeading, DvlVelocity, MissionStatus, Setpoint

from .controller_node import run_node, stamp_ns
from .input_sync import StampSync
from .mission import STATE_NAMES, Measurement, MissionRunner, load_mission
from .qos import SENSOR_QOS, SETPOINT_QOS

DEFAULT_MISSION = Path(__file__).resolve().parent / 'missions' / 'paper.yaml'

PARAMETERS = {
    'mission_file': ('', 'mission YAML; empty = the design study mission (missions/paper.yaml)'),
    'start_time': (0.0, 'mission start, s on the node clock (sim time from 0 in sim mode); '
                        'the mission starts at the first pressure sample at or after it'),
    'water_density': (1025.0, 'kg/m^3, for depth from pressure'),
    'atmospheric_pressure': (101325.0, 'Pa, for depth from pressure'),
    'gravity': (9.81, 'm/s^2, for depth from pressure'),
    'sync_slop': (0.025, 's, largest stamp difference between paired sensor samples'),
    'topic_namespace': ('', 'prefix for all topics; empty = the node namespace'),
}


def _ns_to_stamp(msg, t_ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    return msg


class MissionNode(Node):
    def __init__(self, **kwargs):
        super().__init__('mission', **kwargs)
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description, read_only=True))
        g = self.get_parameter
        path = g('mission_file').value or str(DEFAULT_MISSION)
        self.mission = load_mission(path)          # MissionError: nothing published yet
        self.runner = MissionRunner(self.mission)
        self.start_ns = int(round(float(g('start_time').value) * 1e9))
        self.rho_g = float(g('water_density').value) * float(g('gravity').value)
        self.p_atm = float(g('atmospheric_pressure').value)
        ns = g('topic_namespace').value.rstrip('/')
        prefix = f'{ns}/' if ns else ''
        self.setpoint_pubs = {name: self.create_publisher(Setpoint, f'{prefix}setpoint/{name}',
                                                          SETPOINT_QOS)
                              for name in ('speed', 'heading', 'depth')}
        self.status_pub = self.create_publisher(MissionStatus, prefix + 'mission/status',
                                                SETPOINT_QOS)
        self.sync = StampSync(('compass', 'dvl'),
                              slop_ns=int(float(g('sync_slop').value) * 1e9))
        self.create_subscription(FluidPressure, prefix + 'sensors/pressure', lambda m: self.process(
            self.sync.add_primary(stamp_ns(m), m)), SENSOR_QOS)
        self.create_subscription(CompassHeading, prefix + 'sensors/compass', lambda m: self.process(
            self.sync.add_secondary('compass', stamp_ns(m), m)), SENSOR_QOS)
        self.create_subscription(DvlVelocity, prefix + 'sensors/dvl', lambda m: self.process(
            self.sync.add_secondary('dvl', stamp_ns(m), m)), SENSOR_QOS)
        self.t0_ns = None
        self.published_leg = None
        self.get_logger().info(f"mission '{self.mission.name}' from {path}: "
                               f'{len(self.mission.legs)} legs')

    def measurement(self, sample) -> Measurement:
        dvl, compass = sample.secondary['dvl'], sample.secondary['compass']
        p = sample.primary.fluid_pressure
        return Measurement(
            speed=dvl.velocity.x if dvl is not None and dvl.bottom_lock else None,
            heading=compass.heading if compass is not None else None,
            depth=(p - self.p_atm) / self.rho_g if math.isfinite(p) else None)

    def process(self, samples):
        for sample in samples:
            self.on_sample(sample)

    def on_sample(self, sample):
        t_ns = sample.stamp_ns
        if self.t0_ns is None:
            if t_ns < self.start_ns:
                return
            if t_ns > self.start_ns + 1_000_000:
                self.get_logger().warning(f'first pressure sample at {t_ns * 1e-9:.3f} s, after '
                                          f'the start time {self.start_ns * 1e-9:.3f} s: '
                                          'the mission starts late')
            self.t0_ns = t_ns
            state = self.runner.start(0.0)
        else:
            state = self.runner.update((t_ns - self.t0_ns) / 1e9, self.measurement(sample))
        if state.leg_index != self.published_leg:
            self.log_leg(state)
        self.publish_setpoints(state, t_ns)
        self.publish_status(state, t_ns)

    def publish_setpoints(self, state, t_ns: int):
        """The setpoints in force at t, on every update: a controller pairs each of its
        sensor samples with the setpoint of the same stamp (see controller_node)."""
        sp = state.setpoints
        for name, value in (('speed', sp.speed), ('heading', sp.heading), ('depth', sp.depth)):
            self.setpoint_pubs[name].publish(_ns_to_stamp(Setpoint(value=value, enabled=True),
                                                          t_ns))

    def log_leg(self, state):
        sp = state.setpoints
        self.published_leg = state.leg_index
        self.get_logger().info(
            f"leg {state.leg_index} '{state.leg_name}' from t = "
            f'{state.mission_time - state.time_in_leg:g} s: speed {sp.speed:g} m/s, heading '
            f'{math.degrees(sp.heading):g} deg, depth {sp.depth:g} m')

    def publish_status(self, state, t_ns: int):
        m = MissionStatus(state=STATE_NAMES.index(state.state), state_name=state.state,
                          leg_index=state.leg_index, leg_count=state.leg_count,
                          leg_name=state.leg_name, time_in_leg=state.time_in_leg,
                          mission_time=state.mission_time, message=state.message)
        self.status_pub.publish(_ns_to_stamp(m, t_ns))


def main(args=None):
    return run_node(MissionNode, args)


if __name__ == '__main__':
    sys.exit(main())
