"""Physical quantities as the project's files write them: the unit is the key of a
one-entry mapping, ``{deg: 90}``, ``{m_s: [0.3, 0, 0]}``; the parser resolves it to SI
(radians for angles). Every file the project reads takes its physical values this way
(mission files, fault lists, the plant's environment file); a bare number where a unit
is needed is refused with the accepted forms, e.g.

    ocean_current.direction: a bare number (90) has no unit; write it as
    {deg: <number>} or {rad: <number>}

A quantity is given by a table of its accepted unit keys (``Unit``: the SI value of one
unit and the label messages use) and optionally a range in SI. The range is checked in
the unit written (its bounds divided by the unit's scale), so the message says
'must be within +-180 deg, got 200' for a value written in degrees; the SI result is
then clamped to the range (180 deg * (pi / 180) may exceed pi by an ulp). The SI value
is ``number * scale``: with a scale of 1 it is the number written, bit for bit.

Shapes: ``scalar`` ``{unit: number}``; ``vector`` ``{unit: [n numbers]}``; ``per_axis``
``{unit: number}`` (the same for every axis) or ``{unit: [n numbers]}``; ``series``
``{unit: [numbers]}`` (one or more). Errors name the field by its path as the file
writes it: the mapping's problems at the field (``direction``), the number's at the
field and its unit (``direction.deg``, ``depth.m[2]``), via the caller's locator
(``validation.Where`` and its subclasses; ``where.error(field, text)``).

Plain Python, no rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any, Mapping

from .units import RPM_TO_RAD_S
from .validation import in_range, show

DEG = math.pi / 180.0


@dataclass(frozen=True)
class Unit:
    """One accepted unit key: ``scale`` is the SI value of one unit (deg: pi / 180),
    ``label`` how messages write the unit ('deg/s')."""

    scale: float
    label: str


Units = Mapping[str, Unit]

# The tables several files share (a file's own quantities define their own).
ANGLE: Units = {'deg': Unit(DEG, 'deg'), 'rad': Unit(1.0, 'rad')}
ANGULAR_RATE: Units = {'deg_s': Unit(DEG, 'deg/s'), 'rad_s': Unit(1.0, 'rad/s')}
SHAFT_SPEED: Units = {'rad_s': Unit(1.0, 'rad/s'), 'rpm': Unit(RPM_TO_RAD_S, 'rpm')}
SPEED: Units = {'m_s': Unit(1.0, 'm/s')}
LENGTH: Units = {'m': Unit(1.0, 'm')}
TIME: Units = {'s': Unit(1.0, 's')}


def _forms(units: Units, shape: str, alternative: str) -> str:
    forms = [f'{{{key}: {shape}}}' for key in units]
    if alternative:
        forms.append(alternative)
    return ' or '.join(forms)


def unit_entry(value: Any, where, field: str, units: Units, shape: str = '<number>',
               alternative: str = '') -> tuple[str, Any]:
    """The (unit key, what it holds) of a ``{unit: ...}`` mapping, else
    ``where.error``. ``shape`` says what the unit holds in the bare-value message
    ('<number>', '[<3 numbers>]'); ``alternative`` is another form the field takes
    ("'hold'"), named in the messages."""
    expected = ' or '.join(units)
    bare = ((isinstance(value, Real) and not isinstance(value, bool))
            or isinstance(value, (list, tuple)))
    if bare:
        what = 'number' if isinstance(value, Real) else 'list'
        raise where.error(field, f'a bare {what} ({show(value)}) has no unit; write it as '
                                 f'{_forms(units, shape, alternative)}')
    if not isinstance(value, dict):
        also = f'{alternative} or ' if alternative else ''
        raise where.error(field, f'must be {also}a mapping with one unit key ({expected}), '
                                 f'got {show(value)}')
    if len(value) != 1:
        raise where.error(field, f'must have exactly one unit key ({expected}), '
                                 f'got {len(value)} keys')
    (unit, held), = value.items()
    if not isinstance(unit, str) or unit not in units:
        raise where.error(field, f'unknown unit {show(unit)} (expected {expected})')
    return unit, held


def _bounds(unit: Unit, low, high):
    return (None if low is None else low / unit.scale,
            None if high is None else high / unit.scale)


def _si(x: float, unit: Unit, low, high) -> float:
    si = x * unit.scale
    if low is not None and si < low:
        si = low
    if high is not None and si > high:
        si = high
    return si


def _number(x: Any, where, field: str, unit: Unit, low, high, low_open, why_high) -> float:
    low_u, high_u = _bounds(unit, low, high)
    written = in_range(x, where, field, unit.label, low_u, high_u, low_open=low_open,
                       why_high=why_high)
    return _si(written, unit, low, high)


def scalar(value: Any, where, field: str, units: Units, *, low: float | None = None,
           high: float | None = None, low_open: bool = False, why_high: str = '',
           alternative: str = '') -> float:
    """``{unit: number}`` in SI, within [low, high] SI (None: unbounded)."""
    key, x = unit_entry(value, where, field, units, '<number>', alternative)
    return _number(x, where, f'{field}.{key}', units[key], low, high, low_open, why_high)


def _numbers(xs: Any, where, field: str, unit: Unit, low, high, low_open) -> tuple:
    return tuple(_number(x, where, f'{field}[{i}]', unit, low, high, low_open, '')
                 for i, x in enumerate(xs))


def vector(value: Any, where, field: str, units: Units, size: int, *,
           low: float | None = None, high: float | None = None,
           low_open: bool = False) -> tuple:
    """``{unit: [size numbers]}`` as a tuple in SI; each within [low, high] SI."""
    key, xs = unit_entry(value, where, field, units, f'[<{size} numbers>]')
    if not isinstance(xs, (list, tuple)) or len(xs) != size:
        raise where.error(f'{field}.{key}', f'must be a list of {size} numbers, '
                                            f'got {show(xs)}')
    return _numbers(xs, where, f'{field}.{key}', units[key], low, high, low_open)


def per_axis(value: Any, where, field: str, units: Units, size: int, *,
             low: float | None = None, high: float | None = None,
             low_open: bool = False) -> tuple:
    """``{unit: number}`` for every axis or ``{unit: [size numbers]}``, as a tuple of
    ``size`` SI values."""
    shape = '<number>' if size == 1 else f'<number or list of {size}>'
    key, xs = unit_entry(value, where, field, units, shape)
    if isinstance(xs, (list, tuple)):
        if len(xs) != size:
            raise where.error(f'{field}.{key}', f'must be one number or a list of {size}, '
                                                f'got {len(xs)} values')
        return _numbers(xs, where, f'{field}.{key}', units[key], low, high, low_open)
    return (_number(xs, where, f'{field}.{key}', units[key], low, high, low_open, ''),) * size


def series(value: Any, where, field: str, units: Units, *, low: float | None = None,
           high: float | None = None, low_open: bool = False) -> tuple:
    """``{unit: [numbers]}`` (at least one) as a tuple in SI."""
    key, xs = unit_entry(value, where, field, units, '[<numbers>]')
    if not isinstance(xs, (list, tuple)) or not xs:
        raise where.error(f'{field}.{key}', f'must be a non-empty list of numbers, '
                                            f'got {show(xs)}')
    return _numbers(xs, where, f'{field}.{key}', units[key], low, high, low_open)
