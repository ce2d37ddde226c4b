"""Gains of today's three loop laws from the linear subsystems, by pole placement.

Each law (``utm_auv_control``'s speed, heading and depth controllers) is a fixed-
structure output feedback on the subsystem augmented with the law's integrator, its
setpoint held (deviations from the trim, a regulation problem):

    speed     n       = kp e + ki xi (+ u_sp / c),     e = -u,   xi_dot = e
              X = (u, xi):              n = K X,  K = (-kp, ki)
    heading   delta_r = kp psi - ki xi + kd r          (delta_r = -(kp e + ki xi - kd r),
              X = (v, r, psi, xi)                       e = -psi, xi_dot = e)
                                        K = (0, kd, kp, -ki)
    depth     delta_s = k_theta (theta - theta_cmd) + k_q q,
              theta_cmd = -(kp e + ki xi),  e = -z,  xi_dot = e
              X = (w, q, theta, z, xi)  K = (0, k_q, k_theta, -k_theta kp, k_theta ki)

K is linear in the law's parameters (for the depth cascade in k_q, k_theta,
k_theta kp and k_theta ki, from which kp and ki follow). The closed loop's
characteristic polynomial det(sI - A - b K) is then affine in them: for a wanted pole s
it vanishes where K g(s) = 1, g(s) = (sI - A)^-1 b (the matrix determinant lemma). So
a law with m parameters places m real conditions exactly: the speed law two poles, the
heading law three (a complex pair and a real one) of its four, the depth law four (two
complex pairs) of its five; the poles it cannot place are where the solution puts them,
and ``Design.poles`` reports every closed-loop pole (``numpy.linalg.eigvals`` of the
closed loop; ``scipy.linalg.solve`` for the placement). The measurement filters, the
deadband, the actuator lag and the limits are left out: the design is of the linear
loop, and ``predicted_step`` gives its step response to compare with the flown one.

Specifications (``Spec``): a pair of complex poles by natural frequency (rad/s) and
damping ratio, real poles by their value (1/s). Units SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import linalg, signal

from .linear_model import Subsystem

LAWS = ('speed', 'heading', 'depth')
SUBSYSTEM = {'speed': 'speed', 'heading': 'steering', 'depth': 'diving'}
"""The linear subsystem (linear_model.SUBSYSTEMS) each law flies on."""
GAINS = {'speed': ('kp', 'ki'), 'heading': ('kp', 'ki', 'kd'),
         'depth': ('kp', 'ki', 'k_theta', 'k_q')}
"""The gains each law's design sets (the controllers' parameter names)."""


@dataclass(frozen=True)
class Spec:
    """Wanted closed-loop poles: complex pairs (natural frequency rad/s, damping ratio
    < 1), then real poles (1/s, < 0)."""

    pairs: tuple = ()
    real: tuple = ()

    def poles(self) -> list:
        out = []
        for wn, zeta in self.pairs:
            if not (wn > 0.0 and 0.0 < zeta < 1.0):
                raise ValueError(f'a pole pair needs natural frequency > 0 rad/s and '
                                 f'damping ratio in (0, 1), got {wn!r}, {zeta!r}')
            out.append(complex(-zeta * wn, wn * math.sqrt(1.0 - zeta * zeta)))
        for p in self.real:
            if not p < 0.0:
                raise ValueError(f'a real pole must be < 0 1/s, got {p!r}')
            out.append(complex(p, 0.0))
        return out

    @property
    def conditions(self) -> int:
        """Real conditions the spec sets: 2 per pair, 1 per real pole."""
        return 2 * len(self.pairs) + len(self.real)


DEFAULT_SPECS = {
    # speed: two real poles, 7 s and 20 s.
    'speed': Spec(real=(-0.15, -0.05)),
    # heading: a well damped pair of 0.2 rad/s, and a slow integral pole (67 s).
    'heading': Spec(pairs=((0.2, 0.95),), real=(-0.015,)),
    # depth: the inner pair (pitch) at 0.6 rad/s, the outer one (depth) at 0.15 rad/s.
    'depth': Spec(pairs=((0.6, 0.9), (0.15, 0.95))),
}
"""The specifications design_loops.py uses unless told otherwise: near the speed of
today's hand-tuned loops, with every pole damped (today's gains give real poles: speed
-0.149, -0.045; heading -1.41, -0.205, -0.124, -0.015; depth 0.557 rad/s at 0.89,
0.194 rad/s at 0.93 and -0.029)."""


@dataclass(frozen=True)
class Design:
    """The gains of one law (its parameter names, SI) and the closed loop they give."""

    law: str
    gains: dict
    poles: np.ndarray                 # every closed-loop pole, sorted by real part
    wanted: tuple                     # the poles the spec asked for
    A: np.ndarray = field(repr=False)     # closed loop, regulation (augmented state)
    reference: np.ndarray = field(repr=False)   # input of a setpoint step, per unit
    C: np.ndarray = field(repr=False)     # the output row (augmented state)

    @property
    def stable(self) -> bool:
        return bool(np.all(self.poles.real < 0.0))


def _augmented(sub: Subsystem) -> tuple:
    """(A, b, c) of the subsystem with an integrator of e = -y appended; c the output
    row (y = c x)."""
    n = sub.A.shape[0]
    c = np.append(sub.C[0], 0.0)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = sub.A
    A[n, :] = -c
    b = np.zeros(n + 1)
    b[:n] = sub.B[:, 0]
    return A, b, c


def _structure(law: str, n: int) -> list:
    """The basis vectors of K (one per parameter, the order of ``_gains``)."""
    def e(i, sign=1.0):
        v = np.zeros(n)
        v[i] = sign
        return v
    if law == 'speed':                 # (u, xi): K = -kp e_u + ki e_xi
        return [e(0, -1.0), e(1)]
    if law == 'heading':               # (v, r, psi, xi): kd e_r + kp e_psi - ki e_xi
        return [e(1), e(2), e(3, -1.0)]
    if law == 'depth':                 # (w, q, theta, z, xi): k_q, k_theta, k_theta kp, k_theta ki
        return [e(1), e(2), e(3, -1.0), e(4)]
    raise ValueError(f'unknown law {law!r} (known: {", ".join(LAWS)})')


def _gains(law: str, theta: np.ndarray) -> dict:
    if law == 'speed':
        return {'kp': float(theta[0]), 'ki': float(theta[1])}
    if law == 'heading':
        return {'kd': float(theta[0]), 'kp': float(theta[1]), 'ki': float(theta[2])}
    k_q, k_theta, kp_prod, ki_prod = (float(t) for t in theta)
    return {'k_q': k_q, 'k_theta': k_theta, 'kp': kp_prod / k_theta, 'ki': ki_prod / k_theta}


def _theta(law: str, gains: dict) -> np.ndarray:
    if law == 'speed':
        return np.array([gains['kp'], gains['ki']])
    if law == 'heading':
        return np.array([gains['kd'], gains['kp'], gains['ki']])
    return np.array([gains['k_q'], gains['k_theta'], gains['k_theta'] * gains['kp'],
                     gains['k_theta'] * gains['ki']])


def closed_loop(sub: Subsystem, law: str, gains: dict) -> Design:
    """The closed loop of ``law`` with ``gains`` on ``sub`` (no pole asked for)."""
    A, b, c = _augmented(sub)
    basis = _structure(law, A.shape[0])
    K = sum(t * v for t, v in zip(_theta(law, gains), basis))
    Acl = A + np.outer(b, K)
    # A setpoint step r: the law sees e = r - y, i.e. its feedback of -y plus r through
    # the error terms (the same K with y -> -r, xi_dot gets +r).
    reference = -(b * float(K @ c))
    reference[-1] += 1.0
    if law == 'speed' and gains.get('feedforward_coefficient'):
        reference += b / gains['feedforward_coefficient']     # n_ff = u_setpoint / c
    poles = np.array(sorted(np.linalg.eigvals(Acl), key=lambda z: (z.real, z.imag)))
    return Design(law, dict(gains), poles, (), Acl, reference, c)


def place(sub: Subsystem, law: str, spec: Spec) -> Design:
    """The gains of ``law`` on ``sub`` that put the closed-loop poles of ``spec`` where
    asked (exactly; the law's parameter count must equal ``spec.conditions``)."""
    A, b, _ = _augmented(sub)
    n = A.shape[0]
    basis = _structure(law, n)
    if spec.conditions != len(basis):
        raise ValueError(f'the {law} law has {len(basis)} gains: its spec must set '
                         f'{len(basis)} real conditions (2 per pole pair, 1 per real pole), '
                         f'got {spec.conditions}')
    rows, rhs = [], []
    for s in spec.poles():
        g = linalg.solve(s * np.eye(n) - A, b.astype(complex))
        coefficients = np.array([v @ g for v in basis])
        rows.append(coefficients.real)
        rhs.append(1.0)
        if abs(s.imag) > 0.0:
            rows.append(coefficients.imag)
            rhs.append(0.0)
    theta = linalg.solve(np.array(rows), np.array(rhs))
    design = closed_loop(sub, law, _gains(law, theta))
    if not design.stable:
        worst = max(design.poles, key=lambda z: z.real)
        raise ValueError(f'the {law} spec leaves the closed loop unstable (a pole at '
                         f'{worst.real:.4g}{worst.imag:+.4g}j 1/s): ask for other poles')
    negative = [k for k, v in design.gains.items() if v < 0.0]
    if negative:
        raise ValueError(f'the {law} spec needs negative gains ({", ".join(negative)}), '
                         'which the law does not take: ask for other poles')
    return replace(design, wanted=tuple(spec.poles()))


def predicted_step(design: Design, step: float, duration: float, dt: float = 0.1) -> tuple:
    """(t, y): the linear closed loop's response of the loop's output to a setpoint
    step of ``step`` (SI) at t = 0 (``scipy.signal.lsim``)."""
    t = np.arange(0.0, duration + dt / 2, dt)
    sys = signal.StateSpace(design.A, design.reference[:, None], design.C[None, :],
                            np.zeros((1, 1)))
    _, y, _ = signal.lsim(sys, np.full_like(t, step), t)
    return t, np.asarray(y, dtype=float)


def damping(pole: complex) -> tuple:
    """(natural frequency rad/s, damping ratio) of a pole."""
    wn = abs(pole)
    return wn, (-pole.real / wn if wn > 0 else 1.0)


__all__ = ['DEFAULT_SPECS', 'Design', 'GAINS', 'LAWS', 'SUBSYSTEM', 'Spec', 'closed_loop', 'damping', 'place',
           'predicted_step']
