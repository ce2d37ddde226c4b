"""Operator control through the node graph, with the README's two `ros2 topic pub`
commands as written (run by tests/ros2_topic_pub.py, which does what the CLI does with
those options): the heading is the operator's while the leg waits, the vehicle turns to
it, the mission goes on once it is handed back, and the report marks the operator's
step; the same command from a node that is not an operator source changes nothing and
is reported."""
from __future__ import annotations

import math
import re
import shlex
import subprocess
import sys

import mission_report
import pytest
from ros_helpers import ROOT, MissionRun, Probe, fresh_domain_id, ros_env

MISSION = """\
name: operator
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 90}}
"""


def readme_commands() -> list:
    """The `ros2 topic pub` lines of the README's "Operator control" block, as argv."""
    text = (ROOT / 'README.md').read_text()
    section = text.split('### Operator control', 1)[1]
    block = re.search(r'```bash\n(.*?)```', section, re.S).group(1)
    return [shlex.split(line) for line in block.splitlines() if line.startswith('ros2 ')]


def ros2_topic_pub(argv: list, domain: int) -> subprocess.CompletedProcess:
    assert argv[:3] == ['ros2', 'topic', 'pub'], argv
    return subprocess.run([sys.executable, str(ROOT / 'tests' / 'ros2_topic_pub.py'),
                           *argv[3:]], env=ros_env(domain), capture_output=True, text=True,
                          timeout=60)


def test_readme_commands_are_two_with_the_documented_flags():
    take, back = readme_commands()
    for argv in (take, back):
        assert argv[argv.index('-n') + 1] == 'operator'
        assert argv[argv.index('--qos-reliability') + 1] == 'reliable'
        assert '--once' in argv and argv[-3] == '/auv/operator/heading'
    assert take[-1] == '{value: 1.5708, enabled: true}' and back[-1] == '{enabled: false}'


def _wait(probe, until, seconds, what, proc):
    # Deadlines, not delays: with both cores busy this process's probe can lag the graph
    # by tens of seconds of wall time (it takes every status, compass sample and
    # diagnostic of a lockstep run flying several times faster than real time).
    assert probe.spin_for(seconds, until), f'{what} not within {seconds} s\n' + \
        proc.output()[-3000:]


def test_the_readme_commands_take_the_heading_and_hand_it_back(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from utm_auv_msgs.msg import CompassHeading, MissionStatus, Setpoint
    take, back = readme_commands()
    intruder = [a for i, a in enumerate(back) if a != '-n' and back[i - 1] != '-n']
    mission = tmp_path / 'operator.yaml'
    mission.write_text(MISSION)
    domain = fresh_domain_id()
    # Lockstep: the sensor ages are judged on sim time, which waits for a loaded machine.
    proc = MissionRun(tmp_path / 'out', domain, '--mission', str(mission), '--no-figures',
                      '--operator-time', '300')
    with Probe(domain) as probe:
        for t, topic in ((MissionStatus, '/auv/mission/status'),
                         (CompassHeading, '/auv/sensors/compass'),
                         (Setpoint, '/auv/setpoint/heading'),
                         (DiagnosticArray, '/diagnostics')):
            probe.subscribe(t, topic)
        got = probe.received
        status = got['/auv/mission/status']
        _wait(probe, lambda: any(s.state_name == 'running' for s in status), 120,
              'the mission running', proc)

        # The README's first command: the heading is the operator's, the leg waits.
        r = ros2_topic_pub(take, domain)
        assert r.returncode == 0, r.stderr
        _wait(probe, lambda: any(list(s.operator_loops) == ['heading'] for s in status), 90,
              'operator control', proc)
        first = next(i for i, s in enumerate(status) if list(s.operator_loops) == ['heading'])
        assert 'operator: heading 90 deg' in status[first].message

        def turned():
            c = got['/auv/sensors/compass']
            return c and abs(math.degrees(c[-1].heading) - 90.0) < 3.0
        _wait(probe, turned, 90, 'the vehicle at 90 deg', proc)
        assert any(sp.value == 1.5708 and sp.enabled for sp in got['/auv/setpoint/heading'])

        # The hand-back from a node that is no operator source: ignored, and named.
        r = ros2_topic_pub(intruder, domain)
        assert r.returncode == 0, r.stderr
        pid_node = re.compile(r'operator/heading: messages from /_ros2cli_\d+ ignored: not a '
                              r'trusted source \(trusted: /operator\)')
        _wait(probe, lambda: any(pid_node.search(s.message) for a in got['/diagnostics']
                                 for s in a.status), 90, 'the intruder reported', proc)
        held = status[first:]
        assert all(list(s.operator_loops) == ['heading'] for s in held)   # intruder: nothing
        assert len(held) > 50                                  # > 5 s of sim time
        assert len({round(s.time_in_leg, 9) for s in held}) == 1   # the leg waits
        assert all(s.state_name == 'running' for s in held)

        # The second command: back to the mission, which then completes (perhaps before
        # ros2_topic_pub returns, on a loaded machine: look from before it ran).
        n = len(status)
        r = ros2_topic_pub(back, domain)
        assert r.returncode == 0, r.stderr
        _wait(probe, lambda: any(list(s.operator_loops) == [] for s in status[n:]), 90,
              'the heading handed back', proc)
        out = proc.finish(240)
    assert proc.returncode == 0, out[-3000:]
    summary = proc.summary()
    assert summary['result'] == 'completed', summary
    # The operator's messages (stamped 0) are logged at the /clock of their arrival: the
    # canonical bag has none late, nothing lost.
    recorder = summary['recorder']
    assert recorder['bag_complete'] is True, recorder
    assert recorder['report']['complete'] is True and recorder['report']['totals']['late'] == 0
    data = mission_report.read_bag(tmp_path / 'out' / 'bag')
    bag_status = data['mission_status']
    completed = [x for x in bag_status if x.state == 'completed']
    paused = [x for x in bag_status if x.operator_loops == ('heading',)]
    assert completed and paused
    # The leg ran its 90 s of leg time plus the pause.
    pause = paused[-1].mission_time - paused[0].mission_time
    assert completed[0].mission_time == pytest.approx(90.0 + pause, abs=0.25)
    assert pause > 5.0
    steps = [m for m, _ in mission_report.manoeuvre_metrics(data).values()
             if m.loop == 'heading']
    assert [(m.source, round(m.setpoint)) for m in steps] == [('operator', 90), ('mission', 0)] \
        or [(m.source, round(m.setpoint)) for m in steps] == [('operator', 90), ('mission', 360)]
    table = mission_report.metrics_table(mission_report.manoeuvre_metrics(data))
    assert re.search(r'heading 0 → 90° at t = [\d.]+ s \(operator\)', table), table
    assert re.search(r'\| heading 90 → 0° at t = [\d.]+ s \|', table), table
