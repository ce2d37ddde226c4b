"""Step-response and actuator-activity metrics of a recorded response, plain Python
(numpy, no rclpy).

Step response (``step_metrics``)
--------------------------------
The step goes from ``initial`` to ``setpoint`` at time ``t_step``; only samples with
t_step <= t < t_end are used (t_end: the end of the manoeuvre, e.g. the start of the
next mission leg, whose own sample belongs to the next manoeuvre; default: every sample
from t_step on, the record ending at its last sample). Every time below is in seconds measured
from ``t_step``; every value is in the unit of the response (m, m/s, rad, ...). For an
angle, pass an unwrapped response and a setpoint on the same branch (``unwrap_angle``,
``on_branch``).

Definitions (``progress`` = (response - initial) / (setpoint - initial), so a negative
step is handled exactly like a positive one):
  rise time          first time progress >= 0.9 minus first time progress >= 0.1,
                     each crossing interpolated linearly between samples;
  peak               the sample with the largest progress (furthest in the direction of
                     the step): its value and its time;
  overshoot          how far the peak lies beyond the setpoint, in the direction of the
                     step: >= 0, in the response's unit and in percent of |step|; 0 when
                     the response never passes the setpoint;
  settling time      the time the response last enters the band |response - setpoint|
                     <= band (interpolated); 0 if every sample is within the band. Two
                     bands: one relative to the step, settling_fraction * |step|
                     (default 2 %), always; and, when ``absolute_band`` is given, one of
                     that fixed half-width in the response's unit (e.g. +-0.25 m);
  steady-state error mean of (setpoint - response) over the samples of the final window
                     of the record, i.e. the end of the manoeuvre: t >= t_end - window
                     (default window: 10 % of t_end - t_step; the last sample when the
                     window holds none).

Not observed within the record is None: rise_time is None when progress never reaches
0.9; a settling time is None when the last sample is outside its band (the response has
not settled by t_end). A settling time is only as trustworthy as the record is long
after it.

Actuator activity (``fin_activity``)
------------------------------------
Of a command sampled at ``time`` (e.g. a fin angle in rad), over the window
[t_start, t_end) (default: first to last sample), duration t_end - t_start:
  reversals          how often the command changes direction: a reversal is counted when
                     the command moves by more than ``hysteresis`` against its current
                     direction from the last extreme (hysteresis 0: every strict change
                     of direction); also per minute of the window;
  RMS rate           root mean square of the rate between consecutive samples,
                     (c[k+1] - c[k]) / (t[k+1] - t[k]), in command units per second;
  time saturated     total time |command| >= limit (to a relative 1e-9, so a command
                     clipped to the limit counts), each sample held until the next
                     (zero-order hold; the last sample holds until t_end, or for no
                     time without one).

Manoeuvres (``setpoint_steps``): each change of a setpoint, with the window it is judged
on, from the change to the next change, the next break (e.g. a mission leg start) or the
end of the record, whichever comes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

DEFAULT_SETTLING_FRACTION = 0.02     # band half-width, fraction of |step|
DEFAULT_STEADY_STATE_FRACTION = 0.1  # final window, fraction of the record after t_step
SATURATION_TOLERANCE = 1e-9          # relative: |command| >= limit (1 - this) is saturated


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response; times in s from t_step, values in response units.

    step = setpoint - initial (signed). rise_time and the settling times are None when
    not observed within the record (see the module docstring). settling_time is in the
    band relative to the step (settling_band = settling_fraction * |step|);
    settling_time_absolute in the band absolute_band (both None when no absolute band
    was asked for). duration is t_end - t_step (s); steady_state_window the length (s) of
    the final window.
    """

    initial: float
    setpoint: float
    step: float
    t_step: float
    rise_time: float | None
    overshoot: float
    overshoot_percent: float
    peak_value: float
    peak_time: float
    settling_time: float | None
    settling_band: float
    steady_state_error: float
    steady_state_window: float
    settling_fraction: float = DEFAULT_SETTLING_FRACTION
    absolute_band: float | None = None
    settling_time_absolute: float | None = None
    duration: float = math.nan


@dataclass(frozen=True)
class FinActivity:
    """Activity of one actuator command over a window (see the module docstring).

    Values in the command's unit (rms_rate per second); duration and time_saturated in s.
    """

    duration: float
    reversals: int
    reversals_per_minute: float
    rms_rate: float
    time_saturated: float
    limit: float
    hysteresis: float = 0.0


@dataclass(frozen=True)
class SetpointStep:
    """One setpoint change and the window it is judged on: [t_step, t_end].

    before is the setpoint in force before the change (None for the first sample).
    """

    t_step: float
    t_end: float
    before: float | None
    target: float


@dataclass(frozen=True)
class ManoeuvreMetrics(StepMetrics):
    """StepMetrics of one manoeuvre of a mission, with its loop, unit and window end
    (t_end, same time base as t_step) and the activity of each actuator in the window
    (``actuators``: name -> FinActivity, in the actuator's display unit); ``source``
    'mission', or 'operator' for a setpoint an operator gave (operator/<loop>)."""

    loop: str = ''
    unit: str = ''
    t_end: float = math.nan
    actuators: dict = field(default_factory=dict)
    source: str = 'mission'


def step_metrics(time: Sequence[float], response: Sequence[float], *,
                 initial: float, setpoint: float, t_step: float = 0.0,
                 t_end: float | None = None,
                 settling_fraction: float = DEFAULT_SETTLING_FRACTION,
                 absolute_band: float | None = None,
                 steady_state_window: float | None = None) -> StepMetrics:
    """Compute the step-response metrics of ``response`` sampled at ``time`` (s).

    initial, setpoint: values before and after the step (response units), must differ.
    t_step: time of the step (s); samples before it are ignored.
    t_end: end of the manoeuvre (s); samples at or after it are ignored (default: none).
    settling_fraction: relative settling band half-width, fraction of |step| (2 %).
    absolute_band: also the settling time in this band (response units), e.g. 0.25 m.
    steady_state_window: length (s) of the final window for the steady-state error;
        default 10 % of (t_end - t_step).
    Raises ValueError for malformed input (lengths, non-finite values, time not
    strictly increasing, fewer than 2 samples in [t_step, t_end), zero step, bad
    band/window).
    """
    t, y = _validated(time, response)
    for name, value in (('initial', initial), ('setpoint', setpoint), ('t_step', t_step)):
        if not math.isfinite(value):
            raise ValueError(f'{name} must be finite, got {value!r}')
    if t_end is not None and not (math.isfinite(t_end) and t_end > t_step):
        raise ValueError(f't_end must be finite and > t_step, got {t_end!r}')
    step = float(setpoint) - float(initial)
    if step == 0.0:
        raise ValueError('initial and setpoint are equal: there is no step')
    inside = t >= t_step
    if t_end is not None:
        inside &= t < t_end
    if np.count_nonzero(inside) < 2:
        raise ValueError(f'need at least 2 samples in [t_step, t_end) = [{t_step!r}, '
                         f'{t_end!r}) s')
    t, y = t[inside] - t_step, y[inside]
    duration = float(t_end - t_step) if t_end is not None else float(t[-1])
    record_end = duration if t_end is not None else float(t[-1])
    progress = (y - initial) / step

    t10 = _first_crossing(t, progress, 0.1)
    t90 = _first_crossing(t, progress, 0.9)
    rise_time = t90 - t10 if t90 is not None else None

    peak = int(np.argmax(progress))
    beyond = max(float(progress[peak]) - 1.0, 0.0)

    if not (math.isfinite(settling_fraction) and settling_fraction > 0.0):
        raise ValueError(f'settling_fraction must be finite and > 0, got {settling_fraction!r}')
    band = _band(settling_fraction * abs(step))
    settling_time = _settling_time(t, y, float(setpoint), band)
    settling_time_absolute = None
    if absolute_band is not None:
        absolute_band = _band(absolute_band)
        settling_time_absolute = _settling_time(t, y, float(setpoint), absolute_band)

    window = _window(duration, steady_state_window)
    final = t >= record_end - window
    if not np.any(final):
        final[-1] = True
    steady_state_error = float(np.mean(setpoint - y[final]))

    return StepMetrics(
        initial=float(initial), setpoint=float(setpoint), step=step, t_step=float(t_step),
        rise_time=rise_time,
        overshoot=beyond * abs(step), overshoot_percent=100.0 * beyond,
        peak_value=float(y[peak]), peak_time=float(t[peak]),
        settling_time=settling_time, settling_band=band,
        steady_state_error=steady_state_error, steady_state_window=window,
        settling_fraction=float(settling_fraction), absolute_band=absolute_band,
        settling_time_absolute=settling_time_absolute, duration=duration)


def fin_activity(time: Sequence[float], command: Sequence[float], *, limit: float,
                 t_start: float | None = None, t_end: float | None = None,
                 hysteresis: float = 0.0) -> FinActivity:
    """Reversals, RMS rate and time saturated of ``command`` sampled at ``time`` (s),
    over [t_start, t_end) (default: the whole record). ``limit``: saturation magnitude
    (> 0, command units); ``hysteresis`` (>= 0): smallest counter-movement counted as a
    reversal. Raises ValueError for malformed input or fewer than 2 samples."""
    t, c = _validated(time, command)
    if not (math.isfinite(limit) and limit > 0.0):
        raise ValueError(f'limit must be finite and > 0, got {limit!r}')
    if not (math.isfinite(hysteresis) and hysteresis >= 0.0):
        raise ValueError(f'hysteresis must be finite and >= 0, got {hysteresis!r}')
    inside = np.ones(t.shape, dtype=bool)
    if t_start is not None:
        inside &= t >= t_start
    if t_end is not None:
        inside &= t < t_end
    t, c = t[inside], c[inside]
    if len(t) < 2:
        raise ValueError('need at least 2 command samples in the window')
    start = float(t[0]) if t_start is None else float(t_start)
    stop = float(t[-1]) if t_end is None else float(t_end)
    duration = stop - start
    reversals = _reversals(c, float(hysteresis))
    rate = np.diff(c) / np.diff(t)
    held = np.diff(np.append(t, stop))
    saturated = np.abs(c) >= limit * (1.0 - SATURATION_TOLERANCE)
    return FinActivity(duration=duration, reversals=reversals,
                       reversals_per_minute=60.0 * reversals / duration,
                       rms_rate=float(np.sqrt(np.mean(rate * rate))),
                       time_saturated=float(np.sum(held[saturated])), limit=float(limit),
                       hysteresis=float(hysteresis))


def setpoint_steps(time: Sequence[float], setpoint: Sequence[float], *,
                   t_end: float, breaks: Sequence[float] = ()) -> list:
    """Each change of a (step-function) setpoint sampled at ``time``, as SetpointStep:
    the first sample and every sample whose value differs from the previous one. Its
    window ends at the next change, the first of ``breaks`` after it, or ``t_end``,
    whichever is earliest. Samples at or after t_end start no step."""
    t, y = _validated(time, setpoint)
    if not math.isfinite(t_end):
        raise ValueError(f't_end must be finite, got {t_end!r}')
    cuts = np.sort(np.asarray([b for b in breaks if math.isfinite(b)], dtype=float))
    changes = [k for k in range(len(t)) if (k == 0 or y[k] != y[k - 1]) and t[k] < t_end]
    out = []
    for i, k in enumerate(changes):
        end = float(t_end)
        if i + 1 < len(changes):
            end = min(end, float(t[changes[i + 1]]))
        later = cuts[cuts > t[k]]
        if later.size:
            end = min(end, float(later[0]))
        out.append(SetpointStep(t_step=float(t[k]), t_end=end,
                                before=float(y[k - 1]) if k > 0 else None,
                                target=float(y[k])))
    return out


def wrap_pi(angle):
    """Angle(s) in rad wrapped to [-pi, pi)."""
    return np.remainder(np.asarray(angle, dtype=float) + math.pi, 2.0 * math.pi) - math.pi


def unwrap_angle(angle) -> np.ndarray:
    """A continuous angle (rad) from a wrapped one: no 2 pi jumps between samples."""
    return np.unwrap(np.asarray(angle, dtype=float))


def on_branch(angle, reference):
    """``angle`` (rad) moved by whole turns to lie within pi of ``reference``
    (elementwise; exactly ``angle`` when it already does): a setpoint drawn or judged on
    the branch of a continuous response."""
    angle = np.asarray(angle, dtype=float)
    turns = np.round((np.asarray(reference, dtype=float) - angle) / (2.0 * math.pi))
    return angle + 2.0 * math.pi * turns


def format_metrics(metrics: StepMetrics, unit: str = '') -> str:
    """One-line human-readable summary; ``unit`` is the response's unit (e.g. 'm')."""
    def value(x: float) -> str:
        return f'{x:.4g} {unit}' if unit else f'{x:.4g}'

    def settling(t, band):
        if t is None:
            return f'not settled within +-{value(band)} by the end'
        return f'settling {t:.4g} s (+-{value(band)})'

    m = metrics
    rise = f'rise {m.rise_time:.4g} s' if m.rise_time is not None else 'rise: never reached 90 %'
    bands = settling(m.settling_time, m.settling_band)
    if m.absolute_band is not None:
        bands += ', ' + settling(m.settling_time_absolute, m.absolute_band)
    return (f'step {value(m.initial)} -> {value(m.setpoint)} at t = {m.t_step:g} s: {rise}, '
            f'overshoot {value(m.overshoot)} ({m.overshoot_percent:.3g} %), '
            f'peak {value(m.peak_value)} {m.peak_time:.4g} s after the step, {bands}, '
            f'steady-state error {value(m.steady_state_error)} '
            f'(last {m.steady_state_window:.4g} s)')


def _validated(time: Sequence[float], response: Sequence[float]) -> tuple:
    t = np.asarray(time, dtype=float)
    y = np.asarray(response, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise ValueError(f'time and response must be 1-D and of equal length, got shapes '
                         f'{t.shape} and {y.shape}')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError('time and response must be finite (no NaN or Inf)')
    if np.any(np.diff(t) <= 0.0):
        raise ValueError('time must be strictly increasing')
    return t, y


def _first_crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float | None:
    """First time progress >= level, interpolated linearly; None if never."""
    above = np.flatnonzero(progress >= level)
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    fraction = (level - progress[k - 1]) / (progress[k] - progress[k - 1])
    return float(t[k - 1] + fraction * (t[k] - t[k - 1]))


def _band(band: float) -> float:
    if not (math.isfinite(band) and band > 0.0):
        raise ValueError(f'settling band must be finite and > 0, got {band!r}')
    return float(band)


def _settling_time(t: np.ndarray, y: np.ndarray, setpoint: float, band: float) -> float | None:
    """Time the response last enters the band; 0 if always inside, None if it ends outside."""
    outside = np.flatnonzero(np.abs(y - setpoint) > band)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == len(y) - 1:
        return None
    edge = setpoint + math.copysign(band, y[k] - setpoint)
    fraction = (y[k] - edge) / (y[k] - y[k + 1])
    return float(t[k] + fraction * (t[k + 1] - t[k]))


def _window(duration: float, window: float | None) -> float:
    if window is None:
        return DEFAULT_STEADY_STATE_FRACTION * duration
    if not (math.isfinite(window) and window > 0.0):
        raise ValueError(f'steady_state_window must be finite and > 0 s, got {window!r}')
    return float(window)


def _reversals(c: np.ndarray, hysteresis: float) -> int:
    """Changes of direction by more than ``hysteresis`` from the last extreme."""
    direction = 0           # +1 rising, -1 falling, 0 not yet moved
    extreme = float(c[0])
    count = 0
    for v in c[1:].tolist():
        if direction >= 0 and v > extreme and (direction > 0 or v - extreme > hysteresis):
            direction, extreme = 1, v
        elif direction <= 0 and v < extreme and (direction < 0 or extreme - v > hysteresis):
            direction, extreme = -1, v
        elif direction > 0 and extreme - v > hysteresis:
            count, direction, extreme = count + 1, -1, v
        elif direction < 0 and v - extreme > hysteresis:
            count, direction, extreme = count + 1, 1, v
    return count
