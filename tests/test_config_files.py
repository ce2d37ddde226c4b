"""The shipped YAML defaults agree with the defaults the nodes declare."""
import yaml

from ros_helpers import ROOT


def test_plant_yaml_matches_declared_defaults():
    from utm_auv_common.parameters import flatten
    from utm_auv_sim.plant_config import PARAMETERS, params_yaml
    text = (ROOT / 'ros2_ws/src/utm_auv_sim/utm_auv_sim/config/plant.yaml').read_text()
    params = flatten(yaml.safe_load(text)['/**/plant']['ros__parameters'])
    assert set(params) == {spec.ros_name for spec in PARAMETERS.values()}
    for spec in PARAMETERS.values():
        assert params[spec.ros_name] == spec.default, spec.ros_name
    # Units, ranges and descriptions too: the file is the rendering of the declarations
    # (python3 scripts/param_files.py).
    assert text == params_yaml()


def test_vehicle_yaml_has_every_coefficient_of_the_model():
    from utm_auv_sim import vehicle_model as vm
    doc = yaml.safe_load(vm.DEFAULT_VEHICLE_FILE.read_text())
    assert sorted(doc['hydrodynamics']) == sorted(vm._HYDRO_NAMES)
    assert len(vm._HYDRO_NAMES) == 93   # every derivative of the MSS file, Kprop/Nprop/Kdb2 included


def test_controller_yaml_matches_declared_defaults():
    """controllers.yaml: every parameter each controller node declares, under its ROS name
    (the unit at the end), with its default; and exactly what scripts/param_files.py
    writes from the declarations."""
    from utm_auv_common.parameters import flatten
    import param_files
    path = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/config/controllers.yaml'
    doc = yaml.safe_load(path.read_text())
    for node, specs in param_files.controller_specs().items():
        params = flatten(doc[f'/**/{node}']['ros__parameters'])
        assert set(params) == {spec.ros_name for spec in specs.values()}, node
        for spec in specs.values():
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            assert params[spec.ros_name] == default, (node, spec.ros_name)
    assert {'kp_rad_s_per_m_s', 'kp_rad_per_rad', 'kp_rad_per_m', 'input_timeout_s',
            'safe_output_rad', 'max_rudder_rad'} <= set().union(*(
                flatten(doc[f'/**/{node}']['ros__parameters']) for node in
                param_files.controller_specs()))
    assert path.read_text() == param_files.files()[path]


def test_every_shipped_parameters_file_is_what_param_files_writes():
    import param_files
    stale = [str(p) for p, text in param_files.files().items() if p.read_text() != text]
    assert not stale, f'out of date (run python3 scripts/param_files.py): {stale}'
