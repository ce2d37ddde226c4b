"""Sliding surfaces and equivalent-control gains for the heading and depth loops'
sliding-mode law (``utm_auv_control/sliding_mode.py``), from the linear subsystems, in
the manner of Healey & Lienard (1993).

The loops measure what the vehicle's sensors give them: the heading loop the heading
and the yaw rate, the depth loop the depth, the pitch and the pitch rate; neither the
sway speed v nor the heave speed w. So the design first takes the sway (heave) out of
the subsystem by residualisation, quasi-steady: v_dot = 0 solved for v and put into the
other rows (``residualise``), which keeps the static gain and the slow poles:

    steering (v, r, psi) -> (r, psi)         diving (w, q, theta, z) -> (q, theta, z)

Then, for x_dot = A x + b u (the actuator's state as the input, its lag left out):
``k`` places the poles of A - b k at 0 and the wanted sliding poles
(``scipy.signal.place_poles``), and the surface ``s`` is the left null vector of
A - b k (``scipy.linalg.null_space``), scaled so that s . b = 1. On the surface the
remaining states decay with the sliding poles; the pole at 0 is the sliding variable's,
driven by the switching term. The boundary layer is given as the width of the output's
band on the surface at rest (heading rad, depth m): phi = |s_output| width.

Sign conventions are the loops' (deviations from the trim and the setpoint): heading
x = (r, psi - psi_d), u = delta_r (+ to port); depth x = (q, theta, z - z_d), u =
delta_s (+ nose down). SI units.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, signal

from .linear_model import Subsystem


@dataclass(frozen=True)
class SlidingSpec:
    """The sliding poles (1/s, < 0, distinct), the switching gain (rad of the actuator)
    and the boundary layer's width in the output (rad of heading, m of depth)."""

    poles: tuple
    switching_gain: float
    boundary_width: float


DEFAULT_SPECS = {
    'heading': SlidingSpec(poles=(-0.2,), switching_gain=0.2, boundary_width=0.087),
    'depth': SlidingSpec(poles=(-0.3, -0.5), switching_gain=0.2, boundary_width=0.5),
}
"""Heading: the heading error decays at 0.2 1/s on the surface, a 5 deg band; depth: the
depth and pitch at 0.3 and 0.5 1/s, a 0.5 m band. The switching gain 0.2 rad (11.5 deg)
of fin is what the law has, beyond the equivalent control, to reach the surface."""

_REMOVED = {'heading': 'v', 'depth': 'w'}


@dataclass(frozen=True)
class SlidingDesign:
    """The law's parameters (``k``, ``s``, ``eta``, ``phi``) and the model they are for."""

    law: str
    states: tuple
    A: np.ndarray
    b: np.ndarray
    k: tuple
    s: tuple
    eta: float
    phi: float

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of A - b k (the 0 and the sliding poles)."""
        return np.array(sorted(np.linalg.eigvals(self.A - np.outer(self.b, self.k)),
                               key=lambda z: z.real))


def residualise(sub: Subsystem, state: str) -> tuple:
    """(states, A, b) of ``sub`` with ``state`` in quasi-steady state (its derivative 0,
    solved for it, put into the other rows)."""
    i = sub.states.index(state)
    keep = [j for j in range(len(sub.states)) if j != i]
    A, b = sub.A, sub.B[:, 0]
    if A[i, i] == 0.0:
        raise ValueError(f'{state} cannot be residualised: its own damping is 0')
    A_r = A[np.ix_(keep, keep)] - np.outer(A[keep, i], A[i, keep]) / A[i, i]
    b_r = b[keep] - A[keep, i] * b[i] / A[i, i]
    return tuple(sub.states[j] for j in keep), A_r, b_r


def design(sub: Subsystem, law: str, spec: SlidingSpec) -> SlidingDesign:
    """The sliding-mode parameters of ``law`` ('heading' on the steering subsystem,
    'depth' on the diving one)."""
    if law not in _REMOVED:
        raise ValueError(f'no sliding-mode law for {law!r} (heading, depth)')
    states, A, b = residualise(sub, _REMOVED[law])
    wanted = (0.0, *spec.poles)
    if len(wanted) != len(states) or len(set(wanted)) != len(wanted) \
            or any(not p < 0.0 for p in spec.poles):
        raise ValueError(f'the {law} surface needs {len(states) - 1} distinct sliding '
                         f'poles < 0 1/s, got {spec.poles!r}')
    if not (spec.switching_gain > 0.0 and spec.boundary_width > 0.0):
        raise ValueError('the switching gain and the boundary width must be > 0')
    k = signal.place_poles(A, b[:, None], wanted).gain_matrix[0]
    null = linalg.null_space((A - np.outer(b, k)).T)
    if null.shape[1] != 1:
        raise ValueError(f'the {law} surface is not unique (null space {null.shape[1]})')
    s = null[:, 0] / float(null[:, 0] @ b)
    output = states.index('psi' if law == 'heading' else 'z')
    phi = abs(float(s[output])) * spec.boundary_width
    k = np.where(np.abs(k) < 1e-12 * np.max(np.abs(k)), 0.0, k)
    return SlidingDesign(law, states, A, b, tuple(float(x) for x in k),
                         tuple(float(x) for x in s), float(spec.switching_gain), phi)


__all__ = ['DEFAULT_SPECS', 'SlidingDesign', 'SlidingSpec', 'design', 'residualise']
