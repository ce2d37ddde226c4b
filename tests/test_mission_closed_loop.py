"""The paper's mission flown by the real node graph (run_mission.py: plant, three
controllers, mission node and recorder as separate processes, lockstep sim time, the
default sensor errors on), with the manoeuvres' numbers asserted from the recorded bag
on the ground truth, and the README's paper table compared with this run's."""
import math

import numpy as np
import pytest

import mission_report
import readme_tables

DEG = math.pi / 180


@pytest.fixture(scope='module')
def flown(paper_flight):
    out, stdout = paper_flight
    return out, stdout, mission_report.read_bag(out / 'bag')


def window(series, t0, t1):
    sel = (series.t >= t0) & (series.t <= t1) & np.isfinite(series.y)
    return series.y[sel]


def test_run_prints_progress_metrics_and_figures(flown):
    out, stdout, _ = flown
    assert 'leg 2/3 heading_change' in stdout and 'mission completed' in stdout
    for name in ('speed', 'heading', 'depth'):
        png = out / 'figures' / f'{name}.png'
        assert f'figure: {png}' in stdout
        assert png.stat().st_size > 20_000          # a real plot, not an empty canvas
    assert stdout.count('step ') >= 3              # one metrics line per manoeuvre


def test_every_stream_is_complete(flown):
    _, _, data = flown
    counts = data['raw_counts']
    # 350 s at 10 Hz, t = 0 included: not one sample lost.
    for topic in ('sensors/compass', 'sensors/pressure', 'sensors/dvl', 'cmd/rudder',
                  'cmd/stern_plane', 'cmd/propeller'):
        assert counts[f'/auv/{topic}'] >= 3501, topic


def test_speed_step(flown):
    _, _, data = flown
    m, _ = mission_report.manoeuvre_metrics(data)['speed@0s']
    assert m.initial == pytest.approx(1.0, abs=1e-3) and m.setpoint == pytest.approx(1.5)
    assert (m.t_step, m.t_end) == (0.0, pytest.approx(50.0))      # its own leg
    assert m.rise_time is not None and m.rise_time < 30.0
    assert m.settling_time is not None and m.settling_time < 40.0  # within 2 % of the step
    assert abs(m.steady_state_error) < 0.01                         # m/s, at 40-50 s
    # The propeller is at its 1500 rpm limit for most of the rise.
    assert 15.0 < m.actuators['propeller'].time_saturated < 30.0
    # Settled: within 2 % of 1.5 m/s for the rest of the speed leg and the heading leg,
    # and at the end of the mission.
    assert np.all(np.abs(window(data['true_speed'], 35.0, 150.0) - 1.5) < 0.02 * 1.5)
    assert np.all(np.abs(window(data['true_speed'], 330.0, 350.0) - 1.5) < 0.02 * 1.5)


def test_heading_change(flown):
    _, _, data = flown
    m, unit = mission_report.manoeuvre_metrics(data)['heading@50s']
    assert unit == 'deg' and m.setpoint == pytest.approx(10.0)
    assert (m.t_step, m.t_end) == (pytest.approx(50.0), pytest.approx(150.0))
    assert m.overshoot_percent < 15.0
    assert m.absolute_band == 0.5
    assert m.settling_time_absolute is not None and m.settling_time_absolute < 60.0
    # The end of the heading leg (140-150 s), not of the mission.
    tail = window(data["true_heading"], 140.0, 149.95) / DEG - 10.0
    assert m.steady_state_error == pytest.approx(-np.mean(tail), abs=1e-9)
    assert abs(m.steady_state_error) < 0.5
    err = window(data['true_heading'], 110.0, 350.0) / DEG - 10.0
    assert np.all(np.abs(err) < 0.5)


def test_depth_change(flown):
    _, _, data = flown
    m, unit = mission_report.manoeuvre_metrics(data)['depth@150s']
    assert m.initial == pytest.approx(10.0) and m.setpoint == pytest.approx(30.0)
    assert m.overshoot < 1.0
    assert m.settling_time_absolute is not None and m.settling_time_absolute < 150.0
    assert m.settling_time is not None and m.settling_time < 150.0  # within 2 % (0.4 m)
    # The stern plane at its limit when the dive starts, for a few seconds at most.
    assert 0.0 < m.actuators['stern_plane'].time_saturated < 5.0
    assert np.all(np.abs(window(data['true_depth'], 300.0, 350.0) - 30.0) < 0.25)


def test_fins_and_pitch_within_limits(flown):
    _, _, data = flown
    for key in ('rudder', 'stern_plane', 'rudder_cmd', 'stern_plane_cmd'):
        assert np.max(np.abs(data[key].y)) <= 20 * DEG + 1e-9, key
    assert np.max(np.abs(data['stern_plane'].y)) > 10 * DEG   # the dive used the planes
    # Depth loop pitch limit (15 deg) plus a small margin.
    assert np.max(np.abs(data['true_pitch'].y)) < 17 * DEG


def test_readme_paper_table_is_what_this_run_prints(flown):
    """README.md's paper-table block is rendered from this run (lockstep and the seeded
    sensor errors make it deterministic), and its tables are what run_mission printed.
    Stale: regenerate with `python3 scripts/readme_tables.py --write`."""
    _, stdout, data = flown
    metrics = mission_report.manoeuvre_metrics(data)
    assert (mission_report.metrics_table(metrics) + '\n'
            + mission_report.activity_table(metrics)) in stdout
    assert readme_tables.readme_block('paper-table') == readme_tables.paper_table(data), (
        'README paper-table is stale: python3 scripts/readme_tables.py --write')
