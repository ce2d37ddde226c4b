"""Lockstep: the paper mission gives complete, byte-identical bag files run after run --
also with a controller process repeatedly frozen (SIGSTOP/SIGCONT) and both cores busy
with other work -- and a missing controller makes the plant report timeouts instead of
advancing silently."""
import hashlib
import json
import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path

import yaml
from rosbags.highlevel import AnyReader

import mission_report
from ros_helpers import MissionRun, ProcessGroup, Probe, fresh_domain_id


def fly(out: Path, mission: Path | None = None, disturb=None) -> str:
    """One lockstep run of run_mission.py (the paper mission by default); its output."""
    domain = fresh_domain_id()
    proc = MissionRun(out, domain, *(['--mission', str(mission)] if mission else []),
                      '--no-figures', '--progress-every', '100')
    stop = threading.Event()
    worker = None
    if disturb is not None:
        worker = threading.Thread(target=disturb, args=(domain, stop), daemon=True)
        worker.start()
    try:
        stdout = proc.finish(600)
    finally:
        stop.set()
        if worker is not None:
            worker.join(5)
    assert proc.returncode == 0, stdout
    return stdout


def messages(bag: Path) -> dict:
    """topic -> list of (log time, serialized message), in recorded order."""
    out = {}
    with AnyReader([bag], default_typestore=mission_report.typestore()) as reader:
        for conn, t, data in reader.messages():
            out.setdefault(conn.topic, []).append((t, bytes(data)))
    return out


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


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
    os.nice(19)
    while time.monotonic() < stop_at:
        pass


class BusyCores:
    """Two processes spinning at the lowest priority (nice 19), so that neither core is
    ever idle: a graph process that yields its core finds it taken, and gets it back
    only when the scheduler preempts the spinner. At nice 0 they took 2/9 of the
    machine from the flight and from the tests on the other pytest worker for the
    whole flight, for a disturbance the frozen heading controller and that worker
    already make."""

    def __enter__(self):
        self.procs = [multiprocessing.Process(target=_spin, args=(time.monotonic() + 600,),
                                              daemon=True) for _ in range(2)]
        for p in self.procs:
            p.start()
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.terminate()
            p.join()


# Periodic topics and their periods: a message at every instant of the mission, t = 0
# included. (control/speed/state is not periodic: the speed loop skips its 5 Hz
# update when the DVL sample is a dropout, which the default sensor errors include.)
PERIODIC = {t: 100_000_000 for t in (
    'sensors/compass', 'sensors/gyro', 'sensors/inclinometer', 'sensors/pressure',
    'sensors/dvl', 'sensors/propeller', 'ground_truth/odometry', 'ground_truth/fins',
    'cmd/propeller', 'cmd/rudder', 'cmd/stern_plane', 'setpoint/speed', 'setpoint/heading',
    'setpoint/depth', 'control/heading/state', 'control/depth/state', 'mission/status')}


def assert_complete(bag: Path, end_s: int):
    """A message at every sample instant from 0 to ``end_s`` on every periodic topic,
    nothing lost or late by the recorder's own account."""
    msgs = messages(bag)
    for topic, period in PERIODIC.items():
        stamps = sorted({t for t, _ in msgs[f'/auv/{topic}']})
        assert stamps == list(range(0, end_s * 1_000_000_000 + 1, period)), topic
    # No instant flown without its commands (a lockstep timeout: the plant went on with
    # the last command, so the run is no longer the deterministic one).
    store = mission_report.typestore()
    lockstep_errors = [st.message for _, raw in msgs['/diagnostics']
                       for st in store.deserialize_cdr(
                           raw, 'diagnostic_msgs/msg/DiagnosticArray').status
                       if st.name == 'plant: lockstep' and st.level == 2]
    assert lockstep_errors == [], lockstep_errors[:3]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    report = json.loads(meta['custom_data']['utm_auv.recording'])
    assert report['complete'] and report['canonical'], report


def test_paper_runs_are_complete_and_byte_identical_with_both_cores_busy(paper_flight,
                                                                        tmp_path):
    """Two lockstep runs of the paper mission (the session's ./auv run, then one while
    two other processes keep both cores busy (BusyCores) and the heading controller is
    frozen for 0.3 s every 0.7 s) give the same bag file, byte for byte, each with a
    message at every instant of its 350 s on every periodic topic. (It used to fly a
    third run at the same time: twice the cost, 367 s of a loaded suite, for a load the
    busy cores and the pytest worker beside it already make.)"""
    first = paper_flight[0] / 'bag'
    assert_complete(first, 350)
    with BusyCores():
        fly(tmp_path / 'run2', disturb=freeze_heading_controller)
    bag = tmp_path / 'run2' / 'bag'
    assert_complete(bag, 350)
    for name in ('bag.mcap', 'metadata.yaml'):
        if sha256(bag / name) != sha256(first / name):
            ours, theirs = messages(bag), messages(first)
            differ = sorted(t for t in set(ours) | set(theirs) if ours.get(t) != theirs.get(t))
            raise AssertionError(f'run2/{name} differs from the first run; topics that '
                                 f'differ: {differ}')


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
                    '-p', 'duration_s:=1.0', '-p', 'lockstep_timeout_s:=1.0',
                    '-p', 'wait_for_subscribers.sensors.compass:=2',
                    '-p', 'wait_for_subscribers.sensors.pressure:=3',
                    '-p', 'wait_for_subscribers.sensors.gyro:=2',
                    '-p', f'summary_file:={tmp_path / "plant_summary.json"}')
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
    assert 'lockstep: no propeller command stamped 0.000 s within 1 s' in log
    assert 'lockstep: no trusted publisher of [\'propeller\'] commands after 1 s' in log
    # One timeout per 0.1 s instant from 0 to 1.0 s inclusive (the plant waits for the
    # commands of the last instant too), and the summary counts them; the two running
    # controllers answered every instant within the 1 s lockstep_timeout.
    run = json.loads((tmp_path / 'plant_summary.json').read_text())['run']
    assert run['lockstep_timeouts'] == {'propeller': 11, 'rudder': 0, 'stern_plane': 0}
