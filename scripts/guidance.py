#!/usr/bin/env python3
"""Run the guidance node (namespace /auv unless --ros-args sets __ns).

    python3 scripts/guidance.py --ros-args -p use_sim_time:=true -p mission_file:=survey.yaml

The same node is `ros2 run utm_auv_guidance guidance`.
"""
import sys

import _auv_env

_auv_env.ensure()

from _node_args import with_default_namespace  # noqa: E402
from utm_auv_guidance.guidance_node import main  # noqa: E402

if __name__ == '__main__':
    sys.exit(main(with_default_namespace(sys.argv)))
