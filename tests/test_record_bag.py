"""scripts/record_bag.py writes a rosbag2 (MCAP, metadata v9) bag that reads back with
rosbags, every message intact."""
import math

import pytest
import yaml

from ros_helpers import Probe

TOPICS = {  # topic: (type, messages in a 20 s run at its rate, t = 0 included)
    '/auv/sensors/compass': ('utm_auv_msgs/msg/CompassHeading', 201),
    '/auv/sensors/gyro': ('sensor_msgs/msg/Imu', 201),
    '/auv/sensors/inclinometer': ('utm_auv_msgs/msg/Inclinometer', 201),
    '/auv/sensors/pressure': ('sensor_msgs/msg/FluidPressure', 201),
    '/auv/sensors/dvl': ('utm_auv_msgs/msg/DvlVelocity', 201),
    '/auv/sensors/propeller': ('utm_auv_msgs/msg/PropellerSpeed', 201),
    '/auv/ground_truth/odometry': ('nav_msgs/msg/Odometry', 201),
    '/auv/ground_truth/fins': ('utm_auv_msgs/msg/FinAngles', 201),
}



def test_recorded_bag_reads_back_intact(procs, tmp_path):
    import importlib
    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'bag'
    raw = {}
    with Probe(procs.domain_id) as probe:
        for topic, (type_name, _) in TOPICS.items():
            pkg, kind, name = type_name.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.{kind}'), name)
            raw[topic] = []
            probe.node.create_subscription(cls, topic, lambda d, t=topic: raw[t].append(d),
                                           1000, raw=True)
        procs.start('recorder', 'record_bag.py', '-o', str(bag))
        procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=sim',
                    '-p', 'real_time_factor:=10.0', '-p', 'duration_s:=20.0',
                    '-p', 'environment_file:=ideal', '-p', 'wait_for_subscribers.all:=2')
        probe.spin_for(60.0, until=lambda: procs.procs['plant'].poll() is not None)
        assert procs.wait('plant', 10) == 0, procs.log('plant')
        # The last messages may still be on their way to this probe (a loaded machine).
        probe.spin_for(30.0, until=lambda: all(len(raw[t]) >= n for t, (_, n) in TOPICS.items()))
    assert procs.interrupt('recorder') == 0, procs.log('recorder')

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    for topic, (type_name, expected) in TOPICS.items():
        assert counts[topic] == expected, topic

    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        for topic, (type_name, expected) in TOPICS.items():
            conn = conns[topic]
            assert conn.msgtype == type_name
            assert conn.digest.startswith('RIHS01_')
            data = [d for _, _, d in reader.messages(connections=[conn])]
            # Byte-for-byte what a live subscriber received (the plant waited for both).
            assert [bytes(d) for d in data] == [bytes(d) for d in raw[topic]], topic
        pressures = [reader.deserialize(d, c.msgtype) for c, _, d in
                     reader.messages(connections=[conns['/auv/sensors/pressure']])]
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in pressures]
    assert stamps[0] == 0.0 and stamps[-1] == pytest.approx(20.0, abs=1e-9)
    assert pressures[0].fluid_pressure == pytest.approx(101325.0 + 1025.0 * 9.81 * 10.0)
    assert all(math.isfinite(m.fluid_pressure) for m in pressures)
