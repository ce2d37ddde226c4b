"""scripts/readme_tables.py: the README's sensor table is the plant's default environment
file, tables follow their sources, --check/--write on marked blocks."""
import re
import sys

import pytest
import yaml

import mission_report
import readme_tables
import synthetic_bag
from ros_helpers import ROOT


def rows(table: str) -> dict:
    """sensor label -> (on by default, given but off) cells."""
    out = {}
    for line in table.splitlines()[2:]:
        if line.startswith('| '):
            cells = [c.strip() for c in line.strip('|').split('|')]
            out[cells[0]] = (cells[1], cells[2])
    return out


def test_readme_sensor_table_is_the_default_environment_file():
    assert readme_tables.readme_block('sensor-table') == readme_tables.sensor_block(), (
        'README sensor-table is stale: python3 scripts/readme_tables.py --only sensor-table '
        '--write')


def test_default_sensor_table_numbers():
    r = rows(readme_tables.sensor_table())
    assert r['compass'] == ('0.5° RMS noise, 0.002°/√s bias random walk, 0.1° resolution',
                            '1° bias')
    # Noise density 0.01 deg/s/sqrt(Hz) at the plant's 10 Hz: 0.0316 deg/s per sample.
    assert r['gyro'][0].startswith('0.01 °/s/√Hz noise density (0.032 °/s at 10 Hz)')
    assert '1000 ppm scale' in r['gyro'][1]
    # 500 Pa of 50 bar = 0.01 %; / (1025 kg/m^3 * 9.81 m/s^2) = 4.97 cm.
    assert r['pressure'][0] == ('500 Pa RMS noise (0.01 % of a 50 bar full scale, ≈ 5 cm), '
                                '100 Pa resolution')
    # Bursts of 3 starting with p = 0.005: 0.015 / 1.01 = 1.49 % of the samples lost.
    assert r['DVL'][0].endswith('dropout bursts of 3 at p = 0.5 % (1.5 % of the samples)')
    assert r['propeller'] == ('256 pulses per revolution (2.3 rpm at 10 Hz)', '—')


def test_sensor_table_follows_the_environment_file(tmp_path):
    env = tmp_path / 'environment.yaml'
    env.write_text(yaml.safe_dump({'sensor_errors': {
        'enabled': True,
        'compass': {'noise': {'enabled': True, 'std': {'deg': 1.5}}},
        'pressure': {'bias': {'enabled': True, 'value': {'kpa': 2.0}}},
        'dvl': {'dropout': {'enabled': False, 'probability': 0.01, 'burst_length': 1}},
        'gyro': {'enabled': False},
    }}))
    r = rows(readme_tables.sensor_table(env))
    assert r['compass'][0].startswith('1.5° RMS noise, ')
    assert '2000 Pa bias (0.04 % FS, ≈ 0.2 m)' in r['pressure'][0]
    assert 'bias' not in r['pressure'][1]
    assert r['DVL'][1].endswith('1 % dropout')
    assert 'dropout' not in r['DVL'][0]
    assert r['gyro'][0] == '—' and 'noise density' in r['gyro'][1]   # sensor switched off
    env.write_text(yaml.safe_dump({'sensor_errors': {'enabled': False}}))
    assert all(on == '—' for on, _ in rows(readme_tables.sensor_table(env)).values())


def test_sensor_table_refuses_what_the_plant_refuses(tmp_path):
    env = tmp_path / 'environment.yaml'
    env.write_text(yaml.safe_dump({'sensor_errors': {'compass': {'noise': {
        'std': {'deg': 0.1}}}}}))
    with pytest.raises(ValueError, match='enabled is required'):
        readme_tables.sensor_table(env)


def readme_copy(tmp_path, name, content):
    text = readme_tables.README.read_text()
    path = tmp_path / 'README.md'
    path.write_text(readme_tables.replace_block(text, name, content))
    return path


def test_check_lists_a_stale_table_and_write_fixes_it(tmp_path, capsys):
    readme = readme_copy(tmp_path, 'sensor-table', '| stale |\n')
    args = ['--only', 'sensor-table', '--readme', str(readme)]
    assert readme_tables.main(['--check', *args]) == 1
    assert 'stale' in capsys.readouterr().err and 'sensor-table' in readme.read_text()
    assert readme_tables.main(['--write', *args]) == 0
    assert readme_tables.readme_block('sensor-table', readme.read_text()) == \
        readme_tables.sensor_block()
    assert readme_tables.main(['--check', *args]) == 0
    # Everything outside the block is untouched.
    assert readme.read_text() == readme_tables.replace_block(
        readme_tables.README.read_text(), 'sensor-table', readme_tables.sensor_block())


def test_missing_markers_exit_2(tmp_path, capsys):
    readme = tmp_path / 'README.md'
    readme.write_text('# nothing here\n')
    assert readme_tables.main(['--check', '--only', 'sensor-table', '--readme',
                               str(readme)]) == 2
    assert '<!-- sensor-table:begin -->' in capsys.readouterr().err


def test_paper_table_from_a_bag(tmp_path, capsys):
    bag = synthetic_bag.write_bag(tmp_path / 'bag')
    data = mission_report.read_bag(bag)
    block = readme_tables.paper_table(data)
    metrics = mission_report.manoeuvre_metrics(data)
    assert block.startswith(mission_report.metrics_table(metrics) + '\n'
                            + mission_report.activity_table(metrics) + '\n')
    assert '| depth 10 → 12 m at t = 100 s | 16.5 s | 0.32 m (16.0 %) |' in block
    args = ['--only', 'paper-table', '--bag', str(bag)]
    # The real README holds the paper mission's table, not this bag's: stale.
    stale = readme_copy(tmp_path, 'paper-table', readme_tables.readme_block('paper-table'))
    assert readme_tables.main(['--check', *args, '--readme', str(stale)]) == 1
    assert 'paper-table' in capsys.readouterr().err
    fresh = readme_copy(tmp_path, 'paper-table', block)
    assert readme_tables.main(['--check', *args, '--readme', str(fresh)]) == 0


def test_paper_table_refuses_a_bag_without_a_mission(tmp_path, capsys):
    bag = synthetic_bag.write_bag(tmp_path / 'bag', mission=False, stop_s=5.0)
    assert readme_tables.main(['--only', 'paper-table', '--bag', str(bag)]) == 1
    assert 'no manoeuvre' in capsys.readouterr().err


def test_performance_and_link_tables_are_those_of_the_committed_results():
    """The README's Performance table is rendered from benchmarks/results/*.json (the
    last measured run of each benchmark, committed), and its link table from
    benchmarks/results/link.json: a new measurement without the README regenerated
    (python3 scripts/readme_tables.py --only perf-table --write; bench_link.py
    --readme-from-json) fails here."""
    import json
    import re
    sys.path.insert(0, str(ROOT / 'benchmarks'))
    import bench_link
    assert readme_tables.readme_block('perf-table') == readme_tables.perf_table(), (
        'README perf-table is stale: python3 scripts/readme_tables.py --only perf-table '
        '--write')
    saved = json.loads((ROOT / 'benchmarks/results/link.json').read_text())
    text = readme_tables.README.read_text()
    block = re.search(r'<!-- link-table:begin -->\n(.*?)<!-- link-table:end -->', text,
                      re.S).group(1)
    assert block == bench_link.link_table(saved['results'], saved['rate_hz'],
                                          saved['seconds'])
    # Every committed result has its measurement date in the table.
    for name, _ in readme_tables.PERF_BENCHMARKS:
        path = ROOT / 'benchmarks/results' / f'{name}.json'
        if path.exists():
            date = json.loads(path.read_text())['measured_utc'][:10]
            assert f'({date})' in readme_tables.readme_block('perf-table'), name


def test_offline_profile_table_is_that_of_the_committed_result():
    """The split of the offline graph's time (benchmarks/bench_offline.py) in the README
    is the committed benchmarks/results/offline.json (python3 scripts/readme_tables.py
    --only offline-profile-table --write after a run)."""
    table = readme_tables.offline_profile_table()
    assert readme_tables.readme_block('offline-profile-table') == table, (
        'README offline-profile-table is stale: python3 scripts/readme_tables.py --only '
        'offline-profile-table --write')
    shares = [float(line.split('|')[3].strip(' %')) for line in table.splitlines()
              if line.startswith('| ') and line.endswith('% |')]
    assert len(shares) >= 5 and abs(sum(shares) - 100.0) < 0.5


def test_readme_guidance_parameter_table_is_the_declarations():
    """The README's guidance parameter table is rendered from the node's declarations:
    every parameter under its ROS name, the default in full (101325 Pa, not 101300), the
    unit and the range or the choices."""
    from utm_auv_guidance.guidance_node import PARAMETERS
    block = readme_tables.readme_block('guidance-parameter-table')
    assert block == readme_tables.guidance_parameter_block(), (
        'README guidance-parameter-table is stale: python3 scripts/readme_tables.py '
        '--only guidance-parameter-table --write')
    cells = {}
    for line in block.splitlines():
        if line.startswith('| `'):
            row = [c.strip() for c in re.split(r'(?<!\\)\|', line.strip('|'))]
            cells[row[0].strip('`')] = row[1:]
    assert list(cells) == [spec.ros_name for spec in PARAMETERS.values()]
    assert cells['ilos_gain_m_s'][:3] == ['0.6', 'm/s', '[0, 10]']
    assert cells['alos_gain_rad_per_m_per_s'][:3] == ['0.0015', 'rad/(m s)', '[0, 1]']
    assert cells['atmospheric_pressure_pa'][:3] == ['101325', 'Pa', '[80000, 110000]']
    assert cells['max_crab_rad'][0] == '0.523599'                       # 30 deg
    assert cells['law'][:3] == ['`alos`', '—', '`los` or `ilos` or `alos`']
    assert cells['trusted_sources'][3] == \
        r"the only publishers whose messages are used, 'topic=node[\|node]'"


def test_instant_table_is_that_of_the_committed_result():
    """The split of one lockstep instant (benchmarks/bench_instant.py) in the README is
    the committed benchmarks/results/instant.json, with the graph before the cuts
    (instant_before.json) beside it: every row's 'all' is the sum of the processes, and
    the rows add up to the CPU per instant (python3 scripts/readme_tables.py --only
    instant-table --write after a run)."""
    import json
    table = readme_tables.instant_table()
    assert readme_tables.readme_block('instant-table') == table, (
        'README instant-table is stale: python3 scripts/readme_tables.py --only '
        'instant-table --write')
    data = json.loads((ROOT / 'benchmarks/results/instant.json').read_text())
    rows = [[c.strip() for c in line.strip('|').split('|')] for line in table.splitlines()
            if line.startswith('| ') and not line.startswith('| part')]
    body, total = rows[:-1], rows[-1]
    n = len([k for k, _ in readme_tables.INSTANT_PROCESSES if k in data['profile']])
    assert total[0] == 'CPU per instant' and len(body) >= 10
    for row in body:
        procs = [float(x) for x in row[1:1 + n]]
        assert abs(sum(procs) - float(row[1 + n])) <= n, row      # cells rounded to 1 us
    totals = [float(x.strip('*')) for x in total[1:]]
    assert abs(sum(totals[:n]) - totals[n]) <= n
    assert abs(sum(float(row[1 + n]) for row in body) - totals[n]) <= len(body)
    before = ROOT / 'benchmarks/results/instant_before.json'
    if before.exists():
        assert f"all, before ({json.loads(before.read_text())['measured_utc'][:10]})" in table
    assert f"x{data['rtf']['bag']['median']:.1f}" in table
