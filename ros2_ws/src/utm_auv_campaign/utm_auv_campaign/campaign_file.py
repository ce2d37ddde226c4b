"""Campaign files: a mission, a number of runs and distributions over what is uncertain,
plain Python (no rclpy). Every problem is refused before anything flies, with a
``CampaignError`` naming the file and the field (``c.yaml: parameters.ocean_current.
speed.uniform.high.m_s: must be >= 0 m/s, got -1``).

    name: coefficients_20pct             # str
    description: free text               # optional
    mission: paper                       # a packaged mission (utm_auv_control/missions/
                                         # <name>.yaml), a .yaml path relative to this
                                         # file, or the mission document itself (mapping)
    runs: 200                            # 1 ... 1000000
    seed: 1                              # the campaign seed (integer >= 0)
    duration_s: 350                      # optional; default: the mission's legs
    parameters:                          # every section and entry optional
      hydrodynamics:                     # scale factors (dimensionless, > 0)
        groups:                          # added_mass (the *dot derivatives), control
          added_mass: {uniform: {low: 0.8, high: 1.2}}   # (the fin ones: dr, ds, db in
          damping: {uniform: {low: 0.8, high: 1.2}}      # the name), damping (the rest)
        coefficients:                    # one derivative, on top of its group's factor
          Mqdot: {normal: {mean: 1.0, std: 0.05, low: 0.5, high: 1.5}}
      trim:                              # scale factors (> 0) of the vehicle file's
        buoyancy_scale: {uniform: {low: 0.995, high: 1.005}}   # buoyancy B,
        mass_scale: {uniform: {low: 0.995, high: 1.005}}       # weight W and mass
      sensors:
        noise_scale: {uniform: {low: 0.5, high: 2.0}}   # every white-noise term (>= 0)
      ocean_current:                     # uniform over depth; direction the water flows
        speed: {uniform: {low: {m_s: 0}, high: {m_s: 0.3}}}    # towards, clockwise from
        direction: {uniform: {low: {deg: 0}, high: {deg: 360}}}  # north (NED)
      initial:                           # the vehicle at t = 0 (utm_auv_sim.plant)
        speed: {m_s: 1.0}                # a bare quantity is a constant
        depth: {normal: {mean: {m: 10}, std: {m: 0.5}, low: {m: 5}, high: {m: 15}}}
        heading: {choice: [{deg: 0}, {deg: 90}]}      # clockwise from north
      controllers:                       # loop -> parameter -> value or distribution:
        heading:                         # the parameter's ROS name, its unit at the end
          law: {choice: [pid, sliding_mode]}             # (controllers.yaml), SI values
          kp_rad_per_rad: {uniform: {low: 1.2, high: 1.8}}
    metrics: [manoeuvres, excursions, fin_activity, aborts]   # optional; default all

Distributions: ``{uniform: {low: X, high: X}}``, ``{normal: {mean: X, std: X}}`` with
optional ``low``/``high`` that clip the draw (required where the field has a bound the
normal could cross), ``{choice: [X, ...]}``, or X alone (a constant); X is a number for
a dimensionless field, a quantity with its unit in the key for a physical one
(utm_auv_common/quantities.py), a parameter's value for a controller parameter. A
controller parameter is keyed by its ROS name (``Param.ros_name``: ``kp_rad_per_rad``,
``control_period_s``; the name without its unit is refused naming the right one), and
reaches the loop's runtime under its core name (``kp``), the nodes (``--replay
--nodes``) under its ROS name.

Determinism: run ``index`` draws each field from its own stream,
``make_rng(seed, 'campaign', str(index), <field path>)`` (utm_auv_common/random_streams),
and flies with the sensor-error seed drawn from ``make_rng(seed, 'campaign', str(index),
'sensor_seed')``: a run is the same whatever else runs, in which order or where, and
adding a field does not change the draws of the others. The nominal run (index None)
draws nothing: the vehicle file, the default environment and gains, the default initial
conditions, the sensor seed = the campaign seed.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import yaml

from utm_auv_common import bounded_yaml, quantities
from utm_auv_common.quantities import ANGLE, LENGTH, SPEED
from utm_auv_common.random_streams import make_rng
from utm_auv_common.validation import DottedWhere, in_range, show

MAX_RUNS = 1_000_000
METRIC_GROUPS = ('manoeuvres', 'excursions', 'fin_activity', 'aborts')
HYDRO_GROUPS = ('all', 'added_mass', 'damping', 'control')
MISSIONS = Path(__file__).resolve().parents[2] / 'utm_auv_control' / 'utm_auv_control' / \
    'missions'
TOP_KEYS = ('name', 'description', 'mission', 'runs', 'seed', 'duration_s', 'parameters',
            'metrics')
SECTIONS = ('hydrodynamics', 'trim', 'sensors', 'ocean_current', 'initial', 'controllers')
LOOPS = ('speed', 'heading', 'depth')


class CampaignError(ValueError):
    """A campaign file that cannot be run; the message names the file and the field."""


class _Where(DottedWhere):
    error_type = CampaignError


# ------------------------------------------------------------------ distributions
@dataclass(frozen=True)
class Field:
    """What a field takes: ``units`` (None: a bare number, 'param': a controller
    parameter's value), the SI range [low, high] a draw must lie in (None: open), and
    ``low_open`` for a range that excludes its low bound."""

    units: Any = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    spec: Any = None            # utm_auv_common.parameters.Param of a controller parameter


@dataclass(frozen=True)
class Distribution:
    """One field's distribution: kind 'constant' (values[0]), 'uniform' (low, high),
    'normal' (mean, std, optional clip low/high), 'choice' (values)."""

    path: str
    kind: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None
    mean: float = math.nan
    std: float = math.nan

    def draw(self, seed: int, index: int):
        if self.kind == 'constant':
            return self.values[0]
        rng = make_rng(seed, 'campaign', str(index), self.path)
        if self.kind == 'uniform':
            return float(rng.uniform(self.low, self.high))
        if self.kind == 'normal':
            x = float(rng.normal(self.mean, self.std))
            if self.low is not None:
                x = max(x, self.low)
            if self.high is not None:
                x = min(x, self.high)
            return x
        return self.values[int(rng.integers(len(self.values)))]

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, Real) and not isinstance(v, bool) for v in self.values)


def _value(raw, where: _Where, name: str, f: Field):
    """One value of field ``f`` as written (a number, a quantity, a parameter value) in SI."""
    if f.units == 'param':
        from utm_auv_common.parameters import check
        value = float(raw) if f.spec.type == 'float' and isinstance(raw, int) \
            and not isinstance(raw, bool) else raw
        reason = check(f.spec, value)
        if reason:
            raise where.error(name, reason)
        return value
    if f.units is None:
        return in_range(raw, where, name, '', f.low, f.high, low_open=f.low_open)
    return quantities.scalar(raw, where, name, f.units, low=f.low, high=f.high,
                             low_open=f.low_open)


def _mapping(raw, where: _Where, name: str | None, allowed) -> dict:
    if not isinstance(raw, dict):
        raise where.error(name, f'must be a mapping, got {show(raw)}')
    for key in raw:
        if key not in allowed:
            raise where.error(name, f'unknown key {show(key)} (allowed: '
                                    f'{", ".join(map(str, allowed))})')
    return raw


KINDS = ('uniform', 'normal', 'choice')


def parse_distribution(raw, where: _Where, name: str, f: Field) -> Distribution:
    path = '.'.join(p for p in (where.part, name) if p)
    here = where.child(name)
    is_dist = isinstance(raw, dict) and len(raw) == 1 and next(iter(raw)) in KINDS
    if not is_dist:
        if isinstance(raw, dict) and len(raw) == 1 and f.units not in (None, 'param') \
                and next(iter(raw)) in f.units:
            return Distribution(path, 'constant', (_value(raw, where, name, f),))
        if f.units in (None, 'param') and not isinstance(raw, (dict, list)):
            return Distribution(path, 'constant', (_value(raw, where, name, f),))
        forms = ', '.join(f'{{{k}: ...}}' for k in KINDS)
        raise where.error(name, f'must be a constant or one of {forms}, got {show(raw)}')
    (kind, body), = raw.items()
    if kind == 'choice':
        if not isinstance(body, list) or not body:
            raise here.error('choice', f'must be a non-empty list, got {show(body)}')
        cw = here.child('choice')
        values = tuple(_value(v, cw, f'[{i}]', f) for i, v in enumerate(body))
        return Distribution(path, 'choice', values)
    if f.units == 'param' and f.spec.type not in ('float', 'int'):
        raise here.error(kind, f'parameter {f.spec.ros_name} is a {f.spec.type}: only a '
                               'constant or a choice')
    if kind == 'uniform':
        b = _mapping(body, here, 'uniform', ('low', 'high'))
        uw = here.child('uniform')
        for key in ('low', 'high'):
            if key not in b:
                raise uw.error(key, 'is required')
        low, high = (_value(b[k], uw, k, f) for k in ('low', 'high'))
        if not high >= low:
            raise uw.error('high', f'must be >= low, got low {low:g} > high {high:g} (SI)')
        return Distribution(path, 'uniform', low=float(low), high=float(high))
    b = _mapping(body, here, 'normal', ('mean', 'std', 'low', 'high'))
    nw = here.child('normal')
    for key in ('mean', 'std'):
        if key not in b:
            raise nw.error(key, 'is required')
    mean = _value(b['mean'], nw, 'mean', f)
    spread = Field(f.units, 0.0, None, spec=f.spec)
    std = _value(b['std'], nw, 'std', spread)
    low = _value(b['low'], nw, 'low', f) if 'low' in b else None
    high = _value(b['high'], nw, 'high', f) if 'high' in b else None
    if low is not None and high is not None and not high >= low:
        raise nw.error('high', f'must be >= low, got low {low:g} > high {high:g} (SI)')
    for bound, given, key in ((f.low, low, 'low'), (f.high, high, 'high')):
        if std > 0.0 and bound is not None and given is None:
            raise nw.error(key, f'is required: the field must stay '
                                f'{">" if key == "low" else "<"}{"=" if not f.low_open or key == "high" else ""} '
                                f'{bound:g} (SI) and a normal crosses any bound')
    if f.low_open and low is not None and low <= f.low:
        raise nw.error('low', f'must be > {f.low:g}, got {low:g}')
    return Distribution(path, 'normal', low=low, high=high, mean=float(mean), std=float(std))


# ------------------------------------------------------------------ the campaign
SCALE = Field(None, 0.0, None, low_open=True)
SECTION_FIELDS = {
    'trim': {'buoyancy_scale': SCALE, 'mass_scale': SCALE},
    'sensors': {'noise_scale': Field(None, 0.0, None)},
    'ocean_current': {'speed': Field(SPEED, 0.0, 5.0), 'direction': Field(ANGLE)},
    'initial': {'speed': Field(SPEED, 0.0, 3.0, low_open=True),
                'depth': Field(LENGTH, 0.0, 1000.0), 'heading': Field(ANGLE)},
}


@dataclass(frozen=True)
class Campaign:
    """A validated campaign. ``distributions``: field path -> Distribution, in the
    order of the file; ``mission`` the parsed utm_auv_control.mission.Mission."""

    name: str
    description: str
    source: str
    mission: Any
    runs: int
    seed: int
    duration: float | None
    distributions: dict
    metrics: tuple
    fingerprint: str           # sha256 of what fixes the rows (resume checks it): the
                               # document but runs and description, and the mission
    document: dict = field(default_factory=dict, compare=False)

    def draw(self, index: int | None) -> dict:
        """field path -> value of run ``index`` ({} for the nominal run, None)."""
        if index is None:
            return {}
        return {path: d.draw(self.seed, index) for path, d in self.distributions.items()}

    def sensor_seed(self, index: int | None) -> int:
        if index is None:
            return self.seed
        return int(make_rng(self.seed, 'campaign', str(index), 'sensor_seed').integers(2**31))


def load_campaign(path: str | Path) -> Campaign:
    path = Path(path)
    try:
        doc = bounded_yaml.load_file(path, str(path), 'campaign file')
    except bounded_yaml.DocumentError as exc:
        raise CampaignError(str(exc)) from exc
    return parse_campaign(doc, str(path), base=path.parent)


def parse_campaign(doc: Any, source: str = '<campaign>', base: Path | None = None) -> Campaign:
    top = _Where('', source)
    _mapping(doc, top, None, TOP_KEYS)
    for key in ('name', 'mission', 'runs'):
        if key not in doc:
            raise top.error(key, 'is required')
    name = doc['name']
    if not isinstance(name, str) or not name.strip() or len(name) > 100:
        raise top.error('name', f'must be a non-empty string of at most 100 characters, '
                                f'got {show(name)}')
    description = doc.get('description', '')
    if not isinstance(description, str):
        raise top.error('description', f'must be a string, got {show(description)}')
    runs = _integer(doc['runs'], top, 'runs', 1, MAX_RUNS)
    seed = _integer(doc.get('seed', 0), top, 'seed', 0, 2**63 - 1)
    duration = None
    if 'duration_s' in doc:
        duration = in_range(doc['duration_s'], top, 'duration_s', 's', 0.0, 1.0e6,
                            low_open=True)
    mission = _mission(doc['mission'], top, base)
    distributions = {}
    params = doc.get('parameters') or {}
    pw = top.child('parameters')
    _mapping(params, top, 'parameters', SECTIONS)
    for section, body in params.items():
        sw = pw.child(section)
        if section == 'hydrodynamics':
            distributions.update(_hydrodynamics(body, pw))
        elif section == 'controllers':
            distributions.update(_controllers(body, pw))
        else:
            fields = SECTION_FIELDS[section]
            _mapping(body, pw, section, tuple(fields))
            for key, raw in body.items():
                d = parse_distribution(raw, sw, key, fields[key])
                distributions[d.path] = d
    metrics = doc.get('metrics', list(METRIC_GROUPS))
    if not isinstance(metrics, list) or not metrics:
        raise top.error('metrics', f'must be a non-empty list of {", ".join(METRIC_GROUPS)}, '
                                   f'got {show(metrics)}')
    for i, m in enumerate(metrics):
        if m not in METRIC_GROUPS:
            raise top.error(f'metrics[{i}]', f'unknown metric group {show(m)} (known: '
                                             f'{", ".join(METRIC_GROUPS)})')
    # What fixes the rows (not the number of runs: run i is the same in a longer campaign;
    # not where the mission file lies: a clone elsewhere flies the same rows).
    normal = json.dumps({k: v for k, v in doc.items() if k not in ('runs', 'description')},
                        sort_keys=True, default=str) + repr(dataclasses.replace(mission,
                                                                                source=''))
    return Campaign(name=name, description=description, source=source, mission=mission,
                    runs=runs, seed=seed, duration=duration, distributions=distributions,
                    metrics=tuple(dict.fromkeys(metrics)),
                    fingerprint=hashlib.sha256(normal.encode()).hexdigest(),
                    document=copy.deepcopy(doc))


def _integer(raw, where, name, low, high) -> int:
    if not isinstance(raw, Integral) or isinstance(raw, bool) or not low <= raw <= high:
        raise where.error(name, f'must be an integer in [{low}, {high}], got {show(raw)}')
    return int(raw)


def _mission(raw, where: _Where, base: Path | None):
    from utm_auv_control.mission import MissionError, load_mission, parse_mission
    try:
        if isinstance(raw, dict):
            return parse_mission(raw, f'{where.source}: mission')
        if not isinstance(raw, str) or not raw:
            raise where.error('mission', 'must be a packaged mission name, a .yaml path or '
                                         f'a mission mapping, got {show(raw)}')
        if raw.endswith(('.yaml', '.yml')):
            path = Path(raw) if base is None or Path(raw).is_absolute() else base / raw
        else:
            path = MISSIONS / f'{raw}.yaml'
            if not path.is_file():
                known = ', '.join(sorted(p.stem for p in MISSIONS.glob('*.yaml')))
                raise where.error('mission', f'no packaged mission {show(raw)} (known: {known})')
        return load_mission(path)
    except MissionError as exc:
        raise where.error('mission', str(exc)) from exc


def hydro_group(name: str) -> str:
    """The group of a hydrodynamic derivative: 'control' (a fin derivative: dr, ds or db
    in the name after its force letter), 'added_mass' (ends in 'dot'), else 'damping'."""
    if any(f in name[1:] for f in ('dr', 'ds', 'db')):
        return 'control'
    return 'added_mass' if name.endswith('dot') else 'damping'


def _hydrodynamics(body, pw: _Where) -> dict:
    from utm_auv_sim.vehicle_model import load_vehicle
    names = tuple(load_vehicle().hydro)
    _mapping(body, pw, 'hydrodynamics', ('groups', 'coefficients'))
    hw = pw.child('hydrodynamics')
    out = {}
    groups = body.get('groups') or {}
    _mapping(groups, hw, 'groups', HYDRO_GROUPS)
    for key, raw in groups.items():
        d = parse_distribution(raw, hw.child('groups'), key, SCALE)
        out[d.path] = d
    coefficients = body.get('coefficients') or {}
    _mapping(coefficients, hw, 'coefficients', names)
    for key, raw in coefficients.items():
        d = parse_distribution(raw, hw.child('coefficients'), key, SCALE)
        out[d.path] = d
    return out


def controller_specs(loop: str) -> dict:
    """ROS name -> Param of every parameter of ``loop``'s runtime (the keys a campaign
    file gives a controller parameter under; ``Param.name`` is its core name)."""
    from utm_auv_control.loop_runtime import LOOPS as RUNTIMES
    return {spec.ros_name: spec for spec in RUNTIMES[loop].parameter_specs().values()}


def _controllers(body, pw: _Where) -> dict:
    _mapping(body, pw, 'controllers', LOOPS)
    cw = pw.child('controllers')
    out = {}
    for loop, params in body.items():
        specs = controller_specs(loop)
        lw = cw.child(loop)
        if isinstance(params, dict):
            bare = {spec.name: key for key, spec in specs.items() if key != spec.name}
            for key in params:
                if key in bare:
                    raise lw.error(key, f'needs its unit in the name: {bare[key]}')
        _mapping(params, cw, loop, tuple(specs))
        for key, raw in params.items():
            d = parse_distribution(raw, lw, key, Field('param', spec=specs[key]))
            out[d.path] = d
            _loop_accepts(loop, specs[key].name, d, lw)
    return out


def _loop_accepts(loop: str, name: str, d: Distribution, where: _Where) -> None:
    """Refuse a value the loop's runtime would refuse when a run builds it (a cross-check
    such as control_period against input_timeout): each bound or choice, the other
    parameters at the offline graph's values. ``name``: the core name."""
    import inspect
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.loop_runtime import LoopRuntime
    defaults = inspect.signature(OfflineGraph).parameters
    fixed = {k: defaults[k].default for k in ('input_timeout', 'frozen_timeout')}
    values = d.values if d.kind in ('constant', 'choice') else \
        tuple(v for v in (d.low, d.high, d.mean) if v is not None and math.isfinite(v))
    for value in values:
        try:
            LoopRuntime.for_loop(loop, {**fixed, name: value})
        except ValueError as exc:
            raise where.error(d.path.rsplit('.', 1)[1],
                              f'{value!r} is refused by the {loop} loop: {exc}') from exc


def campaign_yaml(campaign: Campaign) -> str:
    """The campaign's document as YAML (what an output folder keeps of it)."""
    return yaml.safe_dump(campaign.document, sort_keys=False)
