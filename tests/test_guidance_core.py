"""The guidance core without the vehicle: LOS geometry and laws, waypoint switching,
dead reckoning, waypoint legs in the mission file (utm_auv_guidance, utm_auv_control)."""
import math
import re

import pytest

from utm_auv_control.mission import MissionError, Measurement, MissionRunner, parse_mission_text
from utm_auv_guidance.dead_reckoning import DeadReckoning
from utm_auv_guidance.guidance_runtime import GuidanceRuntime
from utm_auv_guidance.los_guidance import LosGuidance, LosParams, segment_errors
from utm_auv_guidance.waypoints import Origin

DEG = math.pi / 180


def test_segment_errors_signs_in_ned():
    # Segment north from (0, 0): 3 m east of it is 3 m to starboard, 10 m along.
    s, e, alpha, length = segment_errors((0, 0), (100, 0), 10.0, 3.0)
    assert (s, e, alpha, length) == pytest.approx((10.0, 3.0, 0.0, 100.0))
    # Segment east: north of it is to port (negative).
    s, e, alpha, _ = segment_errors((0, 0), (0, 100), 2.0, 40.0)
    assert (s, e, alpha) == pytest.approx((40.0, -2.0, math.pi / 2))


def test_los_heading_points_back_to_the_line():
    los = LosGuidance([(0, 0), (100, 0)], LosParams(law='los', lookahead_m=20.0))
    out = los.update(0.0, 10.0, 20.0)           # 20 m starboard: steer 45 deg to port
    assert math.degrees(out.heading) == pytest.approx(315.0)
    assert out.cross_track == pytest.approx(20.0) and out.segment == 0


def fly(law, crab=10 * DEG, speed=1.5, seconds=400.0, dt=0.1, **kw):
    """A point vehicle whose heading follows the desired heading at once, set off
    by a constant crab angle (course = heading + crab): the cross-track errors over time."""
    los = LosGuidance([(0, 0), (5000, 0)], LosParams(law=law, lookahead_m=20.0, **kw))
    n = e = 0.0
    errors = []
    for i in range(int(seconds / dt)):
        out = los.update(i * dt, n, e)
        course = out.heading + crab
        n += speed * math.cos(course) * dt
        e += speed * math.sin(course) * dt
        errors.append(out.cross_track)
    return errors, out


def test_plain_los_settles_off_the_line_by_lookahead_times_tan_crab():
    errors, _ = fly('los')
    assert errors[-1] == pytest.approx(20.0 * math.tan(10 * DEG), abs=0.05)


@pytest.mark.parametrize('law', ['ilos', 'alos'])
def test_integral_and_adaptive_los_remove_the_offset(law):
    errors, out = fly(law, seed_crab=False)
    assert max(abs(x) for x in errors[-500:]) < 0.05          # the last 50 s
    if law == 'alos':
        assert out.integral == pytest.approx(10 * DEG, abs=0.005)   # the crab angle
    else:
        assert out.integral == pytest.approx(20.0 * math.tan(10 * DEG), abs=0.05)


def test_seeded_state_starts_from_the_measured_crab():
    los = LosGuidance([(0, 0), (500, 0)], LosParams(law='alos'))
    out = los.update(0.0, 0.0, 0.0, heading=350 * DEG, course=2 * DEG)
    assert out.integral == pytest.approx(12 * DEG)
    assert math.degrees(out.heading) == pytest.approx(348.0)


def test_integrator_frozen_while_turning():
    los = LosGuidance([(0, 0), (500, 0)], LosParams(law='ilos', seed_crab=False))
    los.update(0.0, 0.0, 3.0)
    out = los.update(1.0, 0.0, 3.0, heading=90 * DEG)           # far from the desired
    assert out.integral == 0.0
    out = los.update(2.0, 0.0, 3.0, heading=out.heading)
    assert out.integral > 0.0


def test_perpendicular_switching_and_acceptance_circle():
    pts = [(0, 0), (100, 0), (100, 100)]
    perp = LosGuidance(pts, LosParams(switching='perpendicular', acceptance_radius_m=5))
    circle = LosGuidance(pts, LosParams(switching='circle', acceptance_radius_m=5))
    # 30 m to the side, past the perpendicular through waypoint 1.
    assert perp.update(0, 101.0, -30.0).segment == 1
    assert circle.update(0, 101.0, -30.0).segment == 0
    assert circle.update(1, 98.0, -3.0).switched                  # inside the circle
    assert circle.segment == 1


def test_a_waypoint_is_never_skipped():
    # The vehicle already sits on waypoint 2 (inside its circle) before reaching 1.
    pts = [(0, 0), (100, 0), (0, 0.5), (50, 50)]
    los = LosGuidance(pts, LosParams(switching='circle', acceptance_radius_m=5))
    segments = [los.update(i, 0.0, 0.5).segment for i in range(3)]
    assert segments == [0, 0, 0]                                  # waypoint 1 still ahead
    out = los.update(3, 100.0, 0.0)                               # at waypoint 1
    assert out.segment == 1 and out.switched
    out = los.update(4, 0.0, 0.5)                                 # at waypoint 2
    assert out.segment == 2 and not out.complete
    out = los.update(5, 50.0, 50.0)
    assert out.complete and out.segment == 2


def test_dead_reckoning_rotates_the_dvl_into_ned_and_takes_fixes():
    dr = DeadReckoning()
    dr.compass(math.pi / 2)                                       # heading east
    dr.dvl(0.0, (1.0, 0.5, 0.0))                                  # FLU: 0.5 m/s to port = north
    dr.dvl(10.0, (1.0, 0.5, 0.0))
    assert (dr.north, dr.east) == pytest.approx((5.0, 10.0))
    assert dr.course == pytest.approx(math.atan2(1.0, 0.5))
    dr.fix(12.0, 100.0, -50.0)
    dr.dvl(14.0, None)                                            # dropout at 14 s:
    assert (dr.north, dr.east) == pytest.approx((101.0, -48.0))
    dr.dvl(17.0, None)                                            # held 2 s, then stops
    dr.dvl(20.0, None)
    assert (dr.north, dr.east) == pytest.approx((102.0, -46.0))
    assert dr.state.unaided_s == pytest.approx(4.0) and dr.state.fixes == 1


def test_dead_reckoning_takes_pitch_out_of_the_horizontal_speed():
    dr = DeadReckoning()
    dr.compass(0.0)
    dr.inclinometer((30 * DEG, 0.0))                              # nose up 30 deg
    dr.dvl(0.0, (2.0, 0.0, 0.0))
    dr.dvl(1.0, (2.0, 0.0, 0.0))
    assert dr.north == pytest.approx(2.0 * math.cos(30 * DEG))


SQUARE = '''
name: wp
origin: {lat: {deg: 1.5}, lon: {deg: 103.7}}
legs:
  - name: run_in
    speed: {m_s: 1.5}
    heading: {deg: 0}
    depth: {m: 10}
    end: {duration_s: 10}
  - name: square
    speed: hold
    depth: {m: 12}
    waypoints:
      - {north: {m: 200}, east: {m: 0}}
      - {lat: {deg: 1.5018}, lon: {deg: 103.7018}}
    acceptance_radius: {m: 10}
    timeout_s: 600
'''


def test_waypoint_leg_parses_local_and_lat_lon_points():
    m = parse_mission_text(SQUARE, 'wp.yaml')
    leg = m.legs[1]
    assert leg.route.acceptance_radius == 10 and leg.end.timeout == 600
    assert leg.setpoints.speed == 1.5 and leg.setpoints.depth == 12
    north, east = leg.route.waypoints[1]
    assert north == pytest.approx(199.0, abs=1.0) and east == pytest.approx(200.3, abs=1.0)
    assert m.legs[0].route is None                                # the old kind unchanged


def test_flat_earth_matches_the_meridian_arc_length():
    # One arc minute of latitude at the equator is 1842.9 m on WGS-84.
    n, e = Origin(0.0, 0.0).to_local(DEG / 60, 0.0)
    assert n == pytest.approx(1842.9, abs=0.1) and e == 0.0


@pytest.mark.parametrize('change, message', [
    ('{north: {m: 200}, east: {m: 0}}', None),
    ('{north: 200, east: {m: 0}}',
     "wp.yaml: leg 2 ('square'): waypoints[0].north: a bare number (200) has no unit"),
    ('{north: {m: 200}}', "leg 2 ('square'): waypoints[0].east: missing"),
    ('{north: {m: 200}, east: {m: 0}, up: {m: 1}}', "waypoints[0]: unknown key 'up'"),
])
def test_waypoint_errors_name_leg_and_field(change, message):
    text = SQUARE.replace('{north: {m: 200}, east: {m: 0}}', change)
    if message is None:
        parse_mission_text(text, 'wp.yaml')
        return
    with pytest.raises(MissionError, match=re.escape(message)):
        parse_mission_text(text, 'wp.yaml')


@pytest.mark.parametrize('old, new, message', [
    ('    acceptance_radius: {m: 10}\n', '', "leg 2 ('square'): acceptance_radius: missing"),
    ('{m: 10}', '{m: 0.1}', 'acceptance_radius.m: must be >= 0.5 m'),
    ('timeout_s: 600', 'timeout_s: -1', 'timeout_s: must be > 0 s'),
    ('origin: {lat: {deg: 1.5}, lon: {deg: 103.7}}\n', '', "waypoints[1]: a latitude/longitude "
     "waypoint needs the file's origin"),
    ('    depth: {m: 12}\n', '', 'depth: a waypoint leg gives exactly one of depth and altitude'),
    ('depth: {m: 12}', 'altitude: {m: 8}', None),
])
def test_waypoint_leg_field_errors(old, new, message):
    text = SQUARE.replace(old, new)
    if message is None:
        assert parse_mission_text(text, 'wp.yaml').legs[1].route.altitude == 8
        return
    with pytest.raises(MissionError, match=re.escape(message)):
        parse_mission_text(text, 'wp.yaml')


def test_mission_ends_a_waypoint_leg_when_the_route_is_complete_or_fails_at_timeout():
    m = parse_mission_text(SQUARE, 'wp.yaml')
    runner = MissionRunner(m)
    runner.start(0.0)
    assert runner.update(20.0).leg_index == 1
    assert runner.update(30.0, Measurement(route_complete_leg=0)).state == 'running'
    assert runner.update(40.0, Measurement(route_complete_leg=1)).state == 'completed'
    runner = MissionRunner(m)
    runner.start(0.0)
    runner.update(20.0)
    state = runner.update(700.0)
    assert state.state == 'failed' and 'timeout of 600 s' in state.message
    assert state.mission_time == pytest.approx(610.0)


def test_runtime_passes_the_mission_through_outside_a_waypoint_leg():
    m = parse_mission_text(SQUARE, 'wp.yaml')
    g = GuidanceRuntime({1: m.legs[1].route})
    out = g.update(0, 0, True, 0.3, 10.0)
    assert not out.active and out.heading == 0.3 and math.isnan(out.cross_track)
    g.sample('compass', 1, 0.0)
    g.sample('dvl', 1, (1.5, 0.0, 0.0, 20.0))
    out = g.update(1, 1, True, 0.3, 12.0)
    assert out.active and out.segment == 0 and out.target == (200.0, 0.0)
    assert out.heading == pytest.approx(0.0) and out.depth == 12.0


def test_runtime_pairs_the_mission_messages_by_stamp_in_any_order():
    m = parse_mission_text(SQUARE, 'wp.yaml')
    g = GuidanceRuntime({1: m.legs[1].route})
    assert g.mission_input('status', 2, (0, True)) is None
    assert g.mission_input('depth', 1, 10.0) is None              # an older stamp ...
    assert g.mission_input('heading', 2, 0.5) is None
    out = g.mission_input('depth', 2, 11.0)
    assert out.stamp_ns == 2 and out.heading == 0.5 and out.depth == 11.0
    assert g.mission_inputs == {}                                 # ... dropped with it
