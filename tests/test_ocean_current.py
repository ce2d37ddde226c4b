"""Ocean current (utm_auv_sim.ocean_current), with numbers: the constant current and
its meaning for the model, depth profiles, Gauss-Markov statistics, determinism,
configuration errors, and the real NPS AUV II drifting with the water."""
import math

import numpy as np
import pytest

from utm_auv_sim.ocean_current import (OceanCurrent, OceanCurrentConfig,
                                       OceanCurrentConfigError, current_ned)
from utm_auv_sim.vehicle_model import NpsAuv2Model, load_vehicle, mass_matrix

TWO_PI = 2.0 * math.pi
EAST = math.pi / 2
STEP_NS = 10_000_000          # the plant's 100 Hz step
SECOND = 1_000_000_000


@pytest.fixture(scope='module')
def model():
    return NpsAuv2Model(load_vehicle())


# ============================================================== off
@pytest.mark.parametrize('config', [None, {'enabled': False},
                                    {'enabled': False, 'speed': {'m_s': 0.0},
                                     'direction': {'rad': 1.0},
                                     'gauss_markov': {'enabled': False}}])
def test_no_current(config):
    c = OceanCurrent(config, seed=1, step_ns=STEP_NS)
    assert not c.enabled
    assert all(c.at(k * STEP_NS, 10.0 * k) == (0.0, 0.0, 0.0) for k in range(100))


# ============================================================== constant
def test_constant_current_is_constant_and_wrapped():
    c = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'rad': EAST + TWO_PI},
                      'vertical': {'m_s': 0.01}}, seed=1, step_ns=STEP_NS)
    out = {c.at(k * 1000 * STEP_NS, depth) for k in range(50) for depth in (0.0, 10.0, 300.0)}
    assert out == {(0.5, EAST, 0.01)}
    north, east = current_ned(c.at(51_000 * STEP_NS))
    assert abs(north) < 1e-16 and east == 0.5


def test_current_direction_semantics_in_the_model(model):
    """Towards east (beta = pi/2) seen from the body, as the model rotates it (by yaw):
    heading east -> from astern (u_c = +Vc); heading north -> towards starboard
    (v_c = +Vc); heading west -> from ahead (u_c = -Vc)."""
    cur = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'deg': 90}}, 1,
                       STEP_NS).at(0)
    for psi, (uc, vc) in ((EAST, (0.5, 0.0)), (0.0, (0.0, 0.5)), (-EAST, (-0.5, 0.0)),
                          (math.pi, (0.0, -0.5))):
        x = model.initial_state(u=1.0, depth=10.0, heading=psi)
        _, u_c, v_c = model.generalized_forces(x, cur)
        assert u_c == pytest.approx(uc, abs=1e-15) and v_c == pytest.approx(vc, abs=1e-15)


# ============================================================== depth profiles
def test_linear_profile():
    c = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'rad': 1.0},
                      'profile': {'type': 'linear', 'gradient': {'m_s_per_m': -0.01}}}, 1,
                     STEP_NS)
    assert c.at(0, 0.0) == (0.5, 1.0, 0.0)
    assert c.at(0, 20.0)[0] == pytest.approx(0.3, abs=1e-15)
    assert c.at(0, 50.0)[0] == 0.0 and c.at(0, 80.0) == (0.0, 1.0, 0.0)   # clipped, no reversal
    assert c.at(0, -2.0)[0] == 0.5                                          # above the surface
    c = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.1},
                      'profile': {'type': 'linear', 'gradient': {'m_s_per_m': 0.002}}}, 1,
                     STEP_NS)
    assert c.at(0, 100.0)[0] == pytest.approx(0.3, abs=1e-15)


def test_table_profile():
    c = OceanCurrent({'enabled': True, 'profile': {
        'type': 'table', 'depth': {'m': [0.0, 20.0, 60.0]}, 'speed': {'m_s': [0.4, 0.3, 0.1]},
        'direction': {'rad': [6.1, 0.2, 0.4]}}}, 1, STEP_NS)
    assert c.at(0, 0.0) == (0.4, 6.1, 0.0)
    assert c.at(0, 20.0)[:2] == pytest.approx((0.3, 0.2), abs=1e-12)
    assert c.at(0, 40.0)[:2] == pytest.approx((0.2, 0.3), abs=1e-12)
    assert c.at(0, 100.0)[:2] == pytest.approx((0.1, 0.4), abs=1e-12)     # held beyond the end
    # 6.1 rad -> 0.2 rad is interpolated across north (the short way, 0.46 rad), not back
    # through south
    mid = (6.1 + 0.2 + TWO_PI) / 2 - TWO_PI
    assert c.at(0, 10.0)[:2] == pytest.approx((0.35, mid % TWO_PI), abs=1e-12)
    c = OceanCurrent({'enabled': True, 'direction': {'rad': 2.0}, 'profile': {
        'type': 'table', 'depth': {'m': [10.0]}, 'speed': {'m_s': [0.25]}}}, 1, STEP_NS)
    assert c.at(0, 0.0) == c.at(0, 500.0) == (0.25, 2.0, 0.0)


# ============================================================== Gauss-Markov
def gm_series(config, seed, n, step_ns=SECOND, every=1):
    c = OceanCurrent(config, seed, step_ns)
    return np.array([c.at(k * step_ns, 5.0) for k in range(0, n, every)]), c


GM = {'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'rad': 1.0},
      'gauss_markov': {'enabled': True,
                       'speed': {'std': {'m_s': 0.05}, 'tau': {'s': 20.0}},
                       'direction': {'std': {'rad': 0.1}, 'tau': {'s': 50.0}}}}


def test_gauss_markov_mean_std_time_constant():
    """120,000 steps of 1 s (seed 3). Speed (std 0.05 m/s, tau 20 s): mean within 0.1 std
    (5.5 standard errors of the correlated mean, ~3000 independent samples), std within
    5 %, the time constant from the lag-1 autocorrelation, tau = -dt / ln rho, within 6 %
    (standard error ~1.9 %), the autocorrelation at lag tau exp(-1) within 0.05.
    Direction (std 0.1 rad, tau 50 s) likewise, tau within 8 % (2.5x fewer independent
    samples; mean: 3.5 standard errors). The two parts are uncorrelated (|r| < 0.05).
    Checked on 10 other seeds too: the largest statistic used 68 % of its tolerance."""
    y, _ = gm_series(GM, seed=3, n=120_000)
    for col, mean, std, tau, tol in ((0, 0.5, 0.05, 20.0, 0.06), (1, 1.0, 0.1, 50.0, 0.08)):
        x = y[:, col] - mean
        assert abs(x.mean()) < 0.1 * std
        assert abs(x.std() / std - 1.0) < 0.05
        rho = np.corrcoef(x[:-1], x[1:])[0, 1]
        assert abs(-1.0 / math.log(rho) / tau - 1.0) < tol
        # and at lag tau: exp(-1)
        lag = int(tau)
        assert abs(np.corrcoef(x[:-lag], x[lag:])[0, 1] - math.exp(-1.0)) < 0.05
    assert abs(np.corrcoef(y[:, 0], y[:, 1])[0, 1]) < 0.05


def test_gauss_markov_std_does_not_depend_on_the_step():
    """Exact discretisation: at a 10 ms step (phi = 0.9995) the stationary std is still
    the configured one (over 400 seeds of the stationary initial value and after 5 s)."""
    cfg = {'enabled': True, 'speed': {'m_s': 0.5},
           'gauss_markov': {'enabled': True, 'speed': {'std': {'m_s': 0.05}, 'tau': {'s': 2.0}}}}
    v0, v5 = [], []
    for seed in range(400):
        c = OceanCurrent(cfg, seed, STEP_NS)
        v0.append(c.at(0)[0])
        v5.append(c.at(500 * STEP_NS)[0])
    for v in (v0, v5):
        assert abs(np.std(v) / 0.05 - 1.0) < 0.1       # standard error 3.5 %
    # the 5 s values have decorrelated by exp(-2.5)
    assert abs(np.corrcoef(v0, v5)[0, 1] - math.exp(-2.5)) < 0.15


def test_gauss_markov_deterministic_and_independent_of_query_pattern():
    a, _ = gm_series(GM, seed=9, n=3000)
    b, _ = gm_series(GM, seed=9, n=3000)
    c, _ = gm_series(GM, seed=9, n=3000, every=7)
    d, _ = gm_series(GM, seed=10, n=3000)
    assert np.array_equal(a, b)                       # same seed: bit-identical
    assert np.array_equal(a[::7], c)                  # querying less often changes nothing
    assert not np.any(a[:, 0] == d[:, 0])             # another seed: another current
    # switching the direction part off leaves the speed part unchanged
    speed_only = dict(GM, gauss_markov={'enabled': True,
                                        'speed': {'std': {'m_s': 0.05}, 'tau': {'s': 20.0}}})
    e, _ = gm_series(speed_only, seed=9, n=3000)
    assert np.array_equal(a[:, 0], e[:, 0]) and np.all(e[:, 1] == 1.0)


def test_gauss_markov_mean_start_and_negative_speed():
    cfg = {'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'rad': 1.0},
           'gauss_markov': {'enabled': True, 'initial': 'mean',
                            'speed': {'std': {'m_s': 0.05}, 'tau': {'s': 20.0}}}}
    c = OceanCurrent(cfg, 4, SECOND)
    assert c.at(0) == (0.5, 1.0, 0.0)
    # after the first step the same path as a stationary start shifted by the initial value
    # decays: both follow x_k+1 = phi x_k + drive n_k with the same n_k
    cs = OceanCurrent(dict(cfg, gauss_markov=dict(cfg['gauss_markov'], initial='stationary')),
                      4, SECOND)
    x0 = cs.at(0)[0] - 0.5
    phi = math.exp(-1.0 / 20.0)
    for k in range(1, 50):
        assert cs.at(k * SECOND)[0] - c.at(k * SECOND)[0] == pytest.approx(x0 * phi ** k,
                                                                            abs=1e-12)
    # a mean of 0.02 m/s with std 0.05: negative totals read as the reversed vector
    weak = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.02}, 'direction': {'rad': 1.0},
                         'gauss_markov': {'enabled': True, 'speed': {
                             'std': {'m_s': 0.05}, 'tau': {'s': 5.0}}}}, 2, SECOND)
    reversed_seen = 0
    for k in range(2000):
        vc, beta, _ = weak.at(k * SECOND)
        total = 0.02 + weak.random_state()[0]
        assert vc == pytest.approx(abs(total), abs=1e-15) and vc >= 0.0 and 0.0 <= beta < TWO_PI
        n, e = current_ned((vc, beta, 0.0))
        assert (n, e) == pytest.approx((total * math.cos(1.0), total * math.sin(1.0)), abs=1e-12)
        reversed_seen += total < 0
    assert reversed_seen > 500


# ============================================================== errors
V = {'m_s': 0.5}
GM_SPEED = {'std': {'m_s': 0.1}, 'tau': {'s': 9}}


@pytest.mark.parametrize('config, message', [
    ({'speed': V}, r'ocean_current: enabled is required'),
    ({'enabled': 'yes', 'speed': V}, r'ocean_current.enabled must be true or false'),
    ({'enabled': False, 'speed': V},
     r'ocean_current: enabled is false but speed is 0.5 m/s; set enabled: true'),
    ({'enabled': False, 'vertical': {'m_s': 0.1}}, r'enabled is false but vertical is 0.1 m/s'),
    ({'enabled': False, 'profile': {'type': 'linear', 'gradient': {'m_s_per_m': 0.0}}},
     r'enabled is false but a linear profile is given'),
    ({'enabled': False, 'gauss_markov': {'enabled': True, 'speed': GM_SPEED}},
     r'enabled is false but gauss_markov is enabled'),
    ({'enabled': True, 'sped': V}, r"ocean_current: unknown key\(s\) \['sped'\]"),
    ({'enabled': True, 'speed': {'m_s': -0.5}},
     r'^ocean_current.speed.m_s: must be >= 0 m/s, got -0.5$'),
    ({'enabled': True, 'speed': {'m_s': float('inf')}},
     r'^ocean_current.speed.m_s: must be finite, got inf$'),
    ({'enabled': True, 'speed': 0.5},
     r'^ocean_current.speed: a bare number \(0.5\) has no unit; write it as \{m_s: <number>\}$'),
    ({'enabled': True, 'speed': {'knots': 1}},
     r"^ocean_current.speed: unknown unit 'knots' \(expected m_s\)$"),
    ({'enabled': True, 'direction': '90'},
     r"^ocean_current.direction: must be a mapping with one unit key \(deg or rad\), got '90'$"),
    ({'enabled': True, 'direction': {'deg': 90, 'rad': 1.0}},
     r'^ocean_current.direction: must have exactly one unit key \(deg or rad\), got 2 keys$'),
    ({'enabled': True, 'direction': {'deg': '90'}},
     r"^ocean_current.direction.deg: must be a number, got '90'$"),
    ({'enabled': True, 'vertical': 0.1}, r'^ocean_current.vertical: a bare number'),
    ({'enabled': True, 'profile': {'type': 'log'}}, r"profile.type must be 'uniform', 'linear'"),
    ({'enabled': True, 'profile': {'type': 'linear'}}, r'linear profile needs gradient'),
    ({'enabled': True, 'profile': {'type': 'linear', 'gradient': -0.002}},
     r'^ocean_current.profile.gradient: a bare number \(-0.002\) has no unit; write it as '
     r'\{m_s_per_m: <number>\}$'),
    ({'enabled': True, 'profile': {'type': 'linear', 'gradient': {'m_s_per_m': 0.1},
                                   'depth': {'m': [1]}}},
     r"ocean_current.profile: unknown key\(s\) \['depth'\]"),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': {'m': [0, 10]},
                                   'speed': {'m_s': [0.1]}}},
     r'depth and speed must be lists of the same length'),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': {'m': [10, 0]},
                                   'speed': {'m_s': [0.1, 0.2]}}},
     r'profile.depth must be strictly increasing'),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': {'m': [0]},
                                   'speed': {'m_s': [-0.1]}}},
     r'^ocean_current.profile.speed.m_s\[0\]: must be >= 0 m/s, got -0.1$'),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': [0, 20], 'speed': {'m_s': [0, 1]}}},
     r'^ocean_current.profile.depth: a bare list \(\[0, 20\]\) has no unit; write it as '
     r'\{m: \[<numbers>\]\}$'),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': {'m': []}, 'speed': {'m_s': []}}},
     r'^ocean_current.profile.depth.m: must be a non-empty list of numbers, got \[\]$'),
    ({'enabled': True, 'profile': {'type': 'table', 'speed': {'m_s': [0.1]}}},
     r'a table profile needs depth and speed'),
    ({'enabled': True, 'profile': {'type': 'table', 'depth': {'m': [0]}, 'speed': {'m_s': [0.1]},
                                   'direction': [90]}},
     r'^ocean_current.profile.direction: a bare list \(\[90\]\) has no unit; write it as '
     r'\{deg: \[<numbers>\]\} or \{rad: \[<numbers>\]\}$'),
    ({'enabled': True, 'speed': {'m_s': 0.3}, 'profile': {'type': 'table', 'depth': {'m': [0]},
                                                          'speed': {'m_s': [0.1]}}},
     r'table profile gives the speed at each depth; remove ocean_current.speed'),
    ({'enabled': True, 'direction': {'rad': 1.0},
      'profile': {'type': 'table', 'depth': {'m': [0]}, 'speed': {'m_s': [0.1]},
                  'direction': {'rad': [0.0]}}},
     r'remove ocean_current.direction'),
    ({'enabled': True, 'gauss_markov': {'speed': GM_SPEED}},
     r'ocean_current.gauss_markov: enabled is required'),
    ({'enabled': True, 'gauss_markov': {'enabled': True}},
     r'gauss_markov: enabled but neither speed nor direction'),
    ({'enabled': True, 'gauss_markov': {'enabled': True, 'speed': {'std': {'m_s': 0.1}}}},
     r'gauss_markov.speed: needs std and tau'),
    ({'enabled': True, 'gauss_markov': {'enabled': True,
                                        'speed': {'std': {'m_s': 0.1}, 'tau': {'s': 0}}}},
     r'^ocean_current.gauss_markov.speed.tau.s: must be > 0 s, got 0$'),
    ({'enabled': True, 'gauss_markov': {'enabled': True, 'speed': {'std': 0.1, 'tau': 5}}},
     r'^ocean_current.gauss_markov.speed.std: a bare number \(0.1\) has no unit; write it as '
     r'\{m_s: <number>\}$'),
    ({'enabled': True, 'gauss_markov': {'enabled': True,
                                        'direction': {'std': {'deg': 10}, 'tau': 600}}},
     r'^ocean_current.gauss_markov.direction.tau: a bare number \(600\) has no unit; write it '
     r'as \{s: <number>\}$'),
    ({'enabled': True, 'gauss_markov': {'enabled': True,
                                        'direction': {'std': {'m_s': 1}, 'tau': {'s': 6}}}},
     r"^ocean_current.gauss_markov.direction.std: unknown unit 'm_s' \(expected deg or rad\)$"),
    ({'enabled': True, 'gauss_markov': {'enabled': False, 'speed': GM_SPEED}},
     r'gauss_markov: enabled is false but a std is non-zero'),
    ({'enabled': True, 'gauss_markov': {'enabled': True, 'initial': 'zero', 'speed': GM_SPEED}},
     r"initial must be 'stationary' or 'mean'"),
    ([0.5, 1.0], r'ocean_current must be a mapping'),
])
def test_misconfiguration_is_an_error(config, message):
    with pytest.raises(OceanCurrentConfigError, match=message):
        OceanCurrentConfig.from_dict(config)


def test_time_base_errors():
    c = OceanCurrent(GM, 1, STEP_NS)
    c.at(10 * STEP_NS)
    with pytest.raises(ValueError, match='not a multiple of the step'):
        c.at(10 * STEP_NS + 1)
    with pytest.raises(ValueError, match='before the last query'):
        c.at(9 * STEP_NS)
    with pytest.raises(TypeError, match='integer nanoseconds'):
        c.at(0.1)
    with pytest.raises(ValueError, match='step_ns'):
        OceanCurrent(GM, 1, 0)
    with pytest.raises(ValueError, match='seed must be an integer >= 0'):
        OceanCurrent(GM, -3, STEP_NS)


# ============================================================== the real model
def test_stopped_vehicle_drifts_with_the_water(model):
    """NPS AUV II, propeller stopped (n = 0), at rest, heading west into a 0.5 m/s current
    towards east. Only the quadratic hull drag acts on the relative surge speed
    u_r = u - u_c, so u_r(t) = u_r0 / (1 + k u_r0 t), k = rho/2 L^2 Cd0 (M^-1)_11
    (= 0.0092 1/m): a slow transient (half the relative speed is gone after 217 s).
    Ground velocity from successive RK4 steps of x[6], x[7] (dt = 0.5 s):
      * it follows that law within 0.5 mm/s at every 100 s;
      * north velocity (m/s) and heading change (rad) stay below 1e-6;
      * after 3000 s it is 0.466 m/s east: 0.5 m/s within 0.04 m/s (7 %), the vehicle
        drifts with the water, still converging (monotonically)."""
    p = model.params
    current = OceanCurrent({'enabled': True, 'speed': {'m_s': 0.5}, 'direction': {'rad': EAST}},
                           1, 500_000_000)
    k = 0.5 * p.rho * p.L ** 2 * p.Cd0 * np.linalg.inv(mass_matrix(p))[0, 0]
    assert k == pytest.approx(0.0092, rel=0.01)
    dt = 0.5
    x = model.initial_state(u=0.0, depth=20.0, heading=-EAST)
    cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
    east_rates = []
    for i in range(1, 6001):
        cur = current.at((i - 1) * 500_000_000, x[8])
        xn = model.rk4_step(x, cmd, dt, cur)
        vn, ve = (xn[6] - x[6]) / dt, (xn[7] - x[7]) / dt
        t = i * dt
        if i % 200 == 0:
            assert ve == pytest.approx(0.5 - 0.5 / (1.0 + k * 0.5 * t), abs=5e-4), t
            assert abs(vn) < 1e-6 and abs(xn[11] + EAST) < 1e-6
            east_rates.append(ve)
        x = xn
    assert all(b > a for a, b in zip(east_rates, east_rates[1:]))
    assert abs(east_rates[-1] - 0.5) < 0.04 and east_rates[-1] == pytest.approx(0.466, abs=1e-3)
