"""Issue 17's test flight, offline (utm_auv_bringup.offline_graph with the guidance
runtime between the mission and the loops): a square of four 200 m legs at 1.5 m/s
with a 0.3 m/s current across the first leg (towards east, the first leg north) and
the default sensor errors. Navigation is dead-reckoned; the errors judged here are
those of the TRUE position (the simulator's ground truth in the trace).

Steady cross-track error = the mean error over the second half of each leg
(track_metrics.segment_metrics). ALOS and ILOS keep it under 1 m on every leg; plain LOS
settles about Delta tan(crab) off the line on the two legs across the current (crab
about 11 deg: 0.3 m/s across 1.5 m/s), and its switching visits every waypoint."""
import math

import pytest

from utm_auv_bringup.offline_graph import OfflineGraph, default_environment
from utm_auv_control.mission import parse_mission_text
from utm_auv_guidance.guidance_runtime import GuidanceConfig
from utm_auv_guidance.track_metrics import segment_metrics

SQUARE = '''
name: square
legs:
  - name: square
    speed: {m_s: 1.5}
    depth: {m: 10}
    waypoints:
      - {north: {m: 200}, east: {m: 0}}
      - {north: {m: 200}, east: {m: 200}}
      - {north: {m: 0}, east: {m: 200}}
      - {north: {m: 0}, east: {m: 0}}
    acceptance_radius: {m: 15}
    timeout_s: 900
'''
POINTS = [(0, 0), (200, 0), (200, 200), (0, 200), (0, 0)]
CROSS_LEGS = (0, 2)                     # the current (towards east) across them


def square_environment() -> dict:
    env = default_environment()         # default sensor errors
    env['ocean_current'] = {'enabled': True, 'speed': {'m_s': 0.3},
                            'direction': {'deg': 90}}
    return env


def fly_square(law: str):
    graph = OfflineGraph(parse_mission_text(SQUARE, 'square.yaml'),
                         environment=square_environment(), guidance=GuidanceConfig(law=law))
    trace = graph.run(620.0)
    segments = [g.segment if g is not None and g.active else -1 for g in trace.guidance]
    return trace, segments


@pytest.fixture(scope='module', params=['los', 'alos', 'ilos'])
def flight(request):
    trace, segments = fly_square(request.param)
    true = segment_metrics(trace.t, POINTS, segments, trace.north, trace.east)
    return request.param, trace, segments, true


def test_the_square_is_flown_waypoint_by_waypoint(flight):
    law, trace, segments, _ = flight
    assert 'completed' in trace.mission_state, law
    flown = [k for i, k in enumerate(segments) if k >= 0 and (i == 0 or segments[i - 1] != k)]
    assert flown == [0, 1, 2, 3], flown                 # every segment, in order, once
    # Each waypoint was passed close by before the next segment began.
    for k in range(1, 4):
        i = segments.index(k)
        assert math.dist(POINTS[k], (trace.north[i], trace.east[i])) < 25.0


def test_steady_cross_track_error_of_the_true_track(flight):
    law, _, _, true = flight
    steady = [m.steady_m for m in true]
    if law == 'los':
        # The expected offset: Delta tan(crab) = 20 m * 0.2 = 4 m on the legs across.
        for k in CROSS_LEGS:
            assert 3.0 < abs(steady[k]) < 6.0, steady
    else:
        assert max(map(abs, steady)) < 1.0, (law, steady)


def test_dead_reckoning_stays_close_to_the_truth(flight):
    _, trace, _, _ = flight
    g = [x for x in trace.guidance if x is not None]
    i = len(g) - 1
    drift = math.dist((g[i].north, g[i].east), (trace.north[-1], trace.east[-1]))
    assert drift < 0.02 * g[i].distance_m        # under 2 % of the distance travelled
    assert g[i].distance_m > 750.0
