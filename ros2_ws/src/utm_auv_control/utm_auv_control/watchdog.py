"""Input watchdogs of the control loops: when a loop's feedback goes stale it flies a
defined safe output instead, says why, and recovers by itself when fresh data returns.

Time is in seconds on one clock, the node clock (sim time in the sim and lockstep
modes, wall time in real time): ``feed`` gets the time a valid sample *arrived*,
``evaluate`` the time now. Arrival, not the stamp, so a sender with a wrong or old
stamp cannot keep a loop alive. The age of an input is ``t - arrival of its last valid
sample``; the watchdog starts with the first valid sample of any input (a loop that
has never heard from the vehicle is waiting, not failed), and an input never received
counts from then.

``LoopGuard`` is what a controller node (and the offline graph, ``offline_graph.py``)
uses: inputs are fed as valid samples arrive; ``evaluate(t)`` says whether the loop
must fly its safe output, which inputs are stale, and whether that changed at t
('tripped' or 'recovered'). After 'recovered' the caller resets the controller so no
integrator state from before the outage is used. A safe output is a value in the
loop's output unit (propeller rad/s, fins rad); it is validated when the guard is built.

No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping


@dataclass(frozen=True)
class GuardDecision:
    safe: bool                  # True: fly the safe output
    stale: tuple                # the stale inputs, in the order they were declared
    ages: Mapping[str, float]   # s since the last valid sample (or the start) of each input
    transition: str | None      # 'tripped', 'recovered' or None
    reason: str                 # human readable, empty when not safe


class InputWatchdog:
    """Last valid sample time of each input, and which are older than their timeout."""

    def __init__(self, timeouts: Mapping[str, float]):
        for name, timeout in timeouts.items():
            if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) \
                    or not math.isfinite(timeout) or timeout <= 0.0:
                raise ValueError(f'watchdog timeout of {name!r} must be a finite number '
                                 f'> 0 s, got {timeout!r}')
        self.timeouts = dict(timeouts)
        self.last = {name: None for name in self.timeouts}
        self.start = None

    def feed(self, name: str, t: float) -> None:
        """A valid sample of ``name`` arrived at t (s)."""
        if name not in self.last:
            raise KeyError(f'unknown watchdog input {name!r}')
        if not math.isfinite(t):
            return
        if self.start is None:
            self.start = t
        if self.last[name] is None or t > self.last[name]:
            self.last[name] = t

    def ages(self, t: float) -> dict:
        """s since each input's last valid sample (since the start if none; 0 before)."""
        start = t if self.start is None else self.start
        return {name: (t - last if last is not None else t - start)
                for name, last in self.last.items()}

    def stale(self, t: float) -> tuple:
        ages = self.ages(t)
        return tuple(n for n in self.timeouts if ages[n] > self.timeouts[n])


class LoopGuard:
    """Watchdog plus safe-output state machine of one control loop."""

    def __init__(self, inputs: Iterable[str], timeout: float, safe_output: float,
                 output_limit: float = math.inf):
        inputs = tuple(inputs)
        if not inputs:
            raise ValueError('a loop guard needs at least one input')
        if isinstance(safe_output, bool) or not isinstance(safe_output, (int, float)) \
                or not math.isfinite(safe_output) or abs(safe_output) > output_limit:
            raise ValueError(f'safe output must be a finite number within +-{output_limit:g}, '
                             f'got {safe_output!r}')
        self.watchdog = InputWatchdog({name: timeout for name in inputs})
        self.safe_output = float(safe_output)
        self.safe = False
        self.trips = 0
        self.tripped_at = None
        self.last_t = -math.inf

    def set_timeout(self, timeout: float) -> None:
        self.watchdog = _retimed(self.watchdog, timeout)

    def feed(self, name: str, t: float) -> None:
        self.watchdog.feed(name, t)

    def evaluate(self, t: float) -> GuardDecision:
        """The decision at t; t never goes back (an older t is taken as the latest), so
        a sample path and a clock path evaluating in turn cannot flip the state."""
        t = self.last_t = max(t, self.last_t)
        ages = self.watchdog.ages(t)
        stale = self.watchdog.stale(t)
        transition = None
        if stale and not self.safe:
            self.safe, transition = True, 'tripped'
            self.trips += 1
            self.tripped_at = t
        elif not stale and self.safe:
            self.safe, transition = False, 'recovered'
        reason = ''
        if stale:
            last = self.watchdog.last
            reason = 'stale input: ' + ', '.join(
                f'{n} ({"last valid sample " if last[n] is not None else "none received in "}'
                f'{ages[n]:.2f} s{" ago" if last[n] is not None else ""}, timeout '
                f'{self.watchdog.timeouts[n]:g} s)' for n in stale)
        return GuardDecision(self.safe, stale, ages, transition, reason)


def _retimed(old: InputWatchdog, timeout: float) -> InputWatchdog:
    new = InputWatchdog({name: timeout for name in old.timeouts})
    new.last, new.start = dict(old.last), old.start
    return new
