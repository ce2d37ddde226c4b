"""run_mission.py as a user runs it: Ctrl-C stops every process and leaves a valid bag;
--real-time flies on the wall clock."""
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

import mission_report
from ros_helpers import SCRIPTS, fresh_domain_id, ros_env
from test_lockstep_determinism import pids_in_domain

SHORT = """\
name: short
legs:
  - name: hold
    speed: {m_s: 1.2}
    heading: {deg: 5}
    depth: {m: 10}
    end: {duration_s: 6}
"""


def start(args, domain):
    return subprocess.Popen([sys.executable, str(SCRIPTS / 'run_mission.py'), *args,
                             '--domain-id', str(domain)], env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def finish(proc, timeout):
    try:
        return proc.communicate(timeout=timeout)[0]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_ctrl_c_stops_everything_and_closes_the_bag(tmp_path):
    domain = fresh_domain_id()
    proc = start(['--output', str(tmp_path), '--free-run', '--factor', '2', '--no-figures'],
                 domain)
    status = tmp_path / 'logs' / 'plant.log'
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and 'clock started' not in (
            status.read_text() if status.exists() else ''):
        time.sleep(0.2)
    time.sleep(3.0)
    children = [p for s in ('plant.py', 'speed_controller.py', 'heading_controller.py',
                            'depth_controller.py', 'scripts/mission.py', 'record_bag.py')
                for p in pids_in_domain(s, domain)]
    assert len(children) == 6
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)           # what Ctrl-C in the terminal sends
    out = finish(proc, 30)
    assert time.monotonic() - t0 < 15.0
    assert 'interrupted; all processes stopped' in out, out
    assert proc.returncode == 1                  # the mission did not complete
    time.sleep(0.5)
    for s in ('plant.py', 'controller.py', 'scripts/mission.py', 'record_bag.py'):
        assert pids_in_domain(s, domain) == [], s
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] > 100


def test_real_time_mission_runs_on_the_wall_clock(tmp_path):
    mission = tmp_path / 'short.yaml'
    mission.write_text(SHORT)
    domain = fresh_domain_id()
    t0 = time.time()
    proc = start(['--mission', str(mission), '--output', str(tmp_path / 'out'), '--real-time',
                  '--no-figures'], domain)
    out = finish(proc, 90)
    assert proc.returncode == 0, out
    assert 'in real time' in out and 'mission completed' in out
    data = mission_report.read_bag(tmp_path / 'out' / 'bag')
    t = data['heading'].t
    # Wall-clock stamps (not sim time from 0), spanning the 6 s mission at 10 Hz.
    assert t[0] > t0 - 5 and t[-1] < time.time()
    assert t[-1] - t[0] == pytest.approx(6.0, abs=1.5)
    sp = data['heading_setpoint']
    assert sp.y[-1] == pytest.approx(5 * 3.141592653589793 / 180)
