"""scripts/process_group.py: named children with their logs, stopped in order (SIGINT,
then SIGKILL after the deadline), dying with their parent, exit codes."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import process_group
from process_group import ProcessGroup

# A child that notes in a shared file when it gets SIGINT and when it exits (after
# ``delay`` s), and exits with ``code``; with ``ignore`` it ignores SIGINT.
CHILD = r'''
import signal, sys, time
name, path, delay, code, ignore = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == '1'
def note(what):
    with open(path, 'a') as f:
        f.write(f'{name} {what} {time.monotonic():.6f}\n')
def on_int(signum, frame):
    note('sigint')
    time.sleep(delay)
    note('exit')
    sys.exit(code)
signal.signal(signal.SIGINT, signal.SIG_IGN if ignore else on_int)
print(f'{name} up', flush=True)
note('up')
while True:
    time.sleep(0.05)
'''


def child(group: ProcessGroup, name: str, notes: Path, delay=0.0, code=0, ignore=False):
    return group.spawn(name, [sys.executable, '-c', CHILD, name, notes, delay, code,
                              int(ignore)])


def wait_up(notes: Path, names, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        text = notes.read_text() if notes.exists() else ''
        if all(f'{n} up' in text for n in names):
            return
        time.sleep(0.02)
    raise AssertionError(f'not up: {names}: {notes.read_text() if notes.exists() else ""}')


def events(notes: Path) -> list:
    """[(name, what, monotonic time)] in the order written."""
    return [(n, w, float(t)) for n, w, t in (ln.split() for ln in notes.read_text().splitlines())]


def test_stop_goes_stage_by_stage(tmp_path):
    notes = tmp_path / 'notes'
    group = ProcessGroup(tmp_path / 'logs')
    for name, delay in (('plant', 0.3), ('speed', 0.2), ('heading', 0.4), ('recorder', 0.0)):
        child(group, name, notes, delay)
    wait_up(notes, ['plant', 'speed', 'heading', 'recorder'])
    stopped = group.stop('plant', ['speed', 'heading'], 'recorder', 'never_started')
    assert sorted(stopped) == ['heading', 'plant', 'recorder', 'speed']
    assert not any(end['sigkilled'] for end in stopped.values())
    # after_s counts from the stage's signal: each child's own delay, give or take.
    assert stopped['plant']['after_s'] >= 0.3 and stopped['heading']['after_s'] >= 0.4
    ev = {(n, w): t for n, w, t in events(notes)}
    # Each stage is signalled only once the one before has exited; a stage together.
    assert ev['plant', 'exit'] < ev['speed', 'sigint'] and ev['plant', 'exit'] < ev['heading', 'sigint']
    assert abs(ev['speed', 'sigint'] - ev['heading', 'sigint']) < 0.15
    assert max(ev['speed', 'exit'], ev['heading', 'exit']) < ev['recorder', 'sigint']
    assert group.exited() == {'plant': 0, 'speed': 0, 'heading': 0, 'recorder': 0}
    assert group.log('plant') == 'plant up\n' and group.tail('recorder', 1) == 'recorder up'


def test_sigkill_after_the_deadline_and_exit_codes(tmp_path):
    notes = tmp_path / 'notes'
    group = ProcessGroup(tmp_path / 'logs')
    child(group, 'stubborn', notes, ignore=True)
    child(group, 'three', notes, code=3)
    child(group, 'victim', notes)
    wait_up(notes, ['stubborn', 'three', 'victim'])
    assert group.running('stubborn') and group.exited() == {}
    group.kill('victim')                             # a fault: SIGKILL, no clean-up
    assert group.exited() == {'victim': -signal.SIGKILL}
    assert group.interrupt('three', timeout=10) == 3
    t0 = time.monotonic()
    stopped = group.stop(timeout=0.5)
    assert 0.4 < time.monotonic() - t0 < 3.0
    assert group.exited() == {'stubborn': -signal.SIGKILL, 'three': 3,
                              'victim': -signal.SIGKILL}
    # Only the one still running was signalled, and it had to be SIGKILLed; the victim's
    # -9 (a fault before the stop) is not the stop's.
    assert list(stopped) == ['stubborn']
    assert stopped['stubborn']['sigkilled'] and stopped['stubborn']['exit_code'] == -9
    assert stopped['stubborn']['after_s'] >= 0.5
    assert ('stubborn', 'sigint') not in [(n, w) for n, w, _ in events(notes)]


def test_own_session_restart_appends_and_stderr_apart(tmp_path):
    group = ProcessGroup(tmp_path / 'logs', dict(os.environ, WHO='child'))
    code = 'import os, sys; print(os.environ["WHO"]); print("oops", file=sys.stderr)'
    proc = group.spawn('a', [sys.executable, '-c', code])
    assert group.wait('a', 20) == 0
    group.restart('a')
    assert group.wait('a', 20) == 0
    assert group.log('a').splitlines().count('child') == 2      # appended, stderr too
    assert group.log('a').count('oops') == 2
    group.spawn('b', [sys.executable, '-c', code], log=tmp_path / 'b.out',
                stderr_log=tmp_path / 'b.err', env=dict(os.environ, WHO='other'))
    assert group.wait('b', 20) == 0
    assert (tmp_path / 'b.out').read_text() == 'other\n'
    assert (tmp_path / 'b.err').read_text() == 'oops\n'
    sleeper = group.spawn('s', [sys.executable, '-c', 'import time; time.sleep(60)'])
    assert os.getsid(sleeper.pid) == sleeper.pid != os.getsid(0)   # its own session
    group.stop()
    assert proc.returncode == 0 and group.exited()['s'] == -signal.SIGINT


PARENT = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
from process_group import ProcessGroup
group = ProcessGroup(sys.argv[2])
p = group.spawn('orphan', [sys.executable, '-c', 'import time; time.sleep(120)'])
print(p.pid, flush=True)
time.sleep(120)
'''


def alive(pid: int) -> bool:
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except FileNotFoundError:
        return False
    return 'State:\tZ' not in status


def test_children_die_with_their_parent_even_on_sigkill(tmp_path):
    parent = subprocess.Popen([sys.executable, '-c', PARENT, str(process_group.SCRIPTS),
                               str(tmp_path)], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        pid = int(parent.stdout.readline())
        assert alive(pid)
        parent.kill()                           # SIGKILL: the parent cleans up nothing
        parent.wait()
        end = time.monotonic() + 10
        while alive(pid) and time.monotonic() < end:
            time.sleep(0.05)
        assert not alive(pid)
    finally:
        if parent.poll() is None:
            os.killpg(parent.pid, signal.SIGKILL)
            parent.wait()


def test_stop_processes_of_plain_popens(tmp_path):
    procs = [process_group.popen([sys.executable, '-c', 'import time; time.sleep(60)'],
                                 tmp_path / f'{i}.log') for i in range(2)]
    process_group.stop_processes(procs, timeout=5, sig=signal.SIGTERM)
    assert [p.returncode for p in procs] == [-signal.SIGTERM] * 2
