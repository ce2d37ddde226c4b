"""Plausibility of sensor samples (utm_auv_control/plausibility.py): physical ranges and
rates of change with numbers, the reference and reporting rules, the loop guard and the
supervisor feed with it, and the controller nodes as processes fed implausible samples
(gyro 10 rad/s, DVL 1e6 m/s, compass 7 rad): the command stays what it is without them,
and the loop flies its safe output when they persist."""
import math
import time

import pytest

from utm_auv_control.plausibility import Limits, Plausibility
from utm_auv_control.supervisor import Envelope, Reading, Supervisor
from utm_auv_control.watchdog import LoopGuard

DEG = math.pi / 180
RHO_G = 1025.0 * 9.81
P_ATM = 101325.0


def depth_pa(z):
    return P_ATM + RHO_G * z


# ---------------------------------------------------------------- physical ranges
@pytest.mark.parametrize('sensor, good, bad, text', [
    ('compass', 0.0, 2 * math.pi, 'heading 6.283 rad outside [0, 2pi)'),
    ('compass', 6.28, 7.0, 'heading 7 rad outside [0, 2pi)'),
    ('compass', 3.0, -0.01, 'heading -0.01 rad outside'),
    ('gyro', (0.0, 2.12, 2.12), (0.0, 0.0, 10.0), 'body rate |w| 10 rad/s beyond 3 rad/s'),
    ('gyro', (3.0, 0.0, 0.0), (2.2, 2.2, 0.0), '|w| 3.111 rad/s'),
    ('inclinometer', (math.pi / 2, math.pi), (1.58, 0.0), 'pitch 1.58 rad outside [-pi/2, pi/2]'),
    ('inclinometer', (-math.pi / 2, -math.pi), (0.0, 3.15), 'roll 3.15 rad outside [-pi, pi]'),
    ('pressure', 50_000.0, 49_999.0, '49999 Pa outside [50000, 1.01566e+07] Pa'),
    ('pressure', depth_pa(1000.0), depth_pa(1000.01), 'outside [50000, 1.01566e+07] Pa'),
    ('dvl', (6.0, 8.0, 0.0), (1e6, 0.0, 0.0), 'velocity |v| 1e+06 m/s beyond 10 m/s'),
    ('dvl', (1.0, 0.0, 0.0, 1000.0), (1.0, 0.0, 0.0, -0.1), 'altitude -0.1 m outside'),
    ('propeller', -314.15, 314.2, 'shaft speed 314.2 rad/s beyond +-314.16 rad/s'),
    ('gyro', (0.0, 0.0, 0.0), (0.0, math.nan, 0.0), 'value nan is not a finite number'),
    ('dvl', (1.0, 0.0, 0.0), (1.0, 0.0), 'sample has 2 values, expected 3 or 4'),
])
def test_physical_ranges_accept_the_bound_and_reject_beyond(sensor, good, bad, text):
    # Separate checkers: the first sample of each has no rate reference.
    assert Plausibility().check(sensor, 0.0, good).ok
    v = Plausibility().check(sensor, 0.0, bad)
    assert not v.ok and v.first and text in v.reason and v.reason.startswith(sensor)


def test_pressure_range_follows_the_water_parameters():
    lim = Limits(atmospheric_pressure=95_000.0, water_density=1000.0, gravity=9.8)
    assert lim.max_pressure == pytest.approx(95_000.0 + 9_800_000.0)
    assert Plausibility(lim).check('pressure', 0.0, 9_894_000.0).ok
    assert not Plausibility(lim).check('pressure', 0.0, 9_896_000.0).ok
    for bad in ({'max_depth': 0.0}, {'water_density': math.nan}, {'gravity': -9.8},
                {'min_pressure': 2e7}, {'max_body_rate': True}):
        with pytest.raises(ValueError, match='plausibility'):
            Limits(**bad)


# ------------------------------------------------------------------ rates of change
def test_depth_rate_limit_is_5_m_s_plus_half_a_metre():
    p = Plausibility()
    assert p.check('pressure', 10.0, depth_pa(10.0)).ok
    # 0.1 s later: 0.5 + 5 * 0.1 = 1.0 m allowed.
    assert p.check('pressure', 10.1, depth_pa(10.99)).ok
    v = p.check('pressure', 10.2, depth_pa(12.1))
    assert not v.ok and 'depth changed by 1.11 m in 0.1 s' in v.reason
    assert '= 1 m' in v.reason                      # allowed: 5 * 0.1 + 0.5 m


def test_heading_change_wraps_across_north_and_is_bounded_by_the_gyro_bound():
    p = Plausibility()
    assert p.check('compass', 0.0, 6.2).ok
    assert p.check('compass', 0.1, 0.05).ok         # 0.133 rad across north
    v = p.check('compass', 0.2, 0.5)                 # 0.45 > 3 * 0.1 + 0.1
    assert not v.ok and 'heading changed by 0.45 rad in 0.1 s' in v.reason


def test_gyro_dvl_and_attitude_steps():
    p = Plausibility()
    assert p.check('gyro', 0.0, (0.0, 0.0, 0.0)).ok
    assert p.check('gyro', 0.1, (0.0, 0.0, 1.09)).ok       # 10 * 0.1 + 0.1 = 1.1
    assert not p.check('gyro', 0.2, (0.0, 0.0, 2.3)).ok    # |change| 1.21
    assert p.check('dvl', 0.0, (1.5, 0.0, 0.0)).ok
    assert not p.check('dvl', 0.1, (0.4, 0.0, 0.0)).ok     # 1.1 > 5 * 0.1 + 0.5
    assert p.check('inclinometer', 0.0, (0.0, 3.1)).ok
    assert p.check('inclinometer', 0.1, (0.3, -3.1)).ok    # roll 0.083 across +-pi
    v = p.check('inclinometer', 0.2, (0.7, -3.1))
    assert not v.ok and 'pitch changed by 0.4 rad' in v.reason
    # The propeller has no rate limit (the shaft follows a step within 0.1 s).
    assert p.check('propeller', 0.0, 150.0).ok and p.check('propeller', 0.1, -150.0).ok


def test_a_rejected_sample_does_not_move_the_reference_and_a_real_jump_is_accepted_later():
    p = Plausibility()
    assert p.check('pressure', 0.0, depth_pa(10.0)).ok
    # A one-sample spike to 500 m: rejected; the next 10 m sample is fine.
    assert not p.check('pressure', 0.1, depth_pa(500.0)).ok
    assert p.check('pressure', 0.2, depth_pa(10.0)).ok
    # A real step of 20 m: rejected until 5 m/s * dt + 0.5 m covers it (dt >= 3.9 s).
    accepted = [k for k in range(1, 60)
                if p.check('pressure', 0.2 + 0.1 * k, depth_pa(30.0)).ok]
    assert accepted[0] == 39 and accepted == list(range(39, 60))
    # A backwards stamp within the allowance is accepted but does not become the reference.
    assert p.check('pressure', 3.0, depth_pa(30.2)).ok
    assert p.reference['pressure'][0] == pytest.approx(0.2 + 5.9)


def test_each_episode_is_reported_once():
    p = Plausibility()
    firsts = [p.check('gyro', 0.1 * k, (0.0, 0.0, 10.0 if 3 <= k < 8 or k == 10 else 0.0))
              for k in range(12)]
    assert [v.ok for v in firsts] == [True] * 3 + [False] * 5 + [True] * 2 + [False, True]
    assert [k for k, v in enumerate(firsts) if v.first] == [3, 10]
    assert p.rejected['gyro'] == 6
    with pytest.raises(KeyError, match='unknown sensor'):
        p.check('sonar', 0.0, 1.0)


# ------------------------------------------------------ guard and supervisor with it
def test_implausible_samples_do_not_feed_the_loop_watchdog():
    g = LoopGuard(('compass', 'gyro'), 1.0, 0.0, 20 * DEG, plausibility=Plausibility())
    for k in range(10):
        t = 0.1 * k
        assert g.feed('compass', t, 0.01 * k).ok
        assert g.feed('gyro', t, (0.0, 0.0, 0.001 * k)).ok
    assert not g.evaluate(0.9).safe
    # The gyro reads 10 rad/s from t = 1.0 s: the loop trips 1 s after its last valid
    # sample (t = 0.9 s), as with a lost gyro.
    for k in range(10, 25):
        t = 0.1 * k
        g.feed('compass', t, 0.01 * k)
        v = g.feed('gyro', t, (0.0, 0.0, 10.0))
        assert not v.ok and v.first == (k == 10)
        d = g.evaluate(t)
        assert d.safe == (t > 1.9 + 1e-9), t
    assert d.stale == ('gyro',) and 'gyro (last valid sample 1.50 s ago' in d.reason
    # Without a Plausibility (or with value None) every sample feeds it.
    plain = LoopGuard(('gyro',), 1.0, 0.0)
    assert plain.feed('gyro', 0.0, (0.0, 0.0, 10.0)).ok and plain.watchdog.last['gyro'] == 0.0


def test_implausible_samples_are_not_fresh_for_the_supervisor():
    sup = Supervisor(Envelope(), sensors=('dvl', 'compass'), plausibility=Plausibility())
    sup.begin(0.0)
    for k in range(60):
        t = k / 8                       # 8 Hz: times exact in binary
        sup.feed('compass', t, (0.01 * k,))
        v = sup.feed('dvl', t, (1e6 if k >= 10 else 1.0 + 0.001 * k, 0.0, 0.0, 40.0))
        assert v.ok == (k < 10)
        violation = sup.check(t, Reading())
        if t <= 9 / 8 + 2.0:            # the last valid sample at 9/8 s
            assert violation is None, t
        else:
            assert 'no valid dvl sample for 2.12 s' in violation.reason
            break
    assert t == 26 / 8
    # The propeller is not age-supervised, but its value is checked.
    assert not sup.feed('propeller', 0.0, (400.0,)).ok


# ------------------------------------------------------------- nodes as processes
def _stamp(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    return msg


def _imu(t, x=0.0, y=0.0, z=0.0):
    from sensor_msgs.msg import Imu
    m = _stamp(Imu(), t)
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = x, y, z
    return m


def _heading_inputs(t, k, bad):
    from utm_auv_msgs.msg import CompassHeading
    heading = 7.0 if bad == 'compass' else 0.001 * (k % 7)
    return [('/auv/sensors/gyro', _imu(t, z=10.0 if bad == 'gyro' else 0.0001 * (k % 7))),
            ('/auv/sensors/compass', _stamp(CompassHeading(heading=heading), t))]


def _speed_inputs(t, k, bad):
    from utm_auv_msgs.msg import DvlVelocity
    m = _stamp(DvlVelocity(bottom_lock=True, altitude=30.0), t)
    m.velocity.x = 1e6 if bad == 'dvl' else 0.95 + 0.0001 * (k % 7)
    return [('/auv/sensors/dvl', m)]


def _depth_inputs(t, k, bad):
    from sensor_msgs.msg import FluidPressure
    from utm_auv_msgs.msg import Inclinometer
    return [('/auv/sensors/gyro', _imu(t, y=10.0 if bad == 'gyro' else 0.0001 * (k % 7))),
            ('/auv/sensors/inclinometer', _stamp(Inclinometer(pitch=0.0001 * (k % 7)), t)),
            ('/auv/sensors/pressure', _stamp(FluidPressure(
                fluid_pressure=depth_pa(9.0) + (k % 7)), t))]


LOOPS = {
    # loop: (script, command topic, setpoint, inputs, bad samples, safe output)
    'heading': ('heading_controller.py', '/auv/cmd/rudder', -10 * DEG, _heading_inputs,
                ('gyro', 'compass'), 0.0),
    'speed': ('speed_controller.py', '/auv/cmd/propeller', 1.0, _speed_inputs, ('dvl',),
              1000 * 2 * math.pi / 60),
    'depth': ('depth_controller.py', '/auv/cmd/stern_plane', 10.0, _depth_inputs, ('gyro',),
              -5 * DEG),
}


def test_unchecked_the_implausible_samples_would_saturate_the_controllers():
    """What the node tests below guard against: the controller cores fed the samples."""
    from utm_auv_control.depth_controller import DepthController
    from utm_auv_control.heading_controller import HeadingController
    from utm_auv_control.speed_controller import SpeedController
    # Gyro z = 10 rad/s is a yaw rate r = -10 rad/s: kd * r = -100 rad, the rudder at -20.
    assert HeadingController().update(0.0, -10 * DEG, 0.0, -10.0).output == -20 * DEG
    # Compass 7 rad: an error of wrap(-0.17 - 7) = -0.89 rad, the rudder at +20 deg.
    assert HeadingController().update(0.0, -10 * DEG, 7.0, 0.0).output == 20 * DEG
    # DVL 1e6 m/s: full astern.
    assert SpeedController().update(0.0, 1.0, 1e6).output == -1500 * 2 * math.pi / 60
    # Gyro y = 10 rad/s is a pitch rate q = -10 rad/s: the stern plane at -20 deg.
    assert DepthController().update(0.0, 10.0, 9.0, 0.0, -10.0).output == -20 * DEG


@pytest.mark.parametrize('loop', sorted(LOOPS))
def test_controller_node_ignores_implausible_samples_then_flies_its_safe_output(procs, loop):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from utm_auv_msgs.msg import ControllerState, FinCommand, PropellerCommand, Setpoint
    from ros_helpers import Probe
    script, cmd_topic, setpoint, inputs, bads, safe = LOOPS[loop]
    procs.start(loop, script, '--ros-args',       # the probe plays the graph
                '-p', 'trusted_sources:=[sensors/*=/test_probe,setpoint/*=/test_probe]')
    value = (lambda m: m.angular_velocity) if loop == 'speed' else (lambda m: m.angle)
    with Probe(procs.domain_id) as probe:
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        sp = probe.publisher(Setpoint, f'/auv/setpoint/{loop}', latched)
        pubs = {}
        for topic, msg in inputs(0.0, 0, None):
            pubs[topic] = probe.publisher(type(msg), topic)
        probe.subscribe(PropellerCommand if loop == 'speed' else FinCommand, cmd_topic)
        probe.subscribe(ControllerState, f'/auv/control/{loop}/state')
        probe.subscribe(DiagnosticArray, '/diagnostics')
        cmds = probe.received[cmd_topic]
        states = probe.received[f'/auv/control/{loop}/state']
        sp.publish(_stamp(Setpoint(value=setpoint, enabled=True), 0.0))
        assert probe.spin_for(20.0, until=lambda: all(
            probe.node.count_subscribers(t) > 0 for t in pubs) and
            probe.node.count_publishers(cmd_topic) > 0), procs.log(loop)
        probe.spin_for(1.0)                      # the latched setpoint arrives
        k = [0]

        def sample(bad=None):
            """Publish the inputs of the next instant; the command of its stamp."""
            k[0] += 1
            t = 1.0 + 0.1 * k[0]
            key = (int(t), int(round((t % 1) * 1e9)))
            for topic, msg in inputs(t, k[0], bad):
                pubs[topic].publish(msg)
            mine = lambda: [m for m in cmds if (m.header.stamp.sec, m.header.stamp.nanosec)
                            == key]
            assert probe.spin_for(10.0, until=mine), procs.log(loop)
            return value(mine()[0])

        nominal = [sample() for _ in range(5)]
        limit = 1500 * 2 * math.pi / 60 if loop == 'speed' else 20 * DEG
        assert all(abs(c) < 0.9 * limit for c in nominal), nominal
        # One implausible sample of each kind: the command is the last one (the loop
        # does not update), not the saturated one the unchecked controller would give
        # (test_unchecked_the_implausible_samples_would_saturate_the_controllers).
        for bad in bads:
            held = sample(bad)
            assert held == nominal[-1], (bad, held, nominal)
            nominal.append(sample())
            assert nominal[-1] == pytest.approx(nominal[-2], abs=0.05 * limit), nominal
        # Persistent: the safe output after input_timeout (1 s of node clock, here the
        # wall clock) without a valid sample of that input.
        started = time.monotonic()
        while True:
            out = sample(bads[0])
            if out == pytest.approx(safe):
                break
            assert out == nominal[-1], out
            assert k[0] < 5000, 'no safe output'
        tripped_after = time.monotonic() - started
        assert 0.95 <= tripped_after <= 3.0, tripped_after
        assert probe.spin_for(5.0, until=lambda: states and states[-1].active is False)
        # Back to plausible samples: the loop recovers by itself.
        recovered = [sample() for _ in range(3)]
        assert recovered[-1] != pytest.approx(safe) and abs(recovered[-1]) < 0.9 * limit
        assert probe.spin_for(5.0, until=lambda: states[-1].active)
        diags = [s for a in probe.received['/diagnostics'] for s in a.status
                 if f'{loop} loop' in s.name]
        assert any('implausible' in s.message for s in diags), [s.message for s in diags]
    log = procs.log(loop)
    # Reported once per episode (one single bad sample per kind, then the persistent one).
    assert log.count('rejected until plausible again') == len(bads) + 1, log
