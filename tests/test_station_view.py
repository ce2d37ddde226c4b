"""The station's live view (scripts/station.py VehicleView), without ROS: what it shows
for mission, loops, commands, diagnostics and message ages."""
import math
from types import SimpleNamespace as NS

from station import VehicleView, parameter_value


def state(measurement, setpoint, active=True, saturated=False):
    return NS(measurement=measurement, setpoint=setpoint, error=setpoint - measurement,
              active=active, saturated=saturated)


def test_view_shows_mission_loops_commands_and_node_health():
    v = VehicleView()
    v.status = NS(state_name='running', leg_index=1, leg_count=3, leg_name='dive',
                  mission_time=160.0, time_in_leg=10.0, message='leg ends after 200 s')
    v.states = {'speed': state(1.45, 1.5, saturated=True),
                'heading': state(math.radians(9.5), math.radians(10.0)),
                'depth': state(math.nan, math.nan, active=False)}
    v.commands = {'propeller': 1500 * 2 * math.pi / 60, 'rudder': math.radians(-3.0),
                  'stern_plane': math.radians(-5.0)}
    for node, t in (('plant', 99.5), ('speed_controller', 99.9), ('heading_controller', 99.0),
                    ('depth_controller', 97.0), ('mission', 99.8)):
        v.seen(node, t)
    v.on_diagnostics(NS(status=[NS(name='depth_controller: depth loop', level=b'\x02',
                                   message='safe output: stale input: pressure')]), 99.0)
    text = v.render(100.0, stale_after=2.0)
    lines = text.splitlines()
    assert lines[0].startswith("mission RUNNING   leg 2/3 'dive'  t = 160.0 s")
    speed = next(li for li in lines if li.startswith('speed '))
    assert '1.45 m/s' in speed and '1500.0 rpm' in speed and 'SAT' in speed
    heading = next(li for li in lines if li.startswith('heading '))
    assert '9.50 deg' in heading and '10.00 deg' in heading and '-3.0 deg' in heading
    depth = next(li for li in lines if li.startswith('depth '))
    assert 'SAFE OUTPUT' in depth and '-5.0 deg' in depth
    table = text.split('last message')[1].splitlines()
    row = {li.split()[0]: li for li in table if li.strip()}
    assert '0.5 s ago' in row['plant'] and 'STALE' not in row['plant']
    assert '3.0 s ago STALE' in row['depth_controller']
    assert 'ERROR depth loop: safe output: stale input: pressure' in row['depth_controller']


def test_view_before_anything_arrived_says_so():
    text = VehicleView().render(10.0)
    assert text.startswith('mission: no status yet')
    assert text.count('never STALE') == 5


def test_parameter_values_from_the_command_line():
    assert parameter_value('1.2') == 1.2 and parameter_value('3') == 3
    assert parameter_value('true') is True and parameter_value('False') is False
