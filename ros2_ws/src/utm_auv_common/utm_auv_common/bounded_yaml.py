"""Bounded YAML: every document a node accepts is limited in size, nesting and node
count before and while it is parsed, so that hostile text costs bounded time and memory
and can never reach Python's recursion limit. Plain Python (no rclpy), PyYAML's pure
Python SafeLoader rules.

Used for service requests (the plant's ``~/inject_fault``, ``run_mission.py``'s
``/auv/run_mission/inject_fault``) and for files named by parameters or on the command
line (mission files, the plant's ``environment_file`` and ``faults_file``). It lives in
utm_auv_common, which the simulator and the onboard packages both depend on.

Limits (``Limits``; a refusal names the limit):

    ==================  =======================  =====================
                        FILE_LIMITS (files)      REQUEST_LIMITS (one
                                                 service request)
    ==================  =======================  =====================
    size, UTF-8 bytes   1,000,000 (1 MB)         4096 (4 KiB)
    nesting, levels     32                       8
    nodes               20,000                   64
    aliases             100                      8
    ==================  =======================  =====================

* Size is checked before anything is parsed: files by ``os.stat`` and a read that stops
  at the limit + 1 byte, text by its length.
* Nesting is checked without recursion while the text is tokenised: the scanner refuses
  a flow collection (``[`` / ``{``) or a block indentation level beyond the limit the
  moment it is opened, and the composer counts the levels of nodes it builds. So the
  composer's recursion (about three Python frames per level) stays below 100 frames, and
  PyYAML's scanner, which re-examines every open flow level at every token (quadratic in
  the depth), only ever sees the limit's depth.
* Nodes are counted with aliases expanded: an alias counts as many nodes as the node it
  refers to ("billion laughs" documents are refused after the limit, not after
  expanding them); an alias to a node that contains it (a recursive document) is
  refused; merge keys (``<<``) are bounded by the alias limit.
* Base-60 integers (YAML 1.1 ``1:30:00``) longer than 64 characters are refused: their
  conversion is quadratic in the length. Decimal integers keep Python's own 4300 digit
  limit.

With these limits a request costs at most 10-20 ms of CPU to refuse or parse (a size
or nesting refusal well under 1 ms; the slowest is a dense flow sequence on one line,
where PyYAML scans up to 1024 characters ahead for a possible mapping key before it
yields the first node; a fault entry has about 15 nodes and 4 levels), and a 1 MB file
at most about a second (pure Python PyYAML on this 2-core VM;
``tests/test_hostile_input.py`` asserts the bounds).

Files must be regular files: a FIFO, device, socket, directory or a file of /proc or
/sys is refused with a clear error after ``os.stat``, before it is opened (a FIFO would
block ``open``, a device or a /proc file may never end); the file is then opened with
``O_NONBLOCK`` and checked again with ``os.fstat``, in case it was swapped in between.

Every problem raises ``DocumentError`` (a ValueError) with one line naming the source
(the file, or a label such as the service name) and what is wrong, e.g.
``~/inject_fault: request is larger than 4096 bytes (10000000 characters); refusing to
parse it`` or ``dive.yaml: nesting deeper than 32 levels (line 2); refusing to parse
it``.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml


@dataclass(frozen=True)
class Limits:
    """Largest document accepted: ``size`` UTF-8 bytes, ``depth`` levels of nesting,
    ``nodes`` YAML nodes (aliases expanded), ``aliases`` alias references."""

    size: int
    depth: int
    nodes: int
    aliases: int


FILE_LIMITS = Limits(size=1_000_000, depth=32, nodes=20_000, aliases=100)
REQUEST_LIMITS = Limits(size=4096, depth=8, nodes=64, aliases=8)
MAX_BASE60_CHARS = 64           # YAML 1.1 sexagesimal integers (quadratic to convert)


class DocumentError(ValueError):
    """A document that is refused; the message names the source and the problem."""


# --------------------------------------------------------------------------- files

def _pseudo_devices() -> frozenset:
    devices = set()
    for root in ('/proc', '/sys'):
        try:
            devices.add(os.stat(root).st_dev)
        except OSError:
            pass
    return frozenset(devices)


_PSEUDO_DEVICES = _pseudo_devices()


def _kind(mode: int) -> str | None:
    """What a non-regular file is, or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a named pipe (FIFO)'),
                       (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
                       (stat.S_ISSOCK, 'a socket')):
        if test(mode):
            return name
    return 'an unknown kind of file'


def _check_regular(st: os.stat_result, source: str) -> None:
    kind = _kind(st.st_mode)
    if kind is not None:
        raise DocumentError(f'{source}: is {kind}, not a regular file; refusing to read it')
    if st.st_dev in _PSEUDO_DEVICES:
        raise DocumentError(f'{source}: is a /proc or /sys file, not a regular file; '
                            'refusing to read it')


def read_text(path: str | Path, source: str | None = None, what: str = 'file',
              limits: Limits = FILE_LIMITS) -> str:
    """The UTF-8 text of a regular file of at most ``limits.size`` bytes.

    ``source`` names the file in messages (default: the path); ``what`` says what it is
    in the 'cannot read' message ('mission file', ...). Never blocks on a FIFO or device.
    """
    source = str(path) if source is None else source
    try:
        st = os.stat(path)
    except OSError as exc:
        raise DocumentError(f'{source}: cannot read {what} ({exc.strerror or exc})') from exc
    except ValueError as exc:                     # e.g. an embedded NUL character
        raise DocumentError(f'{source}: cannot read {what} ({exc})') from exc
    _check_regular(st, source)
    if st.st_size > limits.size:
        raise DocumentError(f'{source}: file is larger than {limits.size} bytes '
                            f'({st.st_size} bytes); refusing to parse it')
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_NOCTTY', 0) | getattr(os, 'O_CLOEXEC', 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise DocumentError(f'{source}: cannot read {what} ({exc.strerror or exc})') from exc
    try:
        _check_regular(os.fstat(fd), source)      # swapped for a FIFO since the stat?
        chunks, size = [], 0
        while size <= limits.size:
            chunk = os.read(fd, limits.size + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise DocumentError(f'{source}: cannot read {what} ({exc.strerror or exc})') from exc
    finally:
        os.close(fd)
    if size > limits.size:
        raise DocumentError(f'{source}: file is larger than {limits.size} bytes; '
                            'refusing to parse it')
    data = b''.join(chunks)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise DocumentError(f'{source}: not UTF-8 text ({exc.reason} at byte '
                            f'{exc.start})') from exc


def load_file(path: str | Path, source: str | None = None, what: str = 'file',
              limits: Limits = FILE_LIMITS) -> Any:
    """``read_text`` then ``parse``: the document of a regular YAML file."""
    source = str(path) if source is None else source
    return parse(read_text(path, source, what, limits), source, limits)


# --------------------------------------------------------------------------- parsing

def parse_request(text: Any, source: str, limits: Limits = REQUEST_LIMITS) -> Any:
    """A YAML document sent in a service request (a str), within REQUEST_LIMITS."""
    if not isinstance(text, str):
        raise DocumentError(f'{source}: must be YAML text, got {type(text).__name__}')
    if len(text) > limits.size:
        raise DocumentError(f'{source}: request is larger than {limits.size} bytes '
                            f'({len(text)} characters); refusing to parse it')
    return parse(text, source, limits, what='request')


def parse(text: str, source: str = '<string>', limits: Limits = FILE_LIMITS,
          what: str = 'text') -> Any:
    """The document in ``text`` (yaml.safe_load rules) within ``limits``; raises
    DocumentError naming ``source`` on any problem, never anything else."""
    size = len(text.encode('utf-8', 'surrogatepass')) if len(text) <= limits.size else None
    if size is None or size > limits.size:
        raise DocumentError(f'{source}: {what} is larger than {limits.size} bytes; '
                            'refusing to parse it')
    try:
        loader = _BoundedLoader(text, limits)     # the reader checks the characters here
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except _LimitExceeded as exc:
        raise DocumentError(f'{source}: {exc.text} (line {exc.line}); '
                            'refusing to parse it') from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        problem = ', '.join(part for part in (exc.context, exc.problem) if part)
        raise DocumentError(f'{source}: not valid YAML: {problem or exc}{where}') from exc
    except yaml.YAMLError as exc:                 # e.g. a control character
        raise DocumentError(f'{source}: not valid YAML: {" ".join(str(exc).split())}') from exc
    except (ValueError, OverflowError) as exc:   # e.g. a 5000-digit integer, 2001-02-30
        raise DocumentError(f'{source}: not valid YAML: a value cannot be read '
                            f'({" ".join(str(exc).split())})') from exc


class _LimitExceeded(Exception):
    def __init__(self, text: str, mark):
        super().__init__(text)
        self.text = text
        self.line = mark.line + 1 if mark is not None else 1


class _BoundedLoader(yaml.SafeLoader):
    """yaml.SafeLoader with the limits of the module docstring: nesting checked by the
    scanner (flow levels, block indentation levels) and by the composer (node levels),
    nodes counted with aliases expanded, aliases counted, recursive aliases refused."""

    def __init__(self, stream, limits: Limits):
        super().__init__(stream)
        self._limits = limits
        self._depth = 0
        self._nodes = 0                 # nodes composed so far, aliases expanded
        self._aliases = 0
        self._open = {}                 # anchor of a node being composed -> nodes before it
        self._weight = {}               # anchor of a composed node -> its nodes, expanded

    def _too_deep(self, mark):
        return _LimitExceeded(f'nesting deeper than {self._limits.depth} levels', mark)

    # Scanner: no recursion here; refuse a level beyond the limit as soon as it opens.
    def fetch_flow_collection_start(self, TokenClass):
        if self.flow_level >= self._limits.depth:
            raise self._too_deep(self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def add_indent(self, column):
        if self.indent < column and len(self.indents) >= self._limits.depth:
            raise self._too_deep(self.get_mark())
        return super().add_indent(column)

    # Composer (recursive, about three frames per level): levels, nodes and aliases.
    def _count(self, nodes: int, mark):
        self._nodes += nodes
        if self._nodes > self._limits.nodes:
            raise _LimitExceeded(f'more than {self._limits.nodes} YAML nodes (aliases '
                                 'expanded)', mark)

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > self._limits.aliases:
                raise _LimitExceeded(f'more than {self._limits.aliases} aliases',
                                     event.start_mark)
            if event.anchor in self._open:
                raise _LimitExceeded(f'alias *{event.anchor} refers to a node that '
                                     'contains it (a recursive document)', event.start_mark)
            if event.anchor in self._weight:      # else the composer says it is undefined
                self._count(self._weight[event.anchor], event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > self._limits.depth:
                raise self._too_deep(event.start_mark)
            anchor = getattr(event, 'anchor', None)
            if anchor is not None:
                self._open[anchor] = self._nodes
            self._count(1, event.start_mark)
            node = super().compose_node(parent, index)
            if anchor is not None:
                self._weight[anchor] = self._nodes - self._open.pop(anchor)
            return node
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node):
        value = node.value
        if isinstance(value, str) and ':' in value and len(value) > MAX_BASE60_CHARS:
            raise ValueError(f'base-60 integer longer than {MAX_BASE60_CHARS} characters')
        return super().construct_yaml_int(node)


_BoundedLoader.add_constructor('tag:yaml.org,2002:int', _BoundedLoader.construct_yaml_int)
