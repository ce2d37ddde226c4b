"""The middleware settings every process of the project uses: the Fast DDS profile
``fastdds_profile.xml`` beside this file (reliable repairs within about 0.1 s instead of
Fast DDS's 3 s heartbeat; see the comment in the file).

:func:`apply_profile` sets FASTRTPS_DEFAULT_PROFILES_FILE and FASTDDS_DEFAULT_PROFILES_FILE
(Fast DDS 2.x reads the first, 3.x the second) in an environment, unless one of them is
already set (a site profile wins). It must run before ``rclpy.init`` in the process, or
on the environment given to a child process. utm_auv_common.node_runtime calls it for
every node, so it holds also under ``ros2 run`` and ``ros2 launch``.
"""
from __future__ import annotations

import os
from pathlib import Path

PROFILE = Path(__file__).resolve().with_name('fastdds_profile.xml')
VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def apply_profile(env=None):
    """Point Fast DDS at the project's profile in ``env`` (default: this process's
    environment) unless a profile is set there already; returns ``env``."""
    env = os.environ if env is None else env
    if not any(env.get(v) for v in VARIABLES):
        for v in VARIABLES:
            env[v] = str(PROFILE)
    return env
