"""A mission bag with analytic responses, written with rosbags (no ROS graph), for the
report tests: every number the report gives is known in closed form.

Mission (mission time t, 10 Hz): legs 'speed_step' [0, 40) s, 'turn' [40, 100) s,
'dive' [100, 200) s, completed at 200 s.
  speed    setpoint 1.5 m/s from t = 0; u = 1.5 - 0.5 exp(-t / 4 s), then 0.1 m/s lower
           from 40 s to 60 s (a disturbance outside the speed manoeuvre's leg).
  heading  setpoint 350 deg, then 10 deg from t = 40 s (across north); the response a
           second-order step (zeta 0.6, wn 0.3 rad/s: 9.48 % overshoot) from 350 deg,
           reported in [0, 360) as the simulator does. A constant 0.2 deg below the
           setpoint from 90 s on (the steady-state error at the end of the leg).
  depth    setpoint 10 m, then 12 m from t = 100 s; second-order (zeta 0.5039, wn 0.1:
           16 % overshoot, 0.32 m).
  rudder   command 2 deg sin(2 pi 0.1 Hz t): 12 reversals/min, RMS rate 0.888 deg/s.
  stern    command at +20 deg for 100 <= t < 103.5 s, else 0.
  propeller command 1500 rpm for t < 20 s, then 1200 rpm.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import mission_report
from utm_auv_sim.frames import orientation_enu_flu

DT_NS = 100_000_000
T_END = 200.0
LEGS = ((0.0, 'speed_step'), (40.0, 'turn'), (100.0, 'dive'))
DEG = math.pi / 180.0
EPOCH_NS = 1_797_370_000_123_456_789     # a wall-clock start, as in a real-time run


def second_order(t, zeta, wn):
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    wd = wn * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta ** 2) * np.sin(wd * t + math.acos(zeta))


def profiles(t, heading_offset_deg: float = 0.0):
    """The analytic signals at mission times t (SI units); heading_offset_deg turns every
    heading (e.g. 180: the turn goes from 170 to 190 deg, across south)."""
    t = np.asarray(t, dtype=float)
    speed = 1.5 - 0.5 * np.exp(-t / 4.0) - np.where((t >= 40.0) & (t < 60.0), 0.1, 0.0)
    heading_deg = 350.0 + 20.0 * np.where(t >= 40.0, second_order(t - 40.0, 0.6, 0.3), 0.0)
    heading_deg = np.where(t >= 90.0, 369.8, heading_deg)
    depth = 10.0 + 2.0 * np.where(t >= 100.0, second_order(t - 100.0, 0.5039, 0.1), 0.0)
    return {
        'speed': speed, 'heading': np.remainder(heading_deg + heading_offset_deg, 360.0) * DEG,
        'depth': depth, 'speed_sp': np.full_like(t, 1.5),
        'heading_sp': np.remainder(np.where(t < 40.0, 350.0, 10.0) + heading_offset_deg,
                                   360.0) * DEG,
        'depth_sp': np.where(t < 100.0, 10.0, 12.0),
        'rudder': 2.0 * DEG * np.sin(2 * math.pi * 0.1 * t),
        'stern': np.where((t >= 100.0) & (t < 103.5), 20.0 * DEG, 0.0),
        'propeller': np.where(t < 20.0, 1500.0, 1200.0) * 2 * math.pi / 60.0,
    }


def _with_defaults(cls):
    """The message class, with fields not given defaulting to empty/zero (so that a
    field added to a message later does not break this writer)."""
    import dataclasses
    zero = {'str': '', 'float': 0.0, 'int': 0, 'bool': False}

    def make(**given):
        for f in dataclasses.fields(cls):
            if f.name not in given and not str(f.type).startswith('ClassVar'):
                if f.type not in zero:
                    raise TypeError(f'{cls.__name__}: give {f.name} ({f.type})')
                given[f.name] = zero[f.type]
        return cls(**given)
    return make


def write_bag(path: Path, *, start_ns: int = 0, mission: bool = True, nan_setpoints=(),
              waiting_s: float = 0.0, stop_s: float | None = None,
              heading_offset_deg: float = 0.0, abort_s: float | None = None) -> Path:
    """Write the mission bag. start_ns: stamp of mission time 0. mission=False: only
    'waiting' status (a run stopped before the mission started). nan_setpoints: sample
    indices whose heading setpoint is NaN. waiting_s: the plant runs (and the status says
    'waiting') this long before the mission starts. stop_s: the bag ends there.
    heading_offset_deg: see profiles. abort_s: the mission aborts then; from then on the
    speed setpoint is the abort speed, 1.0 m/s (the run goes on flying the abort); the
    setpoints of the abort instant are written twice, then once more stamped 30 ms
    earlier (out of stamp order)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = mission_report.typestore()
    T = {name: _with_defaults(cls) for name, cls in store.types.items()}
    ser = store.serialize_cdr
    t_last = T_END if stop_s is None else stop_s
    ks = np.arange(-int(round(waiting_s * 10)), int(round(t_last * 10)) + 1)
    t = ks * 0.1
    p = profiles(np.maximum(t, 0.0), heading_offset_deg)

    def header(k):
        ns = start_ns + int(k) * DT_NS
        return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id='')

    vec = T['geometry_msgs/msg/Vector3']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}

        def put(topic, msgtype, msg, k):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=store)
            w.write(conns[topic], start_ns + int(k) * DT_NS + 1_000_000, ser(msg, msgtype))

        for i, k in enumerate(ks):
            h = header(k)
            qx, qy, qz, qw = orientation_enu_flu(0.0, 0.0, float(p['heading'][i]))
            odo = T['nav_msgs/msg/Odometry'](
                header=h, child_frame_id='base_link',
                pose=T['geometry_msgs/msg/PoseWithCovariance'](
                    pose=T['geometry_msgs/msg/Pose'](
                        position=T['geometry_msgs/msg/Point'](x=0.0, y=0.0,
                                                              z=-float(p['depth'][i])),
                        orientation=T['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw)),
                    covariance=np.zeros(36)),
                twist=T['geometry_msgs/msg/TwistWithCovariance'](
                    twist=T['geometry_msgs/msg/Twist'](
                        linear=vec(x=float(p['speed'][i]), y=0.0, z=0.0),
                        angular=vec(x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)))
            put('/auv/ground_truth/odometry', 'nav_msgs/msg/Odometry', odo, k)
            put('/auv/sensors/compass', 'utm_auv_msgs/msg/CompassHeading',
                T['utm_auv_msgs/msg/CompassHeading'](header=h, heading=float(p['heading'][i]),
                                                     heading_variance=-1.0, magnetic=True), k)
            running = mission and t[i] >= 0.0
            if running:
                for loop, key in (('speed', 'speed_sp'), ('heading', 'heading_sp'),
                                  ('depth', 'depth_sp')):
                    value = float(p[key][i])
                    if loop == 'speed' and abort_s is not None and t[i] >= abort_s:
                        value = 1.0
                    if loop == 'heading' and int(k) in nan_setpoints:
                        value = math.nan
                    sp = T['utm_auv_msgs/msg/Setpoint'](header=h, value=value, enabled=True)
                    put(f'/auv/setpoint/{loop}', 'utm_auv_msgs/msg/Setpoint', sp, k)
                    if abort_s is not None and abs(t[i] - abort_s) < 1e-6:
                        # The mission node publishes the abort setpoints at once and again
                        # for the same sample, and between samples on its own clock.
                        put(f'/auv/setpoint/{loop}', 'utm_auv_msgs/msg/Setpoint', sp, k)
                        early = start_ns + int(k) * DT_NS - 30_000_000
                        sp_early = T['utm_auv_msgs/msg/Setpoint'](header=T['std_msgs/msg/Header'](
                            stamp=T['builtin_interfaces/msg/Time'](
                                sec=early // 1_000_000_000, nanosec=early % 1_000_000_000),
                            frame_id=''), value=value, enabled=True)
                        put(f'/auv/setpoint/{loop}', 'utm_auv_msgs/msg/Setpoint', sp_early, k)
                for topic, key in (('cmd/rudder', 'rudder'), ('cmd/stern_plane', 'stern')):
                    put(f'/auv/{topic}', 'utm_auv_msgs/msg/FinCommand',
                        T['utm_auv_msgs/msg/FinCommand'](header=h, angle=float(p[key][i])), k)
                put('/auv/cmd/propeller', 'utm_auv_msgs/msg/PropellerCommand',
                    T['utm_auv_msgs/msg/PropellerCommand'](
                        header=h, angular_velocity=float(p['propeller'][i])), k)
            leg = max(j for j, (t0, _) in enumerate(LEGS) if t0 <= max(t[i], 0.0))
            state = ('waiting' if not running else 'aborted'
                     if abort_s is not None and t[i] >= abort_s
                     else 'completed' if t[i] >= T_END else 'running')
            put('/auv/mission/status', 'utm_auv_msgs/msg/MissionStatus',
                T['utm_auv_msgs/msg/MissionStatus'](
                    header=h, state=('waiting', 'running', 'completed', 'aborted').index(state),
                    state_name=state, leg_index=leg, leg_count=len(LEGS),
                    leg_name=LEGS[leg][1],
                    time_in_leg=float(max(t[i], 0.0) - LEGS[leg][0]) if running else 0.0,
                    mission_time=float(min(max(t[i], 0.0), T_END)) if running else 0.0,
                    message='', operator_loops=[]), k)
    return path
