"""Units in the keys, for every YAML file the project reads (mission, faults, environment,
vehicle, campaign): a bare number where a unit is needed is refused naming the field and every
accepted form; each unit scales to SI as it says; the new form gives bit-identical
samples to the SI configuration objects; every such file of the repository parses."""
import math
import re

import numpy as np
import pytest
import yaml

from ros_helpers import ROOT
from utm_auv_common import quantities
from utm_auv_common.fault_schema import FaultError, parse_faults
from utm_auv_common.validation import DottedWhere
from utm_auv_control.mission import MissionError, load_mission, parse_mission_text
from utm_auv_sim import sensor_errors as se
from utm_auv_sim import vehicle_model as vm
from utm_auv_sim.ocean_current import (GaussMarkovTerm, OceanCurrent, OceanCurrentConfig,
                                       OceanCurrentConfigError, current_ned)
from utm_auv_sim.plant_config import CONFIG_DIR, load_environment
from utm_auv_sim.sensor_errors import (BiasConfig, DropoutConfig, LatencyConfig, NoiseConfig,
                                       QuantisationConfig, RandomWalkConfig, ScaleFactorConfig,
                                       SensorErrorConfig, SensorErrorConfigError,
                                       SensorErrorModel, build_error_models)

DEG = math.pi / 180.0
RPM = 2.0 * math.pi / 60.0
STEP_NS = 10_000_000
SENSOR_DIR = ROOT / 'ros2_ws/src/utm_auv_sim/utm_auv_sim/config'
MISSION_DIR = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions'
CAMPAIGN_DIR = ROOT / 'ros2_ws/src/utm_auv_campaign/utm_auv_campaign/campaigns'


def plant_rates() -> dict:
    params = yaml.safe_load((SENSOR_DIR / 'plant.yaml').read_text())['/**/plant'][
        'ros__parameters']
    return {s: float(params[f'{s}_rate_hz']) for s in se.SENSORS}


# ====================================================================== the parser
class _Where(DottedWhere):
    error_type = ValueError


def test_quantity_parser_scales_ranges_and_names_the_field():
    w = _Where('section')
    assert quantities.scalar({'deg': 90}, w, 'a', quantities.ANGLE) == 90 * DEG
    assert quantities.scalar({'rad': 0.25}, w, 'a', quantities.ANGLE) == 0.25
    assert quantities.vector({'deg_s': [1, 2, 3]}, w, 'r', quantities.ANGULAR_RATE, 3) == \
        (DEG, 2 * DEG, 3 * DEG)
    assert quantities.per_axis({'m': 2}, w, 'x', quantities.LENGTH, 3) == (2.0, 2.0, 2.0)
    assert quantities.series({'rpm': [60, 120]}, w, 's', quantities.SHAFT_SPEED) == \
        (60 * RPM, 120 * RPM)
    # the bound is checked in the unit written, the SI result clamped to the SI bound
    assert quantities.scalar({'deg': 180}, w, 'a', quantities.ANGLE, low=-math.pi,
                             high=math.pi) <= math.pi
    with pytest.raises(ValueError, match=r'^section.a.deg: must be within \+-180 deg, got 181$'):
        quantities.scalar({'deg': 181}, w, 'a', quantities.ANGLE, low=-math.pi, high=math.pi)
    with pytest.raises(ValueError, match=r'^section.x.m\[1\]: must be > 0 m, got 0$'):
        quantities.series({'m': [1, 0]}, w, 'x', quantities.LENGTH, low=0.0, low_open=True)
    with pytest.raises(ValueError, match=r'^section.x.m: must be a list of 3 numbers'):
        quantities.vector({'m': [1, 2]}, w, 'x', quantities.LENGTH, 3)


# ============================================================ bare numbers refused
BARE_DIRECTION = ('ocean_current.direction: a bare number (90) has no unit; write it as '
                  '{deg: <number>} or {rad: <number>}')


def test_bare_direction_in_the_environment_file_is_refused(tmp_path):
    """The issue's example: `direction: 90` was 90 rad (116.6 deg) without a word."""
    env = tmp_path / 'environment.yaml'
    env.write_text('ocean_current:\n  enabled: true\n  speed: {m_s: 0.3}\n  direction: 90\n')
    doc = load_environment(str(env))
    with pytest.raises(OceanCurrentConfigError) as info:
        OceanCurrent(doc['ocean_current'], 0, STEP_NS)
    assert str(info.value) == BARE_DIRECTION


@pytest.mark.parametrize('change, field, forms', [
    ({'speed': 0.3}, 'ocean_current.speed', '{m_s: <number>}'),
    ({'vertical': -0.01}, 'ocean_current.vertical', '{m_s: <number>}'),
    ({'profile': {'type': 'linear', 'gradient': -0.002}}, 'ocean_current.profile.gradient',
     '{m_s_per_m: <number>}'),
    ({'profile': {'type': 'table', 'depth': [0, 20], 'speed': {'m_s': [0.3, 0.1]}}},
     'ocean_current.profile.depth', '{m: [<numbers>]}'),
    ({'profile': {'type': 'table', 'depth': {'m': [0, 20]}, 'speed': [0.3, 0.1]}},
     'ocean_current.profile.speed', '{m_s: [<numbers>]}'),
    ({'profile': {'type': 'table', 'depth': {'m': [0, 20]}, 'speed': {'m_s': [0.3, 0.1]},
                  'direction': [1.0, 2.0]}},
     'ocean_current.profile.direction', '{deg: [<numbers>]} or {rad: [<numbers>]}'),
    ({'gauss_markov': {'enabled': True, 'speed': {'std': 0.05, 'tau': {'s': 300}}}},
     'ocean_current.gauss_markov.speed.std', '{m_s: <number>}'),
    ({'gauss_markov': {'enabled': True, 'direction': {'std': 0.1, 'tau': {'s': 300}}}},
     'ocean_current.gauss_markov.direction.std', '{deg: <number>} or {rad: <number>}'),
    ({'gauss_markov': {'enabled': True, 'direction': {'std': {'deg': 5}, 'tau': 300}}},
     'ocean_current.gauss_markov.direction.tau', '{s: <number>}'),
])
def test_every_ocean_current_quantity_refuses_a_bare_number(change, field, forms):
    with pytest.raises(OceanCurrentConfigError) as info:
        OceanCurrentConfig.from_dict({'enabled': True, **change})
    message = str(info.value)
    assert message.startswith(f'{field}: a bare ') and 'has no unit' in message
    assert message.endswith(f'write it as {forms}')


SENSOR_FORMS = {
    'compass': ('deg', 'rad'), 'inclinometer': ('deg', 'rad'), 'gyro': ('deg_s', 'rad_s'),
    'pressure': ('pa', 'kpa', 'bar'), 'dvl': ('m_s', 'mm_s'), 'propeller': ('rad_s', 'rpm'),
}
FIELDS = (('noise', 'std', ''), ('noise', 'density', '_per_sqrt_hz'), ('bias', 'value', ''),
          ('bias_random_walk', 'std', '_per_sqrt_s'), ('quantisation', 'step', ''))


@pytest.mark.parametrize('sensor', sorted(se.SENSORS))
@pytest.mark.parametrize('term, key, suffix', FIELDS)
def test_every_sensor_quantity_refuses_a_bare_number_naming_its_units(sensor, term, key,
                                                                      suffix):
    with pytest.raises(SensorErrorConfigError) as info:
        SensorErrorConfig.from_dict(sensor, {term: {'enabled': True, key: 0.5}}, 10.0,
                                    defaults=None)
    message = str(info.value)
    assert message.startswith(f'sensor_errors.{sensor}.{term}.{key}: a bare number (0.5) '
                              'has no unit; write it as ')
    for unit in SENSOR_FORMS[sensor]:
        assert f'{{{unit}{suffix}: <number' in message, (unit, message)
    assert message.count('{') == len(SENSOR_FORMS[sensor])


def test_a_bare_latency_delay_is_refused():
    with pytest.raises(SensorErrorConfigError) as info:
        SensorErrorConfig.from_dict('dvl', {'latency': {'enabled': True, 'delay': 0.1}}, 10.0,
                                    defaults=None)
    assert str(info.value) == ('sensor_errors.dvl.latency.delay: a bare number (0.1) has no '
                               'unit; write it as {s: <number>} or {ms: <number>}')


def test_dimensionless_sensor_values_stay_bare():
    cfg = SensorErrorConfig.from_dict('dvl', {
        'noise': {'enabled': True, 'std': {'mm_s': 1}, 'proportional': 0.003},
        'scale_factor': {'enabled': True, 'ppm': 2000},
        'dropout': {'enabled': True, 'probability': 0.005, 'burst_length': 3}}, 10.0,
        defaults=None)
    assert (cfg.noise.proportional, cfg.scale_factor.fraction) == (0.003, (0.002,) * 3)
    assert (cfg.dropout.probability, cfg.dropout.burst_length) == (0.005, 3)
    with pytest.raises(SensorErrorConfigError, match='proportional must be a finite number'):
        SensorErrorConfig.from_dict('dvl', {'noise': {'enabled': True, 'std': {'m_s': 0.001},
                                                      'proportional': {'fraction': 0.1}}})


VEHICLE_UNIT_KEYS = [(section, name, vm._key(name, unit))
                     for section, entries in vm._SECTION_KEYS.items()
                     for name, unit in entries if unit]


def test_the_vehicle_file_has_every_dimensional_key_with_its_unit():
    doc = yaml.safe_load(vm.DEFAULT_VEHICLE_FILE.read_text())
    assert len(VEHICLE_UNIT_KEYS) == 25      # 14 constants, 6 drag and propulsion, 5 more
    for section, _, key in VEHICLE_UNIT_KEYS:
        assert key in doc[section], (section, key)


@pytest.mark.parametrize('section, bare, key', VEHICLE_UNIT_KEYS,
                         ids=[f'{s}.{b}' for s, b, _ in VEHICLE_UNIT_KEYS])
def test_a_vehicle_key_without_its_unit_is_refused_naming_the_key(tmp_path, section, bare,
                                                                  key):
    doc = yaml.safe_load(vm.DEFAULT_VEHICLE_FILE.read_text())
    doc[section][bare] = doc[section].pop(key)
    path = tmp_path / 'old.yaml'
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(vm.VehicleFileError) as info:
        vm.load_vehicle(path)
    assert str(info.value) == f'{path}: {section}.{bare}: needs its unit in the key: {key}'


def test_the_old_vehicle_constants_are_refused_by_the_first_one(tmp_path):
    path = tmp_path / 'old.yaml'
    path.write_text(vm.DEFAULT_VEHICLE_FILE.read_text().replace('  L_m: 5.3', '  L: 5.3'))
    with pytest.raises(vm.VehicleFileError, match=r'constants\.L: needs its unit in the key: '
                                                  r'L_m$'):
        vm.load_vehicle(path)


def test_bare_numbers_in_missions_and_faults_are_refused():
    text = ('name: m\nlegs:\n  - {name: a, speed: {m_s: 1}, heading: 90, depth: {m: 5}, '
            'end: {duration_s: 10}}\n')
    with pytest.raises(MissionError) as info:
        parse_mission_text(text, 'm.yaml')
    assert str(info.value) == ("m.yaml: leg 1 ('a'): heading: a bare number (90) has no "
                               "unit; write it as {deg: <number>} or {rad: <number>} or "
                               "'hold'")
    with pytest.raises(FaultError) as info:
        parse_faults([{'kind': 'current_step', 'at_s': 5, 'velocity': [0.3, 0, 0]}], 'f.yaml')
    assert str(info.value) == ('f.yaml: fault 1 (current_step): velocity: a bare list '
                               '([0.3, 0, 0]) has no unit; write it as {m_s: [<3 numbers>]}')
    with pytest.raises(FaultError) as info:
        parse_faults([{'kind': 'sensor_bias', 'sensor': 'pressure', 'at_s': 5, 'bias': 500}])
    assert str(info.value).endswith('bias: a bare number (500) has no unit; write it as '
                                    '{pa: <number>} or {m: <number>}')


# ================================================================= units scale to SI
def test_degrees_and_radians_give_the_same_current_vector():
    """Towards east at 0.3 m/s: north 0, east 0.3 (to 1e-12), whichever unit."""
    base = {'enabled': True, 'speed': {'m_s': 0.3}}
    a = OceanCurrent({**base, 'direction': {'deg': 90}}, 0, STEP_NS).at(0)
    b = OceanCurrent({**base, 'direction': {'rad': 1.5707963267948966}}, 0, STEP_NS).at(0)
    for current in (a, b):
        north, east = current_ned(current)
        assert abs(north) < 1e-12 and abs(east - 0.3) < 1e-12
    assert np.allclose(current_ned(a), current_ned(b), rtol=0.0, atol=1e-12)
    # towards south-west: both components -0.3 / sqrt(2)
    c = OceanCurrent({**base, 'direction': {'deg': 225}}, 0, STEP_NS).at(0)
    assert np.allclose(current_ned(c), (-0.3 / math.sqrt(2.0),) * 2, rtol=0.0, atol=1e-12)
    # the depth profile's directions and the Gauss-Markov std in degrees as in radians
    table = {'type': 'table', 'depth': {'m': [0, 40]}, 'speed': {'m_s': [0.4, 0.2]}}
    d = OceanCurrent({'enabled': True, 'profile': {**table, 'direction': {'deg': [350, 10]}}},
                     0, STEP_NS)
    r = OceanCurrent({'enabled': True, 'profile': {**table, 'direction': {
        'rad': [350 * DEG, 10 * DEG]}}}, 0, STEP_NS)
    assert d.config == r.config and d.at(0, 20.0)[:2] == pytest.approx((0.3, 0.0), abs=1e-12)
    gm = OceanCurrentConfig.from_dict({'enabled': True, 'gauss_markov': {
        'enabled': True, 'direction': {'std': {'deg': 10}, 'tau': {'s': 600}}}})
    assert gm.gm_direction == GaussMarkovTerm(10 * DEG, 600.0)


SCALES = [  # sensor, unit key, number written, SI value inside
    ('compass', 'deg', 0.5, 0.5 * math.pi / 180), ('compass', 'rad', 0.01, 0.01),
    ('inclinometer', 'deg', 0.2, 0.2 * math.pi / 180), ('inclinometer', 'rad', 0.003, 0.003),
    ('gyro', 'deg_s', 0.02, 0.02 * math.pi / 180), ('gyro', 'rad_s', 0.001, 0.001),
    ('pressure', 'pa', 500.0, 500.0), ('pressure', 'kpa', 0.5, 500.0),
    ('pressure', 'bar', 0.05, 5000.0), ('dvl', 'm_s', 0.002, 0.002), ('dvl', 'mm_s', 2, 0.002),
    ('propeller', 'rad_s', 0.5, 0.5), ('propeller', 'rpm', 60, 2 * math.pi),
]


@pytest.mark.parametrize('sensor, unit, written, si', SCALES,
                         ids=[f'{s}-{u}' for s, u, _, _ in SCALES])
def test_each_unit_of_each_sensor_scales_to_si(sensor, unit, written, si):
    rate = 25.0
    size = se.SENSORS[sensor][0]
    cfg = SensorErrorConfig.from_dict(sensor, {
        'noise': {'enabled': True, 'std': {unit: written}},
        'bias': {'enabled': True, 'value': {unit: written}},
        'bias_random_walk': {'enabled': True, 'std': {f'{unit}_per_sqrt_s': written}},
        'quantisation': {'enabled': True, 'step': {unit: written}}}, rate, defaults=None)
    assert cfg.noise.std == pytest.approx(si, rel=1e-15)
    assert cfg.bias.value == pytest.approx((si,) * size, rel=1e-15)
    assert cfg.bias_random_walk.std == pytest.approx((si,) * size, rel=1e-15)
    assert cfg.quantisation.step == pytest.approx(si, rel=1e-15)
    density = SensorErrorConfig.from_dict(sensor, {'noise': {
        'enabled': True, 'density': {f'{unit}_per_sqrt_hz': written}}}, rate, defaults=None)
    assert density.noise.std == pytest.approx(si * 5.0, rel=1e-15)     # sqrt(25 Hz)


def test_compass_noise_in_degrees_is_radians_inside_and_per_axis_lists_scale():
    cfg = SensorErrorConfig.from_dict('compass', {'noise': {'enabled': True,
                                                            'std': {'deg': 0.5}}},
                                      defaults=None)
    assert cfg.noise.std == 0.5 * math.pi / 180
    inc = SensorErrorConfig.from_dict('inclinometer', {'bias': {
        'enabled': True, 'value': {'deg': [0.2, -0.1]}}}, defaults=None)
    assert inc.bias.value == (0.2 * DEG, -0.1 * DEG)
    late = SensorErrorConfig.from_dict('dvl', {'latency': {'enabled': True,
                                                           'delay': {'ms': 150}}},
                                       defaults=None)
    assert late.latency.delay_ns == 150_000_000


# ================================================= the same samples as the SI objects
def si_default_configs(rates: dict) -> dict:
    """The default environment's error models written directly as SI config objects
    (the documented defaults: README sensor table, sensor_errors.DEFAULTS)."""
    off = dict(scale_factor=None, latency=LatencyConfig(), dropout=DropoutConfig())

    def cfg(sensor, **terms):
        size, wrap = se.SENSORS[sensor]
        full = {**off, **terms}
        full['scale_factor'] = full['scale_factor'] or ScaleFactorConfig(False, (0.0,) * size)
        full.setdefault('bias_random_walk', RandomWalkConfig(False, (0.0,) * size))
        return SensorErrorConfig(sensor=sensor, size=size, wrap=wrap, rate_hz=rates[sensor],
                                 **full)

    return {
        'compass': cfg('compass', noise=NoiseConfig(True, 0.5 * DEG),
                       bias=BiasConfig(False, (1.0 * DEG,)),
                       bias_random_walk=RandomWalkConfig(True, (0.002 * DEG,)),
                       quantisation=QuantisationConfig(True, 0.1 * DEG)),
        'gyro': cfg('gyro', noise=NoiseConfig(True, 0.01 * DEG * math.sqrt(rates['gyro'])),
                    bias=BiasConfig(False, (0.02 * DEG,) * 3),
                    bias_random_walk=RandomWalkConfig(True, (3.0e-5 * DEG,) * 3),
                    scale_factor=ScaleFactorConfig(False, (1000.0 * 1e-6,) * 3),
                    quantisation=QuantisationConfig(False, 0.01 * DEG)),
        'inclinometer': cfg('inclinometer', noise=NoiseConfig(True, 0.1 * DEG),
                            bias=BiasConfig(False, (0.2 * DEG,) * 2),
                            quantisation=QuantisationConfig(True, 0.01 * DEG)),
        'pressure': cfg('pressure', noise=NoiseConfig(True, 500.0),
                        bias=BiasConfig(False, (5000.0,)),
                        quantisation=QuantisationConfig(True, 100.0)),
        'dvl': cfg('dvl', noise=NoiseConfig(True, 0.001, 0.003),
                   bias=BiasConfig(False, (0.0,) * 3),
                   scale_factor=ScaleFactorConfig(False, (0.002,) * 3),
                   quantisation=QuantisationConfig(True, 0.001),
                   latency=LatencyConfig(False, 100_000_000),
                   dropout=DropoutConfig(True, 0.005, 3)),
        'propeller': cfg('propeller', noise=NoiseConfig(False, 0.0),
                         bias=BiasConfig(False, (0.0,)),
                         quantisation=QuantisationConfig(True, 2 * math.pi * rates['propeller']
                                                         / 256)),
    }


TRUE = {'compass': 1.234, 'gyro': (0.01, -0.02, 0.003), 'inclinometer': (0.05, -0.1),
        'pressure': 2.0e5, 'dvl': (1.5, -0.1, 0.02), 'propeller': 120.0}


def samples(models: dict, n: int = 3000) -> dict:
    out = {}
    for name, m in models.items():
        rows = []
        for k in range(n):
            t = k * 100_000_000
            m.measure(t, TRUE[name])
            rows += [(s.stamp_ns, s.value, s.dropped) for s in m.release(t)]
        out[name] = rows
    return out


@pytest.mark.parametrize('seed', [0, 11])
def test_default_environment_samples_are_bit_identical_to_the_si_configuration(seed):
    rates = plant_rates()
    env = load_environment('')
    from_file = build_error_models(env['sensor_errors'], seed, rates)
    expected = si_default_configs(rates)
    for name, model in from_file.items():
        assert model.config == expected[name], name
    direct = {name: SensorErrorModel(cfg, seed) for name, cfg in expected.items()}
    a, b = samples(from_file), samples(direct)
    assert a == b                                     # float equality, every sample
    assert a['compass'][5][1] != TRUE['compass']      # and they are corrupted samples


NON_DEFAULT = """
sensor_errors:
  compass:
    noise: {enabled: true, std: {deg: 0.7}}
    bias: {enabled: true, value: {deg: 1.5}}
    quantisation: {enabled: true, step: {deg: 0.05}}
  gyro:
    noise: {enabled: true, density: {deg_s_per_sqrt_hz: 0.02}}
    bias: {enabled: true, value: {deg_s: [0.01, 0.02, -0.03]}}
    bias_random_walk: {enabled: true, std: {deg_s_per_sqrt_s: 4.0e-5}}
    scale_factor: {enabled: true, ppm: 500}
  inclinometer:
    bias_random_walk: {enabled: true, std: {deg_per_sqrt_s: [0.001, 0.002]}}
  pressure:
    noise: {enabled: true, std: {kpa: 1.5}}
    bias: {enabled: true, value: {bar: 0.05}}
    quantisation: {enabled: true, step: {pa: 200}}
  dvl:
    noise: {enabled: true, std: {mm_s: 2}, proportional: 0.004}
    latency: {enabled: true, delay: {ms: 100}}
  propeller:
    noise: {enabled: true, std: {rpm: 2}}
ocean_current:
  enabled: true
  speed: {m_s: 0.3}
  direction: {deg: 60}
  vertical: {m_s: 0.01}
  gauss_markov:
    enabled: true
    speed: {std: {m_s: 0.05}, tau: {s: 300}}
    direction: {std: {deg: 10}, tau: {s: 600}}
"""


def test_a_non_default_environment_is_bit_identical_to_its_si_configuration(tmp_path):
    path = tmp_path / 'env.yaml'
    path.write_text(NON_DEFAULT)
    env = load_environment(str(path))
    rates = plant_rates()
    from_file = build_error_models(env['sensor_errors'], 3, rates)
    # the terms the file does not write are the defaults; those it writes, SI objects
    expected = {name: SensorErrorConfig.from_dict(name, {}, rates[name]) for name in se.SENSORS}
    c = expected['compass']
    expected['compass'] = SensorErrorConfig(**{
        **c.__dict__, 'noise': NoiseConfig(True, 0.7 * DEG), 'bias': BiasConfig(True, (1.5 * DEG,)),
        'quantisation': QuantisationConfig(True, 0.05 * DEG)})
    g = expected['gyro']
    expected['gyro'] = SensorErrorConfig(
        sensor='gyro', size=3, wrap=None, rate_hz=rates['gyro'],
        noise=NoiseConfig(True, 0.02 * DEG * math.sqrt(rates['gyro'])),
        bias=BiasConfig(True, (0.01 * DEG, 0.02 * DEG, -0.03 * DEG)),
        bias_random_walk=RandomWalkConfig(True, (4.0e-5 * DEG,) * 3),
        scale_factor=ScaleFactorConfig(True, (500 * 1e-6,) * 3),
        quantisation=g.quantisation, latency=g.latency, dropout=g.dropout)
    i = expected['inclinometer']
    expected['inclinometer'] = SensorErrorConfig(
        **{**i.__dict__, 'bias_random_walk': RandomWalkConfig(True, (0.001 * DEG,
                                                                     0.002 * DEG))})
    p = expected['pressure']
    expected['pressure'] = SensorErrorConfig(**{
        **p.__dict__, 'noise': NoiseConfig(True, 1500.0), 'bias': BiasConfig(True, (5000.0,)),
        'quantisation': QuantisationConfig(True, 200.0)})
    d = expected['dvl']
    expected['dvl'] = SensorErrorConfig(**{
        **d.__dict__, 'noise': NoiseConfig(True, 0.002, 0.004),
        'latency': LatencyConfig(True, 100_000_000)})
    pr = expected['propeller']
    expected['propeller'] = SensorErrorConfig(**{**pr.__dict__,
                                                 'noise': NoiseConfig(True, 2 * RPM)})
    for name in se.SENSORS:
        assert from_file[name].config == expected[name], name
    direct = {name: SensorErrorModel(cfg, 3) for name, cfg in expected.items()}
    assert samples(from_file) == samples(direct)
    # the ocean current likewise, against its SI config object
    si_current = OceanCurrentConfig(enabled=True, speed=0.3, direction=60 * DEG, vertical=0.01,
                                    gm_speed=GaussMarkovTerm(0.05, 300.0),
                                    gm_direction=GaussMarkovTerm(10 * DEG, 600.0))
    a = OceanCurrent(env['ocean_current'], 3, STEP_NS)
    b = OceanCurrent(si_current, 3, STEP_NS)
    assert a.config == si_current
    assert [a.at(k * STEP_NS, 10.0) for k in range(5000)] == \
        [b.at(k * STEP_NS, 10.0) for k in range(5000)]


# ================================================= every file of the repository parses
ROS_PARAMETER_FILES = {'plant.yaml', 'controllers.yaml', 'mission.yaml', 'guidance.yaml'}


def test_every_yaml_file_the_project_reads_parses():
    files = sorted(p for p in (ROOT / 'ros2_ws/src').rglob('*.yaml'))
    read = [p for p in files if p.name not in ROS_PARAMETER_FILES]
    kinds = {}
    for path in read:
        if path.parent == MISSION_DIR:
            mission = load_mission(path)
            assert mission.legs, path
            kinds[path.name] = 'mission'
        elif path == vm.DEFAULT_VEHICLE_FILE:
            assert vm.load_vehicle(path).L == 5.3
            kinds[path.name] = 'vehicle'
        elif path.parent == CONFIG_DIR:
            env = load_environment(str(path))
            build_error_models(env.get('sensor_errors'), 0, plant_rates())
            OceanCurrent(env.get('ocean_current'), 0, STEP_NS)
            kinds[path.name] = 'environment'
        elif path.parent == CAMPAIGN_DIR:
            from utm_auv_campaign.campaign_file import load_campaign
            assert load_campaign(path).distributions, path
            kinds[path.name] = 'campaign'
    assert kinds == {'paper.yaml': 'mission', 'square.yaml': 'mission',
                     'nps_auv2.yaml': 'vehicle', 'environment.yaml': 'environment',
                     'ideal.yaml': 'environment', 'coefficients_20pct.yaml': 'campaign',
                     'sea_and_trim.yaml': 'campaign'}, 'a YAML file nobody checks here'


def test_the_examples_in_the_environment_file_comments_parse():
    text = (CONFIG_DIR / 'environment.yaml').read_text()
    text = text[text.index('# For example'):]
    lines = [line[4:] for line in text.splitlines() if line.startswith('#   ')]
    split = next(k for k, line in enumerate(lines) if line == 'enabled: true')
    models = build_error_models(yaml.safe_load('\n'.join(lines[:split])), 0, plant_rates())
    assert models['compass'].config.noise.std == 0.5 * DEG
    assert models['dvl'].config.latency.delay_ns == 100_000_000
    current = OceanCurrentConfig.from_dict(yaml.safe_load('\n'.join(lines[split:])))
    assert current.direction == 90 * DEG and current.gm_direction.std == 10 * DEG


def readme_yaml_blocks() -> list:
    text = (ROOT / 'README.md').read_text()
    return [yaml.safe_load(b) for b in re.findall(r'```yaml\n(.*?)```', text, re.S)]


def test_every_yaml_snippet_of_the_readme_parses():
    kinds = []
    for doc in readme_yaml_blocks():
        if 'legs' in doc:
            parse_mission_text(yaml.safe_dump(doc), 'README')
            kinds.append('mission')
        elif 'faults' in doc:
            assert parse_faults(doc['faults'], 'README')
            kinds.append('faults')
        else:
            assert set(doc) <= {'sensor_errors', 'ocean_current'}, doc
            build_error_models(doc.get('sensor_errors'), 0, plant_rates())
            OceanCurrent(doc.get('ocean_current'), 0, STEP_NS)
            kinds.append('environment')
    # The mission of the units section and the waypoint leg of the guidance section.
    assert sorted(kinds) == ['environment', 'environment', 'faults', 'mission', 'mission']
    text = ' '.join((ROOT / 'README.md').read_text().split())
    assert BARE_DIRECTION in text                      # the README quotes the real message


def test_the_sensor_error_defaults_are_si_with_si_unit_keys():
    """DEFAULTS is code: SI values written under the SI unit keys (scale 1)."""
    si_keys = {'rad', 'rad_s', 'pa', 'm_s', 's', 'rad_per_sqrt_s', 'rad_s_per_sqrt_s',
               'pa_per_sqrt_s', 'm_s_per_sqrt_s', 'rad_s_per_sqrt_hz'}
    for sensor, terms in se.DEFAULTS.items():
        for term, spec in terms.items():
            for key, value in spec.items():
                if isinstance(value, dict):
                    (unit,) = value
                    assert unit in si_keys, (sensor, term, key, unit)


# ===================================== ROS parameters: the unit at the end of the name
def test_every_ros_parameter_with_a_unit_ends_with_its_suffix():
    """Every parameter each node declares: a unit means a name ending with its suffix
    (the sliding-mode vectors, whose elements differ in unit, the one exception); the
    shipped parameters files have exactly those names."""
    import param_files
    from utm_auv_common.parameters import UNIT_SUFFIX, flatten
    from utm_auv_control.mission_node import PARAMETERS as MISSION
    from utm_auv_guidance.guidance_node import PARAMETERS as GUIDANCE
    from utm_auv_sim.plant_config import PARAMETERS as PLANT
    nodes = {'plant': PLANT, 'mission': MISSION, 'guidance': GUIDANCE,
             **param_files.controller_specs()}
    with_unit = exempt = 0
    for node, specs in nodes.items():
        for spec in specs.values():
            if ',' in spec.unit:
                assert spec.type == 'float_array' and spec.name.startswith('smc_'), spec.name
                exempt += 1
            elif spec.unit:
                assert spec.ros_name.endswith('_' + UNIT_SUFFIX[spec.unit]), (node, spec.name)
                with_unit += 1
            else:
                assert spec.ros_name == spec.name
    assert with_unit >= 90 and exempt == 4, (with_unit, exempt)
    for path, text in param_files.files().items():
        doc = yaml.safe_load(text)
        for section, body in doc.items():
            node = section.split('/')[-1]
            keys = set(flatten(body['ros__parameters']))
            assert keys == {s.ros_name for s in nodes[node].values()}, path
    assert MISSION['max_depth'].ros_name == 'max_depth_m'
    assert PLANT['safe_commands.propeller'].ros_name == 'safe_commands.propeller_rad_s'
    assert PLANT['integration_rate_hz'].ros_name == 'integration_rate_hz'   # kept as it is
    assert GUIDANCE['ilos_gain'].ros_name == 'ilos_gain_m_s'
    assert GUIDANCE['alos_gain'].ros_name == 'alos_gain_rad_per_m_per_s'
    assert GUIDANCE['lookahead_m'].ros_name == 'lookahead_m'


def test_a_unit_without_a_suffix_is_refused_where_the_parameter_is_declared():
    from utm_auv_common.parameters import Param
    assert Param('x', 1.0, 'd', unit='rad/(m s)').ros_name == 'x_rad_per_m_per_s'
    assert Param('gain', 1.0, 'd', unit='(rad/s)/(m/s)').ros_name == 'gain_rad_s_per_m_s'
    with pytest.raises(ValueError, match=r"parameter speed: unit 'km/h' has no name suffix"):
        Param('speed', 1.0, 'd', unit='km/h')


class _Overrides:
    """What declare() reads of a node before it declares anything: its start values."""

    def __init__(self, *names):
        self._parameter_overrides = dict.fromkeys(names, None)

    def declare_parameter(self, name, *args):
        raise AssertionError(f'declared {name} despite a refused start value')


@pytest.mark.parametrize('given, message', [
    ('max_depht_m', 'parameter max_depht_m: not a parameter of this node (did you mean '
     'max_depth_m?)'),
    ('alos_gain_rad_per_m_s', 'parameter alos_gain_rad_per_m_s: not a parameter of this '
     'node (did you mean alos_gain_rad_per_m_per_s?)'),
    ('colour', 'parameter colour: not a parameter of this node;'),
])
def test_a_start_value_under_a_name_the_node_does_not_have_is_refused(given, message):
    """A typo in `-p NAME:=VALUE` or a parameters file would be ignored by ROS (the node
    flies the default); it is refused before anything is declared, naming the closest
    parameter. rclpy's own parameters pass."""
    from utm_auv_common.parameters import Param, declare
    from utm_auv_control.mission_node import PARAMETERS as MISSION
    from utm_auv_guidance.guidance_node import PARAMETERS as GUIDANCE
    specs = GUIDANCE if given.startswith('alos') else MISSION
    with pytest.raises(ValueError) as info:
        declare(_Overrides(given, 'use_sim_time'), specs)
    assert str(info.value).startswith(message)
    with pytest.raises(ValueError, match=r'^parameter b: not a parameter .*\(and 1 more\)'):
        declare(_Overrides('b', 'c', 'qos_overrides./x.publisher.depth'),
                {'a': Param('a', 1.0, 'd', unit='m')})


def test_a_ros_parameter_given_without_its_unit_stops_the_node_naming_the_right_name(
        procs):
    """A careless operator's `-p command_timeout:=1.0` (the name before units): ROS
    would ignore it as undeclared and fly the default; the plant refuses to start."""
    procs.start('plant', 'plant.py', '--ros-args', '-p', 'command_timeout:=1.0',
                    '-p', 'time_mode:=sim', '-p', 'duration_s:=1.0')
    code = procs.wait('plant', timeout=120)
    err = procs.log('plant')
    assert code == 2, err
    assert 'parameter command_timeout: needs its unit in the name: command_timeout_s' in err
