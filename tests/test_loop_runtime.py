"""The control loop runtime (utm_auv_control/loop_runtime.py) driven directly with
numbers, without ROS: decimation, the watchdog's trip and recovery, the safe output and
the output limit, the primary-missing tick, the released loop, the safety stages,
implausible samples, setpoints by stamp (newest <= t, or exact in lockstep), parameter
sets and restarts. The node-level tests (test_safe_semantics.py, test_bad_input.py, ...)
check the same rules through the ROS shell."""
from __future__ import annotations

import math

import pytest

from utm_auv_control.depth_controller import DepthController
from utm_auv_control.heading_controller import HeadingController
from utm_auv_control.loop_runtime import (FIXED, HELD, NEUTRAL, SAFE, UPDATE, DepthLoop,
                                          HeadingLoop, LoopRuntime, SpeedLoop)
from utm_auv_control.loop_runtime import DVL_DROPOUT
from utm_auv_control.speed_controller import SpeedController
from utm_auv_control.supervisor import abort_parameters

DEG = math.pi / 180
RPM = 2 * math.pi / 60
MS = 1_000_000                  # ns
S = 1_000_000_000               # ns
P_ATM, RHO_G = 101325.0, 1025.0 * 9.81


def instant(rt, t_ns, k=0, now_ns=None, **values):
    """The samples of one instant for the loop of ``rt`` (small changes with k: nothing
    frozen), arriving at now_ns (default t_ns); returns the outputs."""
    now = t_ns if now_ns is None else now_ns
    out = []
    if rt.name == 'speed':
        out += rt.sample('dvl', t_ns, values.get('dvl', (1.0 + 1e-4 * k, 0.0, 0.0)), now)
    elif rt.name == 'heading':
        out += rt.sample('gyro', t_ns, values.get('gyro', (0.0, 0.0, 1e-5 * k)), now)
        out += rt.sample('compass', t_ns, values.get('compass', 1e-4 * k), now)
    else:
        out += rt.sample('gyro', t_ns, values.get('gyro', (0.0, 1e-5 * k, 0.0)), now)
        out += rt.sample('inclinometer', t_ns, values.get('inclinometer', (1e-4 * k, 0.0)), now)
        out += rt.sample('pressure', t_ns, values.get('pressure', P_ATM + RHO_G * 10.0), now)
    return out


def commands(outputs):
    return [o.command for o in outputs if o.command is not None]


def kinds(outputs):
    return [o.kind for o in outputs if o.command is not None]


def events(outputs, kind=None):
    return [e for o in outputs for e in o.events if kind is None or e.kind == kind]


# ------------------------------------------------------------------ construction
def test_for_loop_builds_each_loop_from_the_node_parameter_specs():
    for name, cls in (('speed', SpeedLoop), ('heading', HeadingLoop), ('depth', DepthLoop)):
        rt = LoopRuntime.for_loop(name)
        assert type(rt) is cls and rt.name == name and not rt.lockstep
        specs = cls.parameter_specs()
        assert set(rt.parameters) == set(specs)
        assert all(rt.parameters[n] == s.default for n, s in specs.items())
    rt = LoopRuntime.for_loop('depth', {'kp': 0.2, 'safe_output': -0.1}, lockstep=True)
    assert rt.lockstep and rt.controller.parameters['kp'] == 0.2
    assert rt.guard.safe_output == -0.1 and rt.node_values['lockstep'] is True


@pytest.mark.parametrize('name, params, why', [
    ('depth', {'safe_output': 0.1}, 'would dive while the depth inputs'),
    ('speed', {'safe_output': -10.0}, 'would drive astern'),
    ('heading', {'control_period': 0.6}, 'control_period_s 0.6 must be at most half'),
    ('heading', {'kp': -1.0}, 'parameter kp_rad_per_rad = -1.0 rad/rad is out of range'),
    ('heading', {'kpp': 1.0}, "unknown parameter 'kpp'"),
    ('speed', {'lockstep': 1}, 'lockstep: must be true or false'),
    ('heading', {'safe_output': 0.5}, 'safe output must be a finite number within +-0.349'),
    ('rudder', {}, "unknown loop 'rudder'"),
])
def test_for_loop_refuses_what_a_node_refuses_at_start(name, params, why):
    with pytest.raises(ValueError) as err:
        LoopRuntime.for_loop(name, params)
    assert why in str(err.value), str(err.value)


# --------------------------------------------------------------------- decimation
def test_one_output_per_primary_sample_decimated_to_the_control_period():
    rt = LoopRuntime.for_loop('speed')              # control_period 0.2 s, DVL at 10 Hz
    assert instant(rt, 100 * MS) == []              # no setpoint yet: nothing to send
    rt.setpoint(0, 1.0, True, 100 * MS)
    outs = [o for k in range(2, 9) for o in instant(rt, k * 100 * MS, k)]
    assert [o.stamp_ns for o in outs] == [k * 100 * MS for k in range(2, 9)]
    assert kinds(outs) == [UPDATE, HELD, UPDATE, HELD, UPDATE, HELD, UPDATE]
    cmds = commands(outs)
    assert cmds[1] == cmds[0] and cmds[3] == cmds[2] and cmds[0] != cmds[2]
    # The updates are those of the controller on the decimated samples.
    c = SpeedController()
    assert cmds[::2] == pytest.approx([c.update(k * 0.1, 1.0, 1.0 + 1e-4 * k).output
                                       for k in (2, 4, 6, 8)])
    assert [o.state is not None for o in outs] == [True, False] * 3 + [True]
    assert rt.updates == 4
    # Without a gyro sample of its stamp the heading loop is not updated (the last
    # output again), a later gyro sample proving none will come.
    rt = LoopRuntime.for_loop('heading', {'sync_slop': 0.0})
    rt.setpoint(0, 0.1, True, 0)
    first = instant(rt, 1 * S)
    assert commands(first) == pytest.approx([-0.15])
    assert rt.sample('compass', 1 * S + 100 * MS, 0.0, 1 * S + 100 * MS) == []   # waits
    out = rt.sample('gyro', 1 * S + 200 * MS, (0.0, 0.0, 0.0), 1 * S + 200 * MS)
    assert kinds(out) == [HELD] and commands(out) == commands(first)
    assert events(out, 'skipped')[0].reason.startswith('no gyro sample within sync_slop')


# ----------------------------------------------------------- watchdog: trip, recovery
def test_trip_after_input_timeout_safe_output_once_per_period_then_recovery_with_reset():
    rt = LoopRuntime.for_loop('speed')              # input_timeout 1 s, period 0.2 s
    rt.setpoint(0, 1.5, True, 0)
    for k in range(1, 11):                          # DVL until t = 1.0 s
        last = instant(rt, k * 100 * MS, k)
    assert kinds(last) == [HELD] and rt.guard.trips == 0
    # The DVL stops: the clock tick, every 10 ms, sends the safe output once per control
    # period once the DVL is older than input_timeout (at 2.2 s: the tick schedule set
    # at 1.0 s, 1.2 s, ...; at 2.0 s it is exactly 1 s old, not yet stale).
    ticks = [rt.tick(t) for t in range(1 * S, 2900 * MS + 1, 10 * MS)]
    sent = [o for o in ticks if o is not None]
    assert [o.stamp_ns for o in sent] == [2200 * MS, 2400 * MS, 2600 * MS, 2800 * MS]
    assert all(o.kind == SAFE and o.command == pytest.approx(1000 * RPM) for o in sent)
    assert all(not o.state.active and math.isnan(o.state.setpoint) for o in sent)
    tripped = events(sent, 'tripped')
    assert len(tripped) == 1 and rt.guard.trips == 1
    assert tripped[0].reason == 'stale input: dvl (last valid sample 1.20 s ago, timeout 1 s)'
    assert tripped[0].level == 'error'
    [report] = sent[0].reports                      # the diagnostics of the trip: ERROR
    assert report.level == 2 and report.message.startswith('safe output: stale input: dvl')
    assert report.values['safe_output_trips'] == 1
    # A DVL sample again: recovered, controller reset (integral 0), updated at once.
    out = instant(rt, 3 * S, 30, now_ns=3 * S)
    assert [e.kind for e in events(out)] == ['recovered']
    assert kinds(out) == [UPDATE] and out[0].state.integral == 0.0
    assert out[0].command == pytest.approx(SpeedController().update(3.0, 1.5, 1.003).output)
    assert out[0].reports[0].level == 0


def test_a_stale_secondary_gives_the_safe_output_on_each_primary_sample():
    rt = LoopRuntime.for_loop('heading', {'input_timeout': 0.5})
    rt.setpoint(0, 0.1, True, 0)
    first = instant(rt, 100 * MS)
    # The gyro goes on at 10 rad/s (implausible: it feeds no watchdog): the last output
    # for its samples, then, once it is older than input_timeout, the safe output.
    out = [o for k in range(2, 10)
           for o in instant(rt, k * 100 * MS, k, now_ns=k * 100 * MS + 10 * MS,
                            gyro=(0.0, 0.0, 10.0))]
    assert kinds(out) == [HELD] * 4 + [SAFE] * 4
    assert commands(out) == commands(first) * 4 + [0.0] * 4
    sent = [o for o in out if o.command is not None]
    assert sent[4].stamp_ns == 600 * MS          # the command: the sample's stamp,
    assert sent[4].state.stamp_ns == 610 * MS    # the state: the clock
    assert len(events(out, 'implausible')) == 1
    assert 'gyro (last valid sample 0.51 s ago' in events(out, 'tripped')[0].reason


def test_a_paired_input_that_stops_gives_the_safe_output_from_the_clock_tick():
    """The gyro stops altogether: the compass samples wait in the pairing for their gyro
    partner, so no sample gives a command; the clock tick notices that commands have
    stopped and flies the safe output once per control period while the gyro is stale
    (before this rule only the plant's command watchdog reacted, after 2 s)."""
    rt = LoopRuntime.for_loop('heading', {'input_timeout': 1.0})
    rt.setpoint(0, 0.1, True, 0)
    sent = [o for k in range(0, 11) for o in instant(rt, k * 100 * MS, k)]
    assert kinds(sent)[-1] == UPDATE
    ticks = []
    for k in range(11, 40):                      # compass only, from t = 1.1 s
        t = k * 100 * MS
        assert commands(rt.sample('compass', t, 1e-4 * k, t)) == []
        ticks.append(rt.tick(t))
    safe = [o for o in ticks if o is not None and o.command is not None]
    assert safe and all(o.kind == SAFE and o.command == 0.0 for o in safe)
    # First safe output once the gyro (last sample at 1.0 s) is older than 1 s.
    assert safe[0].stamp_ns == 2100 * MS
    gaps = {b.stamp_ns - a.stamp_ns for a, b in zip(safe, safe[1:])}
    period = int(rt.controller.parameters['control_period'] * S)
    assert gaps <= {period, period + 100 * MS}
    assert 'gyro' in [e for o in ticks if o for e in o.events if e.kind == 'tripped'][0].reason


def test_the_safe_output_stays_within_a_lowered_output_limit():
    rt = LoopRuntime.for_loop('depth')             # safe_output -5 deg, max_stern_plane 20
    why = rt.check_parameters({'max_stern_plane': 0.05})
    assert why == ('max_stern_plane_rad: safe_output_rad -0.08726646259971647 would be '
                   'beyond the output limit +-0.05 (lower safe_output_rad first)')
    with pytest.raises(ValueError, match='lower safe_output_rad first'):
        rt.set_parameters({'max_stern_plane': 0.05})
    assert rt.output_limit() == pytest.approx(20 * DEG)       # nothing changed
    rt.set_parameters({'safe_output': -0.04, 'max_stern_plane': 0.05})
    assert rt.output_limit() == 0.05 and rt.guard.safe_output == -0.04
    instant(rt, 100 * MS)
    out = rt.tick(2 * S)                            # every input stale
    assert out.kind == SAFE and out.command == -0.04 and abs(out.command) <= 0.05


# -------------------------------------------------------------------- released loop
def test_a_released_loop_sends_neutral_and_resumes_with_a_fresh_controller():
    rt = LoopRuntime.for_loop('depth')
    rt.setpoint(0, 10.2, True, 0)                   # within the integral band (0.3 m)
    engaged = [o for k in range(1, 4) for o in instant(rt, k * 100 * MS, k)]
    assert kinds(engaged) == [UPDATE] * 3 and engaged[-1].state.integral != 0.0
    rt.setpoint(350 * MS, 10.2, False, 350 * MS)
    out = [o for k in range(4, 8) for o in instant(rt, k * 100 * MS, k)]
    assert commands(out) == [0.0] * 4 and kinds(out) == [NEUTRAL] * 4
    assert all(not o.state.active and o.state.setpoint == 10.2 for o in out)
    assert [e.text for e in events(out)] == ['depth loop released at 0.400 s: neutral output 0']
    rt.setpoint(750 * MS, 10.2, True, 750 * MS)
    again = instant(rt, 800 * MS, 1)                # the inputs of the first sample again
    assert [e.kind for e in events(again)] == ['enabled']
    assert again[0].kind == UPDATE and again[0].state.integral == 0.0
    assert again[0].command == engaged[0].command
    # A stale input still gives the safe output, also when released.
    rt.setpoint(850 * MS, 10.2, False, 850 * MS)
    assert rt.tick(3 * S).command == pytest.approx(-5 * DEG)


# --------------------------------------------------------------------- safety stages
def test_stage_2_abort_gains_stage_3_fixed_output_also_for_the_watchdog():
    wild = dict(kp=10.0, ki=10.0, k_theta=100.0, k_q=1000.0, max_pitch=45 * DEG)
    rt = LoopRuntime.for_loop('depth', wild)
    rt.setpoint(0, 11.0, True, 0)
    assert commands(instant(rt, 100 * MS, 1)) == [20 * DEG]      # saturated
    [ev] = rt.set_stage(2)
    assert ev.text == ('depth loop: safety stage 2 (abort gains): abort gains kp 0.1, ki 0, '
                       'max_pitch 0.261799, k_theta 2, k_q 2, law pid')
    out = instant(rt, 200 * MS, 2)
    expected = DepthController(**abort_parameters(DepthController(**wild).parameters,
                                                  DepthController.ABORT_GAINS)).update(
        0.2, 11.0, 10.0, 2e-4, -2e-5)
    assert out[0].command == pytest.approx(expected.output)
    assert rt.controller.parameters['kp'] == 0.1
    rt.set_parameters({'kp': 5.0})                  # acts on the abort controller
    assert rt.controller.parameters['kp'] == 5.0
    assert rt.set_stage(3)[0].text.endswith('fixed output -0.0872665')
    out = [o for k in range(3, 6) for o in instant(rt, k * 100 * MS, k)]
    assert kinds(out) == [FIXED] * 3 and commands(out) == [-5 * DEG] * 3
    assert all(not o.state.active for o in out)
    # Stage 3 on the speed loop: propeller stopped, also once the DVL is stale.
    speed = LoopRuntime.for_loop('speed')
    speed.setpoint(0, 1.5, True, 0)
    instant(speed, 100 * MS)
    speed.set_stage(3)
    assert commands(instant(speed, 200 * MS)) == [0.0]
    assert speed.tick(2 * S).command == 0.0 and speed.guard.trips == 1
    speed.set_parameters({'safe_output': 50.0})     # stage 3 keeps its fixed output
    assert speed.guard.safe_output == 0.0
    speed.set_stage(1)
    assert speed.guard.safe_output == 50.0
    # Unknown stages are refused; back to stage 0: the own gains, as they are set now.
    [ev] = rt.set_stage(7)
    assert ev.kind == 'stage_rejected' and 'safety stage 7 unknown' in rt.health.last_rejection
    assert rt.set_stage(3) == []                    # no change: nothing to tell
    assert rt.set_stage(0)[0].text == 'depth loop: safety stage 0 (mission): own gains'
    assert (rt.controller.parameters['kp'], rt.controller.parameters['ki']) == (5.0, 10.0)
    out = instant(rt, 800 * MS, 8)
    assert out[0].kind == UPDATE and out[0].state.integral == 0.0


# ------------------------------------------------------------------- bad samples
def test_an_implausible_sample_keeps_the_last_output_and_is_reported_once():
    rt = LoopRuntime.for_loop('heading')
    rt.setpoint(0, 0.1, True, 0)
    first = instant(rt, 100 * MS, 1)
    bad = instant(rt, 200 * MS, compass=7.0) + instant(rt, 300 * MS, compass=7.0)
    assert kinds(bad) == [HELD, HELD] and commands(bad) == commands(first) * 2
    [ev] = events(bad)
    assert ev.kind == 'implausible' and ev.text == (
        'heading loop: compass heading 7 rad outside [0, 2pi): implausible (stamp 0.200 s): '
        'rejected until plausible again')
    assert rt.health.rejected == 1 and rt.guard.plausibility.rejected['compass'] == 2
    assert rt.updates == 1 and rt.skipped == 2
    assert kinds(instant(rt, 400 * MS, 4)) == [UPDATE]


def test_unusable_samples_are_refused_by_the_controller_with_their_reason():
    # A NaN compass heading is not usable (value None): it feeds no watchdog, and the
    # controller refuses it (the raw reading) with its own reason.
    rt = LoopRuntime.for_loop('heading')
    rt.setpoint(0, 0.1, True, 0)
    first = instant(rt, 100 * MS)
    rt.sample('gyro', 200 * MS, (0.0, 0.0, 0.0), 200 * MS)
    out = rt.sample('compass', 200 * MS, None, 200 * MS, raw=math.nan)
    assert commands(out) == commands(first)
    assert events(out, 'rejected')[0].reason == 'input measured_heading must be finite, got nan'
    # A DVL without bottom lock (raw None): skipped, the last output again.
    rt = LoopRuntime.for_loop('speed')
    rt.setpoint(0, 1.5, True, 0)
    first = instant(rt, 100 * MS)
    out = rt.sample('dvl', 200 * MS, None, 200 * MS, raw=None)
    assert commands(out) == commands(first) and rt.skipped == 1
    assert events(out)[0].text == ('DVL without bottom lock at 0.200 s: speed loop not '
                                   'updated (1 so far)')
    # A DVL dropout (one ping without a measurement) is told apart, in the log text and
    # in the report, from a lost lock.
    out = rt.sample('dvl', 300 * MS, None, 300 * MS, raw=DVL_DROPOUT)
    out += rt.sample('dvl', 400 * MS, None, 400 * MS, raw=DVL_DROPOUT)
    assert [e.text for e in events(out)] == [
        'DVL dropout at 0.300 s: speed loop not updated (2 so far)',
        'DVL dropout at 0.400 s: speed loop not updated (3 so far)']
    values = rt.report(400 * MS).values
    assert (values['skipped_updates'], values['skipped: DVL without bottom lock'],
            values['skipped: DVL dropout']) == (3, 1, 2)
    # A negative absolute pressure: rejected, not used.
    rt = LoopRuntime.for_loop('depth')
    rt.setpoint(0, 10.0, True, 0)
    out = instant(rt, 100 * MS) + instant(rt, 400 * MS, pressure=-1.0e5)
    assert [o.state.measurement for o in out if o.state] == pytest.approx([10.0])
    assert rt.health.last_rejection == 'pressure -100000.0 Pa is not a valid absolute pressure'
    # A sample stamped more than 1 s ahead of the clock: rejected, nothing sent for it.
    rt = LoopRuntime.for_loop('speed')
    rt.setpoint(0, 1.5, True, 0)
    out = rt.sample('dvl', 5 * S, (1.0, 0.0, 0.0), 1 * S)
    assert commands(out) == [] and events(out)[0].kind == 'future_stamp'
    assert 'ahead of the clock' in rt.health.last_rejection and rt.updates == 0


def test_setpoints_outside_the_range_are_rejected():
    rt = LoopRuntime.for_loop('depth', {'max_depth': 50.0})
    assert rt.setpoint_range() == (0.0, 50.0)
    for bad in (60.0, -0.5, math.nan):
        [out] = rt.setpoint(0, bad, True, 0)
        assert out.command is None and out.events[0].kind == 'setpoint_rejected'
    assert rt.health.rejected == 3 and 'outside [0, 50]: rejected' in rt.health.last_rejection
    assert instant(rt, 100 * MS) == []            # no setpoint in force


# ------------------------------------------------------------ setpoints by stamp
def test_newest_setpoint_at_or_before_the_sample_stamp():
    rt = LoopRuntime.for_loop('heading')
    rt.setpoint(200 * MS, 0.2, True, 0)
    assert instant(rt, 100 * MS) == []              # none stamped <= 0.1 s
    rt.setpoint(50 * MS, 0.1, True, 0)              # out of order: in force from 0.05 s
    assert instant(rt, 150 * MS)[0].state.setpoint == 0.1
    assert instant(rt, 300 * MS, 1)[0].state.setpoint == 0.2


def test_lockstep_pairs_each_sample_with_the_setpoint_of_its_stamp_in_any_order():
    def run(order):
        rt = LoopRuntime.for_loop('heading', lockstep=True)
        outs = []
        for k in range(1, 6):
            t = k * 100 * MS
            feeds = {'sp': lambda t=t, k=k: rt.setpoint(t, 0.1 * k, k != 4, t),
                     'gyro': lambda t=t, k=k: rt.sample('gyro', t, (0.0, 0.0, 1e-5 * k), t),
                     'compass': lambda t=t, k=k: rt.sample('compass', t, 1e-4 * k, t)}
            for name in order:
                outs += feeds[name]()
        return outs
    runs = [run(order) for order in (('sp', 'gyro', 'compass'), ('compass', 'gyro', 'sp'),
                                     ('gyro', 'compass', 'sp'))]
    first = runs[0]
    assert [o.stamp_ns for o in first] == [k * 100 * MS for k in range(1, 6)]
    assert [o.state.setpoint for o in first] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
    assert kinds(first) == [UPDATE, UPDATE, UPDATE, NEUTRAL, UPDATE]
    for other in runs[1:]:
        assert commands(other) == commands(first)
    # A sample waits for the setpoint of its stamp ...
    rt = LoopRuntime.for_loop('heading', lockstep=True)
    assert instant(rt, 100 * MS) == []
    [out] = rt.setpoint(100 * MS, 0.1, True, 100 * MS)
    assert out.stamp_ns == 100 * MS and out.state.setpoint == 0.1
    # ... until a later one proves it will not come: then there is none (no update),
    # the newer one does not stand in for it.
    rt.setpoint(300 * MS, 0.3, True, 200 * MS)
    out = instant(rt, 200 * MS, 2)
    assert kinds(out) == [HELD] and commands(out) == [out[0].command] and rt.updates == 1
    assert instant(rt, 300 * MS, 3)[0].state.setpoint == 0.3
    # Lockstep diagnostics come with the outputs, at the first sample of each period.
    periodic = [o.periodic.t_ns for o in first if o.periodic is not None]
    assert periodic == [100 * MS]
    assert 'worst_update_ms' not in first[0].periodic.values
    assert rt.diagnostics(5 * S) is None


# ---------------------------------------------------------------- parameters
def test_parameter_sets_are_checked_as_a_whole_and_applied_at_the_next_sample():
    rt = LoopRuntime.for_loop('heading', {'output_deadband': 0.0})   # the bare law
    assert rt.check_parameters({'kp': 1.0, 'ki': math.nan}) == \
        'parameter ki_rad_per_rad_per_s: must be finite, got nan'
    assert rt.check_parameters({'lockstep': True}).startswith(
        'parameter lockstep cannot change at run time (it is False)')
    assert rt.check_parameters({'control_period': 0.6}).startswith(
        'control_period_s 0.6 must be at most half of input_timeout_s 1.0')
    assert rt.check_parameters({'control_period': 0.6, 'input_timeout': 1.2}) is None
    assert rt.controller.parameters['kp'] == 1.5
    rt.setpoint(0, 10 * DEG, True, 0)
    assert commands(instant(rt, 1 * S)) == pytest.approx([-15 * DEG])
    rt.set_parameters({'kp': 1.0, 'input_timeout': 0.5, 'sync_slop': 0.05})
    assert commands(instant(rt, 1100 * MS)) == pytest.approx([-10 * DEG], abs=1e-3 * DEG)
    assert rt.guard.watchdog.timeouts == {'compass': 0.5, 'gyro': 0.5}
    assert rt.sync.slop_ns == 50_000_000


def test_periodic_diagnostics_on_the_clock():
    rt = LoopRuntime.for_loop('speed', {'diagnostics_period': 0.5})
    assert rt.diagnostics(0) is None                # before the clock starts
    due = [t for t in range(100 * MS, 2 * S, 100 * MS) if rt.diagnostics(t) is not None]
    assert due == [100 * MS, 600 * MS, 1100 * MS, 1600 * MS]
    report = rt.report(2 * S)
    assert {'updates', 'skipped_updates', 'safe_output_trips', 'age_dvl_s',
            'worst_update_ms'} <= set(report.values)


# ------------------------------------------------------------------- restart
def test_restart_is_a_fresh_loop_with_the_latched_setpoint_and_stage():
    rt = LoopRuntime.for_loop('heading')
    rt.setpoint(0, 0.1, True, 0)
    for k in range(1, 4):
        instant(rt, k * 100 * MS, k)
    rt.set_stage(2)
    rt.tick(3 * S)                                  # stale: tripped
    assert rt.guard.trips == 1 and rt.updates == 3
    events_ = rt.restart()
    assert [e.kind for e in events_] == ['stage'] and rt.loop_stage.stage == 2
    assert rt.guard.trips == 0 and rt.updates == 0 and not rt.guard.safe
    assert rt.controller.parameters['kp'] == HeadingController.ABORT_GAINS['kp']
    out = instant(rt, 3100 * MS, 31, now_ns=3100 * MS)
    assert out[0].kind == UPDATE and out[0].state.setpoint == 0.1   # the latched setpoint
    assert out[0].state.integral == 0.0


def test_the_node_and_the_offline_graph_read_a_dvl_dropout_alike():
    """The speed node (from the message's status) and the offline graph (from the
    plant's sample) give the loop the same reading for a dropout and for a lost lock."""
    from utm_auv_msgs.msg import DvlVelocity
    from utm_auv_bringup.offline_graph import loop_value
    from utm_auv_control.loop_runtime import DVL_NO_LOCK
    from utm_auv_control.speed_node import SpeedNode
    from utm_auv_sim.plant_runtime import SensorSample
    for status, dropout, why in ((DvlVelocity.STATUS_DROPOUT, True, DVL_DROPOUT),
                                 (DvlVelocity.STATUS_NO_BOTTOM_LOCK, False, DVL_NO_LOCK)):
        msg = DvlVelocity(bottom_lock=False, status=status)
        assert SpeedNode.input_value(None, 'dvl', msg) is None
        assert SpeedNode.input_raw(None, 'dvl', msg) == why
        assert loop_value('dvl', SensorSample('dvl', 0, None, dropout=dropout)) == (None, why)
    msg = DvlVelocity(bottom_lock=True)
    msg.velocity.x = 1.5
    assert SpeedNode.input_raw(None, 'dvl', msg) == (1.5, 0.0, 0.0)
