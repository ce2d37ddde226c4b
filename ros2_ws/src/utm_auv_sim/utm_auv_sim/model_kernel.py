"""The NPS AUV II equations, once: the right-hand side and the RK4 step, compiled.

This is the only copy of the 6-DOF equations (Healey & Lienard 1993, as Fossen's MSS
``npsauv.m``; frames, units, state and command layout: see ``vehicle_model``). The
scalar ``NpsAuv2Model`` calls ``rk4_step`` / ``derivatives`` for one vehicle and the
``BatchModel`` calls ``rk4_batch`` / ``simulate_batch`` for N, with the same compiled
functions, so a vehicle in a batch follows exactly the trajectory it has alone.

Everything that depends on the vehicle file is folded beforehand into one float64
parameter row (``vehicle_model.kernel_parameters``): the dimensional coefficient of
every term of tau (in ``vehicle_model.TERM_NAMES`` order, unpacked below name by name),
the constants of the cross-flow strips, propulsion, actuators and sea surface (the
``K_*`` offsets), M^-1 (``MINV``, row-major) and the fore strip stations (``FORE``).

Compiled with numba (``@njit(cache=True)``: machine code cached in ``__pycache__``
beside this file, written by ``./auv setup``; ``compile_all`` does it). The compiled
code performs the operations of the Python source in the source's order without
fast-math, so it gives the same floats as that source run by the interpreter
(``NUMBA_DISABLE_JIT=1`` runs it so; tests/test_model_kernel.py checks they agree).
No rclpy here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange, types

STATE_SIZE = 17
COMMAND_SIZE = 5
TERM_COUNT = 108                   # len(vehicle_model.TERM_NAMES)

# Offsets of the constants in a parameter row, after the TERM_COUNT coefficients.
(K_CF_Y, K_CF_Z, K_CF_GUARD,       # rho/2 dx Cdy Hx, rho/2 dx Cdz Bx, guard m/s
 K_PROP_GUARD, K_ETA, K_CT1, K_CT1_DEN,
 K_FIN_LIMIT, K_PROP_LIMIT, K_INV_T,
 K_SURFACE, K_HULL_RADIUS, K_BUOYANCY, K_XB, K_YB, K_ZB,
 K_CENTRE, K_N_FORE) = range(TERM_COUNT, TERM_COUNT + 18)
MINV = TERM_COUNT + 18             # 36 entries of M^-1, row-major
FORE = MINV + 36                   # the fore strip stations x > 0 (K_N_FORE of them)


def _compiled(*signature, parallel=False):
    """numba's njit as every kernel uses it: cached on disk; IEEE division (a division
    by zero gives inf or nan, which the plant refuses as a non-finite state, instead of
    a check before every division); no fast-math (the source's operations in its
    order)."""
    return njit(*signature, cache=True, error_model='numpy', parallel=parallel)


def row_length(n_fore: int) -> int:
    """Length of a parameter row with ``n_fore`` fore strip stations."""
    return FORE + n_fore


@_compiled()
def submerged_fraction(depth, radius):
    """The fraction (0 ... 1) of a circle of ``radius`` (m) under the water when its
    centre is at ``depth`` (m, positive down): the segment below the surface, of
    central angle a = 2 acos(-depth / radius), has the area R^2 (a - sin a) / 2."""
    s = depth / radius
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    a = 2.0 * math.acos(-s)
    return (a - math.sin(a)) / (2.0 * math.pi)


@_compiled()
def _rhs(x, k, c, cmd, Vc, beta_c, w_c, P, out, forces_only):
    """dx/dt at the state x + c k (an RK4 stage; c = 0: at x) into ``out`` (17), for
    the command ``cmd`` (5) and the current (speed m/s, direction rad it flows towards,
    clockwise from north, w_c m/s along body z). ``forces_only``: tau into out[0:6]
    and the body-frame current (u_c, v_c) into out[6:8] instead."""
    # The coefficients, in vehicle_model.TERM_NAMES order (tests/test_model_kernel.py
    # reads this statement and checks the names and indices against TERM_NAMES).
    (Xvv, Xww, Xvr, Xwq, Xvp, Xqq, Xrr, Xpq, Xpr, Xpp, Xrdr, Xqds, Xqdb2, Xvdr, Xwds,
     Xwdb2, Xdsds, Xdrdr, Xqdsn, Xwdsn, Xdsdsn, Xprop, Xst,
     Yv, Yvw, Ydr, Yp, Yr, Yvq, Ywp, Ywr, Ypq, Yqr, Ypp, Yrr, Yctsp,
     Zw, Zvv, Zds, Zdb2, Zq, Zvp, Zvr, Zpp, Zpr, Zrr, Zqr, Zqq, Zqn, Zwn, Zdsn, Zcf, Zctcp,
     Kv, Kvw, Kdb2, Kprop, Kp, Kr, Kvq, Kwp, Kwr, Kpq, Kqr, Kpr, Krr, Kqq, Kvp, Kq, Kpn,
     Kctcp, Kctsp,
     Muw, Mvv, Mds, Mdb2, Muq, Mvp, Mvr, Mpp, Mpr, Mrr, Mqr, Mpq, Mwq, Mqn, Mwn, Mdsn,
     Mst, Mctcp,
     Nv, Nvw, Ndr, Nprop, Np, Nr, Nvq, Nwp, Nwr, Npq, Nqr, Npp, Nqq, Npr, Nwq, Nvr,
     Nctsp, Nst) = (
        P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12],
        P[13], P[14], P[15], P[16], P[17], P[18], P[19], P[20], P[21], P[22],
        P[23], P[24], P[25], P[26], P[27], P[28], P[29], P[30], P[31], P[32], P[33],
        P[34], P[35],
        P[36], P[37], P[38], P[39], P[40], P[41], P[42], P[43], P[44], P[45], P[46],
        P[47], P[48], P[49], P[50], P[51], P[52],
        P[53], P[54], P[55], P[56], P[57], P[58], P[59], P[60], P[61], P[62], P[63],
        P[64], P[65], P[66], P[67], P[68], P[69],
        P[70], P[71],
        P[72], P[73], P[74], P[75], P[76], P[77], P[78], P[79], P[80], P[81], P[82],
        P[83], P[84], P[85], P[86], P[87],
        P[88], P[89],
        P[90], P[91], P[92], P[93], P[94], P[95], P[96], P[97], P[98], P[99], P[100],
        P[101], P[102], P[103], P[104], P[105],
        P[106], P[107])
    cf_y, cf_z, cf_guard = P[K_CF_Y], P[K_CF_Z], P[K_CF_GUARD]
    prop_guard, eta_coefficient, Ct1, Ct1_den = P[K_PROP_GUARD], P[K_ETA], P[K_CT1], P[K_CT1_DEN]
    fl, nl, inv_T = P[K_FIN_LIMIT], P[K_PROP_LIMIT], P[K_INV_T]
    nfl, nnl = -fl, -nl

    if c == 0.0:
        u, v, w, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
        phi, theta, psi = x[9], x[10], x[11]
        dr, ds, dbp, dbs, n = x[12], x[13], x[14], x[15], x[16]
        z = x[8]
    else:
        # At the RK4 stage state x + c k (formed here: the position is not needed).
        u, v, w = x[0] + c * k[0], x[1] + c * k[1], x[2] + c * k[2]
        p, q, r = x[3] + c * k[3], x[4] + c * k[4], x[5] + c * k[5]
        phi, theta, psi = x[9] + c * k[9], x[10] + c * k[10], x[11] + c * k[11]
        dr, ds = x[12] + c * k[12], x[13] + c * k[13]
        dbp, dbs, n = x[14] + c * k[14], x[15] + c * k[15], x[16] + c * k[16]
        z = x[8] + c * k[8]
    # The model sees the actuator states saturated (fins +-20 deg, +-1500 rpm).
    dr = fl if dr > fl else (nfl if dr < nfl else dr)
    ds = fl if ds > fl else (nfl if ds < nfl else ds)
    dbp = fl if dbp > fl else (nfl if dbp < nfl else dbp)
    dbs = fl if dbs > fl else (nfl if dbs < nfl else dbs)
    n = nl if n > nl else (nnl if n < nnl else n)
    db = dbp + dbs

    # Current: horizontal part rotated into the body by yaw only (as MSS).
    u_c = Vc * math.cos(beta_c - psi)
    v_c = Vc * math.sin(beta_c - psi)
    u_rel, v_rel, w_rel = u - u_c, v - v_c, w - w_c

    # Propulsion: advance ratio eta uses the ground-relative u (as MSS).
    u_eta = u + prop_guard
    eta = eta_coefficient * n / u_eta
    ae = abs(eta) * eta                 # |eta| eta; Xprop = Cd0 (|eta| eta - 1)
    Ct1p = Ct1 * ae + 1.0               # Ct + 1, Ct = 0.008 L^2 |eta| eta / 2
    sgn_n = 1.0 if n > 0.0 else (-1.0 if n < 0.0 else 0.0)
    sgn_u = -1.0 if u_eta < 0.0 else 1.0        # sign(u), 0 counted as +
    # The formula is only defined for Ct > -1 (reverse thrust is outside the
    # model's validity; keep it finite there: max(Ct + 1, 0)).
    eps = -1.0 + sgn_n / sgn_u * (math.sqrt(0.0 if Ct1p < 0.0 else Ct1p) - 1.0) / Ct1_den

    # Cross-flow drag, strip theory (MSS head, including its pitch integrand):
    #   D_k = rho/2 dx (Cdy Hx v_k^2 + Cdz Bx w_k^2) / |(v_k, w_k)|,
    #   v_k = v + x_k r, w_k = w - x_k q;  Cy = sum D_k v_k, Cz = sum D_k w_k,
    #   Cm = sum D_k (w + x_k q) x_k, Cn = sum D_k v_k x_k.
    # cf_y, cf_z carry rho/2, dx and Cdy Hx, Cdz Bx. The strips are summed in
    # fore/aft pairs at +x and -x (x r and x q shared), the centre strip first.
    if P[K_CENTRE] != 0.0:
        vk2, wk2 = v_rel * v_rel, w_rel * w_rel
        D = (cf_y * vk2 + cf_z * wk2) / (math.sqrt(vk2 + wk2) + cf_guard)
        Cy, Cz, Cm, Cn = D * v_rel, D * w_rel, 0.0, 0.0
    else:
        Cy = Cz = Cm = Cn = 0.0
    for j in range(int(P[K_N_FORE])):
        xs = P[FORE + j]
        xr = xs * r
        xq = xs * q
        vf = v_rel + xr                 # fore strip, +x
        wf = w_rel - xq
        va = v_rel - xr                 # aft strip, -x
        wa = w_rel + xq
        vf2 = vf * vf
        wf2 = wf * wf
        va2 = va * va
        wa2 = wa * wa
        Df = (cf_y * vf2 + cf_z * wf2) / (math.sqrt(vf2 + wf2) + cf_guard)
        Da = (cf_y * va2 + cf_z * wa2) / (math.sqrt(va2 + wa2) + cf_guard)
        Dvf = Df * vf
        Dva = Da * va
        Cy += Dvf + Dva
        Cz += Df * wf + Da * wa
        Cm += (Df * wa - Da * wf) * xs  # w + x q is wa at +x; w - x q is wf at -x
        Cn += (Dvf - Dva) * xs

    # Attitude for the restoring forces (W, B) and the kinematics.
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    ctsp, ctcp = cth * sphi, cth * cphi

    # Monomials: u v w here are the relative velocities u_r v_r w_r.
    uu, uv, uw, up, uq, ur = (u_rel * u_rel, u_rel * v_rel, u_rel * w_rel,
                              u_rel * p, u_rel * q, u_rel * r)
    vv, vw, vp, vq, vr = v_rel * v_rel, v_rel * w_rel, v_rel * p, v_rel * q, v_rel * r
    ww, wp, wq, wr = w_rel * w_rel, w_rel * p, w_rel * q, w_rel * r
    pp, qq, rr, pq, pr, qr = p * p, q * q, r * r, p * q, p * r, q * r
    uudr, uuds, uudb = uu * dr, uu * ds, uu * db

    # Surge: hydrodynamic and rigid-body velocity terms, then per fin
    # (rudder; stern plane with its propeller-induced eps part; bow planes).
    tX = (Xvv * vv + Xww * ww + Xvr * vr + Xwq * wq + Xvp * vp
          + Xqq * qq + Xrr * rr + Xpq * pq + Xpr * pr + Xpp * pp
          + dr * (Xrdr * ur + Xvdr * uv + Xdrdr * uudr)
          + ds * (Xqds * uq + Xwds * uw + Xdsds * uuds
                  + eps * (Xqdsn * uq + Xwdsn * uw + Xdsdsn * uuds))
          + db * (Xqdb2 * uq + Xwdb2 * uw)
          + Xprop * uu * (ae - 1.0)
          + Xst * sth)
    # Sway.
    tY = (Yv * uv + Yvw * vw + Ydr * uudr
          + Yp * up + Yr * ur + Yvq * vq + Ywp * wp + Ywr * wr
          + Ypq * pq + Yqr * qr + Ypp * pp + Yrr * rr
          - Cy
          + Yctsp * ctsp)
    # Heave (the rigid-body sign variant is in Zq Zvp Zpp Zpr Zqr Zqq).
    tZ = (Zw * uw + Zvv * vv + Zds * uuds + Zdb2 * uudb
          + Zq * uq + Zvp * vp + Zvr * vr
          + Zpp * pp + Zpr * pr + Zrr * rr + Zqr * qr + Zqq * qq
          + eps * (Zqn * uq + Zwn * uw + Zdsn * uuds)
          + Zcf * Cz
          + Zctcp * ctcp)
    # Roll.
    tK = (Kv * uv + Kvw * vw + Kdb2 * uudb + Kprop * uu
          + Kp * up + Kr * ur + Kvq * vq + Kwp * wp + Kwr * wr
          + Kpq * pq + Kqr * qr + Kpr * pr + Krr * rr + Kqq * qq
          + Kvp * vp + Kq * uq
          + eps * Kpn * up
          + Kctcp * ctcp + Kctsp * ctsp)
    # Pitch (the gyroscopic sign variant is in Mpr).
    tM = (Muw * uw + Mvv * vv + Mds * uuds + Mdb2 * uudb
          + Muq * uq + Mvp * vp + Mvr * vr
          + Mpp * pp + Mpr * pr + Mrr * rr + Mqr * qr + Mpq * pq + Mwq * wq
          + eps * (Mqn * uq + Mwn * uw + Mdsn * uuds)
          - Cm
          + Mst * sth + Mctcp * ctcp)
    # Yaw.
    tN = (Nv * uv + Nvw * vw + Ndr * uudr + Nprop * uu
          + Np * up + Nr * ur + Nvq * vq + Nwp * wp + Nwr * wr
          + Npq * pq + Nqr * qr + Npp * pp + Nqq * qq + Npr * pr
          + Nwq * wq + Nvr * vr
          - Cn
          + Nctsp * ctsp + Nst * sth)
    # The sea surface (not in MSS): with its centre less than a hull radius below the
    # surface the hull is partly out of the water, its buoyancy B f(z) instead of B,
    # acting at the CB. Fossen's restoring forces are -g(eta), g linear in B: the
    # change is -dB dg/dB with dB = B (f - 1) <= 0.
    if P[K_SURFACE] != 0.0 and z < P[K_HULL_RADIUS]:
        dB = P[K_BUOYANCY] * (submerged_fraction(z, P[K_HULL_RADIUS]) - 1.0)
        xb, yb, zb = P[K_XB], P[K_YB], P[K_ZB]
        tX += dB * sth
        tY += -dB * ctsp
        tZ += -dB * ctcp
        tK += -dB * (yb * ctcp - zb * ctsp)
        tM += dB * (zb * sth + xb * ctcp)
        tN += -dB * (xb * ctsp + yb * sth)
    if forces_only:
        out[0], out[1], out[2], out[3], out[4], out[5] = tX, tY, tZ, tK, tM, tN
        out[6], out[7] = u_c, v_c
        return

    # nu_dot = M^-1 tau, plus the current term [v_c r, -u_c r, 0, 0, 0, 0].
    m = MINV
    out[0] = (P[m] * tX + P[m + 1] * tY + P[m + 2] * tZ + P[m + 3] * tK + P[m + 4] * tM
              + P[m + 5] * tN + v_c * r)
    out[1] = (P[m + 6] * tX + P[m + 7] * tY + P[m + 8] * tZ + P[m + 9] * tK
              + P[m + 10] * tM + P[m + 11] * tN - u_c * r)
    out[2] = (P[m + 12] * tX + P[m + 13] * tY + P[m + 14] * tZ + P[m + 15] * tK
              + P[m + 16] * tM + P[m + 17] * tN)
    out[3] = (P[m + 18] * tX + P[m + 19] * tY + P[m + 20] * tZ + P[m + 21] * tK
              + P[m + 22] * tM + P[m + 23] * tN)
    out[4] = (P[m + 24] * tX + P[m + 25] * tY + P[m + 26] * tZ + P[m + 27] * tK
              + P[m + 28] * tM + P[m + 29] * tN)
    out[5] = (P[m + 30] * tX + P[m + 31] * tY + P[m + 32] * tZ + P[m + 33] * tK
              + P[m + 34] * tM + P[m + 35] * tN)

    # Kinematics: NED position rate R_zyx nu_1 = R_z(psi) R_y(theta) R_x(phi) nu_1
    # (absolute velocity), one elementary rotation at a time; Euler rates T_zyx nu_2.
    cpsi, spsi = math.cos(psi), math.sin(psi)
    vy = cphi * v - sphi * w                # R_x(phi) nu_1 = (u, vy, vz)
    vz = sphi * v + cphi * w
    ux = cth * u + sth * vz                 # R_y(theta): (ux, vy, zdot)
    out[6] = cpsi * ux - spsi * vy          # R_z(psi)
    out[7] = spsi * ux + cpsi * vy
    out[8] = cth * vz - sth * u
    sq_cr = sphi * q + cphi * r
    out[9] = p + sq_cr * (sth / cth)
    out[10] = cphi * q - sphi * r
    out[11] = sq_cr / cth

    # Actuators: first-order lag towards the command, from the saturated state.
    out[12] = (cmd[0] - dr) * inv_T
    out[13] = (cmd[1] - ds) * inv_T
    out[14] = (cmd[2] - dbp) * inv_T
    out[15] = (cmd[3] - dbs) * inv_T
    out[16] = (cmd[4] - n) * inv_T


@_compiled()
def _rk4(x, cmd, h, Vc, beta_c, w_c, P, k, out):
    """One classical RK4 step of length h (command and current held) from x into out;
    k: (4, 17) work space for the slopes."""
    hh = 0.5 * h
    k1, k2, k3, k4 = k[0], k[1], k[2], k[3]
    _rhs(x, x, 0.0, cmd, Vc, beta_c, w_c, P, k1, False)
    _rhs(x, k1, hh, cmd, Vc, beta_c, w_c, P, k2, False)     # at x + h/2 k1
    _rhs(x, k2, hh, cmd, Vc, beta_c, w_c, P, k3, False)     # at x + h/2 k2
    _rhs(x, k3, h, cmd, Vc, beta_c, w_c, P, k4, False)      # at x + h k3
    h6 = h / 6.0
    for i in range(STATE_SIZE):        # x + h/6 (k1 + 2 (k2 + k3) + k4)
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


# One vehicle from Python: states, commands and currents as tuples of floats (the
# cheapest arguments to pass in and out of compiled code), compiled for these types
# when the module is imported (from the cache ``./auv setup`` writes); other numbers
# (ints) are converted, a tuple of the wrong length is refused (TypeError).
_STATE = types.UniTuple(types.float64, STATE_SIZE)
_COMMAND = types.UniTuple(types.float64, COMMAND_SIZE)
_CURRENT = types.UniTuple(types.float64, 3)
_ROW = types.float64[::1]


@_compiled()
def _array(t):
    a = np.empty(len(t))
    for i in range(len(t)):
        a[i] = t[i]
    return a


@_compiled()
def _tuple17(a):
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11],
            a[12], a[13], a[14], a[15], a[16])


@_compiled(_STATE(_STATE, _COMMAND, _CURRENT, _ROW))
def derivatives(x, cmd, current, P):
    """dx/dt (17) for one vehicle with parameter row P; current (speed, direction,
    w_c)."""
    xa = _array(x)
    out = np.empty(STATE_SIZE)
    _rhs(xa, xa, 0.0, _array(cmd), current[0], current[1], current[2], P, out, False)
    return _tuple17(out)


@_compiled(types.UniTuple(types.float64, 8)(_STATE, _CURRENT, _ROW))
def generalized_forces(x, current, P):
    """tau (6) and the body-frame current (u_c, v_c) for one vehicle."""
    xa = _array(x)
    out = np.empty(STATE_SIZE)
    _rhs(xa, xa, 0.0, xa, current[0], current[1], current[2], P, out, True)
    return out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7]


@_compiled(_STATE(_STATE, _COMMAND, types.float64, _CURRENT, _ROW))
def rk4_step(x, cmd, h, current, P):
    """One RK4 step of length h of one vehicle (parameter row P) from x."""
    out = np.empty(STATE_SIZE)
    _rk4(_array(x), _array(cmd), h, current[0], current[1], current[2], P,
         np.empty((4, STATE_SIZE)), out)
    return _tuple17(out)


@_compiled(types.float64(types.float64, types.float64, types.float64, types.float64))
def rate_limited(commanded, actual, rate, time_constant):
    """The command to give a first-order actuator (time constant ``time_constant`` s) now
    at ``actual`` so that its rate (command - actual) / T stays within +-``rate``:
    actual + clip(commanded - actual, +-rate T). The plant's nominal fin slew rate (here
    and in plant.py) and the fin_slow fault (faults.py) both use it."""
    step = rate * time_constant
    return actual + max(-step, min(step, commanded - actual))


_HELD = types.UniTuple(types.float64, 4)
_DR, _DS, _DBP, _DBS = 12, 13, 14, 15          # vehicle_model's fin angle states


@_compiled(types.Tuple((_STATE, types.int64))(_STATE, _HELD, types.float64, _CURRENT, _ROW,
                                              types.int64, types.float64, types.float64))
def rk4_held(x, held, h, current, P, steps, rate, time_constant):
    """``steps`` RK4 steps of one vehicle from x with the held commands (rudder, stern
    plane, bow planes, propeller) and the current constant, the fins commanded at each
    step within their slew rate ``rate`` (rad/s; 0: none) as ``rate_limited`` does, the
    bow planes' command given to both of them (plant.Plant.actuator_vector without
    faults). Stops after a step whose state is not finite. Returns (state, steps done)."""
    a = _array(x)
    b = np.empty(STATE_SIZE)
    k = np.empty((4, STATE_SIZE))
    cmd = np.empty(COMMAND_SIZE)
    cmd[4] = held[3]
    done = 0
    for _ in range(steps):
        if rate > 0.0:
            cmd[0] = rate_limited(held[0], a[_DR], rate, time_constant)
            cmd[1] = rate_limited(held[1], a[_DS], rate, time_constant)
            cmd[2] = rate_limited(held[2], a[_DBP], rate, time_constant)
            cmd[3] = rate_limited(held[2], a[_DBS], rate, time_constant)
        else:
            cmd[0], cmd[1], cmd[2], cmd[3] = held[0], held[1], held[2], held[2]
        _rk4(a, cmd, h, current[0], current[1], current[2], P, k, b)
        a, b = b, a
        done += 1
        if not np.all(np.isfinite(a)):
            break
    return _tuple17(a), done


# N vehicles: each vehicle's work is one call of a per-vehicle function, run by a
# prange loop (parallel, numba's threads) or a plain loop (below PARALLEL_MIN_STEPS
# vehicle-steps per call, where starting the threads costs more than they save).
# Shapes: states X (N, 17), commands U (N, 5), currents C (N, 3) or (1, 3) of
# (speed, direction, w_c), parameter rows P (N, row) or (1, row) (one shared row).
PARALLEL_MIN_STEPS = 20_000


@_compiled()
def _step_vehicle(i, X, U, h, C, P, out):
    i = np.int64(i)
    pi = i if P.shape[0] > 1 else np.int64(0)
    ci = i if C.shape[0] > 1 else np.int64(0)
    _rk4(X[i], U[i], h, C[ci, 0], C[ci, 1], C[ci, 2], P[pi], np.empty((4, STATE_SIZE)),
         out[i])


@_compiled()
def _derivatives_vehicle(i, X, U, C, P, out):
    i = np.int64(i)
    pi = i if P.shape[0] > 1 else np.int64(0)
    ci = i if C.shape[0] > 1 else np.int64(0)
    _rhs(X[i], X[i], 0.0, U[i], C[ci, 0], C[ci, 1], C[ci, 2], P[pi], out[i], False)


@_compiled()
def _simulate_vehicle(i, X0, U, h, steps, log_every, C, P, states, final):
    """``steps`` RK4 steps of vehicle i from X0[i] with the commands U (1, N, 5),
    held throughout, or (steps, N, 5), U[s] held over step s; every ``log_every``-th
    state from the initial one into states[:, i], the last into final[i]."""
    i = np.int64(i)
    pi = i if P.shape[0] > 1 else np.int64(0)
    ci = i if C.shape[0] > 1 else np.int64(0)
    schedule = U.shape[0] > 1
    k = np.empty((4, STATE_SIZE))
    a = X0[i].copy()
    b = np.empty(STATE_SIZE)
    states[0, i] = a
    for s in range(steps):
        _rk4(a, U[s if schedule else 0, i], h, C[ci, 0], C[ci, 1], C[ci, 2], P[pi], k, b)
        a, b = b, a
        if (s + 1) % log_every == 0:
            states[(s + 1) // log_every, i] = a
    final[i] = a


@_compiled(parallel=True)
def _rk4_parallel(X, U, h, C, P, out):
    for i in prange(X.shape[0]):
        _step_vehicle(i, X, U, h, C, P, out)


@_compiled()
def _rk4_serial(X, U, h, C, P, out):
    for i in range(X.shape[0]):
        _step_vehicle(i, X, U, h, C, P, out)


@_compiled(parallel=True)
def _derivatives_parallel(X, U, C, P, out):
    for i in prange(X.shape[0]):
        _derivatives_vehicle(i, X, U, C, P, out)


@_compiled()
def _derivatives_serial(X, U, C, P, out):
    for i in range(X.shape[0]):
        _derivatives_vehicle(i, X, U, C, P, out)


@_compiled(parallel=True)
def _simulate_parallel(X0, U, h, steps, log_every, C, P, states, final):
    for i in prange(X0.shape[0]):
        _simulate_vehicle(i, X0, U, h, steps, log_every, C, P, states, final)


@_compiled()
def _simulate_serial(X0, U, h, steps, log_every, C, P, states, final):
    for i in range(X0.shape[0]):
        _simulate_vehicle(i, X0, U, h, steps, log_every, C, P, states, final)


def rk4_batch(X, U, h, C, P, out):
    """One RK4 step of N vehicles: X -> out (N, 17)."""
    f = _rk4_parallel if X.shape[0] >= PARALLEL_MIN_STEPS else _rk4_serial
    f(X, U, h, C, P, out)


def derivatives_batch(X, U, C, P, out):
    """dX/dt (N, 17) into out for N vehicles."""
    f = _derivatives_parallel if X.shape[0] >= PARALLEL_MIN_STEPS else _derivatives_serial
    f(X, U, C, P, out)


def simulate_batch(X0, U, h, steps, log_every, C, P, states):
    """``steps`` RK4 steps of N vehicles from X0, logging into states (M, N, 17)
    (``_simulate_vehicle``); the final states (N, 17). Each vehicle is integrated on
    its own: the same steps as ``rk4_batch`` step by step."""
    final = np.empty_like(X0)
    parallel = X0.shape[0] > 1 and X0.shape[0] * steps >= PARALLEL_MIN_STEPS
    f = _simulate_parallel if parallel else _simulate_serial
    f(X0, U, h, steps, log_every, C, P, states, final)
    return final


def compile_all() -> None:
    """Compile (or load from the cache) every kernel for the argument types the models
    use (the scalar ones are compiled at import): one call of each batch kernel on a
    neutral vehicle row. ``./auv setup`` runs this once."""
    row = np.zeros((1, row_length(1)))
    row[0, K_FIN_LIMIT] = row[0, K_PROP_LIMIT] = row[0, K_INV_T] = 1.0
    row[0, K_CT1_DEN] = row[0, K_PROP_GUARD] = row[0, K_CF_GUARD] = 1.0
    row[0, K_HULL_RADIUS] = 1.0
    row[0, K_N_FORE] = 1.0
    row[0, FORE] = 1.0
    row[0, MINV:MINV + 36] = np.eye(6).ravel()
    X = np.zeros((1, STATE_SIZE))
    X[0, 0] = 1.0
    U, C = np.zeros((1, COMMAND_SIZE)), np.zeros((1, 3))
    for variant in ((_rk4_parallel, _derivatives_parallel, _simulate_parallel),
                    (_rk4_serial, _derivatives_serial, _simulate_serial)):
        rk4, derivs, simulate = variant
        rk4(X, U, 0.01, C, row, np.empty_like(X))
        derivs(X, U, C, row, np.empty_like(X))
        simulate(X, U[None], 0.01, 2, 1, C, row, np.empty((3, 1, STATE_SIZE)),
                 np.empty_like(X))
    submerged_fraction(0.0, 1.0)
