"""Bad input everywhere (issue 6, item 5): NaN/Inf and out-of-range values in every
message, stale and backwards stamps, parameter sets of the wrong type or range, a
missing or unreadable vehicle file. Each gets a clear error or a logged rejection and
no node crashes.

The message handlers are driven in-process: the nodes are built in this process (own
rclpy context and DDS domain, localhost discovery), their publishers' ``publish`` is
replaced by a recorder and the subscription callbacks are called directly with
hypothesis-generated messages. Only the vehicle-file check at the end starts a process.
"""
from __future__ import annotations

import math
import os
import time

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ros_helpers import NODE_KINDS, ros_name

DEG = math.pi / 180
RPM_TO_RAD_S = 2 * math.pi / 60
NAN, INF = math.nan, math.inf

FUZZ = settings(max_examples=200, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ---------------------------------------------------------------- rclpy set-up
@pytest.fixture(scope='module')
def ros_context():
    """One rclpy context for the module, on a domain of its own, localhost only."""
    import rclpy
    from ros_helpers import fresh_domain_id
    keys = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    saved = {k: os.environ.get(k) for k in keys}
    domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    yield context
    rclpy.try_shutdown(context=context)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture
def make_node(ros_context):
    """make_node(NodeClass, quiet=True, **parameters): a node in this process, destroyed
    at the end of the test. quiet: only FATAL log lines (the fuzz tests log thousands of
    rejections)."""
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    nodes = []

    def make(cls, quiet=True, **params):
        # Parameters by their core names, declared under their ROS names (unit suffix).
        kind = NODE_KINDS[cls.__name__]
        overrides = [Parameter(ros_name(kind, k), value=v) for k, v in params.items()]
        node = cls(context=ros_context, parameter_overrides=overrides)
        if quiet:
            node.get_logger().set_level(LoggingSeverity.FATAL)
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()


def callbacks(node) -> dict:
    """Subscription callbacks by topic name relative to the node's prefix
    ('/sensors/compass' -> 'sensors/compass')."""
    # A trusted (source-aware) subscription's callback takes (msg, source); source None
    # is a call from within this process.
    return {sub.topic_name.lstrip('/'): (
        (lambda m, cb=sub.utm_source_callback: cb(m, None))
        if hasattr(sub, 'utm_source_callback') else sub.callback) for sub in node.subscriptions}


def recorder(log: list, kind: str):
    return lambda msg: log.append((kind, msg))


# ------------------------------------------------------------------ strategies
# An example is a list of events. An 'instant' event advances the test clock by 0.1 s
# and delivers one message of every input topic of the node (the setpoint too), all
# stamped with the new clock time, in a random order: the normal traffic, so the loops
# really update. Single messages of any input topic come in between, stamped from a
# spec made concrete when the example runs:
#   ('grid', k)      the clock time + (k - 2) * 0.1 s, k in 0..4 (repeated, a little
#                    backwards or ahead)
#   ('back', d, ns)  d s before the clock (stale; down to the int32 minimum)
#   ('abs', s, ns)   any stamp the message allows: sec int32, nanosec < 1e9 (so also
#                    0, negative and far in the future)
# The clock keeps running from example to example (one node lives through all of them).
GRID = st.tuples(st.just('grid'), st.integers(0, 4))
STALE = st.one_of(
    st.tuples(st.just('back'), st.integers(1, 2**32), st.integers(0, 999_999_999)),
    st.just(('abs', 0, 0)),
    st.tuples(st.just('abs'), st.integers(-2**31, -1), st.integers(0, 999_999_999)))
ANY_STAMP = st.one_of(
    st.tuples(st.just('abs'), st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999)),
    st.tuples(st.just('abs'), st.sampled_from([-2**31, -1, 0, 2**31 - 1]),
              st.sampled_from([0, 999_999_999])))
STAMP_REGIMES = {
    'past_stamps': st.one_of(GRID, GRID, STALE),
    'any_stamps': st.one_of(GRID, STALE, ANY_STAMP),
}


# Wild values: NaN, +-Inf, and any finite float up to +-1e300 (huge, yet not so large
# that a gain of up to 1e4 times a sum of two of them overflows to Inf). Larger finite
# values do overflow the loops' arithmetic: see the fixed-input tests below.
HUGE = 1e300
WILD = st.one_of(
    st.floats(-HUGE, HUGE),
    st.floats(allow_nan=True, allow_infinity=True, width=16),
    st.sampled_from([NAN, INF, -INF, HUGE, -HUGE, 5e-324, -0.0]),
)


def value(low, high):
    """Mostly plausible values (so the loops really update), often wild ones (one in five:
    a sample with any implausible field is rejected, and a depth instant has six)."""
    plausible = st.floats(low, high)
    return st.integers(0, 4).flatmap(lambda k: WILD if k == 4 else plausible)


def _stamped(msg, stamp):
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    return msg


def compass_msg(stamp, heading):
    from utm_auv_msgs.msg import CompassHeading
    return _stamped(CompassHeading(heading=heading), stamp)


def gyro_msg(stamp, x, y, z):
    from sensor_msgs.msg import Imu
    m = Imu()
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = x, y, z
    return _stamped(m, stamp)


def pressure_msg(stamp, p):
    from sensor_msgs.msg import FluidPressure
    return _stamped(FluidPressure(fluid_pressure=p), stamp)


def inclinometer_msg(stamp, pitch, roll):
    from utm_auv_msgs.msg import Inclinometer
    return _stamped(Inclinometer(pitch=pitch, roll=roll), stamp)


def dvl_msg(stamp, lock, vx, vy, vz, altitude):
    from utm_auv_msgs.msg import DvlVelocity
    m = DvlVelocity(bottom_lock=lock, altitude=altitude)
    m.velocity.x, m.velocity.y, m.velocity.z = vx, vy, vz
    return _stamped(m, stamp)


def setpoint_msg(stamp, v, enabled):
    from utm_auv_msgs.msg import Setpoint
    return _stamped(Setpoint(value=v, enabled=enabled), stamp)


def propeller_speed_msg(stamp, n):
    from utm_auv_msgs.msg import PropellerSpeed
    return _stamped(PropellerSpeed(angular_velocity=n), stamp)


def propeller_cmd_msg(stamp, n):
    from utm_auv_msgs.msg import PropellerCommand
    return _stamped(PropellerCommand(angular_velocity=n), stamp)


def fin_cmd_msg(stamp, angle):
    from utm_auv_msgs.msg import FinCommand
    return _stamped(FinCommand(angle=angle), stamp)


# The plausible values are within each sensor's physical range and within one sample's
# largest change of each other (utm_auv_control/plausibility.py: 0.1 s apart, heading
# 0.4 rad, pitch/roll 0.35 rad, body rates 1.1 rad/s, depth 1 m, DVL 1 m/s), so that the
# loops really update; the wild ones are rejected as implausible (or not finite).
ANGLE = value(-0.15, 0.15)
RATE = value(-0.3, 0.3)
P_10M = 101325.0 + 10.0 * 1025.0 * 9.81
ENABLED = st.sampled_from([True, True, True, False])
# topic: (message builder, strategy of its fields after the stamp)
TOPICS = {
    'sensors/compass': (compass_msg, st.tuples(value(0.0, 0.3))),
    'sensors/gyro': (gyro_msg, st.tuples(RATE, RATE, RATE)),
    'sensors/pressure': (pressure_msg, st.tuples(value(P_10M, P_10M + 0.9 * 1025.0 * 9.81))),
    'sensors/inclinometer': (inclinometer_msg, st.tuples(ANGLE, ANGLE)),
    'sensors/dvl': (dvl_msg, st.tuples(st.booleans(), value(1.0, 1.4), value(-0.1, 0.1),
                                       value(-0.1, 0.1), value(0.0, 100.0))),
    'sensors/propeller': (propeller_speed_msg, st.tuples(value(-200.0, 200.0))),
    'cmd/propeller': (propeller_cmd_msg, st.tuples(value(-200.0, 200.0))),
    'setpoint/speed': (setpoint_msg, st.tuples(value(0.0, 3.0), ENABLED)),
    'setpoint/heading': (setpoint_msg, st.tuples(value(-7.0, 7.0), ENABLED)),
    'setpoint/depth': (setpoint_msg, st.tuples(value(0.0, 100.0), ENABLED)),
}


def event_lists(topics, stamps, extra=()):
    """Lists of events: ('instant', None, ((topic, fields), ...)), single messages
    (topic, stamp spec, fields), and pseudo-events ``extra`` ('tick': the node's
    on_loop) as (name, None, None)."""
    instant = st.tuples(*[st.tuples(st.just(t), TOPICS[t][1]) for t in topics]).map(
        lambda items: tuple(items)).flatmap(lambda items: st.permutations(items))
    choices = [st.tuples(st.just('instant'), st.none(), instant)] * 2
    choices += [st.tuples(st.just(t), stamps, TOPICS[t][1]) for t in topics]
    choices += [st.just((name, None, None)) for name in extra]
    return st.lists(st.one_of(*choices), min_size=1, max_size=40)


class Feeder:
    """Turns event lists into (topic, message) on the running test clock."""

    def __init__(self, callbacks: dict, start_s: int = 10):
        self.callbacks = callbacks
        self.clock_ns = start_s * 1_000_000_000

    def stamp(self, spec):
        """(sec, nanosec) of a stamp spec."""
        if spec[0] == 'grid':
            return divmod(self.clock_ns + (spec[1] - 2) * 100_000_000, 1_000_000_000)
        if spec[0] == 'back':
            sec, ns = divmod(self.clock_ns, 1_000_000_000)
            return max(-2**31, sec - spec[1]), spec[2]
        return spec[1], spec[2]

    def messages(self, events):
        for kind, spec, fields in events:
            if kind == 'instant':
                self.clock_ns += 100_000_000
                stamp = divmod(self.clock_ns, 1_000_000_000)
                for topic, values in fields:
                    yield topic, TOPICS[topic][0](stamp, *values)
            elif spec is None:
                yield kind, None
            else:
                yield kind, TOPICS[kind][0](self.stamp(spec), *fields)

    def feed(self, events, node=None):
        """Deliver the events to the node's callbacks ('tick': node.on_loop())."""
        for topic, msg in self.messages(events):
            if topic == 'tick':
                node.on_loop()
            else:
                self.callbacks[topic](msg)


# ------------------------------------------------------- controller node fuzz
def _command_value(msg):
    return msg.angular_velocity if hasattr(msg, 'angular_velocity') else msg.angle


LOOPS = {
    # loop: (module, class, limit from parameters, inputs and setpoint topic)
    'speed': ('speed_node', 'SpeedNode',
              lambda p: p['max_rpm'] * RPM_TO_RAD_S,
              ('sensors/dvl', 'setpoint/speed')),
    'heading': ('heading_node', 'HeadingNode', lambda p: p['max_rudder'],
                ('sensors/compass', 'sensors/gyro', 'setpoint/heading')),
    'depth': ('depth_node', 'DepthNode', lambda p: p['max_stern_plane'],
              ('sensors/pressure', 'sensors/inclinometer', 'sensors/gyro',
               'setpoint/depth')),
}


def _controller_fuzz(make_node, loop, regime, lockstep, max_examples=150):
    import importlib
    module, cls_name, limit_of, topics = LOOPS[loop]
    cls = getattr(importlib.import_module(f'utm_auv_control.{module}'), cls_name)
    node = make_node(cls, lockstep=lockstep)
    log = []
    node.cmd_pub.publish = recorder(log, 'cmd')
    node.state_pub.publish = recorder(log, 'state')
    node.diag_pub.publish = recorder(log, 'diag')
    feeder = Feeder(callbacks(node))
    limit = limit_of(node.runtime.controller.parameters)
    assert limit == pytest.approx(node.runtime.output_limit())
    seen = {'last_active': None, 'cmds': 0, 'active_states': 0}

    @settings(FUZZ, max_examples=max_examples)
    @given(event_lists(topics, STAMP_REGIMES[regime], extra=('tick',)))
    def run(events):
        start = len(log)
        feeder.feed(events, node)
        for kind, m in log[start:]:
            if kind == 'cmd':
                v = _command_value(m)
                assert math.isfinite(v) and abs(v) <= limit, (loop, v, limit)
                # Every command is the safe output, the output of the last update
                # (a value computed from finite inputs) or, with a setpoint not enabled,
                # the neutral output; never anything else.
                assert v in (node.runtime.guard.safe_output, seen['last_active'],
                             node.runtime.NEUTRAL_OUTPUT), (loop, v, seen['last_active'])
                seen['cmds'] += 1
            elif kind == 'state':
                assert math.isfinite(m.output) and abs(m.output) <= limit, (loop, m)
                if m.active:
                    assert math.isfinite(m.setpoint) and math.isfinite(m.measurement), m
                    seen['last_active'] = m.output
                    seen['active_states'] += 1

    run()
    assert node.runtime.updates == seen['active_states']
    # The fuzz really reached the controller, not only its rejections. (With stamps far
    # in the future allowed, the loop stops updating after the first one: see
    # test_a_far_future_stamp_does_not_stop_the_loop_for_good.)
    assert seen['cmds'] > 50, seen
    # (Setpoints outside the loop's range are rejected, so fewer updates than samples.)
    assert seen['active_states'] > (10 if regime == 'past_stamps' else 0), seen


CASES = [('past_stamps', False), ('past_stamps', True), ('any_stamps', False)]
CASE_IDS = ['past_stamps-newest_setpoint', 'past_stamps-lockstep', 'any_stamps']


@pytest.mark.parametrize('regime, lockstep', CASES, ids=CASE_IDS)
def test_speed_node_commands_stay_finite_and_within_max_rpm(make_node, regime, lockstep):
    _controller_fuzz(make_node, 'speed', regime, lockstep)


@pytest.mark.parametrize('regime, lockstep', CASES, ids=CASE_IDS)
def test_heading_node_rudder_stays_finite_and_within_max_rudder(make_node, regime,
                                                                 lockstep):
    _controller_fuzz(make_node, 'heading', regime, lockstep)


@pytest.mark.parametrize('regime, lockstep', CASES, ids=CASE_IDS)
def test_depth_node_stern_plane_stays_finite_and_within_max_stern_plane(make_node, regime,
                                                                        lockstep):
    _controller_fuzz(make_node, 'depth', regime, lockstep)


# ------------------------------------------- controller bugs found by the fuzz
def _loop_node(make_node, loop, **params):
    import importlib
    module, cls_name, _, _ = LOOPS[loop]
    node = make_node(getattr(importlib.import_module(f'utm_auv_control.{module}'), cls_name),
                     **params)
    log = []
    node.cmd_pub.publish = recorder(log, 'cmd')
    node.state_pub.publish = recorder(log, 'state')
    node.diag_pub.publish = recorder(log, 'diag')
    return node, log, callbacks(node)


def _commands(log):
    return [_command_value(m) for kind, m in log if kind == 'cmd']


def test_a_stale_stamp_does_not_change_the_loop_and_it_goes_on(make_node):
    """Samples stamped long before the last update are paired and computed but do not
    block later updates (the integration step of a backwards stamp is 0)."""
    node, log, cb = _loop_node(make_node, 'heading')
    cb['setpoint/heading'](setpoint_msg((0, 0), 0.1, True))
    for sec, ns in ((1, 0), (1, 100_000_000), (-2**31, 0), (0, 0), (1, 200_000_000)):
        cb['sensors/gyro'](gyro_msg((sec, ns), 0.0, 0.0, 0.0))
        cb['sensors/compass'](compass_msg((sec, ns), 0.0))
    assert node.runtime.updates == 3       # 1.0, 1.1 and 1.2 s; the two old ones are not due
    assert _commands(log) == pytest.approx([-0.15] * 5)


def test_a_far_future_stamp_does_not_stop_the_loop_for_good(make_node):
    # A sample stamped more than MAX_FUTURE_S ahead of the node clock is rejected (it
    # would otherwise hold the decimation until 2038); the loop goes on.
    node, log, cb = _loop_node(make_node, 'heading')
    cb['setpoint/heading'](setpoint_msg((0, 0), 0.1, True))
    stamps = [(1, 0), (2**31 - 1, 0)] + [(1, k * 100_000_000) for k in range(1, 10)]
    for stamp in stamps:
        cb['sensors/gyro'](gyro_msg(stamp, 0.0, 0.0, 0.0))
        cb['sensors/compass'](compass_msg(stamp, 0.0))
    assert node.runtime.updates == 1 + 9, node.runtime.updates
    assert node.runtime.skipped == 1 and 'ahead of the clock' in node.runtime.health.last_rejection


def test_speed_node_huge_setpoint_is_rejected_and_huge_speed_gives_a_finite_command(
        make_node):
    node, log, cb = _loop_node(make_node, 'speed')
    cb['setpoint/speed'](setpoint_msg((0, 0), 1e307, True))     # outside [-3, 3] m/s
    assert 'setpoint 1e+307 is not finite or outside [-3, 3]' in node.runtime.health.last_rejection
    cb['sensors/dvl'](dvl_msg((1, 0), True, 1e308, 0.0, 0.0, 20.0))
    assert _commands(log) == []                                  # no setpoint in force
    cb['setpoint/speed'](setpoint_msg((0, 0), 3.0, True))
    # A DVL speed of 1e308 m/s is implausible (|v| <= 10 m/s): not used, no update.
    cb['sensors/dvl'](dvl_msg((2, 0), True, 1e308, 0.0, 0.0, 20.0))
    assert _commands(log) == [] and node.runtime.updates == 0
    assert 'dvl velocity |v| 1e+308 m/s beyond 10 m/s' in node.runtime.health.last_rejection
    cb['sensors/dvl'](dvl_msg((3, 0), True, 2.0, 0.0, 0.0, 20.0))
    cmds = _commands(log)
    assert len(cmds) == 1
    assert math.isfinite(cmds[0]) and abs(cmds[0]) <= 1500 * RPM_TO_RAD_S, cmds


def test_speed_node_huge_dvl_speeds_keep_integral_and_command_finite(make_node):
    node, log, cb = _loop_node(make_node, 'speed')
    cb['setpoint/speed'](setpoint_msg((0, 0), 1.0, True))
    for t_s, vx in ((1, 1.0), (2, -1e308), (3, 1e308), (4, 1.0)):
        cb['sensors/dvl'](dvl_msg((t_s, 0), True, vx, 0.0, 0.0, 20.0))
    # The two huge speeds are implausible: not used (the last command is kept for them)
    # and reported once for the episode, not once per sample.
    states = [m for kind, m in log if kind == 'state']
    assert len(states) == 2 and node.runtime.updates == 2
    assert all(math.isfinite(m.integral) for m in states), [m.integral for m in states]
    cmds = _commands(log)
    assert len(cmds) == 4 and cmds[1] == cmds[2] == cmds[0], cmds
    assert all(math.isfinite(v) and abs(v) <= 1500 * RPM_TO_RAD_S for v in cmds)
    assert node.runtime.health.rejected == 1
    assert node.runtime.guard.plausibility.rejected['dvl'] == 2


def test_depth_node_huge_pitch_and_rate_give_a_finite_stern_plane_command(make_node):
    node, log, cb = _loop_node(make_node, 'depth')
    cb['setpoint/depth'](setpoint_msg((0, 0), 10.0, True))
    p10 = 101325.0 + 10.0 * 1025.0 * 9.81
    cb['sensors/inclinometer'](inclinometer_msg((1, 0), 0.01, 0.0))
    cb['sensors/gyro'](gyro_msg((1, 0), 0.0, 0.0, 0.0))
    cb['sensors/pressure'](pressure_msg((1, 0), p10))
    # Inputs that would overflow the inner loop (inf - inf) are implausible (pitch beyond
    # pi/2, |body rate| beyond 3 rad/s): rejected, the last command kept.
    cb['sensors/inclinometer'](inclinometer_msg((1, 100_000_000), 1e308, 0.0))
    cb['sensors/gyro'](gyro_msg((1, 100_000_000), 0.0, 1e308, 0.0))
    cb['sensors/pressure'](pressure_msg((1, 100_000_000), p10))
    cmds = _commands(log)
    assert len(cmds) == 2 and cmds[1] == cmds[0]
    assert math.isfinite(cmds[0]) and abs(cmds[0]) <= 20 * DEG, cmds
    assert 'gyro body rate |w| 1e+308 rad/s beyond 3 rad/s' in node.runtime.health.last_rejection
    assert node.runtime.updates == 1
    # The overflow itself is still caught in the controller core (the last output kept;
    # unfiltered: the filters would damp these inputs to finite values).
    for name in ('pitch_filter_time', 'rate_filter_time'):
        node.runtime.controller.set_parameter(name, 0.0)
    with pytest.raises(ValueError, match='not a number'):
        node.runtime.controller.update(1.2, 10.0, 10.0, 1e308, -1e308)


def test_depth_node_rejects_a_negative_absolute_pressure(make_node):
    node, log, cb = _loop_node(make_node, 'depth')
    cb['setpoint/depth'](setpoint_msg((0, 0), 10.0, True))
    for stamp, p in (((1, 0), 101325.0 + 10.0 * 1025.0 * 9.81), ((2, 0), -1.0e5)):
        cb['sensors/inclinometer'](inclinometer_msg(stamp, 0.0, 0.0))
        cb['sensors/gyro'](gyro_msg(stamp, 0.0, 0.0, 0.0))
        cb['sensors/pressure'](pressure_msg(stamp, p))
    measured = [m.measurement for kind, m in log if kind == 'state' and m.active]
    assert measured == pytest.approx([10.0]), measured


@pytest.mark.parametrize('loop, name, value', [('depth', 'max_stern_plane', 0.05),
                                               ('speed', 'max_rpm', 500.0)])
def test_lowering_the_output_limit_below_the_safe_output_is_refused_or_clips_it(
        make_node, loop, name, value):
    from rclpy.parameter import Parameter
    # (control_period at most half of input_timeout: the start-up cross-check.)
    node, log, cb = _loop_node(make_node, loop, input_timeout=0.05, control_period=0.025)
    result = node.set_parameters_atomically([Parameter(ros_name(loop, name), value=value)])
    limit = node.runtime.output_limit()
    if loop == 'depth':
        cb['sensors/inclinometer'](inclinometer_msg((1, 0), 0.0, 0.0))
        cb['sensors/gyro'](gyro_msg((1, 0), 0.0, 0.0, 0.0))
        cb['sensors/pressure'](pressure_msg((1, 0), 101325.0))
    else:
        cb['sensors/dvl'](dvl_msg((1, 0), True, 1.0, 0.0, 0.0, 20.0))
    time.sleep(0.3)                 # every input stale: the watchdog trips
    node.on_loop()
    cmds = _commands(log)
    assert cmds, log
    assert node.runtime.guard.trips == 1
    assert not result.successful or all(abs(v) <= limit for v in cmds), (result, cmds, limit)


def test_non_finite_setpoint_is_rejected_with_a_log_line(make_node, capfd):
    node, log, cb = _loop_node(make_node, 'heading')
    from rclpy.logging import LoggingSeverity
    node.get_logger().set_level(LoggingSeverity.INFO)
    cb['setpoint/heading'](setpoint_msg((0, 0), NAN, True))
    cb['setpoint/heading'](setpoint_msg((0, 0), -INF, True))
    for stamp in ((1, 0), (1, 100_000_000)):
        cb['sensors/gyro'](gyro_msg(stamp, 0.0, 0.0, 0.0))
        cb['sensors/compass'](compass_msg(stamp, 0.0))
    assert node.runtime.updates == 0 and _commands(log) == []   # no setpoint in force
    err = capfd.readouterr().err
    assert 'heading setpoint nan is not finite or outside [-12.5664, 12.5664]: rejected' \
        in err, err
    assert 'heading setpoint -inf is not finite or outside' in err, err


# --------------------------------------------------------------- mission node
MISSION_TOPICS = ('sensors/pressure', 'sensors/compass', 'sensors/dvl',
                  'sensors/inclinometer', 'sensors/gyro', 'sensors/propeller',
                  'cmd/propeller')


def _mission_node(make_node, **params):
    from utm_auv_control.mission_node import MissionNode
    node = make_node(MissionNode, **params)
    log = []
    for name, pub in node.setpoint_pubs.items():
        pub.publish = recorder(log, name)
    node.status_pub.publish = recorder(log, 'status')
    node.diag_pub.publish = recorder(log, 'diag')
    return node, log


NORMAL_MISSION_TRAFFIC = [('instant', None, (
    ('sensors/dvl', (True, 1.5, 0.0, 0.0, 40.0)), ('sensors/compass', (0.0,)),
    ('sensors/inclinometer', (0.0, 0.0)), ('sensors/gyro', (0.0, 0.0, 0.0)),
    ('sensors/propeller', (120.0,)), ('cmd/propeller', (120.0,)),
    ('sensors/pressure', (101325.0 + 10 * 1025.0 * 9.81,))))] * 3


def test_mission_setpoints_stay_finite_and_in_range(ros_context):
    """A fresh mission node per example (the mission starts, runs, often aborts)."""
    from rclpy.logging import LoggingSeverity
    from std_srvs.srv import Trigger
    from utm_auv_control.mission import STATE_NAMES
    from utm_auv_control.mission_node import MissionNode
    seen = {'setpoints': 0, 'running': 0}
    states = set()

    @settings(FUZZ, max_examples=80)
    @given(event_lists(MISSION_TOPICS, STAMP_REGIMES['any_stamps'], extra=('tick',)),
           st.booleans())
    def run(events, abort):
        node = MissionNode(context=ros_context)
        try:
            node.get_logger().set_level(LoggingSeverity.FATAL)
            log = []
            for name, pub in node.setpoint_pubs.items():
                pub.publish = recorder(log, name)
            node.status_pub.publish = recorder(log, 'status')
            node.diag_pub.publish = recorder(log, 'diag')
            feeder = Feeder(callbacks(node))

            feeder.feed(NORMAL_MISSION_TRAFFIC, node)     # the mission is running ...
            feeder.feed(events, node)                     # ... when the fuzz starts
            if abort:
                node._on_abort_request(Trigger.Request(), Trigger.Response())
                feeder.feed(events, node)
        finally:
            node.destroy_node()
        for kind, m in log:
            if kind in ('speed', 'heading', 'depth'):
                # Enabled, except the speed of an abort that has surfaced (the speed
                # loop released: propeller stopped).
                assert math.isfinite(m.value) and (
                    m.enabled or (kind == 'speed' and m.value == 0.0)), (kind, m)
                if kind == 'depth':
                    assert m.value >= 0.0, m
                if kind == 'speed':
                    assert 0.0 <= m.value <= 3.0, m
                seen['setpoints'] += 1
            elif kind == 'status':
                assert math.isfinite(m.mission_time) and math.isfinite(m.time_in_leg), m
                assert m.state_name == STATE_NAMES[m.state]
                states.add(m.state_name)
                seen['running'] += m.state_name == 'running'

    run()
    assert seen['setpoints'] > 700 and seen['running'] > 70, seen
    assert 'aborted' in states, states


def test_stale_pressure_sample_after_the_mission_ended_is_harmless(make_node):
    from std_srvs.srv import Trigger
    node, log = _mission_node(make_node)
    cb = callbacks(node)

    def sample(ns):
        cb['sensors/dvl'](dvl_msg((0, ns), True, 1.5, 0.0, 0.0, 40.0))
        cb['sensors/compass'](compass_msg((0, ns), 0.0))
        cb['sensors/pressure'](pressure_msg((0, ns), 101325.0 + 10 * 1025.0 * 9.81))

    for k in (0, 1, 2):
        sample(k * 100_000_000)
    assert node.runtime.runner.state.state == 'running'
    assert node._on_abort_request(Trigger.Request(), Trigger.Response()).success
    sample(300_000_000)
    n = len(log)
    sample(250_000_000)
    assert [kind for kind, m in log[n:]] == ['speed', 'heading', 'depth', 'status']


def _mission_samples(cb, depths, k0=0):
    g = 1025.0 * 9.81
    for k, depth in enumerate(depths, k0):
        stamp = divmod(k * 100_000_000, 1_000_000_000)
        cb['sensors/dvl'](dvl_msg(stamp, True, 1.5, 0.0, 0.0, 40.0))
        cb['sensors/compass'](compass_msg(stamp, 0.0))
        cb['sensors/inclinometer'](inclinometer_msg(stamp, 0.0, 0.0))
        cb['sensors/gyro'](gyro_msg(stamp, 0.0, 0.0, 0.0))
        cb['sensors/pressure'](pressure_msg(stamp, 101325.0 + depth * g))


def test_a_bogus_deep_pressure_sample_is_rejected_and_does_not_abort(make_node):
    node, log = _mission_node(make_node)
    cb = callbacks(node)
    # 10 m -> 500 m in 0.1 s: beyond the largest depth rate (5 m/s + 0.5 m).
    _mission_samples(cb, [10.0, 10.0, 10.0, 500.0, 10.0])
    assert node.runtime.runner.state.state == 'running'
    assert node.runtime.reading(400_000_000, node._now()).depth == pytest.approx(10.0)
    assert node.runtime.supervisor.plausibility.rejected['pressure'] == 1
    assert 'pressure depth changed by 490 m' in node.runtime.rejections[0]
    depths = [m.value for kind, m in log if kind == 'depth']
    assert max(depths) <= 100.0, depths


def test_abort_after_a_deep_reading_never_commands_a_dive(make_node, tmp_path):
    """A plausible reading deeper than max_depth (the sensor drifts 0.8 m per sample)
    aborts; the abort ramp starts at the planned depth, not at the deeper reading."""
    mission = tmp_path / 'shallow.yaml'
    mission.write_text('name: shallow\nlegs:\n  - {name: cruise, speed: {m_s: 1.5}, heading: '
                       '{deg: 0}, depth: {m: 10}, end: {duration_s: 100}}\n')
    node, log = _mission_node(make_node, mission_file=str(mission), max_depth=12.0)
    cb = callbacks(node)
    _mission_samples(cb, [10.0, 10.0, 10.0, 10.8, 11.6, 12.4, 13.2])
    assert node.runtime.runner.state.state == 'aborted'
    assert 'depth 12.40 m exceeds max_depth 12 m' in node.runtime.runner.state.message
    depths = [m.value for kind, m in log if kind == 'depth']
    assert max(depths) <= 10.0, depths


# --------------------------------------------------------------- plant node
PLANT_CHANNELS = ('rudder', 'stern_plane', 'bow_planes', 'propeller')
COMMAND_VALUE = st.one_of(st.floats(-0.5, 0.5), st.floats(-250.0, 250.0),
                          st.floats(allow_nan=True, allow_infinity=True),
                          st.sampled_from([NAN, INF, -INF, 1.7976931348623157e308, -1e308]))


def _plant_node(make_node, **params):
    from utm_auv_sim.plant_node import PlantNode
    node = make_node(PlantNode, environment_file='ideal', **params)
    log = []
    for name, pub in node.pubs.items():
        pub.publish = recorder(log, name)
    if node.clock_pub is not None:
        node.clock_pub.publish = recorder(log, 'clock')
    node.diag_pub.publish = recorder(log, 'diag')
    return node, log


def test_plant_rejects_non_finite_and_clips_huge_commands(make_node):
    node, log = _plant_node(make_node, time_mode='sim', real_time_factor=10.0)
    node._on_tick()                       # no subscribers needed: the clock starts
    assert node.wall_start is not None
    cbs = callbacks(node)
    plant = node.plant
    expected = {'rejected': dict.fromkeys(PLANT_CHANNELS, 0),
                'clipped': dict.fromkeys(PLANT_CHANNELS, 0)}
    command = st.tuples(st.sampled_from(PLANT_CHANNELS), STAMP_REGIMES['any_stamps'],
                        COMMAND_VALUE)
    events = st.lists(st.one_of(command, command, command, st.just(('tick', None, None))),
                      min_size=1, max_size=30)
    from utm_auv_msgs.msg import FinCommand, PropellerCommand

    @settings(FUZZ, max_examples=200)
    @given(events)
    def run(evs):
        for channel, spec, v in evs:
            if channel == 'tick':
                node._on_tick()           # integrates with the held commands
                assert all(math.isfinite(x) for x in plant.state)
                continue
            msg = PropellerCommand(angular_velocity=v) if channel == 'propeller' \
                else FinCommand(angle=v)
            msg.header.stamp.sec, msg.header.stamp.nanosec = Feeder({}).stamp(spec)
            before = plant.command[channel]
            refused = node._implausible_stamp(msg)    # stamped after the plant clock
            cbs[f'cmd/{channel}'](msg)
            lim = plant.limit(channel)
            after = plant.command[channel]
            assert math.isfinite(after) and abs(after) <= lim
            if refused:
                assert after == before and 'after the plant clock' in refused
            elif not math.isfinite(v):
                expected['rejected'][channel] += 1
                assert after == before          # the last valid command is kept
            elif abs(v) > lim:
                expected['clipped'][channel] += 1
                assert after == math.copysign(lim, v)
            else:
                assert after == v
            assert plant.rejected_count == expected['rejected']
            assert plant.clipped_count == expected['clipped']

    run()
    assert all(n > 0 for n in expected['rejected'].values()), expected
    assert all(n > 0 for n in expected['clipped'].values()), expected
    # Each rejection/clipping is reported (at most once a second per channel).
    warned = {m.status[0].message.split()[0] for kind, m in log
              if kind == 'diag' and m.status[0].name == 'plant: commands'}
    assert warned == set(PLANT_CHANNELS), warned
    assert node.max_lag > 1e9              # commands stamped decades ago were seen


def test_plant_nan_command_is_rejected_and_huge_one_clipped_with_exact_counts(make_node):
    node, log = _plant_node(make_node)
    cb = callbacks(node)
    lim = node.plant.limit('rudder')
    cb['cmd/rudder'](fin_cmd_msg((0, 0), 0.1))
    cb['cmd/rudder'](fin_cmd_msg((0, 0), NAN))
    cb['cmd/rudder'](fin_cmd_msg((0, 0), -INF))
    assert node.plant.command['rudder'] == 0.1
    cb['cmd/rudder'](fin_cmd_msg((0, 0), 1e308))
    assert node.plant.command['rudder'] == lim == pytest.approx(20 * DEG)
    cb['cmd/propeller'](propeller_cmd_msg((0, 0), -1e308))
    assert node.plant.command['propeller'] == -node.plant.limit('propeller')
    assert node.plant.rejected_count == {'rudder': 2, 'stern_plane': 0, 'bow_planes': 0,
                                         'propeller': 0}
    assert node.plant.clipped_count == {'rudder': 1, 'stern_plane': 0, 'bow_planes': 0,
                                        'propeller': 1}
    reasons = [m.status[0].message for kind, m in log if kind == 'diag']
    assert reasons[0].startswith('rudder command nan is not finite: rejected'), reasons
    assert reasons[-1].startswith('propeller command -1e+308 outside'), reasons


def _lockstep_plant(make_node):
    node, log = _plant_node(make_node, time_mode='lockstep', lockstep_timeout=0.1)
    deadline = time.monotonic() + 5.0
    while node.wall_start is None and time.monotonic() < deadline:
        node._on_tick()      # no command publishers: starts after lockstep_timeout
        time.sleep(0.02)
    assert node.wall_start is not None
    b = node.barrier
    assert b.waiting_for_ns == 0 and node.plant.time_ns == 0
    return node, callbacks(node)


def _send_instant(cb, t_ns, rudder=0.0):
    stamp = divmod(t_ns, 1_000_000_000)
    cb['cmd/propeller'](propeller_cmd_msg(stamp, 100.0))
    cb['cmd/stern_plane'](fin_cmd_msg(stamp, 0.0))
    cb['cmd/rudder'](fin_cmd_msg(stamp, rudder))


def test_lockstep_command_stamped_before_the_awaited_instant_is_stale_and_not_applied(
        make_node):
    node, cb = _lockstep_plant(make_node)
    b, plant = node.barrier, node.plant
    _send_instant(cb, 0, rudder=0.1)            # the commands of t = 0: integrate to 0.1 s
    assert plant.time_ns == 100_000_000 and b.waiting_for_ns == 100_000_000
    assert plant.command['rudder'] == 0.1
    for stamp in ((0, 0), (0, 99_999_999), (-2**31, 0), (0, 50_000_000)):
        cb['cmd/rudder'](fin_cmd_msg(stamp, 0.3))
    assert b.stale == {'propeller': 0, 'rudder': 4, 'stern_plane': 0}
    assert plant.command['rudder'] == 0.1 and plant.time_ns == 100_000_000
    # A NaN stamped with the awaited instant is taken and rejected by the plant; a
    # command for a later instant waits for it.
    cb['cmd/rudder'](fin_cmd_msg((0, 200_000_000), 0.2))
    _send_instant(cb, 100_000_000, rudder=NAN)
    assert plant.time_ns == 200_000_000
    assert plant.command['rudder'] == 0.1 and plant.rejected_count['rudder'] == 1
    cb['cmd/propeller'](propeller_cmd_msg((0, 200_000_000), 100.0))
    cb['cmd/stern_plane'](fin_cmd_msg((0, 200_000_000), 0.0))
    assert plant.time_ns == 300_000_000 and plant.command['rudder'] == 0.2
    # The rudder command of 0.2 s arriving again now is stale: the plant is past it.
    cb['cmd/rudder'](fin_cmd_msg((0, 200_000_000), -0.2))
    assert b.stale == {'propeller': 0, 'rudder': 5, 'stern_plane': 0}
    assert plant.command['rudder'] == 0.2 and plant.time_ns == 300_000_000


# ------------------------------------------------------------- parameter sets
def _param(name, value, kind=None):
    from rclpy.parameter import Parameter
    return Parameter(name, kind, value) if kind is not None else Parameter(name, value=value)


REFUSED = [
    # (loop, name, value, what the reason says)
    ('heading', 'kp', 'fast', 'must be a number'),            # string for a float
    ('heading', 'kd', True, 'must be a number'),              # bool for a number
    ('heading', 'lockstep', 1, 'must be true or false'),      # int for a bool
    ('speed', 'max_rpm', [1.0, 2.0], 'must be a number'),     # array for a float
    ('speed', 'ki', NAN, 'must be finite'),
    ('depth', 'kp', INF, 'must be finite'),
    ('depth', 'input_timeout', -INF, 'must be finite'),
    ('heading', 'kp', -1.0, 'out of range'),
    ('heading', 'max_rudder', 2.0, 'out of range'),
    ('speed', 'max_rpm', 3001, 'out of range'),
    ('depth', 'water_density', 500.0, 'out of range'),
    ('depth', 'sync_slop', 5.0, 'out of range'),
    ('heading', 'safe_output', 0.5, 'beyond the output limit'),   # max_rudder 0.349
    ('speed', 'safe_output', 200.0, 'beyond the output limit'),   # max_rpm 157.1 rad/s
    ('depth', 'safe_output', -0.4, 'beyond the output limit'),    # max_stern_plane 0.349
]


@pytest.mark.parametrize('loop, name, value, why', REFUSED,
                         ids=[f'{r[0]}-{r[1]}-{r[2]!r}' for r in REFUSED])
def test_bad_parameter_set_is_refused_with_a_reason_and_changes_nothing(
        make_node, loop, name, value, why):
    node, log, cb = _loop_node(make_node, loop)
    before = dict(node.runtime.controller.parameters), dict(node.runtime.node_values)
    result = node._on_set_parameters([_param(ros_name(loop, name), value)])
    assert result.successful is False
    assert ros_name(loop, name) in result.reason and why in result.reason, result.reason
    assert (node.runtime.controller.parameters, node.runtime.node_values) == before


def test_one_bad_parameter_refuses_the_whole_set(make_node):
    node, log, cb = _loop_node(make_node, 'heading')
    result = node.set_parameters_atomically([_param('kp_rad_per_rad', 1.0),
                                             _param('ki_rad_per_rad_per_s', NAN)])
    assert not result.successful and 'ki_rad_per_rad_per_s' in result.reason
    assert node.runtime.controller.parameters['kp'] == 1.5


def test_unknown_parameter_is_refused_naming_it(make_node):
    from rclpy.exceptions import ParameterNotDeclaredException
    node, log, cb = _loop_node(make_node, 'heading')
    # rclpy refuses undeclared names before the node's callback sees them (the
    # parameter service turns this exception into successful=False with its text) ...
    # (The exception text of this rclpy lists no names: "undeclared parameter(s): []".)
    with pytest.raises(ParameterNotDeclaredException):
        node.set_parameters([_param('kpp', 1.0)])
    assert not node.has_parameter('kpp')
    # ... so the callback sees only declared names: rclpy's own use_sim_time may be set
    # to the value it has, never changed at run time (it would stop the watchdogs).
    assert node._on_set_parameters([_param('use_sim_time', False)]).successful
    result = node._on_set_parameters([_param('use_sim_time', True)])
    assert not result.successful and 'use_sim_time cannot change at run time' in result.reason


@pytest.mark.parametrize('loop, name, value, check', [
    ('heading', 'kp', 1.0, lambda n: n.runtime.controller.parameters['kp'] == 1.0),
    ('speed', 'max_rpm', 1000.0, lambda n: n.runtime.output_limit() == pytest.approx(
        1000 * RPM_TO_RAD_S)),
    ('depth', 'safe_output', -0.1, lambda n: n.runtime.guard.safe_output == -0.1),
    ('heading', 'input_timeout', 0.5, lambda n: n.runtime.guard.watchdog.timeouts == {
        'compass': 0.5, 'gyro': 0.5}),
])
def test_valid_parameter_set_is_accepted_and_takes_effect(make_node, loop, name, value,
                                                          check):
    node, log, cb = _loop_node(make_node, loop)
    assert not check(node)
    name = ros_name(loop, name)
    result = node.set_parameters([_param(name, value)])[0]   # through rclpy's checks too
    assert result.successful, result.reason
    assert check(node)
    assert node.get_parameter(name).value == value


def test_heading_gain_set_changes_the_next_command(make_node):
    node, log, cb = _loop_node(make_node, 'heading')
    # The law alone: no deadband holding the rudder near its last command.
    assert node.set_parameters_atomically([_param('output_deadband_rad', 0.0)]).successful
    cb['setpoint/heading'](setpoint_msg((0, 0), 10 * DEG, True))
    for stamp, kp in (((1, 0), None), ((1, 100_000_000), 1.0)):
        if kp is not None:
            assert node.set_parameters_atomically([_param('kp_rad_per_rad', kp)]).successful
        cb['sensors/gyro'](gyro_msg(stamp, 0.0, 0.0, 0.0))
        cb['sensors/compass'](compass_msg(stamp, 0.0))
    assert _commands(log) == pytest.approx([-15 * DEG, -10 * DEG], abs=1e-3 * DEG)


# --------------------------------------------------------------- vehicle file
def _vehicle_doc():
    from utm_auv_sim.vehicle_model import DEFAULT_VEHICLE_FILE
    return yaml.safe_load(DEFAULT_VEHICLE_FILE.read_text())


def _write(tmp_path, name, text):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text if isinstance(text, str) else yaml.safe_dump(text))
    return path


def _mutated(change):
    doc = _vehicle_doc()
    change(doc)
    return doc


BAD_VEHICLES = [
    # (case, file content, what the message says)
    ('not_yaml', 'constants: [1, 2\nhydrodynamics: {', 'not valid YAML'),
    ('a_list', '- 1\n- 2\n', 'top level must be a mapping'),
    ('empty', '', 'top level must be a mapping'),
    ('missing_section', _mutated(lambda d: d.pop('propulsion')), "section 'propulsion'"),
    ('nan_coefficient', _mutated(lambda d: d['hydrodynamics'].update(Xpp=NAN)),
     'hydrodynamics.Xpp must be finite'),
    ('inf_coefficient', _mutated(lambda d: d['cross_flow_drag'].update(Cdy=-INF)),
     'cross_flow_drag.Cdy must be finite'),
    ('negative_mass', _mutated(lambda d: d['constants'].update(mass_kg=-5443.0)),
     'constants.mass_kg must be > 0'),
    ('string_coefficient', _mutated(lambda d: d['hydrodynamics'].update(Yv='big')),
     'hydrodynamics.Yv must be a number'),
    ('missing_coefficient', _mutated(lambda d: d['constants'].pop('Iy_kg_m2')),
     'constants.Iy_kg_m2 is missing'),
    ('unknown_coefficient', _mutated(lambda d: d['hydrodynamics'].update(Xfoo=1.0)),
     'unknown coefficients'),
    ('bad_vector', _mutated(lambda d: d['constants'].update(r_g_m=[0.0, NAN])),
     'constants.r_g_m must be a list of 3 finite numbers'),
    ('length_without_unit', _mutated(lambda d: d['constants'].update(L=d['constants'].pop('L_m'))),
     'constants.L: needs its unit in the key: L_m'),
    ('unknown_constant', _mutated(lambda d: d['constants'].update(L_ft=17.4)),
     "constants: unknown key 'L_ft' (allowed: L_m, g_m_s2, rho_kg_m3"),
]


@pytest.mark.parametrize('case, content, why', BAD_VEHICLES, ids=[c[0] for c in BAD_VEHICLES])
def test_bad_vehicle_file_raises_vehicle_file_error_naming_file_and_problem(
        tmp_path, case, content, why):
    from utm_auv_sim.vehicle_model import VehicleFileError, load_vehicle
    path = _write(tmp_path, f'{case}.yaml', content)
    with pytest.raises(VehicleFileError) as exc:
        load_vehicle(path)
    assert str(path) in str(exc.value) and why in str(exc.value), str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_missing_vehicle_file_or_a_directory_raises_vehicle_file_error(tmp_path):
    from utm_auv_sim.vehicle_model import VehicleFileError, load_vehicle
    fifo = tmp_path / 'pipe.yaml'
    os.mkfifo(fifo)             # refused without blocking on the open
    for path, why in ((tmp_path / 'nope.yaml', 'No such file'),
                      (tmp_path, 'is a directory, not a regular file'),
                      (fifo, 'not a regular file')):
        with pytest.raises(VehicleFileError) as exc:
            load_vehicle(path)
        assert str(path) in str(exc.value)
        assert why in str(exc.value), str(exc.value)


def test_the_unmodified_vehicle_document_loads(tmp_path):
    """The mutations above start from a valid document (so each case fails for its own
    reason)."""
    from utm_auv_sim.vehicle_model import load_vehicle
    params = load_vehicle(_write(tmp_path, 'ok.yaml', _vehicle_doc()))
    assert params.mass == pytest.approx(53400.0 / 9.81)


def test_binary_vehicle_file_raises_vehicle_file_error_naming_the_file(tmp_path):
    from utm_auv_sim.vehicle_model import VehicleFileError, load_vehicle
    path = _write(tmp_path, 'binary.yaml', b'\xff\xfe\x00\x01\x80garbage')
    with pytest.raises(VehicleFileError, match='binary.yaml'):
        load_vehicle(path)


def test_vehicle_variant_that_is_not_a_mapping_raises_vehicle_file_error(tmp_path):
    from utm_auv_sim.vehicle_model import VehicleFileError, load_vehicle
    path = _write(tmp_path, 'variant.yaml', _mutated(lambda d: d.update(variant=[1, 2])))
    with pytest.raises(VehicleFileError, match='variant'):
        load_vehicle(path)


def test_plant_with_a_missing_vehicle_file_exits_2_naming_it(procs):
    procs.start('plant', 'plant.py', '--ros-args', '-p', 'vehicle_file:=/nonexistent.yaml')
    assert procs.wait('plant', 30) == 2
    log = procs.log('plant')
    assert 'plant: error: /nonexistent.yaml: cannot read vehicle file' in log, log
    assert 'Traceback' not in log, log
