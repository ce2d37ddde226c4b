"""benchmarks/instant_profile.py: a process's profile split into the parts of a lockstep
instant (own time by rule, the unnamed functions by their callers, the message classes
by what they were built for), per-instant rows, the start-up phases. No DDS."""
import cProfile
import math
import pstats
import sys

import pytest

from ros_helpers import ROOT

sys.path.insert(0, str(ROOT / 'benchmarks'))
import instant_profile as ip  # noqa: E402

SRC = '/w/ros2_ws/src'
RUN_NODE = (f'{SRC}/utm_auv_common/utm_auv_common/node_runtime.py', 120, '_run_node')
SAMPLE = (f'{SRC}/utm_auv_control/utm_auv_control/loop_runtime.py', 300, 'sample')
ISINSTANCE = ('~', 0, '<built-in method builtins.isinstance>')
DESERIALIZE = ('~', 0, '<built-in method rclpy._rclpy_pybind11.rclpy_deserialize>')
SETPOINT_INIT = ('/w/install/utm_auv_msgs/msg/_setpoint.py', 140, '__init__')
ON_SETPOINT = (f'{SRC}/utm_auv_control/utm_auv_control/controller_node.py', 210,
               '_on_setpoint')
FLUSH = ('/w/scripts/recorder_core.py', 652, '_flush')
EMIT = ('/venv/site-packages/yaml/emitter.py', 111, 'emit')
EXPECT = ('/venv/site-packages/yaml/emitter.py', 232, 'expect_node')
THREAD = ('/usr/lib/python3.11/threading.py', 1000, 'run')


def entry(tt, callers=None):
    """A pstats entry: (cc, nc, tt, ct, callers); callers {key: (nc, cc, tt, ct)}."""
    callers = {k: (n, n, t, t) for k, (n, t) in (callers or {}).items()}
    return (1, 1, tt, tt, callers)


def table():
    return {
        RUN_NODE: entry(1.0),
        SAMPLE: entry(2.0, {RUN_NODE: (5, 2.0)}),
        # A built-in takes its callers' categories by the time it spent for each.
        ISINSTANCE: entry(0.6, {RUN_NODE: (10, 0.2), SAMPLE: (20, 0.4)}),
        DESERIALIZE: entry(0.5, {RUN_NODE: (3, 0.5)}),
        # A message class: deserialising (0.6 s) stays there, the rest is construction.
        SETPOINT_INIT: entry(0.9, {DESERIALIZE: (3, 0.6), ON_SETPOINT: (1, 0.3)}),
        ON_SETPOINT: entry(0.1, {RUN_NODE: (1, 0.1)}),
        FLUSH: entry(0.1, {RUN_NODE: (1, 0.1)}),
        # A cycle (the YAML emitter's states call one another) reached from the recorder.
        EMIT: entry(1.0, {FLUSH: (1, 0.5), EXPECT: (1, 0.5)}),
        EXPECT: entry(0.4, {EMIT: (2, 0.4)}),
        THREAD: entry(0.25),              # a root no rule names
    }


def test_categories_of_single_entries():
    assert ip.category_of(RUN_NODE) == ip.EXECUTOR
    assert ip.category_of(SAMPLE) == ip.CONTROL
    assert ip.category_of(DESERIALIZE) == ip.TAKE
    assert ip.category_of(('~', 0, "<method 'publish' of 'rclpy._rclpy_pybind11.Publisher' "
                                   "objects>")) == ip.PUBLISH
    assert ip.category_of(('~', 0, "<method 'wait' of 'rclpy._rclpy_pybind11.WaitSet' "
                                   "objects>")) == ip.EXECUTOR
    assert ip.category_of((f'{SRC}/utm_auv_sim/utm_auv_sim/model_kernel.py', 1, 'rk4')) \
        == ip.MODEL
    assert ip.category_of((f'{SRC}/utm_auv_sim/utm_auv_sim/sensor_errors.py', 1, 'apply')) \
        == ip.SENSOR_ERRORS
    assert ip.category_of((f'{SRC}/utm_auv_sim/utm_auv_sim/messages.py', 1, 'gyro')) \
        == ip.CONSTRUCT
    assert ip.category_of((f'{SRC}/utm_auv_control/utm_auv_control/input_sync.py', 1,
                           'offer')) == ip.PAIRING
    assert ip.category_of((f'{SRC}/utm_auv_control/utm_auv_control/supervisor.py', 1,
                           'check')) == ip.MISSION
    assert ip.category_of((f'{SRC}/utm_auv_common/utm_auv_common/message_source.py', 1,
                           'take')) == ip.TAKE
    assert ip.category_of((f'{SRC}/utm_auv_common/utm_auv_common/message_source.py', 1,
                           'admit')) == ip.SOURCES
    # The executor's own code, generator expressions included, is the executor's.
    for func in ('_wait_for_ready_callbacks', '<genexpr>', 'fill', '__call__'):
        assert ip.category_of((f'{SRC}/utm_auv_common/utm_auv_common/'
                               'source_aware_executor.py', 1, func)) == ip.EXECUTOR
    assert ip.category_of(ISINSTANCE) is None and ip.category_of(SETPOINT_INIT) is None
    assert ip.is_message_class(SETPOINT_INIT) and not ip.is_message_class(SAMPLE)


def test_split_gives_every_second_to_one_category():
    got = ip.split(table())
    want = {ip.EXECUTOR: 1.0 + 0.2, ip.CONTROL: 2.0 + 0.4, ip.TAKE: 0.5 + 0.6,
            ip.CONSTRUCT: 0.3, ip.NODE: 0.1, ip.RECORDER: 0.1 + 1.0 + 0.4, ip.OTHER: 0.25}
    assert got == pytest.approx(want)
    assert math.isclose(sum(got.values()), sum(e[2] for e in table().values()))


def test_split_of_a_real_profile_keeps_the_total(tmp_path):
    """A profile as cProfile writes it (pstats file, the caller table): nothing lost."""
    def work():
        return sorted(str(i) for i in range(20000))
    prof = cProfile.Profile()
    prof.enable()
    work()
    prof.disable()
    prof.dump_stats(str(tmp_path / 'p.pstats'))
    stats = pstats.Stats(str(tmp_path / 'p.pstats')).stats
    got = ip.split(stats)
    assert math.isclose(sum(got.values()), sum(e[2] for e in stats.values()), rel_tol=1e-9)


def test_process_rows_apply_the_shares_to_the_plain_cpu():
    # Profiled: 3 s executor, 1 s take (any scale); plain: 2 ms of CPU per instant, 1.6
    # of it on the main thread -> 1200 us executor, 400 us take, 400 us middleware.
    rows = ip.process_rows({ip.EXECUTOR: 3.0, ip.TAKE: 1.0}, 0.002, 0.0016)
    assert [(r['category'], round(r['us'], 6), round(r['share'], 6)) for r in rows] == [
        (ip.EXECUTOR, 1200.0, 0.6), (ip.TAKE, 400.0, 0.2), (ip.MIDDLEWARE, 400.0, 0.2)]


def test_startup_phases_follow_one_another():
    def proc(start, entered, ready):
        return {'started_unix_s': start, 'entered': {'unix_s': entered},
                'ready': {'unix_s': ready}}
    # Started before the gate existed; then started during run_mission's domain check:
    # imports done at 101.9, the gate opened at 102.4 (each process's 'gate' mark is
    # when it went past it).
    gated = [proc(100.6, 101.5, 102.7), proc(100.7, 101.9, 102.9)]
    for p in gated:
        p['gate'] = {'unix_s': 102.4}
    cases = (
        ([proc(102.5, 104.0, 104.3), proc(102.6, 104.4, 104.6)], 105.5, 105.6,
         {'run_mission_start_s': 2.5, 'node_imports_s': 1.9, 'gate_wait_s': 0.0,
          'node_construction_s': 0.2, 'discovery_and_match_wait_s': 0.9,
          'first_instant_s': 0.1, 'total_s': 5.6}),
        (gated, 103.5, 103.6,
         {'run_mission_start_s': 0.6, 'node_imports_s': 1.3, 'gate_wait_s': 0.5,
          'node_construction_s': 0.5, 'discovery_and_match_wait_s': 0.6,
          'first_instant_s': 0.1, 'total_s': 3.6}))
    for procs, clock_started, first_rudder, expected in cases:
        got = ip.startup_phases(100.0, procs, clock_started=clock_started,
                                first_rudder=first_rudder)
        assert got == pytest.approx(expected)
        assert sum(got[p] for p in ip.STARTUP_PHASES) == pytest.approx(got['total_s'])
