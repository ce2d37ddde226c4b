"""The plant node as its own process: every sensor topic at its configured rate, and
the documented reaction to fin commands."""
import math

import pytest

from ros_helpers import Probe, ros_name

RATES = {'compass': 10.0, 'gyro': 10.0, 'inclinometer': 10.0, 'pressure': 10.0,
         'dvl': 10.0, 'propeller': 10.0}



def stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_plant_publishes_every_sensor_at_its_rate_and_obeys_fin_signs(procs):
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import FluidPressure, Imu
    from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, FinAngles, FinCommand, Inclinometer,
                                  PropellerSpeed)
    types = {'compass': CompassHeading, 'gyro': Imu, 'inclinometer': Inclinometer,
             'pressure': FluidPressure, 'dvl': DvlVelocity, 'propeller': PropellerSpeed}
    with Probe(procs.domain_id) as probe:
        for name, t in types.items():
            probe.subscribe(t, f'/auv/sensors/{name}')
        probe.subscribe(Odometry, '/auv/ground_truth/odometry')
        probe.subscribe(FinAngles, '/auv/ground_truth/fins')
        rudder = probe.publisher(FinCommand, '/auv/cmd/rudder')
        stern = probe.publisher(FinCommand, '/auv/cmd/stern_plane')
        procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=sim',
                    '-p', 'real_time_factor:=10.0', '-p', 'duration_s:=60.0', '-p', 'environment_file:=ideal', '-p', 'wait_for_subscribers.all:=1',
                    '-p', 'command_timeout_s:=0.0',   # one command held for the whole run
                    # this probe is the trusted source of both fin commands
                    '-p', 'command_sources:=[cmd/rudder=/test_probe,cmd/stern_plane=/test_probe]')
        assert probe.spin_for(30.0, until=lambda: len(probe.received['/auv/sensors/dvl']) >= 10), \
            procs.log('plant')
        # Turn: +10 deg rudder must turn the vehicle to port; +5 deg stern plane dives.
        # Stamped like a controller's command: with the newest sample's stamp.
        newest = probe.received['/auv/sensors/dvl'][-1].header.stamp
        cmd_rudder, cmd_stern = FinCommand(angle=math.radians(10.0)), \
            FinCommand(angle=math.radians(5.0))
        cmd_rudder.header.stamp = cmd_stern.header.stamp = newest
        rudder.publish(cmd_rudder)
        stern.publish(cmd_stern)
        # Until the plant has ended and the probe has taken every topic's last sample:
        # the plant exits once its samples are acknowledged, which is when they sit in
        # this reader's queue, not when a loaded probe has called back for them.
        probe.spin_for(30.0, until=lambda: procs.procs['plant'].poll() is not None and all(
            probe.received[f'/auv/sensors/{name}']
            and stamp_s(probe.received[f'/auv/sensors/{name}'][-1]) >= 60.0 - 1e-9
            for name in RATES))
    assert procs.wait('plant', 10) == 0, procs.log('plant')

    for name, rate in RATES.items():
        msgs = probe.received[f'/auv/sensors/{name}']
        stamps = [stamp_s(m) for m in msgs]
        # From the first sample t = 0 to the end of the 60 s run, every sample
        # arrived, spaced exactly 1/rate apart in sim time.
        assert stamps[0] == 0.0 and stamps[-1] == pytest.approx(60.0, abs=1e-9), name
        assert len(msgs) == round((stamps[-1] - stamps[0]) * rate) + 1, name
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert min(gaps) == pytest.approx(1.0 / rate, abs=1e-6), name
        assert max(gaps) == pytest.approx(1.0 / rate, abs=1e-6), name

    compass = probe.received['/auv/sensors/compass']
    gyro = probe.received['/auv/sensors/gyro']
    incl = probe.received['/auv/sensors/inclinometer']
    press = probe.received['/auv/sensors/pressure']
    # Initially straight and level at 10 m, heading north.
    assert compass[0].heading == pytest.approx(0.0, abs=1e-9)
    assert press[0].fluid_pressure == pytest.approx(101325.0 + 1025.0 * 9.81 * 10.0, rel=1e-9)
    assert gyro[0].orientation_covariance[0] == -1.0
    # After the commands: turning to port, i.e. heading decreasing through north to
    # below 355 deg, and a positive FLU yaw rate (REP-103: counter-clockwise seen from above).
    assert math.degrees(compass[-1].heading) < 355.0
    assert math.degrees(compass[-1].heading) > 180.0
    assert gyro[-1].angular_velocity.z > 0.01
    # Diving: nose down (negative marine pitch) and pressure rising.
    assert min(m.pitch for m in incl) < math.radians(-3.0)
    assert press[-1].fluid_pressure > press[0].fluid_pressure + 1025.0 * 9.81 * 2.0
    odom = probe.received['/auv/ground_truth/odometry']
    assert odom[-1].pose.pose.position.z < -12.0      # ENU z up: deeper than 12 m


def test_commands_only_from_trusted_publishers_with_plausible_stamps(procs):
    """A second publisher on cmd/rudder (another node on the domain) is ignored and named
    in an ERROR on /diagnostics; its flood (up to 2 kHz) does not delay the trusted
    stern-plane commands on the vehicle's clock; a trusted command with an implausible
    stamp is refused with the reason."""
    from diagnostic_msgs.msg import DiagnosticArray
    from utm_auv_msgs.msg import FinAngles, FinCommand
    with Probe(procs.domain_id, name='depth_controller') as trusted:
        trusted.subscribe(FinAngles, '/auv/ground_truth/fins')
        trusted.subscribe(DiagnosticArray, '/diagnostics')
        stern = trusted.publisher(FinCommand, '/auv/cmd/stern_plane')
        procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=sim',
                    '-p', 'real_time_factor:=2.0', '-p', 'duration_s:=60.0',
                    '-p', 'environment_file:=ideal', '-p', 'wait_for_subscribers.all:=0',
                    '-p', 'command_timeout_s:=0.0',
                    '-p', 'command_sources:=[cmd/stern_plane=/depth_controller,'
                          'cmd/rudder=heading_controller]')
        fins = trusted.received['/auv/ground_truth/fins']
        assert trusted.spin_for(30.0, until=lambda: len(fins) >= 5), procs.log('plant')
        # Another process on the domain (its own GIL and core share, as a peer on the
        # network would be) floods cmd/rudder at up to 2 kHz with +20 deg.
        procs.start('intruder', 'intruder.py')
        # The flood is on: the intruder has sent its first 500 commands.
        assert trusted.spin_for(30.0, until=lambda: 'sent 500' in procs.log('intruder')), \
            procs.log('intruder')
        # A far-future stern-plane command is refused; a trusted one with the plant's
        # newest stamp is applied within the fin lag despite the flood.
        future = FinCommand(angle=math.radians(-10.0))
        future.header.stamp.sec = fins[-1].header.stamp.sec + 100
        stern.publish(future)
        cmd = FinCommand(angle=math.radians(8.0))
        cmd.header.stamp = fins[-1].header.stamp
        stern.publish(cmd)
        assert trusted.spin_for(30.0, until=lambda: fins[-1].stern_plane > math.radians(7.5))
        applied = next(f for f in fins if f.stern_plane > math.radians(7.5))
        trusted.spin_for(2.0)
        sent_during = procs.log('intruder').count('sent ')
    delay = stamp_s(applied) - stamp_s(cmd)
    diags = [s for arr in trusted.received['/diagnostics'] for s in arr.status]
    assert sent_during >= 2                       # >= 1000 rogue commands around the test
    # On the vehicle's clock: 0.28 s for the fin's first-order lag (0.1 s) to reach 7.5 of
    # 8 deg, the rest is the command's way to the plant (0.2 s unflooded, at x2 and 10 Hz).
    print(f'trusted command applied {delay:.2f} s after its stamp, flood on')
    assert 0.28 <= delay < 1.0, delay
    assert max(abs(f.rudder) for f in fins) < 1e-9   # the intruder never moved the rudder
    assert min(f.stern_plane for f in fins) > math.radians(-0.5)  # the future one was refused
    untrusted = [s for s in diags if s.name == 'plant: command sources']
    assert untrusted and untrusted[0].level == b'\x02'
    # Named, or -- when its node's discovery information has not arrived within the 2 s
    # grace (5 s) on a loaded machine -- by its GID; ignored either way.
    assert ('/intruder' in untrusted[0].message or 'unnamed publisher (gid ' in
            untrusted[0].message) and 'not a trusted source' in untrusted[0].message
    refused = [s for s in diags if 'refused' in s.message and 'after the plant clock' in s.message]
    assert refused, [s.message for s in diags]


def test_realtime_plant_refuses_zero_and_stale_command_stamps(procs):
    from diagnostic_msgs.msg import DiagnosticArray
    from utm_auv_msgs.msg import FinAngles, FinCommand
    with Probe(procs.domain_id, name='heading_controller') as probe:
        probe.subscribe(FinAngles, '/auv/ground_truth/fins')
        probe.subscribe(DiagnosticArray, '/diagnostics')
        rudder = probe.publisher(FinCommand, '/auv/cmd/rudder')
        procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=realtime',
                    '-p', 'duration_s:=30.0', '-p', 'environment_file:=ideal',
                    '-p', 'command_timeout_s:=0.0',
                    '-p', 'command_sources:=[cmd/rudder=/heading_controller]')
        fins = probe.received['/auv/ground_truth/fins']
        assert probe.spin_for(30.0, until=lambda: len(fins) >= 5), procs.log('plant')
        for sec in (0, fins[-1].header.stamp.sec - 5, -3):   # 1970, 5 s stale, negative
            m = FinCommand(angle=math.radians(10.0))
            m.header.stamp.sec = sec
            m.header.stamp.nanosec = fins[-1].header.stamp.nanosec
            rudder.publish(m)
        probe.spin_for(1.5)
        assert max(abs(f.rudder) for f in fins) < 1e-9       # none of them was applied
        ok = FinCommand(angle=math.radians(10.0))
        ok.header.stamp = fins[-1].header.stamp
        rudder.publish(ok)
        assert probe.spin_for(10.0, until=lambda: fins[-1].rudder > math.radians(9.5))
    refused = [s.message for arr in probe.received['/diagnostics'] for s in arr.status
               if 'command refused' in s.message]
    assert refused and 'more than command_max_age 2 s before the plant clock' in refused[0]


# ------------------------------------------------------------------- parameters
@pytest.fixture
def plant_node():
    """plant_node(**parameters): a PlantNode in this process (its own domain, localhost),
    destroyed at the end of the test."""
    import os

    import rclpy
    from rclpy.parameter import Parameter
    from ros_helpers import fresh_domain_id
    from utm_auv_sim.plant_node import PlantNode
    domain = fresh_domain_id()
    saved = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    nodes = []

    def make(**params):
        node = PlantNode(context=context, parameter_overrides=[     # core names, by ROS name
            Parameter(ros_name('plant', k), value=v)
            for k, v in {'environment_file': 'ideal', **params}.items()])
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    if saved is None:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    else:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = saved


def _set(node, name, value):
    from rclpy.parameter import Parameter
    (result,) = node.set_parameters([Parameter(name, value=value)])
    return result


def test_plant_parameters_are_declared_with_units_and_ranges_and_checked_on_set(plant_node):
    node = plant_node(time_mode='sim', real_time_factor=10.0,
                      **{'safe_commands.rudder': 0.05, 'wait_for_subscribers.all': 2})
    assert node.plant.safe_commands['rudder'] == 0.05
    assert node.wait_for['sensors/dvl'] == 2
    d = node.describe_parameter('safe_commands.rudder_rad')
    assert d.read_only and d.description.endswith('[rad]')
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        pytest.approx((-math.pi / 2, math.pi / 2))
    assert node.describe_parameter('wait_for_subscribers.sensors.gyro').integer_range[0] \
        .to_value == 1000
    # Read-only: refused by rclpy, naming it.
    r = _set(node, 'safe_commands.rudder_rad', 0.0)
    assert not r.successful and 'safe_commands.rudder_rad' in r.reason
    # real_time_factor is taken at run time in sim: checked, then applied (the pace).
    node._on_tick()                                   # the clock starts
    assert _set(node, 'real_time_factor', 2.5).successful
    assert node.factor == 2.5 and node.tick_period == pytest.approx(0.004)
    assert node.get_parameter('real_time_factor').value == 2.5
    for bad in (0.0, math.nan, 5000.0):
        r = _set(node, 'real_time_factor', bad)
        assert not r.successful and 'real_time_factor' in r.reason, r.reason
    assert node.factor == 2.5
    r = _set(node, 'lockstep_timeout_s', 1.0)           # not this time mode
    assert not r.successful and 'used in time_mode lockstep only' in r.reason
    r = _set(node, 'use_sim_time', True)
    assert not r.successful and 'use_sim_time cannot change' in r.reason


def test_plant_run_time_parameters_by_time_mode(plant_node):
    realtime = plant_node()
    r = _set(realtime, 'real_time_factor', 2.0)
    assert not r.successful and 'used in time_mode sim only (this plant runs realtime)' \
        in r.reason
    assert realtime.factor == 1.0
    lockstep = plant_node(time_mode='lockstep', lockstep_timeout=0.5,
                          **{'lockstep_commands.bow_planes': 5.0})
    assert lockstep.barrier.divisors == {'propeller': 10, 'rudder': 10, 'stern_plane': 10,
                                         'bow_planes': 20}
    assert _set(lockstep, 'lockstep_timeout_s', 2.0).successful
    assert lockstep.lockstep_timeout == lockstep.command_wait_timeout == 2.0


@pytest.mark.parametrize('params, reason', [
    ({'safe_commands.rudder': 2.0}, 'parameter safe_commands.rudder_rad = 2.0 rad is out of '
                                    'range [-1.5708, 1.5708] rad'),
    ({'safe_commands.rudder': 1}, 'write it with a decimal point'),
    ({'lockstep_commands.rudder': 30.0, 'time_mode': 'lockstep'}, 'must divide'),
    ({'time_mode': 'fast'}, "must be one of 'realtime', 'sim', 'lockstep'"),
])
def test_plant_start_values_are_checked_with_the_reason(plant_node, params, reason):
    with pytest.raises(ValueError) as exc:
        plant_node(**params)
    assert reason in str(exc.value)
