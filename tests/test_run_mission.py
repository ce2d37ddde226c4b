"""run_mission.py as a user runs it: Ctrl-C stops every process and leaves a valid bag;
--real-time flies on the wall clock."""
import os
import signal
import time

import pytest
import yaml

import mission_report
from ros_helpers import MissionRun, fresh_domain_id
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


def start(out, domain, *args) -> MissionRun:
    return MissionRun(out, domain, *args)


def finish(proc: MissionRun, timeout):
    return proc.finish(timeout)


def test_ctrl_c_stops_everything_and_closes_the_bag(tmp_path):
    domain = fresh_domain_id()
    proc = start(tmp_path, domain, '--free-run', '--factor', '2', '--no-figures')
    assert proc.wait_state(lambda run: run['mission_state'] == 'running', 60), proc.output()
    time.sleep(3.0)
    children = [p for s in ('plant.py', 'speed_controller.py', 'heading_controller.py',
                            'depth_controller.py', 'scripts/mission.py', 'record_bag.py')
                for p in pids_in_domain(s, domain)]
    assert len(children) == 6
    os.killpg(proc.pid, signal.SIGINT)           # what Ctrl-C in the terminal sends
    out = finish(proc, 60)
    assert 'interrupted; all processes stopped' in out, out
    assert proc.returncode == 1                  # the mission did not complete
    run = proc.summary()
    assert (run['result'], run['interrupted']) == ('not finished', True)
    # Every process ended by itself on its SIGINT, with exit code 0, before the stop's
    # SIGKILL deadline (stop_timeout, 10 s): no one was killed, so the wall time of the
    # stop is the processes' own (not timed here: a loaded VM stretches it).
    stopped = run['stopped']
    assert sorted(stopped) == ['depth', 'heading', 'mission', 'plant', 'recorder', 'speed']
    assert {n: (e['exit_code'], e['sigkilled']) for n, e in stopped.items()} == {
        n: (0, False) for n in stopped}
    assert all(e['after_s'] < 10.0 for e in stopped.values())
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
    proc = start(tmp_path / 'out', domain, '--mission', str(mission), '--real-time',
                 '--no-figures')
    out = finish(proc, 90)
    assert proc.returncode == 0, out
    run = proc.summary()
    assert (run['time_mode'], run['result'], run['exit_code']) == ('realtime', 'completed', 0)
    data = mission_report.read_bag(tmp_path / 'out' / 'bag')
    t = data['heading'].t
    # Wall-clock stamps (not sim time from 0), spanning the 6 s mission at 10 Hz.
    assert t[0] > t0 - 5 and t[-1] < time.time()
    assert t[-1] - t[0] == pytest.approx(6.0, abs=1.5)
    sp = data['heading_setpoint']
    assert sp.y[-1] == pytest.approx(5 * 3.141592653589793 / 180)


def test_run_json_of_a_short_lockstep_run(tmp_path):
    """<output>/run.json: the run's state while it flies and its summary at the end."""
    import hashlib
    mission = tmp_path / 'short.yaml'
    mission.write_text(SHORT)
    out = tmp_path / 'out'
    t0 = time.monotonic()
    proc = start(out, fresh_domain_id(), '--mission', str(mission), '--no-figures')
    seen = proc.wait_state(lambda run: run['state'] in ('ready', 'stopping', 'finished'), 120)
    text = finish(proc, 120)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0, text
    assert seen is not None and seen['mission_state'] in ('waiting', 'running', 'completed')
    run = proc.summary()
    run_id = 'ls-' + hashlib.sha256(repr((SHORT.encode(), [], [])).encode()).hexdigest()[:12]
    assert {k: run[k] for k in (
        'schema', 'schema_version', 'state', 'pid', 'run_id', 'mission', 'mission_file',
        'legs', 'max_duration_s', 'time_mode', 'real_time_factor', 'mission_state',
        'mission_message', 'mission_time_s', 'result', 'interrupted', 'exit_code', 'events',
        'deaths', 'lockstep_timeout_reports', 'last_lockstep_timeout')} == {
        'schema': 'utm_auv.run', 'schema_version': 1, 'state': 'finished', 'pid': proc.pid,
        'run_id': run_id, 'mission': 'short', 'mission_file': str(mission.resolve()),
        'legs': 1, 'max_duration_s': 6.0, 'time_mode': 'lockstep', 'real_time_factor': None,
        'mission_state': 'completed', 'mission_message': 'all 1 legs completed',
        'mission_time_s': 6.0, 'result': 'completed', 'interrupted': False, 'exit_code': 0,
        'events': [], 'deaths': [], 'lockstep_timeout_reports': 0,
        'last_lockstep_timeout': None}
    assert 0 < run['ready_after_s'] < run['wall_time_s'] < elapsed
    assert run['recorder'] == {
        'exit_code': 0, 'bag_complete': True, 'repaired': False,
        'report': {'complete': True, 'canonical': True, 'incomplete_topics': {},
                   'totals': run['recorder']['report']['totals']}}
    assert run['recorder']['report']['totals']['lost'] == 0
    assert run['paths'] == {'output': str(out), 'logs': str(out / 'logs'),
                            'run_json': str(out / 'run.json'), 'bag': str(out / 'bag'),
                            'figures': []}
    assert (out / 'bag' / 'metadata.yaml').exists() and (out / 'logs' / 'plant.log').exists()
    assert not list(out.glob('.run.json.*'))          # replaced atomically, nothing left
