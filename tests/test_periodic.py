"""The one scheduler of periodic work on a node clock (utm_auv_common.periodic)."""
import pytest

from utm_auv_common.periodic import Periodic

MS = 1_000_000


def dues(schedule, times, period_ns):
    return [t for t in times if schedule.due(t, period_ns)]


def test_free_schedule_is_due_once_per_period_from_the_first_call():
    s = Periodic()
    times = range(5 * MS, 400 * MS, 10 * MS)           # calls every 10 ms from 5 ms
    assert dues(s, times, 100 * MS) == [5 * MS, 105 * MS, 205 * MS, 305 * MS]


def test_aligned_schedule_follows_the_multiples_of_the_period():
    s = Periodic(aligned=True)
    times = [5, 60, 99, 100, 130, 250, 299, 301]
    assert dues(s, [t * MS for t in times], 100 * MS) == [5 * MS, 100 * MS, 250 * MS, 301 * MS]


def test_a_late_call_does_not_make_up_lost_periods():
    s = Periodic()
    assert dues(s, [0, 100 * MS, 750 * MS, 800 * MS, 850 * MS], 100 * MS) == \
        [0, 100 * MS, 750 * MS, 850 * MS]


def test_clock_jumping_back_more_than_a_period_restarts_the_schedule():
    s = Periodic()
    assert s.due(50_000 * MS, 100 * MS)                 # sim time at 50 s
    assert not s.due(50_050 * MS, 100 * MS)
    assert s.due(10 * MS, 100 * MS)                     # a new simulator: back to 0.01 s
    assert not s.due(60 * MS, 100 * MS) and s.due(110 * MS, 100 * MS)
    # a step back of less than a period waits for the due time as before
    assert not s.due(40 * MS, 100 * MS) and s.due(210 * MS, 100 * MS)


def test_the_period_may_change_between_calls_and_must_be_positive():
    s = Periodic()
    assert dues(s, [0, 100 * MS, 150 * MS], 100 * MS) == [0, 100 * MS]
    assert s.due(200 * MS, 50 * MS) and s.due(250 * MS, 50 * MS)
    with pytest.raises(ValueError, match='period must be positive'):
        s.due(0, 0)
    s.reset()
    assert s.due(260 * MS, 50 * MS)
