"""The fault scenarios of the README fault table: each fault of issue 6 injected into
one mission, flown in the offline graph (utm_auv_bringup.offline_graph: the nodes'
functional core without DDS, deterministic), and measured. Used by
tests/test_fault_reactions.py (which asserts the reactions) and by
scripts/fault_table.py (which writes the README table from the same measurements).

The mission: 1.5 m/s, heading 0, 10 m for 60 s; then a manoeuvre to 20 deg and 15 m
for 60 s. Faults start at t = 55 s, when the vehicle is settled, 5 s before the
manoeuvre (so fin faults meet a manoeuvre). Default sensor errors (seed 0), default
node parameters: input_timeout 1 s, frozen_timeout 2 s, plant command_timeout 2 s,
supervisor max_sensor_age 2 s, propeller_time 3 s, abort action 'surface' at 10 deg.

Two scenarios test the escalation of a diverging abort (supervisor.py: stage 2 abort
gains, stage 3 safe actuators), flown for 180 s: every gain at the top of its range
from the start ('unstable_gains': speed kp, ki; heading kp, ki, kd; depth kp, ki,
k_theta, k_q, and the pitch command limit max_pitch 45 deg), and a stern plane stuck
nose down ('stern_stuck_down'). ``without_escalation`` flies the same with the abort
never escalating (stage 1 only), for comparison.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from utm_auv_control import depth_controller, heading_controller, speed_controller
from utm_auv_control.mission import parse_mission_text
from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.supervisor import Envelope
from utm_auv_sim.faults import parse_faults

T_FAULT = 55.0
DEG = math.pi / 180.0

MISSION = '''
name: fault_study
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 60}}
  - {name: manoeuvre, speed: hold, heading: {deg: 20}, depth: {m: 15}, end: {duration_s: 60}}
'''
DEEP_MISSION = '''
name: near_max_depth
legs:
  - {name: dive, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 24}, end: {duration_s: 120}}
'''


@dataclass(frozen=True)
class Scenario:
    key: str
    title: str                  # the fault, for the table
    entry: str                  # what is injected (mission-file form)
    faults: tuple = ()
    mission: str = MISSION
    envelope: Envelope = Envelope()
    controller_params: tuple = ()      # ((loop, {name: value}), ...)
    duration: float | None = None      # s; None: the mission's


def _s(key, title, entry, mission=MISSION, envelope=Envelope(), controller_params=(),
       duration=None):
    faults = parse_faults(__import__('yaml').safe_load(f'[{entry}]')) if entry else ()
    return Scenario(key, title, entry, faults, mission, envelope, controller_params,
                    duration)


def _top_of_range(module, names):
    return {n: module.PARAMETERS[n].maximum for n in names}


LARGEST_GAINS = (
    ('speed', _top_of_range(speed_controller, ('kp', 'ki'))),
    ('heading', _top_of_range(heading_controller, ('kp', 'ki', 'kd'))),
    ('depth', _top_of_range(depth_controller, ('kp', 'ki', 'k_theta', 'k_q', 'max_pitch'))),
)
ESCALATION_S = 180.0


SCENARIOS = (
    _s('pressure_dropout', 'pressure sensor lost for 5 s',
       '{kind: sensor_dropout, sensor: pressure, at_s: 55, duration_s: 5}'),
    _s('dvl_dropout', 'DVL lost for 5 s',
       '{kind: sensor_dropout, sensor: dvl, at_s: 55, duration_s: 5}'),
    _s('compass_frozen', 'compass frozen for 10 s',
       '{kind: sensor_frozen, sensor: compass, at_s: 55, duration_s: 10}'),
    _s('gyro_bias', 'gyro yaw-rate bias step +0.5 deg/s',
       '{kind: sensor_bias, sensor: gyro, at_s: 55, bias: {deg_s: [0, 0, 0.5]}}'),
    _s('rudder_stuck', 'rudder stuck at +10 deg for 20 s',
       '{kind: fin_stuck, fin: rudder, at_s: 55, duration_s: 20, angle: {deg: 10}}'),
    _s('stern_slow', 'stern plane slowed to 1 deg/s',
       '{kind: fin_slow, fin: stern_plane, at_s: 55, rate: {deg_s: 1}}'),
    _s('propeller_loss', 'propeller lost (shaft stops)',
       '{kind: propeller_loss, at_s: 55, fraction: 1.0}'),
    _s('current_step', 'current step 0.5 m/s towards east',
       '{kind: current_step, at_s: 55, velocity: {m_s: [0, 0.5, 0]}}'),
    _s('depth_killed', 'depth controller killed, restarted after 5 s',
       '{kind: controller_kill, controller: depth_controller, at_s: 55, restart_after_s: 5}'),
    _s('max_depth', 'downward current 0.3 m/s for 10 s at 24 m (max_depth 25 m)',
       '{kind: current_step, at_s: 55, duration_s: 10, velocity: {m_s: [0, 0, 0.3]}}',
       DEEP_MISSION, Envelope(max_depth=25.0)),
    _s('unstable_gains', 'every gain at the top of its range (and max_pitch 45 deg)', '',
       controller_params=LARGEST_GAINS, duration=ESCALATION_S),
    _s('stern_stuck_down', 'stern plane stuck at +10 deg (nose down)',
       '{kind: fin_stuck, fin: stern_plane, at_s: 55, angle: {deg: 10}}',
       duration=ESCALATION_S),
)
BY_KEY = {s.key: s for s in SCENARIOS}


@lru_cache(maxsize=None)
def nominal():
    return OfflineGraph(parse_mission_text(MISSION)).run()


@lru_cache(maxsize=None)
def run(key: str, escalation: bool = True):
    s = BY_KEY[key]
    envelope = s.envelope if escalation else replace(s.envelope, escalation_time=1e9)
    return OfflineGraph(parse_mission_text(s.mission), s.faults, envelope=envelope,
                        controller_params=dict(s.controller_params)).run(s.duration)


def without_escalation(key: str):
    """The scenario with the abort never escalating (stage 1 only)."""
    return run(key, escalation=False)


def after(trace, source, contains='', t0=T_FAULT):
    """Seconds from t0 to the first event of ``source`` containing the text, or None."""
    e = trace.first_event(source, contains, after=t0)
    return None if e is None else round(e[0] - t0, 3)


def heading_error_deg(trace):
    """True heading minus setpoint, deg, wrapped."""
    err = np.remainder(trace.heading - trace.setpoints[:, 1] + math.pi, 2 * math.pi) - math.pi
    return np.degrees(err)


def measure(key: str) -> dict:
    """The numbers the table and the tests use, for one scenario."""
    tr = run(key)
    i0 = tr.at(T_FAULT)
    m = {'final_state': tr.mission_state[-1],
         'max_depth_m': float(tr.depth.max()),
         'max_abs_pitch_deg': float(np.degrees(np.abs(tr.pitch)).max()),
         'max_abs_roll_deg': float(np.degrees(np.abs(tr.roll)).max()),
         'abort_s': after(tr, 'supervisor', 'abort'),
         'abort_reason': (tr.first_event('supervisor', 'abort') or (0, ''))[1]
         .removeprefix('abort: ')}
    if m['abort_s'] is not None:
        ia = tr.at(T_FAULT + m['abort_s'])
        # Rising: depth 10 s and 30 s after the abort, against the depth at the abort.
        m['depth_at_abort_m'] = float(tr.depth[ia])
        m['rise_10s_m'] = float(tr.depth[ia] - tr.depth[min(ia + 100, len(tr.t) - 1)])
        m['rise_30s_m'] = float(tr.depth[ia] - tr.depth[min(ia + 300, len(tr.t) - 1)])
    if key in ('pressure_dropout', 'dvl_dropout', 'compass_frozen'):
        loop = {'pressure_dropout': 'depth', 'dvl_dropout': 'speed',
                'compass_frozen': 'heading'}[key]
        m['loop'] = loop
        m['safe_output_s'] = after(tr, loop, 'safe output')
        m['recovered_s'] = after(tr, loop, 'recovered')
    if key == 'gyro_bias':
        err = heading_error_deg(tr)
        m['heading_error_end_deg'] = float(err[-1])
        m['heading_dev_max_deg'] = float(np.degrees(np.abs(tr.heading[i0:] -
                                                           nominal().heading[i0:])).max())
    if key == 'rudder_stuck':
        err = heading_error_deg(tr)
        m['saturation_warn_s'] = after(tr, 'heading', 'WARN')
        m['heading_error_max_deg'] = float(np.abs(err[i0:]).max())
        i_end = tr.at(T_FAULT + 20.0)
        within = np.nonzero(np.abs(err[i_end:]) > 1.0)[0]
        m['back_within_1deg_s'] = (float(tr.t[i_end + within[-1] + 1] - tr.t[i_end])
                                   if len(within) else 0.0)
    if key == 'stern_slow':
        m['saturation_warn_s'] = after(tr, 'depth', 'WARN')
        m['depth_overshoot_m'] = float(tr.depth[i0:].max() - 15.0)
        m['nominal_overshoot_m'] = float(nominal().depth[i0:].max() - 15.0)
    if key == 'current_step':
        nom = nominal()
        m['depth_dev_max_m'] = float(np.abs(tr.depth[i0:] - nom.depth[i0:]).max())
        m['heading_dev_max_deg'] = float(np.degrees(np.abs(tr.heading[i0:] -
                                                           nom.heading[i0:])).max())
        m['speed_error_end'] = float(tr.speed[-1] - 1.5)
    if key == 'depth_killed':
        m['plant_safe_s'] = after(tr, 'plant', 'stern_plane')
        m['restarted_s'] = after(tr, 'depth', 'restarted')
        dev = tr.depth - nominal().depth
        m['depth_dev_max_m'] = float(np.abs(dev[i0:]).max())
        m['depth_error_end_m'] = float(tr.depth[-1] - tr.setpoints[-1, 2])
    if key == 'propeller_loss':
        m['speed_at_abort_30s'] = float(tr.speed[tr.at(T_FAULT + m['abort_s'] + 30)])
    if key == 'max_depth':
        m['abort_t'] = after(tr, 'supervisor', 'abort', 0.0)
    if key in ('unstable_gains', 'stern_stuck_down'):
        m.update(_escalation(tr, without_escalation(key)))
    return m


def _escalation(tr, stage1_only) -> dict:
    """Stage times (mission time, s) and how the abort goes with and without them."""
    m = {}
    for stage in (2, 3):
        e = tr.first_event('supervisor', f'stage {stage} (')
        m[f'stage{stage}_t'] = None if e is None else round(e[0], 3)
        m[f'stage{stage}_reason'] = '' if e is None else e[1]
    t_abort = tr.first_event('supervisor', 'abort')[0]
    m['abort_t'] = round(t_abort, 3)
    ia, i2 = tr.at(t_abort), tr.at(m['stage2_t'])
    pitch = np.degrees(tr.pitch)
    # Stage 1 alone: the largest pitch of the abort from 10 s after it (the abort's own
    # attitude excursion excluded), and the stern plane's time at its limit in 30 s.
    alone = np.degrees(stage1_only.pitch)
    m['stage1_only_max_pitch_deg'] = float(np.abs(alone[ia + 100:]).max())
    m['stage1_only_stern_at_limit_s'] = float(
        (np.abs(np.degrees(stage1_only.commands[ia:ia + 300, 2])) >= 20.0 - 1e-9).sum() * 0.1)
    m['stage1_only_pitch_end_deg'] = float(alone[-1])
    m['stage1_only_max_depth_m'] = float(stage1_only.depth[ia:].max())
    # With the escalation: from 10 s after stage 2 on.
    m['after_stage2_max_pitch_deg'] = float(np.abs(pitch[i2 + 100:]).max())
    m['stage2_depth_m'] = float(tr.depth[i2])
    m['rise_30s_after_stage2_m'] = float(tr.depth[i2] - tr.depth[min(i2 + 300, len(tr.t) - 1)])
    m['depth_end_m'] = float(tr.depth[-1])
    if m['stage3_t'] is not None:
        i3 = tr.at(m['stage3_t'])
        m['shaft_after_stage3'] = float(np.abs(tr.shaft[i3 + 20:]).max())
        m['stern_cmd_stage3_deg'] = float(np.degrees(tr.commands[i3, 2]))
        # Depth rate over the 10 s before stage 3 and 20-30 s after it.
        m['sink_rate_before_stage3'] = float((tr.depth[i3] - tr.depth[i3 - 100]) / 10.0)
        m['sink_rate_after_stage3'] = float((tr.depth[i3 + 300] - tr.depth[i3 + 200]) / 10.0)
        m['stage1_only_depth_end_m'] = float(stage1_only.depth[-1])
        m['sink_rate_end'] = float((tr.depth[-1] - tr.depth[-101]) / 10.0)
        m['stage1_only_sink_rate_end'] = float(
            (stage1_only.depth[-1] - stage1_only.depth[-101]) / 10.0)
    return m


def _why(reason: str) -> str:
    """'sinking' or 'attitude' from a stage-change reason."""
    return 'depth sinking' if 'sink_margin' in reason else 'attitude beyond the envelope'


def _f(x, unit='s', digits=1):
    return '-' if x is None else f'{x:.{digits}f} {unit}'


@lru_cache(maxsize=None)
def measure_all() -> dict:
    """key -> measure(key) for every scenario, flown by one worker process per core (each
    run is deterministic, so the result does not depend on which worker flies it; the
    workers are spawned, not forked: the caller may hold DDS threads)."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor
    keys = [s.key for s in SCENARIOS]
    workers = max(1, min(len(keys), len(os.sched_getaffinity(0))))
    if workers == 1:
        return {k: measure(k) for k in keys}
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn')) as pool:
        return dict(zip(keys, pool.map(measure, keys)))


def table_rows() -> list:
    """(fault, injected, detection, reaction, outcome) per scenario, from measure()."""
    rows = []
    measured = measure_all()
    for s in SCENARIOS:
        m = measured[s.key]
        abort = (f"supervisor abort after {_f(m['abort_s'])}: “{m['abort_reason']}”"
                 if m['abort_s'] is not None else 'no abort')
        rise = (f"; rises {m['rise_10s_m']:.1f} m in 10 s, {m['rise_30s_m']:.1f} m in 30 s"
                if m['abort_s'] is not None else '')
        k = s.key
        if k in ('pressure_dropout', 'dvl_dropout', 'compass_frozen'):
            safe = {'depth': 'stern plane -5 deg (nose up)', 'speed': 'propeller 1000 rpm',
                    'heading': 'rudder 0'}[m['loop']]
            detect = f"{m['loop']} loop watchdog after {_f(m['safe_output_s'])}"
            react = (f"{m['loop']} loop flies its safe output ({safe}), recovers by itself "
                     f"{_f(m['recovered_s'])} after the fault start; {abort}{rise}")
        elif k == 'gyro_bias':
            detect = 'not detectable (no redundant yaw-rate source)'
            react = (f"heading loop flies on the biased rate: true heading off by "
                     f"{m['heading_error_end_deg']:.1f} deg at the end (at most "
                     f"{m['heading_dev_max_deg']:.1f} deg from the fault-free run); {abort}")
        elif k == 'rudder_stuck':
            detect = f"heading loop saturation WARN after {_f(m['saturation_warn_s'])}"
            react = (f"heading error up to {m['heading_error_max_deg']:.0f} deg (heading is not "
                     f"in the envelope: {abort}); back within 1 deg "
                     f"{_f(m['back_within_1deg_s'])} after the fin is free")
        elif k == 'stern_slow':
            detect = f"depth loop saturation WARN after {_f(m['saturation_warn_s'])}"
            react = (f"15 m step overshoots by {m['depth_overshoot_m']:.2f} m (nominal "
                     f"{m['nominal_overshoot_m']:.2f} m); {abort}")
        elif k == 'propeller_loss':
            detect = f"supervisor (shaft speed vs command) after {_f(m['abort_s'])}"
            react = (f"abort: surface at 10 deg; {m['rise_30s_m']:.1f} m risen in 30 s while "
                     f"coasting ({m['speed_at_abort_30s']:.2f} m/s)")
        elif k == 'current_step':
            detect = 'not a failure: the loops reject it'
            react = (f"heading within {m['heading_dev_max_deg']:.2f} deg and depth within "
                     f"{m['depth_dev_max_m']:.2f} m of the fault-free run; speed error "
                     f"{m['speed_error_end']:+.3f} m/s at the end; {abort}")
        elif k == 'depth_killed':
            detect = (f"plant command watchdog after {_f(m['plant_safe_s'])} "
                      '(stern plane to 0)')
            react = (f"restarted after {_f(m['restarted_s'])}, takes the latched setpoint; "
                     f"depth at most {m['depth_dev_max_m']:.2f} m from the fault-free run, "
                     f"{m['depth_error_end_m']:+.3f} m off the setpoint at the end; {abort}")
        elif k == 'unstable_gains':
            detect = (f"supervisor abort at t = {_f(m['abort_t'])}: “{m['abort_reason']}”; "
                      f"stage 2 (abort gains) at t = {_f(m['stage2_t'])} "
                      f"({_why(m['stage2_reason'])})")
            react = (f"stage 1 alone (the same gains) goes on bang-bang: pitch up to "
                     f"{m['stage1_only_max_pitch_deg']:.1f} deg, stern plane at its limit "
                     f"{m['stage1_only_stern_at_limit_s']:.0f} s of the 30 s after the abort; "
                     f"with stage 2 pitch within ±{m['after_stage2_max_pitch_deg']:.1f} deg "
                     f"from 10 s after it, rises {m['rise_30s_after_stage2_m']:.1f} m in 30 s, "
                     f"{m['depth_end_m']:.1f} m at t = {ESCALATION_S:.0f} s")
        elif k == 'stern_stuck_down':
            detect = (f"supervisor abort at t = {_f(m['abort_t'])}: “{m['abort_reason']}”; "
                      f"stage 2 at t = {_f(m['stage2_t'])}, stage 3 (safe actuators) at "
                      f"t = {_f(m['stage3_t'])} ({_why(m['stage3_reason'])})")
            react = (f"stage 3 stops the propeller (stern plane command "
                     f"{m['stern_cmd_stage3_deg']:.0f} deg, stuck): sinking "
                     f"{m['sink_rate_before_stage3']:.2f} m/s before, "
                     f"{m['sink_rate_after_stage3']:.2f} m/s 20-30 s after, "
                     f"{m['sink_rate_end']:.2f} m/s at t = {ESCALATION_S:.0f} s "
                     f"({m['depth_end_m']:.1f} m); stage 1 alone: "
                     f"{m['stage1_only_sink_rate_end']:.2f} m/s "
                     f"({m['stage1_only_depth_end_m']:.1f} m)")
        else:
            detect = f"supervisor at t = {_f(m['abort_t'])}, the first sample beyond 25 m"
            react = (f"supervisor abort: “{m['abort_reason']}”{rise}; deepest "
                     f"{m['max_depth_m']:.2f} m")
        outcome = (f"{m['final_state']}; depth <= {m['max_depth_m']:.2f} m, "
                   f"pitch within ±{m['max_abs_pitch_deg']:.1f} deg")
        injected = (f'`{s.entry}`' if s.entry else
                    'controller parameters at the top of their ranges' if k == 'unstable_gains'
                    else '')
        rows.append((s.title, injected, detect, react, outcome))
    return rows


def markdown_table() -> str:
    head = ('| fault | injected (mission file `faults:` entry) | detection (after the fault '
            'starts) | reaction | outcome |\n|---|---|---|---|---|\n')
    return head + ''.join('| ' + ' | '.join(r) + ' |\n' for r in table_rows())
