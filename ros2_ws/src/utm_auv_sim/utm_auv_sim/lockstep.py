"""The lockstep barrier: which actuator commands the plant must have before it may
integrate past a given instant, matched by the commands' stamps.

In lockstep the plant publishes the sensor samples of instant t, then waits until every
command channel due at t (channel period divides t) has delivered a command stamped
exactly t; only then does it apply them and integrate on. Arrival order and wall-clock
timing therefore cannot change a result. A command stamped before the instant being
waited for is stale (counted, ignored); one stamped later is kept until its instant.
No rclpy here; stamps are integer nanoseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def channel_divisors(rates_hz: dict, step_rate_hz: float) -> dict:
    """{'rudder': 10.0, 'propeller': 5.0} (Hz) -> {'rudder': divisor, ...}: each
    channel's period in integration steps; every rate must divide the step rate."""
    out = {}
    for name, rate_hz in rates_hz.items():
        if not (rate_hz > 0):
            raise ValueError(f'lockstep_commands: {name} rate must be > 0 Hz, got {rate_hz!r}')
        ratio = step_rate_hz / rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(f'lockstep_commands: {name} rate {rate_hz} Hz must divide the '
                             f'integration rate {step_rate_hz} Hz')
        out[name] = int(round(ratio))
    return out


def parse_channels(entries, step_rate_hz: float) -> dict:
    """['rudder=10', 'propeller=5'] -> {'rudder': divisor, ...} in integration steps
    (the 'channel=rate_hz' form; the plant's parameters are lockstep_commands.<channel>,
    see channel_divisors)."""
    rates = {}
    for entry in entries:
        name, sep, rate = (part.strip() for part in str(entry).partition('='))
        if name in rates:
            raise ValueError(f'lockstep_commands names {name!r} twice')
        try:
            rate_hz = float(rate)
        except ValueError:
            rate_hz = float('nan')
        if not sep or not name or not (rate_hz > 0):
            raise ValueError(f"lockstep_commands entry {entry!r} must be 'channel=rate_hz'")
        rates[name] = rate_hz
        channel_divisors({name: rate_hz}, step_rate_hz)     # the entry's own error first
    return channel_divisors(rates, step_rate_hz)


@dataclass
class CommandBarrier:
    divisors: dict                 # channel -> period in integration steps
    pending: dict = field(default_factory=dict)      # channel -> {stamp_ns: value}
    stale: dict = field(default_factory=dict)        # channel -> count
    timeouts: dict = field(default_factory=dict)     # channel -> count
    waiting_for_ns: int | None = None

    def __post_init__(self):
        for c in self.divisors:
            self.pending.setdefault(c, {})
            self.stale.setdefault(c, 0)
            self.timeouts.setdefault(c, 0)

    def due(self, step_index: int) -> list:
        return [c for c, d in self.divisors.items() if step_index % d == 0]

    def offer(self, channel: str, stamp_ns: int, value: float) -> bool:
        """Store a command; False (and counted) when it is stale."""
        if channel not in self.divisors:
            return True      # not a lockstep channel: applied directly by the caller
        if self.waiting_for_ns is not None and stamp_ns < self.waiting_for_ns:
            self.stale[channel] += 1
            return False
        self.pending[channel][stamp_ns] = value
        return True

    def missing(self, channels, t_ns: int) -> list:
        return [c for c in channels if t_ns not in self.pending[c]]

    def take(self, channels, t_ns: int) -> dict:
        """The commands stamped t_ns for these channels (those present), and forget
        everything older than t_ns."""
        out = {}
        for c in channels:
            box = self.pending[c]
            if t_ns in box:
                out[c] = box.pop(t_ns)
            for s in [s for s in box if s < t_ns]:
                del box[s]
        return out
