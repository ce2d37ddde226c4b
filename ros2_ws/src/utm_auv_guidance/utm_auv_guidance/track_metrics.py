"""How well a track follows its route: per segment cross-track error RMS, maximum and
steady state, time to converge to the line, turn overshoot at the waypoint before it
(plain Python with numpy, no rclpy).

Inputs are time series at the samples of a flight: time t (s), a position north/east
(m: the true one from the simulator, or the dead-reckoned one) and the index of the
segment the guidance was flying (-1: none), with the route's points (p0 first). Errors
are those of los_guidance.segment_errors (+ to starboard of the segment).

Per segment (``SegmentMetrics``):
  rms_m, max_m       over every sample of the segment
  steady_m           the mean cross-track error (signed) where the along-track position
                     is in the last ``1 - steady_from`` of the segment (default: the
                     second half): the offset a current leaves; steady_max_m its |max|
  converge_s         time from the segment's start until |e| stays within band_m (1 m)
                     for the rest of the segment (None: it never does)
  overshoot_m        how far the track crosses to the other side of the new line after
                     the turn onto it: max(0, max(-sign(e0) e)) with e0 the error at the
                     segment's start (0 when it started on the line)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .los_guidance import segment_errors


@dataclass(frozen=True)
class SegmentMetrics:
    segment: int
    start_s: float
    end_s: float
    samples: int
    rms_m: float
    max_m: float
    steady_m: float
    steady_max_m: float
    converge_s: float | None
    overshoot_m: float


def errors_on_route(points, segment, north, east) -> tuple:
    """(along-track, cross-track) arrays (m) of each sample on its segment (NaN where
    the segment index is -1)."""
    segment = np.asarray(segment, dtype=int)
    s = np.full(len(segment), np.nan)
    e = np.full(len(segment), np.nan)
    for i, k in enumerate(segment):
        if 0 <= k < len(points) - 1:
            s[i], e[i], _, _ = segment_errors(points[k], points[k + 1], north[i], east[i])
    return s, e


def segment_metrics(t, points, segment, north, east, *, steady_from: float = 0.5,
                    band_m: float = 1.0) -> list:
    """SegmentMetrics of every segment flown (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    segment = np.asarray(segment, dtype=int)
    s, e = errors_on_route(points, segment, np.asarray(north), np.asarray(east))
    out = []
    for k in range(len(points) - 1):
        idx = np.flatnonzero(segment == k)
        if not len(idx):
            continue
        ek, sk, tk = e[idx], s[idx], t[idx]
        length = float(np.hypot(*np.subtract(points[k + 1], points[k])))
        steady = sk >= steady_from * length
        outside = np.flatnonzero(np.abs(ek) > band_m)
        if not len(outside):
            converge = 0.0
        elif outside[-1] == len(idx) - 1:
            converge = None
        else:
            converge = float(tk[outside[-1] + 1] - tk[0])
        side = np.sign(ek[0])
        overshoot = float(max(0.0, np.max(-side * ek))) if side != 0 else 0.0
        out.append(SegmentMetrics(
            segment=k, start_s=float(tk[0]), end_s=float(tk[-1]), samples=len(idx),
            rms_m=float(np.sqrt(np.mean(ek ** 2))), max_m=float(np.max(np.abs(ek))),
            steady_m=float(np.mean(ek[steady])) if steady.any() else float('nan'),
            steady_max_m=float(np.max(np.abs(ek[steady]))) if steady.any() else float('nan'),
            converge_s=converge, overshoot_m=overshoot))
    return out
