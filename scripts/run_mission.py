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
folder: bag/, figures/*.png, logs/*.log.

Exit codes: 0 the mission completed and the bag is complete; 1 the mission did not
complete (aborted, failed, a process died, interrupted); 2 bad arguments or mission file
(nothing was started); 3 the mission completed but the recording is incomplete (the
recorder lost messages or failed: its report says which topics); 4 the mission
completed although a process of the graph died during it (each death and the graph's
reaction are printed). A run that ends before the mission starts keeps its logs but no
bag and no figures.

One graph per domain: before starting anything the script looks at the domain for
--discovery-wait s and refuses to start (exit 2, naming them) when nodes of another graph
are in its namespace (an orphan plant, a second run_mission.py). Each run has a run id,
carried in every MissionStatus; status of any other run is ignored.

When a node dies unexpectedly: a controller's death is reported and the graph flies on
(the plant's command watchdog drives that channel to its safe value after
command_timeout, and the loop stays lost; with --respawn the controller is restarted after
1 s, as ros2 launch's respawn does); the recorder's death is reported and the mission flies
on (exit 3); the plant's or the mission node's death ends the run (no vehicle, or no
supervisor: exit 1).
"""
from __future__ import annotations

import argparse
import hashlib
import math
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import _auv_env

_auv_env.ensure()

import rclpy  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from utm_auv_control.mission import MissionError, ReachedEnd, load_mission  # noqa: E402
from utm_auv_control.mission_node import DEFAULT_MISSION  # noqa: E402
from utm_auv_msgs.msg import ControllerState, MissionStatus  # noqa: E402

import mission_report  # noqa: E402

SCRIPTS = Path(__file__).resolve().parent
ROOT = SCRIPTS.parent
NAMESPACE = '/auv'

GO_TOPIC = 'ground_truth/fins'     # this script subscribes to it when the plant may start
RECORDER_ACK = '/bag_recorder/ack'  # lockstep: the recorder acknowledges each instant here
EXIT_RECORDING_INCOMPLETE = 3
EXIT_PROCESS_DIED = 4
CONTROLLERS = ('speed', 'heading', 'depth')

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


def _die_with_parent():
    """In the child before exec: SIGTERM when this script dies, even by SIGKILL (Linux
    PR_SET_PDEATHSIG), so that no orphan keeps flying or recording."""
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)       # PR_SET_PDEATHSIG = 1
    if os.getppid() == 1:               # the parent is already gone
        os._exit(1)


class Graph:
    """The child processes of one run."""

    def __init__(self, log_dir: Path, env: dict):
        self.log_dir = log_dir
        self.env = env
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, script: str, *args: str):
        self.commands = getattr(self, 'commands', {})
        first = name not in self.commands
        self.commands[name] = (script, args)
        log = open(self.log_dir / f'{name}.log', 'wb' if first else 'ab')
        self.procs[name] = subprocess.Popen(
            [sys.executable, str(SCRIPTS / script), *args], env=self.env, stdout=log,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
            preexec_fn=_die_with_parent)

    def kill(self, name: str):
        """SIGKILL a child (a fault: the process dies without cleaning up)."""
        p = self.procs.get(name)
        if p is not None and p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()

    def restart(self, name: str):
        script, args = self.commands[name]
        self.start(name, script, *args)

    def exited(self):
        """Names and codes of children that have ended."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, names=None, timeout=10.0):
        names = list(self.procs) if names is None else names
        for n in names:
            p = self.procs.get(n)
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for n in names:
            p = self.procs.get(n)
            if p is None:
                continue
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

    def tail(self, name: str, lines: int = 15) -> str:
        text = (self.log_dir / f'{name}.log').read_text(errors='replace').splitlines()
        return '\n'.join(text[-lines:])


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
                         'vehicle is within 0.5 m of the surface or S s of sim time have '
                         'passed (not in lockstep, where the plant runs to the mission end)')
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
                    help='extra controller parameter, e.g. heading:kp:=2.0 (repeatable)')
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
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
    max_duration = sum(leg.end.timeout if isinstance(leg.end, ReachedEnd) else leg.end.duration
                       for leg in mission.legs)
    unknown = {e for e in args.external.split(',') if e} - {'speed', 'heading', 'depth'}
    if unknown:
        print(f'run_mission: --external: unknown loops {sorted(unknown)}', file=sys.stderr)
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
    # flown (mission file and extra parameters); other runs get a random one.
    run_id = ('ls-' + hashlib.sha256(repr((args.mission.read_bytes(), args.plant_arg,
                                           args.controller_arg)).encode()).hexdigest()[:12]
              if lockstep else uuid.uuid4().hex[:12])
    monitor = Monitor(sim, run_id)
    external = {e for e in args.external.split(',') if e}
    if args.discovery_wait > 0:
        others = monitor.other_graph(args.discovery_wait,
                                     allowed={f'{NAMESPACE}/{e}_controller' for e in external})
        if others:
            monitor.close()
            print(f"run_mission: another graph is on ROS_DOMAIN_ID "
                  f"{os.environ.get('ROS_DOMAIN_ID', '0')} in {NAMESPACE}: "
                  f"{', '.join(others)}; not starting (stop it, or use another --domain-id)",
                  file=sys.stderr)
            return 2
    (out / 'logs').mkdir(parents=True, exist_ok=True)

    print(f"run_mission: '{mission.name}' ({len(mission.legs)} legs, up to {max_duration:g} s) "
          f"in {'lockstep sim time' if lockstep else 'sim time x%g' % factor if sim else 'real time'}"
          f'; output in {out}', flush=True)
    graph = Graph(out / 'logs', env)
    t_wall0 = time.monotonic()
    ros = ['--ros-args', '-r', f'__ns:={NAMESPACE}']
    sim_arg = ['-p', f'use_sim_time:={str(sim).lower()}']
    ctl_arg = sim_arg + (['-p', 'lockstep:=true'] if lockstep else [])
    finished = None
    interrupted = False
    recorder_lost = None
    deaths = []                          # processes that died during the mission

    def on_sigint(signum, frame):
        nonlocal interrupted
        interrupted = True

    old = signal.signal(signal.SIGINT, on_sigint)
    signal.signal(signal.SIGTERM, on_sigint)
    signal.signal(signal.SIGHUP, on_sigint)     # the terminal closed: stop like Ctrl-C
    try:
        if not args.no_bag:
            graph.start('recorder', 'record_bag.py', '-o', str(out / 'bag'), '--prefix', NAMESPACE,
                        *(['--use-sim-time'] if sim else []),
                        *(['--canonical', '--ack-topic', RECORDER_ACK] if lockstep else []))
        extra = {}
        for item in args.controller_arg:
            node, _, param = item.partition(':')
            extra.setdefault(node, []).extend(['-p', param])
        for loop in ('speed', 'heading', 'depth'):
            if loop not in external:
                graph.start(loop, f'{loop}_controller.py', *ros, *ctl_arg,
                            *extra.get(loop, []))
        graph.start('mission', 'mission.py', *ros, *sim_arg, '-p', f'run_id:={run_id}',
                    *(['-p', 'lockstep:=true'] if lockstep else []),
                    '-p', f'mission_file:={args.mission.resolve()}',
                    *(['-p', 'autostart:=false'] if args.wait_for_start else []))
        # The plant starts now (its start-up overlaps the recorder's) but holds its clock
        # until every consumer is there, the recorder included, plus this script's "go"
        # subscription to ground_truth/fins, made once the recorder is ready below.
        wait_for = [f'{topic}={len(users) + (0 if args.no_bag else 1) + (topic == GO_TOPIC)}'
                    for topic, users in CONSUMERS.items()]
        time_mode = 'lockstep' if lockstep else 'sim' if sim else 'realtime'
        plant_params = ['-p', f'time_mode:={time_mode}',
                        '-p', f'wait_for_commands:={args.start_timeout}',
                        '-p', f'real_time_factor:={factor}',
                        '-p', 'duration:=' + str(
                            max_duration if lockstep else 0.0 if args.wait_for_start
                            else max_duration + args.after_abort + 5.0),
                        '-p', f"wait_for_subscribers:=[{','.join(wait_for)}]"]
        if mission.faults:
            plant_params += ['-p', f'faults_file:={args.mission.resolve()}']
        if lockstep and not args.no_bag:
            plant_params += ['-p', f'recorder_ack_topic:={RECORDER_ACK}']
        for p in args.plant_arg:
            plant_params += ['-p', p]
        graph.start('plant', 'plant.py', *ros, *plant_params)
        if not args.no_bag:
            # The recorder subscribes to each topic once its publisher exists: wait for it
            # on everything the controllers and the mission publish before the clock starts.
            need = [f'cmd/{c}' for c in ('propeller', 'rudder', 'stern_plane')]
            need += [f'setpoint/{lp}' for lp in ('speed', 'heading', 'depth')]
            need += [f'control/{lp}/state' for lp in ('speed', 'heading', 'depth')]
            need.append('mission/status')
            deadline = time.monotonic() + args.start_timeout
            while not interrupted and not all(monitor.recorded(t) for t in need):
                monitor.spin(0.1)
                if time.monotonic() > deadline or graph.exited():
                    missing = [t for t in need if not monitor.recorded(t)]
                    print(f'run_mission: the recorder did not subscribe to {missing}; '
                          f'exited: {graph.exited()}', file=sys.stderr)
                    finished = 'error'
                    interrupted = True
        # Discovery goes on while ours start: look once more before the clock starts.
        ours = {f'{NAMESPACE}/{n}' for n in ('plant', 'mission', 'speed_controller',
                                             'heading_controller', 'depth_controller')}
        others = monitor.foreign_nodes(ours) if args.discovery_wait > 0 else []
        if others and not interrupted:
            print(f"run_mission: another graph is on ROS_DOMAIN_ID "
                  f"{os.environ.get('ROS_DOMAIN_ID', '0')} in {NAMESPACE}: "
                  f"{', '.join(others)}; stopping (stop it, or use another --domain-id)",
                  file=sys.stderr)
            finished = 'refused'
            interrupted = True
        monitor.go()
        next_progress = 0.0
        t_plant_start = time.monotonic()
        restarts = []                    # (mission time, loop name)
        abort_clock = None
        clock_offset = None
        killed = set()                   # controllers stopped on purpose (faults, respawn)
        lost = set()                     # controllers that died by themselves
        while not interrupted:
            monitor.spin(0.05)
            s = monitor.status
            # Mission time, going on after the mission's end (its status time stops there)
            # on the monitor's clock, for the faults scheduled on it.
            if s is not None and s.state_name == 'running':
                clock_offset = monitor.now() - s.mission_time
            mt = (monitor.now() - clock_offset if clock_offset is not None
                  else s.mission_time if s is not None else -1.0)
            if monitor.kill_requests:
                kills = sorted(kills + monitor.kill_requests, key=lambda f: f.start)
                monitor.kill_requests.clear()
            while kills and mt >= kills[0].start:
                f = kills.pop(0)
                loop = f.target.replace('_controller', '')
                graph.kill(loop)
                killed.add(loop)
                print(f'run_mission: fault at t = {mt:.1f} s: {loop} controller killed'
                      + (f', restart after {f.value:g} s' if f.value else ''), flush=True)
                if f.value:
                    restarts.append((f.start + f.value, loop))
            for when, loop in sorted(restarts):
                if mt >= when:
                    restarts.remove((when, loop))
                    graph.restart(loop)
                    killed.discard(loop)
                    lost.discard(loop)
                    print(f'run_mission: t = {mt:.1f} s: {loop} controller restarted',
                          flush=True)
            if 'recorder' in graph.exited() and recorder_lost is None:
                # A lost recorder is no reason to stop the vehicle: fly on, report it.
                recorder_lost = graph.exited()['recorder']
                print(f'run_mission: WARNING: the recorder exited with code {recorder_lost} '
                      f'at t = {mt:.1f} s; the mission flies on, the bag is incomplete:\n'
                      + graph.tail('recorder', 5), file=sys.stderr, flush=True)
            for n, c in graph.exited().items():
                if n in CONTROLLERS and n not in killed and n not in lost:
                    # A controller died: the graph flies on (plant command watchdog).
                    lost.add(n)
                    deaths.append(f'{n} controller (exit code {c}) at t = {mt:.1f} s')
                    if args.respawn:
                        restarts.append((mt + 1.0, n))
                        killed.add(n)
                    print(f'run_mission: the {n} controller died (exit code {c}) at '
                          f't = {mt:.1f} s: ' + (
                              'restarting it in 1 s' if args.respawn else
                              "the plant's command watchdog sets its channel to the safe "
                              'value after command_timeout; the mission flies on without '
                              'the loop') + ':\n' + graph.tail(n, 5), file=sys.stderr,
                          flush=True)
            dead = {n: c for n, c in graph.exited().items()
                    if n in ('plant', 'mission') and (n != 'plant' or c != 0)}
            if dead and s is not None and s.state_name == 'running':
                deaths.extend(f'{n} (exit code {c}) at t = {mt:.1f} s' for n, c in dead.items())
            if dead:
                for n, c in dead.items():
                    print(f'run_mission: {n} exited with code {c}:\n{graph.tail(n)}',
                          file=sys.stderr)
                finished = 'error'
                break
            s = monitor.status
            if s is None and time.monotonic() - t_plant_start > args.start_timeout:
                print(f'run_mission: no mission status {args.start_timeout:g} s after starting '
                      'the plant; last plant log lines:\n' + graph.tail('plant'),
                      file=sys.stderr)
                finished = 'error'
                break
            if s is not None and s.mission_time >= next_progress:
                print(monitor.progress_line(), flush=True)
                next_progress = s.mission_time + args.progress_every
            final = s is not None and s.state_name in ('completed', 'failed', 'aborted')
            if final and s.state_name == 'aborted' and not lockstep:
                if abort_clock is None:
                    abort_clock = monitor.now()
                    print(f'run_mission: aborted ({s.message}); flying the abort action until '
                          f'surfaced or {args.after_abort:g} s', flush=True)
                depth = monitor.states.get('depth')
                surfaced = (depth is not None and depth.active
                            and depth.measurement < 0.5)
                if not surfaced and monitor.now() - abort_clock < args.after_abort:
                    final = False
            # Lockstep: the plant stops by itself at the mission's end (a deterministic
            # instant), after the commands of that instant; free-running: stop now.
            if final and (not lockstep or 'plant' in graph.exited()):
                print(monitor.progress_line(), flush=True)
                finished = s.state_name
                if s.message:
                    print(f'run_mission: {s.message}')
                monitor.spin(1.0)        # let the recorder drain
                break
            if 'plant' in graph.exited() and not final:
                monitor.spin(1.0)
                if monitor.status is None or monitor.status.state_name == 'running':
                    finished = 'plant stopped'
                    break
                if monitor.status.state_name == 'aborted':
                    finished = 'aborted'
                    break
    finally:
        wall = time.monotonic() - t_wall0
        # The plant first (sensors end, and in the sim modes the clock stops, so no loop
        # sees its inputs go stale on the way down), then the controllers and the mission,
        # then the recorder: the bag has everything and no shutdown artefacts. Each node
        # delivers its last messages before it exits (utm_auv_common.node_runtime).
        graph.stop(['plant'])
        graph.stop([n for n in graph.procs if n not in ('plant', 'recorder')])
        graph.stop(['recorder'])
        monitor.close()
        signal.signal(signal.SIGINT, old)
    if interrupted and finished != 'refused':
        print('run_mission: interrupted; all processes stopped')
    print(f'run_mission: mission {finished or "not finished"} after {wall:.1f} s wall time')
    recording_ok = args.no_bag or report_recording(graph, out / 'bag', monitor.started)
    if not args.no_bag and monitor.started and (out / 'bag' / 'metadata.yaml').exists():
        print(f'bag: {out / "bag"}')
        try:
            data = mission_report.read_bag(out / 'bag')
            print('step-response metrics per manoeuvre, over its own leg, on the ground truth '
                  '(mission time):')
            mission_report.print_metrics(mission_report.manoeuvre_metrics(data))
            if not args.no_figures:
                for path in mission_report.plot(data, out / 'figures'):
                    print(f'figure: {path}')
        except Exception as exc:           # the run is over: its report must not hide it
            import traceback
            traceback.print_exc()
            print(f'run_mission: the report of {out / "bag"} failed ({exc}); the bag is '
                  'kept: scripts/mission_report.py reads it', file=sys.stderr)
    if deaths:
        print('run_mission: died during the run: ' + '; '.join(deaths), file=sys.stderr)
    if monitor.lockstep_errors:
        print(f'run_mission: WARNING: {len(monitor.lockstep_errors)} lockstep timeout '
              'reports: instants were flown without their commands, so this run is not '
              f'the deterministic one (last: {monitor.lockstep_errors[-1]})', file=sys.stderr)
    if finished == 'refused':
        return 2
    if finished != 'completed':
        return 1
    if deaths:
        return EXIT_PROCESS_DIED
    return 0 if recording_ok else EXIT_RECORDING_INCOMPLETE


def report_recording(graph: Graph, bag: Path, mission_started: bool) -> bool:
    """After the run: say whether the bag is complete; True when it is. A bag of a run
    that never started its mission is removed (it holds no mission); one left without
    its index by a dead recorder is repaired (record_bag.py --repair)."""
    import shutil
    proc = graph.procs.get('recorder')
    if proc is None:
        return False
    if not mission_started:
        if bag.exists():
            shutil.rmtree(bag)
        print('run_mission: the mission never started: no bag kept (see the logs in '
              f'{graph.log_dir})', file=sys.stderr)
        return False
    code = proc.returncode
    if code != 0:
        print(f'run_mission: WARNING: the recording is incomplete (recorder exit code {code}):'
              f'\n{graph.tail("recorder", 3)}', file=sys.stderr)
    if bag.exists() and not (bag / 'metadata.yaml').exists():
        print(f'run_mission: repairing {bag} (the recorder left it without its index)',
              file=sys.stderr)
        subprocess.run([sys.executable, str(SCRIPTS / 'record_bag.py'), '--repair', str(bag)],
                       env=graph.env, check=False)
    return code == 0


if __name__ == '__main__':
    sys.exit(main())
