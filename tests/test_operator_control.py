"""Operator control of the mission's setpoints, without ROS (mission.py's pause and
resume, mission_runtime.py's ``operator``): an operator setpoint takes its loop over
from the next update and pauses the leg, enabled false hands it back and the leg goes
on with the time it had left; bad values, the wrong mission state, an abort and the
operator timeout; and the report marks the operator's steps."""
from __future__ import annotations

import math

import pytest

from test_mission_runtime import STEP, fly, runtime
from utm_auv_control.mission import Measurement, MissionRunner, parse_mission_text

DEG = math.pi / 180
TWO_LEGS = """\
name: two
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 10}}
  - {name: dive, speed: hold, heading: {deg: 10}, depth: {m: 20}, end: {duration_s: 10}}
"""


# ------------------------------------------------------------------ the runner
def test_a_paused_leg_keeps_its_time_and_goes_on_with_what_it_had_left():
    runner = MissionRunner(parse_mission_text(TWO_LEGS, 'm.yaml'))
    runner.start(0.0)
    runner.update(3.0)
    assert runner.pause(3.0).time_in_leg == 3.0
    for t in (5.0, 10.0, 20.0, 52.9):            # past the leg's planned end (10 s)
        state = runner.update(t)
        assert (state.state, state.leg_index, state.time_in_leg) == ('running', 0, 3.0)
        assert 'paused' in state.message
    assert runner.update(53.0).time_in_leg == 3.0
    assert runner.resume(53.0).time_in_leg == 3.0        # 50 s of pause
    assert runner.update(59.9).leg_index == 0
    state = runner.update(60.0)                          # 10 s of leg time: 3 + 7
    assert (state.leg_index, state.time_in_leg) == (1, 0.0)
    assert runner.update(70.0).state == 'completed'
    with pytest.raises(RuntimeError, match='cannot pause: it is completed'):
        runner.pause(70.0)


def test_a_reached_leg_starts_its_tolerance_streak_again_after_a_pause():
    text = """\
name: r
legs:
  - name: turn
    speed: {m_s: 1.5}
    heading: {deg: 0}
    depth: {m: 10}
    end: {reached: {tolerance: {heading_deg: 3}, dwell_s: 5, timeout_s: 20}}
"""
    runner = MissionRunner(parse_mission_text(text, 'm.yaml'))
    runner.start(0.0)
    on = Measurement(heading=0.0)
    runner.update(1.0, on)                   # within tolerance since 1 s
    runner.pause(4.0)
    runner.update(30.0, on)                  # past the timeout while paused: still running
    assert runner.state.state == 'running'
    runner.resume(30.0)
    runner.update(30.0, on)                  # the streak starts again at this sample
    assert runner.update(34.9, on).state == 'running'   # from 30 s, not from 1 s
    assert runner.update(35.0, on).state == 'completed'


# ------------------------------------------------------------------ the runtime
def _flying(text=TWO_LEGS, **parameters):
    rt = runtime(text, **parameters)
    fly(rt, range(0, 31))                                # mission time 0-3 s
    return rt


def test_an_operator_heading_rules_from_the_next_update_and_pauses_the_leg():
    rt = _flying()
    out = rt.operator('heading', math.radians(450.0), True, 31 * STEP)   # 90 deg
    assert [e.text for e in out.events] == [
        'operator takes heading at 3.0 s: heading 90 deg; the leg is paused']
    assert out.setpoints == []                   # applied at the next update, on its stamp
    out = fly(rt, range(31, 200))                # 16.9 s more: past the leg's end (10 s)
    sp, st = out.setpoints[-1], out.statuses[-1]
    assert sp.heading == pytest.approx(math.pi / 2, abs=1e-15)
    assert (sp.speed, sp.depth) == (1.5, 10.0)   # the other loops: still the leg's
    assert st.operator_loops == ('heading',)
    assert (st.state, st.leg_index, st.time_in_leg) == ('running', 0, 3.0)
    assert 'operator: heading 90 deg' in st.message and 'paused' in st.message
    # Depth too, then both back: the leg goes on with its 7 s left.
    rt.operator('depth', 12.5, True, 200 * STEP)
    fly(rt, range(200, 210))
    assert rt.setpoints.depth == 12.5 and rt.setpoints.heading == pytest.approx(math.pi / 2)
    back = rt.operator('heading', 0.0, False, 210 * STEP)
    assert [e.text for e in back.events] == ['heading back to the mission at 20.9 s']
    out = rt.operator('depth', 0.0, False, 210 * STEP)
    assert out.events[-1].text == ("every loop back to the mission at 20.9 s: leg 0 "
                                   "'cruise' goes on at 3 s into the leg")
    out = fly(rt, range(210, 300))
    legs = {s.stamp_ns: (s.leg_index, s.operator_loops) for s in out.statuses}
    assert legs[210 * STEP] == (0, ())
    assert legs[278 * STEP][0] == 0 and legs[279 * STEP][0] == 1     # 20.9 + 7 s
    assert rt.setpoints.heading == pytest.approx(10 * DEG) and rt.setpoints.depth == 20.0


@pytest.mark.parametrize('loop, value, why', [
    ('depth', 0.5, 'depth 0.5 m outside [1, 100] m (min_depth, max_depth; positive down)'),
    ('depth', 150.0, 'depth 150 m outside [1, 100] m'),
    ('speed', 3.5, 'speed 3.5 m/s outside [0, 3] m/s'),
    ('speed', -0.1, 'speed -0.1 m/s outside [0, 3] m/s'),
    ('heading', 20.0, 'heading 20 rad outside +-4 pi rad'),
    ('heading', math.nan, 'value nan is not a finite number'),
    ('speed', math.inf, 'value inf is not a finite number'),
])
def test_a_bad_operator_value_is_refused_naming_why_and_changes_nothing(loop, value, why):
    rt = _flying()
    before = rt.setpoints
    out = rt.operator(loop, value, True, 31 * STEP)
    assert len(out.events) == 1 and out.events[0].level == 'warning'
    assert out.events[0].text.startswith(f'operator/{loop} refused: {why}')
    fly(rt, range(31, 40))
    assert rt.operator_setpoints == {} and not rt.runner.paused
    assert (rt.setpoints.speed, rt.setpoints.heading, rt.setpoints.depth) == \
        (before.speed, before.heading, before.depth)


def test_operator_setpoints_only_while_the_mission_runs_and_an_abort_ends_them():
    rt = runtime(TWO_LEGS)
    out = rt.operator('heading', 1.0, True, 0)
    assert out.events[0].text.startswith('operator/heading refused: the mission is waiting')
    fly(rt, range(0, 31))
    rt.operator('speed', 1.0, True, 31 * STEP)
    fly(rt, range(31, 35))
    assert rt.setpoints.speed == 1.0
    out = rt.abort(35 * STEP)
    texts = [e.text for e in out.events]
    assert texts[0] == 'operator control of speed ended: the mission aborted'
    assert out.statuses[-1].operator_loops == () and out.statuses[-1].state == 'aborted'
    assert out.setpoints[-1].speed == 1.0        # the abort plan's abort_speed (1 m/s)
    out = rt.operator('depth', 5.0, True, 36 * STEP)
    assert out.events[0].text.startswith('operator/depth refused: the mission is aborted')
    fly(rt, range(36, 60))
    assert rt.setpoints.depth < 10.0             # climbing on the abort ramp


def test_the_operator_timeout_hands_every_loop_back():
    rt = _flying(operator_timeout=2.0)
    rt.operator('heading', 1.0, True, 31 * STEP)
    rt.operator('heading', 1.2, True, 40 * STEP)             # a refresh: 4.0 s
    out = fly(rt, range(31, 70))
    ends = [e.text for e in out.events if 'ended' in e.text]
    assert ends == ['operator control of heading ended: no operator setpoint for 2 s '
                    '(operator_timeout)']
    end = next(e for e in out.events if 'ended' in e.text)
    assert end.t == pytest.approx(6.1)                       # first check past 4.0 + 2 s
    assert rt.operator_setpoints == {} and not rt.runner.paused
    assert rt.setpoints.heading == 0.0


def test_a_supervisor_violation_in_operator_control_still_aborts():
    rt = _flying(max_depth=30.0)
    rt.operator('depth', 25.0, True, 31 * STEP)
    out = fly(rt, range(31, 150), depth=lambda k: 10.0 + 0.2 * (k - 31))  # 2 m/s, on past 30 m
    aborted = [s for s in out.statuses if s.state == 'aborted']
    assert aborted[0].stamp_ns == 131 * STEP             # 10 m + 0.2 m * 100 samples
    assert aborted[0].message.startswith('supervisor: depth 30.00 m exceeds max_depth 30 m')
    assert rt.operator_setpoints == {}


# ------------------------------------------------------------------ the report
def test_the_report_marks_the_operators_steps():
    from mission_report import StatusSample, Timeline, _label, operator_source
    from utm_auv_control.step_metrics import ManoeuvreMetrics
    statuses = [StatusSample(int(t * 1e9), 'running', 0, 'cruise', t, '', loops)
                for t, loops in ((0.0, ()), (3.1, ('heading',)), (20.9, ()))]
    data = {'mission_status': statuses}
    timeline = Timeline(0, ((0.0, 0, 'cruise'),), 30.0, 'running')
    assert [operator_source(data, timeline, loop, t) for loop, t in (
        ('heading', 3.1), ('heading', 10.0), ('depth', 10.0), ('heading', 20.9),
        ('heading', 2.0))] == ['operator', 'operator', 'mission', 'mission', 'mission']
    m = ManoeuvreMetrics(step=90.0, peak_value=90.0, peak_time=5.0, rise_time=1.0, overshoot=0.0, overshoot_percent=0.0,
                         settling_time=1.0, settling_band=0.1, steady_state_error=0.0,
                         steady_state_window=1.0, initial=0.0, setpoint=90.0, t_step=3.1,
                         loop='heading', unit='deg', t_end=20.9, source='operator')
    assert _label(m).endswith('at t = 3.1 s (operator)')


def test_a_canonical_bag_logs_the_operators_messages_at_their_arrival():
    from record_bag import STAMP_BY_CLOCK, clock_stamped
    assert clock_stamped('/auv/operator/heading', STAMP_BY_CLOCK)
    assert clock_stamped('/vehicle2/operator/depth', STAMP_BY_CLOCK)
    assert not clock_stamped('/auv/setpoint/heading', STAMP_BY_CLOCK)
    assert not clock_stamped('/auv/operator_status', STAMP_BY_CLOCK)
