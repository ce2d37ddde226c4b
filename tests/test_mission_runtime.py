"""The mission runtime (utm_auv_control/mission_runtime.py) with numbers, no ROS: the
mission clock, one setpoint per pressure sample, supervisor aborts and the abort ramp,
the DVL's altitude in the supervisor, a frozen DVL, the escalation timing, the start and
abort services, run-time parameter changes; and the mission node's YAML defaults."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest
import yaml

from ros_helpers import ROOT
from utm_auv_control.mission import parse_mission_text
from utm_auv_control.mission_runtime import (ERROR, OK, PARAMETERS, RUNTIME_SETTABLE, WARN,
                                             Event, MissionRuntime, Output, RuntimeConfig,
                                             StageOut, check_parameters, defaults)
from utm_auv_control.supervisor import AbortPlan, Envelope

RHO_G = 1025.0 * 9.81
P_ATM = 101325.0
DEG = math.pi / 180
STEP = 100_000_000               # 10 Hz samples, ns

TWO_LEGS = """\
name: two
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 1}}
  - {name: dive, speed: hold, heading: {deg: 10}, depth: {m: 20}, end: {duration_s: 2}}
"""
CRUISE = """\
name: cruise
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 100}}
"""


def runtime(text=CRUISE, **parameters) -> MissionRuntime:
    return MissionRuntime(parse_mission_text(text, 'm.yaml'),
                          RuntimeConfig.from_parameters(parameters))


def samples_at(k, depth=10.0, *, dvl='normal', pitch=None) -> dict:
    """Each sensor's value at instant k (see ``instant``)."""
    j = k % 5
    return {'dvl': (1.5 + 1e-4 * j, 0.0, 0.0, 40.0) if dvl == 'normal' else dvl,
            'compass': 1e-4 * j,
            'inclinometer': (1e-4 * j if pitch is None else pitch, 0.0),
            'gyro': (0.0, 0.0, 1e-5 * j),
            'pressure': P_ATM + RHO_G * (depth + 1e-3 * j)}


def instant(rt, k, depth=10.0, *, dvl='normal', pitch=None, pressure=True, order=None,
            check=True):
    """Every sensor's sample of instant k (t = k * 0.1 s, arrived at that time), with
    small changes so that nothing is frozen (depth: + 1 mm * (k % 5)); pressure last
    unless ``order`` says; then, with ``check``, ``check`` at t (as the node calls it
    once it has taken what was waiting)."""
    t = k * STEP
    values = samples_at(k, depth, dvl=dvl, pitch=pitch)
    if not pressure:
        del values['pressure']
    out = Output()
    for name in order or values:
        out.extend(rt.sample(name, t, values[name], t))
    if check:
        out.extend(rt.check(t))
    return out


def fly(rt, ks, depth=lambda k: 10.0, **kw) -> Output:
    out = Output()
    for k in ks:
        out.extend(instant(rt, k, depth(k), **kw))
    return out


# ------------------------------------------------------------------ mission clock
def test_legs_advance_on_the_mission_clock_one_setpoint_per_pressure_sample():
    rt = runtime(TWO_LEGS)
    out = fly(rt, range(5, 45))                   # starts at the first sample, t = 0.5 s
    sps, statuses = out.setpoints, out.statuses
    assert [s.stamp_ns for s in sps] == [k * STEP for k in range(5, 45)]
    assert [s.stamp_ns for s in statuses] == [k * STEP for k in range(5, 45)]
    depth_at = {s.stamp_ns / 1e9: s.depth for s in sps}
    # Leg 2 from mission time 1 s (t = 1.5 s), completed at 3 s (t = 3.5 s): the last
    # leg's setpoints are held.
    assert depth_at[1.4] == 10.0 and depth_at[1.5] == 20.0 and depth_at[4.4] == 20.0
    assert sps[10].heading == pytest.approx(10 * DEG) and sps[9].heading == 0.0
    by_t = {s.stamp_ns / 1e9: s for s in statuses}
    assert (by_t[0.5].state, by_t[0.5].mission_time, by_t[0.5].leg_index) == ('running', 0.0, 0)
    assert (by_t[1.5].leg_name, by_t[1.5].time_in_leg) == ('dive', pytest.approx(0.0))
    assert by_t[3.4].state == 'running' and by_t[3.5].state == 'completed'
    assert by_t[4.4].message == 'all 2 legs completed' and by_t[4.4].state_code == 2
    legs = [e.text for e in out.events if e.source == 'mission']
    assert legs == ["leg 0 'cruise' from t = 0 s: speed 1.5 m/s, heading 0 deg, depth 10 m",
                    "leg 1 'dive' from t = 1 s: speed 1.5 m/s, heading 10 deg, depth 20 m"]


def test_pressure_waits_for_the_compass_and_dvl_of_its_stamp():
    """Arrival order does not matter: the update comes with the last of the three."""
    rt = runtime()
    first = instant(rt, 0, order=('pressure', 'gyro', 'inclinometer', 'compass', 'dvl'))
    assert len(first.setpoints) == 1 and first.setpoints[0].stamp_ns == 0
    out = rt.sample('pressure', STEP, P_ATM + RHO_G * 10.0, STEP)
    assert out.setpoints == []
    assert rt.sample('compass', STEP, 0.0, STEP).setpoints == []
    assert [s.stamp_ns for s in rt.sample('dvl', STEP, None, STEP).setpoints] == [STEP]


def test_mission_time_never_goes_back_and_a_stale_sample_is_harmless():
    rt = runtime()
    fly(rt, range(0, 10))
    out = instant(rt, 5)                          # a sample of 0.5 s, after 0.9 s
    assert [s.stamp_ns for s in out.setpoints] == [5 * STEP]
    assert out.statuses[0].mission_time == pytest.approx(0.9)


# ------------------------------------------------------------------ supervisor and abort
def ramp(plan: AbortPlan, start_depth, t_abort, t):
    return max(0.0, start_depth - plan.climb_rate * (t - t_abort))


def test_an_abort_ramps_up_from_the_measured_depth():
    """Pitch beyond max_pitch at 8 m, the leg at 10 m: the ramp starts at 8 m."""
    rt = runtime()
    fly(rt, range(0, 10), depth=lambda k: 8.0)
    # Pitch up 0.1 rad per sample (plausible) until beyond 30 deg (0.6 rad at k = 15).
    out = Output()
    for k in range(10, 16):
        out.extend(instant(rt, k, 8.0, pitch=0.1 * (k - 9)))
    assert rt.state.state == 'aborted'
    assert rt.state.message == 'supervisor: pitch 34.4 deg beyond max_pitch 30 deg'
    assert rt.state.mission_time == pytest.approx(1.5)
    assert [s.stage for s in out.stages] == [1]
    plan = AbortPlan()
    after = fly(rt, range(16, 40), depth=lambda k: 8.0)
    for s in (out.setpoints[-1], *after.setpoints):
        t = s.stamp_ns * 1e-9
        assert (s.speed, s.heading) == (1.0, 0.0)
        assert s.depth == pytest.approx(ramp(plan, 8.0, 1.5, t))
    assert after.setpoints[-1].depth == pytest.approx(8.0 - 2.4 * plan.climb_rate)
    assert out.diagnostics[-1].level == ERROR
    errors = [e.text for e in out.events if e.level == 'error']
    assert errors == ["mission aborted at 1.50 s in leg 0 'cruise': supervisor: pitch 34.4 deg "
                      'beyond max_pitch 30 deg; action surface']


def test_an_abort_that_reaches_the_surface_stops_the_propeller_and_says_surfaced():
    """Aborted (mission/abort) at 2 m: the ramp climbs; the first depth measured within
    surfaced_depth (0.5 m) is the surface: an info event, the status says surfaced, and
    the speed setpoint is surface_speed (0: propeller stopped) at depth 0 from then on."""
    rt = runtime()
    fly(rt, range(0, 10), depth=lambda k: 2.0)
    out = rt.abort(10 * STEP, 'abort requested')
    depth = lambda k: max(0.3, 2.0 - 0.1 * (k - 10))     # rises 1 m/s, floats at 0.3 m
    out.extend(fly(rt, range(10, 40), depth=depth))
    surfaced_at = next(k for k in range(10, 40) if depth(k) <= 0.5)       # k = 25
    [event] = [e for e in out.events if 'surfaced' in e.text]
    assert event.text == ('surfaced at 2.5 s (depth 0.50 m within surfaced_depth 0.5 m): '
                          'propeller stopped')
    before = [s for s in out.setpoints if s.stamp_ns < surfaced_at * STEP]
    after = [s for s in out.setpoints if s.stamp_ns >= surfaced_at * STEP]
    assert all(s.speed == 1.0 for s in before) and after
    assert all((s.speed, s.depth) == (0.0, 0.0) for s in after)
    status = out.statuses[-1]
    assert status.state == 'aborted' and status.surfaced
    assert status.message.endswith('; surfaced at 2.5 s')
    assert not any(st.surfaced for st in out.statuses if st.stamp_ns < surfaced_at * STEP)
    # A loiter instead: surface_speed 0.5 m/s.
    loiter = runtime(surface_speed=0.5)
    fly(loiter, range(0, 10), depth=lambda k: 2.0)
    loiter.abort(10 * STEP, 'abort requested')
    late = fly(loiter, range(10, 40), depth=depth)
    assert late.setpoints[-1].speed == 0.5 and 'loitering at 0.5 m/s' in ' '.join(
        e.text for e in late.events)


def test_a_max_depth_abort_never_commands_a_dive():
    """Deeper than max_depth (12 m) with the leg at 10 m: the ramp starts at the planned
    10 m, not at the deeper reading (clipped to the plan); 'surface_now' steps to 0."""
    depths = [10.0, 10.0, 10.0, 10.8, 11.6, 12.4, 13.2]
    rt = runtime(max_depth=12.0)
    out = fly(rt, range(len(depths)), depth=lambda k: depths[k])
    assert rt.state.state == 'aborted'
    assert rt.state.message == 'supervisor: depth 12.40 m exceeds max_depth 12 m'
    assert rt.abort_depth == 10.0
    # The abort's own setpoints, then the update's (both at 0.5 s), then the ramp.
    assert [(s.stamp_ns, s.depth) for s in out.setpoints[5:7]] == [(5 * STEP, 10.0)] * 2
    assert out.setpoints[7].depth == pytest.approx(10.0 - 0.1 * AbortPlan().climb_rate)
    now = runtime(max_depth=12.0, abort_action='surface_now')
    out = fly(now, range(len(depths)), depth=lambda k: depths[k])
    assert [s.depth for s in out.setpoints] == [10.0] * 5 + [0.0] * 3


def test_the_dvl_altitude_feeds_min_altitude():
    """The altitude the DVL measures (not a true one) is checked against min_altitude,
    and only with bottom lock (None: no lock, the last locked value stays)."""
    rt = runtime()
    fly(rt, range(0, 5))
    assert rt.reading(4 * STEP, 4 * STEP).altitude == 40.0
    for k, altitude in enumerate((30.0, 10.0, 3.0, 2.5), 5):
        instant(rt, k, dvl=(1.5 + 1e-4 * k, 0.0, 0.0, altitude))
    instant(rt, 9, dvl=None)                       # no bottom lock: not checked, not used
    assert rt.state.state == 'running' and rt.reading(9 * STEP, 9 * STEP).altitude == 2.5
    instant(rt, 10, dvl=(1.5, 0.0, 0.0, 1.5))
    assert rt.state.state == 'aborted'
    assert rt.state.message == 'supervisor: altitude 1.50 m below min_altitude 2 m'
    assert rt.state.mission_time == pytest.approx(1.0)


def test_a_frozen_dvl_during_a_depth_change_is_caught():
    """The DVL repeats exactly the same value (altitude included) while the vehicle dives
    0.2 m per sample: frozen after frozen_timeout, abort once its age (from its last
    change) exceeds max_sensor_age, although every sample arrives."""
    rt = runtime()
    frozen = (1.5, 0.0, 0.0, 40.0)
    out = fly(rt, range(0, 40), depth=lambda k: 10.0 + 0.2 * k, dvl=frozen)
    assert rt.state.state == 'aborted'
    assert rt.state.message.startswith('supervisor: dvl frozen (the same value) for 2.10 s '
                                       '(max_sensor_age 2 s)')
    assert rt.state.mission_time == pytest.approx(2.1)
    assert out.stages[0].stage == 1
    # Measured 14.2 m then: the ramp starts at the leg's (shallower) 10 m.
    assert rt.abort_depth == 10.0
    # A DVL that changes (noise) during the same dive is fine.
    ok = runtime()
    fly(ok, range(0, 40), depth=lambda k: 10.0 + 0.2 * k)
    assert ok.state.state == 'running'


def test_a_lost_pressure_sensor_is_noticed_by_check_and_the_abort_flies_on():
    rt = runtime()
    fly(rt, range(0, 10))
    out = Output()
    lag = 30_000_000                   # check() 30 ms after each instant
    for k in range(10, 50):            # the other sensors go on; check every 0.1 s
        out.extend(instant(rt, k, pressure=False, check=False))
        out.extend(rt.check(k * STEP + lag))
    assert rt.state.state == 'aborted'
    assert rt.state.message == ('supervisor: no valid pressure sample for 2.03 s '
                                '(max_sensor_age 2 s)')
    assert rt.abort_t == pytest.approx(2.93)       # the last pressure sample at 0.9 s
    # Then the abort setpoints once per check_period, stamped with the node clock, on
    # the ramp from the last depth measured (10 m + 4 mm at k = 9, clipped to the leg's).
    later = [s for s in out.setpoints if s.stamp_ns > 29 * STEP + lag]
    assert [s.stamp_ns for s in later] == [k * STEP + lag for k in range(30, 50)]
    assert all(s.depth == pytest.approx(ramp(AbortPlan(), 10.0, 2.93, s.stamp_ns * 1e-9))
               for s in later)


def test_a_backlog_taken_topic_by_topic_is_no_stale_sensor():
    """After a 2.5 s stall the node takes its backlog one topic at a time, all arriving
    now: pressure, compass and DVL (each pressure sample gives its update) before the
    inclinometer and gyro samples that waited with them. That is no lost gyro: the
    ages are judged by check, which the node calls once it has taken everything."""
    rt = runtime()
    fly(rt, range(0, 10))
    now = 35 * STEP
    out = Output()
    for name in ('pressure', 'compass', 'dvl', 'inclinometer', 'gyro'):
        for k in range(10, 35):
            out.extend(rt.sample(name, k * STEP, samples_at(k)[name], now))
    assert len(out.setpoints) == 25                # the 25 updates, at their stamps
    out.extend(rt.check(now))
    assert rt.state.state == 'running' and not out.events, out.events
    assert max(rt.supervisor.sensor_ages(now * 1e-9).values()) == 0.0


def test_a_gyro_that_stops_is_caught_by_check_after_max_sensor_age():
    rt = runtime()
    fly(rt, range(0, 10))
    for k in range(10, 40):            # the gyro's last sample at 0.9 s
        instant(rt, k, order=('pressure', 'compass', 'dvl', 'inclinometer'))
        if rt.state.state == 'aborted':
            break
    # At the first check more than 2 s after 0.9 s: 2.9 s (2.9 - 0.9 rounds above 2).
    assert rt.state.message == ('supervisor: no valid gyro sample for 2.00 s '
                                '(max_sensor_age 2 s)')
    assert rt.abort_t == pytest.approx(2.9)


def test_the_propeller_must_follow_a_fresh_command():
    rt = runtime()
    out = Output()
    for k in range(0, 60):
        t = k * STEP
        rt.sample('propeller_command', t, 150.0, t)
        rt.sample('propeller', t, 40.0 + 1e-3 * (k % 5), t)
        out.extend(instant(rt, k))
    assert rt.state.state == 'aborted'
    assert 'commanded 1432 rpm, for 3.1 s (propeller lost)' in rt.state.message
    # Without a command younger than 1 s, nothing is compared.
    stale = runtime()
    stale.sample('propeller_command', 0, 150.0, 0)
    for k in range(0, 60):
        stale.sample('propeller', k * STEP, 40.0 + 1e-3 * (k % 5), k * STEP)
        instant(stale, k)
    assert stale.state.state == 'running'


def test_an_implausible_sample_is_not_used_and_reported_once():
    rt = runtime()
    fly(rt, range(0, 3))
    rt.diagnostics(3 * STEP)
    out = Output()
    for k in (3, 4):
        out.extend(rt.sample('dvl', k * STEP, (1e6, 0.0, 0.0, 40.0), k * STEP))
    assert [e.text for e in out.events] == [
        'supervisor: dvl velocity |v| 1e+06 m/s beyond 10 m/s: implausible (stamp 0.300 s): '
        'not used until plausible again']
    assert rt.last['dvl'][0] < 2.0
    first, second = rt.diagnostics(5 * STEP), rt.diagnostics(6 * STEP)
    assert first.level == WARN and 'rejected: supervisor: dvl velocity' in first.message
    assert second.level == OK and 'rejected' not in second.message


# ------------------------------------------------------------------ escalation
def test_stage_escalation_1_2_3_after_escalation_time_each():
    """Pitch held beyond max_pitch: the abort (stage 1) at 1.5 s; stage 2 at the first
    update escalation_time (1.05 s) or more into stage 1, stage 3 the same after that."""
    rt = runtime(escalation_time=1.05)
    fly(rt, range(0, 10))
    out = Output()
    for k in range(10, 60):
        pitch = min(0.6, 0.1 * (k - 9)) + 1e-4 * (k % 5)
        out.extend(instant(rt, k, pitch=pitch))
    stage_t, t = {}, None
    for item in out:                    # each stage change comes after its log event
        if isinstance(item, Event):
            t = item.t
        elif isinstance(item, StageOut):
            stage_t[item.stage] = t
    assert [s.stage for s in out.stages] == [1, 2, 3]
    assert stage_t == pytest.approx({1: 1.5, 2: 2.6, 3: 3.7})
    reasons = [s.reason for s in out.stages]
    assert reasons[0] == 'stage 1 (abort)'
    assert reasons[1].startswith('stage 2 (abort gains): pitch 34.4 deg beyond max_pitch 30 '
                                 'deg 1.1 s into stage 1 (escalation_time 1.05 s)')
    assert reasons[2].startswith('stage 3 (safe actuators): pitch')
    last = out.statuses[-1]
    assert last.message == '; '.join(['supervisor: pitch 34.4 deg beyond max_pitch 30 deg',
                                      *reasons[1:]])
    assert out.diagnostics[-1].level == ERROR
    assert dict(out.diagnostics[-1].values)['safety_stage'] == '3'


def test_a_sinking_abort_escalates():
    """After the abort the vehicle sinks 0.5 m per sample: stage 2 once it has been more
    than sink_margin below the shallowest depth of stage 1 for escalation_time."""
    rt = runtime(escalation_time=0.5)
    fly(rt, range(0, 3))
    assert rt.abort(3 * STEP).result.success
    out = fly(rt, range(3, 40), depth=lambda k: min(20.0, 10.0 + 0.5 * (k - 3)))
    assert [s.stage for s in out.stages] == [2, 3]
    reason = out.stages[0].reason
    assert 'more than sink_margin 1 m below the shallowest 10.00 m of stage 1' in reason
    # Deeper than 11 m from k = 6 (11.5 m); 0.5 s later (k = 11) stage 2.
    assert reason.startswith('stage 2 (abort gains): depth 14.00 m') and 'for 0.5 s' in reason


# ------------------------------------------------------------------ services
def test_start_and_abort_services():
    rt = runtime(autostart=False)
    out = fly(rt, range(0, 3))
    assert out.setpoints == [] and {s.state for s in out.statuses} == {'waiting'}
    refused = rt.abort(3 * STEP)
    assert (refused.result.success, refused.result.message) == (
        False, 'not aborted: mission is waiting')
    assert refused.stages == [] and refused.setpoints == []
    started = rt.start(3 * STEP)
    assert (started.result.success, started.result.message) == (
        True, 'starting at the next pressure sample')
    again = rt.start(3 * STEP)
    assert (again.result.success, again.result.message) == (
        False, 'not started: mission is waiting (starts at start_time)')
    out = fly(rt, range(3, 8))
    assert out.statuses[0].state == 'running' and out.statuses[-1].mission_time == \
        pytest.approx(0.4)
    running = rt.start(8 * STEP)
    assert (running.result.success, running.result.message) == (
        False, 'not started: mission is running')
    first = rt.abort(9 * STEP)
    # At the latest update's stamp (0.7 s), not at the service call's time.
    assert (first.result.success, first.result.message) == (True, 'aborted at 0.40 s')
    assert [s.stage for s in first.stages] == [1]
    assert [s.stamp_ns for s in first.setpoints] == [7 * STEP]
    assert first.statuses[0].message == 'abort requested (mission/abort service)'
    second = rt.abort(10 * STEP)
    assert (second.result.success, second.result.message) == (
        False, 'not aborted: mission is aborted')
    assert second.stages == [] and second.setpoints == []


def test_start_time_waits_for_its_first_pressure_sample():
    rt = runtime(start_time=0.55)
    out = fly(rt, range(0, 10))
    running = [s for s in out.statuses if s.state == 'running']
    assert running[0].stamp_ns == 6 * STEP and running[0].mission_time == 0.0
    assert rt.start(0).result.message == 'not started: mission is running'


# ------------------------------------------------------------------ diagnostics timing
def test_diagnostics_once_a_second_on_the_node_clock_or_at_the_samples_in_lockstep():
    free = runtime()
    for k in range(0, 25):
        instant(free, k)
    ticks = [d.stamp_ns for k in range(0, 25) for d in free.check(k * STEP + 5_000_000)
             .diagnostics]
    assert ticks == [5_000_000, 1_005_000_000, 2_005_000_000]
    assert any(key.startswith('age_') for key, _ in free.diagnostics(0).values)
    lock = runtime(lockstep=True)
    stamps = [d.stamp_ns for k in range(3, 25) for d in instant(lock, k).diagnostics]
    assert stamps == [3 * STEP, 10 * STEP, 20 * STEP]
    assert lock.check(30 * STEP).diagnostics == []
    assert not any(key.startswith('age_') for key, _ in lock.diagnostics(0).values)


# ------------------------------------------------------------------ parameters
def test_parameters_one_declaration_defaults_from_the_envelope_and_abort_plan():
    config = RuntimeConfig.from_parameters({})
    assert config == RuntimeConfig()
    assert config.envelope == Envelope() and config.abort_plan == AbortPlan()
    assert RuntimeConfig.from_parameters(config.parameters()) == config
    assert set(config.parameters()) == set(PARAMETERS)
    for name, spec in PARAMETERS.items():
        assert spec.description, name
    assert check_parameters(defaults()) is None
    assert check_parameters({'max_depth': math.nan}) == \
        'parameter max_depth_m: must be finite, got nan'
    assert check_parameters({'water_density': 0.0}) == (
        'parameter water_density_kg_m3 = 0.0 kg/m^3 is out of range [990, 1050] kg/m^3')
    assert check_parameters({'check_period': 1.5}) == (
        'check_period_s 1.5 must be at most half of max_sensor_age_s 2.0')
    assert check_parameters({'min_depth': 50.0, 'max_depth': 20.0}) == (
        'min_depth_m 50.0 must not exceed max_depth_m 20.0')
    assert check_parameters({'abort_action': 'dive'}) == (
        "parameter abort_action: must be one of 'surface', 'surface_now', got 'dive'")
    assert check_parameters({'supervised_sensors': ['pressure', 'sonar']}) == (
        "parameter supervised_sensors: element 1 must be one of 'pressure', 'compass', "
        "'gyro', 'inclinometer', 'dvl', got 'sonar'")
    with pytest.raises(ValueError, match='max_depth'):
        RuntimeConfig.from_parameters({'max_depth': 0.5})


def test_run_time_changes_are_checked_then_applied():
    rt = runtime()
    assert rt.check_change({'max_depth': 50.0}).startswith(
        'parameter max_depth_m cannot change at run time')
    assert rt.check_change({'check_period': 1.5}).startswith('check_period_s 1.5 must be')
    assert rt.check_change({'abort_pitch': 0.0}).startswith('parameter abort_pitch_rad = 0.0 rad')
    assert rt.check_change({'check_period': 0.5, 'sync_slop': 0.0}) is None
    rt.apply({'check_period': 0.5, 'sync_slop': 0.0, 'escalation_time': 3.0})
    assert (rt.check_period_ns, rt.sync.slop_ns) == (500_000_000, 0)
    assert rt.supervisor.envelope.escalation_time == 3.0
    with pytest.raises(ValueError, match='cannot change at run time'):
        rt.apply({'lockstep': True})
    assert RUNTIME_SETTABLE <= set(PARAMETERS)


def test_an_abort_plan_changed_during_the_abort_goes_on_from_the_depth_reached():
    rt = runtime()
    fly(rt, range(0, 10))
    rt.abort(10 * STEP)                         # at 0.9 s, from 10 m
    out = fly(rt, range(10, 20))                # 1 s of the ramp: 10 - 0.1736 m
    plan = AbortPlan()
    reached = 10.0 - plan.climb_rate * 1.0
    assert out.setpoints[-1].depth == pytest.approx(reached)
    rt.apply({'abort_pitch': 20 * DEG, 'abort_speed': 2.0})
    out = fly(rt, range(20, 25))
    faster = AbortPlan('surface', 2.0, 20 * DEG)
    assert [s.speed for s in out.setpoints] == [2.0] * 5
    assert [s.depth for s in out.setpoints] == pytest.approx(
        [reached - faster.climb_rate * 0.1 * i for i in range(1, 6)])
    rt.apply({'abort_action': 'surface_now'})
    assert fly(rt, range(25, 26)).setpoints[0].depth == 0.0


def test_the_runtime_imports_no_ros():
    code = ('import sys, utm_auv_control.mission_runtime; '
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'utm_auv_msgs', 'std_msgs', 'sensor_msgs')))")
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=60)
    assert (r.returncode, r.stdout.strip()) == (0, '[]'), r.stderr


def test_mission_yaml_matches_declared_defaults():
    from utm_auv_control.mission_node import PARAMETERS as NODE
    doc = yaml.safe_load((ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/config/'
                                 'mission.yaml').read_text())
    params = doc['/**/mission']['ros__parameters']
    assert list(params) == [spec.ros_name for spec in NODE.values()]
    for spec in NODE.values():
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        value = params[spec.ros_name]
        assert value == default and type(value) is type(default), spec.ros_name


# ------------------------------------------------------------------ the node adapter
def test_the_node_publishes_and_logs_what_the_runtime_returns(tmp_path):
    """MissionNode with logging on (rclpy refuses a logging call site whose severity
    changes): leg info, an implausible-sample warning, the abort error; the setpoints,
    status, stage and diagnostics as messages; a run-time set checked, then applied."""
    import os
    import rclpy
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    from ros_helpers import fresh_domain_id
    from sensor_msgs.msg import FluidPressure
    from std_srvs.srv import Trigger
    from utm_auv_control.mission_node import MissionNode
    from utm_auv_msgs.msg import CompassHeading, DvlVelocity
    mission = tmp_path / 'cruise.yaml'
    mission.write_text(CRUISE)
    saved = os.environ.get('ROS_DOMAIN_ID')
    domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = MissionNode(context=context, parameter_overrides=[
            Parameter('mission_file', value=str(mission)), Parameter('run_id', value='r1')])
        node.get_logger().set_level(LoggingSeverity.DEBUG)
        log = []
        for attr in ('status_pub', 'stage_pub', 'diag_pub'):
            getattr(node, attr).publish = lambda m, kind=attr[:-4]: log.append((kind, m))
        for name, pub in node.setpoint_pubs.items():
            pub.publish = lambda m, kind=name: log.append((kind, m))
        cbs = {s.topic_name.lstrip('/'): (lambda m, cb=s.utm_source_callback: cb(m, None))
               for s in node.subscriptions}

        def stamped(msg, k):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * STEP, 1_000_000_000)
            return msg
        for k in range(3):
            dvl = stamped(DvlVelocity(bottom_lock=True, altitude=40.0), k)
            dvl.velocity.x = 1e6 if k == 2 else 1.5          # implausible: a warning
            cbs['sensors/dvl'](dvl)
            cbs['sensors/compass'](stamped(CompassHeading(heading=0.0), k))
            cbs['sensors/pressure'](stamped(FluidPressure(
                fluid_pressure=P_ATM + RHO_G * 10.0), k))
        assert node.set_parameters([Parameter('abort_pitch_rad', value=0.2)])[0].successful
        assert node.runtime.abort_plan.abort_pitch == 0.2
        refused = node.set_parameters([Parameter('max_depth_m', value=50.0)])[0]
        assert not refused.successful and 'read-only' in refused.reason
        refused = node.set_parameters([Parameter('check_period_s', value=1.5)])[0]
        assert not refused.successful and refused.reason.startswith('check_period_s 1.5')
        response = node._on_abort_request(Trigger.Request(), Trigger.Response())
        assert (response.success, response.message) == (True, 'aborted at 0.20 s')
        node.on_loop()
        assert node.describe_parameter('max_depth_m').floating_point_range[0].from_value == 1.0
        assert node.describe_parameter('max_depth_m').read_only
        assert not node.describe_parameter('abort_pitch_rad').read_only
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        if saved is None:
            os.environ.pop('ROS_DOMAIN_ID', None)
        else:
            os.environ['ROS_DOMAIN_ID'] = saved
    kinds = [kind for kind, _ in log]
    assert kinds[:4] == ['speed', 'heading', 'depth', 'status']
    status = [m for kind, m in log if kind == 'status']
    assert status[-1].state_name == 'aborted' and status[-1].run_id == 'r1'
    assert status[-1].header.stamp.nanosec == 2 * STEP
    assert [m.data for kind, m in log if kind == 'stage'] == [1]
    diag = [m.status[0] for kind, m in log if kind == 'diag']
    assert diag[0].name == 'mission: supervisor' and diag[0].level == b'\x02'
    assert 'rejected: supervisor: dvl velocity' in diag[0].message
