"""The one builder of /diagnostics messages for every node of the graph.

Each report is one diagnostic_msgs/DiagnosticStatus in a DiagnosticArray stamped with the
time it refers to (the node clock, or in lockstep the sample instant): ``name`` is
'<node>: <what>' (e.g. 'plant: command sources', 'heading_controller: heading loop'),
``level`` 0 OK, 1 WARN, 2 ERROR (an int or DiagnosticStatus's one-byte level), the values
as strings, ``hardware_id`` the package that reports.
"""

from __future__ import annotations

from typing import Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .stamps import set_stamp


def diagnostic_array(stamp_ns: int, level: int | bytes, name: str, message: str,
                     values: Mapping | Iterable = (), hardware_id: str = '') -> DiagnosticArray:
    """One report: ``values`` a mapping or (key, value) pairs."""
    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, stamp_ns)
    items = values.items() if isinstance(values, Mapping) else values
    arr.status = [DiagnosticStatus(
        level=level if isinstance(level, bytes) else bytes([level]), name=name,
        message=message, hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in items])]
    return arr
