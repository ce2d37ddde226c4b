"""Issue 17's test flight, offline (scripts/guidance_square.py: the offline graph with the
guidance runtime between the mission and the loops): a square of four 200 m legs at
1.5 m/s with a 0.3 m/s current across the first leg (towards east, the first leg north)
and the default sensor errors. Navigation is dead-reckoned; the errors judged here are
those of the TRUE position (the simulator's ground truth in the trace).

Steady cross-track error = the mean error over the second half of each leg
(track_metrics.segment_metrics). ALOS and ILOS keep it under 1 m on every leg; plain LOS
settles about Delta tan(crab) off the line on the two legs across the current (crab
about 11 deg: 0.3 m/s across 1.5 m/s; Delta 20 m: 4 m). Each law flown once per module."""
import math

import pytest

import guidance_square
import readme_tables

CROSS_LEGS = (0, 2)                     # the current (towards east) across them


@pytest.fixture(scope='module')
def flights():
    return {law: guidance_square.fly(law) for law in guidance_square.LAWS}


@pytest.mark.parametrize('law', guidance_square.LAWS)
def test_the_square_is_flown_waypoint_by_waypoint(flights, law):
    f = flights[law]
    assert f['completed'], law
    segments, trace = f['segments'], f['trace']
    flown = [k for i, k in enumerate(segments) if k >= 0 and (i == 0 or segments[i - 1] != k)]
    assert flown == [0, 1, 2, 3], flown                 # every segment, in order, once
    for k in range(1, 4):                               # each waypoint passed close by
        i = segments.index(k)
        assert math.dist(guidance_square.POINTS[k], (trace.north[i], trace.east[i])) < 20.0


@pytest.mark.parametrize('law', guidance_square.LAWS)
def test_steady_cross_track_error_of_the_true_track(flights, law):
    steady = [m.steady_m for m in flights[law]['true']]
    assert len(steady) == 4
    if law == 'los':
        for k in CROSS_LEGS:                            # the expected offset, ~4 m
            assert 3.0 < abs(steady[k]) < 6.0, steady
    else:
        assert max(map(abs, steady)) < 1.0, (law, steady)


@pytest.mark.parametrize('law', guidance_square.LAWS)
def test_dead_reckoning_stays_close_to_the_truth(flights, law):
    f = flights[law]
    assert f['distance_m'] > 750.0
    assert f['drift_m'] < 0.01 * f['distance_m'], f['drift_m']     # under 1 % of distance


def test_readme_guidance_table_is_these_flights(flights):
    text = guidance_square.table([flights[law] for law in guidance_square.LAWS])
    assert readme_tables.readme_block(guidance_square.TABLE) == text, (
        'README guidance-table is stale: python3 scripts/guidance_square.py --write')


ALTITUDE_MISSION = '''
name: altitude
legs:
  - {name: descend, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 20}, end: {duration_s: 60}}
  - name: along
    speed: {m_s: 1.5}
    altitude: {m: 8}
    waypoints:
      - {north: {m: 500}, east: {m: 0}}
    acceptance_radius: {m: 10}
    timeout_s: 400
'''


def test_an_altitude_leg_holds_its_height_above_the_sea_floor_from_the_dvl():
    """A waypoint leg with an altitude: over a flat sea floor at 40 m, 8 m above it is
    32 m deep; the guidance's depth setpoint comes from the measured depth and the DVL's
    altitude (with their sensor errors), and the true depth settles there."""
    import numpy as np
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import parse_mission_text
    from utm_auv_guidance.guidance_runtime import GuidanceConfig
    trace = OfflineGraph(parse_mission_text(ALTITUDE_MISSION, 'altitude.yaml'),
                         guidance=GuidanceConfig(), sea_floor_depth=40.0).run()
    assert 'completed' in trace.mission_state
    active = np.array([g is not None and g.active for g in trace.guidance])
    late = active & (trace.t > 150.0)               # on the leg, after the descent to it
    assert late.sum() > 1000
    assert np.abs(trace.depth[late] - 32.0).max() < 0.3
    setpoints = [g.depth for g, on in zip(trace.guidance, late) if on]
    assert abs(np.mean(setpoints) - 32.0) < 0.1
