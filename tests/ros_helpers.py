"""Launch-free process helpers for tests that use DDS.

Each test gets its own ROS_DOMAIN_ID and localhost-only discovery; every process is
started in its own process group and killed (group-wide) when the test ends, also
when it fails.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / 'scripts'
_domains = itertools.count()


def fresh_domain_id() -> int:
    """A domain id in 101..200 not shared with other tests of this run (or, with high
    probability, of another run on this machine)."""
    return 101 + (os.getpid() * 7 + next(_domains)) % 100


def ros_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def stop_processes(procs, grace: float = 5.0):
    """SIGTERM each process group still running, SIGKILL what is left after ``grace`` s."""
    procs = list(procs)
    for proc in procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + grace
    for proc in procs:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


class ProcessGroup:
    """Processes started for one test; ``stop()`` ends them all."""

    def __init__(self, domain_id: int, log_dir: Path):
        self.domain_id = domain_id
        self.env = ros_env(domain_id)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, script: str, *args: str) -> subprocess.Popen:
        log = open(self.log_dir / f'{name}.log', 'wb')
        proc = subprocess.Popen([sys.executable, str(SCRIPTS / script), *args],
                                env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f'{name}.log').read_text(errors='replace')

    def wait(self, name: str, timeout: float) -> int:
        return self.procs[name].wait(timeout=timeout)

    def interrupt(self, name: str, sig=signal.SIGINT, timeout=10.0) -> int:
        proc = self.procs[name]
        if proc.poll() is None:
            os.killpg(proc.pid, sig)
        return proc.wait(timeout=timeout)

    def stop(self):
        stop_processes(self.procs.values())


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
