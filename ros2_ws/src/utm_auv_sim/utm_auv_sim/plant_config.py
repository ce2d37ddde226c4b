"""The plant's configuration, read in one place: its parameters (``PARAMETERS``, each
declared once with type, unit, range and description), the checks across them, and the
files they name (vehicle, environment, faults), giving one ``PlantConfig`` from which
``PlantConfig.runtime()`` builds the vehicle and its sensors (plant_runtime.py).

Parameter groups (ROS nested names: ``-p safe_commands.rudder_rad:=0.05`` on the command
line, ``safe_commands: {rudder: 0.05}`` in a parameters file):
  * ``lockstep_commands.<channel>``: the rate, Hz, at which lockstep awaits that
    channel's commands (0 = not awaited);
  * ``wait_for_subscribers.<topic>`` (``sensors.compass``, ``ground_truth.fins``, ...):
    the clock starts once that topic has this many subscribers, and every topic at least
    ``wait_for_subscribers.all``;
  * ``safe_commands.<channel>``: the value the command watchdog applies (rad, propeller
    rad/s).

``config/plant.yaml`` is ``params_yaml()`` (``python3 -m utm_auv_sim.plant_config``
prints it). No rclpy here.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from utm_auv_common import bounded_yaml
from utm_auv_common.parameters import Param, check, params_yaml as _params_yaml

from . import sensors
from .faults import parse_faults
from .lockstep import channel_divisors
from .plant import InitialConditions
from .vehicle_model import DEFAULT_VEHICLE_FILE, VehicleParams, load_vehicle

CONFIG_DIR = Path(__file__).resolve().parent / 'config'
TIME_MODES = ('realtime', 'sim', 'lockstep')
SENSOR_NAMES = ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller')
RATE_NAMES = SENSOR_NAMES + ('ground_truth',)
"""What the plant samples at its own rate (``<name>_rate_hz``)."""
TOPICS = {**{n: f'sensors/{n}' for n in SENSOR_NAMES},
          'odometry': 'ground_truth/odometry', 'fins': 'ground_truth/fins'}
"""Publisher key -> topic (relative to the node namespace or topic_namespace)."""
LOCKSTEP_CHANNELS = ('propeller', 'rudder', 'stern_plane', 'bow_planes')
WATCHED_CHANNELS = ('propeller', 'rudder', 'stern_plane')
"""The channels the command watchdog watches (with a safe_commands.<channel>)."""
FIN_RANGE = math.pi / 2            # rad: the declared range of a fin safe command
PROPELLER_RANGE = 1000.0           # rad/s: the declared range of the propeller's


def _wait_name(topic: str) -> str:
    return 'wait_for_subscribers.' + topic.replace('/', '.')


def _specs() -> dict:
    P = Param
    specs = [
        P('vehicle_file', '', 'vehicle YAML; empty = the package default (NPS AUV II)'),
        P('mss_head_signs', False, 'reproduce the two sign regressions of the newest MSS '
                                   'file'),
        P('integration_rate_hz', 100.0, 'model integration rate (RK4 step = 1/rate; a '
          'whole number of nanoseconds per step)', 'Hz', 1.0, 1000.0),
        P('time_mode', 'realtime', "'realtime' (wall clock, no /clock), 'sim' (publishes "
          '/clock at every model step, runs real_time_factor x wall clock) or '
          "'lockstep' (publishes /clock at every sensor instant, as fast as the graph "
          'computes)', choices=TIME_MODES),
        *[P(f'lockstep_commands.{c}', 10.0 if c != 'bow_planes' else 0.0,
            f'lockstep: rate at which the plant awaits {c} commands, stamped with the '
            "instant (the controller's trigger rate, dividing the integration rate; 0 = "
            'not awaited)', 'Hz', 0.0, 1000.0) for c in LOCKSTEP_CHANNELS],
        P('lockstep_timeout', 5.0, 'lockstep: wall time to wait for a due command before '
          'reporting an error and going on with the last command (settable at run time)',
          's', 0.01, 3600.0, read_only=False),
        P('recorder_ack_topic', '', 'lockstep: the bag recorder\'s acknowledgement topic '
          '(rosgraph_msgs/Clock); the plant passes instant t only once the recorder has '
          "acknowledged t - recorder_max_lag_s; '' = the recorder is not in the barrier"),
        P('recorder_max_lag', 1.0, 'lockstep: sim time the recorder may be behind the '
          'plant', 's', 0.001, 60.0),
        P('real_time_factor', 10.0, "sim time per wall time in time_mode 'sim' (settable "
          'at run time there)', '', 0.001, 1000.0, read_only=False),
        P(_wait_name('all'), 0, 'do not start the clock until every topic has at least '
          'this many subscribers', '', 0, 1000),
        *[P(_wait_name(topic), 0, f'do not start the clock until {topic} has this many '
            'subscribers', '', 0, 1000) for topic in TOPICS.values()],
        P('duration', 0.0, 'stop after this much simulated time (0 = run until stopped)',
          's', 0.0, 1e9),
        *[P(f'{n}_rate_hz', 10.0, d, 'Hz', 0.001, 1000.0) for n, d in (
            ('compass', 'compass output rate (must divide the integration rate)'),
            ('gyro', 'rate gyro output rate'),
            ('inclinometer', 'inclinometer output rate'),
            ('pressure', 'pressure sensor output rate'),
            ('dvl', 'DVL output rate'),
            ('propeller', 'propeller speed counter output rate'),
            ('ground_truth', 'ground-truth odometry and fin angle rate'))],
        P('environment_file', '', "sensor errors and ocean current YAML; '' = the package "
          "default (config/environment.yaml), 'ideal' = config/ideal.yaml"),
        P('seed', 0, 'seed of every random process (sensor errors, random current)', '',
          0, 2 ** 63 - 1),
        P('command_timeout', 2.0, 'plant time without commands on a controlled channel '
          'before its safe value is applied (0 = never)', 's', 0.0, 3600.0),
        P('safe_commands.rudder', 0.0, 'rudder angle applied when its commands stop '
          "(within the vehicle's fin limit)", 'rad', -FIN_RANGE, FIN_RANGE),
        P('safe_commands.stern_plane', 0.0, 'stern plane angle applied when its commands '
          "stop (within the vehicle's fin limit)", 'rad', -FIN_RANGE, FIN_RANGE),
        P('safe_commands.propeller', 0.0, 'shaft speed applied when its commands stop '
          "(within the vehicle's propeller limit)", 'rad/s', -PROPELLER_RANGE,
          PROPELLER_RANGE),
        P('faults_file', '', "YAML with a 'faults' list (e.g. the mission file); '' = none"),
        P('wait_for_commands', 0.0, 'realtime/sim: before the clock starts, wait up to this '
          'long (wall time) until every controlled channel has a matched command '
          'publisher; lockstep: the first instant waits up to this long (at least '
          'lockstep_timeout_s) for its commands, while the matches complete', 's', 0.0, 3600.0),
        P('command_sources', ['cmd/propeller=speed_controller', 'cmd/rudder=heading_controller',
                              'cmd/stern_plane=depth_controller',
                              'cmd/bow_planes=depth_controller'],
          "the only publishers whose commands are used, 'topic=node[|node]' (node names "
          "relative to the plant's namespace unless they start with '/'; a topic without "
          'an entry takes any publisher); others are reported as an ERROR on /diagnostics '
          'and ignored'),
        P('max_command_rate_hz', 50.0, 'commands per publisher and channel beyond this '
          'average rate on the plant clock (burst 100: a lagging controller catching up) '
          'are dropped and reported', 'Hz', 0.01, 1e6),
        P('command_max_age', 2.0, "time_mode 'realtime': commands stamped more than this "
          'before the plant clock are refused; in every mode a command stamped after the '
          'plant clock (lockstep: more than this after the instant being computed) is '
          "refused ('sim' only warns about lagging commands: its lag is the machine "
          'falling behind)', 's', 0.001, 3600.0),
        P('best_effort_commands', False, 'subscribe the commands BEST_EFFORT (controllers '
          'across a lossy link; not with lockstep)'),
        P('initial_speed', 1.0, 'initial surge speed (> 0: the surge model needs u > 0)',
          'm/s', 0.001, 3.0),
        P('initial_depth', 10.0, 'initial depth, positive down', 'm', 0.0, 11000.0),
        P('initial_heading', 0.0, 'initial heading, clockwise from north', 'rad',
          -2 * math.pi, 2 * math.pi),
        P('initial_shaft_speed', -1.0, 'initial propeller speed; < 0 = the speed that '
          "holds initial_speed_m_s (within the vehicle's propeller limit)", 'rad/s', -1.0,
          PROPELLER_RANGE),
        P('water_density', 1025.0, 'water density for the pressure sensor', 'kg/m^3',
          500.0, 2000.0),
        P('atmospheric_pressure', 101325.0, 'atmospheric pressure at the surface', 'Pa',
          0.0, 1e6),
        P('sea_floor_depth', 60.0, 'depth of the flat sea floor', 'm', 0.0, 11000.0),
        P('dvl_min_altitude', 0.5, 'DVL minimum bottom-track altitude', 'm', 0.0, 1000.0),
        P('dvl_max_altitude', 90.0, 'DVL maximum bottom-track altitude (>= '
          'dvl_min_altitude_m)', 'm', 0.001, 10000.0),
        P('magnetic_declination', 0.0, 'magnetic declination, east positive', 'rad',
          -math.pi, math.pi),
        P('pressure_offset', [0.0, 0.0, 0.0], 'pressure port position, body FRD (x, y, z)',
          'm', -100.0, 100.0, length=3),
        P('dvl_offset', [0.0, 0.0, 0.0], 'DVL position, body FRD (x, y, z)', 'm', -100.0,
          100.0, length=3),
        P('topic_namespace', '', 'prefix for all topics; empty = the node namespace'),
        P('world_frame', 'map', 'frame of ground-truth odometry (ENU)'),
        P('base_frame', 'base_link', 'vehicle body frame (FLU)'),
        P('summary_file', '', 'when the run ends (duration_s reached, or stopped by a '
          'signal): write its summary there as JSON (schema utm_auv.plant_summary v1, see '
          "plant_node.py); '' = none"),
    ]
    return {s.name: s for s in specs}


PARAMETERS: dict[str, Param] = _specs()
"""Every plant parameter, in declaration (and plant.yaml) order."""
RUN_TIME = tuple(name for name, spec in PARAMETERS.items() if not spec.read_only)
"""The parameters a running plant takes (the others are read-only)."""

YAML_HEADER = """\
Default parameters of the plant node, written by `python3 -m utm_auv_sim.plant_config`
from its declarations (utm_auv_sim/plant_config.py PARAMETERS; tests/test_config_files.py
keeps the two in step). Each comment: description, unit, range (enforced at start and
on every set). Nested keys are ROS's dotted names (safe_commands.rudder). Use with
  ros2 run utm_auv_sim plant --ros-args --params-file <this file>
  python3 scripts/plant.py --ros-args --params-file <this file>"""


def params_yaml() -> str:
    """The text of config/plant.yaml."""
    return _params_yaml('plant', PARAMETERS, YAML_HEADER)


# ------------------------------------------------------------------------- files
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


# ------------------------------------------------------------------------ config
@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant node reads from its parameters, checked, with the files
    loaded. Times in s unless the name says ns."""

    values: dict                       # parameter name -> value, as given
    time_mode: str
    real_time_factor: float            # 1 in realtime
    integration_rate_hz: float
    step_ns: int
    duration_ns: int
    wait_for: dict                     # topic -> subscribers needed before the clock starts
    vehicle: VehicleParams
    initial: InitialConditions
    command_timeout: float
    safe_commands: dict                # channel -> value
    faults: tuple
    sensor: sensors.SensorConfig
    rates_hz: dict                     # RATE_NAMES -> Hz
    environment: dict                  # sensor_errors, ocean_current sections
    seed: int
    lockstep_divisors: dict            # channel -> period in integration steps
    lockstep_timeout: float
    recorder_ack_topic: str
    recorder_max_lag_ns: int
    wait_for_commands: float
    command_sources: tuple
    max_command_rate_hz: float
    command_max_age_ns: int
    best_effort_commands: bool
    topic_namespace: str
    world_frame: str
    base_frame: str
    summary_file: str = ''
    watched: tuple = field(default=WATCHED_CHANNELS)

    @property
    def lockstep(self) -> bool:
        return self.time_mode == 'lockstep'

    @property
    def sim_mode(self) -> bool:
        """The modes with a simulated clock (/clock from 0)."""
        return self.time_mode in ('sim', 'lockstep')

    @classmethod
    def from_values(cls, given: dict | None = None) -> 'PlantConfig':
        """From parameter values (name -> value; a missing one takes its default).
        Raises ValueError (VehicleFileError for the vehicle file) with the reason."""
        given = dict(given or {})
        unknown = sorted(set(given) - set(PARAMETERS))
        if unknown:
            raise ValueError(f'unknown plant parameters {unknown}')
        v = {name: given.get(name, spec.default) for name, spec in PARAMETERS.items()}
        for name, spec in PARAMETERS.items():
            reason = check(spec, v[name])
            if reason:
                raise ValueError(reason)
        mode = v['time_mode']
        rate = float(v['integration_rate_hz'])
        step_ns = round(1e9 / rate)
        if abs(step_ns - 1e9 / rate) > 1e-6:
            raise ValueError(f'integration_rate_hz must be in [1, 1000] Hz with a whole '
                             f'number of nanoseconds per step, got {rate}')
        wait_all = v[_wait_name('all')]
        wait_for = {topic: max(wait_all, v[_wait_name(topic)]) for topic in TOPICS.values()}
        lockstep_rates = {c: float(v[f'lockstep_commands.{c}']) for c in LOCKSTEP_CHANNELS
                          if v[f'lockstep_commands.{c}'] > 0}
        divisors = channel_divisors(lockstep_rates, rate)
        if mode == 'lockstep' and v['best_effort_commands']:
            raise ValueError('best_effort_commands cannot be used with time_mode lockstep '
                             '(the lockstep barrier needs every command)')
        if v['dvl_min_altitude'] > v['dvl_max_altitude']:
            raise ValueError(f"dvl_min_altitude_m {v['dvl_min_altitude']!r} must be at most "
                             f"dvl_max_altitude_m {v['dvl_max_altitude']!r}")
        vehicle = load_vehicle(v['vehicle_file'] or str(DEFAULT_VEHICLE_FILE),
                               mss_head_signs=bool(v['mss_head_signs']))
        faults = load_faults(v['faults_file'])
        n0 = float(v['initial_shaft_speed'])
        sensor = sensors.SensorConfig(
            water_density=float(v['water_density']),
            atmospheric_pressure=float(v['atmospheric_pressure']),
            sea_floor_depth=float(v['sea_floor_depth']),
            dvl_min_altitude=float(v['dvl_min_altitude']),
            dvl_max_altitude=float(v['dvl_max_altitude']),
            magnetic_declination=float(v['magnetic_declination']),
            pressure_offset=tuple(float(x) for x in v['pressure_offset']),
            dvl_offset=tuple(float(x) for x in v['dvl_offset']),
            gravity=vehicle.g)
        return cls(
            values=v, time_mode=mode,
            real_time_factor=float(v['real_time_factor']) if mode != 'realtime' else 1.0,
            integration_rate_hz=rate, step_ns=step_ns,
            duration_ns=int(float(v['duration']) * 1e9), wait_for=wait_for,
            vehicle=vehicle,
            initial=InitialConditions(speed=float(v['initial_speed']),
                                      depth=float(v['initial_depth']),
                                      heading=float(v['initial_heading']),
                                      shaft_speed=None if n0 < 0 else n0),
            command_timeout=float(v['command_timeout']),
            safe_commands={c: float(v[f'safe_commands.{c}']) for c in WATCHED_CHANNELS},
            faults=faults, sensor=sensor,
            rates_hz={n: float(v[f'{n}_rate_hz']) for n in RATE_NAMES},
            environment=load_environment(v['environment_file']), seed=int(v['seed']),
            lockstep_divisors=divisors, lockstep_timeout=float(v['lockstep_timeout']),
            recorder_ack_topic=v['recorder_ack_topic'] if mode == 'lockstep' else '',
            recorder_max_lag_ns=int(round(float(v['recorder_max_lag']) * 1e9)),
            wait_for_commands=float(v['wait_for_commands']),
            command_sources=tuple(v['command_sources']),
            max_command_rate_hz=float(v['max_command_rate_hz']),
            command_max_age_ns=int(float(v['command_max_age']) * 1e9),
            best_effort_commands=bool(v['best_effort_commands']),
            topic_namespace=v['topic_namespace'].rstrip('/'),
            world_frame=v['world_frame'], base_frame=v['base_frame'],
            summary_file=v['summary_file'])

    def runtime(self):
        """The vehicle, its sensors and faults of this configuration (plant_runtime)."""
        from .plant_runtime import PlantRuntime
        from .vehicle_model import NpsAuv2Model
        return PlantRuntime(
            NpsAuv2Model(self.vehicle), self.initial, self.integration_rate_hz,
            rates_hz=self.rates_hz, sensor_config=self.sensor, environment=self.environment,
            seed=self.seed, command_timeout=self.command_timeout,
            safe_commands=self.safe_commands, faults=self.faults, watched=self.watched)


if __name__ == '__main__':
    sys.stdout.write(params_yaml())
