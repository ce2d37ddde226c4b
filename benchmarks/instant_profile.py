"""What a lockstep instant costs, by part: the split of one process's cProfile statistics
into categories (model kernel, sensor error models, message construction, publish,
take/deserialise, executor, ...), used by ``benchmarks/bench_instant.py``. No rclpy.

A function's own time goes to the category of the first rule that names it (by the
file it is in and its name, :data:`RULES`). A function no rule names (a built-in, the
standard library, numpy, a generated message class) has no category of its own: its
time goes to the categories of its callers, in proportion to the time it spent for each
(cProfile's caller table), and so on up the call graph; what reaches no named caller is
``other``. The generated message classes (rosidl ``msg/_*.py``, ``srv/_*.py``) count as
message construction, except the time they spend for a caller that deserialises (the
C deserialiser builds the Python message through them) or publishes (the serialiser
reads their fields): that stays with take/deserialise or publish.
"""
from __future__ import annotations

MODEL = 'model kernel (RK4)'
SENSOR_ERRORS = 'sensor error models'
PLANT = 'plant step, sensor schedule, faults, current'
CONSTRUCT = 'message construction'
PUBLISH = 'publish (serialise, write)'
TAKE = 'take/deserialise'
SOURCES = 'source checks (trust, rate)'
EXECUTOR = 'executor and wait set'
CLOCK = 'ROS clock and time'
PAIRING = 'stamp pairing'
CONTROL = 'controller/law update'
MISSION = 'mission and supervisor'
RECORDER = 'recorder write'
NODE = 'node code (callbacks, conversion)'
LOGGING = 'logging'
OTHER = 'other'
MIDDLEWARE = 'middleware threads (DDS, outside Python)'

CATEGORIES = (MODEL, SENSOR_ERRORS, PLANT, CONSTRUCT, PUBLISH, TAKE, SOURCES, EXECUTOR,
              CLOCK, PAIRING, CONTROL, MISSION, RECORDER, NODE, LOGGING, OTHER, MIDDLEWARE)

# Message-building functions of the node modules (by name).
_BUILDERS = ('_state_message', 'command_message', 'diagnostic_array', '_stamped',
             'set_stamp', '_header')


def _file(filename: str) -> str:
    return filename.replace('\\', '/')


def _in(name: str, *parts: str) -> bool:
    return any(p in name for p in parts)


def category_of(key: tuple) -> str | None:
    """The category of one profile entry ``(filename, line, function)``, or None when it
    takes its callers' (see the module docstring)."""
    filename, _line, func = key
    f = _file(filename)
    if f == '~':                                    # a built-in (C) function or method
        if _in(func, "'publish' of", 'wait_for_all_acked', 'serialize_message'):
            return PUBLISH if 'deserialize' not in func else TAKE
        if _in(func, 'deserialize', 'take_message', 'rcl_take'):
            return TAKE
        if _in(func, "'wait' of", 'WaitSet', 'wait_for_ready', "'is_ready' of",
                'add_subscription', 'add_timer', 'add_guard_condition', 'add_client',
                'add_service', 'add_event', "'clear_entities' of", 'get_readiness',
                'Timer', 'GuardCondition', 'call_timer', 'trigger'):
            return EXECUTOR
        if _in(func, 'Clock', 'get_now', "'now' of", 'Time'):
            return CLOCK
        if _in(func, 'rcutils_log', 'logger'):
            return LOGGING
        return None
    base = f.rsplit('/', 1)[-1]
    if base in ('model_kernel.py', 'vehicle_model.py'):
        return MODEL
    if base in ('sensor_errors.py', 'random_streams.py'):
        return SENSOR_ERRORS
    if '/utm_auv_sim/' in f and base in ('plant.py', 'plant_runtime.py', 'sensors.py',
                                         'frames.py', 'faults.py', 'ocean_current.py',
                                         'lockstep.py') or base == 'rotation.py':
        return PLANT
    if base in ('messages.py', 'diagnostics.py') or func in _BUILDERS:
        return CONSTRUCT
    if base == 'stamps.py' or base == 'input_sync.py':
        return PAIRING
    if '/rclpy/' in f:
        if base == 'publisher.py':
            return PUBLISH
        if base == 'serialization.py':
            return TAKE
        if base in ('clock.py', 'time.py', 'duration.py'):
            return CLOCK
        if _in(f, '/impl/rcutils_logger', '/logging'):
            return LOGGING
        return EXECUTOR            # executors, task, callback groups, waitable, node, ...
    if base == 'source_aware_executor.py':          # the lean wait, the callbacks' runs
        return EXECUTOR
    if base == 'message_source.py':
        if func in ('take', '_take'):
            return TAKE
        return SOURCES
    if base == 'trusted_sources.py':
        return SOURCES
    if base in ('node_runtime.py', 'periodic.py', 'clock_watch.py'):
        return EXECUTOR
    if '/utm_auv_control/' in f and base in (
            'loop_runtime.py', 'speed_controller.py', 'heading_controller.py',
            'depth_controller.py', 'filters.py', 'sliding_mode.py', 'watchdog.py',
            'plausibility.py', 'health.py', 'parameters.py', 'safety.py'):
        return CONTROL
    if '/utm_auv_control/' in f and base in ('mission_runtime.py', 'supervisor.py',
                                             'mission.py'):
        return MISSION
    if base == 'recorder_core.py' or '/mcap/' in f or '/rosbags/' in f:
        return RECORDER
    if base.endswith('_node.py') or base == 'record_bag.py':
        return NODE
    if '/logging/' in f or base == 'logging.py':
        return None
    return None


def is_message_class(key: tuple) -> bool:
    """A function of a generated message or service class (rosidl_generator_py)."""
    f = _file(key[0])
    return ('/msg/_' in f or '/srv/_' in f) and f.endswith('.py')


def split(stats: dict) -> dict:
    """Own time per category (s) of a pstats table ``{(file, line, func): (cc, nc, tt,
    ct, callers)}``, callers ``{caller key: (nc, cc, tt, ct)}``; the sum is the table's
    total own time."""
    memo: dict = {}

    def shares(key, path: frozenset) -> dict:
        """category -> fraction of ``key``'s own time; empty when every caller is on a
        cycle through ``path`` (the callers that do resolve then take it all)."""
        if key in memo:
            return memo[key]
        own = category_of(key)
        if own is not None:
            memo[key] = {own: 1.0}
            return memo[key]
        entry = stats.get(key)
        callers = entry[4] if entry is not None else {}
        inner = path | {key}
        parts, total, cut = {}, 0.0, False
        by_time = any(v[2] > 0 for c, v in callers.items() if c not in inner)
        for caller, v in callers.items():
            if caller in inner:
                cut = True
                continue
            w = v[2] if by_time else v[0]
            sub = shares(caller, inner)
            if not sub or w <= 0:
                cut = cut or not sub
                continue
            total += w
            for cat, frac in sub.items():
                parts[cat] = parts.get(cat, 0.0) + frac * w
        if total > 0:
            out = {cat: x / total for cat, x in parts.items()}
        elif callers and cut:
            out = {}                             # only cycles: decided further up
        else:
            out = {OTHER: 1.0}                   # a root no rule names
        if is_message_class(key) and out:
            folded: dict = {}
            for cat, frac in out.items():
                cat = cat if cat in (TAKE, PUBLISH) else CONSTRUCT
                folded[cat] = folded.get(cat, 0.0) + frac
            out = folded
        if out or not path:
            memo[key] = out
        return out

    totals = {c: 0.0 for c in CATEGORIES}
    for key, (_cc, _nc, tt, _ct, _callers) in stats.items():
        for cat, frac in (shares(key, frozenset()) or {OTHER: 1.0}).items():
            totals[cat] += tt * frac
    return {c: v for c, v in totals.items() if v > 0.0}


def process_rows(own: dict, cpu_s: float, main_thread_s: float) -> list:
    """One process's rows (category, us, share) per instant: its profiled own time per
    category ``own`` (s, any scale: only the shares are used) applied to the main
    thread's CPU per instant of the plain runs, ``main_thread_s``; the rest of the
    process's CPU per instant ``cpu_s`` is the middleware's threads. Largest first; the
    shares are of ``cpu_s`` and sum to 1."""
    total = sum(own.values())
    rows = [{'category': c, 'us': 1e6 * main_thread_s * s / total} for c, s in own.items()
            if total > 0]
    rows.append({'category': MIDDLEWARE, 'us': 1e6 * max(0.0, cpu_s - main_thread_s)})
    whole = sum(r['us'] for r in rows)
    for r in rows:
        r['share'] = r['us'] / whole if whole > 0 else 0.0
    return sorted(rows, key=lambda r: -r['us'])


STARTUP_PHASES = ('run_mission_start_s', 'node_imports_s', 'gate_wait_s',
                  'node_construction_s', 'discovery_and_match_wait_s', 'first_instant_s')


def startup_phases(t_launch: float, processes: list, clock_started: float,
                   first_rudder: float) -> dict:
    """The start-up from the launch of run_mission.py (``t_launch``, unix s) to the first
    rudder command at the plant (``first_rudder``), in phases that follow one another
    (s): run_mission's own start up to its first child, the nodes' imports (up to the
    last node's), the wait at run_mission's start gate after them (its domain check
    still going on; 0 without a gate), the nodes' construction (the last node built),
    discovery and the plant's match wait up to its clock start (``clock_started``), the
    first instant (sensor samples out, commands back). ``processes``: the
    ``utm_auv.process_profile`` documents of the run's processes."""
    first_child = min(p['started_unix_s'] for p in processes)
    imported = max(p['entered']['unix_s'] for p in processes)
    passed = max((p.get('gate') or p['entered'])['unix_s'] for p in processes)
    built = max(p['ready']['unix_s'] for p in processes)
    phases = dict(zip(STARTUP_PHASES, (first_child - t_launch, imported - first_child,
                                       max(0.0, passed - imported), built - max(passed, imported),
                                       clock_started - built, first_rudder - clock_started)))
    phases['total_s'] = first_rudder - t_launch
    return phases
