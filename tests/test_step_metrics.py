"""Step-response metrics against analytic responses, with numbers."""
import math

import numpy as np
import pytest

from utm_auv_control.step_metrics import StepMetrics, format_metrics, step_metrics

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


def test_absolute_settling_band():
    tau = 3.0
    t = np.linspace(0.0, 60.0, 60_001)
    m = step_metrics(t, first_order(t, tau), initial=0.0, setpoint=1.0, settling_band=0.05)
    assert m.settling_band == 0.05
    assert m.settling_time == pytest.approx(math.log(20.0) * tau, rel=1e-6)   # 5 % band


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
    assert 'not settled within +-0.02 by the end of the record' in format_metrics(m)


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
                    steady_state_window=20.0)
    assert format_metrics(m, 'm') == (
        'step 10 m -> 30 m at t = 150 s: rise 12.5 s, overshoot 0.41 m (2.05 %), '
        'peak 30.41 m 25 s after the step, settling 40.25 s (band +-0.4 m), '
        'steady-state error -0.012 m (last 20 s)')
    assert '\n' not in format_metrics(m)


@pytest.mark.parametrize('kwargs, match', [
    (dict(time=[0, 1, 2], response=[0, 1]), 'equal length'),
    (dict(time=[0, 2, 1], response=[0, 1, 1]), 'strictly increasing'),
    (dict(time=[0, 1, 2], response=[0, math.nan, 1]), 'finite'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], setpoint=0.0), 'no step'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], t_step=1.5), 'at least 2 samples'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], settling_band=0.0), 'settling band'),
    (dict(time=[0, 1, 2], response=[0, 1, 1], steady_state_window=-1.0), 'window'),
])
def test_malformed_input_raises_value_error(kwargs, match):
    args = dict(initial=0.0, setpoint=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        step_metrics(args.pop('time'), args.pop('response'), **args)
