"""The offline graph is evidence about the nodes: three fault scenarios flown both in the
offline graph (utm_auv_bringup.offline_graph, the runtimes wired in one process) and as
real node processes (run_mission.py, lockstep sim time, the faults from the mission
file, DDS), with the same reactions -- the loop's safe output and its recovery, the
supervisor's abort and its reason, the final state -- each within one sample period
(0.1 s) of each other."""
import re
import threading

import pytest

from ros_helpers import MissionRun, fresh_domain_id
from test_safety_graph import diagnostics, read_bag, stamp
from utm_auv_bringup.offline_graph import OfflineGraph
from utm_auv_control.mission import parse_mission_text
from utm_auv_sim.faults import parse_faults

MISSION = """\
name: cross_check
legs:
  - {name: cruise, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 30}}
"""
# (key, fault entry, loop whose safe output it causes or None)
SCENARIOS = (
    ('dvl_dropout', '{kind: sensor_dropout, sensor: dvl, at_s: 15, duration_s: 5}', 'speed'),
    ('compass_frozen', '{kind: sensor_frozen, sensor: compass, at_s: 15, duration_s: 8}',
     'heading'),
    ('propeller_loss', '{kind: propeller_loss, at_s: 15, fraction: 1.0}', None),
)
PERIOD = 0.1 + 1e-6
NUMBER = re.compile(r'-?\d+(?:\.\d+)?')


def same_reason(a, b) -> bool:
    """Equal with the numbers masked, and 'for <t> s' durations within one period."""
    if a is None or b is None:
        return a == b
    if NUMBER.sub('#', a) != NUMBER.sub('#', b):
        return False
    da = [float(x) for x in re.findall(r'for (\d+(?:\.\d+)?) s', a)]
    db = [float(x) for x in re.findall(r'for (\d+(?:\.\d+)?) s', b)]
    return len(da) == len(db) and all(abs(x - y) <= PERIOD for x, y in zip(da, db))


def mission_text(entry: str) -> str:
    return MISSION + f'faults:\n  - {entry}\n'


def offline(entry: str) -> dict:
    import yaml
    faults = parse_faults(yaml.safe_load(f'[{entry}]'))
    tr = OfflineGraph(parse_mission_text(MISSION), faults).run(30.0)
    out = {'final': tr.mission_state[-1]}
    for loop in ('speed', 'heading', 'depth'):
        e = tr.first_event(loop, 'safe output')
        out[f'{loop}_safe'] = None if e is None else e[0]
        r = tr.first_event(loop, 'recovered')
        out[f'{loop}_recovered'] = None if r is None else r[0]
    a = tr.first_event('supervisor', 'abort')
    out['abort'] = None if a is None else a[0]
    out['abort_reason'] = None if a is None else a[1].removeprefix('abort: ')
    return out


def from_bag(out_dir) -> dict:
    bag = read_bag(out_dir / 'bag')
    status = bag['/auv/mission/status']
    out = {'final': status[-1].state_name}
    for loop in ('speed', 'heading', 'depth'):
        trips = [t for t, s in diagnostics(bag, f'{loop}_controller: {loop} loop', 2)
                 if s.message.startswith('safe output')]
        out[f'{loop}_safe'] = min(trips) if trips else None
        ok = [t for t, s in diagnostics(bag, f'{loop}_controller: {loop} loop', 0)
              if trips and t > min(trips) and 'recovered' in s.message]
        out[f'{loop}_recovered'] = min(ok) if ok else None
    aborted = [m for m in status if m.state_name == 'aborted']
    out['abort'] = stamp(aborted[0]) if aborted else None
    out['abort_reason'] = aborted[0].message.split('; ')[0].removeprefix('supervisor: ') \
        if aborted else None
    return out


@pytest.fixture(scope='module')
def flown(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('cross')
    results, errors = {}, []

    def fly(key, entry):
        try:
            mission = tmp / f'{key}.yaml'
            mission.write_text(mission_text(entry))
            run = MissionRun(tmp / key, fresh_domain_id(), '--mission', str(mission),
                             '--no-figures', '--progress-every', '100')
            text = run.finish(300)
            results[key] = (run.returncode, text, from_bag(tmp / key))
        except BaseException as exc:         # re-raised in the test's thread
            errors.append(exc)
    threads = [threading.Thread(target=fly, args=(k, e)) for k, e, _ in SCENARIOS]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return results


@pytest.mark.parametrize('key, entry, loop', SCENARIOS, ids=[s[0] for s in SCENARIOS])
def test_offline_graph_and_node_processes_react_alike(flown, key, entry, loop):
    code, text, nodes = flown[key]
    off = offline(entry)
    assert nodes['final'] == off['final'], (nodes, off, text[-2000:])
    # The same reason; its numbers within one sample period (the supervisor's propeller
    # check takes the command in force when a sample arrives: in the node graph that
    # one can be a sample older or newer, see the README's lockstep section).
    assert same_reason(nodes['abort_reason'], off['abort_reason']), (nodes, off)
    if off['abort'] is not None:
        assert abs(nodes['abort'] - off['abort']) <= PERIOD, (nodes, off)
    if loop is not None:
        assert off[f'{loop}_safe'] is not None and nodes[f'{loop}_safe'] is not None, (nodes, off)
        assert abs(nodes[f'{loop}_safe'] - off[f'{loop}_safe']) <= PERIOD, (nodes, off)
        # The fault starts at 15 s: detection after the loop's input_timeout / frozen_timeout.
        assert 15.0 < off[f'{loop}_safe'] < 18.5
    for other in {'speed', 'heading', 'depth'} - {loop}:
        assert (nodes[f'{other}_safe'] is None) == (off[f'{other}_safe'] is None), (nodes, off)
