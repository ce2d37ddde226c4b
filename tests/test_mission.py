"""Mission files (format, validation, hostile input) and the mission state machine."""
import math
import re
import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from utm_auv_control import mission as ms
from utm_auv_control.mission import (
    MAX_DEPTH_M, MAX_SPEED_M_S, Measurement, Mission, MissionError, MissionRunner,
    load_mission, parse_mission, parse_mission_text)

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / 'ros2_ws/src/utm_auv_control/utm_auv_control/missions'
MISSION_STATUS_MSG = ROOT / 'ros2_ws/src/utm_auv_msgs/msg/MissionStatus.msg'
DEG = math.pi / 180.0


def mission_from(text: str) -> Mission:
    return parse_mission_text(textwrap.dedent(text), 'test.yaml')


# --------------------------------------------------------------------------- shipped files

def test_paper_mission_numbers():
    mission = load_mission(MISSIONS / 'paper.yaml')
    assert mission.name == 'paper'
    assert mission.source.endswith('paper.yaml')
    assert [leg.name for leg in mission.legs] == ['speed_step', 'heading_change',
                                                  'depth_change']
    points = [(leg.setpoints.speed, leg.setpoints.heading, leg.setpoints.depth)
              for leg in mission.legs]
    assert points == [(1.5, 0.0, 10.0),
                      (1.5, math.radians(10.0), 10.0),     # speed and depth held
                      (1.5, math.radians(10.0), 30.0)]     # speed and heading held
    assert math.radians(10.0) == pytest.approx(0.174533, abs=1e-6)
    assert [leg.end for leg in mission.legs] == [
        ms.DurationEnd(50.0), ms.DurationEnd(100.0), ms.DurationEnd(200.0)]


def test_paper_mission_schedule_heading_change_at_50_s():
    runner = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    assert runner.update(0.0).state == 'waiting'
    start = runner.start(0.0)
    assert (start.state, start.leg_index, start.time_in_leg) == ('running', 0, 0.0)
    assert runner.update(49.99).leg_name == 'speed_step'
    at_50 = runner.update(50.0)
    assert (at_50.leg_name, at_50.time_in_leg, at_50.mission_time) == ('heading_change',
                                                                       0.0, 50.0)
    assert at_50.setpoints == ms.Setpoints(1.5, math.radians(10.0), 10.0)
    at_150 = runner.update(150.0)
    assert (at_150.leg_name, at_150.setpoints.depth) == ('depth_change', 30.0)
    assert runner.update(349.9).state == 'running'
    done = runner.update(350.0)
    assert (done.state, done.leg_index, done.leg_count) == ('completed', 2, 3)
    assert (done.time_in_leg, done.mission_time) == (200.0, 350.0)
    assert done.setpoints == ms.Setpoints(1.5, math.radians(10.0), 30.0)
    assert done.message == 'all 3 legs completed' and done.finished
    assert runner.update(1000.0) == done            # final: frozen, setpoints held


def test_square_mission_uses_reached_end_conditions():
    mission = load_mission(MISSIONS / 'square.yaml')
    assert [leg.name for leg in mission.legs] == ['dive', 'east', 'south', 'west', 'north']
    dive = mission.legs[0].end
    assert dive == ms.ReachedEnd(ms.Tolerance(speed=0.1, depth=0.5), dwell=10.0,
                                 timeout=180.0)
    assert [leg.setpoints.heading for leg in mission.legs[1:]] == pytest.approx(
        [math.pi / 2, math.pi, 3 * math.pi / 2, 0.0])
    assert all(leg.end.tolerance.heading == pytest.approx(3 * DEG)
               for leg in mission.legs[1:])
    assert {leg.setpoints.depth for leg in mission.legs} == {15.0}


def test_state_names_follow_mission_status_msg():
    codes = dict(re.findall(r'uint8 STATE_(\w+) = (\d+)', MISSION_STATUS_MSG.read_text()))
    assert [name.lower() for name, _ in sorted(codes.items(), key=lambda kv: int(kv[1]))] \
        == list(ms.STATE_NAMES)


# --------------------------------------------------------------------------- format

def test_heading_units_and_normalisation():
    mission = mission_from("""
        name: h
        legs:
          - {name: a, speed: {m_s: 0}, heading: {deg: -10}, depth: {m: 0}, end: {duration_s: 1}}
          - {name: b, speed: hold, heading: {deg: 360}, depth: hold, end: {duration_s: 1}}
          - {name: c, speed: hold, heading: {rad: 7.0e-1}, depth: hold, end: {duration_s: 1}}
          - {name: d, speed: hold, heading: {rad: -6.283185307179586}, depth: hold,
             end: {duration_s: 1}}
          - {name: e, speed: {m_s: 3}, heading: {deg: 270}, depth: {m: 1000},
             end: {duration_s: 1}}
    """)
    headings = [leg.setpoints.heading for leg in mission.legs]
    assert headings == pytest.approx([math.radians(350.0), 0.0, 0.7, 0.0, 1.5 * math.pi])
    assert all(0.0 <= h < 2 * math.pi for h in headings)
    assert mission.legs[4].setpoints == ms.Setpoints(MAX_SPEED_M_S, 1.5 * math.pi,
                                                     MAX_DEPTH_M)


def test_hold_resolves_through_several_legs():
    mission = mission_from("""
        name: holds
        description: every setpoint is held twice
        legs:
          - {name: a, speed: {m_s: 1.2}, heading: {deg: 45}, depth: {m: 5}, end: {duration_s: 1}}
          - {name: b, speed: hold, heading: hold, depth: {m: 8}, end: {duration_s: 1}}
          - {name: c, speed: {m_s: 0.5}, heading: hold, depth: hold, end: {duration_s: 1}}
          - {name: d, speed: hold, heading: hold, depth: hold, end: {duration_s: 1}}
    """)
    assert mission.description == 'every setpoint is held twice'
    assert [leg.setpoints for leg in mission.legs] == [
        ms.Setpoints(1.2, math.radians(45.0), 5.0),
        ms.Setpoints(1.2, math.radians(45.0), 8.0),
        ms.Setpoints(0.5, math.radians(45.0), 8.0),
        ms.Setpoints(0.5, math.radians(45.0), 8.0)]


GOOD_FIRST = ("  - {name: first, speed: {m_s: 1.0}, heading: {deg: 0}, depth: {m: 10},\n"
              "     end: {duration_s: 10}}\n")


def two_legs(dive: str) -> str:
    """A mission whose second leg, 'dive', is ``dive`` (YAML flow-mapping body)."""
    return f'name: bad\nlegs:\n{GOOD_FIRST}  - {{name: dive, {dive}}}\n'


DIVE_OK = ('speed: hold, heading: hold, depth: {m: 30}, '
           'end: {reached: {tolerance: {depth_m: 0.5}, dwell_s: 10, timeout_s: 120}}')


def dive(**changes) -> str:
    fields = {'speed': 'hold', 'heading': 'hold', 'depth': '{m: 30}',
              'end': '{reached: {tolerance: {depth_m: 0.5}, dwell_s: 10, timeout_s: 120}}'}
    fields.update(changes)
    return two_legs(', '.join(f'{k}: {v}' for k, v in fields.items() if v is not None))


LEG2 = "leg 2 ('dive'): "
BAD_FILES = {
    'negative depth': (dive(depth='{m: -5}'), LEG2 + 'depth.m: must be >= 0 m, got -5'),
    'too deep': (dive(depth='{m: 1500.5}'), LEG2 + 'depth.m: must be <= 1000 m, got 1500.5'),
    'depth in feet': (dive(depth='{ft: 3}'), LEG2 + "depth: unknown unit 'ft' (expected m)"),
    'speed in km/h': (dive(speed='{km_h: 2}'),
                      LEG2 + "speed: unknown unit 'km_h' (expected m_s)"),
    'heading two units': (dive(heading='{deg: 10, rad: 0.1}'),
                          LEG2 + 'heading: must have exactly one unit key (deg or rad), '
                                 'got 2 keys'),
    'heading out of range': (dive(heading='{deg: 400}'),
                             LEG2 + 'heading.deg: must be within +-360 deg, got 400'),
    'speed too high': (dive(speed='{m_s: 4}'),
                       LEG2 + 'speed.m_s: must be <= 3 m/s (the maximum speed of the vehicle), '
                              'got 4'),
    'speed negative': (dive(speed='{m_s: -0.1}'), LEG2 + 'speed.m_s: must be >= 0 m/s, got -0.1'),
    'bool is not a number': (dive(speed='{m_s: true}'),
                             LEG2 + 'speed.m_s: must be a number, got True'),
    'null speed': (dive(speed='{m_s: null}'), LEG2 + 'speed.m_s: must be a number, got None'),
    'NaN speed': (dive(speed='{m_s: .nan}'), LEG2 + 'speed.m_s: must be finite, got nan'),
    'Inf duration': (dive(end='{duration_s: .inf}'),
                     LEG2 + 'end.duration_s: must be finite, got inf'),
    'huge integer depth': (dive(depth='{m: 1' + '0' * 400 + '}'),
                           LEG2 + 'depth.m: must be finite, got <1329-bit integer>'),
    'exponent read as text': (dive(end='{duration_s: 1e3}'),
                              LEG2 + "end.duration_s: must be a number, got '1e3' (a string: "
                                     'YAML reads a number with an exponent as text unless it '
                                     'has a dot and a signed exponent; write 1.0e+3, not 1e3 '
                                     'or 1.0e3)'),
    'word setpoint': (dive(speed='fast'),
                      LEG2 + "speed: must be 'hold' or a mapping with one unit key (m_s), "
                             "got 'fast'"),
    'bare speed': (dive(speed='1.5'),
                   LEG2 + "speed: a bare number (1.5) has no unit; write it as "
                          "{m_s: <number>} or 'hold'"),
    'bare heading': (dive(heading='90'),
                     LEG2 + "heading: a bare number (90) has no unit; write it as "
                            "{deg: <number>} or {rad: <number>} or 'hold'"),
    'bare depth': (dive(depth='30'),
                   LEG2 + "depth: a bare number (30) has no unit; write it as "
                          "{m: <number>} or 'hold' or 'surface'"),
    'heading in rad out of range': (dive(heading='{rad: 7}'),
                                    LEG2 + 'heading.rad: must be within +-6.28319 rad, got 7'),
    'missing setpoint': (dive(depth=None), LEG2 + "depth: missing (give a setpoint or 'hold')"),
    'missing end': (dive(end=None), LEG2 + 'end: missing (every leg needs an end condition: '
                                           'duration_s or reached)'),
    'empty end': (dive(end='{}'), LEG2 + 'end: give exactly one end condition '
                                         '(duration_s or reached), got 0'),
    'two ends': (dive(end='{duration_s: 5, reached: {}}'),
                 LEG2 + 'end: give exactly one end condition (duration_s or reached), got 2'),
    'unknown end': (dive(end='{until: 5}'),
                    LEG2 + "end: unknown key 'until' (allowed: duration_s, reached)"),
    'zero duration': (dive(end='{duration_s: 0}'),
                      LEG2 + 'end.duration_s: must be > 0 s, got 0'),
    'endless duration': (dive(end='{duration_s: 2000000}'),
                         LEG2 + 'end.duration_s: must be <= 1e+06 s, got 2000000'),
    'reached without timeout': (dive(end='{reached: {tolerance: {depth_m: 1}, dwell_s: 1}}'),
                                LEG2 + 'end.reached.timeout_s: missing'),
    'reached not a mapping': (dive(end='{reached: 5}'),
                              LEG2 + 'end.reached: must be a mapping with keys tolerance, '
                                     'dwell_s, timeout_s, got 5'),
    'empty tolerance': (dive(end='{reached: {tolerance: {}, dwell_s: 1, timeout_s: 9}}'),
                        LEG2 + 'end.reached.tolerance: give at least one of speed_m_s, '
                               'heading_deg, depth_m'),
    'tolerance unit': (dive(end='{reached: {tolerance: {depth_ft: 1}, dwell_s: 1, '
                                'timeout_s: 9}}'),
                       LEG2 + "end.reached.tolerance: unknown key 'depth_ft' "
                              '(allowed: speed_m_s, heading_deg, depth_m)'),
    'zero tolerance': (dive(end='{reached: {tolerance: {heading_deg: 0}, dwell_s: 1, '
                                'timeout_s: 9}}'),
                       LEG2 + 'end.reached.tolerance.heading_deg: must be > 0 deg, got 0'),
    'negative dwell': (dive(end='{reached: {tolerance: {depth_m: 1}, dwell_s: -1, '
                                'timeout_s: 9}}'),
                       LEG2 + 'end.reached.dwell_s: must be >= 0 s, got -1'),
    'dwell beyond timeout': (dive(end='{reached: {tolerance: {depth_m: 1}, dwell_s: 130, '
                                      'timeout_s: 120}}'),
                             LEG2 + 'end.reached.dwell_s: must be < timeout_s (120 s), '
                                    'got 130'),
    'unknown leg key': (dive(sped='{m_s: 1}'),
                        LEG2 + "unknown key 'sped' (allowed: name, speed, heading, depth, end)"),
    'duplicate leg name': (f'name: bad\nlegs:\n{GOOD_FIRST}{GOOD_FIRST}',
                           "leg 2 ('first'): name: duplicate leg name (same as leg 1)"),
    'hold in first leg': ('name: bad\nlegs:\n  - {name: first, speed: hold, heading: {deg: 0}, '
                          'depth: {m: 1}, end: {duration_s: 1}}\n',
                          "leg 1 ('first'): speed: 'hold' is not allowed in the first leg "
                          '(there is no previous setpoint)'),
    'leg name not a string': (f'name: bad\nlegs:\n{GOOD_FIRST}  - {{name: 42, {DIVE_OK}}}\n',
                              'leg 2: name: must be a non-empty string, got 42'),
    'leg not a mapping': (f'name: bad\nlegs:\n{GOOD_FIRST}  - dive\n',
                          "leg 2: must be a mapping with keys name, speed, heading, depth, "
                          "end, got 'dive'"),
    'empty legs': ('name: bad\nlegs: []\n', 'legs: must be a non-empty list of legs, got []'),
    'legs missing': ('name: bad\n', 'legs: missing'),
    'mission name missing': (f'legs:\n{GOOD_FIRST}', 'name: missing'),
    'mission name not text': (f'name: [a]\nlegs:\n{GOOD_FIRST}',
                              "name: must be a non-empty string, got ['a']"),
    'description not text': (f'name: x\ndescription: 3\nlegs:\n{GOOD_FIRST}',
                             'description: must be a string, got 3'),
    'unknown top-level key': (f'name: x\nleggs: 3\nlegs:\n{GOOD_FIRST}',
                              "unknown key 'leggs' (allowed: name, legs, description, faults, "
                              'origin)'),
    'non-string key': (f'name: x\n1: 3\nlegs:\n{GOOD_FIRST}',
                       'unknown key 1 (allowed: name, legs, description, faults, origin)'),
    'document is a list': ('- 1\n- 2\n', 'must be a mapping with keys name, legs, '
                                         'description, faults, origin, got [1, 2]'),
    'document is text': ('just words\n', "must be a mapping with keys name, legs, "
                                         "description, faults, origin, got 'just words'"),
    'empty file': ('', 'file is empty (expected a mapping with name and legs)'),
    'comments only': ('# nothing\n', 'file is empty'),
    'syntax error': ('name: x\nlegs: [\n  {name: a\n', 'not valid YAML: '),
    'tab indentation': ('name: x\nlegs:\n\t- a\n', 'not valid YAML: while scanning for the next '
                                                   "token, found character '\\t' that "
                                                   'cannot start any token '
                                                   '(line 3, column 1)'),
    'control character': ('name: a\x00b\n',
                          'not valid YAML: unacceptable character #x0000: special characters '
                          'are not allowed in "<unicode string>", position 7'),
    'two documents': ('name: x\n---\nname: y\n',
                      'not valid YAML: expected a single document in the stream, but found '
                      'another document (line 2, column 1)'),
    'python tag': ('name: !!python/object/apply:os.system [ls]\n',
                   "not valid YAML: could not determine a constructor for the tag "
                   "'tag:yaml.org,2002:python/object/apply:os.system' (line 1, column 7)"),
    'unhashable key': ('? [a, b]\n: 1\n', 'not valid YAML: while constructing a mapping, '
                                            'found unhashable key'),
    'integer too long': ('name: x\nlegs: ' + '9' * 5000 + '\n',
                         'not valid YAML: a value cannot be read (Exceeds the limit'),
    'impossible date': ('name: 2001-02-30\n',
                        'not valid YAML: a value cannot be read (day is out of range'),
    'deep nesting': ('name: x\nlegs: ' + '[' * 10_000 + ']' * 10_000 + '\n',
                     'nesting deeper than 32 levels (line 2); refusing to parse it'),
    'deep block nesting': ('name: x\nlegs:\n' + ''.join(' ' * i + '- \n' for i in range(40)),
                           'nesting deeper than 32 levels'),
}


@pytest.mark.parametrize('text, expected', BAD_FILES.values(), ids=BAD_FILES.keys())
def test_bad_file_names_file_leg_and_field(tmp_path, text, expected):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert message.startswith(f'{path}: ')
    assert expected in message
    assert '\n' not in message


def test_example_message_from_the_format_description():
    with pytest.raises(MissionError) as info:
        parse_mission_text(dive(depth='{m: -5}'), 'paper.yaml')
    assert str(info.value) == "paper.yaml: leg 2 ('dive'): depth.m: must be >= 0 m, got -5"


def test_only_the_first_error_is_reported():
    text = dive(speed='{m_s: 9}', depth='{m: -5}')
    with pytest.raises(MissionError, match=r"^x: leg 2 \('dive'\): speed.m_s: must be <= 3") as info:
        parse_mission_text(text, 'x')
    assert 'depth' not in str(info.value)


def test_file_larger_than_1_mb_is_refused_before_parsing(tmp_path):
    path = tmp_path / 'huge.yaml'
    path.write_text('name: x\n' + '#' * 1_100_000 + '\n')        # valid YAML, too big
    with pytest.raises(MissionError, match='huge.yaml: file is larger than 1000000 bytes'):
        load_mission(path)
    with pytest.raises(MissionError, match='<string>: text is larger than 1000000 bytes'):
        parse_mission_text('a' * 1_000_001)


def test_unreadable_files(tmp_path):
    with pytest.raises(MissionError, match=r'missing.yaml: cannot read mission file '
                                           r'\(No such file or directory\)'):
        load_mission(tmp_path / 'missing.yaml')
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'name: \xff\xfe\n')
    with pytest.raises(MissionError, match=r'binary.yaml: not UTF-8 text \(invalid start '
                                           r'byte at byte 6\)'):
        load_mission(binary)


def test_parse_mission_rejects_non_mapping_documents():
    for doc in (None, [], 'text', 3, 2.5, True):
        with pytest.raises(MissionError, match=r'^doc\.yaml: '):
            parse_mission(doc, 'doc.yaml')


# --------------------------------------------------------------------------- fuzzing

KEYS = ('name', 'description', 'legs', 'speed', 'heading', 'depth', 'end', 'm_s', 'deg',
        'rad', 'm', 'duration_s', 'reached', 'tolerance', 'dwell_s', 'timeout_s',
        'speed_m_s', 'heading_deg', 'depth_m', 'ft', 'km_h')
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(),
    st.integers(min_value=-10 ** 400, max_value=10 ** 400),
    st.integers(4000, 5000).map(lambda digits: -10 ** digits),   # repr() refuses these
    st.sampled_from([2 ** 64, float('nan'), float('inf'), -float('inf'), 1e308, -0.0,
                     5e-324]),
    st.floats(), st.floats(min_value=-10.0, max_value=400.0),
    st.text(max_size=8), st.sampled_from(KEYS + ('hold', '', ' ', '1e3')))
ANY_KEY = st.one_of(st.sampled_from(KEYS), st.text(max_size=4), st.integers(), st.none(),
                    st.booleans())
DOCUMENTS = st.recursive(
    SCALARS,
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(ANY_KEY, children, max_size=6)),
    max_leaves=12)
JUNK = st.recursive(SCALARS, lambda children: st.one_of(
    st.lists(children, max_size=2), st.dictionaries(ANY_KEY, children, max_size=2)),
    max_leaves=3)


def number(low, high, exclude_low=False):
    """Valid numbers in [low, high] (or (low, high]), bounds included, int or float."""
    ints = st.integers(math.floor(low) + 1 if exclude_low else math.ceil(low), math.floor(high))
    bounds = [high] if exclude_low else [low, high]
    return st.one_of(st.floats(low, high, exclude_min=exclude_low), ints,
                     st.sampled_from(bounds))


TOLERANCES = st.fixed_dictionaries({}, optional={
    'speed_m_s': number(0, MAX_SPEED_M_S, exclude_low=True),
    'heading_deg': number(0, 180, exclude_low=True),
    'depth_m': number(0, MAX_DEPTH_M, exclude_low=True)}).filter(bool)
ENDS = st.one_of(
    st.fixed_dictionaries({'duration_s': number(0, ms.MAX_DURATION_S, exclude_low=True)}),
    st.builds(lambda tolerance, dwell, margin: {'reached': {
        'tolerance': tolerance, 'dwell_s': dwell, 'timeout_s': dwell + margin}},
        TOLERANCES, number(0, 1000), number(1e-3, 1000)))
SETPOINTS = {
    'speed': st.fixed_dictionaries({'m_s': number(0, MAX_SPEED_M_S)}),
    'heading': st.one_of(st.fixed_dictionaries({'deg': number(-360, 360)}),
                         st.fixed_dictionaries({'rad': number(-math.tau, math.tau)})),
    'depth': st.fixed_dictionaries({'m': number(0, MAX_DEPTH_M)})}
HOLDABLE = {field: st.one_of(st.just('hold'), value) for field, value in SETPOINTS.items()}
NAMES = st.text(min_size=1, max_size=8).filter(str.strip)


@st.composite
def valid_missions(draw):
    """Documents that must parse: every field valid, numbers up to the limits."""
    names = draw(st.lists(NAMES, min_size=1, max_size=4, unique=True))
    legs = [{'name': name,
             **{field: draw((HOLDABLE if index else SETPOINTS)[field]) for field in SETPOINTS},
             'end': draw(ENDS)}
            for index, name in enumerate(names)]
    doc = {'name': draw(NAMES), 'legs': legs}
    if draw(st.booleans()):
        doc['description'] = draw(st.text(max_size=8))
    return doc


def containers(doc, path=()):
    """Paths of every dict and list in doc (the root is ())."""
    if isinstance(doc, (dict, list)):
        yield path
        for key, value in (doc.items() if isinstance(doc, dict) else enumerate(doc)):
            yield from containers(value, path + (key,))


def at(doc, path):
    for key in path:
        doc = doc[key]
    return doc


MUTATION_KINDS = st.sampled_from(['replace', 'delete', 'add'])


@st.composite
def mutated_missions(draw):
    """A valid mission with 0 to 3 faults: a value replaced by junk, a key or list item
    deleted, or an unknown key added. Returns (document, number of mutations)."""
    doc = draw(valid_missions())
    mutations = draw(st.integers(0, 3))
    for _ in range(mutations):
        paths = list(containers(doc))
        parent = at(doc, paths[draw(st.integers(0, len(paths) - 1))])
        keys = list(parent.keys() if isinstance(parent, dict) else range(len(parent)))
        kind = draw(MUTATION_KINDS)
        if kind == 'add' and isinstance(parent, dict):
            parent[draw(ANY_KEY)] = draw(JUNK)
        elif keys:
            key = keys[draw(st.integers(0, len(keys) - 1))]
            if kind == 'delete':
                del parent[key]
            else:
                parent[key] = draw(JUNK)
    return doc, mutations


def check_outcome(doc, source='fuzz.yaml'):
    """parse_mission returns a valid Mission or raises MissionError: nothing else."""
    try:
        mission = parse_mission(doc, source)
    except MissionError as exc:
        assert str(exc).startswith(f'{source}: ')
        assert '\n' not in str(exc) and len(str(exc)) < 1000
        return exc
    assert mission.legs and len({leg.name for leg in mission.legs}) == len(mission.legs)
    for leg in mission.legs:
        sp = leg.setpoints
        assert 0.0 <= sp.speed <= MAX_SPEED_M_S and 0.0 <= sp.depth <= MAX_DEPTH_M
        assert 0.0 <= sp.heading < 2 * math.pi
        assert all(type(v) is float for v in (sp.speed, sp.heading, sp.depth))
    # every leg ends (or fails) within MAX_DURATION_S, so the mission does too
    runner = MissionRunner(mission)
    runner.start(0.0)
    assert runner.update(ms.MAX_DURATION_S * len(mission.legs)).finished
    return mission


FUZZ = settings(max_examples=2000, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@settings(FUZZ, max_examples=1000)
@given(DOCUMENTS)
def test_fuzz_arbitrary_documents(doc):
    check_outcome(doc)


@FUZZ
@given(mutated_missions())
def test_fuzz_mutated_missions(case):
    doc, mutations = case
    outcome = check_outcome(doc)
    if mutations == 0:
        assert isinstance(outcome, Mission), outcome


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_missions())
def test_fuzz_yaml_text_round_trip_gives_the_same_outcome(case):
    doc, _ = case
    try:
        text = yaml.safe_dump(doc, sort_keys=False)
    except ValueError:                      # e.g. a 5000-digit integer cannot be written
        assume(False)
    direct = check_outcome(doc)
    try:
        from_text = parse_mission_text(text, 'fuzz.yaml')
    except MissionError as exc:
        from_text = exc
    if isinstance(direct, Mission):
        assert from_text == direct
    else:
        assert isinstance(from_text, MissionError) and str(from_text) == str(direct)


@settings(max_examples=1000, deadline=None)
@given(st.text(alphabet='ab:-[]{}\'"!&*#?|>,%@` \n\t.0123456789', max_size=60))
def test_fuzz_raw_text_never_raises_anything_else(text):
    try:
        parse_mission_text(text, 'fuzz.yaml')
    except MissionError as exc:
        assert str(exc).startswith('fuzz.yaml: ') and '\n' not in str(exc)


# --------------------------------------------------------------------------- runner

REACHED = """
    name: reach
    legs:
      - {name: level, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10},
         end: {duration_s: 5}}
      - name: dive
        speed: hold
        heading: hold
        depth: {m: 30}
        end: {reached: {tolerance: {depth_m: 0.5}, dwell_s: 10, timeout_s: 60}}
      - {name: cruise, speed: hold, heading: hold, depth: hold, end: {duration_s: 20}}
"""


def depth(d):
    return Measurement(speed=1.5, heading=0.0, depth=d)


def test_reached_leg_dwell_restarts_after_leaving_tolerance():
    runner = MissionRunner(mission_from(REACHED))
    runner.start(0.0)
    states = {}
    for k in range(0, 120):                         # 0.5 s samples, t = 0 ... 59.5 s
        t = 0.5 * k
        d = 20.0 if t < 12.0 else (29.0 if t == 15.0 else 29.6)   # in tolerance >= 12 s
        states[t] = runner.update(t, depth(d))
    assert states[4.5].leg_name == 'level' and states[5.0].leg_name == 'dive'
    assert states[5.0].time_in_leg == 0.0
    assert states[14.5].message.startswith('within tolerance since 7 s into the leg')
    # the streak from 12 s is broken at 15 s; the new one starts at 15.5 s -> ends 25.5 s
    assert (states[25.0].leg_name, states[25.0].state) == ('dive', 'running')
    assert states[25.0].message.startswith('within tolerance since 10.5 s into the leg')
    assert (states[25.5].leg_name, states[25.5].time_in_leg) == ('cruise', 0.0)
    assert states[45.0].leg_name == 'cruise'
    assert (states[45.5].state, states[45.5].mission_time) == ('completed', 45.5)
    assert states[59.5] == states[45.5]


def test_leg_end_times_do_not_depend_on_the_update_rate():
    runner = MissionRunner(mission_from(REACHED))
    runner.start(100.0)
    assert runner.update(112.0, depth(29.8)).leg_name == 'dive'      # streak from 112 s
    late = runner.update(130.0, depth(29.8))                          # dwell met at 122 s
    assert (late.leg_name, late.time_in_leg, late.mission_time) == ('cruise', 8.0, 30.0)
    done = runner.update(1000.0, depth(29.8))
    assert (done.state, done.mission_time, done.time_in_leg) == ('completed', 42.0, 20.0)


def test_reached_exactly_at_the_timeout_completes_the_leg():
    runner = MissionRunner(mission_from(REACHED))
    runner.start(0.0)
    runner.update(55.0, depth(30.0))                # deadline 5 + 60 = 65 s = 55 + dwell
    state = runner.update(65.0, depth(30.0))
    assert (state.state, state.leg_name, state.time_in_leg) == ('running', 'cruise', 0.0)


def test_timeout_fails_at_the_deadline_and_holds_the_setpoints():
    runner = MissionRunner(mission_from(REACHED))
    runner.start(0.0)
    assert runner.update(64.9, depth(20.0)).state == 'running'
    failed = runner.update(65.3, depth(20.0))
    assert (failed.state, failed.leg_index, failed.leg_name) == ('failed', 1, 'dive')
    assert (failed.time_in_leg, failed.mission_time) == (60.0, 65.0)
    assert failed.message == ("leg 2 ('dive'): timeout of 60 s passed; not reached: "
                              'depth error 10 m (tolerance 0.5 m)')
    assert failed.setpoints == ms.Setpoints(1.5, 0.0, 30.0)
    assert runner.update(70.0, depth(30.0)) == failed            # no recovery


def test_timeout_while_dwelling_says_how_long_it_was_within_tolerance():
    runner = MissionRunner(mission_from(REACHED))
    runner.start(0.0)
    runner.update(60.0, depth(30.2))
    failed = runner.update(66.0, depth(30.2))
    assert failed.state == 'failed' and failed.time_in_leg == 60.0
    assert failed.message == ("leg 2 ('dive'): timeout of 60 s passed; within tolerance "
                              'for only 5 s of the 10 s dwell')


@pytest.mark.parametrize('unknown', [None, float('nan')])
def test_unknown_measurement_is_never_within_tolerance(unknown):
    runner = MissionRunner(mission_from(REACHED))
    runner.start(0.0)
    for k in range(0, 140):
        state = runner.update(0.5 * k, Measurement(speed=1.5, heading=0.0, depth=unknown))
    assert state.state == 'failed'
    assert state.message.endswith('not reached: depth unknown')


HEADING = """
    name: turns
    legs:
      - {name: nearly_north, speed: {m_s: 1}, heading: {deg: 359}, depth: {m: 5},
         end: {reached: {tolerance: {heading_deg: 3}, dwell_s: 0, timeout_s: 10}}}
      - {name: north, speed: hold, heading: {deg: 0}, depth: hold,
         end: {reached: {tolerance: {heading_deg: 3}, dwell_s: 2, timeout_s: 10}}}
"""


def test_heading_tolerance_across_north():
    runner = MissionRunner(mission_from(HEADING))
    runner.start(0.0)
    # 359 deg set, 1 deg measured: 2 deg apart across north -> leg 1 done at once
    state = runner.update(1.0, Measurement(heading=1.0 * DEG))
    assert (state.leg_name, state.time_in_leg) == ('north', 0.0)
    # the same sample (1 deg from north) starts the dwell of leg 2 at t = 1 s
    assert runner.update(2.0, Measurement(heading=357.5 * DEG)).message.startswith(
        'within tolerance since 0 s')                                   # 0 - 357.5 = +2.5
    assert runner.update(2.5, Measurement(heading=-0.05)).message.startswith(
        'within tolerance since 0 s')                                   # +2.9 deg, unwrapped
    assert runner.update(3.0, Measurement(heading=5.0 * DEG)).message.startswith(
        'waiting for tolerance')                                        # 5 deg off
    runner.update(4.0, Measurement(heading=2 * math.pi + 0.01))        # 0.6 deg, any range
    assert runner.update(6.0, Measurement(heading=0.0)).state == 'completed'


def test_heading_miss_is_reported_in_degrees_with_sign():
    runner = MissionRunner(mission_from(HEADING))
    runner.start(0.0)
    failed = runner.update(10.0, Measurement(heading=185.0 * DEG))
    assert failed.message == ("leg 1 ('nearly_north'): timeout of 10 s passed; not reached: "
                              'heading error 174 deg (tolerance 3 deg)')


def test_zero_dwell_legs_can_all_end_on_one_sample():
    mission = mission_from("""
        name: quick
        legs:
          - {name: a, speed: {m_s: 1}, heading: {deg: 0}, depth: {m: 5},
             end: {reached: {tolerance: {depth_m: 1}, dwell_s: 0, timeout_s: 10}}}
          - {name: b, speed: hold, heading: hold, depth: {m: 5.5},
             end: {reached: {tolerance: {depth_m: 1, speed_m_s: 0.2}, dwell_s: 0,
                             timeout_s: 10}}}
    """)
    runner = MissionRunner(mission)
    runner.start(0.0)
    state = runner.update(3.0, Measurement(speed=1.1, depth=5.2))
    assert (state.state, state.leg_index, state.mission_time) == ('completed', 1, 3.0)


def test_abort_while_running_reports_the_reason():
    runner = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    runner.start(10.0)
    runner.update(70.0)
    aborted = runner.abort(75.0, 'supervisor: depth limit exceeded')
    assert (aborted.state, aborted.leg_name, aborted.message) == (
        'aborted', 'heading_change', 'supervisor: depth limit exceeded')
    assert (aborted.time_in_leg, aborted.mission_time) == (15.0, 65.0)
    assert aborted.finished
    assert runner.update(500.0) == aborted
    assert runner.abort(600.0, 'again') == aborted
    with pytest.raises(RuntimeError, match='cannot start: it is aborted'):
        runner.start(700.0)


def test_abort_before_start_and_after_completion():
    waiting = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    aborted = waiting.abort(3.0, 'operator')
    assert (aborted.state, aborted.leg_index, aborted.mission_time) == ('aborted', 0, 0.0)
    done = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    done.start(0.0)
    completed = done.update(400.0)
    assert completed.state == 'completed'
    assert done.abort(401.0, 'too late') == completed


def test_waiting_state_before_start():
    runner = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    state = runner.update(12.0, depth(10.0))
    assert state == runner.state
    assert (state.state, state.leg_index, state.leg_name, state.leg_count) == (
        'waiting', 0, 'speed_step', 3)
    assert (state.time_in_leg, state.mission_time, state.message) == (0.0, 0.0,
                                                                      'waiting for start')
    assert not state.finished


def test_bad_times_are_refused():
    runner = MissionRunner(load_mission(MISSIONS / 'paper.yaml'))
    runner.start(10.0)
    with pytest.raises(RuntimeError, match='cannot start: it is running'):
        runner.start(11.0)
    with pytest.raises(ValueError, match=r'time went backwards: 5.0 s after 11.0 s'):
        runner.update(5.0)
    for bad in (float('nan'), float('inf'), True, '12'):
        with pytest.raises(ValueError, match='time must be a finite number'):
            runner.update(bad)
    assert runner.update(11.0).time_in_leg == 1.0          # equal times are fine


def test_runner_is_a_pure_function_of_its_calls():
    def fly():
        runner = MissionRunner(mission_from(REACHED))
        out = [runner.start(0.0)]
        for k in range(200):
            t = 0.37 * k
            out.append(runner.update(t, depth(min(10.0 + 0.5 * t, 30.3))))
        return out

    first, second = fly(), fly()
    assert first == second
    assert first[-1].state == 'completed'


def test_a_leg_to_the_surface_says_so_and_only_it_may_go_above_min_depth():
    from utm_auv_control.mission import check_depth_limits
    text = """\
name: up
legs:
  - {name: run, speed: {m_s: 1.5}, heading: {deg: 0}, depth: {m: 10}, end: {duration_s: 10}}
  - {name: up, speed: {m_s: 1.0}, heading: hold, depth: surface, end: {duration_s: 60}}
"""
    mission = parse_mission_text(text, 'up.yaml')
    assert [(leg.surface, leg.setpoints.depth) for leg in mission.legs] == \
        [(False, 10.0), (True, 0.0)]
    assert check_depth_limits(mission, 1.0, 100.0) is mission
    shallow = parse_mission_text(text.replace('depth: surface', 'depth: {m: 0.4}'), 'up.yaml')
    with pytest.raises(MissionError) as err:
        check_depth_limits(shallow, 1.0, 100.0)
    assert str(err.value) == ("up.yaml: leg 2 ('up'): depth: 0.4 m is shallower than "
                              "min_depth 1 m (a leg to the surface says 'depth: surface')")
    # 'hold' after a surface leg is a 0 m leg that does not say so: refused too.
    held = parse_mission_text(text + "  - {name: stay, speed: hold, heading: hold, depth: hold, "
                              "end: {duration_s: 5}}\n", 'up.yaml')
    with pytest.raises(MissionError, match=r"leg 3 \('stay'\): depth: 0 m is shallower"):
        check_depth_limits(held, 1.0, 100.0)
