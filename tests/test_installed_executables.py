"""The colcon-installed executables are what `ros2 run utm_auv_sim plant` and
`ros2 run utm_auv_control <node>` start: they run from the install space alone (no
source tree on PYTHONPATH), with the package's shared config."""
import os
import signal
import subprocess

import pytest

from process_group import ProcessGroup
from ros_helpers import ROOT, Probe, fresh_domain_id, ros_env

INSTALL = ROOT / 'ros2_ws' / 'install'


def install_env(domain):
    env = ros_env(domain)
    src = str(ROOT / 'ros2_ws' / 'src')
    env['PYTHONPATH'] = os.pathsep.join(p for p in env.get('PYTHONPATH', '').split(os.pathsep)
                                        if p and not p.startswith(src))
    env.pop('UTM_AUV_ENV', None)
    return env


def test_installed_plant_runs_with_its_shared_params_file(tmp_path):
    domain = fresh_domain_id()
    params = INSTALL / 'utm_auv_sim/share/utm_auv_sim/config/plant.yaml'
    assert params.exists()
    out = subprocess.run([str(INSTALL / 'utm_auv_sim/lib/utm_auv_sim/plant'), '--ros-args',
                          '--params-file', str(params), '-r', '__ns:=/auv',
                          '-p', 'time_mode:=sim', '-p', 'duration_s:=2.0'],
                         env=install_env(domain), capture_output=True, text=True, timeout=60,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert 'duration reached: 2 s simulated' in out.stderr + out.stdout


@pytest.mark.parametrize('node', ['speed_controller', 'heading_controller',
                                  'depth_controller', 'mission'])
def test_installed_control_nodes_start_and_stop_cleanly(node, tmp_path):
    domain = fresh_domain_id()
    group = ProcessGroup(tmp_path / 'logs', install_env(domain), stop_signal=signal.SIGKILL)
    group.spawn(node, [INSTALL / f'utm_auv_control/lib/utm_auv_control/{node}',
                       '--ros-args', '-r', '__ns:=/auv'], cwd=tmp_path)
    try:
        with Probe(domain) as probe:
            # Up = in the graph with its subscriptions made (its __init__ is done).
            assert probe.spin_for(30.0, until=lambda: (node, '/auv') in
                                  probe.node.get_node_names_and_namespaces() and
                                  probe.node.get_subscriber_names_and_types_by_node(
                                      node, '/auv'))
            probe.spin_for(0.5)
        assert group.interrupt(node, signal.SIGINT, timeout=15) == 0, group.log(node)
    finally:
        group.stop()
