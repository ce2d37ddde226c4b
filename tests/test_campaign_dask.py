"""Campaigns on Dask (utm_auv_campaign/engine.py): the 8-run campaign of campaign_cases
gives rows identical to the serial ones on a 2-worker LocalCluster and on a scheduler
and two workers started as separate processes (`dask scheduler`, `dask worker`, loopback
only); a worker killed mid-campaign loses and duplicates no run. Each test starts its
own cluster (some seconds on a loaded machine)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from campaign_cases import serial_rows, small_campaign
from utm_auv_campaign.campaign_run import same_rows
from utm_auv_campaign.engine import run_campaign
from utm_auv_campaign.results import Output, none_to_nan

DASK = str(Path(sys.executable).with_name('dask'))


def stored(out: Output) -> list:
    out.finish()
    return [none_to_nan(r) for r in out.table().to_pylist()]


def assert_identical_to_serial(rows):
    assert [r['index'] for r in rows] == list(range(8))
    diff = [r['index'] for r, s in zip(rows, serial_rows()) if not same_rows(r, s)]
    assert not diff, f'runs {diff} differ from the serial ones'


def _wait(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


@pytest.fixture
def dask_processes(tmp_path):
    """A `dask scheduler` on 127.0.0.1 and a `dask worker` with two single-threaded
    worker processes, each its own OS process; their address. Stopped at the end."""
    from distributed import Client
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    file = tmp_path / 'scheduler.json'
    logs = [open(tmp_path / name, 'w') for name in ('scheduler.log', 'worker.log')]
    procs = [subprocess.Popen([DASK, 'scheduler', '--host', '127.0.0.1', '--port', '0',
                               '--no-dashboard', '--scheduler-file', str(file)],
                              env=env, stdout=logs[0], stderr=subprocess.STDOUT,
                              start_new_session=True)]
    try:
        _wait(file.exists, 60, 'the scheduler file')
        procs.append(subprocess.Popen(
            [DASK, 'worker', '--scheduler-file', str(file), '--nworkers', '2', '--nthreads',
             '1', '--host', '127.0.0.1', '--no-dashboard'], env=env, stdout=logs[1],
            stderr=subprocess.STDOUT, start_new_session=True))
        with Client(scheduler_file=str(file), timeout=30) as client:
            client.wait_for_workers(2, timeout=90)
            address = client.scheduler.address
        yield address
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        for f in logs:
            f.close()


def test_scheduler_and_worker_processes_give_the_serial_rows(tmp_path, dask_processes):
    assert dask_processes.startswith('tcp://127.0.0.1:')
    c = small_campaign()
    out = Output(tmp_path / 'out', c)
    report = run_campaign(c, out, mode='scheduler', scheduler=dask_processes)
    assert report.workers == 2 and report.flown == 8
    assert_identical_to_serial(stored(out))


def _worker_processes() -> list:
    """The LocalCluster's worker processes: children of this process spawned by
    multiprocessing (the nannies restart a killed one)."""
    out = []
    for p in psutil.Process().children(recursive=True):
        try:
            if 'spawn_main' in ' '.join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


# ~15-25 s on a loaded machine: the cluster's start (two spawned worker processes
# importing the simulator) and the restart of the killed one dominate.
def test_local_cluster_with_a_worker_killed_gives_the_serial_rows_once_each(tmp_path):
    """The default engine (a LocalCluster of 2 worker processes); one of them killed
    (SIGKILL) as the first row arrives, with the run it held: every run is there once,
    each row identical to the serial one."""
    c = small_campaign()
    out = Output(tmp_path, c)
    killed, after = [], []

    def on_row(row):
        if not killed:
            workers = _worker_processes()
            assert len(workers) == 2, workers
            victim = workers[0]
            victim.send_signal(signal.SIGKILL)       # lost with whatever run it held
            victim.wait(timeout=30)
            killed.append((victim.pid, row['index']))
        else:
            after.append(row['index'])

    report = run_campaign(c, out, mode='local', workers=2, on_row=on_row)
    assert killed and len(after) == 7, (killed, after)
    assert report.flown == 8 and report.workers == 2
    assert_identical_to_serial(stored(out))
