"""The lockstep barrier (utm_auv_sim.lockstep): channel parsing and command matching
by stamp."""
import pytest

from utm_auv_sim.lockstep import CommandBarrier, parse_channels

MS = 1_000_000  # ns
STEP_NS = 10 * MS  # 100 Hz integration


# ------------------------------------------------------------------ parse_channels
def test_parse_channels_valid():
    assert parse_channels(['rudder=10', 'propeller=5', 'stern_plane=100'], 100.0) == {
        'rudder': 10, 'propeller': 20, 'stern_plane': 1}
    assert parse_channels(['rudder=10.0'], 100.0) == {'rudder': 10}
    assert parse_channels([], 100.0) == {}
    # Rates whose ratio is an integer up to float rounding.
    assert parse_channels([f'rudder={100 / 3}'], 100.0) == {'rudder': 3}
    assert parse_channels(['rudder=0.5'], 20.0) == {'rudder': 40}
    assert parse_channels(['rudder=25'], 200.0) == {'rudder': 8}


def test_parse_channels_values_are_ints():
    out = parse_channels(['rudder=10'], 100.0)
    assert type(out['rudder']) is int


@pytest.mark.parametrize('entry', [
    'rudder=30',      # 100/30 = 3.33 steps
    'rudder=40',      # 2.5 steps
    'rudder=200',     # faster than the integration rate
    'rudder=101',
    'rudder=99',
])
def test_parse_channels_rate_must_divide(entry):
    with pytest.raises(ValueError, match='must divide'):
        parse_channels([entry], 100.0)


@pytest.mark.parametrize('entry', [
    'rudder',         # no '='
    'rudder:10',
    '=10',            # no name
    'rudder=',        # no rate
    'rudder=abc',
    'rudder=10=3',
    'rudder=0',
    'rudder=-10',
    'rudder=nan',
    'rudder=inf',
    '',
])
def test_parse_channels_bad_syntax(entry):
    with pytest.raises(ValueError, match='lockstep_commands'):
        parse_channels([entry], 100.0)


def test_parse_channels_error_names_entry():
    with pytest.raises(ValueError, match="'rudder:10'"):
        parse_channels(['propeller=10', 'rudder:10'], 100.0)


# ------------------------------------------------------------------ due
def test_due_by_step_index():
    b = CommandBarrier(parse_channels(['rudder=10', 'propeller=5', 'stern_plane=50'], 100.0))
    assert b.divisors == {'rudder': 10, 'propeller': 20, 'stern_plane': 2}
    assert b.due(0) == ['rudder', 'propeller', 'stern_plane']
    assert b.due(1) == []
    assert b.due(2) == ['stern_plane']
    assert b.due(10) == ['rudder', 'stern_plane']
    assert b.due(20) == ['rudder', 'propeller', 'stern_plane']
    assert b.due(30) == ['rudder', 'stern_plane']
    counts = {c: sum(c in b.due(i) for i in range(100)) for c in b.divisors}
    assert counts == {'rudder': 10, 'propeller': 5, 'stern_plane': 50}


def test_initial_bookkeeping():
    b = CommandBarrier({'rudder': 10, 'propeller': 10})
    assert b.pending == {'rudder': {}, 'propeller': {}}
    assert b.stale == {'rudder': 0, 'propeller': 0}
    assert b.timeouts == {'rudder': 0, 'propeller': 0}
    assert b.waiting_for_ns is None


# ------------------------------------------------------------------ offer / missing / take
def _barrier():
    return CommandBarrier({'rudder': 10, 'propeller': 10})


def test_command_arriving_before_the_wait():
    b = _barrier()
    t = 100 * MS
    assert b.offer('rudder', t, 0.1) is True
    assert b.offer('propeller', t, 50.0) is True
    # Both already there when the plant reaches t: nothing missing.
    assert b.missing(['rudder', 'propeller'], t) == []
    assert b.take(['rudder', 'propeller'], t) == {'rudder': 0.1, 'propeller': 50.0}
    assert b.pending == {'rudder': {}, 'propeller': {}}
    assert b.stale == {'rudder': 0, 'propeller': 0}


def test_command_arriving_at_the_instant_waited_for():
    b = _barrier()
    t = 100 * MS
    assert b.missing(['rudder', 'propeller'], t) == ['rudder', 'propeller']
    b.waiting_for_ns = t
    assert b.offer('rudder', t, 0.2) is True
    assert b.missing(['rudder', 'propeller'], t) == ['propeller']
    assert b.offer('propeller', t, 60.0) is True
    assert b.missing(['rudder', 'propeller'], t) == []
    assert b.take(['rudder', 'propeller'], t) == {'rudder': 0.2, 'propeller': 60.0}
    assert b.stale == {'rudder': 0, 'propeller': 0}


def test_stale_command_counted_and_refused():
    b = _barrier()
    b.waiting_for_ns = 200 * MS
    assert b.offer('rudder', 100 * MS, 0.3) is False
    assert b.offer('rudder', 200 * MS - 1, 0.3) is False
    assert b.offer('propeller', 0, 10.0) is False
    assert b.stale == {'rudder': 2, 'propeller': 1}
    assert b.pending == {'rudder': {}, 'propeller': {}}
    # Still missing: a stale command does not satisfy the barrier.
    assert b.missing(['rudder', 'propeller'], 200 * MS) == ['rudder', 'propeller']
    assert b.take(['rudder', 'propeller'], 200 * MS) == {}


def test_future_command_kept_until_its_instant():
    b = _barrier()
    b.waiting_for_ns = 100 * MS
    assert b.offer('rudder', 200 * MS, 0.4) is True      # arrives early (after t)
    assert b.missing(['rudder'], 100 * MS) == ['rudder']  # not the one for 100
    assert b.offer('rudder', 100 * MS, 0.1) is True
    assert b.take(['rudder'], 100 * MS) == {'rudder': 0.1}
    assert b.pending['rudder'] == {200 * MS: 0.4}        # the future one survives
    b.waiting_for_ns = 200 * MS
    assert b.missing(['rudder'], 200 * MS) == []
    assert b.take(['rudder'], 200 * MS) == {'rudder': 0.4}
    assert b.pending['rudder'] == {}
    assert b.stale['rudder'] == 0


def test_take_forgets_older_commands():
    b = _barrier()
    for k in range(1, 6):
        b.offer('rudder', k * 100 * MS, k / 10)
    b.offer('propeller', 100 * MS, 1.0)
    b.offer('propeller', 600 * MS, 6.0)
    # Only the rudder is taken: older rudder commands go, later ones stay.
    assert b.take(['rudder'], 300 * MS) == {'rudder': 0.3}
    assert b.pending['rudder'] == {400 * MS: 0.4, 500 * MS: 0.5}
    # Channels not listed in take are untouched.
    assert b.pending['propeller'] == {100 * MS: 1.0, 600 * MS: 6.0}
    # Taking an instant that is absent still forgets the older ones.
    assert b.take(['propeller'], 500 * MS) == {}
    assert b.pending['propeller'] == {600 * MS: 6.0}


def test_repeated_stamp_latest_value_wins():
    b = _barrier()
    b.offer('rudder', 100 * MS, 0.1)
    b.offer('rudder', 100 * MS, -0.1)
    assert b.take(['rudder'], 100 * MS) == {'rudder': -0.1}


def test_non_lockstep_channel_passes_through():
    b = CommandBarrier({'rudder': 10})
    b.waiting_for_ns = 500 * MS
    assert b.offer('bow_planes', 0, 0.1) is True     # caller applies it directly
    assert 'bow_planes' not in b.pending
    assert b.stale == {'rudder': 0}


def test_no_wait_yet_accepts_everything():
    b = _barrier()
    assert b.offer('rudder', 0, 0.0) is True
    assert b.offer('rudder', -5, 0.0) is True
    assert b.stale['rudder'] == 0


def test_lockstep_sequence_independent_of_arrival_order():
    """A plant loop over 1 s at 100 Hz with commands due at 10 Hz: whatever the order in
    which commands for the coming instants arrive, the applied sequence is the same."""
    import random

    divisors = parse_channels(['rudder=10', 'propeller=5'], 100.0)

    def run(order_seed):
        b = CommandBarrier(divisors)
        rng = random.Random(order_seed)
        # Commands for instant t are (deterministic) functions of t.
        queue = [(c, i * STEP_NS, (i, c)) for i in range(100) for c in b.due(i)]
        rng.shuffle(queue)
        applied = []
        i = 0
        while i < 100:
            due = b.due(i)
            t = i * STEP_NS
            if due and b.missing(due, t):
                b.waiting_for_ns = t
                # Deliver the next message; a controller may run ahead of the plant.
                c, s, v = queue.pop()
                b.offer(c, s, v)
                continue
            if due:
                applied.append((t, b.take(due, t)))
            i += 1
        return applied, dict(b.stale)

    ref, stale = run(0)
    assert len(ref) == 10
    assert ref[0] == (0, {'rudder': (0, 'rudder'), 'propeller': (0, 'propeller')})
    assert ref[1] == (100 * MS, {'rudder': (10, 'rudder')})
    assert stale == {'rudder': 0, 'propeller': 0}
    for seed in range(1, 200):
        assert run(seed) == (ref, stale)
