"""Health of one node, as it goes into a diagnostic_msgs/DiagnosticStatus: a level
(OK / WARN / ERROR, the DiagnosticStatus codes 0 / 1 / 2), one-line reason and values.

What each level means for a control loop:
  ERROR  an input is stale: the loop flies its safe output (see ``watchdog.py``);
         an untrusted publisher sent on an input since the last report (ignored)
  WARN   the output has been saturated for longer than ``saturation_warn_time``;
         an update took longer than the control period (loop overrun);
         inputs or parameter sets were rejected since the last report
  OK     otherwise
Several conditions are joined in the message, the level is the worst of them.
Times in s on the loop's clock. No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = ('OK', 'WARN', 'ERROR')


@dataclass
class Health:
    """Conditions reported by a node; ``report(t)`` gives (level, message, values)."""

    saturation_warn_time: float = 5.0
    stale_reason: str = ''
    saturated_since: float | None = None
    overruns: int = 0
    worst_update_s: float = 0.0
    rejected: int = 0
    rejected_reported: int = 0
    last_rejection: str = ''
    intrusions: int = 0
    intrusions_reported: int = 0
    last_intrusion: str = ''

    def saturation(self, t: float, saturated: bool) -> None:
        if not saturated:
            self.saturated_since = None
        elif self.saturated_since is None:
            self.saturated_since = t

    def update_time(self, seconds: float, period: float) -> None:
        self.worst_update_s = max(self.worst_update_s, seconds)
        if seconds > period:
            self.overruns += 1

    def intrusion(self, reason: str) -> None:
        """An untrusted publisher on an input (its messages are not used): an ERROR in
        the next report."""
        self.intrusions += 1
        self.last_intrusion = reason

    def reject(self, reason: str) -> None:
        self.rejected += 1
        self.last_rejection = reason

    def report(self, t: float, timing: bool = True) -> tuple[int, str, dict]:
        """Level, message and values at t; ``timing`` False leaves out what depends on
        the machine rather than the run (overruns and update durations: lockstep)."""
        level, parts = OK, []
        if self.stale_reason:
            level = ERROR
            parts.append('safe output: ' + self.stale_reason)
        if self.saturated_since is not None and \
                t - self.saturated_since > self.saturation_warn_time:
            level = max(level, WARN)
            parts.append(f'output saturated for {t - self.saturated_since:.1f} s')
        if self.overruns and timing:
            level = max(level, WARN)
            parts.append(f'{self.overruns} loop overruns (worst update '
                         f'{self.worst_update_s * 1e3:.1f} ms)')
        if self.intrusions > self.intrusions_reported:
            level = ERROR
            parts.append(self.last_intrusion)
            self.intrusions_reported = self.intrusions
        if self.rejected > self.rejected_reported:
            level = max(level, WARN)
            parts.append(f'{self.rejected - self.rejected_reported} inputs rejected, last: '
                         f'{self.last_rejection}')
            self.rejected_reported = self.rejected
        values = {'rejected_inputs': self.rejected, 'untrusted_publishers': self.intrusions,
                  **({'overruns': self.overruns,
                      'worst_update_ms': round(self.worst_update_s * 1e3, 3)} if timing else {}),
                  'saturated_for_s': (round(t - self.saturated_since, 3)
                                      if self.saturated_since is not None else 0.0)}
        self.overruns = 0
        return level, '; '.join(parts) if parts else 'OK', values
