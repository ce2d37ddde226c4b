#!/usr/bin/env python3
"""Read a mission bag: time series, step-response metrics and actuator activity per
manoeuvre, and the design study's figures (PNG).

    python3 scripts/mission_report.py BAG [--figures DIR]

No rclpy: the bag is read with rosbags, so this also works on a bag recorded by
`ros2 bag record` on any Jazzy machine.

Times are mission time: t = 0 at the mission start, taken from mission/status
(MissionStatus.mission_time), whatever the clock of the run (sim time from 0 or wall
clock). A bag without a started mission has nothing to report: the script says so in
one line, writes nothing and exits with 1. Setpoint samples that are not finite (NaN,
Inf) are skipped, with one note on stderr.

A manoeuvre is a change of the speed, heading or depth setpoint while the mission runs
(the first setpoint counts when it differs from the vehicle's state at the mission start
by at least the loop's hold band: speed 0.02 m/s, heading 0.5 deg, depth 0.25 m). It is judged on the simulator's ground truth (the
vehicle's motion, not the noisy sensors it was controlled from) over its own window:
from the change to the next change of that setpoint, the next leg start or the mission
end, whichever comes first. The steady-state error is the mean error over the last 10 s
of that window (half the window if shorter); settling is given in the band relative to
the step (2 %) and in the loop's absolute band (heading 0.5 deg, depth 0.25 m). Actuator
activity in the same window: reversals per minute, RMS rate and time at the limit of the
rudder and stern-plane commands, time at the limit of the propeller command.
"""
from __future__ import annotations

import argparse
import math
import sys
import textwrap
from dataclasses import asdict, dataclass
from pathlib import Path

import _auv_env

_auv_env.ensure()

import numpy as np  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from utm_auv_control.step_metrics import (ManoeuvreMetrics, fin_activity, on_branch,  # noqa: E402
                                          setpoint_steps, step_metrics, unwrap_angle)

ROOT = Path(__file__).resolve().parents[1]
MSG_DIR = ROOT / 'ros2_ws/src/utm_auv_msgs/msg'
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
DEG = 180.0 / math.pi
FINAL_STATES = ('completed', 'failed', 'aborted')


def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(MSG_DIR.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'utm_auv_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def _ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _euler_ned(m):
    o = m.pose.pose.orientation
    from utm_auv_sim.frames import euler_ned_frd_from_enu_flu
    return euler_ned_frd_from_enu_flu((o.x, o.y, o.z, o.w))


def _yaw_ned(m):
    return math.remainder(_euler_ned(m)[2], 2 * math.pi) % (2 * math.pi)


def _pitch_ned(m):
    return _euler_ned(m)[1]


@dataclass
class Series:
    """Samples of one signal: t the header stamps in s (as recorded: sim time or wall
    clock), y the values, ns the same stamps in integer nanoseconds (exact)."""
    t: np.ndarray
    y: np.ndarray
    ns: np.ndarray | None = None


@dataclass(frozen=True)
class StatusSample:
    """One mission/status message (stamp in ns)."""
    ns: int
    state: str
    leg_index: int
    leg_name: str
    mission_time: float
    message: str
    operator_loops: tuple = ()      # the loops whose setpoint was the operator's


@dataclass(frozen=True)
class Timeline:
    """The mission in a bag: start stamp (ns), leg starts and end in mission time (s)."""
    start_ns: int
    leg_starts: tuple          # (mission time s, leg index, leg name), first leg included
    end: float                 # mission time of the end (final state) or of the last status
    final_state: str           # 'completed', 'failed', 'aborted' or the last state seen

    def time(self, series: Series) -> np.ndarray:
        """Mission time (s) of each sample of ``series``, from the integer stamps and
        correctly rounded (a sample 140 s after the start is 140.0, as the literal)."""
        return (series.ns - self.start_ns) / 1e9


def read_bag(bag: Path, prefix: str = '/auv', water_density=1025.0,
             atmospheric_pressure=101325.0, gravity=9.81) -> dict:
    """Every signal of a mission as Series keyed by name (SI units, marine sign
    conventions: heading clockwise from north, depth down, pitch nose up), stamped as
    recorded. Setpoint samples that are not finite are left out ('skipped_setpoints'
    counts them per topic; one note on stderr). 'mission_status' holds every
    StatusSample; ``mission_timeline(data)`` gives the mission time base."""
    raw: dict[str, list] = {}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        for conn, _, data in reader.messages():
            raw.setdefault(conn.topic, []).append(reader.deserialize(data, conn.msgtype))
    p = prefix.rstrip('/') + '/'

    def series(topic, value):
        msgs = raw.get(p + topic, [])
        return Series(np.array([_t(m) for m in msgs], dtype=float),
                      np.array([value(m) for m in msgs], dtype=float),
                      np.array([_ns(m) for m in msgs], dtype=np.int64))

    out = {
        'speed': series('sensors/dvl', lambda m: m.velocity.x),
        'shaft_speed': series('sensors/propeller', lambda m: m.angular_velocity),
        'propeller_cmd': series('cmd/propeller', lambda m: m.angular_velocity),
        'heading': series('sensors/compass', lambda m: m.heading),
        'yaw_rate': series('sensors/gyro', lambda m: -m.angular_velocity.z),
        'pitch_rate': series('sensors/gyro', lambda m: -m.angular_velocity.y),
        'pitch': series('sensors/inclinometer', lambda m: m.pitch),
        'roll': series('sensors/inclinometer', lambda m: m.roll),
        'depth': series('sensors/pressure', lambda m: (m.fluid_pressure - atmospheric_pressure)
                        / (water_density * gravity)),
        'rudder_cmd': series('cmd/rudder', lambda m: m.angle),
        'stern_plane_cmd': series('cmd/stern_plane', lambda m: m.angle),
        'rudder': series('ground_truth/fins', lambda m: m.rudder),
        'stern_plane': series('ground_truth/fins', lambda m: m.stern_plane),
        'true_depth': series('ground_truth/odometry', lambda m: -m.pose.pose.position.z),
        'true_speed': series('ground_truth/odometry', lambda m: m.twist.twist.linear.x),
        'true_heading': series('ground_truth/odometry', lambda m: _yaw_ned(m)),
        'true_pitch': series('ground_truth/odometry', lambda m: _pitch_ned(m)),
    }
    skipped = {}
    for loop in ('speed', 'heading', 'depth'):
        s = series(f'setpoint/{loop}', lambda m: m.value)
        finite = np.isfinite(s.y)
        if not np.all(finite):
            skipped[f'setpoint/{loop}'] = int(np.count_nonzero(~finite))
            s = Series(s.t[finite], s.y[finite], s.ns[finite])
        out[f'{loop}_setpoint'] = s
    if skipped:
        print('mission_report: skipped setpoint samples that are not finite (NaN or Inf): '
              + ', '.join(f'{k} {n}' for k, n in skipped.items()), file=sys.stderr)
    out['skipped_setpoints'] = skipped
    out['inner_pitch_setpoint'] = series('control/depth/state', lambda m: m.inner_setpoint)
    for loop in ('heading', 'depth'):       # sigma of the sliding-mode law (NaN: pid)
        out[f'{loop}_surface'] = series(f'control/{loop}/state',
                                        lambda m: getattr(m, 'sliding_surface', math.nan))
    status = raw.get(p + 'mission/status', [])
    out['mission_states'] = [(round(_t(m), 6), m.state_name, m.leg_name, m.message)
                             for m in status]
    out['mission_status'] = [StatusSample(_ns(m), m.state_name, int(m.leg_index), m.leg_name,
                                          float(m.mission_time), m.message,
                                          tuple(getattr(m, 'operator_loops', ())))
                             for m in status]
    out['raw_counts'] = {k: len(v) for k, v in raw.items()}
    return out


def mission_timeline(data: dict) -> Timeline | None:
    """The mission's time base from its status messages; None when the bag holds no
    started mission (no status in state 'running' or later with a finite time)."""
    status = sorted(data.get('mission_status', []), key=lambda s: s.ns)
    started = [s for s in status if s.state != 'waiting' and math.isfinite(s.mission_time)]
    if not started:
        return None
    first = started[0]
    start_ns = first.ns - int(round(first.mission_time * 1e9))
    legs, final = [], None
    for s in started:
        t = (s.ns - start_ns) / 1e9
        if final is None and s.state in FINAL_STATES:
            final = (t, s.state)
        if final is None and (not legs or legs[-1][1] != s.leg_index):
            legs.append((t if legs else 0.0, s.leg_index, s.leg_name))
    end, state = final if final else ((started[-1].ns - start_ns) / 1e9, started[-1].state)
    return Timeline(start_ns, tuple(legs), end, state)


def operator_source(data: dict, timeline: Timeline, loop: str, t: float) -> str:
    """'operator' when the status of mission time t (the newest at or before it) lists
    ``loop`` under operator control, else 'mission'."""
    source = 'mission'
    for s in sorted(data.get('mission_status', []), key=lambda s: s.ns):
        if (s.ns - timeline.start_ns) / 1e9 > t + 1e-9:
            break
        source = 'operator' if loop in s.operator_loops else 'mission'
    return source


def in_mission_time(series: Series, timeline: Timeline) -> Series:
    return Series(timeline.time(series), series.y, series.ns)


def setpoint_at(sp: Series, t: np.ndarray) -> np.ndarray:
    """The setpoint in force at each time of t (step function of the latched topic)."""
    if len(sp.t) == 0:
        return np.full_like(t, np.nan)
    idx = np.searchsorted(sp.t, t, side='right') - 1
    y = sp.y[np.clip(idx, 0, None)]
    return np.where(idx >= 0, y, np.nan)


@dataclass(frozen=True)
class Loop:
    name: str
    response: str        # ground-truth signal
    scale: float         # SI -> display unit
    unit: str
    absolute_band: float | None    # display unit
    hold_band: float     # display unit: a first setpoint this close is a hold, not a step


LOOPS = (
    Loop('speed', 'true_speed', 1.0, 'm/s', None, 0.02),
    Loop('heading', 'true_heading', DEG, 'deg', 0.5, 0.5),
    Loop('depth', 'true_depth', 1.0, 'm', 0.25, 0.25),
)
MANOEUVRES = tuple((lp.name, lp.response, lp.scale, lp.unit, lp.absolute_band) for lp in LOOPS)
STEADY_STATE_WINDOW = 10.0    # s at the end of the manoeuvre's window (at most half of it)


def actuator_limits(vehicle_file=None) -> dict:
    """name -> (command signal, display scale, display unit, limit in display units),
    the limits from the vehicle file (default NPS AUV II: +-20 deg, +-1500 rpm)."""
    from utm_auv_sim.vehicle_model import DEFAULT_VEHICLE_FILE, load_vehicle
    v = load_vehicle(vehicle_file or DEFAULT_VEHICLE_FILE)
    return {'rudder': ('rudder_cmd', DEG, 'deg', v.fin_limit * DEG),
            'stern_plane': ('stern_plane_cmd', DEG, 'deg', v.fin_limit * DEG),
            'propeller': ('propeller_cmd', RAD_S_TO_RPM, 'rpm', v.propeller_limit * RAD_S_TO_RPM)}


def manoeuvre_metrics(data: dict, initial: dict | None = None, *,
                      settling_fraction: float = 0.02, vehicle_file=None) -> dict:
    """ManoeuvreMetrics of every manoeuvre (see the module docstring), keyed
    '<loop>@<mission time>s', each as (metrics, display unit); times in mission time.
    ``initial``: loop -> value (display units) the vehicle started from, for the first
    setpoint (default: the response at the mission start). {} without a mission."""
    timeline = mission_timeline(data)
    if timeline is None:
        return {}
    limits = actuator_limits(vehicle_file)
    breaks = [t for t, _, _ in timeline.leg_starts] + [timeline.end]
    results = {}
    for loop in LOOPS:
        sp, resp = data[f'{loop.name}_setpoint'], data[loop.response]
        if len(sp.t) == 0 or len(resp.t) == 0:
            continue
        sp_t, sp_y = by_time(timeline.time(sp), sp.y)
        resp_t, resp_y = by_time(timeline.time(resp), resp.y)
        keep = sp_t >= 0.0            # setpoints of the mission, not from before it
        if not np.any(keep):
            continue
        for s in setpoint_steps(sp_t[keep], sp_y[keep], t_end=timeline.end, breaks=breaks):
            sel = (resp_t >= s.t_step) & (resp_t < s.t_end) & np.isfinite(resp_y)
            t, y = resp_t[sel], resp_y[sel]
            if len(t) < 3:
                continue
            target = s.target
            if loop.name == 'heading':
                # Continuous, the setpoint on the branch the response ends on, all shifted
                # by whole turns to put the setpoint in [0, 360) deg.
                y = unwrap_angle(y)
                target = float(on_branch(target, y[-1]))
                turns = 2 * math.pi * math.floor(target / (2 * math.pi))
                y, target = y - turns, target - turns
            if s.before is None:
                y0 = float(y[0])
                if initial and loop.name in initial:
                    y0 = initial[loop.name] / loop.scale
                if abs(target - y0) * loop.scale < loop.hold_band:
                    continue                    # already there: a hold, not a step
            else:
                y0 = float(on_branch(s.before, y[0])) if loop.name == 'heading' else s.before
            if target == y0:
                continue
            m = step_metrics(t, y * loop.scale, initial=y0 * loop.scale,
                             setpoint=target * loop.scale, t_step=s.t_step, t_end=s.t_end,
                             settling_fraction=settling_fraction,
                             absolute_band=loop.absolute_band,
                             steady_state_window=min(STEADY_STATE_WINDOW,
                                                     (s.t_end - s.t_step) / 2))
            actuators = {}
            for name, (signal, scale, _, limit) in limits.items():
                ct, cy = by_time(timeline.time(data[signal]), data[signal].y)
                ok = np.isfinite(cy) & (ct >= s.t_step) & (ct < s.t_end)
                if np.count_nonzero(ok) >= 2:
                    actuators[name] = fin_activity(ct[ok], cy[ok] * scale, limit=limit,
                                                   t_start=s.t_step, t_end=s.t_end)
            results[f'{loop.name}@{_g(s.t_step)}s'] = (ManoeuvreMetrics(
                **asdict(m), loop=loop.name, unit=loop.unit, t_end=s.t_end,
                actuators=actuators,
                source=operator_source(data, timeline, loop.name, s.t_step)), loop.unit)
    return results


def by_time(t: np.ndarray, y: np.ndarray) -> tuple:
    """Samples in stamp order, one per stamp (the last received): the mission node may
    publish a setpoint twice for one instant (at an abort) or out of order (the abort
    setpoints on its own clock)."""
    order = np.argsort(t, kind='stable')
    t, y = t[order], y[order]
    last = np.append(np.diff(t) > 0.0, True)
    return t[last], y[last]


def _g(t: float) -> str:
    """A mission time for a label: to the ms, no trailing zeros (0, 50, 150.3)."""
    return f'{round(t, 3) + 0.0:g}'


# ------------------------------------------------------------------ tables
ARROW = '→'


def _unit(unit: str) -> str:
    return '°' if unit == 'deg' else f' {unit}'


def _v(x: float, unit: str) -> str:
    return f'{x:.3g}{_unit(unit)}'


def _label(m) -> str:
    u = _unit(m.unit)
    initial = m.initial % 360.0 if m.loop == 'heading' else m.initial   # compass reading
    by = ' (operator)' if m.source == 'operator' else ''
    return f'{m.loop} {initial:.3g} {ARROW} {m.setpoint:.3g}{u} at t = {_g(m.t_step)} s{by}'


def _settled(t, band, unit) -> str:
    where = f'±{band:.2g}{_unit(unit)}'
    return f'{where} after {t:.1f} s' if t is not None else f'{where}: not settled'


def metrics_table(metrics: dict) -> str:
    """The step-response metrics of every manoeuvre as a Markdown table."""
    lines = ['| manoeuvre | rise 10–90 % | overshoot | settling, 2 % of the step | '
             'settling, absolute band | steady-state error, end of leg |',
             '|---|---|---|---|---|---|']
    for m, unit in metrics.values():
        rise = f'{m.rise_time:.1f} s' if m.rise_time is not None else 'not reached'
        absolute = (_settled(m.settling_time_absolute, m.absolute_band, unit)
                    if m.absolute_band is not None else '—')
        lines.append(
            f'| {_label(m)} | {rise} | {_v(m.overshoot, unit)} ({m.overshoot_percent:.1f} %) | '
            f'{_settled(m.settling_time, m.settling_band, unit)} | {absolute} | '
            f'{_v(m.steady_state_error, unit)} (t = {_g(m.t_end - m.steady_state_window)}–'
            f'{_g(m.t_end)} s) |')
    return '\n'.join(lines) + '\n'


def activity_table(metrics: dict, vehicle_file=None) -> str:
    """Actuator activity in each manoeuvre's window as a Markdown table."""
    limits = actuator_limits(vehicle_file)
    fin = limits['rudder'][3]
    rpm = limits['propeller'][3]
    lines = [f'| manoeuvre window | rudder: reversals, RMS rate, at ±{fin:g}° | '
             f'stern plane: reversals, RMS rate, at ±{fin:g}° | propeller at ±{rpm:g} rpm |',
             '|---|---|---|---|']
    for m, _ in metrics.values():
        cells = []
        for name in ('rudder', 'stern_plane'):
            a = m.actuators.get(name)
            cells.append('—' if a is None else f'{a.reversals_per_minute:.0f}/min, '
                         f'{a.rms_rate:.3g} °/s, {a.time_saturated:.1f} s')
        p = m.actuators.get('propeller')
        cells.append('—' if p is None else f'{p.time_saturated:.1f} s')
        by = ' (operator)' if m.source == 'operator' else ''
        lines.append(f'| {m.loop}{by}, t = {_g(m.t_step)}–{_g(m.t_end)} s | ' + ' | '.join(cells)
                     + ' |')
    return '\n'.join(lines) + '\n'


def envelope(data: dict, metrics: dict | None = None) -> dict | None:
    """Largest fin angles and pitch over the mission (ground truth), and the speed dip
    during the first depth manoeuvre (of ``metrics``, default manoeuvre_metrics(data));
    None without a mission."""
    tl = mission_timeline(data)
    if tl is None:
        return None

    def during(name, t0=0.0, t1=None):
        s = data[name]
        t = tl.time(s)
        ok = np.isfinite(s.y) & (t >= t0) & (t <= (tl.end if t1 is None else t1))
        return t[ok], s.y[ok]

    out = {}
    for name in ('rudder', 'stern_plane', 'true_pitch'):
        t, y = during(name)
        if len(y):
            out[name] = float(np.max(np.abs(y))) * DEG
    metrics = manoeuvre_metrics(data) if metrics is None else metrics
    dives = [m for m, _ in metrics.values() if m.loop == 'depth']
    sp = data['speed_setpoint']
    if dives and len(sp.t):
        d = dives[0]
        t, u = during('true_speed', d.t_step, d.t_end)
        target = setpoint_at(Series(tl.time(sp), sp.y), t)
        ok = np.isfinite(target)
        if np.count_nonzero(ok):
            t, u, target = t[ok], u[ok], target[ok]
            k = int(np.argmin(u - target))
            out['speed_dip'] = {'t': float(t[k]), 'speed': float(u[k]),
                                'setpoint': float(target[k]),
                                'percent': 100.0 * float((target[k] - u[k]) / target[k])}
    return out


def envelope_text(data: dict, metrics: dict | None = None) -> str:
    """The envelope (``envelope``) in one wrapped paragraph; '' without a mission."""
    e = envelope(data, metrics)
    if not e:
        return ''
    parts = []
    if 'rudder' in e and 'stern_plane' in e:
        parts.append(f'Largest over the mission (ground truth): |rudder| {e["rudder"]:.1f}°, '
                     f'|stern plane| {e["stern_plane"]:.1f}°')
    if 'true_pitch' in e:
        parts.append(f'|pitch| {e["true_pitch"]:.1f}° (the depth loop limits its pitch '
                     'command to 15°)')
    text = ', '.join(parts) + '.' if parts else ''
    dip = e.get('speed_dip')
    if dip:
        text += (f' During the dive the speed falls to {dip["speed"]:.3f} m/s at '
                 f't = {dip["t"]:.1f} s, {dip["percent"]:.1f} % below its setpoint.')
    return textwrap.fill(text.strip(), width=90, break_on_hyphens=False) + '\n'


# ----------------------------------------------------------------- figures
def continuous_heading(data: dict, timeline: Timeline, signal: str = 'heading') -> tuple:
    """(heading, setpoint) Series in mission time, rad: the heading unwrapped (no jump at
    north or south), the setpoint in force at each sample on the branch of the heading,
    both shifted by whole turns so that the first setpoint (or heading) is in [0, 2 pi)."""
    h = in_mission_time(data[signal], timeline)
    ok = np.isfinite(h.y)
    heading = Series(h.t[ok], unwrap_angle(h.y[ok]))
    sp = data['heading_setpoint']
    wanted = setpoint_at(Series(timeline.time(sp), sp.y), heading.t)
    setpoint = Series(heading.t, on_branch(wanted, heading.y))
    first = setpoint.y[np.isfinite(setpoint.y)][:1]
    if not first.size:
        first = heading.y[:1]
    if first.size:
        turns = 2 * math.pi * math.floor(float(first[0]) / (2 * math.pi))
        heading.y, setpoint.y = heading.y - turns, setpoint.y - turns
    return heading, setpoint


def plot(data: dict, out_dir: Path) -> list:
    """The design study's figures over mission time; [] (and nothing written) when the
    bag holds no started mission. Heading continuous (no jump at south or north), its
    setpoint on the same branch."""
    timeline = mission_timeline(data)
    if timeline is None:
        return []
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out_dir.mkdir(parents=True, exist_ok=True)

    def mt(series):
        return in_mission_time(series, timeline)

    def panel(ax, series, scale, label, unit, setpoint=None, extra=None):
        ax.plot(series.t, series.y * scale, label=label, lw=1.4)
        if setpoint is not None and len(setpoint.t):
            ax.plot(setpoint.t, setpoint.y * scale, 'k--', lw=1.0, label='setpoint')
        if extra is not None:
            s, lab = extra
            ax.plot(s.t, s.y * scale, ':', lw=1.2, label=lab)
        ax.set_ylabel(f'{label} ({unit})')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)

    def held(series, setpoint):      # the setpoint in force at each sample of series
        return Series(series.t, setpoint_at(setpoint, series.t))

    speed, depth = mt(data['speed']), mt(data['depth'])
    heading, heading_sp = continuous_heading(data, timeline)
    figures = []
    specs = [
        ('speed.png', 'Speed control: surge speed (DVL) and propeller speed', [
            (speed, 1.0, 'surge speed u', 'm/s', held(speed, mt(data['speed_setpoint'])), None),
            (mt(data['shaft_speed']), RAD_S_TO_RPM, 'propeller speed n', 'rpm', None,
             (mt(data['propeller_cmd']), 'command')),
        ]),
        ('heading.png', 'Steering: heading (compass), yaw rate (gyro), rudder', [
            (heading, DEG, 'heading psi', 'deg', heading_sp, None),
            (mt(data['yaw_rate']), DEG, 'yaw rate r', 'deg/s', None, None),
            (mt(data['rudder']), DEG, 'rudder delta_r', 'deg', None,
             (mt(data['rudder_cmd']), 'command')),
        ]),
        ('depth.png', 'Diving: depth (pressure), stern plane, pitch, pitch rate', [
            (depth, 1.0, 'depth z', 'm', held(depth, mt(data['depth_setpoint'])), None),
            (mt(data['stern_plane']), DEG, 'stern plane delta_s', 'deg', None,
             (mt(data['stern_plane_cmd']), 'command')),
            (mt(data['pitch']), DEG, 'pitch theta', 'deg', None,
             (mt(data['inner_pitch_setpoint']), 'pitch command')),
            (mt(data['pitch_rate']), DEG, 'pitch rate q', 'deg/s', None, None),
        ]),
    ]
    for name, title, panels in specs:
        fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 2.4 * len(panels)))
        for ax, (s, scale, label, unit, sp, extra) in zip(axes, panels):
            panel(ax, s, scale, label, unit, sp, extra=extra)
        if name == 'depth.png':
            axes[0].invert_yaxis()     # depth positive down
        axes[-1].set_xlabel('mission time (s)')
        fig.suptitle(title)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figures.append(path)
    return figures


def print_metrics(metrics: dict, file=None):
    """Print the metrics and the actuator-activity tables (Markdown, as in the README)."""
    file = file or sys.stdout
    if not metrics:
        print('no manoeuvre in this bag', file=file)
        return
    print(metrics_table(metrics), file=file)
    print(activity_table(metrics), end='', file=file)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--figures', type=Path, help='write PNG figures into this folder')
    args = ap.parse_args(argv)
    data = read_bag(args.bag)
    if mission_timeline(data) is None:
        print(f'mission_report: {args.bag}: no mission started in this bag (no mission/status '
              'past waiting): nothing to report', file=sys.stderr)
        return 1
    print_metrics(manoeuvre_metrics(data))
    if args.figures:
        for path in plot(data, args.figures):
            print(f'figure: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
