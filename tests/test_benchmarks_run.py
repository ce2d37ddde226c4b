"""Benchmarks are not tests: these only check that the fast benchmark scripts run and
print and write their fields (no timing is asserted)."""
import json
import subprocess
import sys

from ros_helpers import ROOT


def run(args, json_path):
    out = subprocess.run([sys.executable, *args, '--json', str(json_path)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout, json.loads(json_path.read_text())


def test_model_benchmark_prints_and_writes_its_fields(tmp_path):
    stdout, result = run(['benchmarks/bench_model.py', '--repeats', '2', '--steps', '50'],
                         tmp_path / 'model.json')
    assert 'RK4 step, full model (us)' in stdout
    assert result['benchmark'] == 'model_rk4_step' and result['unit'] == 'us/step'
    assert len(result['samples']) == 2 and result['min'] <= result['median'] <= result['max']


def test_batch_benchmark_prints_and_writes_its_fields(tmp_path):
    stdout, result = run(['benchmarks/bench_batch.py', '--sizes', '10', '--repeats', '1',
                          '--scaling-n', '10', '--short', '1', '--long', '2',
                          '--scaling-repeats', '1'], tmp_path / 'batch.json')
    assert 'veh-steps/s' in stdout and 'cost ratio' in stdout
    assert result['benchmark'] and result['throughput'] and result['scaling']


def test_offline_benchmark_prints_and_writes_its_fields(tmp_path):
    stdout, result = run(['benchmarks/bench_offline.py', '--repeats', '1'],
                         tmp_path / 'offline.json')
    assert 'real-time factor' in stdout and 'Where the time goes' in stdout
    assert result['samples_in_trace'] == 3501            # 350 s at 10 Hz, both ends
    parts = {row['part'] for row in result['profile_split']}
    assert any(p.startswith('model RK4 step') for p in parts)
    assert abs(sum(row['share'] for row in result['profile_split']) - 1.0) < 1e-9


def test_link_benchmark_prints_and_writes_its_fields(tmp_path):
    import netns
    import pytest
    why = netns.unavailable() or netns.ensure_nftables()
    if why:
        pytest.skip(why)
    stdout, result = run(['benchmarks/bench_link.py', '--seconds', '2', '--losses', '0,20'],
                         tmp_path / 'link.json')
    assert 'longest gap' in stdout and 'best_effort' in stdout
    rows = result['results']
    assert [(r['loss_pct'], r['qos']) for r in rows] == [
        (0, 'reliable'), (0, 'best_effort'), (20, 'reliable'), (20, 'best_effort')]
    assert all(r['published'] >= 15 and 'latency_ms_p99' in r for r in rows)
