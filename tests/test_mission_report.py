"""mission_report on bags with analytic responses (tests/synthetic_bag.py): metrics per
manoeuvre over its own leg, mission time in every clock, actuator activity, NaN
setpoints, a bag without a mission, continuous heading figures."""
import math

import numpy as np
import pytest

import mission_report
import synthetic_bag
from synthetic_bag import EPOCH_NS, second_order

LN9, LN50 = math.log(9.0), math.log(50.0)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp('bags')
    return {
        'sim': synthetic_bag.write_bag(d / 'sim'),
        'real_time': synthetic_bag.write_bag(d / 'rt', start_ns=EPOCH_NS, waiting_s=5.0),
        'south': synthetic_bag.write_bag(d / 'south', heading_offset_deg=180.0),
        'nan': synthetic_bag.write_bag(d / 'nan', nan_setpoints=(500, 501, 502)),
        'no_mission': synthetic_bag.write_bag(d / 'none', mission=False, stop_s=20.0),
        'abort': synthetic_bag.write_bag(d / 'abort', start_ns=EPOCH_NS, abort_s=150.0),
    }


@pytest.fixture(scope='module')
def sim(bags):
    data = mission_report.read_bag(bags['sim'])
    return data, mission_report.manoeuvre_metrics(data)


def last_entry(t, y, target, band):
    """Last time the analytic response enters |y - target| <= band, on a 1 ms grid."""
    outside = np.flatnonzero(np.abs(y - target) > band)
    return t[outside[-1] + 1]


def test_one_manoeuvre_per_setpoint_change_keyed_by_mission_time(sim):
    data, metrics = sim
    assert list(metrics) == ['speed@0s', 'heading@40s', 'depth@100s']
    tl = mission_report.mission_timeline(data)
    assert tl.start_ns == 0 and tl.end == pytest.approx(200.0) and tl.final_state == 'completed'
    assert [t for t, _, _ in tl.leg_starts] == pytest.approx([0.0, 40.0, 100.0])
    windows = [(m.t_step, m.t_end) for m, _ in metrics.values()]
    assert windows == [pytest.approx(w) for w in ((0, 40), (40, 100), (100, 200))]


def test_speed_step_judged_on_its_own_leg(sim):
    m, unit = sim[1]['speed@0s']
    assert unit == 'm/s' and m.initial == pytest.approx(1.0) and m.setpoint == 1.5
    assert m.rise_time == pytest.approx(4.0 * LN9, abs=0.01)             # 8.79 s
    assert m.settling_band == pytest.approx(0.01)                        # 2 % of 0.5 m/s
    assert m.settling_time == pytest.approx(4.0 * LN50, abs=0.01)        # 15.65 s
    # The 0.1 m/s disturbance from 40 s on is in the next leg: no overshoot, no error.
    assert m.overshoot == 0.0
    expected = np.mean(0.5 * np.exp(-np.arange(300, 400) * 0.1 / 4.0))  # t = 30.0..39.9 s
    assert m.steady_state_error == pytest.approx(expected, rel=1e-9)     # 1.03e-4 m/s
    assert m.steady_state_window == 10.0 and m.absolute_band is None


def test_heading_across_north(sim):
    m, unit = sim[1]['heading@40s']
    assert unit == 'deg'
    assert (m.initial, m.setpoint, m.step) == pytest.approx((-10.0, 10.0, 20.0))
    zeta = 0.6
    overshoot = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))   # 9.48 %
    assert m.overshoot_percent == pytest.approx(overshoot, abs=0.01)
    assert m.overshoot == pytest.approx(0.2 * overshoot, abs=0.002)
    assert m.settling_band == pytest.approx(0.4) and m.absolute_band == 0.5
    # End of the turn leg (90-100 s): 369.8 deg against 370 deg.
    assert m.steady_state_error == pytest.approx(0.2, abs=1e-9)
    t = np.arange(0.0, 50.0, 0.001)
    y = -10.0 + 20.0 * second_order(t, zeta, 0.3)
    assert m.settling_time_absolute == pytest.approx(last_entry(t, y, 10.0, 0.5), abs=0.01)
    assert m.settling_time == pytest.approx(last_entry(t, y, 10.0, 0.4), abs=0.01)


def test_depth_step_with_16_percent_overshoot_settles_late_within_2_percent(sim):
    m, unit = sim[1]['depth@100s']
    assert m.overshoot == pytest.approx(0.32, abs=0.002)
    assert m.overshoot_percent == pytest.approx(16.0, abs=0.1)
    t = np.arange(0.0, 100.0, 0.001)
    y = 10.0 + 2.0 * second_order(t, 0.5039, 0.1)
    assert m.settling_time_absolute == pytest.approx(last_entry(t, y, 12.0, 0.25), abs=0.01)
    assert m.settling_time == pytest.approx(last_entry(t, y, 12.0, 0.04), abs=0.01)
    assert m.settling_time_absolute == pytest.approx(44.0, abs=0.1)     # +-0.25 m
    assert m.settling_time == pytest.approx(80.4, abs=0.1)              # +-2 % = +-0.04 m


def test_actuator_activity_per_manoeuvre(sim):
    metrics = sim[1]
    for key, minutes in (('speed@0s', 40 / 60), ('heading@40s', 1.0), ('depth@100s', 100 / 60)):
        rudder = metrics[key][0].actuators['rudder']
        assert rudder.duration == pytest.approx(60 * minutes)
        # 2 deg at 0.1 Hz: a turning point every 5 s; RMS rate A w / sqrt 2 (sampled).
        assert rudder.reversals_per_minute == pytest.approx(12.0, abs=60 / (60 * minutes) / 2)
        assert rudder.rms_rate == pytest.approx(0.888, abs=0.002)
        assert rudder.time_saturated == 0.0
    assert metrics['depth@100s'][0].actuators['stern_plane'].time_saturated == pytest.approx(3.5)
    assert metrics['heading@40s'][0].actuators['stern_plane'].time_saturated == 0.0
    assert metrics['speed@0s'][0].actuators['propeller'].time_saturated == pytest.approx(20.0)
    assert metrics['depth@100s'][0].actuators['propeller'].time_saturated == 0.0


def test_tables_are_what_print_metrics_prints(sim, capsys):
    metrics = sim[1]
    mission_report.print_metrics(metrics)
    out = capsys.readouterr().out
    assert out == (mission_report.metrics_table(metrics) + '\n'
                   + mission_report.activity_table(metrics))
    rows = out.splitlines()
    assert rows[3] == ('| heading 350 → 10° at t = 40 s | 6.2 s | 1.9° (9.5 %) | '
                       '±0.4° after 19.8 s | ±0.5° after 19.4 s | 0.2° (t = 90–100 s) |')
    assert rows[4] == ('| depth 10 → 12 m at t = 100 s | 16.5 s | 0.32 m (16.0 %) | '
                       '±0.04 m after 80.4 s | ±0.25 m after 44.0 s | 0.00409 m '
                       '(t = 190–200 s) |')
    assert '| depth, t = 100–200 s | 12/min, 0.888 °/s, 0.0 s | 0/min, 6.33 °/s, 3.5 s | ' \
           '0.0 s |' in rows


def test_real_time_bag_reports_mission_time(bags, sim):
    data = mission_report.read_bag(bags['real_time'])
    assert data['true_speed'].t[0] > 1.7e9                 # wall-clock stamps, as recorded
    tl = mission_report.mission_timeline(data)
    assert tl.start_ns == EPOCH_NS
    metrics = mission_report.manoeuvre_metrics(data)
    assert list(metrics) == list(sim[1])                   # speed@0s included
    for key, (m, _) in metrics.items():
        ref = sim[1][key][0]
        for name in ('t_step', 't_end', 'initial', 'rise_time', 'overshoot', 'settling_time',
                     'settling_time_absolute', 'steady_state_error'):
            assert getattr(m, name) == pytest.approx(getattr(ref, name), abs=1e-9), (key, name)
    assert 'at t = 0 s' in mission_report.metrics_table(metrics)


def test_real_time_speed_step_survives_a_later_speed_change(bags, sim):
    # In a real-time bag the old labels used 6 significant digits of the epoch stamp
    # (speed@1.79737e+09s): every change of one loop within 10^4 s got the same key and
    # the last one (here the abort speed, 1.5 -> 1.0 m/s) replaced the speed step.
    data = mission_report.read_bag(bags['abort'])
    tl = mission_report.mission_timeline(data)
    assert tl.final_state == 'aborted' and tl.end == pytest.approx(150.0)
    assert np.any(data['speed_setpoint'].y == 1.0)          # the abort speed is recorded
    metrics = mission_report.manoeuvre_metrics(data)
    assert list(metrics) == ['speed@0s', 'heading@40s', 'depth@100s']
    speed = metrics['speed@0s'][0]
    assert (speed.initial, speed.setpoint) == pytest.approx((1.0, 1.5))
    assert speed.rise_time == pytest.approx(sim[1]['speed@0s'][0].rise_time, abs=1e-9)
    depth = metrics['depth@100s'][0]
    assert depth.t_end == pytest.approx(150.0)               # judged up to the abort
    assert depth.settling_time_absolute == pytest.approx(44.0, abs=0.1)
    assert depth.settling_time is None                       # +-2 % only after 80 s


def test_nan_setpoints_are_skipped_with_one_note(bags, sim, capsys):
    data = mission_report.read_bag(bags['nan'])
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'setpoint/heading 3' in err
    assert data['skipped_setpoints'] == {'setpoint/heading': 3}
    metrics = mission_report.manoeuvre_metrics(data)
    assert list(metrics) == list(sim[1])
    assert metrics['heading@40s'][0].overshoot == sim[1]['heading@40s'][0].overshoot
    assert mission_report.main([str(bags['nan'])]) == 0


def test_bag_without_a_mission_is_refused_and_nothing_written(bags, tmp_path, capsys):
    figures = tmp_path / 'figures'
    assert mission_report.main([str(bags['no_mission']), '--figures', str(figures)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.count('\n') == 1 and 'no mission started' in captured.err
    assert not figures.exists()
    data = mission_report.read_bag(bags['no_mission'])
    assert len(data['true_speed'].t) == 201                # the plant ran for 20 s
    assert mission_report.manoeuvre_metrics(data) == {}
    assert mission_report.plot(data, figures) == [] and not figures.exists()


@pytest.mark.parametrize('bag, start, end', [('sim', 350.0, 370.0), ('south', 170.0, 190.0)])
def test_heading_is_plotted_continuously_across_north_and_south(bags, bag, start, end):
    data = mission_report.read_bag(bags[bag])
    heading, setpoint = mission_report.continuous_heading(
        data, mission_report.mission_timeline(data))
    deg = np.degrees(heading.y)
    assert np.max(np.abs(np.diff(deg))) < 1.0              # no 360 deg jump
    assert deg[0] == pytest.approx(start) and deg[-1] == pytest.approx(end - 0.2)
    sp = np.degrees(setpoint.y)
    assert np.max(np.abs(sp - deg)) < 30.0                 # on the heading's branch
    assert sp[0] == pytest.approx(start) and sp[-1] == pytest.approx(end)


def test_heading_metrics_are_the_same_across_south(bags, sim):
    metrics = mission_report.manoeuvre_metrics(mission_report.read_bag(bags['south']))
    m, ref = metrics['heading@40s'][0], sim[1]['heading@40s'][0]
    assert (m.initial, m.setpoint) == pytest.approx((170.0, 190.0))
    for name in ('rise_time', 'overshoot', 'settling_time', 'steady_state_error'):
        assert getattr(m, name) == pytest.approx(getattr(ref, name), abs=1e-9), name
    assert 'heading 170 → 190° at t = 40 s' in mission_report.metrics_table(metrics)


def test_figures_written_for_a_mission(bags, tmp_path, capsys):
    assert mission_report.main([str(bags['south']), '--figures', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ('speed', 'heading', 'depth'):
        assert f'figure: {tmp_path / name}.png' in out
        assert (tmp_path / f'{name}.png').stat().st_size > 20_000
