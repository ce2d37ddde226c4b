"""Input watchdogs of the control loops: when a loop's feedback goes stale it flies a
defined safe output instead, says why, and recovers by itself when fresh data returns.

Time is in seconds on one clock, the node clock (sim time in the sim and lockstep
modes, wall time in real time): ``feed`` gets the time a valid sample *arrived*,
``evaluate`` the time now. Arrival, not the stamp, so a sender with a wrong or old
stamp cannot keep a loop alive. The age of an input is ``t - arrival of its last valid
sample``; the watchdog starts with the first valid sample of any input (a loop that
has never heard from the vehicle is waiting, not failed), and an input never received
counts from then. A frozen sensor still sends samples: an input whose value has not
changed at all for ``frozen_timeout`` s is stale too (real sensors have noise; 0 = no
frozen check). Its age is then the time since the value last changed.

``LoopGuard`` is what a control loop uses (``loop_runtime.py``, behind the controller
nodes; ``offline_graph.py``): inputs are fed as valid samples arrive; ``evaluate(t)``
says whether the loop must fly its safe output, which inputs are stale, and whether that
changed at t ('tripped' or 'recovered'). After 'recovered' the caller resets the
controller so no integrator state from before the outage is used. A safe output is a
value in the loop's output unit (propeller rad/s, fins rad); it is validated when the
guard is built.
With a ``Plausibility`` (``plausibility.py``) the guard also checks each sample's value
before it counts: an implausible sample does not feed the watchdog (it is as if it had
not arrived), and ``feed`` returns the verdict so that the caller can report it.

No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping

from .plausibility import ACCEPTED, Plausibility, Verdict


@dataclass(frozen=True)
class GuardDecision:
    safe: bool                  # True: fly the safe output
    stale: tuple                # the stale inputs, in the order they were declared
    ages: Mapping[str, float]   # s since the last valid sample (or the start) of each input
    transition: str | None      # 'tripped', 'recovered' or None
    reason: str                 # human readable, empty when not safe


class InputWatchdog:
    """Last valid sample time of each input, and which are older than their timeout."""

    def __init__(self, timeouts: Mapping[str, float], frozen_timeout: float = 0.0):
        for name, timeout in timeouts.items():
            if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) \
                    or not math.isfinite(timeout) or timeout <= 0.0:
                raise ValueError(f'watchdog timeout of {name!r} must be a finite number '
                                 f'> 0 s, got {timeout!r}')
        if isinstance(frozen_timeout, bool) or not isinstance(frozen_timeout, (int, float)) \
                or not math.isfinite(frozen_timeout) or frozen_timeout < 0.0:
            raise ValueError(f'frozen_timeout must be a finite number >= 0 s, '
                             f'got {frozen_timeout!r}')
        self.timeouts = dict(timeouts)
        self.frozen_timeout = float(frozen_timeout)
        self.last = {name: None for name in self.timeouts}
        self.value = {name: None for name in self.timeouts}
        self.changed = {name: None for name in self.timeouts}
        self.start = None

    def feed(self, name: str, t: float, value=None) -> None:
        """A valid sample of ``name`` with ``value`` (any comparable; None = not
        checked for freezing) arrived at t (s)."""
        if name not in self.last:
            raise KeyError(f'unknown watchdog input {name!r}')
        if not math.isfinite(t):
            return
        if self.start is None:
            self.start = t
        if self.last[name] is None or t > self.last[name]:
            self.last[name] = t
        if value is None or value != self.value[name] or self.changed[name] is None:
            self.value[name] = value
            self.changed[name] = t

    def frozen(self, name: str, t: float) -> bool:
        """True when samples kept arriving with exactly the same value for longer than
        frozen_timeout (a sensor that stopped sending is stale, not frozen)."""
        c, last = self.changed[name], self.last[name]
        return (self.frozen_timeout > 0.0 and c is not None and self.value[name] is not None
                and last - c > self.frozen_timeout)

    def ages(self, t: float) -> dict:
        """s since each input's last valid sample (since the start if none; 0 before);
        for a frozen input, since its value last changed."""
        start = t if self.start is None else self.start
        out = {}
        for name, last in self.last.items():
            if self.frozen(name, t):
                last = self.changed[name]
            out[name] = t - last if last is not None else t - start
        return out

    def stale(self, t: float) -> tuple:
        ages = self.ages(t)
        return tuple(n for n in self.timeouts
                     if ages[n] > self.timeouts[n] or self.frozen(n, t))


class LoopGuard:
    """Watchdog plus safe-output state machine of one control loop."""

    def __init__(self, inputs: Iterable[str], timeout: float, safe_output: float,
                 output_limit: float = math.inf, frozen_timeout: float = 0.0,
                 plausibility: Plausibility | None = None):
        inputs = tuple(inputs)
        if not inputs:
            raise ValueError('a loop guard needs at least one input')
        if isinstance(safe_output, bool) or not isinstance(safe_output, (int, float)) \
                or not math.isfinite(safe_output) or abs(safe_output) > output_limit:
            raise ValueError(f'safe output must be a finite number within +-{output_limit:g}, '
                             f'got {safe_output!r}')
        self.watchdog = InputWatchdog({name: timeout for name in inputs}, frozen_timeout)
        self.safe_output = float(safe_output)
        self.plausibility = plausibility
        self.safe = False
        self.trips = 0
        self.last_t = -math.inf

    def set_timeout(self, timeout: float) -> None:
        """A new staleness timeout for every input (the history is kept)."""
        InputWatchdog({'timeout': timeout})            # the same validation
        self.watchdog.timeouts = {name: timeout for name in self.watchdog.timeouts}

    def feed(self, name: str, t: float, value=None, stamp: float | None = None) -> Verdict:
        """A sample of ``name`` with ``value`` arrived at t (s); ``stamp`` (s, default t)
        is its measurement time, for the plausibility rate checks. Only a plausible
        sample (every sample without a Plausibility, or with value None) feeds the
        watchdog; the verdict says which."""
        if self.plausibility is not None and value is not None:
            verdict = self.plausibility.check(name, t if stamp is None else stamp, value)
            if not verdict.ok:
                return verdict
        self.watchdog.feed(name, t, value)
        return ACCEPTED

    def evaluate(self, t: float) -> GuardDecision:
        """The decision at t; t never goes back (an older t is taken as the latest), so
        a sample path and a clock path evaluating in turn cannot flip the state."""
        t = self.last_t = max(t, self.last_t)
        wd = self.watchdog
        ages = wd.ages(t)
        stale = tuple(n for n, timeout in wd.timeouts.items()
                      if ages[n] > timeout or wd.frozen(n, t))     # wd.stale(t)
        transition = None
        if stale and not self.safe:
            self.safe, transition = True, 'tripped'
            self.trips += 1
        elif not stale and self.safe:
            self.safe, transition = False, 'recovered'
        reason = ''
        if stale:
            parts = []
            for n in stale:
                if wd.frozen(n, t):
                    parts.append(f'{n} (frozen: same value for {ages[n]:.2f} s, frozen_timeout '
                                 f'{wd.frozen_timeout:g} s)')
                elif wd.last[n] is None:
                    parts.append(f'{n} (none received in {ages[n]:.2f} s, timeout '
                                 f'{wd.timeouts[n]:g} s)')
                else:
                    parts.append(f'{n} (last valid sample {ages[n]:.2f} s ago, timeout '
                                 f'{wd.timeouts[n]:g} s)')
            reason = 'stale input: ' + ', '.join(parts)
        return GuardDecision(self.safe, stale, ages, transition, reason)
