"""Fins that last (the offline graph: the nodes' runtimes, the default sensor errors): in
steady state each fin command reverses at most 60 times a minute, where it reversed about
400 times before the loops filtered their measurements."""
import math

import pytest

from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.mission import parse_mission_text
from utm_auv_control.step_metrics import fin_activity

HOLD = """\
name: hold
legs:
  - {name: hold, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 180}}
"""
UNFILTERED = {
    'heading': {'heading_filter_time': 0.0, 'rate_filter_time': 0.0, 'output_deadband': 0.0},
    'depth': {'depth_filter_time': 0.0, 'pitch_filter_time': 0.0, 'rate_filter_time': 0.0,
              'output_deadband': 0.0}}
LIMIT = math.radians(20.0)


def steady_commands(seed, controller_params=None):
    trace = OfflineGraph(parse_mission_text(HOLD, 'hold.yaml'), seed=seed,
                         controller_params=controller_params).run()
    sel = trace.t >= 60.0
    return trace.t[sel], trace.commands[sel, 1], trace.commands[sel, 2]


@pytest.mark.parametrize('seed', range(3))
def test_each_fin_reverses_at_most_60_times_a_minute_in_steady_state(seed):
    t, rudder, stern = steady_commands(seed)
    for name, command in (('rudder', rudder), ('stern plane', stern)):
        activity = fin_activity(t, command, limit=LIMIT)
        assert activity.reversals_per_minute <= 60.0, name
        assert math.degrees(activity.rms_rate) < 1.0, name   # deg/s (11.6 unfiltered)


def test_without_the_filters_the_fins_follow_the_noise():
    t, rudder, stern = steady_commands(0, UNFILTERED)
    for command in (rudder, stern):
        assert fin_activity(t, command, limit=LIMIT).reversals_per_minute > 300
