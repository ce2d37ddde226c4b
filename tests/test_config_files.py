"""The shipped YAML defaults agree with the defaults the nodes declare."""
import yaml

from ros_helpers import ROOT


def test_plant_yaml_matches_declared_defaults():
    from utm_auv_common.parameters import flatten
    from utm_auv_sim.plant_config import PARAMETERS, params_yaml
    text = (ROOT / 'ros2_ws/src/utm_auv_sim/utm_auv_sim/config/plant.yaml').read_text()
    params = flatten(yaml.safe_load(text)['/**/plant']['ros__parameters'])
    assert set(params) == set(PARAMETERS)
    for name, spec in PARAMETERS.items():
        assert params[name] == spec.default, name
    # Units, ranges and descriptions too: the file is the rendering of the declarations
    # (python3 -m utm_auv_sim.plant_config > .../config/plant.yaml).
    assert text == params_yaml()


def test_vehicle_yaml_has_every_coefficient_of_the_model():
    from utm_auv_sim import vehicle_model as vm
    doc = yaml.safe_load(vm.DEFAULT_VEHICLE_FILE.read_text())
    assert sorted(doc['hydrodynamics']) == sorted(vm._HYDRO_NAMES)
    assert len(vm._HYDRO_NAMES) == 93   # every derivative of the MSS file, Kprop/Nprop/Kdb2 included


def test_controller_yaml_matches_declared_defaults():
    from utm_auv_control import depth_controller, heading_controller, speed_controller
    from utm_auv_control.controller_node import COMMON_SPECS, NODE_PARAMETERS
    from utm_auv_control.depth_node import DEPTH_SPECS
    from utm_auv_control.heading_node import HEADING_SPECS
    from utm_auv_control.speed_node import SPEED_SPECS
    doc = yaml.safe_load((ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/config/'
                                 'controllers.yaml').read_text())
    for node, mod, extra in (('speed_controller', speed_controller, SPEED_SPECS),
                             ('heading_controller', heading_controller, HEADING_SPECS),
                             ('depth_controller', depth_controller, DEPTH_SPECS)):
        params = doc[f'/**/{node}']['ros__parameters']
        specs = {s.name: s for s in [*mod.PARAMETERS.values(), *COMMON_SPECS, *extra]}
        assert set(params) == set(specs) | set(NODE_PARAMETERS), node
        for name, spec in specs.items():
            assert params[name] == spec.default, (node, name)
        for name, spec in NODE_PARAMETERS.items():
            assert params[name] == spec.default, (node, name)
