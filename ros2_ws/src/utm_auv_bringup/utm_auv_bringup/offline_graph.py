"""The node graph of ``scripts/run_mission.py`` in one process, without DDS: wiring only.
Each node's behaviour is its runtime, the same object the node wraps --

  plant      ``utm_auv_sim.plant_runtime.PlantRuntime`` (model, sensors, error models,
             faults, command watchdog; what plant_node.py steps)
  loops      ``utm_auv_control.loop_runtime.LoopRuntime.for_loop(name, ...)`` per loop
             (what speed/heading/depth_node.py feed message by message)
  mission    ``utm_auv_control.mission_runtime.MissionRuntime`` (mission clock,
             supervisor, abort, escalation; what mission_node.py feeds)
  guidance   ``utm_auv_guidance.guidance_runtime.GuidanceRuntime`` when the mission has
             waypoint legs (what guidance_node.py feeds): between the mission's setpoints
             and the loops, its completed route ends the leg at the mission's next update

-- wired as the node graph runs when every node keeps up with the plant: at each sensor
instant t the samples of t go to the mission, whose outputs of t (a stage change, the
setpoints stamped t) reach the loops before the loops' own samples of t; each loop's
command of t acts on the plant from t on (the lockstep barrier's semantics); the speed
command reaches the mission as its ``propeller_command``; the clock ticks of the
mission and the loops; then the plant steps to the next instant. The loops take the
setpoint in force (the newest stamped <= t, their rule on a vehicle), which is the
setpoint of t whenever the mission has one. The values handed over are those the messages carry
(``PlantRuntime``'s samples are exactly the message contents; see its docstring):
compass rad, gyro (x, y, z) FLU, inclinometer (pitch, roll), pressure Pa, DVL (vx, vy,
vz) with bottom lock (the mission: with the altitude, or None without lock), propeller
rad/s. Deterministic, and fast (the 120 s fault-study mission in 1.4 s): the fault study and
the README fault table are made with it, and tests/test_offline_matches_nodes.py flies
fault scenarios both here and as node processes and checks that they agree.

``OfflineGraph(...).run()`` returns a ``Trace``: arrays sampled at 10 Hz and a list of
events (time s, source, text):
  '<loop>'      'safe output: <reason>', 'recovered', 'rejected: <reason>',
                'WARN output saturated for <s> s', 'killed', 'restarted'
  'supervisor'  'abort: <reason>', the escalation reasons ('stage 2 (...)', ...)
  'plant'       'no <channel> command: safe value'
  'fault'       'start <kind> <target>', 'end <kind> <target>'
Units SI; depth positive down, heading clockwise from north (marine convention).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

import utm_auv_sim
from utm_auv_sim import sensors
from utm_auv_sim.plant import InitialConditions
from utm_auv_sim.plant_runtime import COMMAND_LOST, FAULT_ENDED, FAULT_STARTED, PlantRuntime
from utm_auv_sim.vehicle_model import (DR, DS, N, PHI, PSI, THETA, U, X, Y, Z, NpsAuv2Model,
                                       load_vehicle)

from utm_auv_control.loop_runtime import DVL_DROPOUT, DVL_NO_LOCK, LoopRuntime
from utm_auv_control.mission import Mission
from utm_auv_control.mission_runtime import Event as MissionEvent
from utm_auv_control.mission_runtime import (MissionRuntime, RuntimeConfig, SetpointsOut,
                                             StageOut, StatusOut)
from utm_auv_control.supervisor import AbortPlan, Envelope
from utm_auv_guidance.guidance_runtime import GuidanceConfig, GuidanceRuntime

LOOPS = ('speed', 'heading', 'depth')
LOOP_CHANNEL = {'speed': 'propeller', 'heading': 'rudder', 'depth': 'stern_plane'}
LOOP_INPUTS = {'speed': ('dvl',), 'heading': ('compass', 'gyro'),
               'depth': ('pressure', 'inclinometer', 'gyro')}
KILL_NAMES = {'speed_controller': 'speed', 'heading_controller': 'heading',
              'depth_controller': 'depth'}
MISSION_INPUTS = ('pressure', 'compass', 'dvl', 'inclinometer', 'gyro', 'propeller')
GUIDANCE_INPUTS = ('pressure', 'compass', 'dvl', 'inclinometer')


def default_environment() -> dict:
    """The plant node's default environment (utm_auv_sim/config/environment.yaml)."""
    path = Path(utm_auv_sim.__file__).resolve().parent / 'config' / 'environment.yaml'
    return yaml.safe_load(path.read_text())


@dataclass
class Trace:
    t: np.ndarray = None
    depth: np.ndarray = None            # true, m
    heading: np.ndarray = None          # true, rad (unwrapped from north)
    speed: np.ndarray = None            # true surge, m/s
    pitch: np.ndarray = None            # true, rad
    roll: np.ndarray = None
    fins: np.ndarray = None             # true rudder, stern plane, rad (N x 2)
    shaft: np.ndarray = None            # true shaft speed rad/s
    commands: np.ndarray = None         # held propeller, rudder, stern plane (N x 3)
    setpoints: np.ndarray = None        # speed, heading, depth (N x 3)
    safe: np.ndarray = None             # loop flying its safe output (N x 3 bool)
    mission_state: list = field(default_factory=list)
    events: list = field(default_factory=list)
    leg_starts: list = field(default_factory=list)   # (time s, leg index, leg name)
    north: np.ndarray = None            # true position, m (NED, from the start)
    east: np.ndarray = None
    guidance: list = field(default_factory=list)   # the latest GuidanceOut (or None) per row

    def first_event(self, source: str, contains: str = '', after: float = -math.inf):
        for t, src, text in self.events:
            if src == source and contains in text and t >= after:
                return t, text
        return None

    def at(self, t: float) -> int:
        return int(np.searchsorted(self.t, t - 1e-9))


def loop_value(name: str, sample):
    """(value, raw) a loop is given for a plant sample, as its node reads the message:
    the DVL only with bottom lock (its velocity), a non-finite reading unusable."""
    v = sample.value
    if name == 'dvl':
        if v is None:
            return None, DVL_DROPOUT if sample.dropout else DVL_NO_LOCK
        return (v, v) if math.isfinite(v[0]) else (None, None)
    finite = all(map(math.isfinite, v)) if isinstance(v, tuple) else math.isfinite(v)
    return (v, v) if finite else (None, v)


def mission_value(sample):
    """The value the mission node takes from a plant sample's message: the DVL as
    (vx, vy, vz, altitude), None without bottom lock."""
    if sample.name == 'dvl':
        return None if sample.value is None else (*sample.value, sample.altitude)
    return sample.value


class OfflineGraph:
    def __init__(self, mission: Mission, faults=(), environment: dict | None = None,
                 seed: int = 0, input_timeout: float = 1.0, frozen_timeout: float = 2.0,
                 safe_outputs: dict | None = None,
                 controller_params: dict | None = None, envelope: Envelope = Envelope(),
                 abort_plan: AbortPlan = AbortPlan(), command_timeout: float = 2.0,
                 supervisor: bool = True, initial: InitialConditions = InitialConditions(),
                 sea_floor_depth: float = 60.0, vehicle=None,
                 guidance: GuidanceConfig = GuidanceConfig()):
        params = load_vehicle() if vehicle is None else vehicle
        self.plant = PlantRuntime(
            NpsAuv2Model(params), initial, 100.0,
            sensor_config=sensors.SensorConfig(sea_floor_depth=sea_floor_depth,
                                               gravity=params.g),
            environment=default_environment() if environment is None else environment,
            seed=seed, command_timeout=command_timeout, faults=tuple(faults))
        cp = controller_params or {}
        so = safe_outputs or {}
        self.loop_params = {
            n: {**cp.get(n, {}), 'input_timeout': input_timeout,
                'frozen_timeout': frozen_timeout, **({'safe_output': so[n]} if n in so else {})}
            for n in LOOPS}
        # Setpoint in force = the newest stamped <= t (lockstep=False): the loops' rule
        # on a vehicle. With the mission's setpoints of t delivered first it is the
        # setpoint of t whenever the mission has one (as with exact lockstep pairing),
        # and the last one while the mission clock (the pressure sample) is missing.
        self.loops = {n: LoopRuntime.for_loop(n, self.loop_params[n], lockstep=False)
                      for n in LOOPS}
        self.alive = dict.fromkeys(LOOPS, True)
        self.restart_at = {}            # loop -> restart time ns (None: never)
        self.mission = MissionRuntime(mission, RuntimeConfig(
            envelope=envelope, abort_plan=abort_plan, supervisor=supervisor, lockstep=True))
        # (The mission in lockstep: its diagnostics at the sample instants.)
        self.duration_default = sum(getattr(leg.end, 'duration', 0.0) or leg.end.timeout
                                    for leg in mission.legs)
        self.events = []
        self.setpoints = (math.nan, math.nan, math.nan)
        self.state = 'waiting'
        self.leg_starts = []            # (t s, leg index, name) as the mission status says
        routes = {i: leg.route for i, leg in enumerate(mission.legs) if leg.route is not None}
        self.guidance = GuidanceRuntime(routes, guidance) if routes else None
        self.guidance_out = None

    # ------------------------------------------------------------------ run
    def run(self, duration: float | None = None) -> Trace:
        duration = self.duration_default if duration is None else duration
        end_ns = int(round(duration * 1e9))
        rt = self.plant
        rows = []
        inst = rt.instant()
        while True:
            if inst.sensor_instant:
                self._instant(inst)
                rows.append(self._row(inst.t_ns))
            if rt.time_ns >= end_ns:
                break
            for e in rt.begin_step():
                self._plant_event(e)
            inst = rt.integrate_quiet(end_ns)     # on through the steps without anything
        return self._trace(rows)

    # -------------------------------------------------------------- one instant
    def _instant(self, inst):
        t = inst.t_ns
        self._kills(t)
        outputs = {n: [] for n in LOOPS}
        if self.guidance is not None:
            for s in inst.samples:
                if s.name in GUIDANCE_INPUTS:
                    self.guidance.sample(s.name, s.stamp_ns, mission_value(s))
        # The mission first: its setpoints of t (and a stage change) reach the loops
        # before their samples of t, as when the mission node keeps up with the plant.
        for s in inst.samples:
            if s.name in MISSION_INPUTS:
                for item in self.mission.sample(s.name, s.stamp_ns, mission_value(s), t):
                    self._mission_item(item, t, outputs)
        for item in self.mission.check(t):
            self._mission_item(item, t, outputs)
        for s in inst.samples:
            value, raw = loop_value(s.name, s)
            for n in LOOPS:
                if self.alive[n] and s.name in LOOP_INPUTS[n]:
                    outputs[n] += self.loops[n].sample(s.name, s.stamp_ns, value, t, raw)
        for n in LOOPS:
            if self.alive[n]:
                tick = self.loops[n].tick(t)
                if tick is not None:
                    outputs[n].append(tick)
        for n in LOOPS:
            for out in outputs[n]:
                self._loop_output(n, out, t)

    def _mission_item(self, item, t: int, outputs: dict):
        if isinstance(item, SetpointsOut):
            item = self._guided(item)
            self.setpoints = (item.speed, item.heading, item.depth)
            for n, value in zip(LOOPS, self.setpoints):
                if self.alive[n]:
                    outputs[n] += self.loops[n].setpoint(item.stamp_ns, value,
                                                         item.enabled_for(n), t)
        elif isinstance(item, StageOut):
            if item.stage >= 2:         # stage 1 is the abort itself ('abort: ...')
                self.events.append((t * 1e-9, 'supervisor', item.reason))
            for n in LOOPS:
                if self.alive[n]:
                    self._loop_events(n, self.loops[n].set_stage(item.stage, t))
        elif isinstance(item, StatusOut):
            if item.state == 'aborted' and self.state != 'aborted':
                reason = item.message.split('; ')[0].removeprefix('supervisor: ')
                self.events.append((t * 1e-9, 'supervisor', f'abort: {reason}'))
            if item.state == 'running' and (not self.leg_starts
                                            or self.leg_starts[-1][1] != item.leg_index):
                self.leg_starts.append((t * 1e-9, item.leg_index, item.leg_name))
            self.state = item.state
        elif isinstance(item, MissionEvent) and 'not used until plausible' in item.text:
            reason = item.text.removeprefix('supervisor: ').split(' (stamp ')[0]
            self.events.append((item.t, 'supervisor', f'rejected: {reason}'))

    def _guided(self, item: SetpointsOut) -> SetpointsOut:
        """The mission's setpoints through the guidance (its heading and depth in a
        waypoint leg); a completed route reported to the mission."""
        if self.guidance is None:
            return item
        state = self.mission.state
        g = self.guidance_out = self.guidance.update(
            item.stamp_ns, state.leg_index, state.state == 'running', item.heading, item.depth)
        if g.complete:
            self.mission.route_complete(g.leg_index)
        return dataclasses.replace(item, heading=g.heading, depth=g.depth)

    def _loop_output(self, n: str, out, t: int):
        self._loop_events(n, out.events)
        if out.command is None:
            return
        self.plant.set_command(LOOP_CHANNEL[n], out.command, out.stamp_ns)
        if n == 'speed':
            self.mission.sample('propeller_command', out.stamp_ns, out.command, t)

    def _loop_events(self, n: str, events):
        for e in events:
            t = e.t_ns * 1e-9
            if e.kind == 'tripped':
                self.events.append((t, n, 'safe output: ' + e.reason))
            elif e.kind == 'recovered':
                self.events.append((t, n, 'recovered'))
            elif e.kind == 'implausible':
                reason = e.reason.split(': ', 1)[-1].split(' (stamp ')[0]
                self.events.append((t, n, 'rejected: ' + reason))
            elif e.kind == 'saturated':
                self.events.append((t, n, 'WARN ' + e.text.split(': ', 1)[-1]))

    def _plant_event(self, e):
        t = e.t_ns * 1e-9
        if e.kind == COMMAND_LOST:
            self.events.append((t, 'plant', f'no {e.subject} command: safe value'))
        elif e.kind in (FAULT_STARTED, FAULT_ENDED):
            what = 'start' if e.kind == FAULT_STARTED else 'end'
            self.events.append((t, 'fault', f'{what} {e.fault.kind} {e.fault.target}'))

    def _kills(self, t: int):
        for f in self.plant.kills(t, t + 100_000_000):
            n = KILL_NAMES[f.target]
            self.alive[n] = False
            self.restart_at[n] = None if f.value is None else t + int(round(f.value * 1e9))
            self.events.append((t * 1e-9, n, 'killed'))
        for n, at in list(self.restart_at.items()):
            if at is not None and t >= at:
                # A new node process: fresh runtime, the latched stage and setpoint.
                self._loop_events(n, self.loops[n].restart())
                self.alive[n] = True
                del self.restart_at[n]
                self.events.append((t * 1e-9, n, 'restarted'))

    # -------------------------------------------------------------------- trace
    def _row(self, t_ns: int):
        x = self.plant.state
        c = self.plant.command
        return (t_ns * 1e-9, x[Z], x[PSI], x[U], x[THETA], x[PHI], x[DR], x[DS], x[N],
                c['propeller'], c['rudder'], c['stern_plane'], *self.setpoints,
                *(self.loops[n].guard.safe or not self.alive[n] for n in LOOPS), x[X], x[Y],
                self.guidance_out, self.state)

    def _trace(self, rows) -> Trace:
        a = np.array([r[:-2] for r in rows], dtype=float)
        return Trace(t=a[:, 0], depth=a[:, 1], heading=a[:, 2], speed=a[:, 3], pitch=a[:, 4],
                     roll=a[:, 5], fins=a[:, 6:8], shaft=a[:, 8], commands=a[:, 9:12],
                     setpoints=a[:, 12:15], safe=a[:, 15:18].astype(bool),
                     mission_state=[r[-1] for r in rows], events=self.events,
                     leg_starts=self.leg_starts,
                     north=a[:, 18], east=a[:, 19], guidance=[r[-2] for r in rows])
