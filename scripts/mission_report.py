#!/usr/bin/env python3
"""Read a mission bag: time series, step-response metrics per manoeuvre, and the
design study's figures (PNG).

    python3 scripts/mission_report.py BAG [--figures DIR]

No rclpy: the bag is read with rosbags, so this also works on a bag recorded by
`ros2 bag record` on any Jazzy machine.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import _auv_env

_auv_env.ensure()

import numpy as np  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from utm_auv_control.step_metrics import format_metrics, step_metrics  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MSG_DIR = ROOT / 'ros2_ws/src/utm_auv_msgs/msg'
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(MSG_DIR.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'utm_auv_msgs/msg/{path.stem}'))
    store.register(types)
    return store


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
    t: np.ndarray
    y: np.ndarray


def read_bag(bag: Path, prefix: str = '/auv', water_density=1025.0,
             atmospheric_pressure=101325.0, gravity=9.81) -> dict:
    """Every signal of a mission as Series keyed by name (SI units, marine sign
    conventions: heading clockwise from north, depth down, pitch nose up)."""
    raw: dict[str, list] = {}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        for conn, _, data in reader.messages():
            raw.setdefault(conn.topic, []).append(reader.deserialize(data, conn.msgtype))
    p = prefix.rstrip('/') + '/'

    def series(topic, value):
        msgs = raw.get(p + topic, [])
        return Series(np.array([_t(m) for m in msgs]), np.array([value(m) for m in msgs],
                                                                dtype=float))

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
    for loop in ('speed', 'heading', 'depth'):
        out[f'{loop}_setpoint'] = series(f'setpoint/{loop}', lambda m: m.value)
    out['inner_pitch_setpoint'] = series('control/depth/state', lambda m: m.inner_setpoint)
    status = raw.get(p + 'mission/status', [])
    out['mission_states'] = [(round(_t(m), 6), m.state_name, m.leg_name, m.message)
                             for m in status]
    out['raw_counts'] = {k: len(v) for k, v in raw.items()}
    return out


def setpoint_at(sp: Series, t: np.ndarray) -> np.ndarray:
    """The setpoint in force at each time of t (step function of the latched topic)."""
    if len(sp.t) == 0:
        return np.full_like(t, np.nan)
    idx = np.searchsorted(sp.t, t, side='right') - 1
    y = sp.y[np.clip(idx, 0, None)]
    return np.where(idx >= 0, y, np.nan)


MANOEUVRES = (  # loop, response signal (ground truth), unit scale, unit, settling band
    ('speed', 'true_speed', 1.0, 'm/s', None),
    ('heading', 'true_heading', 180.0 / math.pi, 'deg', 0.5),
    ('depth', 'true_depth', 1.0, 'm', 0.25),
)


def manoeuvre_metrics(data: dict, initial: dict | None = None) -> dict:
    """Step metrics for every setpoint change of each loop, over the window up to the
    next change of that loop (or the end), on the simulator's ground truth (the
    vehicle's motion, not the noisy sensors it was controlled from). ``initial``: the
    value the vehicle started from (default: the response at the step time)."""
    results = {}
    for loop, signal, scale, unit, band in MANOEUVRES:
        sp, resp = data[f'{loop}_setpoint'], data[signal]
        if len(sp.t) == 0 or len(resp.t) == 0:
            continue
        changes = [k for k in range(len(sp.t)) if k == 0 or sp.y[k] != sp.y[k - 1]]
        for i, k in enumerate(changes):
            t_step = sp.t[k]
            before = sp.y[k - 1] if k > 0 else None
            t_end = sp.t[changes[i + 1]] if i + 1 < len(changes) else resp.t[-1]
            sel = (resp.t >= t_step) & (resp.t <= t_end) & np.isfinite(resp.y)
            t, y = resp.t[sel], resp.y[sel]
            if len(t) < 3:
                continue
            y0 = y[0] if before is None else before
            if initial and loop in initial and before is None:
                y0 = initial[loop]
            target = sp.y[k]
            if loop == 'heading':   # unwrap the response around the setpoint
                y = target + np.remainder(y - target + math.pi, 2 * math.pi) - math.pi
                y0 = target + math.remainder(y0 - target, 2 * math.pi)
            if abs(target - y0) < 1e-9:
                continue
            m = step_metrics(t * 1.0, y * scale, initial=y0 * scale, setpoint=target * scale,
                             t_step=t_step,
                             settling_band=band,
                             steady_state_window=min(10.0, (t_end - t_step) / 2))
            results[f'{loop}@{t_step:g}s'] = (m, unit)
    return results


def plot(data: dict, out_dir: Path) -> list:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out_dir.mkdir(parents=True, exist_ok=True)
    deg = 180.0 / math.pi

    def panel(ax, series, scale, label, unit, setpoint=None, step=False, extra=None):
        ax.plot(series.t, series.y * scale, label=label, lw=1.4)
        if setpoint is not None and len(setpoint.t):
            ax.plot(series.t, setpoint_at(setpoint, series.t) * scale, 'k--', lw=1.0,
                    label='setpoint')
        if extra is not None:
            s, lab = extra
            ax.plot(s.t, s.y * scale, ':', lw=1.2, label=lab)
        ax.set_ylabel(f'{label} ({unit})')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)

    def wrapped(series):   # heading shown in (-180, 180] deg: no jump at north
        return Series(series.t, np.remainder(series.y + math.pi, 2 * math.pi) - math.pi)

    figures = []
    specs = [
        ('speed.png', 'Speed control: surge speed (DVL) and propeller speed', [
            (data['speed'], 1.0, 'surge speed u', 'm/s', data['speed_setpoint'], None),
            (data['shaft_speed'], RAD_S_TO_RPM, 'propeller speed n', 'rpm', None,
             (data['propeller_cmd'], 'command')),
        ]),
        ('heading.png', 'Steering: heading (compass), yaw rate (gyro), rudder', [
            (wrapped(data['heading']), deg, 'heading psi', 'deg',
             wrapped(data['heading_setpoint']), None),
            (data['yaw_rate'], deg, 'yaw rate r', 'deg/s', None, None),
            (data['rudder'], deg, 'rudder delta_r', 'deg', None,
             (data['rudder_cmd'], 'command')),
        ]),
        ('depth.png', 'Diving: depth (pressure), stern plane, pitch, pitch rate', [
            (data['depth'], 1.0, 'depth z', 'm', data['depth_setpoint'], None),
            (data['stern_plane'], deg, 'stern plane delta_s', 'deg', None,
             (data['stern_plane_cmd'], 'command')),
            (data['pitch'], deg, 'pitch theta', 'deg', None,
             (data['inner_pitch_setpoint'], 'pitch command')),
            (data['pitch_rate'], deg, 'pitch rate q', 'deg/s', None, None),
        ]),
    ]
    for name, title, panels in specs:
        fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 2.4 * len(panels)))
        for ax, (s, scale, label, unit, sp, extra) in zip(axes, panels):
            panel(ax, s, scale, label, unit, sp, extra=extra)
        if name == 'depth.png':
            axes[0].invert_yaxis()     # depth positive down
        axes[-1].set_xlabel('time (s)')
        fig.suptitle(title)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        figures.append(path)
    return figures


def print_metrics(metrics: dict):
    for key, (m, unit) in metrics.items():
        print(f'  {key:<18} {format_metrics(m, unit)}')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--figures', type=Path, help='write PNG figures into this folder')
    args = ap.parse_args(argv)
    data = read_bag(args.bag)
    print_metrics(manoeuvre_metrics(data))
    if args.figures:
        for path in plot(data, args.figures):
            print(f'figure: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
