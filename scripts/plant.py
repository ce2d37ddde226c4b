#!/usr/bin/env python3
"""Run the plant node (NPS AUV II simulator).

    python3 scripts/plant.py [--ros-args -p time_mode:=sim -p real_time_factor:=10 ...]

Topics go under the namespace /auv unless --ros-args sets __ns. The same node is
`ros2 run utm_auv_sim plant` in a sourced colcon workspace.
"""
import sys

import _auv_env

_auv_env.ensure()

from _node_args import with_default_namespace  # noqa: E402
from utm_auv_sim.plant_node import main  # noqa: E402

if __name__ == '__main__':
    sys.exit(main(with_default_namespace(sys.argv)))
