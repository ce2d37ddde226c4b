"""Designed gains as a ROS 2 parameters file the controller nodes take
(``--ros-args --params-file FILE``; ``run_mission.py --controller-params FILE``): one
section per controller node, each gain with the unit, range and description of its
declaration (the controllers' PARAMETERS), so the file reads like
``config/controllers.yaml``. A gain outside its declared range is refused here, naming
it, rather than by the node at start.
"""
from __future__ import annotations

from dataclasses import replace

from utm_auv_common.parameters import check, params_yaml
from utm_auv_control.depth_controller import PARAMETERS as DEPTH
from utm_auv_control.heading_controller import PARAMETERS as HEADING
from utm_auv_control.speed_controller import PARAMETERS as SPEED

NODES = {'speed': ('speed_controller', SPEED), 'heading': ('heading_controller', HEADING),
         'depth': ('depth_controller', DEPTH)}


def params_file(gains: dict, header: str = '') -> str:
    """``gains``: law ('speed', 'heading', 'depth') -> {parameter: value}; the YAML
    (``utm_auv_common.parameters.params_yaml`` of each node's specs with the designed
    values as their defaults)."""
    sections = []
    for law, values in gains.items():
        node, specs = NODES[law]
        designed = {}
        for name, value in values.items():
            spec = specs.get(name)
            if spec is None:
                raise ValueError(f'{node} has no parameter {name!r}')
            reason = check(spec, value)
            if reason:
                raise ValueError(f'designed {node} gain refused: {reason}')
            designed[name] = replace(spec, default=value)
        sections.append(params_yaml(node, designed, header if not sections else ''))
    return ''.join(sections)
