"""Depth steps of every size in closed loop (the offline graph: the nodes' runtimes, the
default sensor errors, seed 0): at 1.5 m/s each overshoots at most 5 % of the step and
0.3 m, and settles within 2 % of it."""
import numpy as np
import pytest

from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.mission import parse_mission_text


def step_mission(step_m: float) -> str:
    return f"""\
name: step_{step_m:g}
legs:
  - {{name: hold, speed: {{m_s: 1.5}}, heading: {{deg: 0}}, depth: {{m: 10}}, end: {{duration_s: 60}}}}
  - {{name: step, speed: hold, heading: hold, depth: {{m: {10 + step_m:g}}}, end: {{duration_s: {120 + 6 * step_m:g}}}}}
"""


@pytest.mark.parametrize('step_m', [1, 2, 5, 20, 40])
def test_a_depth_step_overshoots_at_most_5_percent_and_0_3_m(step_m):
    trace = OfflineGraph(parse_mission_text(step_mission(step_m), 'step.yaml')).run()
    leg = trace.t >= 60.0
    depth, t = trace.depth[leg], trace.t[leg] - 60.0
    target = 10.0 + step_m
    overshoot = depth.max() - target
    assert overshoot <= min(0.05 * step_m, 0.3), (step_m, overshoot)
    outside = np.nonzero(np.abs(depth - target) > 0.02 * step_m)[0]
    settled_after = t[outside[-1]] if len(outside) else 0.0
    assert settled_after < 30.0 + 3.0 * step_m, (step_m, settled_after)
