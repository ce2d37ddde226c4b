"""The safety core without ROS: loop watchdogs (stale and frozen inputs, recovery),
node health levels, the supervisor's envelope checks, the abort plan's setpoints and the
plant's command watchdog."""
import math

import pytest

from utm_auv_control.health import ERROR, OK, WARN, Health
from utm_auv_control.supervisor import AbortPlan, Envelope, Reading, Supervisor
from utm_auv_control.watchdog import InputWatchdog, LoopGuard
from utm_auv_sim.faults import Fault, FaultInjector
from utm_auv_sim.plant import InitialConditions, Plant
from utm_auv_sim.vehicle_model import NpsAuv2Model

DEG = math.pi / 180


# ----------------------------------------------------------------------- watchdog
def test_watchdog_waits_for_the_first_sample_then_times_out_each_input():
    wd = InputWatchdog({'a': 1.0, 'b': 0.5})
    assert wd.stale(100.0) == ()                 # nothing heard yet: waiting, not failed
    wd.feed('a', 10.0)
    assert wd.stale(10.4) == ()
    assert wd.stale(10.6) == ('b',)              # b never came: counted from the start
    wd.feed('b', 10.6)
    assert wd.stale(11.0) == ()
    assert wd.stale(11.01) == ('a',)
    assert wd.ages(11.5) == pytest.approx({'a': 1.5, 'b': 0.9})


def test_watchdog_frozen_value_is_stale_a_changing_one_is_not():
    wd = InputWatchdog({'x': 1.0}, frozen_timeout=2.0)
    for k in range(31):                          # 3 s of identical samples at 10 Hz
        wd.feed('x', k * 0.1, (1.0, 2.0))
        if k * 0.1 <= 2.0 + 1e-9:
            assert wd.stale(k * 0.1) == (), k
    assert wd.frozen('x', 3.0) and wd.stale(3.0) == ('x',)
    assert wd.ages(3.0)['x'] == pytest.approx(3.0)   # since the value last changed
    wd.feed('x', 3.1, (1.0, 2.0001))
    assert wd.stale(3.1) == ()
    off = InputWatchdog({'x': 1.0}, frozen_timeout=0.0)
    for k in range(50):
        off.feed('x', k * 0.1, 5.0)
    assert off.stale(4.9) == ()


def test_watchdog_rejects_bad_timeouts_and_unknown_inputs():
    for bad in (0.0, -1.0, math.nan, math.inf, True, '1'):
        with pytest.raises(ValueError, match='timeout'):
            InputWatchdog({'a': bad})
    with pytest.raises(ValueError, match='frozen_timeout'):
        InputWatchdog({'a': 1.0}, frozen_timeout=-1.0)
    with pytest.raises(KeyError, match='unknown watchdog input'):
        InputWatchdog({'a': 1.0}).feed('b', 0.0)


def test_loop_guard_trips_once_recovers_once_and_never_flips_back_in_time():
    g = LoopGuard(('pressure', 'gyro'), 1.0, -5 * DEG, 20 * DEG)
    g.feed('pressure', 0.0)
    g.feed('gyro', 0.0)
    assert not g.evaluate(0.5).safe
    d = g.evaluate(1.2)
    assert d.safe and d.transition == 'tripped' and d.stale == ('pressure', 'gyro')
    assert 'pressure (last valid sample 1.20 s ago, timeout 1 s)' in d.reason
    assert g.evaluate(1.3).transition is None and g.trips == 1
    # An evaluation with an older time (a sample stamped earlier) counts as the latest.
    assert g.evaluate(0.9).safe
    g.feed('pressure', 1.4)
    assert g.evaluate(1.4).stale == ('gyro',)
    g.feed('gyro', 1.5)
    d = g.evaluate(1.5)
    assert not d.safe and d.transition == 'recovered' and d.reason == ''


def test_loop_guard_safe_output_must_be_within_the_output_limit():
    with pytest.raises(ValueError, match='safe output'):
        LoopGuard(('a',), 1.0, 25 * DEG, 20 * DEG)
    with pytest.raises(ValueError, match='safe output'):
        LoopGuard(('a',), 1.0, math.nan)
    with pytest.raises(ValueError, match='at least one input'):
        LoopGuard((), 1.0, 0.0)


# ------------------------------------------------------------------------- health
def test_health_levels_and_messages():
    h = Health(saturation_warn_time=5.0)
    assert h.report(0.0)[:2] == (OK, 'OK')
    h.saturation(10.0, True)
    assert h.report(14.0)[0] == OK
    level, message, values = h.report(15.5)
    assert level == WARN and 'output saturated for 5.5 s' in message
    assert values['saturated_for_s'] == 5.5
    h.saturation(16.0, False)
    h.update_time(0.25, 0.1)
    level, message, values = h.report(17.0)
    assert level == WARN and '1 loop overruns (worst update 250.0 ms)' in message
    assert h.report(17.1)[0] == OK                   # overruns are counted per report
    h.reject('input pitch must be finite, got nan')
    level, message, _ = h.report(18.0)
    assert level == WARN and 'pitch must be finite' in message
    h.stale_reason = 'stale input: pressure'
    assert h.report(19.0)[:2] == (ERROR, 'safe output: stale input: pressure')


# --------------------------------------------------------------------- supervisor
def fed(sup, t, names=('pressure', 'compass', 'gyro', 'inclinometer', 'dvl')):
    for n in names:
        sup.feed(n, t, (t,))      # changing values: not frozen


@pytest.mark.parametrize('reading,limit,text', [
    (Reading(depth=100.5), 'max_depth', 'depth 100.50 m exceeds max_depth 100 m'),
    (Reading(altitude=1.5), 'min_altitude', 'altitude 1.50 m below min_altitude 2 m'),
    (Reading(pitch=-31 * DEG), 'max_pitch', 'pitch -31.0 deg beyond max_pitch 30 deg'),
    (Reading(roll=31 * DEG), 'max_roll', 'roll 31.0 deg beyond max_roll 30 deg'),
    (Reading(mission_time=3601.0), 'max_mission_time', 'mission time 3601.0 s exceeds'),
])
def test_supervisor_envelope_violations_name_the_limit_and_value(reading, limit, text):
    sup = Supervisor()
    sup.begin(0.0)
    fed(sup, 1.0)
    v = sup.check(1.0, reading)
    assert v is not None and v.limit == limit and text in v.reason


def test_supervisor_inside_the_envelope_and_unknown_values_pass():
    sup = Supervisor()
    sup.begin(0.0)
    fed(sup, 1.0)
    assert sup.check(1.0, Reading(depth=99.9, altitude=2.1, pitch=29 * DEG, roll=-29 * DEG,
                                  mission_time=3599.0, speed=1.0)) is None
    assert sup.check(1.0, Reading(depth=math.nan, altitude=None)) is None


def test_supervisor_sensor_age_and_frozen_sensor():
    sup = Supervisor(Envelope(max_sensor_age=2.0), sensors=('pressure', 'gyro'))
    sup.begin(0.0)
    for k in range(40):
        t = k * 0.1
        sup.feed('pressure', t, (1.0 + t,))
        sup.feed('gyro', t, (0.0, 0.0, 0.0))       # frozen from the start
        v = sup.check(t, Reading())
        if t <= 2.0 + 1e-9:
            assert v is None, t
        else:
            assert v.limit == 'max_sensor_age' and 'gyro frozen' in v.reason
            break
    sup = Supervisor(sensors=('pressure',))
    sup.begin(0.0)
    sup.feed('pressure', 0.5, (1.0,))
    assert sup.check(2.5, Reading()) is None
    v = sup.check(2.6, Reading())
    assert 'no valid pressure sample for 2.10 s' in v.reason
    with pytest.raises(ValueError, match='unknown'):
        Supervisor(sensors=('sonar',))


def test_supervisor_min_speed_and_propeller_following():
    sup = Supervisor(sensors=())
    sup.begin(0.0)
    assert sup.check(0.0, Reading(speed=0.2)) is None
    assert sup.check(5.0, Reading(speed=0.2)) is None
    assert sup.check(5.1, Reading(speed=0.2)).limit == 'min_speed'
    assert sup.check(5.2, Reading(speed=0.5)) is None            # the streak restarts
    sup = Supervisor(sensors=())
    n_cmd = 157.08
    assert sup.check(0.0, Reading(propeller=0.7 * n_cmd, propeller_command=n_cmd)) is None
    assert sup.check(0.0, Reading(propeller=0.0, propeller_command=n_cmd)) is None
    assert sup.check(3.0, Reading(propeller=0.0, propeller_command=n_cmd)) is None
    v = sup.check(3.1, Reading(propeller=0.0, propeller_command=n_cmd))
    assert v.limit == 'propeller_tolerance' and 'commanded 1500 rpm' in v.reason


def test_envelope_values_are_validated():
    for field in ('max_depth', 'max_pitch', 'max_sensor_age', 'propeller_time'):
        for bad in (0.0, -1.0, math.nan, math.inf, True):
            with pytest.raises(ValueError, match=field):
                Envelope(**{field: bad})
    assert Envelope(min_speed=0.0, frozen_timeout=0.0, propeller_tolerance=0.0)
    with pytest.raises(ValueError, match='max_pitch'):
        Envelope(max_pitch=2.0)


def test_abort_plan_ramps_to_the_surface_at_the_safe_pitch():
    plan = AbortPlan('surface', abort_speed=1.0, abort_pitch=10 * DEG)
    rate = math.sin(10 * DEG)
    assert plan.setpoints(100.0, 100.0, 20.0, 0.3) == (1.0, 0.3, 20.0)
    assert plan.setpoints(110.0, 100.0, 20.0, 0.3)[2] == pytest.approx(20.0 - 10 * rate)
    assert plan.setpoints(500.0, 100.0, 20.0, 0.3)[2] == 0.0
    assert plan.setpoints(110.0, 100.0, None, 0.3)[2] == 0.0          # depth unknown
    assert AbortPlan('surface_now').setpoints(110.0, 100.0, 20.0, 0.0)[2] == 0.0
    for kwargs in ({'action': 'dive'}, {'abort_speed': 4.0}, {'abort_pitch': 0.0},
                   {'abort_pitch': 1.0}):
        with pytest.raises(ValueError):
            AbortPlan(**kwargs)


# ------------------------------------------------------------ plant command watchdog
def plant(**kw):
    return Plant(NpsAuv2Model(), InitialConditions(), 10_000_000, **kw)


def test_plant_applies_safe_values_when_commands_stop_and_recovers():
    p = plant(command_timeout=2.0)
    for _ in range(500):                       # no command yet: waiting, not failed
        assert p.check_commands() == []
        p.step()
    p.set_command('rudder', 5 * DEG)
    p.set_command('propeller', 120.0)
    p.set_command('stern_plane', 2 * DEG)
    lost = []
    for k in range(1, 400):
        if k <= 150:
            p.set_command('propeller', 120.0)  # the propeller's keep coming for 1.5 s
        lost += [(k, c) for c in p.check_commands()]
        p.step()
    # Steps of 10 ms: lost at the first check more than 2 s after the last command.
    assert lost == [(202, 'rudder'), (202, 'stern_plane'), (351, 'propeller')]
    assert p.command == {'rudder': 0.0, 'stern_plane': 0.0, 'bow_planes': 0.0,
                         'propeller': 0.0}
    assert p.commands_lost == {'rudder', 'stern_plane', 'propeller'}
    p.set_command('rudder', 3 * DEG)
    assert 'rudder' not in p.commands_lost and p.command['rudder'] == 3 * DEG
    assert p.commands_lost_count['rudder'] == 1


def test_plant_watchdog_off_by_default_and_safe_values_checked():
    p = plant()
    p.set_command('rudder', 5 * DEG)
    for _ in range(1000):
        assert p.check_commands() == []
        p.step()
    assert p.command['rudder'] == 5 * DEG
    with pytest.raises(ValueError, match='safe_commands'):
        plant(command_timeout=1.0, safe_commands={'rudder': 1.0})
    with pytest.raises(ValueError, match='command_timeout'):
        plant(command_timeout=-1.0)


def test_plant_actuator_faults_act_between_command_and_fin():
    stuck = FaultInjector([Fault('fin_stuck', 'rudder', 1.0, math.inf, 10 * DEG)],
                          fin_time_constant=NpsAuv2Model().params.actuator_time_constant)
    p = plant(faults=stuck)
    p.set_command('rudder', -15 * DEG)
    for _ in range(300):
        p.step()
    assert math.degrees(p.state[12]) == pytest.approx(10.0, abs=0.01)   # held at 10 deg
    loss = FaultInjector([Fault('propeller_loss', 'propeller', 0.0, math.inf, 1.0)])
    p = plant(faults=loss)
    for _ in range(500):
        p.step()
    assert abs(p.state[16]) < 1.0            # shaft spun down from ~83 rad/s


# ------------------------------------------------------- escalation of the abort
def aborted_supervisor(**envelope):
    sup = Supervisor(Envelope(**envelope), sensors=('pressure', 'inclinometer'))
    sup.begin(0.0)
    assert sup.watch_abort(0.0, Reading(pitch=40 * DEG)) is None     # not aborted yet
    change = sup.abort(10.0)
    assert (change.stage, change.reason) == (1, 'stage 1 (abort)')
    assert sup.abort(11.0) is None                                    # once
    return sup


def test_attitude_beyond_the_envelope_escalation_time_into_a_stage_escalates():
    sup = aborted_supervisor()
    changes = []
    for k in range(0, 400):
        t = 10.0 + 0.1 * k
        sup.feed('pressure', t, (t,))
        sup.feed('inclinometer', t, (t,))
        # Beyond 30 deg at the abort, back within, then beyond again at t = 25 s.
        pitch = (-31 if t < 11 else 10 if t < 25 else 31) * DEG
        c = sup.watch_abort(t, Reading(depth=20.0 - 0.1 * k, pitch=pitch, roll=0.0))
        if c is not None:
            changes.append((round(t, 3), c))
    # Stage 2 at the first sample beyond the envelope 10 s or more into stage 1 (t = 25),
    # stage 3 10 s into stage 2 with the pitch still beyond; nothing after stage 3.
    assert [(t, c.stage) for t, c in changes] == [(25.0, 2), (35.0, 3)]
    assert changes[0][1].reason == ('stage 2 (abort gains): pitch 31.0 deg beyond max_pitch '
                                    '30 deg 15.0 s into stage 1 (escalation_time 10 s)')
    assert changes[1][1].reason.startswith('stage 3 (safe actuators): pitch 31.0 deg')
    assert sup.stage == 3


def test_sinking_for_escalation_time_escalates_a_short_dip_does_not():
    sup = aborted_supervisor(sink_margin=1.0, escalation_time=10.0)
    changes = []
    for k in range(0, 700):
        t = 10.0 + 0.1 * k
        sup.feed('pressure', t, (t,))
        sup.feed('inclinometer', t, (t,))
        # Rising 0.1 m/s; from t = 20 s a 1.5 m dip for 9.9 s (more than 1 m below the
        # shallowest for 4.9 s: tolerated); from t = 40 s (17 m) sinking 0.2 m/s, more
        # than 1 m below the shallowest from t = 45.1 s.
        z = 20.0 - 0.1 * (t - 10.0)
        if 20.0 <= t < 29.9:
            z += 1.5
        elif t >= 40.0:
            z = 17.0 + 0.2 * (t - 40.0)
        c = sup.watch_abort(t, Reading(depth=z, pitch=0.0, roll=0.0))
        if c is not None:
            changes.append((round(t, 3), c))
    assert changes[0][0] == pytest.approx(55.1) and changes[0][1].stage == 2
    assert 'depth 20.02 m, more than sink_margin 1 m below the shallowest 17.00 m of ' \
        'stage 1 for 10.0 s' in changes[0][1].reason
    # In stage 2 the shallowest is the depth at its start (20.02 m): more than 1 m deeper
    # from t = 60.2 s, 10 s later (at the first sample not before: rounding) stage 3.
    assert changes[1][0] == pytest.approx(70.25, abs=0.05 + 1e-9) and changes[1][1].stage == 3
    assert len(changes) == 2


def test_stale_readings_do_not_escalate():
    sup = aborted_supervisor()
    sup.feed('pressure', 10.0, (1.0,))
    sup.feed('inclinometer', 10.0, (1.0,))
    # The last readings were deep and pitched, but 2 s old or more: not counted.
    for k in range(300):
        t = 12.1 + 0.1 * k
        assert sup.watch_abort(t, Reading(depth=50.0 + k, pitch=40 * DEG, roll=0.0)) is None
    assert sup.stage == 1


def test_abort_parameters_and_loop_stage():
    from utm_auv_control.depth_controller import DepthController
    from utm_auv_control.heading_controller import HeadingController
    from utm_auv_control.supervisor import LoopStage, abort_parameters
    wild = DepthController(kp=10.0, ki=10.0, k_theta=100.0, k_q=1000.0,
                           max_pitch=45 * DEG, max_stern_plane=10 * DEG)
    p = abort_parameters(wild.parameters, DepthController.ABORT_GAINS)
    assert (p['kp'], p['ki'], p['k_theta'], p['k_q']) == (0.1, 0.0, 2.0, 2.0)
    assert p['max_pitch'] == pytest.approx(15 * DEG)                  # the lower one
    assert p['max_stern_plane'] == 10 * DEG                           # not an abort gain
    tight = DepthController(max_pitch=5 * DEG)
    assert abort_parameters(tight.parameters, DepthController.ABORT_GAINS)['max_pitch'] \
        == pytest.approx(5 * DEG)
    stage = LoopStage(wild, -5 * DEG)
    assert stage.controller is wild and stage.fixed_output is None
    assert not stage.set_stage(1) and stage.controller is wild
    assert stage.set_stage(2)
    abort = stage.controller
    assert type(abort) is DepthController and abort.parameters == p
    # The abort controller: 1 m too shallow -> pitch command -0.1 rad, not -45 deg.
    out = abort.update(0.0, 11.0, 10.0, 0.0, 0.0)
    assert out.inner_setpoint == pytest.approx(-0.1)
    assert out.output == pytest.approx(10 * DEG)              # 0.2 rad, clipped to the limit
    assert not stage.set_stage(3) and stage.controller is abort
    assert stage.fixed_output == -5 * DEG
    wild.update(0.0, 20.0, 10.0, 0.0, 0.0)
    wild.update(0.1, 20.0, 10.0, 0.0, 0.0)
    assert stage.set_stage(0) and stage.controller is wild and stage.fixed_output is None
    assert wild.update(0.2, 20.0, 10.0, 0.0, 0.0).integral == 0.0     # reset on return
    with pytest.raises(ValueError, match='unknown stage'):
        stage.set_stage(4)
    with pytest.raises(ValueError, match='stage-3 output'):
        LoopStage(HeadingController(), math.nan)
    assert HeadingController.ABORT_GAINS == {'law': 'pid', 'kp': 1.0, 'ki': 0.0, 'kd': 10.0}


def test_escalation_envelope_values_are_validated():
    for field in ('escalation_time', 'sink_margin'):
        for bad in (0.0, -1.0, math.nan, True):
            with pytest.raises(ValueError, match=field):
                Envelope(**{field: bad})
