#!/usr/bin/env python3
"""The shipped ROS 2 parameters files, written from the nodes' declarations (each
parameter declared once, utm_auv_common.parameters.Param): every key is the parameter's
ROS name, which ends with its unit (``command_timeout_s``, ``kp_rad_per_m``), each value
the declared default with its description, unit and range in a comment.

    python3 scripts/param_files.py            # write the four files
    python3 scripts/param_files.py --check    # exit 1 naming a file that is out of date

  utm_auv_sim/config/plant.yaml            the plant
  utm_auv_control/config/controllers.yaml  the speed, heading and depth controllers
  utm_auv_control/config/mission.yaml      the mission node
  utm_auv_guidance/config/guidance.yaml    the guidance node

tests/test_config_files.py fails when a file differs from what this writes.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _auv_env

_auv_env.ensure()

ROOT = Path(__file__).resolve().parents[1]
CONTROL_CONFIG = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/config'
GUIDANCE_CONFIG = ROOT / 'ros2_ws/src/utm_auv_guidance/utm_auv_guidance/config'

CONTROLLERS_HEADER = """\
Default parameters of the three controller nodes, written by scripts/param_files.py from
their declarations (each loop's controller PARAMETERS, loop_runtime's COMMON_SPECS and the
loop's own, controller_node.NODE_PARAMETERS); tests/test_config_files.py keeps them in
step. Each key ends with its unit; each comment: description, unit, range (enforced at
start and on every set).
  ros2 run utm_auv_control heading_controller --ros-args --params-file <this file>
  python3 scripts/heading_controller.py --ros-args --params-file <this file>
  ros2 param set /auv/heading_controller kp_rad_per_rad 1.2        (takes effect at once)"""

MISSION_HEADER = """\
Default parameters of the mission node, written by scripts/param_files.py from its
declarations (mission_node.PARAMETERS: its own and mission_runtime.PARAMETERS, the
envelope's from supervisor.Envelope); tests/test_config_files.py keeps them in step. Each
key ends with its unit; each comment: description, unit, range. Those not read-only may
change while the mission flies (checked on set), all others are read at start.
  python3 scripts/mission.py --ros-args --params-file <this file>
  ros2 param set /auv/mission abort_pitch_rad 0.2"""

GUIDANCE_HEADER = """\
Default parameters of the guidance node, written by scripts/param_files.py from its
declarations (guidance_node.PARAMETERS: its own and guidance_runtime.PARAMETERS);
tests/test_config_files.py keeps them in step. Each key ends with its unit; each comment:
description, unit, range. All are read at start.
  python3 scripts/guidance.py --ros-args --params-file <this file> -p mission_file:=survey.yaml"""


def controller_specs() -> dict:
    """Node name -> the specs the node declares, in its order."""
    from utm_auv_control.controller_node import NODE_PARAMETERS
    from utm_auv_control.loop_runtime import DepthLoop, HeadingLoop, SpeedLoop
    return {f'{loop.name}_controller': {**loop.parameter_specs(), **NODE_PARAMETERS}
            for loop in (SpeedLoop, HeadingLoop, DepthLoop)}


def files() -> dict[Path, str]:
    """Path -> the text it should have."""
    from utm_auv_common.parameters import params_yaml
    from utm_auv_control.mission_node import PARAMETERS as MISSION
    from utm_auv_guidance.guidance_node import PARAMETERS as GUIDANCE
    from utm_auv_sim import plant_config
    sections = [params_yaml(node, specs, CONTROLLERS_HEADER if i == 0 else '')
                for i, (node, specs) in enumerate(controller_specs().items())]
    return {
        plant_config.CONFIG_DIR / 'plant.yaml': plant_config.params_yaml(),
        CONTROL_CONFIG / 'controllers.yaml': '\n'.join(sections),
        CONTROL_CONFIG / 'mission.yaml': params_yaml('mission', MISSION, MISSION_HEADER),
        GUIDANCE_CONFIG / 'guidance.yaml': params_yaml('guidance', GUIDANCE, GUIDANCE_HEADER),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--check', action='store_true',
                    help='write nothing; exit 1 if a file differs from its declarations')
    args = ap.parse_args(argv)
    stale = []
    for path, text in files().items():
        if path.exists() and path.read_text() == text:
            continue
        if args.check:
            stale.append(path)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f'wrote {path.relative_to(ROOT)}')
    for path in stale:
        print(f'{path.relative_to(ROOT)}: out of date; run python3 scripts/param_files.py',
              file=sys.stderr)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
