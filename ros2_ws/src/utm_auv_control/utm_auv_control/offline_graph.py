"""The node graph of ``scripts/run_mission.py`` in one process, without DDS: plant with
sensor errors and faults, the three loops with their watchdogs, the mission with its
supervisor, the plant's command watchdog -- the same functional core the nodes wrap,
wired with the lockstep semantics of the graph (the commands computed from the samples
of instant t act from t on). Deterministic and fast (about 1 s per 100 s of mission):
the fault tests and the README fault table are made with it.

What each part does here, as its node does it:
  plant      100 Hz RK4; sensors at 10 Hz through the error models, then the sensor
             faults (a dropped sample is not delivered; the DVL's arrives without lock);
             command watchdog (command_timeout, safe_commands); actuator and current
             faults at every step
  loops      one update per primary sample (speed: DVL, heading: compass, depth:
             pressure) with the secondary samples of the same stamp, decimated to the
             control period, the setpoint in force; ``LoopGuard`` on arrival times;
             while the primary is missing, the safe output once per control period
  mission    ``MissionRunner`` on every pressure sample, ``Supervisor`` on every update
             and every check_period, abort setpoints from ``AbortPlan``; after the abort
             ``Supervisor.watch_abort`` and the loops' ``LoopStage`` (abort gains, safe
             actuators)
  inputs     every sample through a ``Plausibility`` (one per loop, one for the
             supervisor): an implausible one feeds no watchdog and is not used
  kills      a ``controller_kill`` fault stops a loop (no commands) and, after
             ``restart_after_s``, starts a fresh controller that takes the current
             setpoint, as a restarted node gets the latched one

``OfflineGraph(...).run()`` returns a ``Trace``: arrays sampled at 10 Hz and a list of
events (time, source, text) -- watchdog trips and recoveries, aborts, lost commands,
fault starts and ends. Units SI; depth positive down, heading from north (marine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from utm_auv_sim import sensors
from utm_auv_sim.faults import FaultInjector
from utm_auv_sim.ocean_current import OceanCurrent
from utm_auv_sim.plant import InitialConditions, Plant
from utm_auv_sim.sensor_errors import build_error_models
from utm_auv_sim.vehicle_model import NpsAuv2Model, load_vehicle

from .depth_controller import DepthController
from .heading_controller import HeadingController
from .health import WARN, Health
from .mission import Measurement, Mission, MissionRunner
from .parameters import RPM_TO_RAD_S
from .plausibility import Limits, Plausibility
from .speed_controller import SpeedController
from .supervisor import AbortPlan, Envelope, LoopStage, Reading, Supervisor
from .watchdog import LoopGuard

STEP_NS = 10_000_000            # 100 Hz integration
SAMPLE_DIVISOR = 10             # sensors at 10 Hz
RHO_G = 1025.0 * 9.81
P_ATM = 101325.0

# Defaults of the nodes (speed_node / heading_node / depth_node SAFE_OUTPUT).
SAFE_OUTPUTS = {'speed': 1000.0 * RPM_TO_RAD_S, 'heading': 0.0,
                'depth': math.radians(-5.0)}
LOOP_INPUTS = {'speed': ('dvl',), 'heading': ('compass', 'gyro'),
               'depth': ('pressure', 'inclinometer', 'gyro')}
LOOP_CHANNEL = {'speed': 'propeller', 'heading': 'rudder', 'depth': 'stern_plane'}
KILL_NAMES = {'speed_controller': 'speed', 'heading_controller': 'heading',
              'depth_controller': 'depth'}


def default_environment() -> dict:
    """The plant node's default environment (utm_auv_sim/config/environment.yaml)."""
    import yaml
    from pathlib import Path

    import utm_auv_sim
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

    def first_event(self, source: str, contains: str = '', after: float = -math.inf):
        for t, src, text in self.events:
            if src == source and contains in text and t >= after:
                return t, text
        return None

    def at(self, t: float) -> int:
        return int(np.searchsorted(self.t, t - 1e-9))


class _Loop:
    """One controller node: controller, guard, decimation, last output."""

    def __init__(self, name: str, params: dict, input_timeout: float, safe_output: float,
                 frozen_timeout: float):
        cls = {'speed': SpeedController, 'heading': HeadingController,
               'depth': DepthController}[name]
        self.name, self.cls, self.params = name, cls, dict(params)
        self.controller = cls(**self.params)
        p = self.controller.parameters
        limit = (p['max_rpm'] * RPM_TO_RAD_S if name == 'speed' else
                 p['max_rudder'] if name == 'heading' else p['max_stern_plane'])
        self.guard = LoopGuard(LOOP_INPUTS[name], input_timeout, safe_output, limit,
                               frozen_timeout, Plausibility(Limits(atmospheric_pressure=P_ATM)))
        self.safe_output = safe_output
        self.stage = LoopStage(self.controller, 0.0 if name == 'speed' else safe_output)
        self.implausible = set()            # inputs rejected at the current instant
        self.last_output = None
        self.last_update_ns = None
        self.last_primary = None
        self.alive = True
        self.health = Health()
        self.saturation_reported = False

    def restart(self, input_timeout, safe_output, frozen_timeout):
        stage = self.stage.stage
        self.__init__(self.name, self.params, input_timeout, safe_output, frozen_timeout)
        self.set_stage(stage)           # as a restarted node gets the latched stage

    def set_stage(self, stage: int):
        """As ControllerNode._apply_stage."""
        self.stage.set_stage(stage)
        self.controller = self.stage.controller
        fixed = self.stage.fixed_output
        self.guard.safe_output = self.safe_output if fixed is None else fixed
        if fixed is not None:
            self.last_output = fixed

    def due(self, t_ns):
        if self.last_update_ns is None:
            return True
        period = int(round(self.controller.parameters['control_period'] * 1e9))
        return t_ns - self.last_update_ns >= period - 1000


class OfflineGraph:
    def __init__(self, mission: Mission, faults=(), environment: dict | None = None,
                 seed: int = 0, input_timeout: float = 1.0, frozen_timeout: float = 2.0,
                 safe_outputs: dict | None = None,
                 controller_params: dict | None = None, envelope: Envelope = Envelope(),
                 abort_plan: AbortPlan = AbortPlan(), command_timeout: float = 2.0,
                 supervisor: bool = True, initial: InitialConditions = InitialConditions(),
                 sea_floor_depth: float = 60.0):
        params = load_vehicle()
        model = NpsAuv2Model(params)
        self.injector = FaultInjector(faults, fin_time_constant=params.actuator_time_constant)
        self.plant = Plant(model, initial, STEP_NS, command_timeout=command_timeout,
                           faults=self.injector)
        if environment is None:
            environment = default_environment()
        env = environment
        rates = {n: 10.0 for n in ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl',
                                   'propeller')}
        self.errors = build_error_models(env.get('sensor_errors'), seed, rates)
        self.ocean = OceanCurrent(env.get('ocean_current'), seed, STEP_NS)
        self.cfg = sensors.SensorConfig(sea_floor_depth=sea_floor_depth, gravity=params.g)
        self.mission = mission
        self.runner = MissionRunner(mission)
        self.supervisor_on = supervisor
        self.supervisor = Supervisor(envelope,
                                     plausibility=Plausibility(Limits(atmospheric_pressure=P_ATM)))
        self.abort_plan = abort_plan
        self.input_timeout = input_timeout
        self.safe_outputs = dict(SAFE_OUTPUTS, **(safe_outputs or {}))
        cp = controller_params or {}
        self.frozen_timeout = frozen_timeout
        self.loops = {n: _Loop(n, cp.get(n, {}), input_timeout, self.safe_outputs[n],
                               frozen_timeout) for n in ('speed', 'heading', 'depth')}
        self.events = []
        self.abort_t = None
        self.abort_depth = None
        self.abort_heading = 0.0
        self.setpoints = None
        self.last_valid = {}            # sensor -> latest valid value (the mission's view)
        self.last_pressure_ns = None
        self.active_faults = []
        self.kill_times = {}            # loop -> restart time ns (None: never)

    # ------------------------------------------------------------------ run
    def run(self, duration: float | None = None) -> Trace:
        if duration is None:
            duration = sum(getattr(leg.end, 'duration', 0.0) or leg.end.timeout
                           for leg in self.mission.legs)
        steps = int(round(duration * 1e9 / STEP_NS))
        rows = []
        self.runner.start(0.0)
        self.supervisor.begin(0.0)
        self.setpoints = self.runner.state.setpoints
        sp = self.setpoints
        self.current_setpoints = (sp.speed, sp.heading, sp.depth)
        for k in range(steps + 1):
            t_ns = self.plant.time_ns
            if k % SAMPLE_DIVISOR == 0:
                self._instant(t_ns)
                rows.append(self._row(t_ns))
            if k == steps:
                break
            for channel in self.plant.check_commands():
                self.events.append((t_ns * 1e-9, 'plant', f'no {channel} command: safe value'))
            self._faults_changed(t_ns)
            self.plant.current = self.ocean.at(t_ns, self.plant.state[8])
            self.plant.step()
        return self._trace(rows)

    def _faults_changed(self, t_ns):
        if not self.injector.faults:
            return
        active = self.injector.active(t_ns)
        if active != self.active_faults:
            for f in active:
                if f not in self.active_faults:
                    self.events.append((t_ns * 1e-9, 'fault', f'start {f.kind} {f.target}'))
            for f in self.active_faults:
                if f not in active:
                    self.events.append((t_ns * 1e-9, 'fault', f'end {f.kind} {f.target}'))
            self.active_faults = active

    # -------------------------------------------------------------- one instant
    def _instant(self, t_ns: int):
        x = self.plant.state
        self._kills(t_ns)
        delivered = self._sample(t_ns, x)
        # Mission and supervisor (pressure is the mission clock).
        if 'pressure' in delivered:
            self.last_pressure_ns = t_ns
            self._mission_update(t_ns, delivered)
        elif self.last_pressure_ns is None or t_ns - self.last_pressure_ns > 200_000_000:
            self._supervise(t_ns)
        # Loops: the samples of this instant, then the commands act from t on.
        for name, loop in self.loops.items():
            if not loop.alive:
                continue
            value = self._loop_update(loop, t_ns, delivered)
            if value is not None:
                self.plant.set_command(LOOP_CHANNEL[name], value)

    def _sample(self, t_ns: int, x) -> dict:
        cfg = self.cfg
        true = {'compass': sensors.compass(x, cfg), 'gyro': sensors.gyro_flu(x),
                'inclinometer': sensors.inclinometer(x), 'pressure': sensors.pressure(x, cfg),
                'dvl': sensors.dvl(x, cfg)[0], 'propeller': sensors.propeller(x)}
        out = {}
        for name, value in true.items():
            self.errors[name].measure(t_ns, value)
            for s in self.errors[name].release(t_ns):
                v = self.injector.sensor(name, s.stamp_ns, s.value) if self.injector.faults \
                    else s.value
                if v is None and name != 'dvl':
                    continue            # dropped: nothing is published
                out[name] = v           # DVL: None = published without bottom lock
        t = t_ns * 1e-9
        for loop in self.loops.values():
            loop.implausible = set()
        for name, v in out.items():
            if v is not None:
                verdict = self.supervisor.feed(name, t, v)
                if verdict.ok:
                    self.last_valid[name] = v
                elif verdict.first:
                    self.events.append((t, 'supervisor', 'rejected: ' + verdict.reason))
                for loop in self.loops.values():
                    if name in loop.guard.watchdog.timeouts:
                        verdict = loop.guard.feed(name, t, v)
                        if not verdict.ok:
                            loop.implausible.add(name)
                            if verdict.first:
                                self.events.append((t, loop.name, 'rejected: ' + verdict.reason))
        return out

    def _kills(self, t_ns: int):
        for f in self.injector.kills(t_ns, t_ns + SAMPLE_DIVISOR * STEP_NS):
            loop = self.loops[KILL_NAMES[f.target]]
            loop.alive = False
            restart = None if f.value is None else t_ns + int(round(f.value * 1e9))
            self.kill_times[loop.name] = restart
            self.events.append((t_ns * 1e-9, loop.name, 'killed'))
        for name, restart in list(self.kill_times.items()):
            if restart is not None and t_ns >= restart:
                loop = self.loops[name]
                loop.restart(self.input_timeout, self.safe_outputs[name], self.frozen_timeout)
                del self.kill_times[name]
                self.events.append((t_ns * 1e-9, name, 'restarted'))

    # ------------------------------------------------------------------ mission
    def _mission_update(self, t_ns: int, d: dict):
        t = t_ns * 1e-9
        dvl = d.get('dvl')
        p = d['pressure']
        m = Measurement(speed=dvl[0] if dvl is not None else None,
                        heading=d.get('compass'), depth=(p - P_ATM) / RHO_G)
        self.runner.update(t, m)
        self._supervise(t_ns)
        self._publish_setpoints(t_ns)

    def _reading(self, t_ns: int) -> Reading:
        lv = self.last_valid
        incl = lv.get('inclinometer')
        altitude = None
        if lv.get('dvl') is not None:
            altitude = sensors.dvl(self.plant.state, self.cfg)[1]
        return Reading(depth=(lv['pressure'] - P_ATM) / RHO_G if 'pressure' in lv else None,
                       altitude=altitude, pitch=incl[0] if incl else None,
                       roll=incl[1] if incl else None, mission_time=t_ns * 1e-9,
                       speed=lv['dvl'][0] if lv.get('dvl') is not None else None,
                       propeller=lv.get('propeller'),
                       propeller_command=(self.loops['speed'].last_output
                                          if self.loops['speed'].alive else None))

    def _supervise(self, t_ns: int):
        if not self.supervisor_on or self.runner.state.state != 'running':
            if self.abort_t is not None:
                self._stage(t_ns, self.supervisor.watch_abort(t_ns * 1e-9, self._reading(t_ns)))
                self._publish_setpoints(t_ns)
            return
        v = self.supervisor.check(t_ns * 1e-9, self._reading(t_ns))
        if v is not None:
            before = self.runner.state
            self.runner.abort(max(t_ns * 1e-9, before.mission_time), f'supervisor: {v.reason}')
            self.abort_t = t_ns * 1e-9
            measured = self._reading(t_ns).depth
            self.abort_depth = before.setpoints.depth if measured is None else \
                max(0.0, min(measured, before.setpoints.depth))
            self.abort_heading = before.setpoints.heading
            self.events.append((t_ns * 1e-9, 'supervisor', f'abort: {v.reason}'))
            self.supervisor.abort(t_ns * 1e-9)
        self._publish_setpoints(t_ns)

    def _stage(self, t_ns: int, change):
        """A stage change of the supervisor reaches every loop (the node graph: the
        safety/stage topic)."""
        if change is None:
            return
        self.events.append((t_ns * 1e-9, 'supervisor', change.reason))
        for loop in self.loops.values():
            loop.set_stage(change.stage)

    def _publish_setpoints(self, t_ns: int):
        sp = self.runner.state.setpoints
        if self.abort_t is not None:
            self.current_setpoints = self.abort_plan.setpoints(
                t_ns * 1e-9, self.abort_t, self.abort_depth, self.abort_heading)
        else:
            self.current_setpoints = (sp.speed, sp.heading, sp.depth)

    # -------------------------------------------------------------------- loops
    def _loop_update(self, loop: _Loop, t_ns: int, d: dict):
        t = t_ns * 1e-9
        primary = LOOP_INPUTS[loop.name][0]
        has_primary = primary in d and (d[primary] is not None or loop.name == 'speed')
        if not has_primary:
            # Node: on_loop, once per control period while the primary is missing.
            if loop.last_primary is not None and t - loop.last_primary <= \
                    1.5 * loop.controller.parameters['control_period']:
                return None
            return loop.guard.safe_output if self._guarded(loop, t) else None
        loop.last_primary = t
        if self._guarded(loop, t):
            return loop.guard.safe_output
        if loop.stage.fixed_output is not None:
            return loop.stage.fixed_output
        if loop.implausible & set(LOOP_INPUTS[loop.name]):
            return loop.last_output
        sp_speed, sp_heading, sp_depth = self.current_setpoints
        if not loop.due(t_ns):
            return loop.last_output
        c = loop.controller
        try:
            if loop.name == 'speed':
                if d['dvl'] is None:
                    return loop.last_output
                out = c.update(t, sp_speed, d['dvl'][0])
            elif loop.name == 'heading':
                if 'gyro' not in d:
                    return loop.last_output
                out = c.update(t, sp_heading, d['compass'], -d['gyro'][2])
            else:
                if 'gyro' not in d or 'inclinometer' not in d:
                    return loop.last_output
                out = c.update(t, sp_depth, (d['pressure'] - P_ATM) / RHO_G,
                               d['inclinometer'][0], -d['gyro'][1])
        except ValueError:
            return loop.last_output
        loop.last_update_ns = t_ns
        loop.last_output = out.output
        loop.health.saturation(t, out.saturated)
        if loop.health.saturated_since is None:
            loop.saturation_reported = False
        elif not loop.saturation_reported and \
                t - loop.health.saturated_since > loop.health.saturation_warn_time:
            loop.saturation_reported = True
            level, message, _ = loop.health.report(t)
            if level >= WARN:
                self.events.append((t, loop.name, 'WARN ' + message))
        return out.output

    def _guarded(self, loop: _Loop, t: float) -> bool:
        dec = loop.guard.evaluate(t)
        if dec.transition == 'tripped':
            loop.controller.reset()
            loop.last_output = loop.guard.safe_output
            self.events.append((t, loop.name, 'safe output: ' + dec.reason))
        elif dec.transition == 'recovered':
            loop.controller.reset()
            loop.last_update_ns = None
            self.events.append((t, loop.name, 'recovered'))
        return dec.safe

    # -------------------------------------------------------------------- trace
    def _row(self, t_ns: int):
        x = self.plant.state
        c = self.plant.command
        return (t_ns * 1e-9, x[8], x[11], x[0], x[10], x[9], x[12], x[13], x[16],
                c['propeller'], c['rudder'], c['stern_plane'], *self.current_setpoints,
                *(self.loops[n].guard.safe or not self.loops[n].alive
                  for n in ('speed', 'heading', 'depth')), self.runner.state.state)

    def _trace(self, rows) -> Trace:
        a = np.array([r[:-1] for r in rows], dtype=float)
        return Trace(t=a[:, 0], depth=a[:, 1], heading=a[:, 2], speed=a[:, 3], pitch=a[:, 4],
                     roll=a[:, 5], fins=a[:, 6:8], shaft=a[:, 8], commands=a[:, 9:12],
                     setpoints=a[:, 12:15], safe=a[:, 15:18].astype(bool),
                     mission_state=[r[-1] for r in rows], events=self.events)
