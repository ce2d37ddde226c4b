"""Nodes as processes: parameter sets (accepted at once / refused with a reason), a bad
mission file stops the mission node before it publishes, bad commands to the plant."""
import json
import math

import pytest

from ros_helpers import Probe

DEG = math.pi / 180



def stamp(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    return msg


def set_parameter(probe, node, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    client = probe.node.create_client(SetParameters, f'{node}/set_parameters')
    assert client.wait_for_service(timeout_sec=20.0)
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                           value=pv)]))
    probe.spin_for(10.0, until=future.done)
    return future.result().results[0]


def test_heading_gain_set_takes_effect_and_bad_values_are_refused(procs):
    from sensor_msgs.msg import Imu
    from utm_auv_msgs.msg import CompassHeading, FinCommand, Setpoint
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    procs.start('heading', 'heading_controller.py', '--ros-args',  # the probe plays the graph
                '-p', 'trusted_sources:=[sensors/*=/test_probe,setpoint/*=/test_probe]',
                '-p', 'output_deadband_rad:=0.0')          # the law alone, no deadband hold
    with Probe(procs.domain_id) as probe:
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        sp = probe.publisher(Setpoint, '/auv/setpoint/heading', latched)
        compass = probe.publisher(CompassHeading, '/auv/sensors/compass')
        gyro = probe.publisher(Imu, '/auv/sensors/gyro')
        probe.subscribe(FinCommand, '/auv/cmd/rudder')
        rudder = probe.received['/auv/cmd/rudder']
        sp.publish(stamp(Setpoint(value=10 * DEG, enabled=True), 0.0))
        assert probe.spin_for(20.0, until=lambda: probe.node.count_subscribers(
            '/auv/sensors/gyro') > 0 and probe.node.count_publishers('/auv/cmd/rudder') > 0)

        def sample(t):
            # The command computed from this sample carries its stamp (between samples
            # more than input_timeout apart the watchdog sends safe commands too).
            key = (int(t), int(round((t % 1) * 1e9)))
            mine = lambda: [m for m in rudder
                            if (m.header.stamp.sec, m.header.stamp.nanosec) == key]
            gyro.publish(stamp(Imu(), t))
            compass.publish(stamp(CompassHeading(heading=0.0), t))
            assert probe.spin_for(10.0, until=mine), procs.log('heading')
            return mine()[0]

        probe.spin_for(1.0)
        first = sample(1.0)
        # Default kp = 1.5: 10 deg error -> 15 deg rudder to starboard (negative).
        assert first.angle == pytest.approx(-15 * DEG, abs=0.01 * DEG)
        assert (first.header.stamp.sec, first.header.stamp.nanosec) == (1, 0)

        ok = set_parameter(probe, '/auv/heading_controller', 'kp_rad_per_rad', 1.0)
        assert ok.successful, ok.reason
        assert sample(1.1).angle == pytest.approx(-10 * DEG, abs=0.05 * DEG)

        # Refused with a reason (rclpy's range/type checks or our validation, whichever
        # comes first) that names the parameter and the value.
        for name, value in (('kp_rad_per_rad', -1.0), ('kp_rad_per_rad', math.nan),
                            ('max_rudder_rad', 2.0), ('kp_rad_per_rad', 'fast'),
                            ('kd_rad_per_rad_s', True)):
            res = set_parameter(probe, '/auv/heading_controller', name, value)
            assert not res.successful, (name, value)
            assert name in res.reason or 'type' in res.reason, res.reason
        # The refused sets changed nothing.
        assert sample(1.2).angle == pytest.approx(-10 * DEG, abs=0.05 * DEG)


def test_bad_mission_file_stops_the_node_before_it_publishes(procs, tmp_path):
    from utm_auv_msgs.msg import MissionStatus, Setpoint
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    bad = tmp_path / 'dive.yaml'
    bad.write_text('name: bad\nlegs:\n  - name: start\n    speed: {m_s: 1.0}\n'
                   '    heading: {deg: 0}\n    depth: {m: 10}\n    end: {duration_s: 5}\n'
                   '  - name: dive\n    speed: hold\n    heading: hold\n    depth: {m: -5}\n'
                   '    end: {duration_s: 5}\n')
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with Probe(procs.domain_id) as probe:
        probe.subscribe(Setpoint, '/auv/setpoint/depth', latched)
        probe.subscribe(MissionStatus, '/auv/mission/status', latched)
        procs.start('mission', 'mission.py', '--ros-args', '-p', f'mission_file:={bad}')
        assert procs.wait('mission', 30) == 2
        probe.spin_for(1.0)
        assert probe.received['/auv/setpoint/depth'] == []
        assert probe.received['/auv/mission/status'] == []
    log = procs.log('mission')
    assert "dive.yaml: leg 2 ('dive'): depth" in log and '-5' in log, log
    assert log.count('error:') == 1


def test_plant_rejects_nan_and_clips_out_of_range_commands(procs):
    from utm_auv_msgs.msg import FinAngles, FinCommand, PropellerCommand
    with Probe(procs.domain_id) as probe:
        probe.subscribe(FinAngles, '/auv/ground_truth/fins')
        fins = probe.received['/auv/ground_truth/fins']
        rudder = probe.publisher(FinCommand, '/auv/cmd/rudder')
        prop = probe.publisher(PropellerCommand, '/auv/cmd/propeller')
        procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=sim',
                    '-p', 'real_time_factor:=5.0', '-p', 'duration_s:=40.0',
                    '-p', 'wait_for_subscribers.ground_truth.fins:=1',
                    '-p', 'command_sources:=[cmd/*=/test_probe]',   # the probe commands
                    '-p', 'command_timeout_s:=0.0',     # single commands held
                    '-p', f'summary_file:={procs.log_dir / "plant_summary.json"}')
        assert probe.spin_for(20.0, until=lambda: len(fins) > 5 and probe.node.count_subscribers(
            '/auv/cmd/rudder') > 0)

        def now(msg):           # stamped like a controller's: with the newest sample's stamp
            msg.header.stamp = fins[-1].header.stamp
            return msg
        rudder.publish(now(FinCommand(angle=5 * DEG)))
        probe.spin_for(3.0)                          # 15 s sim: the lag has settled
        assert fins[-1].rudder == pytest.approx(5 * DEG, abs=1e-6)
        rudder.publish(now(FinCommand(angle=math.nan)))
        prop.publish(now(PropellerCommand(angular_velocity=math.inf)))
        probe.spin_for(1.5)
        assert fins[-1].rudder == pytest.approx(5 * DEG, abs=1e-6)   # last valid kept
        rudder.publish(now(FinCommand(angle=1.0)))     # 57 deg: clipped to 20 deg
        probe.spin_for(1.5)
        assert fins[-1].rudder == pytest.approx(20 * DEG, abs=1e-6)
        procs.wait('plant', 30)
    log = procs.log('plant')
    assert 'rudder command nan is not finite: rejected' in log
    assert 'propeller command inf is not finite: rejected' in log
    assert 'rudder command 1 outside +-0.3491: clipped to 0.3491' in log
    run = json.loads((procs.log_dir / 'plant_summary.json').read_text())['run']
    assert run['clipped_commands']['rudder'] == 1 and run['rejected_commands']['rudder'] == 1
