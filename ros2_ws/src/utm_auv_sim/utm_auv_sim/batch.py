"""N vehicles at once: the NPS AUV II model of ``vehicle_model`` for a batch.

No rclpy here. The equations are those of ``model_kernel`` (their one copy), the same
compiled right-hand side and RK4 step the scalar ``NpsAuv2Model`` uses, run for every
vehicle of the batch in parallel (numba ``prange``), so each vehicle follows exactly the
trajectory the scalar model gives it (bit for bit). Frames, units and the 17-state /
5-command layout: see ``vehicle_model``.

    model = BatchModel(load_vehicle())                          # one coefficient set
    model = BatchModel([p0, p1, ...])                           # one set per vehicle
    model = BatchModel(params, overrides={'Zw': zw_samples})    # Monte Carlo over Zw
    X = model.rk4_step(X, U, h)                                 # (N, 17), (N, 5)
    log = model.simulate(X0, U_or_fn, h, steps, log_every=10)

Each vehicle's coefficients are one parameter row (``vehicle_model.kernel_parameters``):
one row shared by the whole batch, or one per vehicle. ``simulate`` with held commands or
a schedule runs its whole loop in compiled code; with a command function it steps from
Python once per step.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from . import model_kernel
from .vehicle_model import (COMMAND_SIZE, STATE_SIZE, TERM_NAMES, VehicleParams,
                            dimensional_coefficients, kernel_parameters, load_vehicle,
                            mass_matrix)


class BatchLog(NamedTuple):
    """Output of ``BatchModel.simulate``: t (M,), states (M, N, 17), final (N, 17)."""

    t: np.ndarray
    states: np.ndarray
    final: np.ndarray


def _stack_or_share(values):
    """One float if every vehicle has the same value, else a float array (N,)."""
    arr = np.asarray(values, dtype=float)
    return float(arr[0]) if np.all(arr == arr[0]) else arr


def _with_overrides(base: VehicleParams, changes: dict) -> VehicleParams:
    """base with some hydrodynamic coefficients and/or fields replaced (one vehicle)."""
    hydro = dict(base.hydro)
    fields = {}
    for key, value in changes.items():
        if key in hydro:
            hydro[key] = float(value)
        elif key in ('strip_count', 'name', 'hydro'):
            raise ValueError(f'{key!r} cannot vary across a batch')
        elif key in base.__dict__:
            old = base.__dict__[key]
            if isinstance(old, bool):
                fields[key] = bool(value)
            elif isinstance(old, tuple):
                fields[key] = tuple(float(c) for c in value)
            else:
                fields[key] = float(value)
        else:
            raise KeyError(f'unknown vehicle parameter or coefficient {key!r}')
    return base.replace(hydro=hydro, **fields)


class BatchModel:
    """N vehicles integrated together; per-vehicle hydrodynamic coefficients allowed.

    ``params``: one VehicleParams (shared by every vehicle; then any N works) or a
    sequence of N of them. ``overrides``: {name: array of N values} for hydrodynamic
    coefficients (``'Zw'``) or VehicleParams fields (``'mass'``, ``'B'``, ``'r_g'``
    as (N, 3), ``'mss_head_signs'``, ``'crossflow_heave_sign'``, ...), applied on top of
    ``params``. The strip count must be the same for the whole batch.

    Attributes: ``n`` (the batch size, None when one parameter set serves any N),
    ``params`` (the per-vehicle VehicleParams), ``coefficients`` (each term's
    dimensional coefficient: a float when shared, else an (N,) array), ``M`` ((6, 6) or
    (N, 6, 6)).
    """

    def __init__(self, params: VehicleParams | Sequence[VehicleParams] | None = None,
                 overrides: dict | None = None):
        if params is None:
            params = load_vehicle()
        if isinstance(params, VehicleParams):
            plist = [params]
        else:
            plist = list(params)
            if not plist:
                raise ValueError('params must name at least one vehicle')
        if overrides:
            sizes = {len(v) for v in overrides.values()}
            if len(sizes) != 1:
                raise ValueError(f'override arrays differ in length: {sorted(sizes)}')
            n = sizes.pop()
            if len(plist) not in (1, n):
                raise ValueError(f'{len(plist)} parameter sets but {n} override values')
            if len(plist) == 1:
                plist = plist * n
            plist = [_with_overrides(p, {key: values[i] for key, values in overrides.items()})
                     for i, p in enumerate(plist)]
        if len({p.strip_count for p in plist}) != 1:
            raise ValueError('every vehicle of a batch needs the same cross_flow_drag.stations')
        self.params = plist
        # None: one coefficient set, any batch size; else the fixed batch size.
        self.n = len(plist) if len(plist) > 1 else None

        coefs = [dimensional_coefficients(p) for p in plist]
        self.coefficients = {name: _stack_or_share([c[name] for c in coefs])
                             for name in TERM_NAMES}
        rows = np.array([kernel_parameters(p) for p in plist])
        self._rows = rows[:1].copy() if np.all(rows == rows[:1]) else rows
        M = np.array([mass_matrix(p) for p in plist])
        self.M = M[0] if np.all(M == M[:1]) else M

    # ------------------------------------------------------------------ helpers
    def _states(self, X, what='states') -> np.ndarray:
        S = np.ascontiguousarray(X, dtype=float)
        if S.ndim != 2 or S.shape[1] != STATE_SIZE:
            raise ValueError(f'{what} must have shape (N, {STATE_SIZE}), got {np.shape(X)}')
        n = S.shape[0]
        if self.n is not None and n != self.n:
            raise ValueError(f'this batch has {self.n} vehicles, got {n}')
        return S

    @staticmethod
    def _rows_of(a, cols: int, n: int, what: str) -> np.ndarray:
        """(N, cols) or (cols,) user array -> contiguous (N, cols) float array."""
        a = np.asarray(a, dtype=float)
        if a.shape == (cols,):
            return np.ascontiguousarray(np.broadcast_to(a, (n, cols)))
        if a.shape == (n, cols):
            return np.ascontiguousarray(a)
        raise ValueError(f'{what} must have shape ({cols},) or ({n}, {cols}), got {a.shape}')

    def _current(self, current, n) -> np.ndarray:
        """(speed, direction, w_c): (1, 3) shared or (N, 3)."""
        if current is None:
            return np.zeros((1, 3))
        c = np.asarray(current, dtype=float)
        if c.shape == (3,):
            return c.reshape(1, 3).copy()
        return self._rows_of(c, 3, n, 'current')

    # ------------------------------------------------------------- public API
    def derivatives(self, X, U, current=None) -> np.ndarray:
        """dX/dt (N, 17) for states X (N, 17) and commands U (N, 5) or (5,).
        ``current``: (3,) or (N, 3) of (speed, direction towards, w_c) as in the
        scalar model, or None."""
        S = self._states(X)
        n = S.shape[0]
        out = np.empty_like(S)
        model_kernel.derivatives_batch(S, self._rows_of(U, COMMAND_SIZE, n, 'command'),
                                       self._current(current, n), self._rows, out)
        return out

    def rk4_step(self, X, U, h: float, current=None) -> np.ndarray:
        """One RK4 step of length h for every vehicle; X (N, 17) -> (N, 17)."""
        S = self._states(X)
        n = S.shape[0]
        out = np.empty_like(S)
        model_kernel.rk4_batch(S, self._rows_of(U, COMMAND_SIZE, n, 'command'), float(h),
                               self._current(current, n), self._rows, out)
        return out

    def simulate(self, X0, command, h: float, steps: int, log_every: int = 1,
                 current=None) -> BatchLog:
        """Integrate ``steps`` RK4 steps of length h from X0 (N, 17).

        ``command``: (5,) or (N, 5) held throughout; a schedule (steps, N, 5) or
        (steps, 1, 5), entry i held over step i; or a function ``command(t, X)`` of the
        time and the states (N, 17; a read-only view, valid during the call) returning
        (5,) or (N, 5), called once per step (zero-order hold). ``current`` as in
        ``rk4_step``, held throughout.

        The log holds every ``log_every``-th state from the initial one: t (M,),
        states (M, N, 17) with M = steps // log_every + 1, preallocated, so the cost
        is linear in simulated time; ``final`` is the state after the last step."""
        S = self._states(X0)
        if steps < 0 or log_every < 1:
            raise ValueError('steps must be >= 0 and log_every >= 1')
        n = S.shape[0]
        cur = self._current(current, n)
        m = steps // log_every + 1
        states = np.empty((m, n, STATE_SIZE))
        t = np.arange(m) * (log_every * h)
        h = float(h)
        if not callable(command):
            cmd = np.asarray(command, dtype=float)
            if cmd.ndim == 3:
                if cmd.shape[0] < steps:
                    raise ValueError(f'command schedule has {cmd.shape[0]} rows, need {steps}')
                if cmd.shape[1:] not in ((1, COMMAND_SIZE), (n, COMMAND_SIZE)):
                    raise ValueError(f'command schedule must have shape (steps, 1 or {n}, '
                                     f'{COMMAND_SIZE}), got {cmd.shape}')
                U = np.ascontiguousarray(np.broadcast_to(cmd[:max(steps, 1)],
                                                         (max(steps, 1), n, COMMAND_SIZE)))
                if steps == 1:            # a one-step schedule is one held command
                    U = U[:1]
            else:
                U = self._rows_of(cmd, COMMAND_SIZE, n, 'command')[None]
            final = model_kernel.simulate_batch(S, U, h, int(steps), int(log_every), cur,
                                                self._rows, states)
            return BatchLog(t, states, final)
        states[0] = S
        S, spare = S.copy(), np.empty_like(S)      # two state buffers, used in turn
        for i in range(steps):
            view = S.view()
            view.flags.writeable = False
            U = self._rows_of(command(i * h, view), COMMAND_SIZE, n, 'command')
            model_kernel.rk4_batch(S, U, h, cur, self._rows, spare)
            S, spare = spare, S
            if (i + 1) % log_every == 0:
                states[(i + 1) // log_every] = S
        return BatchLog(t, states, S.copy())
