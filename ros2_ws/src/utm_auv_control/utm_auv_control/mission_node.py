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

The supervisor's sensor feed goes through a ``Plausibility`` (plausibility.py): an
implausible sample is not fresh and its value is not used (reported once per episode:
a log line and a WARN on /diagnostics). A mission file with a depth setpoint outside
[min_depth, max_depth] is refused like any invalid file (``mission.check_depth_limits``).
After an abort the supervisor keeps watching (``Supervisor.watch_abort``) and escalates
a diverging abort: the stage (supervisor.STAGE_NAMES: 0 mission, 1 abort, 2 abort gains,
3 safe actuators) is published on safety/stage (std_msgs/UInt8, latched), where the
controllers take it; each stage change is in MissionStatus.message, the log and an
ERROR on /diagnostics.
"""

from __future__ import annotations

import math
import uuid
import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure, Imu
from std_msgs.msg import UInt8
from std_srvs.srv import Trigger
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, Inclinometer, MissionStatus,
                              PropellerCommand, PropellerSpeed, Setpoint)

from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

from .controller_node import MAX_INPUT_RATE_HZ, run_node, stamp_ns
from .parameters import check_number, declaration_error, fixed_at_start
from .input_sync import StampSync
from .mission import STATE_NAMES, Measurement, MissionRunner, check_depth_limits, load_mission
from .plausibility import Limits, Plausibility
from utm_auv_common.qos import DIAGNOSTICS_QOS, SENSOR_QOS, SETPOINT_QOS
from .supervisor import STAGE_MISSION, AbortPlan, Envelope, Reading, Supervisor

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
    'max_depth': (100.0, 'm, abort deeper than this; a mission leg deeper is refused'),
    'min_depth': (0.0, 'm, a mission leg shallower than this is refused (the abort still '
                       'surfaces to 0 m)'),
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
    'escalation_time': (10.0, 's, during an abort: attitude beyond max_pitch/max_roll this '
                              'long after a stage began, or sinking this long, escalates'),
    'sink_margin': (1.0, 'm, during an abort: deeper than the shallowest depth of the stage '
                         'by more than this is sinking'),
    'supervised_sensors': (['pressure', 'compass', 'gyro', 'inclinometer', 'dvl'],
                           'sensors whose age (max_sensor_age) is supervised'),
    'abort_action': ('surface', "'surface' (climb at abort_pitch) or 'surface_now'"),
    'abort_speed': (1.0, 'm/s, speed setpoint after an abort'),
    'abort_pitch': (math.radians(10.0), 'rad, climb pitch of the surface ramp after an abort'),
    'check_period': (0.1, 's of node clock between sensor-age checks'),
    'run_id': ('', "the run this mission belongs to, in every MissionStatus (run_mission.py "
                   "sets it); '' = a random one"),
    'trusted_sources': (['sensors/*=plant', 'cmd/propeller=speed_controller'],
                        "the only publishers whose messages the supervisor uses, "
                        "'topic=node[|node]' (as the controllers' trusted_sources)"),
    'lockstep': (False, 'lockstep sim time: the periodic diagnostics follow the sample stamps '
                        'and carry no arrival-time values, so that a run is reproducible to '
                        'the byte'),
}


# Ranges of the numeric parameters, checked at start (all are read-only): (low, high,
# unit, low open). A numeric parameter not listed must be finite and >= 0.
PARAMETER_RANGES = {
    'start_time': (0.0, 1.0e6, 's', False),
    'water_density': (990.0, 1050.0, 'kg/m^3', False),
    'atmospheric_pressure': (80000.0, 110000.0, 'Pa', False),
    'gravity': (9.7, 9.9, 'm/s^2', False),
    'sync_slop': (0.0, 1.0, 's', False),
    'max_depth': (0.0, 1000.0, 'm', True),
    'min_depth': (0.0, 1000.0, 'm', False),
    'min_altitude': (0.0, 1000.0, 'm', True),
    'max_pitch': (0.0, math.pi / 2, 'rad', True),
    'max_roll': (0.0, math.pi, 'rad', True),
    'max_mission_time': (0.0, 1.0e6, 's', True),
    'max_sensor_age': (0.0, 60.0, 's', True),
    'frozen_timeout': (0.0, 60.0, 's', False),
    'min_speed': (0.0, 3.0, 'm/s', False),
    'min_speed_time': (0.0, 3600.0, 's', True),
    'propeller_tolerance': (0.0, 10.0, '', False),
    'propeller_time': (0.0, 3600.0, 's', True),
    'abort_speed': (0.0, 3.0, 'm/s', False),
    'abort_pitch': (0.0, math.pi / 4, 'rad', True),
    'check_period': (0.001, 10.0, 's', False),
}


def check_parameters(values: dict) -> str | None:
    """Why the start-up values of the mission node are refused, or None: every number
    finite and in its PARAMETER_RANGES range (not listed: >= 0), the sensor ages checked
    at least twice per max_sensor_age (check_period <= max_sensor_age / 2: with the
    pressure sensor gone, the mission clock, they are checked once per check_period)."""
    for name, value in values.items():
        if isinstance(PARAMETERS[name][0], float):
            low, high, unit, low_open = PARAMETER_RANGES.get(name, (0.0, math.inf, '', False))
            reason = check_number(name, value, low, high, unit, low_open=low_open)
            if reason:
                return reason
    if values['check_period'] > values['max_sensor_age'] / 2.0:
        return (f"check_period {values['check_period']!r} s must be at most half of "
                f"max_sensor_age {values['max_sensor_age']!r} s")
    return None


def _ns_to_stamp(msg, t_ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    return msg


class MissionNode(Node):
    def __init__(self, **kwargs):
        super().__init__('mission', **kwargs)
        for name, (default, description) in PARAMETERS.items():
            try:
                self.declare_parameter(name, default, ParameterDescriptor(
                    description=description, read_only=True))
            except ParameterException as exc:      # e.g. -p max_depth:=50 (an integer)
                raise declaration_error(name, exc) from exc
        reason = check_parameters({n: self.get_parameter(n).value for n in PARAMETERS})
        if reason:
            raise ValueError(reason)
        # All read-only; rclpy's use_sim_time may not change at run time either.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        g = self.get_parameter
        path = g('mission_file').value or str(DEFAULT_MISSION)
        self.mission = load_mission(path)          # MissionError: nothing published yet
        check_depth_limits(self.mission, float(g('min_depth').value),
                           float(g('max_depth').value))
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
                                              'propeller_tolerance', 'propeller_time',
                                              'escalation_time', 'sink_margin')}),
            tuple(g('supervised_sensors').value),
            Plausibility(Limits(atmospheric_pressure=self.p_atm,
                                water_density=float(g('water_density').value),
                                gravity=float(g('gravity').value))))
        self.stage_pub = self.create_publisher(UInt8, prefix + 'safety/stage', SETPOINT_QOS)
        self.stage_pub.publish(UInt8(data=STAGE_MISSION))
        self.stage_reasons = []         # the escalations after the abort, for the status
        self.rejections = []            # implausible samples not reported yet
        self.abort_plan = AbortPlan(str(g('abort_action').value), float(g('abort_speed').value),
                                    float(g('abort_pitch').value))
        self.check_period_ns = int(float(g('check_period').value) * 1e9)
        if self.check_period_ns <= 0:
            raise ValueError('check_period must be > 0 s')
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self.sync = StampSync(('compass', 'dvl'),
                              slop_ns=int(float(g('sync_slop').value) * 1e9))
        self.last = {}                  # sensor -> latest valid message
        self.intrusions = []            # reports of untrusted publishers, for diagnostics
        self.trusted = TrustedSubscriber(self, SourcePolicy(
            trusted_map(g('trusted_sources').value, self.get_namespace()),
            max_rate_hz=MAX_INPUT_RATE_HZ, burst=100.0), self._on_source_report)

        def sub(msg_type, name, callback):
            self.trusted.subscribe(msg_type, name, prefix + name, callback, SENSOR_QOS)
        sub(FluidPressure, 'sensors/pressure', lambda m: self.process(
            self.sync.add_primary(self.seen('pressure', m), m)))
        sub(CompassHeading, 'sensors/compass', lambda m: self.process(
            self.sync.add_secondary('compass', self.seen('compass', m), m)))
        sub(DvlVelocity, 'sensors/dvl', lambda m: self.process(
            self.sync.add_secondary('dvl', self.seen('dvl', m), m)))
        sub(Inclinometer, 'sensors/inclinometer', lambda m: self.seen('inclinometer', m))
        sub(Imu, 'sensors/gyro', lambda m: self.seen('gyro', m))
        sub(PropellerSpeed, 'sensors/propeller', lambda m: self.seen('propeller', m))
        sub(PropellerCommand, 'cmd/propeller', self._on_propeller_command)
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
        self.run_id = str(g('run_id').value) or uuid.uuid4().hex[:12]
        if len(self.run_id) > 64 or not self.run_id.isprintable():
            raise ValueError('run_id must be at most 64 printable characters')
        self.get_logger().info(f"mission '{self.mission.name}' from {path}: "
                               f'{len(self.mission.legs)} legs')

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Run-time sets: every parameter of the node is read-only (rclpy refuses them
        before this); rclpy's use_sim_time may be set only to the value it has."""
        for p in params:
            if self.has_parameter(p.name):
                reason = fixed_at_start(p.name, p.value, self.get_parameter(p.name).value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------- supervision
    def seen(self, name: str, msg) -> int:
        """Note a sensor sample; valid ones feed the supervisor. Returns its stamp (ns)."""
        t_ns = stamp_ns(msg)
        value = _value(name, msg)
        if value is not None:
            verdict = self.supervisor.feed(name, self.get_clock().now().nanoseconds * 1e-9,
                                           value, stamp=t_ns * 1e-9)
            if verdict.ok:
                self.last[name] = msg
            elif verdict.first:
                reason = f'supervisor: {verdict.reason} (stamp {t_ns * 1e-9:.3f} s)'
                self.rejections.append(reason)
                self.get_logger().warning(reason + ': not used until plausible again')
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
        """Check the envelope at t; abort on the first violation. After an abort, watch
        it and escalate when it diverges."""
        if self.supervisor_on and self.abort_t is not None:
            change = self.supervisor.watch_abort(self.get_clock().now().nanoseconds * 1e-9,
                                                 self.reading(t_ns))
            if change is not None:
                self.stage_reasons.append(change.reason)
                self.get_logger().error(f'abort diverging at {self.mission_clock:.2f} s: '
                                        f'{change.reason}')
                self.stage_pub.publish(UInt8(data=change.stage))
                self.publish_status(self.runner.state, t_ns)
                self.publish_diagnostics(t_ns)
            return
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
        change = self.supervisor.abort(self.get_clock().now().nanoseconds * 1e-9)
        if change is not None:
            self.stage_pub.publish(UInt8(data=change.stage))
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

    def _on_source_report(self, untrusted: bool, text: str):
        """An untrusted publisher (ERROR) or a flood (WARN) on a supervised topic."""
        (self.get_logger().error if untrusted else self.get_logger().warning)(text)
        if untrusted:
            self.intrusions.append(text)
        now = self.get_clock().now().nanoseconds
        if now > 0 and not self.lockstep:
            self.publish_diagnostics(now)

    def publish_diagnostics(self, t_ns: int):
        """One report; in lockstep without the sensor ages (arrival times: the
        machine's, not the run's)."""
        state = self.runner.state
        level = (DiagnosticStatus.ERROR if state.state in ('aborted', 'failed')
                 or self.intrusions else
                 DiagnosticStatus.WARN if self.rejections else DiagnosticStatus.OK)
        message = f'{state.state}: {self.status_message(state)}'
        if self.rejections:
            message += '; rejected: ' + '; '.join(self.rejections)
            self.rejections = []
        if self.intrusions:
            message += '; ' + '; '.join(self.intrusions)
            self.intrusions = []
        ages = {} if self.lockstep else self.supervisor.sensor_ages(t_ns * 1e-9)
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        arr.status = [DiagnosticStatus(
            level=level, name=f'{self.get_name()}: supervisor',
            message=message, hardware_id='utm_auv_control',
            values=[KeyValue(key='state', value=state.state),
                    KeyValue(key='leg', value=str(state.leg_index)),
                    KeyValue(key='safety_stage', value=str(self.supervisor.stage)),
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
                          mission_time=state.mission_time,
                          message=self.status_message(state), run_id=self.run_id)
        self.status_pub.publish(_ns_to_stamp(m, t_ns))

    def status_message(self, state) -> str:
        """The state's message, with the abort's escalations after an abort."""
        return '; '.join((state.message, *self.stage_reasons))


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
