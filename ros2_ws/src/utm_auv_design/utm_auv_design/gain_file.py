"""Designed gains as a ROS 2 parameters file the controller nodes take
(``--ros-args --params-file FILE``; ``run_mission.py --controller-params FILE``): one
section per controller node, each gain with the unit, range and description of its
declaration (the controllers' PARAMETERS), so the file reads like
``config/controllers.yaml``. A gain outside its declared range is refused here, naming
it, rather than by the node at start.
"""
from __future__ import annotations

from utm_auv_common.parameters import check
from utm_auv_control.depth_controller import PARAMETERS as DEPTH
from utm_auv_control.heading_controller import PARAMETERS as HEADING
from utm_auv_control.speed_controller import PARAMETERS as SPEED

NODES = {'speed': ('speed_controller', SPEED), 'heading': ('heading_controller', HEADING),
         'depth': ('depth_controller', DEPTH)}


def params_file(gains: dict, header: str = '') -> str:
    """``gains``: law ('speed', 'heading', 'depth') -> {parameter: value}; the YAML."""
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    for law, values in gains.items():
        node, specs = NODES[law]
        lines += [f'/**/{node}:', '  ros__parameters:']
        for name, value in values.items():
            spec = specs.get(name)
            if spec is None:
                raise ValueError(f'{node} has no parameter {name!r}')
            reason = check(spec, value)
            if reason:
                raise ValueError(f'designed {node} gain refused: {reason}')
            if isinstance(value, bool):
                text = 'true' if value else 'false'
            elif isinstance(value, (list, tuple)):
                text = '[' + ', '.join(repr(float(v)) for v in value) + ']'
            else:
                text = repr(float(value))
            comment = ' '.join(x for x in (spec.description, spec.unit, spec.range_text) if x)
            entry = f'    {name}: {text}'
            lines.append(f'{entry.ljust(45)} # {comment}')     # a space before the '#'
    return '\n'.join(lines) + '\n'
