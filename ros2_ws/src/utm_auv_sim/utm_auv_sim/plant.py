"""The simulated vehicle as the plant node sees it: model state, held actuator
commands with validation, fixed-step integration on an integer time base.

Time is counted in integration steps of ``step_ns`` nanoseconds so that stamps are
exact integers (no float drift): t = step_index * step_ns.
No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .vehicle_model import NpsAuv2Model, shaft_speed_for

CHANNELS = ('rudder', 'stern_plane', 'bow_planes', 'propeller')


@dataclass(frozen=True)
class CommandResult:
    accepted: bool      # False: rejected (NaN/Inf), the previous command is kept
    clipped: bool       # True: outside the actuator range, clipped to the limit
    applied: float      # the value now held for this channel
    reason: str = ''


@dataclass(frozen=True)
class InitialConditions:
    speed: float = 1.0          # m/s surge
    depth: float = 10.0         # m, positive down
    heading: float = 0.0        # rad, clockwise from north
    shaft_speed: float | None = None   # rad/s; None: the speed that holds ``speed``

    def validate(self, model: NpsAuv2Model):
        for name in ('speed', 'depth', 'heading'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f'initial {name} must be finite, got {value!r}')
        if self.depth < 0.0:
            raise ValueError(f'initial depth must be >= 0 m, got {self.depth}')
        if not 0.0 < self.speed <= 3.0:
            raise ValueError(f'initial speed must be in (0, 3] m/s (the surge model needs '
                             f'u > 0), got {self.speed}')
        n = self.shaft_speed
        if n is not None and not (math.isfinite(n) and
                                  abs(n) <= model.params.propeller_limit):
            raise ValueError(f'initial shaft speed must be within +-'
                             f'{model.params.propeller_limit:.2f} rad/s, got {n!r}')


class Plant:
    def __init__(self, model: NpsAuv2Model, initial: InitialConditions, step_ns: int):
        if step_ns <= 0:
            raise ValueError('step_ns must be > 0')
        initial.validate(model)
        self.model = model
        self.step_ns = int(step_ns)
        self.dt = self.step_ns * 1e-9
        self.step_index = 0
        n0 = initial.shaft_speed
        if n0 is None:
            n0 = min(shaft_speed_for(model.params, initial.speed), model.params.propeller_limit)
        self.state = model.initial_state(u=initial.speed, depth=initial.depth,
                                         heading=initial.heading)
        self.state[16] = n0
        # Held commands: fins neutral, propeller at the initial shaft speed.
        self.command = {'rudder': 0.0, 'stern_plane': 0.0, 'bow_planes': 0.0,
                        'propeller': n0}
        self.current = (0.0, 0.0, 0.0)
        p = model.params
        self._limits = {'rudder': p.fin_limit, 'stern_plane': p.fin_limit,
                        'bow_planes': p.fin_limit, 'propeller': p.propeller_limit}
        self.clipped_count = {c: 0 for c in CHANNELS}
        self.rejected_count = {c: 0 for c in CHANNELS}

    @property
    def time_ns(self) -> int:
        return self.step_index * self.step_ns

    def limit(self, channel: str) -> float:
        return self._limits[channel]

    def set_command(self, channel: str, value: float) -> CommandResult:
        if channel not in self._limits:
            raise KeyError(f'unknown actuator channel {channel!r}')
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            self.rejected_count[channel] += 1
            return CommandResult(False, False, self.command[channel],
                                 f'{channel} command {value!r} is not finite: rejected, '
                                 f'keeping {self.command[channel]:.4g}')
        lim = self._limits[channel]
        clipped = abs(value) > lim
        applied = max(-lim, min(lim, float(value)))
        if clipped:
            self.clipped_count[channel] += 1
        self.command[channel] = applied
        reason = (f'{channel} command {value:.4g} outside +-{lim:.4g}: clipped to {applied:.4g}'
                  if clipped else '')
        return CommandResult(True, clipped, applied, reason)

    def command_vector(self) -> tuple:
        c = self.command
        return (c['rudder'], c['stern_plane'], c['bow_planes'], c['bow_planes'], c['propeller'])

    def step(self):
        self.state = self.model.rk4_step(self.state, self.command_vector(), self.dt, self.current)
        self.step_index += 1
        if not all(math.isfinite(v) for v in self.state):
            raise FloatingPointError(f'model state became non-finite at t = '
                                     f'{self.time_ns * 1e-9:.3f} s: {self.state}')
