"""Where a campaign's runs fly: serially in this process, or on Dask (dask.distributed):
a ``LocalCluster`` of one single-threaded worker process per core (default), or the
cluster of an existing scheduler (``scheduler='tcp://HOST:PORT'``). Each run is one task,
``campaign_run.fly(campaign, index)``, deterministic in the index alone, so the rows
are the same wherever they fly.

A worker lost mid-campaign costs only the runs it held: the scheduler hands them to
another worker (its own recovery), and a run whose task still ends in an error (e.g.
``KilledWorker`` after repeated losses) is submitted again, up to ``retries`` times.
Rows are written as they arrive (results.Output: part files), each index once;
the runs already in the output are skipped (resume). Plain Python, no rclpy.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

from utm_auv_campaign.campaign_file import Campaign
from utm_auv_campaign.campaign_run import fly
from utm_auv_campaign.results import Output

FLUSH_ROWS = 64           # a part file at least every this many rows ...
FLUSH_S = 5.0             # ... or this many seconds


@dataclass
class Report:
    flown: int = 0            # runs flown by this call
    skipped: int = 0          # already in the output (resume)
    resubmitted: int = 0      # tasks submitted again after an error
    workers: int = 1
    wall_s: float = 0.0


class _Writer:
    def __init__(self, output: Output, on_row):
        self.output, self.on_row = output, on_row
        self.rows, self.seen, self.last = [], set(), time.monotonic()

    def add(self, row: dict) -> bool:
        if row['index'] in self.seen:          # a run that finished twice: kept once
            return False
        self.seen.add(row['index'])
        self.rows.append(row)
        if len(self.rows) >= FLUSH_ROWS or time.monotonic() - self.last >= FLUSH_S:
            self.flush()
        if self.on_row is not None:
            self.on_row(row)
        return True

    def flush(self):
        self.output.write(self.rows)
        self.rows, self.last = [], time.monotonic()


def _progress(total: int, initial: int, show: bool):
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, unit='run', disable=not show, file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1)


def run_campaign(campaign: Campaign, output: Output, *, mode: str = 'local',
                 scheduler: str | None = None, workers: int | None = None,
                 indices=None, retries: int = 3, progress: bool = False,
                 on_row=None) -> Report:
    """Fly the runs of ``campaign`` not yet in ``output`` (``indices``: only these;
    default every run). ``mode``: 'serial' (this process), 'local' (a LocalCluster of
    ``workers`` processes, default one per core) or 'scheduler' (``scheduler``
    address). ``on_row(row)`` is called in this process for each new row."""
    t0 = time.monotonic()
    wanted = range(campaign.runs) if indices is None else indices
    done = output.done()
    pending = [i for i in wanted if i not in done]
    report = Report(skipped=len(wanted) - len(pending) if indices is None else
                    sum(1 for i in wanted if i in done))
    writer = _Writer(output, on_row)
    bar = _progress(len(pending) + report.skipped, report.skipped, progress)
    try:
        if mode == 'serial':
            for i in pending:
                writer.add(fly(campaign, i))
                bar.update()
            report.flown = len(pending)
        else:
            report.workers, report.resubmitted, report.flown = _dask(
                campaign, pending, writer, bar, mode, scheduler, workers, retries)
    finally:
        writer.flush()
        bar.close()
    report.wall_s = time.monotonic() - t0
    return report


def local_cluster(workers: int | None = None):
    """A LocalCluster of ``workers`` single-threaded worker processes (default one per
    core) on the loopback interface, without the dashboard."""
    from distributed import LocalCluster
    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host='127.0.0.1', dashboard_address=None,
                        silence_logs=40)


def _dask(campaign, pending, writer, bar, mode, scheduler, workers, retries):
    from distributed import Client, as_completed
    cluster = None
    if mode == 'scheduler':
        if not scheduler:
            raise ValueError("mode 'scheduler' needs a scheduler address (tcp://HOST:PORT)")
        client = Client(scheduler, timeout=30)
    elif mode == 'local':
        cluster = local_cluster(workers)
        client = Client(cluster)
    else:
        raise ValueError(f"unknown mode {mode!r} (serial, local or scheduler)")
    try:
        n_workers = len(client.scheduler_info().get('workers', {}))
        tag = f'{campaign.name}-{campaign.fingerprint[:12]}'
        tries = dict.fromkeys(pending, 0)

        def submit(i):
            return client.submit(fly, campaign, i, key=f'{tag}-run-{i}-{tries[i]}', pure=False)

        futures = as_completed([submit(i) for i in pending])
        resubmitted = flown = 0
        for future in futures:
            i = int(future.key.rsplit('-', 2)[1])
            if future.status == 'finished':
                if writer.add(future.result()):
                    flown += 1
                    bar.update()
            elif tries[i] < retries:
                tries[i] += 1
                resubmitted += 1
                futures.add(submit(i))
            else:
                raise RuntimeError(f'run {i} failed {tries[i] + 1} times: '
                                   f'{future.exception()!r}')
            future.release()
        return n_workers, resubmitted, flown
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
