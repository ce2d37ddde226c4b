"""The guidance node in the node graph: a small survey written by scripts/survey.py
(two 80 m lines 20 m apart) flown end to end by run_mission.py in lockstep (plant,
loops, mission node and guidance node as processes, bag recorded); the bag's
guidance/state carries the errors and scripts/guidance_report.py reports every line.
The node's parameters go by their ROS names (the unit at the end)."""
import subprocess
import sys

import guidance_report
import yaml
from ros_helpers import ROOT, MissionRun, Probe, fresh_domain_id, get_parameters


def write_survey(tmp_path):
    """The two-line survey (80 m lines 20 m apart, 5 m deep, 1.5 m/s) as survey.yaml."""
    mission = tmp_path / 'survey.yaml'
    r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'survey.py'),
                        '--corner', '0', '0', '--corner', '80', '0', '--corner', '80', '40',
                        '--corner', '0', '40', '--spacing', '20', '--depth', '5',
                        '--speed', '1.5', '-o', str(mission)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return mission


def test_a_survey_is_flown_by_the_node_graph_and_its_bag_reports_every_line(tmp_path):
    mission = write_survey(tmp_path)
    run = MissionRun(tmp_path / 'run', fresh_domain_id(), '--mission', str(mission),
                     '--no-figures', '--progress-every', '1000')
    printed = run.finish(900)
    assert run.returncode == 0, printed
    data = guidance_report.read(tmp_path / 'run' / 'bag')
    states = [s for s in data['states'] if s.active]
    assert {s.leg_index for s in states} == {0, 1}
    # The mission node ends a waypoint leg on the first state that reports its route
    # complete: the last state of each leg, on its last segment, and only that one.
    ends = [i for i, s in enumerate(states)
            if i == len(states) - 1 or states[i + 1].leg_index != s.leg_index]
    assert [states[i].leg_index for i in ends] == [0, 1]
    assert [i for i, s in enumerate(states) if s.route_complete] == ends
    assert all(states[i].segment_index == states[i].segment_count - 1 for i in ends)
    rows = guidance_report.line_rows(data)
    lines = {(leg, m.segment): m for leg, name, m, _ in rows}
    assert (0, 1) in lines and (1, 1) in lines                  # line_1 and line_2
    # The nodes fly what the offline graph (the same runtimes in one process) flies: the
    # lines' true cross-track figures agree within what a 0.1 s sample at 1.5 m/s moves
    # (0.15 m), with margin. (80 m lines are too short for the 1 m criterion: line 1
    # starts 10 m off it and line 2 after a turn wider than the 20 m spacing; the square
    # of four 200 m legs in test_guidance_square holds that one.)
    offline = offline_lines(mission)
    for leg in (0, 1):
        line, ref = lines[(leg, 1)], offline[(leg, 1)]
        assert line.samples > 300                               # > 30 s along the 80 m line
        assert abs(line.rms_m - ref.rms_m) < 0.3, (line, ref)
        assert abs(line.steady_m - ref.steady_m) < 0.3, (line, ref)
        assert abs(line.max_m - ref.max_m) < 0.5, (line, ref)
    assert lines[(0, 1)].max_m < 10.2                # never further off than its start
    # The messages carry the errors: the dead-reckoned cross-track error of the state
    # matches the one recomputed from its own position and waypoints.
    s = states[len(states) // 2]
    from utm_auv_guidance.los_guidance import segment_errors
    _, e, _, _ = segment_errors((s.previous_waypoint_north, s.previous_waypoint_east),
                                (s.waypoint_north, s.waypoint_east),
                                s.position_north, s.position_east)
    assert abs(e - s.cross_track_error) < 1e-9
    assert all(drift < 2.0 for _, _, _, drift in rows)


def offline_lines(mission) -> dict:
    """(leg, segment) -> SegmentMetrics of the true track of the mission flown in the
    offline graph (default sensor errors, seed 0, the guidance node's defaults), built
    as guidance_report builds them from a bag."""
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import parse_mission_text
    from utm_auv_guidance.guidance_runtime import GuidanceConfig
    from utm_auv_guidance.track_metrics import segment_metrics
    tr = OfflineGraph(parse_mission_text(mission.read_text(), mission.name),
                      guidance=GuidanceConfig()).run()
    out = {}
    for leg in sorted({g.leg_index for g in tr.guidance if g is not None and g.active}):
        rows = [i for i, g in enumerate(tr.guidance)
                if g is not None and g.active and g.leg_index == leg]
        route = guidance_report.route_of((tr.guidance[i].segment, tr.guidance[i].previous,
                                          tr.guidance[i].target) for i in rows)
        for m in segment_metrics(tr.t[rows], route, [tr.guidance[i].segment for i in rows],
                                 tr.north[rows], tr.east[rows]):
            out[(leg, m.segment)] = m
    return out


GUIDANCE_CONFIG = (ROOT / 'ros2_ws/src/utm_auv_guidance/utm_auv_guidance/config'
                   / 'guidance.yaml')
SQUARE = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions/square.yaml'


def test_the_guidance_node_takes_its_parameters_under_the_names_with_their_units(procs):
    """The shipped parameters file and ROS names with their units are taken: the running
    node's parameters (asked through its get_parameters service) are the file's, with the
    three given on the command line; the gain under its name without the unit stops the
    node, naming the right one."""
    from utm_auv_common.parameters import flatten
    shipped = flatten(yaml.safe_load(GUIDANCE_CONFIG.read_text())['/**/guidance']
                      ['ros__parameters'])
    given = {'law': 'ilos', 'ilos_gain_m_s': 0.8, 'alos_gain_rad_per_m_per_s': 0.002}
    assert set(given) <= set(shipped) and all(shipped[k] != v for k, v in given.items())
    procs.start('guidance', 'guidance.py', '--ros-args', '--params-file',
                str(GUIDANCE_CONFIG), '-p', f'mission_file:={SQUARE}',
                *(a for k, v in given.items() for a in ('-p', f'{k}:={v}')))
    with Probe(procs.domain_id) as probe:
        got = get_parameters(probe, '/auv/guidance', [*shipped, 'mission_file'])
    assert procs.running('guidance'), procs.log('guidance')
    assert got == {**shipped, **given, 'mission_file': str(SQUARE)}
    procs.stop()
    procs.start('stale', 'guidance.py', '--ros-args', '-p', f'mission_file:={SQUARE}',
                '-p', 'ilos_gain:=0.8')
    assert procs.wait('stale', timeout=60) == 2, procs.log('stale')
    assert 'parameter ilos_gain: needs its unit in the name: ilos_gain_m_s' in \
        procs.log('stale')


def test_run_mission_refuses_a_guidance_parameter_it_would_not_pass_on(tmp_path, capsys):
    """--controller-arg for a node run_mission does not start (the guidance node without
    waypoint legs, a misspelt node) or without NAME:=VALUE: exit 2 before anything runs,
    saying which nodes take one."""
    import run_mission
    mission = write_survey(tmp_path)
    cases = ((SQUARE, 'guidance:law:=ilos',
              'NODE one of speed, heading, depth (the guidance node runs only for a mission '
              'with waypoint legs)'),
             (mission, 'guidanse:law:=ilos', 'NODE one of speed, heading, depth, guidance'),
             (mission, 'guidance:ilos_gain_m_s=0.8', 'give NODE:NAME:=VALUE'),
             (mission, 'guidance::=0.8', 'give NODE:NAME:=VALUE'))
    for path, arg, said in cases:
        assert run_mission.main(['--mission', str(path), '--output', str(tmp_path / 'out'),
                                 '--controller-arg', arg]) == 2, arg
        err = capsys.readouterr().err
        assert f"--controller-arg {arg!r}" in err and said in err, err
    assert not (tmp_path / 'out').exists()
