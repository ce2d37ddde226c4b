"""Network hosts for tests: Linux network namespaces on one bridge (a "switch"
namespace), addresses from 198.18.0.0/24 (RFC 2544, set aside for such tests). Each
host has only its loopback and one veth into the switch: no route leaves the
namespaces, so no packet reaches any address outside them.

    hosts = Hosts('t1', ['vehicle', 'station', 'outsider'])   # 198.18.0.1, .2, .3
    proc = hosts.popen('vehicle', [python, script, ...], env=..., log=path)
    hosts.link('station', up=False)            # ip link set ... down (the cable pulled)
    hosts.loss('vehicle', 20)                   # nftables numgen random drop, 20 %
    hosts.destroy()                             # kills every process in them

Needs root, iproute2 and, for ``loss``, nftables (``ensure_nftables`` installs the
Debian package when it is missing). ``unavailable()`` says why not, for a skip.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess

SUBNET = '198.18.0'


def _run(*argv, check=True):
    return subprocess.run(argv, check=check, capture_output=True, text=True, timeout=30)


def unavailable() -> str | None:
    """Why network namespaces cannot be used here, or None."""
    if os.geteuid() != 0:
        return 'network namespace tests need root (ip netns add)'
    if shutil.which('ip') is None:
        return 'iproute2 (ip) is not installed'
    probe = f'auvprobe{os.getpid()}'
    r = _run('ip', 'netns', 'add', probe, check=False)
    if r.returncode != 0:
        return f'ip netns add failed: {r.stderr.strip()}'
    _run('ip', 'netns', 'del', probe, check=False)
    return None


def ensure_nftables() -> str | None:
    """Install Debian's nftables if nft is missing; None when nft is there, else why not."""
    if shutil.which('nft'):
        return None
    r = subprocess.run(['apt-get', 'install', '-y', '-q', 'nftables'], capture_output=True,
                       text=True, timeout=300, env=dict(os.environ,
                                                        DEBIAN_FRONTEND='noninteractive'))
    if r.returncode != 0 or not shutil.which('nft'):
        return f'nftables is not installed and apt-get could not install it: {r.stderr[-300:]}'
    return None


class Hosts:
    def __init__(self, tag: str, names):
        self.tag = tag
        self.names = list(names)
        self.switch = f'{tag}sw'
        self.addr = {n: f'{SUBNET}.{i + 1}' for i, n in enumerate(self.names)}
        self.ns = {n: f'{tag}{n[:6]}' for n in self.names}
        self.procs = []
        try:
            self._create()
        except Exception:
            self.destroy()
            raise

    def _create(self):
        sw = self.switch
        _run('ip', 'netns', 'add', sw)
        _run('ip', '-n', sw, 'link', 'add', 'br0', 'type', 'bridge')
        _run('ip', '-n', sw, 'link', 'set', 'br0', 'up')
        for i, name in enumerate(self.names):
            ns = self.ns[name]
            _run('ip', 'netns', 'add', ns)
            host_if, sw_if = f'{self.tag}h{i}', f'{self.tag}s{i}'
            _run('ip', 'link', 'add', host_if, 'type', 'veth', 'peer', 'name', sw_if)
            _run('ip', 'link', 'set', host_if, 'netns', ns)
            _run('ip', 'link', 'set', sw_if, 'netns', sw)
            _run('ip', '-n', ns, 'link', 'set', host_if, 'name', 'eth0')
            _run('ip', '-n', ns, 'addr', 'add', f'{self.addr[name]}/24', 'dev', 'eth0')
            _run('ip', '-n', ns, 'link', 'set', 'eth0', 'up')
            _run('ip', '-n', ns, 'link', 'set', 'lo', 'up')
            _run('ip', '-n', sw, 'link', 'set', sw_if, 'master', 'br0')
            _run('ip', '-n', sw, 'link', 'set', sw_if, 'up')

    def popen(self, name: str, argv, env: dict, log) -> subprocess.Popen:
        """``argv`` on host ``name``, output appended to ``log`` (scripts/process_group.py:
        own session, dies with the test process)."""
        from process_group import popen
        proc = popen(['ip', 'netns', 'exec', self.ns[name], *argv], log, append=True, env=env)
        self.procs.append(proc)
        return proc

    def run(self, name: str, argv, env: dict, timeout: float = 60.0):
        return subprocess.run(['ip', 'netns', 'exec', self.ns[name], *argv], env=env,
                              capture_output=True, text=True, timeout=timeout)

    def link(self, name: str, up: bool):
        """Plug or pull the host's cable: its eth0 up or down."""
        _run('ip', '-n', self.ns[name], 'link', 'set', 'eth0', 'up' if up else 'down')

    def loss(self, name: str, percent: int):
        """Drop ``percent`` % of the host's packets on eth0, both directions, at random
        (nftables numgen); 0 removes the rule."""
        ns = self.ns[name]
        _run('ip', 'netns', 'exec', ns, 'nft', 'delete', 'table', 'inet', 'auvloss', check=False)
        if percent <= 0:
            return
        p = int(percent)
        rules = ('table inet auvloss {\n'
                 '  chain in {\n    type filter hook input priority 0; policy accept;\n'
                 f'    iifname "eth0" numgen random mod 100 < {p} drop\n  }}\n'
                 '  chain out {\n    type filter hook output priority 0; policy accept;\n'
                 f'    oifname "eth0" numgen random mod 100 < {p} drop\n  }}\n}}\n')
        subprocess.run(['ip', 'netns', 'exec', ns, 'nft', '-f', '-'], input=rules, text=True,
                       check=True, capture_output=True, timeout=30)

    def destroy(self):
        from ros_helpers import stop_processes
        stop_processes(self.procs)
        for ns in [*self.ns.values(), self.switch]:
            pids = _run('ip', 'netns', 'pids', ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _run('ip', 'netns', 'del', ns, check=False)
