"""One control loop's per-sample logic, without rclpy: what a controller node (and the
offline graph) does with each sensor sample, setpoint, safety stage, clock tick and
parameter set. Plain values in (floats, tuples, integer-nanosecond stamps), plain
values out (``Output``, ``State``, ``Event``, ``Report``); no message types. The nodes
(``controller_node.py`` and ``speed_node.py`` / ``heading_node.py`` / ``depth_node.py``)
only turn messages into these values and back.

One runtime per loop: ``SpeedLoop`` (DVL forward velocity -> propeller), ``HeadingLoop``
(compass heading and gyro yaw rate r = -gyro z, FLU -> rudder), ``DepthLoop`` (pressure
-> depth, inclinometer pitch, gyro pitch rate q = -gyro y -> stern plane), built with
``LoopRuntime.for_loop(name, params, lockstep=...)`` from the same Params the nodes
declare (``parameter_specs()``; missing values take the defaults).

The rules (the nodes' behaviour; times in ns on the caller's clock, ``now_ns``: the node
clock, sim time with use_sim_time):

One command per primary sample. Every sample of the primary input (compass for heading,
pressure for depth, DVL for speed) gives one output, computed from the inputs paired by
stamp (``input_sync.StampSync``) and stamped with that stamp, never with the clock. When
no update is possible (no setpoint yet, input rejected, an input missing, not due) it is
the last output again (nothing before the first update, ``Output.command`` None), so the
plant gets one command per sample once the loop runs (the lockstep mode relies on it).
Updates are decimated to ``control_period`` on the input stamps.

Setpoints: normally the setpoint in force at t is the newest one stamped <= t
(``SetpointBook``). With ``lockstep`` each sample is paired with the setpoint stamped t
(within ``sync_slop``; the mission node publishes one per sample) and waits for it, which
makes the result independent of arrival order. Setpoints outside the loop's range
(speed +-3 m/s, heading +-4 pi rad, depth 0 to ``max_depth``) or not finite are rejected.

Watchdog (``watchdog.LoopGuard``, on arrival times ``now_ns``): every input has the
staleness timeout ``input_timeout`` s; an input whose value has not changed for
``frozen_timeout`` s is stale too. While one is stale the loop sends ``safe_output``
instead of the controller's output (``Output.kind`` 'safe', an inactive ``State``
stamped with the clock), on each primary sample and, when the primary itself is missing,
once per control_period from ``tick`` (stamped with the clock). The trip resets the
controller and is a 'tripped' event and a diagnostics report; as soon as every input is
fresh again the loop recovers by itself ('recovered', controller reset). A gap: a paired
(secondary) input that stops altogether -- no samples at all, unlike implausible or
frozen ones -- holds the primary samples in the pairing, which waits for it: the loop
then sends nothing, not even the safe output (the primary is not missing, so ``tick``
does not step in); the plant's command watchdog is the backstop.

Plausibility (``plausibility.py``): every usable sample is checked against its physical
range and largest rate of change. An implausible sample is rejected like a stale one (it
does not feed the watchdog, the loop keeps its last output for it) and reported once per
episode (an 'implausible' event, a WARN in the next report).

Released loop (``enabled`` false): the loop sends ``NEUTRAL_OUTPUT`` (0: rudder and
stern plane centred, propeller stopped) on every sample, resets its controller once and
reports an inactive state; stale inputs still give the safe output, stage 3 its fixed
output.

Safety stage (``set_stage``; ``supervisor.STAGE_NAMES``): from stage 2 the loop flies a
controller with its module's ``ABORT_GAINS``; in stage 3 it sends a fixed output
(propeller 0, rudder and stern plane their safe_output), also in place of the safe
output. The stage takes effect at the next sample. Back below stage 2: the own
controller, reset, with the parameters as they are now.

Parameters: ``check_parameters`` says why a set is refused (all or nothing: a value of
the wrong type or range, a parameter fixed at start, the safe output beyond the output
limit or pointing the wrong way, a control period too long for the input timeout);
``set_parameters`` applies a set (the next sample uses it). A gain set in stage 2 or 3
acts on the abort controller.

Diagnostics: ``report(t)`` is the loop's health (``health.Health``) with the counters;
the periodic one is due every ``diagnostics_period`` s: ``diagnostics(now)`` on the
clock, or in lockstep with the outputs at the first sample instant of each period
(``Output.periodic``), without machine-dependent values.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from time import perf_counter
from typing import Mapping

from .depth_controller import DepthController
from .health import Health
from .heading_controller import HeadingController
from .input_sync import StampSync
from utm_auv_common.parameters import Param
from utm_auv_common.periodic import Periodic

from .parameters import (RPM_TO_RAD_S, ControlOutput, fixed_at_start,
                         safe_output_direction, validate, watchdog_timing)
from .plausibility import Limits, Plausibility
from .speed_controller import SpeedController
from .supervisor import STAGE_NAMES, LoopStage
from .watchdog import LoopGuard

# ------------------------------------------------------------------- parameters
SYNC_SLOP = Param('sync_slop', 0.025,
                  'largest stamp difference between paired inputs (0 = exact)', unit='s',
                  minimum=0.0, maximum=1.0, read_only=False)
LOCKSTEP = Param('lockstep', False, 'pair each sample with the setpoint of the same stamp',
                 type='bool', read_only=False)
INPUT_TIMEOUT = Param('input_timeout', 1.0,
                      'an input with no valid sample for this long is stale: the loop '
                      'flies its safe output until every input is fresh again',
                      unit='s', minimum=0.05, maximum=60.0, read_only=False)
FROZEN_TIMEOUT = Param('frozen_timeout', 2.0,
                       'an input whose value has not changed at all for this long is '
                       'frozen, hence stale (0 = no frozen check)',
                       unit='s', minimum=0.0, maximum=60.0, read_only=False)
SATURATION_WARN_TIME = Param('saturation_warn_time', 5.0,
                             'output saturated for longer than this is a WARN diagnostic',
                             unit='s', minimum=0.1, maximum=3600.0, read_only=False)
BEST_EFFORT_INPUTS = Param('best_effort_inputs', False,
                           'subscribe sensors and setpoints BEST_EFFORT '
                           '(across a lossy link: no waiting for repairs; read at start)',
                           type='bool', read_only=False)
DIAGNOSTICS_PERIOD = Param('diagnostics_period', 1.0,
                           'time between /diagnostics reports (node clock)', unit='s',
                           minimum=0.05, maximum=60.0, read_only=False)

COMMON_SPECS = (SYNC_SLOP, LOCKSTEP, INPUT_TIMEOUT, FROZEN_TIMEOUT, SATURATION_WARN_TIME,
                DIAGNOSTICS_PERIOD, BEST_EFFORT_INPUTS)
"""Node parameters of every loop (each loop adds its own, e.g. safe_output)."""

SPEED_SPECS = (
    Param('safe_output', 1000.0 * RPM_TO_RAD_S,
          'propeller command while the DVL is stale (keeps way on so the fins '
          'still steer; 1000 rpm); within +-max_rpm',
          unit='rad/s', minimum=-3000.0 * RPM_TO_RAD_S, maximum=3000.0 * RPM_TO_RAD_S,
          read_only=False),
)
HEADING_SPECS = (
    Param('safe_output', 0.0,
          'rudder command while the compass or gyro is stale (0 = neutral); '
          'within +-max_rudder_rad',
          unit='rad', minimum=-math.pi / 2, maximum=math.pi / 2, read_only=False),
)
DEPTH_SPECS = (
    Param('water_density', 1025.0, 'density of the water column above the vehicle',
          unit='kg/m^3', minimum=990.0, maximum=1050.0, read_only=False),
    Param('atmospheric_pressure', 101325.0, 'atmospheric pressure at the surface', unit='Pa',
          minimum=80000.0, maximum=110000.0, read_only=False),
    Param('gravity', 9.81, 'local gravity', unit='m/s^2', minimum=9.7, maximum=9.9,
          read_only=False),
    Param('safe_output', math.radians(-5.0),
          'stern plane command while pressure, inclinometer or gyro is stale: '
          'negative = nose up, so the vehicle rises (-5 deg); within +-max_stern_plane_rad',
          unit='rad', minimum=-math.pi / 2, maximum=math.pi / 2, read_only=False),
    Param('max_depth', 100.0,
          'depth setpoints deeper than this are refused (the supervisor envelope: keep '
          "it equal to the mission node's max_depth_m)",
          unit='m', minimum=0.0, maximum=1000.0, read_only=False),
)

# ----------------------------------------------------------------- plain results
UPDATE, HELD, SAFE, NEUTRAL, FIXED = 'update', 'held', 'safe', 'neutral', 'fixed'
"""``Output.kind``: a fresh controller output, the last output again, the safe output
(stale input), the neutral output (released loop), the fixed output (safety stage 3)."""


@dataclass(slots=True)
class Event:
    """Something the loop tells (the nodes log ``text`` at ``level``).

    kind: 'tripped' (error), 'recovered', 'released', 'enabled' (info); 'implausible',
    'future_stamp', 'rejected' (an update refused by the controller: a non-finite
    input), 'skipped' (an input missing for the update), 'setpoint_rejected',
    'stage_rejected', 'stage' (warning); 'saturated' (level '': the output has been
    saturated for longer than saturation_warn_time, once per episode; not logged)."""

    kind: str
    t_ns: int               # the sample stamp or the clock time it refers to
    text: str               # the log line
    level: str              # 'info', 'warning', 'error' or '' (not logged)
    reason: str = ''        # the bare reason (tripped, implausible, rejected, ...)


@dataclass(frozen=True)
class State(ControlOutput):
    """The ControllerState fields of one output (units of the loop; see the msg): the
    controller's ``ControlOutput`` with the stamp and whether the controller flies."""

    stamp_ns: int = 0
    active: bool = True


@dataclass(slots=True)
class Report:
    """One diagnostics report: a health.Health level (OK/WARN/ERROR), its message and
    the values, at t_ns."""

    t_ns: int
    level: int
    message: str
    values: dict


@dataclass(slots=True)
class Output:
    """What one released sample (or a clock tick) gives. ``command`` is the value to send
    stamped ``stamp_ns`` (None: nothing to send; the output then only carries events or
    reports);
    ``kind`` one of UPDATE, HELD, SAFE, NEUTRAL, FIXED (None without a command);
    ``state`` the ControllerState to publish (None: none); ``reports`` the diagnostics
    of a watchdog transition (publish before the command), ``periodic`` the lockstep
    periodic report due at this sample (publish after it)."""

    stamp_ns: int
    command: float | None
    kind: str | None
    state: State | None
    events: list = field(default_factory=list)
    reports: list = field(default_factory=list)
    periodic: Report | None = None

    @property
    def safe(self) -> bool:
        return self.kind == SAFE

    @property
    def neutral(self) -> bool:
        return self.kind == NEUTRAL

    @property
    def fixed(self) -> bool:
        return self.kind == FIXED


class _In:
    """One input sample in the pairing: the reading the update uses and whether it
    passed the plausibility check."""

    __slots__ = ('raw', 'ok')

    def __init__(self, raw, ok: bool):
        self.raw = raw
        self.ok = ok


_SAME = object()


class SetpointBook:
    """Setpoints by stamp: the one in force at time t is the newest with stamp <= t
    (``at``); a second one with the same stamp replaces the first. The newest ``keep``
    are kept. (In lockstep the loop pairs each sample with the setpoint of its stamp
    through the input pairing instead.)"""

    def __init__(self, keep: int = 64):
        self._stamps: list = []
        self._values: list = []
        self._keep = keep

    def add(self, t_ns: int, value: float, enabled: bool):
        i = bisect_right(self._stamps, t_ns)
        if i > 0 and self._stamps[i - 1] == t_ns:
            self._values[i - 1] = (value, enabled)
        else:
            self._stamps.insert(i, t_ns)
            self._values.insert(i, (value, enabled))
        if len(self._stamps) > self._keep:
            del self._stamps[:-self._keep], self._values[:-self._keep]

    def at(self, t_ns: int):
        """(value, enabled) in force at t_ns, or None before the first setpoint."""
        i = bisect_right(self._stamps, t_ns)
        return self._values[i - 1] if i else None


# ------------------------------------------------------------------- the runtime
class LoopRuntime:
    """One control loop (see the module docstring); subclasses: ``SpeedLoop``,
    ``HeadingLoop``, ``DepthLoop``."""

    name = ''
    controller_class = None
    primary = ''
    secondary: tuple = ()
    LOOP_SPECS: tuple = ()
    """The loop's own node parameters (safe_output, ...), after COMMON_SPECS."""
    SETPOINT_RANGE = (-math.inf, math.inf)
    """Setpoints outside this range (the loop's unit) are rejected (``setpoint_range``)."""
    NEUTRAL_OUTPUT = 0.0
    """The command of a released loop: rudder and stern plane centred, propeller stopped."""
    MAX_FUTURE_S = 1.0
    """A sample stamped more than this ahead of the clock is rejected."""

    # ------------------------------------------------------------ construction
    @staticmethod
    def for_loop(name: str, params: Mapping | None = None,
                 lockstep: bool | None = None) -> 'LoopRuntime':
        """The runtime of loop ``name`` ('speed', 'heading', 'depth') with ``params``
        (parameter name -> value; the others at their defaults); ``lockstep`` given
        overrides params['lockstep']. Raises ValueError with the reason for a value
        the node would refuse at start."""
        try:
            cls = LOOPS[name]
        except KeyError:
            raise ValueError(f'unknown loop {name!r} (known: {", ".join(LOOPS)})') from None
        return cls(params, lockstep=lockstep)

    @classmethod
    def parameter_specs(cls) -> dict:
        """name -> Param of every parameter of the loop: the controller's, then
        COMMON_SPECS and the loop's own (the order the nodes declare them)."""
        return {**cls.controller_class.PARAMETERS,
                **{s.name: s for s in (*COMMON_SPECS, *cls.LOOP_SPECS)}}

    def __init__(self, params: Mapping | None = None, lockstep: bool | None = None):
        params = dict(params or {})
        if lockstep is not None:
            params['lockstep'] = bool(lockstep)
        self.specs = dict(self.controller_class.PARAMETERS)
        self.node_specs = {s.name: s for s in (*COMMON_SPECS, *self.LOOP_SPECS)}
        for name in params:
            if name not in self.specs and name not in self.node_specs:
                raise ValueError(validate(self.parameter_specs(), name, params[name]))
        controller = self.controller_class()
        for name in self.specs:
            if name in params and params[name] != controller.parameters[name]:
                controller.set_parameter(name, params[name])
        self._controller_values = controller.parameters   # as set (the ROS parameters)
        self.node_values = {name: params.get(name, spec.default)
                            for name, spec in self.node_specs.items()}
        for name, value in self.node_values.items():
            reason = validate(self.node_specs, name, value)
            if reason:
                raise ValueError(reason)
        reason = self._cross_check(controller.parameters, self.node_values)
        if reason:
            raise ValueError(reason)
        self.lockstep = bool(self.node_values['lockstep'])
        self._start(controller)

    def _start(self, controller):
        """Fresh loop state around ``controller`` (as a node that has just started)."""
        v = self.node_values
        self.controller = controller
        self.health = Health(saturation_warn_time=v['saturation_warn_time'])
        names = self.secondary + (('setpoint',) if self.lockstep else ())
        self.sync = StampSync(names, slop_ns=int(round(v['sync_slop'] * 1e9)))
        self.guard = LoopGuard((self.primary, *self.secondary), v['input_timeout'],
                               v['safe_output'], self.output_limit(), v['frozen_timeout'],
                               Plausibility(self.plausibility_limits()))
        self.loop_stage = LoopStage(controller, self.stage3_output())
        self.setpoints = SetpointBook()
        self.released = False
        self.last_update_ns = None
        self.last_output = None
        self.last_primary_ns = None
        self.last_sent_ns = None        # clock time of the last command for a sample
        self.updates = 0
        self.skipped = 0
        self.skipped_by = {}            # the updates skipped for lack of an input, by reason
        self.tick_schedule = Periodic()
        self.diagnostics_schedule = Periodic(aligned=self.lockstep)
        self._latched_setpoint = None
        self._saturation_reported = False
        self._events: list = []
        self._reports: list = []

    def restart(self) -> list:
        """As a restarted node: a fresh controller (the parameters in force), watchdog,
        pairing, counters and health, which then takes the latched stage and the newest
        setpoint (the latched topics). Returns the events (the stage's)."""
        stage, latched = self.loop_stage.stage, self._latched_setpoint
        controller = self.controller_class()
        for name, value in self._controller_values.items():
            if value != controller.parameters[name]:
                controller.set_parameter(name, value)
        self._start(controller)
        events = self.set_stage(stage)
        if latched is not None:
            self.setpoint(*latched, now_ns=0)       # nothing pending: releases nothing
        return events

    # ----------------------------------------------------- per-loop properties
    def output_limit(self, params: Mapping | None = None) -> float:
        """The largest |command| (the saturation), in the output unit, for the
        controller parameters ``params`` (default: those in force)."""
        raise NotImplementedError

    def setpoint_range(self) -> tuple:
        """(low, high) of the accepted setpoints, in the loop's unit."""
        return self.SETPOINT_RANGE

    def plausibility_limits(self) -> Limits:
        """The plausibility limits of this loop's inputs (read at start)."""
        return Limits()

    def stage3_output(self) -> float:
        """The fixed command of safety stage 3 (the speed loop: 0, propeller stopped)."""
        return float(self.node_values['safe_output'])

    def _compute(self, s):
        """(command, kind, state) for one paired sample (a SyncedSample of ``_In``);
        see the subclasses (``_skip`` or ``_run_update``)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ inputs
    def sample(self, name: str, stamp_ns: int, value, now_ns: int, raw=_SAME) -> list:
        """One sample of input ``name`` stamped ``stamp_ns`` that arrived at ``now_ns``.

        ``value``: the feedback it carries, a float or tuple in the form plausibility.py
        checks (compared for the frozen check), or None when it is not usable (not
        finite, DVL without a valid velocity). ``raw``: when value is None, the reading
        the update would use, in the same form (a NaN heading: NaN, which the controller
        then refuses), or for a DVL why it has no velocity (``DVL_NO_LOCK``,
        ``DVL_DROPOUT``; None counts as no lock); default ``value``.
        Returns the outputs this releases (zero or more, in stamp order)."""
        ok = True
        events = None
        if value is not None:
            verdict = self.guard.feed(name, now_ns * 1e-9, value, stamp=stamp_ns * 1e-9)
            if not verdict.ok:
                ok = False
                if verdict.first:
                    reason = (f'{self.name} loop: {verdict.reason} '
                              f'(stamp {stamp_ns * 1e-9:.3f} s)')
                    self.health.reject(reason)
                    events = [Event('implausible', stamp_ns,
                                    reason + ': rejected until plausible again', 'warning',
                                    reason)]
        rec = _In(value if raw is _SAME else raw, ok)
        if name == self.primary:
            self.last_primary_ns = now_ns
            released = self.sync.add_primary(stamp_ns, rec)
        else:
            released = self.sync.add_secondary(name, stamp_ns, rec)
        if released:
            return self._process(released, now_ns, events)
        return [Output(stamp_ns, None, None, None, events)] if events else []

    def setpoint(self, stamp_ns: int, value: float, enabled: bool, now_ns: int) -> list:
        """A setpoint (loop unit) stamped ``stamp_ns``, arrived at ``now_ns``. Returns
        the outputs it releases (in lockstep), or one carrying the rejection event."""
        low, high = self.setpoint_range()
        if not math.isfinite(value) or not low <= value <= high:
            reason = (f'{self.name} setpoint {value!r} is not finite or outside '
                      f'[{low:g}, {high:g}]: rejected')
            self.health.reject(reason)
            return [Output(stamp_ns, None, None, None,
                           [Event('setpoint_rejected', now_ns, reason, 'warning', reason)])]
        enabled = bool(enabled)
        self.setpoints.add(stamp_ns, value, enabled)
        self._latched_setpoint = (stamp_ns, value, enabled)
        if self.lockstep:
            return self._process(self.sync.add_secondary(
                'setpoint', stamp_ns, _In((value, enabled), True)), now_ns)
        return []

    def set_stage(self, stage: int, now_ns: int = 0) -> list:
        """The safety stage (an index of supervisor.STAGE_NAMES) from the next sample on.
        Returns the events (the change, or the rejection of an unknown stage)."""
        if not 0 <= stage < len(STAGE_NAMES):
            reason = (f'{self.name}: safety stage {stage} unknown (0 to '
                      f'{len(STAGE_NAMES) - 1}): rejected')
            self.health.reject(reason)
            return [Event('stage_rejected', now_ns, reason, 'warning', reason)]
        ls = self.loop_stage
        if stage == ls.stage:
            return []
        ls.stage3_output = self.stage3_output()
        changed = ls.set_stage(stage)
        if changed and ls.controller is ls.normal:
            # Back to the own gains: as the parameters are now (a set made in stage 2
            # acted on the abort controller).
            for name, value in self._controller_values.items():
                if value != ls.normal.parameters[name]:
                    ls.normal.set_parameter(name, value)
        self.controller = ls.controller
        fixed = ls.fixed_output
        self.guard.safe_output = self.node_values['safe_output'] if fixed is None else fixed
        if fixed is not None:
            self.last_output = fixed
            what = f'fixed output {fixed:g}'
        elif self.controller is not ls.normal:
            what = 'abort gains ' + ', '.join(
                f'{k} {v}' if isinstance(v, str) else f'{k} {v:g}'
                for k, v in self.controller.parameters.items()
                if k in type(self.controller).ABORT_GAINS)
        else:
            what = 'own gains'
        if changed:
            self.last_update_ns = None
        return [Event('stage', now_ns, f'{self.name} loop: safety stage {stage} '
                                       f'({STAGE_NAMES[stage]}): {what}', 'warning')]

    def tick(self, now_ns: int) -> Output | None:
        """Call often (between executor turns): once per control_period of clock, the
        watchdog of a loop whose primary input has stopped (no sample to trigger an
        update): the safe output stamped ``now_ns`` while an input is stale. None when
        there is nothing to send or tell (also before the clock starts, now <= 0)."""
        if now_ns <= 0:
            return None
        period_s = self.controller._params['control_period']
        if not self.tick_schedule.due(now_ns, int(period_s * 1e9)):
            return None
        # Commands are flowing: nothing to do. They stop when the primary input stops,
        # and also when a paired input stops (the primary samples then wait in the
        # pairing for their partner): either way the loop flies its safe output while
        # an input is stale.
        if self.last_sent_ns is not None and \
                (now_ns - self.last_sent_ns) * 1e-9 <= 1.5 * period_s:
            return None
        self._events, self._reports = [], []
        if self._guarded(now_ns):
            return Output(now_ns, self.guard.safe_output, SAFE, self._inactive_state(now_ns),
                          self._events, self._reports)
        if self._events or self._reports:
            return Output(now_ns, None, None, None, self._events, self._reports)
        return None

    # ------------------------------------------------------------- diagnostics
    def report(self, t_ns: int) -> Report:
        """The health report at t_ns (clears the 'since the last report' conditions).
        In lockstep it carries only values of the run itself, none of the machine's
        (input ages by arrival time, update durations)."""
        level, message, values = self.health.report(t_ns * 1e-9, timing=not self.lockstep)
        ages = {} if self.lockstep else {
            f'age_{n}_s': round(a, 3) for n, a in self.guard.watchdog.ages(t_ns * 1e-9).items()}
        return Report(t_ns, level, message, {
            'updates': self.updates, 'skipped_updates': self.skipped,
            **{f'skipped: {why}': n for why, n in sorted(self.skipped_by.items())},
            'safe_output_trips': self.guard.trips, **ages, **values})

    def diagnostics(self, now_ns: int) -> Report | None:
        """The periodic report when one is due on the clock (not in lockstep, where it
        comes with the outputs: ``Output.periodic``), else None."""
        if now_ns <= 0 or self.lockstep:
            return None
        return self._periodic(now_ns)

    def note_source(self, untrusted: bool, text: str, now_ns: int) -> Report | None:
        """An untrusted publisher (an ERROR) or a flood (a WARN) on an input; returns
        the report to publish at once (not in lockstep) or None."""
        if untrusted:
            self.health.intrusion(text)
        else:
            self.health.reject(text)
        return self.report(now_ns) if now_ns > 0 and not self.lockstep else None

    def _periodic(self, t_ns: int) -> Report | None:
        """The report every diagnostics_period: on the clock, or in lockstep at the
        first sample instant of each period (independent of the clock messages)."""
        if self.diagnostics_schedule.due(t_ns, int(self.node_values['diagnostics_period'] * 1e9)):
            return self.report(t_ns)
        return None

    # -------------------------------------------------------------- parameters
    @property
    def parameters(self) -> dict:
        """Every parameter value as set (controller and node parameters)."""
        return {**self._controller_values, **self.node_values}

    def knows(self, name: str) -> bool:
        return name in self.specs or name in self.node_specs

    def check_value(self, name: str, value) -> str | None:
        """Why one value is refused (type, range, fixed at start), or None."""
        specs = self.specs if name in self.specs else self.node_specs
        reason = validate(specs, name, value)
        if reason:
            return reason
        if name in self.node_values:
            return fixed_at_start(name, value, self.node_values[name])
        return None

    def check_parameters(self, changes: Mapping) -> str | None:
        """Why the set ``changes`` (name -> value) is refused as a whole, or None: any
        value refused by ``check_value``; the safe output beyond the output limit
        (whichever of them changes); the cross checks (``_cross_check``)."""
        for name, value in changes.items():
            reason = self.check_value(name, value)
            if reason:
                return reason
        return self.check_combination(changes)

    def check_combination(self, changes: Mapping) -> str | None:
        """The checks of ``check_parameters`` beyond one value's range."""
        prospective = self.controller.parameters
        prospective.update({k: v for k, v in changes.items() if k in self.specs})
        node_prospective = dict(self.node_values)
        node_prospective.update({k: v for k, v in changes.items() if k in self.node_specs})
        safe = node_prospective['safe_output']
        limit = self.output_limit(prospective)
        if abs(safe) > limit:
            names = [{**self.specs, **self.node_specs}[k].ros_name for k in changes]
            safe_name = self.node_specs['safe_output'].ros_name
            return (f'{", ".join(names)}: {safe_name} {safe!r} would be beyond the '
                    f'output limit +-{limit:g} (lower {safe_name} first)')
        return self._cross_check(prospective, node_prospective)

    def set_parameters(self, changes: Mapping) -> None:
        """Apply the set ``changes``; the next sample uses it. Raises ValueError with
        the reason of ``check_parameters`` (nothing changed then)."""
        reason = self.check_parameters(changes)
        if reason:
            raise ValueError(reason)
        for name, value in changes.items():
            if name in self.specs:
                self.controller.set_parameter(name, value)
                self._controller_values[name] = \
                    float(value) if self.specs[name].type == 'float' else value
                continue
            self.node_values[name] = value
            if name == 'input_timeout':
                self.guard.set_timeout(float(value))
            elif name == 'frozen_timeout':
                self.guard.watchdog.frozen_timeout = float(value)
            elif name == 'safe_output':
                if self.loop_stage.fixed_output is None:    # stage 3: the fixed output
                    self.guard.safe_output = float(value)
            elif name == 'saturation_warn_time':
                self.health.saturation_warn_time = float(value)
            elif name == 'sync_slop':
                self.sync.slop_ns = int(round(float(value) * 1e9))

    def _cross_check(self, controller_values: Mapping, node_values: Mapping) -> str | None:
        """Why a whole set of values is refused although each is in range, or None:
        the safe output pointing the wrong way (parameters.safe_output_direction), a
        control period too long for the input timeout (parameters.watchdog_timing)."""
        return (safe_output_direction(self.name, node_values['safe_output'])
                or watchdog_timing(controller_values['control_period'],
                                   node_values['input_timeout']))

    # ----------------------------------------------------------------- the loop
    def _process(self, samples, now_ns: int, events=None) -> list:
        """One output per released sample (none for a sample with nothing to send or
        tell); ``events`` (those of the sample that released them) go with the first."""
        outputs = []
        for s in samples:
            started = perf_counter()
            self._events = events if events is not None else []
            events = None
            self._reports = []
            t_ns = s.stamp_ns
            if now_ns > 0 and t_ns > now_ns + int(self.MAX_FUTURE_S * 1e9):
                reason = (f'sample stamped {t_ns * 1e-9:.3f} s, more than '
                          f'{self.MAX_FUTURE_S:g} s ahead of the clock ({now_ns * 1e-9:.3f} s)')
                self.skipped += 1
                self.health.reject(reason)
                self._events.append(Event('future_stamp', t_ns,
                                          f'{self.name}: input rejected: {reason}', 'warning',
                                          reason))
                outputs.append(Output(t_ns, None, None, None, self._events))
                continue
            if self._guarded(now_ns):
                command, kind, state = \
                    self.guard.safe_output, SAFE, self._inactive_state(now_ns)
            else:
                command, kind, state = self._compute(s)
            if command is None:         # nothing to send (before the first update)
                if self._events or self._reports:
                    outputs.append(Output(t_ns, None, None, None, self._events,
                                          self._reports))
                continue
            self.health.update_time(perf_counter() - started,
                                    self.controller._params['control_period'])
            self.last_sent_ns = now_ns
            outputs.append(Output(t_ns, command, kind, state, self._events, self._reports,
                                  self._periodic(t_ns) if self.lockstep else None))
        return outputs

    def _guarded(self, t_ns: int) -> bool:
        """Evaluate the watchdog at t; on a transition reset, tell and report. True
        while the loop must fly its safe output."""
        d = self.guard.evaluate(t_ns * 1e-9)
        self.health.stale_reason = d.reason
        if d.transition is not None:
            if d.transition == 'tripped':
                self._events.append(Event(
                    'tripped', t_ns, f'{self.name} loop: {d.reason}: flying the safe '
                                     f'output {self.guard.safe_output:g}', 'error', d.reason))
                self.controller.reset()
                self.last_output = self.guard.safe_output
            else:
                self._events.append(Event(
                    'recovered', t_ns, f'{self.name} loop: inputs fresh again at '
                                       f'{t_ns * 1e-9:.3f} s: control resumed', 'info'))
                self.controller.reset()
                self.last_update_ns = None
            self._reports.append(self.report(t_ns))
        return d.safe

    def _setpoint_for(self, s):
        """(value, enabled) in force for a paired sample, or None."""
        if self.lockstep:
            rec = s.secondary.get('setpoint')
            return None if rec is None else rec.raw
        return self.setpoints.at(s.stamp_ns)

    def _due(self, t_ns: int) -> bool:
        """Decimation to control_period, on the input stamps."""
        if self.last_update_ns is None:
            return True
        period_ns = int(round(self.controller._params['control_period'] * 1e9))
        return t_ns - self.last_update_ns >= period_ns - 1000   # 1 us tolerance

    @staticmethod
    def _implausible(s) -> bool:
        """True when a sensor sample of the paired sample was rejected as implausible."""
        if not s.primary.ok:
            return True
        for rec in s.secondary.values():
            if rec is not None and not rec.ok:
                return True
        return False

    def _run_update(self, s, update):
        """Call ``update(setpoint) -> ControlOutput`` when a setpoint is in force and
        the update is due; (command, kind, state) of this sample (the new output, the
        last one, or None before the first)."""
        t_ns = s.stamp_ns
        sp = self._setpoint_for(s)
        fixed = self.loop_stage.fixed_output
        if fixed is not None:
            return fixed, FIXED, self._passive_state(t_ns, math.nan if sp is None else sp[0],
                                                     fixed)
        if sp is not None and not sp[1]:
            return self._release(t_ns, sp[0])
        if self.released:
            self.released = False
            self._events.append(Event('enabled', t_ns, f'{self.name} loop enabled again at '
                                                       f'{t_ns * 1e-9:.3f} s', 'info'))
        if self._implausible(s):
            self.skipped += 1
            return self.last_output, HELD, None
        if sp is None or not self._due(t_ns):
            return self.last_output, HELD, None
        try:
            out = update(sp[0])
        except ValueError as exc:
            self.skipped += 1
            self.health.reject(str(exc))
            self._events.append(Event('rejected', t_ns, f'{self.name}: input rejected: {exc}',
                                      'warning', str(exc)))
            return self.last_output, HELD, None
        self.last_update_ns = t_ns
        self.last_output = out.output
        self.updates += 1
        health = self.health
        health.saturation(t_ns * 1e-9, out.saturated)
        if health.saturated_since is None:
            self._saturation_reported = False
        elif not self._saturation_reported and \
                t_ns * 1e-9 - health.saturated_since > health.saturation_warn_time:
            self._saturation_reported = True
            self._events.append(Event(
                'saturated', t_ns, f'{self.name} loop: output saturated for '
                                   f'{t_ns * 1e-9 - health.saturated_since:.1f} s', ''))
        return out.output, UPDATE, State(
            out.setpoint, out.measurement, out.error, out.output, out.output_unsaturated,
            out.saturated, out.integral, out.inner_setpoint, out.sliding_surface,
            stamp_ns=t_ns, active=True)

    def _release(self, t_ns: int, setpoint: float):
        """A released loop (setpoint not enabled): the neutral output, controller reset."""
        if not self.released:
            self.released = True
            self.controller.reset()
            self.last_update_ns = None
            self._events.append(Event(
                'released', t_ns, f'{self.name} loop released at {t_ns * 1e-9:.3f} s: '
                                  f'neutral output {self.NEUTRAL_OUTPUT:g}', 'info'))
        self.last_output = self.NEUTRAL_OUTPUT
        return self.NEUTRAL_OUTPUT, NEUTRAL, self._passive_state(t_ns, setpoint,
                                                                 self.NEUTRAL_OUTPUT)

    def _skip(self, s, what: str):
        """An update impossible for lack of an input: tell, keep the last output."""
        self.skipped += 1
        self.skipped_by[what] = self.skipped_by.get(what, 0) + 1
        self._events.append(Event('skipped', s.stamp_ns,
                                  f'{what} at {s.stamp_ns * 1e-9:.3f} s: {self.name} loop '
                                  f'not updated ({self.skipped} so far)', 'warning', what))
        return self.last_output, HELD, None

    @staticmethod
    def _passive_state(t_ns: int, setpoint: float, output: float) -> State:
        """The state of a sample the controller did not compute (released loop, safety
        stage 3): active false, the output sent."""
        return State(setpoint, math.nan, math.nan, output, output, False, 0.0, math.nan,
                     stamp_ns=t_ns, active=False)

    def _inactive_state(self, t_ns: int) -> State:
        """The state while the loop flies its safe output."""
        safe = self.guard.safe_output
        return State(math.nan, math.nan, math.nan, safe, safe, False, 0.0, math.nan,
                     stamp_ns=t_ns, active=False)


# ------------------------------------------------------------------- the loops
DVL_NO_LOCK = 'DVL without bottom lock'        # the sea floor out of its range
DVL_DROPOUT = 'DVL dropout'                    # one ping without a valid measurement


class SpeedLoop(LoopRuntime):
    """DVL surge speed (with bottom lock) -> propeller shaft speed (rad/s)."""

    name = 'speed'
    controller_class = SpeedController
    primary = 'dvl'
    secondary = ()
    LOOP_SPECS = SPEED_SPECS
    SETPOINT_RANGE = (-3.0, 3.0)       # m/s: the vehicle's speed range

    def stage3_output(self):
        return 0.0                     # safety stage 3: propeller stopped

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_rpm'] * RPM_TO_RAD_S

    def _compute(self, s):
        dvl = s.primary.raw            # (vx, vy, vz), or why none: DVL_NO_LOCK, DVL_DROPOUT
        if not isinstance(dvl, tuple):
            return self._skip(s, dvl if dvl in (DVL_NO_LOCK, DVL_DROPOUT) else DVL_NO_LOCK)
        t = s.stamp_ns * 1e-9
        return self._run_update(s, lambda sp: self.controller.update(t, sp, dvl[0]))


class HeadingLoop(LoopRuntime):
    """Compass heading and gyro yaw rate -> rudder (rad)."""

    name = 'heading'
    controller_class = HeadingController
    primary = 'compass'
    secondary = ('gyro',)
    LOOP_SPECS = HEADING_SPECS
    SETPOINT_RANGE = (-4 * math.pi, 4 * math.pi)    # rad

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_rudder']

    def _compute(self, s):
        gyro = s.secondary['gyro']
        if gyro is None:
            return self._skip(s, 'no gyro sample within sync_slop of the compass sample')
        r = -gyro.raw[2]               # FLU z up -> NED/FRD yaw rate
        heading, t = s.primary.raw, s.stamp_ns * 1e-9
        return self._run_update(s, lambda sp: self.controller.update(t, sp, heading, r))


class DepthLoop(LoopRuntime):
    """Pressure depth, inclinometer pitch and gyro pitch rate -> stern plane (rad)."""

    name = 'depth'
    controller_class = DepthController
    primary = 'pressure'
    secondary = ('inclinometer', 'gyro')
    LOOP_SPECS = DEPTH_SPECS

    def setpoint_range(self):
        return 0.0, float(self.node_values['max_depth'])     # m, positive down

    def plausibility_limits(self):
        v = self.node_values
        return Limits(atmospheric_pressure=v['atmospheric_pressure'],
                      water_density=v['water_density'], gravity=v['gravity'])

    def output_limit(self, params=None):
        return (params or self.controller.parameters)['max_stern_plane']

    def depth(self, pressure_pa: float) -> float:
        """m, positive down, of an absolute pressure (Pa)."""
        v = self.node_values
        return (pressure_pa - v['atmospheric_pressure']) / (v['water_density'] * v['gravity'])

    def _compute(self, s):
        incl, gyro = s.secondary['inclinometer'], s.secondary['gyro']
        if incl is None or gyro is None:
            return self._skip(s, 'no inclinometer/gyro sample within sync_slop of the '
                                 'pressure sample')
        p = s.primary.raw
        if not (math.isfinite(p) and p >= 0.0):
            self.health.reject(f'pressure {p!r} Pa is not a valid absolute pressure')
            return self._skip(s, f'pressure {p!r} Pa rejected (not a valid absolute '
                                 'pressure)')
        z, pitch, q = self.depth(p), incl.raw[0], -gyro.raw[1]     # FLU y left -> q
        t = s.stamp_ns * 1e-9
        return self._run_update(s, lambda sp: self.controller.update(t, sp, z, pitch, q))


LOOPS = {'speed': SpeedLoop, 'heading': HeadingLoop, 'depth': DepthLoop}
