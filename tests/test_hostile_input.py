"""Hostile input (issue 12, items 1, 2 and part of 8).

1. Bounded documents (utm_auv_common/bounded_yaml.py): every service request and file a
   node accepts is refused with one clear error when it is too large, too deep, has too
   many nodes or aliases, or is not a regular file, in bounded time and without ever
   reaching Python's recursion limit; the plant keeps its 10 Hz sensor period while a
   hostile client hammers its fault service.
2. Run-time parameters cannot blind the safety chain: every declared parameter of every
   node of a real-time graph is set to hostile values (NaN, +-inf, 0, negative, huge,
   wrong types, empty and very long strings, use_sim_time flipped); each is refused with
   a reason or accepted only in range, and afterwards a pressure dropout still makes
   the depth loop fly its safe output after input_timeout and the supervisor abort.
3. The smaller items: a FIFO or a process substitution as mission file, the exponent
   hint, an unknown parameter name in station.py.
"""
from __future__ import annotations

import inspect
import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time

import pytest
import yaml

from ros_helpers import NODE_KINDS, SCRIPTS, MissionRun, Probe, fresh_domain_id, ros_env, ros_name
from utm_auv_common import bounded_yaml
from utm_auv_common.bounded_yaml import FILE_LIMITS, REQUEST_LIMITS, DocumentError

BOMB = '[' * 1000 + ']' * 1000          # the 2 KB request that killed the plant
LAUGHS = ('{a: &a [x, x, x, x, x, x, x, x, x], b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a], '
          'c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b], '
          'd: [*c, *c, *c, *c, *c, *c, *c, *c, *c]}')          # 9**4 nodes from 168 bytes
FAULT = '{kind: sensor_dropout, sensor: pressure, duration_s: 5}'

# name: (request text, what the refusal says)
HOSTILE_REQUESTS = {
    'bracket bomb (2 KB)': (BOMB, 'nesting deeper than 8 levels'),
    'open brackets (4 KiB)': ('[' * 4096, 'nesting deeper than 8 levels'),
    'nested mappings': ('{a: ' * 1024, 'nesting deeper than 8 levels'),
    'block sequences on one line': ('- ' * 2048, 'nesting deeper than 8 levels'),
    'complex keys': ('? ' * 2048, 'nesting deeper than 8 levels'),
    'indented blocks': (''.join(' ' * i + '- \n' for i in range(30)),
                        'nesting deeper than 8 levels'),
    'dense flow sequence (4 KiB)': ('[' + '0,' * 2046 + ']', 'more than 64 YAML nodes'),
    'billion laughs': (LAUGHS, 'more than 64 YAML nodes (aliases expanded)'),
    'recursive alias': ('&a [*a]', 'refers to a node that contains it'),
    'recursive merge key': ('&a {<<: *a}', 'refers to a node that contains it'),
    'many aliases': ('[&a x, ' + '*a, ' * 20 + ']', 'more than 8 aliases'),
    'long base-60 integer': ('1' + ':1' * 2000, 'base-60 integer longer than 64 characters'),
    'plain string over 4 KiB': ('a' * 4097, 'larger than 4096 bytes'),
    '10 MB plain string': ('a' * 10_000_000, 'larger than 4096 bytes'),
    '10 MB flow sequence': ('[' + 'a,' * 5_000_000 + ']', 'larger than 4096 bytes'),
}


# ------------------------------------------------------------------ bounded documents
@pytest.mark.parametrize('text, why', HOSTILE_REQUESTS.values(), ids=HOSTILE_REQUESTS.keys())
def test_hostile_request_is_refused_in_milliseconds_naming_the_limit(text, why):
    import gc
    gc.collect()                         # not a collection of this test session's garbage
    gc.disable()
    try:
        started = time.thread_time()     # CPU time: what the executor thread would lose
        with pytest.raises(DocumentError) as info:
            bounded_yaml.parse_request(text, '~/inject_fault')
        elapsed = time.thread_time() - started
    finally:
        gc.enable()
    message = str(info.value)
    assert message.startswith('~/inject_fault: ') and why in message, message
    assert '\n' not in message and len(message) < 300
    # The slowest (the dense flow sequence) takes 10-18 ms of CPU on this VM, more when
    # both cores are busy; PyYAML alone: 0.37 s to 120 s.
    assert elapsed < 0.05, f'{elapsed * 1e3:.1f} ms'


def test_requests_within_the_limits_parse():
    assert (REQUEST_LIMITS.size, REQUEST_LIMITS.depth, REQUEST_LIMITS.nodes,
            REQUEST_LIMITS.aliases) == (4096, 8, 64, 8)
    assert (FILE_LIMITS.size, FILE_LIMITS.depth, FILE_LIMITS.nodes,
            FILE_LIMITS.aliases) == (1_000_000, 32, 20_000, 100)
    assert bounded_yaml.parse_request(FAULT, 'x') == {
        'kind': 'sensor_dropout', 'sensor': 'pressure', 'duration_s': 5}
    deepest = '[' * 7 + '1' + ']' * 7                  # 7 sequences + the scalar: 8
    value = bounded_yaml.parse_request(deepest, 'x')
    for _ in range(7):
        value = value[0]
    assert value == 1
    with pytest.raises(DocumentError, match='nesting deeper than 8 levels'):
        bounded_yaml.parse_request('[' + deepest + ']', 'x')
    assert bounded_yaml.parse_request('[&a x, *a, *a]', 'x') == ['x', 'x', 'x']
    assert len(bounded_yaml.parse_request('a' * 4096, 'x')) == 4096
    with pytest.raises(DocumentError, match='must be YAML text, got bytes'):
        bounded_yaml.parse_request(b'{}', 'x')


def test_file_limits_bound_the_parse_time_of_a_1_mb_document():
    """The slowest documents of at most 1 MB. A dense flow sequence (about 30 us per node
    in pure Python PyYAML) stops at the 20,000-node limit, so it costs what a document at
    the limit costs, not 25 times that; a plain scalar costs about 0.4 us per byte, so
    1 MB costs about ten times 100 kB. Ratios of CPU times of one run (a loaded machine
    stretches both sides), and an absolute bound that a parse without the limits breaks."""
    def cpu(text):
        started = time.thread_time()
        try:
            value = bounded_yaml.parse(text, 'big.yaml', FILE_LIMITS)
        except DocumentError as e:
            value = e
        return time.thread_time() - started, value

    at_limit, value = cpu('[' + '0,' * (FILE_LIMITS.nodes - 2) + ']')
    assert isinstance(value, list), value
    tenth = cpu('x: 1' + ':1' * 40_000)[0]                # per byte: a tenth of the size
    for text, why, bound in (
            ('[' + '0,' * 499_000 + ']', f'more than {FILE_LIMITS.nodes} YAML nodes',
             3.0 * at_limit),
            ('[' * 999_000, 'nesting deeper than 32 levels', 3.0 * at_limit),
            ('x: 1' + ':1' * 400_000, 'base-60 integer longer than 64', 15.0 * tenth)):
        spent, error = cpu(text)
        assert isinstance(error, DocumentError) and why in str(error), error
        assert spent < bound + 0.05 and spent < 5.0, (why, spent, bound)
    spent, value = cpu('a' * 999_000)
    assert value == 'a' * 999_000
    small = cpu('a' * 99_900)[0]
    assert spent < 15.0 * small + 0.05 and spent < 5.0, (spent, small)
    with pytest.raises(DocumentError, match=r'big.yaml: text is larger than 1000000 bytes'):
        bounded_yaml.parse('a' * 1_000_001, 'big.yaml', FILE_LIMITS)


def test_nesting_is_refused_far_from_the_recursion_limit():
    """The deepest accepted documents parse, and the hostile ones are refused, with only
    150 Python frames to spare above this test's own stack."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(len(inspect.stack(0)) + 150)
    try:
        flow = bounded_yaml.parse('[' * 31 + '1' + ']' * 31, 'f.yaml', FILE_LIMITS)
        block = bounded_yaml.parse(''.join(' ' * i + 'a:\n' for i in range(30)) + ' ' * 30
                                   + 'a: 1\n', 'f.yaml', FILE_LIMITS)   # 31 mappings
        for text in ('[' * 10_000, '[' * 32 + '1' + ']' * 32, '- ' * 5000, '{a: ' * 5000,
                     ''.join(' ' * i + 'a:\n' for i in range(40))):
            with pytest.raises(DocumentError, match='nesting deeper than 32 levels'):
                bounded_yaml.parse(text, 'f.yaml', FILE_LIMITS)
    finally:
        sys.setrecursionlimit(old)
    for _ in range(31):
        flow = flow[0]
    for _ in range(30):
        block = block['a']
    assert flow == 1 and block == {'a': 1}


# --------------------------------------------------------------------------- files
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / 'mission.yaml'
    os.mkfifo(path)
    yield path
    try:        # a reader blocked in open() would be released by this writer
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
    except OSError:
        pass


def within(seconds: float, fn):
    """fn() in a thread: its result or exception, failing if it blocks for ``seconds``."""
    out = {}

    def run():
        try:
            out['value'] = fn()
        except BaseException as exc:        # noqa: BLE001 - handed to the test
            out['error'] = exc
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f'blocked for more than {seconds} s'
    return out


def not_regular_files(tmp_path, fifo):
    """(path, what the refusal says) of files that are not regular files."""
    read_end, write_end = os.pipe()          # what bash's <(cat f) gives: /dev/fd/N
    os.write(write_end, b'name: x\n')
    directory = tmp_path / 'folder'
    directory.mkdir()
    return [(fifo, 'is a named pipe (FIFO), not a regular file'),
            (f'/dev/fd/{read_end}', 'is a named pipe (FIFO), not a regular file'),
            ('/dev/zero', 'is a character device, not a regular file'),
            ('/dev/null', 'is a character device, not a regular file'),
            ('/proc/self/status', 'is a /proc or /sys file, not a regular file'),
            (directory, 'is a directory, not a regular file')], (read_end, write_end)


def test_files_that_are_not_regular_are_refused_without_blocking(tmp_path, fifo):
    from utm_auv_control.mission import MissionError, load_mission
    from utm_auv_sim.plant_node import load_environment, load_faults
    cases, fds = not_regular_files(tmp_path, fifo)
    try:
        for path, why in cases:
            out = within(2.0, lambda: load_mission(path))
            assert isinstance(out.get('error'), MissionError), out
            assert str(out['error']) == f'{path}: {why}; refusing to read it'
            for load, parameter in ((load_environment, 'environment_file'),
                                    (load_faults, 'faults_file')):
                out = within(2.0, lambda: load(str(path)))
                assert isinstance(out.get('error'), ValueError), out
                assert str(out['error']).startswith(f'{parameter} {path}: {why}'), out
    finally:
        for fd in fds:
            os.close(fd)


def test_file_larger_than_the_limit_is_refused_before_it_is_read(tmp_path):
    from utm_auv_control.mission import MissionError, load_mission
    from utm_auv_sim.plant_node import load_environment
    sparse = tmp_path / 'huge.yaml'
    with open(sparse, 'wb') as f:
        f.truncate(10 ** 9)                   # 1 GB of holes: reading it would take long
    started = time.thread_time()
    with pytest.raises(MissionError, match=r'huge.yaml: file is larger than 1000000 bytes '
                                           r'\(1000000000 bytes\); refusing to parse it'):
        load_mission(sparse)
    with pytest.raises(ValueError, match='environment_file .*huge.yaml: file is larger'):
        load_environment(str(sparse))
    assert time.thread_time() - started < 0.05
    missing = tmp_path / 'missing.yaml'
    with pytest.raises(ValueError, match=r'faults_file .*missing.yaml: cannot read faults '
                                         r'file \(No such file or directory\)'):
        from utm_auv_sim.plant_node import load_faults
        load_faults(str(missing))


def test_environment_and_faults_files_are_bounded_like_mission_files(tmp_path):
    from utm_auv_sim.plant_node import load_environment, load_faults
    deep = tmp_path / 'deep.yaml'
    deep.write_text('sensor_errors: ' + '[' * 100 + ']' * 100 + '\n')
    with pytest.raises(ValueError, match=r'environment_file .*deep.yaml: nesting deeper '
                                         r'than 32 levels \(line 1\)'):
        load_environment(str(deep))
    laughs = tmp_path / 'laughs.yaml'
    laughs.write_text('faults: ' + LAUGHS.replace('d: [', 'd: &d [') + '\nx: [' +
                      ', '.join(['*d'] * 90) + ']\n')
    with pytest.raises(ValueError, match=r'faults_file .*laughs.yaml: more than 20000 YAML '
                                         r'nodes \(aliases expanded\)'):
        load_faults(str(laughs))
    good = tmp_path / 'faults.yaml'
    good.write_text(f'faults:\n  - {FAULT[:-1]}, at_s: 3}}\n')
    (fault,) = load_faults(str(good))
    assert (fault.kind, fault.target, fault.start, fault.duration) == (
        'sensor_dropout', 'pressure', 3.0, 5.0)


# -------------------------------------------------------------------- exponent hint
def test_the_exponent_hint_gives_a_spelling_yaml_reads_as_a_number():
    from utm_auv_control.mission import MissionError, parse_mission_text
    from utm_auv_sim.faults import FaultError, parse_fault
    # PyYAML (YAML 1.1) needs a dot and a signed exponent for a float.
    assert [yaml.safe_load(t) for t in ('1e3', '1e+3', '1.0e3', '1.0e+3')] == [
        '1e3', '1e+3', '1.0e3', 1000.0]
    leg = ('name: m\nlegs:\n  - {{name: a, speed: {{m_s: 1}}, heading: {{deg: 0}}, '
           'depth: {{m: 5}}, end: {{duration_s: {}}}}}\n')
    for text in ('1e3', '1.0e3', '1e+3'):
        with pytest.raises(MissionError) as info:
            parse_mission_text(leg.format(text), 'm.yaml')
        assert str(info.value).endswith(
            f"end.duration_s: must be a number, got '{text}' (a string: YAML reads a "
            'number with an exponent as text unless it has a dot and a signed exponent; '
            'write 1.0e+3, not 1e3 or 1.0e3)')
    assert parse_mission_text(leg.format('1.0e+3'), 'm.yaml').legs[0].end.duration == 1000.0
    with pytest.raises(FaultError, match=r"at_s: must be a number, got '1e2' \(a string: "
                                         r'.*write 1\.0e\+3'):
        parse_fault(yaml.safe_load('{kind: sensor_dropout, sensor: dvl, at_s: 1e2}'))
    # A quoted string that already has the float spelling gets no misleading hint.
    with pytest.raises(MissionError) as info:
        parse_mission_text(leg.format("'1.0e+3'"), 'm.yaml')
    assert str(info.value).endswith("got '1.0e+3'")


# ---------------------------------------------------------- processes: files, pipes
def test_nodes_given_a_fifo_exit_at_once_naming_it(procs, fifo):
    procs.start('mission', 'mission.py', '--ros-args', '-p', f'mission_file:={fifo}')
    procs.start('plant', 'plant.py', '--ros-args', '-p', 'environment_file:=ideal',
                '-p', f'faults_file:={fifo}')
    assert procs.wait('mission', 30) == 2
    assert procs.wait('plant', 30) == 2
    assert f'{fifo}: is a named pipe (FIFO), not a regular file' in procs.log('mission')
    assert (f'plant: error: faults_file {fifo}: is a named pipe (FIFO), not a regular file'
            in procs.log('plant'))


def test_run_mission_refuses_a_pipe_or_fifo_before_starting_any_process(tmp_path, fifo):
    read_end, write_end = os.pipe()
    os.write(write_end, b'name: x\n')
    os.close(write_end)
    domain = fresh_domain_id()
    try:
        for mission in (f'/dev/fd/{read_end}', str(fifo)):
            out = tmp_path / 'out'
            started = time.monotonic()
            r = subprocess.run([sys.executable, str(SCRIPTS / 'run_mission.py'), '--mission',
                                mission, '--output', str(out), '--domain-id', str(domain)],
                               env=ros_env(domain), capture_output=True, text=True,
                               timeout=60, pass_fds=(read_end,))
            assert r.returncode == 2, r.stdout + r.stderr
            assert r.stderr.strip().splitlines() == [
                f'run_mission: {mission}: is a named pipe (FIFO), not a regular file; '
                'refusing to read it (the mission node and the plant read it too: give a '
                'regular file)'], r.stderr
            assert r.stdout == '' and not out.exists()       # nothing was started
            assert time.monotonic() - started < 30
    finally:
        os.close(read_end)


# ---------------------------------------------------- the plant's fault service
def call(probe, client, request, timeout=30.0):
    future = client.call_async(request)
    assert probe.spin_for(timeout, until=future.done), 'no answer'
    return future.result()


def test_plant_refuses_hostile_fault_requests_and_keeps_its_10_hz_sensor_period(procs):
    """A real-time plant; the compass publication times (DDS source timestamps) while
    idle, while every hostile request is sent once (the 10 MB ones of the issue
    included) and while a client hammers the service with the bounded-size ones back to
    back. Every request gets a refusal naming the limit; the compass keeps its idle median
    period and no sample is late by more than a period plus a VM stall (a 10 MB request
    still costs its transfer: reported)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from utm_auv_msgs.msg import CompassHeading
    from utm_auv_msgs.srv import InjectFault
    procs.start('plant', 'plant.py', '--ros-args', '-r', '__ns:=/auv',
                '-p', 'environment_file:=ideal')
    with Probe(procs.domain_id) as probe:
        sent = []
        probe.node.create_subscription(
            CompassHeading, '/auv/sensors/compass',
            lambda m, info: sent.append(info['source_timestamp'] * 1e-9),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        client = probe.node.create_client(InjectFault, '/auv/plant/inject_fault')
        assert client.wait_for_service(timeout_sec=30.0)
        assert probe.spin_for(30.0, until=lambda: len(sent) >= 5), 'no compass samples'

        def gaps(t0, t1):
            """Samples in [t0, t1] and the largest gap covering that window (the
            samples just before and after it included: a short window may hold one)."""
            ordered = sorted(sent)
            inside = [t for t in ordered if t0 <= t <= t1]
            times = [t for t in ordered if t < t0][-1:] + inside + \
                [t for t in ordered if t > t1][:1]
            steps = [b - a for a, b in zip(times, times[1:])]
            return len(inside), max(steps), statistics.median(steps)

        t0 = time.time()
        probe.spin_for(3.0)
        t1 = time.time()
        answers = {}
        for name, (text, why) in HOSTILE_REQUESTS.items():
            started = time.monotonic()
            r = call(probe, client, InjectFault.Request(fault=text))
            answers[name] = time.monotonic() - started
            assert not r.success and r.message.startswith('~/inject_fault: ') \
                and why in r.message, (name, r.message)
        t2, n = time.time(), 0
        bounded = [t for t, _ in HOSTILE_REQUESTS.values() if len(t) <= 5000]
        while time.time() - t2 < 6.0:
            r = call(probe, client, InjectFault.Request(fault=bounded[n % len(bounded)]))
            assert not r.success and r.message
            n += 1
        t3 = time.time()
        probe.spin_for(0.5)
        ok = call(probe, client, InjectFault.Request(fault=FAULT))
    (quiet_n, quiet, quiet_p50), (_, each, _), (hammer_n, hammer, hammer_p50) = \
        gaps(t0, t1), gaps(t1, t2), gaps(t2, t3)
    print(f'\ncompass max gap: idle {quiet * 1e3:.0f} ms ({quiet_n} samples); each hostile '
          f'request once {each * 1e3:.0f} ms (10 MB answered in '
          f"{answers['10 MB plain string'] * 1e3:.0f} ms); {n} bounded hostile requests in "
          f'{t3 - t2:.1f} s ({n / (t3 - t2):.0f}/s) {hammer * 1e3:.0f} ms ({hammer_n} '
          f'samples); median gap idle {quiet_p50 * 1e3:.0f} ms, hammered '
          f'{hammer_p50 * 1e3:.0f} ms; load average {os.getloadavg()[0]:.1f}')
    assert ok.success and 'pressure' in ok.message, ok.message
    assert procs.procs['plant'].poll() is None, procs.log('plant')
    assert n >= 100
    assert max(answers.values()) < 2.0, answers
    assert each < 0.5
    # The 10 Hz period kept while hammered: every sample there, the median gap the idle
    # one within 10 ms, and no sample late by more than a period plus one VM stall (the
    # machine stalls 10-90 ms now and then, so a single gap is not compared with the idle
    # plant's longest one: CI once saw 211 ms against an idle 105 ms on a loaded machine).
    assert hammer_n >= 10 * (t3 - t2) - 2
    assert abs(hammer_p50 - quiet_p50) <= 0.010, (hammer_p50, quiet_p50)
    assert hammer <= 0.3, (hammer, quiet)


# ---------------------------------------- run-time parameters, the safety chain
NODES = ('plant', 'speed_controller', 'heading_controller', 'depth_controller', 'mission')
CRUISE = """\
name: cruise
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 300}}
"""


def hostile_values():
    """(ParameterType, value) for every parameter type: NaN, +-inf, 0, negative, huge,
    the bools (a flip of each), empty and very long strings, arrays, NOT_SET."""
    from rcl_interfaces.msg import ParameterType as T
    nan, inf = math.nan, math.inf
    return ([(T.PARAMETER_DOUBLE, v) for v in (nan, inf, -inf, 0.0, -0.0, -1.0, 1e300,
                                               -1e300, 5e-324)]
            + [(T.PARAMETER_INTEGER, v) for v in (0, -1, 2 ** 63 - 1, -2 ** 63)]
            + [(T.PARAMETER_BOOL, True), (T.PARAMETER_BOOL, False),
               (T.PARAMETER_STRING, ''), (T.PARAMETER_STRING, 'x' * 65536),
               (T.PARAMETER_BYTE_ARRAY, [b'\x00', b'\xff']),
               (T.PARAMETER_BOOL_ARRAY, [True]), (T.PARAMETER_INTEGER_ARRAY, []),
               (T.PARAMETER_DOUBLE_ARRAY, [nan, inf]), (T.PARAMETER_STRING_ARRAY, ['']),
               (T.PARAMETER_NOT_SET, None)])


_FIELD = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
          5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
          8: 'double_array_value', 9: 'string_array_value'}


def parameter_value(kind, value):
    from rcl_interfaces.msg import ParameterValue
    pv = ParameterValue(type=kind)
    if kind in _FIELD:
        setattr(pv, _FIELD[kind], value)
    return pv


def must_be_refused(descriptor, current, kind, value) -> bool:
    """What no node may accept: a read-only parameter, another type, a number that is not
    finite or outside the declared range, a change of a parameter fixed at start."""
    from utm_auv_control.parameters import FIXED_AT_START
    if descriptor.read_only or kind != descriptor.type:
        return True
    if kind == 3:
        if not math.isfinite(value):
            return True
        if any(not r.from_value <= value <= r.to_value
               for r in descriptor.floating_point_range):
            return True
    if kind == 2 and any(not r.from_value <= value <= r.to_value
                         for r in descriptor.integer_range):
        return True
    return descriptor.name in FIXED_AT_START and value != getattr(current, _FIELD[kind])


def sweep(probe, node):
    """Every hostile value to every parameter of ``node`` (one SetParameters request per
    value, all parameters in it); an accepted value is checked and set back at once.
    Returns the counts and the use_sim_time answers."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import (DescribeParameters, GetParameters, ListParameters,
                                    SetParameters)
    clients = {name: probe.node.create_client(srv, f'/auv/{node}/{name}') for name, srv in (
        ('list_parameters', ListParameters), ('describe_parameters', DescribeParameters),
        ('get_parameters', GetParameters), ('set_parameters', SetParameters))}
    for c in clients.values():
        assert c.wait_for_service(timeout_sec=30.0), node
    names = list(call(probe, clients['list_parameters'], ListParameters.Request()).result.names)
    assert 'use_sim_time' in names
    descriptors = call(probe, clients['describe_parameters'],
                       DescribeParameters.Request(names=names)).descriptors
    before = call(probe, clients['get_parameters'], GetParameters.Request(names=names)).values
    assert len(descriptors) == len(before) == len(names)
    counts = {'sets': 0, 'refused': 0, 'must_refuse': 0, 'accepted': 0}
    use_sim_time = []
    for kind, value in hostile_values():
        pv = parameter_value(kind, value)
        results = call(probe, clients['set_parameters'], SetParameters.Request(
            parameters=[Parameter(name=n, value=pv) for n in names])).results
        assert len(results) == len(names)
        restore = []
        for name, d, old, r in zip(names, descriptors, before, results):
            counts['sets'] += 1
            refuse = must_be_refused(d, old, kind, value)
            counts['must_refuse'] += refuse
            if name == 'use_sim_time' and kind == 1 and value != old.bool_value:
                use_sim_time.append(r)
            if r.successful:
                assert not refuse, (node, name, kind, value)
                counts['accepted'] += 1
                restore.append(Parameter(name=name, value=old))
                continue
            counts['refused'] += 1
            assert r.reason, (node, name, value)
            assert (name in r.reason or r.reason.startswith('Wrong parameter type')
                    or r.reason == 'Static parameter cannot be undeclared'), r.reason
        if restore:
            back = call(probe, clients['set_parameters'],
                        SetParameters.Request(parameters=restore)).results
            assert all(r.successful for r in back), (node, back)
    after = call(probe, clients['get_parameters'], GetParameters.Request(names=names)).values
    assert list(after) == list(before), node          # the sweep left nothing behind
    return counts, use_sim_time


def test_parameter_sweep_cannot_blind_the_safety_chain(tmp_path):
    """run_mission.py --real-time: sweep every parameter of every node with hostile
    values, send the bombs to run_mission's fault service, then drop the pressure
    sensor for 8 s: the depth loop flies its safe output after input_timeout, keeps its
    periodic diagnostics, and the supervisor aborts after max_sensor_age."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure
    from utm_auv_msgs.msg import FinCommand, MissionStatus
    from utm_auv_msgs.srv import InjectFault
    mission = tmp_path / 'cruise.yaml'
    mission.write_text(CRUISE)
    domain = fresh_domain_id()
    proc = MissionRun(tmp_path / 'out', domain, '--mission', str(mission), '--real-time',
                      '--no-bag', '--no-figures', '--after-abort', '60')
    started = time.monotonic()
    try:
        with Probe(domain) as probe:
            latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            probe.subscribe(MissionStatus, '/auv/mission/status', latched)
            probe.subscribe(FluidPressure, '/auv/sensors/pressure')
            probe.subscribe(FinCommand, '/auv/cmd/stern_plane')
            probe.subscribe(DiagnosticArray, '/diagnostics')
            status = probe.received['/auv/mission/status']
            assert probe.spin_for(60.0, until=lambda: status and status[-1].mission_time > 1.0
                                  and status[-1].state_name == 'running'), 'no mission'
            # run_mission's own fault service: the bombs are refused, it stays up.
            kills = probe.node.create_client(InjectFault, '/auv/run_mission/inject_fault')
            assert kills.wait_for_service(timeout_sec=20.0)
            for text, why in (HOSTILE_REQUESTS['bracket bomb (2 KB)'],
                              HOSTILE_REQUESTS['10 MB flow sequence'],
                              HOSTILE_REQUESTS['billion laughs']):
                r = call(probe, kills, InjectFault.Request(fault=text))
                assert not r.success and why in r.message, r.message
            assert proc.poll() is None
            t_sweep = time.monotonic()
            totals = {}
            for node in NODES:
                counts, use_sim_time = sweep(probe, node)
                totals[node] = counts
                assert len(use_sim_time) == 1, node
                assert not use_sim_time[0].successful
                assert 'use_sim_time cannot change at run time' in use_sim_time[0].reason
                assert counts['refused'] >= counts['must_refuse'] > 0
            sweep_s = time.monotonic() - t_sweep
            assert status[-1].state_name == 'running', status[-1].message
            # The safety chain after the sweep: pressure lost for 8 s.
            plant = probe.node.create_client(InjectFault, '/auv/plant/inject_fault')
            assert plant.wait_for_service(timeout_sec=20.0)
            r = call(probe, plant, InjectFault.Request(
                fault='{kind: sensor_dropout, sensor: pressure, duration_s: 8}'))
            assert r.success, r.message
            t_inject = time.time()
            probe.spin_for(9.5)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        out = proc.finish(30)
    elapsed = time.monotonic() - started

    def stamp(m):
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
    pressure = [stamp(m) for m in probe.received['/auv/sensors/pressure']]
    last = max(t for t in pressure if t <= t_inject + 0.2)     # the last before the gap
    assert not [t for t in pressure if last < t < last + 7.5], 'pressure did not drop out'
    depth_diag = [(stamp(a), s) for a in probe.received['/diagnostics'] for s in a.status
                  if s.name.endswith('depth_controller: depth loop')]
    trips = [t for t, s in depth_diag if s.level == b'\x02'
             and 'stale input: pressure' in s.message and t > last]
    assert trips, out
    detection = trips[0] - last
    safe = [m.angle for m in probe.received['/auv/cmd/stern_plane']
            if trips[0] + 0.05 < stamp(m) < last + 7.5]
    periodic = [t for t, _ in depth_diag if last + 1.5 <= t <= last + 7.5]
    aborted = [m for m in status if m.state_name == 'aborted']
    print(f'\nsweep of {sum(c["sets"] for c in totals.values())} hostile sets in '
          f'{sweep_s:.1f} s: ' + ', '.join(f'{n} {c["refused"]}/{c["sets"]} refused '
                                           f'({c["must_refuse"]} had to be)'
                                           for n, c in totals.items())
          + f'; depth loop safe output {detection:.2f} s after the last pressure sample, '
          f'{len(safe)} safe commands, {len(periodic)} diagnostics in 6 s; abort '
          f'{stamp(aborted[0]) - last if aborted else math.nan:.2f} s after; '
          f'test {elapsed:.0f} s')
    assert 1.0 <= detection <= 1.5, detection           # input_timeout 1 s
    assert len(safe) >= 40 and all(a == pytest.approx(math.radians(-5.0)) for a in safe)
    assert len(periodic) >= 5                            # diagnostics_period 1 s
    assert aborted and 'no valid pressure sample' in aborted[0].message, out
    assert 2.0 <= stamp(aborted[0]) - last <= 2.5       # max_sensor_age 2 s
    assert elapsed < 120


# ------------------------------------------------------------------ station.py set
def test_station_names_an_unknown_parameter_and_sends_the_declared_type(procs):
    procs.start('heading', 'heading_controller.py', '--ros-args', '-r', '__ns:=/auv')

    def station(*args):
        return subprocess.run([sys.executable, str(SCRIPTS / 'station.py'), '--timeout', '20',
                               *args], env=procs.env, capture_output=True, text=True,
                              timeout=90)
    unknown = station('set', 'heading', 'kpp', '1.0')
    assert unknown.returncode == 2, unknown.stderr
    line, = unknown.stderr.strip().splitlines()
    assert line.startswith("set: /auv/heading_controller has no parameter 'kpp' (its "
                           'parameters: ') and ' kp_rad_per_rad, ' in line \
        and 'use_sim_time' in line
    assert 'undeclared' not in line
    bare = station('set', 'heading', 'kp', '2.0')           # the name without its unit
    assert bare.returncode == 2 and "no parameter 'kp' " in bare.stderr, bare.stderr
    word = station('set', 'heading', 'kp_rad_per_rad', 'fast')
    assert (word.returncode, word.stderr.strip()) == (
        2, "set: heading kp_rad_per_rad must be a number, got 'fast'")
    whole = station('set', 'heading', 'kp_rad_per_rad', '2')           # an int for a double
    assert (whole.returncode, whole.stdout.strip()) == (0, 'set heading kp_rad_per_rad = 2.0: ok')
    flip = station('set', 'heading', 'use_sim_time', 'true')
    assert flip.returncode == 1 and 'use_sim_time cannot change at run time' in flip.stdout
    got = station('get', 'heading', 'kp_rad_per_rad')
    assert (got.returncode, got.stdout.strip()) == (0, 'heading kp_rad_per_rad = 2.0')
    namespace = station('get', 'heading', 'topic_namespace')     # a string parameter
    assert (namespace.returncode, namespace.stdout) == (0, 'heading topic_namespace = \n')


# ------------------------------------- parameter cross-checks, at start and on set
def test_parameter_checks_beyond_one_value():
    from utm_auv_control.parameters import (fixed_at_start, safe_output_direction,
                                            watchdog_timing)
    assert fixed_at_start('use_sim_time', False, False) is None
    assert fixed_at_start('use_sim_time', True, False) == (
        'parameter use_sim_time cannot change at run time (it is False): the node clock '
        '(wall time, or /clock in the sim modes) is chosen at start-up; switching it would '
        'stop the watchdogs and diagnostics; restart the node with -p use_sim_time:=... '
        'instead')
    assert fixed_at_start('kp', 2.0, 1.5) is None
    assert watchdog_timing(0.1, 1.0) is None and watchdog_timing(0.5, 1.0) is None
    assert watchdog_timing(0.6, 1.0).startswith(
        'control_period_s 0.6 must be at most half of input_timeout_s 1.0')
    assert safe_output_direction('depth', -0.1) is None
    assert safe_output_direction('depth', 0.0) is None
    assert 'would dive' in safe_output_direction('depth', 5e-324)
    assert 'would drive astern' in safe_output_direction('speed', -1.0)
    assert safe_output_direction('heading', -0.3) is None


@pytest.fixture(scope='module')
def context():
    import rclpy
    saved = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID',)}
    domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def build(context, module, cls, **parameters):
    import importlib
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    node_cls = getattr(importlib.import_module(f'utm_auv_control.{module}'), cls)
    node = node_cls(context=context, parameter_overrides=[     # core names, given by ROS name
        Parameter(ros_name(NODE_KINDS[cls], k), value=v) for k, v in parameters.items()])
    node.get_logger().set_level(LoggingSeverity.FATAL)
    return node


@pytest.mark.parametrize('module, cls, parameters, why', [
    ('depth_node', 'DepthNode', {'safe_output': 0.1}, 'would dive while the depth inputs'),
    ('speed_node', 'SpeedNode', {'safe_output': -10.0}, 'would drive astern'),
    ('heading_node', 'HeadingNode', {'control_period': 0.6},
     'control_period_s 0.6 must be at most half of input_timeout_s 1.0'),
    ('depth_node', 'DepthNode', {'input_timeout': 0.15},
     'control_period_s 0.1 must be at most half of input_timeout_s 0.15'),
    ('heading_node', 'HeadingNode', {'kp': 'fast'},
     "parameter kp_rad_per_rad: must be a number, got 'fast'"),
    ('mission_node', 'MissionNode', {'max_depth': math.nan},
     'parameter max_depth_m: must be finite, got nan'),
    ('mission_node', 'MissionNode', {'water_density': 0.0},
     'parameter water_density_kg_m3 = 0.0 kg/m^3 is out of range [990, 1050] kg/m^3'),
    ('mission_node', 'MissionNode', {'check_period': 1.5},
     'check_period_s 1.5 must be at most half of max_sensor_age_s 2.0'),
    ('mission_node', 'MissionNode', {'max_depth': 50},
     "expecting type 'DOUBLE': max_depth_m (write it with a decimal point, e.g. 2.0)"),
])
def test_start_up_values_that_would_blind_a_safety_check_stop_the_node(context, module, cls,
                                                                       parameters, why):
    with pytest.raises(ValueError) as info:
        build(context, module, cls, **parameters)
    assert why in str(info.value), str(info.value)


def test_run_time_sets_are_cross_checked_and_fixed_parameters_refused(context):
    from rclpy.parameter import Parameter
    node = build(context, 'depth_node', 'DepthNode')
    try:
        def refused(*params):
            result = node.set_parameters_atomically([     # core names, set by ROS name
                Parameter(ros_name('depth', n), value=v) for n, v in params])
            return None if result.successful else result.reason
        assert 'would dive' in refused(('safe_output', 0.05))
        assert 'must be at most half of input_timeout_s' in refused(('control_period', 0.6))
        assert 'must be at most half of input_timeout_s 0.15' in refused(('input_timeout', 0.15))
        # Together they are consistent: accepted, and the watchdog uses the new timeout.
        assert refused(('control_period', 0.05), ('input_timeout', 0.15)) is None
        assert node.runtime.guard.watchdog.timeouts['pressure'] == 0.15
        for name, value in (('lockstep', True), ('best_effort_inputs', True),
                            ('use_sim_time', True)):
            assert refused((name, value)).startswith(
                f'parameter {name} cannot change at run time (it is False)')
        assert refused(('use_sim_time', False)) is None           # no change: harmless
        assert refused(('sync_slop', 0.05)) is None                # applied at once
        assert node.runtime.sync.slop_ns == 50_000_000
        assert node.get_clock().ros_time_is_active is False
    finally:
        node.destroy_node()
