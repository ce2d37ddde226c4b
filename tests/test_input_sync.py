"""StampSync: pairing of a primary sample with secondary samples of the same stamp.

The central property: the released sequence (stamps, primary payloads, paired secondary
payloads) does not depend on how the message streams are interleaved on arrival, as
long as each stream is delivered in its own order (a ROS topic from one publisher).
"""
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utm_auv_control.input_sync import StampSync, SyncedSample

MS = 1_000_000  # ns


def released(out):
    return [(s.stamp_ns, s.primary, dict(s.secondary)) for s in out]


# ------------------------------------------------------------------ basic pairing
def test_exact_pairing_slop_zero():
    sync = StampSync(('gyro', 'incl'), slop_ns=0)
    assert sync.add_secondary('gyro', 100 * MS, 'g100') == []
    assert sync.add_secondary('incl', 100 * MS, 'i100') == []
    out = sync.add_primary(100 * MS, 'c100')
    assert out == [SyncedSample(100 * MS, 'c100', {'gyro': 'g100', 'incl': 'i100'})]
    # Released once only.
    assert sync.add_secondary('gyro', 200 * MS, 'g200') == []


def test_exact_pairing_ignores_neighbours_with_slop_zero():
    sync = StampSync(('gyro',), slop_ns=0)
    sync.add_secondary('gyro', 99 * MS, 'g99')
    sync.add_secondary('gyro', 101 * MS, 'g101')
    # Neither neighbour is within 0 ns; 101 > 100 proves 100 will not come.
    out = sync.add_primary(100 * MS, 'c')
    assert released(out) == [(100 * MS, 'c', {'gyro': None})]


def test_slop_pairing_picks_the_nearest():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    for t in (70, 92, 104, 120, 126):
        sync.add_secondary('gyro', t * MS, f'g{t}')
    out = sync.add_primary(100 * MS, 'c')
    # Candidates within 25 ms: 92 (8 ms), 104 (4 ms), 120 (20 ms) -> 104.
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g104'})]


def test_slop_pairing_waits_until_a_closer_sample_is_excluded():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    assert sync.add_primary(100 * MS, 'c') == []
    # Not exact: the decision waits until the newest sample is >= stamp + slop (so a
    # sample reordered within the slop window can still be taken into account).
    assert sync.add_secondary('gyro', 90 * MS, 'g90') == []      # 10 ms away
    assert sync.add_secondary('gyro', 103 * MS, 'g103') == []    # 3 ms away
    assert sync.add_secondary('gyro', 124 * MS, 'g124') == []    # newest < stamp + slop
    out = sync.add_secondary('gyro', 125 * MS, 'g125')           # newest == stamp + slop
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g103'})]


def test_slop_exact_match_is_released_at_once():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    sync.add_primary(100 * MS, 'c')
    out = sync.add_secondary('gyro', 100 * MS, 'g100')
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g100'})]


def test_slop_tie_takes_the_earlier_sample():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    sync.add_primary(100 * MS, 'c')
    assert sync.add_secondary('gyro', 75 * MS, 'g75') == []
    out = sync.add_secondary('gyro', 125 * MS, 'g125')
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g75'})]


def test_slop_boundary_is_inclusive_and_outside_is_none():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    sync.add_secondary('gyro', 74 * MS, 'g74')          # 26 ms: outside
    sync.add_primary(100 * MS, 'c')
    out = sync.add_secondary('gyro', 126 * MS, 'g126')  # 26 ms: outside, proves none
    assert released(out) == [(100 * MS, 'c', {'gyro': None})]


def test_negative_slop_rejected():
    with pytest.raises(ValueError):
        StampSync(('gyro',), slop_ns=-1)


# ------------------------------------------------------------------ waiting / missing
def test_primary_waits_for_secondary_and_is_released_when_it_arrives():
    sync = StampSync(('gyro', 'incl'), slop_ns=0)
    assert sync.add_primary(100 * MS, 'c100') == []
    assert sync.add_secondary('gyro', 100 * MS, 'g100') == []     # incl still missing
    assert sync.add_primary(200 * MS, 'c200') == []               # queued behind 100
    out = sync.add_secondary('incl', 100 * MS, 'i100')
    assert released(out) == [(100 * MS, 'c100', {'gyro': 'g100', 'incl': 'i100'})]
    sync.add_secondary('gyro', 200 * MS, 'g200')
    out = sync.add_secondary('incl', 200 * MS, 'i200')
    assert released(out) == [(200 * MS, 'c200', {'gyro': 'g200', 'incl': 'i200'})]


def test_primary_without_any_secondary_sample_waits():
    sync = StampSync(('gyro',), slop_ns=10 * MS)
    assert sync.add_primary(100 * MS, 'c') == []
    assert sync.add_primary(200 * MS, 'c2') == []


def test_missing_secondary_reported_none_once_a_later_sample_proves_it():
    sync = StampSync(('gyro', 'incl'), slop_ns=0)
    sync.add_primary(100 * MS, 'c100')
    sync.add_primary(200 * MS, 'c200')
    sync.add_secondary('gyro', 100 * MS, 'g100')
    sync.add_secondary('gyro', 200 * MS, 'g200')
    # incl@100 never comes; incl@200 proves it (a stream is in stamp order).
    out = sync.add_secondary('incl', 200 * MS, 'i200')
    assert released(out) == [
        (100 * MS, 'c100', {'gyro': 'g100', 'incl': None}),
        (200 * MS, 'c200', {'gyro': 'g200', 'incl': 'i200'}),
    ]


def test_later_sample_within_slop_does_not_prove_missing():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    sync.add_primary(100 * MS, 'c')
    # 110 is within slop: it is a candidate, but 100..109 could still arrive.
    assert sync.add_secondary('gyro', 110 * MS, 'g110') == []
    out = sync.add_secondary('gyro', 130 * MS, 'g130')
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g110'})]


# ------------------------------------------------------------------ out of order
def test_out_of_order_secondaries_are_sorted_in():
    sync = StampSync(('gyro',), slop_ns=0)
    sync.add_secondary('gyro', 300 * MS, 'g300')
    sync.add_secondary('gyro', 100 * MS, 'g100')
    sync.add_secondary('gyro', 200 * MS, 'g200')
    out = sync.add_primary(100 * MS, 'c100')
    out += sync.add_primary(200 * MS, 'c200')
    out += sync.add_primary(300 * MS, 'c300')
    assert released(out) == [(100 * MS, 'c100', {'gyro': 'g100'}),
                             (200 * MS, 'c200', {'gyro': 'g200'}),
                             (300 * MS, 'c300', {'gyro': 'g300'})]
    # And the buffer still knows 300 is the newest: a primary at 250 is proven missing.
    out = sync.add_primary(250 * MS, 'c250')
    assert released(out) == [(250 * MS, 'c250', {'gyro': None})]


def test_out_of_order_secondary_with_slop_picks_nearest():
    sync = StampSync(('gyro',), slop_ns=25 * MS)
    sync.add_primary(100 * MS, 'c')
    sync.add_secondary('gyro', 90 * MS, 'g90')
    sync.add_secondary('gyro', 120 * MS, 'g120')
    sync.add_secondary('gyro', 101 * MS, 'g101')   # late, but before the decision
    out = sync.add_secondary('gyro', 126 * MS, 'g126')
    assert released(out) == [(100 * MS, 'c', {'gyro': 'g101'})]


def test_repeated_secondary_stamp_keeps_the_newest_value():
    sync = StampSync(('gyro',), slop_ns=0)
    sync.add_secondary('gyro', 100 * MS, 'old')
    sync.add_secondary('gyro', 200 * MS, 'g200')
    sync.add_secondary('gyro', 100 * MS, 'new')   # repeat of an older stamp
    sync.add_secondary('gyro', 200 * MS, 'g200b')  # repeat of the newest stamp
    out = sync.add_primary(100 * MS, 'c100') + sync.add_primary(200 * MS, 'c200')
    assert released(out) == [(100 * MS, 'c100', {'gyro': 'new'}),
                             (200 * MS, 'c200', {'gyro': 'g200b'})]


def test_out_of_order_primaries_released_in_stamp_order():
    sync = StampSync(('gyro',), slop_ns=0)
    assert sync.add_primary(300 * MS, 'c300') == []
    assert sync.add_primary(100 * MS, 'c100') == []
    assert sync.add_primary(200 * MS, 'c200') == []
    out = []
    for t in (100, 200, 300):
        out += sync.add_secondary('gyro', t * MS, f'g{t}')
    assert [s.stamp_ns for s in out] == [100 * MS, 200 * MS, 300 * MS]
    assert [s.secondary['gyro'] for s in out] == ['g100', 'g200', 'g300']


# ------------------------------------------------------------------ history bound
def test_secondary_history_is_bounded():
    sync = StampSync(('gyro',), slop_ns=0, history=4)
    for t in range(10):
        sync.add_secondary('gyro', t * MS, f'g{t}')
    # Only 6..9 are kept: 5 has been forgotten (and 9 > 5 proves it will not come).
    out = sync.add_primary(5 * MS, 'c5') + sync.add_primary(6 * MS, 'c6')
    assert released(out) == [(5 * MS, 'c5', {'gyro': None}), (6 * MS, 'c6', {'gyro': 'g6'})]
    assert len(sync._secondary['gyro']) == 4


def test_out_of_order_insert_respects_history_bound():
    sync = StampSync(('gyro',), slop_ns=0, history=3)
    for t in (10, 20, 30):
        sync.add_secondary('gyro', t * MS, f'g{t}')
    sync.add_secondary('gyro', 25 * MS, 'g25')   # in order -> the oldest (10) goes
    assert [s[0] for s in sync._secondary['gyro']] == [20 * MS, 25 * MS, 30 * MS]


def test_pending_primaries_are_bounded():
    sync = StampSync(('gyro',), slop_ns=0, history=4)
    for t in range(1, 7):
        assert sync.add_primary(t * MS, f'c{t}') == []
    out = []
    for t in range(1, 7):
        out += sync.add_secondary('gyro', t * MS, f'g{t}')
    # The two oldest pending primaries (1, 2) were dropped; 3..6 released.
    assert [s.stamp_ns for s in out] == [3 * MS, 4 * MS, 5 * MS, 6 * MS]
    assert [s.secondary['gyro'] for s in out] == ['g3', 'g4', 'g5', 'g6']


# ------------------------------------------------------------------ order independence
def _streams(slop_ms, jitter_ms, seed, drop):
    """Primary at 10 Hz over 2 s; secondary 'a' at 10 Hz and 'b' at 20 Hz, running on
    past the last primary so that everything can be decided. Returns
    {stream: [(stamp_ns, payload)]} each in stamp order."""
    rng = random.Random(seed)

    def jit():
        return rng.randint(-jitter_ms * 1000, jitter_ms * 1000) * 1000 if jitter_ms else 0

    primary = [(k * 100 * MS, ('p', k)) for k in range(20)]
    a = [(k * 100 * MS + jit(), ('a', k)) for k in range(23)]
    b = [(k * 50 * MS + jit(), ('b', k)) for k in range(46)]
    if drop:
        a = [s for s in a if s[1][1] not in (5, 13)]
        b = [s for s in b if s[1][1] not in (20, 21, 31)]
    for stream in (a, b):
        stream.sort()
        assert len({s[0] for s in stream}) == len(stream)
    return {'p': primary, 'a': a, 'b': b}


def _offline(streams, slop_ns):
    """What the pairing must be, computed with all samples known."""
    out = []
    for stamp, payload in streams['p']:
        matched = {}
        for name in ('a', 'b'):
            best = None
            for t, s in streams[name]:
                d = abs(t - stamp)
                if d <= slop_ns and (best is None or d < best[0]):
                    best = (d, s)
            matched[name] = None if best is None else best[1]
        out.append((stamp, payload, matched))
    return out


def _feed(streams, order, slop_ns):
    """Deliver the streams interleaved by ``order`` (a sequence of stream labels; each
    label takes the next sample of that stream, so every stream stays in order)."""
    sync = StampSync(('a', 'b'), slop_ns=slop_ns)
    idx = {k: 0 for k in streams}
    out = []
    for label in order:
        stamp, payload = streams[label][idx[label]]
        idx[label] += 1
        if label == 'p':
            out += sync.add_primary(stamp, payload)
        else:
            out += sync.add_secondary(label, stamp, payload)
    assert all(idx[k] == len(streams[k]) for k in streams)
    return released(out)


def _labels(streams):
    return [k for k in streams for _ in streams[k]]


def _chronological(streams):
    ev = sorted((s[0], k) for k in streams for s in streams[k])
    return [k for _, k in ev]


def _extreme_orders(streams):
    """Whole streams one after the other in every order (secondaries long before or
    long after the primaries), plus the chronological order."""
    from itertools import permutations
    orders = [_chronological(streams)]
    for perm in permutations(streams):
        orders.append([k for k in perm for _ in streams[k]])
    return orders


def _random_orders(streams, seed, n):
    rng = random.Random(seed)
    labels = _labels(streams)
    orders = []
    for i in range(n):
        if i % 3 == 0:
            order = labels[:]
            rng.shuffle(order)                       # uniform interleaving
        else:
            # Biased merge: one stream is delayed or hurried by a random amount, so
            # that secondaries arrive long before / after their primaries.
            delay = {k: rng.uniform(-1.5, 1.5) * 1e9 for k in streams}
            ev = [(s[0] + delay[k] + rng.uniform(0, 0.3e9), k)
                  for k in streams for s in streams[k]]
            # Only the label sequence is used: each stream stays in its own order.
            ev.sort()
            order = [k for _, k in ev]
        orders.append(order)
    return orders


CASES = [
    # (slop ms, jitter ms, drop samples)
    (0, 0, False),
    (0, 0, True),
    (25, 10, False),
    (25, 10, True),
    (30, 24, True),
    (50, 15, False),    # several 'b' samples within slop: the nearest must win
    (50, 15, True),
]


@pytest.mark.parametrize('slop_ms,jitter_ms,drop', CASES)
def test_released_sequence_is_independent_of_interleaving(slop_ms, jitter_ms, drop):
    slop_ns = slop_ms * MS
    streams = _streams(slop_ms, jitter_ms, seed=1234 + slop_ms, drop=drop)
    expected = _offline(streams, slop_ns)
    # The case is not trivial: all 20 primaries, some with missing inputs when asked.
    assert len(expected) == 20
    n_missing = sum(v is None for _, _, m in expected for v in m.values())
    if drop:
        assert n_missing >= 2
    else:
        assert n_missing == 0
    if slop_ms == 50:
        # Several candidates: the nearest is sometimes not the first one to arrive.
        n_later = 0
        for stamp, _, m in expected:
            cands = [t for t, _ in streams['b'] if abs(t - stamp) <= slop_ns]
            chosen = [t for t, s in streams['b'] if s == m['b']]
            n_later += len(cands) > 1 and chosen != [cands[0]]
        assert n_later >= 3
    if slop_ms == 0:
        assert all(m['a'] in (None, ('a', k)) and m['b'] in (None, ('b', 2 * k))
                   for (_, (_, k), m) in expected)

    orders = _extreme_orders(streams) + _random_orders(streams, seed=99 + slop_ms, n=120)
    assert len(orders) == 127  # 1 + 3! + 120
    for order in orders:
        assert _feed(streams, order, slop_ns) == expected


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_released_sequence_is_independent_of_interleaving_hypothesis(data):
    slop_ms, jitter_ms, drop = data.draw(st.sampled_from(CASES))
    streams = _streams(slop_ms, jitter_ms, seed=7, drop=drop)
    order = data.draw(st.permutations(_labels(streams)))
    assert _feed(streams, order, slop_ms * MS) == _offline(streams, slop_ms * MS)


def test_interleaving_check_can_fail():
    """Guard for the property test: a stream delivered out of its own order across a
    pending primary does change the result (the helper above would see it)."""
    streams = _streams(0, 0, seed=1, drop=False)
    expected = _offline(streams, 0)
    bad = dict(streams)
    b = list(streams['b'])
    b[2], b[3] = b[3], b[2]          # b@150 ms delivered before b@100 ms
    bad['b'] = b
    sync = StampSync(('a', 'b'), slop_ns=0)
    out = []
    for k in range(3):
        out += sync.add_primary(*streams['p'][k])
        out += sync.add_secondary('a', *streams['a'][k])
    for s in b[:4]:
        out += sync.add_secondary('b', *s)
    got = released(out)
    assert len(got) == 2 and got[0] == expected[0] and got[1] != expected[1]
    assert got[1][2]['b'] is None and expected[1][2]['b'] == ('b', 2)
