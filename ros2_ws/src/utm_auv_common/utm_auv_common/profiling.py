"""A process's own account of its run, asked for by the environment (no rclpy here).

With ``UTM_AUV_PROFILE=DIR`` the shared node runner (``node_runtime.run_node``) and the
recorder's main loop (``scripts/record_bag.py``) run inside :func:`profiled` and write,
at their stop, ``DIR/<name>-<pid>.json`` (schema ``utm_auv.process_profile``): wall-clock
times (unix s) of the process's start (the kernel's, 10 ms resolution), of the entry
(its imports done), past the start gate (``gate``, see node_runtime), of ``ready()``
(the node built, about to spin) and of the stop (the node's loop left), each with the CPU time of the whole process (every thread: the
middleware's too) and of its main thread (the Python side) so far.

With ``UTM_AUV_PROFILE_CPROFILE=1`` as well, the main thread runs under cProfile from
``ready()`` to the stop, timed on the main thread's CPU clock (``time.thread_time``: a
wait costs nothing, and another process that has the core meanwhile does not count), and
the statistics go to ``DIR/<name>-<pid>.pstats``. Without ``UTM_AUV_PROFILE`` nothing
happens. ``benchmarks/bench_instant.py`` reads both.
"""
from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

ENV_DIR = 'UTM_AUV_PROFILE'
ENV_CPROFILE = 'UTM_AUV_PROFILE_CPROFILE'
SCHEMA = 'utm_auv.process_profile'


def process_started_unix_s(pid: int | str = 'self') -> float | None:
    """Wall-clock time (unix s) the process started, from /proc (clock-tick resolution)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        ticks = int(fields[19])
        for line in Path('/proc/stat').read_text().splitlines():
            if line.startswith('btime '):
                return int(line.split()[1]) + ticks / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        pass
    return None


def _mark() -> dict:
    return {'unix_s': time.time(), 'cpu_s': time.process_time(),
            'main_thread_cpu_s': time.thread_time()}


class Profiled:
    """What :func:`profiled` yields: ``ready()`` marks the node built (and starts
    cProfile when asked for)."""

    def __init__(self, cprofile: bool = False, active: bool = True):
        self.active = active
        self.cprofile = cprofile
        self.marks = {'entered': _mark()} if active else {}
        self.prof = None

    def mark(self, name: str):
        """One more moment of the run (e.g. ``gate``: past run_mission's start gate)."""
        if self.active and name not in self.marks:
            self.marks[name] = _mark()

    def ready(self):
        if not self.active or 'ready' in self.marks:
            return
        self.marks['ready'] = _mark()
        if self.cprofile:
            import cProfile
            self.prof = cProfile.Profile(time.thread_time)
            self.prof.enable()

    def stop(self):
        if self.prof is not None:
            self.prof.disable()
        self.marks['stopped'] = _mark()


@contextlib.contextmanager
def profiled(name: str, environ=None):
    """Run the body as the process ``name`` (file name stem), accounted for and
    profiled when ``UTM_AUV_PROFILE`` asks for it (see the module docstring)."""
    environ = os.environ if environ is None else environ
    folder = environ.get(ENV_DIR)
    if not folder:
        yield Profiled(active=False)
        return
    mark = Profiled(cprofile=environ.get(ENV_CPROFILE, '') not in ('', '0'))
    try:
        yield mark
    finally:
        mark.stop()
        out = Path(folder)
        stem = f'{name}-{os.getpid()}'
        try:
            out.mkdir(parents=True, exist_ok=True)
            if mark.prof is not None:
                mark.prof.dump_stats(str(out / f'{stem}.pstats'))
            doc = {'schema': SCHEMA, 'name': name, 'pid': os.getpid(),
                   'started_unix_s': process_started_unix_s(), **mark.marks,
                   'cprofile': mark.prof is not None}
            tmp = out / f'.{stem}.json.tmp'
            tmp.write_text(json.dumps(doc, indent=2) + '\n')
            os.replace(tmp, out / f'{stem}.json')
        except OSError as exc:            # a profile is never worth a failed stop
            print(f'{name}: profile not written to {out}: {exc}', flush=True)
