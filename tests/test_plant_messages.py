"""The plant's message builders (utm_auv_sim/messages.py) without DDS: frames, units,
covariances and stamps of every published message, from samples of the runtime."""
import math

import pytest

from utm_auv_msgs.msg import DvlVelocity
from utm_auv_sim import messages as msgs
from utm_auv_sim.plant import InitialConditions
from utm_auv_sim.plant_config import load_environment
from utm_auv_sim.plant_runtime import GroundTruth, PlantRuntime, SensorSample
from utm_auv_sim.sensors import SensorConfig
from utm_auv_sim import vehicle_model
from utm_auv_sim.vehicle_model import U, Z, NpsAuv2Model, load_vehicle

T = 12_345_678_901          # ns: 12 s + 345678901 ns
RHO_G = 1025.0 * 9.81


def assert_stamp(m, ns=T):
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(ns, 1_000_000_000)


def test_stamp_and_clock():
    assert (msgs.stamp(T).sec, msgs.stamp(T).nanosec) == (12, 345_678_901)
    assert (msgs.stamp(0).sec, msgs.stamp(0).nanosec) == (0, 0)
    c = msgs.clock(1_500_000_000)
    assert (c.clock.sec, c.clock.nanosec) == (1, 500_000_000)


def test_compass():
    m = msgs.sensor(SensorSample('compass', 0, 1.25, 1e-4), T, 'base_link')
    assert type(m).__name__ == 'CompassHeading'
    assert (m.heading, m.heading_variance, m.magnetic) == (1.25, 1e-4, True)
    assert m.header.frame_id == 'base_link'
    assert_stamp(m)


def test_gyro_is_flu_with_rep145_covariances():
    m = msgs.sensor(SensorSample('gyro', 0, (0.01, -0.02, 0.03), 4e-6), T, 'body')
    assert type(m).__name__ == 'Imu' and m.header.frame_id == 'body'
    assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == \
        (0.01, -0.02, 0.03)
    cov = list(m.angular_velocity_covariance)
    assert cov == [4e-6, 0, 0, 0, 4e-6, 0, 0, 0, 4e-6]
    assert m.orientation_covariance[0] == -1.0               # not provided
    assert m.linear_acceleration_covariance[0] == -1.0       # not provided
    assert list(m.orientation_covariance[1:]) == [0.0] * 8
    assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == (0, 0, 0, 1)
    assert_stamp(m)


def test_inclinometer_pressure_propeller():
    m = msgs.sensor(SensorSample('inclinometer', 0, (0.1, -0.2), 3e-6), T, 'base_link')
    assert (m.pitch, m.roll, m.pitch_variance, m.roll_variance) == (0.1, -0.2, 3e-6, 3e-6)
    assert m.header.frame_id == 'base_link'
    m = msgs.sensor(SensorSample('pressure', 0, 201_925.0, 250_000.0), T, 'base_link')
    assert type(m).__name__ == 'FluidPressure'
    assert (m.fluid_pressure, m.variance) == (201_925.0, 250_000.0)    # Pa, Pa^2
    assert m.header.frame_id == 'pressure_link'
    m = msgs.sensor(SensorSample('propeller', 0, 125.5), T, 'base_link')
    assert m.angular_velocity == 125.5 and m.header.frame_id == 'propeller'
    for name in ('inclinometer', 'propeller'):
        assert_stamp(msgs.sensor(SensorSample(name, 0, (0.0, 0.0) if name == 'inclinometer'
                                              else 0.0), T, 'base_link'))


def test_dvl_with_and_without_bottom_lock():
    m = msgs.sensor(SensorSample('dvl', 0, (1.5, -0.1, 0.02), 1e-6, 42.0), T, 'base_link')
    assert m.bottom_lock and m.header.frame_id == 'dvl_link'
    assert (m.velocity.x, m.velocity.y, m.velocity.z, m.altitude) == (1.5, -0.1, 0.02, 42.0)
    # As published since the first release: the DVL's covariance is not filled in with lock.
    assert list(m.velocity_covariance) == [0.0] * 9
    assert_stamp(m)
    assert m.status == DvlVelocity.STATUS_OK == 0
    m = msgs.sensor(SensorSample('dvl', 0, None, 1e-6), T, 'base_link')
    assert not m.bottom_lock and m.status == DvlVelocity.STATUS_NO_BOTTOM_LOCK
    assert all(math.isnan(v) for v in (m.velocity.x, m.velocity.y, m.velocity.z, m.altitude))
    assert m.velocity_covariance[0] == -1.0                  # unknown
    assert_stamp(m)
    m = msgs.sensor(SensorSample('dvl', 0, None, 1e-6, dropout=True), T, 'base_link')
    assert not m.bottom_lock and m.status == DvlVelocity.STATUS_DROPOUT
    assert math.isnan(m.velocity.x) and math.isnan(m.altitude)


def test_unknown_sensor_is_an_error():
    with pytest.raises(ValueError, match="no message for sensor 'sonar'"):
        msgs.sensor(SensorSample('sonar', 0, 1.0), T, 'base_link')


def state(**values) -> list:
    """A model state from named indices (vehicle_model.U ... N)."""
    x = [0.0] * vehicle_model.STATE_SIZE
    for name, value in values.items():
        x[getattr(vehicle_model, name)] = value
    return x


def test_odometry_is_enu_to_flu():
    # 10 m deep, 3 m north, 4 m east, heading east, surging 1.5 m/s, sinking 0.2 m/s,
    # turning to starboard at 0.1 rad/s.
    x = state(X=3.0, Y=4.0, Z=10.0, PSI=math.pi / 2, U=1.5, V=0.1, W=0.2, P=0.01, Q=0.02,
              R=0.1)
    m = msgs.odometry(x, T, 'map', 'base_link')
    assert (m.header.frame_id, m.child_frame_id) == ('map', 'base_link')
    assert_stamp(m)
    p = m.pose.pose.position
    assert (p.x, p.y, p.z) == (4.0, 3.0, -10.0)              # ENU: east, north, up
    o = m.pose.pose.orientation
    assert (o.x, o.y, o.z, o.w) == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-12)  # east
    t = m.twist.twist
    assert (t.linear.x, t.linear.y, t.linear.z) == (1.5, -0.1, -0.2)    # FLU
    assert (t.angular.x, t.angular.y, t.angular.z) == (0.01, -0.02, -0.1)
    north = msgs.odometry(state(PSI=0.0), T, 'map', 'base_link').pose.pose.orientation
    s = math.sqrt(0.5)
    assert (north.x, north.y, north.z, north.w) == pytest.approx((0, 0, s, s), abs=1e-12)
    # Nose up 10 deg (marine pitch +): FLU pitches about -y, i.e. the quaternion's
    # rotation lifts the x axis.
    up = msgs.odometry(state(THETA=math.radians(10), PSI=math.pi / 2), T, 'map',
                       'base_link').pose.pose.orientation
    assert up.y == pytest.approx(-math.sin(math.radians(5)), abs=1e-12)
    assert msgs.odometry(state(PHI=0.1), T, 'map', 'b').pose.pose.orientation.x != 0.0


def test_fin_angles_from_the_actuator_states():
    x = state(DR=0.1, DS=-0.2, DBP=0.03, DBS=-0.04)
    m = msgs.fin_angles(x, T, 'base_link')
    assert (m.rudder, m.stern_plane, m.bow_plane_port, m.bow_plane_starboard) == \
        (0.1, -0.2, 0.03, -0.04)
    assert m.header.frame_id == 'base_link'
    assert_stamp(m)


def test_diagnostics():
    arr = msgs.diagnostics(T, b'\x02', 'plant: command watchdog', 'no rudder command',
                           {'lost_rudder': 1, 'x': 0.5})
    assert_stamp(arr)
    (s,) = arr.status
    assert (s.level, s.name, s.message, s.hardware_id) == (
        b'\x02', 'plant: command watchdog', 'no rudder command', 'utm_auv_sim')
    assert [(kv.key, kv.value) for kv in s.values] == [('lost_rudder', '1'), ('x', '0.5')]


def test_runtime_samples_become_messages_with_the_node_clock_base():
    """A sample of the runtime (plant time) published with a wall-clock base, as the
    realtime node does: the stamp is base + measurement time."""
    model = NpsAuv2Model(load_vehicle())
    rt = PlantRuntime(model, InitialConditions(depth=20.0), 100.0,
                      environment=load_environment('ideal'),
                      sensor_config=SensorConfig(sea_floor_depth=200.0, gravity=model.params.g))
    rt.advance_to(1_000_000_000)
    base = 1_700_000_000_000_000_000
    inst = rt.instant()
    out = {s.name: msgs.sensor(s, base + s.stamp_ns, 'base_link') for s in inst.samples}
    assert set(out) == {'compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller'}
    for m in out.values():
        assert_stamp(m, base + 1_000_000_000)
    assert out['pressure'].fluid_pressure == pytest.approx(101325.0 + RHO_G * rt.state[Z],
                                                           rel=1e-12)
    assert out['pressure'].variance == 0.0                   # ideal: noise off
    assert not out['dvl'].bottom_lock                        # 180 m above the floor
    truth = inst.ground_truth
    assert isinstance(truth, GroundTruth) and truth.stamp_ns == 1_000_000_000
    odom = msgs.odometry(truth.state, base + truth.stamp_ns, 'map', 'base_link')
    assert odom.pose.pose.position.z == -truth.state[Z]
    assert odom.twist.twist.linear.x == truth.state[U]
