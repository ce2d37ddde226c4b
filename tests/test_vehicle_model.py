"""The sanity checks of the NPS AUV II port (reference notes, section 5), with numbers."""
import math

import numpy as np
import pytest

from utm_auv_sim import vehicle_model as vm

DEG = math.pi / 180.0
RPM = vm.RPM_TO_RAD_S


@pytest.fixture(scope='module')
def model():
    # The reference checks are those of the MSS model: no sea surface (they start at
    # depth 0 and would otherwise float half out of the water).
    return vm.NpsAuv2Model(vm.load_vehicle(sea_surface=False))


def simulate(model, x, cmd, t_end, h=0.05, record=None):
    steps = int(round(t_end / h))
    out = []
    for _ in range(steps):
        x = model.rk4_step(x, cmd, h)
        if record is not None:
            out.append(x)
    return (x, out) if record is not None else x


def test_mass_matrix_matches_derived_values(model):
    expected = np.array([
        [6023.300991, 0.0, 0.0, 0.0, 332.0489297, 0.0],
        [0.0, 9639.895514, 0.0, -380.5754, 0.0, -485.2646],
        [0.0, 0.0, 23755.29608, 0.0, 2749.832628, 0.0],
        [0.0, -380.5754, 0.0, 4181.251902, 13.58, 86.45056],
        [332.0489297, 0.0, 2749.832628, 13.58, 50022.28233, 13.58],
        [0.0, -485.2646, 0.0, 86.45056, 13.58, 20874.05647]])
    np.testing.assert_allclose(model.M, expected, rtol=1e-6, atol=1e-3)


def test_mass_matrix_inverse_matches_legacy_table():
    legacy = np.array([
        [1.662e-4, 1.846e-10, 1.303e-7, 3.726e-9, -1.132e-6, 7.320e-10],
        [1.846e-10, 1.052e-4, 3.843e-10, 9.638e-6, -3.340e-9, 2.368e-6],
        [1.303e-7, 3.843e-10, 4.315e-5, 7.757e-9, -2.357e-6, 1.524e-9],
        [3.726e-9, 9.638e-6, 7.757e-9, 2.431e-4, -6.742e-8, -7.740e-7],
        [-1.132e-6, -3.340e-9, -2.357e-6, -6.742e-8, 2.049e-5, -1.324e-8],
        [7.320e-10, 2.368e-6, 1.524e-9, -7.740e-7, -1.324e-8, 4.838e-5]])
    params = vm.load_vehicle(sea_surface=False).replace(rho=1000.0, mass=5454.54)
    inv = np.linalg.inv(vm.mass_matrix(params))
    rel = np.abs(inv - legacy) / np.abs(legacy)
    # Four printed significant digits: rounding alone allows 5e-4 relative.
    assert rel.max() < 6e-4, rel.max()


def test_straight_run_converges_to_steady_speed(model):
    x = model.initial_state(u=1.0, rpm=1500.0)
    cmd = (0.0, 0.0, 0.0, 0.0, 1500.0 * RPM)
    x100, hist = simulate(model, x, cmd, 100.0, record=True)
    # Closed form: u(t) = u_ss tanh(a u_ss t + atanh(u0/u_ss)), a = r2 Cd0 / M11.
    u_ss = 0.012 * 1500.0 * RPM
    assert u_ss == pytest.approx(1.88496, abs=1e-5)
    a = model.r2 * 0.00385 / model.M[0, 0]
    assert a == pytest.approx(0.0092018, rel=1e-4)
    u_tanh = u_ss * math.tanh(a * u_ss * 100.0 + math.atanh(1.0 / u_ss))
    assert x100[vm.U] == pytest.approx(1.84928, abs=2e-4)
    assert x100[vm.U] == pytest.approx(u_tanh, abs=2e-3)
    x300 = simulate(model, x100, cmd, 200.0)
    assert x300[vm.U] == pytest.approx(u_ss, abs=1e-4)
    # Level trim: only a ~1e-3 rad pitch transient from the M(1,5) coupling.
    max_theta = max(abs(s[vm.THETA]) for s in hist)
    assert 1e-4 < max_theta < 2e-3
    for i in (vm.PHI, vm.V, vm.P, vm.R, vm.PSI):
        # the products of inertia couple the small pitch transient into roll and yaw
        assert max(abs(s[i]) for s in hist) < 1e-5
    assert abs(x300[vm.THETA]) < 1e-4 and abs(x300[vm.W]) < 1e-4


def test_static_pitch_offset_gives_restoring_moment(model):
    for angle in (5 * DEG, -10 * DEG):
        x = model.initial_state(u=0.0, theta=angle)
        tau, _, _ = model.generalized_forces(x)
        assert tau[4] == pytest.approx(-3257.4 * math.sin(angle), rel=1e-4)
        x = model.initial_state(u=0.0, phi=angle)
        tau, _, _ = model.generalized_forces(x)
        assert tau[3] == pytest.approx(-3257.4 * math.sin(angle), rel=1e-4)


def steady_1500(model):
    u_ss = 0.012 * 1500.0 * RPM
    return model.initial_state(u=u_ss, rpm=1500.0)


def test_positive_rudder_turns_to_port(model):
    cmd = (10 * DEG, 0.0, 0.0, 0.0, 1500.0 * RPM)
    x = simulate(model, steady_1500(model), cmd, 120.0)
    assert x[vm.R] < 0 and x[vm.PSI] < 0
    assert x[vm.R] == pytest.approx(-0.05478, rel=0.02)
    assert x[vm.U] == pytest.approx(1.634, abs=0.02)


def test_positive_stern_plane_pitches_nose_down_and_dives(model):
    cmd = (0.0, 5 * DEG, 0.0, 0.0, 1500.0 * RPM)
    x10 = simulate(model, steady_1500(model), cmd, 10.0)
    assert x10[vm.THETA] == pytest.approx(-9.13 * DEG, abs=0.2 * DEG)
    x60 = simulate(model, x10, cmd, 50.0)
    assert x60[vm.Z] == pytest.approx(31.144, abs=0.5)


def test_mss_head_switch_reproduces_head_dive_response():
    head = vm.NpsAuv2Model(vm.load_vehicle(mss_head_signs=True, sea_surface=False))
    cmd = (0.0, 5 * DEG, 0.0, 0.0, 1500.0 * RPM)
    x10 = simulate(head, steady_1500(head), cmd, 10.0)
    assert x10[vm.THETA] == pytest.approx(-6.96 * DEG, abs=0.2 * DEG)
    x60 = simulate(head, x10, cmd, 50.0)
    assert x60[vm.Z] == pytest.approx(26.757, abs=0.5)


def test_rudder_mirror_symmetry(model):
    x0 = steady_1500(model)
    plus = simulate(model, x0, (10 * DEG, 0, 0, 0, 1500 * RPM), 60.0)
    minus = simulate(model, x0, (-10 * DEG, 0, 0, 0, 1500 * RPM), 60.0)
    # Odd states change sign, even ones keep it. The products of inertia (-13.58 kg m^2)
    # couple roll/yaw to pitch, so the mirror is exact only to ~1e-3 relative.
    for i in (vm.R, vm.V, vm.PHI, vm.PSI):
        assert minus[i] == pytest.approx(-plus[i], rel=2e-3)
    for i in (vm.THETA, vm.Z, vm.U):
        assert minus[i] == pytest.approx(plus[i], rel=2e-3)
    assert plus[vm.Z] > 0.5   # slow sinking in the turn keeps its sign


def test_actuator_lag_rk4_value(model):
    x = model.initial_state(u=1.0)
    cmd = (20 * DEG, 0.0, 0.0, 0.0, 0.0)
    x = simulate(model, x, cmd, 0.5, h=0.1)
    assert x[vm.DR] == pytest.approx(0.346477, abs=1e-6)


def test_actuator_states_saturate_at_limits(model):
    x = model.initial_state(u=1.5)
    x[vm.DR] = 30 * DEG          # beyond the limit: the model uses 20 deg
    tau_sat, _, _ = model.generalized_forces(x)
    x[vm.DR] = 20 * DEG
    tau_lim, _, _ = model.generalized_forces(x)
    assert tau_sat == tau_lim
    assert model.saturate_command((1.0, -1.0, 0.1, 0.0, 1e4)) == (
        20 * DEG, -20 * DEG, 0.1, 0.0, 1500 * RPM)


def demo_run(model, t_end=100.0, h=0.05):
    """MSS demoNPSAUV.slx wiring: ode4 h = 0.05, u0 = 1 m/s, z0 = 10 m, n0 = 1000 rpm,
    1200 rpm command, 10 deg heading step at t = 10 s through 1/(s+1),
    delta_r = -ssa(2 (psi_f - psi - 5 r))."""
    def ssa(a):
        return (a + math.pi) % (2 * math.pi) - math.pi

    def f(t, s):
        x, psi_f = s[:17], s[17]
        psi_cmd = 10 * DEG if t >= 10.0 else 0.0
        dr = -ssa(2.0 * (psi_f - x[vm.PSI] - 5.0 * x[vm.R]))
        cmd = (dr, 0.0, 0.0, 0.0, 1200.0 * RPM)
        return model.derivatives(x, cmd) + [psi_cmd - psi_f], dr

    s = model.initial_state(u=1.0, depth=10.0, rpm=1000.0) + [0.0]
    t = 0.0
    rec = {'U': [], 'z': [], 'r': [], 'dr': [], 'theta': [], 'phi': []}
    for _ in range(int(round(t_end / h))):
        k1, dr = f(t, s)
        k2, _ = f(t + h / 2, [a + h / 2 * b for a, b in zip(s, k1)])
        k3, _ = f(t + h / 2, [a + h / 2 * b for a, b in zip(s, k2)])
        k4, _ = f(t + h, [a + h * b for a, b in zip(s, k3)])
        rec['dr'].append(dr)
        s = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        t += h
        rec['U'].append(math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2))
        rec['z'].append(s[vm.Z])
        rec['r'].append(s[vm.R])
        rec['theta'].append(s[vm.THETA])
        rec['phi'].append(s[vm.PHI])
    return rec


def test_demo_reproduction_of_mss_scope_ranges():
    # The demo's scope data comes from MSS 58320ca: T_actuator = 1.0 s, +Cz, head signs.
    params = vm.load_vehicle(mss_head_signs=True, crossflow_heave_sign=1.0,
                             actuator_time_constant=1.0, sea_surface=False)
    rec = demo_run(vm.NpsAuv2Model(params))
    assert max(rec['U']) == pytest.approx(1.46901, rel=2e-4)
    assert max(rec['z']) == pytest.approx(10.097371, abs=3e-4)
    assert max(rec['r']) / DEG == pytest.approx(1.12194, rel=2e-3)
    assert min(rec['dr']) / DEG == pytest.approx(-12.639, rel=2e-3)
    assert min(rec['theta']) / DEG == pytest.approx(-0.093003, rel=5e-3)
    assert min(rec['phi']) / DEG == pytest.approx(-0.22014, rel=5e-3)


def test_vehicle_file_errors_name_the_problem(tmp_path):
    with pytest.raises(vm.VehicleFileError, match='cannot read'):
        vm.load_vehicle(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    text = vm.DEFAULT_VEHICLE_FILE.read_text().replace('Zds: -7.3e-2', 'Zds: fast')
    bad.write_text(text)
    with pytest.raises(vm.VehicleFileError, match=r'hydrodynamics\.Zds must be a number'):
        vm.load_vehicle(bad)
    bad.write_text(vm.DEFAULT_VEHICLE_FILE.read_text().replace('  Ndr: -1.3e-2\n', ''))
    with pytest.raises(vm.VehicleFileError, match=r'hydrodynamics\.Ndr is missing'):
        vm.load_vehicle(bad)
    bad.write_text('constants: [1, 2')
    with pytest.raises(vm.VehicleFileError, match='not valid YAML'):
        vm.load_vehicle(bad)


# ------------------------------------------------------------------ the sea surface
def test_submerged_fraction_of_the_hull_section():
    r = 0.265
    assert [float(vm.submerged_fraction(z, r)) for z in (-1.0, -r, 0.0, r, 3.0)] == \
        pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0], abs=1e-12)
    # Centre half a radius below the surface: the segment of angle 2 acos(-1/2) = 4 pi / 3.
    a = 4.0 * math.pi / 3.0
    assert float(vm.submerged_fraction(r / 2, r)) == pytest.approx((a - math.sin(a)) / (2 * math.pi))
    zs = np.linspace(-0.3, 0.3, 61)
    assert np.all(np.diff(vm.submerged_fraction(zs, r)) >= 0.0)     # deeper, more under


def test_a_buoyant_vehicle_floats_at_its_waterline_and_never_flies():
    """1 % reserve buoyancy, released at rest at 3 m: it rises and floats where the
    submerged part carries its weight, f(z) = W / B (z = 0.2477 m for R = 0.265 m);
    without the surface (MSS) it would rise on out of the water."""
    params = vm.load_vehicle()
    buoyant = params.replace(B=1.01 * params.W)
    z_float = 0.24771                                  # f(z) = 1 / 1.01 (bisection)
    assert float(vm.submerged_fraction(z_float, params.hull_radius)) == \
        pytest.approx(1 / 1.01, abs=1e-5)
    model = vm.NpsAuv2Model(buoyant)
    x, track = simulate(model, model.initial_state(depth=3.0), (0.0,) * 5, 300.0, record=[])
    depths = [s[vm.Z] for s in track]
    assert min(depths) > 0.0                           # never above the water
    assert x[vm.Z] == pytest.approx(z_float, abs=0.01) and abs(x[vm.W]) < 1e-3
    mss = vm.NpsAuv2Model(buoyant.replace(sea_surface=False))
    assert simulate(mss, mss.initial_state(depth=3.0), (0.0,) * 5, 300.0)[vm.Z] < -5.0


def test_a_neutral_vehicle_rests_with_its_top_at_the_surface():
    """The NPS AUV II (W = B): at rest with its top at the surface (z = R) nothing moves
    it; higher, part of its buoyancy is missing and it sinks (MSS: no force at all)."""
    on, off = vm.NpsAuv2Model(vm.load_vehicle()), vm.NpsAuv2Model(vm.load_vehicle(sea_surface=False))
    r = on.params.hull_radius
    assert on.derivatives(on.initial_state(depth=r), (0.0,) * 5)[vm.W] == 0.0
    x = on.initial_state(depth=0.0)                    # half out of the water
    assert on.derivatives(x, (0.0,) * 5)[vm.W] == pytest.approx(
        0.5 * on.params.B / on.M[2, 2], rel=0.05)      # half of B missing, over m + added mass
    assert off.derivatives(x, (0.0,) * 5)[vm.W] == 0.0


def test_the_surface_is_not_felt_below_one_radius():
    on, off = vm.NpsAuv2Model(vm.load_vehicle()), vm.NpsAuv2Model(vm.load_vehicle(sea_surface=False))
    x = on.initial_state(u=1.5, depth=0.3, rpm=1200.0)
    x[vm.THETA] = 0.1
    cmd = (0.05, -0.1, 0.0, 0.0, 120.0)
    assert on.derivatives(x, cmd) == off.derivatives(x, cmd)
    x[vm.Z] = 0.1
    assert on.derivatives(x, cmd)[vm.W] > off.derivatives(x, cmd)[vm.W]   # sinks


def test_reading_a_vehicle_file_does_not_load_the_compiled_kernel():
    """load_vehicle (a report's actuator limits, a campaign file's check) in a fresh
    interpreter leaves numba unimported; building the model loads the kernel."""
    import subprocess
    import sys
    from pathlib import Path
    scripts = Path(__file__).resolve().parents[1] / 'scripts'
    code = (f"import sys; sys.path.insert(0, {str(scripts)!r})\n"
            "import mission_report\n"
            "from utm_auv_sim import vehicle_model as vm\n"
            "limits = mission_report.actuator_limits()\n"
            "print(round(limits['rudder'][3], 6), 'numba' in sys.modules)\n"
            "vm.NpsAuv2Model(vm.load_vehicle())\n"
            "print('numba' in sys.modules)\n")
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ['20.0', 'False', 'True'], r.stdout
