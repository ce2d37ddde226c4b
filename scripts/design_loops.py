#!/usr/bin/env python3
"""Loop design from a vehicle's model: its trim at a speed and depth, the Jacobians of
the 6-DOF model there, the design study's three decoupled subsystems (speed; steering
v, r, psi; diving w, q, theta, z) with their poles, zeros, transfer functions and the
coupling the decoupling neglects, and gains of today's three laws by pole placement on
them (utm_auv_design, scipy).

    python3 scripts/design_loops.py                                  # NPS AUV II, 1.5 m/s, 10 m
    python3 scripts/design_loops.py my_vehicle.yaml --speed 1.2 --depth 20 --output out/
    python3 scripts/design_loops.py --output out/ --fly              # and fly the gains
    python3 scripts/design_loops.py my_vehicle.yaml --output out/ --fly --compare

Prints a Markdown report (the README's linear-table and gain-table are the default
vehicle's) and, with --output, writes there linear_models.json (trim, A (17 x 17),
B (17 x 5), each subsystem's A, B, C, poles, zeros and transfer function; SI, rad) and
designed_gains.yaml (a ROS 2 parameters file the controllers take: run_mission.py
--controller-params). --fly (needs --output) flies the design study's mission with
those gains through the node graph (run_mission.py, lockstep, default sensor errors)
and prints the predicted linear step responses against the flown ones, with a figure.

The sliding-mode surfaces of the heading and depth laws (utm_auv_design/
sliding_mode_design.py) are printed and written into the same file (smc_*; the law
itself is chosen with the parameter law). --compare flies both laws with these gains,
nominal and with the vehicle's coefficients 30 % wrong (scripts/compare_laws.py).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import _auv_env

_auv_env.ensure()

import numpy as np  # noqa: E402


import compare_laws  # noqa: E402
from utm_auv_design.gain_design import (DEFAULT_SPECS, GAINS, LAWS, SUBSYSTEM,  # noqa: E402
                                       closed_loop, damping, place, predicted_step)
from utm_auv_design.gain_file import NODES, params_file  # noqa: E402
from utm_auv_design.linear_model import SUBSYSTEMS, coupling, jacobians, subsystem  # noqa: E402
from utm_auv_design import sliding_mode_design  # noqa: E402
from utm_auv_design.trim import TrimError, trim  # noqa: E402
from utm_auv_sim.vehicle_model import (DEFAULT_VEHICLE_FILE, STATE_NAMES, NpsAuv2Model,  # noqa: E402
                                       VehicleFileError, load_vehicle)

DEG = 180.0 / math.pi


def _deg(x: float) -> str:
    return f'{round(x * DEG, 3) + 0.0:.3f}°'     # + 0.0: no -0.000


def _residual(t) -> str:
    worst = max(abs(r) for r in t.residuals.values())
    return 'every residual below 1e-12' if worst < 1e-12 else f'largest residual {worst:.1e}'


def _complex_list(values, real, pair, tiny=1e-12) -> str:
    """Real values by ``real(x)``, conjugate pairs once by ``pair(z)``."""
    parts = [real(z.real) if abs(z.imag) < tiny else pair(z) for z in values
             if abs(z.imag) < tiny or z.imag > 0]
    return ', '.join(parts) or '–'


def _roots(values) -> str:
    return _complex_list(values, lambda x: f'{x:.4g}',
                         lambda z: f'{z.real:.4g} ± {z.imag:.4g}j')


def _poly(coefficients) -> str:
    n = len(coefficients) - 1
    terms = []
    for k, c in enumerate(coefficients):
        if c == 0.0:
            continue
        power = n - k
        s = '' if power == 0 else 's' if power == 1 else f's^{power}'
        terms.append(f'{c:.4g}' + (f' {s}' if s else ''))
    return ' + '.join(terms).replace('+ -', '− ')


# The design study's manoeuvres (compare_laws.MANOEUVRES of paper.yaml): loop ->
# (start s, window s, step SI).
PAPER_STEPS = {loop: (t0, t1 - t0, y1 - y0)
               for mission, _, loop, t0, t1, y0, y1 in compare_laws.MANOEUVRES
               if mission == 'paper'}


def today(law: str) -> dict:
    """Today's hand-tuned gains of ``law`` (the controllers' declared defaults)."""
    specs = NODES[law][1]
    return {k: specs[k].default for k in GAINS[law]}


def designs(models: dict) -> dict:
    """law -> (designed Design, today's closed loop) on the models' subsystems."""
    out = {}
    for law in LAWS:
        sub = models['subsystems'][SUBSYSTEM[law]]
        d = place(sub, law, DEFAULT_SPECS[law])
        gains = dict(d.gains)
        base = dict(today(law))
        if law == 'speed':        # the feed-forward inverts the trim: u = c n
            c = models['trim'].speed / models['trim'].state[16]
            gains['feedforward_coefficient'] = base['feedforward_coefficient'] = c
            d = replace(closed_loop(sub, law, gains), wanted=d.wanted)
        out[law] = (d, closed_loop(sub, law, base))
    return out


def sliding_designs(models: dict) -> dict:
    """law -> SlidingDesign of the heading and depth sliding-mode laws."""
    return {law: sliding_mode_design.design(models['subsystems'][SUBSYSTEM[law]], law,
                                            sliding_mode_design.DEFAULT_SPECS[law])
            for law in ('heading', 'depth')}


def sliding_markdown(found: dict) -> str:
    lines = ['| loop | states (residualised) | sliding poles (1/s) | smc_k | smc_surface | '
             'η (rad) | φ (rad s) |', '|---|---|---|---|---|---|---|']
    for law, d in found.items():
        poles = ', '.join(f'{p.real:.3g}' for p in d.closed_loop_poles if abs(p) > 1e-9)
        lines.append(f"| {law} | ({', '.join(d.states)}) | {poles} | "
                     f"{', '.join(f'{x:.4g}' for x in d.k)} | "
                     f"{', '.join(f'{x:.4g}' for x in d.s)} | {d.eta:g} | {d.phi:.4g} |")
    return '\n'.join(lines) + '\n'


def predicted_metrics(design) -> object:
    """StepMetrics of the linear closed loop on the design study's manoeuvre."""
    from utm_auv_control.step_metrics import step_metrics
    _, window, step = PAPER_STEPS[design.law]
    scale = compare_laws.SCALE[design.law]
    t, y = predicted_step(design, step, window)
    return step_metrics(t, y * scale, initial=0.0, setpoint=step * scale, t_step=0.0,
                        t_end=window + 1e-9, absolute_band=compare_laws.BANDS[design.law])


def _pole_text(poles) -> str:
    def pair(z):
        wn, zeta = damping(z)
        return f'{wn:.3g} rad/s at ζ {zeta:.2f}'
    return _complex_list(poles, lambda x: f'{x:.3g}', pair, tiny=1e-9)


def _metrics_text(m, unit) -> str:
    rise = f'{m.rise_time:.1f} s' if m.rise_time is not None else 'not reached'
    settle = f'{m.settling_time:.1f} s' if m.settling_time is not None else 'not settled'
    return f'rise {rise}, overshoot {m.overshoot_percent:.1f} %, settling (2 %) {settle}'


def gain_markdown(found: dict) -> str:
    """The gains table: spec, gains (designed and today's), closed-loop poles and the
    predicted step of the design study's manoeuvre, for both."""
    lines = ['| loop | asked for | gains | closed-loop poles (1/s) | predicted step |',
             '|---|---|---|---|---|']
    for law, (designed, base) in found.items():
        unit = compare_laws.UNITS[law]
        for label, d in (('designed', designed), ("today's", base)):
            gains = ', '.join(f'{k} {d.gains[k]:.4g}' for k in GAINS[law])
            asked = _pole_text(d.wanted) if label == 'designed' else '(hand-tuned)'
            lines.append(f'| {law}, {label} | {asked} | {gains} | {_pole_text(d.poles)} | '
                         f'{_metrics_text(predicted_metrics(d), unit)} |')
    return '\n'.join(lines) + '\n'


def linear_models(vehicle: Path, speed: float, depth: float) -> dict:
    """Trim, Jacobians and subsystems of ``vehicle`` at ``speed`` m/s and ``depth`` m."""
    model = NpsAuv2Model(load_vehicle(vehicle))
    t = trim(model, speed, depth)
    A, B = jacobians(model, t)
    subsystems = {name: subsystem(A, B, name) for name in SUBSYSTEMS}
    return {'vehicle': str(vehicle), 'name': model.params.name, 'trim': t, 'A': A, 'B': B,
            'subsystems': subsystems, 'coupling': coupling(A)}


def markdown(models: dict) -> str:
    """The report: the trim, then one row per subsystem."""
    t = models['trim']
    u = t.unknowns
    lines = [f"Trim of `{models['name']}` at {t.speed:g} m/s, {t.depth:g} m: shaft speed "
             f"{u['n']:.2f} rad/s, stern plane {_deg(u['delta_s'])}, rudder "
             f"{_deg(u['delta_r'])}, pitch {_deg(u['theta'])}, heave "
             f"{round(u['w'], 4) + 0.0:.4f} m/s ({_residual(t)}).", '',
             '| subsystem | states, input → output | transfer function | poles (1/s) | '
             'zeros (1/s) | neglected coupling |',
             '|---|---|---|---|---|---|']
    for name, s in models['subsystems'].items():
        num, den = s.transfer_function()
        c = models['coupling'][name]
        what, other, _ = c['largest']
        lines.append(
            f"| {name} | ({', '.join(s.states)}), {s.input} → {s.output} | "
            f"({_poly(num)}) / ({_poly(den)}) | {_roots(s.poles)} | {_roots(s.zeros)} | "
            f"{c['ratio']:.3g} of the input's effect (most: {other} in {what}) |")
    return '\n'.join(lines) + '\n'


def as_json(models: dict) -> dict:
    t = models['trim']
    return {
        'schema': 'utm_auv.linear_models', 'version': 1, 'vehicle': models['vehicle'],
        'units': 'SI, angles in rad; deviations from the trim',
        'state_names': list(STATE_NAMES),
        'trim': {'speed_m_s': t.speed, 'depth_m': t.depth, 'heading_rad': t.heading,
                 'state': list(t.state), 'command': list(t.command),
                 'residuals': t.residuals},
        'A': models['A'].tolist(), 'B': models['B'].tolist(),
        'subsystems': {
            name: {'states': list(s.states), 'input': s.input, 'output': s.output,
                   'A': s.A.tolist(), 'B': s.B.tolist(), 'C': s.C.tolist(),
                   'poles': [[z.real, z.imag] for z in s.poles],
                   'zeros': [[z.real, z.imag] for z in s.zeros],
                   'numerator': s.transfer_function()[0].tolist(),
                   'denominator': s.transfer_function()[1].tolist()}
            for name, s in models['subsystems'].items()},
        'coupling': models['coupling'],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('vehicle', nargs='?', type=Path, default=DEFAULT_VEHICLE_FILE,
                    help='vehicle YAML (default: the NPS AUV II)')
    ap.add_argument('--speed', type=float, default=1.5, help='trim speed, m/s (default 1.5)')
    ap.add_argument('--depth', type=float, default=10.0, help='trim depth, m (default 10)')
    ap.add_argument('--output', type=Path,
                    help='write linear_models.json and designed_gains.yaml into this folder')
    ap.add_argument('--fly', action='store_true',
                    help='fly the design study mission with the designed gains (node graph) '
                         'and compare with the prediction')
    ap.add_argument('--compare', action='store_true',
                    help='PID against sliding mode with the designed gains, nominal and with '
                         'the coefficients 30 %% wrong (scripts/compare_laws.py, offline '
                         'graph; about 2 minutes)')
    args = ap.parse_args(argv)
    try:
        models = linear_models(args.vehicle, args.speed, args.depth)
    except (VehicleFileError, TrimError, ValueError, OSError) as e:
        print(f'design_loops: {e}', file=sys.stderr)
        return 2
    try:
        found = designs(models)
    except ValueError as e:
        print(f'design_loops: {e}', file=sys.stderr)
        return 2
    sliding = sliding_designs(models)
    print(markdown(models))
    print(gain_markdown(found))
    print(sliding_markdown(sliding), end='')
    if args.fly and not args.output:
        print('design_loops: --fly needs --output', file=sys.stderr)
        return 2
    if args.output:
        args.output.mkdir(parents=True, exist_ok=True)
        path = args.output / 'linear_models.json'
        path.write_text(json.dumps(as_json(models), indent=1) + '\n')
        print(f'written: {path}')
        gains_path = args.output / 'designed_gains.yaml'
        gains_path.write_text(gains_yaml(models, found, sliding))
        print(f'written: {gains_path}')
    if args.fly:
        code = fly(args.output, gains_path, found)
        if code:
            return code
    if args.compare:
        params = designed_gains(found, sliding)
        folder = args.output or Path(tempfile.mkdtemp(prefix='design-loops-'))
        traces = {}
        print(compare_laws.markdown(compare_laws.campaign(folder, args.vehicle, params,
                                                          traces)), end='')
        if args.output:
            for path in compare_laws.figures(traces, args.output):
                print(f'figure: {path}')
    return 0


def gains_yaml(models: dict, found: dict, sliding: dict | None = None) -> str:
    t = models['trim']
    header = (f"Gains designed by scripts/design_loops.py for {models['name']} at {t.speed:g} "
              f'm/s, {t.depth:g} m: pole placement on the linear subsystems\n'
              '(utm_auv_design/gain_design.py). Use with\n'
              '  python3 scripts/run_mission.py --controller-params <this file>\n'
              '  ros2 run utm_auv_control heading_controller --ros-args --params-file '
              '<this file>')
    return params_file(designed_gains(found, sliding), header)


def designed_gains(found: dict, sliding: dict | None = None) -> dict:
    """Law -> {controller parameter (core name): designed value}: the pole-placement
    gains and, for heading and depth, the sliding-mode parameters (both laws' ones; the
    parameter ``law`` picks one)."""
    gains = {}
    for law, (d, _) in found.items():
        gains[law] = {k: d.gains[k] for k in GAINS[law]}
        if law == 'speed':
            gains[law]['feedforward_coefficient'] = d.gains['feedforward_coefficient']
    for law, d in (sliding or {}).items():
        gains[law].update(smc_k=list(d.k), smc_surface=list(d.s), smc_switching_gain=d.eta,
                          smc_boundary_layer=d.phi)
    return gains


def fly(out: Path, gains_path: Path, found: dict) -> int:
    """The design study's mission with the designed gains through the node graph; the
    predicted and flown step metrics side by side, and a figure."""
    try:
        table, data = flight_comparison(out, gains_path, found)
    except RuntimeError as e:
        print(f'design_loops: {e}', file=sys.stderr)
        return 1
    print(table, end='')
    figure = out / 'predicted_vs_flown.png'
    plot_comparison(found, data, figure)
    print(f'figure: {figure}')
    return 0


def flight_comparison(out: Path, gains_path: Path, found: dict) -> tuple:
    """(Markdown table, bag data): run_mission.py (lockstep, the paper mission, default
    sensor errors, seed 0) with the gains file, into out/flight."""
    import subprocess

    import mission_report
    run = out / 'flight'
    r = subprocess.run([sys.executable, str(Path(__file__).parent / 'run_mission.py'),
                        '--output', str(run), '--no-figures', '--controller-params',
                        str(gains_path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f'the flight failed (run_mission.py exit code {r.returncode}):\n'
                           + (r.stdout + r.stderr)[-2000:])
    data = mission_report.read_bag(run / 'bag')
    flown = {m.loop: m for m, _ in mission_report.manoeuvre_metrics(data).values()}
    return comparison_markdown(found, flown), data


def default_design() -> tuple:
    """(models, designs) of the default vehicle at 1.5 m/s, 10 m (the README's tables)."""
    models = linear_models(DEFAULT_VEHICLE_FILE, 1.5, 10.0)
    return models, designs(models)


def comparison_markdown(found: dict, flown: dict) -> str:
    """Predicted (linear) against flown (node graph) metrics per manoeuvre."""
    lines = ['| manoeuvre | | rise 10–90 % | overshoot | settling, 2 % |', '|---|---|---|---|---|']
    for law, (d, _) in found.items():
        p, f = predicted_metrics(d), flown.get(law)
        for label, m in (('predicted (linear)', p), ('flown (node graph)', f)):
            if m is None:
                lines.append(f'| {law} | {label} | – | – | – |')
                continue
            rise = f'{m.rise_time:.1f} s' if m.rise_time is not None else 'not reached'
            settle = f'{m.settling_time:.1f} s' if m.settling_time is not None else 'not settled'
            lines.append(f'| {law} | {label} | {rise} | {m.overshoot_percent:.1f} % | {settle} |')
    return '\n'.join(lines) + '\n'


def plot_comparison(found: dict, data: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import mission_report
    timeline = mission_report.mission_timeline(data)
    fig, axes = plt.subplots(3, 1, figsize=(8, 9))
    signals = {'speed': 'true_speed', 'heading': 'true_heading', 'depth': 'true_depth'}
    for ax, law in zip(axes, LAWS):
        d = found[law][0]
        start, window, step = PAPER_STEPS[law]
        scale, unit = compare_laws.SCALE[law], compare_laws.UNITS[law]
        t, y = predicted_step(d, step, window)
        s = data[signals[law]]
        ts = timeline.time(s)
        sel = (ts >= start) & (ts <= start + window)
        ys = np.unwrap(s.y[sel]) if law == 'heading' else s.y[sel]
        ax.plot(ts[sel] - start, (ys - ys[0]) * scale, label='flown (node graph)')
        ax.plot(t, y * scale, '--', label='predicted (linear, no limits)')
        ax.axhline(step * scale, color='0.6', lw=0.8)
        ax.set_ylabel(f'{law} change ({unit})')
        ax.legend()
    axes[-1].set_xlabel('time since the step (s)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
