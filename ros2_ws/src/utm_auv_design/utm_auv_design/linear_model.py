"""Linear models of the vehicle at a trim: the Jacobians of the full 6-DOF model and
the three decoupled subsystems of the design study (speed; steering v, r, psi; diving
w, q, theta, z), as state-space models and transfer functions (``scipy.signal``).

Jacobians: ``A = df/dx`` (17 x 17) and ``B = df/dcmd`` (17 x 5) of
``NpsAuv2Model.derivatives`` at the trim, by central differences with a step per
variable (``DEFAULT_STEPS``: the truncation error, O(h^2), and the rounding error,
O(eps/h), both small; where the model is not twice differentiable, O(h)); the step is an
argument, so a test can check the result against Richardson extrapolation.

Subsystems (``subsystem``): the rows and columns of A of the subsystem's states; its
input is the actuator's state (the fin angle, the shaft speed) - the column of A of
that state - so the actuator lag (0.1 s) is left out, as the design study and Healey &
Lienard leave it out (``with_actuator=True`` keeps it as the last state, its input the
command, the column of B). What the decoupling neglects is measured, not assumed:
``coupling`` gives, per subsystem, the largest effect on its state derivatives of the
other states (A's entries outside its block, times a typical excursion of each other
state) against that of its own input.

Conventions: SI units, angles in rad, the model's marine frames (NED, depth positive
down, pitch nose up positive, heading clockwise from north); the heading subsystem's
output is psi, the diving subsystem's z.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from utm_auv_sim.vehicle_model import (COMMAND_SIZE, DR, DS, N, PSI, Q, R, STATE_NAMES,
                                       STATE_SIZE, THETA, U, V, W, Z, NpsAuv2Model)

from .trim import Trim

# Step per state (17) and command (5) variable for the central differences (SI). The
# velocities take a small one: the cross-flow drag, |v + x r| (v + x r) along the hull,
# has no second derivative at straight flight, where its central difference errs by
# O(h) (about 1e-6 of d r_dot / d r at h = 1e-6) instead of O(h^2).
DEFAULT_STEPS = (1e-6,) * 6 + (1e-3,) * 3 + (1e-5,) * 3 + (1e-5,) * 4 + (1e-3,)
DEFAULT_COMMAND_STEPS = (1e-5,) * 4 + (1e-3,)

SUBSYSTEMS = {
    # name: (states, actuator state, command index, output state)
    'speed': ((U,), N, 4, U),
    'steering': ((V, R, PSI), DR, 0, PSI),
    'diving': ((W, Q, THETA, Z), DS, 1, Z),
}
"""The design study's decoupling: states, the actuator state that drives them, its
command index and the output the loop controls."""

TYPICAL = {U: 0.1, V: 0.1, W: 0.1, 3: 0.05, Q: 0.05, R: 0.05, THETA: 0.1, 9: 0.1,
           PSI: 0.1, DR: 0.1, DS: 0.1, N: 10.0}
"""A typical excursion of each state from the trim (SI: 0.1 m/s, 0.05 rad/s, 0.1 rad,
10 rad/s of shaft speed), to weigh the coupling terms. The bow planes are left out: the
loops do not move them."""


def _central(f, base: list, j: int, h: float) -> np.ndarray:
    """(f(base + h e_j) - f(base - h e_j)) / 2h."""
    plus, minus = list(base), list(base)
    plus[j] += h
    minus[j] -= h
    return (np.array(f(plus)) - np.array(f(minus))) / (2.0 * h)


def jacobians(model: NpsAuv2Model, trim: Trim, steps=DEFAULT_STEPS,
              command_steps=DEFAULT_COMMAND_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) at the trim by central differences (steps in SI per variable)."""
    x0, u0 = list(trim.state), list(trim.command)
    A = np.column_stack([_central(lambda x: model.derivatives(x, u0), x0, j, h)
                         for j, h in enumerate(steps)])
    B = np.column_stack([_central(lambda u: model.derivatives(x0, u), u0, j, h)
                         for j, h in enumerate(command_steps)])
    assert A.shape == (STATE_SIZE, STATE_SIZE) and B.shape == (STATE_SIZE, COMMAND_SIZE)
    return A, B


@dataclass(frozen=True)
class Subsystem:
    """One decoupled subsystem: x_dot = A x + B u, y = C x (deviations from the trim)."""

    name: str
    states: tuple            # state names (STATE_NAMES)
    input: str               # the actuator state or command that drives it
    output: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A (1/s), sorted by real part."""
        return np.array(sorted(np.linalg.eigvals(self.A), key=lambda z: (z.real, z.imag)))

    def transfer_function(self) -> tuple:
        """(numerator, denominator) of output/input (``scipy.signal.ss2tf``), leading
        coefficients first; tiny numerator coefficients (below 1e-12 of the largest)
        are zero."""
        num, den = signal.ss2tf(self.A, self.B, self.C, np.zeros((1, 1)))
        num = np.array(num[0], dtype=float)
        num[np.abs(num) < 1e-12 * np.max(np.abs(num))] = 0.0
        return np.trim_zeros(num, 'f'), np.array(den, dtype=float)

    @property
    def zeros(self) -> np.ndarray:
        """Transmission zeros of output/input (the roots of the numerator)."""
        num, _ = self.transfer_function()
        return np.roots(num) if len(num) > 1 else np.array([])

    def state_space(self) -> signal.StateSpace:
        return signal.StateSpace(self.A, self.B, self.C, np.zeros((1, 1)))


def subsystem(A: np.ndarray, B: np.ndarray, name: str,
              with_actuator: bool = False) -> Subsystem:
    """The ``name`` subsystem (SUBSYSTEMS) from the full Jacobians."""
    if name not in SUBSYSTEMS:
        raise ValueError(f'unknown subsystem {name!r} (known: {", ".join(SUBSYSTEMS)})')
    states, actuator, command, output = SUBSYSTEMS[name]
    rows = list(states) + ([actuator] if with_actuator else [])
    A_sub = A[np.ix_(rows, rows)]
    if with_actuator:
        B_sub = B[np.ix_(rows, [command])]
        driven_by = f'{STATE_NAMES[actuator]} command'
    else:
        B_sub = A[np.ix_(rows, [actuator])]
        driven_by = STATE_NAMES[actuator]
    C = np.zeros((1, len(rows)))
    C[0, rows.index(output)] = 1.0
    return Subsystem(name, tuple(STATE_NAMES[i] for i in rows), driven_by,
                     STATE_NAMES[output], A_sub, B_sub, C)


def coupling(A: np.ndarray) -> dict:
    """Per subsystem: {'input': |effect of a typical input excursion| on its state
    derivatives, 'others': |effect of typical excursions of every state outside it,
    its actuator, the position (x, y) and the bow planes excluded|, 'ratio': others / input, 'largest':
    (state derivative, other state, effect)}, effects as the 2-norm over its
    derivatives (SI per s)."""
    out = {}
    for name, (states, actuator, _, _) in SUBSYSTEMS.items():
        rows = list(states)
        own = set(states) | {actuator, 6, 7}         # x, y never enter the dynamics
        others = [j for j in range(STATE_SIZE) if j not in own and j in TYPICAL]
        effect_in = np.linalg.norm(A[rows, actuator] * TYPICAL[actuator])
        cross = np.abs(A[np.ix_(rows, others)]) * np.array([TYPICAL[j] for j in others])
        i, k = np.unravel_index(np.argmax(cross), cross.shape)
        effect_out = float(np.linalg.norm(cross.sum(axis=1)))
        out[name] = {'input': float(effect_in), 'others': effect_out,
                     'ratio': effect_out / float(effect_in),
                     'largest': (STATE_NAMES[rows[i]] + '_dot', STATE_NAMES[others[k]],
                                 float(cross[i, k]))}
    return out


__all__ = ['DEFAULT_STEPS', 'SUBSYSTEMS', 'Subsystem', 'coupling', 'jacobians', 'subsystem']
