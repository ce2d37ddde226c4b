"""The BatchModel against the scalar NpsAuv2Model, vehicle by vehicle: the same compiled
kernel (model_kernel), so the same floats, bit for bit."""
import math

import numpy as np
import pytest

from utm_auv_sim import vehicle_model as vm
from utm_auv_sim.batch import BatchModel

DEG = math.pi / 180.0
RPM = vm.RPM_TO_RAD_S
H = 0.01
STEPS = 1000


def scalar_trajectory(model, x0, cmd, steps=STEPS, h=H, current=(0.0, 0.0, 0.0)):
    x = list(map(float, x0))
    cmd = list(map(float, cmd))
    out = [x]
    for _ in range(steps):
        x = model.rk4_step(x, cmd, h, current)
        out.append(x)
    return np.array(out)


def assert_trajectories_match(batch_log, scalar_logs):
    """Exactly: each vehicle of the batch is the scalar model's trajectory."""
    for i, ref in enumerate(scalar_logs):
        np.testing.assert_array_equal(batch_log[:, i, :], ref, err_msg=f'vehicle {i}')


def states_and_commands(model, n, seed):
    rng = np.random.default_rng(seed)
    X = np.array([model.initial_state(u=rng.uniform(0.3, 2.0), depth=rng.uniform(5, 50),
                                      heading=rng.uniform(-3, 3), rpm=rng.uniform(0, 1500),
                                      theta=rng.uniform(-0.2, 0.2), phi=rng.uniform(-0.2, 0.2),
                                      v=rng.uniform(-0.2, 0.2), w=rng.uniform(-0.1, 0.1),
                                      r=rng.uniform(-0.05, 0.05))
                  for _ in range(n)])
    U = np.column_stack([rng.uniform(-25, 25, n) * DEG,        # beyond the 20 deg limit too
                         rng.uniform(-25, 25, n) * DEG,
                         rng.uniform(-10, 10, n) * DEG,
                         rng.uniform(-10, 10, n) * DEG,
                         rng.uniform(300, 1600, n) * RPM])
    X[0, vm.DR] = 30 * DEG                                     # saturated actuator state
    U[1] = (0.0, 0.0, 0.0, 0.0, 0.0)                           # propeller stopped
    return X, U


@pytest.fixture(scope='module')
def params():
    return vm.load_vehicle()


def test_batch_matches_scalar_per_vehicle(params):
    n = 6
    scalar = vm.NpsAuv2Model(params)
    X, U = states_and_commands(scalar, n, seed=1)
    current = (0.3, 0.7, 0.02)
    log = BatchModel(params).simulate(X, U, H, STEPS, current=current)
    assert log.states.shape == (STEPS + 1, n, vm.STATE_SIZE)
    refs = [scalar_trajectory(scalar, X[i], U[i], current=current) for i in range(n)]
    assert_trajectories_match(log.states, refs)
    np.testing.assert_array_equal(log.final, log.states[-1])


def test_batch_rk4_step_and_derivatives_match_scalar(params):
    scalar = vm.NpsAuv2Model(params)
    X, U = states_and_commands(scalar, 4, seed=2)
    batch = BatchModel(params)
    D = batch.derivatives(X, U)
    X1 = batch.rk4_step(X, U, 0.05)
    for i in range(4):
        assert D[i].tolist() == scalar.derivatives(X[i].tolist(), U[i].tolist())
        assert X1[i].tolist() == scalar.rk4_step(X[i].tolist(), U[i].tolist(), 0.05)


def test_per_vehicle_coefficient_override_matches_scalar(params):
    zw = params.hydro['Zw'] * np.array([0.6, 1.0, 1.4])
    mqdot = params.hydro['Mqdot'] * np.array([1.0, 1.3, 0.8])   # changes M per vehicle
    batch = BatchModel(params, overrides={'Zw': zw, 'Mqdot': mqdot})
    assert batch.M.shape == (3, 6, 6)
    x0 = vm.NpsAuv2Model(params).initial_state(u=1.5, depth=10.0, rpm=1200.0)
    cmd = (5 * DEG, 5 * DEG, 0.0, 0.0, 1200 * RPM)
    log = batch.simulate(np.tile(x0, (3, 1)), cmd, H, STEPS)
    refs = []
    for z, mq in zip(zw, mqdot):
        p_i = params.replace(hydro={**params.hydro, 'Zw': float(z), 'Mqdot': float(mq)})
        refs.append(scalar_trajectory(vm.NpsAuv2Model(p_i), x0, cmd))
    assert_trajectories_match(log.states, refs)
    # The coefficient matters: the three dives differ well beyond the tolerance.
    assert abs(log.final[0, vm.Z] - log.final[2, vm.Z]) > 1e-3


def test_parameter_list_and_variants_match_scalar():
    plist = [vm.load_vehicle(),
             vm.load_vehicle(mss_head_signs=True),
             vm.load_vehicle(mss_head_signs=True, crossflow_heave_sign=1.0),
             vm.load_vehicle(actuator_time_constant=0.3)]
    batch = BatchModel(plist)
    x0 = vm.NpsAuv2Model(plist[0]).initial_state(u=1.8, depth=10.0, rpm=1500.0)
    cmd = (3 * DEG, 5 * DEG, 2 * DEG, -1 * DEG, 1500 * RPM)
    log = batch.simulate(np.tile(x0, (4, 1)), cmd, H, STEPS, log_every=10)
    refs = [scalar_trajectory(vm.NpsAuv2Model(p), x0, cmd)[::10] for p in plist]
    assert_trajectories_match(log.states, refs)
    # One shared variant set works for any batch size.
    head = BatchModel(vm.load_vehicle(mss_head_signs=True))
    X1 = head.rk4_step(np.tile(x0, (2, 1)), cmd, H)
    ref = vm.NpsAuv2Model(plist[1]).rk4_step(list(x0), list(cmd), H)
    assert X1[1].tolist() == ref


def test_generic_vehicle_every_term_matches_scalar(params):
    """All coefficients non-zero and distinct, CG/CB off-axis, W != B, L differs per
    vehicle: each vehicle's own parameter row gives its scalar model's derivatives."""
    rng = np.random.default_rng(7)
    plist = []
    for i in range(3):
        hydro = {k: v * rng.uniform(0.5, 1.5) + rng.uniform(-0.01, 0.01)
                 for k, v in params.hydro.items()}
        plist.append(params.replace(
            hydro=hydro, L=params.L * (1.0 + 0.1 * i), B=params.W * rng.uniform(0.98, 1.02),
            r_g=tuple(rng.uniform(-0.1, 0.1, 3)), r_b=tuple(rng.uniform(-0.05, 0.05, 3)),
            Ixy=rng.uniform(-50, 50), Iyz=rng.uniform(-50, 50), Ixz=rng.uniform(-50, 50),
            mss_head_signs=bool(i % 2)))
    batch = BatchModel(plist)
    X, U = states_and_commands(vm.NpsAuv2Model(plist[0]), 3, seed=3)
    current = np.array([[0.3, 0.5, 0.01], [0.0, 0.0, 0.0], [0.5, -2.0, -0.02]])
    D = batch.derivatives(X, U, current)
    for i, p in enumerate(plist):
        ref = vm.NpsAuv2Model(p).derivatives(X[i].tolist(), U[i].tolist(), tuple(current[i]))
        assert D[i].tolist() == ref


def test_simulate_log_layout_and_command_forms(params):
    batch = BatchModel(params)
    scalar = vm.NpsAuv2Model(params)
    X, U = states_and_commands(scalar, 3, seed=4)
    log = batch.simulate(X, U, H, 25, log_every=10)
    assert log.states.shape == (3, 3, vm.STATE_SIZE)           # steps 0, 10, 20
    np.testing.assert_allclose(log.t, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(log.states[0], X)
    ref = batch.simulate(X, U, H, 25).states
    np.testing.assert_array_equal(log.states[1:], ref[[10, 20]])
    np.testing.assert_array_equal(log.final, ref[-1])
    # A schedule (steps, N, 5) and a function of (t, X) give the same run.
    schedule = np.broadcast_to(U, (25, 3, 5))
    np.testing.assert_array_equal(batch.simulate(X, schedule, H, 25).final, ref[-1])
    seen = []

    def command(t, states):
        seen.append(t)
        assert states.shape == (3, vm.STATE_SIZE)
        return U

    np.testing.assert_array_equal(batch.simulate(X, command, H, 25).final, ref[-1])
    np.testing.assert_allclose(seen, np.arange(25) * H)


def test_batch_size_and_shape_errors(params):
    batch = BatchModel(params, overrides={'Zw': [-0.3, -0.2]})
    x0 = vm.NpsAuv2Model(params).initial_state(u=1.0)
    with pytest.raises(ValueError, match='2 vehicles'):
        batch.rk4_step(np.tile(x0, (3, 1)), np.zeros(5), H)
    with pytest.raises(ValueError, match='command'):
        batch.rk4_step(np.tile(x0, (2, 1)), np.zeros(4), H)
    with pytest.raises(KeyError, match='Zq_typo'):
        BatchModel(params, overrides={'Zq_typo': [1.0]})


def test_derivatives_match_scalar_at_extreme_angles(params):
    """Headings at and beyond +-pi (unwrapped), pitch near +-80 deg and large roll."""
    scalar = vm.NpsAuv2Model(params)
    angles = [(0.0, 0.0, math.pi), (0.0, 0.0, -math.pi), (0.1, 1.4, 1.5 * math.pi),
              (-0.3, -1.4, 7.0), (math.pi - 1e-9, 0.2, -20.0), (1.0, -0.7, 2 * math.pi),
              (0.0, 1e-12, -1e-12), (2.5, 0.5, 100.0)]
    X = np.array([scalar.initial_state(u=1.5, depth=10.0, rpm=1200.0, phi=a, theta=b,
                                       heading=c, v=0.1, w=-0.05, q=0.02, r=-0.03)
                  for a, b, c in angles])
    U = np.tile([5 * DEG, -3 * DEG, 1 * DEG, 0.0, 1200 * RPM], (len(angles), 1))
    current = (0.3, 0.7, 0.02)
    D = BatchModel(params).derivatives(X, U, current)
    for i in range(len(angles)):
        assert D[i].tolist() == scalar.derivatives(X[i].tolist(), U[i].tolist(), current)


def test_the_sea_surface_in_the_batch_is_the_scalar_one():
    """Vehicles across the surface (half out, just under, deep), with and without the
    surface model in one batch: the same derivatives as the scalar model."""
    on, off = vm.load_vehicle(), vm.load_vehicle(sea_surface=False)
    plist = [on, off, on.replace(B=1.02 * on.W), on, on]
    depths = [0.0, 0.0, 0.1, -0.4, 3.0]
    X = np.array([vm.NpsAuv2Model(p).initial_state(u=1.2, depth=z, rpm=1000.0)
                  for p, z in zip(plist, depths)])
    X[:, vm.THETA], X[:, vm.PHI] = 0.2, -0.1
    U = np.tile([0.05, -0.1, 0.0, 0.0, 100.0], (len(plist), 1))
    D = BatchModel(plist).derivatives(X, U)
    for i, p in enumerate(plist):
        assert D[i].tolist() == vm.NpsAuv2Model(p).derivatives(X[i].tolist(), U[i].tolist())
    assert D[0, vm.W] > D[1, vm.W]                     # half out of the water: it sinks


def test_parallel_and_serial_batches_agree(params):
    """Above model_kernel.PARALLEL_MIN_STEPS vehicle-steps a call the vehicles run on
    numba's threads, below in one loop: the same numbers either way."""
    from utm_auv_sim import model_kernel
    scalar = vm.NpsAuv2Model(params)
    X, U = states_and_commands(scalar, 40, seed=6)
    batch = BatchModel(params)
    steps = model_kernel.PARALLEL_MIN_STEPS // 40 + 1          # parallel
    par = batch.simulate(X, U, H, steps, log_every=steps)
    ser = [batch.simulate(X[i:i + 1], U[i], H, steps, log_every=steps) for i in range(3)]
    for i in range(3):                                         # serial, one vehicle each
        np.testing.assert_array_equal(par.final[i], ser[i].final[0])
