"""Process death handled as on a vehicle, and one graph per domain (issue 12, items 6-7):
a dead controller does not end the run (the plant's command watchdog takes its channel),
run_mission.py's children die with it, and a second graph on the same domain is refused."""
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from ros_helpers import MissionRun, Probe, fresh_domain_id
from test_lockstep_determinism import pids_in_domain

MISSION = """\
name: short
legs:
  - name: hold
    speed: {m_s: 1.5}
    heading: {deg: 20}
    depth: {m: 12}
    end: {duration_s: 25}
"""


def start_run(tmp_path: Path, domain: int, *args: str, name='run') -> MissionRun:
    mission = tmp_path / 'short.yaml'
    mission.write_text(MISSION)
    return MissionRun(tmp_path / name, domain, '--mission', str(mission), '--no-figures',
                      '--progress-every', '100', *args)


def finish(proc: MissionRun, timeout: float) -> str:
    return proc.finish(timeout)


def wait_for(condition, timeout: float, step: float = 0.1) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


def kill_when_running(domain: int, script: str, after_s: float, stop: threading.Event,
                      killed: list):
    """SIGKILL ``script`` of this domain once the mission has run ``after_s`` s."""
    from utm_auv_msgs.msg import MissionStatus
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    with Probe(domain, name='killer') as probe:
        probe.subscribe(MissionStatus, '/auv/mission/status', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        status = probe.received['/auv/mission/status']
        while not stop.is_set():
            probe.spin_for(0.1)
            if status and status[-1].state_name == 'running' \
                    and status[-1].mission_time >= after_s:
                for pid in pids_in_domain(script, domain):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(status[-1].mission_time)
                return


@pytest.mark.parametrize('mode', [['--free-run', '--factor', '2'], []],
                         ids=['free_run', 'lockstep'])
def test_dead_controller_graph_flies_on_and_exit_code_says_so(tmp_path, mode):
    domain = fresh_domain_id()
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=kill_when_running,
                              args=(domain, 'heading_controller.py', 10.0, stop, killed),
                              daemon=True)
    killer.start()
    proc = start_run(tmp_path, domain, *mode)
    try:
        out = finish(proc, 400)
    finally:
        stop.set()
        killer.join(10)
    assert killed, out
    assert proc.returncode == 4, out                   # completed, but a process died
    assert 'the heading controller died (exit code -9)' in out
    assert "plant's command watchdog" in out
    run = proc.summary()
    assert (run['result'], run['mission_message'], run['exit_code']) == \
        ('completed', 'all 1 legs completed', 4)
    assert [(d['process'], d['exit_code']) for d in run['deaths']] == [('heading', -9)]
    plant_log = (tmp_path / 'run' / 'logs' / 'plant.log').read_text()
    # The rudder went to its safe value for lack of commands (and in lockstep the
    # barrier went on without the dead channel).
    assert 'no rudder command for 2 s: rudder set to its safe value 0' in plant_log
    if not mode:
        assert 'lockstep: no rudder publisher any more' in plant_log


def test_killed_run_mission_leaves_no_orphans_and_a_readable_bag(tmp_path):
    from rosbags.highlevel import AnyReader
    domain = fresh_domain_id()
    proc = start_run(tmp_path, domain, '--free-run', '--factor', '2')
    bag = tmp_path / 'run' / 'bag'
    try:
        assert proc.wait_mission_time(5.0, 90), proc.output()
        children = [p for s in ('plant.py', 'heading_controller.py', 'mission.py',
                                'record_bag.py') for p in pids_in_domain(s, domain)]
        assert len(children) >= 4
        os.kill(proc.pid, signal.SIGKILL)               # no cleanup by run_mission itself
        proc.wait()
        gone = wait_for(lambda: not any(os.path.exists(f'/proc/{p}') and
                                        b'State:\tZ' not in open(f'/proc/{p}/status', 'rb').read()
                                        for p in children), 30)
        assert gone, [p for p in children if os.path.exists(f'/proc/{p}')]
    finally:
        for p in pids_in_domain('.py', domain):
            os.kill(p, signal.SIGKILL)
    # The recorder closed the bag on its SIGTERM: readable as it is.
    assert (bag / 'metadata.yaml').exists()
    with AnyReader([bag]) as reader:
        assert reader.message_count > 8 * 50     # 8 topics at 10 Hz for 5 s at least


def test_second_graph_on_the_domain_is_refused(tmp_path, procs):
    # An orphan plant of an earlier run on the domain.
    procs.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=sim')
    with Probe(procs.domain_id) as probe:
        assert probe.spin_for(30, until=lambda: '/auv/plant' in [
            f"{ns.rstrip('/')}/{n}" for n, ns in probe.node.get_node_names_and_namespaces()])
    started = time.monotonic()
    # Discovery of the orphan takes moments, longer on a loaded machine: give it 6 s.
    proc = start_run(tmp_path, procs.domain_id, '--discovery-wait', '6')
    out = finish(proc, 60)
    assert proc.returncode == 2, out
    assert 'another graph is on ROS_DOMAIN_ID' in out and '/auv/plant' in out
    assert time.monotonic() - started < 30
    assert not (tmp_path / 'run' / 'bag').exists()


def test_two_runs_on_one_domain_the_second_is_refused(tmp_path):
    domain = fresh_domain_id()
    first = start_run(tmp_path, domain, '--free-run', '--factor', '2', name='first')
    try:
        assert first.wait_state(lambda run: run['state'] == 'ready', 60), first.output()
        second = start_run(tmp_path, domain, '--discovery-wait', '6', name='second')
        out = finish(second, 60)
        assert second.returncode == 2, out
        # Refused, naming the first graph's nodes discovered so far (any of them).
        assert 'another graph is on ROS_DOMAIN_ID' in out and ': /auv/' in out
    finally:
        first.send_signal(signal.SIGINT)
        finish(first, 60)
    assert not (tmp_path / 'second' / 'bag').exists()


def test_sighup_stops_a_run_like_ctrl_c(tmp_path):
    """The terminal closed: run_mission.py stops its graph, closes the bag and says so."""
    from rosbags.highlevel import AnyReader
    domain = fresh_domain_id()
    proc = start_run(tmp_path, domain, '--free-run', '--factor', '2')
    assert proc.wait_mission_time(3.0, 90), proc.output()
    proc.send_signal(signal.SIGHUP)
    out = finish(proc, 60)
    assert proc.returncode == 1, out
    run = proc.summary()
    assert run['interrupted'] and (run['result'], run['exit_code']) == ('not finished', 1)
    assert wait_for(lambda: not pids_in_domain('.py', domain), 20)
    bag = tmp_path / 'run' / 'bag'
    with AnyReader([bag]) as reader:
        assert reader.message_count > 8 * 30


def test_lost_recorder_is_no_reason_to_stop_the_vehicle(tmp_path):
    """kill -9 of the recorder mid-run: the mission flies on to its end, the run says the
    recording is incomplete (exit 3) and repairs the bag, which then reads. A latched
    MissionStatus 'completed' of another run (an orphan's, say) on the domain all along
    does not end this run: its run id is not ours."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader
    from utm_auv_msgs.msg import MissionStatus
    domain = fresh_domain_id()
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=kill_when_running,
                              args=(domain, 'record_bag.py', 8.0, stop, killed), daemon=True)
    killer.start()
    with Probe(domain, name='impostor') as impostor:
        pub = impostor.publisher(MissionStatus, '/auv/mission/status', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub.publish(MissionStatus(state=2, state_name='completed', leg_count=2,
                                  message='all 2 legs completed', run_id='someone-else'))
        # The impostor is in the root namespace: no graph in /auv, so the run starts.
        # x1: this is about the recorder; at x2 a graph that other tests' graphs share
        # two cores with can fall behind its clock (commands late, watchdogs trip).
        proc = start_run(tmp_path, domain, '--free-run', '--factor', '1')
        try:
            impostor.spin_for(300, until=lambda: proc.poll() is not None)
            out = finish(proc, 60)
        finally:
            stop.set()
            killer.join(10)
    assert killed, out
    assert proc.returncode == 3, out
    assert 'the recorder exited with code -9' in out      # the warning the user sees
    run = proc.summary()
    assert run['mission_message'] == 'all 1 legs completed' and run['exit_code'] == 3
    assert [(e['event'], e['exit_code']) for e in run['events']] == [('recorder_exited', -9)]
    assert run['recorder']['exit_code'] == -9 and run['recorder']['repaired']
    assert not run['recorder']['bag_complete']
    bag = tmp_path / 'run' / 'bag'
    with AnyReader([bag]) as reader:
        status = [c for c in reader.connections if c.topic == '/auv/mission/status']
        times = [t for _, t, _ in reader.messages(connections=status)]
    # Everything up to about a second before the kill is in the repaired bag.
    assert times and max(times) * 1e-9 >= killed[0] - 1.5, (max(times) * 1e-9, killed)


def test_rogue_commands_cannot_satisfy_the_lockstep_barrier(tmp_path):
    """A rogue node publishing rudder commands stamped for the coming instants (the
    attack that once satisfied the barrier for 472 instants): ignored and named, no
    lockstep timeout, and the vehicle flies exactly as without it (the same ground truth,
    byte for byte)."""
    from utm_auv_common.qos import COMMAND_QOS
    from utm_auv_msgs.msg import FinCommand
    clean_domain, domain = fresh_domain_id(), fresh_domain_id()
    clean = start_run(tmp_path, clean_domain, name='clean')
    out = finish(clean, 300)
    assert clean.returncode == 0, out
    stop = threading.Event()

    def rogue():
        with Probe(domain, name='rogue') as probe:
            # With the controllers' QoS (transient local, as the lockstep plant reads).
            pub = probe.publisher(FinCommand, '/auv/cmd/rudder', COMMAND_QOS)
            k = 0
            while not stop.is_set():
                m = FinCommand(angle=0.35)
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 100_000_000,
                                                                    1_000_000_000)
                pub.publish(m)
                k = (k + 1) % 260            # every instant of the 25 s mission, again
                probe.spin_for(0.002)
    worker = threading.Thread(target=rogue, daemon=True)
    worker.start()
    try:
        attacked = start_run(tmp_path, domain, name='attacked')
        out = finish(attacked, 300)
    finally:
        stop.set()
        worker.join(10)
    # The mission completes; the rogue's messages are in the bag, and those stamped for
    # instants already written make it non-canonical: said, with exit code 3.
    assert attacked.returncode == 3, out
    run = attacked.summary()
    assert run['mission_message'] == 'all 1 legs completed'
    assert run['lockstep_timeout_reports'] == 0
    incomplete = run['recorder']['report']['incomplete_topics']
    assert list(incomplete) == ['/auv/cmd/rudder'] and incomplete['/auv/cmd/rudder']['late'], \
        run['recorder']
    plant_log = (tmp_path / 'attacked' / 'logs' / 'plant.log').read_text()
    assert 'cmd/rudder: messages from /rogue ignored: not a trusted source' in plant_log
    assert run['plant']['lockstep_timeouts'] == {'propeller': 0, 'rudder': 0, 'stern_plane': 0}
    from test_lockstep_determinism import messages
    truth = [messages(tmp_path / run / 'bag')['/auv/ground_truth/odometry']
             for run in ('clean', 'attacked')]
    assert len(truth[0]) == 251 and truth[0] == truth[1]
