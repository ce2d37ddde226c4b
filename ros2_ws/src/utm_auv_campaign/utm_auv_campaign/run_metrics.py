"""The metrics a campaign keeps of one run, from the offline graph's Trace, with the
project's one implementation of them (utm_auv_control/step_metrics.py: step_metrics,
fin_activity, on_branch). Plain Python, no rclpy. Columns, by metric group:

  manoeuvres    per leg whose setpoint of a loop differs from the leg before it (the
                first leg: from the nominal initial conditions by more than the loop's
                hold band), '<loop>.<leg>.' + overshoot_pct, settling_s (heading in
                +-0.5 deg, depth in +-0.25 m, speed in 2 % of the step: the bands of
                scripts/mission_report.py) and steady_state_error_<unit> (mean over the
                last 10 s of the leg, at most half of it); the leg's window runs from its
                start (as the mission status says) to the next leg's start or the
                mission's end. NaN for a leg the run never reached; settling NaN when
                not settled by the end of the leg. Heading in deg, depth m, speed m/s.
  excursions    max_depth_m, depth_beyond_setpoint_m (largest depth below the deepest
                setpoint of the mission, >= 0), min_altitude_m (above the flat sea
                floor), max_pitch_deg, max_roll_deg: ground truth over the whole run.
  fin_activity  rudder_ / stern_plane_ + reversals_per_min, rms_rate_deg_s, saturated_s
                of the held fin commands over the whole run.
  aborts        state (the mission's last state: completed, aborted, failed, ...),
                abort_reason ('' without an abort), rejected_inputs (supervisor
                rejections), safe_output_trips (the loops' watchdog trips).

The schema (the columns) is the campaign's, the same for every run; a value a run does
not have is NaN.
"""
from __future__ import annotations

import math

import numpy as np

from utm_auv_control.step_metrics import fin_activity, on_branch, step_metrics

DEG = 180.0 / math.pi
# loop -> (Trace attribute, setpoints column, display scale, unit key, absolute band in
# display units or None for the relative 2 % band, hold band in display units)
LOOP_METRICS = {
    'speed': ('speed', 0, 1.0, 'm_s', None, 0.02),
    'heading': ('heading', 1, DEG, 'deg', 0.5, 0.5),
    'depth': ('depth', 2, 1.0, 'm', 0.25, 0.25),
}
STEADY_STATE_WINDOW_S = 10.0
FINS = (('rudder', 1), ('stern_plane', 2))     # Trace.commands columns


def manoeuvres(mission, initial) -> list:
    """(loop, leg index, leg name, setpoint before (None: the initial state), target)
    of every manoeuvre of ``mission`` flown from ``initial`` (InitialConditions)."""
    out = []
    for loop, (_, _, scale, _, _, hold) in LOOP_METRICS.items():
        before = None
        for i, leg in enumerate(mission.legs):
            target = getattr(leg.setpoints, loop)
            if before is None:
                start = getattr(initial, loop)
                if loop == 'heading':
                    start = float(on_branch(start, target))
                if abs(target - start) * scale >= hold:
                    out.append((loop, i, leg.name, None, target))
            elif target != before:
                out.append((loop, i, leg.name, before, target))
            before = target
    return out


def columns(groups, mission, initial) -> list:
    """The metric columns of a campaign, in order."""
    cols = []
    if 'manoeuvres' in groups:
        for loop, _, leg, _, _ in manoeuvres(mission, initial):
            unit = LOOP_METRICS[loop][3]
            cols += [f'{loop}.{leg}.overshoot_pct', f'{loop}.{leg}.settling_s',
                     f'{loop}.{leg}.steady_state_error_{unit}']
    if 'excursions' in groups:
        cols += ['max_depth_m', 'depth_beyond_setpoint_m', 'min_altitude_m',
                 'max_pitch_deg', 'max_roll_deg']
    if 'fin_activity' in groups:
        for fin, _ in FINS:
            cols += [f'{fin}_reversals_per_min', f'{fin}_rms_rate_deg_s', f'{fin}_saturated_s']
    if 'aborts' in groups:
        cols += ['state', 'abort_reason', 'rejected_inputs', 'safe_output_trips']
    return cols


def _nan(x):
    return math.nan if x is None else float(x)


def leg_windows(trace) -> dict:
    """leg index -> (start s, end s) of the legs the run flew."""
    starts = trace.leg_starts
    running = [t for t, s in zip(trace.t, trace.mission_state) if s == 'running']
    end = float(running[-1]) + 0.1 if running else float(trace.t[-1])
    out = {}
    for k, (t, index, _) in enumerate(starts):
        out[index] = (float(t), float(starts[k + 1][0]) if k + 1 < len(starts) else end)
    return out


def run_metrics(trace, groups, mission, initial, nominal_initial, fin_limit: float,
                sea_floor_depth: float) -> dict:
    """The metric columns (``columns``) of one run's ``trace``. ``initial``: the run's
    InitialConditions, ``nominal_initial`` the campaign's (which fixes the schema)."""
    out = {}
    t = trace.t
    if 'manoeuvres' in groups:
        windows = leg_windows(trace)
        for loop, index, leg, before, target in manoeuvres(mission, nominal_initial):
            attr, _, scale, unit, band, _ = LOOP_METRICS[loop]
            key = f'{loop}.{leg}.'
            values = (math.nan, math.nan, math.nan)
            if index in windows:
                t0, t1 = windows[index]
                sel = (t >= t0) & (t < t1)
                y = getattr(trace, attr)[sel]
                if np.count_nonzero(sel) >= 3:
                    y0 = getattr(initial, loop) if before is None else before
                    if loop == 'heading':
                        target = float(on_branch(target, y[-1]))
                        y0 = float(on_branch(y0, y[0]))
                    if y0 != target:
                        m = step_metrics(t[sel], y * scale, initial=y0 * scale,
                                         setpoint=target * scale, t_step=t0, t_end=t1,
                                         absolute_band=band,
                                         steady_state_window=min(STEADY_STATE_WINDOW_S,
                                                                 (t1 - t0) / 2))
                        settle = m.settling_time if band is None else m.settling_time_absolute
                        values = (m.overshoot_percent, _nan(settle), m.steady_state_error)
            out[key + 'overshoot_pct'], out[key + 'settling_s'], \
                out[f'{key}steady_state_error_{unit}'] = values
    if 'excursions' in groups:
        deepest = max(leg.setpoints.depth for leg in mission.legs)
        out['max_depth_m'] = float(trace.depth.max())
        out['depth_beyond_setpoint_m'] = max(0.0, float(trace.depth.max()) - deepest)
        out['min_altitude_m'] = sea_floor_depth - float(trace.depth.max())
        out['max_pitch_deg'] = float(np.abs(trace.pitch).max()) * DEG
        out['max_roll_deg'] = float(np.abs(trace.roll).max()) * DEG
    if 'fin_activity' in groups:
        for fin, col in FINS:
            a = fin_activity(t, trace.commands[:, col] * DEG, limit=fin_limit * DEG)
            out[f'{fin}_reversals_per_min'] = a.reversals_per_minute
            out[f'{fin}_rms_rate_deg_s'] = a.rms_rate
            out[f'{fin}_saturated_s'] = a.time_saturated
    if 'aborts' in groups:
        abort = trace.first_event('supervisor', 'abort: ')
        out['state'] = trace.mission_state[-1]
        out['abort_reason'] = '' if abort is None else abort[1].removeprefix('abort: ')
        out['rejected_inputs'] = sum(1 for _, src, text in trace.events
                                     if src == 'supervisor' and text.startswith('rejected'))
        out['safe_output_trips'] = sum(1 for _, src, text in trace.events
                                       if text.startswith('safe output'))
    return out
