"""Pairing of stamped inputs, so that a control update does not depend on the order
in which messages arrive.

A controller is triggered by its primary input (compass for heading, pressure for
depth, DVL for speed) and needs the secondary inputs measured at the same instant
(gyro, inclinometer). ``StampSync`` releases a primary sample only when every
secondary input has a sample within ``slop`` seconds of its stamp (the nearest one
is used), or when a later secondary sample proves none will come (then that input is
reported missing for this update). With ``slop = 0`` (simulation, where the plant
stamps all sensors on one time base) the pairing is exact.

No rclpy here; stamps are integer nanoseconds.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class SyncedSample:
    stamp_ns: int
    primary: object
    secondary: dict        # name -> sample (None when no sample was close enough)


class StampSync:
    def __init__(self, secondary_names, slop_ns: int = 0, history: int = 64):
        if slop_ns < 0:
            raise ValueError('slop must be >= 0')
        self.slop_ns = int(slop_ns)
        self._secondary = {name: deque(maxlen=history) for name in secondary_names}
        self._pending = deque(maxlen=history)   # (stamp, primary) in stamp order

    def add_secondary(self, name: str, stamp_ns: int, sample) -> list:
        buf = self._secondary[name]
        if buf and stamp_ns <= buf[-1][0]:
            # Out-of-order or repeated stamp: insert in order, keep the newest value.
            items = [s for s in buf if s[0] != stamp_ns] + [(stamp_ns, sample)]
            items.sort(key=lambda s: s[0])
            buf.clear()
            buf.extend(items)
        else:
            buf.append((stamp_ns, sample))
        return self._release()

    def add_primary(self, stamp_ns: int, sample) -> list:
        self._pending.append((stamp_ns, sample))
        if len(self._pending) > 1 and self._pending[-2][0] > stamp_ns:
            self._pending = deque(sorted(self._pending, key=lambda s: s[0]),
                                  maxlen=self._pending.maxlen)
        return self._release()

    def _match(self, name: str, stamp_ns: int):
        """(done, sample): done is False while a closer sample may still arrive."""
        buf = self._secondary[name]
        if not buf:
            return False, None
        slop = self.slop_ns
        low, high = stamp_ns - slop, stamp_ns + slop
        best_d = best = None
        # The buffer is in stamp order: look only at the stamps within the slop, from
        # the newest back; on a tie the earlier stamp wins.
        for t, sample in reversed(buf):
            if t > high:
                continue
            if t < low:
                break
            d = abs(t - stamp_ns)
            if best_d is None or d <= best_d:
                best_d, best = d, sample
        newest = buf[-1][0]
        if best_d is not None and (best_d == 0 or newest >= high):
            return True, best
        if newest > high:
            return True, None
        return False, None

    def _release(self) -> list:
        out = []
        while self._pending:
            stamp_ns, primary = self._pending[0]
            matched = {}
            for name in self._secondary:
                done, sample = self._match(name, stamp_ns)
                if not done:
                    return out
                matched[name] = sample
            self._pending.popleft()
            out.append(SyncedSample(stamp_ns, primary, matched))
        return out
