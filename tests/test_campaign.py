"""Monte Carlo campaigns (utm_auv_campaign): the campaign file refuses bad input naming
the field; draws and sensor seeds depend on (campaign seed, index) alone; the drawn
values reach the offline graph's inputs exactly; a serial campaign writes one Parquet
row per run, resumes without redoing finished runs, summarises with percentiles and
failure rates; --replay re-flies a run to the identical row."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from campaign_cases import SMALL, serial_rows, small_campaign, small_doc
from ros_helpers import ROOT
from utm_auv_campaign.campaign_file import CampaignError, hydro_group, parse_campaign
from utm_auv_campaign.campaign_run import fly, inputs, same_rows, schema
from utm_auv_campaign.engine import run_campaign
from utm_auv_campaign.results import Output, OutputError, none_to_nan
from utm_auv_campaign.summary import markdown, summary

P = 'parameters'


def with_params(**sections):
    doc = small_doc()
    doc[P] = sections
    return doc


@pytest.mark.parametrize('doc, message', [
    ({k: v for k, v in SMALL.items() if k != 'runs'}, 'small.yaml: runs: is required'),
    (small_doc(runs=0), 'runs: must be an integer in [1, 1000000], got 0'),
    (small_doc(runs=True), 'runs: must be an integer'),
    (small_doc(seed=-1), 'seed: must be an integer'),
    (small_doc(mission='nowhere'), "mission: no packaged mission 'nowhere' (known: paper"),
    (small_doc(mission={'name': 'x', 'legs': []}), 'mission: '),
    (small_doc(metrics=['overshoot']), "metrics[0]: unknown metric group 'overshoot'"),
    (small_doc(colour='red'), "unknown key 'colour'"),
    (with_params(hydrodynamics={'groups': {'mass': {'uniform': {'low': 1, 'high': 2}}}}),
     "parameters.hydrodynamics.groups: unknown key 'mass'"),
    (with_params(hydrodynamics={'coefficients': {'Mqdott': 1.1}}),
     "parameters.hydrodynamics.coefficients: unknown key 'Mqdott'"),
    (with_params(hydrodynamics={'groups': {'damping': {'uniform': {'low': 0.0, 'high': 2}}}}),
     'parameters.hydrodynamics.groups.damping.uniform.low: must be > 0, got 0.0'),
    (with_params(hydrodynamics={'groups': {'damping': {'uniform': {'low': 1.2, 'high': 0.8}}}}),
     'parameters.hydrodynamics.groups.damping.uniform.high: must be >= low'),
    (with_params(hydrodynamics={'groups': {'damping': {'normal': {'mean': 1, 'std': 0.1}}}}),
     'parameters.hydrodynamics.groups.damping.normal.low: is required'),
    (with_params(trim={'buoyancy_scale': {'gauss': 1}}),
     'parameters.trim.buoyancy_scale: must be a constant or one of'),
    (with_params(ocean_current={'speed': {'uniform': {'low': 0, 'high': 0.3}}}),
     'parameters.ocean_current.speed.uniform.low: a bare number (0) has no unit'),
    (with_params(ocean_current={'speed': {'uniform': {'low': {'m_s': 0},
                                                      'high': {'m_s': -1}}}}),
     'parameters.ocean_current.speed.uniform.high.m_s: must be >= 0 m/s, got -1'),
    (with_params(initial={'heading': {'choice': [{'deg': 0}, {'knots': 3}]}}),
     "parameters.initial.heading.choice.[1]: unknown unit 'knots'"),
    (with_params(initial={'depth': 10}),
     'parameters.initial.depth: must be a constant or one of'),
    (with_params(controllers={'yaw': {}}), "parameters.controllers: unknown key 'yaw'"),
    (with_params(controllers={'heading': {'lwa': 'pid'}}),
     "parameters.controllers.heading: unknown key 'lwa'"),
    (with_params(controllers={'heading': {'law': {'choice': ['pid', 'fuzzy']}}}),
     'parameters.controllers.heading.law.choice.[1]: '),
    (with_params(controllers={'heading': {'law': {'uniform': {'low': 0, 'high': 1}}}}),
     'parameters.controllers.heading.law.uniform: parameter law is a str'),
    # In the parameter's range, but over half the input timeout (1 s): the loop refuses it.
    (with_params(controllers={'heading': {'control_period_s': {'uniform': {'low': 0.1,
                                                                            'high': 0.9}}}}),
     'parameters.controllers.heading.control_period_s: 0.9 is refused by the heading loop: '
     'control_period_s 0.9 must be at most half of input_timeout_s 1.0'),
    # Controller parameters go by their ROS names: the name without its unit is refused
    # naming the right one; a refused value names the ROS name.
    (with_params(controllers={'heading': {'control_period': 0.1}}),
     'parameters.controllers.heading.control_period: needs its unit in the name: '
     'control_period_s'),
    (with_params(controllers={'depth': {'kp': 0.5}}),
     'parameters.controllers.depth.kp: needs its unit in the name: kp_rad_per_m'),
    (with_params(controllers={'heading': {'kp_rad_per_rad': {'uniform': {'low': -1,
                                                                          'high': 1}}}}),
     'parameters.controllers.heading.kp_rad_per_rad.uniform.low: parameter kp_rad_per_rad '
     '= -1.0 rad/rad is out of range [0, 100] rad/rad'),
])
def test_a_bad_campaign_is_refused_naming_the_field(doc, message):
    with pytest.raises(CampaignError) as err:
        parse_campaign(doc, 'small.yaml')
    assert message in str(err.value)


def test_the_packaged_campaigns_parse():
    folder = ROOT / 'ros2_ws/src/utm_auv_campaign/utm_auv_campaign/campaigns'
    from utm_auv_campaign.campaign_file import load_campaign
    c = load_campaign(folder / 'coefficients_20pct.yaml')
    assert c.runs == 100 and c.mission.name == 'paper'
    assert set(c.distributions) == {f'{P}.hydrodynamics.groups.{g}'
                                    for g in ('added_mass', 'damping', 'control')}
    assert load_campaign(folder / 'sea_and_trim.yaml').runs == 8


def test_draws_depend_on_the_campaign_seed_and_the_index_alone():
    a, b = small_campaign(), small_campaign()
    assert a.draw(5) == b.draw(5) and a.sensor_seed(5) == b.sensor_seed(5)
    assert a.draw(5) != a.draw(6) and a.sensor_seed(5) != a.sensor_seed(6)
    assert small_campaign(seed=12).draw(5) != a.draw(5)
    # A field added does not change the draws of the others (a stream per field).
    doc = small_doc()
    doc[P]['trim']['mass_scale'] = {'uniform': {'low': 0.99, 'high': 1.01}}
    more = parse_campaign(doc, 'more.yaml')
    assert {k: v for k, v in more.draw(5).items() if k in a.draw(5)} == a.draw(5)
    # Each draw within its distribution, over many indices.
    draws = [a.draw(i) for i in range(400)]
    am = np.array([d[f'{P}.hydrodynamics.groups.added_mass'] for d in draws])
    assert am.min() >= 0.8 and am.max() <= 1.2 and 0.97 < am.mean() < 1.03
    mq = np.array([d[f'{P}.hydrodynamics.coefficients.Mqdot'] for d in draws])
    assert mq.min() >= 0.7 and mq.max() <= 1.3 and 0.07 < mq.std() < 0.13
    direction = np.array([d[f'{P}.ocean_current.direction'] for d in draws])
    assert direction.min() >= 0.0 and direction.max() <= 2 * math.pi    # SI: rad
    laws = {d[f'{P}.controllers.heading.law'] for d in draws}
    assert laws == {'pid', 'sliding_mode'}
    assert a.draw(None) == {} and a.sensor_seed(None) == 11


def test_the_draws_reach_the_graph_inputs_exactly():
    from utm_auv_sim.vehicle_model import load_vehicle
    c = small_campaign()
    d = c.draw(3)
    run = inputs(c, 3)
    base = load_vehicle()
    g = f'{P}.hydrodynamics.groups.'
    for name, value in base.hydro.items():
        factor = {'added_mass': d[g + 'added_mass'], 'damping': d[g + 'damping'],
                  'control': 1.0}[hydro_group(name)]
        if name == 'Mqdot':
            factor *= d[f'{P}.hydrodynamics.coefficients.Mqdot']
        assert run.vehicle.hydro[name] == value * factor, name
    assert hydro_group('Zds') == 'control' and hydro_group('Xqdb2') == 'control'
    assert hydro_group('Zwdot') == 'added_mass' and hydro_group('Mq') == 'damping'
    assert run.vehicle.B == base.B * d[f'{P}.trim.buoyancy_scale'] and run.vehicle.W == base.W
    oc = run.environment['ocean_current']
    assert oc == {'enabled': True, 'speed': {'m_s': d[f'{P}.ocean_current.speed']},
                  'direction': {'rad': d[f'{P}.ocean_current.direction']}}
    k = d[f'{P}.sensors.noise_scale']
    noise = run.environment['sensor_errors']
    assert noise['compass']['noise']['std']['rad'] == pytest.approx(math.radians(0.5) * k)
    assert noise['dvl']['noise']['proportional'] == pytest.approx(0.003 * k)
    assert 'propeller' not in noise             # its noise term is off: nothing to scale
    assert run.initial.depth == d[f'{P}.initial.depth'] and run.initial.speed == 1.0
    assert run.controller_params == {'heading': {'law': d[f'{P}.controllers.heading.law']}}
    assert run.seed == c.sensor_seed(3)
    nominal = inputs(c, None)
    assert nominal.vehicle == base and nominal.controller_params == {}
    assert nominal.environment['ocean_current'] == {'enabled': False}


def test_controller_parameters_reach_the_runtime_by_core_name_and_the_nodes_by_ros_name(
        tmp_path):
    """A campaign file keys a controller parameter by its ROS name (the unit at the
    end, as controllers.yaml): the offline graph's loop runtime gets it under its core
    name, the node processes of --replay --nodes under its ROS name, as every plant
    parameter the replay sets."""
    import campaign as campaign_script
    from utm_auv_campaign.campaign_file import controller_specs
    from utm_auv_control.loop_runtime import LOOPS
    from utm_auv_sim.plant_config import PARAMETERS as PLANT
    c = small_campaign(parameters={'controllers': {
        'heading': {'kp_rad_per_rad': {'uniform': {'low': 1.2, 'high': 1.8}},
                    'law': 'sliding_mode'},
        'depth': {'control_period_s': 0.2}}})
    d = c.draw(2)
    kp = d[f'{P}.controllers.heading.kp_rad_per_rad']
    assert 1.2 <= kp <= 1.8 and f'{P}.controllers.heading.kp' not in d
    assert inputs(c, 2).controller_params == {'heading': {'kp': kp, 'law': 'sliding_mode'},
                                               'depth': {'control_period': 0.2}}
    assert fly(c, 2)['status'] == 'ok'
    assert controller_specs('heading')['kp_rad_per_rad'] is \
        LOOPS['heading'].parameter_specs()['kp']
    args = campaign_script.node_files(c, 2, tmp_path / 'files')
    given = {'--plant-arg': [], '--controller-arg': []}
    for flag, value in zip(args, args[1:]):
        if flag in given:
            given[flag].append(value)
    assert given['--controller-arg'] == [f'heading:kp_rad_per_rad:={kp!r}',
                                         'heading:law:=sliding_mode',
                                         'depth:control_period_s:=0.2']
    plant_names = {spec.ros_name for spec in PLANT.values()}
    names = [a.split(':=')[0] for a in given['--plant-arg']]
    assert set(names) <= plant_names, names
    assert {'initial_speed_m_s', 'initial_depth_m', 'initial_heading_rad', 'seed'} <= set(names)
    assert f'seed:={c.sensor_seed(2)}' in given['--plant-arg']


def test_a_row_has_the_campaign_schema_and_measured_metrics():
    rows = serial_rows()
    c = small_campaign()
    assert [list(r) for r in rows] == [schema(c)] * 8
    assert [r['index'] for r in rows] == list(range(8))
    assert all(r['status'] == 'ok' and r['state'] == 'completed' for r in rows), \
        [r['error'] for r in rows]
    for r in rows:
        # The 3 m dive from 10 m in its 20 s leg: at 12.5 m or deeper, not past 13.5 m.
        assert 12.5 <= r['max_depth_m'] < 13.5
        assert r['depth_beyond_setpoint_m'] == pytest.approx(max(0.0, r['max_depth_m'] - 13.0))
        assert r['min_altitude_m'] == pytest.approx(60.0 - r['max_depth_m'])
        assert 0.0 <= r['heading.turn.overshoot_pct'] < 50.0
        assert len(r['depth_m']) == 41 and abs(r['depth_m'][0] - r['p.initial.depth']) < 1e-9
    # Differently drawn runs differ in their metrics.
    assert len({r['max_pitch_deg'] for r in rows}) == 8


def test_serial_campaign_writes_parquet_resumes_and_summarises(tmp_path):
    c = small_campaign()
    out = Output(tmp_path, c)
    out.write(list(serial_rows()[:3]))      # an interrupted campaign: runs 0-2 written
    assert out.done() == {0, 1, 2}
    seen = []
    # Resumed (the first 5 runs asked): only runs 3 and 4 fly; nothing twice.
    again = run_campaign(c, Output(tmp_path, c), mode='serial', indices=range(5),
                         on_row=seen.append)
    assert (again.flown, again.skipped) == (2, 3)
    assert [r['index'] for r in seen] == [3, 4]
    out.finish()
    rows = [none_to_nan(r) for r in out.table().to_pylist()]
    assert [r['index'] for r in rows] == list(range(5))
    assert all(same_rows(a, b) for a, b in zip(rows, serial_rows()))
    out.write(list(serial_rows()))          # runs 0-4 again and 5-7: each index once
    rows = [none_to_nan(r) for r in out.table().to_pylist()]
    assert [r['index'] for r in rows] == list(range(8))
    # Another campaign may not write into this folder; the same one with more runs may.
    with pytest.raises(OutputError, match='holds the output of another campaign'):
        Output(tmp_path, small_campaign(seed=99))
    assert Output(tmp_path, small_campaign(runs=20)).done() == set(range(8))
    shorter = Output(tmp_path, small_campaign(runs=5)).table()      # its runs only
    assert shorter.column('index').to_pylist() == [0, 1, 2, 3, 4]
    s = summary(rows)
    assert (s['runs'], s['failures']) == (8, 0)
    values = np.array([r['max_depth_m'] for r in rows])
    m = s['metrics']['max_depth_m']
    assert (m['p5'], m['p50'], m['p95']) == tuple(np.percentile(values, [5, 50, 95]))
    assert '| max_depth_m |' in markdown(s) and '8 runs, 0 failed (0.0 %)' in markdown(s)


def test_summary_counts_failures_and_missing_values():
    rows = [dict(index=i, status='ok', state='completed', abort_reason='', x=float(i))
            for i in range(18)]
    rows.append(dict(index=18, status='ok', state='aborted', abort_reason='max depth',
                     x=math.nan))
    rows.append(dict(index=19, status='error', state='', abort_reason='', x=math.nan,
                     error='ValueError: bad'))
    s = summary(rows)
    assert s['failures'] == 2 and s['failure_rate'] == 0.1
    assert s['reasons'] == {'aborted: max depth': 1, 'error: ValueError: bad': 1}
    assert s['metrics']['x'] == {'p5': pytest.approx(0.85), 'p50': 8.5,
                                 'p95': pytest.approx(16.15), 'missing': 2}
    assert s['metrics'].keys() == {'x'}


def test_a_run_that_raises_is_an_error_row_not_a_stopped_campaign():
    # A control period over half the input timeout (1 s), which the campaign file refuses
    # (above), slipped past it: the loop refuses it when the graph is built, that run fails.
    from dataclasses import replace
    from utm_auv_campaign.campaign_file import Distribution
    path = 'parameters.controllers.heading.control_period_s'
    c = replace(small_campaign(parameters={}),
                distributions={path: Distribution(path, 'constant', (0.9,))})
    row = fly(c, 0)
    assert row['status'] == 'error' and row['error'].startswith('ValueError')
    assert 'control_period_s 0.9 must be at most half of input_timeout_s' in row['error']
    assert math.isnan(row['max_depth_m']) and row['depth_m'] == []
    assert summary([row])['failure_rate'] == 1.0


def test_replay_reflies_a_run_to_the_identical_row(tmp_path):
    c = small_campaign()
    out = Output(tmp_path / 'out', c)
    out.write(list(serial_rows()))
    out.finish()
    path = tmp_path / 'small.yaml'
    path.write_text(yaml.safe_dump(small_doc()))
    r = subprocess.run([sys.executable, str(ROOT / 'scripts/campaign.py'), str(path),
                        '--replay', '5', '--out', str(tmp_path / 'out')],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'replay of run 5: identical to the stored row' in r.stdout
    assert f"{'sensor_seed':48s} {c.sensor_seed(5)}" in r.stdout
    # The comparison has teeth: a stored row one ulp off differs.
    row = dict(serial_rows()[5])
    assert same_rows(row, fly(c, 5))
    row['max_pitch_deg'] = np.nextafter(row['max_pitch_deg'], 100.0)
    assert not same_rows(row, serial_rows()[5])


def test_the_cli_refuses_a_bad_file_before_flying(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(small_doc(runs=-3)))
    r = subprocess.run([sys.executable, str(ROOT / 'scripts/campaign.py'), str(path),
                        '--out', str(tmp_path / 'out')], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and 'runs: must be an integer' in r.stderr
    assert not (tmp_path / 'out').exists()


def test_the_cli_flies_writes_rows_summary_and_figure(tmp_path):
    from utm_auv_campaign.results import read_runs
    path = tmp_path / 'small.yaml'
    path.write_text(yaml.safe_dump(small_doc()))
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, str(ROOT / 'scripts/campaign.py'), str(path),
                        '--serial', '--runs', '2', '--out', str(out), '--no-progress'],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert '2 runs flown, 0 already in' in r.stdout
    rows = [none_to_nan(row) for row in read_runs(out)]
    assert [row['index'] for row in rows] == [0, 1]
    assert all(same_rows(a, b) for a, b in zip(rows, serial_rows()))
    summary_md = (out / 'summary.md').read_text()
    assert summary_md.startswith('**small**: 2 runs, 0 failed (0.0 %)')
    assert summary_md in r.stdout and '| depth.dive.overshoot_pct |' in summary_md
    assert (out / 'envelope.png').stat().st_size > 10_000


def test_readme_campaign_table_is_the_committed_summary_of_the_campaign_file():
    import json
    import readme_tables
    from utm_auv_campaign.campaign_file import load_campaign
    assert readme_tables.readme_block('campaign-table') == readme_tables.campaign_block(), (
        'README campaign-table is stale: python3 scripts/readme_tables.py --only '
        'campaign-table --write')
    data = json.loads((ROOT / readme_tables.CAMPAIGN_OUT / 'summary.json').read_text())
    c = load_campaign(ROOT / readme_tables.CAMPAIGN_FILE)
    assert data['fingerprint'] == c.fingerprint and data['runs'] == c.runs
    assert (ROOT / readme_tables.CAMPAIGN_OUT / 'envelope.png').stat().st_size > 10_000


def test_the_fingerprint_does_not_depend_on_where_the_files_lie(tmp_path):
    """A clone in another folder resumes the same output and agrees with the committed
    summary: the campaign and mission files copied to two folders give one fingerprint;
    a changed mission gives another."""
    from utm_auv_campaign.campaign_file import load_campaign
    mission = (ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions/paper.yaml')
    prints = []
    for folder, text in (('a', mission.read_text()), ('b/c', mission.read_text()),
                         ('d', mission.read_text().replace('depth: {m: 30}', 'depth: {m: 31}'))):
        where = tmp_path / folder
        where.mkdir(parents=True)
        (where / 'm.yaml').write_text(text)
        (where / 'c.yaml').write_text('name: c\nmission: m.yaml\nruns: 2\n')
        prints.append(load_campaign(where / 'c.yaml').fingerprint)
    assert prints[0] == prints[1] != prints[2]
