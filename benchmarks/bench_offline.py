#!/usr/bin/env python3
"""Benchmark: the offline graph on the paper mission (350 s), the unit of a campaign.

    ./auv exec python3 benchmarks/bench_offline.py [--repeats 5] [--json F]

1. Speed: wall and CPU time of ``OfflineGraph(paper).run()`` (utm_auv_bringup/
   offline_graph.py: the nodes' runtimes, the default sensor errors, seed 0), median
   over --repeats after one warm-up run; the real-time factor (350 s / wall time) and
   the runs per CPU minute it allows one core. Target (issue 16): 300 runs a minute on
   the 2 cores, i.e. at most 0.4 s of CPU per run.
2. The plant alone, without the profiler: the same 35,000 steps of the plant runtime
   (sensor instants with their error models, begin_step, RK4) with the commands held,
   and the 35,000 model RK4 steps alone; their CPU time against the whole run's.
3. Where the time goes: one more run under cProfile, its time split by who spends it
   (own time of each function, grouped by module): the model's RK4 step (the compiled
   kernel and its Python wrapper), the rest of the plant step (plant.py), the sensors and
   their error models, the plant runtime's per-instant work, the loops, the mission and
   the offline graph's wiring. cProfile inflates small Python calls, so the shares are
   of the profiled run, the times above of the plain ones.
Prints both and writes benchmarks/results/offline.json.
"""
import argparse
import cProfile
import json
import os
import platform
import pstats
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'benchmarks'))
from _machine import measured_utc  # noqa: E402

PAPER = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions/paper.yaml'
MISSION_S = 350.0
TARGET_CPU_S = 0.4          # 300 runs a minute on 2 cores

# Groups of the profile, by the file a function is in (first match wins).
GROUPS = (
    ('model RK4 step (model_kernel, vehicle_model)', ('model_kernel.py', 'vehicle_model.py')),
    ('plant step, actuators, faults (plant.py, faults.py)', ('plant.py', 'faults.py')),
    ('sensor error models (sensor_errors.py)', ('sensor_errors.py',)),
    ('sensor physics and schedule (sensors.py, frames.py)', ('sensors.py', 'frames.py')),
    ('ocean current (ocean_current.py)', ('ocean_current.py',)),
    ('plant runtime per instant (plant_runtime.py)', ('plant_runtime.py',)),
    ('loops (utm_auv_control: loop runtime, laws, filters)',
     ('loop_runtime.py', '_controller.py', 'filters.py', 'sliding_mode.py',
      'input_sync.py', 'watchdog.py', 'plausibility.py', 'health.py')),
    ('mission and supervisor (mission_runtime, supervisor, mission)',
     ('mission_runtime.py', 'supervisor.py', 'mission.py')),
    ('offline graph wiring and trace (offline_graph.py)', ('offline_graph.py',)),
)


def fly():
    from utm_auv_bringup.offline_graph import OfflineGraph
    from utm_auv_control.mission import load_mission
    return OfflineGraph(load_mission(PAPER)).run()


def timed():
    w0, c0 = time.perf_counter(), time.process_time()
    trace = fly()
    return time.perf_counter() - w0, time.process_time() - c0, trace


def plant_alone():
    """(CPU s of the plant runtime alone, CPU s of the model steps alone) over the
    mission's 35,000 steps: the offline graph's plant, commands held."""
    from utm_auv_bringup.offline_graph import default_environment
    from utm_auv_sim import sensors
    from utm_auv_sim.plant import InitialConditions
    from utm_auv_sim.plant_runtime import PlantRuntime
    from utm_auv_sim.vehicle_model import NpsAuv2Model, load_vehicle
    params = load_vehicle()
    model = NpsAuv2Model(params)
    rt = PlantRuntime(model, InitialConditions(), 100.0,
                      sensor_config=sensors.SensorConfig(sea_floor_depth=60.0,
                                                         gravity=params.g),
                      environment=default_environment(), seed=0, command_timeout=2.0)
    steps = int(round(MISSION_S * 100.0))
    c0 = time.process_time()
    rt.instant()
    for _ in range(steps):
        rt.begin_step()
        rt.integrate()
    c1 = time.process_time()
    x, cmd = model.initial_state(u=1.0, depth=10.0, rpm=1000.0), (0.01, 0.02, 0.0, 0.0, 100.0)
    c2 = time.process_time()
    for _ in range(steps):
        x = model.rk4_step(x, cmd, 0.01, (0.1, 0.5, 0.0))
    return c1 - c0, time.process_time() - c2


def group_of(filename: str) -> str:
    name = filename.replace('\\', '/')
    for label, parts in GROUPS:
        if any(part in name for part in parts):
            return label
    return 'Python and numpy built-ins, other'


def profile_split():
    prof = cProfile.Profile()
    prof.enable()
    fly()
    prof.disable()
    stats = pstats.Stats(prof)
    total = 0.0
    groups = {}
    top = []
    for (filename, line, func), (cc, nc, tt, ct, callers) in stats.stats.items():
        total += tt
        label = group_of(filename)
        groups[label] = groups.get(label, 0.0) + tt
        top.append((tt, nc, f'{Path(filename).name}:{line} {func}'))
    top.sort(reverse=True)
    split = [{'part': label, 'own_s': s, 'share': s / total}
             for label, s in sorted(groups.items(), key=lambda kv: -kv[1])]
    return total, split, [{'function': f, 'own_s': t, 'calls': n} for t, n, f in top[:15]]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=5)
    ap.add_argument('--no-profile', action='store_true')
    ap.add_argument('--json', type=Path, default=ROOT / 'benchmarks/results/offline.json')
    args = ap.parse_args()
    load0 = os.getloadavg()
    timed()                                                     # warm-up (imports, caches)
    runs = [timed() for _ in range(args.repeats)]
    walls, cpus = [w for w, _, _ in runs], [c for _, c, _ in runs]
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    trace = runs[-1][2]
    print(f'Paper mission ({MISSION_S:g} s) in the offline graph, median of {args.repeats}:')
    print(f'  wall {wall:.3f} s (min {min(walls):.3f}, max {max(walls):.3f}), '
          f'CPU {cpu:.3f} s; real-time factor {MISSION_S / wall:.0f}x; '
          f'{60.0 / cpu:.0f} runs per CPU minute (target: CPU <= {TARGET_CPU_S} s a run)')
    metrics = [
        {'metric': 'paper mission, offline graph: wall time', 'unit': 's', 'median': wall,
         'min': min(walls), 'max': max(walls)},
        {'metric': 'paper mission, offline graph: CPU time', 'unit': 's', 'median': cpu,
         'min': min(cpus), 'max': max(cpus), 'target': TARGET_CPU_S, 'target_op': '<='},
        {'metric': 'paper mission, offline graph: real-time factor', 'unit': 'x',
         'median': MISSION_S / wall, 'min': MISSION_S / max(walls),
         'max': MISSION_S / min(walls)},
    ]
    result = {'benchmark': 'offline_graph_paper_mission', 'metrics': metrics,
              'measured_utc': measured_utc(), 'repeats': args.repeats,
              'wall_s': walls, 'cpu_s': cpus, 'mission_s': MISSION_S,
              'samples_in_trace': len(trace.t),
              'python': platform.python_version(), 'machine': platform.machine(),
              'cpus': os.cpu_count(), 'loadavg_start': load0}
    plant_cpu, model_cpu = zip(*(plant_alone() for _ in range(args.repeats)))
    plant_cpu, model_cpu = statistics.median(plant_cpu), statistics.median(model_cpu)
    print(f'  the plant runtime alone (35,000 steps, commands held): CPU {plant_cpu:.3f} s '
          f'({100 * plant_cpu / cpu:.0f} % of the run), of which the model RK4 steps '
          f'{model_cpu:.3f} s ({100 * model_cpu / cpu:.0f} %)')
    metrics += [
        {'metric': 'plant runtime alone, 35,000 steps: CPU time', 'unit': 's',
         'median': plant_cpu},
        {'metric': 'model RK4 steps alone, 35,000: CPU time', 'unit': 's',
         'median': model_cpu}]
    result.update(plant_alone_cpu_s=plant_cpu, model_alone_cpu_s=model_cpu,
                  plant_share=plant_cpu / cpu, model_share=model_cpu / cpu)
    if not args.no_profile:
        total, split, top = profile_split()
        print(f'\nWhere the time goes (one run under cProfile, {total:.2f} s of own time):')
        for row in split:
            print(f"  {row['part']:<62}{row['own_s']:>7.3f} s{100 * row['share']:>6.1f} %")
        print('\nTop functions by own time:')
        for row in top:
            print(f"  {row['own_s']:>7.3f} s {row['calls']:>9} calls  {row['function']}")
        result.update(profile_total_s=total, profile_split=split, profile_top=top)
    result['loadavg_end'] = os.getloadavg()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f'wrote {args.json}')


if __name__ == '__main__':
    main()
