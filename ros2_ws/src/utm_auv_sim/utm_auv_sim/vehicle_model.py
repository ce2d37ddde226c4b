"""NPS AUV II 6-DOF nonlinear vehicle model (Healey & Lienard 1993): its parameters.

The equations follow Fossen's MSS ``npsauv.m`` (newest revision, "mss_head"), written
out term by term so they can be read against the textbook, once, in ``model_kernel``
(compiled; this module loads and validates the vehicle file, folds the coefficients into
the kernel's parameter row and gives ``NpsAuv2Model``, one vehicle):

    M nu_dot = tau_hydro + tau_rigid_body + tau_fins + tau_prop + tau_crossflow + tau_restoring
    nu_dot  += [v_c r, -u_c r, 0, 0, 0, 0]          (current in the body frame)
    eta_dot  = J(eta) nu                             (NED position, zyx Euler angles)
    a_dot    = (a_cmd - sat(a)) / T                  (five first-order actuators)

Frames and conventions (marine, stated once here and in the vehicle YAML):
  * body frame x forward, y starboard, z down (FRD), origin at mid-length (CB);
  * earth frame NED: x north, y east, z = depth, positive DOWN;
  * Euler angles zyx: roll phi, pitch theta (positive nose UP), yaw psi (from north,
    positive clockwise seen from above).

State vector (17 floats, SI units):
  [u, v, w, p, q, r,  x, y, z,  phi, theta, psi,  d_r, d_s, d_bp, d_bs, n]
  velocities m/s and rad/s; NED position m; angles rad; fin angles rad; propeller
  shaft speed n in rad/s (MSS keeps rpm; 1500 rpm = 157.08 rad/s).
Command vector (5 floats): [d_r, d_s, d_bp, d_bs, n] (rad, rad, rad, rad, rad/s).

Two sign regressions of the newest MSS file are corrected by default (heave rigid-body
term and pitch gyroscopic term, see the vehicle YAML); ``mss_head_signs: true`` in the
YAML variant section reproduces that file exactly.

The sea surface (not in MSS, whose vehicle keeps its whole buoyancy above the water):
with its centre less than one hull radius R below the surface the hull is partly out
of the water, and its buoyancy is B f(z), f the submerged fraction of a circular
cross-section of radius R whose centre is at depth z (``submerged_fraction``: 1 for
z >= R, 1/2 at z = 0, 0 for z <= -R). The buoyancy keeps acting at the CB, whatever the
pitch (a slender hull near level trim), and the hydrodynamic derivatives stay those of
the deep vehicle (no wave-making drag, no change of added mass). A neutrally buoyant
vehicle such as the NPS AUV II therefore floats with its top at the surface and the
pressure port a radius below it. ``sea_surface.enabled: false`` (``load_vehicle(...,
sea_surface=False)``) gives the MSS behaviour, as the reference tests use it.

No rclpy here: this module is the functional core used by the plant node, the batch
simulator and the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

# State indices.
U, V, W, P, Q, R, X, Y, Z, PHI, THETA, PSI, DR, DS, DBP, DBS, N = range(17)
STATE_SIZE = 17
COMMAND_SIZE = 5
ACTUATOR_SLICE = slice(12, 17)

from utm_auv_common.units import RPM_TO_RAD_S  # noqa: E402,F401
DEFAULT_VEHICLE_FILE = Path(__file__).resolve().parent / 'config' / 'nps_auv2.yaml'


def _kernel():
    """``model_kernel``, imported when first needed (a model built, a parameter row
    folded, a submerged fraction computed): importing numba and loading the compiled
    code take 1.5-2 s of CPU here, which reading a vehicle file (``load_vehicle``: a
    report's actuator limits, a campaign file's check) does not need."""
    from . import model_kernel
    return model_kernel

_HYDRO_NAMES = (
    'Xpp Xqq Xrr Xpr Xudot Xwq Xvp Xvr Xqds Xqdb2 Xrdr Xvv Xww Xvdr Xwds Xwdb2 Xdsds '
    'Xdrdr Xqdsn Xwdsn Xdsdsn '
    'Ypdot Yrdot Ypq Yqr Yvdot Yp Yr Yvq Ywp Ywr Yv Yvw Ydr '
    'Zqdot Zpp Zpr Zrr Zwdot Zq Zvp Zvr Zw Zvv Zds Zdb2 Zqn Zwn Zdsn '
    'Kpdot Krdot Kpq Kqr Kvdot Kp Kr Kvq Kwp Kwr Kv Kvw Kdb2 Kpn Kprop '
    'Mqdot Mpp Mpr Mrr Mwdot Muq Mvp Mvr Muw Mvv Mds Mdb2 Mqn Mwn Mdsn '
    'Npdot Nrdot Npq Nqr Nvdot Np Nr Nvq Nwp Nwr Nv Nvw Ndr Nprop'
).split()


class VehicleFileError(ValueError):
    """A vehicle file that is missing, unreadable or incomplete."""


@dataclass(frozen=True)
class VehicleParams:
    """Everything the model needs, in SI units; built from a vehicle YAML file."""

    name: str
    L: float
    g: float
    rho: float
    W: float
    B: float
    mass: float
    r_g: tuple
    r_b: tuple
    Ix: float
    Iy: float
    Iz: float
    Ixy: float
    Iyz: float
    Ixz: float
    hydro: dict
    Cdy: float
    Cdz: float
    Hx: float
    Bx: float
    strip_count: int
    crossflow_guard: float
    Cd0: float
    eta_coefficient: float
    Ct_coefficient: float
    prop_guard: float
    actuator_time_constant: float
    fin_limit: float          # rad
    propeller_limit: float    # rad/s
    mss_head_signs: bool
    crossflow_heave_sign: float
    sea_surface: bool = True      # buoyancy of the submerged part near the surface
    fin_rate_limit: float = 0.0   # rad/s, fin servo slew rate the plant applies (0: none)
    hull_radius: float = 0.265    # m, of the circular cross-section at the surface

    def replace(self, **changes) -> 'VehicleParams':
        fields = dict(self.__dict__)
        fields.update(changes)
        return VehicleParams(**fields)


# Section -> (name, unit suffix of its key or None for a dimensionless value or a
# switch): the key is name_unit, e.g. L_m. Dimensional constants carry their unit in the
# key; the bare name (L) is refused naming the key it needs.
_SECTION_KEYS = {
    'constants': (('L', 'm'), ('g', 'm_s2'), ('rho', 'kg_m3'), ('W', 'N'), ('B', 'N'),
                  ('mass', 'kg'), ('r_g', 'm'), ('r_b', 'm'), ('Ix', 'kg_m2'),
                  ('Iy', 'kg_m2'), ('Iz', 'kg_m2'), ('Ixy', 'kg_m2'), ('Iyz', 'kg_m2'),
                  ('Ixz', 'kg_m2')),
    'cross_flow_drag': (('Cdy', None), ('Cdz', None), ('Hx', 'm'), ('Bx', 'm'),
                        ('stations', None), ('guard', 'm_s')),
    'propulsion': (('Cd0', None), ('eta_coefficient', 'm_rad'), ('Ct_coefficient', 'per_m2'),
                   ('guard', 'm_s')),
    'actuators': (('time_constant', 's'), ('fin_limit', 'deg'), ('fin_rate_limit', 'deg_s'),
                  ('propeller_limit', 'rpm')),
    'sea_surface': (('enabled', None), ('hull_diameter', 'm')),
    'variant': (('mss_head_signs', None), ('crossflow_heave_sign', None)),
}
_TOP_KEYS = ('name', 'description', 'hydrodynamics') + tuple(_SECTION_KEYS)


def _key(name: str, unit: str | None) -> str:
    return f'{name}_{unit}' if unit else name


def _check_keys(section: dict, where: str, path) -> None:
    """Refuse a key without its unit (naming the key it needs) and unknown keys."""
    entries = _SECTION_KEYS[where]
    allowed = [_key(name, unit) for name, unit in entries]
    for key in section:
        if key in allowed:
            continue
        needs = [_key(name, unit) for name, unit in entries
                 if unit and isinstance(key, str) and key == name]
        if needs:
            raise VehicleFileError(f'{path}: {where}.{key}: needs its unit in the key: '
                                   f'{needs[0]}')
        raise VehicleFileError(f'{path}: {where}: unknown key {key!r} (allowed: '
                               f'{", ".join(allowed)})')


def _number(section: dict, key: str, where: str, path, positive=False) -> float:
    if key not in section:
        raise VehicleFileError(f'{path}: {where}.{key} is missing')
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleFileError(f'{path}: {where}.{key} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise VehicleFileError(f'{path}: {where}.{key} must be finite, got {value!r}')
    if positive and value <= 0.0:
        raise VehicleFileError(f'{path}: {where}.{key} must be > 0, got {value!r}')
    return value


def _vector3(section: dict, key: str, where: str, path) -> tuple:
    value = section.get(key)
    if (not isinstance(value, (list, tuple)) or len(value) != 3 or
            not all(isinstance(c, (int, float)) and not isinstance(c, bool) and
                    math.isfinite(c) for c in value)):
        raise VehicleFileError(f'{path}: {where}.{key} must be a list of 3 finite numbers')
    return tuple(float(c) for c in value)


def _section(doc: dict, key: str, path) -> dict:
    value = doc.get(key)
    if not isinstance(value, dict):
        raise VehicleFileError(f'{path}: section {key!r} is missing or not a mapping')
    return value


def load_vehicle(path: str | Path = DEFAULT_VEHICLE_FILE, **variant_overrides) -> VehicleParams:
    """Load and validate a vehicle YAML file; ``variant_overrides`` replace keys of
    its ``variant`` section (``mss_head_signs``, ``crossflow_heave_sign``) or
    ``actuator_time_constant``."""
    from utm_auv_common.bounded_yaml import DocumentError, load_file
    path = Path(path)
    try:     # a regular file within the file limits (size, nesting, nodes), not blocking
        doc = load_file(path, str(path), 'vehicle file')
    except DocumentError as exc:
        raise VehicleFileError(str(exc)) from exc
    if not isinstance(doc, dict):
        raise VehicleFileError(f'{path}: top level must be a mapping')
    unknown = sorted((k for k in doc if k not in _TOP_KEYS), key=str)
    if unknown:
        raise VehicleFileError(f'{path}: unknown section(s) {unknown} (allowed: '
                               f'{", ".join(_TOP_KEYS)})')
    c = _section(doc, 'constants', path)
    h = _section(doc, 'hydrodynamics', path)
    cf = _section(doc, 'cross_flow_drag', path)
    pr = _section(doc, 'propulsion', path)
    ac = _section(doc, 'actuators', path)
    var = doc.get('variant') or {}
    if not isinstance(var, dict):
        raise VehicleFileError(f'{path}: variant must be a mapping (mss_head_signs, '
                               f'crossflow_heave_sign), got {type(var).__name__}')
    var = dict(var)
    sf = _section(doc, 'sea_surface', path)
    for where, section in (('constants', c), ('cross_flow_drag', cf), ('propulsion', pr),
                           ('actuators', ac), ('sea_surface', sf), ('variant', var)):
        _check_keys(section, where, path)

    unknown = sorted(set(h) - set(_HYDRO_NAMES))
    if unknown:
        raise VehicleFileError(f'{path}: hydrodynamics has unknown coefficients {unknown}')
    hydro = {name: _number(h, name, 'hydrodynamics', path) for name in _HYDRO_NAMES}

    W = _number(c, 'W_N', 'constants', path, positive=True)
    g = _number(c, 'g_m_s2', 'constants', path, positive=True)
    mass = c.get('mass_kg')
    mass = W / g if mass is None else _number(c, 'mass_kg', 'constants', path, positive=True)
    strips = cf.get('stations', 11)
    if not isinstance(strips, int) or isinstance(strips, bool) or strips < 2:
        raise VehicleFileError(f'{path}: cross_flow_drag.stations must be an integer >= 2')

    fin_rate = variant_overrides.pop('fin_rate_limit', None)
    if fin_rate is None:
        fin_rate = math.radians(_number(ac, 'fin_rate_limit_deg_s', 'actuators', path)) \
            if ac.get('fin_rate_limit_deg_s') is not None else 0.0
    if isinstance(fin_rate, bool) or not isinstance(fin_rate, (int, float)) \
            or not math.isfinite(fin_rate) or fin_rate < 0.0:
        raise VehicleFileError(f'{path}: actuators.fin_rate_limit_deg_s must be a number '
                               f'>= 0 (0: no limit), got {fin_rate!r}')
    T = variant_overrides.pop('actuator_time_constant', None)
    if T is None:
        T = _number(ac, 'time_constant_s', 'actuators', path, positive=True)
    sea_surface = variant_overrides.pop('sea_surface', sf.get('enabled'))
    if not isinstance(sea_surface, bool):
        raise VehicleFileError(f'{path}: sea_surface.enabled must be true or false, got '
                               f'{sea_surface!r}')
    hull_radius = _number(sf, 'hull_diameter_m', 'sea_surface', path, positive=True) / 2.0
    for key, value in variant_overrides.items():
        if key not in ('mss_head_signs', 'crossflow_heave_sign'):
            raise TypeError(f'unknown model variant option {key!r}')
        var[key] = value
    heave_sign = var.get('crossflow_heave_sign', -1.0)
    if isinstance(heave_sign, bool) or heave_sign not in (-1, 1, -1.0, 1.0):
        raise VehicleFileError(f'{path}: variant.crossflow_heave_sign must be -1 or +1')

    return VehicleParams(
        name=str(doc.get('name', path.stem)),
        L=_number(c, 'L_m', 'constants', path, positive=True),
        g=g,
        rho=_number(c, 'rho_kg_m3', 'constants', path, positive=True),
        W=W,
        B=_number(c, 'B_N', 'constants', path, positive=True),
        mass=mass,
        r_g=_vector3(c, 'r_g_m', 'constants', path),
        r_b=_vector3(c, 'r_b_m', 'constants', path),
        Ix=_number(c, 'Ix_kg_m2', 'constants', path, positive=True),
        Iy=_number(c, 'Iy_kg_m2', 'constants', path, positive=True),
        Iz=_number(c, 'Iz_kg_m2', 'constants', path, positive=True),
        Ixy=_number(c, 'Ixy_kg_m2', 'constants', path),
        Iyz=_number(c, 'Iyz_kg_m2', 'constants', path),
        Ixz=_number(c, 'Ixz_kg_m2', 'constants', path),
        hydro=hydro,
        Cdy=_number(cf, 'Cdy', 'cross_flow_drag', path),
        Cdz=_number(cf, 'Cdz', 'cross_flow_drag', path),
        Hx=_number(cf, 'Hx_m', 'cross_flow_drag', path),
        Bx=_number(cf, 'Bx_m', 'cross_flow_drag', path),
        strip_count=strips,
        crossflow_guard=_number(cf, 'guard_m_s', 'cross_flow_drag', path, positive=True),
        Cd0=_number(pr, 'Cd0', 'propulsion', path),
        eta_coefficient=_number(pr, 'eta_coefficient_m_rad', 'propulsion', path,
                                positive=True),
        Ct_coefficient=_number(pr, 'Ct_coefficient_per_m2', 'propulsion', path),
        prop_guard=_number(pr, 'guard_m_s', 'propulsion', path, positive=True),
        actuator_time_constant=float(T),
        fin_limit=math.radians(_number(ac, 'fin_limit_deg', 'actuators', path, positive=True)),
        propeller_limit=_number(ac, 'propeller_limit_rpm', 'actuators', path,
                                positive=True) * RPM_TO_RAD_S,
        mss_head_signs=bool(var.get('mss_head_signs', False)),
        crossflow_heave_sign=float(heave_sign),
        sea_surface=sea_surface,
        hull_radius=hull_radius,
        fin_rate_limit=float(fin_rate),
    )


def submerged_fraction(depth, radius):
    """The fraction (0 ... 1) of a circle of ``radius`` (m) under the water when its
    centre is at ``depth`` (m, positive down): ``model_kernel.submerged_fraction``, the
    function the model uses, for floats or numpy arrays of depths."""
    return np.vectorize(_kernel().submerged_fraction, otypes=[float])(depth, radius)


def mass_matrix(p: VehicleParams) -> np.ndarray:
    """M = M_RB + M_A (6x6), MSS head lines 159-175."""
    L = p.L
    r3 = 0.5 * p.rho * L ** 3
    h = p.hydro
    xg, yg, zg = p.r_g
    m = p.mass
    S = np.array([[0.0, -zg, yg], [zg, 0.0, -xg], [-yg, xg, 0.0]])
    Ig = np.array([[p.Ix, -p.Ixy, -p.Ixz],
                   [-p.Ixy, p.Iy, -p.Iyz],
                   [-p.Ixz, -p.Iyz, p.Iz]])
    MRB = np.block([[m * np.eye(3), -m * S], [m * S, Ig]])
    A = np.array([
        [h['Xudot'], 0, 0, 0, 0, 0],
        [0, h['Yvdot'], 0, h['Ypdot'], 0, h['Yrdot']],
        [0, 0, h['Zwdot'], 0, h['Zqdot'], 0],
        [0, h['Kvdot'], 0, h['Kpdot'], 0, h['Krdot']],
        [0, 0, h['Mwdot'], 0, h['Mqdot'], 0],
        [0, h['Nvdot'], 0, h['Npdot'], 0, h['Nrdot']],
    ], dtype=float)
    T = np.diag([1.0, 1.0, 1.0, L, L, L])
    MA = -r3 * T @ A @ T
    return MRB + MA


# The terms of tau, equation by equation (names: see ``dimensional_coefficients``, which
# returns them in this order; ``model_kernel._rhs`` unpacks them in this order).
_X_TERMS = ('Xvv Xww Xvr Xwq Xvp Xqq Xrr Xpq Xpr Xpp Xrdr Xqds Xqdb2 Xvdr Xwds Xwdb2 '
            'Xdsds Xdrdr Xqdsn Xwdsn Xdsdsn Xprop Xst').split()
_Y_TERMS = 'Yv Yvw Ydr Yp Yr Yvq Ywp Ywr Ypq Yqr Ypp Yrr Yctsp'.split()
_Z_TERMS = 'Zw Zvv Zds Zdb2 Zq Zvp Zvr Zpp Zpr Zrr Zqr Zqq Zqn Zwn Zdsn Zcf Zctcp'.split()
_K_TERMS = 'Kv Kvw Kdb2 Kprop Kp Kr Kvq Kwp Kwr Kpq Kqr Kpr Krr Kqq Kvp Kq Kpn Kctcp Kctsp'.split()
_M_TERMS = 'Muw Mvv Mds Mdb2 Muq Mvp Mvr Mpp Mpr Mrr Mqr Mpq Mwq Mqn Mwn Mdsn Mst Mctcp'.split()
_N_TERMS = 'Nv Nvw Ndr Nprop Np Nr Nvq Nwp Nwr Npq Nqr Npp Nqq Npr Nwq Nvr Nctsp Nst'.split()
TERM_NAMES = _X_TERMS + _Y_TERMS + _Z_TERMS + _K_TERMS + _M_TERMS + _N_TERMS


def dimensional_coefficients(p: VehicleParams) -> dict:
    """The dimensional coefficient of every term of tau, one float per term.

    A term is coefficient * monomial; the monomial is written with relative velocities
    (u v w below are u_r v_r w_r, the velocities relative to the water) and with the
    fins delta_r, delta_s and delta_b = delta_bp + delta_bs, eps (propeller-induced
    fin effectiveness), Xprop = |eta| eta - 1, and the restoring angles st = sin theta,
    ctsp = cos theta sin phi, ctcp = cos theta cos phi. Each coefficient is named after
    the textbook derivative it carries (Healey & Lienard / MSS names) and is the prime
    value times its scale factor r2..r5, with the rigid-body and inertia term of the same
    monomial (M_RB Coriolis part) folded in. Names without a textbook derivative are the
    pure rigid-body, inertia or restoring terms of that monomial (e.g. Xpq = -m yg,
    Kq = m yg, Xst = -(W - B)). The cross-flow forces enter as -Cy, Zcf*Cz, -Cm, -Cn.

    Both variant switches live here: ``mss_head_signs`` flips the heave rigid-body
    Coriolis term (in Zq, Zvp, Zpp, Zpr, Zqr, Zqq) and the pitch gyroscopic term (in
    Mpr); ``crossflow_heave_sign`` is Zcf.
    """
    h = p.hydro
    L = p.L
    r2 = 0.5 * p.rho * L ** 2
    r3 = 0.5 * p.rho * L ** 3
    r4 = 0.5 * p.rho * L ** 4
    r5 = 0.5 * p.rho * L ** 5
    m = p.mass
    m_nd = m / r3                       # m' (prime mass) as in the MSS surge equation
    xg, yg, zg = p.r_g
    Ix, Iy, Iz, Ixy, Iyz, Ixz = p.Ix, p.Iy, p.Iz, p.Ixy, p.Iyz, p.Ixz
    # Heave: Newton-Euler -m (v p - u q + xg p r + yg q r - zg (p^2 + q^2)); mss_head +m.
    sz = 1.0 if p.mss_head_signs else -1.0
    # Pitch: Newton-Euler +(Iz - Ix) p r; mss_head -(Iz - Ix) p r.
    sm = -1.0 if p.mss_head_signs else 1.0
    # Restoring: W - B, and the moment arms of weight and buoyancy r_g W - r_b B.
    WmB = p.W - p.B
    xW, yW, zW = (p.r_g[i] * p.W - p.r_b[i] * p.B for i in range(3))
    c = {
        # Surge X. Rigid body: m (v r - w q + xg (q^2 + r^2) - yg p q - zg p r).
        'Xvv': r2 * h['Xvv'], 'Xww': r2 * h['Xww'],
        'Xvr': r3 * (m_nd + h['Xvr']), 'Xwq': r3 * (h['Xwq'] - m_nd), 'Xvp': r3 * h['Xvp'],
        'Xqq': r4 * (m_nd * xg / L + h['Xqq']), 'Xrr': r4 * (m_nd * xg / L + h['Xrr']),
        'Xpq': -r4 * m_nd * yg / L, 'Xpr': r4 * (h['Xpr'] - m_nd * zg / L),
        'Xpp': r4 * h['Xpp'],
        'Xrdr': r3 * h['Xrdr'], 'Xqds': r3 * h['Xqds'], 'Xqdb2': r3 * h['Xqdb2'],
        'Xvdr': r2 * h['Xvdr'], 'Xwds': r2 * h['Xwds'], 'Xwdb2': r2 * h['Xwdb2'],
        'Xdsds': r2 * h['Xdsds'], 'Xdrdr': r2 * h['Xdrdr'],
        'Xqdsn': r3 * h['Xqdsn'], 'Xwdsn': r2 * h['Xwdsn'], 'Xdsdsn': r2 * h['Xdsdsn'],
        'Xprop': r2 * p.Cd0,                               # r2 u^2 Cd0 (|eta| eta - 1)
        'Xst': -WmB,                                       # -(W - B) sin theta
        # Sway Y. Rigid body: -m (u r - w p + xg p q - yg (p^2 + r^2) + zg q r).
        'Yv': r2 * h['Yv'], 'Yvw': r2 * h['Yvw'], 'Ydr': r2 * h['Ydr'],
        'Yp': r3 * h['Yp'], 'Yr': r3 * h['Yr'] - m, 'Yvq': r3 * h['Yvq'],
        'Ywp': r3 * h['Ywp'] + m, 'Ywr': r3 * h['Ywr'],
        'Ypq': r4 * h['Ypq'] - m * xg, 'Yqr': r4 * h['Yqr'] - m * zg,
        'Ypp': m * yg, 'Yrr': m * yg,
        'Yctsp': WmB,                                      # (W - B) cos theta sin phi
        # Heave Z. Rigid body: sz m (v p - u q + xg p r + yg q r - zg (p^2 + q^2)).
        'Zw': r2 * h['Zw'], 'Zvv': r2 * h['Zvv'], 'Zds': r2 * h['Zds'],
        'Zdb2': r2 * h['Zdb2'],
        'Zq': r3 * h['Zq'] - sz * m, 'Zvp': r3 * h['Zvp'] + sz * m, 'Zvr': r3 * h['Zvr'],
        'Zpp': r4 * h['Zpp'] - sz * m * zg, 'Zpr': r4 * h['Zpr'] + sz * m * xg,
        'Zrr': r4 * h['Zrr'], 'Zqr': sz * m * yg, 'Zqq': -sz * m * zg,
        'Zqn': r3 * h['Zqn'], 'Zwn': r2 * h['Zwn'], 'Zdsn': r2 * h['Zdsn'],
        'Zcf': p.crossflow_heave_sign,                     # sign of the cross-flow Cz
        'Zctcp': WmB,                                      # (W - B) cos theta cos phi
        # Roll K. Rigid body: (Iy - Iz) q r - Ixy p r - Iyz (r^2 - q^2) + Ixz p q
        #                     - m (yg (v p - u q) - zg (u r - w p)).
        'Kv': r3 * h['Kv'], 'Kvw': r3 * h['Kvw'], 'Kdb2': r3 * h['Kdb2'],
        'Kprop': r3 * h['Kprop'],
        'Kp': r4 * h['Kp'], 'Kr': r4 * h['Kr'] + m * zg, 'Kvq': r4 * h['Kvq'],
        'Kwp': r4 * h['Kwp'] - m * zg, 'Kwr': r4 * h['Kwr'],
        'Kpq': r5 * h['Kpq'] + Ixz, 'Kqr': r5 * h['Kqr'] + (Iy - Iz),
        'Kpr': -Ixy, 'Krr': -Iyz, 'Kqq': Iyz, 'Kvp': -m * yg, 'Kq': m * yg,
        'Kpn': r4 * h['Kpn'],
        'Kctcp': yW, 'Kctsp': -zW,                         # yW ct cp - zW ct sp
        # Pitch M. Rigid body: sm (Iz - Ix) p r + Ixy q r - Iyz p q - Ixz (p^2 - r^2)
        #                      + m (xg (v p - u q) - zg (w q - v r)).
        'Muw': r3 * h['Muw'], 'Mvv': r3 * h['Mvv'], 'Mds': r3 * h['Mds'],
        'Mdb2': r3 * h['Mdb2'],
        'Muq': r4 * h['Muq'] - m * xg, 'Mvp': r4 * h['Mvp'] + m * xg,
        'Mvr': r4 * h['Mvr'] + m * zg,
        'Mpp': r5 * h['Mpp'] - Ixz, 'Mpr': r5 * h['Mpr'] + sm * (Iz - Ix),
        'Mrr': r5 * h['Mrr'] + Ixz, 'Mqr': Ixy, 'Mpq': -Iyz, 'Mwq': -m * zg,
        'Mqn': r4 * h['Mqn'], 'Mwn': r3 * h['Mwn'], 'Mdsn': r3 * h['Mdsn'],
        'Mst': -zW, 'Mctcp': -xW,                          # -zW st - xW ct cp
        # Yaw N. Rigid body: (Ix - Iy) p q + Ixy (p^2 - q^2) + Iyz p r - Ixz q r
        #                    - m (xg (u r - w p) - yg (w q - v r)).
        'Nv': r3 * h['Nv'], 'Nvw': r3 * h['Nvw'], 'Ndr': r3 * h['Ndr'],
        'Nprop': r3 * h['Nprop'],
        'Np': r4 * h['Np'], 'Nr': r4 * h['Nr'] - m * xg, 'Nvq': r4 * h['Nvq'],
        'Nwp': r4 * h['Nwp'] + m * xg, 'Nwr': r4 * h['Nwr'],
        'Npq': r5 * h['Npq'] + (Ix - Iy), 'Nqr': r5 * h['Nqr'] - Ixz,
        'Npp': Ixy, 'Nqq': -Ixy, 'Npr': Iyz, 'Nwq': m * yg, 'Nvr': -m * yg,
        'Nctsp': xW, 'Nst': yW,                            # xW ct sp + yW st
    }
    if list(c) != TERM_NAMES:
        raise AssertionError('dimensional_coefficients out of step with TERM_NAMES')
    return {name: float(value) for name, value in c.items()}


def model_constants(p: VehicleParams) -> dict:
    """The non-hydrodynamic constants of the right-hand side, folded once."""
    L = float(p.L)
    n = p.strip_count
    dx = L / (n - 1)                    # strip width
    cf = 0.5 * p.rho * dx               # rho/2 times the strip width
    Ct1 = p.Ct_coefficient * L * L / 2.0
    # Strip stations from -L/2 to L/2 in n steps (linspace, not arange: MSS note), built
    # symmetric, +-(L/2 - k dx) and 0 for odd n, so fore and aft strips come in pairs.
    fore = tuple(L / 2 - k * dx for k in range(n // 2))
    stations = tuple(-x for x in fore) + ((0.0,) if n % 2 else ()) + fore[::-1]
    return {
        'stations': stations,
        'fore_stations': fore,          # x > 0; their aft partners are -x
        'centre_station': n % 2 == 1,   # a strip at x = 0
        'cf_y': float(cf * p.Cdy * p.Hx),   # rho/2 dx Cdy Hx
        'cf_z': float(cf * p.Cdz * p.Bx),   # rho/2 dx Cdz Bx
        'cf_guard': float(p.crossflow_guard),
        'prop_guard': float(p.prop_guard),
        'eta_coefficient': float(p.eta_coefficient),
        'Ct1': float(Ct1),              # Ct = Ct1 |eta| eta
        'Ct1_den': float(math.sqrt(Ct1 + 1.0) - 1.0 + p.prop_guard),
        'fin_limit': float(p.fin_limit),
        'propeller_limit': float(p.propeller_limit),
        'inv_T': 1.0 / float(p.actuator_time_constant),
    }


def kernel_parameters(p: VehicleParams) -> np.ndarray:
    """The parameter row of ``model_kernel`` for one vehicle: every coefficient of tau
    (``dimensional_coefficients``, TERM_NAMES order), the folded constants
    (``model_constants``), M^-1 and the fore strip stations, as float64."""
    coef = dimensional_coefficients(p)
    const = model_constants(p)
    fore = const['fore_stations']
    k = _kernel()
    row = np.zeros(k.row_length(len(fore)))
    row[:k.TERM_COUNT] = [coef[name] for name in TERM_NAMES]
    for offset, value in ((k.K_CF_Y, const['cf_y']), (k.K_CF_Z, const['cf_z']),
                          (k.K_CF_GUARD, const['cf_guard']),
                          (k.K_PROP_GUARD, const['prop_guard']),
                          (k.K_ETA, const['eta_coefficient']), (k.K_CT1, const['Ct1']),
                          (k.K_CT1_DEN, const['Ct1_den']),
                          (k.K_FIN_LIMIT, const['fin_limit']),
                          (k.K_PROP_LIMIT, const['propeller_limit']),
                          (k.K_INV_T, const['inv_T']),
                          (k.K_SURFACE, 1.0 if p.sea_surface else 0.0),
                          (k.K_HULL_RADIUS, p.hull_radius), (k.K_BUOYANCY, p.B),
                          (k.K_XB, p.r_b[0]), (k.K_YB, p.r_b[1]), (k.K_ZB, p.r_b[2]),
                          (k.K_CENTRE, 1.0 if const['centre_station'] else 0.0),
                          (k.K_N_FORE, len(fore))):
        row[offset] = value
    row[k.MINV:k.MINV + 36] = np.linalg.inv(mass_matrix(p)).ravel()
    row[k.FORE:] = fore
    return row


class NpsAuv2Model:
    """The 6-DOF model with its actuators; ``derivatives`` and ``rk4_step`` are the
    whole interface, the compiled ``model_kernel`` for one vehicle (states and commands
    as sequences of floats; lists back)."""

    def __init__(self, params: VehicleParams | None = None):
        self.params = params if params is not None else load_vehicle()
        p = self.params
        L = p.L
        self.r2 = 0.5 * p.rho * L ** 2
        self.r3 = 0.5 * p.rho * L ** 3
        self.r4 = 0.5 * p.rho * L ** 4
        self.r5 = 0.5 * p.rho * L ** 5
        self.M = mass_matrix(p)
        self.coefficients = dimensional_coefficients(p)
        self.kernel_row = kernel_parameters(p)
        self._kernel = _kernel()
        self._limits = (p.fin_limit,) * 4 + (p.propeller_limit,)

    # ------------------------------------------------------------------ helpers
    def saturate_command(self, cmd: Sequence[float]) -> tuple:
        """Clip a command to the actuator limits (fins +-20 deg, propeller +-1500 rpm)."""
        return tuple(min(max(c, -lim), lim) for c, lim in zip(cmd, self._limits))

    def initial_state(self, u=0.0, depth=0.0, heading=0.0, rpm=0.0, **kw) -> list:
        x = [0.0] * STATE_SIZE
        x[U] = u
        x[Z] = depth
        x[PSI] = heading
        x[N] = rpm * RPM_TO_RAD_S
        for key, value in kw.items():
            x[_STATE_NAMES.index(key)] = float(value)
        return x

    # -------------------------------------------------------------- the model
    def generalized_forces(self, x: Sequence[float], current=(0.0, 0.0, 0.0)):
        """tau (6) acting on the vehicle for state x; also returns the body-frame current
        (u_c, v_c). ``current`` = (speed m/s, direction rad the current flows TOWARDS,
        clockwise from north, vertical component w_c m/s in the body z axis)."""
        f = self._kernel.generalized_forces(tuple(x), tuple(current), self.kernel_row)
        return f[:6], f[6], f[7]

    def derivatives(self, x: Sequence[float], cmd: Sequence[float],
                    current=(0.0, 0.0, 0.0)) -> list:
        """dx/dt for state x (17) and actuator command cmd (5)."""
        return list(self._kernel.derivatives(tuple(x), tuple(cmd), tuple(current),
                                             self.kernel_row))

    def rk4_step(self, x: Sequence[float], cmd: Sequence[float], h: float,
                 current=(0.0, 0.0, 0.0)) -> list:
        """One classical Runge-Kutta step of length h (s); the command and current are
        held constant over the step (zero-order hold)."""
        return list(self._kernel.rk4_step(tuple(x), tuple(cmd), h, tuple(current),
                                          self.kernel_row))


_STATE_NAMES = ('u v w p q r x y z phi theta psi delta_r delta_s delta_bp delta_bs n').split()
STATE_NAMES = _STATE_NAMES


def steady_speed(params: VehicleParams, n_rad_s: float) -> float:
    """Straight-run speed at shaft speed n: thrust = drag where eta = 1, u = 0.012 n."""
    return params.eta_coefficient * n_rad_s


def shaft_speed_for(params: VehicleParams, u: float) -> float:
    """Inverse of steady_speed: the shaft speed (rad/s) that holds surge speed u."""
    return u / params.eta_coefficient
