"""The plant runtime (utm_auv_sim/plant_runtime.py) without ROS: sample rates and stamps,
what the samples carry, dropouts, the DVL without bottom lock, latency, the command
watchdog, faults and their events, determinism; the plant's configuration
(plant_config.py) and the shared parameter declarations (utm_auv_common/parameters.py)."""
import math

import pytest

from utm_auv_common.parameters import Param, check, flatten, params_yaml
from utm_auv_sim import plant_runtime as pr
from utm_auv_sim.faults import parse_fault, parse_faults
from utm_auv_sim.plant import InitialConditions
from utm_auv_sim.plant_config import PARAMETERS, PlantConfig, load_environment
from utm_auv_sim.plant_runtime import PlantRuntime
from utm_auv_sim.sensors import SensorConfig
from utm_auv_sim.vehicle_model import DR, DS, N, PSI, Q, R, NpsAuv2Model, Z, load_vehicle

MS = 1_000_000
S = 1_000_000_000
IDEAL = load_environment('ideal')
RHO_G = 1025.0 * 9.81
MODEL = NpsAuv2Model(load_vehicle())


def runtime(rates=None, environment=IDEAL, faults=(), **kw) -> PlantRuntime:
    rates = {**dict.fromkeys(('compass', 'gyro', 'inclinometer', 'pressure', 'dvl',
                              'propeller', 'ground_truth'), 10.0), **(rates or {})}
    return PlantRuntime(MODEL, kw.pop('initial', InitialConditions()), 100.0,
                        rates_hz=rates, environment=environment,
                        faults=parse_faults(list(faults)), **kw)


def samples(steps) -> dict:
    """name -> [(stamp_ns, value, altitude)] over a list of Steps."""
    out = {}
    for step in steps:
        for s in step.instant.samples:
            out.setdefault(s.name, []).append((s.stamp_ns, s.value, s.altitude))
    return out


# ------------------------------------------------------------------- rates, values
def test_each_sensor_at_its_rate_with_exact_stamps():
    rt = runtime({'gyro': 50.0, 'pressure': 20.0, 'ground_truth': 5.0, 'dvl': 1.0})
    steps = rt.advance_to(2 * S)
    assert rt.time_ns == 2 * S and rt.step_index == 200
    got = samples(steps)
    for name, rate, count in (('compass', 10, 21), ('gyro', 50, 101), ('pressure', 20, 41),
                              ('dvl', 1, 3), ('inclinometer', 10, 21), ('propeller', 10, 21)):
        stamps = [t for t, _, _ in got[name]]
        assert stamps == [k * S // rate for k in range(count)], name
    truth = [s.instant.ground_truth.stamp_ns for s in steps if s.instant.ground_truth]
    assert truth == [k * 200 * MS for k in range(11)]
    # A sensor instant is any step where something was sampled: the gyro's 20 ms and
    # the pressure's 50 ms here.
    assert [s.instant.t_ns for s in steps if s.instant.sensor_instant] == \
        sorted({k * 20 * MS for k in range(101)} | {k * 50 * MS for k in range(41)})
    assert steps[1].instant.measured == () and steps[1].instant.samples == ()


def test_samples_carry_the_message_units_and_conventions():
    cfg = SensorConfig(magnetic_declination=0.1, gravity=MODEL.params.g)
    rt = runtime(initial=InitialConditions(speed=1.5, depth=20.0, heading=1.0),
                 sensor_config=cfg)
    first = rt.instant()
    x = rt.state
    by_name = {s.name: s for s in first.samples}
    assert set(by_name) == {'compass', 'gyro', 'inclinometer', 'pressure', 'dvl', 'propeller'}
    assert by_name['compass'].value == pytest.approx(1.0 - 0.1, abs=1e-15)   # magnetic, rad
    assert by_name['pressure'].value == pytest.approx(101325.0 + RHO_G * 20.0, rel=1e-12)
    assert by_name['inclinometer'].value == (0.0, 0.0)
    assert by_name['dvl'].value == (1.5, -0.0, -0.0) and by_name['dvl'].altitude == 40.0
    assert by_name['dvl'].bottom_lock
    assert by_name['propeller'].value == x[N] > 100.0          # rad/s holding 1.5 m/s
    assert all(s.stamp_ns == 0 and s.variance == 0.0 for s in first.samples)
    assert first.ground_truth.state == tuple(x)
    # Turning: the gyro is FLU (p, -q, -r).
    rt.set_command('rudder', 0.2)
    rt.advance_to(3 * S)
    g = rt.instant().sample('gyro')
    assert g.value == (rt.state[3], -rt.state[Q], -rt.state[R])
    assert g.value[2] > 0.01                 # + rudder turns to port: FLU yaw rate up


def test_noise_variance_is_carried_and_the_same_seed_gives_the_same_samples():
    env = load_environment('')               # the package default: noise on
    a = runtime(environment=env, seed=3)
    b = runtime(environment=env, seed=3)
    c = runtime(environment=env, seed=4)
    sa, sb, sc = (samples(r.advance_to(5 * S)) for r in (a, b, c))
    assert sa == sb and sa != sc
    var = {s.name: s.variance for s in a.instant().samples}
    assert var['pressure'] == 500.0 ** 2                      # Pa^2: 500 Pa RMS
    assert var['compass'] == pytest.approx(math.radians(0.5) ** 2, rel=1e-12)
    assert var['propeller'] == 0.0                            # no noise term


# --------------------------------------------------------------- dropouts, DVL lock
def test_a_dropout_fault_removes_the_samples_in_its_window_and_the_dvl_reports_a_dropout():
    rt = runtime(faults=[{'kind': 'sensor_dropout', 'sensor': 'pressure', 'at_s': 1.0,
                          'duration_s': 0.5},
                         {'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 1.0,
                          'duration_s': 0.3}])
    got = samples(rt.advance_to(2 * S))
    pressure = [t for t, _, _ in got['pressure']]
    assert pressure == [k * 100 * MS for k in range(21) if not 10 <= k < 15]
    dvl = {t: (v, alt) for t, v, alt in got['dvl']}
    assert len(dvl) == 21                       # the DVL is never silent
    for k in range(21):
        v, alt = dvl[k * 100 * MS]
        if 10 <= k < 13:
            assert v is None and math.isnan(alt)
        else:
            assert v is not None and alt == 50.0
    flagged = [s.stamp_ns for step in rt.advance_to(3 * S) for s in step.instant.samples
               if s.name == 'dvl' and s.dropout]
    assert flagged == []                        # after the fault: lock, no dropout
    rt2 = runtime(faults=[{'kind': 'sensor_dropout', 'sensor': 'dvl', 'at_s': 1.0,
                           'duration_s': 0.3}])
    dropped = [(s.stamp_ns, s.dropout, s.bottom_lock) for step in rt2.advance_to(2 * S)
               for s in step.instant.samples if s.name == 'dvl' and s.value is None]
    assert dropped == [(k * 100 * MS, True, False) for k in (10, 11, 12)]
    assert len(got['compass']) == 21            # other sensors untouched


def test_the_error_model_dropout_removes_samples_too():
    env = {'sensor_errors': {'enabled': True, 'gyro': {
        'dropout': {'enabled': True, 'probability': 0.2, 'burst_length': 1}}}}
    rt = runtime(environment=env, seed=1)
    got = samples(rt.advance_to(20 * S))
    lost = 201 - len(got['gyro'])
    assert lost == rt.errors['gyro'].dropped_count and 20 < lost < 65   # ~20 % of 201


def test_an_error_model_dvl_dropout_is_a_dropout_not_a_lost_lock():
    env = {'sensor_errors': {'enabled': True, 'dvl': {
        'dropout': {'enabled': True, 'probability': 0.2, 'burst_length': 1}}}}
    rt = runtime(environment=env, seed=1)
    dvl = [s for step in rt.advance_to(20 * S) for s in step.instant.samples
           if s.name == 'dvl']
    assert len(dvl) == 201                      # never silent
    none = [s for s in dvl if s.value is None]
    assert len(none) == rt.errors['dvl'].dropped_count and 20 < len(none) < 65
    assert all(s.dropout and not s.bottom_lock for s in none)
    assert not any(s.dropout for s in dvl if s.value is not None)


def test_dvl_without_bottom_lock_beyond_its_range_and_with_lock_within_it():
    far = runtime(sensor_config=SensorConfig(sea_floor_depth=200.0, gravity=MODEL.params.g))
    s = far.instant().sample('dvl')
    assert s.value is None and not s.bottom_lock and math.isnan(s.altitude)  # 190 m > 90 m
    assert not s.dropout                                                     # lock lost
    near = runtime(sensor_config=SensorConfig(sea_floor_depth=10.3, gravity=MODEL.params.g))
    s = near.instant().sample('dvl')
    assert s.value is None and math.isnan(s.altitude)                        # 0.3 m < 0.5 m
    ok = runtime(sensor_config=SensorConfig(sea_floor_depth=100.0, gravity=MODEL.params.g))
    s = ok.instant().sample('dvl')
    assert s.bottom_lock and s.altitude == 90.0                              # at the limit


def test_latency_releases_a_sample_later_with_its_measurement_stamp():
    env = {'sensor_errors': {'enabled': True, 'dvl': {
        'noise': {'enabled': False}, 'quantisation': {'enabled': False},
        'dropout': {'enabled': False}, 'latency': {'enabled': True, 'delay': {'s': 0.1}}}}}
    rt = runtime(environment=env, rates={'dvl': 5.0})
    steps = rt.advance_to(1 * S)
    released = [(s.instant.t_ns, x.stamp_ns, x.altitude) for s in steps
                for x in s.instant.samples if x.name == 'dvl']
    assert released == [(t + 100 * MS, t, 50.0) for t in range(0, 900 * MS, 200 * MS)]


# ------------------------------------------------------------- command watchdog
def test_command_watchdog_trips_after_command_timeout_and_lifts_on_a_command():
    rt = runtime(command_timeout=2.0, safe_commands={'rudder': 0.05, 'stern_plane': 0.0,
                                                     'propeller': 30.0})
    rt.instant()
    assert rt.set_command('rudder', 0.1, stamp_ns=0).accepted
    steps = rt.advance_to(3 * S)
    events = [(s.instant.t_ns - rt.step_ns, e) for s in steps for e in s.events]
    assert [(t, e.kind, e.subject) for t, e in events] == \
        [(2_010 * MS, pr.COMMAND_LOST, 'rudder')]       # age 2.01 s > 2 s; never-commanded
    assert events[0][1].t_ns == 2_010 * MS               # channels are waiting, not lost
    assert 'no rudder command for 2 s: rudder set to its safe value 0.05' == events[0][1].text
    assert rt.command['rudder'] == 0.05 and rt.plant.commands_lost == {'rudder'}
    assert rt.command_stamp_ns['rudder'] == 0
    rt.set_command('rudder', -0.1, stamp_ns=3 * S)
    step = rt.step()
    assert [(e.kind, e.subject, e.t_ns) for e in step.events] == \
        [(pr.COMMAND_RESTORED, 'rudder', 3 * S)]
    assert rt.command['rudder'] == -0.1 and not rt.plant.commands_lost
    # A rejected command does not lift it.
    rt.advance_to(6 * S)
    assert rt.plant.commands_lost == {'rudder'}
    assert not rt.set_command('rudder', math.nan).accepted
    assert rt.step().events == () and rt.plant.commands_lost == {'rudder'}
    assert rt.plant.commands_lost_count['rudder'] == 2


# ------------------------------------------------------------------------ faults
def test_stuck_fin_holds_its_angle_against_the_command_and_fault_events():
    rt = runtime(faults=[{'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1.0,
                          'duration_s': 2.0, 'angle': {'deg': 10}}])
    rt.instant()
    rt.set_command('rudder', math.radians(-5.0))
    steps = rt.advance_to(5 * S)
    events = [e for s in steps for e in s.events]
    assert [(e.kind, e.t_ns, e.subject) for e in events] == [
        (pr.FAULT_STARTED, 1 * S, 'rudder'), (pr.FAULT_ENDED, 3 * S, 'rudder')]
    assert events[0].text.startswith('fault started at 1.00 s: fin_stuck')
    fin = {s.instant.t_ns: s.instant.ground_truth.state[DR] for s in steps
           if s.instant.ground_truth}
    assert fin[1 * S] == pytest.approx(math.radians(-5.0), abs=1e-4)   # following the command
    assert fin[3 * S] == pytest.approx(math.radians(10.0), abs=1e-6)   # stuck (T = 0.1 s)
    assert fin[5 * S] == pytest.approx(math.radians(-5.0), abs=1e-6)   # free again
    assert rt.command['rudder'] == math.radians(-5.0)                  # the command is held
    assert rt.active_faults == []


def test_faults_added_and_cleared_at_run_time_and_kills_left_to_the_owner():
    rt = runtime(faults=[{'kind': 'controller_kill', 'controller': 'depth_controller',
                          'at_s': 2.5}])
    rt.advance_to(1 * S)
    rt.add_fault(parse_fault({'kind': 'sensor_frozen', 'sensor': 'compass',
                              'at_s': 1.0}))
    steps = rt.advance_to(2 * S)
    compass = {x.value for s in steps for x in s.instant.samples if x.name == 'compass'}
    assert len(compass) == 1                         # frozen from 1 s on
    assert rt.clear_faults() == 1                    # the kill has not started yet
    events = [(e.kind, e.subject, e.t_ns) for s in rt.advance_to(3 * S) for e in s.events]
    assert events == [(pr.FAULT_ENDED, 'compass', 2 * S),
                      (pr.FAULT_STARTED, 'depth_controller', 2_500 * MS)]
    assert [f.target for f in rt.kills(0, 3 * S)] == ['depth_controller']


def test_current_and_depth():
    env = {**IDEAL, 'ocean_current': {'enabled': True, 'speed': {'m_s': 0.5},
                                      'direction': {'deg': 90}}}
    rt = runtime(environment=env)
    rt.advance_to(10 * S)
    assert rt.plant.current == (0.5, math.pi / 2, 0.0)
    assert rt.state[Z] == pytest.approx(10.0, abs=0.2)
    assert abs(rt.state[PSI]) < 0.2


def test_call_order_is_enforced():
    rt = runtime()
    with pytest.raises(RuntimeError, match='before instant'):
        rt.begin_step()
    first = rt.instant(0)
    assert rt.instant() is first                 # once per step
    with pytest.raises(ValueError, match='the plant is at 0 ns'):
        rt.instant(10 * MS)
    with pytest.raises(RuntimeError, match='without begin_step'):
        rt.integrate()
    assert rt.begin_step() == ()
    after = rt.integrate()
    assert after.t_ns == 10 * MS and rt.instant() is after
    assert rt.advance_to(10 * MS) == []


# -------------------------------------------------------------------- configuration
def test_config_from_defaults_builds_the_runtime_of_the_node():
    cfg = PlantConfig.from_values({'environment_file': 'ideal'})
    assert cfg.time_mode == 'realtime' and cfg.real_time_factor == 1.0
    assert cfg.step_ns == 10 * MS and cfg.lockstep_divisors == {
        'propeller': 10, 'rudder': 10, 'stern_plane': 10}
    assert cfg.safe_commands == {'rudder': 0.0, 'stern_plane': 0.0, 'propeller': 0.0}
    assert set(cfg.wait_for.values()) == {0}
    rt = cfg.runtime()
    assert rt.plant.command_timeout_ns == 2 * S and rt.schedule.divisors['compass'] == 10
    assert rt.instant().sample('pressure').value == 101325.0 + RHO_G * 10.0


def test_config_structured_parameters():
    cfg = PlantConfig.from_values({
        'time_mode': 'lockstep', 'lockstep_commands.bow_planes': 5.0,
        'lockstep_commands.rudder': 0.0, 'wait_for_subscribers.all': 1,
        'wait_for_subscribers.sensors.compass': 3, 'safe_commands.propeller': 50.0,
        'environment_file': 'ideal'})
    assert cfg.lockstep_divisors == {'propeller': 10, 'stern_plane': 10, 'bow_planes': 20}
    assert cfg.wait_for['sensors/compass'] == 3 and cfg.wait_for['ground_truth/fins'] == 1
    assert cfg.runtime().plant.safe_commands['propeller'] == 50.0


@pytest.mark.parametrize('values, reason', [
    ({'safe_commands.rudder': 2.0}, 'parameter safe_commands.rudder_rad = 2.0 rad is out of '
                                    'range [-1.5708, 1.5708] rad'),
    ({'lockstep_commands.rudder': 30.0}, 'must divide the integration rate'),
    ({'integration_rate_hz': 30.0}, 'whole number of nanoseconds'),
    ({'time_mode': 'fast'}, "time_mode: must be one of 'realtime', 'sim', 'lockstep'"),
    ({'wait_for_subscribers.sensors.gyro': -1}, 'wait_for_subscribers.sensors.gyro = -1'),
    ({'seed': 1.5}, 'parameter seed: must be an integer'),
    ({'pressure_offset': [0.0, 0.0]}, 'must have 3 elements'),
    ({'dvl_offset': [0.0, math.nan, 0.0]}, 'element 1 must be finite'),
    ({'dvl_min_altitude': 50.0, 'dvl_max_altitude': 40.0},
     'dvl_min_altitude_m 50.0 must be at most dvl_max_altitude_m 40.0'),
    ({'time_mode': 'lockstep', 'best_effort_commands': True}, 'cannot be used with'),
    ({'real_time_factor': 0.0}, 'real_time_factor = 0.0 is out of range'),
    ({'safe_commands': ['rudder=0.1']}, "unknown plant parameters ['safe_commands']"),
])
def test_config_refuses_with_the_reason(values, reason):
    with pytest.raises(ValueError) as exc:
        PlantConfig.from_values(values)
    assert reason in str(exc.value)


def test_safe_command_beyond_the_vehicle_limit_is_refused_at_start():
    cfg = PlantConfig.from_values({'safe_commands.rudder': 0.5, 'environment_file': 'ideal'})
    with pytest.raises(ValueError, match=r'safe_commands: rudder = 0.5 is outside \+-0.349'):
        cfg.runtime()


def test_every_parameter_has_a_description_and_numbers_a_unit_or_a_range():
    for name, spec in PARAMETERS.items():
        assert spec.description, name
        if spec.type in ('float', 'int', 'float_array'):
            assert spec.range_text, name
    assert {n for n, s in PARAMETERS.items() if not s.read_only} == {
        'real_time_factor', 'lockstep_timeout'}


# ----------------------------------------------------- utm_auv_common.parameters
def test_param_checks():
    f = Param('gain', 1.0, 'a gain', 's', 0.0, 10.0)
    assert f.type == 'float' and check(f, 3) is None and check(f, 10.0) is None
    assert f.ros_name == 'gain_s'      # errors name what ROS shows: the unit at the end
    assert check(f, True) == 'parameter gain_s: must be a number, got True'
    assert check(f, math.inf) == 'parameter gain_s: must be finite, got inf'
    assert check(f, 11.0) == 'parameter gain_s = 11.0 s is out of range [0, 10] s'
    i = Param('count', 0, 'a count', minimum=0, maximum=5)
    assert i.type == 'int' and check(i, 2.0) == 'parameter count: must be an integer, got 2.0'
    s = Param('mode', 'a', 'a mode', choices=('a', 'b'))
    assert check(s, 'c') == "parameter mode: must be one of 'a', 'b', got 'c'"
    assert check(s, 'x' * 5000).startswith('parameter mode: must be at most 4096')
    b = Param('flag', False, 'a flag')
    assert check(b, 0) == 'parameter flag: must be true or false, got 0'
    arr = Param('offset', [0.0, 0.0], 'an offset', 'm', -1.0, 1.0, length=2)
    assert check(arr, [0.5, 2.0]) == 'parameter offset_m: element 1 = 2.0 m is out of range ' \
                                     '[-1, 1] m'
    with pytest.raises(ValueError, match='invalid default'):
        Param('bad', 20.0, 'out of its own range', minimum=0.0, maximum=10.0)
    with pytest.raises(TypeError, match='cannot infer'):
        Param('empty', [], 'no type')


def test_params_yaml_nests_dotted_names_and_flatten_undoes_it():
    import yaml
    specs = {p.name: p for p in (
        Param('a', 1.0, 'first', 's', 0.0, 2.0), Param('g.x', 0, 'nested'),
        Param('g.h.y', 'v', 'deeper'), Param('g.z', [1.0, 2.0], 'array'),
        Param('tiny', 1e-6, 'an exponent YAML 1.1 reads as a number'), Param('b', True, 'last'))}
    text = params_yaml('node', specs, 'header line')
    assert text.startswith('# header line\n/**/node:\n  ros__parameters:\n')
    assert '    a_s: 1.0' in text and '# first s [0, 2]' in text     # the unit in the key
    params = flatten(yaml.safe_load(text)['/**/node']['ros__parameters'])
    assert params == {'a_s': 1.0, 'g.x': 0, 'g.h.y': 'v', 'g.z': [1.0, 2.0], 'tiny': 1e-6,
                      'b': True}
    assert list(params) == [spec.ros_name for spec in specs.values()]


def test_named_state_indices_are_the_model_layout():
    x = MODEL.initial_state(u=1.0, depth=5.0, heading=0.3)
    assert (x[Z], x[PSI], x[DR], x[DS]) == (5.0, 0.3, 0.0, 0.0)


# ------------------------------------------------------- integrate_quiet (offline)
def _drive(rt, quiet: bool, end_ns: int, stop_commands_ns: int):
    """What a driver sees: each instant with anything in it (its samples, ground truth
    and the state), each step's events, the end state; commands set at each sensor
    instant until ``stop_commands_ns``. Step by step (integrate) or through the quiet
    steps (integrate_quiet); also the number of integrate calls."""
    log, calls = [], 0
    inst = rt.instant()
    while True:
        if inst.measured or inst.samples:
            log.append(('instant', inst.t_ns, repr(inst.samples), repr(inst.ground_truth),
                        tuple(rt.state)))
            t = inst.t_ns * 1e-9
            if inst.measured and inst.t_ns < stop_commands_ns:
                rt.set_command('rudder', 0.3 * math.sin(0.7 * t), stamp_ns=inst.t_ns)
                rt.set_command('stern_plane', 0.2 * math.cos(0.5 * t), stamp_ns=inst.t_ns)
                rt.set_command('propeller', 100.0 + 20.0 * math.sin(0.3 * t),
                               stamp_ns=inst.t_ns)
        if rt.time_ns >= end_ns:
            break
        events = rt.begin_step()
        if events:
            log.append(('events', rt.time_ns, repr(events)))
        inst = rt.integrate_quiet(end_ns) if quiet else rt.integrate()
        calls += 1
    log.append(('end', rt.time_ns, tuple(rt.state)))
    return log, calls


QUIET_CASES = {
    # name: (runtime keywords, end s, commands stop at s, quiet steps expected)
    'default sensor errors, slewing fins': (dict(environment=load_environment('')),
                                            3.05, 10.0, True),
    'latency between instants, mixed rates': (dict(
        environment={'sensor_errors': {'enabled': True, 'dvl': {
            'latency': {'enabled': True, 'delay': {'s': 0.03}}}}},
        rates={'dvl': 5.0, 'compass': 20.0, 'ground_truth': 1.0}), 3.0, 10.0, True),
    'command watchdog trips between instants': (dict(command_timeout=0.35),
                                                3.0, 1.0, True),
    'uniform current': (dict(environment={'ocean_current': {
        'enabled': True, 'speed': {'m_s': 0.4}, 'direction': {'deg': 30.0}}}), 2.0, 10.0, True),
    'Gauss-Markov current: step by step': (dict(environment={'ocean_current': {
        'enabled': True, 'speed': {'m_s': 0.4}, 'direction': {'deg': 30.0},
        'gauss_markov': {'enabled': True, 'speed': {'std': {'m_s': 0.1}, 'tau': {'s': 20}}}}}),
        2.0, 10.0, False),
    'a fault held: step by step': (dict(faults=[{
        'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1.0, 'duration_s': 0.5,
        'angle': {'deg': 5.0}}]), 2.0, 10.0, False),
}


@pytest.mark.parametrize('case', QUIET_CASES)
def test_integrate_quiet_gives_what_step_by_step_gives(case):
    kw, end_s, stop_s, skips = QUIET_CASES[case]
    end_ns, stop_ns = round(end_s * S), round(stop_s * S)
    a, steps = _drive(runtime(**kw), False, end_ns, stop_ns)
    b, calls = _drive(runtime(**kw), True, end_ns, stop_ns)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x == y
    assert steps == -(-end_ns // (10 * MS))
    if skips:      # integrate_quiet went through steps in one call
        assert calls < 0.6 * steps, (calls, steps)
    else:          # nothing is skipped where each step can differ
        assert calls == steps
    if case == 'command watchdog trips between instants':
        lost = [e for e in a if e[0] == 'events' and 'command_lost' in e[2]]
        assert [e[1] for e in lost] == [1_260 * MS]    # last command 0.9 s, age > 0.35 s
