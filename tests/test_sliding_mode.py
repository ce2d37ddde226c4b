"""The sliding-mode law (utm_auv_control/sliding_mode.py) and its design
(utm_auv_design/sliding_mode_design.py): on the linear model the surface is reached at
the switching rate and held within the boundary layer; the controllers' defaults are
the design; the law flies the design study's manoeuvres within their specifications,
offline, and the node graph flies them as the offline graph does."""
from __future__ import annotations

import math

import numpy as np
import pytest

from utm_auv_control.depth_controller import DepthController
from utm_auv_control.heading_controller import HeadingController
from utm_auv_control.sliding_mode import sliding_mode
from utm_auv_design.linear_model import jacobians, subsystem
from utm_auv_design.sliding_mode_design import DEFAULT_SPECS, SlidingSpec, design
from utm_auv_design.trim import trim
from utm_auv_sim.vehicle_model import NpsAuv2Model, load_vehicle

DEG = math.pi / 180


@pytest.fixture(scope='module')
def designs():
    m = NpsAuv2Model(load_vehicle())
    A, B = jacobians(m, trim(m, 1.5, 10.0))
    return {'heading': design(subsystem(A, B, 'steering'), 'heading', DEFAULT_SPECS['heading']),
            'depth': design(subsystem(A, B, 'diving'), 'depth', DEFAULT_SPECS['depth'])}


def test_the_law_is_equivalent_control_plus_a_saturated_switching_term():
    u, sigma = sliding_mode((0.1, -0.2), (2.0, 0.5), (3.0, 1.0), 0.2, 0.5)
    assert sigma == pytest.approx(0.1)                       # 0.3 - 0.2
    assert u == pytest.approx(-(0.2 - 0.1) - 0.2 * 0.1 / 0.5)
    u, sigma = sliding_mode((1.0, 0.0), (0.0, 0.0), (3.0, 1.0), 0.2, 0.5)
    assert (u, sigma) == (pytest.approx(-0.2), 3.0)           # outside the layer: -eta
    with pytest.raises(ValueError, match='boundary layer must be > 0'):
        sliding_mode((0.0,), (0.0,), (1.0,), 0.2, 0.0)


@pytest.mark.parametrize('law', ['heading', 'depth'])
def test_the_design_puts_a_pole_at_zero_and_the_sliding_poles(designs, law):
    d = designs[law]
    wanted = sorted((0.0, *DEFAULT_SPECS[law].poles))
    assert sorted(d.closed_loop_poles.real) == pytest.approx(wanted, abs=1e-9)
    assert float(np.dot(d.s, d.b)) == pytest.approx(1.0, rel=1e-12)
    # s . (A - b k) = 0: sigma_dot = k . x + u whatever the state.
    assert np.max(np.abs(np.array(d.s) @ (d.A - np.outer(d.b, d.k)))) < 1e-9


@pytest.mark.parametrize('law, x0', [('heading', (0.0, 10 * DEG)), ('depth', (0.0, 0.0, 2.0))])
def test_on_the_linear_model_the_surface_is_reached_and_held(designs, law, x0):
    """x_dot = A x + b u with the law, from a setpoint step (the deviation x0): sigma
    falls at the switching rate eta until the boundary layer, then stays in it, and the
    deviation decays (the sliding dynamics)."""
    d = designs[law]
    A, b = d.A, d.b
    x, dt = np.array(x0, dtype=float), 0.001
    sigmas = []
    for _ in range(int(120 / dt)):
        u, sigma = sliding_mode(tuple(x), d.k, d.s, d.eta, d.phi)
        sigmas.append(sigma)
        x = x + dt * (A @ x + b * u)           # Euler at 1 ms
    sigmas = np.abs(np.array(sigmas))
    s0 = sigmas[0]
    assert s0 > d.phi                           # the step starts outside the layer
    reached = int(np.argmax(sigmas <= d.phi))
    assert reached * dt == pytest.approx((s0 - d.phi) / d.eta, rel=0.02)   # |sigma|' = -eta
    assert np.all(sigmas[reached:] <= d.phi * (1 + 1e-9))                 # held
    assert abs(x[-1]) < 0.01 * abs(x0[-1])      # the output's deviation decayed


def test_the_controllers_defaults_are_the_design(designs):
    for cls, law in ((HeadingController, 'heading'), (DepthController, 'depth')):
        p, d = cls.PARAMETERS, designs[law]
        assert p['law'].default == 'pid' and p['law'].choices == ('pid', 'sliding_mode')
        assert p['smc_k'].default == pytest.approx(list(d.k), abs=1e-12)
        assert p['smc_surface'].default == pytest.approx(list(d.s), rel=1e-12)
        assert p['smc_boundary_layer'].default == pytest.approx(d.phi, rel=1e-12)
        assert p['smc_switching_gain'].default == d.eta
        assert cls.ABORT_GAINS['law'] == 'pid'


def test_the_heading_controller_flies_the_law_with_its_sign_conventions():
    c = HeadingController(law='sliding_mode', heading_filter_time=0.0, rate_filter_time=0.0,
                          output_deadband=0.0)
    out = c.update(0.0, 10 * DEG, 0.0, 0.0)           # 10 deg to starboard to go
    # A turn to starboard is a negative rudder; sigma = s_psi * (psi - psi_d).
    s = HeadingController.PARAMETERS['smc_surface'].default
    assert out.sliding_surface == pytest.approx(s[1] * -10 * DEG)
    assert out.output < 0 and out.integral == 0.0
    big = c.update(0.1, 90 * DEG, 0.0, 0.0)           # clipped to smc_max_error (20 deg)
    assert big.sliding_surface == pytest.approx(s[1] * -20 * DEG)
    # Outside the layer, at rest (r = 0, k_psi = 0): the switching term alone, -eta.
    assert big.output == pytest.approx(-0.2)
    assert math.isnan(HeadingController().update(0.0, 10 * DEG, 0.0, 0.0).sliding_surface)


def test_the_depth_law_asks_for_no_more_pitch_than_max_pitch():
    c = DepthController(law='sliding_mode', depth_filter_time=0.0, pitch_filter_time=0.0,
                        rate_filter_time=0.0, output_deadband=0.0)
    out = c.update(0.0, 30.0, 10.0, 0.0, 0.0)          # 20 m to dive
    assert out.inner_setpoint == pytest.approx(-15 * DEG)   # nose down at max_pitch
    assert out.output > 0                               # stern plane + dives
    near = c.update(0.1, 10.5, 10.0, 0.0, 0.0)
    s = DepthController.PARAMETERS['smc_surface'].default
    assert near.inner_setpoint == pytest.approx(-s[2] * -0.5 / s[1])


def test_a_design_that_cannot_be_made_is_refused(designs):
    m = NpsAuv2Model(load_vehicle())
    A, B = jacobians(m, trim(m, 1.5, 10.0))
    with pytest.raises(ValueError, match='needs 2 distinct sliding poles < 0'):
        design(subsystem(A, B, 'diving'), 'depth', SlidingSpec((-0.3,), 0.2, 0.5))
    with pytest.raises(ValueError, match='no sliding-mode law'):
        design(subsystem(A, B, 'speed'), 'speed', SlidingSpec((), 0.2, 0.5))


def _metrics(trace, signal, t0, t1, initial, setpoint, scale, band):
    from utm_auv_control.step_metrics import step_metrics
    t = trace.t
    sel = (t >= t0) & (t < t1)
    return step_metrics(t[sel], signal[sel] * scale, initial=initial * scale,
                        setpoint=setpoint * scale, t_step=t0, t_end=t1, absolute_band=band)


def test_offline_the_sliding_mode_loops_meet_the_paper_specifications():
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import load_mission
    from ros_helpers import ROOT
    mission = load_mission(ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions/'
                                  'paper.yaml')
    tr = OfflineGraph(mission, controller_params={'heading': {'law': 'sliding_mode'},
                                                  'depth': {'law': 'sliding_mode'}}).run()
    h = _metrics(tr, tr.heading, 50.0, 150.0, 0.0, 10 * DEG, 1 / DEG, 0.5)
    assert h.overshoot_percent < 15.0 and h.settling_time_absolute < 60.0
    assert abs(h.steady_state_error) < 0.5
    d = _metrics(tr, tr.depth, 150.0, 350.0, 10.0, 30.0, 1.0, 0.25)
    assert d.overshoot < 1.0 and d.settling_time_absolute < 150.0
    assert np.all(np.abs(tr.depth[tr.t >= 300.0] - 30.0) < 0.25)
    assert not [e for e in tr.events if e[1] == 'supervisor']


STEPS = """\
name: smc_steps
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 20}}
  - {name: steps, speed: hold, heading: {deg: 10}, depth: {m: 15}, end: {duration_s: 60}}
"""


def test_the_node_graph_flies_the_sliding_mode_laws_as_the_offline_graph_does(tmp_path):
    """run_mission.py --controller-arg heading:law:=sliding_mode --controller-arg
    depth:law:=sliding_mode (lockstep, default sensor errors) on a 10 deg heading step and
    a 5 m depth step: the true heading and depth are the offline graph's with the same
    laws (whose paper specifications the offline test above holds) to rounding (measured
    1e-13 deg and 2e-15 m; the PID flight of the same mission is 1.5 deg and 0.39 m
    away), and the controllers' states carry a finite sigma at every 0.1 s sample."""
    import mission_report
    from ros_helpers import MissionRun, fresh_domain_id
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import parse_mission_text
    mission = tmp_path / 'steps.yaml'
    mission.write_text(STEPS)
    run = MissionRun(tmp_path / 'run', fresh_domain_id(), '--mission', str(mission),
                     '--no-figures', '--controller-arg', 'heading:law:=sliding_mode',
                     '--controller-arg', 'depth:law:=sliding_mode')
    out = run.finish(300)
    assert run.returncode == 0, out[-3000:]
    data = mission_report.read_bag(tmp_path / 'run' / 'bag')
    smc = {'heading': {'law': 'sliding_mode'}, 'depth': {'law': 'sliding_mode'}}
    offline = {law: OfflineGraph(parse_mission_text(STEPS), controller_params=params).run(80.0)
               for law, params in (('sliding_mode', smc), ('pid', None))}
    for loop, scale, tolerance in (('heading', 1 / DEG, 1e-6), ('depth', 1.0, 1e-6)):
        flown = data[f'true_{loop}']
        assert len(flown.t) >= 800 and flown.t[-1] >= 79.9, (loop, len(flown.t))
        ref = {law: np.interp(flown.t, tr.t, getattr(tr, loop)) for law, tr in offline.items()}
        y = np.unwrap(flown.y) if loop == 'heading' else flown.y
        gap = np.max(np.abs(y - ref['sliding_mode'])) * scale
        other = np.max(np.abs(ref['pid'] - ref['sliding_mode'])) * scale
        print(f'{loop}: node graph - offline {gap:.3g}, pid - sliding mode {other:.3g}')
        assert gap < tolerance and other > 0.1, (loop, gap, other)
        sigma = data[f'{loop}_surface']
        assert np.all(np.isfinite(sigma.y)) and len(sigma.y) >= 790, (loop, len(sigma.y))


def test_the_perturbed_vehicles_scale_only_added_mass_and_damping(tmp_path):
    import compare_laws
    import yaml as _yaml
    path = compare_laws.perturbed_vehicle(1.3, 0.7, tmp_path / 'v.yaml')
    base = _yaml.safe_load(compare_laws.DEFAULT_VEHICLE_FILE.read_text())['hydrodynamics']
    new = _yaml.safe_load(path.read_text())['hydrodynamics']
    assert new['Zwdot'] == pytest.approx(base['Zwdot'] * 1.3)     # added mass
    assert new['Mqdot'] == pytest.approx(base['Mqdot'] * 1.3)
    assert new['Nr'] == pytest.approx(base['Nr'] * 0.7)           # damping
    assert new['Zw'] == pytest.approx(base['Zw'] * 0.7)
    for control in ('Ydr', 'Zds', 'Mds', 'Ndr', 'Xqds', 'Xdsds', 'Mdb2', 'Xwdsn'):
        assert new[control] == base[control], control
    v = load_vehicle(path)                                         # a valid vehicle file
    assert v.hydro['Nr'] == pytest.approx(load_vehicle().hydro['Nr'] * 0.7)


def test_the_readme_law_table_is_what_compare_laws_prints():
    """20 offline flights (about 2 minutes)."""
    import readme_tables
    assert readme_tables.readme_block('law-table') == readme_tables.law_block(), (
        'README law-table is stale: ./auv exec python scripts/readme_tables.py --only '
        'law-table --write')


def test_compare_laws_draws_every_flight(tmp_path):
    import compare_laws
    from utm_auv_bringup.offline_graph import Trace
    t = np.arange(0.0, 20.0, 0.1)
    traces = {(m, law, v): Trace(t=t, heading=0.01 * t * (1 + i), depth=10 + 0.1 * t,
                                 commands=np.zeros((len(t), 3)) + 0.01 * i)
              for m in ('paper', 'hard') for law in compare_laws.LAWS
              for i, v in enumerate(compare_laws.VARIANTS)}
    paths = compare_laws.figures(traces, tmp_path)
    assert [p.name for p in paths] == ['laws_paper.png', 'laws_hard.png']
    assert all(p.stat().st_size > 20_000 for p in paths)
