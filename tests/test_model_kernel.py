"""The compiled model kernel: its coefficient table matches vehicle_model's, and the
compiled code gives exactly the floats of its own source run by the interpreter."""
import ast
import inspect
import math
import types

import numpy as np
import pytest

from utm_auv_sim import model_kernel as mk
from utm_auv_sim import vehicle_model as vm


def test_the_coefficients_are_unpacked_in_term_names_order():
    """The one long statement of _rhs that names the coefficients: its names are
    TERM_NAMES in order and its indices 0, 1, ... (a swapped pair would fail here)."""
    tree = ast.parse(inspect.getsource(mk._rhs.py_func))
    assigns = [n for n in ast.walk(tree) if isinstance(n, ast.Assign)
               and isinstance(n.targets[0], ast.Tuple) and len(n.targets[0].elts) > 100]
    assert len(assigns) == 1
    names = [e.id for e in assigns[0].targets[0].elts]
    indices = [e.slice.value for e in assigns[0].value.elts]
    assert names == vm.TERM_NAMES
    assert indices == list(range(len(vm.TERM_NAMES))) == list(range(mk.TERM_COUNT))
    row = vm.kernel_parameters(vm.load_vehicle())
    coef = vm.dimensional_coefficients(vm.load_vehicle())
    assert [row[i] for i in range(mk.TERM_COUNT)] == [coef[n] for n in vm.TERM_NAMES]
    assert row[mk.K_N_FORE] == 5 and row[mk.K_CENTRE] == 1.0 and len(row) == mk.FORE + 5


def interpreted(name):
    """A kernel function run by the interpreter, calling the interpreted _rhs (and
    submerged_fraction) too: the same source without compilation."""
    glob = dict(vars(mk), _rhs=mk._rhs.py_func,
                submerged_fraction=mk.submerged_fraction.py_func)
    f = getattr(mk, name).py_func
    return types.FunctionType(f.__code__, glob, f.__name__, f.__defaults__)


@pytest.mark.parametrize('variant', [{}, {'mss_head_signs': True}, {'sea_surface': False},
                                     {'mss_head_signs': True, 'crossflow_heave_sign': 1.0}])
def test_compiled_kernel_equals_its_source_interpreted(variant):
    params = vm.load_vehicle(**variant)
    row = vm.kernel_parameters(params)
    rk4 = interpreted('_rk4')
    rng = np.random.default_rng(5)
    for _ in range(40):
        x = rng.normal(0.0, 0.3, 17)
        x[vm.U], x[vm.Z], x[vm.N] = rng.uniform(0.3, 2.0), rng.uniform(-0.4, 1.0), 120.0
        cmd = rng.normal(0.0, 0.3, 5)
        cur = (float(rng.uniform(0, 0.5)), float(rng.uniform(-3, 3)), 0.01)
        want = np.empty((2, 17))
        rk4(x, cmd, 0.01, *cur, row, np.empty((4, 17)), want[0])
        mk._rhs.py_func(x, x, 0.0, cmd, *cur, row, want[1], False)
        got_step = mk.rk4_step(tuple(x), tuple(cmd), 0.01, cur, row)
        got_rhs = mk.derivatives(tuple(x), tuple(cmd), cur, row)
        assert list(got_step) == want[0].tolist()
        assert list(got_rhs) == want[1].tolist()
    # The surface was crossed (z < hull radius) in these states: its branch compared too.
    assert mk.submerged_fraction(0.0, 0.265) == mk.submerged_fraction.py_func(0.0, 0.265) == 0.5


def test_scalar_entry_points_take_numbers_and_refuse_wrong_lengths():
    model = vm.NpsAuv2Model(vm.load_vehicle())
    x = model.initial_state(u=1, depth=10)                 # ints converted
    assert model.rk4_step(x, (0, 0, 0, 0, 100), 0.01) == model.rk4_step(
        [float(v) for v in x], (0.0, 0.0, 0.0, 0.0, 100.0), 0.01)
    with pytest.raises(TypeError):
        model.rk4_step(x[:16], (0.0,) * 5, 0.01)
    with pytest.raises(TypeError):
        model.derivatives(x, (0.0,) * 4)


def test_a_singular_state_gives_non_finite_values_not_an_exception():
    """IEEE division (error_model numpy): a surge speed of minus the propeller guard
    makes the advance ratio n / (u + guard) infinite; the plant refuses such a state
    (plant.Plant.step)."""
    params = vm.load_vehicle()
    model = vm.NpsAuv2Model(params)
    x = model.initial_state(u=-params.prop_guard, depth=10.0, rpm=1000.0)
    d = model.derivatives(x, (0.0,) * 5)
    assert not math.isfinite(d[vm.U])
    assert all(math.isfinite(v) for v in d[vm.X:])           # kinematics, actuators


def test_rate_limited_compiled_equals_its_source():
    rng = np.random.default_rng(3)
    for _ in range(200):
        args = (float(rng.normal(0, 0.4)), float(rng.normal(0, 0.4)),
                float(rng.uniform(0, 1.0)), float(rng.uniform(0.01, 0.5)))
        assert mk.rate_limited(*args) == mk.rate_limited.py_func(*args)
    assert mk.rate_limited(1, 0, 2, 0.1) == 0.2 and mk.rate_limited(-1.0, 0.1, 2.0, 0.1) == -0.1


def test_held_steps_in_one_call_are_the_plants_step_by_step_path():
    """Plant.step(k) without faults (one rk4_held call) against the same steps one by
    one through actuator_vector and rk4_step (the path with a fault held: one that
    starts long after), fins slewing at their rate limit, under a current."""
    from utm_auv_sim.faults import FaultInjector, parse_faults
    from utm_auv_sim.plant import InitialConditions, Plant
    params = vm.load_vehicle()
    model = vm.NpsAuv2Model(params)
    later = FaultInjector(parse_faults([{'kind': 'fin_stuck', 'fin': 'rudder', 'at_s': 1e3,
                                         'duration_s': 1.0}]),
                          fin_time_constant=params.actuator_time_constant)
    one, each = (Plant(model, InitialConditions(), 10_000_000),
                 Plant(model, InitialConditions(), 10_000_000, faults=later))
    for p in (one, each):
        for channel, value in (('rudder', 0.3), ('stern_plane', -0.25), ('bow_planes', 0.1),
                               ('propeller', 80.0)):
            p.set_command(channel, value)
        p.current = (0.3, 1.0, 0.0)
    one.step(60)
    for _ in range(60):
        each.step()
    assert one.step_index == each.step_index == 60
    assert one.state == each.state
    # The fins were slew-limited (40 deg/s: 0.7 rad/s through T) for the first steps.
    fresh = Plant(model, InitialConditions(), 10_000_000)
    fresh.set_command('rudder', 0.3)
    fresh.step(1)
    free = vm.NpsAuv2Model(vm.load_vehicle()).rk4_step(
        Plant(model, InitialConditions(), 10_000_000).state, (0.3, 0.0, 0.0, 0.0,
                                                              fresh.command['propeller']), 0.01)
    assert 0.0 < fresh.state[vm.DR] < 0.5 * free[vm.DR]
