#!/usr/bin/env python3
"""Fly a whole mission with the real node graph, without `ros2 launch`.

    python3 scripts/run_mission.py                         # design study mission, lockstep sim time
    python3 scripts/run_mission.py --real-time             # on the wall clock
    python3 scripts/run_mission.py --free-run --factor 5   # sim time paced at 5x the wall clock
    python3 scripts/run_mission.py --mission my.yaml --output output/run1

Starts the plant, the speed, heading and depth controllers, the mission node and
the bag recorder as separate processes, watches them, prints progress, stops them
all when the mission ends (or on Ctrl-C), then prints the step-response metrics of
every manoeuvre and writes the design study's figures. Everything goes to the output
folder: bag/, figures/*.png, logs/*.log, run.json.

Exit codes: 0 the mission completed and the bag is complete; 1 the mission did not
complete (aborted, failed, a process died, interrupted); 2 bad arguments or mission file
(nothing was started); 3 the mission completed but the recording is incomplete (the
recorder lost messages or failed: its report says which topics); 4 the mission
completed although a process of the graph died during it (each death and the graph's
reaction are printed). A run that ends before the mission starts keeps its logs but no
bag and no figures.

One graph per domain: before any of its processes joins the domain the script looks at it
for --discovery-wait s and refuses to start (exit 2, naming them) when nodes of another
graph are in its namespace (an orphan plant, a second run_mission.py). The processes start
meanwhile, for their imports, held at a start gate (UTM_AUV_START_GATE) that opens only
when the domain is free; refused, they are stopped and the folders made for them removed. Each run has a run id,
carried in every MissionStatus; status of any other run is ignored.

When a node dies unexpectedly: a controller's death is reported and the graph flies on
(the plant's command watchdog drives that channel to its safe value after
command_timeout, and the loop stays lost; with --respawn the controller is restarted after
1 s, as ros2 launch's respawn does); the recorder's death is reported and the mission flies
on (exit 3); the plant's or the mission node's death ends the run (no vehicle, or no
supervisor: exit 1).

<output>/run.json, for programs (tests, benchmarks, a station): what the run is doing
and, at the end, what it gave; always replaced atomically (written aside, renamed), so
a reader sees a whole document. Written once the output folder exists (a run refused
before that, exit 2, writes none), then on every change of `state`, of
`mission_state`, and with the mission time at most once per second:

    schema "utm_auv.run", schema_version 1
    state            "starting" (processes starting) | "ready" (graph up, mission status
                     received: waiting or running) | "stopping" | "finished"
    pid, run_id, mission (name), mission_file, legs, max_duration_s,
    time_mode        "lockstep" | "sim" | "realtime"; real_time_factor (s per wall s)
    started_at       wall clock, ISO 8601; ready_after_s: wall s from the start to "ready"
    mission_state    last MissionStatus state ("waiting", "running", "completed",
                     "aborted", "failed") or null; mission_message; mission_time_s
    events           [{"event": "killed" | "restarted" | "died" | "recorder_exited",
                       "process", "mission_time_s", "exit_code"?, "restart_after_s"?}]
    deaths           [{"process", "exit_code", "mission_time_s"}]: died during the run
    lockstep_timeout_reports: count of the plant's lockstep ERRORs; last_lockstep_timeout
    paths            {"output", "logs", "run_json", "bag" (null: none kept), "figures": []}
  null until "finished":
    result           "completed" | "aborted" | "failed" | "error" | "plant stopped" |
                     "refused" | "not finished"; interrupted (a signal stopped it)
    exit_code        as the table above; wall_time_s
    stopped          how the stop at the end ended each process still running then:
                     {name: {"exit_code", "after_s" (s from its stage's SIGINT),
                     "sigkilled" (not ended stop_timeout s after it: killed)}}
    recorder         null with --no-bag, else {"exit_code", "bag_complete", "repaired",
                     "report": the recorder's own account from metadata.yaml (complete,
                     canonical, totals, incomplete_topics {topic: {lost, late, ...}}) or null}
    plant            the plant's own summary (<output>/plant_summary.json, schema
                     utm_auv.plant_summary v1, its "run"): sim_time_s, wall_time_s,
                     real_time_factor, clipped_commands, rejected_commands,
                     lockstep_timeouts, stale_commands ({channel: n}, null unless
                     lockstep), recorder_waits, commands_lost, largest_command_lag_s,
                     overruns; null when the plant wrote none (killed)
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import _auv_env

_auv_env.ensure()

import rclpy  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from utm_auv_control.mission import (DEFAULT_MISSION, DurationEnd, MissionError,  # noqa: E402
                                     load_mission)
from utm_auv_msgs.msg import ControllerState, MissionStatus  # noqa: E402

from process_group import ProcessGroup  # noqa: E402

SCRIPTS = Path(__file__).resolve().parent
ROOT = SCRIPTS.parent
NAMESPACE = '/auv'

GO_TOPIC = 'ground_truth/fins'     # this script subscribes to it when the plant may start
RECORDER_ACK = '/bag_recorder/ack'  # lockstep: the recorder acknowledges each instant here
PLANT_SUMMARY = 'plant_summary.json'  # the plant writes its run summary here (summary_file)
EXIT_RECORDING_INCOMPLETE = 3
EXIT_PROCESS_DIED = 4
CONTROLLERS = ('speed', 'heading', 'depth')
RUN_SCHEMA = 'utm_auv.run'
RUN_SCHEMA_VERSION = 1
STATE_PERIOD = 1.0                  # s of wall time between mission-time updates of run.json

# Who subscribes to which plant topic (the plant starts its clock only when all have).
CONSUMERS = {
    'sensors/compass': ('heading', 'mission'),
    'sensors/gyro': ('heading', 'depth', 'mission'),
    'sensors/inclinometer': ('depth', 'mission'),
    'sensors/pressure': ('depth', 'mission'),
    'sensors/dvl': ('speed', 'mission'),
    'sensors/propeller': (),
    'ground_truth/odometry': (),
    'ground_truth/fins': (),
}
GUIDANCE_INPUTS = ('sensors/compass', 'sensors/dvl', 'sensors/pressure', 'sensors/inclinometer')
# A mission with waypoint legs: the guidance node between the mission node and the heading
# and depth loops (the mission's heading and depth setpoints remapped to its inputs).
GUIDED_MISSION_REMAPS = ('-r', 'setpoint/heading:=mission/setpoint/heading',
                         '-r', 'setpoint/depth:=mission/setpoint/depth')
GUIDED_LOOP_SOURCES = ("trusted_sources:=['sensors/*=plant', 'setpoint/speed=mission', "
                       "'setpoint/*=guidance', 'safety/stage=mission']")


def guided(mission) -> bool:
    """The mission has waypoint legs: run_mission starts the guidance node."""
    return any(leg.route is not None for leg in mission.legs)


def write_json_atomically(path: Path, doc: dict):
    """``doc`` as ``path``: written next to it, then renamed over it."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    try:
        tmp.write_text(json.dumps(doc, indent=2) + '\n')
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


class Monitor:
    """An rclpy node of this script: mission status and controller states, for
    progress lines and to know when the mission ends."""

    def __init__(self, sim_time: bool, run_id: str):
        rclpy.init(args=['--ros-args', '-p', f'use_sim_time:={str(sim_time).lower()}'])
        self.node = rclpy.create_node('run_mission_monitor')
        self.run_id = run_id
        self.foreign_status = 0          # MissionStatus messages of another run, ignored
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self.status = None
        self.started = False             # the mission has left 'waiting'
        self.states = {}
        self.kill_requests = []          # controller_kill faults asked for by service
        from utm_auv_msgs.srv import InjectFault
        self.node.create_service(InjectFault, f'{NAMESPACE}/run_mission/inject_fault',
                                 self._on_inject_fault)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(MissionStatus, f'{NAMESPACE}/mission/status',
                                      self._on_status, latched)
        for loop in ('speed', 'heading', 'depth'):
            self.node.create_subscription(
                ControllerState, f'{NAMESPACE}/control/{loop}/state',
                lambda m, lp=loop: self.states.__setitem__(lp, m), 10)
        # The plant's lockstep ERRORs: an instant flown without one of its commands (the
        # run is then not the deterministic one, and the summary says so).
        from diagnostic_msgs.msg import DiagnosticArray
        from utm_auv_common.qos import DIAGNOSTICS_QOS
        self.lockstep_errors = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg):
        for st in msg.status:
            if st.name == 'plant: lockstep' and st.level == 2:       # ERROR
                self.lockstep_errors.append(st.message)

    def _on_status(self, msg):
        if msg.run_id != self.run_id:
            self.foreign_status += 1
            return
        self.status = msg
        if msg.state_name != 'waiting':
            self.started = True

    def _on_inject_fault(self, request, response):
        """A controller_kill fault at run time (the plant simulates the other kinds).
        The request is bounded (utm_auv_common.bounded_yaml.REQUEST_LIMITS: 4096 bytes, 8
        levels, 64 nodes): a hostile one is refused in milliseconds, never kills us."""
        from utm_auv_common.bounded_yaml import parse_request
        from utm_auv_sim.faults import FaultError, describe, parse_fault
        try:
            entry = parse_request(request.fault, f'{NAMESPACE}/run_mission/inject_fault')
            if isinstance(entry, dict) and 'at_s' not in entry:
                now = self.status.mission_time if self.status is not None else 0.0
                entry = {**entry, 'at_s': now}
            fault = parse_fault(entry, '/auv/run_mission/inject_fault')
            if fault.kind != 'controller_kill':
                raise FaultError(f'{fault.kind}: the plant simulates it: call '
                                 f'{NAMESPACE}/plant/inject_fault')
        except ValueError as exc:           # DocumentError, FaultError
            response.success, response.message = False, ' '.join(str(exc).split())
            return response
        self.kill_requests.append(fault)
        response.success, response.message = True, describe(fault)
        return response

    def foreign_nodes(self, ours) -> list:
        """Nodes of another graph now on the domain, once ours run: a node in this
        namespace that is not one of ``ours`` (names), or one of ours twice, or a second
        run_mission monitor (a station's recorder, say, is no graph of ours)."""
        names = [f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()]
        ours = set(ours) | {'/run_mission_monitor'}
        return sorted({n for n in names
                       if (n.startswith(NAMESPACE + '/') and n not in ours)
                       or (n in ours and names.count(n) > 1)})

    def other_graph(self, seconds: float, allowed=()) -> list:
        """Nodes of another graph in this namespace (or another run_mission.py), looked
        for during ``seconds`` of discovery; ``allowed``: names of ours started elsewhere
        (--external controllers)."""
        end = time.monotonic() + seconds
        found = set()
        me = self.node.get_fully_qualified_name()
        while time.monotonic() < end:
            self.spin(min(0.1, max(0.0, end - time.monotonic())))
            for name, ns in self.node.get_node_names_and_namespaces():
                full = f"{ns.rstrip('/')}/{name}"
                ours = ns.rstrip('/') == NAMESPACE or name == 'run_mission_monitor'
                if ours and full not in allowed and full != me:
                    found.add(full)
        return sorted(found)

    def now(self) -> float:
        """s on the monitor's clock (sim time with --free-run / lockstep)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def subscribers(self, topic: str) -> int:
        return self.node.count_subscribers(f'{NAMESPACE}/{topic}')

    def recorded(self, topic: str) -> bool:
        """True once the bag recorder subscribes to the topic."""
        return any(i.node_name == 'bag_recorder' for i in
                   self.node.get_subscriptions_info_by_topic(f'{NAMESPACE}/{topic}'))

    def go(self):
        """Let the plant start its clock: it waits for this subscriber too."""
        from rclpy.qos import HistoryPolicy
        from utm_auv_msgs.msg import FinAngles
        self.node.create_subscription(FinAngles, f'{NAMESPACE}/{GO_TOPIC}',
                                      lambda m: None, QoSProfile(
                                          depth=1, history=HistoryPolicy.KEEP_LAST,
                                          reliability=ReliabilityPolicy.BEST_EFFORT))

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))

    def progress_line(self) -> str:
        s = self.status
        head = (f't = {s.mission_time:6.1f} s  leg {s.leg_index + 1}/{s.leg_count} '
                f'{s.leg_name:<16} {s.state_name:<9}') if s else 'waiting for the mission'
        parts = []
        for loop, scale, unit in (('speed', 1.0, 'm/s'), ('heading', 180 / math.pi, 'deg'),
                                  ('depth', 1.0, 'm')):
            st = self.states.get(loop)
            if st is not None:
                parts.append(f'{loop} {st.measurement * scale:7.2f} {unit} '
                             f'(sp {st.setpoint * scale:g})' + (' SAT' if st.saturated else ''))
        return head + '  ' + '  '.join(parts)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--mission', type=Path, default=DEFAULT_MISSION, help='mission YAML')
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument('--real-time', action='store_true', help='run on the wall clock')
    mode.add_argument('--free-run', action='store_true',
                      help='sim time paced at --factor x the wall clock instead of lockstep')
    ap.add_argument('--factor', type=float, default=10.0,
                    help='with --free-run: sim time per wall time (default 10)')
    ap.add_argument('--output', type=Path, help='output folder (default output/<mission>-<time>)')
    ap.add_argument('--no-bag', action='store_true', help='do not record a bag')
    ap.add_argument('--no-figures', action='store_true', help='do not write figures')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: the environment\'s)')
    ap.add_argument('--progress-every', type=float, default=10.0,
                    help='print a progress line every N seconds of mission time')
    ap.add_argument('--start-timeout', type=float, default=60.0,
                    help='give up when the mission has not started this many wall seconds '
                         'after the plant was started')
    ap.add_argument('--after-abort', type=float, default=60.0, metavar='S',
                    help='after an abort keep the graph flying the abort action until the '
                         'mission status says surfaced (the mission node\'s surfaced_depth) '
                         'or S s of sim time have passed (not in lockstep, where the plant '
                         'runs to the mission end)')
    ap.add_argument('--operator-time', type=float, default=0.0, metavar='S',
                    help='time operators may hold loops (operator/*, which pauses the '
                         'legs): the plant runs S s of sim time longer than the planned '
                         'mission, and in lockstep the run ends when the mission ends '
                         '(as in the free-running modes) instead of at the planned length')
    ap.add_argument('--wait-for-start', action='store_true',
                    help='the mission waits for the mission/start service (e.g. '
                         '`station.py start` on the station host); not with lockstep')
    ap.add_argument('--external', default='', metavar='LOOPS',
                    help="controllers started elsewhere (e.g. on another host), not by this "
                         "script: comma-separated from speed,heading,depth")
    ap.add_argument('--respawn', action='store_true',
                    help='restart a controller that dies unexpectedly after 1 s (like ros2 '
                         "launch's respawn); without it the loop stays lost and the plant's "
                         'command watchdog holds that channel at its safe value')
    ap.add_argument('--discovery-wait', type=float, default=2.0, metavar='S',
                    help='look for another graph on the domain for S s before starting, and '
                         'once more before the clock starts (default 2; 0 = do not look)')
    ap.add_argument('--plant-arg', action='append', default=[], metavar='NAME:=VALUE',
                    help='extra plant parameter (repeatable)')
    ap.add_argument('--controller-arg', action='append', default=[], metavar='NODE:NAME:=VALUE',
                    help='extra parameter of a controller or, for a mission with waypoint '
                    'legs, of the guidance node, under its ROS name (the unit at the end), '
                    'e.g. heading:kp_rad_per_rad:=2.0, guidance:ilos_gain_m_s:=0.8 '
                    '(repeatable)')
    ap.add_argument('--controller-params', type=Path, metavar='FILE',
                    help='a ROS 2 parameters file every controller takes (--params-file), '
                         'e.g. the gains scripts/design_loops.py writes; --controller-arg '
                         'still overrides it')
    return ap.parse_args(argv)


@dataclass
class Plan:
    """What a run will fly and how, decided before any process starts."""
    args: argparse.Namespace
    mission: object                  # utm_auv_control.mission.Mission
    max_duration: float              # s, every leg at its duration or timeout
    fixed_end: bool                  # every leg ends on its duration (max_duration is the end)
    kills: list                      # controller_kill faults of the mission file
    sim: bool
    lockstep: bool
    factor: float
    out: Path
    env: dict
    run_id: str
    external: set = field(default_factory=set)

    @property
    def time_mode(self) -> str:
        return 'lockstep' if self.lockstep else 'sim' if self.sim else 'realtime'

    @property
    def clock_text(self) -> str:
        return ('lockstep sim time' if self.lockstep else
                'sim time x%g' % self.factor if self.sim else 'real time')


def make_plan(args) -> Plan | int:
    """The plan of the run, or exit code 2 (said why) when there is nothing to fly."""
    # Before any process starts: load_mission refuses a FIFO, device or /proc file without
    # blocking; the mission node and the plant read the file again, so it must be a
    # regular file (a process substitution such as <(cat f) is a pipe, read only once).
    try:
        mission = load_mission(args.mission)
    except MissionError as exc:
        hint = ('' if args.mission.is_file() or not args.mission.exists() else
                ' (the mission node and the plant read it too: give a regular file)')
        print(f'run_mission: {exc}{hint}', file=sys.stderr)
        return 2
    if args.controller_params is not None and not args.controller_params.is_file():
        print(f'run_mission: --controller-params {args.controller_params}: not a regular file',
              file=sys.stderr)
        return 2
    max_duration = sum(leg.end.duration if isinstance(leg.end, DurationEnd) else leg.end.timeout
                       for leg in mission.legs)
    external = {e for e in args.external.split(',') if e}
    unknown = external - set(CONTROLLERS)
    if unknown:
        print(f'run_mission: --external: unknown loops {sorted(unknown)}', file=sys.stderr)
        return 2
    nodes = (*CONTROLLERS, 'guidance') if guided(mission) else CONTROLLERS
    for item in args.controller_arg:
        node, _, param = item.partition(':')
        if node not in nodes or not param.partition(':=')[0] or ':=' not in param:
            why = (' (the guidance node runs only for a mission with waypoint legs)'
                   if node == 'guidance' else '')
            print(f'run_mission: --controller-arg {item!r}: give NODE:NAME:=VALUE with NODE '
                  f'one of {", ".join(nodes)}{why}', file=sys.stderr)
            return 2
    kills = sorted((f for f in mission.faults if getattr(f, 'kind', '') == 'controller_kill'),
                   key=lambda f: f.start)
    sim = not args.real_time
    lockstep = sim and not args.free_run
    if args.wait_for_start and lockstep:
        print('run_mission: --wait-for-start needs --real-time or --free-run (lockstep time '
              'does not run while the mission waits)', file=sys.stderr)
        return 2
    if kills and lockstep:
        print('run_mission: the mission kills a controller (controller_kill fault): running in '
              f'free-running sim time x{args.factor:g} instead of lockstep, which would wait '
              'for the dead controller at every instant', flush=True)
        lockstep = False
    factor = args.factor if sim else 1.0
    if not (math.isfinite(factor) and 0 < factor <= 1000):
        print('run_mission: --factor must be in (0, 1000]', file=sys.stderr)
        return 2
    if not (math.isfinite(args.operator_time) and 0 <= args.operator_time <= 1.0e6):
        print('run_mission: --operator-time must be in [0, 1e6] s', file=sys.stderr)
        return 2
    out = args.output or ROOT / 'output' / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if (out / 'bag').exists():
        print(f'run_mission: {out / "bag"} exists already: choose another --output',
              file=sys.stderr)
        return 2
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    if args.domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(args.domain_id)
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    # Lockstep runs are reproducible to the byte, their run id too: it names what was
    # flown (mission file and extra parameters); other runs get a random one. Never
    # digits alone (nor 1e5): as a ROS parameter that would be a number, not a string.
    params = (args.controller_params.read_bytes(),) if args.controller_params else ()
    run_id = ('ls-' + hashlib.sha256(repr((args.mission.read_bytes(), args.plant_arg,
                                           args.controller_arg, *params)).encode()
                                     ).hexdigest()[:12]
              if lockstep else 'run-' + uuid.uuid4().hex[:12])
    fixed_end = all(isinstance(leg.end, DurationEnd) for leg in mission.legs)
    return Plan(args, mission, max_duration, fixed_end, kills, sim, lockstep, factor, out, env,
                run_id, external)


def another_graph_text(others, doing: str) -> str:
    return (f"run_mission: another graph is on ROS_DOMAIN_ID "
            f"{os.environ.get('ROS_DOMAIN_ID', '0')} in {NAMESPACE}: "
            f"{', '.join(others)}; {doing} (stop it, or use another --domain-id)")


class Run:
    """One run of the plan: its processes, its monitor node, what happened, run.json.
    The phases, in order: ``prestart`` (``start``, held at the gate), ``domain_is_free``,
    ``begin``, ``open_gate``, ``wait_until_ready``,
    ``supervise``, ``stop``, ``report``."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.args = plan.args
        self.out = plan.out
        self.monitor = Monitor(plan.sim, plan.run_id)
        self.group: ProcessGroup | None = None
        self.state = 'starting'
        self.finished = None             # how the mission ended: see run.json 'result'
        self.interrupted = False         # SIGINT, SIGTERM or SIGHUP
        self.stop_requested = False      # by a signal, or by this script (start-up failed)
        self.deaths = []                 # processes that died during the mission
        self.events = []                 # faults executed, deaths, restarts
        self.recorder_lost = None        # the recorder's exit code, once it has exited
        self.recorder = None             # run.json 'recorder'
        self.figures = []
        self.wall = 0.0
        self.t_wall0 = time.monotonic()
        self.t_ready = None
        self.started_at = time.strftime('%Y-%m-%dT%H:%M:%S%z')
        self._written = (None, -math.inf)     # (mission state, monotonic time) last written
        self._write_failed = False
        # Supervision state.
        self.kills = list(plan.kills)    # controller_kill faults still to execute
        self.restarts = []               # (mission time, loop name)
        self.killed = set()              # controllers stopped on purpose (faults, respawn)
        self.lost = set()                # controllers that died by themselves
        self.abort_clock = None
        self.clock_offset = None

    # ------------------------------------------------------------------ plan -> start
    def domain_is_free(self) -> bool:
        """Nobody else's graph in our namespace (looked for --discovery-wait s)."""
        if self.args.discovery_wait <= 0:
            return True
        others = self.monitor.other_graph(
            self.args.discovery_wait,
            allowed={f'{NAMESPACE}/{e}_controller' for e in self.plan.external})
        if others:
            self.monitor.close()
            print(another_graph_text(others, 'not starting'), file=sys.stderr)
        return not others

    def prestart(self):
        """Start the processes before the domain check (their imports take seconds),
        held at the start gate (``UTM_AUV_START_GATE``, utm_auv_common.node_runtime)
        until :meth:`open_gate`: none joins the domain, creates its bag or writes its
        summary before the check has passed. Their logs go to the output folder."""
        self.made = [p for p in (self.out, self.out / 'logs') if not p.exists()]
        self.gate = self.out / 'logs' / f'.start_gate.{os.getpid()}'
        self.group = ProcessGroup(self.out / 'logs',
                                  dict(self.plan.env, UTM_AUV_START_GATE=str(self.gate)))
        self.start()

    def abandon(self):
        """Refused: the processes held at the gate stopped, and the folders
        :meth:`prestart` made removed again (nothing of the run is left)."""
        import shutil
        self.group.stop()
        for path in reversed(self.made):
            shutil.rmtree(path, ignore_errors=True)
        self.made = []

    def open_gate(self):
        """Let the processes started by :meth:`prestart` go on."""
        self.gate.touch()

    def begin(self):
        """The first line, run.json 'starting' (the output folder exists: prestart)."""
        plan = self.plan
        print(f"run_mission: '{plan.mission.name}' ({len(plan.mission.legs)} legs, up to "
              f'{plan.max_duration:g} s) in {plan.clock_text}; output in {self.out}', flush=True)
        self.t_wall0 = time.monotonic()
        self.write_state('starting')

    @contextlib.contextmanager
    def stop_signals(self):
        """SIGINT, SIGTERM and SIGHUP (the terminal closed) end the run like Ctrl-C. Once
        the processes are stopped Ctrl-C interrupts the report again; SIGTERM and SIGHUP
        stay caught, so that the report and run.json are still written."""
        def on_signal(signum, frame):
            self.interrupted = self.stop_requested = True
        old = signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGHUP, on_signal)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old)

    def start(self):
        """The recorder, the controllers, the mission node, then the plant (which holds
        its clock until every consumer is there)."""
        plan, args, group = self.plan, self.args, self.group
        ros = ['--ros-args', '-r', f'__ns:={NAMESPACE}']
        sim_arg = ['-p', f'use_sim_time:={str(plan.sim).lower()}']
        lockstep_arg = ['-p', 'lockstep:=true'] if plan.lockstep else []
        if not args.no_bag:
            group.start('recorder', 'record_bag.py', '-o', str(self.out / 'bag'),
                        '--prefix', NAMESPACE, *(['--use-sim-time'] if plan.sim else []),
                        *(['--canonical', '--ack-topic', RECORDER_ACK] if plan.lockstep
                          else []))
        extra = {}
        for item in args.controller_arg:
            node, _, param = item.partition(':')
            extra.setdefault(node, []).extend(['-p', param])
        waypoints = guided(plan.mission)
        for loop in CONTROLLERS:
            if loop not in plan.external:
                params = (['--params-file', str(args.controller_params.resolve())]
                          if args.controller_params else [])
                if waypoints and loop != 'speed':
                    params += ['-p', GUIDED_LOOP_SOURCES]
                group.start(loop, f'{loop}_controller.py', *ros, *sim_arg, *lockstep_arg,
                            *params, *extra.get(loop, []))
        if waypoints:
            group.start('guidance', 'guidance.py', *ros, *sim_arg,
                        '-p', f'mission_file:={args.mission.resolve()}', *extra.get('guidance', []))
        group.start('mission', 'mission.py', *ros, *(GUIDED_MISSION_REMAPS if waypoints else ()),
                    *sim_arg, '-p', f'run_id:={plan.run_id}',
                    *lockstep_arg, '-p', f'mission_file:={args.mission.resolve()}',
                    *(['-p', 'autostart:=false'] if args.wait_for_start else []))
        group.start('plant', 'plant.py', *ros, *self.plant_params())

    def plant_params(self) -> list:
        """The plant starts now (its start-up overlaps the recorder's) but holds its clock
        until every consumer is there, the recorder included, plus this script's "go"
        subscription to ground_truth/fins, made once the recorder is ready."""
        plan, args = self.plan, self.args
        extra = GUIDANCE_INPUTS if guided(plan.mission) else ()
        wait_for = [f'wait_for_subscribers.{topic.replace("/", ".")}:='
                    f'{len(users) + (0 if args.no_bag else 1) + (topic == GO_TOPIC) + (topic in extra)}'
                    for topic, users in CONSUMERS.items()]
        params = ['-p', f'time_mode:={plan.time_mode}',
                  '-p', f'summary_file:={self.out / PLANT_SUMMARY}',
                  '-p', f'wait_for_commands_s:={args.start_timeout}',
                  '-p', f'real_time_factor:={plan.factor}',
                  '-p', 'duration_s:=' + str(
                      plan.max_duration + args.operator_time if plan.lockstep
                      else 0.0 if args.wait_for_start
                      else plan.max_duration + args.operator_time + args.after_abort + 5.0),
                  *[a for w in wait_for for a in ('-p', w)]]
        if plan.mission.faults:
            params += ['-p', f'faults_file:={args.mission.resolve()}']
        if plan.lockstep and not args.no_bag:
            params += ['-p', f'recorder_ack_topic:={RECORDER_ACK}']
        for p in args.plant_arg:
            params += ['-p', p]
        return params

    # ------------------------------------------------------------------ wait until ready
    def wait_until_ready(self) -> bool:
        """The recorder subscribed to everything, no other graph: let the plant's clock
        start. False when the run is to stop instead (a signal, a failure, refused)."""
        monitor, group = self.monitor, self.group
        if not self.args.no_bag:
            # The recorder subscribes to each topic once its publisher exists: wait for it
            # on everything the controllers and the mission publish before the clock starts.
            need = [f'cmd/{c}' for c in ('propeller', 'rudder', 'stern_plane')]
            need += [f'setpoint/{lp}' for lp in CONTROLLERS]
            need += [f'control/{lp}/state' for lp in CONTROLLERS]
            need.append('mission/status')
            if guided(self.plan.mission):
                need.append('guidance/state')
            deadline = time.monotonic() + self.args.start_timeout
            while not self.stop_requested and not all(monitor.recorded(t) for t in need):
                monitor.spin(0.1)
                if time.monotonic() > deadline or group.exited():
                    missing = [t for t in need if not monitor.recorded(t)]
                    print(f'run_mission: the recorder did not subscribe to {missing}; '
                          f'exited: {group.exited()}', file=sys.stderr)
                    self.finished = 'error'
                    self.stop_requested = True
        if self.stop_requested:
            return False
        # Discovery goes on while ours start: look once more before the clock starts.
        ours = {f'{NAMESPACE}/{n}' for n in ('plant', 'mission', 'speed_controller',
                                             'heading_controller', 'depth_controller',
                                             *(('guidance',) if guided(self.plan.mission)
                                               else ()))}
        others = monitor.foreign_nodes(ours) if self.args.discovery_wait > 0 else []
        if others:
            print(another_graph_text(others, 'stopping'), file=sys.stderr)
            self.finished = 'refused'
            self.stop_requested = True
            return False
        monitor.go()
        return True

    # ------------------------------------------------------------------ supervise
    def supervise(self):
        """Until the mission ends, the plant or the mission node dies, the mission has
        not started --start-timeout s after the plant, or a signal: execute the
        controller_kill faults, report deaths, print progress, keep run.json current."""
        self.t_plant_start = time.monotonic()
        self.next_progress = 0.0
        while not self.stop_requested:
            self.monitor.spin(0.05)
            s = self.monitor.status
            mt = self.mission_time(s)
            self.write_state()
            self.execute_faults(mt)
            self.check_recorder(mt)
            self.check_controllers(mt)
            self.finished = self.essential_died(s, mt) or self.start_timed_out(s)
            if self.finished:
                break
            self.print_progress(s)
            self.finished = self.mission_ended(s)
            if self.finished:
                break

    def mission_time(self, s) -> float:
        """Mission time, going on after the mission's end (its status time stops there)
        on the monitor's clock, for the faults scheduled on it; -1 before the start."""
        if s is not None and s.state_name == 'running':
            self.clock_offset = self.monitor.now() - s.mission_time
        return (self.monitor.now() - self.clock_offset if self.clock_offset is not None
                else s.mission_time if s is not None else -1.0)

    def execute_faults(self, mt: float):
        """controller_kill faults due (from the mission file or the fault service) and
        the restarts due."""
        monitor, group = self.monitor, self.group
        if monitor.kill_requests:
            self.kills = sorted(self.kills + monitor.kill_requests, key=lambda f: f.start)
            monitor.kill_requests.clear()
        while self.kills and mt >= self.kills[0].start:
            f = self.kills.pop(0)
            loop = f.target.replace('_controller', '')
            group.kill(loop)
            self.killed.add(loop)
            self.event('killed', loop, mt, restart_after_s=f.value or None)
            print(f'run_mission: fault at t = {mt:.1f} s: {loop} controller killed'
                  + (f', restart after {f.value:g} s' if f.value else ''), flush=True)
            if f.value:
                self.restarts.append((f.start + f.value, loop))
        for when, loop in sorted(self.restarts):
            if mt >= when:
                self.restarts.remove((when, loop))
                group.restart(loop)
                self.killed.discard(loop)
                self.lost.discard(loop)
                self.event('restarted', loop, mt)
                print(f'run_mission: t = {mt:.1f} s: {loop} controller restarted', flush=True)

    def check_recorder(self, mt: float):
        """A lost recorder is no reason to stop the vehicle: fly on, report it."""
        code = self.group.exited().get('recorder')
        if code is not None and self.recorder_lost is None:
            self.recorder_lost = code
            self.event('recorder_exited', 'recorder', mt, exit_code=code)
            print(f'run_mission: WARNING: the recorder exited with code {code} '
                  f'at t = {mt:.1f} s; the mission flies on, the bag is incomplete:\n'
                  + self.group.tail('recorder', 5), file=sys.stderr, flush=True)

    def check_controllers(self, mt: float):
        """A controller died: the graph flies on (plant command watchdog), or restarts it
        after 1 s with --respawn."""
        for n, c in self.group.exited().items():
            if n in CONTROLLERS and n not in self.killed and n not in self.lost:
                self.lost.add(n)
                self.death(n, c, mt, f'{n} controller')
                self.event('died', n, mt, exit_code=c)
                if self.args.respawn:
                    self.restarts.append((mt + 1.0, n))
                    self.killed.add(n)
                print(f'run_mission: the {n} controller died (exit code {c}) at '
                      f't = {mt:.1f} s: ' + (
                          'restarting it in 1 s' if self.args.respawn else
                          "the plant's command watchdog sets its channel to the safe "
                          'value after command_timeout; the mission flies on without '
                          'the loop') + ':\n' + self.group.tail(n, 5), file=sys.stderr,
                      flush=True)

    def essential_died(self, s, mt: float):
        """'error' when the plant failed or the mission node ended: no vehicle, or no
        supervisor."""
        dead = {n: c for n, c in self.group.exited().items()
                if n in ('plant', 'mission') and (n != 'plant' or c != 0)}
        if not dead:
            return None
        for n, c in dead.items():
            if s is not None and s.state_name == 'running':
                self.death(n, c, mt, n)
            print(f'run_mission: {n} exited with code {c}:\n{self.group.tail(n)}',
                  file=sys.stderr)
        return 'error'

    def start_timed_out(self, s):
        if s is None and time.monotonic() - self.t_plant_start > self.args.start_timeout:
            print(f'run_mission: no mission status {self.args.start_timeout:g} s after '
                  'starting the plant; last plant log lines:\n' + self.group.tail('plant'),
                  file=sys.stderr)
            return 'error'
        return None

    def print_progress(self, s):
        if s is not None and s.mission_time >= self.next_progress:
            print(self.monitor.progress_line(), flush=True)
            self.next_progress = s.mission_time + self.args.progress_every

    def mission_ended(self, s):
        """How the mission ended ('completed', 'aborted', 'failed', 'plant stopped'), or
        None while it goes on. After an abort in the free-running modes the graph flies
        the abort action until surfaced or --after-abort s have passed."""
        monitor = self.monitor
        final = s is not None and s.state_name in ('completed', 'failed', 'aborted')
        if final and s.state_name == 'aborted' and not self.plan.lockstep:
            if self.abort_clock is None:
                self.abort_clock = monitor.now()
                print(f'run_mission: aborted ({s.message}); flying the abort action until '
                      f'surfaced or {self.args.after_abort:g} s', flush=True)
            if not s.surfaced and monitor.now() - self.abort_clock < self.args.after_abort:
                final = False
        plant_ended = 'plant' in self.group.exited()
        # Lockstep: the plant stops by itself at the mission's end (a deterministic
        # instant), after the commands of that instant; free-running, or lockstep with
        # --operator-time (the end then depends on the operator), or a mission that ends
        # before its planned end (a leg that ends on a condition, such as a waypoint leg,
        # done before its timeout): stop now.
        early = (s is not None and s.state_name in ('completed', 'failed')
                 and not self.plan.fixed_end)
        if final and (not self.plan.lockstep or plant_ended or self.args.operator_time > 0
                      or early):
            print(monitor.progress_line(), flush=True)
            if s.message:
                print(f'run_mission: {s.message}')
            monitor.spin(1.0)        # let the recorder drain
            return s.state_name
        if plant_ended and not final:
            monitor.spin(1.0)
            if monitor.status is None or monitor.status.state_name == 'running':
                return 'plant stopped'
            if monitor.status.state_name == 'aborted':
                return 'aborted'
        return None

    def death(self, process: str, code: int, mt: float, label: str):
        self.deaths.append({'process': process, 'exit_code': code,
                            'mission_time_s': round(mt, 3),
                            'text': f'{label} (exit code {code}) at t = {mt:.1f} s'})

    def event(self, what: str, process: str, mt: float, **more):
        self.events.append({'event': what, 'process': process,
                            'mission_time_s': round(mt, 3),
                            **{k: v for k, v in more.items() if v is not None}})

    # ------------------------------------------------------------------ stop
    def stop(self):
        """The plant first (sensors end, and in the sim modes the clock stops, so no loop
        sees its inputs go stale on the way down), then the controllers and the mission,
        then the recorder: the bag has everything and no shutdown artefacts. Each node
        delivers its last messages before it exits (utm_auv_common.node_runtime)."""
        self.wall = time.monotonic() - self.t_wall0
        self.write_state('stopping')
        group = self.group
        group.stop('plant', [n for n in group.procs if n not in ('plant', 'recorder')],
                   'recorder')
        self.gate.unlink(missing_ok=True)
        self.monitor.close()

    # ------------------------------------------------------------------ report
    def report(self) -> int:
        """What the run gave, printed and in run.json; the exit code."""
        args, monitor = self.args, self.monitor
        if self.interrupted and self.finished != 'refused':
            print('run_mission: interrupted; all processes stopped')
        print(f'run_mission: mission {self.finished or "not finished"} after '
              f'{self.wall:.1f} s wall time')
        recording_ok = args.no_bag or self.report_recording()
        if not args.no_bag and monitor.started and (self.out / 'bag' / 'metadata.yaml').exists():
            self.report_bag()
        if self.deaths:
            print('run_mission: died during the run: '
                  + '; '.join(d['text'] for d in self.deaths), file=sys.stderr)
        if monitor.lockstep_errors:
            print(f'run_mission: WARNING: {len(monitor.lockstep_errors)} lockstep timeout '
                  'reports: instants were flown without their commands, so this run is not '
                  f'the deterministic one (last: {monitor.lockstep_errors[-1]})',
                  file=sys.stderr)
        if self.finished == 'refused':
            code = 2
        elif self.finished != 'completed':
            code = 1
        elif self.deaths:
            code = EXIT_PROCESS_DIED
        else:
            code = 0 if recording_ok else EXIT_RECORDING_INCOMPLETE
        self.write_state('finished', exit_code=code)
        return code

    def report_bag(self):
        bag = self.out / 'bag'
        print(f'bag: {bag}')
        try:
            import mission_report          # numpy, matplotlib: only at the report
            data = mission_report.read_bag(bag)
            print('step-response metrics per manoeuvre, over its own leg, on the ground truth '
                  '(mission time):')
            mission_report.print_metrics(mission_report.manoeuvre_metrics(data))
            if not self.args.no_figures:
                for path in mission_report.plot(data, self.out / 'figures'):
                    self.figures.append(str(path))
                    print(f'figure: {path}')
        except Exception as exc:           # the run is over: its report must not hide it
            import traceback
            traceback.print_exc()
            print(f'run_mission: the report of {bag} failed ({exc}); the bag is '
                  'kept: scripts/mission_report.py reads it', file=sys.stderr)

    def report_recording(self) -> bool:
        """After the run: say whether the bag is complete; True when it is. A bag of a run
        that never started its mission is removed (it holds no mission); one left without
        its index by a dead recorder is repaired (record_bag.py --repair)."""
        import shutil
        group, bag = self.group, self.out / 'bag'
        proc = group.procs.get('recorder')
        if proc is None:
            return False
        self.recorder = {'exit_code': proc.returncode, 'bag_complete': False,
                         'repaired': False, 'report': None}
        if not self.monitor.started:
            if bag.exists():
                shutil.rmtree(bag)
            print('run_mission: the mission never started: no bag kept (see the logs in '
                  f'{group.log_dir})', file=sys.stderr)
            return False
        code = proc.returncode
        if code != 0:
            print(f'run_mission: WARNING: the recording is incomplete (recorder exit code '
                  f'{code}):\n{group.tail("recorder", 3)}', file=sys.stderr)
        if bag.exists() and not (bag / 'metadata.yaml').exists():
            print(f'run_mission: repairing {bag} (the recorder left it without its index)',
                  file=sys.stderr)
            subprocess.run([sys.executable, str(SCRIPTS / 'record_bag.py'), '--repair',
                            str(bag)], env=group.env, check=False)
            self.recorder['repaired'] = True
        self.recorder['bag_complete'] = code == 0
        self.recorder['report'] = recording_report(bag)
        return code == 0

    # ------------------------------------------------------------------ run.json
    def write_state(self, state: str | None = None, **final):
        """run.json now if ``state`` changes or the mission state did; with the mission
        time at most every STATE_PERIOD s; 'ready' once a status of ours has come."""
        s = self.monitor.status
        mission_state = s.state_name if s is not None else None
        now = time.monotonic()
        if state is None:
            if self.state == 'starting' and s is not None:
                state = 'ready'
                self.t_ready = now
            elif mission_state == self._written[0] and now - self._written[1] < STATE_PERIOD:
                return
        if state is not None:
            self.state = state
        self._written = (mission_state, now)
        try:
            write_json_atomically(self.out / 'run.json', self.record(s, **final))
        except OSError as exc:           # no reason to stop the vehicle: say it once
            if not self._write_failed:
                print(f'run_mission: WARNING: cannot write {self.out / "run.json"}: {exc}',
                      file=sys.stderr, flush=True)
            self._write_failed = True

    def record(self, s, **final) -> dict:
        plan, monitor = self.plan, self.monitor
        bag = self.out / 'bag'
        doc = {
            'schema': RUN_SCHEMA, 'schema_version': RUN_SCHEMA_VERSION,
            'state': self.state, 'pid': os.getpid(), 'run_id': plan.run_id,
            'mission': plan.mission.name, 'mission_file': str(self.args.mission.resolve()),
            'legs': len(plan.mission.legs), 'max_duration_s': plan.max_duration,
            'time_mode': plan.time_mode,
            'real_time_factor': None if plan.lockstep else plan.factor,
            'started_at': self.started_at,
            'ready_after_s': (None if self.t_ready is None
                              else round(self.t_ready - self.t_wall0, 3)),
            'mission_state': s.state_name if s is not None else None,
            'mission_message': s.message if s is not None else None,
            'mission_time_s': round(s.mission_time, 3) if s is not None else None,
            'events': self.events,
            'deaths': [{k: v for k, v in d.items() if k != 'text'} for d in self.deaths],
            'lockstep_timeout_reports': len(monitor.lockstep_errors),
            'last_lockstep_timeout': (monitor.lockstep_errors[-1]
                                      if monitor.lockstep_errors else None),
            'paths': {'output': str(self.out), 'logs': str(self.out / 'logs'),
                      'run_json': str(self.out / 'run.json'),
                      'bag': str(bag) if (bag / 'metadata.yaml').exists() else None,
                      'figures': self.figures},
        }
        done = self.state == 'finished'       # the summary: null until then
        doc.update(result=(self.finished or 'not finished') if done else None,
                   interrupted=self.interrupted if done else None,
                   exit_code=final.get('exit_code'),
                   wall_time_s=round(self.wall, 3) if done else None,
                   recorder=self.recorder if done else None,
                   stopped=self.group.stopped if done else None,
                   plant=self.plant_summary() if done else None)
        return doc

    def plant_summary(self) -> dict | None:
        """The plant's own summary of the run (its summary_file), or None when it wrote
        none (it was killed, or never started)."""
        try:
            doc = json.loads((self.out / PLANT_SUMMARY).read_text())
        except (OSError, ValueError):
            return None
        return doc.get('run') if doc.get('schema') == 'utm_auv.plant_summary' else None


def recording_report(bag: Path) -> dict | None:
    """The recorder's own account of a bag (metadata.yaml custom_data), shortened to the
    topics that lost messages or had late ones; None without one."""
    try:
        import yaml
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
        report = json.loads(meta['rosbag2_bagfile_information']['custom_data']
                            ['utm_auv.recording'])
    except (OSError, KeyError, TypeError, ValueError):
        return None
    return {'complete': report.get('complete'), 'canonical': report.get('canonical'),
            'totals': report.get('totals'),
            'incomplete_topics': {n: t for n, t in report.get('topics', {}).items()
                                  if t.get('lost') or t.get('late')}}


def main(argv=None) -> int:
    """plan -> start (held at the gate) -> domain check -> gate open -> wait until
    ready -> supervise -> stop -> report."""
    plan = make_plan(parse_args(argv))
    if isinstance(plan, int):
        return plan
    run = Run(plan)
    try:
        run.prestart()                   # the imports meanwhile; nobody on the domain yet
        free = run.domain_is_free()
    except BaseException:
        run.abandon()
        raise
    if not free:
        run.abandon()
        return 2
    run.begin()
    with run.stop_signals():
        try:
            run.open_gate()
            if run.wait_until_ready():
                run.supervise()
        finally:
            run.stop()
    return run.report()


if __name__ == '__main__':
    sys.exit(main())
