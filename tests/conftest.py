"""Shared test set-up: the source packages on sys.path, DDS isolation helpers."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for sub in ('ros2_ws/src/utm_auv_common', 'ros2_ws/src/utm_auv_sim', 'ros2_ws/src/utm_auv_control',
            'ros2_ws/src/utm_auv_bringup', 'scripts', 'tests'):
    path = str(ROOT / sub)
    if path not in sys.path:
        sys.path.insert(0, path)

# The project's Fast DDS profile (utm_auv_common.dds), as ./auv sets it, also when pytest
# runs without it.
from utm_auv_common.dds import apply_profile  # noqa: E402
apply_profile()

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


@pytest.fixture(scope='session')
def paper_flight(tmp_path_factory):
    """The design study's mission flown once per session by run_mission.py, as
    `./auv run` flies it (lockstep, default sensor errors, bag and figures):
    (output folder, what it printed). Exit code 0 asserted."""
    from ros_helpers import MissionRun, fresh_domain_id
    out = tmp_path_factory.mktemp('paper')
    proc = MissionRun(out, fresh_domain_id(), '--progress-every', '50')
    stdout = proc.finish(600)
    assert proc.returncode == 0, stdout
    return out, stdout
