"""What the benchmarks share: the project environment for a benchmark that runs nodes
(``ros_benchmark``), what they read from /proc (other processes' DDS domains, machine and
process CPU ticks, busy and steal), a wait for an idle machine, the measurement date."""
import os
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / 'scripts'

CLK_TCK = os.sysconf('SC_CLK_TCK')


def read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError:
        return b''


def free_domain(used: set, domains) -> int:
    """A domain of ``domains`` no process on this machine uses (other benchmark or test
    runs); ``used`` collects the ones this run handed out."""
    busy = set()
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            m = re.search(rb'ROS_DOMAIN_ID=(\d+)\0', read(entry / 'environ'))
            if m:
                busy.add(int(m.group(1)))
    for _ in range(2):
        for d in domains:
            if d not in busy and d not in used:
                used.add(d)
                return d
        used.clear()
    raise RuntimeError(f'every ROS_DOMAIN_ID in {domains} is in use by some process')


def machine_ticks() -> tuple:
    """(busy, steal) CPU time of the whole machine (all cores), clock ticks, from
    /proc/stat; steal = time the hypervisor gave this VM's CPUs to someone else."""
    f = read(Path('/proc/stat')).split(b'\n', 1)[0].split()[1:]
    user, nice, system, idle, iowait, irq, softirq, steal = (int(x) for x in f[:8])
    return user + nice + system + irq + softirq, steal


def wait_quiet(max_wait: float, limit: float = 25.0) -> float | None:
    """Wait (at most max_wait s) until the machine's busy CPU over 2 s is below
    ``limit`` % of one core; returns the last reading (None when not waiting)."""
    if max_wait <= 0:
        return None
    deadline = time.monotonic() + max_wait
    while True:
        a, t = sum(machine_ticks()), time.monotonic()
        time.sleep(2.0)
        busy = 100.0 * (sum(machine_ticks()) - a) / CLK_TCK / (time.monotonic() - t)
        if busy < limit or time.monotonic() >= deadline:
            return busy


def measured_utc() -> str:
    """When a result was measured (UTC, ISO 8601): the README tables show the date."""
    from datetime import datetime, timezone
    return datetime.now(timezone.utc).isoformat(timespec='seconds')


def process_cpu_s(pid: int) -> float:
    """CPU time (user + system) of process ``pid`` so far, s."""
    fields = read(Path(f'/proc/{pid}/stat')).rsplit(b')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def local_discovery() -> None:
    """This process and its children talk DDS only on this machine (no static peers)."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)


def ros_benchmark() -> None:
    """For a benchmark that starts nodes: scripts/ importable (process_group, ...), the
    project environment ensured (scripts/_auv_env.py), DDS on this machine only."""
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    import _auv_env
    _auv_env.ensure()
    local_discovery()


class Probe:
    """An rclpy node of this script on one domain (own context), persistent
    EventsExecutor driven by spin_once."""

    def __init__(self, domain: int, name: str):
        import rclpy
        from rclpy.experimental import EventsExecutor
        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = EventsExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float):
        self.executor.spin_once(timeout_sec=timeout)

    def spin(self, seconds: float, until=None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
            if until is not None and until():
                return True
        return until() if until is not None else True

    def close(self):
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.ctx)
