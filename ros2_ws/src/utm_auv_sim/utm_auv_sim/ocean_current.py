"""Ocean current for the vehicle model: constant, depth-dependent, or with a first-order
Gauss-Markov random part, as the tuple the model takes each step.

Output ``(Vc, beta_c, w_c)`` in the convention of ``vehicle_model`` (see
``NpsAuv2Model.generalized_forces``):
  * Vc     horizontal speed, m/s, >= 0;
  * beta_c direction the water flows TOWARDS, rad in [0, 2 pi), clockwise from north
           (pi/2: towards east; a "current from the west");
  * w_c    vertical component, m/s, along the BODY z axis (down), as the model uses it
           (w_rel = w - w_c); at small pitch and roll it is the downward water velocity.
In NED the horizontal water velocity is (Vc cos beta_c, Vc sin beta_c) (north, east);
the model rotates it into the body by yaw only (as MSS): u_c = Vc cos(beta_c - psi),
v_c = Vc sin(beta_c - psi). A vehicle with no thrust ends up drifting with it, i.e.
its NED position rate tends to (Vc cos beta_c, Vc sin beta_c).

Configuration (a plain dict, e.g. parsed YAML; ``enabled`` is required and explicit).
Every physical value carries its unit as the key of a one-entry mapping
(utm_auv_common/quantities.py); a bare number is refused with the accepted forms:

    enabled: true
    speed: {m_s: 0.3}       # mean speed at the surface (z = 0)
    direction: {deg: 90}    # or {rad: 1.5708}: towards, clockwise from north
    vertical: {m_s: 0.0}    # w_c (body z)
    profile:                # optional; default uniform (the same at every depth)
      type: linear          # speed(z) = speed + gradient * z, clipped at 0 (no reversal)
      gradient: {m_s_per_m: -0.002}
    # or
    profile:
      type: table           # linear interpolation, held beyond the ends; replaces `speed`
      depth: {m: [0, 20, 60]}          # strictly increasing
      speed: {m_s: [0.4, 0.3, 0.1]}
      direction: {deg: [90, 97, 115]}  # optional (else `direction`); or {rad: [..]};
                                       # interpolated the short way
    gauss_markov:           # optional random part, added to the mean of every depth
      enabled: true
      speed: {std: {m_s: 0.05}, tau: {s: 300}}
      direction: {std: {deg: 10}, tau: {s: 600}}     # std also {rad: ..}
      initial: stationary   # 'stationary' (x0 ~ N(0, std^2), default) or 'mean' (x0 = 0)

Inside, everything is SI (m/s, rad, s): ``OceanCurrentConfig`` holds the SI values, and
an ``OceanCurrent`` built from it directly runs exactly as one built from the file form.

A current is on exactly when configured: ``enabled: false`` together with a non-zero
speed or vertical, a profile or an enabled gauss_markov is an error, as are unknown keys
(``None`` or ``{'enabled': False}`` = no current).

Gauss-Markov: x' = -x / tau + w, w white, stationary std ``std``. It is advanced on the
plant's integer time base in fixed steps of ``step_ns`` with the exact discretisation
x_k+1 = phi x_k + std sqrt(1 - phi^2) n_k, phi = exp(-dt / tau), n_k ~ N(0, 1) (so the
stationary std is exactly ``std`` whatever the step). The value at time t depends only
on (seed, config, step_ns, t), not on how often ``at`` was called. A negative total
speed (mean + x < 0) is reported as the same water velocity: speed |.| towards
beta_c + pi. Speed and direction have their own random streams, derived from the one
seed: SeedSequence(seed, spawn_key=(crc32('ocean_current'), crc32('speed'|'direction'))).

No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral

import numpy as np

from utm_auv_common import quantities
from utm_auv_common.quantities import ANGLE, LENGTH, SPEED, TIME, Unit
from utm_auv_common.validation import DottedWhere

from .frames import wrap_2pi
from .sensor_errors import check_seed, make_rng

_TOP_KEYS = ('enabled', 'speed', 'direction', 'vertical', 'profile', 'gauss_markov')
_GM_KEYS = ('enabled', 'speed', 'direction', 'initial')
GRADIENT = {'m_s_per_m': Unit(1.0, '(m/s)/m')}      # speed change per m of depth


class OceanCurrentConfigError(ValueError):
    """An invalid ocean current configuration; the message names the field."""


class _Where(DottedWhere):
    error_type = OceanCurrentConfigError


def _mapping(value, where) -> dict:
    if not isinstance(value, dict):
        raise OceanCurrentConfigError(f'{where} must be a mapping, got {value!r}')
    return value


def _unknown(spec: dict, allowed, where):
    unknown = sorted(set(spec) - set(allowed), key=str)
    if unknown:
        raise OceanCurrentConfigError(f'{where}: unknown key(s) {unknown}; allowed: '
                                      f'{", ".join(allowed)}')


@dataclass(frozen=True)
class GaussMarkovTerm:
    std: float          # stationary standard deviation
    tau: float          # time constant, s


@dataclass(frozen=True)
class OceanCurrentConfig:
    enabled: bool = False
    speed: float = 0.0
    direction: float = 0.0
    vertical: float = 0.0
    profile: str = 'uniform'            # 'uniform' | 'linear' | 'table'
    gradient: float = 0.0               # linear: (m/s)/m
    table_depth: tuple = ()
    table_speed: tuple = ()
    table_direction: tuple = ()         # unwrapped (continuous) angles, or () = `direction`
    gm_speed: GaussMarkovTerm | None = None
    gm_direction: GaussMarkovTerm | None = None
    gm_initial: str = 'stationary'

    @classmethod
    def from_dict(cls, spec: dict | None) -> 'OceanCurrentConfig':
        if spec is None:
            return cls()
        spec = _mapping(spec, 'ocean_current')
        _unknown(spec, _TOP_KEYS, 'ocean_current')
        if 'enabled' not in spec:
            raise OceanCurrentConfigError('ocean_current: enabled is required (true or false)')
        enabled = spec['enabled']
        if not isinstance(enabled, bool):
            raise OceanCurrentConfigError(
                f'ocean_current.enabled must be true or false, got {enabled!r}')
        top = _Where('ocean_current')
        speed = direction = vertical = 0.0
        if 'speed' in spec:
            speed = quantities.scalar(spec['speed'], top, 'speed', SPEED, low=0.0)
        if 'direction' in spec:
            direction = quantities.scalar(spec['direction'], top, 'direction', ANGLE)
        if 'vertical' in spec:
            vertical = quantities.scalar(spec['vertical'], top, 'vertical', SPEED)
        kw = dict(enabled=enabled, speed=speed, direction=direction, vertical=vertical)

        if 'profile' in spec:
            kw.update(_parse_profile(_mapping(spec['profile'], 'ocean_current.profile'),
                                     'speed' in spec, 'direction' in spec))
        gm_on = False
        if 'gauss_markov' in spec:
            gm = _parse_gm(_mapping(spec['gauss_markov'], 'ocean_current.gauss_markov'))
            gm_on = gm.pop('on')
            kw.update(gm)

        if not enabled:
            reasons = []
            if speed != 0.0:
                reasons.append(f'speed is {speed:g} m/s')
            if vertical != 0.0:
                reasons.append(f'vertical is {vertical:g} m/s')
            if kw.get('profile', 'uniform') != 'uniform':
                reasons.append(f'a {kw["profile"]} profile is given')
            if gm_on:
                reasons.append('gauss_markov is enabled')
            if reasons:
                raise OceanCurrentConfigError(
                    f'ocean_current: enabled is false but {" and ".join(reasons)}; set '
                    f'enabled: true to apply this current, or remove it')
        return cls(**kw)


def _parse_profile(p: dict, top_speed_given: bool, top_direction_given: bool) -> dict:
    where = 'ocean_current.profile'
    kind = p.get('type')
    if kind == 'uniform':
        _unknown(p, ('type',), where)
        return {'profile': 'uniform'}
    if kind == 'linear':
        _unknown(p, ('type', 'gradient'), where)
        if 'gradient' not in p:
            raise OceanCurrentConfigError(f'{where}: a linear profile needs gradient '
                                          f'({{m_s_per_m: <number>}})')
        return {'profile': 'linear',
                'gradient': quantities.scalar(p['gradient'], _Where(where), 'gradient', GRADIENT)}
    if kind == 'table':
        _unknown(p, ('type', 'depth', 'speed', 'direction'), where)
        if top_speed_given:
            raise OceanCurrentConfigError(
                f'{where}: a table profile gives the speed at each depth; remove '
                f'ocean_current.speed (ambiguous)')
        for key in ('depth', 'speed'):
            if key not in p:
                raise OceanCurrentConfigError(f'{where}: a table profile needs depth and speed')
        depth = quantities.series(p['depth'], _Where(where), 'depth', LENGTH)
        speed = quantities.series(p['speed'], _Where(where), 'speed', SPEED, low=0.0)
        if len(depth) < 1 or len(speed) != len(depth):
            raise OceanCurrentConfigError(
                f'{where}: depth and speed must be lists of the same length >= 1, got '
                f'{len(depth)} and {len(speed)}')
        if any(b <= a for a, b in zip(depth, depth[1:])):
            raise OceanCurrentConfigError(f'{where}.depth must be strictly increasing, '
                                          f'got {list(depth)}')
        direction = ()
        if 'direction' in p:
            if top_direction_given:
                raise OceanCurrentConfigError(
                    f'{where}: the table gives a direction at each depth; remove '
                    f'ocean_current.direction (ambiguous)')
            direction = quantities.series(p['direction'], _Where(where), 'direction', ANGLE)
            if len(direction) != len(depth):
                raise OceanCurrentConfigError(
                    f'{where}.direction must have one angle per depth ({len(depth)}), '
                    f'got {len(direction)}')
            direction = tuple(float(a) for a in np.unwrap(np.array(direction)))
        return {'profile': 'table', 'table_depth': depth, 'table_speed': speed,
                'table_direction': direction}
    raise OceanCurrentConfigError(f"{where}.type must be 'uniform', 'linear' or 'table', "
                                  f'got {kind!r}')


def _parse_gm(g: dict) -> dict:
    where = 'ocean_current.gauss_markov'
    _unknown(g, _GM_KEYS, where)
    if 'enabled' not in g:
        raise OceanCurrentConfigError(f'{where}: enabled is required (true or false)')
    on = g['enabled']
    if not isinstance(on, bool):
        raise OceanCurrentConfigError(f'{where}.enabled must be true or false, got {on!r}')
    terms = {}
    for name in ('speed', 'direction'):
        if name not in g:
            continue
        t = _mapping(g[name], f'{where}.{name}')
        _unknown(t, ('std', 'tau'), f'{where}.{name}')
        if 'std' not in t or 'tau' not in t:
            raise OceanCurrentConfigError(f'{where}.{name}: needs std and tau')
        at = _Where(f'{where}.{name}')
        units = SPEED if name == 'speed' else ANGLE
        terms[name] = GaussMarkovTerm(quantities.scalar(t['std'], at, 'std', units, low=0.0),
                                      quantities.scalar(t['tau'], at, 'tau', TIME, low=0.0,
                                                        low_open=True))
    initial = g.get('initial', 'stationary')
    if initial not in ('stationary', 'mean'):
        raise OceanCurrentConfigError(f"{where}.initial must be 'stationary' or 'mean', "
                                      f'got {initial!r}')
    if on and not terms:
        raise OceanCurrentConfigError(f'{where}: enabled but neither speed nor direction '
                                      f'is given')
    if not on:
        if any(t.std != 0.0 for t in terms.values()):
            raise OceanCurrentConfigError(
                f'{where}: enabled is false but a std is non-zero; set enabled: true or '
                f'remove it')
        return {'on': False}
    return {'on': True, 'gm_speed': terms.get('speed'), 'gm_direction': terms.get('direction'),
            'gm_initial': initial}


def current_ned(current: tuple) -> tuple:
    """(north, east) water velocity, m/s, of a (Vc, beta_c, w_c) tuple."""
    Vc, beta, _ = current
    return Vc * math.cos(beta), Vc * math.sin(beta)


class _GaussMarkov:
    def __init__(self, term: GaussMarkovTerm, rng: np.random.Generator, step_ns: int,
                 initial: str):
        self.std = term.std
        dt = step_ns * 1e-9
        self.phi = math.exp(-dt / term.tau)
        self.drive = term.std * math.sqrt(1.0 - self.phi * self.phi)
        self.rng = rng
        z0 = float(rng.standard_normal())      # drawn in both modes: same stream after it
        self.x = term.std * z0 if initial == 'stationary' else 0.0

    def advance(self, steps: int):
        if steps <= 0:
            return
        if steps == 1:      # the same variate as a batch of one (Generator: no caching)
            self.x = self.phi * self.x + self.drive * float(self.rng.standard_normal())
            return
        z = self.rng.standard_normal(steps)
        x, phi, drive = self.x, self.phi, self.drive
        for k in range(steps):
            x = phi * x + drive * float(z[k])
        self.x = x


class OceanCurrent:
    """``OceanCurrent(config, seed, step_ns).at(t_ns, depth) -> (Vc, beta_c, w_c)``.

    ``t_ns`` must be a multiple of ``step_ns`` and must not go back in time; ``depth`` is
    the NED z of the vehicle (m, positive down; negative values read as 0). Feed the
    plant before each step: ``plant.current = current.at(plant.time_ns, plant.state[Z])`` (vehicle_model.Z).
    """

    def __init__(self, config: dict | OceanCurrentConfig | None, seed: int, step_ns: int):
        if not isinstance(config, OceanCurrentConfig):
            config = OceanCurrentConfig.from_dict(config)
        self.config = config
        self.seed = check_seed(seed)
        if not isinstance(step_ns, Integral) or isinstance(step_ns, bool) or step_ns <= 0:
            raise ValueError(f'step_ns must be an integer > 0, got {step_ns!r}')
        self.step_ns = int(step_ns)
        self._t_ns = 0
        c = config
        on = c.enabled
        self._gm_speed = (_GaussMarkov(c.gm_speed, make_rng(seed, 'ocean_current', 'speed'),
                                       self.step_ns, c.gm_initial)
                          if on and c.gm_speed is not None else None)
        self._gm_dir = (_GaussMarkov(c.gm_direction,
                                     make_rng(seed, 'ocean_current', 'direction'),
                                     self.step_ns, c.gm_initial)
                        if on and c.gm_direction is not None else None)

    @property
    def enabled(self) -> bool:
        return self.config.enabled

    @property
    def constant(self) -> bool:
        """True when ``at`` gives the same current at every time and depth: disabled, or
        uniform without a Gauss-Markov part."""
        c = self.config
        return (not c.enabled
                or (c.profile == 'uniform' and self._gm_speed is None and self._gm_dir is None))

    def mean(self, depth: float) -> tuple:
        """(speed, direction) of the deterministic part at ``depth`` (direction unwrapped)."""
        c = self.config
        z = depth if depth > 0.0 else 0.0
        if c.profile == 'linear':
            s = c.speed + c.gradient * z
            return (s if s > 0.0 else 0.0), c.direction
        if c.profile == 'table':
            d = c.table_depth
            s = float(np.interp(z, d, c.table_speed))
            beta = (float(np.interp(z, d, c.table_direction)) if c.table_direction
                    else c.direction)
            return s, beta
        return c.speed, c.direction

    def random_state(self) -> tuple:
        """(speed deviation m/s, direction deviation rad) of the Gauss-Markov part now."""
        return (self._gm_speed.x if self._gm_speed else 0.0,
                self._gm_dir.x if self._gm_dir else 0.0)

    def at(self, t_ns: int, depth: float = 0.0) -> tuple:
        if type(t_ns) is not int and (not isinstance(t_ns, Integral) or isinstance(t_ns, bool)):
            raise TypeError(f'ocean current: t_ns must be integer nanoseconds, got {t_ns!r}')
        if t_ns % self.step_ns:
            raise ValueError(f'ocean current: t = {t_ns} ns is not a multiple of the step '
                             f'{self.step_ns} ns')
        if t_ns < self._t_ns:
            raise ValueError(f'ocean current: t = {t_ns} ns is before the last query '
                             f'({self._t_ns} ns); the random part only runs forwards')
        steps = (t_ns - self._t_ns) // self.step_ns
        self._t_ns = int(t_ns)
        if not self.config.enabled:
            return (0.0, 0.0, 0.0)
        if self._gm_speed:
            self._gm_speed.advance(steps)
        if self._gm_dir:
            self._gm_dir.advance(steps)
        speed, beta = self.mean(float(depth))
        ds, db = self.random_state()
        speed += ds
        beta += db
        if speed < 0.0:
            speed, beta = -speed, beta + math.pi
        return (speed, wrap_2pi(beta), self.config.vertical)
