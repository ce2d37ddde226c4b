"""The fault scenarios of the README fault table: each fault of issue 6 injected into
one mission, flown in the offline graph (utm_auv_control.offline_graph: the nodes'
functional core without DDS, deterministic), and measured. Used by
tests/test_fault_reactions.py (which asserts the reactions) and by
scripts/fault_table.py (which writes the README table from the same measurements).

The mission: 1.5 m/s, heading 0, 10 m for 60 s; then a manoeuvre to 20 deg and 15 m
for 60 s. Faults start at t = 55 s, when the vehicle is settled, 5 s before the
manoeuvre (so fin faults meet a manoeuvre). Default sensor errors (seed 0), default
node parameters: input_timeout 1 s, frozen_timeout 2 s, plant command_timeout 2 s,
supervisor max_sensor_age 2 s, propeller_time 3 s, abort action 'surface' at 10 deg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from utm_auv_control.mission import parse_mission_text
from utm_auv_control.offline_graph import OfflineGraph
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
name: too_deep
legs:
  - {name: dive, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 30}, end: {duration_s: 120}}
'''


@dataclass(frozen=True)
class Scenario:
    key: str
    title: str                  # the fault, for the table
    entry: str                  # what is injected (mission-file form)
    faults: tuple = ()
    mission: str = MISSION
    envelope: Envelope = Envelope()


def _s(key, title, entry, mission=MISSION, envelope=Envelope()):
    faults = parse_faults(__import__('yaml').safe_load(f'[{entry}]')) if entry else ()
    return Scenario(key, title, entry, faults, mission, envelope)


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
    _s('max_depth', 'mission deeper than max_depth (30 m vs 25 m)', '', DEEP_MISSION,
       Envelope(max_depth=25.0)),
)
BY_KEY = {s.key: s for s in SCENARIOS}


@lru_cache(maxsize=None)
def nominal():
    return OfflineGraph(parse_mission_text(MISSION)).run()


@lru_cache(maxsize=None)
def run(key: str):
    s = BY_KEY[key]
    return OfflineGraph(parse_mission_text(s.mission), s.faults, envelope=s.envelope).run()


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
    return m


def _f(x, unit='s', digits=1):
    return '-' if x is None else f'{x:.{digits}f} {unit}'


def table_rows() -> list:
    """(fault, injected, detection, reaction, outcome) per scenario, from measure()."""
    rows = []
    for s in SCENARIOS:
        m = measure(s.key)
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
        else:
            detect = f"supervisor at t = {_f(m['abort_t'])}, the first sample beyond 25 m"
            react = (f"supervisor abort: “{m['abort_reason']}”{rise}; deepest "
                     f"{m['max_depth_m']:.2f} m")
        outcome = (f"{m['final_state']}; depth <= {m['max_depth_m']:.2f} m, "
                   f"pitch within ±{m['max_abs_pitch_deg']:.1f} deg")
        rows.append((s.title, f'`{s.entry}`' if s.entry else 'mission to 30 m, max_depth 25 m',
                     detect, react, outcome))
    return rows


def markdown_table() -> str:
    head = ('| fault | injected (mission file `faults:` entry) | detection (after the fault '
            'starts) | reaction | outcome |\n|---|---|---|---|---|\n')
    return head + ''.join('| ' + ' | '.join(r) + ' |\n' for r in table_rows())
