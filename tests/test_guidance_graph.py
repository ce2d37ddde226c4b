"""The guidance node in the node graph: a small survey written by scripts/survey.py
(two 80 m lines 20 m apart) flown end to end by run_mission.py in lockstep (plant,
loops, mission node and guidance node as processes, bag recorded); the bag's
guidance/state carries the errors and scripts/guidance_report.py reports every line."""
import subprocess
import sys

import guidance_report
from ros_helpers import ROOT, MissionRun, fresh_domain_id


def test_a_survey_is_flown_by_the_node_graph_and_its_bag_reports_every_line(tmp_path):
    mission = tmp_path / 'survey.yaml'
    r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'survey.py'),
                        '--corner', '0', '0', '--corner', '80', '0', '--corner', '80', '40',
                        '--corner', '0', '40', '--spacing', '20', '--depth', '5',
                        '--speed', '1.5', '-o', str(mission)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    run = MissionRun(tmp_path / 'run', fresh_domain_id(), '--mission', str(mission),
                     '--no-figures', '--progress-every', '1000')
    printed = run.finish(900)
    assert run.returncode == 0, printed
    data = guidance_report.read(tmp_path / 'run' / 'bag')
    states = [s for s in data['states'] if s.active]
    assert {s.leg_index for s in states} == {0, 1}
    assert all(s.route_complete for s in states[-3:])           # the last line completed
    rows = guidance_report.line_rows(data)
    lines = {(leg, m.segment): m for leg, name, m, _ in rows}
    assert (0, 1) in lines and (1, 1) in lines                  # line_1 and line_2
    for leg in (0, 1):
        line = lines[(leg, 1)]
        assert line.samples > 300                               # > 30 s along the 80 m line
        assert abs(line.steady_m) < 1.0 and line.max_m < 12.0, line
    # The messages carry the errors: the dead-reckoned cross-track error of the state
    # matches the one recomputed from its own position and waypoints.
    s = states[len(states) // 2]
    from utm_auv_guidance.los_guidance import segment_errors
    _, e, _, _ = segment_errors((s.previous_waypoint_north, s.previous_waypoint_east),
                                (s.waypoint_north, s.waypoint_east),
                                s.position_north, s.position_east)
    assert abs(e - s.cross_track_error) < 1e-9
    assert all(drift < 2.0 for _, _, _, drift in rows)
