"""NPS AUV II 6-DOF nonlinear vehicle model (Healey & Lienard 1993), plain Python.

The equations follow Fossen's MSS ``npsauv.m`` (newest revision, "mss_head"), written
out term by term so they can be read against the textbook:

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

No rclpy here: this module is the functional core used by the plant node, the batch
simulator and the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

# State indices.
U, V, W, P, Q, R, X, Y, Z, PHI, THETA, PSI, DR, DS, DBP, DBS, N = range(17)
STATE_SIZE = 17
COMMAND_SIZE = 5
ACTUATOR_SLICE = slice(12, 17)

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
DEFAULT_VEHICLE_FILE = Path(__file__).resolve().parent / 'config' / 'nps_auv2.yaml'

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

    def replace(self, **changes) -> 'VehicleParams':
        fields = dict(self.__dict__)
        fields.update(changes)
        return VehicleParams(**fields)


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
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise VehicleFileError(f'{path}: cannot read vehicle file ({exc.strerror})') from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise VehicleFileError(f'{path}: not valid YAML ({exc})') from exc
    if not isinstance(doc, dict):
        raise VehicleFileError(f'{path}: top level must be a mapping')
    c = _section(doc, 'constants', path)
    h = _section(doc, 'hydrodynamics', path)
    cf = _section(doc, 'cross_flow_drag', path)
    pr = _section(doc, 'propulsion', path)
    ac = _section(doc, 'actuators', path)
    var = dict(doc.get('variant') or {})

    unknown = sorted(set(h) - set(_HYDRO_NAMES))
    if unknown:
        raise VehicleFileError(f'{path}: hydrodynamics has unknown coefficients {unknown}')
    hydro = {name: _number(h, name, 'hydrodynamics', path) for name in _HYDRO_NAMES}

    W = _number(c, 'W', 'constants', path, positive=True)
    g = _number(c, 'g', 'constants', path, positive=True)
    mass = c.get('mass')
    mass = W / g if mass is None else _number(c, 'mass', 'constants', path, positive=True)
    strips = cf.get('stations', 11)
    if not isinstance(strips, int) or isinstance(strips, bool) or strips < 2:
        raise VehicleFileError(f'{path}: cross_flow_drag.stations must be an integer >= 2')

    T = variant_overrides.pop('actuator_time_constant', None)
    if T is None:
        T = _number(ac, 'time_constant', 'actuators', path, positive=True)
    for key, value in variant_overrides.items():
        if key not in ('mss_head_signs', 'crossflow_heave_sign'):
            raise TypeError(f'unknown model variant option {key!r}')
        var[key] = value
    heave_sign = float(var.get('crossflow_heave_sign', -1.0))
    if heave_sign not in (-1.0, 1.0):
        raise VehicleFileError(f'{path}: variant.crossflow_heave_sign must be -1 or +1')

    return VehicleParams(
        name=str(doc.get('name', path.stem)),
        L=_number(c, 'L', 'constants', path, positive=True),
        g=g,
        rho=_number(c, 'rho', 'constants', path, positive=True),
        W=W,
        B=_number(c, 'B', 'constants', path, positive=True),
        mass=mass,
        r_g=_vector3(c, 'r_g', 'constants', path),
        r_b=_vector3(c, 'r_b', 'constants', path),
        Ix=_number(c, 'Ix', 'constants', path, positive=True),
        Iy=_number(c, 'Iy', 'constants', path, positive=True),
        Iz=_number(c, 'Iz', 'constants', path, positive=True),
        Ixy=_number(c, 'Ixy', 'constants', path),
        Iyz=_number(c, 'Iyz', 'constants', path),
        Ixz=_number(c, 'Ixz', 'constants', path),
        hydro=hydro,
        Cdy=_number(cf, 'Cdy', 'cross_flow_drag', path),
        Cdz=_number(cf, 'Cdz', 'cross_flow_drag', path),
        Hx=_number(cf, 'Hx', 'cross_flow_drag', path),
        Bx=_number(cf, 'Bx', 'cross_flow_drag', path),
        strip_count=strips,
        crossflow_guard=_number(cf, 'guard', 'cross_flow_drag', path, positive=True),
        Cd0=_number(pr, 'Cd0', 'propulsion', path),
        eta_coefficient=_number(pr, 'eta_coefficient', 'propulsion', path, positive=True),
        Ct_coefficient=_number(pr, 'Ct_coefficient', 'propulsion', path),
        prop_guard=_number(pr, 'guard', 'propulsion', path, positive=True),
        actuator_time_constant=float(T),
        fin_limit=math.radians(_number(ac, 'fin_limit_deg', 'actuators', path, positive=True)),
        propeller_limit=_number(ac, 'propeller_limit_rpm', 'actuators', path,
                                positive=True) * RPM_TO_RAD_S,
        mss_head_signs=bool(var.get('mss_head_signs', False)),
        crossflow_heave_sign=heave_sign,
    )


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


class NpsAuv2Model:
    """The 6-DOF model with its actuators; ``derivatives`` and ``rk4_step`` are the
    whole interface. Pure Python scalars: at this size numpy's per-call overhead costs
    more than the arithmetic."""

    def __init__(self, params: VehicleParams | None = None):
        self.params = params if params is not None else load_vehicle()
        p = self.params
        L = p.L
        self.r2 = r2 = 0.5 * p.rho * L ** 2
        self.r3 = r3 = 0.5 * p.rho * L ** 3
        self.r4 = r4 = 0.5 * p.rho * L ** 4
        self.r5 = r5 = 0.5 * p.rho * L ** 5
        self.M = mass_matrix(p)
        Minv = np.linalg.inv(self.M)
        self._Minv = tuple(tuple(float(v) for v in row) for row in Minv)
        # Strip stations for the cross-flow integral: linspace, not arange (MSS note).
        n = p.strip_count
        self._stations = tuple(float(x) for x in np.linspace(-L / 2, L / 2, n))
        self._dx = L / (n - 1)
        # Dimensional coefficient for each term: scale factor times derivative.
        h = p.hydro
        k = {}
        for name, value in h.items():
            k[name] = value
        m_nd = p.mass / r3
        xg, yg, zg = p.r_g
        self._k = k
        self._m_nd = m_nd
        self._Ct1 = p.Ct_coefficient * L ** 2 / 2.0
        self._Ct1_den = math.sqrt(self._Ct1 + 1.0) - 1.0 + p.prop_guard
        self._restoring = (p.W - p.B,
                           p.r_g[0] * p.W - p.r_b[0] * p.B,
                           p.r_g[1] * p.W - p.r_b[1] * p.B,
                           p.r_g[2] * p.W - p.r_b[2] * p.B)
        self._inv_T = 1.0 / p.actuator_time_constant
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
        p = self.params
        k = self._k
        r2, r3, r4, r5 = self.r2, self.r3, self.r4, self.r5
        L = p.L
        mass = p.mass
        m_nd = self._m_nd
        xg, yg, zg = p.r_g
        Ix, Iy, Iz, Ixy, Iyz, Ixz = p.Ix, p.Iy, p.Iz, p.Ixy, p.Iyz, p.Ixz

        u, v, w, pp, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
        phi, theta, psi = x[9], x[10], x[11]
        fl = p.fin_limit
        dr = min(max(x[12], -fl), fl)
        ds = min(max(x[13], -fl), fl)
        dbp = min(max(x[14], -fl), fl)
        dbs = min(max(x[15], -fl), fl)
        nl = p.propeller_limit
        n = min(max(x[16], -nl), nl)
        db = dbp + dbs

        # Current: horizontal part rotated into the body by yaw only (as MSS).
        Vc, beta_c, w_c = current
        u_c = Vc * math.cos(beta_c - psi)
        v_c = Vc * math.sin(beta_c - psi)
        ur, vr, wr = u - u_c, v - v_c, w - w_c

        # Propulsion: advance ratio eta uses the ground-relative u (as MSS).
        up = u + p.prop_guard
        eta = p.eta_coefficient * n / up
        Xprop = p.Cd0 * (abs(eta) * eta - 1.0)
        Ct = p.Ct_coefficient * L * L * abs(eta) * eta / 2.0
        sgn_n = (n > 0) - (n < 0)
        sgn_u = (up > 0) - (up < 0) or 1
        # max(): the formula is only defined for Ct > -1 (reverse thrust is outside
        # the model's validity; keep it finite there).
        eps = -1.0 + sgn_n / sgn_u * (math.sqrt(max(Ct + 1.0, 0.0)) - 1.0) / self._Ct1_den

        # Cross-flow drag, strip theory (MSS head, including its pitch integrand).
        Cdy_Hx = p.Cdy * p.Hx
        Cdz_Bx = p.Cdz * p.Bx
        guard = p.crossflow_guard
        Cy = Cz = Cm = Cn = 0.0
        for xL in self._stations:
            vk = vr + xL * r
            wk = wr - xL * q
            Ucf = math.sqrt(vk * vk + wk * wk) + guard
            D = (Cdy_Hx * vk * vk + Cdz_Bx * wk * wk) / Ucf
            Cy += D * vk
            Cz += D * wk
            Cm += D * (wr + xL * q) * xL
            Cn += D * vk * xL
        cf = 0.5 * p.rho * self._dx
        Cy *= cf
        Cz *= cf
        Cm *= cf
        Cn *= cf

        # Restoring forces (W, B) in the body frame.
        st, ct = math.sin(theta), math.cos(theta)
        sp, cp = math.sin(phi), math.cos(phi)
        WmB, xW, yW, zW = self._restoring
        gX = -WmB * st
        gY = WmB * ct * sp
        gZ = WmB * ct * cp
        gK = yW * ct * cp - zW * ct * sp
        gM = -zW * st - xW * ct * cp
        gN = xW * ct * sp + yW * st

        uu = ur * ur
        # Surge.
        tX = (r2 * (k['Xvv'] * vr * vr + k['Xww'] * wr * wr)
              + r3 * ((m_nd + k['Xvr']) * vr * r + (k['Xwq'] - m_nd) * wr * q + k['Xvp'] * vr * pp)
              + r4 * ((m_nd * xg / L + k['Xqq']) * q * q + (m_nd * xg / L + k['Xrr']) * r * r
                      - m_nd * yg / L * pp * q + (k['Xpr'] - m_nd * zg / L) * pp * r
                      + k['Xpp'] * pp * pp)
              + r3 * (k['Xrdr'] * ur * r * dr + k['Xqds'] * ur * q * ds + k['Xqdb2'] * ur * q * db)
              + r2 * (k['Xvdr'] * ur * vr * dr + k['Xwds'] * ur * wr * ds
                      + k['Xwdb2'] * ur * wr * db + k['Xdsds'] * uu * ds * ds
                      + k['Xdrdr'] * uu * dr * dr)
              + eps * (r3 * k['Xqdsn'] * ur * q * ds + r2 * k['Xwdsn'] * ur * wr * ds
                       + r2 * k['Xdsdsn'] * uu * ds * ds)
              + r2 * uu * Xprop
              + gX)
        # Sway.
        tY = (r2 * (k['Yv'] * ur * vr + k['Yvw'] * vr * wr + k['Ydr'] * uu * dr)
              + r3 * (k['Yp'] * ur * pp + k['Yr'] * ur * r + k['Yvq'] * vr * q
                      + k['Ywp'] * wr * pp + k['Ywr'] * wr * r)
              + r4 * (k['Ypq'] * pp * q + k['Yqr'] * q * r)
              - mass * (ur * r - wr * pp + xg * pp * q - yg * (pp * pp + r * r) + zg * q * r)
              - Cy
              + gY)
        # Heave. Newton-Euler: -mass*(v p - u q + ...); mss_head has +mass*(...).
        z_rb = mass * (vr * pp - ur * q + xg * pp * r + yg * q * r - zg * (pp * pp + q * q))
        tZ = (r2 * (k['Zw'] * ur * wr + k['Zvv'] * vr * vr
                    + uu * (k['Zds'] * ds + k['Zdb2'] * db))
              + r3 * (k['Zq'] * ur * q + k['Zvp'] * vr * pp + k['Zvr'] * vr * r)
              + r4 * (k['Zpp'] * pp * pp + k['Zpr'] * pp * r + k['Zrr'] * r * r)
              + (z_rb if p.mss_head_signs else -z_rb)
              + eps * (r3 * k['Zqn'] * ur * q + r2 * (k['Zwn'] * ur * wr + k['Zdsn'] * uu * ds))
              + p.crossflow_heave_sign * Cz
              + gZ)
        # Roll.
        tK = (r3 * (k['Kv'] * ur * vr + k['Kvw'] * vr * wr + k['Kdb2'] * uu * db
                    + k['Kprop'] * uu)
              + r4 * (k['Kp'] * ur * pp + k['Kr'] * ur * r + k['Kvq'] * vr * q
                      + k['Kwp'] * wr * pp + k['Kwr'] * wr * r)
              + r5 * (k['Kpq'] * pp * q + k['Kqr'] * q * r)
              + (Iy - Iz) * q * r - Ixy * pp * r - Iyz * (r * r - q * q) + Ixz * pp * q
              - mass * (yg * (vr * pp - ur * q) - zg * (ur * r - wr * pp))
              + eps * r4 * k['Kpn'] * ur * pp
              + gK)
        # Pitch. Newton-Euler: +(Iz-Ix) p r; mss_head has -(Iz-Ix) p r.
        m_gyro = (Iz - Ix) * pp * r
        tM = (r3 * (k['Muw'] * ur * wr + k['Mvv'] * vr * vr
                    + uu * (k['Mds'] * ds + k['Mdb2'] * db))
              + r4 * (k['Muq'] * ur * q + k['Mvp'] * vr * pp + k['Mvr'] * vr * r)
              + r5 * (k['Mpp'] * pp * pp + k['Mpr'] * pp * r + k['Mrr'] * r * r)
              + (-m_gyro if p.mss_head_signs else m_gyro)
              + Ixy * q * r - Iyz * pp * q - Ixz * (pp * pp - r * r)
              + mass * (xg * (vr * pp - ur * q) - zg * (wr * q - vr * r))
              + eps * (r4 * k['Mqn'] * ur * q + r3 * (k['Mwn'] * wr * ur + k['Mdsn'] * uu * ds))
              - Cm
              + gM)
        # Yaw.
        tN = (r3 * (k['Nv'] * ur * vr + k['Nvw'] * vr * wr + k['Ndr'] * uu * dr
                    + k['Nprop'] * uu)
              + r4 * (k['Np'] * ur * pp + k['Nr'] * ur * r + k['Nvq'] * vr * q
                      + k['Nwp'] * wr * pp + k['Nwr'] * wr * r)
              + r5 * (k['Npq'] * pp * q + k['Nqr'] * q * r)
              + (Ix - Iy) * pp * q + (pp * pp - q * q) * Ixy + Iyz * pp * r - Ixz * q * r
              - mass * (xg * (ur * r - wr * pp) - yg * (wr * q - vr * r))
              - Cn
              + gN)
        return (tX, tY, tZ, tK, tM, tN), u_c, v_c

    def derivatives(self, x: Sequence[float], cmd: Sequence[float],
                    current=(0.0, 0.0, 0.0)) -> list:
        """dx/dt for state x (17) and actuator command cmd (5)."""
        tau, u_c, v_c = self.generalized_forces(x, current)
        Mi = self._Minv
        t0, t1, t2, t3, t4, t5 = tau
        nu_dot = [row[0] * t0 + row[1] * t1 + row[2] * t2 + row[3] * t3 + row[4] * t4
                  + row[5] * t5 for row in Mi]
        r = x[5]
        nu_dot[0] += v_c * r
        nu_dot[1] -= u_c * r

        # Kinematics: NED position rate R_zyx nu_1 (absolute velocity), Euler rates T_zyx nu_2.
        u, v, w, pp, q = x[0], x[1], x[2], x[3], x[4]
        phi, theta, psi = x[9], x[10], x[11]
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        xdot = (cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v
                + (spsi * sphi + cpsi * cphi * sth) * w)
        ydot = (spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v
                + (-cpsi * sphi + sth * spsi * cphi) * w)
        zdot = -sth * u + cth * sphi * v + cth * cphi * w
        tth = sth / cth
        phidot = pp + (sphi * q + cphi * r) * tth
        thetadot = cphi * q - sphi * r
        psidot = (sphi * q + cphi * r) / cth

        # Actuators: first-order lag towards the command, state saturated (MSS head).
        inv_T = self._inv_T
        act = []
        for i, lim in enumerate(self._limits):
            a = x[12 + i]
            a = lim if a > lim else (-lim if a < -lim else a)
            act.append((cmd[i] - a) * inv_T)

        return nu_dot + [xdot, ydot, zdot, phidot, thetadot, psidot] + act

    def rk4_step(self, x: Sequence[float], cmd: Sequence[float], h: float,
                 current=(0.0, 0.0, 0.0)) -> list:
        """One classical Runge-Kutta step of length h (s); the command and current are
        held constant over the step (zero-order hold)."""
        f = self.derivatives
        k1 = f(x, cmd, current)
        hh = 0.5 * h
        x2 = [a + hh * b for a, b in zip(x, k1)]
        k2 = f(x2, cmd, current)
        x3 = [a + hh * b for a, b in zip(x, k2)]
        k3 = f(x3, cmd, current)
        x4 = [a + h * b for a, b in zip(x, k3)]
        k4 = f(x4, cmd, current)
        h6 = h / 6.0
        return [a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
                for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


_STATE_NAMES = ('u v w p q r x y z phi theta psi delta_r delta_s delta_bp delta_bs n').split()
STATE_NAMES = _STATE_NAMES


def steady_speed(params: VehicleParams, n_rad_s: float) -> float:
    """Straight-run speed at shaft speed n: thrust = drag where eta = 1, u = 0.012 n."""
    return params.eta_coefficient * n_rad_s


def shaft_speed_for(params: VehicleParams, u: float) -> float:
    """Inverse of steady_speed: the shaft speed (rad/s) that holds surge speed u."""
    return u / params.eta_coefficient
