"""The sea surface in closed loop (the offline graph: the nodes' runtimes, the default
sensor errors): a leg to the surface floats at the waterline, an abort ends surfaced,
and the pressure never reads below the atmosphere."""
import numpy as np
import pytest

from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.mission import parse_mission_text
from utm_auv_control.supervisor import AbortPlan, Envelope
from utm_auv_sim import sensors
from utm_auv_sim.vehicle_model import load_vehicle

UP = """\
name: up
legs:
  - {name: run, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 20}, end: {duration_s: 20}}
  - {name: up, speed: {m_s: 1.0}, heading: hold, depth: surface, end: {duration_s: 250}}
"""
RUN = """\
name: run
legs:
  - {name: run, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 300}}
"""
R = 0.265                   # m, the hull radius (nps_auv2.yaml: hull_diameter_m 0.53)


def test_a_leg_to_the_surface_from_20_m_floats_at_the_waterline_and_never_flies():
    trace = OfflineGraph(parse_mission_text(UP, 'up.yaml')).run()
    assert trace.depth.min() > 0.15                    # the hull's centre never above water
    late = trace.t > 150.0
    assert np.all((trace.depth[late] > 0.2) & (trace.depth[late] < R + 0.02))   # top at the surface


@pytest.mark.parametrize('buoyancy, surface_speed, band', [
    (1.01, 0.0, (0.2, 0.27)),      # 1 % reserve buoyancy, propeller stopped: floats
    (1.0, 0.5, (0.2, 0.30)),       # neutral (the NPS AUV II data): loiters at 0.5 m/s
    (1.0, 0.0, (0.2, 0.7)),        # neutral, stopped: nothing holds it up, it drifts down
], ids=['buoyant_stopped', 'neutral_loiter', 'neutral_stopped'])
def test_an_abort_ends_surfaced(buoyancy, surface_speed, band):
    """Aborted at 30 s (max_mission_time) at 10 m: the ramp climbs, the mission node
    says surfaced once the measured depth is within 0.5 m, and from then on the
    vehicle stays at the surface; with surface_speed 0 the propeller is stopped."""
    params = load_vehicle()
    graph = OfflineGraph(parse_mission_text(RUN, 'run.yaml'),
                         envelope=Envelope(max_mission_time=30.0),
                         abort_plan=AbortPlan(surface_speed=surface_speed),
                         vehicle=params.replace(B=buoyancy * params.W))
    trace = graph.run(300.0)
    assert graph.mission.surfaced_t is not None and 60.0 < graph.mission.surfaced_t < 120.0
    assert graph.mission.runner.state.state == 'aborted'
    late = trace.t > graph.mission.surfaced_t + 60.0
    assert trace.depth.min() > 0.15
    assert np.all((trace.depth[late] > band[0]) & (trace.depth[late] < band[1]))
    if surface_speed == 0.0:
        assert np.all(trace.commands[late, 0] == 0.0) and np.all(np.abs(trace.shaft[late]) < 1e-6)
    else:
        assert np.mean(trace.speed[late]) == pytest.approx(surface_speed, abs=0.05)


def test_the_pressure_port_out_of_the_water_reads_the_atmosphere():
    cfg = sensors.SensorConfig()
    x = [0.0] * 17
    for depth, expected in ((-0.3, cfg.atmospheric_pressure), (0.0, cfg.atmospheric_pressure),
                            (2.0, cfg.atmospheric_pressure + cfg.water_density * cfg.gravity * 2.0)):
        x[8] = depth - cfg.pressure_offset[2]          # the port at ``depth``
        assert sensors.pressure(x, cfg) == pytest.approx(expected)
