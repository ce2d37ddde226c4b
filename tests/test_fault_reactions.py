"""Every fault of issue 6, injected into the fault-study mission in the offline graph
(the nodes' functional core, deterministic): the reaction within its stated time, and
the vehicle kept inside its envelope by a stated margin. The README's fault table is
made from these same measurements (scripts/fault_table.py) and checked here.

Stated times follow from the default parameters: a loop watchdog trips after
input_timeout 1 s (frozen: frozen_timeout 2 s), the supervisor aborts after
max_sensor_age 2 s (propeller: propeller_time 3 s), the plant applies safe commands
after command_timeout 2 s; each detection may come up to one sample (0.1 s) later.
"""
import math
import re

import pytest

import fault_scenarios as fs
from ros_helpers import ROOT

SAMPLE = 0.1     # s, the sensor period: a detection happens at a sample instant
ENVELOPE = fs.Envelope()


@pytest.fixture(scope='module')
def m():
    return fs.measure_all()


def assert_in_envelope(r, max_depth=ENVELOPE.max_depth, depth_margin=0.0):
    assert r['max_depth_m'] <= max_depth + depth_margin
    assert r['max_abs_pitch_deg'] <= math.degrees(ENVELOPE.max_pitch)
    assert r['max_abs_roll_deg'] <= math.degrees(ENVELOPE.max_roll)


def test_fault_free_run_has_no_event_but_the_speed_step_saturation():
    tr = fs.nominal()
    assert tr.mission_state[-1] == 'completed'
    assert [e[1:] for e in tr.events] == [('speed', 'WARN output saturated for 5.1 s')]
    assert not tr.safe.any()


@pytest.mark.parametrize('key,loop,timeout', [('pressure_dropout', 'depth', 1.0),
                                              ('dvl_dropout', 'speed', 1.0),
                                              ('compass_frozen', 'heading', 2.0)])
def test_lost_or_frozen_sensor_safe_output_then_abort_then_rise(m, key, loop, timeout):
    r = m[key]
    # Loop watchdog within its timeout (+ one sample), supervisor within max_sensor_age.
    assert timeout <= r['safe_output_s'] <= timeout + SAMPLE + 1e-9
    assert ENVELOPE.max_sensor_age <= r['abort_s'] <= ENVELOPE.max_sensor_age + SAMPLE + 1e-9
    assert r['final_state'] == 'aborted'
    # The loop recovers by itself when the sensor is back (5 s dropout, 10 s freeze).
    duration = {'pressure_dropout': 5.0, 'dvl_dropout': 5.0, 'compass_frozen': 10.0}[key]
    assert r['recovered_s'] == pytest.approx(duration, abs=SAMPLE + 1e-9)
    # The vehicle starts to rise: shallower after 30 s than at the abort by >= 2.5 m
    # (ramp at 1 m/s * sin(10 deg) = 0.17 m/s), never deeper than before the fault.
    assert r['rise_30s_m'] >= 2.5
    assert r['max_depth_m'] <= 10.05
    assert_in_envelope(r)


def test_pressure_loss_abort_reason_names_the_sensor(m):
    assert 'no valid pressure sample' in m['pressure_dropout']['abort_reason']
    assert 'compass frozen' in m['compass_frozen']['abort_reason']


def test_safe_outputs_are_flown_while_the_sensor_is_lost():
    tr = fs.run('pressure_dropout')
    i = tr.at(fs.T_FAULT + 1.5)
    assert tr.safe[i, 2] and not tr.safe[i, 0] and not tr.safe[i, 1]
    assert math.degrees(tr.commands[i, 2]) == pytest.approx(-5.0)     # nose-up stern plane
    tr = fs.run('dvl_dropout')
    i = tr.at(fs.T_FAULT + 1.5)
    assert tr.safe[i, 0]
    assert tr.commands[i, 0] == pytest.approx(1000 * 2 * math.pi / 60)


def test_gyro_bias_is_flown_through_with_a_bounded_heading_error(m):
    r = m['gyro_bias']
    assert r['abort_s'] is None and r['final_state'] == 'completed'
    # kd * bias / kp = 10 * 0.5 / 1.5 = 3.3 deg of steady error before the integrator.
    assert 1.0 <= abs(r['heading_error_end_deg']) <= 3.5
    assert r['heading_dev_max_deg'] <= 5.0
    assert_in_envelope(r)


def test_stuck_rudder_saturates_the_heading_loop_and_recovers(m):
    r = m['rudder_stuck']
    assert r['saturation_warn_s'] <= 10.0
    assert 30.0 <= r['heading_error_max_deg'] <= 90.0
    assert r['back_within_1deg_s'] <= 45.0
    assert r['final_state'] == 'completed'
    assert_in_envelope(r)


def test_slow_stern_plane_overshoots_more_but_stays_in_envelope(m):
    r = m['stern_slow']
    assert r['saturation_warn_s'] <= 12.0
    assert r['nominal_overshoot_m'] < 0.5 < r['depth_overshoot_m'] <= 2.0
    assert_in_envelope(r)


def test_propeller_loss_aborts_within_propeller_time(m):
    r = m['propeller_loss']
    # The shaft slows below the tolerance within a sample or two of the loss; the check
    # compares it with the speed controller's command, which reaches the mission one
    # instant after the sample it was computed from (as in the node graph).
    assert ENVELOPE.propeller_time <= r['abort_s'] <= ENVELOPE.propeller_time + 3 * SAMPLE
    assert 'propeller lost' in r['abort_reason']
    assert r['rise_30s_m'] >= 2.5
    assert_in_envelope(r)


def test_current_step_is_rejected(m):
    r = m['current_step']
    assert r['abort_s'] is None
    assert r['heading_dev_max_deg'] <= 3.0 and r['depth_dev_max_m'] <= 0.3
    assert abs(r['speed_error_end']) <= 0.02
    assert_in_envelope(r)


def test_killed_controller_plant_goes_safe_then_restart_flies_on(m):
    r = m['depth_killed']
    assert r['plant_safe_s'] <= 2.0 + SAMPLE
    assert r['restarted_s'] == pytest.approx(5.0, abs=SAMPLE)
    assert r['depth_dev_max_m'] <= 1.0
    assert abs(r['depth_error_end_m']) <= 0.25
    assert r['final_state'] == 'completed'
    assert_in_envelope(r)


def test_max_depth_violation_aborts_and_surfaces_within_a_margin(m):
    r = m['max_depth']
    assert 'exceeds max_depth 25 m' in r['abort_reason']
    # Detected at the first sample beyond 25 m; the current goes on pushing for the rest
    # of its 10 s (0.3 m/s), then the abort ramp takes the vehicle up.
    assert r['depth_at_abort_m'] <= 25.0 + 0.1
    assert r['max_depth_m'] <= 25.0 + 0.3 * 10.0
    assert r['rise_30s_m'] >= 2.5


def test_readme_fault_table_is_the_measured_one():
    text = (ROOT / 'README.md').read_text()
    found = re.search(r'<!-- fault-table:begin -->\n(.*?)<!-- fault-table:end -->', text,
                      re.S)
    assert found, 'README has no fault table (run scripts/fault_table.py --write)'
    assert found.group(1) == fs.markdown_table(), \
        'README fault table is out of date: run ./auv exec python scripts/fault_table.py --write'


ESCALATION_TIME = ENVELOPE.escalation_time


def test_diverging_abort_with_the_largest_gains_escalates_to_abort_gains_and_converges(m):
    r = m['unstable_gains']
    assert re.fullmatch(r'pitch -30\.[0-9] deg beyond max_pitch 30 deg', r['abort_reason'])
    # Stage 1 alone, flown with the same gains, diverges: bang-bang on the stern plane,
    # the pitch beyond the envelope again.
    assert r['stage1_only_stern_at_limit_s'] >= 25.0
    assert r['stage1_only_max_pitch_deg'] > math.degrees(ENVELOPE.max_pitch)
    # Stage 2 (abort gains) once the abort has sunk escalation_time long; no stage 3.
    assert r['abort_t'] + ESCALATION_TIME <= r['stage2_t'] <= r['abort_t'] + 2 * ESCALATION_TIME
    assert 'sink_margin' in r['stage2_reason'] and r['stage3_t'] is None
    # ... then the abort converges: pitch well within the envelope, the vehicle rising
    # at about the ramp's 0.17 m/s to the surface.
    assert r['after_stage2_max_pitch_deg'] <= 15.0
    assert r['rise_30s_after_stage2_m'] >= 4.0
    assert r['depth_end_m'] <= 1.0
    assert r['final_state'] == 'aborted'


def test_stuck_stern_plane_escalates_to_safe_actuators_and_slows_the_dive(m):
    r = m['stern_stuck_down']
    assert 'beyond max_pitch' in r['abort_reason']
    assert r['stage2_t'] - r['abort_t'] >= ESCALATION_TIME
    assert r['stage3_t'] - r['stage2_t'] >= ESCALATION_TIME
    assert 'sink_margin' in r['stage3_reason']
    # Stage 3: propeller stopped, stern plane commanded to its safe output (nose up).
    assert r['shaft_after_stage3'] < 1.0
    assert r['stern_cmd_stage3_deg'] == pytest.approx(-5.0)
    # The stuck fin keeps the nose down, so the vehicle cannot rise; without the
    # propeller the dive slows to a third in 30 s, against stage 1 alone still sinking.
    assert r['sink_rate_after_stage3'] <= 0.5 * r['sink_rate_before_stage3']
    assert r['sink_rate_end'] <= 0.5 * r['stage1_only_sink_rate_end']
    assert r['depth_end_m'] <= r['stage1_only_depth_end_m'] - 2.0
