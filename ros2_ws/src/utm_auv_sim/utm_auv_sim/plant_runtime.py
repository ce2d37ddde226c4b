"""The simulated vehicle and its sensors as one deterministic machine, driven without
DDS or wall time: the plant node (plant_node.py) wraps it in its time modes and
topics, and anything else (a test, an offline graph) can drive it directly.

``PlantRuntime`` holds the model and its held commands with the command watchdog
(plant.py), the sensor physics (sensors.py) and schedule, the error model of each sensor
(sensor_errors.py), the ocean current (ocean_current.py) and the fault injector
(faults.py). Every decision about the vehicle and its sensors is made here; nothing
here knows about messages, topics, stamps of another clock or wall time.

Time is plant time: integer nanoseconds from 0, ``step_index * step_ns``. One model step,
in this order (as the node and the offline graph have always done it):

    rt.instant()          the sensor instant at t: sensors due at t are measured (true
                          value -> error model), samples whose release time has come are
                          released (after the sensor faults), ground truth when due
    rt.set_command(...)   commands computed from those samples act from t on
    rt.begin_step()       at t: ocean current, command watchdog, fault starts and ends
                          (returned as events)
    rt.integrate()        one RK4 step to t + dt; returns the instant at t + dt

``step()`` is ``begin_step()`` + ``integrate()``; ``advance_to(t_ns)`` steps until the
plant time reaches t_ns. ``instant()`` is taken once per step (a second call returns the
same ``Instant``); the first one, t = 0, must be taken before the first ``begin_step``
(``advance_to`` takes it itself).

Samples (``SensorSample``) carry exactly what the messages carry: compass heading rad
[0, 2 pi) magnetic; gyro (x, y, z) rad/s FLU; inclinometer (pitch, roll) rad;
pressure Pa absolute; DVL velocity (x, y, z) m/s FLU and altitude m, or value None and
altitude NaN without bottom lock (also a dropped DVL sample: the DVL reports a dropout,
``dropout`` True, never silent); propeller rad/s. Other dropped samples are absent. ``stamp_ns`` is
the measurement time (a latency releases the sample later, with its measurement stamp);
``variance`` the white-noise variance of the sensor (0 with its noise off).

Events (``Event``): the command watchdog tripping (``COMMAND_LOST``: a watched channel
without commands for command_timeout, now on its safe value) and lifting
(``COMMAND_RESTORED``: an accepted command again), a fault starting or ending
(``FAULT_STARTED`` / ``FAULT_ENDED``), each with the plant time and a log line.
No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import sensors
from .faults import Fault, FaultInjector, describe
from .ocean_current import OceanCurrent
from .plant import CommandResult, InitialConditions, Plant
from .sensor_errors import build_error_models
from .vehicle_model import Z, NpsAuv2Model

COMMAND_LOST = 'command_lost'
COMMAND_RESTORED = 'command_restored'
FAULT_STARTED = 'fault_started'
FAULT_ENDED = 'fault_ended'
GROUND_TRUTH = 'ground_truth'


@dataclass(frozen=True)
class SensorSample:
    """One released sensor sample (see the module docstring for the units)."""

    name: str
    stamp_ns: int                 # measurement time, plant ns
    value: object                 # float or tuple; None: DVL without bottom lock
    variance: float = 0.0         # white-noise variance, value unit squared
    altitude: float = math.nan    # DVL only: m above the sea floor, NaN without lock
    dropout: bool = False         # DVL only, value None: a dropped ping (else no lock)

    @property
    def bottom_lock(self) -> bool:
        return self.name == 'dvl' and self.value is not None


@dataclass(frozen=True)
class GroundTruth:
    """The true state at an instant: the 17 model states (vehicle_model indices U ... N,
    NED/FRD, fin angles after lag and saturation)."""

    stamp_ns: int
    state: tuple


@dataclass(frozen=True)
class Instant:
    """What the vehicle's sensors give at plant time ``t_ns``."""

    t_ns: int
    step_index: int
    measured: tuple               # the names sampled now ('ground_truth' included)
    samples: tuple                # SensorSamples released now, in sensor order
    ground_truth: GroundTruth | None

    @property
    def sensor_instant(self) -> bool:
        """True when any sensor (or the ground truth) was sampled at this step."""
        return bool(self.measured)

    def sample(self, name: str) -> SensorSample | None:
        """The newest released sample of ``name``, or None."""
        found = [s for s in self.samples if s.name == name]
        return found[-1] if found else None


@dataclass(frozen=True)
class Event:
    kind: str                     # COMMAND_LOST, COMMAND_RESTORED, FAULT_STARTED, FAULT_ENDED
    t_ns: int
    subject: str                  # the channel, or the fault's target
    text: str                     # one log line
    fault: Fault | None = None


@dataclass(frozen=True)
class Step:
    events: tuple                 # at the start of the step (plant time before it)
    instant: Instant              # at the end of the step


def _variance(model) -> float:
    """The white-noise variance of a sensor (0 when its noise is off)."""
    noise = model.config.noise
    if not noise.enabled:
        return 0.0
    std = noise.std if isinstance(noise.std, (int, float)) else max(noise.std)
    return float(std) ** 2


class PlantRuntime:
    def __init__(self, model: NpsAuv2Model, initial: InitialConditions = InitialConditions(),
                 integration_rate_hz: float = 100.0, *, rates_hz: dict | None = None,
                 sensor_config: sensors.SensorConfig | None = None,
                 environment: dict | None = None, seed: int = 0,
                 command_timeout: float = 0.0, safe_commands: dict | None = None,
                 faults=(), watched=('propeller', 'rudder', 'stern_plane')):
        rate = float(integration_rate_hz)
        step_ns = round(1e9 / rate) if math.isfinite(rate) and rate > 0 else 0
        if not (1.0 <= rate <= 1000.0) or abs(step_ns - 1e9 / rate) > 1e-6:
            raise ValueError(f'integration_rate_hz must be in [1, 1000] Hz with a whole '
                             f'number of nanoseconds per step, got {rate}')
        rates = dict(rates_hz) if rates_hz is not None else {
            n: 10.0 for n in ('compass', 'gyro', 'inclinometer', 'pressure', 'dvl',
                              'propeller', GROUND_TRUTH)}
        self.injector = FaultInjector(faults,
                                      fin_time_constant=model.params.actuator_time_constant)
        self.plant = Plant(model, initial, step_ns, command_timeout=command_timeout,
                           watched=watched, safe_commands=safe_commands,
                           faults=self.injector)
        self.sensor_config = sensor_config or sensors.SensorConfig(gravity=model.params.g)
        self.schedule = sensors.SensorSchedule(rate, rates)
        env = environment or {}
        self.errors = build_error_models(env.get('sensor_errors'), seed, rates)
        self.ocean = OceanCurrent(env.get('ocean_current'), seed, step_ns)
        self.variances = {name: _variance(m) for name, m in self.errors.items()}
        self.command_stamp_ns = dict.fromkeys(self.plant.command)  # stamp of each held command
        self.active_faults: list = []
        self._dvl_altitude = {}       # measurement stamp -> altitude, for delayed DVL samples
        self._instant: Instant | None = None
        self._begun: int | None = None
        self._pending: list = []      # events between steps (command watchdog lifted)

    # ------------------------------------------------------------------ state
    @property
    def time_ns(self) -> int:
        return self.plant.time_ns

    @property
    def step_index(self) -> int:
        return self.plant.step_index

    @property
    def step_ns(self) -> int:
        return self.plant.step_ns

    @property
    def dt(self) -> float:
        return self.plant.dt

    @property
    def state(self) -> list:
        """The true model state now (vehicle_model indices)."""
        return self.plant.state

    @property
    def command(self) -> dict:
        """The held command of each channel (after clipping, or the safe value)."""
        return self.plant.command

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self.plant.time_ns, tuple(self.plant.state))

    # --------------------------------------------------------------- commands
    def set_command(self, channel: str, value: float, stamp_ns: int | None = None
                    ) -> CommandResult:
        """Hold ``value`` on ``channel`` from now on (plant.Plant.set_command: a NaN/inf
        is rejected, a value beyond the actuator limit clipped). ``stamp_ns``: the stamp
        of the samples it was computed from, plant time (kept in command_stamp_ns). A
        command on a channel the watchdog had taken lifts it (an event at the next
        begin_step)."""
        lost = channel in self.plant.commands_lost
        result = self.plant.set_command(channel, value)
        if result.accepted:
            if stamp_ns is not None:
                self.command_stamp_ns[channel] = int(stamp_ns)
            if lost:
                t = self.plant.time_ns
                self._pending.append(Event(
                    COMMAND_RESTORED, t, channel,
                    f'{channel} commands again at {t * 1e-9:.2f} s: command watchdog lifted'))
        return result

    # ----------------------------------------------------------------- faults
    def add_fault(self, fault: Fault) -> None:
        """A fault at run time (faults.FaultInjector.add: validated)."""
        self.injector.add(fault)

    def clear_faults(self) -> int:
        """End every active fault now; how many."""
        return self.injector.clear(t_ns=self.plant.time_ns)

    def kills(self, t_from_ns: int, t_to_ns: int) -> list:
        """controller_kill faults starting in [from, to): the owner of the processes
        carries them out."""
        return self.injector.kills(t_from_ns, t_to_ns)

    def _fault_events(self, t: int) -> list:
        active = self.injector.active(t)
        if active == self.active_faults:
            return []
        started = [f for f in active if f not in self.active_faults]
        ended = [f for f in self.active_faults if f not in active]
        self.active_faults = active
        return ([Event(FAULT_STARTED, t, f.target,
                       f'fault started at {t * 1e-9:.2f} s: {describe(f)}', f) for f in started]
                + [Event(FAULT_ENDED, t, f.target,
                         f'fault ended at {t * 1e-9:.2f} s: {describe(f)}', f) for f in ended])

    # ------------------------------------------------------------------- time
    def instant(self, t_ns: int | None = None) -> Instant:
        """The sensor instant at the current plant time (``t_ns``, if given, must be
        it): measured once per step, the same object when asked again."""
        p = self.plant
        if t_ns is not None and t_ns != p.time_ns:
            raise ValueError(f'instant({t_ns}): the plant is at {p.time_ns} ns')
        if self._instant is not None and self._instant.step_index == p.step_index:
            return self._instant
        t = p.time_ns
        due = self.schedule.due(p.step_index)
        x = p.state
        cfg = self.sensor_config
        truth = None
        for name in due:
            if name == GROUND_TRUTH:
                truth = GroundTruth(t, tuple(x))
                continue
            if name == 'compass':
                true = sensors.compass(x, cfg)
            elif name == 'gyro':
                true = sensors.gyro_flu(x)
            elif name == 'inclinometer':
                true = sensors.inclinometer(x)
            elif name == 'pressure':
                true = sensors.pressure(x, cfg)
            elif name == 'dvl':
                true, altitude, _ = sensors.dvl(x, cfg)
                self._dvl_altitude[t] = altitude
            else:
                true = sensors.propeller(x)
            self.errors[name].measure(t, true)
        released = []
        for name, model in self.errors.items():
            for s in model.release(t):
                sample = self._released(name, s)
                if sample is not None:
                    released.append(sample)
        self._instant = Instant(t, p.step_index, tuple(due), tuple(released), truth)
        return self._instant

    def _released(self, name: str, s) -> SensorSample | None:
        """An error-model sample after the sensor faults; None when nothing is
        published (dropped), except for the DVL, which then reports no lock."""
        v = s.value
        if self.injector.holds_faults:
            v = self.injector.sensor(name, s.stamp_ns, v)
        var = self.variances[name]
        if name == 'dvl':
            altitude = self._dvl_altitude.pop(s.stamp_ns, math.nan)
            if v is None:
                # Dropped by the error model or a dropout fault, or no lock (no value).
                dropout = s.dropped or s.value is not None
                return SensorSample(name, s.stamp_ns, None, var, math.nan, dropout)
            return SensorSample(name, s.stamp_ns, v, var, altitude)
        if v is None:
            return None
        return SensorSample(name, s.stamp_ns, v, var)

    def begin_step(self) -> tuple:
        """At the current plant time, before integrating: the ocean current, the command
        watchdog and the fault starts/ends; the events (with those since the last
        step)."""
        p = self.plant
        if self._instant is None or self._instant.step_index != p.step_index:
            raise RuntimeError(f'begin_step at {p.time_ns} ns before instant(): the '
                               "samples of this instant would be lost")
        p.current = self.ocean.at(p.time_ns, p.state[Z])
        events, self._pending = self._pending, []
        for channel in p.check_commands():
            events.append(Event(
                COMMAND_LOST, p.time_ns, channel,
                f'no {channel} command for {p.command_timeout_ns * 1e-9:g} s: '
                f'{channel} set to its safe value {p.safe_commands[channel]:g}'))
        if self.injector.holds_faults:
            events += self._fault_events(p.time_ns)
        self._begun = p.step_index
        return tuple(events)

    def integrate(self) -> Instant:
        """One RK4 step (after begin_step); the instant at the new time."""
        if self._begun != self.plant.step_index:
            raise RuntimeError('integrate() without begin_step() at this time')
        self.plant.step()
        return self.instant()

    def integrate_quiet(self, end_ns: int) -> Instant:
        """``integrate()``, then on through the steps at which nothing happens, in one call
        of the compiled kernel (``Plant.step``): steps whose instant measures and releases
        nothing and whose ``begin_step`` has no event (no command watchdog trip, nothing
        pending, no fault held), under a constant ocean current. Stops at the first step
        where something happens, or at the first at or after ``end_ns``, and returns the
        instant there: the same states, samples and events as ``begin_step()`` and
        ``integrate()`` step by step (tests/test_plant_runtime.py). For a driver that
        looks only at what happens (the offline graph)."""
        inst = self.integrate()
        p = self.plant
        stop = self._quiet_until(inst, end_ns)
        if stop > p.step_index:
            # begin_step at each quiet step: the same current (constant), no event.
            p.current = self.ocean.at((stop - 1) * p.step_ns, p.state[Z])
            self._begun = stop - 1
            p.step(stop - p.step_index)
            return self.instant()
        return inst

    def _quiet_until(self, inst: Instant, end_ns: int) -> int:
        """The first step from now at which something happens (see integrate_quiet)."""
        p = self.plant
        i = p.step_index
        if (inst.measured or inst.samples or self._pending or self.injector.holds_faults
                or not self.ocean.constant):
            return i
        step_ns = p.step_ns
        stop = min(self.schedule.next_due(i), -(-end_ns // step_ns))
        for model in self.errors.values():
            release = model.next_release_ns()
            if release is not None:
                stop = min(stop, -(-release // step_ns))
        if p.command_timeout_ns:
            for c in p.watched:
                last = p.command_time_ns[c]
                if last is not None and c not in p.commands_lost:
                    # check_commands trips at the first step more than the timeout after.
                    stop = min(stop, (last + p.command_timeout_ns) // step_ns + 1)
        return max(stop, i)

    def step(self) -> Step:
        events = self.begin_step()
        return Step(events, self.integrate())

    def advance_to(self, t_ns: int) -> list:
        """Step until the plant time reaches ``t_ns``; the steps (events, instants). An
        instant not yet taken at the start comes first (as a step without events)."""
        out = []
        if self._instant is None or self._instant.step_index != self.plant.step_index:
            out.append(Step((), self.instant()))
        while self.plant.time_ns < t_ns:
            out.append(self.step())
        return out
