"""Gains from the linear models (utm_auv_design/gain_design.py, gain_file.py,
scripts/design_loops.py): pole placement for the fixed structure of each of today's
laws puts the asked poles exactly, recovers today's gains from today's poles, refuses
a spec it cannot meet, and writes a parameters file the controller nodes take."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from utm_auv_design.gain_design import (DEFAULT_SPECS, LAWS, Spec, closed_loop, damping,
                                        place, predicted_step)
from utm_auv_design.gain_file import params_file
from utm_auv_design.linear_model import jacobians, subsystem
from utm_auv_design.trim import trim
from utm_auv_sim.vehicle_model import NpsAuv2Model, load_vehicle

TODAY = {'speed': {'kp': 500.0, 'ki': 20.0},
         'heading': {'kp': 1.5, 'ki': 0.02, 'kd': 10.0},
         'depth': {'kp': 0.09, 'ki': 0.002, 'k_theta': 2.0, 'k_q': 2.0}}
SUB = {'speed': 'speed', 'heading': 'steering', 'depth': 'diving'}


@pytest.fixture(scope='module')
def subs():
    m = NpsAuv2Model(load_vehicle())
    A, B = jacobians(m, trim(m, 1.5, 10.0))
    return {law: subsystem(A, B, SUB[law]) for law in LAWS}


def _spec_of(poles, count):
    """A Spec of ``count`` real conditions from poles (pairs first, then real ones)."""
    pairs = [damping(p) for p in poles if p.imag > 1e-12]
    real = sorted((p.real for p in poles if abs(p.imag) <= 1e-12), reverse=True)
    n = 2 * len(pairs)
    return Spec(pairs=tuple(pairs), real=tuple(real[:count - n]))


@pytest.mark.parametrize('law', LAWS)
def test_placing_todays_poles_gives_todays_gains(subs, law):
    today = closed_loop(subs[law], law, TODAY[law])
    assert today.stable
    count = len(TODAY[law])
    d = place(subs[law], law, _spec_of(today.poles, count))
    for k, v in TODAY[law].items():
        assert d.gains[k] == pytest.approx(v, rel=1e-8), k
    assert d.poles == pytest.approx(today.poles, rel=1e-8)


@pytest.mark.parametrize('law', LAWS)
def test_the_designed_gains_put_the_asked_poles_where_asked(subs, law):
    d = place(subs[law], law, DEFAULT_SPECS[law])
    assert d.stable and len(d.wanted) == len([p for p in DEFAULT_SPECS[law].poles()])
    closed = np.linalg.eigvals(d.A)
    for wanted in d.wanted:
        assert np.min(np.abs(closed - wanted)) < 1e-9 * max(1.0, abs(wanted))
        assert np.min(np.abs(closed - wanted.conjugate())) < 1e-9 * max(1.0, abs(wanted))
    assert all(v > 0 for v in d.gains.values())


@pytest.mark.parametrize('law, step', [('heading', math.radians(10)), ('depth', 2.0)])
def test_the_predicted_step_settles_on_the_setpoint(subs, law, step):
    t, y = predicted_step(place(subs[law], law, DEFAULT_SPECS[law]), step, 600.0)
    assert y[0] == 0.0 and abs(y[-1] - step) < 1e-3 * step     # the integrator's work


def test_a_spec_the_law_cannot_meet_is_refused(subs):
    with pytest.raises(ValueError, match='the depth spec leaves the closed loop unstable'):
        place(subs['depth'], 'depth', Spec(pairs=((0.15, 0.95), (0.5, 0.9))))
    with pytest.raises(ValueError, match='the heading law has 3 gains: its spec must set 3'):
        place(subs['heading'], 'heading', Spec(pairs=((0.2, 0.9),)))
    with pytest.raises(ValueError, match='damping ratio in'):
        Spec(pairs=((0.2, 1.5),)).poles()


def test_the_gains_file_is_a_parameters_file_in_range(subs):
    d = place(subs['heading'], 'heading', DEFAULT_SPECS['heading'])
    text = params_file({'heading': {k: d.gains[k] for k in ('kp', 'ki', 'kd')}}, 'a header')
    doc = yaml.safe_load(text)
    section = doc['/**/heading_controller']['ros__parameters']
    from utm_auv_control.heading_controller import PARAMETERS
    assert section == pytest.approx({PARAMETERS[k].ros_name: d.gains[k]
                                     for k in ('kp', 'ki', 'kd')})
    assert 'kd_rad_per_rad_s' in section                  # the ROS name, with its unit
    assert 'rad/(rad/s) [0, 1000]' in text and text.startswith('# a header')
    with pytest.raises(ValueError, match='heading_controller gain refused: parameter kd'):
        params_file({'heading': {'kd': 5000.0}})
    with pytest.raises(ValueError, match="has no parameter 'kq'"):
        params_file({'depth': {'kq': 1.0}})


def test_the_controller_node_takes_the_designed_gains_file(tmp_path, procs):
    """design_loops.py's designed_gains.yaml, given to a controller as --params-file:
    the node's parameters are the designed gains."""
    import design_loops
    from rcl_interfaces.srv import GetParameters
    from ros_helpers import Probe
    assert design_loops.main(['--output', str(tmp_path)]) == 0
    doc = yaml.safe_load((tmp_path / 'designed_gains.yaml').read_text())
    wanted = doc['/**/depth_controller']['ros__parameters']
    procs.start('depth', 'depth_controller.py', '--ros-args', '-r', '__ns:=/auv',
                '--params-file', str(tmp_path / 'designed_gains.yaml'))
    with Probe(procs.domain_id) as probe:
        client = probe.node.create_client(GetParameters, '/auv/depth_controller/get_parameters')
        assert client.wait_for_service(timeout_sec=60.0)
        future = client.call_async(GetParameters.Request(names=list(wanted)))
        assert probe.spin_for(30.0, until=future.done)
        got = {k: (list(v.double_array_value) if v.type == 8 else v.double_value)
               for k, v in zip(wanted, future.result().values)}
    for k, v in wanted.items():
        assert got[k] == pytest.approx(v, rel=1e-12), k
    assert wanted['k_theta_rad_per_rad'] != 2.0          # not today's default
    assert len(wanted['smc_surface']) == 3             # the sliding-mode surface too


def test_the_readme_gain_table_is_the_design():
    import readme_tables
    assert readme_tables.readme_block('gain-table') == readme_tables.gain_block(), (
        'README gain-table is stale: ./auv exec python scripts/readme_tables.py '
        '--only gain-table --write')


def test_the_readme_design_flight_table_is_the_flight():
    """Flies the paper mission with the designed gains (lockstep: deterministic)."""
    import readme_tables
    assert readme_tables.readme_block('design-flight-table') == \
        readme_tables.design_flight_block(), (
            'README design-flight-table is stale: ./auv exec python scripts/readme_tables.py '
            '--only design-flight-table --write')
