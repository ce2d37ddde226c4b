"""Stamps: integer nanoseconds inside, ``builtin_interfaces/Time`` (sec, nanosec) on the
wire. Works with any object that has ``sec`` and ``nanosec`` (the rclpy message, a
rosbags message), so it needs no rclpy."""
from __future__ import annotations

NS_PER_S = 1_000_000_000


def to_ns(stamp) -> int:
    """A Time (sec, nanosec) as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_ns(msg) -> int:
    """The header stamp of a stamped message, in nanoseconds."""
    return to_ns(msg.header.stamp)


def set_stamp(stamp, t_ns: int):
    """Write integer nanoseconds ``t_ns`` into a Time (in place); returns it."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS_PER_S)
    return stamp


def time_msg(t_ns: int):
    """A new builtin_interfaces/Time for ``t_ns``."""
    from builtin_interfaces.msg import Time
    return set_stamp(Time(), t_ns)
