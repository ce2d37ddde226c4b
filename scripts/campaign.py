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


# --replay --nodes: how close the node graph's metrics must come to the offline run's
# (lockstep: the same runtimes, but the plant's, the loops' and the mission's messages
# cross processes, so an instant's order can differ within one 0.1 s sample).
NODE_TOLERANCE = {'overshoot_pct': 1.0, 'settling_s': 1.0, 'steady_state_error': 0.05}
NODE_TOLERANCE_NOTE = ('overshoot within 1 percentage point, settling within 1 s, '
                       'steady-state error within 0.05 (deg, m, m/s)')


def node_files(campaign, index: int, folder: Path) -> list:
    """Write run ``index``'s vehicle, environment and mission files into ``folder`` and
    return the run_mission.py arguments that fly it as node processes."""
    import yaml
    from utm_auv_campaign.campaign_run import inputs
    from utm_auv_control.loop_runtime import LOOPS
    from utm_auv_sim.plant_config import PARAMETERS as PLANT_PARAMETERS
    from utm_auv_sim.vehicle_model import DEFAULT_VEHICLE_FILE, load_vehicle
    run = inputs(campaign, index)
    folder.mkdir(parents=True, exist_ok=True)
    doc = yaml.safe_load(DEFAULT_VEHICLE_FILE.read_text())
    doc['hydrodynamics'] = dict(run.vehicle.hydro)
    doc['constants'].update(W_N=run.vehicle.W, B_N=run.vehicle.B, mass_kg=run.vehicle.mass)
    doc['name'] = f'{doc["name"]}_{campaign.name}_run{index}'
    vehicle = folder / 'vehicle.yaml'
    vehicle.write_text(yaml.safe_dump(doc, sort_keys=False))
    if load_vehicle(vehicle).replace(name=run.vehicle.name) != run.vehicle:
        raise RuntimeError(f'{vehicle} does not read back as the run\'s vehicle')
    environment = folder / 'environment.yaml'
    environment.write_text(yaml.safe_dump(run.environment, sort_keys=False))
    raw = campaign.document['mission']
    mission = folder / 'mission.yaml'
    if isinstance(raw, dict):
        mission.write_text(yaml.safe_dump(raw, sort_keys=False))
    else:
        mission = Path(campaign.mission.source)
    plant = {'vehicle_file': vehicle, 'environment_file': environment, 'seed': run.seed,
             'initial_speed': run.initial.speed, 'initial_depth': run.initial.depth,
             'initial_heading': run.initial.heading}
    if campaign.duration is not None:
        plant['duration'] = campaign.duration
    args = ['--mission', str(mission), '--no-figures']
    # The nodes take the ROS names (the unit at the end); run.controller_params has the
    # core names the runtimes take.
    for name, value in plant.items():
        args += ['--plant-arg', f'{PLANT_PARAMETERS[name].ros_name}:={_ros_value(value)}']
    for loop, params in run.controller_params.items():
        specs = LOOPS[loop].parameter_specs()
        for name, value in params.items():
            args += ['--controller-arg', f'{loop}:{specs[name].ros_name}:={_ros_value(value)}']
    return args


def _ros_value(value) -> str:
    """``value`` as a ``-p NAME:=VALUE`` value (floats exact, with their decimal point)."""
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def replay_nodes(campaign, index: int, out: Path, domain_id: int | None = None) -> int:
    """Fly run ``index`` as node processes (run_mission.py, lockstep, with a bag) and
    compare its step metrics with the offline run's."""
    import subprocess
    from utm_auv_campaign.run_metrics import manoeuvres
    from utm_auv_sim.plant import InitialConditions
    import mission_report
    row = fly(campaign, index)
    folder = out / f'replay-{index}'
    args = node_files(campaign, index, folder)
    print(f'replay of run {index} as node processes into {folder / "nodes"} ...', flush=True)
    r = subprocess.run([sys.executable, str(Path(__file__).with_name('run_mission.py')),
                        *args, '--output', str(folder / 'nodes'), '--progress-every', '1000',
                        *([] if domain_id is None else ['--domain-id', str(domain_id)])],
                       capture_output=True, text=True)
    (folder / 'run_mission.log').write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        print(f'run_mission.py exited {r.returncode}; its output: {folder / "run_mission.log"}')
        return 1
    metrics = mission_report.manoeuvre_metrics(mission_report.read_bag(folder / 'nodes/bag'))
    starts, t = [], 0.0
    for leg in campaign.mission.legs:
        starts.append(t)
        t += getattr(leg.end, 'duration', math.nan)
    worst = []
    print(f'{"metric":44s} {"offline":>12s} {"nodes":>12s}')
    for loop, i, leg, _, _ in manoeuvres(campaign.mission, InitialConditions()):
        got = metrics.get(f'{loop}@{mission_report._g(starts[i])}s')
        key = f'{loop}.{leg}.'
        unit = [k for k in row if k.startswith(key + 'steady_state_error_')][0]
        for name, tol in NODE_TOLERANCE.items():
            column = unit if name == 'steady_state_error' else key + name
            offline = row[column]
            if got is None:
                nodes = math.nan
            else:
                m = got[0]
                nodes = {'overshoot_pct': m.overshoot_percent,
                         'settling_s': m.settling_time if m.absolute_band is None
                         else m.settling_time_absolute,
                         'steady_state_error': m.steady_state_error}[name]
                nodes = math.nan if nodes is None else nodes
            same = (math.isnan(offline) and math.isnan(nodes)) or abs(offline - nodes) <= tol
            if not same:
                worst.append(column)
            print(f'{column:44s} {_show(offline):>12s} {_show(nodes):>12s}'
                  f'{"" if same else "  beyond tolerance"}')
    if worst:
        print(f'replay of run {index} in the node graph: {len(worst)} metric(s) beyond the '
              f'tolerances ({NODE_TOLERANCE_NOTE}): {", ".join(worst)}')
        return 1
    print(f'replay of run {index} in the node graph: every metric within the tolerances '
          f'({NODE_TOLERANCE_NOTE})')
    return 0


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
    ap.add_argument('--nodes', action='store_true',
                    help='with --replay: fly it as node processes (run_mission.py, lockstep, '
                         'a bag) and compare its metrics with the offline run')
    ap.add_argument('--domain-id', type=int, help="with --nodes: the node graph's "
                                                  "ROS_DOMAIN_ID (default: the environment's)")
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
    if args.nodes and args.replay is None:
        print('error: --nodes needs --replay INDEX', file=sys.stderr)
        return 2
    if args.replay is not None and args.nodes:
        if not 0 <= args.replay < campaign.runs:
            print(f'error: --replay {args.replay}: the campaign has runs 0 ... '
                  f'{campaign.runs - 1}', file=sys.stderr)
            return 2
        return replay_nodes(campaign, args.replay,
                            args.out or Path('output') / f'campaign-{campaign.name}',
                            args.domain_id)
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
