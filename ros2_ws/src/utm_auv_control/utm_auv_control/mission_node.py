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

Safety supervisor (``supervisor.py``): the node also subscribes sensors/inclinometer
and sensors/gyro and checks the envelope (max_depth, min_altitude with DVL bottom lock,
max_pitch, max_roll, max_mission_time, max_sensor_age of every supervised sensor) on
every update, and the sensor ages also once per ``check_period`` of node clock (so a
lost pressure sensor, the mission clock, is still noticed). A violation, or a call of
the service mission/abort (std_srvs/Trigger), aborts the mission: MissionStatus state
ABORTED with the reason in ``message`` (recorded in the bag like every status), an ERROR
on /diagnostics, and the abort setpoints from then on (``abort_action``: 'surface'
climbs to 0 m at about ``abort_pitch`` at ``abort_speed``; 'surface_now' steps the
depth setpoint to 0), published on every update and every check_period.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, Imu
from std_srvs.srv import Trigger
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, Inclinometer, MissionStatus,
                              PropellerCommand, PropellerSpeed, Setpoint)

from .controller_node import run_node, stamp_ns
from .input_sync import StampSync
from .mission import STATE_NAMES, Measurement, MissionRunner, load_mission
from .qos import DIAGNOSTICS_QOS, SENSOR_QOS, SETPOINT_QOS
from .supervisor import AbortPlan, Envelope, Reading, Supervisor

DEFAULT_MISSION = Path(__file__).resolve().parent / 'missions' / 'paper.yaml'

PARAMETERS = {
    'mission_file': ('', 'mission YAML; empty = the design study mission (missions/paper.yaml)'),
    'start_time': (0.0, 'mission start, s on the node clock (sim time from 0 in sim mode); '
                        'the mission starts at the first pressure sample at or after it'),
    'autostart': (True, 'start at start_time; false: wait for the mission/start service '
                        '(std_srvs/Trigger), e.g. from the station'),
    'water_density': (1025.0, 'kg/m^3, for depth from pressure'),
    'atmospheric_pressure': (101325.0, 'Pa, for depth from pressure'),
    'gravity': (9.81, 'm/s^2, for depth from pressure'),
    'sync_slop': (0.025, 's, largest stamp difference between paired sensor samples'),
    'topic_namespace': ('', 'prefix for all topics; empty = the node namespace'),
    # Safety supervisor (see supervisor.py); SI units, depth positive down.
    'supervisor': (True, 'check the envelope and abort on a violation'),
    'max_depth': (100.0, 'm, abort deeper than this'),
    'min_altitude': (2.0, 'm over the sea floor (DVL with bottom lock), abort below'),
    'max_pitch': (math.radians(30.0), 'rad, abort beyond |pitch|'),
    'max_roll': (math.radians(30.0), 'rad, abort beyond |roll|'),
    'max_mission_time': (3600.0, 's, abort when the mission runs longer'),
    'max_sensor_age': (2.0, 's, abort when a supervised sensor gave no valid sample for longer'),
    'frozen_timeout': (2.0, 's, a supervised sensor repeating exactly the same value this long '
                            'is frozen (0 = no check)'),
    'min_speed': (0.3, 'm/s, abort when the DVL speed stays below this (0 = off) ...'),
    'min_speed_time': (5.0, 's, ... for longer than this'),
    'propeller_tolerance': (0.3, 'abort when the shaft speed differs from its command by more '
                                 'than this fraction + 5 rad/s (0 = off) ...'),
    'propeller_time': (3.0, 's, ... for longer than this'),
    'supervised_sensors': (['pressure', 'compass', 'gyro', 'inclinometer', 'dvl'],
                           'sensors whose age (max_sensor_age) is supervised'),
    'abort_action': ('surface', "'surface' (climb at abort_pitch) or 'surface_now'"),
    'abort_speed': (1.0, 'm/s, speed setpoint after an abort'),
    'abort_pitch': (math.radians(10.0), 'rad, climb pitch of the surface ramp after an abort'),
    'check_period': (0.1, 's of node clock between sensor-age checks'),
    'lockstep': (False, 'lockstep sim time: the periodic diagnostics follow the sample stamps '
                        'and carry no arrival-time values, so that a run is reproducible to '
                        'the byte'),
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
        self.supervisor_on = bool(g('supervisor').value)
        self.supervisor = Supervisor(Envelope(
            **{k: float(g(k).value) for k in ('max_depth', 'min_altitude', 'max_pitch',
                                              'max_roll', 'max_mission_time',
                                              'max_sensor_age', 'frozen_timeout',
                                              'min_speed', 'min_speed_time',
                                              'propeller_tolerance', 'propeller_time')}),
            tuple(g('supervised_sensors').value))
        self.abort_plan = AbortPlan(str(g('abort_action').value), float(g('abort_speed').value),
                                    float(g('abort_pitch').value))
        self.check_period_ns = int(float(g('check_period').value) * 1e9)
        if self.check_period_ns <= 0:
            raise ValueError('check_period must be > 0 s')
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self.sync = StampSync(('compass', 'dvl'),
                              slop_ns=int(float(g('sync_slop').value) * 1e9))
        self.last = {}                  # sensor -> latest valid message
        self.create_subscription(FluidPressure, prefix + 'sensors/pressure', lambda m: self.process(
            self.sync.add_primary(self.seen('pressure', m), m)), SENSOR_QOS)
        self.create_subscription(CompassHeading, prefix + 'sensors/compass', lambda m: self.process(
            self.sync.add_secondary('compass', self.seen('compass', m), m)), SENSOR_QOS)
        self.create_subscription(DvlVelocity, prefix + 'sensors/dvl', lambda m: self.process(
            self.sync.add_secondary('dvl', self.seen('dvl', m), m)), SENSOR_QOS)
        self.create_subscription(Inclinometer, prefix + 'sensors/inclinometer',
                                 lambda m: self.seen('inclinometer', m), SENSOR_QOS)
        self.create_subscription(Imu, prefix + 'sensors/gyro', lambda m: self.seen('gyro', m),
                                 SENSOR_QOS)
        self.create_subscription(PropellerSpeed, prefix + 'sensors/propeller',
                                 lambda m: self.seen('propeller', m), SENSOR_QOS)
        self.create_subscription(PropellerCommand, prefix + 'cmd/propeller',
                                 self._on_propeller_command, SENSOR_QOS)
        self.propeller_command = None
        self.create_service(Trigger, prefix + 'mission/abort', self._on_abort_request)
        self.create_service(Trigger, prefix + 'mission/start', self._on_start_request)
        self.start_requested = bool(g('autostart').value)
        self.t0_ns = None
        self.published_leg = None
        self.abort_t = None             # mission time of the abort, s
        self.abort_depth = None
        self.abort_heading = 0.0
        self.last_t_ns = None
        self.next_check_ns = None
        self.next_diag_ns = None
        self.lockstep = bool(g('lockstep').value)
        self.get_logger().info(f"mission '{self.mission.name}' from {path}: "
                               f'{len(self.mission.legs)} legs')

    # ------------------------------------------------------------- supervision
    def seen(self, name: str, msg) -> int:
        """Note a sensor sample; valid ones feed the supervisor. Returns its stamp (ns)."""
        t_ns = stamp_ns(msg)
        value = _value(name, msg)
        if value is not None:
            self.last[name] = msg
            self.supervisor.feed(name, self.get_clock().now().nanoseconds * 1e-9, value)
        return t_ns

    def _on_propeller_command(self, msg):
        if math.isfinite(msg.angular_velocity):
            self.propeller_command = (msg.angular_velocity,
                                      self.get_clock().now().nanoseconds)

    def fresh_propeller_command(self):
        """The latest propeller command if it arrived within 1 s (node clock), else None:
        with the speed controller gone the plant's command watchdog acts, and a stale
        command must not read as a lost propeller."""
        if self.propeller_command is None:
            return None
        value, t_ns = self.propeller_command
        return value if self.get_clock().now().nanoseconds - t_ns <= 1_000_000_000 else None

    def reading(self, t_ns: int) -> Reading:
        incl, dvl, p = self.last.get('inclinometer'), self.last.get('dvl'), \
            self.last.get('pressure')
        return Reading(
            depth=(p.fluid_pressure - self.p_atm) / self.rho_g if p is not None else None,
            altitude=dvl.altitude if dvl is not None and dvl.bottom_lock else None,
            pitch=incl.pitch if incl is not None else None,
            roll=incl.roll if incl is not None else None,
            mission_time=(t_ns - self.t0_ns) * 1e-9 if self.t0_ns is not None else None,
            speed=dvl.velocity.x if dvl is not None and dvl.bottom_lock else None,
            propeller=(self.last['propeller'].angular_velocity if 'propeller' in self.last
                       else None),
            propeller_command=self.fresh_propeller_command())

    def supervise(self, t_ns: int):
        """Check the envelope at t; abort on the first violation."""
        if not self.supervisor_on or self.t0_ns is None \
                or self.runner.state.state != 'running':
            return
        # Sensor ages on the node clock (arrival times), the rest from the readings.
        v = self.supervisor.check(self.get_clock().now().nanoseconds * 1e-9,
                                  self.reading(t_ns))
        if v is not None:
            self.abort(t_ns, f'supervisor: {v.reason}')

    def abort(self, t_ns: int, reason: str) -> bool:
        if self.t0_ns is None or self.runner.state.finished:
            return False
        t = self.mission_clock = max((t_ns - self.t0_ns) * 1e-9, self.mission_clock)
        before = self.runner.state
        state = self.runner.abort(t, reason)
        self.abort_t = t
        # The ramp starts at the measured depth, but never deeper than the plan (a
        # bogus deep reading that caused the abort must not command a dive).
        measured = self.reading(t_ns).depth
        planned = before.setpoints.depth
        self.abort_depth = planned if measured is None or not math.isfinite(measured) \
            else max(0.0, min(measured, planned))
        self.abort_heading = before.setpoints.heading
        self.get_logger().error(f'mission aborted at {t:.2f} s in leg {before.leg_index} '
                                f"'{before.leg_name}': {reason}; action "
                                f'{self.abort_plan.action}')
        self.publish_setpoints(state, t_ns)
        self.publish_status(state, t_ns)
        self.publish_diagnostics(t_ns)
        return True

    def _on_abort_request(self, request, response):
        t_ns = self.last_t_ns if self.last_t_ns is not None else \
            self.get_clock().now().nanoseconds
        response.success = self.abort(t_ns, 'abort requested (mission/abort service)')
        state = self.runner.state
        response.message = (f'aborted at {state.mission_time:.2f} s' if response.success else
                             f'not aborted: mission is {state.state}')
        return response

    def _on_start_request(self, request, response):
        if self.t0_ns is not None or self.start_requested:
            response.success = False
            response.message = f'not started: mission is {self.runner.state.state}' + (
                ' (starts at start_time)' if self.t0_ns is None else '')
            return response
        self.start_requested = True
        self.start_ns = 0
        self.get_logger().info('mission start requested (mission/start service)')
        response.success = True
        response.message = 'starting at the next pressure sample'
        return response

    def on_loop(self):
        """Between executor turns: sensor-age checks and, once aborted, the abort
        setpoints every check_period of node clock (the pressure-driven updates stop
        when the pressure sensor is lost); diagnostics once a second."""
        now = self.get_clock().now().nanoseconds
        if now <= 0:
            return
        if self.next_check_ns is None or now < self.next_check_ns - 10 * self.check_period_ns:
            self.next_check_ns = now
        if now >= self.next_check_ns:
            self.next_check_ns = now + self.check_period_ns
            stale_updates = self.last_t_ns is None or now - self.last_t_ns > \
                2 * self.check_period_ns
            if stale_updates:
                self.supervise(now)
                if self.abort_t is not None:
                    state = self.runner.state
                    self.publish_setpoints(state, now)
        if not self.lockstep:       # lockstep: at the sample instants (on_sample)
            self.periodic_diagnostics(now)

    def periodic_diagnostics(self, t_ns: int):
        """The report once a second: on the node clock, or in lockstep at the first
        sample instant of each second."""
        nxt = self.next_diag_ns
        if nxt is None or t_ns >= nxt or t_ns < nxt - 2_000_000_000:
            self.next_diag_ns = (t_ns // 1_000_000_000 + 1) * 1_000_000_000 if self.lockstep \
                else t_ns + 1_000_000_000
            self.publish_diagnostics(t_ns)

    def publish_diagnostics(self, t_ns: int):
        """One report; in lockstep without the sensor ages (arrival times: the
        machine's, not the run's)."""
        state = self.runner.state
        level = (DiagnosticStatus.ERROR if state.state in ('aborted', 'failed')
                 else DiagnosticStatus.OK)
        ages = {} if self.lockstep else self.supervisor.sensor_ages(t_ns * 1e-9)
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        arr.status = [DiagnosticStatus(
            level=level, name=f'{self.get_name()}: supervisor',
            message=f'{state.state}: {state.message}', hardware_id='utm_auv_control',
            values=[KeyValue(key='state', value=state.state),
                    KeyValue(key='leg', value=str(state.leg_index)),
                    *(KeyValue(key=f'age_{n}_s', value=f'{a:.3f}') for n, a in ages.items())])]
        self.diag_pub.publish(arr)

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
        self.last_t_ns = t_ns if self.last_t_ns is None else max(self.last_t_ns, t_ns)
        if self.t0_ns is None:
            if t_ns < self.start_ns or not self.start_requested:
                # Waiting (for start_time or the mission/start service): say so.
                self.publish_status(self.runner.state, t_ns)
                return
            if self.start_ns > 0 and t_ns > self.start_ns + 1_000_000:
                self.get_logger().warning(f'first pressure sample at {t_ns * 1e-9:.3f} s, after '
                                          f'the start time {self.start_ns * 1e-9:.3f} s: '
                                          'the mission starts late')
            self.t0_ns = t_ns
            self.mission_clock = 0.0
            self.supervisor.begin(self.get_clock().now().nanoseconds * 1e-9)
            state = self.runner.start(0.0)
        else:
            # Mission time never goes back (a late or stale sample counts as now).
            t = self.mission_clock = max((t_ns - self.t0_ns) / 1e9, self.mission_clock)
            state = self.runner.update(t, self.measurement(sample))
            self.supervise(t_ns)
            state = self.runner.state
        if state.leg_index != self.published_leg:
            self.log_leg(state)
        self.publish_setpoints(state, t_ns)
        self.publish_status(state, t_ns)
        if self.lockstep:
            self.periodic_diagnostics(t_ns)

    def publish_setpoints(self, state, t_ns: int):
        """The setpoints in force at t, on every update: a controller pairs each of its
        sensor samples with the setpoint of the same stamp (see controller_node)."""
        sp = state.setpoints
        speed, heading, depth = sp.speed, sp.heading, sp.depth
        if self.abort_t is not None:
            speed, heading, depth = self.abort_plan.setpoints(
                (t_ns - self.t0_ns) * 1e-9, self.abort_t, self.abort_depth, self.abort_heading)
        for name, value in (('speed', speed), ('heading', heading), ('depth', depth)):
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


def _value(name: str, msg):
    """The value of a usable sample (finite; DVL with bottom lock), else None."""
    if name == 'pressure':
        ok = math.isfinite(msg.fluid_pressure) and msg.fluid_pressure >= 0.0
        values = (msg.fluid_pressure,)
    elif name == 'compass':
        values = (msg.heading,)
        ok = math.isfinite(msg.heading)
    elif name == 'inclinometer':
        values = (msg.pitch, msg.roll)
        ok = all(map(math.isfinite, values))
    elif name == 'gyro':
        v = msg.angular_velocity
        values = (v.x, v.y, v.z)
        ok = all(map(math.isfinite, values))
    elif name == 'propeller':
        values = (msg.angular_velocity,)
        ok = math.isfinite(msg.angular_velocity)
    else:
        v = msg.velocity
        values = (v.x, v.y, v.z, msg.altitude)
        ok = msg.bottom_lock and all(map(math.isfinite, values))
    return values if ok else None


def main(args=None):
    return run_node(MissionNode, args)


if __name__ == '__main__':
    sys.exit(main())
