"""Periodic work on a node clock: the one scheduler of the loops and the mission node.

``Periodic.due(now_ns, period_ns)`` is True once per period of the clock the caller
passes (the node clock: wall time, or sim time from /clock with use_sim_time). The
period is given at every call, so a run-time change of it (``control_period``,
``check_period``) applies from the next due time on.

- Free (``aligned=False``): the next due time is ``now + period`` (a late call does not
  make up the lost periods: periodic checks, not samples).
- Aligned (``aligned=True``, lockstep): due at the first call at or after each multiple
  of the period, so that what is due depends only on the sample stamps, not on when the
  calls came.
- The clock jumping back by more than a period (a restarted simulator's sim time starts
  again at 0) makes it due at once and starts the schedule again from there; a smaller
  step back waits for the due time as before. The clock jumping forward is simply late.

No rclpy here; times in integer ns.
"""

from __future__ import annotations


class Periodic:
    def __init__(self, aligned: bool = False):
        self.aligned = aligned
        self.next_ns: int | None = None

    def due(self, now_ns: int, period_ns: int) -> bool:
        """True when the work is due at ``now_ns`` (and schedules the next time)."""
        if period_ns <= 0:
            raise ValueError(f'period must be positive, got {period_ns} ns')
        nxt = self.next_ns
        if nxt is not None and nxt - 2 * period_ns <= now_ns < nxt:
            return False
        self.next_ns = (now_ns // period_ns + 1) * period_ns if self.aligned \
            else now_ns + period_ns
        return True

    def reset(self) -> None:
        """Due at the next call."""
        self.next_ns = None
