"""Named child processes, one log file each, that die with their parent.

    group = ProcessGroup('output/run1/logs', env)
    group.start('plant', 'plant.py', '--ros-args', ...)   # python3 scripts/plant.py ...
    group.spawn('echo', [sys.executable, 'bench.py', '--role', 'echo'])   # any argv
    group.exited()                                   # {'plant': 0} once it has ended
    group.stop('plant', ['speed', 'heading'], 'recorder')   # in this order
    group.tail('plant', 5)                           # the last lines of plant.log

Each child:
- writes stdout and stderr to ``<log_dir>/<name>.log`` (or the file given; a restart
  appends to it);
- runs in its own session, so a signal to the group reaches it and whatever it started,
  and the terminal's Ctrl-C does not (the parent decides the order of the stop);
- gets ``death_signal`` (SIGTERM) when the thread that started it ends, also when the
  parent is killed by SIGKILL (Linux PR_SET_PDEATHSIG), so no orphan keeps flying or
  recording. Start children from a thread that outlives them (the main thread).

``stop`` sends ``stop_signal`` (SIGINT, what each node takes as "stop now") to the
process group of each child still running, stage by stage, and SIGKILLs a stage that
has not exited ``timeout`` seconds after its signal; ``stopped`` tells which ended by
themselves and which had to be SIGKILLed. Pure standard library: used by
run_mission.py, the tests (tests/ros_helpers.py) and the benchmarks.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parent
PR_SET_PDEATHSIG = 1


def _die_with_parent(sig: int):
    """A preexec_fn: in the child before exec, ``sig`` when the parent (thread) dies.
    Everything it needs is looked up here, in the parent: after a fork in a threaded
    program the child must not import or take locks."""
    prctl = ctypes.CDLL(None, use_errno=True).prctl
    parent = os.getpid()
    set_default = signal.signal
    default = signal.SIG_DFL

    def preexec():
        # SIGINT is how a child is asked to stop: not ignored, even when this process
        # was started in the background by a shell (which ignores SIGINT there, and
        # an ignored signal stays ignored across exec).
        set_default(signal.SIGINT, default)
        prctl(PR_SET_PDEATHSIG, int(sig))
        if os.getppid() != parent:            # the parent is already gone
            os._exit(1)
    return preexec


def popen(argv, log, *, stderr_log=None, append: bool = False, env: dict | None = None,
          cwd=None, death_signal: int = signal.SIGTERM) -> subprocess.Popen:
    """Start ``argv`` in its own session, dying with this thread (``death_signal``),
    stdin from /dev/null, stdout and stderr to the file ``log`` (stderr to
    ``stderr_log`` when given), truncated unless ``append``."""
    mode = 'ab' if append else 'wb'
    with open(log, mode) as out:
        err = open(stderr_log, mode) if stderr_log is not None else None
        try:
            return subprocess.Popen(
                [str(a) for a in argv], env=env, cwd=cwd, stdout=out,
                stderr=subprocess.STDOUT if err is None else err, stdin=subprocess.DEVNULL,
                start_new_session=True, preexec_fn=_die_with_parent(death_signal))
        finally:
            if err is not None:
                err.close()


def signal_group(proc: subprocess.Popen, sig: int) -> bool:
    """``sig`` to the process group of ``proc`` if it is still running; True if sent."""
    if proc.poll() is not None:
        return False
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        return False
    return True


def stop_processes(procs, timeout: float = 10.0, sig: int = signal.SIGINT) -> list[dict]:
    """``sig`` to the group of each process still running, then wait for them all;
    SIGKILL the group of any not ended ``timeout`` s after the signal. How each of the
    processes signalled ended, in the order given: {"pid", "exit_code", "after_s" (s from
    the signal to the end seen), "sigkilled" (it had not ended by the deadline)}."""
    procs = list(procs)
    t0 = time.monotonic()
    signalled = {proc.pid for proc in procs if signal_group(proc, sig)}
    deadline = t0 + timeout
    ended = []
    for proc in procs:                    # all waited for: none left unreaped
        sigkilled = False
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            signal_group(proc, signal.SIGKILL)
            proc.wait()
            sigkilled = True
        if proc.pid in signalled:
            ended.append({'pid': proc.pid, 'exit_code': proc.returncode,
                          'after_s': round(time.monotonic() - t0, 3), 'sigkilled': sigkilled})
    return ended


class ProcessGroup:
    """The child processes of one run (or test, or benchmark phase), by name."""

    def __init__(self, log_dir, env: dict | None = None, *, stop_signal=signal.SIGINT,
                 death_signal=signal.SIGTERM, stop_timeout: float = 10.0):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.stop_signal = stop_signal
        self.death_signal = death_signal
        self.stop_timeout = stop_timeout
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self._how: dict[str, tuple] = {}      # name -> (argv, options) for restart
        self.stopped: dict[str, dict] = {}    # name -> how ``stop`` ended it (see there)

    # ------------------------------------------------------------------ start
    def spawn(self, name: str, argv, *, log=None, stderr_log=None, append: bool = False,
              env: dict | None = None, cwd=None) -> subprocess.Popen:
        """Start ``argv`` as ``name``: stdout and stderr to ``log`` (default
        ``<log_dir>/<name>.log``; stderr to ``stderr_log`` when given), truncated unless
        ``append``; ``env`` replaces the group's environment for this child."""
        self._how[name] = (list(argv), dict(log=log, stderr_log=stderr_log, env=env, cwd=cwd))
        path = Path(log) if log is not None else self.log_dir / f'{name}.log'
        self.logs[name] = path
        proc = popen(argv, path, stderr_log=stderr_log, append=append,
                     env=self.env if env is None else env, cwd=cwd,
                     death_signal=self.death_signal)
        self.procs[name] = proc
        return proc

    def start(self, name: str, script: str, *args: str, **options) -> subprocess.Popen:
        """``python3 scripts/<script> args...`` as ``name`` (options: see ``spawn``)."""
        return self.spawn(name, [sys.executable, str(SCRIPTS / script), *args], **options)

    def restart(self, name: str) -> subprocess.Popen:
        """Start ``name`` again as it was started; its log goes on in the same file."""
        argv, options = self._how[name]
        return self.spawn(name, argv, append=True, **options)

    # ------------------------------------------------------------------ signals
    def send_signal(self, name: str, sig: int) -> bool:
        """``sig`` to the process group of ``name`` if it runs; True if sent."""
        proc = self.procs.get(name)
        return proc is not None and signal_group(proc, sig)

    def kill(self, name: str):
        """SIGKILL ``name`` (a fault: the process dies without cleaning up) and reap it."""
        if self.send_signal(name, signal.SIGKILL):
            self.procs[name].wait()

    def interrupt(self, name: str, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """``sig`` to ``name``; its exit code (TimeoutExpired after ``timeout`` s)."""
        self.send_signal(name, sig)
        return self.procs[name].wait(timeout=timeout)

    def stop(self, *stages, timeout: float | None = None) -> dict:
        """Stop the children, stage after stage: each stage is a name or a list of names,
        signalled together with ``stop_signal``, SIGKILLed ``timeout`` s later if they
        have not exited, and waited for before the next stage. No stages: every child,
        all at once. Names never started, or ended before, are passed over. Returns (and
        keeps in ``stopped``) how each child signalled ended: {name: {"exit_code",
        "after_s" from its stage's signal, "sigkilled"}}."""
        timeout = self.stop_timeout if timeout is None else timeout
        for stage in stages or (list(self.procs),):
            names = [n for n in ([stage] if isinstance(stage, str) else stage)
                     if n in self.procs]
            by_pid = {self.procs[n].pid: n for n in names}
            for end in stop_processes([self.procs[n] for n in names], timeout,
                                      self.stop_signal):
                self.stopped[by_pid[end.pop('pid')]] = end
        return self.stopped

    # ------------------------------------------------------------------ state
    def running(self, name: str) -> bool:
        proc = self.procs.get(name)
        return proc is not None and proc.poll() is None

    def exited(self) -> dict:
        """Names and exit codes of the children that have ended (-N: killed by signal N)."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def wait(self, name: str, timeout: float | None = None) -> int:
        """The exit code of ``name`` once it has ended (TimeoutExpired after ``timeout``)."""
        return self.procs[name].wait(timeout=timeout)

    def log(self, name: str) -> str:
        path = self.logs.get(name, self.log_dir / f'{name}.log')
        try:
            return path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def tail(self, name: str, lines: int = 15) -> str:
        """The last ``lines`` lines of the log of ``name``."""
        return '\n'.join(self.log(name).splitlines()[-lines:])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
