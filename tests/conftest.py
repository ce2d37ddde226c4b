"""Shared test set-up: the source packages on sys.path, DDS isolation helpers."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for sub in ('ros2_ws/src/utm_auv_common', 'ros2_ws/src/utm_auv_sim', 'ros2_ws/src/utm_auv_control',
            'ros2_ws/src/utm_auv_bringup', 'ros2_ws/src/utm_auv_design',
            'ros2_ws/src/utm_auv_campaign', 'ros2_ws/src/utm_auv_guidance', 'scripts', 'tests'):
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


# The longest modules first, so that the two workers end at about the same time: xdist
# hands out whole modules in collection order (with --no-loadscope-reorder, which ./auv
# test passes; by default it reorders them by their number of tests, which put these
# few-test, long modules last and left one worker alone for the last third of the suite).
# By their time in a loaded suite of 2026-12-25 (pytest --durations); the paper flight's
# module before the one that waits for the same session flight.
LONGEST_FIRST = ('test_sliding_mode.py', 'test_process_death.py', 'test_guidance_graph.py',
                 'test_gain_design.py', 'test_mission_closed_loop.py',
                 'test_lockstep_determinism.py', 'test_guidance_square.py',
                 'test_benchmarks_run.py', 'test_campaign_dask.py', 'test_run_mission.py',
                 'test_operator_graph.py', 'test_recorder_safety.py',
                 'test_offline_matches_nodes.py', 'test_fault_reactions.py',
                 'test_sea_surface.py', 'test_recorder_core.py', 'test_depth_steps.py',
                 'test_hostile_input.py', 'test_mission.py')


def pytest_collection_modifyitems(config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)                  # stable: the order within a module is kept


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'serial: a free-running graph whose timing is what the test checks; '
        "./auv test runs these alone, after the others (which run on two workers)")


@pytest.fixture
def procs(tmp_path):
    """Processes of one test in their own DDS domain, all stopped when it ends."""
    from ros_helpers import ProcessGroup, fresh_domain_id
    group = ProcessGroup(fresh_domain_id(), tmp_path / 'logs')
    yield group
    group.stop()


@pytest.fixture(scope='session')
def paper_flight(tmp_path_factory):
    """The design study's mission flown once per test run by run_mission.py, as
    `./auv run` flies it (lockstep, default sensor errors, bag and figures):
    (output folder, what it printed). Exit code 0 asserted. With pytest-xdist the
    workers share it: the first one to ask flies it (the others wait on a file lock),
    so it is flown once, not once per worker."""
    import fcntl
    from ros_helpers import MissionRun, fresh_domain_id
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get('PYTEST_XDIST_WORKER') else base
    out, printed = shared / 'paper_flight', shared / 'paper_flight.stdout'
    with open(shared / 'paper_flight.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if printed.exists():
            return out, printed.read_text()
        proc = MissionRun(out, fresh_domain_id(), '--progress-every', '50')
        stdout = proc.finish(600)
        assert proc.returncode == 0, stdout
        printed.write_text(stdout)
        return out, stdout
