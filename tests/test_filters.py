"""The loops' measurement filters and fin-command deadband (utm_auv_control/filters.py)."""
import math

import pytest

from utm_auv_control.filters import Complementary, Deadband, LowPass


def test_low_pass_step_response_and_pass_through():
    f = LowPass()
    assert f.update(0.0, 0.0, 1.0) == 0.0                  # starts at its first input
    for _ in range(10):                                    # 1 s of 0.1 s steps, tau 1 s
        y = f.update(1.0, 0.1, 1.0)
    assert y == pytest.approx(1.0 - (1.0 / 1.1) ** 10)     # 0.61, near 1 - 1/e
    assert f.update(5.0, 0.1, 0.0) == 5.0                  # tau 0: the input itself
    f.reset()
    assert f.update(-2.0, 0.1, 1.0) == -2.0


def test_complementary_follows_the_gyro_without_lag_and_the_sensor_without_drift():
    f = Complementary()
    f.update(0.0, 0.0, 0.0, 1.0)
    # A steady 0.1 rad/s turn measured exactly: the estimate is the angle at every step.
    for k in range(1, 51):
        y = f.update(0.01 * k, 0.1, 0.1, 1.0)
    assert y == pytest.approx(0.5, abs=1e-12)
    # A gyro biased by 0.01 rad/s, the angle constant at 0.5: the offset stays at
    # bias * tau (0.01 rad), not growing as the integral of the bias would.
    for _ in range(500):
        y = f.update(0.5, 0.01, 0.1, 1.0)
    assert y == pytest.approx(0.5 + 0.01 * 1.0, abs=1e-3)


def test_complementary_heading_wraps_through_south():
    f = Complementary(wrap=True)
    f.update(math.pi - 0.01, 0.0, 0.0, 2.0)
    y = f.update(-math.pi + 0.01, 0.0, 0.1, 2.0)           # 0.02 rad further, across +-pi
    assert abs(y) > math.pi - 0.02 and -math.pi < y <= math.pi
    assert math.remainder(y - (math.pi - 0.01), 2 * math.pi) == pytest.approx(0.02 * 0.1 / 2.1)


def test_deadband_moves_only_beyond_its_width_and_reverses_only_on_twice_it():
    d = Deadband()
    assert d.update(1.0, 0.2) == 1.0
    assert d.update(1.15, 0.2) == 1.0                      # within +-0.2: held
    assert d.update(1.5, 0.2) == pytest.approx(1.3)        # pushed up to demand - width
    assert d.update(1.2, 0.2) == pytest.approx(1.3)        # a 0.3 counter-move: held
    assert d.update(0.9, 0.2) == pytest.approx(1.1)        # more than 2 * width: follows
    assert d.update(0.5, 0.0) == 0.5                       # width 0: the demand itself


def test_an_overflow_passes_through_and_is_not_kept():
    f, c, d = LowPass(), Complementary(), Deadband()
    f.update(-1.7e308, 0.0, 1.0), c.update(0.0, 0.0, 0.0, 1.0), d.update(0.0, 0.1)
    assert math.isinf(f.update(1.7e308, 0.1, 0.05)) and f.value == -1.7e308   # x - value = inf
    assert math.isnan(d.update(math.nan, 0.1)) and d.value == 0.0
    assert not math.isfinite(c.update(0.0, 1e308 * 1e10, 0.1, 1.0)) and c.value == 0.0
    assert f.update(0.0, 0.1, 1.0) == pytest.approx(-1.7e308 / 1.1 * 1.0)      # goes on
