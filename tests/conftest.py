"""Shared test set-up: the source packages on sys.path, DDS isolation helpers."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for sub in ('ros2_ws/src/utm_auv_common', 'ros2_ws/src/utm_auv_sim', 'ros2_ws/src/utm_auv_control', 'scripts', 'tests'):
    path = str(ROOT / sub)
    if path not in sys.path:
        sys.path.insert(0, path)

# Every test process talks DDS only on this machine.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


import pytest  # noqa: E402


@pytest.fixture
def procs(tmp_path):
    """Processes of one test in their own DDS domain, all stopped when it ends."""
    from ros_helpers import ProcessGroup, fresh_domain_id
    group = ProcessGroup(fresh_domain_id(), tmp_path / 'logs')
    yield group
    group.stop()
