"""Turns through south in closed loop (the offline graph: the nodes' runtimes, the
default sensor errors): a commanded 180 deg turn takes one direction and keeps it."""
import math

import numpy as np
import pytest

from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.mission import parse_mission_text

ABOUT_TURN = """\
name: about_turn
legs:
  - {name: hold, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 20}}
  - {name: about, speed: hold, heading: {deg: 180}, depth: hold, end: {duration_s: 60}}
"""
MAX_RUDDER = math.radians(20.0)


def limit_reversals(rudder) -> int:
    """Rudder reversals from one limit to the other (within 5 % of each)."""
    side = np.where(rudder >= 0.95 * MAX_RUDDER, 1, np.where(rudder <= -0.95 * MAX_RUDDER, -1, 0))
    side = side[side != 0]
    return int(np.count_nonzero(side[1:] != side[:-1]))


@pytest.mark.parametrize('seed', range(8))
def test_a_180_deg_turn_reverses_the_rudder_at_most_once_and_never_starts_the_wrong_way(seed):
    trace = OfflineGraph(parse_mission_text(ABOUT_TURN, 'about_turn.yaml'), seed=seed).run()
    turn = trace.t >= 20.0
    heading = trace.heading[turn]                      # true, unwrapped from north, rad
    direction = math.copysign(1.0, heading[-1])        # the way it turned
    assert abs(abs(heading[-1]) - math.pi) < math.radians(2.0)      # it got there
    assert limit_reversals(trace.commands[turn, 1]) <= 1
    # Never the wrong way by more than the noise (compass 0.5 deg RMS).
    assert max(-direction * heading) < math.radians(0.5)
