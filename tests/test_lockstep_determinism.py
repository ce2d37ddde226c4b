"""Lockstep: the same mission gives bit-identical bags run after run -- also with a
controller process repeatedly frozen (SIGSTOP/SIGCONT) and with the second core busy --
and a missing controller makes the plant report timeouts instead of advancing silently."""
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

import mission_report
from ros_helpers import ProcessGroup, Probe, SCRIPTS, fresh_domain_id, ros_env

MISSION = """\
name: short
legs:
  - name: turn_and_dive
    speed: {m_s: 1.3}
    heading: {deg: 20}
    depth: {m: 14}
    end: {duration_s: 40}
"""


def fly(out: Path, mission: Path, disturb=None) -> dict:
    domain = fresh_domain_id()
    proc = subprocess.Popen([sys.executable, str(SCRIPTS / 'run_mission.py'), '--mission',
                             str(mission), '--output', str(out), '--no-figures',
                             '--domain-id', str(domain), '--progress-every', '100'],
                            env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    stop = threading.Event()
    worker = None
    if disturb is not None:
        worker = threading.Thread(target=disturb, args=(domain, stop), daemon=True)
        worker.start()
    try:
        stdout, _ = proc.communicate(timeout=300)
    finally:
        stop.set()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if worker is not None:
            worker.join(5)
    assert proc.returncode == 0, stdout
    return messages(out / 'bag')


def messages(bag: Path) -> dict:
    """topic -> list of serialized messages (CDR bytes), in recorded order."""
    out = {}
    with AnyReader([bag], default_typestore=mission_report.typestore()) as reader:
        for conn, _, data in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(data))
    return out


def pids_in_domain(script: str, domain: int) -> list:
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / 'cmdline').read_bytes()
            env = (entry / 'environ').read_bytes()
        except OSError:
            continue
        if script.encode() in cmd and f'ROS_DOMAIN_ID={domain}\0'.encode() in env:
            pids.append(int(entry.name))
    return pids


def freeze_heading_controller(domain: int, stop: threading.Event):
    """Stop the heading controller for 0.3 s every 0.7 s while the mission runs."""
    while not stop.is_set():
        for pid in pids_in_domain('heading_controller.py', domain):
            try:
                os.kill(pid, signal.SIGSTOP)
                time.sleep(0.3)
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        stop.wait(0.4)


def _spin(stop_at):
    while time.monotonic() < stop_at:
        pass


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp('lockstep')
    mission = d / 'short.yaml'
    mission.write_text(MISSION)
    return d, mission, fly(d / 'run1', mission)


# /diagnostics is the one topic left out: its reports carry wall-clock measurements
# (update times, loop overruns) and are sent on the node clock between instants, by
# design not reproducible. Every topic of the vehicle's data is compared.
NOT_COMPARED = ('/diagnostics',)


def assert_identical(a: dict, b: dict):
    a = {k: v for k, v in a.items() if k not in NOT_COMPARED}
    b = {k: v for k, v in b.items() if k not in NOT_COMPARED}
    assert sorted(a) == sorted(b)
    assert len(a) >= 14, sorted(a)
    for topic in a:
        assert len(a[topic]) == len(b[topic]), topic
        assert a[topic] == b[topic], topic


def test_two_runs_give_identical_bags(reference):
    d, mission, first = reference
    assert len(first['/auv/sensors/compass']) == 401          # 40 s at 10 Hz
    assert len(first['/auv/cmd/rudder']) == 401
    assert_identical(first, fly(d / 'run2', mission))


def test_frozen_controller_and_busy_core_change_nothing(reference):
    d, mission, first = reference
    busy = multiprocessing.Process(target=_spin, args=(time.monotonic() + 120,), daemon=True)
    busy.start()
    try:
        assert_identical(first, fly(d / 'run3', mission, disturb=freeze_heading_controller))
    finally:
        busy.terminate()
        busy.join()


def test_missing_controller_is_reported_not_skipped(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    group = ProcessGroup(fresh_domain_id(), tmp_path / 'logs')
    probe = Probe(group.domain_id)
    from sensor_msgs.msg import FluidPressure
    probe.subscribe(DiagnosticArray, '/diagnostics')
    # The plant holds its clock until this probe is matched too (pressure=3 below), so
    # the probe's /diagnostics subscription, discovered with it, does not miss the run.
    probe.subscribe(FluidPressure, '/auv/sensors/pressure')
    try:
        ros = ['--ros-args', '-p', 'use_sim_time:=true', '-p', 'lockstep:=true']
        group.start('heading', 'heading_controller.py', *ros)
        group.start('depth', 'depth_controller.py', *ros)
        group.start('mission', 'mission.py', '--ros-args', '-p', 'use_sim_time:=true')
        # No speed controller: every propeller command is missing.
        group.start('plant', 'plant.py', '--ros-args', '-p', 'time_mode:=lockstep',
                    '-p', 'duration:=1.0', '-p', 'lockstep_timeout:=0.2',
                    '-p', 'wait_for_subscribers:=[sensors/compass=2,sensors/pressure=3,'
                          'sensors/gyro=2]')
        assert probe.spin_for(60.0, until=lambda: group.procs['plant'].poll() is not None)
        assert group.wait('plant', 10) == 0
        probe.spin_for(0.5)
    finally:
        group.stop()
        probe.close()
    diags = [s for a in probe.received['/diagnostics'] for s in a.status]
    errors = [s for s in diags if s.level == DiagnosticStatus.ERROR and s.name == 'plant: lockstep']
    # The probe may miss the first ones while its subscription is being matched.
    assert errors and 'no propeller command stamped 1.000 s' in errors[-1].message
    assert {kv.key: kv.value for kv in errors[-1].values}['timeouts_propeller'] == '11'
    log = group.log('plant')
    assert 'lockstep: no propeller command stamped 0.000 s within 0.2 s' in log
    # One timeout per 0.1 s instant from 0 to 1.0 s inclusive (the plant waits for the
    # commands of the last instant too), and the summary counts them.
    assert 'lockstep: no publisher of [\'propeller\'] commands after 0.2 s' in log
    assert log.count('lockstep: no propeller command') == 11
    assert "lockstep timeouts {'propeller': 11, 'rudder': 0, 'stern_plane': 0}" in log
