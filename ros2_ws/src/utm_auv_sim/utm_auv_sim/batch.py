"""N vehicles at once: the NPS AUV II model of ``vehicle_model`` vectorised with numpy.

No rclpy here. Same equations, same coefficients (``dimensional_coefficients``) and the
same conventions as the scalar ``NpsAuv2Model`` (see its module docstring for frames,
units and the 17-state / 5-command layout); the batch agrees with it to floating-point
reassociation (and an ulp or two in sin and cos, formed from tan of the half angle).

    model = BatchModel(load_vehicle())                          # one coefficient set
    model = BatchModel([p0, p1, ...])                           # one set per vehicle
    model = BatchModel(params, overrides={'Zw': zw_samples})    # Monte Carlo over Zw
    X = model.rk4_step(X, U, h)                                 # (N, 17), (N, 5)
    log = model.simulate(X0, U_or_fn, h, steps, log_every=10)

How the equations are vectorised. Every force/moment is a sum of coefficient times
monomial (``vehicle_model.dimensional_coefficients``), so

    tau = C phi(x)          C: (6, R) coefficients, phi: (R, N) regressor rows

where phi holds the factors (relative velocities, fins, eps, restoring angles, the
cross-flow integrals) and their products (``TERMS`` below names each term's monomial,
``PRODUCT_BLOCKS`` how the products are formed, a row times a block of rows per numpy
call). C phi is one matrix product for the coefficients shared by the whole batch; the
per-vehicle coefficients (Monte Carlo) are added elementwise. The cross-flow strips are
two more matrix products (strip velocities from [v w p q r], and three moments of the
strip drag, from which the four integrals follow).
Internally the states are kept as (17, N) so that each state is a contiguous row; the
public arrays are (N, 17). At N = 1 numpy's per-call overhead dominates: use the scalar
model for one vehicle.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from .vehicle_model import (COMMAND_SIZE, STATE_SIZE, TERM_NAMES, VehicleParams,
                            dimensional_coefficients, load_vehicle, mass_matrix,
                            model_constants, surface_restoring)

# Factors of the regressors: u v w are the velocities relative to the water, db is
# delta_bp + delta_bs, prop is |eta| eta - 1, st = sin(theta), ctsp = cos(theta)
# sin(phi), ctcp = cos(theta) cos(phi), Cy Cz Cm Cn the cross-flow strip integrals.
FACTORS = ('u', 'v', 'w', 'p', 'q', 'r', 'dr', 'ds', 'db', 'eps', 'prop',
           'st', 'ctsp', 'ctcp', 'Cy', 'Cz', 'Cm', 'Cn')

# The monomial each coefficient multiplies (same terms as NpsAuv2Model's equations).
TERMS = {
    # Surge.
    'Xvv': 'v v', 'Xww': 'w w', 'Xvr': 'v r', 'Xwq': 'w q', 'Xvp': 'v p',
    'Xqq': 'q q', 'Xrr': 'r r', 'Xpq': 'p q', 'Xpr': 'p r', 'Xpp': 'p p',
    'Xrdr': 'u r dr', 'Xqds': 'u q ds', 'Xqdb2': 'u q db',
    'Xvdr': 'u v dr', 'Xwds': 'u w ds', 'Xwdb2': 'u w db',
    'Xdsds': 'u u ds ds', 'Xdrdr': 'u u dr dr',
    'Xqdsn': 'eps u q ds', 'Xwdsn': 'eps u w ds', 'Xdsdsn': 'eps u u ds ds',
    'Xprop': 'u u prop', 'Xst': 'st',
    # Sway.
    'Yv': 'u v', 'Yvw': 'v w', 'Ydr': 'u u dr',
    'Yp': 'u p', 'Yr': 'u r', 'Yvq': 'v q', 'Ywp': 'w p', 'Ywr': 'w r',
    'Ypq': 'p q', 'Yqr': 'q r', 'Ypp': 'p p', 'Yrr': 'r r', 'Yctsp': 'ctsp',
    # Heave.
    'Zw': 'u w', 'Zvv': 'v v', 'Zds': 'u u ds', 'Zdb2': 'u u db',
    'Zq': 'u q', 'Zvp': 'v p', 'Zvr': 'v r',
    'Zpp': 'p p', 'Zpr': 'p r', 'Zrr': 'r r', 'Zqr': 'q r', 'Zqq': 'q q',
    'Zqn': 'eps u q', 'Zwn': 'eps u w', 'Zdsn': 'eps u u ds',
    'Zcf': 'Cz', 'Zctcp': 'ctcp',
    # Roll.
    'Kv': 'u v', 'Kvw': 'v w', 'Kdb2': 'u u db', 'Kprop': 'u u',
    'Kp': 'u p', 'Kr': 'u r', 'Kvq': 'v q', 'Kwp': 'w p', 'Kwr': 'w r',
    'Kpq': 'p q', 'Kqr': 'q r', 'Kpr': 'p r', 'Krr': 'r r', 'Kqq': 'q q',
    'Kvp': 'v p', 'Kq': 'u q', 'Kpn': 'eps u p', 'Kctcp': 'ctcp', 'Kctsp': 'ctsp',
    # Pitch.
    'Muw': 'u w', 'Mvv': 'v v', 'Mds': 'u u ds', 'Mdb2': 'u u db',
    'Muq': 'u q', 'Mvp': 'v p', 'Mvr': 'v r',
    'Mpp': 'p p', 'Mpr': 'p r', 'Mrr': 'r r', 'Mqr': 'q r', 'Mpq': 'p q', 'Mwq': 'w q',
    'Mqn': 'eps u q', 'Mwn': 'eps u w', 'Mdsn': 'eps u u ds',
    'Mst': 'st', 'Mctcp': 'ctcp',
    # Yaw.
    'Nv': 'u v', 'Nvw': 'v w', 'Ndr': 'u u dr', 'Nprop': 'u u',
    'Np': 'u p', 'Nr': 'u r', 'Nvq': 'v q', 'Nwp': 'w p', 'Nwr': 'w r',
    'Npq': 'p q', 'Nqr': 'q r', 'Npp': 'p p', 'Nqq': 'q q', 'Npr': 'p r',
    'Nwq': 'w q', 'Nvr': 'v r', 'Nctsp': 'ctsp', 'Nst': 'st',
}
# Terms with a fixed coefficient: the cross-flow drag opposes sway, pitch and yaw.
FIXED_TERMS = (('Y', -1.0, 'Cy'), ('M', -1.0, 'Cm'), ('N', -1.0, 'Cn'))
_EQUATIONS = 'XYZKMN'

if sorted(TERMS) != sorted(TERM_NAMES):
    raise ImportError('batch.TERMS out of step with vehicle_model.TERM_NAMES')


class BatchLog(NamedTuple):
    """Output of ``BatchModel.simulate``: t (M,), states (M, N, 17), final (N, 17)."""

    t: np.ndarray
    states: np.ndarray
    final: np.ndarray


# The products of the factors, as blocks: (factor, first source monomial, count) makes
# ``count`` rows, factor times each of the ``count`` consecutive rows from the source.
# One block is one vectorised multiply of a row into a block of rows.
# An optional fourth entry is a stride over the source rows (a strided view, no copy):
# only the fin and eps products the equations use are formed.
PRODUCT_BLOCKS = (
    ('u', 'u', 6),            # u u, u v, u w, u p, u q, u r
    ('v', 'v', 5),            # v v, v w, v p, v q, v r
    ('w', 'w', 4),            # w w, w p, w q, w r
    ('p', 'p', 3),            # p p, p q, p r
    ('q', 'q', 2),            # q q, q r
    ('r', 'r', 1),            # r r
    ('dr', 'u u', 6),         # u u dr, u v dr, ..., u r dr
    ('ds', 'u u', 3, 2),      # u u ds, u w ds, u q ds
    ('db', 'u u', 3, 2),      # u u db, u w db, u q db
    ('eps', 'u w', 3),        # eps u w, eps u p, eps u q
    ('eps', 'u u ds', 3),     # eps u u ds, eps u w ds, eps u q ds
    ('dr', 'u u dr', 1),      # u u dr dr
    ('ds', 'u u ds', 1),      # u u ds ds
    ('eps', 'u u ds ds', 1),  # eps u u ds ds
    ('prop', 'u u', 1),       # u u prop
)


def _regressor_plan(monomials):
    """Rows of the regressor array phi: the FACTORS, then the PRODUCT_BLOCKS. Returns
    (row of each monomial, [(first out row, factor row, first source row, count,
    source stride)], number of rows)."""
    index = {f: i for i, f in enumerate(FACTORS)}

    def key(mono):
        return tuple(sorted(mono.split(), key=index.__getitem__))

    rows = {(f,): i for i, f in enumerate(FACTORS)}
    names = list(rows)
    blocks = []
    for factor, source, count, *stride in PRODUCT_BLOCKS:
        step = stride[0] if stride else 1
        first_src = rows[key(source)]
        first_out = len(names)
        for i in range(count):
            product = key(' '.join(names[first_src + i * step] + (factor,)))
            if product in rows:
                raise ValueError(f'product block repeats {" ".join(product)}')
            rows[product] = len(names)
            names.append(product)
        blocks.append((first_out, index[factor], first_src, count, step))
    missing = [m for m in monomials if key(m) not in rows]
    if missing:
        raise ValueError(f'PRODUCT_BLOCKS do not form the monomials {missing}')
    return {mono: rows[key(mono)] for mono in monomials}, blocks, len(names)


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


class _Work:
    """Preallocated arrays for one batch size. Fresh numpy temporaries above ~128 kB
    come from new mmaps, and their page faults cost more than the arithmetic, so the
    large intermediates are written in place (``out=``) into these."""

    def __init__(self, n_rows: int, n_strips: int, products, limits, n: int):
        self.phi = phi = np.empty((n_rows, n))        # factors and regressors
        # (out, factor, source) views: phi[out] = phi[factor] * phi[source]
        self.products = [(phi[o:o + m], phi[f], phi[a:a + (m - 1) * st + 1:st])
                         for o, f, a, m, st in products]
        self.strips = np.empty((2, n_strips, n))      # strip velocities v_k, w_k
        self.sq = np.empty((2, n_strips, n))          # their squares
        self.den = np.empty((n_strips, n))
        self.moments = np.empty((3, n))               # sum D, sum D x, sum D x^2
        self.pair = np.empty((2, n))
        self.half = np.empty((3, n))                  # tan of half the Euler angles
        self.half2 = np.empty((3, n))
        self.trig = np.empty((2, 3, n))               # sin, cos of phi theta psi
        self.tau = np.empty((6, n))
        self.act = np.empty((COMMAND_SIZE, n))        # saturated actuator states
        self.hi = np.repeat(limits, n, axis=1) if limits.shape[1] == 1 else limits
        self.lo = -self.hi
        self.k = np.empty((4, STATE_SIZE, n))         # RK4 slopes
        self.stage = np.empty((STATE_SIZE, n))        # RK4 stage state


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
    (N, 6, 6)). One instance keeps work arrays per batch size and is not thread-safe.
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
        consts = [model_constants(p) for p in plist]
        self.coefficients = {name: _stack_or_share([c[name] for c in coefs])
                             for name in TERM_NAMES}
        k = {name: _stack_or_share([c[name] for c in consts])
             for name in consts[0] if 'station' not in name}
        # Cross-flow strips as two matrix products. Strip velocities
        #   [v + x r; w - x q] (2 n_s, N) = A @ [v; w; p; q; r]
        # and the moments of the strip drag D, [m0; m1; m2] = B @ D = sum D [1; x; x^2],
        # with the stations x of the vehicle file; the integrals are linear in them:
        #   Cy = sum D (v + x r) = v m0 + r m1,   Cn = sum D (v + x r) x = v m1 + r m2,
        #   Cz = sum D (w - x q) = w m0 - q m1,   Cm = sum D (w + x q) x = w m1 + q m2.
        # If L differs across the batch the stations are L xi (xi the stations for
        # L = 1), and L goes onto q, r and onto m1, m2 (L, L^2) instead.
        stations = np.array([c['stations'] for c in consts])       # (N, n_s)
        L = _stack_or_share([p.L for p in plist])
        if np.all(stations == stations[:1]):
            xs, self._L = stations[0], None
        else:
            unit = model_constants(plist[0].replace(L=1.0))['stations']   # xi, L = 1
            xs, self._L = np.array(unit), L
            self._L_rows = np.array([np.ones_like(L)] * 3 + [L, L])    # on v w p q r
        ns = len(xs)
        one, zero = np.ones(ns), np.zeros(ns)
        self._strip_A = np.block([
            [one[:, None], zero[:, None], zero[:, None], zero[:, None], xs[:, None]],
            [zero[:, None], one[:, None], zero[:, None], -xs[:, None], zero[:, None]]])
        self._strip_B = np.array([one, xs, xs * xs])
        self._n_strips = ns
        self._cf_y, self._cf_z, self._cf_guard = k['cf_y'], k['cf_z'], k['cf_guard']
        # D = cf_y (v_k^2 + cf_z / cf_y w_k^2) / U_cf: a shared cf_y goes into B.
        self._cf_ratio = None
        if isinstance(self._cf_y, float) and self._cf_y != 0.0:
            self._cf_ratio = self._cf_z / self._cf_y
            self._strip_B = self._cf_y * self._strip_B
        self._prop_guard, self._eta_coefficient = k['prop_guard'], k['eta_coefficient']
        self._Ct1, self._Ct1_den = k['Ct1'], k['Ct1_den']
        self._inv_T = k['inv_T']
        lim = np.array([np.broadcast_to(k['fin_limit'], len(plist))] * 4
                       + [np.broadcast_to(k['propeller_limit'], len(plist))])  # (5, N)
        if np.all(lim == lim[:, :1]):
            lim = lim[:, :1]
        self._limits = lim                                # (5, 1) or (5, N)

        # tau = C_shared phi + sum over per-vehicle terms of c_i phi_i.
        monomials = list(TERMS.values()) + [m for _, _, m in FIXED_TERMS]
        self._row, self._products, self._n_rows = _regressor_plan(monomials)
        C = np.zeros((6, self._n_rows))
        var_eq, var_row, var_values = [], [], []
        for name, mono in TERMS.items():
            eq, row, value = _EQUATIONS.index(name[0]), self._row[mono], self.coefficients[name]
            if isinstance(value, float):
                C[eq, row] += value
            else:
                var_eq.append(eq)
                var_row.append(row)
                var_values.append(value)
        for eq_name, value, mono in FIXED_TERMS:
            C[_EQUATIONS.index(eq_name), self._row[mono]] += value
        self._C = C
        self._var_rows = np.array(var_row, dtype=int)
        self._var_values = (np.array(var_values) if var_values
                            else np.zeros((0, len(plist))))   # (m, N)
        self._var_select = np.zeros((6, len(var_row)))
        self._var_select[var_eq, np.arange(len(var_row))] = 1.0

        # The sea surface (vehicle_model.surface_restoring), per vehicle: B f(z) - B,
        # applied where z < ``below``: the hull radius, or -inf where sea_surface is off.
        on = np.array([p.sea_surface for p in plist])
        self._surface = None
        if on.any():
            self._surface = (
                _stack_or_share([p.hull_radius if p.sea_surface else -np.inf
                                 for p in plist]),
                _stack_or_share([p.B for p in plist]),
                tuple(_stack_or_share([p.r_b[i] for p in plist]) for i in range(3)),
                _stack_or_share([p.hull_radius for p in plist]))

        M = np.array([mass_matrix(p) for p in plist])
        self.M = M[0] if np.all(M == M[:1]) else M
        self._Minv = np.linalg.inv(self.M)               # (6, 6) or (N, 6, 6)
        self._work = {}

    # ------------------------------------------------------------------ helpers
    def _size(self, X) -> int:
        n = X.shape[-1]
        if self.n is not None and n != self.n:
            raise ValueError(f'this batch has {self.n} vehicles, got {n}')
        return n

    def _buffers(self, n: int) -> '_Work':
        work = self._work.get(n)
        if work is None:
            work = self._work[n] = _Work(self._n_rows, self._n_strips, self._products,
                                         self._limits, n)
        return work

    @staticmethod
    def _columns(a, rows: int, n: int, what: str) -> np.ndarray:
        """(N, rows) or (rows,) user array -> contiguous (rows, N) float array (full
        width: numpy's broadcasting of a (rows, 1) column is its slow path)."""
        a = np.asarray(a, dtype=float)
        if a.shape == (rows,):
            return np.repeat(a[:, None], n, axis=1)
        if a.shape == (n, rows):
            return np.ascontiguousarray(a.T)
        raise ValueError(f'{what} must have shape ({rows},) or ({n}, {rows}), got {a.shape}')

    def _current(self, current, n):
        """(speed, direction, w_c) -> rows (V cos beta, V sin beta, w_c), or None."""
        if current is None:
            return None
        Vc, beta_c, w_c = self._columns(current, 3, n, 'current')
        return Vc * np.cos(beta_c), Vc * np.sin(beta_c), w_c

    # -------------------------------------------------------------- the model
    def _rhs(self, S: np.ndarray, Uc: np.ndarray, cur, out: np.ndarray) -> np.ndarray:
        """dS/dt into ``out`` (17, N) for states S (17, N), commands Uc (5, N) and the
        current as rows (V cos beta, V sin beta, w_c) (``_current``) or None."""
        n = S.shape[1]
        work = self._buffers(n)
        W = work.phi
        u, v, w, p, q, r = S[0], S[1], S[2], S[3], S[4], S[5]
        # The model sees the actuator states saturated (fins +-20 deg, +-1500 rpm).
        act = work.act
        np.maximum(S[12:17], work.lo, out=act)
        np.minimum(act, work.hi, out=act)
        nprop = act[4]
        # sin and cos of phi, theta, psi from t = tan(angle / 2): sin = 2 t / (1 + t^2),
        # cos = 1 - t^2 2 / (1 + t^2) (within an ulp or two of np.sin / np.cos, whose
        # float64 loops are scalar; numpy's tan is vectorised, one call for both).
        t, t2, trig = work.half, work.half2, work.trig
        np.multiply(S[9:12], 0.5, out=t)
        np.tan(t, out=t)
        np.multiply(t, t, out=t2)
        d = t2 + 1.0
        np.divide(2.0, d, out=d)                           # 2 / (1 + t^2)
        np.multiply(t, d, out=trig[0])
        np.multiply(t2, d, out=trig[1])
        np.subtract(1.0, trig[1], out=trig[1])
        (sphi, sth, spsi), (cphi, cth, cpsi) = trig

        # Current: horizontal part rotated into the body by yaw only (as MSS):
        # u_c = V cos(beta - psi), v_c = V sin(beta - psi), by the angle-difference rule.
        W[3:6] = S[3:6]                                    # p, q, r
        if cur is None:
            W[0:3] = S[0:3]
            u_c = v_c = None
        else:
            Vcb, Vsb, w_c = cur
            u_c = Vcb * cpsi + Vsb * spsi
            v_c = Vsb * cpsi - Vcb * spsi
            np.subtract(u, u_c, out=W[0])
            np.subtract(v, v_c, out=W[1])
            np.subtract(w, w_c, out=W[2])
        v_rel, w_rel = W[1], W[2]
        W[6:8] = act[0:2]                                  # dr, ds
        np.add(act[2], act[3], out=W[8])                   # db = dbp + dbs

        # Propulsion: advance ratio eta uses the ground-relative u (as MSS).
        u_eta = u + self._prop_guard
        eta = self._eta_coefficient * nprop / u_eta
        ae = np.abs(eta) * eta                             # |eta| eta
        np.subtract(ae, 1.0, out=W[10])                    # prop = |eta| eta - 1
        Ct1p = self._Ct1 * ae + 1.0                        # Ct + 1
        np.maximum(Ct1p, 0.0, out=Ct1p)                    # keep reverse thrust finite
        sign = np.sign(nprop)
        sign *= np.copysign(1.0, u_eta)                    # / sign(u), 0 counted as +
        eps = W[9]
        np.sqrt(Ct1p, out=eps)
        eps -= 1.0
        eps *= sign
        eps /= self._Ct1_den
        eps -= 1.0                                         # -1 + sign (sqrt(Ct+1) - 1) / den

        # Cross-flow drag, strip theory (MSS head, including its pitch integrand).
        G = work.strips                      # (2, n_s, N): v_k = v + x r, w_k = w - x q
        if self._L is None:
            np.matmul(self._strip_A, W[1:6], out=G.reshape(-1, n))
        else:
            np.matmul(self._strip_A, W[1:6] * self._L_rows, out=G.reshape(-1, n))
        sq = work.sq
        np.multiply(G, G, out=sq)
        den = work.den
        np.add(sq[0], sq[1], out=den)
        np.sqrt(den, out=den)
        den += self._cf_guard                              # U_cf + guard
        if self._cf_ratio is not None:                     # cf_y is in B
            sq[1] *= self._cf_ratio
        else:
            sq[0] *= self._cf_y
            sq[1] *= self._cf_z
        D = sq[0]
        D += sq[1]
        D /= den                                           # D = (cy v_k^2 + cz w_k^2) / U_cf
        mom = work.moments
        np.matmul(self._strip_B, D, out=mom)               # sum D [1; x; x^2]
        if self._L is not None:
            mom[1] *= self._L
            mom[2] *= self._L * self._L
        # [Cy, Cn] = v [m0, m1] + r [m1, m2];  [Cz, Cm] = w [m0, m1] + q [-m1, m2].
        pair = work.pair
        CyCn = W[14:18:3]
        np.multiply(v_rel, mom[0:2], out=CyCn)
        np.multiply(W[5], mom[1:3], out=pair)
        CyCn += pair
        np.multiply(w_rel, mom[0:2], out=W[15:17])
        np.multiply(W[4], mom[1:3], out=pair)
        W[15] -= pair[0]
        W[16] += pair[1]

        # Restoring angles.
        W[11] = sth
        np.multiply(cth, sphi, out=W[12])                  # ctsp
        np.multiply(cth, cphi, out=W[13])                  # ctcp

        # The regressors (products of the factors, lowest degree first); tau = C phi.
        multiply = np.multiply
        for o, f, a in work.products:
            multiply(f, a, out=o)
        tau = work.tau
        np.matmul(self._C, W, out=tau)
        if len(self._var_rows):
            tau += self._var_select @ (self._var_values * W[self._var_rows])
        if self._surface is not None:
            below, B, r_b, radius = self._surface
            z = S[8]
            shallow = z < below                        # the hull breaks the surface
            if shallow.any():
                d = surface_restoring(z, sth, W[12], W[13], B, r_b, radius)
                for i in range(6):
                    tau[i] += np.where(shallow, d[i], 0.0)

        # nu_dot = M^-1 tau, plus the current term [v_c r, -u_c r, 0, 0, 0, 0].
        if self._Minv.ndim == 2:
            np.matmul(self._Minv, tau, out=out[0:6])
        else:
            np.einsum('nij,jn->in', self._Minv, tau, out=out[0:6])
        if u_c is not None:
            out[0] += v_c * r
            out[1] -= u_c * r

        # Kinematics: NED position rate R_zyx nu_1 = R_z(psi) R_y(theta) R_x(phi) nu_1
        # (absolute velocity), one elementary rotation at a time; Euler rates T_zyx nu_2.
        vy = cphi * v - sphi * w
        vz = sphi * v + cphi * w
        ux = cth * u + sth * vz
        np.subtract(cpsi * ux, spsi * vy, out=out[6])
        np.add(spsi * ux, cpsi * vy, out=out[7])
        np.subtract(cth * vz, sth * u, out=out[8])
        sq_cr = sphi * q + cphi * r
        np.add(p, sq_cr * (sth / cth), out=out[9])
        np.subtract(cphi * q, sphi * r, out=out[10])
        np.divide(sq_cr, cth, out=out[11])

        # Actuators: first-order lag towards the command, from the saturated state.
        np.subtract(Uc, act, out=out[12:17])
        out[12:17] *= self._inv_T
        return out

    def _rk4(self, S, Uc, h, cur, out):
        """One RK4 step of S (17, N) into out (17, N); the same operations, in the same
        order, as NpsAuv2Model.rk4_step."""
        work = self._buffers(S.shape[1])
        k1, k2, k3, k4 = work.k
        stage = work.stage
        f = self._rhs
        hh = 0.5 * h
        f(S, Uc, cur, k1)
        np.multiply(k1, hh, out=stage)
        stage += S
        f(stage, Uc, cur, k2)
        np.multiply(k2, hh, out=stage)
        stage += S
        f(stage, Uc, cur, k3)
        np.multiply(k3, h, out=stage)
        stage += S
        f(stage, Uc, cur, k4)
        k2 += k3
        k2 *= 2.0
        k2 += k1
        k2 += k4
        k2 *= h / 6.0
        np.add(S, k2, out=out)                 # x + h/6 (k1 + 2 (k2 + k3) + k4)
        return out

    # ------------------------------------------------------------- public API
    def derivatives(self, X, U, current=None) -> np.ndarray:
        """dX/dt (N, 17) for states X (N, 17) and commands U (N, 5) or (5,).
        ``current``: (3,) or (N, 3) of (speed, direction towards, w_c) as in the
        scalar model, or None."""
        S = np.ascontiguousarray(np.asarray(X, dtype=float).T)
        n = self._size(S)
        Uc = self._columns(U, COMMAND_SIZE, n, 'command')
        out = self._rhs(S, Uc, self._current(current, n), np.empty_like(S))
        return np.ascontiguousarray(out.T)

    def rk4_step(self, X, U, h: float, current=None) -> np.ndarray:
        """One RK4 step of length h for every vehicle; X (N, 17) -> (N, 17)."""
        S = np.ascontiguousarray(np.asarray(X, dtype=float).T)
        if S.shape[0] != STATE_SIZE:
            raise ValueError(f'states must have shape (N, {STATE_SIZE}), got {np.shape(X)}')
        n = self._size(S)
        Uc = self._columns(U, COMMAND_SIZE, n, 'command')
        out = self._rk4(S, Uc, h, self._current(current, n), np.empty_like(S))
        return np.ascontiguousarray(out.T)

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
        S = np.ascontiguousarray(np.asarray(X0, dtype=float).T)
        if S.shape[0] != STATE_SIZE:
            raise ValueError(f'states must have shape (N, {STATE_SIZE}), got {np.shape(X0)}')
        if steps < 0 or log_every < 1:
            raise ValueError('steps must be >= 0 and log_every >= 1')
        n = self._size(S)
        cur = self._current(current, n)
        schedule = fixed = None
        if not callable(command):
            cmd = np.asarray(command, dtype=float)
            if cmd.ndim == 3:
                if cmd.shape[0] < steps:
                    raise ValueError(f'command schedule has {cmd.shape[0]} rows, need {steps}')
                schedule = cmd
            else:
                fixed = self._columns(cmd, COMMAND_SIZE, n, 'command')
        m = steps // log_every + 1
        states = np.empty((m, n, STATE_SIZE))
        t = np.arange(m) * (log_every * h)
        states[0] = S.T
        S, spare = S.copy(), np.empty_like(S)      # two state buffers, used in turn
        for i in range(steps):
            if fixed is not None:
                Uc = fixed
            elif schedule is not None:
                row = schedule[i][0] if schedule.shape[1] == 1 else schedule[i]
                Uc = self._columns(row, COMMAND_SIZE, n, 'command')
            else:
                view = S.T.view()
                view.flags.writeable = False
                Uc = self._columns(command(i * h, view), COMMAND_SIZE, n, 'command')
            S, spare = self._rk4(S, Uc, h, cur, spare), S
            if (i + 1) % log_every == 0:
                states[(i + 1) // log_every] = S.T
        return BatchLog(t, states, np.ascontiguousarray(S.T))
