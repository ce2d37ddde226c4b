"""One run of a campaign: its draws turned into the offline graph's inputs (a vehicle
built from the vehicle file with the drawn scale factors, the plant's environment with
the drawn current and noise, the initial conditions, the controller parameters under
their core names), flown in ``utm_auv_bringup.offline_graph.OfflineGraph`` (the nodes'
runtimes), and its row: index, sensor seed, every drawn value (column ``p.<field
path>``), the metrics (run_metrics.py), the status ('ok', or 'error' with the error
text) and the 1 Hz responses for the envelope figures (heading deg, depth m, speed
m/s). Deterministic: the same (campaign, index) gives the same row in any process.
Plain Python, no rclpy.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass

import numpy as np

from utm_auv_campaign.campaign_file import Campaign, controller_specs, hydro_group
from utm_auv_campaign.run_metrics import DEG, columns, run_metrics

TRACE_STEP = 10                # every 10th 10 Hz sample: 1 Hz responses in the rows
RESPONSES = ('heading_deg', 'depth_m', 'speed_m_s')
BOOKKEEPING = ('index', 'sensor_seed', 'status', 'error', 'wall_s')


@dataclass(frozen=True)
class RunInputs:
    """What the offline graph is given for one run."""

    vehicle: object
    environment: dict
    initial: object
    controller_params: dict
    seed: int


def inputs(campaign: Campaign, index: int | None, vehicle=None) -> RunInputs:
    """The offline graph's inputs of run ``index`` (None: the nominal run).
    ``vehicle``: the base VehicleParams (default: the default vehicle file)."""
    from utm_auv_bringup.offline_graph import default_environment
    from utm_auv_sim.plant import InitialConditions
    from utm_auv_sim.sensor_errors import DEFAULTS
    from utm_auv_sim.vehicle_model import load_vehicle
    draws = campaign.draw(index)
    base = load_vehicle() if vehicle is None else vehicle

    def get(path, default):
        return draws.get('parameters.' + path, default)

    hydro = {}
    for name, value in base.hydro.items():
        factor = (get('hydrodynamics.groups.all', 1.0)
                  * get(f'hydrodynamics.groups.{hydro_group(name)}', 1.0)
                  * get(f'hydrodynamics.coefficients.{name}', 1.0))
        hydro[name] = value * factor
    mass_scale = get('trim.mass_scale', 1.0)
    vehicle = base.replace(hydro=hydro, B=base.B * get('trim.buoyancy_scale', 1.0),
                           W=base.W * mass_scale, mass=base.mass * mass_scale)

    env = copy.deepcopy(default_environment())
    if any(k.startswith('parameters.ocean_current.') for k in draws):
        env['ocean_current'] = {'enabled': True,
                                'speed': {'m_s': get('ocean_current.speed', 0.0)},
                                'direction': {'rad': get('ocean_current.direction', 0.0)}}
    scale = get('sensors.noise_scale', None)
    if scale is not None:
        errors = env.setdefault('sensor_errors', {'enabled': True})
        for sensor, terms in DEFAULTS.items():
            section = errors.get(sensor) or {}
            noise = copy.deepcopy(section.get('noise', terms['noise']))
            if not noise.get('enabled'):
                continue
            for key, value in noise.items():
                if isinstance(value, dict):      # {unit: number}: std or density
                    noise[key] = {u: v * scale for u, v in value.items()}
                elif key == 'proportional':
                    noise[key] = value * scale
            errors[sensor] = {**section, 'noise': noise}

    d = InitialConditions()
    initial = InitialConditions(speed=get('initial.speed', d.speed),
                                depth=get('initial.depth', d.depth),
                                heading=get('initial.heading', d.heading))
    controllers = {}          # loop -> core name -> value (the file has the ROS names)
    for path, value in draws.items():
        if path.startswith('parameters.controllers.'):
            _, _, loop, name = path.split('.', 3)
            controllers.setdefault(loop, {})[controller_specs(loop)[name].name] = value
    return RunInputs(vehicle, env, initial, controllers, campaign.sensor_seed(index))


def param_columns(campaign: Campaign) -> list:
    return ['p.' + path.removeprefix('parameters.') for path in campaign.distributions]


def schema(campaign: Campaign) -> list:
    """Every column of a row, in order (the responses last)."""
    from utm_auv_sim.plant import InitialConditions
    return [*BOOKKEEPING, *param_columns(campaign),
            *columns(campaign.metrics, campaign.mission, InitialConditions()), *RESPONSES]


def fly(campaign: Campaign, index: int | None, trace_out: list | None = None) -> dict:
    """Fly run ``index`` (None: nominal) and return its row (``schema`` columns). A run
    whose inputs or flight raise is a row with status 'error' and the error text
    (its metrics NaN): a campaign keeps going. ``trace_out`` receives the Trace."""
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_sim.plant import InitialConditions
    t0 = time.perf_counter()
    row = dict.fromkeys(schema(campaign), math.nan)
    row.update(index=-1 if index is None else index, sensor_seed=campaign.sensor_seed(index),
               status='ok', error='')
    for path, value in campaign.draw(index).items():
        row['p.' + path.removeprefix('parameters.')] = value
    try:
        run = inputs(campaign, index)
        graph = OfflineGraph(campaign.mission, environment=run.environment, seed=run.seed,
                             controller_params=run.controller_params, initial=run.initial,
                             vehicle=run.vehicle)
        trace = graph.run(campaign.duration)
        if trace_out is not None:
            trace_out.append(trace)
        row.update(run_metrics(trace, campaign.metrics, campaign.mission, run.initial,
                               InitialConditions(), run.vehicle.fin_limit,
                               graph.plant.sensor_config.sea_floor_depth))
        row['heading_deg'] = (trace.heading[::TRACE_STEP] * DEG).tolist()
        row['depth_m'] = trace.depth[::TRACE_STEP].tolist()
        row['speed_m_s'] = trace.speed[::TRACE_STEP].tolist()
    except Exception as exc:            # noqa: BLE001 -- the run's own failure, kept
        row.update(status='error', error=f'{type(exc).__name__}: {exc}')
        for key in RESPONSES:
            row[key] = []
    for key in ('state', 'abort_reason'):
        if key in row and not isinstance(row[key], str):
            row[key] = ''
    row['wall_s'] = time.perf_counter() - t0
    return row


def comparable(row: dict) -> dict:
    """A row without its wall time: what must be identical wherever the run flew."""
    return {k: v for k, v in row.items() if k != 'wall_s'}


def same_rows(a: dict, b: dict) -> bool:
    """Rows equal column by column, NaN equal to NaN."""
    a, b = comparable(a), comparable(b)
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, (list, np.ndarray)) or isinstance(y, (list, np.ndarray)):
            if not np.array_equal(np.asarray(x, float), np.asarray(y, float), equal_nan=True):
                return False
        elif isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        elif x != y:
            return False
    return True
