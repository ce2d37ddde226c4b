"""The safety reactions in the real node graph (separate processes, DDS, sim time paced
at 4x the wall clock by run_mission.py --free-run): a pressure sensor lost by a fault
injected through the plant's service, the abort service, a controller killed and
restarted from the mission file while the bag records.
Times are read from the bag on the sim clock; margins allow for the free-running
graph's message delays (a few 0.1 s samples)."""
import math

import pytest

import mission_report
from ros_helpers import MissionRun, Probe, fresh_domain_id
from test_run_mission import finish

# serial: free-running graphs at x2 and x4, run after the parallel part (conftest.py)
pytestmark = pytest.mark.serial

FACTOR = '4'
MISSION = """\
name: safety
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 40}}
"""
KILL = """\
name: kill
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 50}}
faults:
  - {kind: controller_kill, controller: depth_controller, at_s: 10, restart_after_s: 3}
"""


def start(tmp_path, mission_text, domain, *extra, factor=FACTOR):
    mission = tmp_path / 'mission.yaml'
    mission.write_text(mission_text)
    return MissionRun(tmp_path / 'out', domain, '--mission', str(mission), '--free-run',
                      '--factor', factor, '--no-figures', *extra)


def wait_mission_time(probe, t, timeout=90.0):
    st = probe.received['/auv/mission/status']
    assert probe.spin_for(timeout, until=lambda: st and st[-1].mission_time >= t), \
        'mission did not reach t = %g s' % t


def call(probe, srv_type, name, request, timeout=20.0):
    client = probe.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), name
    future = client.call_async(request)
    assert probe.spin_for(timeout, until=future.done)
    return future.result()


def read_bag(path):
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([path], default_typestore=mission_report.typestore()) as reader:
        for conn, _, data in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(data, conn.msgtype))
    return out


def stamp(m):
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def diagnostics(bag, name_part, level=None):
    """(stamp, status) of /diagnostics statuses whose name contains name_part."""
    def as_int(v):           # rosbags reads the byte field as an int, rclpy as bytes
        return v[0] if isinstance(v, (bytes, bytearray)) else int(v)
    return [(stamp(a), s) for a in bag.get('/diagnostics', []) for s in a.status
            if name_part in s.name and (level is None or as_int(s.level) == level)]


def offline_rise(fault_s: float, kill_s: float, restart_after_s: float) -> dict:
    """The offline graph (the same core objects, in one process) flying MISSION with
    what the node graph flew: a 5 s pressure dropout from mission time ``fault_s`` and
    the heading controller killed at ``kill_s`` and back ``restart_after_s`` later. How
    far the vehicle rose 10 s and 19 s after its abort (m, true depth)."""
    import yaml
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import parse_mission_text
    from utm_auv_sim.faults import parse_faults
    faults = parse_faults(yaml.safe_load(
        f'[{{kind: sensor_dropout, sensor: pressure, at_s: {fault_s:.3f}, duration_s: 5}}, '
        f'{{kind: controller_kill, controller: heading_controller, at_s: {kill_s:.3f}, '
        f'restart_after_s: {restart_after_s:.3f}}}]'))
    tr = OfflineGraph(parse_mission_text(MISSION), faults).run(40.0)
    t_abort = tr.first_event('supervisor', 'abort')[0]
    depth = tr.depth[tr.at(t_abort)]
    return {dt: float(depth - tr.depth[tr.at(t_abort + dt)]) for dt in (10.0, 19.0)}


def latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope='module')
def pressure_loss(tmp_path_factory):
    """Inject a 5 s pressure dropout by service at t = 15 s; abort twice by service."""
    from std_srvs.srv import Trigger
    from utm_auv_msgs.msg import MissionStatus
    from utm_auv_msgs.srv import InjectFault
    tmp = tmp_path_factory.mktemp('pressure_loss')
    domain = fresh_domain_id()
    # x2: at x4 a loaded machine makes the free-running graph lag behind its pace.
    proc = start(tmp, MISSION, domain, '--after-abort', '20', factor='2')
    try:
        with Probe(domain) as probe:
            probe.subscribe(MissionStatus, '/auv/mission/status', latched())
            wait_mission_time(probe, 15.0)
            fault = call(probe, InjectFault, '/auv/plant/inject_fault', InjectFault.Request(
                fault='{kind: sensor_dropout, sensor: pressure, duration_s: 5}'))
            refused = call(probe, InjectFault, '/auv/plant/inject_fault', InjectFault.Request(
                fault='{kind: sensor_dropout, sensor: sonar, duration_s: 5}'))
            st = probe.received['/auv/mission/status']
            assert probe.spin_for(60, until=lambda: st[-1].state_name == 'aborted')
            again = call(probe, Trigger, '/auv/mission/abort', Trigger.Request())
            # A controller killed (and restarted 2 s later) at run time, by service.
            kill = call(probe, InjectFault, '/auv/run_mission/inject_fault',
                        InjectFault.Request(fault='{kind: controller_kill, controller: '
                                                  'heading_controller, restart_after_s: 2}'))
            wrong = call(probe, InjectFault, '/auv/plant/inject_fault', InjectFault.Request(
                fault='{kind: controller_kill, controller: heading_controller}'))
        out = finish(proc, 120)
    finally:
        if proc.poll() is None:
            finish(proc, 1)
    return {'fault': fault, 'refused': refused, 'again': again, 'kill': kill, 'wrong': wrong,
            'out': out, 'run': proc.summary(),
            'bag': read_bag(tmp / 'out' / 'bag')}


def test_fault_service_accepts_a_valid_fault_and_names_what_is_wrong(pressure_loss):
    assert pressure_loss['fault'].success, pressure_loss['fault'].message
    assert 'pressure' in pressure_loss['fault'].message
    r = pressure_loss['refused']
    assert not r.success and 'sonar' in r.message and 'sensor' in r.message


def test_pressure_loss_safe_output_abort_and_rise_in_the_node_graph(pressure_loss):
    bag, out = pressure_loss['bag'], pressure_loss['out']
    # The plant reports when the fault started (its /diagnostics 'faults' status).
    started = [t for t, s in diagnostics(bag, 'plant: faults') if 'pressure' in s.message]
    assert started, out
    t_fault = started[0]
    # Depth loop: ERROR 'stale input: pressure' input_timeout (1 s) after the last
    # pressure sample before the fault, + up to 0.5 s of graph delay.
    last = max(stamp(m) for m in bag['/auv/sensors/pressure'] if stamp(m) <= t_fault)
    # (Only those after the fault: at x4 the 1 s input_timeout is 0.25 s of wall time, and
    # a stall of the machine can trip it for a moment before.)
    errs = [t for t, s in diagnostics(bag, 'depth loop', 2)
            if 'stale input: pressure' in s.message and t > last]
    assert errs, out
    assert 1.0 <= errs[0] - last <= 1.5
    # It flew the safe stern plane (-5 deg) while the pressure was gone.
    cmds = [(stamp(m), m.angle) for m in bag['/auv/cmd/stern_plane']]
    during = [a for t, a in cmds if t_fault + 1.6 <= t <= t_fault + 4.5]
    assert during and all(math.degrees(a) == pytest.approx(-5.0) for a in during)
    # Supervisor: abort with the reason within max_sensor_age (2 s) + 0.5 s.
    aborted = [m for m in bag['/auv/mission/status'] if m.state_name == 'aborted']
    assert aborted, out
    assert 'no valid pressure sample' in aborted[0].message
    assert 2.0 <= stamp(aborted[0]) - last <= 2.5
    # The plant took every command of the loops that stayed up: its command watchdog
    # tripped only on the rudder, whose controller was killed. (A plant behind its clock
    # used to serve one callback per tick, a ready timer first: the propeller and stern
    # plane commands waited in their queues, the watchdog put both on their safe values
    # over and over, and the vehicle rose 0.39 m instead of 0.44 m.)
    tripped = {s.message.split()[1] for _, s in diagnostics(bag, 'plant: command watchdog', 2)}
    assert tripped == {'rudder'}, tripped
    # The vehicle rises as in the offline graph given the same fault at the same mission
    # time: ground truth depth (ENU z = -depth) 10 s and 19 s after the abort, shallower
    # than at the abort by what the offline graph's vehicle rose (about 0.44 m and
    # 1.24-1.29 m: the setpoint ramps at 0.17 m/s, the vehicle follows with a lag)
    # within 0.1 m and 0.15 m (the free-running graph's commands come up to 0.2 s later
    # than in lockstep); never deeper than 10.3 m.
    odo = [(stamp(m), -m.pose.pose.position.z) for m in bag['/auv/ground_truth/odometry']]
    t_abort = stamp(aborted[0])

    def z_at(t):
        return min(odo, key=lambda p: abs(p[0] - t))[1]
    # What the node graph flew, in mission time: the fault's start, the heading
    # controller's kill and restart (run.json) and the new process's first rudder
    # command (its start-up is part of the outage).
    running = next(m for m in bag['/auv/mission/status'] if m.state_name == 'running')
    offset = stamp(running) - running.mission_time          # plant time - mission time
    at = {e['event']: e['mission_time_s'] for e in pressure_loss['run']['events']
          if e['process'] == 'heading'}
    kill_s = at['killed']
    back_s = min(stamp(m) for m in bag['/auv/cmd/rudder']
                 if stamp(m) > at['restarted'] + offset) - offset
    offline = offline_rise(t_fault - offset, kill_s, back_s - kill_s)
    rise = {dt: z_at(t_abort) - z_at(t_abort + dt) for dt in (10.0, 19.0)}
    assert rise[10.0] >= 0.3 and rise[19.0] >= 1.0, (rise, offline)
    assert abs(rise[10.0] - offline[10.0]) <= 0.1, (rise, offline)
    assert abs(rise[19.0] - offline[19.0]) <= 0.15, (rise, offline)
    assert max(z for _, z in odo) <= 10.3
    # The loop recovered when the pressure came back (5 s dropout).
    oks = [t for t, s in diagnostics(bag, 'depth loop', 0) if t > errs[0]]
    assert oks and oks[0] - t_fault <= 6.5


def test_controller_killed_by_service_at_run_time(pressure_loss):
    r = pressure_loss
    assert r['kill'].success, r['kill'].message
    assert [(e['event'], e['process']) for e in r['run']['events']] == \
        [('killed', 'heading'), ('restarted', 'heading')], r['out']
    assert not r['wrong'].success and 'run_mission/inject_fault' in r['wrong'].message


def test_second_abort_is_refused_with_the_state(pressure_loss):
    again = pressure_loss['again']
    assert not again.success and again.message == 'not aborted: mission is aborted'


@pytest.fixture(scope='module')
def killed(tmp_path_factory):
    """The depth controller killed at t = 10 s and restarted 3 s later (mission file
    fault), at x2 (a process start and DDS discovery take 2-5 s of wall time); the abort
    service called at t = 45 s."""
    from std_srvs.srv import Trigger
    from utm_auv_msgs.msg import MissionStatus
    tmp = tmp_path_factory.mktemp('killed')
    domain = fresh_domain_id()
    proc = start(tmp, KILL, domain, '--after-abort', '3', factor='2')
    try:
        with Probe(domain) as probe:
            probe.subscribe(MissionStatus, '/auv/mission/status', latched())
            wait_mission_time(probe, 45.0)
            abort = call(probe, Trigger, '/auv/mission/abort', Trigger.Request())
        out = finish(proc, 120)
    finally:
        if proc.poll() is None:
            finish(proc, 1)
    return {'abort': abort, 'out': out, 'run': proc.summary(),
            'bag': read_bag(tmp / 'out' / 'bag')}


def test_killed_controller_is_restarted_and_flies_on(killed):
    bag, out = killed['bag'], killed['out']
    events = [(e['event'], e['process']) for e in killed['run']['events']]
    assert events == [('killed', 'depth'), ('restarted', 'depth')], out
    assert killed['run']['events'][0]['restart_after_s'] == 3
    # The plant noticed the missing stern-plane commands command_timeout (2 s) after the
    # last one arrived: at least 2 s after its stamp, at most 1 s of lag more (the kill
    # comes at mission time 10 s; on a loaded machine the last command can be older).
    cmds = [stamp(m) for m in bag['/auv/cmd/stern_plane']]
    last = max(t for t in cmds if t <= 10.5)
    lost = [t for t, s in diagnostics(bag, 'command watchdog', 2)
            if 'stern_plane' in s.message]
    assert lost, out
    assert 9.0 <= last and last + 2.0 - 1e-6 <= lost[0] <= last + 3.0, (last, lost[0])
    # No stern-plane command in the outage, commands again after the restart (process
    # start and discovery: up to 8 s of wall time, 16 s of sim time at x2).
    gap = [t for t in cmds if 10.5 < t < 13.0]
    assert not gap
    after = [t for t in cmds if t >= 13.0]
    assert after and after[0] <= 13.0 + 16.0
    # The restarted controller took the latched setpoint (10 m) and holds the depth,
    # until the abort (requested once the mission time reached 45 s: it can take
    # effect at 45.0 s itself, whose setpoint is then the abort ramp's).
    states = [m for m in bag['/auv/control/depth/state']
              if after[0] < stamp(m) < 45.0 and m.active]
    assert states and all(s.setpoint == pytest.approx(10.0) for s in states)
    odo = [(stamp(m), -m.pose.pose.position.z) for m in bag['/auv/ground_truth/odometry']]
    assert all(abs(z - 10.0) <= 1.0 for t, z in odo if 10.0 <= t <= 45.0)
    settled = [z for t, z in odo if after[0] + 8.0 <= t <= 45.0]
    assert len(settled) >= 50 and all(abs(z - 10.0) <= 0.3 for z in settled)


def test_recording_loses_nothing_of_the_processes_that_stayed_up(killed):
    bag = killed['bag']
    for topic in ('/auv/sensors/pressure', '/auv/sensors/compass', '/auv/sensors/gyro',
                  '/auv/ground_truth/odometry', '/auv/setpoint/depth', '/auv/cmd/rudder',
                  '/auv/cmd/propeller', '/auv/mission/status'):
        stamps = sorted({round(stamp(m), 3) for m in bag[topic]})
        gaps = [round(b - a, 3) for a, b in zip(stamps, stamps[1:])]
        # One message per 0.1 s sample (commands: one per primary sample), from the first
        # to the last: nothing lost while the depth controller died and came back.
        assert len(stamps) >= 450 and max(gaps) <= 0.1 + 1e-6, (topic, max(gaps))


def test_abort_service_aborts_with_the_reason_in_the_status(killed):
    bag, abort = killed['bag'], killed['abort']
    assert abort.success and abort.message.startswith('aborted at 4')
    aborted = [m for m in bag['/auv/mission/status'] if m.state_name == 'aborted']
    assert aborted and aborted[0].message == 'abort requested (mission/abort service)'
    assert 45.0 <= aborted[0].mission_time <= 46.0
    # From then on the depth setpoint ramps towards the surface: in stamp order (each
    # setpoint is stamped with the sample it answers; on a loaded machine a pressure
    # sample can arrive after the clock-driven check has published a newer one).
    sp = sorted((stamp(m), m.value) for m in bag['/auv/setpoint/depth'] if stamp(m) >= stamp(
        aborted[0]) + 1.0)
    assert sp and sp[-1][1] < 10.0 and all(b <= a for (_, a), (_, b) in zip(sp, sp[1:]))
