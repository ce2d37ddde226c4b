"""Trim and linear models of the vehicle (utm_auv_design, scipy): the trim holds the
nonlinear model still, the Jacobians are the model's derivatives (central differences
agree with Richardson extrapolation and predict the model's change to second order),
and the decoupled subsystems have the structure the design study relies on."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from utm_auv_design.linear_model import SUBSYSTEMS, coupling, jacobians, subsystem
from utm_auv_design.trim import TrimError, trim
from utm_auv_sim.vehicle_model import (DR, DS, N, PSI, R, STATE_SIZE, THETA, Z, NpsAuv2Model,
                                       load_vehicle)

DEG = math.pi / 180


@pytest.fixture(scope='module')
def model():
    return NpsAuv2Model(load_vehicle())


@pytest.fixture(scope='module')
def buoyant():
    """0.5 % positively buoyant: the trim needs stern plane and pitch."""
    p = load_vehicle()
    return NpsAuv2Model(p.replace(B=p.W * 1.005))


def test_the_neutral_vehicle_trims_straight_at_the_straight_run_shaft_speed(model):
    t = trim(model, 1.5, 10.0)
    assert t.state[N] == pytest.approx(1.5 / 0.012, rel=1e-9)          # u = 0.012 n
    for name in ('delta_s', 'delta_r', 'theta', 'phi', 'w', 'v'):
        assert abs(t.unknowns[name]) < 1e-12, name
    assert max(abs(r) for r in t.residuals.values()) < 1e-12


def test_a_buoyant_vehicle_trims_nose_down_and_the_model_stays_there(buoyant):
    t = trim(buoyant, 1.5, 10.0)
    u = t.unknowns
    assert u['delta_s'] < -1.0 * DEG and u['theta'] < -0.5 * DEG      # holds itself down
    assert max(abs(r) for r in t.residuals.values()) < 1e-12
    # 100 s of the nonlinear model from the trim, at its command: it stays (depth and
    # pitch), at 100 Hz RK4.
    x = list(t.state)
    for _ in range(10_000):
        x = buoyant.rk4_step(x, t.command, 0.01)
    assert abs(x[Z] - 10.0) < 1e-6 and abs(x[THETA] - t.state[THETA]) < 1e-9


def test_trims_that_the_vehicle_cannot_fly_are_refused(model):
    with pytest.raises(ValueError, match='speed must be a finite number > 0'):
        trim(model, 0.0, 10.0)
    with pytest.raises(TrimError, match='beyond the propeller limit 157.1 rad/s'):
        trim(model, 2.5, 10.0)                       # 208 rad/s needed


@pytest.mark.parametrize('vehicle', ['model', 'buoyant'])
def test_the_jacobians_are_the_models_derivatives(vehicle, request):
    m = request.getfixturevalue(vehicle)
    t = trim(m, 1.5, 10.0)
    A, B = jacobians(m, t)
    # Richardson: halving every step changes the central differences little (O(h^2);
    # O(h) where the cross-flow drag has a kink, see DEFAULT_STEPS).
    from utm_auv_design.linear_model import DEFAULT_COMMAND_STEPS, DEFAULT_STEPS
    A2, B2 = jacobians(m, t, [h / 2 for h in DEFAULT_STEPS],
                       [h / 2 for h in DEFAULT_COMMAND_STEPS])
    scale = np.max(np.abs(A))
    assert np.max(np.abs(A - A2)) < 1e-6 * scale
    assert np.max(np.abs(B - B2)) < 1e-6 * np.max(np.abs(B))
    # The linear prediction of the model's change is exact to second order: ten times
    # smaller deviations, a hundred times smaller error (within 3x).
    rng = np.random.default_rng(7)
    d = rng.normal(size=STATE_SIZE) * np.array(DEFAULT_STEPS) * 100
    f0 = np.array(m.derivatives(list(t.state), list(t.command)))

    def error(k):
        x = list(np.array(t.state) + d * k)
        return np.linalg.norm(np.array(m.derivatives(x, list(t.command))) - f0 - A @ (d * k))
    e1, e01 = error(1.0), error(0.1)
    assert e1 > 0 and 100 / 3 < e1 / e01 < 100 * 3
    assert e1 < 1e-2 * np.linalg.norm(A @ d)


def test_the_subsystems_have_the_structure_of_the_design_study(model):
    t = trim(model, 1.5, 10.0)
    A, B = jacobians(model, t)
    steering, diving, speed = (subsystem(A, B, n) for n in ('steering', 'diving', 'speed'))
    assert steering.states == ('v', 'r', 'psi') and steering.input == 'delta_r'
    assert diving.states == ('w', 'q', 'theta', 'z') and diving.input == 'delta_s'
    # Heading and depth integrate (a pole at 0); the rest is stable.
    assert abs(steering.poles[-1]) < 1e-9 and np.all(steering.poles[:-1].real < -0.1)
    assert abs(diving.poles[-1]) < 1e-9 and np.all(diving.poles[:-1].real < -0.05)
    assert speed.poles[0].real == pytest.approx(-0.0276, abs=5e-4)
    # The stern plane's lift acts before its moment: a right-half-plane zero of z/delta_s.
    assert np.max(diving.zeros.real) == pytest.approx(2.43, abs=0.01)
    # A rudder to port (+) turns to port: the heading falls (the low-frequency gain).
    num, den = steering.transfer_function()
    assert num[-1] / den[-2] < 0
    # The transfer function is the state-space model (frequency response at 0.1 rad/s).
    w, h_tf = signal.freqresp((num, den), [0.1])
    _, h_ss = signal.freqresp(steering.state_space(), [0.1])
    assert h_tf[0] == pytest.approx(h_ss[0], rel=1e-9)


def test_the_linear_steering_model_flies_like_the_nonlinear_one(model):
    """A 1 deg rudder step for 20 s: the linear subsystem with its actuator against the
    full nonlinear model from the same trim."""
    t = trim(model, 1.5, 10.0)
    A, B = jacobians(model, t)
    steering = subsystem(A, B, 'steering', with_actuator=True)
    times = np.arange(0.0, 20.0 + 1e-9, 0.01)
    _, y, _ = signal.lsim(steering.state_space(), np.full_like(times, 1 * DEG), times)
    cmd = list(t.command)
    cmd[0] += 1 * DEG
    x, psi = list(t.state), [t.state[PSI]]
    for _ in times[1:]:
        x = model.rk4_step(x, cmd, 0.01)
        psi.append(x[PSI])
    psi = np.unwrap(np.array(psi)) - t.state[PSI]
    assert psi[-1] < -2 * DEG                                # it turned to port
    assert np.max(np.abs(y - psi)) < 0.02 * np.max(np.abs(psi))


def test_the_coupling_the_decoupling_neglects_is_measured(model):
    t = trim(model, 1.5, 10.0)
    A, _ = jacobians(model, t)
    c = coupling(A)
    assert set(c) == set(SUBSYSTEMS)
    for name in ('steering', 'diving'):
        assert 0.0 < c[name]['ratio'] < 0.5, c[name]         # weaker than its own input
    assert c['steering']['largest'][1] not in ('v', 'r', 'psi', 'delta_r')
    assert A[R, DR] < 0 and abs(A[R, DS]) < 1e-3 * abs(A[R, DR]) and A[Z, DR] == 0.0
    assert A[N, N] == pytest.approx(-1 / 0.1) and A[DS, DS] == pytest.approx(-1 / 0.1)


def test_design_loops_prints_the_readme_table_and_writes_the_models(tmp_path, capsys):
    import json

    import design_loops
    import readme_tables
    assert readme_tables.readme_block('linear-table') == readme_tables.linear_block(), (
        'README linear-table is stale: ./auv exec python scripts/readme_tables.py '
        '--only linear-table --write')
    assert design_loops.main(['--output', str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert '| steering | (v, r, psi), delta_r → psi |' in printed
    doc = json.loads((tmp_path / 'linear_models.json').read_text())
    assert doc['schema'] == 'utm_auv.linear_models' and len(doc['A']) == 17
    diving = doc['subsystems']['diving']
    A = np.array(diving['A'])
    poles = sorted(np.linalg.eigvals(A), key=lambda z: (z.real, z.imag))
    assert [complex(*p) for p in diving['poles']] == pytest.approx(poles)
    assert design_loops.main(['--speed', '3']) == 2
    assert 'beyond the propeller limit' in capsys.readouterr().err
