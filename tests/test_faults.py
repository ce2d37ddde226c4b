"""Fault injection core (utm_auv_sim.faults), with numbers: parsing of every kind and
unit, error messages naming source / entry / field, window edges in ns, sensor,
actuator and current effects, clear(), kills(), round trip, and a hostile-input fuzz."""
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utm_auv_sim import faults as fl
from utm_auv_sim.faults import (CONTROLLERS, FAULT_KINDS, FINS, SENSORS, Fault, FaultError,
                                FaultInjector, fault_to_dict, parse_fault, parse_faults)

DEG = math.pi / 180.0
S = 1_000_000_000       # ns per s

EXAMPLE = [
    {'kind': 'sensor_dropout', 'sensor': 'pressure', 'at_s': 60, 'duration_s': 5},
    {'kind': 'sensor_frozen', 'sensor': 'compass', 'at_s': 70, 'duration_s': 10},
    {'kind': 'sensor_bias', 'sensor': 'compass', 'at_s': 80, 'bias': {'deg': 5}},
    {'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 100, 'duration_s': 20,
     'angle': {'deg': 10}},
    {'kind': 'fin_slow', 'fin': 'stern_plane', 'at_s': 100, 'rate': {'deg_s': 2}},
    {'kind': 'propeller_loss', 'at_s': 120, 'fraction': 1.0},
    {'kind': 'current_step', 'at_s': 50, 'velocity': {'m_s': [0.3, 0.0, 0.0]}},
    {'kind': 'controller_kill', 'controller': 'depth_controller', 'at_s': 100,
     'restart_after_s': 5},
]


def one(entry):
    return parse_fault(entry, 'test.yaml', 1)


def injector(*entries, T=0.1):
    return FaultInjector(parse_faults(list(entries), 'test.yaml'), fin_time_constant=T)


# --------------------------------------------------------------------------- parsing

def test_constants():
    assert FAULT_KINDS == ('sensor_dropout', 'sensor_frozen', 'sensor_bias', 'fin_stuck',
                           'fin_slow', 'propeller_loss', 'current_step', 'controller_kill')
    assert SENSORS == ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller')
    assert FINS == ('rudder', 'stern_plane', 'bow_planes')
    assert CONTROLLERS == ('speed_controller', 'heading_controller', 'depth_controller')
    assert issubclass(FaultError, ValueError)


def test_parse_example_every_kind():
    f = parse_faults(EXAMPLE, 'scenario.yaml')
    assert len(f) == 8
    assert f[0] == Fault('sensor_dropout', 'pressure', 60.0, 5.0, None)
    assert f[1] == Fault('sensor_frozen', 'compass', 70.0, 10.0, None)
    assert f[2].kind == 'sensor_bias' and f[2].target == 'compass'
    assert f[2].duration == math.inf
    assert f[2].value == pytest.approx(5 * DEG, rel=1e-15)
    assert f[3].target == 'rudder' and f[3].duration == 20.0
    assert f[3].value == pytest.approx(10 * DEG, rel=1e-15)
    assert f[4].target == 'stern_plane' and f[4].value == pytest.approx(2 * DEG, rel=1e-15)
    assert f[5] == Fault('propeller_loss', 'propeller', 120.0, math.inf, 1.0)
    assert f[6] == Fault('current_step', 'current', 50.0, math.inf, (0.3, 0.0, 0.0))
    assert f[7] == Fault('controller_kill', 'depth_controller', 100.0, math.inf, 5.0)
    assert isinstance(f[0].start, float)


def test_parse_none_and_empty():
    assert parse_faults(None) == ()
    assert parse_faults([]) == ()


@pytest.mark.parametrize('sensor, bias, expected', [
    ('compass', {'deg': 5}, 5 * DEG),
    ('compass', {'rad': -0.1}, -0.1),
    ('inclinometer', {'deg': [1, -2]}, (1 * DEG, -2 * DEG)),
    ('inclinometer', {'rad': [0.01, 0.02]}, (0.01, 0.02)),
    ('gyro', {'deg_s': [1, 0, -1]}, (DEG, 0.0, -DEG)),
    ('gyro', {'rad_s': [0.001, 0.002, 0.003]}, (0.001, 0.002, 0.003)),
    ('pressure', {'pa': 1000}, 1000.0),
    ('pressure', {'m': 0.5}, 0.5 * 1025 * 9.81),    # 5027.625 Pa
    ('dvl', {'m_s': [0.01, -0.02, 0.0]}, (0.01, -0.02, 0.0)),
    ('propeller', {'rpm': 60}, 2 * math.pi),
    ('propeller', {'rad_s': 3.5}, 3.5),
])
def test_parse_bias_units(sensor, bias, expected):
    f = one({'kind': 'sensor_bias', 'sensor': sensor, 'at_s': 0, 'bias': bias})
    if isinstance(expected, tuple):
        assert isinstance(f.value, tuple) and len(f.value) == len(expected)
        assert f.value == pytest.approx(expected, rel=1e-15, abs=0)
    else:
        assert isinstance(f.value, float)
        assert f.value == pytest.approx(expected, rel=1e-15)


def test_pressure_metre_is_sea_water():
    f = one({'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0, 'bias': {'m': 1}})
    assert f.value == pytest.approx(10055.25)


def test_parse_optional_parts():
    stuck = one({'kind': 'fin_stuck', 'fin': 'bow_planes', 'at_s': 3})
    assert stuck == Fault('fin_stuck', 'bow_planes', 3.0, math.inf, None)
    kill = one({'kind': 'controller_kill', 'controller': 'speed_controller', 'at_s': 1})
    assert kill.value is None
    rad = one({'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 0, 'angle': {'rad': -0.2}})
    assert rad.value == -0.2
    slow = one({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0, 'rate': {'rad_s': 0.05}})
    assert slow.value == 0.05
    # the limits themselves are accepted
    edge = one({'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1e6, 'duration_s': 1e6,
                'angle': {'deg': -90}})
    assert edge.value == pytest.approx(-math.pi / 2) and abs(edge.value) <= math.pi / 2
    assert one({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0,
                'rate': {'deg_s': 1000}}).value == pytest.approx(1000 * DEG)
    assert one({'kind': 'propeller_loss', 'at_s': 0, 'fraction': 1e-9}).value == 1e-9


def test_fault_active_seconds():
    f = Fault('sensor_dropout', 'dvl', 10.0, 2.0)
    assert not f.active(9.999)
    assert f.active(10.0) and f.active(11.999)
    assert not f.active(12.0)
    assert Fault('sensor_dropout', 'dvl', 1.0, math.inf).active(1e9)


# --------------------------------------------------------------------------- errors

BASE = {'kind': 'sensor_bias', 'sensor': 'compass', 'at_s': 80, 'bias': {'deg': 5}}


@pytest.mark.parametrize('change, field, text', [
    ({'kind': 'sensor_explode'}, 'kind', 'unknown kind'),
    ({'kind': None}, 'kind', 'unknown kind'),
    ({'sensor': 'sonar'}, 'sensor', 'unknown sensor'),
    ({'at_s': -1}, 'at_s', 'must be >= 0 s'),
    ({'at_s': 1e6 + 1}, 'at_s', 'must be <= 1e+06 s'),
    ({'at_s': True}, 'at_s', 'must be a number'),
    ({'at_s': '60'}, 'at_s', 'must be a number'),
    ({'at_s': math.nan}, 'at_s', 'must be finite'),
    ({'at_s': math.inf}, 'at_s', 'must be finite'),
    ({'at_s': 10 ** 400}, 'at_s', 'must be finite'),
    ({'duration_s': 0}, 'duration_s', 'must be > 0 s'),
    ({'duration_s': 2e6}, 'duration_s', 'must be <= 1e+06 s'),
    ({'bias': 5}, 'bias', 'a bare number (5) has no unit; write it as {deg: <number>} or '
                          '{rad: <number>}'),
    ({'bias': 'five'}, 'bias', 'must be a mapping with one unit key (deg or rad)'),
    ({'bias': {'grad': 5}}, 'bias', 'unknown unit'),
    ({'bias': {'deg': 5, 'rad': 1}}, 'bias', 'exactly one unit key'),
    ({'bias': {'deg': 200}}, 'bias.deg', 'within +-180 deg'),
    ({'bias': {'rad': 4}}, 'bias.rad', 'within +-3.14159 rad'),
    ({'bias': {'deg': [5]}}, 'bias.deg', 'must be a number'),
    ({'bias': {'deg': False}}, 'bias.deg', 'must be a number'),
])
def test_errors_name_source_entry_field(change, field, text):
    entry = dict(BASE, **change)
    with pytest.raises(FaultError) as info:
        parse_faults([EXAMPLE[0], entry], 'scenario.yaml')
    message = str(info.value)
    assert message.startswith('scenario.yaml: fault 2')
    assert f': {field}: ' in message
    assert text in message
    if change.get('kind', 'sensor_bias') == 'sensor_bias':
        assert 'fault 2 (sensor_bias)' in message


@pytest.mark.parametrize('entry, field, text', [
    ({'kind': 'sensor_bias', 'sensor': 'gyro', 'at_s': 0, 'bias': {'deg_s': [1, 2]}},
     'bias.deg_s', 'list of 3 numbers'),
    ({'kind': 'sensor_bias', 'sensor': 'gyro', 'at_s': 0, 'bias': {'deg_s': [1, 2, 2000]}},
     'bias.deg_s[2]', 'within +-1000 deg/s'),
    ({'kind': 'sensor_bias', 'sensor': 'inclinometer', 'at_s': 0, 'bias': {'deg': 3}},
     'bias.deg', 'list of 2 numbers'),
    ({'kind': 'sensor_bias', 'sensor': 'dvl', 'at_s': 0, 'bias': {'rad': [0, 0, 0]}},
     'bias', 'unknown unit'),
    ({'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0, 'bias': {'m': 2000}},
     'bias.m', 'm of sea water'),
    ({'kind': 'sensor_bias', 'sensor': 'dvl', 'at_s': 0, 'bias': {'m_s': [0, 0, math.nan]}},
     'bias.m_s[2]', 'must be finite'),
    ({'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 0, 'angle': {'deg': 91}},
     'angle.deg', 'within +-90 deg'),
    ({'kind': 'fin_stuck', 'fin': 'keel', 'at_s': 0}, 'fin', 'unknown fin'),
    ({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0, 'rate': {'deg_s': 0}},
     'rate.deg_s', 'must be > 0 deg/s'),
    ({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0, 'rate': {'deg_s': 1001}},
     'rate.deg_s', 'must be <= 1000 deg/s'),
    ({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0}, 'rate', 'missing'),
    ({'kind': 'propeller_loss', 'at_s': 0, 'fraction': 0}, 'fraction', 'must be > 0'),
    ({'kind': 'propeller_loss', 'at_s': 0, 'fraction': 1.5}, 'fraction', 'must be <= 1'),
    ({'kind': 'current_step', 'at_s': 0, 'velocity': {'m_s': [6, 0, 0]}},
     'velocity.m_s[0]', 'within +-5 m/s'),
    ({'kind': 'current_step', 'at_s': 0, 'velocity': {'m_s': 'north'}},
     'velocity.m_s', 'list of 3 numbers'),
    ({'kind': 'controller_kill', 'controller': 'depth', 'at_s': 0},
     'controller', 'unknown controller'),
    ({'kind': 'controller_kill', 'controller': 'depth_controller', 'at_s': 0,
      'restart_after_s': -5}, 'restart_after_s', 'must be > 0 s'),
    ({'kind': 'sensor_dropout', 'at_s': 0}, 'sensor', 'missing'),
    ({'kind': 'sensor_dropout', 'sensor': 'dvl'}, 'at_s', 'missing'),
])
def test_errors_per_kind(entry, field, text):
    with pytest.raises(FaultError) as info:
        parse_faults([entry], 'f.yaml')
    message = str(info.value)
    assert message.startswith(f'f.yaml: fault 1 ({entry["kind"]}): {field}: ')
    assert text in message


def test_errors_structure():
    with pytest.raises(FaultError, match=r"^f\.yaml: fault 1 \(sensor_dropout\): unknown "
                                         r"key 'angle' \(allowed: kind, sensor, at_s"):
        parse_faults([{'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 0,
                       'angle': {'deg': 1}}], 'f.yaml')
    with pytest.raises(FaultError, match=r'^f\.yaml: fault 3: must be a mapping'):
        parse_faults([EXAMPLE[0], EXAMPLE[1], 'oops'], 'f.yaml')
    with pytest.raises(FaultError, match=r'^f\.yaml: fault 1: kind: missing'):
        parse_faults([{'sensor': 'dvl', 'at_s': 0}], 'f.yaml')
    with pytest.raises(FaultError, match=r'^f\.yaml: faults: must be a list'):
        parse_faults({'faults': EXAMPLE}, 'f.yaml')
    with pytest.raises(FaultError, match=r'^f\.yaml: faults: at most 1000 entries, got 1001'):
        parse_faults([EXAMPLE[0]] * 1001, 'f.yaml')
    assert len(parse_faults([EXAMPLE[0]] * 1000)) == 1000
    with pytest.raises(FaultError, match=r'^<fault>: fault 7 \(propeller_loss\): fraction'):
        parse_fault({'kind': 'propeller_loss', 'at_s': 0, 'fraction': 2}, index=7)
    # the propeller target is fixed: a target key is unknown
    with pytest.raises(FaultError, match='unknown key'):
        one({'kind': 'propeller_loss', 'at_s': 0, 'fraction': 1, 'sensor': 'propeller'})


def test_injected_fault_validated():
    inj = FaultInjector()
    inj.add(Fault('sensor_bias', 'gyro', 1, 2, [0.1, 0.0, 0.0]))     # normalised
    assert inj.faults == (Fault('sensor_bias', 'gyro', 1.0, 2.0, (0.1, 0.0, 0.0)),)
    bad = [
        (Fault('sensor_bias', 'gyro', 0.0, 1.0, 0.1), 'value'),
        (Fault('fin_stuck', 'compass', 0.0, 1.0), 'target'),
        (Fault('fin_slow', 'rudder', 0.0, 1.0, -1.0), 'value'),
        (Fault('fin_slow', 'rudder', 0.0, -1.0, 1.0), 'duration'),
        (Fault('propeller_loss', 'propeller', math.nan, 1.0, 0.5), 'start'),
        (Fault('sensor_dropout', 'dvl', 0.0, 1.0, 3.0), 'value'),
        (Fault('unknown', 'dvl', 0.0, 1.0), 'kind'),
    ]
    for fault, field in bad:
        with pytest.raises(FaultError, match=f': {field}: '):
            inj.add(fault)
    with pytest.raises(FaultError, match='must be a Fault'):
        inj.add({'kind': 'sensor_dropout'})
    assert len(inj.faults) == 1


def test_injector_arguments():
    with pytest.raises(FaultError, match='fin_time_constant'):
        FaultInjector(fin_time_constant=0.0)
    inj = FaultInjector()
    with pytest.raises(TypeError, match='integer nanoseconds'):
        inj.active(1.5)
    with pytest.raises(FaultError, match='unknown sensor'):
        inj.sensor('sonar', 0, 1.0)
    with pytest.raises(FaultError, match='unknown channel'):
        inj.actuator('thruster', 0, 1.0, 0.0)
    with pytest.raises(FaultError, match='unknown kind'):
        inj.clear(kind='nope')
    with pytest.raises(FaultError, match='unknown target'):
        inj.clear(target='nope')


# --------------------------------------------------------------------------- sensors

def test_dropout_window_edges_ns():
    inj = injector({'kind': 'sensor_dropout', 'sensor': 'pressure', 'at_s': 60,
                    'duration_s': 5})
    assert inj.sensor('pressure', 60 * S - 1, 1.0e5) == 1.0e5
    assert inj.sensor('pressure', 60 * S, 1.0e5) is None          # start inclusive
    assert inj.sensor('pressure', 65 * S - 1, 1.0e5) is None
    assert inj.sensor('pressure', 65 * S, 1.0e5) == 1.0e5         # end exclusive
    assert inj.sensor('compass', 62 * S, 0.5) == 0.5               # other sensors untouched
    assert [f.kind for f in inj.active(60 * S)] == ['sensor_dropout']
    assert inj.active(65 * S) == []


def test_frozen_holds_first_value():
    inj = injector({'kind': 'sensor_frozen', 'sensor': 'compass', 'at_s': 70,
                    'duration_s': 10})
    assert inj.sensor('compass', 69 * S, 0.1) == 0.1
    assert inj.sensor('compass', 70 * S + 5, 0.2) == 0.2     # first sample in the window
    assert inj.sensor('compass', 71 * S, 0.3) == 0.2
    assert inj.sensor('compass', 80 * S - 1, 0.4) == 0.2
    assert inj.sensor('compass', 80 * S, 0.5) == 0.5


def test_frozen_first_none_stays_none():
    inj = injector({'kind': 'sensor_frozen', 'sensor': 'dvl', 'at_s': 1, 'duration_s': 1})
    assert inj.sensor('dvl', 1 * S, None) is None
    assert inj.sensor('dvl', 1 * S + 100, (1.0, 0.0, 0.0)) is None
    assert inj.sensor('dvl', 2 * S, (1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)


def test_bias_scalar_and_vector():
    inj = injector(
        {'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0, 'bias': {'pa': 1000}},
        {'kind': 'sensor_bias', 'sensor': 'gyro', 'at_s': 0, 'bias': {'rad_s': [0.1, 0, -0.2]}},
        {'kind': 'sensor_bias', 'sensor': 'compass', 'at_s': 0, 'bias': {'deg': 5}},
        {'kind': 'sensor_bias', 'sensor': 'inclinometer', 'at_s': 0,
         'bias': {'rad': [0.1, 0.2]}})
    assert inj.sensor('pressure', 0, 2.0e5) == 2.01e5
    assert inj.sensor('gyro', 0, (0.0, 1.0, 2.0)) == pytest.approx((0.1, 1.0, 1.8))
    assert inj.sensor('dvl', 0, None) is None
    assert inj.sensor('gyro', 0, None) is None          # None stays None
    assert inj.sensor('compass', 0, 10 * DEG) == pytest.approx(15 * DEG)
    # wrapped back into [0, 2 pi) / (-pi, pi]
    assert inj.sensor('compass', 0, 358 * DEG) == pytest.approx(3 * DEG)
    assert inj.sensor('inclinometer', 0, (0.0, math.pi - 0.1)) == \
        pytest.approx((0.1, -math.pi + 0.1))


def test_two_biases_add():
    inj = injector(
        {'kind': 'sensor_bias', 'sensor': 'propeller', 'at_s': 0, 'bias': {'rad_s': 1}},
        {'kind': 'sensor_bias', 'sensor': 'propeller', 'at_s': 1, 'bias': {'rad_s': 2}})
    assert inj.sensor('propeller', 0, 10.0) == 11.0
    assert inj.sensor('propeller', S, 10.0) == 13.0


def test_composition_bias_frozen_dropout():
    inj = injector(
        {'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0, 'bias': {'pa': 10}},
        {'kind': 'sensor_frozen', 'sensor': 'pressure', 'at_s': 1, 'duration_s': 3},
        {'kind': 'sensor_dropout', 'sensor': 'pressure', 'at_s': 2, 'duration_s': 1})
    assert inj.sensor('pressure', 0, 100.0) == 110.0
    assert inj.sensor('pressure', 1 * S, 200.0) == 210.0      # frozen holds the biased value
    assert inj.sensor('pressure', 2 * S, 300.0) is None       # dropout wins
    assert inj.sensor('pressure', 3 * S, 400.0) == 210.0      # still frozen
    assert inj.sensor('pressure', 4 * S, 500.0) == 510.0


# --------------------------------------------------------------------------- actuators

def test_stuck_at_given_angle():
    inj = injector({'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 100, 'duration_s': 20,
                    'angle': {'deg': 10}})
    assert inj.actuator('rudder', 99 * S, 0.3, 0.1) == 0.3
    assert inj.actuator('rudder', 100 * S, 0.3, 0.1) == pytest.approx(10 * DEG)
    assert inj.actuator('rudder', 110 * S, -0.3, 0.17) == pytest.approx(10 * DEG)
    assert inj.actuator('stern_plane', 110 * S, -0.3, 0.0) == -0.3
    assert inj.actuator('rudder', 120 * S, -0.3, 0.17) == -0.3


def test_stuck_at_actual():
    inj = injector({'kind': 'fin_stuck', 'fin': 'bow_planes', 'at_s': 1})
    assert inj.actuator('bow_planes', S, 0.4, 0.123) == 0.123
    assert inj.actuator('bow_planes', 2 * S, 0.4, 0.2) == 0.123      # remembered
    assert inj.actuator('bow_planes', 500 * S, -0.4, -0.1) == 0.123


def test_slow_fin_rate_limit():
    T = 0.2
    rate = 2 * DEG                       # 0.0349 rad/s: max |cmd - a| = 0.00698 rad
    inj = injector({'kind': 'fin_slow', 'fin': 'stern_plane', 'at_s': 0,
                    'rate': {'deg_s': 2}}, T=T)
    eff = inj.actuator('stern_plane', 0, 0.3, 0.1)
    assert eff == pytest.approx(0.1 + rate * T)
    assert (eff - 0.1) / T == pytest.approx(rate)              # first-order rate == limit
    eff = inj.actuator('stern_plane', 0, -0.3, 0.1)
    assert eff == pytest.approx(0.1 - 0.2 * 2 * DEG)
    assert inj.actuator('stern_plane', 0, 0.101, 0.1) == 0.101   # small steps pass
    # integrating the first-order actuator a' = (eff - a) / T moves at `rate`
    a, dt = 0.0, 0.01
    for k in range(100):
        a += dt * (inj.actuator('stern_plane', k * 10_000_000, 0.5, a) - a) / T
    assert a == pytest.approx(rate * 1.0, rel=1e-9)


def test_stuck_wins_over_slow():
    inj = injector({'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0, 'rate': {'deg_s': 2}},
                   {'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1, 'angle': {'rad': 0.05}})
    assert inj.actuator('rudder', S, 0.3, 0.0) == 0.05


def test_propeller_loss_fraction():
    inj = injector({'kind': 'propeller_loss', 'at_s': 10, 'duration_s': 10, 'fraction': 0.25},
                   {'kind': 'propeller_loss', 'at_s': 15, 'fraction': 1.0})
    assert inj.actuator('propeller', 9 * S, 100.0, 90.0) == 100.0
    assert inj.actuator('propeller', 10 * S, 100.0, 90.0) == 75.0
    assert inj.actuator('propeller', 15 * S, 100.0, 90.0) == 0.0
    assert inj.actuator('propeller', 20 * S, 100.0, 90.0) == 0.0
    assert inj.actuator('rudder', 20 * S, 0.1, 0.0) == 0.1


# --------------------------------------------------------------------------- current

def test_current_step_vector_addition():
    inj = injector({'kind': 'current_step', 'at_s': 50, 'velocity': {'m_s': [0.5, 0, 0.1]}})
    base = (0.5, math.pi / 2, 0.02)                 # 0.5 m/s towards east
    assert inj.current(49 * S, base) == base
    speed, direction, w = inj.current(50 * S, base)
    assert speed == pytest.approx(0.7071067811865476)
    assert direction == pytest.approx(math.pi / 4)
    assert w == pytest.approx(0.12)


def test_current_step_cancel_and_wrap():
    inj = injector({'kind': 'current_step', 'at_s': 0, 'velocity': {'m_s': [0, -0.3, 0]}})
    speed, direction, w = inj.current(0, (0.3, math.pi / 2, 0.0))      # cancels exactly
    assert (speed, direction, w) == (0.0, math.pi / 2, 0.0)
    speed, direction, _ = inj.current(0, (0.0, 0.0, 0.0))              # towards west
    assert speed == pytest.approx(0.3)
    assert direction == pytest.approx(1.5 * math.pi)
    assert 0.0 <= direction < 2 * math.pi


# --------------------------------------------------------------------------- clear, kills

def test_clear():
    inj = injector(
        {'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 1},
        {'kind': 'sensor_dropout', 'sensor': 'pressure', 'at_s': 1},
        {'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1, 'angle': {'deg': 5}},
        {'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 100})
    assert inj.sensor('dvl', 2 * S, (1.0, 0.0, 0.0)) is None
    assert inj.clear('sensor_dropout', 'dvl') == 1               # at now = 2 s
    assert inj.sensor('dvl', 2 * S, (1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)
    assert inj.sensor('pressure', 3 * S, 1.0) is None
    assert inj.clear('sensor_dropout', 'dvl') == 0               # nothing left active
    assert inj.sensor('dvl', 100 * S, (1.0, 0.0, 0.0)) is None   # a later one still comes
    assert inj.clear(t_ns=100 * S) == 3
    assert inj.active(100 * S) == [] and inj.active(150 * S) == []
    assert [f.target for f in inj.active(50 * S)] == ['pressure', 'rudder']  # before clear
    assert inj.actuator('rudder', 200 * S, 0.1, 0.0) == 0.1


def test_kills_window():
    inj = injector(
        {'kind': 'controller_kill', 'controller': 'depth_controller', 'at_s': 100,
         'restart_after_s': 5},
        {'kind': 'controller_kill', 'controller': 'heading_controller', 'at_s': 0.5},
        {'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 100})
    assert inj.kills(0, S // 2) == []
    assert [f.target for f in inj.kills(S // 2, S)] == ['heading_controller']
    assert inj.kills(99 * S, 100 * S) == []                  # [from, to): to excluded
    kills = inj.kills(100 * S, 100 * S + 10_000_000)
    assert kills == [Fault('controller_kill', 'depth_controller', 100.0, math.inf, 5.0)]
    assert [f.start for f in inj.kills(0, 200 * S)] == [0.5, 100.0]


def test_active_in_start_order():
    inj = FaultInjector()
    inj.add(Fault('sensor_dropout', 'dvl', 5.0, math.inf))
    inj.add(Fault('sensor_dropout', 'gyro', 1.0, math.inf))
    inj.add(Fault('sensor_dropout', 'compass', 5.0, math.inf))
    assert [f.target for f in inj.active(10 * S)] == ['gyro', 'dvl', 'compass']


# --------------------------------------------------------------------------- text, round trip

def test_describe():
    inj = FaultInjector()
    text = [inj.describe(f) for f in parse_faults(EXAMPLE)]
    assert text[0] == 'sensor_dropout: pressure sensor drops out (no samples), from 60 s for 5 s'
    assert text[2] == 'sensor_bias: compass sensor bias +5 deg, from 80 s until cleared'
    assert text[3] == 'fin_stuck: rudder stuck at 10 deg, from 100 s for 20 s'
    assert text[4] == 'fin_slow: stern_plane rate limited to 2 deg/s, from 100 s until cleared'
    assert text[5] == 'propeller_loss: propeller shaft stops, from 120 s until cleared'
    assert text[6] == ('current_step: current step (N 0.3, E 0, D 0) m/s, '
                       'from 50 s until cleared')
    assert text[7] == 'controller_kill: depth_controller killed (restart after 5 s), at 100 s'
    p = one({'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0, 'bias': {'m': 1}})
    assert '(+1 m of sea water)' in fl.describe(p)
    for f in parse_faults(EXAMPLE):
        assert '\n' not in fl.describe(f)


def test_round_trip_example():
    for f in parse_faults(EXAMPLE):
        d = fault_to_dict(f)
        assert parse_fault(d) == f
    assert fault_to_dict(parse_faults(EXAMPLE)[2]) == {
        'kind': 'sensor_bias', 'sensor': 'compass', 'at_s': 80.0,
        'bias': {'rad': 5 * DEG}}


def test_round_trip_limits():
    entries = [
        {'kind': 'sensor_bias', 'sensor': 'compass', 'at_s': 0, 'bias': {'deg': 180}},
        {'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 0,
         'bias': {'m': 1.0e7 / (1025 * 9.81)}},
        {'kind': 'sensor_bias', 'sensor': 'propeller', 'at_s': 0, 'bias': {'rpm': -9549.2965}},
        {'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 0, 'angle': {'deg': 90}},
        {'kind': 'fin_slow', 'fin': 'rudder', 'at_s': 0, 'rate': {'deg_s': 1000}},
        {'kind': 'sensor_bias', 'sensor': 'gyro', 'at_s': 0, 'bias': {'deg_s': [1000, -1000, 0]}},
    ]
    for f in parse_faults(entries):
        assert parse_fault(fault_to_dict(f)) == f
        FaultInjector([f])                                      # and add() accepts it


# --------------------------------------------------------------------------- fuzz

_KEYS = ['kind', 'sensor', 'fin', 'controller', 'at_s', 'duration_s', 'bias', 'angle',
         'rate', 'fraction', 'velocity', 'restart_after_s', 'deg', 'rad', 'm_s', 'pa', 'm',
         'rpm', 'rad_s', 'deg_s', 'x']
_WORDS = list(FAULT_KINDS + SENSORS + FINS + CONTROLLERS) + _KEYS
_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(), st.sampled_from(_WORDS),
    st.text(max_size=8),
    st.sampled_from([0, 1, 5, 0.5, -1, 1e6, 1e7, 90, 180, 1000, 2 ** 64, -0.0, 10 ** 400,
                     -2 ** 2000, math.nan, math.inf, -math.inf, 1e-300]))
_flat = st.one_of(_scalars, st.lists(_scalars, max_size=4))
_values = st.one_of(_flat, st.dictionaries(st.one_of(st.sampled_from(_KEYS), _scalars),
                                           _flat, max_size=3))


@st.composite
def _mutated(draw):
    """A valid example entry with keys dropped, replaced or added, or a unit value
    replaced (reaches the deep checks)."""
    entry = dict(draw(st.sampled_from(EXAMPLE)))
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(['drop', 'set', 'nest', 'unit', 'unit']))
        if action == 'drop':
            entry.pop(draw(st.sampled_from(sorted(entry))), None)
        elif action == 'set':
            entry[draw(st.sampled_from(_KEYS))] = draw(_values)
        elif action == 'nest':
            entry[draw(st.sampled_from(_KEYS))] = {draw(st.sampled_from(_KEYS)): draw(_values)}
        else:
            nested = [k for k, v in entry.items() if isinstance(v, dict) and len(v) == 1]
            if nested:
                key = draw(st.sampled_from(sorted(nested, key=str)))
                (unit, _), = entry[key].items()
                entry[key] = {unit: draw(_values)}
    return entry


@settings(max_examples=3000, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(st.one_of(st.lists(st.one_of(_mutated(), _values), min_size=1, max_size=4),
                 st.lists(_mutated(), min_size=1, max_size=3), _values))
def test_fuzz_only_fault_error(entries):
    try:
        parsed = parse_faults(entries, 'fuzz.yaml')
    except FaultError as exc:
        assert str(exc).startswith('fuzz.yaml: ')
        return
    for f in parsed:                    # whatever parses is valid and round-trips
        assert parse_fault(fault_to_dict(f)) == f
        assert isinstance(fl.describe(f), str)
    FaultInjector(parsed)
