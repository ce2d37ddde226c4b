"""Step-response metrics against analytic responses, with numbers."""
import math

import numpy as np
import pytest

from utm_auv_control.step_metrics import (FinActivity, StepMetrics, fin_activity, format_metrics,
                                          on_branch, setpoint_steps, step_metrics,
                                          unwrap_angle, wrap_pi)

ZETA = 0.3
WN = 0.5                                   # rad/s
WD = WN * math.sqrt(1.0 - ZETA ** 2)       # damped natural frequency, rad/s
PHI = math.acos(ZETA)


def first_order(t, tau):
    return 1.0 - np.exp(-np.asarray(t) / tau)


def second_order(t):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), zero initial state."""
    t = np.asarray(t)
    return 1.0 - np.exp(-ZETA * WN * t) / math.sqrt(1.0 - ZETA ** 2) * np.sin(WD * t + PHI)


def bisect(f, a, b, tol=1e-12):
    fa = f(a)
    while b - a > tol:
        m = 0.5 * (a + b)
        if (f(m) > 0) == (fa > 0):
            a, fa = m, f(m)
        else:
            b = m
    return 0.5 * (a + b)


def test_first_order_rise_settling_no_overshoot():
    tau = 4.0
    t = np.linspace(0.0, 100.0, 100_001)          # 1 ms samples, 25 time constants
    y = 10.0 + 20.0 * first_order(t, tau)         # 10 m -> 30 m
    m = step_metrics(t, y, initial=10.0, setpoint=30.0)
    assert m.step == 20.0
    assert m.rise_time == pytest.approx(math.log(9.0) * tau, rel=1e-6)   # 2.197 tau
    assert m.rise_time / tau == pytest.approx(2.197, abs=5e-4)
    assert m.settling_time == pytest.approx(math.log(50.0) * tau, rel=1e-6)   # 3.912 tau
    assert m.settling_time / tau == pytest.approx(3.912, abs=5e-4)
    assert m.settling_band == pytest.approx(0.4)
    assert m.overshoot == 0.0 and m.overshoot_percent == 0.0
    assert m.peak_value == pytest.approx(30.0, abs=1e-9)
    assert m.peak_time == pytest.approx(100.0)
    assert m.steady_state_window == pytest.approx(10.0)
    # mean of 20 exp(-t/tau) over t in [90, 100]: about 2.6e-9 m
    assert 0.0 < m.steady_state_error < 1e-8


def test_times_are_measured_from_t_step_and_earlier_samples_ignored():
    tau = 2.0
    t = np.arange(0.0, 120.0, 0.01)
    y = np.where(t < 50.0, 1.0, 1.0 + 0.5 * first_order(t - 50.0, tau))
    y[:100] = 99.0                      # junk before the step must not matter
    m = step_metrics(t, y, initial=1.0, setpoint=1.5, t_step=50.0)
    assert m.t_step == 50.0
    assert m.rise_time == pytest.approx(math.log(9.0) * tau, rel=1e-4)
    assert m.settling_time == pytest.approx(math.log(50.0) * tau, rel=1e-4)
    assert m.steady_state_window == pytest.approx(0.1 * (119.99 - 50.0))


def test_absolute_band_is_reported_next_to_the_relative_band():
    tau = 3.0
    t = np.linspace(0.0, 60.0, 60_001)
    m = step_metrics(t, first_order(t, tau), initial=0.0, setpoint=1.0, absolute_band=0.05)
    assert m.absolute_band == 0.05
    assert m.settling_time_absolute == pytest.approx(math.log(20.0) * tau, rel=1e-6)  # 5 %
    assert m.settling_band == pytest.approx(0.02)
    assert m.settling_fraction == 0.02
    assert m.settling_time == pytest.approx(math.log(50.0) * tau, rel=1e-6)           # 2 %
    plain = step_metrics(t, first_order(t, tau), initial=0.0, setpoint=1.0)
    assert plain.absolute_band is None and plain.settling_time_absolute is None
    wide = step_metrics(t, first_order(t, tau), initial=0.0, setpoint=1.0,
                        settling_fraction=0.05)
    assert wide.settling_band == pytest.approx(0.05)
    assert wide.settling_time == pytest.approx(math.log(20.0) * tau, rel=1e-6)


def test_overshooting_depth_step_settles_late_in_the_relative_band():
    # A 2 m step with 16 % overshoot (zeta 0.5039): inside +-0.25 m soon after the peak,
    # within 2 % (+-0.04 m) only much later.
    zeta, wn = 0.5039, 0.1
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.linspace(0.0, 200.0, 200_001)
    y = 10.0 + 2.0 * (1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta ** 2)
                      * np.sin(wd * t + math.acos(zeta)))
    m = step_metrics(t, y, initial=10.0, setpoint=12.0, absolute_band=0.25)
    assert m.overshoot_percent == pytest.approx(16.0, abs=0.05)
    assert m.overshoot == pytest.approx(0.32, abs=0.001)
    assert m.settling_band == pytest.approx(0.04)
    # Each settling time is a root of |y - 12| = band in the last half period before
    # the envelope 2 exp(-zeta wn t) / sqrt(1 - zeta^2) falls below the band.
    for t_s, band in ((m.settling_time_absolute, 0.25), (m.settling_time, 0.04)):
        t_env = math.log(2.0 / (band * math.sqrt(1 - zeta ** 2))) / (zeta * wn)
        assert t_env - math.pi / wd <= t_s <= t_env
        assert abs(float(np.interp(t_s, t, y)) - 12.0) == pytest.approx(band, abs=1e-6)
    assert 42.0 < m.settling_time_absolute < 44.2       # envelope bound 44.17 s
    assert 78.0 < m.settling_time < 80.6                # envelope bound 80.54 s
    assert m.settling_time > 1.8 * m.settling_time_absolute


def test_window_ends_at_t_end_steady_state_error_of_the_leg():
    # The response settles 0.1 below the setpoint until t = 100 s (the end of its leg),
    # then a later disturbance moves it: neither may change the step's numbers.
    t = np.arange(3000) * 0.1
    y = np.where(t < 100.05, 0.9 * first_order(t, 2.0), 5.0)     # disturbed after 100 s
    m = step_metrics(t, y, initial=0.0, setpoint=1.0, t_end=100.0, steady_state_window=10.0)
    assert m.duration == pytest.approx(100.0)
    assert m.steady_state_window == 10.0
    assert m.steady_state_error == pytest.approx(0.1, abs=1e-9)
    assert m.overshoot == 0.0
    assert m.peak_value == pytest.approx(0.9, abs=1e-9)
    default = step_metrics(t, y, initial=0.0, setpoint=1.0, t_end=100.0)
    assert default.steady_state_window == pytest.approx(10.0)     # 10 % of the leg
    whole = step_metrics(t, y, initial=0.0, setpoint=1.0)
    assert whole.steady_state_error == pytest.approx(-4.0)         # the end of the record
    assert whole.overshoot == pytest.approx(4.0)


def test_second_order_overshoot_peak_rise_and_settling():
    t = np.linspace(0.0, 80.0, 80_001)
    m = step_metrics(t, second_order(t), initial=0.0, setpoint=1.0)
    expected = math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA ** 2))
    assert expected == pytest.approx(0.3723, abs=1e-4)
    assert m.overshoot == pytest.approx(expected, rel=1e-6)
    assert m.overshoot_percent == pytest.approx(100.0 * expected, rel=1e-6)
    assert m.peak_time == pytest.approx(math.pi / WD, abs=1e-3)       # 6.586 s
    assert m.peak_value == pytest.approx(1.0 + expected, rel=1e-6)

    t10 = bisect(lambda s: second_order(s) - 0.1, 0.0, math.pi / WD)
    t90 = bisect(lambda s: second_order(s) - 0.9, 0.0, math.pi / WD)
    assert m.rise_time == pytest.approx(t90 - t10, rel=1e-6)

    # The last exit from the 2 % band lies within the half period before the envelope
    # exp(-zeta wn t) / sqrt(1 - zeta^2) drops below the band; it is a root of
    # |y - 1| = 0.02 there.
    t_envelope = math.log(1.0 / (0.02 * math.sqrt(1.0 - ZETA ** 2))) / (ZETA * WN)
    assert t_envelope - math.pi / WD <= m.settling_time <= t_envelope
    assert abs(second_order(m.settling_time) - 1.0) == pytest.approx(0.02, abs=1e-6)
    assert abs(m.steady_state_error) < 1e-4


def test_negative_step_has_positive_overshoot_below_setpoint():
    t = np.linspace(0.0, 80.0, 80_001)
    y = 30.0 - 20.0 * second_order(t)            # 30 m -> 10 m, undershoots below 10 m
    m = step_metrics(t, y, initial=30.0, setpoint=10.0)
    positive = step_metrics(t, second_order(t), initial=0.0, setpoint=1.0)
    expected = math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA ** 2))
    assert m.step == -20.0
    assert m.overshoot == pytest.approx(20.0 * expected, rel=1e-6)       # 7.446 m
    assert m.overshoot_percent == pytest.approx(100.0 * expected, rel=1e-6)
    assert m.peak_value == pytest.approx(10.0 - 20.0 * expected, rel=1e-6)   # 2.554 m
    assert m.peak_time == pytest.approx(positive.peak_time)
    assert m.rise_time == pytest.approx(positive.rise_time, rel=1e-9)
    assert m.settling_time == pytest.approx(positive.settling_time, rel=1e-9)
    assert m.settling_band == pytest.approx(0.4)


def test_steady_state_error_sign_and_window():
    t = np.linspace(0.0, 100.0, 10_001)
    up = step_metrics(t, 0.9 * first_order(t, 1.0), initial=0.0, setpoint=1.0)
    assert up.steady_state_error == pytest.approx(0.1, abs=1e-9)     # below the setpoint
    down = step_metrics(t, 30.0 - 19.0 * first_order(t, 1.0), initial=30.0, setpoint=10.0,
                        steady_state_window=5.0)
    assert down.steady_state_window == 5.0
    assert down.steady_state_error == pytest.approx(-1.0, abs=1e-9)  # stays at 11 m > 10 m
    assert down.settling_time is None                                 # 1 m off, band 0.4 m


def test_response_that_never_settles():
    t = np.linspace(0.0, 100.0, 10_001)
    y = 1.0 + 0.5 * np.sin(t)              # sustained oscillation about the setpoint
    m = step_metrics(t, y, initial=0.0, setpoint=1.0)
    assert m.settling_time is None
    assert m.overshoot == pytest.approx(0.5, abs=1e-6)
    assert m.rise_time == pytest.approx(0.0)     # starts at 100 % progress
    assert 'not settled within +-0.02 by the end' in format_metrics(m)


def test_response_that_never_rises():
    t = np.linspace(0.0, 50.0, 5_001)
    y = 0.5 * first_order(t, 2.0)          # stalls at half the step
    m = step_metrics(t, y, initial=0.0, setpoint=1.0)
    assert m.rise_time is None
    assert m.settling_time is None
    assert m.overshoot == 0.0
    assert m.steady_state_error == pytest.approx(0.5, abs=1e-6)
    assert 'rise: never reached 90 %' in format_metrics(m, 'm/s')


def test_response_inside_band_from_the_start_settles_at_zero():
    m = step_metrics([0.0, 1.0, 2.0], [1.01, 0.99, 1.0], initial=0.0, setpoint=1.0)
    assert m.settling_time == 0.0
    assert m.rise_time == 0.0


def test_format_metrics_one_line_with_units():
    m = StepMetrics(initial=10.0, setpoint=30.0, step=20.0, t_step=150.0, rise_time=12.5,
                    overshoot=0.41, overshoot_percent=2.05, peak_value=30.41, peak_time=25.0,
                    settling_time=40.25, settling_band=0.4, steady_state_error=-0.012,
                    steady_state_window=20.0, absolute_band=0.25, settling_time_absolute=45.5)
    assert format_metrics(m, 'm') == (
        'step 10 m -> 30 m at t = 150 s: rise 12.5 s, overshoot 0.41 m (2.05 %), '
        'peak 30.41 m 25 s after the step, settling 40.25 s (+-0.4 m), '
        'settling 45.5 s (+-0.25 m), steady-state error -0.012 m (last 20 s)')
    assert '\n' not in format_metrics(m)


@pytest.mark.parametrize('kwargs, match', [
    (dict(time=[0, 1, 2], response=[0, 1]), 'equal length'),
    (dict(time=[0, 2, 1], response=[0, 1, 1]), 'strictly increasing'),
    (dict(time=[0, 1, 2], response=[0, math.nan, 1]), 'finite'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], setpoint=0.0), 'no step'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], t_step=1.5), 'at least 2 samples'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], absolute_band=0.0), 'settling band'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], settling_fraction=math.nan), 'settling_fraction'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], t_end=0.0), 't_end'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], t_end=0.5), 'at least 2 samples'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], initial=math.nan), 'initial must be finite'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], steady_state_window=-1.0), 'window'),
])
def test_malformed_input_raises_value_error(kwargs, match):
    args = dict(initial=0.0, setpoint=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        step_metrics(args.pop('time'), args.pop('response'), **args)


# ------------------------------------------------------------------ actuator activity
def test_fin_activity_of_a_sine_command():
    # 2 deg amplitude at 0.1 Hz for 60 s, sampled at 10 Hz: 12 turning points, RMS rate
    # A w / sqrt(2), never at a 20 deg limit.
    amp, f = math.radians(2.0), 0.1
    t = np.arange(0.0, 60.0 + 1e-9, 0.1)
    c = amp * np.sin(2 * math.pi * f * t)
    a = fin_activity(t, c, limit=math.radians(20.0))
    assert isinstance(a, FinActivity)
    assert a.duration == pytest.approx(60.0)
    assert a.reversals == 12
    assert a.reversals_per_minute == pytest.approx(12.0)
    w = 2 * math.pi * f
    # Finite differences of a sine: the rate is A w sinc(w dt / 2) at the mid-points.
    expected = amp * w / math.sqrt(2) * math.sin(w * 0.05) / (w * 0.05)
    assert a.rms_rate == pytest.approx(expected, rel=1e-3)
    assert math.degrees(a.rms_rate) == pytest.approx(0.888, abs=0.001)
    assert a.time_saturated == 0.0


def test_fin_activity_saturation_time_and_window():
    t = np.arange(0.0, 100.0, 0.1)
    limit = math.radians(20.0)
    c = np.where((t >= 10.0) & (t < 13.5), limit, 0.0)   # at the limit for 3.5 s
    c = np.where((t >= 50.0) & (t < 51.0), -limit, c)    # and at -limit for 1 s
    a = fin_activity(t, c, limit=limit)
    assert a.time_saturated == pytest.approx(4.5, abs=1e-9)
    assert a.reversals == 2          # 0 -> +L (up), +L -> 0 -> -L (down), -L -> 0 (up)
    part = fin_activity(t, c, limit=limit, t_start=40.0, t_end=60.0)
    assert part.duration == pytest.approx(20.0)
    assert part.time_saturated == pytest.approx(1.0, abs=1e-9)
    assert part.reversals == 1
    assert part.reversals_per_minute == pytest.approx(3.0)
    # A command clipped to the limit computed another way (1 ulp below) still counts.
    almost = np.where(c > 0, 20.0 * math.pi / 180.0 * (1 - 1e-15), c)
    assert fin_activity(t, almost, limit=limit).time_saturated == pytest.approx(4.5, abs=1e-9)


def test_fin_reversals_with_hysteresis_ignore_small_chatter():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 120.0, 0.1)
    slow = math.radians(5.0) * np.sign(np.sin(2 * math.pi * t / 40.0))   # 6 reversals
    chatter = math.radians(0.05) * rng.standard_normal(t.size)
    raw = fin_activity(t, slow + chatter, limit=math.radians(20.0))
    assert raw.reversals > 300          # white noise turns almost every other sample
    calm = fin_activity(t, slow + chatter, limit=math.radians(20.0),
                        hysteresis=math.radians(1.0))
    assert calm.reversals == 5          # square wave: +5, -5, +5, -5, +5, -5 deg
    assert calm.hysteresis == pytest.approx(math.radians(1.0))
    assert fin_activity(t, np.zeros_like(t), limit=1.0).reversals == 0


@pytest.mark.parametrize('kwargs, match', [
    (dict(limit=0.0), 'limit'),
    (dict(limit=1.0, hysteresis=-1.0), 'hysteresis'),
    (dict(limit=1.0, t_start=5.0), 'at least 2'),
])
def test_fin_activity_malformed_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fin_activity([0.0, 1.0, 2.0], [0.0, 0.1, 0.0], **kwargs)


# --------------------------------------------------------------- setpoint steps
def test_setpoint_steps_windows_end_at_the_next_change_break_or_end():
    t = np.arange(0.0, 350.0, 0.1)
    heading = np.where(t < 50.0, 0.0, 10.0)
    steps = setpoint_steps(t, heading, t_end=350.0, breaks=[50.0, 150.0])
    assert [(s.t_step, s.t_end, s.before, s.target) for s in steps] == [
        (0.0, 50.0, None, 0.0), (pytest.approx(50.0), 150.0, 0.0, 10.0)]
    depth = np.where(t < 150.0, 10.0, 30.0)
    steps = setpoint_steps(t, depth, t_end=350.0, breaks=[50.0, 150.0])
    assert steps[-1].t_step == pytest.approx(150.0) and steps[-1].t_end == 350.0
    # A change at or after t_end (e.g. after the mission ended) starts no step.
    assert len(setpoint_steps(t, depth, t_end=150.0)) == 1
    # Back and forth: each change ends the previous window.
    sp = np.where((t >= 100.0) & (t < 120.0), 2.0, 1.0)
    steps = setpoint_steps(t, sp, t_end=350.0)
    assert [(round(s.t_step, 6), round(s.t_end, 6), s.before, s.target) for s in steps] == [
        (0.0, 100.0, None, 1.0), (100.0, 120.0, 1.0, 2.0), (120.0, 350.0, 2.0, 1.0)]


# ---------------------------------------------------------------------- angles
def test_heading_through_south_unwraps_and_the_setpoint_follows_its_branch():
    # A turn from 170 deg to 190 deg, reported wrapped to [-180, 180): jumps of 360 deg.
    t = np.arange(0.0, 60.0, 0.1)
    true = np.radians(170.0 + 20.0 * first_order(t, 5.0))
    wrapped = wrap_pi(true)
    assert np.max(np.abs(np.diff(wrapped))) > math.radians(300)
    continuous = unwrap_angle(wrapped)
    assert np.max(np.abs(np.diff(continuous))) < math.radians(1.0)
    np.testing.assert_allclose(continuous, true, atol=1e-12)
    setpoint = np.full_like(t, math.radians(-170.0))          # = 190 deg, wrapped
    drawn = on_branch(setpoint, continuous)
    np.testing.assert_allclose(np.degrees(drawn), 190.0, atol=1e-9)
    assert float(on_branch(math.radians(350.0), 0.0)) == pytest.approx(math.radians(-10.0))
    assert float(wrap_pi(math.pi)) == pytest.approx(-math.pi)
