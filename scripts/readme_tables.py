#!/usr/bin/env python3
"""Regenerate the README tables that come from a command, between the markers
`<!-- NAME:begin -->` and `<!-- NAME:end -->`.

    python3 scripts/readme_tables.py                 # print every table
    python3 scripts/readme_tables.py --check         # exit 1 listing the stale tables
    python3 scripts/readme_tables.py --write         # rewrite the stale tables in README.md
    python3 scripts/readme_tables.py --only sensor-table --check   # without the flight
    python3 scripts/readme_tables.py --bag output/paper-.../bag --write

Tables:
  paper-table   what `./auv run` prints for the paper mission (lockstep sim time, the
                default sensor errors, seed 0: deterministic), rendered by
                mission_report from the bag of such a run, plus one sentence on the
                fin, pitch and speed envelope of the same run. Without --bag this flies
                the mission (scripts/run_mission.py into a temporary folder, ~40 s).
  perf-table    the Performance table: every metric of the committed benchmark results
                (benchmarks/results/<name>.json, as benchmarks/run_all.py summarises
                them), with the command that measured it and the date of the run.
  sensor-table  the sensor error terms of the plant's default environment file
                (utm_auv_sim/config/environment.yaml over the built-in defaults of
                sensor_errors.py, exactly as the plant merges them, at the plant's
                default sensor rates): what is on, what is given but off.
  linear-table  what `scripts/design_loops.py` prints for the default vehicle at
                1.5 m/s and 10 m: trim and the decoupled linear subsystems.
  gain-table    the same run's gains by pole placement, against today's.
  design-flight-table  `design_loops.py --fly`: the predicted linear steps against the
                paper mission flown with the designed gains (lockstep; ~60 s).
  law-table     `scripts/compare_laws.py`: PID against sliding mode, nominal and with
                the coefficients 30 % wrong (offline graph, 20 flights; ~2 min).
  campaign-table  the summary of the README's campaign (coefficients +-20 %) from its
                committed summary.json in docs/campaign/coefficients_20pct/ (written by
                the command shown with the table, with the envelope figure beside it).
  instant-table  benchmarks/bench_instant.py's split of one lockstep instant per process
                and part (its committed result benchmarks/results/instant.json), with the
                whole graph before the cuts (results/instant_before.json) beside it, the
                real-time factors and the start-up phases.
  guidance-parameter-table  the guidance node's parameters as it declares them
                (utm_auv_guidance/guidance_node.py PARAMETERS): ROS name, default,
                unit, range, meaning.

The fault table (scripts/fault_table.py) and the link table (benchmarks/bench_link.py)
have their own generators. Exit codes: 0 fine, 1 stale tables (--check) or a failed
flight, 2 a README without the markers of a table.
"""
from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import _auv_env

_auv_env.ensure()

import yaml  # noqa: E402

import mission_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
SIM_CONFIG = ROOT / 'ros2_ws/src/utm_auv_sim/utm_auv_sim/config'
ENVIRONMENT = SIM_CONFIG / 'environment.yaml'
PLANT_DEFAULTS = SIM_CONFIG / 'plant.yaml'
TABLES = ('paper-table', 'sensor-table', 'perf-table', 'linear-table', 'gain-table',
          'design-flight-table', 'law-table', 'offline-profile-table', 'campaign-table',
          'guidance-parameter-table', 'instant-table')
RESULTS = ROOT / 'benchmarks' / 'results'
# Result file name -> the command that writes it (the Performance table's rows).
PERF_BENCHMARKS = (
    ('model', './auv exec python benchmarks/bench_model.py'),
    ('batch', './auv exec python benchmarks/bench_batch.py --quick'),
    ('offline', './auv exec python benchmarks/bench_offline.py'),
    ('record', './auv exec python benchmarks/bench_record.py --runs 2 --no-bag-runs 1'),
    ('graph', './auv exec python benchmarks/bench_graph.py'),
    ('realtime', './auv exec python benchmarks/bench_realtime.py'),
    ('campaign', './auv exec python benchmarks/bench_campaign.py --quick'),
    ('instant', './auv exec python benchmarks/bench_instant.py'),
)
DEG = 180.0 / math.pi
RPM = 60.0 / (2.0 * math.pi)


# ------------------------------------------------------------------ markers
def markers(name: str) -> tuple:
    return f'<!-- {name}:begin -->\n', f'<!-- {name}:end -->'


def _pattern(name: str):
    begin, end = markers(name)
    return re.compile(re.escape(begin) + '(.*?)' + re.escape(end), re.S)


def readme_block(name: str, text: str | None = None) -> str | None:
    """The text between the markers of ``name`` in README.md (or ``text``); None when the
    markers are missing."""
    text = README.read_text() if text is None else text
    found = _pattern(name).search(text)
    return found.group(1) if found else None


def replace_block(text: str, name: str, content: str) -> str:
    begin, end = markers(name)
    return _pattern(name).sub(lambda _: begin + content + end, text, count=1)


# --------------------------------------------------------------- paper table
def paper_table(data: dict) -> str:
    """The paper-table block from a bag's data: the two tables mission_report prints
    after a run (``print_metrics``), then the envelope sentence."""
    metrics = mission_report.manoeuvre_metrics(data)
    if not metrics:
        raise ValueError('no manoeuvre in this bag')
    return (mission_report.metrics_table(metrics) + '\n' + mission_report.activity_table(metrics)
            + '\n' + mission_report.envelope_text(data, metrics))


def fly_paper_mission(out: Path) -> Path:
    """Fly the paper mission as `./auv run` does (lockstep, defaults) into ``out``."""
    proc = subprocess.run([sys.executable, str(ROOT / 'scripts/run_mission.py'), '--output',
                           str(out), '--no-figures', '--progress-every', '1000'],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(f'run_mission.py failed (exit {proc.returncode}):\n'
                           + proc.stdout[-3000:])
    return out / 'bag'


# -------------------------------------------------------------- sensor table
SENSOR_ROWS = (  # sensor name, label in the table, basis (documentation, not numbers)
    ('compass', 'compass', 'fluxgate compasses of the KVH C100 / HMR3000 class'),
    ('gyro', 'gyro', 'Xsens MTi-300 datasheet (0.01 °/s/√Hz, 10 °/h bias stability)'),
    ('inclinometer', 'inclinometer', 'static inclinometers; MTi-300 quotes 0.2° RMS in motion'),
    ('pressure', 'pressure', 'strain-gauge transducer, 0–50 bar for a 300 m vehicle'),
    ('dvl', 'DVL', '600 kHz class DVL'),
    ('propeller', 'propeller', 'shaft encoder'),
)
# Display unit and scale from the sensor's SI output unit.
SENSOR_UNITS = {'compass': ('°', DEG), 'inclinometer': ('°', DEG), 'gyro': (' °/s', DEG),
                'pressure': (' Pa', 1.0), 'dvl': (' mm/s', 1000.0), 'propeller': (' rpm', RPM)}


def _num(x: float, digits: int = 3) -> str:
    """Rounded to ``digits`` significant digits, no float noise, whole numbers in full
    (1000, not 1e+03), short exponents for small ones (3e-5)."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return f'{x:g}'
    x = round(x, digits - 1 - math.floor(math.log10(abs(x))))
    s = f'{x:.{digits}g}' if abs(x) < 1e-4 else f'{x:f}'.rstrip('0').rstrip('.')
    if 'e' in s:
        mantissa, exp = s.split('e')
        s = f'{mantissa}e{int(exp)}'
    return s


def _values(v, scale: float) -> str:
    if isinstance(v, (list, tuple)):
        vals = [_num(float(x) * scale) for x in v]
        return vals[0] if len(set(vals)) == 1 else '(' + ', '.join(vals) + ')'
    return _num(float(v) * scale)


def merged_terms(env: dict | None) -> dict:
    """sensor -> term -> (term dict, enabled), as the plant merges them: a term written
    in the file replaces the built-in default term as a whole; a sensor or the whole
    section with ``enabled: false`` has every term off."""
    from utm_auv_sim.sensor_errors import DEFAULTS, SENSORS, TERMS
    section = (env or {}).get('sensor_errors') or {}
    on = section.get('enabled', True)
    out = {}
    for sensor in SENSORS:
        spec = section.get(sensor) or {}
        sensor_on = on and spec.get('enabled', True)
        terms = {}
        for term in TERMS:
            t = spec[term] if term in spec else (DEFAULTS[sensor].get(term) if on else None)
            t = dict(t or {})
            terms[term] = (t, bool(t.get('enabled', False)) and sensor_on)
        out[sensor] = terms
    return out


def _parsed(sensor: str, term: str, spec: dict, rate: float):
    """The plant's parse of one term: its SI values (a term that is off keeps them)."""
    from utm_auv_sim.sensor_errors import SensorErrorConfig
    cfg = SensorErrorConfig.from_dict(sensor, {term: spec}, rate, defaults=None)
    return getattr(cfg, term)


def _describe(sensor: str, term: str, spec: dict, rate: float, rho_g: float) -> str | None:
    """One error term in words, or None when it carries no value (nothing given). The
    numbers are the plant's own parse of the term (SI), shown in the table's units;
    which key the term gives (density or std, ppm or fraction, pulses or step) chooses
    the words."""
    from utm_auv_sim.sensor_errors import PRESSURE_FULL_SCALE, SENSORS
    unit, scale = SENSOR_UNITS[sensor]
    axes = ' per axis' if SENSORS[sensor][0] > 1 and sensor == 'dvl' else ''
    t = _parsed(sensor, term, spec, rate)
    if term == 'noise':
        if 'density' in spec:
            if not t.std:
                return None
            return (f'{_num(t.std / math.sqrt(rate) * scale)}{unit}/√Hz noise density '
                    f'({_num(t.std * scale, 2)}{unit} at {rate:g} Hz)')
        std, prop = t.std, t.proportional
        if not std and not prop:
            return None
        if prop:
            of = 'speed' if sensor == 'dvl' else 'the value'
            return f'{_num(std * scale)}{unit} + {_num(100 * prop)} % of {of} noise{axes}'
        text = f'{_num(std * scale)}{unit} RMS noise{axes}'
        if sensor == 'pressure':
            text += (f' ({_num(100 * std / PRESSURE_FULL_SCALE)} % of a '
                     f'{_num(PRESSURE_FULL_SCALE / 1e5)} bar full scale, ≈ '
                     f'{_num(100 * std / rho_g, 1)} cm)')
        return text
    if term == 'bias':
        v = t.value
        if not any(v):
            return None
        text = f'{_values(v, scale)}{unit} bias'
        if sensor == 'pressure':
            text += (f' ({_num(100 * v[0] / PRESSURE_FULL_SCALE)} % FS, ≈ '
                     f'{_num(v[0] / rho_g, 1)} m)')
        return text
    if term == 'bias_random_walk':
        if not any(t.std):
            return None
        return f'{_values(t.std, scale)}{unit}/√s bias random walk'
    if term == 'scale_factor':
        if not any(t.fraction):
            return None
        if 'ppm' in spec:
            return f'{_values(t.fraction, 1e6)} ppm scale'
        return f'{_values(t.fraction, 100.0)} % scale'
    if term == 'quantisation':
        if 'pulses_per_revolution' in spec:
            return (f'{spec["pulses_per_revolution"]:d} pulses per revolution '
                    f'({_num(t.step * scale, 2)}{unit} at {rate:g} Hz)')
        if not t.step:
            return None
        return f'{_num(t.step * scale)}{unit} resolution'
    if term == 'latency':
        return f'{_num(t.delay_ns / 1e9)} s latency' if t.delay_ns else None
    if term == 'dropout':
        p, n = t.probability, t.burst_length
        if not p:
            return None
        lost = 100 * p * n / (1 + p * (n - 1))
        if n > 1:
            return (f'dropout bursts of {n} at p = {_num(100 * p)} % '
                    f'({_num(lost, 2)} % of the samples)')
        return f'{_num(100 * p)} % dropout'
    raise ValueError(f'unknown term {term!r}')


def sensor_table(environment: Path = ENVIRONMENT, plant_defaults: Path = PLANT_DEFAULTS) -> str:
    """The sensor errors table from an environment file, at the sensor rates, water
    density and gravity of the plant's parameter file."""
    from utm_auv_sim.plant_config import PARAMETERS
    from utm_auv_sim.sensor_errors import TERMS, build_error_models
    from utm_auv_sim.vehicle_model import load_vehicle
    env = yaml.safe_load(Path(environment).read_text()) or {}
    params = yaml.safe_load(Path(plant_defaults).read_text())['/**/plant']['ros__parameters']
    rates = {s: float(params[PARAMETERS[f'{s}_rate_hz'].ros_name]) for s, _, _ in SENSOR_ROWS}
    density = float(params[PARAMETERS['water_density'].ros_name])   # water_density_kg_m3
    rho_g = density * load_vehicle().g                               # as the plant's depth
    # The plant's own parser first: a file it would refuse is refused here too.
    build_error_models(env.get('sensor_errors'), 0, rates)
    merged = merged_terms(env)
    lines = ['| sensor | on by default | given, off by default | basis |', '|---|---|---|---|']
    for sensor, label, basis in SENSOR_ROWS:
        on, off = [], []
        for term in TERMS:
            spec, enabled = merged[sensor][term]
            text = _describe(sensor, term, spec, rates[sensor], rho_g) if spec else None
            if text:
                (on if enabled else off).append(text)
        on_text, off_text = ', '.join(on) or '—', ', '.join(off) or '—'
        lines.append(f'| {label} | {on_text} | {off_text} | {basis} |')
    return '\n'.join(lines) + '\n'


SENSOR_CAPTION = (
    "\nRendered from the plant's default `config/environment.yaml` over the built-in defaults\n"
    'of `sensor_errors.py`, at the default sensor rates, by `scripts/readme_tables.py`;\n'
    '`tests/test_readme_tables.py` keeps it in step.\n')


def sensor_block() -> str:
    """The sensor-table block of the README: the default table and where it comes from."""
    return sensor_table() + SENSOR_CAPTION


# --------------------------------------------------------------- performance
def perf_table(results: Path = RESULTS) -> str:
    """The Performance table from the committed result files (benchmarks/run_all.py's
    summary rows: metric, median, spread, target, met), one block per benchmark with
    its command and the date it was measured; benchmarks without a committed result
    are named below the table."""
    import json
    sys.path.insert(0, str(ROOT / 'benchmarks'))
    import run_all
    lines = ['| benchmark | metric | median | spread | target | met |',
             '|---|---|---|---|---|---|']
    missing = []
    for name, command in PERF_BENCHMARKS:
        path = results / f'{name}.json'
        if not path.exists():
            missing.append(f'`{command}`')
            continue
        data = json.loads(path.read_text())
        command = data.get('command', command)        # the options it was run with
        when = data.get('measured_utc', 'date not recorded')
        head = f'`{command}` ({when[:10]})'
        for i, r in enumerate(run_all.rows_of(name, data)):
            sp = r['spread']
            spread = f'{run_all.fmt(sp[0])}–{run_all.fmt(sp[1])}' if sp and sp[0] != sp[1] \
                else '–'
            met = '–' if r['met'] is None else ('yes' if r['met'] else 'no')
            unit = f" {r['unit']}" if r.get('unit') else ''
            lines.append(f"| {head if i == 0 else ''} | {r['metric']} | "
                         f"{run_all.fmt(r['median'])}{unit} | {spread} | "
                         f"{r['target'] or '–'} | {met} |")
    text = '\n'.join(lines) + '\n'
    if any(str(ln).split('|')[5].strip().endswith('*') for ln in lines[2:]):
        text += '\n\\* the result gives a bare number as its target: read as an upper bound.\n'
    if missing:
        text += ('\nNot measured since the last change of the graph (no committed result): '
                 + ', '.join(missing) + '.\n')
    return text


# ---------------------------------------------------------------------- main
def linear_block() -> str:
    """scripts/design_loops.py's report of the default vehicle (1.5 m/s, 10 m), with the
    command that prints it."""
    import design_loops
    models = design_loops.linear_models(design_loops.DEFAULT_VEHICLE_FILE, 1.5, 10.0)
    return ('`./auv exec python scripts/design_loops.py` (NPS AUV II, 1.5 m/s, 10 m):\n\n'
            + design_loops.markdown(models))


def gain_block() -> str:
    """design_loops.py's gains table of the default vehicle, with its command."""
    import design_loops
    _, found = design_loops.default_design()
    return ('`./auv exec python scripts/design_loops.py` (gains, the default '
            'specifications of `utm_auv_design/gain_design.py`):\n\n'
            + design_loops.gain_markdown(found))


def design_flight_block() -> str:
    """design_loops.py --fly's comparison of the default vehicle, with its command."""
    import design_loops
    models, found = design_loops.default_design()
    with tempfile.TemporaryDirectory(prefix='readme-design-') as tmp:
        gains = Path(tmp) / 'designed_gains.yaml'
        gains.write_text(design_loops.gains_yaml(models, found))
        table, _ = design_loops.flight_comparison(Path(tmp), gains, found)
    return ('`./auv exec python scripts/design_loops.py --output DIR --fly` (the paper '
            'mission, lockstep, default sensor errors, the designed gains; step metrics '
            'on the ground truth):\n\n' + table)


def law_block() -> str:
    """scripts/compare_laws.py's table, with its command."""
    import compare_laws
    with tempfile.TemporaryDirectory(prefix='readme-laws-') as tmp:
        results = compare_laws.campaign(Path(tmp))
    return ('`./auv exec python scripts/compare_laws.py` (offline graph, default sensor '
            'errors, seed 0; metrics on the ground truth):\n\n' + compare_laws.markdown(results))


def offline_profile_table(results: Path = RESULTS) -> str:
    """benchmarks/bench_offline.py's split of the paper mission's time (its committed
    result), with the command and the date."""
    import json
    data = json.loads((results / 'offline.json').read_text())
    lines = [f"`./auv exec python benchmarks/bench_offline.py` "
             f"({data.get('measured_utc', 'date not recorded')[:10]}; one run under "
             f"cProfile, {data['profile_total_s']:.2f} s of own time):", '',
             '| part | own time | share |', '|---|---|---|']
    for row in data['profile_split']:
        lines.append(f"| {row['part']} | {row['own_s']:.2f} s | {100 * row['share']:.1f} % |")
    return '\n'.join(lines) + '\n'


INSTANT_COMMAND = './auv exec python benchmarks/bench_instant.py'
INSTANT_PROCESSES = (('plant', 'plant'), ('speed_controller', 'speed'),
                     ('heading_controller', 'heading'), ('depth_controller', 'depth'),
                     ('mission', 'mission'), ('recorder', 'recorder'))
STARTUP_LABELS = (('run_mission_start_s', 'run_mission.py until its first process starts'),
                  ('node_imports_s', "the nodes' imports"),
                  ('gate_wait_s', 'held at the start gate'),
                  ('node_construction_s', 'node construction'),
                  ('discovery_and_match_wait_s', "discovery, the plant's match wait"),
                  ('first_instant_s', 'the first instant'))


def _instant_summary(data: dict, label: str) -> list:
    """Real-time factors and start-up of one bench_instant result, as list items."""
    rtf = data['rtf']
    lines = [f"- {label}: real-time factor with the bag x{rtf['bag']['median']:.1f} "
             f"({rtf['bag']['min']:.1f}–{rtf['bag']['max']:.1f}; target 25), without "
             f"x{rtf['no bag']['median']:.1f} ({rtf['no bag']['min']:.1f}–"
             f"{rtf['no bag']['max']:.1f}; target 40), start-up included; wall time per "
             f"instant {data['wall_us_per_instant']['bag'] / 1000:.2f} ms with the bag, "
             f"{data['wall_us_per_instant']['no bag'] / 1000:.2f} ms without; load average "
             f"(1 min) {min(data['loadavg_runs']):.1f}–{max(data['loadavg_runs']):.1f} at "
             'the ends of the runs.']
    nobag = data['cpu_per_instant']['no bag']
    lines.append(f"- {label}: CPU per instant without the bag "
                 f"{sum(p['cpu_us'] for p in nobag.values()) / 1000:.1f} ms ("
                 + ', '.join(f"{label_} {nobag[k]['cpu_us'] / 1000:.1f}"
                             for k, label_ in INSTANT_PROCESSES if k in nobag) + ').')
    if 'import_cpu_s' in data:
        imp = data['import_cpu_s']['bag']
        lines.append(f'- {label}: CPU of each process up to its imports done, s: '
                     + ', '.join(f'{label_} {imp[k]:.2f}' for k, label_ in INSTANT_PROCESSES
                                 if k in imp) + '.')
    for cond in ('bag', 'no bag'):
        st = data['startup'][cond]
        phases = ', '.join(f'{text} {st[key]:.2f} s' for key, text in STARTUP_LABELS
                           if key in st)
        lines.append(f"- {label}, start-up {'with' if cond == 'bag' else 'without'} the "
                     f"bag (launch to the first rudder command at the plant): "
                     f"{st['total_s']:.2f} s = {phases} (target 3 s).")
    return lines


def instant_table(results: Path = RESULTS) -> str:
    """bench_instant.py's split of one lockstep instant (us of CPU per instant, per
    process and part), the whole graph before the cuts beside it when
    results/instant_before.json is there, then the real-time factors and start-up."""
    import json
    data = json.loads((results / 'instant.json').read_text())
    before_path = results / 'instant_before.json'
    before = json.loads(before_path.read_text()) if before_path.exists() else None
    procs = [(k, label) for k, label in INSTANT_PROCESSES if k in data['profile']]
    cats = [r['category'] for r in data['profile_total']]
    if before is not None:
        cats += [r['category'] for r in before['profile_total'] if r['category'] not in cats]

    def us(rows, cat):
        return sum(r['us'] for r in rows if r['category'] == cat)
    head = ['part of an instant', *(label for _, label in procs), 'all']
    if before is not None:
        head.append(f"all, before ({before['measured_utc'][:10]})")
    lines = [f"`{data.get('command', INSTANT_COMMAND)}` ({data['measured_utc'][:10]}; "
             f"{data['runs']} runs with "
             f"the bag and {data['no_bag_runs']} without, medians; each process's shares from "
             f"one run under cProfile, legs x{data['profile_scale']:g}): CPU per 0.1 s "
             'instant in us, with the bag', '',
             '| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for cat in cats:
        cells = [f"{us(data['profile'][k]['rows'], cat):.0f}" for k, _ in procs]
        cells.append(f"{us(data['profile_total'], cat):.0f}")
        if before is not None:
            cells.append(f"{us(before['profile_total'], cat):.0f}")
        lines.append(f'| {cat} | ' + ' | '.join(cells) + ' |')
    total = [f"**{data['profile'][k]['cpu_us']:.0f}**" for k, _ in procs]
    total.append(f"**{sum(r['us'] for r in data['profile_total']):.0f}**")
    if before is not None:
        total.append(f"**{sum(r['us'] for r in before['profile_total']):.0f}**")
    lines.append('| CPU per instant | ' + ' | '.join(total) + ' |')
    lines.append('')
    if before is not None:
        lines += _instant_summary(before, f"Before ({before['measured_utc'][:10]})")
    lines += _instant_summary(data, f"Now ({data['measured_utc'][:10]})")
    return '\n'.join(lines) + '\n'


CAMPAIGN_FILE = 'ros2_ws/src/utm_auv_campaign/utm_auv_campaign/campaigns/coefficients_20pct.yaml'
CAMPAIGN_OUT = 'docs/campaign/coefficients_20pct'


def campaign_block() -> str:
    """The README campaign's summary table from its committed summary.json, with the
    command that wrote it and its date."""
    import json
    from utm_auv_campaign.summary import markdown
    data = json.loads((ROOT / CAMPAIGN_OUT / 'summary.json').read_text())
    return (f'`./auv exec python scripts/campaign.py {CAMPAIGN_FILE} --out {CAMPAIGN_OUT}` '
            f'({data["measured_utc"][:10]}, {data["workers"]} workers):\n\n'
            + markdown(data, data['campaign']))


def parameter_table(specs) -> str:
    """A node's parameters (core name -> Param) as a Markdown table: ROS name (with its
    unit), default, unit, range or choices, description; in declaration order."""
    def default(spec) -> str:
        v = spec.default
        if spec.type == 'bool':
            return f'`{str(v).lower()}`'
        if spec.type == 'float':
            return _num(v, 6)                 # the 6 digits of the ranges: 101325 in full
        if spec.type in ('float_array', 'str_array'):
            return ', '.join(f'`{x}`' for x in v) if v else '`[]`'
        return f'`{v}`' if v != '' else '—'
    lines = ['| parameter | default | unit | range | meaning |', '|---|---|---|---|---|']
    for spec in specs.values():
        allowed = ' or '.join(f'`{c}`' for c in spec.choices) or spec.range_text or '—'
        meaning = spec.description.replace('|', r'\|')    # a | would end the cell
        lines.append(f'| `{spec.ros_name}` | {default(spec)} | {spec.unit or "—"} | '
                     f'{allowed} | {meaning} |')
    return '\n'.join(lines) + '\n'


def guidance_parameter_block() -> str:
    """The guidance node's parameter table, with the command that prints it."""
    from utm_auv_guidance.guidance_node import PARAMETERS
    return ('`./auv exec python3 scripts/readme_tables.py --only guidance-parameter-table` '
            '(the declarations; `config/guidance.yaml` of `utm_auv_guidance` has the same '
            'defaults):\n\n' + parameter_table(PARAMETERS))


def render(names, bag: Path | None = None) -> dict:
    out = {}
    if 'offline-profile-table' in names:
        out['offline-profile-table'] = offline_profile_table()
    if 'instant-table' in names:
        out['instant-table'] = instant_table()
    if 'campaign-table' in names:
        out['campaign-table'] = campaign_block()
    if 'guidance-parameter-table' in names:
        out['guidance-parameter-table'] = guidance_parameter_block()
    if 'perf-table' in names:
        out['perf-table'] = perf_table()
    if 'sensor-table' in names:
        out['sensor-table'] = sensor_block()
    if 'linear-table' in names:
        out['linear-table'] = linear_block()
    if 'gain-table' in names:
        out['gain-table'] = gain_block()
    if 'design-flight-table' in names:
        out['design-flight-table'] = design_flight_block()
    if 'law-table' in names:
        out['law-table'] = law_block()
    if 'paper-table' in names:
        if bag is None:
            with tempfile.TemporaryDirectory(prefix='readme-paper-') as tmp:
                print('readme_tables: flying the paper mission for paper-table ...',
                      file=sys.stderr, flush=True)
                out['paper-table'] = paper_table(mission_report.read_bag(
                    fly_paper_mission(Path(tmp) / 'run')))
        else:
            out['paper-table'] = paper_table(mission_report.read_bag(bag))
    return {n: out[n] for n in names}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument('--check', action='store_true', help='exit 1 listing the stale tables')
    mode.add_argument('--write', action='store_true', help='rewrite the stale tables')
    ap.add_argument('--only', action='append', choices=TABLES, metavar='NAME',
                    help=f'only this table (repeatable): {", ".join(TABLES)}')
    ap.add_argument('--bag', type=Path, help='paper-table from this bag of a `./auv run` '
                    'instead of flying the mission')
    ap.add_argument('--readme', type=Path, default=README, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    names = tuple(n for n in TABLES if n in (args.only or TABLES))
    text = args.readme.read_text() if (args.check or args.write) else ''
    if args.check or args.write:
        missing = [n for n in names if readme_block(n, text) is None]
        if missing:
            print(f'readme_tables: {args.readme} has no markers for: '
                  + ', '.join(f'{markers(n)[0].strip()} ... {markers(n)[1]}' for n in missing),
                  file=sys.stderr)
            return 2
    try:
        tables = render(names, args.bag)
    except (RuntimeError, ValueError) as exc:
        print(f'readme_tables: {exc}', file=sys.stderr)
        return 1
    if not (args.check or args.write):
        for name, table in tables.items():
            print(f'{markers(name)[0]}{table}{markers(name)[1]}')
        return 0
    stale = [n for n, table in tables.items() if readme_block(n, text) != table]
    if args.check:
        if stale:
            print(f'readme_tables: stale in {args.readme}: {", ".join(stale)} (regenerate: '
                  'python3 scripts/readme_tables.py --write)', file=sys.stderr)
            return 1
        print(f'readme_tables: up to date: {", ".join(names)}')
        return 0
    for name in stale:
        text = replace_block(text, name, tables[name])
    if stale:
        args.readme.write_text(text)
    print(f'readme_tables: rewrote {", ".join(stale) or "nothing (all up to date)"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
