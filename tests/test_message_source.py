"""Publisher identity with the message (utm_auv_common.message_source) against a live
DDS graph, and the trust/rate policy (utm_auv_common.trusted_sources) without one."""
import time

import pytest

from utm_auv_common.trusted_sources import SourcePolicy, trusted_for, trusted_map


@pytest.fixture
def three_nodes(monkeypatch):
    """A listener and a talker in /t and a rogue in the root namespace, on a domain of
    their own (own rclpy context, shut down afterwards)."""
    import rclpy
    from ros_helpers import fresh_domain_id
    monkeypatch.setenv('ROS_DOMAIN_ID', str(fresh_domain_id()))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context, tuple(rclpy.create_node(name, namespace=ns, context=context)
                             for name, ns in (('listener', '/t'), ('talker', '/t'),
                                              ('rogue', '/')))
    finally:
        rclpy.try_shutdown(context=context)


def test_source_is_the_publishers_gid_and_sequence(three_nodes):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from utm_auv_common.message_source import SourceRegistry, subscribe_with_source
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    context, (node, talker, rogue) = three_nodes
    got = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    subscribe_with_source(node, String, 'x', lambda m, s: got.append((m.data, s)), qos)
    raw = []
    subscribe_with_source(node, String, 'x', lambda m, s: raw.append(m), qos, raw=True)
    pubs = {'/t/talker': talker.create_publisher(String, '/t/x', qos),
            '/rogue': rogue.create_publisher(String, '/t/x', qos)}
    ex = SourceAwareExecutor(context=context)
    for n in (node, talker, rogue):
        ex.add_node(n)
    deadline = time.monotonic() + 20
    while node.count_publishers('/t/x') < 2 or \
            sum(1 for _ in node.get_subscriptions_info_by_topic('/t/x')) < 2:
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    while not all(p.get_subscription_count() >= 2 for p in pubs.values()):
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    for k in range(5):
        for name, pub in pubs.items():
            pub.publish(String(data=f'{name}:{k}'))
    while len(got) < 10 or len(raw) < 10:
        assert time.monotonic() < deadline, (len(got), len(raw))
        ex.spin_once(timeout_sec=0.05)
    registry = SourceRegistry(node)
    by_name = {}
    for data, src in got:
        name = registry.name('x', src.gid)
        by_name.setdefault(name, []).append((data, src.sequence))
    assert set(by_name) == {'/t/talker', '/rogue'}
    assert sorted(registry.publishers('x').values()) == ['/rogue', '/t/talker']
    assert registry.publishers('nobody_publishes_this') == {}
    for name, items in by_name.items():
        assert [d for d, _ in items] == [f'{name}:{k}' for k in range(5)]
        assert [s for _, s in items] == [1, 2, 3, 4, 5]
    # raw: the CDR bytes, a 4-byte encapsulation header and the string
    assert all(isinstance(r, bytes) and r[:2] == b'\x00\x01' for r in raw)
    ex.shutdown()


def test_untrusted_publisher_is_refused_and_reported_once():
    policy = SourcePolicy(trusted_map(['cmd/rudder=heading_controller', 'sensors/*=plant'],
                                      '/auv'), max_rate_hz=50, burst=5)
    ok = policy.admit('cmd/rudder', '/auv/heading_controller', 'g1', 0.0)
    assert ok.accepted and ok.report == ''
    first = policy.admit('cmd/rudder', '/intruder', 'g2', 0.0)
    second = policy.admit('cmd/rudder', '/intruder', 'g2', 0.1)
    assert not first.accepted and '/intruder' in first.report and 'trusted' in first.report
    assert not second.accepted and second.report == ''
    assert policy.rejected[('cmd/rudder', '/intruder')] == 2
    unnamed = policy.admit('sensors/gyro', None, 'ab.cd', 0.0)
    assert not unnamed.accepted and 'ab.cd' in unnamed.report
    assert policy.admit('sensors/gyro', '/auv/plant', 'g3', 0.0).accepted
    assert trusted_for(policy.trusted, 'setpoint/depth') == ()
    assert policy.admit('setpoint/depth', '/anyone', 'g4', 0.0).accepted


def test_flood_is_cut_to_the_rate_and_reported_once_per_flood():
    policy = SourcePolicy({}, max_rate_hz=50, burst=5)
    accepted, reports = 0, []
    for k in range(5000):                       # 5 kHz for 1 s
        v = policy.admit('cmd/rudder', '/auv/heading_controller', 'g', k * 2e-4)
        accepted += v.accepted
        reports += [v.report] if v.report else []
    assert 50 <= accepted <= 5 + 50 + 1         # the burst, then 50 Hz
    assert len(reports) == 1 and 'faster than 50 Hz' in reports[0]
    v = policy.admit('cmd/rudder', '/auv/heading_controller', 'g', 2.0)
    assert v.accepted and 'over' in v.report and str(5000 - accepted) in v.report


def test_trust_entries_are_checked():
    with pytest.raises(ValueError, match="must be 'topic=node"):
        trusted_map(['cmd/rudder'], '/auv')
    assert trusted_map(['a=/x|y'], '/auv') == {'a': ('/x', '/auv/y')}


def test_a_flooded_topic_is_read_in_bursts_and_loses_no_trusted_message(three_nodes):
    """An untrusted publisher floods a topic (one message per executor turn), the trusted
    one sends 40 messages at 200 Hz: the 40 arrive, in order; the refusals park the topic (out of the
    wait set for PARK_S), so the node takes that topic far less often than once per
    message."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from utm_auv_common.message_source import TrustedSubscriber
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    context, (node, talker, rogue) = three_nodes
    reports = []
    trusted = TrustedSubscriber(node, SourcePolicy({'x': ('/t/talker',)}, max_rate_hz=1e6,
                                                   burst=1e6),
                                lambda error, text: reports.append(text))
    got = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    sub = trusted.subscribe(String, 'x', '/t/x', lambda m: got.append(m.data), qos)
    takes = []

    class Counting(SourceAwareExecutor):
        def _take_subscription(self, s):
            task = super()._take_subscription(s)
            if s is sub and task is not None:
                takes.append(time.monotonic())
            return task
    ex = Counting(context=context)
    for n in (node, talker, rogue):
        ex.add_node(n)
    pubs = {'talker': talker.create_publisher(String, '/t/x', qos),
            'rogue': rogue.create_publisher(String, '/t/x', qos)}
    deadline = time.monotonic() + 30
    def named():
        return {i.node_name for i in node.get_publishers_info_by_topic('/t/x')}
    while not all(p.get_subscription_count() >= 1 for p in pubs.values()) or \
            not {'talker', 'rogue'} <= named():
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    sent = 0
    for k in range(40):               # one rogue message per executor turn
        pubs['talker'].publish(String(data=f'ok {k}'))
        until = time.monotonic() + 0.005
        while time.monotonic() < until:
            pubs['rogue'].publish(String(data='rogue'))
            sent += 1
            ex.spin_once(timeout_sec=0.0)
    while len(got) < 40:
        assert time.monotonic() < deadline, (len(got), len(takes), reports, trusted.policy.rejected)
        ex.spin_once(timeout_sec=0.05)
    ex.shutdown()
    assert got == [f'ok {k}' for k in range(40)]
    assert any('/rogue' in r and 'not a trusted source' in r for r in reports), reports
    # Taken in at most a fifth as many wake-ups of that topic as messages (without the
    # parking: about one wake-up per three messages, 319 for 957).
    assert sent >= 100 and len(takes) <= sent / 5, (sent, len(takes))


def test_spin_ready_takes_every_topic_waiting_before_it_returns(three_nodes):
    """What run_node does before a node's on_loop: one wake-up, then every callback
    ready (here two topics with 5 messages each waiting), without waiting for more."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from utm_auv_common.message_source import subscribe_with_source
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    context, (node, talker, _rogue) = three_nodes
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    got = {'a': [], 'b': []}
    for topic in got:
        subscribe_with_source(node, String, topic, lambda m, s, t=topic: got[t].append(m.data),
                              qos)
    pubs = [talker.create_publisher(String, f'/t/{topic}', qos) for topic in got]
    ex = SourceAwareExecutor(context=context)
    ex.add_node(node)
    deadline = time.monotonic() + 20
    while not all(p.get_subscription_count() == 1 for p in pubs) or \
            node.count_publishers('/t/a') + node.count_publishers('/t/b') < 2:
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    for k in range(5):
        for p in pubs:
            p.publish(String(data=str(k)))
    while not all(p.wait_for_all_acked() for p in pubs):     # all 10 in the reader
        assert time.monotonic() < deadline
    assert ex.spin_ready(0.0) == 0                           # no budget: nothing runs
    assert ex.drained is False                               # ... and it says so
    assert ex.spin_ready(5.0) >= 1 and ex.drained is True
    assert got == {'a': [str(k) for k in range(5)], 'b': [str(k) for k in range(5)]}
    # One spin_once: one wait, then every callback ready after it (both topics).
    for k in range(5, 8):
        for p in pubs:
            p.publish(String(data=str(k)))
    while not all(p.wait_for_all_acked() for p in pubs):
        assert time.monotonic() < deadline
    ex.spin_once(timeout_sec=5.0)
    assert got == {'a': [str(k) for k in range(8)], 'b': [str(k) for k in range(8)]}
    t0 = time.monotonic()
    assert ex.spin_ready(5.0) == 0 and time.monotonic() - t0 < 1.0   # returns when idle
    assert ex.drained is True
    ex.shutdown()


def test_a_held_message_is_delivered_once_its_publisher_is_named_without_another_message(
        three_nodes):
    """The only message of a publisher whose node the graph does not name yet is held;
    once the name is known it is delivered although nothing else arrives (in lockstep
    the plant sends nothing more until the command computed from that sample came)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from utm_auv_common.message_source import TrustedSubscriber
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    context, (node, talker, _rogue) = three_nodes
    trusted = TrustedSubscriber(node, SourcePolicy({'x': ('/t/talker',)}), lambda *_: None)
    got = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    trusted.subscribe(String, 'x', '/t/x', lambda m: got.append(m.data), qos)
    named = {'yet': False}
    real_name = trusted.registry.name
    trusted.registry.name = lambda topic, gid: real_name(topic, gid) if named['yet'] else None
    pub = talker.create_publisher(String, '/t/x', qos)
    ex = SourceAwareExecutor(context=context)
    ex.add_node(node)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() < 1:
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    pub.publish(String(data='the only one'))
    while not trusted._held:                       # arrived, held: its node is not named
        assert time.monotonic() < deadline
        ex.spin_once(timeout_sec=0.05)
    assert got == []
    named['yet'] = True                            # discovery catches up
    while not got:
        assert time.monotonic() < deadline, trusted._held
        ex.spin_once(timeout_sec=0.05)
    assert got == ['the only one'] and trusted._held == []
    ex.shutdown()


def test_on_loop_waits_for_a_backlog_longer_than_one_budget_but_not_forever():
    """run_node's rule (node_runtime.loop_due): a node whose backlog outlasts one
    spin_ready budget (a controller after a 0.65 s stall at x2 sim time) does not run its
    clock-driven checks between its topics; a topic kept busy for good (a flood) defers
    them by at most MAX_DEFER_S of wall time."""
    from utm_auv_common.node_runtime import MAX_DEFER_S, loop_due
    assert loop_due(True, None, 10.0) == (True, None)
    due, since = loop_due(False, None, 10.0)                 # budget spent: wait
    assert (due, since) == (False, 10.0)
    due, since = loop_due(False, since, 10.0 + MAX_DEFER_S / 2)
    assert (due, since) == (False, 10.0)                     # still the first deferral
    assert loop_due(True, since, 10.0 + MAX_DEFER_S / 2) == (True, None)   # caught up
    assert loop_due(False, 10.0, 10.0 + MAX_DEFER_S) == (True, None)       # flood: run anyway
    assert 0.1 <= MAX_DEFER_S <= 1.0


def test_qos_events_are_served_at_a_lower_rate(three_nodes):
    """The QoS event handlers join the executor's wait set once every EVENTS_PERIOD_S
    (half a node's entities, paid in Python at every wake-up otherwise), and an event
    still reaches its callback: a best-effort publisher offered to a reliable reader."""
    from rclpy.event_handler import EventHandler, SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    context, (node, talker, _rogue) = three_nodes
    events = []
    node.create_subscription(
        String, 'q', lambda m: None, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    talker.create_publisher(String, '/t/q',
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    handlers = [w for w in node.waitables if type(w) is EventHandler]
    assert handlers
    ex = SourceAwareExecutor(context=context)
    ex.add_node(node)
    ex.EVENTS_PERIOD_S = 3600.0
    ex.get_nodes()                                   # a wait set with the events ...
    assert all(ex.can_execute(h) for h in handlers)
    ex.get_nodes()                                   # ... the next ones without
    assert not any(ex.can_execute(h) for h in handlers)
    ex.EVENTS_PERIOD_S = 0.05
    ex._events_next = 0.0
    deadline = time.monotonic() + 20
    while not events:
        assert time.monotonic() < deadline, 'the incompatible QoS event never came'
        ex.spin_once(timeout_sec=0.05)
    assert events[0].total_count >= 1
    ex.shutdown()


def test_start_gate_holds_until_its_file_exists(tmp_path):
    """run_mission.py's start gate (node_runtime.wait_start_gate): without the variable
    a node goes on at once; with it, once the file exists, or not at all when stopped."""
    import threading
    from utm_auv_common.node_runtime import START_GATE, wait_start_gate
    gate = tmp_path / 'gate'
    assert wait_start_gate(lambda: True, environ={}) is True
    assert wait_start_gate(lambda: True, environ={START_GATE: str(gate)}) is False
    polls = []

    def stopped():
        polls.append(1)
        if len(polls) == 3:
            opener.start()
        return False
    opener = threading.Thread(target=gate.touch)
    t0 = time.monotonic()
    assert wait_start_gate(stopped, environ={START_GATE: str(gate)}, poll_s=0.001) is True
    opener.join()
    assert len(polls) >= 3 and time.monotonic() - t0 < 10
    assert wait_start_gate(lambda: True, environ={START_GATE: str(gate)}) is True
