"""scripts/survey.py and its pattern (utm_auv_guidance/survey_pattern.py): lawnmower lines
over a convex area, written as a mission file the mission parser accepts."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from utm_auv_control.mission import load_mission
from utm_auv_guidance.survey_pattern import SurveyError, lawnmower

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'survey.py'


def test_lines_cover_a_rectangle_alternating():
    lines = lawnmower([(0, 0), (0, 300), (200, 300), (200, 0)], 40.0)
    assert len(lines) == 5                                   # 20, 60, ..., 180 m north
    assert [a[0] for a, _ in lines] == pytest.approx([20, 60, 100, 140, 180])
    assert lines[0] == ((20, 0), (20, 300)) and lines[1] == ((60, 300), (60, 0))
    for a, b in lines:
        assert math.dist(a, b) == pytest.approx(300.0)


def test_lines_are_clipped_to_a_triangle():
    lines = lawnmower([(0, 0), (0, 100), (100, 0)], 50.0)
    assert len(lines) == 2
    assert math.dist(*lines[0]) == pytest.approx(75.0) and math.dist(*lines[1]) == pytest.approx(25.0)


@pytest.mark.parametrize('corners, spacing, message', [
    ([(0, 0), (0, 100)], 10, 'at least 3 corners'),
    ([(0, 0), (100, 100), (0, 100), (100, 0)], 10, 'convex'),
    ([(0, 0), (0, 100), (100, 100)], 0, 'spacing must be > 0'),
])
def test_bad_areas_are_refused(corners, spacing, message):
    with pytest.raises(SurveyError, match=message):
        lawnmower(corners, spacing)


def test_script_writes_a_mission_the_parser_accepts(tmp_path):
    out = tmp_path / 'survey.yaml'
    r = subprocess.run([sys.executable, str(SCRIPT), '--corner', '0', '0', '--corner', '0', '300',
                        '--corner', '200', '300', '--corner', '200', '0', '--spacing', '40',
                        '--depth', '10', '--speed', '1.5', '-o', str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    mission = load_mission(out)
    assert [leg.name for leg in mission.legs] == [f'line_{i}' for i in range(1, 6)]
    assert mission.legs[2].route.waypoints == ((100.0, 0.0), (100.0, 300.0))
    assert all(leg.setpoints.depth == 10 and leg.setpoints.speed == 1.5 for leg in mission.legs)
    assert 'm_s' in out.read_text() and "north:\n" not in out.read_text()


def test_script_lat_lon_corners_and_altitude(tmp_path):
    out = tmp_path / 'survey.yaml'
    r = subprocess.run([sys.executable, str(SCRIPT), '--origin', '1.5', '103.7', '--latlon',
                        '--corner', '1.5', '103.7', '--corner', '1.5', '103.702',
                        '--corner', '1.501', '103.702', '--spacing', '30', '--altitude', '8',
                        '--speed', '1.2', '-o', str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    mission = load_mission(out)
    assert mission.legs[0].name == 'descend' and mission.legs[1].route.altitude == 8
    east = [p[1] for leg in mission.legs[1:] for p in leg.route.waypoints]
    assert max(east) == pytest.approx(222.6, abs=1.0)       # 0.002 deg of longitude


def test_script_refuses_bad_arguments_and_writes_nothing(tmp_path):
    out = tmp_path / 'survey.yaml'
    r = subprocess.run([sys.executable, str(SCRIPT), '--corner', '0', '0', '--corner', '0', '300',
                        '--corner', '200', '300', '--spacing', '40', '--depth', '10',
                        '--speed', '9', '-o', str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and 'speed.m_s: must be <= 3' in r.stderr and not out.exists()
