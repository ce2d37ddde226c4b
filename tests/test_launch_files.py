"""The launch files of utm_auv_bringup name what exists. The PyPI wheels have no
`launch` / `launch_ros`, so the files are executed here against a small recording
stand-in of the few launch APIs they use (DeclareLaunchArgument, LaunchConfiguration,
OpaqueFunction, Node, FindPackageShare), with each argument's default or a given value;
then every node they start must be a console script of its package, every parameters
file must exist in that package's config folder (installed to share/<pkg>/config), and
every parameter they set must be one the node declares (in its parameters file, where
tests/test_config_files.py keeps every declaration)."""
import ast
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
LAUNCH = SRC / 'utm_auv_bringup' / 'launch'
SHARE = {'utm_auv_control': SRC / 'utm_auv_control' / 'utm_auv_control',
         'utm_auv_sim': SRC / 'utm_auv_sim' / 'utm_auv_sim'}
PARAMS_FILE = {('utm_auv_control', 'mission'): 'config/mission.yaml',
               ('utm_auv_control', 'speed_controller'): 'config/controllers.yaml',
               ('utm_auv_control', 'heading_controller'): 'config/controllers.yaml',
               ('utm_auv_control', 'depth_controller'): 'config/controllers.yaml',
               ('utm_auv_sim', 'plant'): 'config/plant.yaml'}


class _Context:
    def __init__(self, args):
        self.args = args


def _stand_in(started: list):
    """Modules `launch`, `launch.actions`, `launch.substitutions`, `launch_ros.actions`,
    `launch_ros.substitutions` that record what the file asks for."""
    class LaunchDescription(list):
        pass

    class DeclareLaunchArgument:
        def __init__(self, name, default_value='', description=''):
            self.name, self.default = name, default_value

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context.args[self.name]

    class OpaqueFunction:
        def __init__(self, function):
            self.function = function

    class Node:
        def __init__(self, **kwargs):
            started.append(kwargs)

    class FindPackageShare:
        def __init__(self, package):
            self.package = package

        def perform(self, context):
            return str(SHARE[self.package])

    mods = {}
    for name, attrs in (('launch', {'LaunchDescription': LaunchDescription}),
                        ('launch.actions', {'DeclareLaunchArgument': DeclareLaunchArgument,
                                            'OpaqueFunction': OpaqueFunction}),
                        ('launch.substitutions', {'LaunchConfiguration': LaunchConfiguration}),
                        ('launch_ros', {}), ('launch_ros.actions', {'Node': Node}),
                        ('launch_ros.substitutions', {'FindPackageShare': FindPackageShare})):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        mods[name] = m
    return mods


def launch(path: Path, **args) -> list:
    """The Node(...) keyword arguments a launch file gives with these arguments."""
    started = []
    saved = {k: sys.modules.get(k) for k in _stand_in([])}
    sys.modules.update(_stand_in(started))
    try:
        spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        desc = module.generate_launch_description()
        values = {a.name: a.default for a in desc if hasattr(a, 'default')}
        unknown = set(args) - set(values)
        assert not unknown, f'{path.name} has no arguments {unknown}'
        context = _Context({**values, **args})
        for action in desc:
            if hasattr(action, 'function'):
                action.function(context)
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v
    return started


def console_scripts(package: str) -> set:
    text = (SRC / package / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = " + package + r"\.\w+:main'", text))


def declared(package: str, executable: str) -> set:
    """Parameter names the node declares, from its parameters file (kept equal to the
    declarations by tests/test_config_files.py), plus use_sim_time (rclpy's)."""
    data = yaml.safe_load((SHARE[package] / PARAMS_FILE[(package, executable)]).read_text())
    for key, section in data.items():
        if key.split('/')[-1] == executable:
            return set(section['ros__parameters']) | {'use_sim_time'}
    raise AssertionError(f'{PARAMS_FILE[(package, executable)]} has no section for '
                         f'{executable}')


def check(nodes: list, expect: set):
    assert {n['executable'] for n in nodes} == expect
    for n in nodes:
        pkg, exe = n['package'], n['executable']
        assert exe in console_scripts(pkg), (pkg, exe)
        assert n['namespace'] == 'auv'
        names = declared(pkg, exe)
        for p in n['parameters']:
            if isinstance(p, str):
                assert Path(p).is_file(), p
                assert Path(p).relative_to(SHARE[pkg]).parts[0] == 'config', p
            else:
                assert set(p) <= names, (exe, set(p) - names)


GRAPH = {'plant', 'speed_controller', 'heading_controller', 'depth_controller', 'mission'}


@pytest.mark.parametrize('mode', ['lockstep', 'sim', 'realtime'])
def test_sim_graph_launch_starts_the_five_nodes_with_declared_parameters(mode):
    nodes = launch(LAUNCH / 'sim_graph.launch.py', time_mode=mode, mission_file='/m.yaml')
    check(nodes, GRAPH)
    by = {n['executable']: n for n in nodes}
    sim_time = mode != 'realtime'
    for name in GRAPH - {'plant'}:
        overrides = [p for p in by[name]['parameters'] if isinstance(p, dict)][0]
        assert overrides['use_sim_time'] is sim_time
        assert overrides['lockstep'] is (mode == 'lockstep')
    plant = [p for p in by['plant']['parameters'] if isinstance(p, dict)][0]
    assert plant['time_mode'] == mode and plant['faults_file'] == '/m.yaml'


def test_sim_graph_launch_refuses_an_unknown_time_mode():
    with pytest.raises(ValueError, match='time_mode'):
        launch(LAUNCH / 'sim_graph.launch.py', time_mode='fast')


def test_vehicle_graph_launch_has_no_simulator_and_trusts_the_drivers():
    nodes = launch(LAUNCH / 'vehicle_graph.launch.py', sensor_source='drivers')
    check(nodes, GRAPH - {'plant'})
    for n in nodes:
        overrides = [p for p in n['parameters'] if isinstance(p, dict)][0]
        assert overrides['use_sim_time'] is False
        assert 'sensors/*=drivers' in overrides['trusted_sources']
    # The launch files are installed with the package.
    assert "glob('launch/*.launch.py')" in (SRC / 'utm_auv_bringup' / 'setup.py').read_text()
    ast.parse((LAUNCH / 'vehicle_graph.launch.py').read_text())
