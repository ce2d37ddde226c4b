"""One clock per domain (utm_auv_common.clock_watch): the rule, and a live graph with a
second /clock publisher."""
import time

from utm_auv_common.clock_watch import clock_conflict


def test_one_publisher_is_fine_two_are_named():
    assert clock_conflict([]) is None and clock_conflict(['/auv/plant']) is None
    text = clock_conflict(['/b/plant', '/auv/plant'])
    assert text.startswith('2 publishers of /clock on this ROS domain (/auv/plant, /b/plant)')
    assert 'ROS_DOMAIN_ID of its own' in text
    assert 'an unnamed node' in clock_conflict(['/auv/plant', ''])


def test_a_second_clock_publisher_is_reported_once_per_conflict(monkeypatch):
    import rclpy
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from ros_helpers import fresh_domain_id
    from utm_auv_common.clock_watch import ClockWatch
    from utm_auv_common.source_aware_executor import SourceAwareExecutor
    monkeypatch.setenv('ROS_DOMAIN_ID', str(fresh_domain_id()))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        watcher = rclpy.create_node('heading_controller', namespace='/auv', context=context,
                                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        plants = [rclpy.create_node('plant', namespace=ns, context=context)
                  for ns in ('/auv', '/other')]
        assert ClockWatch.wanted(watcher) and not ClockWatch.wanted(plants[0])
        reports = []
        watch = ClockWatch(watcher, report=reports.append, period_s=0.05)
        ex = SourceAwareExecutor(context=context)
        for n in (watcher, *plants):
            ex.add_node(n)

        def spin_until(cond, timeout=20.0):
            deadline = time.monotonic() + timeout
            while not cond():
                assert time.monotonic() < deadline, (reports, watch.conflict)
                ex.spin_once(timeout_sec=0.05)
        plants[0].create_publisher(Clock, '/clock', 1)
        assert ClockWatch.wanted(plants[0])
        spin_until(lambda: watcher.count_publishers('/clock') == 1)
        checks = watch.checks
        spin_until(lambda: watch.checks >= checks + 5)     # one publisher: nothing to say
        assert reports == [] and watch.conflict is None
        second = plants[1].create_publisher(Clock, '/clock', 1)
        spin_until(lambda: reports)
        assert reports[0].startswith('2 publishers of /clock on this ROS domain '
                                     '(/auv/plant, /other/plant)')
        checks = watch.checks
        spin_until(lambda: watch.checks >= checks + 5)
        assert len(reports) == 1                            # once, not once a second
        plants[1].destroy_publisher(second)
        spin_until(lambda: watch.conflict is None)
        plants[1].create_publisher(Clock, '/clock', 1)
        spin_until(lambda: len(reports) == 2)               # a new conflict, a new report
        ex.shutdown()
    finally:
        rclpy.try_shutdown(context=context)
