"""The simulated vehicle as the plant node sees it: model state, held actuator
commands with validation, fixed-step integration on an integer time base.

Time is counted in integration steps of ``step_ns`` nanoseconds so that stamps are
exact integers (no float drift): t = step_index * step_ns.

Command watchdog: with ``command_timeout`` set, a watched channel that has had no
accepted command for that long (plant time) is driven to its safe value
(``safe_commands``: fins neutral, propeller stopped by default) until a command
arrives again. Each channel's watchdog starts with its first command, so a plant
waiting for its controllers is not in failure (the supervisor and the diagnostics see a
controller that never starts).

Faults (``faults.FaultInjector``): actuator faults (stuck or slow fin, propeller loss)
act between the held command and the actuator model at every step; a current step is
added to the ocean current; sensor faults are applied to each released sample by
plant_runtime.PlantRuntime (``plant.faults.sensor``), which drives this class.
No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import model_kernel
from .faults import FaultInjector
from .model_kernel import rate_limited
from .vehicle_model import DBP, DBS, DR, DS, N, NpsAuv2Model, shaft_speed_for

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


DEFAULT_SAFE_COMMANDS = {'rudder': 0.0, 'stern_plane': 0.0, 'bow_planes': 0.0,
                         'propeller': 0.0}


class Plant:
    def __init__(self, model: NpsAuv2Model, initial: InitialConditions, step_ns: int,
                 command_timeout: float = 0.0, watched=('propeller', 'rudder', 'stern_plane'),
                 safe_commands=None, faults: FaultInjector | None = None):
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
        self.state[N] = n0
        # Held commands: fins neutral, propeller at the initial shaft speed.
        self.command = {'rudder': 0.0, 'stern_plane': 0.0, 'bow_planes': 0.0,
                        'propeller': n0}
        self.current = (0.0, 0.0, 0.0)
        p = model.params
        self._limits = {'rudder': p.fin_limit, 'stern_plane': p.fin_limit,
                        'bow_planes': p.fin_limit, 'propeller': p.propeller_limit}
        self.clipped_count = {c: 0 for c in CHANNELS}
        self.rejected_count = {c: 0 for c in CHANNELS}
        if not (math.isfinite(command_timeout) and command_timeout >= 0.0):
            raise ValueError(f'command_timeout must be >= 0 s (0 = off), got {command_timeout!r}')
        unknown = set(watched) - set(CHANNELS)
        if unknown:
            raise ValueError(f'command watchdog: unknown channels {sorted(unknown)}')
        self.command_timeout_ns = int(round(command_timeout * 1e9))
        self.watched = tuple(watched)
        self.safe_commands = dict(DEFAULT_SAFE_COMMANDS, **(safe_commands or {}))
        for channel, value in self.safe_commands.items():
            if channel not in self._limits:
                raise ValueError(f'safe_commands: unknown channel {channel!r}')
            if not (math.isfinite(value) and abs(value) <= self._limits[channel]):
                raise ValueError(f'safe_commands: {channel} = {value!r} is outside '
                                 f'+-{self._limits[channel]:.4g}')
        self.command_time_ns = {c: None for c in CHANNELS}
        self.commands_lost = set()        # channels now driven to their safe value
        self.commands_lost_count = {c: 0 for c in CHANNELS}
        self.faults = faults if faults is not None else FaultInjector(
            fin_time_constant=model.params.actuator_time_constant)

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
        self.command_time_ns[channel] = self.time_ns
        self.commands_lost.discard(channel)
        reason = (f'{channel} command {value:.4g} outside +-{lim:.4g}: clipped to {applied:.4g}'
                  if clipped else '')
        return CommandResult(True, clipped, applied, reason)

    def check_commands(self) -> list:
        """Command watchdog at the current time: the channels that have just lost their
        commands (now driven to their safe values)."""
        if not self.command_timeout_ns:
            return []
        t = self.time_ns
        lost = []
        for c in self.watched:
            last = self.command_time_ns[c]
            if last is None:
                continue            # this channel has not started yet: waiting, not lost
            age = t - last
            if age > self.command_timeout_ns and c not in self.commands_lost:
                self.commands_lost.add(c)
                self.commands_lost_count[c] += 1
                self.command[c] = self.safe_commands[c]
                lost.append(c)
        return lost

    def command_vector(self) -> tuple:
        c = self.command
        return (c['rudder'], c['stern_plane'], c['bow_planes'], c['bow_planes'], c['propeller'])

    def actuator_vector(self) -> tuple:
        """The commands the actuator models get this step: the held commands within the
        fins' slew rate (the vehicle's ``fin_rate_limit``, 0: none), then after the
        active actuator faults."""
        c, x, f = self.command, self.state, self.faults
        p = self.model.params
        rate = p.fin_rate_limit
        rudder, stern, bow = c['rudder'], c['stern_plane'], c['bow_planes']
        if rate > 0.0:
            T = p.actuator_time_constant
            rudder = rate_limited(rudder, x[DR], rate, T)
            stern = rate_limited(stern, x[DS], rate, T)
            bow_p = rate_limited(bow, x[DBP], rate, T)
            bow_s = rate_limited(bow, x[DBS], rate, T)
        else:
            bow_p = bow_s = bow
        if not f.holds_faults:
            return (rudder, stern, bow_p, bow_s, c['propeller'])
        t = self.time_ns
        return (f.actuator('rudder', t, rudder, x[DR]),
                f.actuator('stern_plane', t, stern, x[DS]),
                f.actuator('bow_planes', t, bow_p, x[DBP]),
                f.actuator('bow_planes', t, bow_s, x[DBS]),
                f.actuator('propeller', t, c['propeller'], x[N]))

    def step(self, steps: int = 1):
        """``steps`` RK4 steps with the held commands (held over all of them: nothing
        changes them in between). Without faults they are one call of the compiled
        ``model_kernel.rk4_held`` (the fins within their slew rate, as actuator_vector
        gives them); with faults each step takes actuator_vector and the faulted current.
        Raises FloatingPointError at the first step whose state is not finite."""
        if self.faults.holds_faults:
            for _ in range(steps):
                current = self.faults.current(self.time_ns, self.current)
                self.state = self.model.rk4_step(self.state, self.actuator_vector(), self.dt,
                                                 current)
                self.step_index += 1
                self._check_finite()
            return
        c, p = self.command, self.model.params
        x, done = model_kernel.rk4_held(
            tuple(self.state), (c['rudder'], c['stern_plane'], c['bow_planes'], c['propeller']),
            self.dt, tuple(self.current), self.model.kernel_row, steps, p.fin_rate_limit,
            p.actuator_time_constant)
        self.state = list(x)
        self.step_index += done
        self._check_finite()

    def _check_finite(self):
        if not all(map(math.isfinite, self.state)):
            raise FloatingPointError(f'model state became non-finite at t = '
                                     f'{self.time_ns * 1e-9:.3f} s: {self.state}')
