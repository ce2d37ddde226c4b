"""Step-response metrics of a recorded response, plain Python (numpy, no rclpy).

The step goes from ``initial`` to ``setpoint`` at time ``t_step``; only samples at
t >= t_step are used. Every time below is in seconds measured from ``t_step``; every
value is in the unit of the response (m, m/s, rad, ...). For an angle, pass an
unwrapped response (e.g. numpy.unwrap) and a setpoint on the same branch.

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
                     <= band (interpolated), band = 2 % of |step| unless given in the
                     response's unit; 0 if every sample is within the band;
  steady-state error mean of (setpoint - response) over the samples of the final window
                     (default: the last 10 % of the record after t_step).

Not observed within the record is None: rise_time is None when progress never reaches
0.9; settling_time is None when the last sample is outside the band (the response has
not settled by the end of the record). A settling time is only as trustworthy as the
record is long after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

DEFAULT_SETTLING_FRACTION = 0.02     # band half-width, fraction of |step|
DEFAULT_STEADY_STATE_FRACTION = 0.1  # final window, fraction of the record after t_step


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response; times in s from t_step, values in response units.

    step = setpoint - initial (signed). rise_time and settling_time are None when not
    observed within the record (see the module docstring). settling_band is the
    absolute half-width used; steady_state_window the length (s) of the final window.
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


def step_metrics(time: Sequence[float], response: Sequence[float], *,
                 initial: float, setpoint: float, t_step: float = 0.0,
                 settling_fraction: float = DEFAULT_SETTLING_FRACTION,
                 settling_band: float | None = None,
                 steady_state_window: float | None = None) -> StepMetrics:
    """Compute the step-response metrics of ``response`` sampled at ``time`` (s).

    initial, setpoint: values before and after the step (response units), must differ.
    t_step: time of the step (s); samples before it are ignored.
    settling_fraction: settling band half-width as a fraction of |step| (default 2 %).
    settling_band: absolute half-width in response units; overrides settling_fraction.
    steady_state_window: length (s) of the final window for the steady-state error;
        default 10 % of (last time - t_step).
    Raises ValueError for malformed input (lengths, non-finite values, time not
    strictly increasing, fewer than 2 samples after t_step, zero step, bad band/window).
    """
    t, y = _validated(time, response)
    for name, value in (('initial', initial), ('setpoint', setpoint), ('t_step', t_step)):
        if not math.isfinite(value):
            raise ValueError(f'{name} must be finite, got {value!r}')
    step = float(setpoint) - float(initial)
    if step == 0.0:
        raise ValueError('initial and setpoint are equal: there is no step')
    after = t >= t_step
    if np.count_nonzero(after) < 2:
        raise ValueError(f'need at least 2 samples at or after t_step = {t_step!r} s')
    t, y = t[after] - t_step, y[after]
    progress = (y - initial) / step

    t10 = _first_crossing(t, progress, 0.1)
    t90 = _first_crossing(t, progress, 0.9)
    rise_time = t90 - t10 if t90 is not None else None

    peak = int(np.argmax(progress))
    beyond = max(float(progress[peak]) - 1.0, 0.0)

    band = _band(step, settling_fraction, settling_band)
    settling_time = _settling_time(t, y, float(setpoint), band)

    window = _window(t[-1], steady_state_window)
    final = t >= t[-1] - window
    steady_state_error = float(np.mean(setpoint - y[final]))

    return StepMetrics(
        initial=float(initial), setpoint=float(setpoint), step=step, t_step=float(t_step),
        rise_time=rise_time,
        overshoot=beyond * abs(step), overshoot_percent=100.0 * beyond,
        peak_value=float(y[peak]), peak_time=float(t[peak]),
        settling_time=settling_time, settling_band=band,
        steady_state_error=steady_state_error, steady_state_window=window)


def format_metrics(metrics: StepMetrics, unit: str = '') -> str:
    """One-line human-readable summary; ``unit`` is the response's unit (e.g. 'm')."""
    def value(x: float) -> str:
        return f'{x:.4g} {unit}' if unit else f'{x:.4g}'

    m = metrics
    rise = f'rise {m.rise_time:.4g} s' if m.rise_time is not None else 'rise: never reached 90 %'
    if m.settling_time is not None:
        settling = f'settling {m.settling_time:.4g} s (band +-{value(m.settling_band)})'
    else:
        settling = f'not settled within +-{value(m.settling_band)} by the end of the record'
    return (f'step {value(m.initial)} -> {value(m.setpoint)} at t = {m.t_step:g} s: {rise}, '
            f'overshoot {value(m.overshoot)} ({m.overshoot_percent:.3g} %), '
            f'peak {value(m.peak_value)} {m.peak_time:.4g} s after the step, {settling}, '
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


def _band(step: float, fraction: float, absolute: float | None) -> float:
    band = absolute if absolute is not None else fraction * abs(step)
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
