"""One clock per domain: a node that sees more than one publisher of ``/clock`` says so.

``/clock`` is a global topic (no namespace): two sim-time graphs on one ROS domain (two
plants, in other namespaces or not) both publish it, and every node on sim time then
follows whichever message came last. Its clock jumps between the two runs and its
inputs look stamped far ahead of or behind it. Namespaces do not separate them: a
sim-time graph needs a ROS domain of its own (``ROS_DOMAIN_ID``).

:func:`clock_conflict` is the rule, without ROS. :class:`ClockWatch` applies it to a node
on sim time, and to the plant, which publishes ``/clock``. Once a second (steady clock)
it looks up the publishers of ``/clock`` in the ROS graph. When it sees more than one,
it reports once, naming them. If the conflict ends and comes back, that is a new
report.
"""
from __future__ import annotations

CLOCK_TOPIC = '/clock'
CHECK_PERIOD_S = 1.0


def clock_conflict(publishers) -> str | None:
    """The report for the publishers of /clock (their node names, '/ns/node'; '' for
    one whose node the graph does not name yet), or None while there is at most one."""
    names = sorted(publishers)
    if len(names) <= 1:
        return None
    shown = ', '.join(n or 'an unnamed node' for n in names)
    return (f'{len(names)} publishers of {CLOCK_TOPIC} on this ROS domain ({shown}): '
            'two sim-time graphs share the domain, and every sim-time node follows both '
            'clocks. Give each graph a ROS_DOMAIN_ID of its own.')


class ClockWatch:
    """Looks at the publishers of /clock once every ``period_s`` of steady time, and
    calls ``report(text)`` (default: the node's error log) once per conflict."""

    def __init__(self, node, report=None, period_s: float = CHECK_PERIOD_S):
        from rclpy.clock import Clock, ClockType
        self._node = node
        self._report = report or node.get_logger().error
        self.conflict = None                     # the text of the conflict now, or None
        self.reports = 0
        self.checks = 0
        self._timer = node.create_timer(period_s, self.check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    @staticmethod
    def wanted(node) -> bool:
        """A node on sim time, or one that publishes /clock."""
        if node.has_parameter('use_sim_time') and node.get_parameter('use_sim_time').value:
            return True
        return any(p.topic_name == CLOCK_TOPIC for p in node.publishers)

    def check(self) -> None:
        from .message_source import publisher_names
        text = clock_conflict(name or '' for _, name in publisher_names(self._node,
                                                                        CLOCK_TOPIC))
        self.checks += 1
        if text is not None and self.conflict is None:
            self.reports += 1
            self._report(text)
        self.conflict = text
