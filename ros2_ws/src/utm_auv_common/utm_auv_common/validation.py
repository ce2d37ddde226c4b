"""What every file and request parser of the project shares (the mission file,
utm_auv_control/mission.py; the fault schema, fault_schema.py; the environment and
vehicle files of the simulator; quantities with their unit, quantities.py): a bounded
repr for error messages (a hostile value may be huge or deeply nested), the check of a
number, with the hint for YAML's exponent trap, and of its range. ``where`` is the
parser's own locator: an object whose ``error(field, text)`` returns the exception to
raise (naming the file, the entry and the field): ``Where`` for a file of entries (a
mission's legs, a fault list), ``DottedWhere`` for a nested section named by its
dotted path (``ocean_current.profile``)."""
from __future__ import annotations

import math
import re
import reprlib
from numbers import Real
from typing import Any


class ShortRepr(reprlib.Repr):
    """Bounded repr for error messages (hostile values may be huge or deeply nested)."""

    def __init__(self):
        super().__init__()
        self.maxlevel = 2
        self.maxstring = self.maxother = 60
        self.maxdict = self.maxlist = self.maxtuple = self.maxset = self.maxfrozenset = 4

    def repr_int(self, x, level):
        if x.bit_length() > 128:      # repr() of very long ints raises ValueError
            return f'<{x.bit_length()}-bit integer>'
        return super().repr_int(x, level)


show = ShortRepr().repr

# YAML 1.1 (PyYAML) reads a number with an exponent as a float only with a dot in the
# mantissa and a sign in the exponent (1.0e+3); 1e3, 1e+3 and 1.0e3 are strings.
EXPONENT_READ_AS_TEXT = re.compile(r'[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)'
                                   r'[eE][-+]?[0-9]+')
YAML_FLOAT_EXPONENT = re.compile(r'[-+]?[0-9_]*\.[0-9_]*[eE][-+][0-9]+')   # '1.0e+3' quoted


def number(value: Any, where, field: str) -> float:
    """A finite int or float (not a bool) as float; else ``where.error(field, ...)``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        hint = ''
        if isinstance(value, str) and len(value) < 100 \
                and EXPONENT_READ_AS_TEXT.fullmatch(value.strip()) \
                and not YAML_FLOAT_EXPONENT.fullmatch(value.strip()):
            hint = (' (a string: YAML reads a number with an exponent as text unless it '
                    'has a dot and a signed exponent; write 1.0e+3, not 1e3 or 1.0e3)')
        raise where.error(field, f'must be a number, got {show(value)}{hint}')
    try:
        result = float(value)
    except OverflowError:
        result = math.inf
    if not math.isfinite(result):
        raise where.error(field, f'must be finite, got {show(value)}')
    return result


def in_range(value: Any, where, field: str, unit: str = '', low: float | None = None,
             high: float | None = None, *, low_open: bool = False,
             why_high: str = '') -> float:
    """``number(value)`` within [low, high] (``low_open``: (low, high]); None = no bound.
    The bounds and ``unit`` (a label such as 'deg/s', '' for none) are those of the
    number as written. A symmetric closed range (low == -high) is said as
    'within +-high'; ``why_high`` follows the upper bound in its message."""
    x = number(value, where, field)
    u = f' {unit}' if unit else ''
    if low is not None and high is not None and low == -high and not low_open:
        if abs(x) > high:
            raise where.error(field, f'must be within +-{high:g}{u}, got {show(value)}')
        return x
    if low is not None and low_open and x <= low:
        raise where.error(field, f'must be > {low:g}{u}, got {show(value)}')
    if low is not None and x < low:
        raise where.error(field, f'must be >= {low:g}{u}, got {show(value)}')
    if high is not None and x > high:
        raise where.error(field, f'must be <= {high:g}{u}{why_high}, got {show(value)}')
    return x


class Where:
    """Where a value of a document sits: its source (the file), optionally the part (a
    mission leg, a fault entry); ``error(field, text)`` builds the error
    '<source>: <part>: <field>: <text>' (the empty ones left out) of ``error_type``.
    Each schema subclasses it with its own error type."""

    error_type: type = ValueError

    def __init__(self, source: str, part: str | None = None):
        self.source = str(source)
        self.part = part

    def error(self, field: str | None, text: str) -> Exception:
        parts = [self.source, self.part, field, text]
        return self.error_type(': '.join(p for p in parts if p))


class DottedWhere(Where):
    """Where a value of a nested section sits, named by its dotted path as the file
    writes it: ``DottedWhere('ocean_current').error('direction', text)`` builds
    'ocean_current.direction: <text>' (with '<source>: ' in front when a source is
    given); ``child(key)`` is the locator one level down. Each parser subclasses it with
    its own error type."""

    def __init__(self, path: str, source: str = ''):
        super().__init__(source, path)

    def error(self, field: str | None, text: str) -> Exception:
        path = '.'.join(p for p in (self.part, field) if p)
        return self.error_type(': '.join(p for p in (self.source, path, text) if p))

    def child(self, key: str) -> 'DottedWhere':
        inner = type(self).__new__(type(self))
        inner.source = self.source
        inner.part = '.'.join(p for p in (self.part, key) if p)
        return inner
