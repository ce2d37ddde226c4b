#!/usr/bin/env python3
"""Linear models of a vehicle for loop design: its trim at a speed and depth, the
Jacobians of the 6-DOF model there, and the design study's three decoupled subsystems
(speed; steering v, r, psi; diving w, q, theta, z) with their poles, zeros, transfer
functions and the coupling the decoupling neglects (utm_auv_design, scipy).

    python3 scripts/design_loops.py                                  # NPS AUV II, 1.5 m/s, 10 m
    python3 scripts/design_loops.py my_vehicle.yaml --speed 1.2 --depth 20 --output out/

Prints a Markdown report (the README's "Linear models" table is the default vehicle's)
and, with --output, writes linear_models.json there: trim, A (17 x 17), B (17 x 5) and
each subsystem's A, B, C, poles, zeros and transfer function, SI units, angles in rad.

Not yet here (issue 15): gains from the linear models, sliding-mode laws and their
comparison in flight.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import _auv_env

_auv_env.ensure()


from utm_auv_design.linear_model import SUBSYSTEMS, coupling, jacobians, subsystem  # noqa: E402
from utm_auv_design.trim import TrimError, trim  # noqa: E402
from utm_auv_sim.vehicle_model import (DEFAULT_VEHICLE_FILE, STATE_NAMES, NpsAuv2Model,  # noqa: E402
                                       VehicleFileError, load_vehicle)

DEG = 180.0 / math.pi


def _deg(x: float) -> str:
    return f'{round(x * DEG, 3) + 0.0:.3f}°'     # + 0.0: no -0.000


def _residual(t) -> str:
    worst = max(abs(r) for r in t.residuals.values())
    return 'every residual below 1e-12' if worst < 1e-12 else f'largest residual {worst:.1e}'


def _roots(values) -> str:
    parts = []
    for z in values:
        if abs(z.imag) < 1e-12:
            parts.append(f'{z.real:.4g}')
        elif z.imag > 0:
            parts.append(f'{z.real:.4g} ± {z.imag:.4g}j')
    return ', '.join(parts) or '–'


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
    ap.add_argument('--output', type=Path, help='write linear_models.json into this folder')
    args = ap.parse_args(argv)
    try:
        models = linear_models(args.vehicle, args.speed, args.depth)
    except (VehicleFileError, TrimError, ValueError, OSError) as e:
        print(f'design_loops: {e}', file=sys.stderr)
        return 2
    print(markdown(models), end='')
    if args.output:
        args.output.mkdir(parents=True, exist_ok=True)
        path = args.output / 'linear_models.json'
        path.write_text(json.dumps(as_json(models), indent=1) + '\n')
        print(f'written: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
