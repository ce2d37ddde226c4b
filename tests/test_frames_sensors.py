"""Frame conversions, sensor physics, the plant's command handling and time base, and
the controllers' setpoint history -- with numbers."""
import math
import random

import numpy as np
import pytest

from utm_auv_sim import frames as fr
from utm_auv_sim import sensors as sn
from utm_auv_sim import vehicle_model as vm
from utm_auv_sim.plant import CHANNELS, InitialConditions, Plant

DEG = math.pi / 180.0
TWO_PI = 2.0 * math.pi


# ============================================================== helpers
def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def r_ned_frd(roll, pitch, yaw):
    """Body FRD -> NED, zyx convention, built independently of the module."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rpy_from_quat(q):
    """Plain zyx roll/pitch/yaw of a quaternion (what a ROS tool would show)."""
    x, y, z, w = q
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def ang_diff(a, b):
    return abs(math.remainder(a - b, TWO_PI))


def random_attitudes(n, seed, max_pitch=80 * DEG):
    rng = random.Random(seed)
    return [(rng.uniform(-math.pi, math.pi), rng.uniform(-max_pitch, max_pitch),
             rng.uniform(-math.pi, math.pi)) for _ in range(n)]


_INDEX = {'u': vm.U, 'v': vm.V, 'w': vm.W, 'p': vm.P, 'q': vm.Q, 'r': vm.R,
          'depth': vm.Z, 'phi': vm.PHI, 'theta': vm.THETA, 'psi': vm.PSI, 'n': vm.N}


def state(**kw):
    """A model state vector (17) with the given components, zero elsewhere."""
    x = [0.0] * vm.STATE_SIZE
    for key, value in kw.items():
        x[_INDEX[key]] = float(value)
    return x


# ============================================================== frames
def test_position_and_vector_conversions():
    assert fr.ned_to_enu(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)
    assert fr.frd_to_flu(1.0, 2.0, 3.0) == (1.0, -2.0, -3.0)
    assert fr.flu_to_frd(*fr.frd_to_flu(1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)


def test_quat_from_euler_matches_rotation_matrix():
    for roll, pitch, yaw in random_attitudes(200, seed=1):
        q = fr.quat_from_euler_zyx(roll, pitch, yaw)
        assert math.isclose(sum(c * c for c in q), 1.0, abs_tol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(q), r_ned_frd(roll, pitch, yaw),
                                   atol=1e-12)


def test_round_trip_over_random_attitudes():
    for roll, pitch, yaw in random_attitudes(1000, seed=2):
        q = fr.orientation_enu_flu(roll, pitch, yaw)
        assert q[3] >= 0.0
        assert math.isclose(math.sqrt(sum(c * c for c in q)), 1.0, abs_tol=1e-12)
        r2, p2, y2 = fr.euler_ned_frd_from_enu_flu(q)
        assert ang_diff(r2, roll) < 1e-9
        assert abs(p2 - pitch) < 1e-9
        assert ang_diff(y2, yaw) < 1e-9


def test_quaternion_rotates_flu_vectors_like_the_ned_matrix():
    rng = random.Random(3)
    for roll, pitch, yaw in random_attitudes(300, seed=4, max_pitch=math.pi / 2):
        R_enu_flu = quat_to_matrix(fr.orientation_enu_flu(roll, pitch, yaw))
        R = r_ned_frd(roll, pitch, yaw)
        v_flu = [rng.uniform(-5, 5) for _ in range(3)]
        expected = fr.ned_to_enu(*(R @ np.array(fr.flu_to_frd(*v_flu))))
        np.testing.assert_allclose(R_enu_flu @ np.array(v_flu), expected, atol=1e-12)


def test_heading_north_level_faces_plus_y():
    q = fr.orientation_enu_flu(0.0, 0.0, 0.0)
    np.testing.assert_allclose(q, (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), atol=1e-15)
    roll, pitch, yaw = rpy_from_quat(q)
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12
    assert abs(yaw - 90 * DEG) < 1e-12
    np.testing.assert_allclose(quat_to_matrix(q) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(q) @ [0, 0, 1], [0, 0, 1], atol=1e-15)


def test_heading_east_level_is_enu_yaw_zero():
    q = fr.orientation_enu_flu(0.0, 0.0, 90 * DEG)
    np.testing.assert_allclose(q, (0.0, 0.0, 0.0, 1.0), atol=1e-15)
    roll, pitch, yaw = rpy_from_quat(q)
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12 and abs(yaw) < 1e-12


@pytest.mark.parametrize('psi_deg,enu_yaw_deg', [
    (180.0, -90.0), (270.0, 180.0), (45.0, 45.0), (30.0, 60.0), (-30.0, 120.0)])
def test_heading_maps_to_enu_yaw(psi_deg, enu_yaw_deg):
    _, _, yaw = rpy_from_quat(fr.orientation_enu_flu(0.0, 0.0, psi_deg * DEG))
    assert ang_diff(yaw, enu_yaw_deg * DEG) < 1e-12


def test_nose_up_pitch_is_negative_flu_pitch():
    """NED nose-up theta = +10 deg heading north: the nose points north and up, so in
    REP-103 (rotation about +y = left) the pitch is -10 deg, yaw +90 deg."""
    theta = 10 * DEG
    q = fr.orientation_enu_flu(0.0, theta, 0.0)
    roll, pitch, yaw = rpy_from_quat(q)
    assert abs(roll) < 1e-12
    assert abs(pitch - (-theta)) < 1e-12
    assert abs(yaw - 90 * DEG) < 1e-12
    nose = quat_to_matrix(q) @ [1, 0, 0]
    np.testing.assert_allclose(nose, [0.0, math.cos(theta), math.sin(theta)], atol=1e-15)


def test_starboard_down_roll_is_positive_flu_roll():
    phi = 20 * DEG
    q = fr.orientation_enu_flu(phi, 0.0, 90 * DEG)   # heading east: ENU yaw 0
    roll, pitch, yaw = rpy_from_quat(q)
    assert abs(roll - phi) < 1e-12 and abs(pitch) < 1e-12 and abs(yaw) < 1e-12
    # The left (port) axis tilts up: ENU z component of body y is +sin(phi).
    left = quat_to_matrix(q) @ [0, 1, 0]
    assert abs(left[2] - math.sin(phi)) < 1e-15


def test_wrap_2pi_edges():
    assert fr.wrap_2pi(-0.0) == 0.0
    assert fr.wrap_2pi(0.0) == 0.0
    assert fr.wrap_2pi(TWO_PI) == 0.0
    assert fr.wrap_2pi(-TWO_PI) == 0.0
    assert fr.wrap_2pi(4 * math.pi) == 0.0
    assert fr.wrap_2pi(math.pi) == math.pi
    assert fr.wrap_2pi(-math.pi) == math.pi
    assert fr.wrap_2pi(-1e-20) == 0.0               # rounds to 2 pi: must give 0
    assert fr.wrap_2pi(-1e-3) == pytest.approx(TWO_PI - 1e-3, abs=1e-15)
    assert fr.wrap_2pi(TWO_PI - 1e-12) == pytest.approx(TWO_PI - 1e-12, abs=1e-15)
    assert fr.wrap_2pi(7 * math.pi / 2) == pytest.approx(3 * math.pi / 2, abs=1e-14)
    assert fr.wrap_2pi(-7 * math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-14)


def test_wrap_pi_edges():
    assert fr.wrap_pi(math.pi) == math.pi
    assert fr.wrap_pi(-math.pi) == math.pi          # (-pi, pi]: -pi maps to +pi
    assert fr.wrap_pi(-0.0) == 0.0
    assert fr.wrap_pi(0.0) == 0.0
    assert fr.wrap_pi(TWO_PI) == 0.0
    assert fr.wrap_pi(3 * math.pi) == math.pi
    assert fr.wrap_pi(-3 * math.pi) == math.pi
    assert fr.wrap_pi(math.pi + 1e-9) == pytest.approx(-math.pi + 1e-9, abs=1e-15)
    assert fr.wrap_pi(-math.pi + 1e-9) == pytest.approx(-math.pi + 1e-9, abs=1e-15)
    assert fr.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2, abs=1e-15)


def test_wrap_ranges_random():
    rng = random.Random(5)
    values = [rng.uniform(-1000, 1000) for _ in range(3000)]
    values += [k * math.pi + d for k in range(-20, 21) for d in (-1e-15, 0.0, 1e-15)]
    for a in values:
        w2, w1 = fr.wrap_2pi(a), fr.wrap_pi(a)
        assert 0.0 <= w2 < TWO_PI, a
        assert -math.pi < w1 <= math.pi, a
        assert ang_diff(w2, a) < 1e-12 and ang_diff(w1, a) < 1e-12


# ============================================================== sensors
P_ATM = 101325.0
RHO = 1025.0
G = 9.81


def test_pressure_at_10_m_exact():
    cfg = sn.SensorConfig()
    x = state(depth=10.0)
    assert sn.pressure(x, cfg) == 101325 + 1025 * 9.81 * 10
    assert sn.pressure(x, cfg) == pytest.approx(201877.5, abs=1e-9)
    assert sn.pressure(state(depth=0.0), cfg) == 101325.0


def test_pressure_port_forward_with_nose_up_pitch_reads_shallower():
    cfg = sn.SensorConfig(pressure_offset=(2.0, 0.0, 0.0))
    x = state(depth=10.0, theta=10 * DEG)
    # The port 2 m ahead is raised by 2 sin(10 deg) = 0.347296 m.
    port_depth = 10.0 - 2.0 * math.sin(10 * DEG)
    assert port_depth == pytest.approx(9.652703644666139, abs=1e-12)
    assert sn.sensor_depth(x, cfg.pressure_offset) == pytest.approx(port_depth, abs=1e-12)
    expected = P_ATM + RHO * G * port_depth
    assert expected == pytest.approx(198385.348, abs=1e-3)   # 3492.15 Pa less than at 10 m
    assert sn.pressure(x, cfg) == pytest.approx(expected, abs=1e-7)
    assert sn.pressure(x, cfg) < sn.pressure(state(depth=10.0), sn.SensorConfig())
    # Nose down: deeper by the same amount.
    x_down = state(depth=10.0, theta=-10 * DEG)
    assert sn.pressure(x_down, cfg) == pytest.approx(P_ATM + RHO * G * (10 + 0.3472963553),
                                                     abs=1e-4)


def test_pressure_port_offsets_with_roll():
    # Port 1 m to starboard, 20 deg starboard down: deeper by sin(20 deg).
    cfg = sn.SensorConfig(pressure_offset=(0.0, 1.0, 0.0))
    x = state(depth=5.0, phi=20 * DEG)
    assert sn.sensor_depth(x, cfg.pressure_offset) == pytest.approx(
        5.0 + math.sin(20 * DEG), abs=1e-12)
    # Port 0.5 m below the origin, 30 deg roll: 0.5 cos(30 deg) below.
    cfg = sn.SensorConfig(pressure_offset=(0.0, 0.0, 0.5))
    x = state(depth=5.0, phi=30 * DEG)
    assert sn.sensor_depth(x, cfg.pressure_offset) == pytest.approx(
        5.0 + 0.5 * math.cos(30 * DEG), abs=1e-12)
    # Heading does not matter.
    cfg = sn.SensorConfig(pressure_offset=(2.0, 0.5, 0.3))
    ref = sn.pressure(state(depth=7.0, theta=5 * DEG, phi=3 * DEG), cfg)
    for psi in (0.3, 1.7, -2.5):
        assert sn.pressure(state(depth=7.0, theta=5 * DEG, phi=3 * DEG, psi=psi),
                           cfg) == pytest.approx(ref, abs=1e-9)


def test_depth_from_pressure_inverts():
    cfg = sn.SensorConfig()
    for d in [0.0, 0.001, 1.0, 10.0, 57.3, 100.0, 250.5, 999.9]:
        p = sn.pressure(state(depth=d), cfg)
        assert abs(sn.depth_from_pressure(p, RHO, P_ATM, G) - d) < 1e-9
    # Fresh water, other atmosphere, other gravity.
    cfg = sn.SensorConfig(water_density=1000.0, atmospheric_pressure=100000.0, gravity=9.80665)
    p = sn.pressure(state(depth=42.0), cfg)
    assert abs(sn.depth_from_pressure(p, 1000.0, 100000.0, 9.80665) - 42.0) < 1e-9
    assert sn.depth_from_pressure(101325.0 + 1025 * 9.81, RHO, P_ATM) == pytest.approx(1.0,
                                                                                      abs=1e-12)


@pytest.mark.parametrize('psi,decl,expected', [
    (0.0, 0.0, 0.0),
    (1.0, 0.0, 1.0),
    (-0.5, 0.0, TWO_PI - 0.5),
    (7.0, 0.0, 7.0 - TWO_PI),
    (1.0, 0.2, 0.8),                       # declination east: magnetic = true - decl
    (0.1, 0.2, TWO_PI - 0.1),              # wraps below zero
    (TWO_PI - 0.05, -0.1, 0.05),           # west declination, wraps above 2 pi
    (math.pi, math.pi, 0.0),
])
def test_compass(psi, decl, expected):
    cfg = sn.SensorConfig(magnetic_declination=decl)
    h = sn.compass(state(psi=psi), cfg)
    assert 0.0 <= h < TWO_PI
    assert h == pytest.approx(expected, abs=1e-12)


def test_inclinometer_grid():
    n = 0
    for pitch_deg in range(-85, 90, 5):
        for roll_deg in range(-175, 181, 5):
            for psi in (0.0, 2.0):
                pitch, roll = sn.inclinometer(state(theta=pitch_deg * DEG, phi=roll_deg * DEG,
                                                    psi=psi))
                assert abs(pitch - pitch_deg * DEG) < 1e-12
                assert ang_diff(roll, roll_deg * DEG) < 1e-12
                n += 1
    assert n == 35 * 72 * 2


def test_gyro_flu_signs():
    assert sn.gyro_flu(state(p=0.1, q=0.2, r=-0.3)) == (0.1, -0.2, 0.3)
    assert sn.gyro_flu(state(r=0.05))[2] == -0.05    # turning to starboard: FLU z negative


def test_dvl_lever_arm_yaw_rate_gives_sway():
    """DVL 1.5 m forward, yaw rate 0.2 rad/s (turning to starboard): the transducer
    moves to starboard at r * x = 0.3 m/s, FLU y = -0.3 m/s."""
    cfg = sn.SensorConfig(dvl_offset=(1.5, 0.0, 0.0))
    vel, alt, lock = sn.dvl(state(u=1.0, depth=10.0, r=0.2), cfg)
    assert lock is True
    assert vel == pytest.approx((1.0, -0.3, 0.0), abs=1e-15)
    assert alt == pytest.approx(50.0, abs=1e-12)
    # Aft DVL: the other way.
    cfg = sn.SensorConfig(dvl_offset=(-1.0, 0.0, 0.0))
    vel, _, _ = sn.dvl(state(u=1.0, depth=10.0, r=0.2), cfg)
    assert vel == pytest.approx((1.0, 0.2, 0.0), abs=1e-15)


def test_dvl_lever_arm_full_cross_product():
    ox, oy, oz = 1.2, -0.3, 0.4
    u, v, w, p, q, r = 1.5, 0.1, -0.05, 0.03, -0.02, 0.1
    cfg = sn.SensorConfig(dvl_offset=(ox, oy, oz))
    vel, _, lock = sn.dvl(state(u=u, v=v, w=w, p=p, q=q, r=r, depth=10.0), cfg)
    frd = np.array([u, v, w]) + np.cross([p, q, r], [ox, oy, oz])
    assert lock
    np.testing.assert_allclose(vel, fr.frd_to_flu(*frd), atol=1e-15)
    # By hand: vx = 1.5 + (-0.02)(0.4) - 0.1(-0.3) = 1.522
    assert vel[0] == pytest.approx(1.522, abs=1e-12)
    # vy = 0.1 + 0.1*1.2 - 0.03*0.4 = 0.208 -> FLU -0.208
    assert vel[1] == pytest.approx(-0.208, abs=1e-12)
    # vz = -0.05 + 0.03(-0.3) - (-0.02)(1.2) = -0.035 -> FLU +0.035
    assert vel[2] == pytest.approx(0.035, abs=1e-12)


def test_dvl_altitude_uses_transducer_depth():
    cfg = sn.SensorConfig(dvl_offset=(2.0, 0.0, 0.5), sea_floor_depth=60.0)
    _, alt, _ = sn.dvl(state(depth=10.0, theta=10 * DEG), cfg)
    assert alt == pytest.approx(60.0 - (10.0 - 2 * math.sin(10 * DEG)
                                        + 0.5 * math.cos(10 * DEG)), abs=1e-12)


@pytest.mark.parametrize('depth,alt,lock', [
    (100.0, 100.0, False),     # above the max altitude (90 m)
    (109.9, 90.1, False),
    (110.0, 90.0, True),       # range limits inclusive
    (115.0, 85.0, True),
    (199.0, 1.0, True),
    (199.5, 0.5, True),
    (199.75, 0.25, False),     # closer than the min altitude (0.5 m)
    (200.0, 0.0, False),
    (201.0, 0.0, False),       # below the floor: altitude reported as 0
])
def test_dvl_bottom_lock_range(depth, alt, lock):
    cfg = sn.SensorConfig(sea_floor_depth=200.0, dvl_max_altitude=90.0, dvl_min_altitude=0.5)
    vel, a, locked = sn.dvl(state(u=1.0, depth=depth), cfg)
    assert locked is lock
    assert a == pytest.approx(alt, abs=1e-9)
    if lock:
        assert vel == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    else:
        assert vel is None


def test_dvl_lock_lost_and_regained_along_a_dive():
    cfg = sn.SensorConfig(sea_floor_depth=200.0, dvl_max_altitude=90.0, dvl_min_altitude=0.5)
    locks = [sn.dvl(state(u=1.0, depth=d), cfg)[2] for d in (50, 105, 120, 199.2, 199.8, 150)]
    assert locks == [False, False, True, True, False, True]


@pytest.mark.parametrize('kw', [
    {'water_density': 0.0}, {'water_density': -1.0}, {'gravity': float('nan')},
    {'dvl_max_altitude': 0.0}, {'atmospheric_pressure': float('inf')},
    {'sea_floor_depth': float('nan')}, {'magnetic_declination': float('inf')},
    {'pressure_offset': (0.0, 0.0)}, {'dvl_offset': (0.0, float('nan'), 0.0)},
])
def test_sensor_config_validation(kw):
    with pytest.raises(ValueError):
        sn.SensorConfig(**kw)


def test_sensor_schedule():
    s = sn.SensorSchedule(100.0, {'pressure': 100.0, 'compass': 20.0, 'dvl': 5.0,
                                  'gyro': 100 / 3})
    assert s.divisors == {'pressure': 1, 'compass': 5, 'dvl': 20, 'gyro': 3}
    assert s.due(0) == ['pressure', 'compass', 'dvl', 'gyro']
    assert s.due(1) == ['pressure']
    assert s.due(3) == ['pressure', 'gyro']
    assert s.due(5) == ['pressure', 'compass']
    assert s.due(20) == ['pressure', 'compass', 'dvl']
    assert s.due(60) == ['pressure', 'compass', 'dvl', 'gyro']
    counts = {k: sum(k in s.due(i) for i in range(300)) for k in s.divisors}
    assert counts == {'pressure': 300, 'compass': 60, 'dvl': 15, 'gyro': 100}


@pytest.mark.parametrize('rate', [30.0, 40.0, 200.0, 101.0, 0.0, -10.0,
                                  float('nan'), float('inf')])
def test_sensor_schedule_rejects_rates(rate):
    with pytest.raises(ValueError):
        sn.SensorSchedule(100.0, {'dvl': rate})


# ============================================================== plant
@pytest.fixture(scope='module')
def model():
    return vm.NpsAuv2Model(vm.load_vehicle())


def test_plant_limits(model):
    plant = Plant(model, InitialConditions(), 10_000_000)
    assert plant.limit('rudder') == pytest.approx(20 * DEG, abs=1e-12)
    assert plant.limit('propeller') == pytest.approx(1500 * vm.RPM_TO_RAD_S, abs=1e-9)
    assert plant.limit('propeller') == pytest.approx(157.0796, abs=1e-4)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf'), 'abc', None])
def test_plant_rejects_non_finite_and_keeps_last(model, bad):
    plant = Plant(model, InitialConditions(), 10_000_000)
    assert plant.set_command('rudder', 0.1).accepted
    res = plant.set_command('rudder', bad)
    assert res.accepted is False and res.clipped is False
    assert res.applied == 0.1
    assert plant.command['rudder'] == 0.1
    assert plant.rejected_count == {'rudder': 1, 'stern_plane': 0, 'bow_planes': 0,
                                    'propeller': 0}
    assert plant.clipped_count['rudder'] == 0
    assert 'rejected' in res.reason


def test_plant_clips_with_counters(model):
    plant = Plant(model, InitialConditions(), 10_000_000)
    fin = plant.limit('rudder')
    res = plant.set_command('rudder', 1.0)
    assert res.accepted and res.clipped and res.applied == fin
    res = plant.set_command('stern_plane', -1.0)
    assert res.clipped and res.applied == -fin
    res = plant.set_command('stern_plane', -2.0)
    assert res.clipped and plant.command['stern_plane'] == -fin
    res = plant.set_command('propeller', 300.0)
    assert res.clipped and res.applied == plant.limit('propeller')
    assert 'clipped' in res.reason
    # Exactly at the limit and inside: not clipped.
    assert not plant.set_command('bow_planes', fin).clipped
    assert not plant.set_command('rudder', -0.2).clipped
    assert plant.command['rudder'] == -0.2
    assert plant.clipped_count == {'rudder': 1, 'stern_plane': 2, 'bow_planes': 0,
                                   'propeller': 1}
    assert plant.rejected_count == {c: 0 for c in CHANNELS}
    # Both bow planes from one command.
    assert plant.command_vector() == (-0.2, -fin, fin, fin, plant.limit('propeller'))


def test_the_fins_move_at_most_at_their_slew_rate(model):
    """A 20 deg rudder step: the fin follows its first-order lag (T = 0.1 s, 200 deg/s at
    the start) only within the vehicle's 40 deg/s slew rate, so it reaches 20 deg after
    about 0.5 s; with the rate limit off (the MSS actuator) it starts at 200 deg/s."""
    assert model.params.fin_rate_limit == pytest.approx(math.radians(40.0))
    rates = {}
    for label, m in (('limited', model),
                     ('mss', vm.NpsAuv2Model(vm.load_vehicle(fin_rate_limit=0.0)))):
        plant = Plant(m, InitialConditions(), 10_000_000)
        plant.set_command('rudder', 20 * DEG)
        angles = [plant.state[vm.DR]]
        for _ in range(100):                            # 1 s of 10 ms steps
            plant.step()
            angles.append(plant.state[vm.DR])
        rates[label] = np.diff(angles) / 0.01
        if label == 'limited':
            assert angles[40] < 17 * DEG and angles[-1] == pytest.approx(20 * DEG, abs=0.5 * DEG)
    assert np.max(rates['limited']) <= math.radians(40.0) * (1 + 1e-9)
    assert np.max(rates['mss']) > math.radians(150.0)


def test_plant_unknown_channel(model):
    plant = Plant(model, InitialConditions(), 10_000_000)
    with pytest.raises(KeyError):
        plant.set_command('thruster', 0.0)


def test_plant_integer_time_base(model):
    plant = Plant(model, InitialConditions(), 10_000_000)
    assert plant.time_ns == 0 and plant.dt == 0.01
    for _ in range(1000):
        plant.step()
    assert plant.step_index == 1000
    assert plant.time_ns == 10_000_000_000
    assert type(plant.time_ns) is int
    # A float accumulator would not be exact: the integer base is what makes stamps exact.
    acc = 0.0
    for _ in range(1000):
        acc += 0.01
    assert acc != 10.0


def test_plant_initial_state(model):
    plant = Plant(model, InitialConditions(speed=1.5, depth=20.0, heading=1.0), 5_000_000)
    assert plant.state[vm.U] == 1.5 and plant.state[vm.Z] == 20.0
    assert plant.state[vm.PSI] == 1.0
    n0 = vm.shaft_speed_for(model.params, 1.5)
    assert plant.state[vm.N] == n0 and plant.command['propeller'] == n0
    assert plant.command_vector()[:4] == (0.0, 0.0, 0.0, 0.0)
    plant = Plant(model, InitialConditions(shaft_speed=-20.0), 5_000_000)
    assert plant.command['propeller'] == -20.0 and plant.state[vm.N] == -20.0


@pytest.mark.parametrize('kw,match', [
    ({'speed': float('nan')}, 'speed'),
    ({'depth': float('inf')}, 'depth'),
    ({'heading': float('nan')}, 'heading'),
    ({'depth': -0.1}, 'depth'),
    ({'speed': 0.0}, 'speed'),
    ({'speed': -1.0}, 'speed'),
    ({'speed': 3.01}, 'speed'),
    ({'shaft_speed': 1000.0}, 'shaft speed'),
    ({'shaft_speed': -158.0}, 'shaft speed'),
    ({'shaft_speed': float('nan')}, 'shaft speed'),
])
def test_initial_conditions_validation(model, kw, match):
    with pytest.raises(ValueError, match=match):
        InitialConditions(**kw).validate(model)
    with pytest.raises(ValueError, match=match):
        Plant(model, InitialConditions(**kw), 10_000_000)


def test_initial_conditions_valid_edges(model):
    InitialConditions(speed=3.0, depth=0.0).validate(model)
    InitialConditions(shaft_speed=model.params.propeller_limit).validate(model)


@pytest.mark.parametrize('step_ns', [0, -10])
def test_plant_step_ns_must_be_positive(model, step_ns):
    with pytest.raises(ValueError):
        Plant(model, InitialConditions(), step_ns)


# ============================================================== SetpointHistory
from utm_auv_control.loop_runtime import SetpointBook as SetpointHistory  # noqa: E402


def test_setpoint_history_newest_at_or_before():
    h = SetpointHistory()
    assert h.at(0) is None
    h.add(100, 1.0, True)
    h.add(200, 2.0, False)
    assert h.at(99) is None
    assert h.at(100) == (1.0, True)
    assert h.at(199) == (1.0, True)
    assert h.at(200) == (2.0, False)
    assert h.at(10 ** 15) == (2.0, False)
    h.add(150, 1.5, True)                  # out of order
    assert h.at(149) == (1.0, True)
    assert h.at(150) == (1.5, True)
    assert h.at(199) == (1.5, True)
    assert h.at(200) == (2.0, False)


def test_setpoint_history_same_stamp_replaces():
    h = SetpointHistory()
    h.add(100, 1.0, True)
    h.add(200, 2.0, True)
    h.add(100, 9.0, False)
    assert h.at(100) == (9.0, False)
    assert h.at(150) == (9.0, False)
    assert h._stamps == [100, 200]
    assert len(h._values) == 2


def test_setpoint_history_is_bounded():
    h = SetpointHistory(keep=5)
    for k in range(1, 21):
        h.add(k * 10, float(k), True)
    assert h._stamps == [160, 170, 180, 190, 200]
    assert len(h._values) == 5
    assert h.at(159) is None               # older ones forgotten
    assert h.at(165) == (16.0, True)
    assert h.at(1000) == (20.0, True)
    h.add(175, 17.5, False)                # still bounded after an insertion
    assert h._stamps == [170, 175, 180, 190, 200]
    assert h.at(176) == (17.5, False)
    h64 = SetpointHistory()
    for k in range(200):
        h64.add(k, float(k), True)
    assert len(h64._stamps) == 64 and h64._stamps[0] == 136
