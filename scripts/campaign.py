#!/usr/bin/env python3
"""Monte Carlo campaigns: many missions in the offline graph under drawn uncertainty.

    python3 scripts/campaign.py CAMPAIGN.yaml --out DIR              # LocalCluster, 1 worker/core
    python3 scripts/campaign.py CAMPAIGN.yaml --out DIR --workers 2
    python3 scripts/campaign.py CAMPAIGN.yaml --out DIR --serial     # in this process
    python3 scripts/campaign.py CAMPAIGN.yaml --out DIR --scheduler tcp://HOST:PORT
    python3 scripts/campaign.py CAMPAIGN.yaml --replay INDEX [--out DIR]
    python3 scripts/campaign.py CAMPAIGN.yaml --check               # validate only

The campaign file format is in utm_auv_campaign/campaign_file.py. Each run flies in the
offline graph (the nodes' runtimes) with its own draws and sensor seed, both derived from
the campaign seed and the run index, so a run gives the same row serially, on a local
cluster or on a remote one. Rows go to DIR/parts/ as they finish; a campaign started
again on the same DIR flies only the runs that are not there yet (resume). At the end:
DIR/runs.parquet (one row per run), DIR/summary.md (p5 / p50 / p95 of every metric,
the failure rate, also printed; the same numbers in DIR/summary.json) and DIR/envelope.png (every run's heading, depth and
speed with percentile bands over the nominal run). A progress bar (tqdm) shows the rate
and the time left on stderr.

--replay INDEX flies that one run again alone and prints its metrics; with --out DIR
holding the campaign's rows it compares them with the stored row and exits 1 unless
every value is identical.

Exit codes: 0 done; 1 a replay that differs; 2 a bad campaign file or arguments (refused
before anything flies).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from datetime import datetime, timezone
from pathlib import Path

import _auv_env

_auv_env.ensure()

from utm_auv_campaign.campaign_file import CampaignError, load_campaign  # noqa: E402
from utm_auv_campaign.campaign_run import RESPONSES, fly, same_rows  # noqa: E402


def _show(v) -> str:
    if isinstance(v, float):
        return 'nan' if math.isnan(v) else f'{v:.6g}'
    return str(v)


def replay(campaign, index: int, out: Path | None) -> int:
    from utm_auv_campaign.results import none_to_nan, read_runs
    if not 0 <= index < campaign.runs:
        print(f'error: --replay {index}: the campaign has runs 0 ... {campaign.runs - 1}',
              file=sys.stderr)
        return 2
    row = fly(campaign, index)
    for k, v in row.items():
        if k not in RESPONSES:
            print(f'{k:48s} {_show(v)}')
    if out is None:
        return 0
    stored = [r for r in map(none_to_nan, read_runs(out)) if r['index'] == index]
    if not stored:
        print(f'run {index} is not in {out}/runs.parquet: nothing to compare')
        return 0
    if same_rows(row, stored[0]):
        print(f'replay of run {index}: identical to the stored row in {out}')
        return 0
    diff = [k for k in row if k != 'wall_s' and not same_rows({k: row[k]}, {k: stored[0][k]})]
    print(f'replay of run {index} DIFFERS from the stored row in: {", ".join(diff)}')
    return 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('campaign', type=Path, help='campaign YAML')
    ap.add_argument('--out', type=Path, help='output folder (default output/campaign-<name>)')
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--serial', action='store_true', help='fly the runs in this process')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='send the runs to an existing Dask scheduler')
    ap.add_argument('--workers', type=int, help='LocalCluster worker processes (default: '
                                                'one per core)')
    ap.add_argument('--runs', type=int, help='fly only the first N runs of the campaign')
    ap.add_argument('--replay', type=int, metavar='INDEX', help='fly run INDEX alone again')
    ap.add_argument('--check', action='store_true', help='only validate the campaign file')
    ap.add_argument('--no-figure', action='store_true', help='no envelope figure')
    ap.add_argument('--no-progress', action='store_true', help='no progress bar')
    args = ap.parse_args(argv)
    try:
        campaign = load_campaign(args.campaign)
    except CampaignError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print('error: --workers must be >= 1', file=sys.stderr)
        return 2
    if args.check:
        print(f'{args.campaign}: campaign {campaign.name!r}, {campaign.runs} runs, '
              f'{len(campaign.distributions)} drawn fields: OK')
        return 0
    if args.replay is not None:
        return replay(campaign, args.replay, args.out)

    from utm_auv_campaign.engine import run_campaign
    from utm_auv_campaign.envelope import envelope_figure
    from utm_auv_campaign.results import Output, OutputError
    from utm_auv_campaign.summary import markdown, summary
    out = args.out or Path('output') / f'campaign-{campaign.name}'
    try:
        output = Output(out, campaign)
    except OutputError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    mode = 'serial' if args.serial else 'scheduler' if args.scheduler else 'local'
    indices = None if args.runs is None else range(min(args.runs, campaign.runs))
    report = run_campaign(campaign, output, mode=mode, scheduler=args.scheduler,
                          workers=args.workers, indices=indices,
                          progress=not args.no_progress)
    output.finish()
    rows = output.table().to_pylist()
    print(f'{report.flown} runs flown, {report.skipped} already in {out} (resumed), '
          f'{report.resubmitted} resubmitted, on {report.workers} worker(s) in '
          f'{report.wall_s:.1f} s'
          + (f' ({60.0 * report.flown / report.wall_s:.0f} runs/min)' if report.flown else ''))
    s = summary(rows)
    text = markdown(s, campaign.name)
    (out / 'summary.md').write_text(text)
    (out / 'summary.json').write_text(json.dumps(
        {'campaign': campaign.name, 'fingerprint': campaign.fingerprint,
         'measured_utc': datetime.now(timezone.utc).isoformat(timespec='seconds'),
         'workers': report.workers, **s}, indent=2) + '\n')
    print(text, end='')
    if not args.no_figure:
        path = envelope_figure(rows, fly(campaign, None), out / 'envelope.png',
                               f'{campaign.name}: {len(rows)} runs')
        print(f'figure: {path}')
    print(f'rows: {out / "runs.parquet"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
