"""Safe semantics (issue 12, item 5) in the nodes: a released loop (Setpoint.enabled
false) flies its neutral output; setpoints beyond the supervisor's envelope are refused,
in mission files (naming the leg and the field) and on the setpoint topic; the safety
stage of a diverging abort reaches the controllers (stage 2 abort gains, stage 3 fixed
outputs) and is published by the mission node with the reason in MissionStatus and
/diagnostics. The escalation flown in the offline graph, with numbers, is in
test_fault_reactions.py; the supervisor's escalation rules in test_safety_core.py.

The nodes are built in this process (own rclpy context and DDS domain); their
publishers' ``publish`` is replaced by a recorder and the subscription callbacks are
called directly."""
from __future__ import annotations

import math
import os
import time

import pytest

from ros_helpers import NODE_KINDS, ros_name

DEG = math.pi / 180
RHO_G = 1025.0 * 9.81
P_ATM = 101325.0
RPM = 2 * math.pi / 60


@pytest.fixture(scope='module')
def ros_context():
    import rclpy
    from ros_helpers import fresh_domain_id
    saved = os.environ.get('ROS_DOMAIN_ID')
    domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    yield context
    rclpy.try_shutdown(context=context)
    if saved is None:
        os.environ.pop('ROS_DOMAIN_ID', None)
    else:
        os.environ['ROS_DOMAIN_ID'] = saved


@pytest.fixture
def node_of(ros_context):
    """node_of(NodeClass, **parameters) -> (node, log, callbacks by relative topic)."""
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    nodes = []

    def make(cls, **params):
        node = cls(context=ros_context,
                   parameter_overrides=[Parameter(ros_name(NODE_KINDS[cls.__name__], k),
                                                  value=v) for k, v in params.items()])
        node.get_logger().set_level(LoggingSeverity.FATAL)
        nodes.append(node)
        log = []
        for attr in ('cmd_pub', 'state_pub', 'diag_pub', 'status_pub', 'stage_pub'):
            pub = getattr(node, attr, None)
            if pub is not None:
                pub.publish = lambda m, kind=attr[:-4]: log.append((kind, m))
        for name, pub in getattr(node, 'setpoint_pubs', {}).items():
            pub.publish = lambda m, kind=name: log.append((kind, m))
        cbs = {}
        for sub in node.subscriptions:
            cb = getattr(sub, 'utm_source_callback', None)      # trusted: (msg, source)
            cbs[sub.topic_name.lstrip('/')] = \
                (lambda m, cb=cb: cb(m, None)) if cb is not None else sub.callback
        return node, log, cbs

    yield make
    for node in nodes:
        node.destroy_node()


def stamped(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return msg


def setpoint(t, value, enabled=True):
    from utm_auv_msgs.msg import Setpoint
    return stamped(Setpoint(value=value, enabled=enabled), t)


def gyro(t, y=0.0, z=0.0):
    from sensor_msgs.msg import Imu
    m = stamped(Imu(), t)
    m.angular_velocity.y, m.angular_velocity.z = y, z
    return m


def feed(loop, cbs, t, k=0):
    """The inputs of one instant t for ``loop`` (small changes: nothing frozen)."""
    from sensor_msgs.msg import FluidPressure
    from utm_auv_msgs.msg import CompassHeading, DvlVelocity, Inclinometer
    if loop == 'speed':
        m = stamped(DvlVelocity(bottom_lock=True, altitude=30.0), t)
        m.velocity.x = 1.0 + 1e-4 * k
        cbs['sensors/dvl'](m)
    elif loop == 'heading':
        cbs['sensors/gyro'](gyro(t, z=1e-5 * k))
        cbs['sensors/compass'](stamped(CompassHeading(heading=1e-4 * k), t))
    else:
        cbs['sensors/gyro'](gyro(t, y=1e-5 * k))
        cbs['sensors/inclinometer'](stamped(Inclinometer(pitch=1e-4 * k), t))
        cbs['sensors/pressure'](stamped(FluidPressure(fluid_pressure=P_ATM + RHO_G * 10.0), t))


def commands(log):
    return [m.angular_velocity if hasattr(m, 'angular_velocity') else m.angle
            for kind, m in log if kind == 'cmd']


NODES = {'speed': ('speed_node', 'SpeedNode', 1.5),
         'heading': ('heading_node', 'HeadingNode', 10 * DEG),
         'depth': ('depth_node', 'DepthNode', 30.0)}


def node_class(loop):
    import importlib
    module, name, _ = NODES[loop]
    return getattr(importlib.import_module(f'utm_auv_control.{module}'), name)


# ----------------------------------------------------------- released loop: neutral
@pytest.mark.parametrize('loop', sorted(NODES))
def test_released_loop_flies_its_neutral_output_and_restarts_fresh(node_of, loop):
    node, log, cbs = node_of(node_class(loop))
    sp = NODES[loop][2]
    cbs[f'setpoint/{loop}'](setpoint(0.0, sp))
    for k in range(1, 6):
        feed(loop, cbs, k * 0.2, k)
    engaged = commands(log)
    assert len(engaged) == 5 and all(abs(c) > 0.01 for c in engaged), engaged
    # Released at t = 1.1 s: the neutral output (0: propeller stopped, rudder and stern
    # plane centred) for every sample, not the last output.
    cbs[f'setpoint/{loop}'](setpoint(1.1, sp, enabled=False))
    n = len(log)
    for k in range(6, 11):
        feed(loop, cbs, k * 0.2, k)
    assert commands(log[n:]) == [0.0] * 5
    states = [m for kind, m in log[n:] if kind == 'state']
    assert len(states) == 5 and all(not s.active and s.output == 0.0 and s.setpoint == sp
                                    for s in states)
    # Enabled again at t = 2.3 s: a fresh controller (no integrator from before).
    cbs[f'setpoint/{loop}'](setpoint(2.3, sp))
    n = len(log)
    feed(loop, cbs, 2.4, 1)              # the inputs of the first sample again
    again = [m for kind, m in log[n:] if kind == 'state']
    assert again[0].active and again[0].integral == 0.0
    assert commands(log[n:]) == [engaged[0]]


# ------------------------------------------------ setpoints beyond the envelope
def test_depth_setpoints_beyond_max_depth_are_refused_at_run_time(node_of):
    from rclpy.parameter import Parameter
    from utm_auv_control.depth_node import DepthNode
    node, log, cbs = node_of(DepthNode)
    assert node.runtime.setpoint_range() == (0.0, 100.0)    # max_depth 100 m, as the supervisor
    cbs['setpoint/depth'](setpoint(0.0, 1000.0))
    assert node.runtime.health.last_rejection == ('depth setpoint 1000.0 is not finite or outside '
                                          '[0, 100]: rejected')
    feed('depth', cbs, 0.1)
    assert commands(log) == []                           # no setpoint in force
    cbs['setpoint/depth'](setpoint(0.0, 100.0))
    feed('depth', cbs, 0.2)
    assert [m.setpoint for kind, m in log if kind == 'state'] == [100.0]
    assert node.set_parameters_atomically([Parameter('max_depth_m', value=50.0)]).successful
    cbs['setpoint/depth'](setpoint(0.3, 60.0))
    assert 'depth setpoint 60.0 is not finite or outside [0, 50]' in \
        node.runtime.health.last_rejection
    assert node.runtime.health.rejected == 2
    cbs['setpoint/depth'](setpoint(0.3, -0.5))
    assert node.runtime.health.rejected == 3
    cbs['setpoint/depth'](setpoint(0.3, 50.0))
    feed('depth', cbs, 0.4)
    assert [m.setpoint for kind, m in log if kind == 'state'] == [100.0, 50.0]


DIVE = """\
name: dive
legs:
  - {name: start, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 5}}
  - {name: deep, speed: hold, heading: hold, depth: {m: 120}, end: {duration_s: 5}}
  - {name: stay, speed: hold, heading: hold, depth: hold, end: {duration_s: 5}}
"""


def test_mission_legs_beyond_the_envelope_are_refused_naming_leg_and_field():
    from utm_auv_control.mission import MissionError, check_depth_limits, parse_mission_text
    mission = parse_mission_text(DIVE, 'dive.yaml')        # within the file format's 1000 m
    with pytest.raises(MissionError) as err:
        check_depth_limits(mission, 0.0, 100.0)
    assert str(err.value) == ("dive.yaml: leg 2 ('deep'): depth: 120 m is deeper than "
                              "max_depth 100 m (the supervisor's envelope)")
    with pytest.raises(MissionError) as err:
        check_depth_limits(mission, 12.0, 200.0)
    assert str(err.value) == ("dive.yaml: leg 1 ('start'): depth: 10 m is shallower than "
                              "min_depth 12 m (a leg to the surface says 'depth: surface')")
    assert check_depth_limits(mission, 10.0, 120.0) is mission    # the bounds are allowed
    for bad in ((-1.0, 100.0), (0.0, math.nan), (50.0, 20.0)):
        with pytest.raises(ValueError, match='depth'):
            check_depth_limits(mission, *bad)


def test_mission_node_refuses_a_file_beyond_its_max_depth_before_it_publishes(
        ros_context, tmp_path):
    from utm_auv_control.mission import MissionError
    from utm_auv_control.mission_node import MissionNode
    from rclpy.parameter import Parameter
    path = tmp_path / 'dive.yaml'
    path.write_text(DIVE)
    with pytest.raises(MissionError, match=r"dive.yaml: leg 2 \('deep'\): depth: 120 m is "
                                           r'deeper than max_depth 100 m'):
        MissionNode(context=ros_context,
                    parameter_overrides=[Parameter('mission_file', value=str(path))])
    # The design study's mission (30 m deep) against a 25 m envelope, and a minimum.
    with pytest.raises(MissionError, match=r"paper.yaml: leg 3 \('depth_change'\): depth: "
                                           r'30 m is deeper than max_depth 25 m'):
        MissionNode(context=ros_context,
                    parameter_overrides=[Parameter('max_depth_m', value=25.0)])
    with pytest.raises(MissionError, match=r"leg 1 \('speed_step'\): depth: 10 m is "
                                           r'shallower than min_depth 11 m'):
        MissionNode(context=ros_context,
                    parameter_overrides=[Parameter('min_depth_m', value=11.0)])


# ------------------------------------------------------------ the safety stage
def stage(n):
    from std_msgs.msg import UInt8
    return UInt8(data=n)


def test_controller_takes_abort_gains_in_stage_2_and_a_fixed_output_in_stage_3(node_of):
    from utm_auv_control.depth_controller import DepthController
    from utm_auv_control.depth_node import DepthNode
    from utm_auv_control.supervisor import abort_parameters
    wild = dict(kp=10.0, ki=10.0, k_theta=100.0, k_q=1000.0, max_pitch=45 * DEG)
    node, log, cbs = node_of(DepthNode, **wild)
    cbs['setpoint/depth'](setpoint(0.0, 11.0))
    feed('depth', cbs, 0.1, 1)
    assert commands(log) == [20 * DEG]                   # 1 m too shallow: saturated
    cbs['safety/stage'](stage(1))                        # stage 1: setpoints only
    feed('depth', cbs, 0.2, 2)
    assert commands(log)[-1] == 20 * DEG
    cbs['safety/stage'](stage(2))
    feed('depth', cbs, 0.3, 3)
    # The command of a fresh abort-gains controller for these inputs: 1 m error ->
    # pitch command -0.1 rad -> stern plane 2 * (0.0003 + 0.1) + 2 * (-3e-5) rad.
    expected = DepthController(**abort_parameters(DepthController(**wild).parameters,
                                                  DepthController.ABORT_GAINS)).update(
        0.3, 11.0, 10.0, 3e-4, -3e-5)
    assert commands(log)[-1] == pytest.approx(expected.output) == pytest.approx(0.20054)
    assert node.runtime.controller.parameters['kp'] == 0.1
    assert node.runtime.controller.parameters['max_pitch'] == pytest.approx(15 * DEG)
    # Stage 3: the safe output (nose up) whatever the inputs.
    cbs['safety/stage'](stage(3))
    n = len(log)
    for k in range(4, 7):
        feed('depth', cbs, 0.1 * k, k)
    assert commands(log)[-3:] == [-5 * DEG] * 3
    assert [(m.active, m.output) for kind, m in log[n:] if kind == 'state'] == \
        [(False, -5 * DEG)] * 3
    # An unknown stage is refused; a gain set in stage 3 acts on the abort controller;
    # back to stage 0: the own gains, as the parameters are now.
    from rclpy.parameter import Parameter
    cbs['safety/stage'](stage(7))
    assert 'safety stage 7 unknown' in node.runtime.health.last_rejection
    assert node.set_parameters([Parameter('kp_rad_per_m', value=5.0)])[0].successful
    gains = node.runtime.controller.parameters
    assert gains['kp'] == 5.0 and gains['ki'] == 0.0
    cbs['safety/stage'](stage(0))
    feed('depth', cbs, 0.8, 8)
    assert commands(log)[-1] == 20 * DEG
    gains = node.runtime.controller.parameters
    assert (gains['kp'], gains['ki']) == (5.0, 10.0)


def test_stage_3_stops_the_propeller_also_with_the_dvl_lost(node_of):
    from utm_auv_control.speed_node import SpeedNode
    node, log, cbs = node_of(SpeedNode, input_timeout=0.05, control_period=0.02)
    cbs['setpoint/speed'](setpoint(0.0, 1.5))
    feed('speed', cbs, 0.1, 1)
    assert commands(log)[-1] > 100.0
    cbs['safety/stage'](stage(3))
    feed('speed', cbs, 0.2, 2)
    assert commands(log)[-1] == 0.0
    # The DVL stops: once stale, the watchdog's command is the stage-3 one (0), not the
    # safe output of 1000 rpm; on_loop is called as run_node does, until it sends.
    n = len(log)
    deadline = time.monotonic() + 10.0
    while not commands(log[n:]) and time.monotonic() < deadline:
        node.on_loop()
    guard = node.runtime.guard
    assert commands(log[n:])[:1] == [0.0] and guard.safe and guard.trips == 1
    cbs['safety/stage'](stage(1))
    assert node.runtime.guard.safe_output == pytest.approx(1000 * RPM)


# ------------------------------------------------- the mission node's side of it
def mission_instant(cbs, t, depth, k):
    from sensor_msgs.msg import FluidPressure
    from utm_auv_msgs.msg import CompassHeading, DvlVelocity, Inclinometer
    dvl = stamped(DvlVelocity(bottom_lock=True, altitude=40.0), t)
    dvl.velocity.x = 1.5 + 1e-4 * (k % 5)
    cbs['sensors/dvl'](dvl)
    cbs['sensors/compass'](stamped(CompassHeading(heading=1e-4 * (k % 5)), t))
    cbs['sensors/inclinometer'](stamped(Inclinometer(pitch=1e-4 * (k % 5)), t))
    cbs['sensors/gyro'](gyro(t, z=1e-5 * (k % 5)))
    cbs['sensors/pressure'](stamped(FluidPressure(fluid_pressure=P_ATM + RHO_G * depth), t))


def test_mission_node_publishes_the_stage_and_the_escalation_reason(node_of):
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_srvs.srv import Trigger
    from utm_auv_control.mission_node import MissionNode
    # escalation_time 0.3 s of node clock (here the wall clock), so the test is short.
    node, log, cbs = node_of(MissionNode, escalation_time=0.3)
    for k in range(3):
        mission_instant(cbs, 0.1 * k, 10.0, k)
    assert node.runtime.runner.state.state == 'running' and node.runtime.stage == 0
    assert node._on_abort_request(Trigger.Request(), Trigger.Response()).success
    assert [m.data for kind, m in log if kind == 'stage'] == [1]
    # The abort sinks (0.5 m per 0.1 s sample, to 20 m): stage 2 once it has been more
    # than sink_margin 1 m below its shallowest for escalation_time.
    k, deadline = 3, time.monotonic() + 20.0
    while node.runtime.stage < 2 and time.monotonic() < deadline:
        mission_instant(cbs, 0.1 * k, min(20.0, 10.0 + 0.5 * (k - 3)), k)
        k += 1
    assert [m.data for kind, m in log if kind == 'stage'] == [1, 2]
    status = [m for kind, m in log if kind == 'status'][-1]
    assert status.state_name == 'aborted'
    assert status.message.startswith('abort requested (mission/abort service); stage 2 '
                                     '(abort gains): depth ')
    assert 'more than sink_margin 1 m below the shallowest 10.00 m of stage 1' in status.message
    diag = [m.status[0] for kind, m in log if kind == 'diag'][-1]
    assert diag.level == DiagnosticStatus.ERROR and 'stage 2 (abort gains)' in diag.message
    assert {v.key: v.value for v in diag.values}['safety_stage'] == '2'


def test_mission_node_reports_an_implausible_sample_once(node_of):
    from diagnostic_msgs.msg import DiagnosticStatus
    from utm_auv_control.mission_node import MissionNode
    from utm_auv_msgs.msg import DvlVelocity
    node, log, cbs = node_of(MissionNode)
    for k in range(3):
        mission_instant(cbs, 0.1 * k, 10.0, k)
    for k in (3, 4):
        bogus = stamped(DvlVelocity(bottom_lock=True, altitude=40.0), 0.1 * k)
        bogus.velocity.x = 1e6
        cbs['sensors/dvl'](bogus)
    node.publish_diagnostics(500_000_000)
    node.publish_diagnostics(600_000_000)
    first, second = [m.status[0] for kind, m in log if kind == 'diag'][-2:]
    assert first.level == DiagnosticStatus.WARN
    assert 'rejected: supervisor: dvl velocity |v| 1e+06 m/s beyond 10 m/s: implausible ' \
           '(stamp 0.300 s)' in first.message
    assert second.level == DiagnosticStatus.OK and 'rejected' not in second.message
    assert node.runtime.supervisor.plausibility.rejected['dvl'] == 2
    assert node.runtime.last['dvl'][0] < 2.0              # the supervisor's view: not used
