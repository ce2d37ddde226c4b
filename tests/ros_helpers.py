"""Launch-free process helpers for tests that use DDS.

Each test gets its own ROS_DOMAIN_ID and localhost-only discovery; every process is
started in its own process group (scripts/process_group.py), dies with the test process
and is killed (group-wide) when the test ends, also when it fails. ``MissionRun`` is
run_mission.py as a test starts it: what it prints in a file, its state and summary from
its run.json.
"""
from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / 'scripts'
if str(SCRIPTS) not in sys.path:          # also when imported from outside the tests
    sys.path.insert(0, str(SCRIPTS))
_domains = itertools.count()

import process_group  # noqa: E402


def fresh_domain_id() -> int:
    """A domain id in 101..200 not shared with other tests of this run (or, with high
    probability, of another run on this machine). With pytest-xdist each worker draws from
    its own block of the range (``gw0`` the first 50 of two workers, ...), so tests running
    at the same time on different workers never share a domain."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1') or 1)
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    block = 100 // max(1, workers)
    return 101 + index % workers * block + (os.getpid() * 7 + next(_domains)) % block


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def stop_processes(procs, grace: float = 5.0):
    """SIGTERM each process group still running, SIGKILL what is left after ``grace`` s."""
    process_group.stop_processes(procs, grace, signal.SIGTERM)


class ProcessGroup(process_group.ProcessGroup):
    """Processes started for one test, on its domain; ``stop()`` ends them all (SIGTERM,
    SIGKILL after 5 s). ``start(name, script, *args)`` runs scripts/<script>."""

    def __init__(self, domain_id: int, log_dir: Path):
        super().__init__(log_dir, ros_env(domain_id), stop_signal=signal.SIGTERM,
                         stop_timeout=5.0)
        self.domain_id = domain_id


def read_run_json(out: Path) -> dict | None:
    """``<out>/run.json`` of run_mission.py as it is now (None before it is written; it is
    always replaced whole, never seen half written)."""
    try:
        return json.loads((Path(out) / 'run.json').read_text())
    except FileNotFoundError:
        return None


def wait_run_json(out: Path, until, timeout: float, proc=None) -> dict | None:
    """``<out>/run.json`` once ``until(doc)`` holds (polled every 0.1 s); None when it did
    not within ``timeout`` s, or before ``proc`` (run_mission, if given) ended."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ended = proc is not None and proc.poll() is not None
        doc = read_run_json(out)
        if doc is not None and until(doc):
            return doc
        if ended:
            return None
        time.sleep(0.1)
    return None


def mission_time_reached(t: float):
    """For wait_run_json: the mission has reached ``t`` s of mission time."""
    return lambda doc: doc['mission_time_s'] is not None and doc['mission_time_s'] >= t


class MissionRun:
    """run_mission.py started by a test on ``domain``: ``--output out --domain-id domain``
    and ``args``; what it prints goes to ``<out>/run_mission.out``, its state and summary
    are ``<out>/run.json`` (see run_mission.py). Like a Popen: ``pid``, ``returncode``,
    ``poll()``, ``wait()``, ``send_signal()``."""

    def __init__(self, out: Path, domain: int, *args: str):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.group = process_group.ProcessGroup(self.out, ros_env(domain),
                                                stop_signal=signal.SIGKILL)
        self.proc = self.group.start('run_mission', 'run_mission.py', '--output',
                                     str(self.out), '--domain-id', str(domain), *args,
                                     log=self.out / 'run_mission.out')
        self.pid = self.proc.pid

    @property
    def returncode(self):
        return self.proc.returncode

    def poll(self):
        return self.proc.poll()

    def wait(self, timeout=None):
        return self.proc.wait(timeout=timeout)

    def send_signal(self, sig):
        """``sig`` to run_mission itself (not its group)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def output(self) -> str:
        """What it has printed so far (stdout and stderr)."""
        return self.group.log('run_mission')

    def finish(self, timeout: float) -> str:
        """Wait up to ``timeout`` s for it to end (then SIGKILL its group); its output."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        finally:
            self.group.stop(timeout=0.1)
        return self.output()

    def state(self) -> dict | None:
        """run.json as it is now (None before it is written)."""
        return read_run_json(self.out)

    def wait_state(self, until, timeout: float) -> dict | None:
        return wait_run_json(self.out, until, timeout, self.proc)

    def wait_mission_time(self, t: float, timeout: float) -> dict | None:
        return wait_run_json(self.out, mission_time_reached(t), timeout, self.proc)

    def summary(self) -> dict:
        """The final run.json (after ``finish``)."""
        doc = self.state()
        assert doc is not None and doc['state'] == 'finished', (doc, self.output()[-2000:])
        return doc


class Probe:
    """An rclpy node in the test process, on the test's domain, that records what it
    receives and can publish. Use as a context manager."""

    def __init__(self, domain_id: int, name: str = 'test_probe'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}

    def subscribe(self, msg_type, topic: str, qos=None):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic,
                                      lambda m, t=topic: self.received[t].append(m), qos)

    def publisher(self, msg_type, topic: str, qos=None):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        return self.node.create_publisher(
            msg_type, topic, qos or QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def spin_for(self, seconds: float, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ------------------------------------------------------------ parameter names
def node_specs(kind: str) -> dict:
    """The parameters a node declares (core name -> Param): kind 'plant', 'mission',
    'guidance', 'speed', 'heading' or 'depth'."""
    if kind == 'plant':
        from utm_auv_sim.plant_config import PARAMETERS
        return PARAMETERS
    if kind == 'mission':
        from utm_auv_control.mission_node import PARAMETERS
        return PARAMETERS
    if kind == 'guidance':
        from utm_auv_guidance.guidance_node import PARAMETERS
        return PARAMETERS
    import param_files
    return param_files.controller_specs()[f'{kind}_controller']


NODE_KINDS = {'PlantNode': 'plant', 'MissionNode': 'mission', 'SpeedNode': 'speed',
              'HeadingNode': 'heading', 'DepthNode': 'depth'}


def ros_name(kind: str, name: str) -> str:
    """The ROS name (with its unit suffix) of a node's parameter given by its core name;
    a name the node does not declare (use_sim_time, a typo under test) as it is."""
    spec = node_specs(kind).get(name)
    return spec.ros_name if spec is not None else name


def ros_params(kind: str, **core) -> dict:
    """Core name -> value as ROS name -> value for a node of ``kind``."""
    return {ros_name(kind, k): v for k, v in core.items()}


def get_parameters(probe: Probe, node: str, names, timeout: float = 60.0) -> dict:
    """The values of a running node's parameters (ROS names), asked through its
    get_parameters service (``node``: its full name, e.g. '/auv/depth_controller') from
    ``probe``: name -> Python value (arrays as lists). Waits for the service and the
    answer up to ``timeout`` s each; AssertionError past it, or when the node does not
    have one of the names (it then answers no value at all)."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    names = list(names)
    client = probe.node.create_client(GetParameters, f'{node}/get_parameters')
    try:
        assert client.wait_for_service(timeout_sec=timeout), f'no {node}/get_parameters'
        future = client.call_async(GetParameters.Request(names=names))
        assert probe.spin_for(timeout, until=future.done), f'{node}/get_parameters: no answer'
    finally:
        probe.node.destroy_client(client)
    values = future.result().values
    assert len(values) == len(names), f'{node} does not have all of {names}'
    return {n: parameter_value_to_python(v) for n, v in zip(names, values)}
