"""Sensor error models (utm_auv_sim.sensor_errors), with numbers: noise statistics,
exact bias / scale factor / quantisation, random-walk growth, latency, dropout,
seeding, configuration errors."""
import math
import os
import subprocess
import sys
import zlib

import numpy as np
import pytest

from utm_auv_sim import sensor_errors as se
from utm_auv_sim.sensor_errors import (DEFAULTS, DelayLine, SensorErrorConfig,
                                       SensorErrorConfigError, SensorErrorModel,
                                       build_error_models)

DEG = math.pi / 180.0
TWO_PI = 2.0 * math.pi
STEP_NS = 10_000_000              # 100 Hz integration
RATES = {name: 10.0 for name in se.SENSORS}


def model(sensor, spec, seed=1, rate_hz=10.0, defaults=None):
    return SensorErrorModel(SensorErrorConfig.from_dict(sensor, spec, rate_hz, defaults), seed)


def run(m, true_values, period_ns=100_000_000, t0_ns=0):
    """corrupt() a sequence of true values at a fixed period; the Sample list."""
    return [m.corrupt(t0_ns + k * period_ns, x) for k, x in enumerate(true_values)]


def values(samples):
    return np.array([s.value for s in samples], dtype=float)


TRUE = {'compass': 1.234, 'gyro': (0.01, -0.02, 0.003), 'inclinometer': (0.05, -0.1),
        'pressure': 2.0e5, 'dvl': (1.5, -0.1, 0.02), 'propeller': 120.0}


# ============================================================== ideal output
@pytest.mark.parametrize('sensor', sorted(se.SENSORS))
def test_every_term_disabled_is_exactly_ideal(sensor):
    rng = np.random.default_rng(5)
    # (a) each term present with non-zero parameters but enabled: false
    spec = {term: dict(DEFAULTS[sensor][term], enabled=False) for term in se.TERMS}
    # (b) the defaults with the sensor switched off, (c) no defaults at all
    models = [model(sensor, spec), model(sensor, {'enabled': False}, defaults=DEFAULTS),
              model(sensor, {}), build_error_models({'enabled': False}, 3, RATES)[sensor]]
    for m in models:
        assert m.config.ideal
        for k in range(200):
            base = TRUE[sensor]
            x = (float(base + rng.normal()) if isinstance(base, float)
                 else tuple(float(v + rng.normal()) for v in base))
            s = m.measure(k * 100_000_000, x)
            assert s.value == x and type(s.value) is type(x) and not s.dropped
            assert m.release(k * 100_000_000) == [s]        # no latency: released at once


def test_ideal_none_stays_none():
    m = model('dvl', {'noise': {'enabled': True, 'std': {'m_s': 0.01}}})
    s = m.corrupt(0, None)
    assert s.value is None and not s.dropped and not s.valid


# ============================================================== white noise
def test_white_noise_statistics_20000_samples():
    """Mean within 0.03 std (4.2 standard errors) and std within 5 % (the standard
    error of a std over 20,000 samples is 0.5 %)."""
    std = 0.01
    m = model('gyro', {'noise': {'enabled': True, 'std': {'rad_s': std}}}, seed=11)
    true = (0.1, -0.2, 0.05)
    y = values(run(m, [true] * 20_000))
    err = y - np.array(true)
    assert np.all(np.abs(err.mean(axis=0)) < 0.03 * std)
    assert np.all(np.abs(err.std(axis=0) / std - 1.0) < 0.05)
    # the three axes are independent
    c = np.corrcoef(err.T)
    assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.03)


def test_noise_density_gives_std_density_sqrt_rate():
    d = 0.01 * DEG
    cfg = SensorErrorConfig.from_dict('gyro', {'noise': {'enabled': True, 'density': {
        'deg_s_per_sqrt_hz': 0.01}}}, rate_hz=25.0, defaults=None)
    assert cfg.noise.std == d * 5.0
    y = values(run(SensorErrorModel(cfg, 2), [(0.0, 0.0, 0.0)] * 20_000, 40_000_000))
    assert np.all(np.abs(y.std(axis=0) / (d * 5.0) - 1.0) < 0.05)


@pytest.mark.parametrize('v', [(2.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.2, -1.6, 0.0)])
def test_dvl_noise_is_percent_of_speed_plus_constant(v):
    """0.3 % of speed + 1 mm/s per axis: sigma = 0.001 + 0.003 |v| (|v| = 2 m/s -> 7 mm/s)."""
    m = model('dvl', {'noise': {'enabled': True, 'std': {'mm_s': 1}, 'proportional': 0.003}},
              4)
    sigma = 0.001 + 0.003 * math.hypot(*v)
    err = values(run(m, [v] * 20_000)) - np.array(v)
    assert np.all(np.abs(err.mean(axis=0)) < 0.03 * sigma)
    assert np.all(np.abs(err.std(axis=0) / sigma - 1.0) < 0.05)


# ============================================================== bias, scale factor
def test_bias_and_scale_factor_are_exact():
    spec = {'bias': {'enabled': True, 'value': {'rad_s': [0.001, -0.002, 0.0005]}},
            'scale_factor': {'enabled': True, 'ppm': [1000.0, -500.0, 250.0]}}
    m = model('gyro', spec)
    assert m.config.scale_factor.fraction == (1000e-6, -500e-6, 250e-6)
    rng = np.random.default_rng(0)
    for k in range(500):
        x = tuple(float(v) for v in rng.normal(0.0, 0.3, 3))
        y = m.corrupt(k, x).value
        assert y == tuple((1.0 + s) * xi + b for xi, s, b in
                          zip(x, (1000e-6, -500e-6, 250e-6), (0.001, -0.002, 0.0005)))
    # scalar parameters apply to every axis; fraction is the same as ppm / 1e6
    m = model('dvl', {'bias': {'enabled': True, 'value': {'m_s': 0.01}},
                      'scale_factor': {'enabled': True, 'fraction': 0.002}})
    assert m.corrupt(0, (1.0, 2.0, -3.0)).value == (1.002 * 1.0 + 0.01, 1.002 * 2.0 + 0.01,
                                                    1.002 * -3.0 + 0.01)
    m = model('pressure', {'bias': {'enabled': True, 'value': {'pa': 5000.0}}})
    assert m.corrupt(0, 2.0e5).value == 2.05e5


# ============================================================== quantisation
def test_quantisation_step_is_exact():
    step = 100.0
    m = model('pressure', {'quantisation': {'enabled': True, 'step': {'pa': step}},
                           'noise': {'enabled': True, 'std': {'pa': 500.0}}}, seed=9)
    x = np.linspace(1.0e5, 4.0e5, 3001)
    y = values(run(m, [float(v) for v in x]))
    k = np.round(y / step)
    assert np.array_equal(k * step, y)                       # exact multiples of the step
    assert set(np.diff(np.unique(y)) / step) <= set(range(1, 100))
    # without noise: the nearest multiple, |error| <= step / 2
    m = model('pressure', {'quantisation': {'enabled': True, 'step': {'pa': step}}})
    y = values(run(m, [float(v) for v in x]))
    assert np.all(np.abs(y - x) <= step / 2) and np.array_equal(np.floor(x / step + 0.5) * step, y)
    t = 10**12
    assert m.corrupt(t, 150.0).value == 200.0 and m.corrupt(t + 1, 149.9).value == 100.0


def test_propeller_counter_resolution_from_pulses_per_revolution():
    m = model('propeller', {'quantisation': {'enabled': True, 'pulses_per_revolution': 256}},
              rate_hz=10.0)
    step = TWO_PI * 10.0 / 256                               # 0.2454 rad/s
    assert m.config.quantisation.step == step
    assert m.corrupt(0, 100.0).value == math.floor(100.0 / step + 0.5) * step
    assert abs(m.corrupt(1, 100.0).value - 100.0) <= step / 2


def test_compass_wraps_and_quantises_on_0_2pi():
    step = 0.1 * DEG
    m = model('compass', {'quantisation': {'enabled': True, 'step': {'deg': 0.1}},
                          'noise': {'enabled': True, 'std': {'deg': 2.0}}}, seed=3)
    y = values(run(m, [TWO_PI - 1e-4, 1e-4] * 5000))
    assert np.all((y >= 0.0) & (y < TWO_PI))
    assert np.all(np.round(y / step) * step == y)
    err = np.array([math.remainder(a - b, TWO_PI) for a, b in zip(y, [TWO_PI - 1e-4, 1e-4] * 5000)])
    assert abs(err.std() / (2.0 * DEG) - 1.0) < 0.05      # no jump of 2 pi in the error
    m = model('compass', {'quantisation': {'enabled': True, 'step': {'rad': step}}})
    assert m.corrupt(0, TWO_PI - 0.01 * DEG).value == 0.0     # rounds to 360 deg -> 0


# ============================================================== bias random walk
def test_bias_random_walk_grows_as_sigma_sqrt_t():
    """600 seeds x 3 axes: the std of the random-walk bias at t is sigma sqrt(t) within
    8 % (standard error 1.7 %); it is zero at the first sample; variance is linear in t."""
    sigma = 0.01
    times = np.array([0.0, 1.0, 4.0, 25.0, 100.0])
    out = []
    for seed in range(600):
        m = model('gyro', {'bias_random_walk': {'enabled': True,
                                                'std': {'rad_s_per_sqrt_s': sigma}}},
                  seed=seed)
        # irregular sampling: the growth follows the stamps, not the sample count
        stamps = [0, 500_000_000, 1_000_000_000, 4_000_000_000, 10_000_000_000,
                  25_000_000_000, 60_000_000_000, 100_000_000_000]
        row = {t: m.corrupt(t, (0.0, 0.0, 0.0)).value for t in stamps}
        out.append([row[int(t * 1e9)] for t in times])
    b = np.array(out)                                    # seed, time, axis
    assert np.all(b[:, 0, :] == 0.0)
    per_time = b.transpose(1, 0, 2).reshape(len(times), -1)     # 1800 values per time
    expected = sigma * np.sqrt(times[1:])
    ratio = per_time[1:].std(axis=1) / expected
    assert np.all(np.abs(ratio - 1.0) < 0.08), ratio
    # zero mean: within 4.5 standard errors (sigma sqrt(t) / sqrt(1800))
    assert np.all(np.abs(per_time[1:].mean(axis=1)) < 4.5 * expected / math.sqrt(1800))
    # no noise: the output is exactly the random-walk bias
    m = model('compass', {'bias_random_walk': {'enabled': True, 'std': {'rad_per_sqrt_s': 0.001}}})
    for k in range(10):
        s = m.corrupt(k * 10**9, 1.0)
        assert s.value == 1.0 + m.random_walk_bias[0]


# ============================================================== latency
def test_latency_step_appears_after_the_delay_with_its_measurement_stamp():
    """10 Hz DVL on a 100 Hz plant, delay 0.15 s: a step of the true surge speed at
    t = 2.0 s is published at exactly 2.15 s, stamped 2.0 s; every sample is released
    exactly 150 ms after its stamp, in order, none lost."""
    m = model('dvl', {'latency': {'enabled': True, 'delay': {'s': 0.15}}})
    assert m.config.latency.delay_ns == 150_000_000
    published = []                                    # (t_release, stamp, u)
    for i in range(401):
        t = i * STEP_NS
        if i % 10 == 0:
            u = 1.5 if t >= 2_000_000_000 else 1.0
            m.measure(t, (u, 0.0, 0.0))
        published += [(t, s.stamp_ns, s.value[0]) for s in m.release(t)]
    assert all(tr - ts == 150_000_000 for tr, ts, _ in published)
    assert [ts for _, ts, _ in published] == [k * 100_000_000 for k in range(len(published))]
    first = next(p for p in published if p[2] == 1.5)
    assert first[:2] == (2_150_000_000, 2_000_000_000)
    assert all(u == 1.0 for tr, _, u in published if tr < 2_150_000_000)
    assert len(published) == 39 and len(m.delay_line) == 2    # 3.9 s and 4.0 s still held
    assert m.next_release_ns() == 3_900_000_000 + 150_000_000


def test_latency_off_grid_is_released_at_the_next_step():
    m = model('compass', {'latency': {'enabled': True, 'delay': {'s': 0.155}}})
    m.measure(0, 1.0)
    assert m.release(150_000_000) == [] and m.release(154_999_999) == []
    (s,) = m.release(160_000_000)
    assert s.stamp_ns == 0 and s.value == 1.0


def test_delay_line():
    d = DelayLine(100)
    for t, v in ((0, 'a'), (50, 'b'), (50, 'c'), (120, 'd')):
        d.push(t, v)
    assert d.pop_due(99) == [] and d.pop_due(150) == [(0, 'a'), (50, 'b'), (50, 'c')]
    assert d.next_release_ns() == 220 and d.pop_due(220) == [(120, 'd')] and len(d) == 0
    with pytest.raises(ValueError, match='older than'):
        d.push(200, 'x')
        d.push(199, 'y')
    with pytest.raises(TypeError, match='integer nanoseconds'):
        d.push(1.5, 'z')
    with pytest.raises(ValueError):
        DelayLine(-1)


# ============================================================== dropout
def test_dropout_rate_and_burst_length():
    """p = 2 % per sample, bursts of 4: lost fraction p N / (1 + p (N - 1)) = 7.55 %
    within 10 % over 50,000 samples (standard error ~2 %); every run of lost samples is
    a whole number of bursts; the burst start rate per available sample is p within 10 %."""
    p, n = 0.02, 4
    m = model('dvl', {'dropout': {'enabled': True, 'probability': p, 'burst_length': n}}, 8)
    samples = run(m, [(1.0, 0.0, 0.0)] * 50_000)
    lost = np.array([s.dropped for s in samples])
    assert all(s.value is None for s in samples if s.dropped)
    assert all(s.value == (1.0, 0.0, 0.0) for s in samples if not s.dropped)
    expected = p * n / (1 + p * (n - 1))
    assert m.config.dropout.expected_fraction() == pytest.approx(expected)
    assert abs(lost.mean() / expected - 1.0) < 0.10
    assert m.dropped_count == lost.sum() and m.sample_count == 50_000
    # run lengths
    edges = np.flatnonzero(np.diff(np.concatenate(([0], lost.astype(int), [0]))))
    runs = edges[1::2] - edges[::2]
    assert np.all(runs % n == 0) and np.mean(runs == n) > 0.9
    starts = lost.sum() / n
    available = (~lost).sum() + starts        # samples at which a burst could start
    assert abs(starts / available / p - 1.0) < 0.10


def test_dropout_burst_of_one_is_independent_per_sample():
    m = model('gyro', {'dropout': {'enabled': True, 'probability': 0.1}}, 2)
    lost = np.array([s.dropped for s in run(m, [(0.0, 0.0, 0.0)] * 20_000)])
    assert abs(lost.mean() - 0.1) < 0.01                # 4.7 standard errors
    both = np.mean(lost[1:] & lost[:-1])
    assert abs(both - 0.01) < 0.003


# ============================================================== seeds
def default_models(seed, config=None):
    return build_error_models(config, seed, RATES)


def sample_all(models, n=300):
    out = {name: [] for name in models}
    for k in range(n):
        t = k * 100_000_000
        for name, m in models.items():
            out[name].append(m.measure(t, TRUE[name]))
            m.release(t)
    return out


def test_same_seed_identical_different_seed_different():
    a, b, c = (sample_all(default_models(s)) for s in (42, 42, 43))
    assert a == b                                        # bit-identical (float equality)
    for name in ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl'):
        assert a[name] != c[name], name
    # the propeller has only quantisation by default: deterministic, seed-free
    assert a['propeller'] == c['propeller']


def test_switching_one_sensor_or_term_off_leaves_the_others_unchanged():
    base = sample_all(default_models(7))
    no_compass_noise = sample_all(default_models(7, {'compass': {
        'noise': {'enabled': False}}}))
    for name in ('gyro', 'inclinometer', 'pressure', 'dvl', 'propeller'):
        assert no_compass_noise[name] == base[name], name
    assert no_compass_noise['compass'] != base['compass']
    # compass without its noise = the same random walk + quantisation
    assert sample_all(default_models(7, {'gyro': {'enabled': False}}))['compass'] == \
        base['compass']
    # DVL dropout off: every sample the dropout run kept is unchanged
    dvl_drop = run(model('dvl', {'noise': DEFAULTS['dvl']['noise'],
                                 'dropout': {'enabled': True, 'probability': 0.05,
                                             'burst_length': 3}}, 5), [TRUE['dvl']] * 3000)
    dvl_nodrop = run(model('dvl', {'noise': DEFAULTS['dvl']['noise']}, 5), [TRUE['dvl']] * 3000)
    kept = [(a, b) for a, b in zip(dvl_drop, dvl_nodrop) if not a.dropped]
    assert 2500 < len(kept) < 3000 and all(a == b for a, b in kept)
    # random walk off does not change the white noise: difference = the walk exactly
    rw = model('gyro', {'noise': {'enabled': True, 'std': {'rad_s': 0.01}},
                        'bias_random_walk': {'enabled': True, 'std': {'rad_s_per_sqrt_s': 0.001}}},
               6)
    nw = model('gyro', {'noise': {'enabled': True, 'std': {'rad_s': 0.01}}}, 6)
    for k in range(100):
        a, b = rw.corrupt(k * 10**8, (0.0, 0.0, 0.0)).value, nw.corrupt(k * 10**8, (0.0,) * 3).value
        assert a == tuple(x + w for x, w in zip(b, rw.random_walk_bias))


def test_lock_loss_does_not_shift_the_noise_stream():
    spec = {'noise': {'enabled': True, 'std': {'m_s': 0.01}}}
    a = run(model('dvl', spec, 3), [(1.0, 0.0, 0.0)] * 100)
    b = run(model('dvl', spec, 3), [(1.0, 0.0, 0.0)] * 40 + [None] * 20 + [(1.0, 0.0, 0.0)] * 40)
    assert all(s.value is None for s in b[40:60])
    assert a[:40] == b[:40] and a[60:] == b[60:]


def test_streams_are_derived_from_seed_and_name():
    a = se.make_rng(5, 'gyro', 'noise').standard_normal(4)
    assert np.array_equal(a, se.make_rng(5, 'gyro', 'noise').standard_normal(4))
    assert not np.array_equal(a, se.make_rng(5, 'compass', 'noise').standard_normal(4))
    assert not np.array_equal(a, se.make_rng(5, 'gyro', 'dropout').standard_normal(4))
    assert se.stable_hash('gyro') == zlib.crc32(b'gyro')


def test_streams_do_not_depend_on_python_hash_randomisation():
    code = ('from utm_auv_sim import sensor_errors as se; '
            "print(repr(se.make_rng(5, 'gyro', 'noise').standard_normal(3).tolist()))")
    here = repr(se.make_rng(5, 'gyro', 'noise').standard_normal(3).tolist())
    env = dict(os.environ, PYTHONHASHSEED='12345',
               PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == here


# ============================================================== defaults
def test_defaults_build_and_are_modest():
    models = default_models(1)
    assert set(models) == set(se.SENSORS) == set(DEFAULTS)
    g = models['gyro'].config
    assert g.noise.std == pytest.approx(0.01 * DEG * math.sqrt(10.0))     # 0.032 deg/s
    assert models['compass'].config.noise.std == pytest.approx(0.5 * DEG)
    p = models['pressure'].config
    assert p.noise.std == 500.0 and p.quantisation.step == 100.0 and not p.bias.enabled
    d = models['dvl'].config
    assert (d.noise.std, d.noise.proportional) == (0.001, 0.003)
    assert d.dropout.enabled and d.dropout.expected_fraction() < 0.02
    assert not any(m.config.latency.enabled for m in models.values())
    assert not any(m.config.bias.enabled or m.config.scale_factor.enabled
                   for m in models.values())
    assert models['propeller'].config.quantisation.step == pytest.approx(TWO_PI * 10 / 256)


# ============================================================== validation
@pytest.mark.parametrize('sensor, spec, rate, message', [
    ('sonar', {}, None, r"unknown sensor 'sonar'"),
    ('gyro', {'nosie': {}}, None, r"sensor_errors.gyro: unknown error term\(s\) \['nosie'\]"),
    ('gyro', {'noise': {'enabled': True, 'sdt': 1}}, None,
     r"sensor_errors.gyro.noise: unknown key\(s\) \['sdt'\]"),
    ('gyro', {'noise': {'std': {'deg_s': 0.1}}}, None,
     r'sensor_errors.gyro.noise: enabled is required'),
    ('gyro', {'noise': {'enabled': 'yes', 'std': {'deg_s': 0.1}}}, None,
     r'sensor_errors.gyro.noise.enabled must be true or false'),
    ('gyro', {'enabled': 1}, None, r'sensor_errors.gyro.enabled must be true or false'),
    ('gyro', {'noise': True}, None, r'sensor_errors.gyro.noise must be a mapping'),
    ('compass', {'noise': {'enabled': True, 'std': {'deg': -0.1}}}, None,
     r'^sensor_errors.compass.noise.std.deg: must be >= 0 deg, got -0.1$'),
    ('compass', {'noise': {'enabled': True, 'std': {'rad': float('nan')}}}, None,
     r'^sensor_errors.compass.noise.std.rad: must be finite, got nan$'),
    ('compass', {'noise': {'enabled': True}}, None,
     r'sensor_errors.compass.noise: needs one of std, density'),
    ('gyro', {'noise': {'enabled': True, 'std': {'deg_s': 0.1},
                        'density': {'deg_s_per_sqrt_hz': 0.1}}}, 10.0,
     r'sensor_errors.gyro.noise: give only one of std, density'),
    ('gyro', {'noise': {'enabled': True, 'density': {'rad_s_per_sqrt_hz': 0.1}}}, None,
     r'sensor_errors.gyro.noise.density needs the sensor rate'),
    ('gyro', {'noise': {'enabled': True, 'density': {'deg_s': 0.1}}}, 10.0,
     r"^sensor_errors.gyro.noise.density: unknown unit 'deg_s' \(expected deg_s_per_sqrt_hz "
     r"or rad_s_per_sqrt_hz\)$"),
    ('gyro', {'bias': {'enabled': True, 'value': {'deg_s': [0.1, 0.2]}}}, None,
     r'^sensor_errors.gyro.bias.value.deg_s: must be one number or a list of 3, got 2 values$'),
    ('gyro', {'bias': {'enabled': True}}, None, r'sensor_errors.gyro.bias: needs value'),
    ('gyro', {'bias_random_walk': {'enabled': True, 'std': {'rad_s_per_sqrt_s': [0.1, -0.1,
                                                                                0.1]}}},
     None, r'^sensor_errors.gyro.bias_random_walk.std.rad_s_per_sqrt_s\[1\]: must be >= 0 '),
    ('dvl', {'scale_factor': {'enabled': True, 'fraction': 0.1, 'ppm': 5}}, None,
     r'sensor_errors.dvl.scale_factor: give only one of fraction, ppm'),
    ('dvl', {'scale_factor': {'enabled': True, 'fraction': -1.0}}, None,
     r'sensor_errors.dvl.scale_factor.fraction: a scale factor of -100 %'),
    ('pressure', {'quantisation': {'enabled': True, 'step': {'pa': 0.0}}}, None,
     r'^sensor_errors.pressure.quantisation.step.pa: must be > 0 Pa, got 0.0$'),
    ('propeller', {'quantisation': {'enabled': True, 'pulses_per_revolution': 25.5}}, 10.0,
     r'sensor_errors.propeller.quantisation.pulses_per_revolution must be an integer'),
    ('propeller', {'quantisation': {'enabled': True, 'pulses_per_revolution': 256}}, None,
     r'pulses_per_revolution needs the sensor rate'),
    ('dvl', {'latency': {'enabled': True, 'delay': {'s': -0.1}}}, None,
     r'^sensor_errors.dvl.latency.delay.s: must be >= 0 s, got -0.1$'),
    ('dvl', {'latency': {'enabled': True, 'delay': {'s': 4000}}}, None,
     r'^sensor_errors.dvl.latency.delay.s: must be <= 3600 s, got 4000$'),
    ('dvl', {'latency': {'enabled': True}}, None, r'sensor_errors.dvl.latency: needs delay'),
    ('dvl', {'dropout': {'enabled': True, 'probability': 1.5}}, None,
     r'sensor_errors.dvl.dropout.probability must be <= 1'),
    ('dvl', {'dropout': {'enabled': True, 'probability': 0.1, 'burst_length': 0}}, None,
     r'sensor_errors.dvl.dropout.burst_length must be an integer >= 1'),
    ('dvl', {'dropout': {'enabled': False, 'probability': 0.1, 'burst_length': True}}, None,
     r'sensor_errors.dvl.dropout.burst_length must be an integer >= 1'),
    ('dvl', [1, 2], None, r'sensor_errors.dvl must be a mapping'),
    ('dvl', {}, -10.0, r'rate_hz must be > 0'),
])
def test_config_errors_name_sensor_and_field(sensor, spec, rate, message):
    with pytest.raises(SensorErrorConfigError, match=message):
        SensorErrorConfig.from_dict(sensor, spec, rate, defaults=None)


def test_build_and_seed_errors():
    with pytest.raises(SensorErrorConfigError, match=r"unknown sensor\(s\) \['gps'\]"):
        build_error_models({'gps': {}}, 1, RATES)
    with pytest.raises(SensorErrorConfigError, match='sensor_errors.enabled must be true'):
        build_error_models({'enabled': 'no'}, 1, RATES)
    with pytest.raises(SensorErrorConfigError, match='gyro.noise.density needs the sensor rate'):
        build_error_models(None, 1)                  # the default gyro noise is a density
    assert all(m.config.ideal for m in build_error_models({'enabled': False}, 1).values())
    with pytest.raises(SensorErrorConfigError, match='dvl.noise.std.m_s: must be >= 0 m/s'):
        build_error_models({'enabled': False, 'dvl': {'noise': {'enabled': True,
                                                                'std': {'m_s': -1}}}}, 1)
    for bad in (-1, 1.5, True, '3'):
        with pytest.raises(ValueError, match='seed must be an integer >= 0'):
            build_error_models(None, bad, RATES)
    m = model('gyro', {})
    m.corrupt(100, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='before the previous one'):
        m.corrupt(99, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='expected 3 value'):
        m.corrupt(200, (0.0, 0.0))
    with pytest.raises(TypeError, match='integer nanoseconds'):
        m.corrupt(0.5, (0.0, 0.0, 0.0))
