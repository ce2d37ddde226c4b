"""Plant node: integrates the NPS AUV II model and publishes one topic per sensor.

Subscribes (relative names, under the node namespace or ``topic_namespace``):
  cmd/propeller (utm_auv_msgs/PropellerCommand), cmd/rudder, cmd/stern_plane,
  cmd/bow_planes (utm_auv_msgs/FinCommand)
Publishes:
  sensors/compass (CompassHeading), sensors/gyro (sensor_msgs/Imu, FLU),
  sensors/inclinometer (Inclinometer), sensors/pressure (sensor_msgs/FluidPressure, Pa),
  sensors/dvl (DvlVelocity), sensors/propeller (PropellerSpeed),
  ground_truth/odometry (nav_msgs/Odometry, ENU/FLU), ground_truth/fins (FinAngles),
  /clock (rosgraph_msgs/Clock) when time_mode is 'sim'.

Time: the model advances in fixed steps of 1/integration_rate_hz on an integer
nanosecond time base. time_mode 'realtime' paces the steps with the wall clock and
stamps with wall time; 'sim' publishes /clock starting at 0 and runs
real_time_factor times faster than the wall clock (other nodes use use_sim_time);
'lockstep' publishes /clock at every sensor instant and integrates past an instant only
when every command due then (lockstep_commands) has arrived stamped with that instant,
as fast as the graph computes (see lockstep.py).

Safety and faults: with ``command_timeout`` > 0 a controlled channel without commands
for that long (plant time) is driven to its ``safe_commands`` value (plant.py), reported
as an ERROR on /diagnostics, until commands return. Faults (faults.py) come from the
``faults`` section of ``faults_file`` (a mission file, or any YAML with that section)
and at run time from the services ~/inject_fault (utm_auv_msgs/srv/InjectFault: one
entry of that format; at_s omitted = now) and ~/clear_faults (std_srvs/Trigger: end
every active fault). Each fault start and end is logged and reported on /diagnostics.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import FluidPressure, Imu
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, FinAngles, FinCommand,
                              Inclinometer, PropellerCommand, PropellerSpeed)

from . import frames, sensors
from .lockstep import CommandBarrier, parse_channels
from .ocean_current import OceanCurrent
from .sensor_errors import build_error_models
from .plant import InitialConditions, Plant
from utm_auv_common.qos import (ACK_QOS, CLOCK_QOS, COMMAND_QOS, COMMAND_QOS_BEST_EFFORT,
                                COMMAND_QOS_VOLATILE, SENSOR_QOS)
from .vehicle_model import DEFAULT_VEHICLE_FILE, NpsAuv2Model, VehicleFileError, load_vehicle
from .faults import FaultError, FaultInjector, describe, parse_fault, parse_faults
from utm_auv_common import bounded_yaml
from utm_auv_common.message_source import TrustedSubscriber
from utm_auv_common.node_runtime import run_node
from utm_auv_common.trusted_sources import SourcePolicy, trusted_map

SENSOR_NAMES = ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller',
                'ground_truth')

PARAMETERS = {
    # name: (default, description)
    'vehicle_file': ('', 'vehicle YAML; empty = the package default (NPS AUV II)'),
    'mss_head_signs': (False, 'reproduce the two sign regressions of the newest MSS file'),
    'integration_rate_hz': (100.0, 'model integration rate (RK4 step = 1/rate), Hz'),
    'time_mode': ('realtime', "'realtime' (wall clock), 'sim' (publish /clock, run "
                              "real_time_factor x wall clock) or 'lockstep'"),
    'lockstep_commands': (['propeller=10.0', 'rudder=10.0', 'stern_plane=10.0'],
                          "lockstep: commands due, 'channel=rate_hz' (the controllers' "
                          'trigger rates)'),
    'lockstep_timeout': (5.0, 'lockstep: wall seconds to wait for a due command before '
                              'reporting an error and going on with the last command'),
    'recorder_ack_topic': ('', "lockstep: topic on which the bag recorder acknowledges each "
                               "instant it has taken (rosgraph_msgs/Clock); the plant passes "
                               "instant t only once the recorder has acknowledged "
                               "t - recorder_max_lag, so it never falls behind far enough to "
                               "lose a message; '' = the recorder is not in the barrier"),
    'recorder_max_lag': (1.0, 'lockstep: s of sim time the recorder may be behind the plant'),
    'real_time_factor': (10.0, "sim time per wall time in time_mode 'sim'"),
    'wait_for_subscribers': (['all=0'], "do not start the clock until each topic has this many "
                                      "subscribers: 'sensors/compass=2', 'all=1' = every topic"),
    'duration': (0.0, 'stop after this much simulated time, s (0 = run until stopped)'),
    'compass_rate_hz': (10.0, 'compass output rate, Hz (must divide the integration rate)'),
    'gyro_rate_hz': (10.0, 'rate gyro output rate, Hz'),
    'inclinometer_rate_hz': (10.0, 'inclinometer output rate, Hz'),
    'pressure_rate_hz': (10.0, 'pressure sensor output rate, Hz'),
    'dvl_rate_hz': (10.0, 'DVL output rate, Hz'),
    'propeller_rate_hz': (10.0, 'propeller speed counter output rate, Hz'),
    'ground_truth_rate_hz': (10.0, 'ground-truth odometry and fin angle rate, Hz'),
    'environment_file': ('', "sensor errors and ocean current YAML; '' = the package "
                             "default (config/environment.yaml), 'ideal' = config/ideal.yaml"),
    'seed': (0, 'seed of every random process (sensor errors, random current)'),
    'command_timeout': (2.0, 'plant time, s, without commands on a controlled channel before '
                             'its safe value is applied (0 = never)'),
    'safe_commands': (['rudder=0.0', 'stern_plane=0.0', 'propeller=0.0'],
                      "'channel=value' applied when commands stop (rad; propeller rad/s)"),
    'faults_file': ('', "YAML with a 'faults' list (e.g. the mission file); '' = none"),
    'wait_for_commands': (0.0, 'realtime/sim: before the clock starts, wait up to this many '
                               'wall seconds until every controlled channel has a matched '
                               'command publisher (lockstep always waits, lockstep_timeout)'),
    'command_sources': (['cmd/propeller=speed_controller', 'cmd/rudder=heading_controller',
                         'cmd/stern_plane=depth_controller', 'cmd/bow_planes=depth_controller'],
                        "the only publishers whose commands are used, 'topic=node[|node]' "
                        "(node names relative to the plant's namespace unless they start "
                        "with '/'; a topic without an entry takes any publisher); others are "
                        'reported as an ERROR on /diagnostics and ignored'),
    'max_command_rate_hz': (50.0, 'commands per publisher and channel beyond this average '
                                  'rate on the plant clock (burst 100: a lagging '
                                  'controller catching up) are dropped and reported, Hz'),
    'command_max_age': (2.0, "time_mode 'realtime': commands stamped more than this before "
                             'the plant clock are refused; in every mode a command stamped '
                             'after the plant clock (lockstep: more than this after the '
                             "instant being computed) is refused ('sim' only warns about "
                             'lagging commands: its lag is the machine falling behind), s'),
    'best_effort_commands': (False, 'subscribe the commands BEST_EFFORT (controllers across '
                                    'a lossy link; not with lockstep)'),
    'initial_speed': (1.0, 'initial surge speed, m/s (> 0)'),
    'initial_depth': (10.0, 'initial depth, m, positive down'),
    'initial_heading': (0.0, 'initial heading, rad clockwise from north'),
    'initial_shaft_speed': (-1.0, 'initial propeller speed, rad/s; < 0 = the speed that '
                                  'holds initial_speed'),
    'water_density': (1025.0, 'water density for the pressure sensor, kg/m^3'),
    'atmospheric_pressure': (101325.0, 'atmospheric pressure at the surface, Pa'),
    'sea_floor_depth': (60.0, 'depth of the flat sea floor, m'),
    'dvl_min_altitude': (0.5, 'DVL minimum bottom-track altitude, m'),
    'dvl_max_altitude': (90.0, 'DVL maximum bottom-track altitude, m'),
    'magnetic_declination': (0.0, 'magnetic declination, rad, east positive'),
    'pressure_offset': ([0.0, 0.0, 0.0], 'pressure port position, m, body FRD'),
    'dvl_offset': ([0.0, 0.0, 0.0], 'DVL position, m, body FRD'),
    'topic_namespace': ('', 'prefix for all topics; empty = the node namespace'),
    'world_frame': ('map', 'frame of ground-truth odometry (ENU)'),
    'base_frame': ('base_link', 'vehicle body frame (FLU)'),
}


CONFIG_DIR = Path(__file__).resolve().parent / 'config'


def _read_yaml(path: Path, parameter: str):
    """A YAML document named by a parameter, within bounded_yaml.FILE_LIMITS (a regular
    file of at most 1 MB, nesting, nodes and aliases bounded; a FIFO or device is refused
    without blocking); errors (ValueError) name the parameter and the file."""
    return bounded_yaml.load_file(path, f'{parameter} {path}',
                                  what=parameter.replace('_', ' '))


def load_environment(name: str) -> dict:
    """The sensor_errors and ocean_current sections of an environment YAML file."""
    path = Path(name) if name not in ('', 'ideal') else CONFIG_DIR / (
        'ideal.yaml' if name == 'ideal' else 'environment.yaml')
    doc = _read_yaml(path, 'environment_file')
    if not isinstance(doc, dict) or set(doc) - {'sensor_errors', 'ocean_current'}:
        raise ValueError(f'environment_file {path}: must be a mapping with the sections '
                         'sensor_errors and ocean_current only')
    return doc


def load_faults(name: str) -> tuple:
    """The faults section of a YAML file (e.g. a mission file); '' = none."""
    if not name:
        return ()
    path = Path(name)
    doc = _read_yaml(path, 'faults_file')
    if not isinstance(doc, dict):
        raise ValueError(f"faults_file {path}: must be a mapping with a 'faults' list")
    return parse_faults(doc.get('faults'), str(path))


def parse_wait_for(entries) -> dict:
    """['sensors/compass=2', 'all=1'] -> {'sensors/compass': 2, 'all': 1}."""
    out = {}
    for entry in entries:
        topic, sep, count = str(entry).rpartition('=')
        if not sep or not topic or not count.isdigit():
            raise ValueError(f"wait_for_subscribers entry {entry!r} must be 'topic=count'")
        out[topic] = int(count)
    return out


def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        for name, (default, description) in PARAMETERS.items():
            try:
                self.declare_parameter(name, default, ParameterDescriptor(
                    description=description, read_only=True))
            except ParameterException as exc:   # e.g. -p seed:=abc (wrong type)
                raise ValueError(f'parameter {name}: {exc}') from exc
        # Every parameter is read-only but rclpy's use_sim_time: refuse changing it too.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        g = self.get_parameter
        mode = g('time_mode').value
        if mode not in ('realtime', 'sim', 'lockstep'):
            raise ValueError(f"time_mode must be 'realtime', 'sim' or 'lockstep', got {mode!r}")
        self.lockstep = mode == 'lockstep'
        self.sim_mode = mode in ('sim', 'lockstep')
        self.factor = float(g('real_time_factor').value) if self.sim_mode else 1.0
        if not (math.isfinite(self.factor) and 0.0 < self.factor <= 1000.0):
            raise ValueError(f'real_time_factor must be in (0, 1000], got {self.factor}')
        rate = float(g('integration_rate_hz').value)
        step_ns = round(1e9 / rate) if math.isfinite(rate) and rate > 0 else 0
        if not (1.0 <= rate <= 1000.0) or abs(step_ns - 1e9 / rate) > 1e-6:
            raise ValueError(f'integration_rate_hz must be in [1, 1000] Hz with a whole '
                             f'number of nanoseconds per step, got {rate}')
        self.duration_ns = int(float(g('duration').value) * 1e9)
        self.wait_for = parse_wait_for(g('wait_for_subscribers').value)

        vehicle_file = g('vehicle_file').value or str(DEFAULT_VEHICLE_FILE)
        params = load_vehicle(vehicle_file, mss_head_signs=bool(g('mss_head_signs').value))
        model = NpsAuv2Model(params)
        n0 = float(g('initial_shaft_speed').value)
        initial = InitialConditions(speed=float(g('initial_speed').value),
                                    depth=float(g('initial_depth').value),
                                    heading=float(g('initial_heading').value),
                                    shaft_speed=None if n0 < 0 else n0)
        timeout = float(g('command_timeout').value)
        safe = {}
        for entry in g('safe_commands').value:
            channel, sep, value = str(entry).partition('=')
            try:
                safe[channel] = float(value)
            except ValueError:
                sep = ''
            if not sep:
                raise ValueError(f"safe_commands entry {entry!r} must be 'channel=number'")
        faults = FaultInjector(load_faults(g('faults_file').value),
                               fin_time_constant=params.actuator_time_constant)
        self.plant = Plant(model, initial, step_ns, command_timeout=timeout,
                           safe_commands=safe, faults=faults)
        self.active_faults = []
        self.sensor_cfg = sensors.SensorConfig(
            water_density=float(g('water_density').value),
            atmospheric_pressure=float(g('atmospheric_pressure').value),
            sea_floor_depth=float(g('sea_floor_depth').value),
            dvl_min_altitude=float(g('dvl_min_altitude').value),
            dvl_max_altitude=float(g('dvl_max_altitude').value),
            magnetic_declination=float(g('magnetic_declination').value),
            pressure_offset=tuple(float(v) for v in g('pressure_offset').value),
            dvl_offset=tuple(float(v) for v in g('dvl_offset').value),
            gravity=params.g)
        rates = {name: float(g(f'{name}_rate_hz').value) for name in SENSOR_NAMES}
        self.schedule = sensors.SensorSchedule(rate, rates)
        env = load_environment(g('environment_file').value)
        seed = int(g('seed').value)
        self.errors = build_error_models(env.get('sensor_errors'), seed, rates)
        self.ocean = OceanCurrent(env.get('ocean_current'), seed, step_ns)
        self.dvl_altitude = {}          # measurement stamp -> altitude, for delayed DVL samples
        self.world_frame = g('world_frame').value
        self.base_frame = g('base_frame').value

        ns = g('topic_namespace').value.rstrip('/')
        prefix = f'{ns}/' if ns else ''
        pub = self.create_publisher
        self.topic_names = {'odometry': 'ground_truth/odometry', 'fins': 'ground_truth/fins',
                            **{n: f'sensors/{n}' for n in SENSOR_NAMES[:-1]}}
        unknown = set(self.wait_for) - set(self.topic_names.values()) - {'all'}
        if unknown:
            raise ValueError(f'wait_for_subscribers names unknown topics {sorted(unknown)}')
        self.pubs = {
            'compass': pub(CompassHeading, prefix + 'sensors/compass', SENSOR_QOS),
            'gyro': pub(Imu, prefix + 'sensors/gyro', SENSOR_QOS),
            'inclinometer': pub(Inclinometer, prefix + 'sensors/inclinometer', SENSOR_QOS),
            'pressure': pub(FluidPressure, prefix + 'sensors/pressure', SENSOR_QOS),
            'dvl': pub(DvlVelocity, prefix + 'sensors/dvl', SENSOR_QOS),
            'propeller': pub(PropellerSpeed, prefix + 'sensors/propeller', SENSOR_QOS),
            'odometry': pub(Odometry, prefix + 'ground_truth/odometry', SENSOR_QOS),
            'fins': pub(FinAngles, prefix + 'ground_truth/fins', SENSOR_QOS),
        }
        self.clock_pub = pub(Clock, '/clock', CLOCK_QOS) if self.sim_mode else None
        self.diag_pub = pub(DiagnosticArray, '/diagnostics', SENSOR_QOS)
        self.cmd_subs = {}
        best_effort = bool(g('best_effort_commands').value)
        if best_effort and self.lockstep:
            raise ValueError('best_effort_commands cannot be used with time_mode lockstep '
                             '(the lockstep barrier needs every command)')
        # Lockstep: transient-local, so a command written before the match completed on
        # the controller's side still arrives (utm_auv_common.qos).
        cmd_qos = (COMMAND_QOS_BEST_EFFORT if best_effort
                   else COMMAND_QOS if self.lockstep else COMMAND_QOS_VOLATILE)
        self.source_policy = SourcePolicy(
            trusted_map(g('command_sources').value, self.get_namespace()),
            max_rate_hz=float(g('max_command_rate_hz').value), burst=100.0)
        if not self.source_policy.max_rate_hz > 0:
            raise ValueError('max_command_rate_hz must be > 0')
        self.trusted = TrustedSubscriber(self, self.source_policy, self._on_source_report,
                                         clock=lambda: self.plant.time_ns * 1e-9)
        max_age = float(g('command_max_age').value)
        if not (math.isfinite(max_age) and 0 < max_age <= 3600):
            raise ValueError(f'command_max_age must be in (0, 3600] s, got {max_age}')
        self.command_max_age_ns = int(max_age * 1e9)
        self.refused_stamps = 0
        for channel, msg_type in (('propeller', PropellerCommand), ('rudder', FinCommand),
                                  ('stern_plane', FinCommand), ('bow_planes', FinCommand)):
            self.cmd_subs[channel] = self.trusted.subscribe(
                msg_type, 'cmd/' + channel, prefix + 'cmd/' + channel,
                lambda m, c=channel: self._on_trusted_command(c, m), cmd_qos)

        from std_srvs.srv import Trigger
        from utm_auv_msgs.srv import InjectFault
        self.create_service(InjectFault, '~/inject_fault', self._on_inject_fault)
        self.create_service(Trigger, '~/clear_faults', self._on_clear_faults)
        self.max_lag = 0.0
        self.overruns = 0
        self.status_counts = {}
        self.status_every = int(round(1.0 / self.plant.dt))   # a status each 1 s of plant time
        self.last_warning = {}
        self.lag_warning = 0.5     # s of sim time: five control periods at 10 Hz
        self.barrier = None
        if self.lockstep:
            self.barrier = CommandBarrier(parse_channels(g('lockstep_commands').value, rate))
            unknown = set(self.barrier.divisors) - set(self.plant.command)
            if unknown:
                raise ValueError(f'lockstep_commands names unknown channels {sorted(unknown)}')
            self.lockstep_timeout = float(g('lockstep_timeout').value)
            self.wait_started = None
        # The recorder in the barrier: the newest instant it has acknowledged.
        ack_topic = g('recorder_ack_topic').value if self.lockstep else ''
        self.recorder_lag_ns = int(round(float(g('recorder_max_lag').value) * 1e9))
        if ack_topic and not 0 < self.recorder_lag_ns <= 60_000_000_000:
            raise ValueError('recorder_max_lag must be in (0, 60] s')
        self.recorder_acked_ns = -1 if ack_topic else None
        self.barrier_lost = set()        # lockstep channels whose publisher has gone
        self.cmd_publisher_seen = set()  # channels that have had a publisher
        self.recorder_wait_started = None
        self.recorder_waits = 0
        if ack_topic:
            self.create_subscription(Clock, ack_topic, self._on_recorder_ack, ACK_QOS)
        self.publishers_seen = None
        self.publishers_wait_start = None
        if self.lockstep:
            self.command_wait = tuple(self.barrier.divisors)
            self.command_wait_timeout = self.lockstep_timeout
        else:
            self.command_wait_timeout = float(g('wait_for_commands').value)
            self.command_wait = self.plant.watched if self.command_wait_timeout > 0 else ()
        self.wall_start = None
        self.stamp_base_ns = 0
        # The main loop calls _on_tick at next_tick_time() (wall clock); not a ROS timer,
        # which the EventsExecutor of this rclpy sometimes never fires.
        self.tick_period = 0.05 if self.lockstep else max(self.plant.dt / self.factor, 0.002)
        self.done = False
        self.get_logger().info(
            f'plant: {params.name}, {rate:g} Hz RK4, time_mode={mode}'
            + (f' x{self.factor:g}' if self.sim_mode else '')
            + f', initial u={initial.speed} m/s depth={initial.depth} m; '
            f"topics under '{self.resolve_topic_name(prefix + 'sensors')}'")

    def _subscribers_ready(self) -> bool:
        for topic, pub in self.pubs.items():
            need = self.wait_for.get(self.topic_names[topic], self.wait_for.get('all', 0))
            if pub.get_subscription_count() < need:
                return False
        if self.command_wait and not self._command_publishers_ready():
            return False
        return True

    def _command_publishers_ready(self) -> bool:
        """A command published before the plant's subscription is matched would be lost
        (lockstep) or the vehicle would run without control (the other modes), so wait
        until every channel in ``command_wait`` has a publisher (then 0.5 s more for the
        match to complete both ways), or ``command_wait_timeout`` has passed (missing
        ones are then reported: lockstep timeouts, or the command watchdog)."""
        now = time.monotonic()
        channels, timeout = self.command_wait, self.command_wait_timeout
        if self.publishers_seen is None:
            if all(self.cmd_subs[c].get_publisher_count() > 0 for c in channels):
                self.publishers_seen = now
                self.cmd_publisher_seen.update(channels)
            else:
                if self.publishers_wait_start is None:
                    self.publishers_wait_start = now
                if now - self.publishers_wait_start < timeout:
                    return False
                missing = [c for c in channels if self.cmd_subs[c].get_publisher_count() == 0]
                self.get_logger().error(f'{"lockstep: " if self.lockstep else ""}no publisher '
                                        f'of {missing} commands after {timeout:g} s: '
                                        'starting without')
                self.publishers_seen = now - 0.5
        return now - self.publishers_seen >= 0.5

    # ------------------------------------------------------------ commands
    def _on_source_report(self, untrusted: bool, text: str):
        if untrusted:
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        self.diagnose(DiagnosticStatus.ERROR if untrusted else DiagnosticStatus.WARN,
                      'command sources', text, self._source_counts())

    def _on_trusted_command(self, channel: str, msg):
        """A command from a trusted publisher within its rate: used when its stamp is
        plausible."""
        reason = self._implausible_stamp(msg)
        if reason:
            self.refused_stamps += 1
            text = f'{channel} command refused: {reason}'
            now = time.monotonic()
            if now - self.last_warning.get('stamp ' + channel, -math.inf) >= 1.0:
                self.last_warning['stamp ' + channel] = now
                self.get_logger().warning(text)
                self.diagnose(DiagnosticStatus.WARN, 'commands', text,
                              {'refused_stamps': self.refused_stamps})
            return
        self._on_command(channel, msg)

    def _source_counts(self) -> dict:
        p = self.source_policy
        return {'untrusted_commands': sum(p.rejected.values()),
                'dropped_commands': sum(p.dropped.values()),
                'untrusted_publishers': '; '.join(p.untrusted_publishers) or 'none'}

    def _implausible_stamp(self, msg) -> str:
        """Why a command's stamp cannot be the stamp of a sample this plant published
        recently ('' when it can). Lockstep checks only the future side here: the barrier
        counts the stale ones."""
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.wall_start is None:
            return ''               # before the clock starts nothing is applied anyway
        if self.barrier is not None:
            ref = self.barrier.waiting_for_ns if self.barrier.waiting_for_ns is not None \
                else self.plant.time_ns
            if t_ns > ref + self.command_max_age_ns:
                return (f'stamped {t_ns * 1e-9:.3f} s, more than command_max_age '
                        f'{self.command_max_age_ns * 1e-9:g} s after the instant being '
                        f'computed ({ref * 1e-9:.3f} s)')
            return ''
        now = self.stamp_base_ns + self.plant.time_ns
        if t_ns > now + self.plant.step_ns:
            return (f'stamped {t_ns * 1e-9:.3f} s, after the plant clock ({now * 1e-9:.3f} s): '
                    'no sample of that time exists yet')
        if not self.sim_mode and t_ns < now - self.command_max_age_ns:
            return (f'stamped {t_ns * 1e-9:.3f} s, more than command_max_age '
                    f'{self.command_max_age_ns * 1e-9:g} s before the plant clock '
                    f'({now * 1e-9:.3f} s)')
        return ''

    def _on_command(self, channel: str, msg):
        value = msg.angular_velocity if channel == 'propeller' else msg.angle
        if self.barrier is not None and channel in self.barrier.divisors:
            t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if not self.barrier.offer(channel, t_ns, value):
                self.get_logger().warning(
                    f'{channel} command stamped {t_ns * 1e-9:.3f} s is older than the '
                    f'instant being computed ({self.barrier.waiting_for_ns * 1e-9:.3f} s): '
                    'ignored', throttle_duration_sec=1.0)
            elif self.wall_start is not None:
                self._advance_lockstep()
            return
        self._check_lag(channel, msg)
        self._apply(channel, value)

    def _check_lag(self, channel: str, msg):
        """Free-running modes: warn when commands arrive computed from old samples (the
        graph does not keep up with the clock: lower real_time_factor or use lockstep)."""
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if t_ns == 0 or self.wall_start is None:
            return
        lag = (self.stamp_base_ns + self.plant.time_ns - t_ns) * 1e-9
        self.max_lag = max(self.max_lag, lag)
        if lag > self.lag_warning:
            self.get_logger().warning(
                f'{channel} command computed from samples {lag:.2f} s old: the graph is '
                'falling behind the clock (lower real_time_factor, or use lockstep)',
                throttle_duration_sec=5.0)

    def _apply(self, channel: str, value: float):
        result = self.plant.set_command(channel, value)
        if not result.accepted or result.clipped:
            # At most one warning per channel and second (counts are in the summary).
            now = time.monotonic()
            if now - self.last_warning.get(channel, -math.inf) >= 1.0:
                self.last_warning[channel] = now
                self.get_logger().warning(result.reason)
                self.diagnose(DiagnosticStatus.WARN, 'commands', result.reason,
                              {'clipped_' + channel: self.plant.clipped_count[channel],
                               'rejected_' + channel: self.plant.rejected_count[channel]})

    # ------------------------------------------------------------ lockstep
    def _on_recorder_ack(self, msg: Clock):
        t_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.recorder_acked_ns is not None and t_ns > self.recorder_acked_ns:
            self.recorder_acked_ns = t_ns
            if self.wall_start is not None and self.recorder_wait_started is not None:
                self._advance_lockstep()

    def _publishers_gone(self, channels) -> bool:
        """True when every one of these lockstep channels had a publisher and has none
        any more (its controller died): lockstep goes on without them, and the command
        watchdog drives them to their safe values, as in the other time modes. A channel
        that never had one is waited for (lockstep timeouts, counted)."""
        counts = {c: self.cmd_subs[c].get_publisher_count() for c in channels}
        self.cmd_publisher_seen.update(c for c, n in counts.items() if n > 0)
        if any(n > 0 or c not in self.cmd_publisher_seen for c, n in counts.items()):
            return False
        for c in channels:
            if c not in self.barrier_lost:
                self.barrier_lost.add(c)
                text = (f'lockstep: no {c} publisher any more: going on without its commands '
                        '(command watchdog)')
                self.get_logger().error(text)
                self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text, {})
        return True

    def _recorder_behind(self, t_ns: int) -> bool:
        """True (and the wait timed) while the recorder has not acknowledged the instant
        recorder_max_lag before t_ns."""
        if self.recorder_acked_ns is None or self.recorder_acked_ns >= t_ns - self.recorder_lag_ns:
            self.recorder_wait_started = None
            return False
        if self.recorder_wait_started is None:
            self.recorder_wait_started = time.monotonic()
            self.recorder_waits += 1
        return True

    def _advance_lockstep(self):
        """Integrate as far as the commands received (and the recorder) allow."""
        b = self.barrier
        while not self.done:
            due = b.due(self.plant.step_index)
            t_ns = self.plant.time_ns
            if due:
                if b.waiting_for_ns != t_ns:    # commands stamped before t_ns are stale now
                    b.waiting_for_ns = t_ns
                    self.wait_started = time.monotonic()
                missing = b.missing(due, t_ns)
                if missing and not self._publishers_gone(missing):
                    return
                if self._recorder_behind(t_ns):
                    return
                for channel, value in b.take(due, t_ns).items():
                    self._apply(channel, value)
            if self._duration_reached():
                return
            self._step_and_publish()

    def _duration_reached(self) -> bool:
        if self.duration_ns and self.plant.time_ns >= self.duration_ns and not self.done:
            self.done = True
            self.get_logger().info('duration reached: ' + self.summary())
        return self.done

    def _check_lockstep_timeout(self):
        b = self.barrier
        if b.waiting_for_ns is None or self.done:
            return
        if self.recorder_wait_started is not None and \
                time.monotonic() - self.recorder_wait_started >= self.lockstep_timeout:
            # A lost recorder is no reason to stop the vehicle: fly on without it.
            text = (f'lockstep: the recorder has acknowledged nothing after '
                    f'{self.recorder_acked_ns * 1e-9:.3f} s for {self.lockstep_timeout:g} s: '
                    'going on without waiting for it (the bag may be incomplete)')
            self.get_logger().error(text)
            self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text,
                          {'recorder_acked_s': round(self.recorder_acked_ns * 1e-9, 3)})
            self.recorder_acked_ns = self.recorder_wait_started = None
            self._advance_lockstep()
            return
        if time.monotonic() - self.wait_started < self.lockstep_timeout:
            return
        due = b.due(self.plant.step_index)
        missing = b.missing(due, b.waiting_for_ns)
        for c in missing:
            b.timeouts[c] += 1
        text = (f'lockstep: no {", ".join(missing)} command stamped '
                f'{b.waiting_for_ns * 1e-9:.3f} s within {self.lockstep_timeout:g} s: going on '
                f'with the last command (timeouts so far: {b.timeouts})')
        self.get_logger().error(text)
        self.diagnose(DiagnosticStatus.ERROR, 'lockstep', text,
                      {f'timeouts_{c}': n for c, n in b.timeouts.items()})
        for channel, value in b.take(due, b.waiting_for_ns).items():
            self._apply(channel, value)
        if not self._duration_reached():
            self._step_and_publish()
            self._advance_lockstep()

    # ---------------------------------------------------------------- time
    def next_tick_time(self, now: float) -> float:
        """Monotonic time of the next _on_tick: in the paced modes the nominal wall time of
        the next integration step, so each sample is published when its stamp comes due
        (not up to a tick later); otherwise (waiting, lockstep) tick_period from now."""
        if self.lockstep or self.wall_start is None:
            return now + self.tick_period
        return self.wall_start + (self.plant.step_index + 1) * self.plant.dt / self.factor

    def _on_tick(self):
        now = time.monotonic()
        if self.wall_start is None:
            if not self._subscribers_ready():
                return
            self.wall_start = now
            self.stamp_base_ns = 0 if self.sim_mode else self.get_clock().now().nanoseconds
            self.get_logger().info('subscribers ready: clock started')
            self._publish_due()
            if self.lockstep:
                self._advance_lockstep()
        if self.lockstep:
            self._check_lockstep_timeout()
            return
        target = int((now - self.wall_start) * self.factor / self.plant.dt + 1e-6)
        # Catch up after a stall, but never more than 1 s of simulated time per tick.
        target = min(target, self.plant.step_index + int(1.0 / self.plant.dt))
        if target - self.plant.step_index > 2:
            self.overruns += 1          # the plant fell behind its clock by > 2 steps
        while self.plant.step_index < target and not self.done:
            self._step_and_publish()

    def _step_and_publish(self):
        self.plant.current = self.ocean.at(self.plant.time_ns, self.plant.state[8])
        for channel in self.plant.check_commands():
            text = (f'no {channel} command for {self.plant.command_timeout_ns * 1e-9:g} s: '
                    f'{channel} set to its safe value {self.plant.safe_commands[channel]:g}')
            self.get_logger().error(text)
            self.diagnose(DiagnosticStatus.ERROR, 'command watchdog', text,
                          {f'lost_{c}': n for c, n in self.plant.commands_lost_count.items()})
        if self.plant.faults.faults:
            self._report_faults()
        if self.plant.step_index % self.status_every == 0 and self.plant.step_index:
            self._publish_status()
        self.plant.step()
        self._publish_due()
        if not self.lockstep:    # lockstep: done once the last instant's commands are in
            self._duration_reached()

    def _publish_status(self):
        """The periodic 'plant: status' diagnostic (each 1 s of plant time): ERROR while a
        channel runs on its safe value for lack of commands, WARN when commands were
        clipped or rejected, lockstep timed out or the plant overran since the last
        status, else OK."""
        p = self.plant
        parts, level = [], DiagnosticStatus.OK
        if p.commands_lost:
            level = DiagnosticStatus.ERROR
            parts.append(f'no commands, safe values on {sorted(p.commands_lost)}')
        counts = {'clipped': sum(p.clipped_count.values()),
                  'rejected': sum(p.rejected_count.values()),
                  'refused_stamps': self.refused_stamps,
                  'untrusted_commands': sum(self.source_policy.rejected.values()),
                  'dropped_commands': sum(self.source_policy.dropped.values()),
                  'overruns': self.overruns}
        if self.barrier is not None:
            counts['lockstep_timeouts'] = sum(self.barrier.timeouts.values())
        # WARN for what happened since the last status (totals are in the values).
        new = {k: v - self.status_counts.get(k, 0) for k, v in counts.items()}
        self.status_counts = counts
        if any(new.values()):
            level = max(level, DiagnosticStatus.WARN)
            parts.append(', '.join(f'{k} {v}' for k, v in new.items() if v)
                         + ' in the last second')
        self.diagnose(level, 'status', '; '.join(parts) or 'OK',
                      {**counts, 'sim_time_s': round(p.time_ns * 1e-9, 3),
                       'largest_command_lag_s': round(self.max_lag, 3)})

    # ---------------------------------------------------------------- faults
    def _report_faults(self):
        active = self.plant.faults.active(self.plant.time_ns)
        if active == self.active_faults:
            return
        started = [f for f in active if f not in self.active_faults]
        ended = [f for f in self.active_faults if f not in active]
        self.active_faults = active
        for f, what in [(f, 'started') for f in started] + [(f, 'ended') for f in ended]:
            text = f'fault {what} at {self.plant.time_ns * 1e-9:.2f} s: {describe(f)}'
            self.get_logger().warning(text)
        self.diagnose(DiagnosticStatus.WARN if active else DiagnosticStatus.OK, 'faults',
                      '; '.join(describe(f) for f in active) or 'no fault active',
                      {'active_faults': len(active)})

    def _on_inject_fault(self, request, response):
        """One fault entry (YAML text, at most bounded_yaml.REQUEST_LIMITS: 4096 bytes,
        8 levels, 64 nodes, 8 aliases), so a hostile request costs milliseconds at
        most: every refusal is success=false with one line saying why."""
        try:
            entry = bounded_yaml.parse_request(request.fault, '~/inject_fault')
            if isinstance(entry, dict) and 'at_s' not in entry:
                entry = {**entry, 'at_s': self.plant.time_ns * 1e-9}
            fault = parse_fault(entry, '~/inject_fault')
            if fault.kind == 'controller_kill':
                raise FaultError('controller_kill is carried out by the owner of the '
                                 'processes: call /auv/run_mission/inject_fault (run_mission.py)'
                                 ' or stop the process yourself')
            self.plant.faults.add(fault)
        except ValueError as exc:           # DocumentError, FaultError
            response.success, response.message = False, ' '.join(str(exc).split())
            self.get_logger().warning(f'inject_fault refused: {response.message}',
                                      throttle_duration_sec=1.0)
            return response
        response.success, response.message = True, describe(fault)
        self.get_logger().info(f'fault injected: {response.message}')
        return response

    def _on_set_parameters(self, params):
        """Run-time parameter sets: the plant's are read-only (rclpy refuses them before
        this); use_sim_time, rclpy's own, may not change either: the plant's clock and
        stamps follow time_mode, chosen at start."""
        from rcl_interfaces.msg import SetParametersResult
        for p in params:
            if p.name == 'use_sim_time' and self.has_parameter(p.name) \
                    and p.value != self.get_parameter(p.name).value:
                return SetParametersResult(successful=False, reason=(
                    f'use_sim_time cannot change at run time (it is '
                    f'{self.get_parameter(p.name).value}; the plant clock follows '
                    'time_mode, set at start)'))
        return SetParametersResult(successful=True)

    def _on_clear_faults(self, request, response):
        n = self.plant.faults.clear(t_ns=self.plant.time_ns)
        response.success, response.message = True, f'{n} active faults cleared'
        self.get_logger().info(response.message)
        return response

    def diagnose(self, level: bytes, what: str, message: str, values: dict):
        """Publish one diagnostic_msgs/DiagnosticStatus named 'plant: <what>'."""
        arr = DiagnosticArray()
        arr.header.stamp = stamp(self.stamp_base_ns + self.plant.time_ns)
        arr.status = [DiagnosticStatus(
            level=level, name=f'{self.get_name()}: {what}', message=message,
            hardware_id='utm_auv_sim', values=[KeyValue(key=k, value=str(v))
                                               for k, v in values.items()])]
        self.diag_pub.publish(arr)

    def summary(self) -> str:
        """The run summary: simulated and wall time, clipped/rejected commands, lockstep
        timeouts or the largest command lag."""
        sim = self.plant.time_ns * 1e-9
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        text = (f'{sim:g} s simulated in {wall:.2f} s wall'
                + (f' ({sim / wall:.1f}x)' if wall > 0 else '')
                + f'; clipped commands {self.plant.clipped_count}, '
                f'rejected {self.plant.rejected_count}')
        if self.barrier is not None:
            text += (f'; lockstep timeouts {self.barrier.timeouts}, '
                     f'stale commands {self.barrier.stale}')
        if self.recorder_waits:
            text += f'; waited for the recorder {self.recorder_waits} times'
        if any(self.plant.commands_lost_count.values()):
            text += f'; commands lost (safe values applied) {self.plant.commands_lost_count}' 
        else:
            text += f'; largest command lag {self.max_lag:.3f} s'
        return text

    def _publish_due(self):
        """Measure the sensors due at this step (true value -> error model), publish the
        samples whose release time has come (stamped when measured), ground truth."""
        t_local = self.plant.time_ns
        st = stamp(self.stamp_base_ns + t_local)
        due = self.schedule.due(self.plant.step_index)
        if self.clock_pub is not None and (due or not self.lockstep):
            self.clock_pub.publish(Clock(clock=st))
        x = self.plant.state
        cfg = self.sensor_cfg
        for name in due:
            if name == 'ground_truth':
                self._publish_ground_truth(st)
                continue
            if name == 'compass':
                true = sensors.compass(x, cfg)
            elif name == 'gyro':
                true = sensors.gyro_flu(x)
            elif name == 'inclinometer':
                true = sensors.inclinometer(x)
            elif name == 'pressure':
                true = sensors.pressure(x, cfg)
            elif name == 'dvl':
                true, altitude, _ = sensors.dvl(x, cfg)
                self.dvl_altitude[t_local] = altitude
            else:
                true = sensors.propeller(x)
            self.errors[name].measure(t_local, true)
        for name, model in self.errors.items():
            for sample in model.release(t_local):
                self._publish_sample(name, sample)

    def _publish_sample(self, name: str, sample):
        """One sensor message from an error-model sample (after the sensor faults). A
        dropped sample is not published, except the DVL's, which is published without
        bottom lock."""
        v = sample.value
        if self.plant.faults.faults:
            v = self.plant.faults.sensor(name, sample.stamp_ns, v)
        if name == 'compass':
            if v is None:
                return
            m = CompassHeading(heading=v, heading_variance=self._variance(name), magnetic=True)
            m.header.frame_id = self.base_frame
        elif name == 'gyro':
            if v is None:
                return
            m = Imu()
            m.header.frame_id = self.base_frame
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = v
            var = self._variance(name)
            m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = \
                m.angular_velocity_covariance[8] = var
            m.orientation_covariance[0] = -1.0          # REP-145: not provided
            m.linear_acceleration_covariance[0] = -1.0  # REP-145: not provided
        elif name == 'inclinometer':
            if v is None:
                return
            var = self._variance(name)
            m = Inclinometer(pitch=v[0], roll=v[1], pitch_variance=var, roll_variance=var)
            m.header.frame_id = self.base_frame
        elif name == 'pressure':
            if v is None:
                return
            m = FluidPressure(fluid_pressure=v, variance=self._variance(name))
            m.header.frame_id = 'pressure_link'
        elif name == 'dvl':
            altitude = self.dvl_altitude.pop(sample.stamp_ns, math.nan)
            m = DvlVelocity(bottom_lock=v is not None)
            m.header.frame_id = 'dvl_link'
            if v is not None:
                m.velocity.x, m.velocity.y, m.velocity.z = v
                m.altitude = altitude
            else:
                m.velocity.x = m.velocity.y = m.velocity.z = math.nan
                m.altitude = math.nan
                m.velocity_covariance[0] = -1.0
        else:
            if v is None:
                return
            m = PropellerSpeed(angular_velocity=v)
            m.header.frame_id = 'propeller'
        m.header.stamp = stamp(self.stamp_base_ns + sample.stamp_ns)
        self.pubs[name].publish(m)

    def _variance(self, name: str) -> float:
        """The white-noise variance of a sensor (0 when its noise is off)."""
        noise = self.errors[name].config.noise
        if not noise.enabled:
            return 0.0
        std = noise.std if isinstance(noise.std, (int, float)) else max(noise.std)
        return float(std) ** 2

    def tick(self):
        """node_runtime.run_node calls this at next_tick_time() (wall clock)."""
        self._on_tick()

    def finish(self, signal_name: str | None):
        """Stopped before the end of the run (a signal): say where."""
        if not self.done:
            print(f'plant: stopped: {self.summary()}', flush=True)

    def _publish_ground_truth(self, st: Time):
        x = self.plant.state
        odom = Odometry()
        odom.header.stamp = st
        odom.header.frame_id = self.world_frame
        odom.child_frame_id = self.base_frame
        pos = frames.ned_to_enu(x[6], x[7], x[8])
        odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = pos
        q = frames.orientation_enu_flu(x[9], x[10], x[11])
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        lin = frames.frd_to_flu(x[0], x[1], x[2])
        ang = frames.frd_to_flu(x[3], x[4], x[5])
        tw = odom.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = lin
        tw.angular.x, tw.angular.y, tw.angular.z = ang
        self.pubs['odometry'].publish(odom)
        fins = FinAngles(rudder=x[12], stern_plane=x[13], bow_plane_port=x[14],
                         bow_plane_starboard=x[15])
        fins.header.stamp = st
        fins.header.frame_id = self.base_frame
        self.pubs['fins'].publish(fins)


def main(args=None):
    return run_node(PlantNode, args, name='plant', error_types=(VehicleFileError,))


if __name__ == '__main__':
    sys.exit(main())
